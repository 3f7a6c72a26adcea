/* SPDX-License-Identifier: MIT */
/* The wide-float type of the SIMD path: one small set of ops with the same
 * names on AVX-512 (16 lanes), AVX2 (8), SSE2 (4), NEON (4) and a portable
 * scalar fallback (4 lanes in a struct), after Box2D v3's b2FloatW. Private:
 * only the SIMD path's .c files include it, so intrinsics never reach sph.h or
 * sph_internal.h. The instruction set is picked at compile time
 * (SPH_SIMD_AVX512 / _AVX2 / _SSE2 / _NEON / _NONE, set by the build; without
 * one, the widest the compiler flags allow).
 *
 * Every op is IEEE single precision with round-to-nearest (div and sqrt are
 * exact on every target), so a formula written with these ops gives, lane by
 * lane, the bits the scalar C expression gives in the same order. */
#ifndef SPH_SIMD_WIDE_H
#define SPH_SIMD_WIDE_H

#include <stdint.h>

#if !defined(SPH_SIMD_AVX512) && !defined(SPH_SIMD_AVX2) && !defined(SPH_SIMD_SSE2) &&                       \
    !defined(SPH_SIMD_NEON) && !defined(SPH_SIMD_NONE)
#if defined(__AVX512F__)
#define SPH_SIMD_AVX512
#elif defined(__AVX2__)
#define SPH_SIMD_AVX2
#elif defined(__SSE2__) || defined(_M_X64)
#define SPH_SIMD_SSE2
#elif defined(__ARM_NEON) && defined(__aarch64__)
#define SPH_SIMD_NEON
#else
#define SPH_SIMD_NONE
#endif
#endif

#define SPH_WF_ALWAYS static inline

#if defined(SPH_SIMD_AVX512)
#include <immintrin.h>
#define SPH_WF_LANES 16
#define SPH_WF_ISA "avx512"
typedef __m512 sph_wf;
typedef __mmask16 sph_wm;
SPH_WF_ALWAYS sph_wf wf_splat(float a) { return _mm512_set1_ps(a); }
SPH_WF_ALWAYS sph_wf wf_load(const float *p) { return _mm512_loadu_ps(p); }
SPH_WF_ALWAYS void wf_store(float *p, sph_wf a) { _mm512_storeu_ps(p, a); }
SPH_WF_ALWAYS sph_wf wf_add(sph_wf a, sph_wf b) { return _mm512_add_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_sub(sph_wf a, sph_wf b) { return _mm512_sub_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_mul(sph_wf a, sph_wf b) { return _mm512_mul_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_div(sph_wf a, sph_wf b) { return _mm512_div_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_sqrt(sph_wf a) { return _mm512_sqrt_ps(a); }
SPH_WF_ALWAYS sph_wm wf_lt(sph_wf a, sph_wf b) { return _mm512_cmp_ps_mask(a, b, _CMP_LT_OQ); }
SPH_WF_ALWAYS sph_wm wf_le(sph_wf a, sph_wf b) { return _mm512_cmp_ps_mask(a, b, _CMP_LE_OQ); }
SPH_WF_ALWAYS sph_wm wm_and(sph_wm a, sph_wm b) { return (sph_wm)(a & b); }
SPH_WF_ALWAYS sph_wm wm_andnot(sph_wm a, sph_wm b) { return (sph_wm)(a & ~b); }
SPH_WF_ALWAYS sph_wm wi_eq(const int32_t *idx, int32_t v)
{
    return _mm512_cmpeq_epi32_mask(_mm512_loadu_si512((const void *)idx), _mm512_set1_epi32(v));
}
SPH_WF_ALWAYS sph_wf wf_select(sph_wm m, sph_wf yes, sph_wf no) { return _mm512_mask_blend_ps(m, no, yes); }
SPH_WF_ALWAYS uint32_t wm_bits(sph_wm m) { return (uint32_t)m; }
SPH_WF_ALWAYS sph_wf wf_gather(const float *base, const int32_t *idx)
{
    return _mm512_i32gather_ps(_mm512_loadu_si512((const void *)idx), base, 4);
}
/* The pair (base[stride idx], base[stride idx + 1]) per lane as one 8-byte
 * element: two gathers of 8 elements and two permutes instead of two
 * gathers of 16, where a gather's cost goes with its element count.
 * stride is 1, 2 or 3 (the callers': pairs, 2D and 3D vectors). */
SPH_WF_ALWAYS void wf_gather2(const float *base, const int32_t *idx, int stride, sph_wf *a, sph_wf *b)
{
    __m512i v = _mm512_loadu_si512((const void *)idx);
    if (stride == 2) v = _mm512_add_epi32(v, v);
    if (stride == 3) v = _mm512_add_epi32(_mm512_add_epi32(v, v), v);
    const __m512 lo = _mm512_castpd_ps(_mm512_i32gather_pd(_mm512_castsi512_si256(v), base, 4));
    const __m512 hi = _mm512_castpd_ps(_mm512_i32gather_pd(_mm512_extracti64x4_epi64(v, 1), base, 4));
    *a = _mm512_permutex2var_ps(
        lo, _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30), hi);
    *b = _mm512_permutex2var_ps(
        lo, _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31), hi);
}
/* dst[2l] = a[l], dst[2l + 1] = b[l] */
SPH_WF_ALWAYS void wf_store2(float *dst, sph_wf a, sph_wf b)
{
    _mm512_storeu_ps(dst,
                     _mm512_permutex2var_ps(
                         a, _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23), b));
    _mm512_storeu_ps(
        dst + 16, _mm512_permutex2var_ps(
                      a, _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31), b));
}
#define SPH_WF_HAS_PAIRS 1
/* Writes the lanes of m, in lane order, to dst[0..popcount(m)), and may
 * clobber dst up to dst[SPH_WF_LANES - 1] (other ISAs do). The compressing
 * store itself, which writes only those lanes: a compress in a register and
 * a full 64-byte store, though fewer uops on paper (uops.info), made the
 * list build 4-6 % slower here (Sapphire Rapids, 2D and 3D dam 64k, two
 * builds alternating step by step): the full stores overlap one another and
 * most of them straddle two cache lines. */
SPH_WF_ALWAYS void wf_compress(float *dst, sph_wm m, sph_wf a) { _mm512_mask_compressstoreu_ps(dst, m, a); }
SPH_WF_ALWAYS void wi_compress(int32_t *dst, sph_wm m, const int32_t *src)
{
    _mm512_mask_compressstoreu_epi32((void *)dst, m, _mm512_loadu_si512((const void *)src));
}
#define SPH_WF_HAS_COMPRESS 1

#elif defined(SPH_SIMD_AVX2)
#include <immintrin.h>
#define SPH_WF_LANES 8
#define SPH_WF_ISA "avx2"
typedef __m256 sph_wf;
typedef __m256 sph_wm;
SPH_WF_ALWAYS sph_wf wf_splat(float a) { return _mm256_set1_ps(a); }
SPH_WF_ALWAYS sph_wf wf_load(const float *p) { return _mm256_loadu_ps(p); }
SPH_WF_ALWAYS void wf_store(float *p, sph_wf a) { _mm256_storeu_ps(p, a); }
SPH_WF_ALWAYS sph_wf wf_add(sph_wf a, sph_wf b) { return _mm256_add_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_sub(sph_wf a, sph_wf b) { return _mm256_sub_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_mul(sph_wf a, sph_wf b) { return _mm256_mul_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_div(sph_wf a, sph_wf b) { return _mm256_div_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_sqrt(sph_wf a) { return _mm256_sqrt_ps(a); }
SPH_WF_ALWAYS sph_wm wf_lt(sph_wf a, sph_wf b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
SPH_WF_ALWAYS sph_wm wf_le(sph_wf a, sph_wf b) { return _mm256_cmp_ps(a, b, _CMP_LE_OQ); }
SPH_WF_ALWAYS sph_wm wm_and(sph_wm a, sph_wm b) { return _mm256_and_ps(a, b); }
SPH_WF_ALWAYS sph_wm wm_andnot(sph_wm a, sph_wm b) { return _mm256_andnot_ps(b, a); }
SPH_WF_ALWAYS sph_wm wi_eq(const int32_t *idx, int32_t v)
{
    return _mm256_castsi256_ps(
        _mm256_cmpeq_epi32(_mm256_loadu_si256((const __m256i *)(const void *)idx), _mm256_set1_epi32(v)));
}
SPH_WF_ALWAYS sph_wf wf_select(sph_wm m, sph_wf yes, sph_wf no) { return _mm256_blendv_ps(no, yes, m); }
SPH_WF_ALWAYS uint32_t wm_bits(sph_wm m) { return (uint32_t)_mm256_movemask_ps(m); }
/* Eight loads and inserts, not the gather instruction: on Zen 2 this made
 * the 3D pressure pass 7.6 -> 6.1 ms (dam 64k, two builds side by side). */
SPH_WF_ALWAYS sph_wf wf_gather(const float *base, const int32_t *idx)
{
    const __m128 lo = _mm_setr_ps(base[idx[0]], base[idx[1]], base[idx[2]], base[idx[3]]);
    const __m128 hi = _mm_setr_ps(base[idx[4]], base[idx[5]], base[idx[6]], base[idx[7]]);
    return _mm256_insertf128_ps(_mm256_castps128_ps256(lo), hi, 1);
}
/* Compress a half (4 lanes) at a time: the lanes of a 4-bit mask moved to
 * the front by one in-lane permute from a 16-entry table (entry b: the set
 * bits of b, lowest first), and the upper half stored right after the
 * lower half's kept lanes. Two 16-byte stores write at most dst[0..7]. The
 * portable form below (a store of each lane) made the list build the
 * larger part of the AVX2 step (AMD EPYC, Zen 2). */
static const int32_t sph_wf_pack4_[16][4] = {
    {0, 0, 0, 0}, {0, 0, 0, 0}, {1, 0, 0, 0}, {0, 1, 0, 0}, {2, 0, 0, 0}, {0, 2, 0, 0},
    {1, 2, 0, 0}, {0, 1, 2, 0}, {3, 0, 0, 0}, {0, 3, 0, 0}, {1, 3, 0, 0}, {0, 1, 3, 0},
    {2, 3, 0, 0}, {0, 2, 3, 0}, {1, 2, 3, 0}, {0, 1, 2, 3},
};
SPH_WF_ALWAYS void wf_compress(float *dst, sph_wm m, sph_wf a)
{
    const uint32_t bits = wm_bits(m), lo = bits & 15u, hi = bits >> 4;
    const __m128i plo = _mm_loadu_si128((const __m128i *)(const void *)sph_wf_pack4_[lo]);
    const __m128i phi = _mm_loadu_si128((const __m128i *)(const void *)sph_wf_pack4_[hi]);
    _mm_storeu_ps(dst, _mm_permutevar_ps(_mm256_castps256_ps128(a), plo));
    const uint32_t kept_lo = (uint32_t)(0x4332322132212110ull >> (4u * lo)) & 15u; /* popcount(lo) */
    _mm_storeu_ps(dst + kept_lo, _mm_permutevar_ps(_mm256_extractf128_ps(a, 1), phi));
}
SPH_WF_ALWAYS void wi_compress(int32_t *dst, sph_wm m, const int32_t *src)
{
    wf_compress((float *)(void *)dst, m, _mm256_loadu_ps((const float *)(const void *)src));
}
#define SPH_WF_HAS_COMPRESS 1
/* a = base[stride idx[l]], b = base[stride idx[l] + 1] per lane: each pair
 * one 8-byte load, two pairs a 16-byte half, then a deinterleave. The
 * portable form (scalar stores read back as a vector) stalled on store
 * forwarding. */
SPH_WF_ALWAYS __m128 wf_pairs2_(const float *base, const int32_t *idx, int stride)
{
    /* __m64 loads: the type may alias the floats */
    const __m128 lo = _mm_loadl_pi(_mm_setzero_ps(), (const __m64 *)(const void *)(base + stride * idx[0]));
    return _mm_loadh_pi(lo, (const __m64 *)(const void *)(base + stride * idx[1]));
}
SPH_WF_ALWAYS void wf_gather2(const float *base, const int32_t *idx, int stride, sph_wf *a, sph_wf *b)
{
    /* p = a0 b0 a1 b1 | a4 b4 a5 b5, q = a2 b2 a3 b3 | a6 b6 a7 b7 */
    const __m256 p = _mm256_insertf128_ps(_mm256_castps128_ps256(wf_pairs2_(base, idx, stride)),
                                          wf_pairs2_(base, idx + 4, stride), 1);
    const __m256 q = _mm256_insertf128_ps(_mm256_castps128_ps256(wf_pairs2_(base, idx + 2, stride)),
                                          wf_pairs2_(base, idx + 6, stride), 1);
    *a = _mm256_shuffle_ps(p, q, _MM_SHUFFLE(2, 0, 2, 0)); /* a0 a1 a2 a3 | a4 a5 a6 a7 */
    *b = _mm256_shuffle_ps(p, q, _MM_SHUFFLE(3, 1, 3, 1));
}
/* dst[2l] = a[l], dst[2l + 1] = b[l] */
SPH_WF_ALWAYS void wf_store2(float *dst, sph_wf a, sph_wf b)
{
    const __m256 lo = _mm256_unpacklo_ps(a, b), hi = _mm256_unpackhi_ps(a, b); /* a0 b0 a1 b1 | a4 b4 a5 b5 */
    _mm256_storeu_ps(dst, _mm256_permute2f128_ps(lo, hi, 0x20));
    _mm256_storeu_ps(dst + 8, _mm256_permute2f128_ps(lo, hi, 0x31));
}
#define SPH_WF_HAS_PAIRS 1

#elif defined(SPH_SIMD_SSE2)
#include <emmintrin.h>
#define SPH_WF_LANES 4
#define SPH_WF_ISA "sse2"
typedef __m128 sph_wf;
typedef __m128 sph_wm;
SPH_WF_ALWAYS sph_wf wf_splat(float a) { return _mm_set1_ps(a); }
SPH_WF_ALWAYS sph_wf wf_load(const float *p) { return _mm_loadu_ps(p); }
SPH_WF_ALWAYS void wf_store(float *p, sph_wf a) { _mm_storeu_ps(p, a); }
SPH_WF_ALWAYS sph_wf wf_add(sph_wf a, sph_wf b) { return _mm_add_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_sub(sph_wf a, sph_wf b) { return _mm_sub_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_mul(sph_wf a, sph_wf b) { return _mm_mul_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_div(sph_wf a, sph_wf b) { return _mm_div_ps(a, b); }
SPH_WF_ALWAYS sph_wf wf_sqrt(sph_wf a) { return _mm_sqrt_ps(a); }
SPH_WF_ALWAYS sph_wm wf_lt(sph_wf a, sph_wf b) { return _mm_cmplt_ps(a, b); }
SPH_WF_ALWAYS sph_wm wf_le(sph_wf a, sph_wf b) { return _mm_cmple_ps(a, b); }
SPH_WF_ALWAYS sph_wm wm_and(sph_wm a, sph_wm b) { return _mm_and_ps(a, b); }
SPH_WF_ALWAYS sph_wm wm_andnot(sph_wm a, sph_wm b) { return _mm_andnot_ps(b, a); }
SPH_WF_ALWAYS sph_wm wi_eq(const int32_t *idx, int32_t v)
{
    return _mm_castsi128_ps(
        _mm_cmpeq_epi32(_mm_loadu_si128((const __m128i *)(const void *)idx), _mm_set1_epi32(v)));
}
/* SSE2 has no blend: (m & yes) | (~m & no) */
SPH_WF_ALWAYS sph_wf wf_select(sph_wm m, sph_wf yes, sph_wf no)
{
    return _mm_or_ps(_mm_and_ps(m, yes), _mm_andnot_ps(m, no));
}
SPH_WF_ALWAYS uint32_t wm_bits(sph_wm m) { return (uint32_t)_mm_movemask_ps(m); }
SPH_WF_ALWAYS sph_wf wf_gather(const float *base, const int32_t *idx)
{
    return _mm_set_ps(base[idx[3]], base[idx[2]], base[idx[1]], base[idx[0]]);
}

#elif defined(SPH_SIMD_NEON)
#include <arm_neon.h>
#define SPH_WF_LANES 4
#define SPH_WF_ISA "neon"
typedef float32x4_t sph_wf;
typedef uint32x4_t sph_wm;
SPH_WF_ALWAYS sph_wf wf_splat(float a) { return vdupq_n_f32(a); }
SPH_WF_ALWAYS sph_wf wf_load(const float *p) { return vld1q_f32(p); }
SPH_WF_ALWAYS void wf_store(float *p, sph_wf a) { vst1q_f32(p, a); }
SPH_WF_ALWAYS sph_wf wf_add(sph_wf a, sph_wf b) { return vaddq_f32(a, b); }
SPH_WF_ALWAYS sph_wf wf_sub(sph_wf a, sph_wf b) { return vsubq_f32(a, b); }
SPH_WF_ALWAYS sph_wf wf_mul(sph_wf a, sph_wf b) { return vmulq_f32(a, b); }
SPH_WF_ALWAYS sph_wf wf_div(sph_wf a, sph_wf b) { return vdivq_f32(a, b); } /* AArch64 */
SPH_WF_ALWAYS sph_wf wf_sqrt(sph_wf a) { return vsqrtq_f32(a); }            /* AArch64 */
SPH_WF_ALWAYS sph_wm wf_lt(sph_wf a, sph_wf b) { return vcltq_f32(a, b); }
SPH_WF_ALWAYS sph_wm wf_le(sph_wf a, sph_wf b) { return vcleq_f32(a, b); }
SPH_WF_ALWAYS sph_wm wm_and(sph_wm a, sph_wm b) { return vandq_u32(a, b); }
SPH_WF_ALWAYS sph_wm wm_andnot(sph_wm a, sph_wm b) { return vbicq_u32(a, b); }
SPH_WF_ALWAYS sph_wm wi_eq(const int32_t *idx, int32_t v)
{
    return vceqq_s32(vld1q_s32(idx), vdupq_n_s32(v));
}
SPH_WF_ALWAYS sph_wf wf_select(sph_wm m, sph_wf yes, sph_wf no) { return vbslq_f32(m, yes, no); }
SPH_WF_ALWAYS uint32_t wm_bits(sph_wm m)
{
    const uint32_t w[4] = {1u, 2u, 4u, 8u};
    return vaddvq_u32(vandq_u32(m, vld1q_u32(w)));
}
SPH_WF_ALWAYS sph_wf wf_gather(const float *base, const int32_t *idx)
{
    const float v[4] = {base[idx[0]], base[idx[1]], base[idx[2]], base[idx[3]]};
    return vld1q_f32(v);
}

#else /* SPH_SIMD_NONE: plain C, 4 lanes, for any compiler and target */
#include <math.h>
#define SPH_WF_LANES 4
#define SPH_WF_ISA "none"
typedef struct sph_wf {
    float v[4];
} sph_wf;
typedef struct sph_wm {
    uint32_t m[4];
} sph_wm;
#define SPH_WF_MAP_(expr)                                                                                    \
    sph_wf r_;                                                                                               \
    for (int l_ = 0; l_ < 4; ++l_) r_.v[l_] = (expr);                                                        \
    return r_
SPH_WF_ALWAYS sph_wf wf_splat(float a) { SPH_WF_MAP_(a); }
SPH_WF_ALWAYS sph_wf wf_load(const float *p) { SPH_WF_MAP_(p[l_]); }
SPH_WF_ALWAYS void wf_store(float *p, sph_wf a)
{
    for (int l = 0; l < 4; ++l) p[l] = a.v[l];
}
SPH_WF_ALWAYS sph_wf wf_add(sph_wf a, sph_wf b) { SPH_WF_MAP_(a.v[l_] + b.v[l_]); }
SPH_WF_ALWAYS sph_wf wf_sub(sph_wf a, sph_wf b) { SPH_WF_MAP_(a.v[l_] - b.v[l_]); }
SPH_WF_ALWAYS sph_wf wf_mul(sph_wf a, sph_wf b) { SPH_WF_MAP_(a.v[l_] * b.v[l_]); }
SPH_WF_ALWAYS sph_wf wf_div(sph_wf a, sph_wf b) { SPH_WF_MAP_(a.v[l_] / b.v[l_]); }
SPH_WF_ALWAYS sph_wf wf_sqrt(sph_wf a) { SPH_WF_MAP_(sqrtf(a.v[l_])); }
SPH_WF_ALWAYS sph_wf wf_select(sph_wm m, sph_wf yes, sph_wf no)
{
    SPH_WF_MAP_(m.m[l_] ? yes.v[l_] : no.v[l_]);
}
SPH_WF_ALWAYS sph_wf wf_gather(const float *base, const int32_t *idx) { SPH_WF_MAP_(base[idx[l_]]); }
#undef SPH_WF_MAP_
SPH_WF_ALWAYS sph_wm wf_lt(sph_wf a, sph_wf b)
{
    sph_wm r;
    for (int l = 0; l < 4; ++l) r.m[l] = a.v[l] < b.v[l] ? 0xFFFFFFFFu : 0u;
    return r;
}
SPH_WF_ALWAYS sph_wm wf_le(sph_wf a, sph_wf b)
{
    sph_wm r;
    for (int l = 0; l < 4; ++l) r.m[l] = a.v[l] <= b.v[l] ? 0xFFFFFFFFu : 0u;
    return r;
}
SPH_WF_ALWAYS sph_wm wm_and(sph_wm a, sph_wm b)
{
    sph_wm r;
    for (int l = 0; l < 4; ++l) r.m[l] = a.m[l] & b.m[l];
    return r;
}
SPH_WF_ALWAYS sph_wm wm_andnot(sph_wm a, sph_wm b)
{
    sph_wm r;
    for (int l = 0; l < 4; ++l) r.m[l] = a.m[l] & ~b.m[l];
    return r;
}
SPH_WF_ALWAYS sph_wm wi_eq(const int32_t *idx, int32_t v)
{
    sph_wm r;
    for (int l = 0; l < 4; ++l) r.m[l] = idx[l] == v ? 0xFFFFFFFFu : 0u;
    return r;
}
SPH_WF_ALWAYS uint32_t wm_bits(sph_wm m)
{
    uint32_t b = 0;
    for (int l = 0; l < 4; ++l) b |= (m.m[l] ? 1u : 0u) << l;
    return b;
}
#endif

#ifndef SPH_WF_HAS_COMPRESS
/* Writes the lanes of m, in lane order, to dst[0..popcount(m)); may clobber
 * dst up to dst[SPH_WF_LANES - 1] (the AVX-512 form does). */
/* Branch-free: every lane is stored and the cursor moves past the kept
 * ones only, so an unpredictable mask costs no mispredicted branches. */
SPH_WF_ALWAYS void wf_compress(float *dst, sph_wm m, sph_wf a)
{
    float t[SPH_WF_LANES];
    wf_store(t, a);
    const uint32_t bits = wm_bits(m);
    uint32_t k = 0;
    for (int l = 0; l < SPH_WF_LANES; ++l) {
        dst[k] = t[l];
        k += (bits >> l) & 1u;
    }
}
SPH_WF_ALWAYS void wi_compress(int32_t *dst, sph_wm m, const int32_t *src)
{
    const uint32_t bits = wm_bits(m);
    uint32_t k = 0;
    for (int l = 0; l < SPH_WF_LANES; ++l) {
        dst[k] = src[l];
        k += (bits >> l) & 1u;
    }
}
#endif

#ifndef SPH_WF_HAS_PAIRS
/* a = base[stride idx[l]], b = base[stride idx[l] + 1] per lane (AVX-512
 * gathers each pair as one element) */
SPH_WF_ALWAYS void wf_gather2(const float *base, const int32_t *idx, int stride, sph_wf *a, sph_wf *b)
{
    float ta[SPH_WF_LANES], tb[SPH_WF_LANES];
    for (int l = 0; l < SPH_WF_LANES; ++l) {
        ta[l] = base[stride * idx[l]];
        tb[l] = base[stride * idx[l] + 1];
    }
    *a = wf_load(ta);
    *b = wf_load(tb);
}
/* dst[2l] = a[l], dst[2l + 1] = b[l] */
SPH_WF_ALWAYS void wf_store2(float *dst, sph_wf a, sph_wf b)
{
    float ta[SPH_WF_LANES], tb[SPH_WF_LANES];
    wf_store(ta, a);
    wf_store(tb, b);
    for (int l = 0; l < SPH_WF_LANES; ++l) {
        dst[2 * l] = ta[l];
        dst[2 * l + 1] = tb[l];
    }
}
#endif

/* Lane sum as a fixed tree (lane l + lane l + w/2, halving w), so it is the
 * same on every call; a tree is 4 dependent adds deep at 16 lanes where a
 * running sum would be 15. The x86 forms below add in exactly this order. */
#if defined(SPH_SIMD_AVX512) || defined(SPH_SIMD_AVX2) || defined(SPH_SIMD_SSE2)
SPH_WF_ALWAYS float wf_hsum4_(__m128 v)
{
    v = _mm_add_ps(v, _mm_movehl_ps(v, v));                           /* l + l+2 */
    v = _mm_add_ss(v, _mm_shuffle_ps(v, v, _MM_SHUFFLE(1, 1, 1, 1))); /* 0 + 1 */
    return _mm_cvtss_f32(v);
}
#endif
SPH_WF_ALWAYS float wf_hsum(sph_wf a)
{
#if defined(SPH_SIMD_AVX512)
    const __m256 lo = _mm512_castps512_ps256(a);
    const __m256 hi = _mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(a), 1));
    const __m256 s8 = _mm256_add_ps(lo, hi);
    return wf_hsum4_(_mm_add_ps(_mm256_castps256_ps128(s8), _mm256_extractf128_ps(s8, 1)));
#elif defined(SPH_SIMD_AVX2)
    return wf_hsum4_(_mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1)));
#elif defined(SPH_SIMD_SSE2)
    return wf_hsum4_(a);
#else
    float t[SPH_WF_LANES];
    wf_store(t, a);
    for (int w = SPH_WF_LANES / 2; w >= 1; w /= 2)
        for (int l = 0; l < w; ++l) t[l] += t[l + w];
    return t[0];
#endif
}

/* out[k] = wf_hsum(v[k]) for k < count, the same bits (the same lane
 * pairs in the same order); on AVX-512 four vectors share each shuffle and
 * add of the tree (a quarter of the pressure pass's ops were its separate
 * lane sums). */
SPH_WF_ALWAYS void wf_hsum_n(const sph_wf *v, int count, float *out)
{
    int k = 0;
#if defined(SPH_SIMD_AVX512)
    for (; k + 4 <= count; k += 4) {
        /* l + l+8: [a.lo, b.lo] + [a.hi, b.hi], and c, d alike */
        const __m512 ab = _mm512_add_ps(_mm512_shuffle_f32x4(v[k], v[k + 1], _MM_SHUFFLE(1, 0, 1, 0)),
                                        _mm512_shuffle_f32x4(v[k], v[k + 1], _MM_SHUFFLE(3, 2, 3, 2)));
        const __m512 cd = _mm512_add_ps(_mm512_shuffle_f32x4(v[k + 2], v[k + 3], _MM_SHUFFLE(1, 0, 1, 0)),
                                        _mm512_shuffle_f32x4(v[k + 2], v[k + 3], _MM_SHUFFLE(3, 2, 3, 2)));
        /* l + l+4: 128-bit blocks [a0, b0, c0, d0] + [a1, b1, c1, d1] */
        __m512 q = _mm512_add_ps(_mm512_shuffle_f32x4(ab, cd, _MM_SHUFFLE(2, 0, 2, 0)),
                                 _mm512_shuffle_f32x4(ab, cd, _MM_SHUFFLE(3, 1, 3, 1)));
        q = _mm512_add_ps(q, _mm512_shuffle_ps(q, q, _MM_SHUFFLE(3, 2, 3, 2))); /* l + l+2 */
        q = _mm512_add_ps(q, _mm512_shuffle_ps(q, q, _MM_SHUFFLE(1, 1, 1, 1))); /* 0 + 1 */
        _mm_storeu_ps(out + k, _mm512_castps512_ps128(_mm512_permutexvar_ps(
                                   _mm512_setr_epi32(0, 4, 8, 12, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0), q)));
    }
#endif
    for (; k < count; ++k) out[k] = wf_hsum(v[k]);
}

#endif /* SPH_SIMD_WIDE_H */
