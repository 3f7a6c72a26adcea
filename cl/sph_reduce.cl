/* SPDX-License-Identifier: MIT */
/* The reductions the adaptive time step and the stats need, in one launch of
 * G work-groups of L items each (L a power of two): a grid-stride loop, then a
 * tree in local memory; each group writes 4 words to out[4 g ...] and the host
 * finishes over the G groups. Non-negative floats travel as their bits. */

#define SPH_REDUCE_WORDS 5u /* words per group in out (REDUCE_WORDS in src/sph_opencl_internal.h) */

/* lmax: 3 maxima per item, lsum: one float sum, lcnt: one uint sum. */
#define SPH_REDUCE_TREE(L_)                                                                                  \
    do {                                                                                                     \
        for (uint s_ = (L_) / 2; s_ > 0; s_ >>= 1) {                                                         \
            barrier(CLK_LOCAL_MEM_FENCE);                                                                    \
            if (lid < s_) {                                                                                  \
                for (int c_ = 0; c_ < 3; ++c_)                                                               \
                    lmax[3 * lid + c_] = fmax(lmax[3 * lid + c_], lmax[3 * (lid + s_) + c_]);                \
                lsum[lid] += lsum[lid + s_];                                                                 \
                lcnt[lid] += lcnt[lid + s_];                                                                 \
            }                                                                                                \
        }                                                                                                    \
        barrier(CLK_LOCAL_MEM_FENCE);                                                                        \
    } while (0)

/* Before integration: max (rho - rho0)/rho0 (compression only, as the scalar
 * pass), max |a|^2 and max |v|^2 for the limits, the neighbour count and
 * the particles the neighbour cap bit (capped[i], the density kernel's: 2
 * where it left i out of its own cell, whose nbr is then one short). The
 * count is summed as a float, exact below 2^24 a group. */
__kernel void reduce_pre(__global const float *rho, __global const uint *nbr, __global const uint *capped,
                         __global const float *a, __global const float *v, uint n,
                         __constant const float *prm, __local float *lmax, __local float *lsum,
                         __local uint *lcnt, __global uint *out)
{
    const uint lid = get_local_id(0), L = get_local_size(0);
    const float rho0 = prm[P_RHO0];
    float err = 0.0f, a2max = 0.0f, v2max = 0.0f;
    uint pairs = 0;
    float ncap = 0.0f;
    for (uint i = get_global_id(0); i < n; i += get_global_size(0)) {
        const float e = (rho[i] - rho0) / rho0;
        if (e > err) err = e;
        float a2 = 0.0f, v2 = 0.0f;
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
        {
            a2 += a[SPH_DIM * i + d] * a[SPH_DIM * i + d];
            v2 += v[SPH_DIM * i + d] * v[SPH_DIM * i + d];
        }
        if (a2 > a2max) a2max = a2;
        if (v2 > v2max) v2max = v2;
        pairs += nbr[i] + (capped[i] == 2u);
        ncap += capped[i] != 0u ? 1.0f : 0.0f;
    }
    lmax[3 * lid] = err;
    lmax[3 * lid + 1] = a2max;
    lmax[3 * lid + 2] = v2max;
    lsum[lid] = ncap;
    lcnt[lid] = pairs;
    SPH_REDUCE_TREE(L);
    if (lid == 0) {
        const uint g = get_group_id(0);
        out[SPH_REDUCE_WORDS * g] = as_uint(lmax[0]);
        out[SPH_REDUCE_WORDS * g + 1] = as_uint(lmax[1]);
        out[SPH_REDUCE_WORDS * g + 2] = as_uint(lmax[2]);
        out[SPH_REDUCE_WORDS * g + 3] = lcnt[0];
        out[SPH_REDUCE_WORDS * g + 4] = (uint)lsum[0];
    }
}

/* After integration: max |v|^2 and sum |v|^2 over the particles that stay
 * (max speed and kinetic energy after the step), how many stay, and whether
 * any position or velocity became NaN/Inf (then the step rolls back). */
__kernel void reduce_post(__global const float *x, __global const float *v, __global const uint *keep, uint n,
                          __local float *lmax, __local float *lsum, __local uint *lcnt, __global uint *out)
{
    const uint lid = get_local_id(0), L = get_local_size(0);
    float v2max = 0.0f, v2sum = 0.0f, bad = 0.0f;
    uint kept = 0;
    for (uint i = get_global_id(0); i < n; i += get_global_size(0)) {
        float v2 = 0.0f;
        int finite = 1;
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
        {
            v2 += v[SPH_DIM * i + d] * v[SPH_DIM * i + d];
            finite &= isfinite(x[SPH_DIM * i + d]) ? 1 : 0;
        }
        finite &= isfinite(v2) ? 1 : 0;
        if (!finite) bad = 1.0f;
        if (keep[i] && finite) {
            if (v2 > v2max) v2max = v2;
            v2sum += v2;
            ++kept;
        }
    }
    lmax[3 * lid] = v2max;
    lmax[3 * lid + 1] = bad;
    lmax[3 * lid + 2] = 0.0f;
    lsum[lid] = v2sum;
    lcnt[lid] = kept;
    SPH_REDUCE_TREE(L);
    if (lid == 0) {
        const uint g = get_group_id(0);
        out[SPH_REDUCE_WORDS * g] = as_uint(lmax[0]);
        out[SPH_REDUCE_WORDS * g + 1] = as_uint(lsum[0]);
        out[SPH_REDUCE_WORDS * g + 2] = lcnt[0];
        out[SPH_REDUCE_WORDS * g + 3] = lmax[1] > 0.0f ? 1u : 0u;
        out[SPH_REDUCE_WORDS * g + 4] = 0u;
    }
}
