/* SPDX-License-Identifier: MIT */
/* Symplectic Euler, v += a dt then x += v dt (as sph_pass_integrate), with
 * the speed guard (speeds over P_VMAX are scaled down to it, counted in
 * *clamped) and the wall collision of sph_wall_collide: a particle closer
 * than 3/4 spacing to a boundary sample is pushed back out along the
 * sample's direction and loses the velocity into it, relative to the sample's
 * own velocity bv (0 for static walls, a moving body's otherwise). Then the domain check:
 * keep[i] = 1 for a particle that stays (a periodic axis wraps it first). keep[n] = 0 ends the list so its
 * exclusive prefix sum gives the survivors' new slots and, in keep[n], their
 * count. The host picks dt from the reductions first. */

__kernel void integrate(__global float *x, __global float *v, __global const float *a, uint n, float dt,
                        __constant const float *prm, __global uint *keep, __global const float *bx,
                        __global const uint *bstart, __global const int *bcell, uint bmask, uint nb,
                        __global const float *bv, __global const int *owner, uint bodies,
                        __global uint *clamped, __global const uint *bnbr, __global const uint *blist)
{
    const uint i = get_global_id(0);
    if (i == 0) keep[n] = 0u;
    if (i >= n) return;
    float xi[3] = {0.0f, 0.0f, 0.0f}, vi[3] = {0.0f, 0.0f, 0.0f};
    const float step2 = sph_cl_advance(x, v, a, i, dt, prm[P_VMAX], clamped, xi, vi);
    /* As sph_integrate_particle: no sample was within h at the density pass
     * (bnbr, this substep's count) and static samples do not move, so a
     * particle that moved less than h - 3/4 dx is out of the collision's
     * reach and its search would find nothing; live bodies' samples move, so
     * with them every particle searches. */
    const float margin = prm[P_H] - 0.75f * prm[P_DX];
    const int close = !bodies && margin > 0.0f && step2 < margin * margin;
    int far = close && bnbr[i] == 0u;
    /* Near a wall: the density kernel listed every sample within h of the
     * old position (blist, in the grid loop's order), which holds every
     * sample in reach while the particle stays within margin of there, and
     * in the same cell the grid loop visits them in that order too; so the
     * list gives bitwise what the search gives, unless the pushes use up the
     * margin: then the search runs from the saved state (as
     * sph_integrate_particle on SIMD). */
    if (close && !far && nb > 0u && bnbr[i] <= SPH_BLIST_K) {
        float x0[3], v0[3], old[3] = {0.0f, 0.0f, 0.0f};
        int same = 1;
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
        {
            x0[d] = xi[d];
            v0[d] = vi[d];
            old[d] = x[SPH_DIM * i + d];
            same &= SPH_CL_CELL(d, old[d], prm[P_INV_CELL]) == SPH_CL_CELL(d, xi[d], prm[P_INV_CELL]);
        }
        if (same) {
            const float rc = 0.75f * prm[P_DX];
            float pushed = 0.0f, wall[3] = {0.0f, 0.0f, 0.0f};
            SPH_CL_FOR_LISTED(blist, SPH_BLIST_K, bnbr[i], bx, xi, {
                if (r2 < rc * rc) {
                    const float r = sqrt(r2);
                    if (r > 1e-6f * prm[P_DX]) {
                        (void)sph_cl_collide(xi, vi, dx, r, r2, rc, bv + SPH_DIM * j, wall, owner[j] < 0);
                        pushed += rc - r;
                    }
                }
            });
            sph_cl_wall_stop(vi, wall);
            far = pushed < margin - sqrt(step2); /* done: the search would do the same */
            if (!far) SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
                {
                    xi[d] = x0[d];
                    vi[d] = v0[d];
                }
        }
    }
    /* with bodies: their samples first, then the static walls, so a body
     * pressing fluid against a wall cannot push it through (as the scalar
     * path, sph_wall_collide) */
    for (int pass = bodies ? 0 : -1; nb > 0u && !far && pass <= (bodies ? 1 : -1); ++pass) {
        const float rc = 0.75f * prm[P_DX];
        float wall[3] = {0.0f, 0.0f, 0.0f};
        SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], xi, rc * rc, {
            const float r = sqrt(r2);
            if (r > 1e-6f * prm[P_DX] && (pass < 0 || (owner[j] < 0) == (pass == 1)))
                (void)sph_cl_collide(xi, vi, dx, r, r2, rc, bv + SPH_DIM * j, wall, owner[j] < 0);
        });
        sph_cl_wall_stop(vi, wall);
    }
#ifdef SPH_PERIODIC /* a periodic axis wraps instead (sph_domain_keep) */
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) xi[d] = sph_cl_wrap_coord(d, xi[d]);
#endif
    const uint inside = sph_cl_store_inside(x, v, i, prm, xi, vi);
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
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        x2[SPH_DIM * k + d] = x[SPH_DIM * i + d];
        v2[SPH_DIM * k + d] = v[SPH_DIM * i + d];
    }
    rho2[k] = rho[i];
    p2[k] = p[i];
    id2[k] = id[i];
}
