/* Gravity plus the symmetric pressure acceleration (Monaghan 1992; Mueller
 * 2003, eq. 10) and the boundary term of Akinci et al. 2012, eq. 10, exactly
 * as sph_pass_pressure (see its comment for why the single wall term):
 *   a_i = g - sum_j m (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij
 *           - sum_b psi_b (p_i/rho_i^2) grad W_ib   + the wall contact force
 * With SPH_VISCOSITY the same neighbour loop also sums the viscosity term of
 * cl/sph_viscosity.cl (SPH_VISCOSITY_PAIR), in its own accumulator added
 * last, so the result is bitwise that of the two scalar passes while the
 * neighbours are searched once instead of twice (the search dominates).
 * Not in a DFSPH world's program (its solver is cl/sph_dfsph.cl). */
#ifndef SPH_DFSPH

__kernel void pressure(__global const float *x, uint n, __constant const float *prm,
                       __global const uint *start, __global const int *cell, uint mask,
                       __global const float *bx, __global const uint *bstart, __global const int *bcell,
                       uint bmask, __global const float *bpsi, __global const float *rho,
                       __global const float *p, __global const float *v, __global const uint *nbr,
                       __global const uint *bnbr, __global const uint *nlist, __global const uint *blist,
                       __global float *a, __global const float *pterm, __global const float *mr)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], m = prm[P_MASS], inv_cell = prm[P_INV_CELL];
    float xi[3];
    sph_cl_load(x, i, xi);
    const float pi_term = pterm[i]; /* p_i / rho_i^2 (the density kernel's) */
    (void)p;
    float acc[3] = {prm[P_GRAVITY], prm[P_GRAVITY + 1], prm[P_GRAVITY + 2]};
#ifdef SPH_VISCOSITY
    float vi[3], vacc[3] = {0.0f, 0.0f, 0.0f};
    sph_cl_load(v, i, vi);
#endif
#ifdef SPH_VISCOSITY
#define SPH_FLUID_PAIR_                                                                                      \
    {                                                                                                        \
        const float r = sqrt(r2);                                                                            \
        const float pj_term = pterm[j];                                                                      \
        const float s = -m * (pi_term + pj_term) * sph_kernel_grad_factor(&k, r);                            \
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) acc[d] += s * dx[d];                                 \
        SPH_VISCOSITY_PAIR(vacc, mr[j]);                                                                     \
    }
#else
#define SPH_FLUID_PAIR_                                                                                      \
    {                                                                                                        \
        const float pj_term = pterm[j];                                                                      \
        const float s = -m * (pi_term + pj_term) * sph_kernel_grad_factor(&k, sqrt(r2));                     \
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) acc[d] += s * dx[d];                                 \
    }
#endif
#define SPH_WALL_PAIR_                                                                                       \
    {                                                                                                        \
        const float r = sqrt(r2);                                                                            \
        const float s = sph_boundary_pressure_factor(&k, bpsi[j], pi_term, r, prm[P_DX], prm[P_CONTACT]);    \
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) acc[d] += s * dx[d];                                 \
    }
    const uint nf = nbr[i] + 1, nw = bnbr[i]; /* counts the density kernel found */
    if (nf <= SPH_NLIST_K)
        SPH_CL_FOR_LISTED(nlist, SPH_NLIST_K, nf, x, xi, SPH_FLUID_PAIR_);
    else
        SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, SPH_FLUID_PAIR_);
    if (nw <= SPH_BLIST_K)
        SPH_CL_FOR_LISTED(blist, SPH_BLIST_K, nw, bx, xi, SPH_WALL_PAIR_);
    else
        SPH_CL_FOR_NEIGHBORS(bstart, bcell, bx, bmask, inv_cell, xi, h2, SPH_WALL_PAIR_);
#ifdef SPH_VISCOSITY
    const float c = prm[P_MU] / rho[i];
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = acc[d] + c * vacc[d];
#else
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = acc[d];
    (void)v;
#endif
}

#endif /* !SPH_DFSPH */
