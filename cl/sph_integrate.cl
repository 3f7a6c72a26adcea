/* Symplectic Euler, v += a dt then x += v dt (as sph_pass_integrate), with
 * the domain check: keep[i] = 1 for a particle that stays. keep[n] = 0 ends
 * the list so its exclusive prefix sum gives the survivors' new slots and,
 * in keep[n], their count. The host picks dt from the reductions first. */

__kernel void integrate(__global float *x, __global float *v, __global const float *a, uint n, float dt,
                        __constant const float *prm, __global uint *keep)
{
    const uint i = get_global_id(0);
    if (i == 0) keep[n] = 0u;
    if (i >= n) return;
    uint inside = 1u;
    for (int d = 0; d < SPH_DIM; ++d) {
        const float vd = v[SPH_DIM * i + d] + a[SPH_DIM * i + d] * dt;
        const float xd = x[SPH_DIM * i + d] + vd * dt;
        v[SPH_DIM * i + d] = vd;
        x[SPH_DIM * i + d] = xd;
        inside &= ((xd >= prm[P_DMIN + d]) && (xd <= prm[P_DMAX + d])) ? 1u : 0u;
    }
    keep[i] = inside;
}

/* After the prefix sum of keep: moves the survivors down, keeping their
 * order, into the second buffers (the host swaps them in). */
__kernel void compact(__global const uint *pos, uint n, __global const float *x, __global const float *v,
                      __global const float *rho, __global const float *p, __global const uint *id,
                      __global float *x2, __global float *v2, __global float *rho2, __global float *p2,
                      __global uint *id2)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const uint k = pos[i];
    if (pos[i + 1] == k) return; /* removed */
    for (int d = 0; d < SPH_DIM; ++d) {
        x2[SPH_DIM * k + d] = x[SPH_DIM * i + d];
        v2[SPH_DIM * k + d] = v[SPH_DIM * i + d];
    }
    rho2[k] = rho[i];
    p2[k] = p[i];
    id2[k] = id[i];
}
