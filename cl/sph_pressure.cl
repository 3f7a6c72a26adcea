/* SPDX-License-Identifier: MIT */
/* Gravity plus the symmetric pressure acceleration (Monaghan 1992; Mueller
 * 2003, eq. 10) and the boundary term of Akinci et al. 2012, eq. 10, exactly
 * as sph_pass_pressure (see its comment for why the single wall term):
 *   a_i = g - sum_j m (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij
 *           - sum_b psi_b (p_i/rho_i^2) grad W_ib   + the wall contact force
 * With SPH_VISCOSITY the same neighbour loop also sums the viscosity term of
 * cl/sph_viscosity.cl (SPH_VISCOSITY_PAIR), in its own accumulator added
 * last, so the result is bitwise that of the two scalar passes while the
 * neighbours are searched once instead of twice (the search dominates).
 * Not in a DFSPH or PBF world's program (their solvers are cl/sph_dfsph.cl
 * and cl/sph_pbf.cl). */
#if !defined(SPH_DFSPH) && !defined(SPH_PBF)

#ifdef SPH_VISCOSITY
/* sph_kernel_visc_lap on 8 distances, given their grad factors g. */
inline float8 sph_cl_visc_lap8(const sph_kernel_coeffs *k, float8 r, float8 g)
{
#if SPH_KERNEL == SPH_K_MUELLER
    (void)g;
    const float8 l = k->visc_c * (k->h - r);
#else
    const float8 l = -2.0f * g;
#endif
    return select(l, (float8)(0.0f), r >= k->h);
}
#endif

/* The fluid terms of the listed neighbours 8 lanes at a time
 * (SPH_CL_LISTED8): the lanes compute what SPH_FLUID_PAIR_ computes for one
 * neighbour, the same operations in the same order. Measured (sph_bench
 * --backend simd,opencl --threads 2, 64k particles, PoCL on 2 threads, two
 * builds side by side): dam3d k_pressure 12.0 -> 7.6 ms, dam2d 3.64 -> 2.42
 * ms against the loop over one neighbour at a time. */
__attribute__((always_inline)) inline void
sph_cl_fluid_listed8(__global const uint *list, uint count, __global const float *x,
                     __global const float *pterm, const sph_kernel_coeffs *k, float m, const float xi[3],
                     float pi_term, float acc[3]
#ifdef SPH_VISCOSITY
                     ,
                     __global const float *v, __global const float *mr, const float vi[3], float vacc[3]
#endif
)
{
    /* the sums in locals (through acc and vacc every add went through
     * memory): pressure's, then viscosity's */
#ifdef SPH_VISCOSITY
#define SPH_PRESSURE_TERMS_ (2 * SPH_DIM)
    float sum[2 * SPH_DIM];
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        sum[d] = acc[d];
        sum[SPH_DIM + d] = vacc[d];
    }
#define SPH_VISCOSITY_TERMS_                                                                                 \
    const float8 sv = sph_cl_gather8(mr, 1u, 0u, jl) * sph_cl_visc_lap8(k, r, g);                            \
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)                                                          \
        vstore8(sv *(sph_cl_gather8(v, SPH_DIM, (uint)d, jl) - vi[d]), 0, T[SPH_DIM + d] + c0);
#else
#define SPH_PRESSURE_TERMS_ SPH_DIM
    float sum[SPH_DIM];
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) sum[d] = acc[d];
#define SPH_VISCOSITY_TERMS_
#endif
    SPH_CL_LISTED8(list, count, SPH_PRESSURE_TERMS_, sum, {
        SPH_CL_DX8(x, xi, jl)
        const float8 r = sqrt(r2), g = sph_cl_grad_factor8(k, r);
        const float8 s = -m * (pi_term + sph_cl_gather8(pterm, 1u, 0u, jl)) * g;
        vstore8(s * dx, 0, T[0] + c0);
        vstore8(s * dy, 0, T[1] + c0);
        if (SPH_DIM == 3) vstore8(s * dz, 0, T[SPH_DIM - 1] + c0);
        SPH_VISCOSITY_TERMS_
    })
#undef SPH_VISCOSITY_TERMS_
#undef SPH_PRESSURE_TERMS_
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) acc[d] = sum[d];
#ifdef SPH_VISCOSITY
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) vacc[d] = sum[SPH_DIM + d];
#endif
}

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
        sph_cl_fluid_listed8(nlist + SPH_NLIST_K * i, nf, x, pterm, &k, m, xi, pi_term, acc
#ifdef SPH_VISCOSITY
                             ,
                             v, mr, vi, vacc
#endif
        );
    else
        SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, SPH_FLUID_PAIR_);
    if (nw <= SPH_BLIST_K)
        SPH_CL_FOR_LISTED(blist, SPH_BLIST_K, nw, bx, xi, SPH_WALL_PAIR_);
    else
        SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, inv_cell, xi, h2, SPH_WALL_PAIR_);
#ifdef SPH_VISCOSITY
    const float c = prm[P_MU] / rho[i];
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = acc[d] + c * vacc[d];
#else
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = acc[d];
    (void)v;
#endif
}

#endif /* !SPH_DFSPH && !SPH_PBF */
