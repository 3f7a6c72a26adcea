/* SPDX-License-Identifier: MIT */
/* Exclusive prefix sum of a uint buffer in place, in three launches that suit
 * CPUs and GPUs alike without local memory: each of G work-items sums one
 * contiguous chunk, one work-item scans the G chunk sums, then each work-item
 * rewrites its chunk as running sums (Blelloch 1990, "Prefix sums and their
 * applications", the reduce-then-scan form). Used for the cell table of the
 * counting sort and for compacting the particles that stay. */

__kernel void scan_chunks(__global const uint *buf, uint len, uint chunk, __global uint *sums)
{
    const uint g = get_global_id(0);
    const uint b = g * chunk;
    const uint e = min(len, b + chunk);
    uint s = 0;
    for (uint i = b; i < e; ++i) s += buf[i];
    sums[g] = s;
}

__kernel void scan_sums(__global uint *sums, uint groups)
{
    uint run = 0;
    for (uint g = 0; g < groups; ++g) {
        const uint t = sums[g];
        sums[g] = run;
        run += t;
    }
}

__kernel void scan_apply(__global uint *buf, uint len, uint chunk, __global const uint *sums)
{
    const uint g = get_global_id(0);
    const uint b = g * chunk;
    const uint e = min(len, b + chunk);
    uint run = sums[g];
    for (uint i = b; i < e; ++i) {
        const uint t = buf[i];
        buf[i] = run;
        run += t;
    }
}
