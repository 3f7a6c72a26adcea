/* SPDX-License-Identifier: MIT */
/* Counting sort of the particles by hash bucket, as src/sph_grid.c does it on
 * the host: hash each particle's cell and count per bucket (atomics, each
 * particle keeping its rank in the count), prefix sum the counts into bucket
 * starts (sph_scan.cl), scatter each particle to its start plus rank, then
 * restore the input order inside each bucket so the sort is stable and
 * deterministic (the atomics' order is not) and the device order equals the
 * scalar one. No per-cell cap: a bucket holds any number of particles. The
 * ranks spare the scatter a copy of the starts to count in: sort 1.62 ->
 * 1.40 ms in the 3D dam at 64k, 1.49 -> 1.26 ms in 2D (PoCL, 2 threads,
 * two builds side by side). */

__kernel void hash_count(__global const float *x, uint n, __constant const float *prm, uint mask,
                         __global int *cell, __global uint *bucket, __global uint *count, __global uint *rank)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    float p[3];
    sph_cl_load(x, i, p);
    const float inv_cell = prm[P_INV_CELL];
    const int cx = SPH_CL_CELL(0, p[0], inv_cell);
    const int cy = SPH_CL_CELL(1, p[1], inv_cell);
    const int cz = SPH_DIM == 3 ? SPH_CL_CELL(2, p[2], inv_cell) : 0;
    cell[3 * i] = cx;
    cell[3 * i + 1] = cy;
    cell[3 * i + 2] = cz;
    const uint b = sph_cell_hash(cx, cy, cz, mask, SPH_DIM);
    bucket[i] = b;
    rank[i] = atomic_inc(&count[b]);
}

__kernel void scatter(__global const uint *bucket, uint n, __global const uint *start,
                      __global const uint *rank, __global uint *perm)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    perm[start[bucket[i]] + rank[i]] = i;
}

/* One work-item per bucket: insertion sort of its slice of perm. Buckets hold
 * a few particles (the table has twice as many buckets as capacity); a bucket
 * holding k costs O(k^2), like the neighbour loops over it. */
__kernel void bucket_sort(__global const uint *start, uint buckets, __global uint *perm)
{
    const uint b = get_global_id(0);
    if (b >= buckets) return;
    const uint s = start[b], e = start[b + 1];
    for (uint k = s + 1; k < e; ++k) {
        const uint v = perm[k];
        uint m = k;
        while (m > s && perm[m - 1] > v) {
            perm[m] = perm[m - 1];
            --m;
        }
        perm[m] = v;
    }
}

/* Gathers the particle arrays into sorted order (into the second buffers,
 * which the host then swaps with the first), and writes the sorted x and
 * cells once more axis by axis (planes `stride` apart) for the density
 * kernel's 8-wide loads (cl/sph_density.cl). */
__kernel void reorder(__global const uint *perm, uint n, __global const float *x, __global const float *v,
                      __global const uint *id, __global const int *cell, __global float *x2,
                      __global float *v2, __global uint *id2, __global int *cell2, __global float *xsoa,
                      __global int *csoa, uint stride)
{
    const uint k = get_global_id(0);
    if (k >= n) return;
    const uint s = perm[k];
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        const float xd = x[SPH_DIM * s + d];
        x2[SPH_DIM * k + d] = xd;
        v2[SPH_DIM * k + d] = v[SPH_DIM * s + d];
        xsoa[stride * d + k] = xd;
        csoa[stride * d + k] = cell[3 * s + d];
    }
    id2[k] = id[s];
    cell2[3 * k] = cell[3 * s];
    cell2[3 * k + 1] = cell[3 * s + 1];
    cell2[3 * k + 2] = cell[3 * s + 2];
}
