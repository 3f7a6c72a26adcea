/* SPDX-License-Identifier: MIT */
/* Shared by every kernel: the world's constants and the neighbour loop.
 * src/sph_formulas.h is prepended to the program, so the kernels evaluate the
 * very formulas the scalar path does. Build options (-D) fix the dimension
 * SPH_DIM, the kernel family SPH_KERNEL, the EOS SPH_EOS, the pressure clamp
 * SPH_CLAMP and each enabled effect (SPH_VISCOSITY, SPH_SURFACE_TENSION,
 * SPH_ADHESION: code for a disabled one is not in the program); constants that vary per
 * world (h, mass, ...) come in the params buffer, computed once on the host so
 * both paths use bitwise the same coefficients. */

/* No fused multiply-add: the host builds with -ffp-contract=off too, so the
 * two paths round alike. */
#pragma OPENCL FP_CONTRACT OFF

/* Layout of the params buffer (sph_cl_upload_params in src/sph_opencl_sync.c fills it). */
#define P_H 0
#define P_H2 1
#define P_INV_H 2
#define P_W_C 3
#define P_GRAD_C 4
#define P_VISC_C 5
#define P_EPS_R 6
#define P_MASS 7
#ifndef SPH_PBACK /* def.background_pressure, a -D option when non-zero */
#define SPH_PBACK 0.0f
#endif
#define P_RHO0 8
#define P_STIFF 9
#define P_MU 10
#define P_GRAVITY 11 /* 3 floats */
#define P_INV_CELL 14
#define P_DMIN 15    /* 3 floats */
#define P_DMAX 18    /* 3 floats */
#define P_DX 21      /* particle spacing */
#define P_CONTACT 22 /* wall contact stiffness */
#define P_VMAX 23    /* speed guard */
#define P_GAMMA 24   /* surface tension coefficient (def.surface_tension) */
#define P_BETA 25    /* adhesion coefficient (def.adhesion) */
#define P_COUNT 26

/* Fully unrolls a loop over the SPH_DIM axes. PoCL 3.1 (LLVM 15) kept
 * these 2- and 3-trip loops as loops with dx[], acc[] and the like in
 * memory; the pressure kernel then read dx back as one 8-byte load after two
 * 4-byte stores, a store-forwarding stall that perf put at 40 % of its time.
 * Unrolled, the same operations in the same order run from registers
 * (results bitwise the same). Measured with sph_bench at 64k particles, 2
 * threads, the machine loaded (medians of 2): dam2d k_pressure 8.6 -> 4.9 ms,
 * k_density 13.9 -> 12.7 ms; dam3d k_density 80 -> 52 ms, k_pressure 18.6
 * -> 16.6 ms. */
#define SPH_CL_UNROLL _Pragma("unroll")

#define SPH_CELL_LIMIT 1073741824.0f /* as src/sph_grid.c: cell +- 1 stays inside int */

inline sph_kernel_coeffs sph_cl_coeffs(__constant const float *prm)
{
    sph_kernel_coeffs k;
    k.kind = SPH_KERNEL;
    k.dim = SPH_DIM;
    k.h = prm[P_H];
    k.h2 = prm[P_H2];
    k.inv_h = prm[P_INV_H];
    k.w_c = prm[P_W_C];
    k.grad_c = prm[P_GRAD_C];
    k.visc_c = prm[P_VISC_C];
    k.eps_r = prm[P_EPS_R];
    return k;
}

/* sph_grid_cell_of: floor, clamped so NaN and huge values land somewhere valid. */
inline int sph_cl_cell_coord(float v, float inv_cell)
{
    float c = floor(v * inv_cell);
    if (!(c > -SPH_CELL_LIMIT)) c = -SPH_CELL_LIMIT;
    if (c > SPH_CELL_LIMIT) c = SPH_CELL_LIMIT;
    return (int)c;
}

/* Periodic axes (def.periodic; src/sph_grid.c): -DSPH_PERIODIC=1 and, per
 * axis a, SPH_PER_Na cells (0: not periodic), origin SPH_PER_Oa (domain_min),
 * period SPH_PER_La and half period SPH_PER_Ha (FLT_MAX when not periodic),
 * written as exact hex floats by the host. Without SPH_PERIODIC none of this
 * is in the program. */
#ifdef SPH_PERIODIC
inline int sph_cl_per_n(int a) { return a == 0 ? SPH_PER_N0 : (a == 1 ? SPH_PER_N1 : SPH_PER_N2); }
inline float sph_cl_per_o(int a) { return a == 0 ? SPH_PER_O0 : (a == 1 ? SPH_PER_O1 : SPH_PER_O2); }
inline float sph_cl_per_l(int a) { return a == 0 ? SPH_PER_L0 : (a == 1 ? SPH_PER_L1 : SPH_PER_L2); }
inline float sph_cl_per_h(int a) { return a == 0 ? SPH_PER_H0 : (a == 1 ? SPH_PER_H1 : SPH_PER_H2); }

/* A coordinate wrapped into [origin, origin + L) on a periodic axis. */
inline float sph_cl_wrap_coord(int a, float v)
{
    if (sph_cl_per_n(a) == 0) return v;
    return sph_cl_per_o(a) + sph_wrap_offset(v - sph_cl_per_o(a), sph_cl_per_l(a));
}

/* sph_grid_cell_of along axis a, periodic or not. */
inline int sph_cl_cell_axis(int a, float v, float inv_cell)
{
    const int n = sph_cl_per_n(a);
    if (n == 0) return sph_cl_cell_coord(v, inv_cell);
    float c = floor(sph_wrap_offset(v - sph_cl_per_o(a), sph_cl_per_l(a)) * inv_cell);
    if (!(c >= 0.0f)) c = 0.0f;
    if (c > (float)(n - 1)) c = (float)(n - 1);
    return (int)c;
}

/* sph_grid_wrap_cell: a stencil cell one outside 0 .. n-1 comes back in. */
inline int sph_cl_wrap_cell(int a, int c)
{
    const int n = sph_cl_per_n(a);
    if (n == 0) return c;
    return c < 0 ? c + n : (c >= n ? c - n : c);
}

/* sph_min_image (src/sph_formulas.h) with axis a's period: the nearest image. */
inline float sph_cl_min_image(int a, float dx) { return sph_min_image(dx, sph_cl_per_l(a), sph_cl_per_h(a)); }
#define SPH_CL_CELL(a, v, inv_cell) sph_cl_cell_axis(a, v, inv_cell)
#define SPH_CL_WRAP_CELL(a, c) sph_cl_wrap_cell(a, c)
#define SPH_CL_MIN_IMAGE(a, dx) sph_cl_min_image(a, dx)
#else
#define SPH_CL_CELL(a, v, inv_cell) sph_cl_cell_coord(v, inv_cell)
#define SPH_CL_WRAP_CELL(a, c) (c)
#define SPH_CL_MIN_IMAGE(a, dx) (dx)
#endif

inline void sph_cl_load(__global const float *x, uint i, float p[3])
{
    p[0] = x[SPH_DIM * i];
    p[1] = x[SPH_DIM * i + 1];
    p[2] = SPH_DIM == 3 ? x[SPH_DIM * i + 2] : 0.0f;
}

#if SPH_DIM == 3
#define SPH_CL_ZR 1
#else
#define SPH_CL_ZR 0
#endif
/* The buckets of the 3^dim cells around cell (cx, cy, cz), z outermost,
 * x innermost: BODY (the variadic part, so it may hold commas) sees b_, the
 * bucket, and (nx_, ny_, nz_), the cell, wrapped on a periodic axis. The
 * buckets come from the hash's per-axis parts (sph_hash_local_part,
 * sph_hash_tile_part; 3 per axis instead of a full sph_cell_hash per cell,
 * as around() in src/sph_neighbors.c), the same values. Shared by
 * SPH_CL_FOR_NEIGHBORS and the density kernel's 8-wide search. */
#define SPH_CL_FOR_CELLS(mask, cx, cy, cz, ...)                                                              \
    do {                                                                                                     \
        const uint sh_ = sph_hash_shift(mask, SPH_DIM);                                                      \
        const int xm_ = SPH_CL_WRAP_CELL(0, (cx)-1), xp_ = SPH_CL_WRAP_CELL(0, (cx) + 1);                    \
        const uint mxm_ = sph_hash_local_part(xm_, sh_, 0), txm_ = sph_hash_tile_part(xm_, sh_, 0);          \
        const uint mx0_ = sph_hash_local_part((cx), sh_, 0), tx0_ = sph_hash_tile_part((cx), sh_, 0);        \
        const uint mxp_ = sph_hash_local_part(xp_, sh_, 0), txp_ = sph_hash_tile_part(xp_, sh_, 0);          \
        for (int oz_ = -SPH_CL_ZR; oz_ <= SPH_CL_ZR; ++oz_) {                                                \
            const int nz_ = SPH_CL_WRAP_CELL(2, (cz) + oz_);                                                 \
            const uint mz_ = sph_hash_local_part(nz_, sh_, 2), tz_ = sph_hash_tile_part(nz_, sh_, 2);        \
            for (int oy_ = -1; oy_ <= 1; ++oy_) {                                                            \
                const int ny_ = SPH_CL_WRAP_CELL(1, (cy) + oy_);                                             \
                const uint myz_ = sph_hash_local_part(ny_, sh_, 1) | mz_;                                    \
                const uint tyz_ = sph_hash_tile_part(ny_, sh_, 1) ^ tz_;                                     \
                for (int ox_ = -1; ox_ <= 1; ++ox_) {                                                        \
                    const int nx_ = ox_ < 0 ? xm_ : (ox_ > 0 ? xp_ : (cx));                                  \
                    const uint mx_ = ox_ < 0 ? mxm_ : (ox_ > 0 ? mxp_ : mx0_);                               \
                    const uint tx_ = ox_ < 0 ? txm_ : (ox_ > 0 ? txp_ : tx0_);                               \
                    const uint b_ = ((mx_ | myz_) ^ (tx_ ^ tyz_)) & (mask); /* = sph_cell_hash */            \
                    __VA_ARGS__                                                                              \
                }                                                                                            \
            }                                                                                                \
        }                                                                                                    \
    } while (0)
/* Declares dx[3] = p - x_j (the nearest image with SPH_PERIODIC) and r2 =
 * |dx|^2, in the order of the host's loops: shared by the two visits below. */
#define SPH_CL_PAIR_(xs, p, j)                                                                               \
    float dx[3] = {0.0f, 0.0f, 0.0f};                                                                        \
    float r2 = 0.0f;                                                                                         \
    SPH_CL_UNROLL for (int d_ = 0; d_ < SPH_DIM; ++d_)                                                       \
    {                                                                                                        \
        dx[d_] = SPH_CL_MIN_IMAGE(d_, (p)[d_] - (xs)[SPH_DIM * (j) + d_]);                                   \
        r2 += dx[d_] * dx[d_];                                                                               \
    }
/* Visits every item j (sorted index) within sqrt(r2max) of p, as
 * SPH_FOR_NEIGHBORS in src/sph_internal.h: the 3^dim cells around p's cell,
 * through the hash table `start` (size mask + 1, plus one end entry), keeping
 * only items whose true cell coordinates (`cells`, 3 ints each) match, so hash
 * collisions cost time, never correctness (in 2D every z is 0, so only x
 * and y are compared), and of each cell only its first `cap` items. BODY
 * sees j, dx[3] and r2. With SPH_PERIODIC the cells wrap and dx is the
 * nearest image, as on the host. */
#define SPH_CL_FOR_CAPPED_(start, cells, xs, mask, inv_cell, p, r2max, cap, BODY)                            \
    do {                                                                                                     \
        const int cx_ = SPH_CL_CELL(0, (p)[0], inv_cell);                                                    \
        const int cy_ = SPH_CL_CELL(1, (p)[1], inv_cell);                                                    \
        const int cz_ = SPH_DIM == 3 ? SPH_CL_CELL(2, (p)[2], inv_cell) : 0;                                 \
        SPH_CL_FOR_CELLS(mask, cx_, cy_, cz_, {                                                              \
            const uint e_ = (start)[b_ + 1];                                                                 \
            uint left_ = (cap);                                                                              \
            for (uint j = (start)[b_]; j < e_; ++j) {                                                        \
                if ((cells)[3 * j] != nx_ || (cells)[3 * j + 1] != ny_ ||                                    \
                    (SPH_DIM == 3 && (cells)[3 * j + 2] != nz_))                                             \
                    continue;                                                                                \
                if (left_-- == 0u) break;                                                                    \
                SPH_CL_PAIR_(xs, p, j)                                                                       \
                if (r2 >= (r2max)) continue;                                                                 \
                BODY                                                                                         \
            }                                                                                                \
        });                                                                                                  \
    } while (0)
/* The fluid's neighbours, capped at SPH_CELL_CAP a cell as the host's
 * fluid grid (sph_cell_cap in src/sph_internal.h: particles piled into one
 * cell cost a bounded multiple of a normal substep, not a quadratic one). */
#define SPH_CL_FOR_NEIGHBORS(start, cells, xs, mask, inv_cell, p, r2max, BODY)                               \
    SPH_CL_FOR_CAPPED_(start, cells, xs, mask, inv_cell, p, r2max, SPH_CELL_CAP, BODY)
/* The boundary samples: every one (the host's walls' grid has no cap); also
 * the debug kernel's full fluid search (cl/sph_debug.cl). */
#define SPH_CL_FOR_SAMPLES(start, cells, xs, mask, inv_cell, p, r2max, BODY)                                 \
    SPH_CL_FOR_CAPPED_(start, cells, xs, mask, inv_cell, p, r2max, 0xFFFFFFFFu, BODY)

/* Visits the items a density pass listed for particle i: list[i * K + c]
 * for c < count, the same items in the same order SPH_CL_FOR_NEIGHBORS
 * found, so sums come out bitwise the same. Used when count <= K (the list
 * did not overflow); BODY sees j, dx[3] and r2 as there. */
#define SPH_CL_FOR_LISTED(list, K, count, xs, p, BODY)                                                       \
    do {                                                                                                     \
        for (uint c_ = 0; c_ < (count); ++c_) {                                                              \
            const uint j = (list)[(K)*i + c_];                                                               \
            SPH_CL_PAIR_(xs, p, j)                                                                           \
            BODY                                                                                             \
        }                                                                                                    \
    } while (0)

/* ---- listed neighbours 8 lanes at a time (pressure, surface tension) ---- */

/* sph_kernel_grad_factor (src/sph_formulas.h) on 8 distances, lane for lane
 * the same operations in the same order, its branches as selects. */
inline float8 sph_cl_grad_factor8(const sph_kernel_coeffs *k, float8 r)
{
#if SPH_KERNEL == SPH_K_MUELLER
    const float8 d = k->h - r;
    const float8 g = select(k->grad_c * d * d / r, (float8)(0.0f), r <= k->eps_r);
#else
    const float8 q = r * k->inv_h, t = 1.0f - q;
    const float s = k->grad_c * k->inv_h * k->inv_h;
#if SPH_KERNEL == SPH_K_CUBIC
    const float8 g = select(s * (-6.0f * t * t / q), s * (18.0f * q - 12.0f), q <= 0.5f);
#else
    const float8 g = s * (-20.0f * t * t * t);
#endif
#endif
    return select(g, (float8)(0.0f), r >= k->h);
}

/* a[stride * j + off] for the 8 indices of jl. */
inline float8 sph_cl_gather8(__global const float *a, uint stride, uint off, const uint jl[8])
{
    return (float8)(a[stride * jl[0] + off], a[stride * jl[1] + off], a[stride * jl[2] + off],
                    a[stride * jl[3] + off], a[stride * jl[4] + off], a[stride * jl[5] + off],
                    a[stride * jl[6] + off], a[stride * jl[7] + off]);
}

/* The entries [0, count) of a particle's list (count <= K), 8 lanes at a
 * time: BODY (the variadic part, so it may hold commas) sees jl[8] (the
 * entries; lanes past the end repeat the first) and c0, and stores each of
 * its NT terms as a float8 at T[t] + c0; the terms are then added to the
 * sums ACC[t] one after another in list order, so each sum is bitwise that
 * of the loop over one neighbour at a time (SPH_CL_FOR_LISTED) when the
 * lanes compute the same operations. Groups of SPH_CL_PGROUP entries: two
 * blocks of 8 are computed before their terms are added, so the second
 * block's loads and square roots overlap the first's (adding after each
 * block, pressure took 4-5 % longer). */
#define SPH_CL_PGROUP 16u
#define SPH_CL_LISTED8(list, count, NT, ACC, ...)                                                            \
    for (uint g0_ = 0; g0_ < (count); g0_ += SPH_CL_PGROUP) {                                                \
        const uint gn_ = min((count)-g0_, SPH_CL_PGROUP);                                                    \
        float T[NT][SPH_CL_PGROUP];                                                                          \
        for (uint c0 = 0; c0 < gn_; c0 += 8u) {                                                              \
            const uint cnt_ = min(gn_ - c0, 8u);                                                             \
            uint jl[8];                                                                                      \
            SPH_CL_UNROLL for (uint l_ = 0; l_ < 8u; ++l_) jl[l_] =                                          \
                l_ < cnt_ ? (list)[g0_ + c0 + l_] : jl[0];                                                   \
            __VA_ARGS__                                                                                      \
        }                                                                                                    \
        for (uint c_ = 0; c_ < gn_; ++c_)                                                                    \
            SPH_CL_UNROLL for (int t_ = 0; t_ < (NT); ++t_)(ACC)[t_] += T[t_][c_];                           \
    }
/* x_i - x_j of the 8 listed entries (the nearest images with SPH_PERIODIC)
 * and r2, in the order of SPH_CL_PAIR_; dz is 0 in 2D. */
#if SPH_DIM == 3
#define SPH_CL_DX8(x, xi, jl)                                                                                \
    const float8 dx = SPH_CL_MIN_IMAGE8(0, (xi)[0] - sph_cl_gather8(x, 3u, 0u, jl));                         \
    const float8 dy = SPH_CL_MIN_IMAGE8(1, (xi)[1] - sph_cl_gather8(x, 3u, 1u, jl));                         \
    const float8 dz = SPH_CL_MIN_IMAGE8(2, (xi)[2] - sph_cl_gather8(x, 3u, 2u, jl));                         \
    float8 r2 = dx * dx;                                                                                     \
    r2 += dy * dy;                                                                                           \
    r2 += dz * dz;
#else
#define SPH_CL_DX8(x, xi, jl)                                                                                \
    const float8 dx = SPH_CL_MIN_IMAGE8(0, (xi)[0] - sph_cl_gather8(x, 2u, 0u, jl));                         \
    const float8 dy = SPH_CL_MIN_IMAGE8(1, (xi)[1] - sph_cl_gather8(x, 2u, 1u, jl));                         \
    const float8 dz = (float8)(0.0f);                                                                        \
    float8 r2 = dx * dx;                                                                                     \
    r2 += dy * dy;
#endif

/* ---- the integrate kernels' shared ends (cl/sph_integrate.cl, cl/sph_dfsph.cl) ---- */

/* As sph_integrate_particle: v += a dt with the speed guard (speeds over
 * vmax scaled down to it, counted in *clamped), then x += v dt; returns the
 * squared length of the step. */
inline float sph_cl_advance(__global const float *x, __global const float *v, __global const float *a, uint i,
                            float dt, float vmax, __global uint *clamped, float xi[3], float vi[3])
{
    float v2 = 0.0f, step2 = 0.0f;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        vi[d] = v[SPH_DIM * i + d] + a[SPH_DIM * i + d] * dt;
        v2 += vi[d] * vi[d];
    }
    if (v2 > vmax * vmax) {
        const float s = vmax / sqrt(v2);
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) vi[d] *= s;
        atomic_inc(clamped);
    }
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        const float step = vi[d] * dt;
        xi[d] = x[SPH_DIM * i + d] + step;
        step2 += step * step;
    }
    return step2;
}

/* The wall collision with one sample at dx = x_i - x_b, r = |dx| > 0
 * (collide_sample in src/sph_passes_scalar.c, op for op): pushes xi out to
 * rc along dx and removes the velocity into the sample, relative to the
 * sample's own vb; a static sample (fixed) adds its push to wall (see
 * sph_cl_wall_stop). Returns vn: below 0, the particle was moving into the
 * sample and lost vn / r^2 dx. */
inline float sph_cl_collide(float xi[3], float vi[3], const float dx[3], float r, float r2, float rc,
                            __global const float *vb, float wall[3], int fixed)
{
    const float push = (rc - r) / r;
    float vn = 0.0f;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        xi[d] += push * dx[d];
        vn += (vi[d] - vb[d]) * dx[d];
        if (fixed) wall[d] += push * dx[d];
    }
    if (vn < 0.0f) SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) vi[d] -= vn / r2 * dx[d];
    return vn;
}

/* After the collisions with the static samples in reach, whose pushes sum
 * to wall: removes what is left of the velocity into the wall along that
 * sum (wall_stop in src/sph_passes_scalar.c, op for op; its comment has
 * why: the middle of a 3D face between 2 x 2 samples). */
inline void sph_cl_wall_stop(float vi[3], const float wall[3])
{
    float n2 = 0.0f, vn = 0.0f;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        n2 += wall[d] * wall[d];
        vn += vi[d] * wall[d];
    }
    if (n2 > 0.0f && vn < 0.0f) SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) vi[d] -= vn / n2 * wall[d];
}

/* Stores the particle's new x and v; 1 if it is still in the domain. */
inline uint sph_cl_store_inside(__global float *x, __global float *v, uint i, __constant const float *prm,
                                const float xi[3], const float vi[3])
{
    uint inside = 1u;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        v[SPH_DIM * i + d] = vi[d];
        x[SPH_DIM * i + d] = xi[d];
        inside &= ((xi[d] >= prm[P_DMIN + d]) && (xi[d] <= prm[P_DMAX + d])) ? 1u : 0u;
    }
    return inside;
}
