/* Surface tension of Akinci, Akinci & Teschner 2013 ("Versatile surface
 * tension and adhesion for SPH fluids"), as the scalar reference passes in
 * src/sph_passes_surface.c, term for term and in the same neighbour order, so
 * the two paths agree bitwise where the device rounds like the host. Only in
 * the program when the world enables SPH_EFFECT_SURFACE_TENSION (the host
 * builds with -DSPH_SURFACE_TENSION=1). The cohesion kernel C(r) is
 * sph_cohesion_c in src/sph_formulas.h (the paper's eq. 2, our 2D form). */
#ifdef SPH_SURFACE_TENSION

/* Scaled normals, eq. 5 of the paper: n_i = h sum_j (m / rho_j) grad W_ij,
 * over the fluid neighbours the density kernel listed (searched again when
 * the list overflowed). */
__kernel void normals(__global const float *x, uint n, __constant const float *prm,
                      __global const uint *start, __global const int *cell, uint mask,
                      __global const float *rho, __global const uint *nbr, __global const uint *nlist,
                      __global float *normal)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], hm = prm[P_H] * prm[P_MASS], inv_cell = prm[P_INV_CELL];
    float xi[3];
    sph_cl_load(x, i, xi);
    float nv[3] = {0.0f, 0.0f, 0.0f};
#define SPH_NORMAL_PAIR_                                                                                     \
    {                                                                                                        \
        const float s = hm / rho[j] * sph_kernel_grad_factor(&k, sqrt(r2));                                  \
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) nv[d] += s * dx[d];                                  \
    }
    const uint nf = nbr[i] + 1; /* the density kernel's count, self included */
    if (nf <= SPH_NLIST_K)
        SPH_CL_FOR_LISTED(nlist, SPH_NLIST_K, nf, x, xi, SPH_NORMAL_PAIR_);
    else
        SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, SPH_NORMAL_PAIR_);
#undef SPH_NORMAL_PAIR_
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) normal[SPH_DIM * i + d] = nv[d];
}

/* Cohesion and curvature, eqs. 1, 4 and 6, divided by m_i, added to a:
 *   a_i += sum_j K_ij ( -gamma m C(r_ij) x_ij / r_ij - gamma (n_i - n_j) ),
 *   K_ij = 2 rho0 / (rho_i + rho_j)   (symmetric: momentum is conserved).
 * Coincident pairs (and i itself) have no direction and are skipped. */
__kernel void surface_tension(__global const float *x, uint n, __constant const float *prm,
                              __global const uint *start, __global const int *cell, uint mask,
                              __global const float *rho, __global const uint *nbr, __global const uint *nlist,
                              __global const float *normal, __global float *a)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const float h = prm[P_H], h2 = prm[P_H2], m = prm[P_MASS], inv_cell = prm[P_INV_CELL];
    const float gamma = prm[P_GAMMA], rho0 = prm[P_RHO0], rhoi = rho[i];
    float xi[3], ni[3] = {0.0f, 0.0f, 0.0f};
    sph_cl_load(x, i, xi);
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) ni[d] = normal[SPH_DIM * i + d];
    float acc[3] = {0.0f, 0.0f, 0.0f};
#define SPH_TENSION_PAIR_                                                                                    \
    {                                                                                                        \
        const float r = sqrt(r2);                                                                            \
        if (r > 1e-6f * h) {                                                                                 \
            const float kij = 2.0f * rho0 / (rhoi + rho[j]);                                                 \
            const float coh = -gamma * m * sph_cohesion_c(SPH_DIM, h, r) / r;                                \
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) acc[d] +=                                        \
                kij * (coh * dx[d] - gamma * (ni[d] - normal[SPH_DIM * j + d]));                             \
        }                                                                                                    \
    }
    const uint nf = nbr[i] + 1;
    if (nf <= SPH_NLIST_K)
        SPH_CL_FOR_LISTED(nlist, SPH_NLIST_K, nf, x, xi, SPH_TENSION_PAIR_);
    else
        SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, SPH_TENSION_PAIR_);
#undef SPH_TENSION_PAIR_
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] += acc[d];
}

#endif
