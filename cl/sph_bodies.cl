/* SPDX-License-Identifier: MIT */
/* Rigid-body coupling (Akinci, Ihmsen, Akinci, Solenthaler & Teschner 2012,
 * "Versatile rigid-fluid coupling for incompressible SPH"), as
 * sph_pass_body_forces in src/sph_body_passes.c, in two kernels:
 *
 * body_drag: per fluid particle, the viscous drag of the body samples near
 * it, a_i += c (v_b - v_i) with c = sph_body_drag_factor (src/sph_formulas.h).
 * The scalar pass scatters these from a loop over samples, so each a_i
 * receives them in ascending sorted sample index; here the particle visits
 * its body samples in that same order (each round finds the smallest index
 * above the last), so the sums round alike. Only with SPH_VISCOSITY, as the
 * drag exists only with viscosity.
 *
 * body_reaction: per body sample (the list `samples`, ascending sorted
 * indices), the exact opposite of the sample's force on the fluid (Newton's
 * third law, Akinci et al. 2012, eq. 13-14): pressure and contact guard,
 * adhesion (Akinci, Akinci & Teschner 2013) with SPH_ADHESION, and the drag,
 * summed over the fluid neighbours in the scalar pass's order. One dim-vector
 * per listed sample; the host sums them per body in list order. In a DFSPH
 * world (-DSPH_DFSPH) it leaves out the pressure, as the scalar pass does:
 * the solves book theirs (dfsph_body_reaction in cl/sph_dfsph.cl).
 *
 * Both read v, rho and p from before the integration and body_reaction does
 * not read a, so their order does not matter. owner[b] is the sample's body
 * slot (-1: static), friction[] the bodies' factors by slot. */

#ifdef SPH_VISCOSITY

__kernel void body_drag(__global const float *x, __global const float *v, __global const float *rho, uint n,
                        __constant const float *prm, __global const float *bx, __global const uint *bstart,
                        __global const int *bcell, uint bmask, __global const float *bpsi,
                        __global const float *bv, __global const int *owner, __global const float *friction,
                        __global const uint *bnbr, __global const uint *blist, __global float *a)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], inv_cell = prm[P_INV_CELL];
    float xi[3], vi[3], ai[3];
    sph_cl_load(x, i, xi);
    sph_cl_load(v, i, vi);
    sph_cl_load(a, i, ai);
    const uint nw = bnbr[i]; /* boundary samples the density kernel found */
    uint next = 0u;          /* smallest sample index still to visit */
    for (;;) {
        uint b = 0xFFFFFFFFu;
        float rb2 = 0.0f;
#define SPH_BODY_NEXT_                                                                                       \
    {                                                                                                        \
        if (owner[j] >= 0 && j >= next && j < b) {                                                           \
            b = j;                                                                                           \
            rb2 = r2;                                                                                        \
        }                                                                                                    \
    }
        if (nw <= SPH_BLIST_K)
            SPH_CL_FOR_LISTED(blist, SPH_BLIST_K, nw, bx, xi, SPH_BODY_NEXT_);
        else
            SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, inv_cell, xi, h2, SPH_BODY_NEXT_);
#undef SPH_BODY_NEXT_
        if (b == 0xFFFFFFFFu) break;
        const float c = sph_body_drag_factor(prm[P_MU], friction[owner[b]], rho[i], bpsi[b], prm[P_RHO0],
                                             sph_kernel_visc_lap(&k, sqrt(rb2)));
        for (int d = 0; d < SPH_DIM; ++d) ai[d] += c * (bv[SPH_DIM * b + d] - vi[d]);
        next = b + 1u;
    }
    for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = ai[d];
}

#endif

/* bbeta is only read with SPH_ADHESION (the host passes another buffer
 * without); friction and owner only with SPH_VISCOSITY. */
__kernel void body_reaction(__global const uint *samples, uint count, __constant const float *prm,
                            __global const float *x, __global const float *v, __global const float *rho,
                            __global const float *p, __global const uint *start, __global const int *cell,
                            uint mask, __global const float *bx, __global const float *bpsi,
                            __global const float *bbeta, __global const float *bv, __global const int *owner,
                            __global const float *friction, __global float *force)
{
    const uint s = get_global_id(0);
    if (s >= count) return;
    const uint b = samples[s];
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], m = prm[P_MASS], inv_cell = prm[P_INV_CELL];
    float xb[3], vb[3];
    sph_cl_load(bx, b, xb);
    sph_cl_load(bv, b, vb);
    float f[3] = {0.0f, 0.0f, 0.0f};
    SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xb, h2, {
        const float r = sqrt(r2);
#ifdef SPH_DFSPH /* the solves give the bodies their pressure (cl/sph_dfsph.cl), and DFSPH has no contact guard */
        float sv = 0.0f;
#else
        const float pi_term = p[j] / (rho[j] * rho[j]);
        float sv = sph_boundary_pressure_factor(&k, bpsi[b], pi_term, r, prm[P_DX], prm[P_CONTACT]);
#endif
#ifdef SPH_ADHESION
        sv += sph_boundary_adhesion_factor(prm[P_BETA], bbeta[b], bpsi[b], SPH_DIM, prm[P_H], r);
#endif
#ifdef SPH_VISCOSITY
        const float c = sph_body_drag_factor(prm[P_MU], friction[owner[b]], rho[j], bpsi[b], prm[P_RHO0],
                                             sph_kernel_visc_lap(&k, r));
#else
        const float c = 0.0f;
#endif
        for (int d = 0; d < SPH_DIM; ++d) { /* dx = x_b - x_j: the force on j is m sv (x_j - x_b) */
            const float drag_d = c * (vb[d] - v[SPH_DIM * j + d]);
            f[d] -= m * (-sv * dx[d] + drag_d);
        }
    });
    for (int d = 0; d < SPH_DIM; ++d) force[SPH_DIM * s + d] = f[d];
#ifndef SPH_ADHESION
    (void)bbeta;
#endif
#ifdef SPH_DFSPH
    (void)p;
#endif
#ifndef SPH_VISCOSITY
    (void)owner;
    (void)friction;
#endif
}
