/* SPDX-License-Identifier: MIT */
/* Surface tension of Akinci, Akinci & Teschner 2013 ("Versatile surface
 * tension and adhesion for SPH fluids"), as the scalar reference passes in
 * src/sph_passes_surface.c, term for term and in the same neighbour order, so
 * the two paths agree bitwise where the device rounds like the host. Only in
 * the program when the world enables SPH_EFFECT_SURFACE_TENSION (the host
 * builds with -DSPH_SURFACE_TENSION=1). The cohesion kernel C(r) is
 * sph_cohesion_c in src/sph_formulas.h (the paper's eq. 2, our 2D form). */
#ifdef SPH_SURFACE_TENSION

/* sph_cohesion_c (src/sph_formulas.h) on 8 distances, lane for lane the
 * same operations in the same order, its branches as selects. */
inline float8 sph_cl_cohesion_c8(int dim, float h, float8 r)
{
    const float h2 = h * h, h4 = h2 * h2, h8 = h4 * h4;
    const float k = dim == 2 ? (25280.0f / 627.0f) / (SPH_PI_F * h8) : 32.0f / (SPH_PI_F * h8 * h);
    const float8 t = h - r, t3 = t * t * t, r3 = r * r * r;
    const float8 c = select(k * (2.0f * t3 * r3 - h4 * h2 / 64.0f), k * t3 * r3, 2.0f * r > h);
    return select(c, (float8)(0.0f), r >= h || r <= 0.0f);
}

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
    if (nf <= SPH_NLIST_K)      /* 8 lanes at a time, the same operations and sums */
        SPH_CL_LISTED8(nlist + SPH_NLIST_K * i, nf, SPH_DIM, nv, {
            SPH_CL_DX8(x, xi, jl)
            const float8 s = hm / sph_cl_gather8(rho, 1u, 0u, jl) * sph_cl_grad_factor8(&k, sqrt(r2));
            vstore8(s * dx, 0, T[0] + c0);
            vstore8(s * dy, 0, T[1] + c0);
            if (SPH_DIM == 3) vstore8(s * dz, 0, T[SPH_DIM - 1] + c0);
        })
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
    /* 8 lanes at a time: the same operations, and the skipped pairs add
     * +0.0f, which leaves a sum that starts at +0.0f bitwise as it was (it
     * cannot become -0.0f: x + y is -0.0f only when both are) */
    if (nf <= SPH_NLIST_K)
        SPH_CL_LISTED8(nlist + SPH_NLIST_K * i, nf, SPH_DIM, acc, {
            SPH_CL_DX8(x, xi, jl)
            const float8 r = sqrt(r2);
            const float8 kij = 2.0f * rho0 / (rhoi + sph_cl_gather8(rho, 1u, 0u, jl));
            const float8 coh = -gamma * m * sph_cl_cohesion_c8(SPH_DIM, h, r) / r;
            const int8 keep = r > 1e-6f * h;
            const float8 d8[3] = {dx, dy, dz};
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
            {
                const float8 term =
                    kij * (coh * d8[d] - gamma * (ni[d] - sph_cl_gather8(normal, SPH_DIM, (uint)d, jl)));
                vstore8(select((float8)(0.0f), term, keep), 0, T[d] + c0);
            }
        })
    else
        SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, SPH_TENSION_PAIR_);
#undef SPH_TENSION_PAIR_
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] += acc[d];
}

#endif
