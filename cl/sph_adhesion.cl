/* SPDX-License-Identifier: MIT */
/* Fluid-solid adhesion of Akinci, Akinci & Teschner 2013, eq. 7, divided by
 * m_i, as sph_pass_adhesion in src/sph_passes_surface.c (same terms, same
 * sample order):
 *   a_i -= sum_b beta beta_b psi_b A(r_ib) x_ib / r_ib
 * (sph_boundary_adhesion_factor) with A(r) = sph_adhesion_a (src/sph_formulas.h), beta = def.adhesion and
 * beta_b the sample's adhesion factor (sph_world_set_boundary_adhesion,
 * uploaded with the other boundary arrays). x_ib = x_i - x_b, so the force
 * pulls the fluid toward the solid. Only in the program when the world
 * enables SPH_EFFECT_ADHESION (-DSPH_ADHESION=1). */
#ifdef SPH_ADHESION

__kernel void adhesion(__global const float *x, uint n, __constant const float *prm, __global const float *bx,
                       __global const uint *bstart, __global const int *bcell, uint bmask,
                       __global const float *bpsi, __global const float *bbeta, __global const uint *bnbr,
                       __global const uint *blist, __global float *a)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const float h = prm[P_H], h2 = prm[P_H2], inv_cell = prm[P_INV_CELL], beta = prm[P_BETA];
    float xi[3];
    sph_cl_load(x, i, xi);
    float acc[3] = {0.0f, 0.0f, 0.0f};
#define SPH_ADHESION_PAIR_                                                                                   \
    {                                                                                                        \
        const float s = sph_boundary_adhesion_factor(beta, bbeta[j], bpsi[j], SPH_DIM, h, sqrt(r2));         \
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) acc[d] += s * dx[d];                                 \
    }
    const uint nw = bnbr[i]; /* boundary samples the density kernel found */
    if (nw <= SPH_BLIST_K)
        SPH_CL_FOR_LISTED(blist, SPH_BLIST_K, nw, bx, xi, SPH_ADHESION_PAIR_);
    else
        SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, inv_cell, xi, h2, SPH_ADHESION_PAIR_);
#undef SPH_ADHESION_PAIR_
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] += acc[d];
}

#endif
