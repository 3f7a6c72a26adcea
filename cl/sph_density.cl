/* SPDX-License-Identifier: MIT */
/* Density by summation, fluid and boundary (Akinci et al. 2012, eq. 4):
 * rho_i = sum_j m W_ij + sum_b psi_b W_ib, then p_i from the EOS
 * (sph_eos_pressure in src/sph_formulas.h; not with SPH_DFSPH or SPH_PBF, whose p is
 * the solver's, as sph_pass_density). Also counts fluid neighbours
 * (self excluded) for the stats. Same loop order as sph_pass_density.
 * It lists the neighbours it found (up to SPH_NLIST_K fluid, SPH_BLIST_K
 * boundary per particle) so the pressure kernel need not search again; a
 * particle with more is searched again there, so the lists are a cache, not
 * a cap.
 *
 * The search tests 8 candidates at a time (float8): particles are sorted
 * by bucket, so a bucket's items are contiguous and are read with vector
 * loads (the arrays have SPH_CL_PAD items of slack past the end, see
 * src/sph_opencl_internal.h); the cell check, distances and kernel values are lane
 * for lane the scalar operations (sph_cl_kernel_w8 below is sph_kernel_w),
 * and the lanes within h are then summed and listed one by one in candidate
 * order, so rho, the counts and the lists are bitwise those of the
 * sequential loop (SPH_CL_FOR_NEIGHBORS). PoCL does not vectorise the
 * work-item loop of a kernel with inner loops, so that loop ran one
 * candidate at a time with a branch on each. Measured (sph_bench, 64k
 * particles, PoCL on 2 threads, user cycles of the kernel counted with perf
 * since the machine was loaded): dam2d 257 -> 231 Mcycles, dam3d 353 -> 253
 * Mcycles (for 21 and 7 steps).
 *
 * The fluid candidates are read from the sort's axis-by-axis copies of x and
 * the cells (xsoa, csoa: one vector load each instead of three loads and a
 * shuffle per axis), the distance is tested before the cells (a vector with
 * no candidate within h, most of them, skips the cells' loads), and the
 * lanes' bits are formed once for the test and the loop. Measured with two
 * builds in one process stepping alternately (AMD EPYC Zen 2, 2 threads, 64k
 * particles): k_density dam3d 22.1 -> 10.7-10.9 ms, dam2d 4.50 -> 3.23 ms. */

/* sph_kernel_w (src/sph_formulas.h) on 8 values of r2 < h2, the same
 * operations in the same order. */
inline float8 sph_cl_kernel_w8(const sph_kernel_coeffs *k, float8 r2)
{
#if SPH_KERNEL == SPH_K_MUELLER
    const float8 d = k->h2 - r2; /* poly6: c (h^2 - r^2)^3 */
    return k->w_c * d * d * d;
#else
    const float8 q = sqrt(r2) * k->inv_h;
#if SPH_KERNEL == SPH_K_CUBIC
    const float8 t = 1.0f - q;
    const float8 near_ = k->w_c * (6.0f * q * q * q - 6.0f * q * q + 1.0f);
    const float8 far_ = k->w_c * 2.0f * t * t * t;
    return select(far_, near_, q <= 0.5f);
#else
    const float8 t = 1.0f - q, t2 = t * t;
    return k->w_c * t2 * t2 * (4.0f * q + 1.0f);
#endif
#endif
}

#ifdef SPH_PERIODIC
inline float8 sph_cl_min_image8(int a, float8 dx)
{
    const float hp = sph_cl_per_h(a), period = sph_cl_per_l(a);
    return select(select(dx, dx + period, dx < -hp), dx - period, dx > hp);
}
#define SPH_CL_MIN_IMAGE8(a, dx) sph_cl_min_image8(a, dx)
#else
#define SPH_CL_MIN_IMAGE8(a, dx) (dx)
#endif

/* Items j0 .. j0 + 7 of an array of SPH_DIM floats (xs) or 3 ints (cells)
 * per item, split into one vector per axis. */
inline void sph_cl_load8(__global const float *xs, uint j0, float8 *qx, float8 *qy, float8 *qz)
{
#if SPH_DIM == 3
    const float8 a = vload8(0, xs + 3 * j0), b = vload8(1, xs + 3 * j0), c = vload8(2, xs + 3 * j0);
    *qx = (float8)(a.s0, a.s3, a.s6, b.s1, b.s4, b.s7, c.s2, c.s5);
    *qy = (float8)(a.s1, a.s4, a.s7, b.s2, b.s5, c.s0, c.s3, c.s6);
    *qz = (float8)(a.s2, a.s5, b.s0, b.s3, b.s6, c.s1, c.s4, c.s7);
#else
    const float16 a = vload16(0, xs + 2 * j0);
    *qx = a.even;
    *qy = a.odd;
    *qz = (float8)(0.0f);
#endif
}

/* The same from the sort's axis-by-axis copies (planes `stride` apart):
 * three loads, no shuffles. */
inline void sph_cl_load8_soa(__global const float *xs, uint stride, uint j0, float8 *qx, float8 *qy,
                             float8 *qz)
{
    *qx = vload8(0, xs + j0);
    *qy = vload8(0, xs + stride + j0);
#if SPH_DIM == 3
    *qz = vload8(0, xs + 2 * stride + j0);
#else
    *qz = (float8)(0.0f);
#endif
}

/* -1 in the lanes of items j0 + l < e whose cell (qx, qy, qz) is (x0 .. x0 +
 * span, ny, nz): one cell (span 0), or the three cells of a row read as one
 * range (x0 = cx - 1, span 2). qz is not read in 2D. */
inline int8 sph_cl_cell_test8(int8 qx, int8 qy, int8 qz, uint j0, uint e, int x0, uint span, int ny, int nz)
{
    int8 ok = (as_uint8(qx - x0) <= span) & (qy == ny) & ((int8)(0, 1, 2, 3, 4, 5, 6, 7) < (int)(e - j0));
#if SPH_DIM == 3
    ok &= qz == nz;
#else
    (void)qz;
    (void)nz;
#endif
    return ok;
}

/* sph_cl_cell_test8 on the cells of items j0 .. j0 + 7 of the sort's
 * axis-by-axis copy (planes `stride` apart). */
inline int8 sph_cl_cell_match8_soa(__global const int *cells, uint stride, uint j0, uint e, int x0, uint span,
                                   int ny, int nz)
{
    const int8 qz = SPH_DIM == 3 ? vload8(0, cells + 2 * stride + j0) : (int8)(0);
    return sph_cl_cell_test8(vload8(0, cells + j0), vload8(0, cells + stride + j0), qz, j0, e, x0, span, ny,
                             nz);
}

/* The same on an array of 3 ints per item (the walls' cells). */
inline int8 sph_cl_cell_match8(__global const int *cells, uint j0, uint e, int x0, uint span, int ny, int nz)
{
    const int8 a = vload8(0, cells + 3 * j0), b = vload8(1, cells + 3 * j0), c = vload8(2, cells + 3 * j0);
    const int8 qx = (int8)(a.s0, a.s3, a.s6, b.s1, b.s4, b.s7, c.s2, c.s5);
    const int8 qy = (int8)(a.s1, a.s4, a.s7, b.s2, b.s5, c.s0, c.s3, c.s6);
    const int8 qz = (int8)(a.s2, a.s5, b.s0, b.s3, b.s6, c.s1, c.s4, c.s7);
    return sph_cl_cell_test8(qx, qy, qz, j0, e, x0, span, ny, nz);
}

/* Bit l set where lane l of m is set (-1). Not any(): PoCL made that a
 * branch per lane. */
inline uint sph_cl_lane_bits(int8 m)
{
    const int8 b = m & (int8)(1, 2, 4, 8, 16, 32, 64, 128);
    const int4 b4 = b.lo | b.hi;
    const int2 b2 = b4.lo | b4.hi;
    return (uint)(b2.s0 | b2.s1);
}

/* 1 when cell (cx, cy, cz) is inside its hash tile and away from a periodic
 * seam: its 3^dim neighbours then have distinct buckets and each row
 * x-1, x, x+1 is three consecutive ones (sph_cell_hash), so a row's items
 * are one contiguous range, in the order the cell-by-cell search visits
 * them (as row_ranges in src/sph_neighbors.c). */
inline int sph_cl_tile_interior(uint mask, int cx, int cy, int cz)
{
    const uint sh = sph_hash_shift(mask, SPH_DIM), top = (1u << sh) - 2u;
    int ok = (((uint)cx & (top + 1u)) - 1u < top) & (((uint)cy & (top + 1u)) - 1u < top);
    ok &= (SPH_CL_WRAP_CELL(0, cx - 1) == cx - 1) & (SPH_CL_WRAP_CELL(0, cx + 1) == cx + 1);
    ok &= (SPH_CL_WRAP_CELL(1, cy - 1) == cy - 1) & (SPH_CL_WRAP_CELL(1, cy + 1) == cy + 1);
#if SPH_DIM == 3
    ok &= (((uint)cz & (top + 1u)) - 1u < top);
    ok &= (SPH_CL_WRAP_CELL(2, cz - 1) == cz - 1) & (SPH_CL_WRAP_CELL(2, cz + 1) == cz + 1);
#endif
    return ok;
}

/* Items j0 .. e of one bucket or row, 8 at a time, lanes kept where MATCH8
 * (an int8 of j0) holds and r < h: sum += weight * W(r2), the weight
 * WEIGHT8(j0) (a float8), and the item listed in list[K i + c] for c < K,
 * count counting them. The lanes within h are taken one by one, lowest
 * first: a chain over every lane cost more than the scalar loop (one add
 * after another, 4 cycles each). */
#define SPH_CL_SCAN8_(first, e_, MATCH8, LOAD8, WEIGHT8, list, K, sum, count)                                \
    for (uint j0 = (first); j0 < (e_); j0 += 8u) {                                                           \
        float8 qx_, qy_, qz_;                                                                                \
        LOAD8;                                                                                               \
        const float8 dx_ = SPH_CL_MIN_IMAGE8(0, px - qx_);                                                   \
        const float8 dy_ = SPH_CL_MIN_IMAGE8(1, py - qy_);                                                   \
        float8 r2_ = dx_ * dx_;                                                                              \
        r2_ += dy_ * dy_;                                                                                    \
        if (SPH_DIM == 3) {                                                                                  \
            const float8 dz_ = SPH_CL_MIN_IMAGE8(2, pz - qz_);                                               \
            r2_ += dz_ * dz_;                                                                                \
        }                                                                                                    \
        const int8 near_ = (r2_ >= h2) == 0; /* as the scalar test: NaN stays in */                          \
        if (!sph_cl_lane_bits(near_)) continue;                                                              \
        const int8 ok_ = near_ & (MATCH8);                                                                   \
        uint bits_ = sph_cl_lane_bits(ok_);                                                                  \
        if (!bits_) continue;                                                                                \
        const float8 w_ = WEIGHT8(j0) * sph_cl_kernel_w8(&k, r2_);                                           \
        float wl_[8];                                                                                        \
        vstore8(w_, 0, wl_);                                                                                 \
        while (bits_) {                                                                                      \
            const uint l_ = 31u - clz(bits_ & (0u - bits_));                                                 \
            bits_ &= bits_ - 1u;                                                                             \
            sum += wl_[l_];                                                                                  \
            if (count < (uint)(K)) (list)[(K)*i + count] = j0 + l_;                                          \
            ++count;                                                                                         \
        }                                                                                                    \
    }

/* Every item within h of (px, py, pz) in the 3^dim cells around it, in the
 * order of SPH_CL_FOR_NEIGHBORS (the same separable hash), so rho, the
 * counts and the lists are bitwise those of the sequential loop: a row of
 * cells at a time inside a hash tile (3 ranges in 2D, 9 in 3D, instead of
 * 9 or 27 buckets), bucket by bucket elsewhere. */
#define SPH_CL_SEARCH8(start, MATCH8, LOAD8, mask, WEIGHT8, list, K, sum, count)                             \
    if (sph_cl_tile_interior(mask, cx, cy, cz)) {                                                            \
        for (int oz_ = -SPH_CL_ZR; oz_ <= SPH_CL_ZR; ++oz_)                                                  \
            for (int oy_ = -1; oy_ <= 1; ++oy_) {                                                            \
                const int ny_ = cy + oy_, nz_ = cz + oz_;                                                    \
                const uint b_ = sph_cell_hash(cx - 1, ny_, nz_, mask, SPH_DIM);                              \
                const uint e_ = (start)[b_ + 3];                                                             \
                SPH_CL_SCAN8_((start)[b_], e_, MATCH8(j0, e_, cx - 1, 2u, ny_, nz_), LOAD8(j0), WEIGHT8,     \
                              list, K, sum, count)                                                           \
            }                                                                                                \
    } else                                                                                                   \
        SPH_CL_FOR_CELLS(mask, cx, cy, cz, {                                                                 \
            const uint e_ = (start)[b_ + 1];                                                                 \
            SPH_CL_SCAN8_((start)[b_], e_, MATCH8(j0, e_, nx_, 0u, ny_, nz_), LOAD8(j0), WEIGHT8, list, K,   \
                          sum, count)                                                                        \
        })
/* The candidates' loads and cell tests: the fluid's from the sort's
 * axis-by-axis copies, the walls' from their interleaved arrays. */
#define SPH_CL_FLUID_MATCH8_(j0, e, x0, span, ny, nz)                                                        \
    sph_cl_cell_match8_soa(csoa, stride, j0, e, x0, span, ny, nz)
#define SPH_CL_FLUID_LOAD8_(j0) sph_cl_load8_soa(xsoa, stride, j0, &qx_, &qy_, &qz_)
#define SPH_CL_WALL_MATCH8_(j0, e, x0, span, ny, nz) sph_cl_cell_match8(bcell, j0, e, x0, span, ny, nz)
#define SPH_CL_WALL_LOAD8_(j0) sph_cl_load8(bx, j0, &qx_, &qy_, &qz_)
#define SPH_CL_FLUID_W8_(j0) m
#define SPH_CL_WALL_W8_(j0) vload8(0, bpsi + (j0))

__kernel void density(__global const float *x, uint n, __constant const float *prm,
                      __global const uint *start, uint mask, __global const float *bx,
                      __global const uint *bstart, __global const int *bcell, uint bmask,
                      __global const float *bpsi, __global float *rho_out, __global float *p_out,
                      __global uint *nbr_out, __global uint *bnbr_out, __global uint *nlist,
                      __global uint *blist, __global float *pterm_out, __global float *mr_out,
                      __global const float *xsoa, __global const int *csoa, uint stride,
                      __global uint *capped_out)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], m = prm[P_MASS], inv_cell = prm[P_INV_CELL];
    float xi[3];
    sph_cl_load(x, i, xi);
    const float px = xi[0], py = xi[1], pz = xi[2];
    const int cx = SPH_CL_CELL(0, px, inv_cell), cy = SPH_CL_CELL(1, py, inv_cell);
    const int cz = SPH_DIM == 3 ? SPH_CL_CELL(2, pz, inv_cell) : 0;
    float rho = 0.0f;
    uint nbrs = 0, bnbrs = 0;
    /* a bucket around over the neighbour cap (SPH_CELL_CAP, the host's
     * sph_cell_cap): the sequential search with the cap instead, in the
     * same order, and i's own term if the cap left i out (sph_density_one) */
    int over = 0;
    uint capped = 0u;
    SPH_CL_FOR_CELLS(mask, cx, cy, cz, { over |= (start)[b_ + 1] - (start)[b_] > SPH_CELL_CAP; });
    if (!over) {
        SPH_CL_SEARCH8(start, SPH_CL_FLUID_MATCH8_, SPH_CL_FLUID_LOAD8_, mask, SPH_CL_FLUID_W8_, nlist,
                       SPH_NLIST_K, rho, nbrs);
    } else {
        int self = 0;
        SPH_CL_FOR_CELLS(mask, cx, cy, cz, {
            const uint e_ = start[b_ + 1];
            uint left_ = SPH_CELL_CAP;
            for (uint j = start[b_]; j < e_; ++j) {
                if (csoa[j] != nx_ || csoa[stride + j] != ny_ ||
                    (SPH_DIM == 3 && csoa[2 * stride + j] != nz_))
                    continue;
                if (left_-- == 0u) {
                    capped = 1u;
                    break;
                }
                SPH_CL_PAIR_(x, xi, j)
                if (r2 >= h2) continue;
                rho += m * sph_kernel_w(&k, r2);
                if (nbrs < (uint)SPH_NLIST_K) nlist[SPH_NLIST_K * i + nbrs] = j;
                ++nbrs;
                self |= j == i;
            }
        });
        if (!self) rho += m * sph_kernel_w(&k, 0.0f);
        if (capped && !self) capped = 2u;
    }
    capped_out[i] = capped;
    SPH_CL_SEARCH8(bstart, SPH_CL_WALL_MATCH8_, SPH_CL_WALL_LOAD8_, bmask, SPH_CL_WALL_W8_, blist,
                   SPH_BLIST_K, rho, bnbrs);
    bnbr_out[i] = bnbrs;
    rho_out[i] = rho;
#if !defined(SPH_DFSPH) && !defined(SPH_PBF)
    const float p = sph_eos_pressure(SPH_EOS, rho, prm[P_RHO0], prm[P_STIFF], SPH_PBACK, SPH_CLAMP);
    p_out[i] = p;
    /* the pressure kernel's per-neighbour factors, once per particle instead
     * of a division per pair (the same expressions, so the same bits) */
    pterm_out[i] = p / (rho * rho);
    mr_out[i] = m / rho;
#else
    (void)p_out; /* DFSPH and PBF: p is the solver's, kept between substeps (the warm start) */
    (void)pterm_out;
    (void)mr_out;
#endif
    nbr_out[i] = nbrs - 1;
}
