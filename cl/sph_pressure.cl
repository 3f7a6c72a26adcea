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

/* sph_kernel_grad_factor (src/sph_formulas.h) on 8 distances, lane for lane
 * the same operations in the same order, its branches as selects. */
inline float8 sph_cl_grad_factor8(const sph_kernel_coeffs *k, float8 r)
{
#if SPH_KERNEL == SPH_K_MUELLER
    const float8 d = k->h - r;
    const float8 g = select(k->grad_c * d * d / r, (float8)(0.0f), r <= k->eps_r);
#else
    const float8 q = r * k->inv_h, t = 1.0f - q;
    const float s = k->grad_c * k->inv_h * k->inv_h;
#if SPH_KERNEL == SPH_K_CUBIC
    const float8 g = select(s * (-6.0f * t * t / q), s * (18.0f * q - 12.0f), q <= 0.5f);
#else
    const float8 g = s * (-20.0f * t * t * t);
#endif
#endif
    return select(g, (float8)(0.0f), r >= k->h);
}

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

/* a[stride * j + off] for the 8 indices of jl. */
inline float8 sph_cl_gather8(__global const float *a, uint stride, uint off, const uint jl[8])
{
    return (float8)(a[stride * jl[0] + off], a[stride * jl[1] + off], a[stride * jl[2] + off],
                    a[stride * jl[3] + off], a[stride * jl[4] + off], a[stride * jl[5] + off],
                    a[stride * jl[6] + off], a[stride * jl[7] + off]);
}

/* Listed neighbours taken in groups of SPH_CL_PGROUP entries (below). */
#define SPH_CL_PGROUP 16u

/* The fluid terms of the listed neighbours, 8 lanes at a time: the lanes
 * compute what SPH_FLUID_PAIR_ computes for one neighbour (the same
 * operations in the same order) and store the terms, then the terms are
 * added to the sums one after another in list order, so the sums are
 * bitwise those of the loop over one neighbour at a time. Two blocks of 8
 * are computed before their terms are added, so that the second one's
 * loads and square roots overlap the first one's (adding after each block,
 * pressure took 4-5 % longer). Measured (sph_bench --backend simd,opencl
 * --threads 2, 64k particles, PoCL on 2 threads): dam3d k_pressure
 * 12.6 -> 7.9 ms, dam2d 4.3 -> 2.5 ms against the loop over one neighbour
 * at a time. */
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
    /* the sums in locals: through acc and vacc every add went through memory */
    float sa[3] = {acc[0], acc[1], acc[2]};
#ifdef SPH_VISCOSITY
    float sva[3] = {vacc[0], vacc[1], vacc[2]};
#endif
    for (uint g0 = 0; g0 < count; g0 += SPH_CL_PGROUP) {
        const uint gn = min(count - g0, SPH_CL_PGROUP);
        float t[SPH_DIM][SPH_CL_PGROUP];
#ifdef SPH_VISCOSITY
        float u[SPH_DIM][SPH_CL_PGROUP];
#endif
        for (uint c0 = 0; c0 < gn; c0 += 8u) {
            const uint cnt = min(gn - c0, 8u);
            uint jl[8]; /* the lanes past the count repeat the first entry */
            SPH_CL_UNROLL for (uint l = 0; l < 8u; ++l) jl[l] = l < cnt ? list[g0 + c0 + l] : jl[0];
            const float8 dx = SPH_CL_MIN_IMAGE8(0, xi[0] - sph_cl_gather8(x, SPH_DIM, 0, jl));
            const float8 dy = SPH_CL_MIN_IMAGE8(1, xi[1] - sph_cl_gather8(x, SPH_DIM, 1, jl));
            float8 r2 = dx * dx;
            r2 += dy * dy;
#if SPH_DIM == 3
            const float8 dz = SPH_CL_MIN_IMAGE8(2, xi[2] - sph_cl_gather8(x, SPH_DIM, 2, jl));
            r2 += dz * dz;
#endif
            const float8 r = sqrt(r2), g = sph_cl_grad_factor8(k, r);
            const float8 s = -m * (pi_term + sph_cl_gather8(pterm, 1u, 0u, jl)) * g;
            vstore8(s * dx, 0, t[0] + c0);
            vstore8(s * dy, 0, t[1] + c0);
#if SPH_DIM == 3
            vstore8(s * dz, 0, t[2] + c0);
#endif
#ifdef SPH_VISCOSITY
            const float8 sv = sph_cl_gather8(mr, 1u, 0u, jl) * sph_cl_visc_lap8(k, r, g);
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
                vstore8(sv * (sph_cl_gather8(v, SPH_DIM, (uint)d, jl) - vi[d]), 0, u[d] + c0);
#endif
        }
        for (uint c = 0; c < gn; ++c) {
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) sa[d] += t[d][c];
#ifdef SPH_VISCOSITY
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) sva[d] += u[d][c];
#endif
        }
    }
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) acc[d] = sa[d];
#ifdef SPH_VISCOSITY
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) vacc[d] = sva[d];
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
