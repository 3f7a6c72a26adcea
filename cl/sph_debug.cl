/* SPDX-License-Identifier: MIT */
/* For tests only: the neighbour set of each particle as a count and an
 * order-independent checksum of the neighbours' ids, so tests/test_opencl.c
 * can compare the device's sort and neighbour search with brute force. */

inline uint sph_cl_mix(uint v)
{
    v ^= v >> 16;
    v *= 0x7feb352du;
    v ^= v >> 15;
    v *= 0x846ca68bu;
    v ^= v >> 16;
    return v;
}

__kernel void debug_neighbors(__global const float *x, uint n, __constant const float *prm,
                              __global const uint *start, __global const int *cell, uint mask,
                              __global const uint *id, __global uint *out_count, __global uint *out_sum)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    float xi[3];
    sph_cl_load(x, i, xi);
    uint c = 0, s = 0;
    /* every neighbour, past the cap (SPH_CELL_CAP) too: this checks the sort and the search */
    SPH_CL_FOR_SAMPLES(start, cell, x, mask, prm[P_INV_CELL], xi, prm[P_H2], {
        ++c;
        s += sph_cl_mix(id[j]);
    });
    out_count[i] = c;
    out_sum[i] = s;
}
