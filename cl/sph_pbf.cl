/* SPDX-License-Identifier: MIT */
/* Position Based Fluids (Macklin & Mueller 2013, "Position Based Fluids",
 * ACM TOG 32(4)) on the device, as the scalar passes of src/sph_pbf.c
 * (its header comment has the constraint, the boundary term and the
 * additions to the paper), step for step and op for op, so the two paths
 * round alike. Only in the program of a world with SPH_SOLVER_PBF
 * (-DSPH_PBF).
 *
 * Per substep src/sph_opencl_pbf.c runs: pbf_predict (v += dt g, the speed
 * guard, p* = x + dt v with the displacement limit and the wall walk), the
 * shared sort (pbf_reorder_p carries the warm start p with its particle)
 * and density kernels at p*, then the solve: pbf_begin (x0 = p*, the warm
 * multipliers), pbf_correct with them, and per Jacobi iteration pbf_lambda
 * and pbf_correct (each reads every position from one buffer and writes
 * the new ones to another: a Jacobi step), pbf_finish (p from lambda, a =
 * 0), pbf_viscosity and the other force kernels, and pbf_apply (v += dt a,
 * the wall walk of the solve's move, the collisions, the speed guard, the
 * domain check) with pbf_error for the stats.
 *
 * Pairs: the solve's pairs are those within h at x0 (the density kernel's
 * lists, in the grid loop's order; the grid searched again at x0 where a
 * list overflowed), their distances from the current positions, as
 * sph_pbf_dlambda_one. */
#ifdef SPH_PBF

/* Counters of a substep (PBF_COUNTERS in src/sph_opencl_pbf.c). */
#define SPH_PBF_C_PREDICT_CLAMPED 0
#define SPH_PBF_C_PREDICT_CUT 1
#define SPH_PBF_C_SOLVE_CUT 2
#define SPH_PBF_C_APPLY_CUT 3
#define SPH_PBF_C_APPLY_CLAMPED 4

/* plane_cut of src/sph_pbf.c, op for op. */
inline float sph_cl_pbf_plane_cut(float delta, float sn, float dx)
{
    if (!(sn < 0.0f)) return 1.0f;
    if (!(delta > 0.0f)) return 0.0f;
    const float keep = 0.5f * (delta < 0.5f * dx ? delta : 0.5f * dx);
    if (delta + sn >= keep) return 1.0f;
    const float t = (delta - keep) / -sn;
    return t > 0.0f ? t : 0.0f;
}

/* wall_plane_share of src/sph_pbf.c, op for op: the share of a move from
 * p0 (within 3/4 spacing of a sample) that keeps it in front of the wall's
 * outer samples (the normal: the least axis of the covariance of the
 * samples within h, by 8 power iterations of tr(C) I - C from p0 - c). */
inline float sph_cl_pbf_plane_share(const float p0[3], const float step[3], __constant const float *prm,
                                    __global const float *bx, __global const uint *bstart,
                                    __global const int *bcell, uint bmask)
{
    const float h2 = prm[P_H] * prm[P_H], inv_h2 = 1.0f / h2;
    float ws = 0.0f, c[3] = {0.0f, 0.0f, 0.0f};
    SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], p0, h2, {
        (void)j;
        const float q = 1.0f - r2 * inv_h2;
        const float wt = q * q;
        ws += wt;
        SPH_CL_UNROLL for (int k = 0; k < SPH_DIM; ++k) c[k] += wt * dx[k];
    });
    if (!(ws > 0.0f)) return 1.0f;
    SPH_CL_UNROLL for (int k = 0; k < SPH_DIM; ++k) c[k] /= ws;
    float cv[3][3] = {{0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.0f}};
    SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], p0, h2, {
        (void)j;
        const float q = 1.0f - r2 * inv_h2;
        const float wt = q * q;
        float e[3];
        SPH_CL_UNROLL for (int k = 0; k < 3; ++k) e[k] = k < SPH_DIM ? dx[k] - c[k] : 0.0f;
        SPH_CL_UNROLL for (int a = 0; a < SPH_DIM; ++a) SPH_CL_UNROLL for (int b = 0; b < SPH_DIM; ++b)
            cv[a][b] += wt * e[a] * e[b];
    });
    float tr = 0.0f;
    SPH_CL_UNROLL for (int k = 0; k < SPH_DIM; ++k) tr += cv[k][k];
    if (!(tr > 0.0f)) return 1.0f;
    float n[3] = {c[0], c[1], SPH_DIM == 3 ? c[2] : 0.0f}, n2 = 0.0f;
    SPH_CL_UNROLL for (int k = 0; k < SPH_DIM; ++k) n2 += n[k] * n[k];
    if (!(n2 > 0.0f)) return 1.0f;
    for (int it = 0; it < 8; ++it) {
        float m[3] = {0.0f, 0.0f, 0.0f}, l2 = 0.0f;
        SPH_CL_UNROLL for (int a = 0; a < SPH_DIM; ++a)
        {
            m[a] = tr * n[a];
            SPH_CL_UNROLL for (int b = 0; b < SPH_DIM; ++b) m[a] -= cv[a][b] * n[b];
            l2 += m[a] * m[a];
        }
        if (!(l2 > 0.0f)) return 1.0f;
        const float inv = 1.0f / sqrt(l2);
        SPH_CL_UNROLL for (int a = 0; a < SPH_DIM; ++a) n[a] = m[a] * inv;
    }
    float flat = 0.0f, side = 0.0f, sn = 0.0f;
    SPH_CL_UNROLL for (int a = 0; a < SPH_DIM; ++a)
    {
        float cn = 0.0f;
        SPH_CL_UNROLL for (int b = 0; b < SPH_DIM; ++b) cn += cv[a][b] * n[b];
        flat += n[a] * cn;
        side += c[a] * n[a];
        sn += step[a] * n[a];
    }
    const float share = flat / tr;
    if (!(share < 0.35f)) return 1.0f;
    const float fade = share > 0.25f ? (share - 0.25f) * 10.0f : 0.0f;
    const float spacing = prm[P_DX];
    const float spread = sqrt(flat / ws);
    const float ta = sph_cl_pbf_plane_cut(side - spread, sn, spacing),
                tb = sph_cl_pbf_plane_cut(-side - spread, -sn, spacing);
    const float sure = fabs(side) < 0.25f * spacing ? fabs(side) / (0.25f * spacing) : 1.0f;
    const float t = sure * (side >= 0.0f ? ta : tb) + (1.0f - sure) * (ta < tb ? ta : tb);
    return t + (1.0f - t) * fade;
}

/* The continuous wall test of a move from p0 by step (|step|^2 = len2),
 * sph_pbf_wall_walk: the share of it that may be taken (1: all). near: a
 * sample was within h at the last density pass, or the solve moved the
 * particle since (the flag of src/sph_pbf.c). No bodies: the OpenCL PBF
 * path refuses them. (The host's shortcuts, the clearance map, the box test
 * and the skipped points, change no result, so the kernel has none.) */
inline float sph_cl_pbf_walk(const float p0[3], const float step[3], float len2, int near,
                             __constant const float *prm, __global const float *bx,
                             __global const uint *bstart, __global const int *bcell, uint bmask, uint nb,
                             __global const float *bpsi, float *plane_share)
{
    *plane_share = 1.0f;
    const float spacing = prm[P_DX];
    const float rc = 0.75f * spacing, margin = 0.75f * (prm[P_H] - rc);
    const float lwalk = (SPH_DIM == 3 ? 0.2f : 0.4f) * spacing;
    if (nb == 0u || !(len2 > 0.0f) || !(near || !(len2 < margin * margin))) return 1.0f;
    const float h2 = prm[P_H] * prm[P_H], rc2 = rc * rc;
    float near2 = h2;
    SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], p0, h2, {
        (void)dx;
        (void)j;
        if (r2 < near2) near2 = r2;
    });
    const int inside = near2 < rc2;
    /* inside: the walls' share of the kernel may not pass slim (the host's
     * comment has why) */
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    float slim = 0.0f;
    if (inside) {
        float s0 = 0.0f;
        SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], p0, h2, {
            (void)dx;
            s0 += bpsi[j] * sph_kernel_w(&k, r2);
        });
        slim = 1.02f * s0;
        if (slim < SPH_PBF_WALL_SHARE * prm[P_RHO0]) slim = SPH_PBF_WALL_SHARE * prm[P_RHO0];
        if (slim > SPH_PBF_WALL_SHARE_MAX * prm[P_RHO0]) slim = SPH_PBF_WALL_SHARE_MAX * prm[P_RHO0];
    }
    float tmax = 1.0f;
    const float reach = rc + 0.25f * spacing;
    if (near2 < reach * reach) {
        const float r0 = sqrt(near2), wgt = r0 <= rc ? 1.0f : (reach - r0) / (0.25f * spacing);
        tmax = 1.0f - wgt * (1.0f - sph_cl_pbf_plane_share(p0, step, prm, bx, bstart, bcell, bmask));
    }
    *plane_share = tmax;
    if (!inside && len2 < lwalk * lwalk) return tmax;
    const float lim2 = inside ? 0.98f * near2 : rc2;
    const int steps = (int)ceil(sqrt(len2) / lwalk);
    const int count = steps > 1 ? steps : 1;
    for (int q = 1; q <= count; ++q) {
        const float t = (float)q / (float)count;
        float p[3] = {p0[0], p0[1], SPH_DIM == 3 ? p0[2] : 0.0f};
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) p[d] += t * step[d];
        int hit = 0;
        if (inside) {
            float m2 = h2, sb = 0.0f;
            SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], p, h2, {
                (void)dx;
                if (r2 < m2) m2 = r2;
                sb += bpsi[j] * sph_kernel_w(&k, r2);
            });
            hit = m2 < lim2 || sb > slim;
        } else {
            SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], p, lim2, {
                (void)dx;
                (void)j;
                (void)r2;
                hit = 1;
            });
        }
        if (hit) {
            const float at = inside ? (float)(q - 1) / (float)count : t;
            return at < tmax ? at : tmax;
        }
    }
    return tmax;
}

/* The predicted step (sph_pbf_predict_range and sph_pbf_predict_particle):
 * v += dt g (Macklin & Mueller 2013, Algorithm 1, line 2), the speed guard,
 * p* = x + dt v (line 3) cut to lmax (the displacement limit, which slows v
 * to match) and by the wall walk (which leaves v). */
__kernel void pbf_predict(__global float *x, __global float *v, uint n, __constant const float *prm, float dt,
                          float lmax, __global const float *bx, __global const uint *bstart,
                          __global const int *bcell, uint bmask, uint nb, __global const uint *near,
                          __global uint *count, __global const float *bpsi)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const float vmax = prm[P_VMAX];
    float xi[3], vi[3], step[3] = {0.0f, 0.0f, 0.0f}, v2 = 0.0f, len2 = 0.0f;
    sph_cl_load(x, i, xi);
    sph_cl_load(v, i, vi);
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        vi[d] += prm[P_GRAVITY + d] * dt;
        v2 += vi[d] * vi[d];
    }
    if (v2 > vmax * vmax) {
        const float s = vmax / sqrt(v2);
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) vi[d] *= s;
        atomic_inc(count + SPH_PBF_C_PREDICT_CLAMPED);
    }
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        step[d] = vi[d] * dt;
        len2 += step[d] * step[d];
    }
    int cut = 0;
    if (len2 > lmax * lmax) {
        const float s = lmax / sqrt(len2);
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
        {
            step[d] *= s;
            vi[d] *= s;
        }
        len2 = lmax * lmax;
        cut = 1;
    }
    float plane = 1.0f;
    const float t =
        sph_cl_pbf_walk(xi, step, len2, near[i] != 0u, prm, bx, bstart, bcell, bmask, nb, bpsi, &plane);
    if (t < 1.0f) {
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) step[d] *= t;
        cut = 1;
    }
    if (plane < 1.0f) SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) vi[d] *= plane;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        x[SPH_DIM * i + d] = xi[d] + step[d];
        v[SPH_DIM * i + d] = vi[d];
    }
    if (cut) atomic_inc(count + SPH_PBF_C_PREDICT_CUT);
}

/* The sort's gather for p, the multipliers' warm start (as dfsph_reorder_p
 * for DFSPH and sph_particles_apply_sort on the host). */
__kernel void pbf_reorder_p(__global const uint *perm, uint n, __global const float *p, __global float *p2)
{
    const uint k = get_global_id(0);
    if (k >= n) return;
    p2[k] = p[perm[k]];
}

/* sph_pbf_solve_begin and sph_pbf_warm_lambda: x0 = p*, lambda_i = c p_i
 * with c = -warm dt^2 / rho0 (the last substep's pressure as a multiplier). */
__kernel void pbf_begin(__global const float *x, __global float *x0, __global const float *p,
                        __global float *lambda, uint n, float c)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) x0[SPH_DIM * i + d] = x[SPH_DIM * i + d];
    lambda[i] = c * p[i];
}

/* e = x_i - x_j and q2 = |e|^2 from the current positions (pair_dx in
 * src/sph_pbf.c), for the pairs a search at x0 found. No initializer
 * lists here or in the pair bodies: their commas would split the
 * arguments of the neighbour macros they are passed through. */
#define SPH_PBF_CURRENT_(xs, j)                                                                              \
    float e[3];                                                                                              \
    float q2 = 0.0f;                                                                                         \
    SPH_CL_UNROLL for (int d_ = 0; d_ < SPH_DIM; ++d_)                                                       \
    {                                                                                                        \
        e[d_] = SPH_CL_MIN_IMAGE(d_, xi[d_] - (xs)[SPH_DIM * (j) + d_]);                                     \
        q2 += e[d_] * e[d_];                                                                                 \
    }
/* The fluid pairs of particle i whose list overflowed: the grid searched
 * again at x0, as sph_pbf_dlambda_one does; BODY sees j, e and q2. */
#define SPH_PBF_FLUID_SEARCH_(BODY)                                                                          \
    SPH_CL_FOR_NEIGHBORS(start, cell, x0, mask, prm[P_INV_CELL], x0i, prm[P_H2], {                           \
        (void)dx;                                                                                            \
        (void)r2;                                                                                            \
        SPH_PBF_CURRENT_(x, j)                                                                               \
        BODY                                                                                                 \
    })
/* The boundary samples within h of x0 (the density kernel's list, or the
 * search where it overflowed), one at a time; BODY sees j, e and q2. */
#define SPH_PBF_WALLS_(BODY)                                                                                 \
    do {                                                                                                     \
        const uint nw_ = bnbr[i];                                                                            \
        if (nw_ <= SPH_BLIST_K) {                                                                            \
            SPH_CL_FOR_LISTED(blist, SPH_BLIST_K, nw_, bx, xi, {                                             \
                const float *e = dx;                                                                         \
                const float q2 = r2;                                                                         \
                BODY                                                                                         \
            });                                                                                              \
        } else {                                                                                             \
            SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], x0i, prm[P_H2], {                  \
                (void)dx;                                                                                    \
                (void)r2;                                                                                    \
                SPH_PBF_CURRENT_(bx, j)                                                                      \
                BODY                                                                                         \
            });                                                                                              \
        }                                                                                                    \
    } while (0)

/* |x_i - x_j|^2 of 8 listed entries, as SPH_CL_DX8 forms it. */
inline float8 sph_cl_pbf_r2_8(__global const float *x, const float xi[3], const uint jl[8])
{
    SPH_CL_DX8(x, xi, jl)
    (void)dz;
    return r2;
}

/* sph_kernel_w on 8 values of r2, 0 from h on as the scalar one (a listed
 * pair may have moved apart since the list was made). */
inline float8 sph_cl_pbf_w8(const sph_kernel_coeffs *k, float8 r2)
{
    return select(sph_cl_kernel_w8(k, r2), (float8)(0.0f), r2 >= k->h2);
}

/* The listed fluid pairs are taken 8 lanes at a time (SPH_CL_LISTED8, as
 * the pressure kernel: each lane the scalar operations, the terms added in
 * list order, so the sums are bitwise the one-at-a-time loop's). Measured
 * (sph_bench --scene dam2d --n 16384 --solver pbf --steps 20, device ms a
 * substep, one-at-a-time -> 8 lanes): see docs/notes.md, 2026-12-22. */

/* rho_i, the step dlambda_i = -C_i / (|grad_i C_i|^2 + sum_j |grad_j C_i|^2
 * + eps) (paper eq. 11, with C_i = rho_i / rho0 - 1, eq. 1, and the
 * gradients of eq. 8 with masses and the boundary volumes psi_b), and the
 * accumulated multiplier kept <= 0 with SPH_CLAMP (sph_pbf_dlambda_one and
 * accumulate in src/sph_pbf.c), Chebyshev-weighted when cheb is set. */
__kernel void pbf_lambda(__global const float *x, __global const float *x0, uint n,
                         __constant const float *prm, __global const uint *start, __global const int *cell,
                         uint mask, __global const float *bx, __global const uint *bstart,
                         __global const int *bcell, uint bmask, __global const float *bpsi,
                         __global const uint *nbr, __global const uint *bnbr, __global const uint *nlist,
                         __global const uint *blist, float vol, float inv_rho0, float eps,
                         __global float *lambda, __global float *dl, __global float *rho_out, float omega,
                         uint cheb, __global float *lprev)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float m = prm[P_MASS];
    float xi[3], x0i[3];
    sph_cl_load(x, i, xi);
    sph_cl_load(x0, i, x0i);
    /* the sums: rho, sum_j |grad_j C_i|^2, grad_i C_i */
    float sum[2 + SPH_DIM];
    SPH_CL_UNROLL for (int t = 0; t < 2 + SPH_DIM; ++t) sum[t] = 0.0f;
    int self = 0;
    const uint nf = nbr[i] + 1;
    if (nf <= SPH_NLIST_K) {
        __global const uint *list = nlist + SPH_NLIST_K * i;
        for (uint c = 0; c < nf; ++c) self |= list[c] == i;
        SPH_CL_LISTED8(list, nf, 2 + SPH_DIM, sum, {
            SPH_CL_DX8(x, xi, jl)
            const float8 gw = vol * sph_cl_grad_factor8(&k, sqrt(r2));
            vstore8(m * sph_cl_pbf_w8(&k, r2), 0, T[0] + c0);
            vstore8(gw * gw * r2, 0, T[1] + c0);
            vstore8(gw * dx, 0, T[2] + c0);
            vstore8(gw * dy, 0, T[3] + c0);
            if (SPH_DIM == 3) vstore8(gw * dz, 0, T[1 + SPH_DIM] + c0);
        })
    } else {
        SPH_PBF_FLUID_SEARCH_({
            sum[0] += m * sph_kernel_w(&k, q2);
            const float gw = vol * sph_kernel_grad_factor(&k, sqrt(q2));
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) sum[2 + d] += gw * e[d];
            sum[1] += gw * gw * q2;
            self |= j == i;
        });
    }
    float rho = sum[0], g[3] = {sum[2], sum[3], SPH_DIM == 3 ? sum[1 + SPH_DIM] : 0.0f};
    if (!self) rho += m * sph_kernel_w(&k, 0.0f); /* the cap left i out of its own cell */
    if (bnbr[i] > 0u)
        SPH_PBF_WALLS_({
            rho += bpsi[j] * sph_kernel_w(&k, q2);
            const float gb = bpsi[j] * inv_rho0 * sph_kernel_grad_factor(&k, sqrt(q2));
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) g[d] += gb * e[d];
        });
    float gi2 = 0.0f;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) gi2 += g[d] * g[d];
    const float step = -(rho * inv_rho0 - 1.0f) / (gi2 + sum[1] + eps);
    const float old = lambda[i];
    float l = old + step;
    if (cheb) { /* Chebyshev weight omega (sph_pbf_omega_next); lprev: two iterations back */
        if (omega != 1.0f) l = omega * (l - lprev[i]) + lprev[i];
        lprev[i] = old;
    }
    if (SPH_CLAMP && l > 0.0f) l = 0.0f; /* the constraint only pushes */
    dl[i] = l - old;
    lambda[i] = l;
    rho_out[i] = rho;
}

/* dp_i = sum_j (lambda_i + lambda_j + s_corr_ij) V grad W_ij (paper eq. 12
 * with s_corr of eq. 13, n = 4) + (lambda_i + lambda_b) sum_b (psi_b /
 * rho0) grad W_ib, lambda_b = lambda_i (SPH_PBF_BMIRROR), from the
 * multipliers l (the warm start's lambda without s_corr, or an iteration's
 * dlambda with it), with_add plus the coarse projection's move in add
 * (solved on the host, src/sph_pbf_coarse.c), cut to lim (sph_pbf_apply_dp), then x_new = x + dp
 * (into the other buffer: every dp from the same positions) and v += dp /
 * dt (the velocity from the position change, Algorithm 1, line 21). */
__kernel void pbf_correct(__global const float *x, __global const float *x0, __global float *xnew,
                          __global float *v, uint n, __constant const float *prm, __global const uint *start,
                          __global const int *cell, uint mask, __global const float *bx,
                          __global const uint *bstart, __global const int *bcell, uint bmask,
                          __global const float *bpsi, __global const uint *nbr, __global const uint *bnbr,
                          __global const uint *nlist, __global const uint *blist, __global const float *l,
                          uint scorr, float scorr_k, float scorr_inv_w, float vol, float inv_rho0, float lim,
                          float inv_dt, __global uint *count, __global const float *add, uint with_add)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    float xi[3], x0i[3];
    sph_cl_load(x, i, xi);
    sph_cl_load(x0, i, x0i);
    const float li = l[i];
    const int with_scorr = scorr && scorr_k != 0.0f; /* pbf_scorr: -k (W_ij / W(0.2 h))^4, 0 with k = 0 */
    float dp[3] = {0.0f, 0.0f, 0.0f};
    const uint nf = nbr[i] + 1;
    if (nf <= SPH_NLIST_K) {
        SPH_CL_LISTED8(nlist + SPH_NLIST_K * i, nf, SPH_DIM, dp, {
            SPH_CL_DX8(x, xi, jl)
            float8 sc = (float8)(0.0f);
            if (with_scorr) {
                const float8 q = sph_cl_pbf_w8(&k, r2) * scorr_inv_w;
                const float8 qq = q * q;
                sc = -scorr_k * qq * qq;
            }
            const float8 s =
                (li + sph_cl_gather8(l, 1u, 0u, jl) + sc) * vol * sph_cl_grad_factor8(&k, sqrt(r2));
            vstore8(s * dx, 0, T[0] + c0);
            vstore8(s * dy, 0, T[1] + c0);
            if (SPH_DIM == 3) vstore8(s * dz, 0, T[SPH_DIM - 1] + c0);
        })
    } else {
        SPH_PBF_FLUID_SEARCH_({
            float sc = 0.0f;
            if (with_scorr) {
                const float q = sph_kernel_w(&k, q2) * scorr_inv_w;
                const float qq = q * q;
                sc = -scorr_k * qq * qq;
            }
            const float s = (li + l[j] + sc) * vol * sph_kernel_grad_factor(&k, sqrt(q2));
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) dp[d] += s * e[d];
        });
    }
    if (bnbr[i] > 0u && li != 0.0f)
        SPH_PBF_WALLS_({
            const float s = SPH_PBF_BMIRROR * li * bpsi[j] * inv_rho0 * sph_kernel_grad_factor(&k, sqrt(q2));
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) dp[d] += s * e[d];
        });
    if (with_add) /* the coarse projection's move, from the same positions (sph_pass_pbf_solve) */
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) dp[d] += add[SPH_DIM * i + d];
    float l2 = 0.0f;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) l2 += dp[d] * dp[d];
    if (l2 > lim * lim) {
        const float s = lim / sqrt(l2);
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) dp[d] *= s;
        atomic_inc(count + SPH_PBF_C_SOLVE_CUT);
    }
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        xnew[SPH_DIM * i + d] = xi[d] + dp[d];
        v[SPH_DIM * i + d] += dp[d] * inv_dt;
    }
}

/* The solve's end: p_i = -rho0 lambda_i / dt^2 (to_p), the next warm start,
 * m / rho_i for the viscosity's pairs (the division the scalar pass makes
 * per pair, the same bits once per particle), and a = 0 for the force
 * kernels that add to it. */
__kernel void pbf_finish(__global const float *lambda, __global float *p, __global float *a, uint n,
                         float to_p, __global const float *rho, __global float *mr,
                         __constant const float *prm)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    p[i] = to_p * lambda[i];
    mr[i] = prm[P_MASS] / rho[i];
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = 0.0f;
}

/* sph_kernel_visc_lap on 8 distances, lane for lane its operations. */
inline float8 sph_cl_pbf_visc_lap8(const sph_kernel_coeffs *k, float8 r)
{
#if SPH_KERNEL == SPH_K_MUELLER
    const float8 l = k->visc_c * (k->h - r);
#else
    const float8 l = -2.0f * sph_cl_grad_factor8(k, r);
#endif
    return select(l, (float8)(0.0f), r >= k->h);
}

/* The current positions of items j0 .. j0 + 7 for the 8-wide search. */
#define SPH_PBF_X_LOAD8_(j0) sph_cl_load8(x, j0, &qx_, &qy_, &qz_)

/* Viscosity by the kernel Laplacian (Mueller 2003, eq. 14) at the solved
 * positions, as sph_viscosity_one: the grid built at x0 searched around the
 * current x (the density kernel's lists hold the pairs at x0), with c the
 * substep's visc_scale * mu (PBF's cap, src/sph_pbf.c). The search is the
 * density kernel's 8-wide one (its cells from the sort's copy, csoa, the
 * candidates' current positions from x), which lists the pairs in the
 * sequential loop's order into vlist; the sum then runs over that list 8
 * lanes at a time, its terms added in list order. Where a bucket is over
 * the cell cap or the list overflows, the sequential search instead. */
__kernel void pbf_viscosity(__global const float *x, __global const float *v, __global const float *rho,
                            uint n, __constant const float *prm, __global const uint *start,
                            __global const int *cell, uint mask, float c, __global float *a,
                            __global const float *mr, __global const int *csoa, uint stride,
                            __global uint *vlist)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float h2 = prm[P_H2], inv_cell = prm[P_INV_CELL], m = prm[P_MASS];
    float xi[3], vi[3], acc[3] = {0.0f, 0.0f, 0.0f};
    sph_cl_load(x, i, xi);
    sph_cl_load(v, i, vi);
    const float px = xi[0], py = xi[1], pz = xi[2];
    const int cx = SPH_CL_CELL(0, px, inv_cell), cy = SPH_CL_CELL(1, py, inv_cell);
    const int cz = SPH_DIM == 3 ? SPH_CL_CELL(2, pz, inv_cell) : 0;
    int over = 0;
    SPH_CL_FOR_CELLS(mask, cx, cy, cz, { over |= start[b_ + 1] - start[b_] > SPH_CELL_CAP; });
    uint count = 0;
    float unused = 0.0f;
    if (!over)
        SPH_CL_SEARCH8(start, SPH_CL_FLUID_MATCH8_, SPH_PBF_X_LOAD8_, mask, SPH_CL_FLUID_W8_, vlist,
                       SPH_NLIST_K, unused, count);
    (void)unused;
    if (!over && count <= SPH_NLIST_K) {
        SPH_CL_LISTED8(vlist + SPH_NLIST_K * i, count, SPH_DIM, acc, {
            const float8 r = sqrt(sph_cl_pbf_r2_8(x, xi, jl));
            const float8 s = sph_cl_gather8(mr, 1u, 0u, jl) * sph_cl_pbf_visc_lap8(&k, r);
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
                vstore8(s * (sph_cl_gather8(v, SPH_DIM, (uint)d, jl) - vi[d]), 0, T[d] + c0);
        })
    } else {
        SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, inv_cell, xi, h2, {
            const float s = mr[j] * sph_kernel_visc_lap(&k, sqrt(r2));
            SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) acc[d] += s * (v[SPH_DIM * j + d] - vi[d]);
        });
    }
    const float ci = c / rho[i];
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] += ci * acc[d];
}

/* The end of the substep (sph_pbf_apply_particle): v += dt a (the force
 * kernels' accelerations at the solved positions), the wall walk of the
 * solve's move from x0, the wall collision (repeated while it still moves
 * the particle, at most 4 times), the speed guard, the near-wall flag for
 * the next predict, and the domain check into keep (keep[n] = 0 ends the
 * list for the prefix sum, as the integrate kernel). */
__kernel void pbf_apply(__global float *x, __global const float *x0, __global float *v,
                        __global const float *a, uint n, float dt, __constant const float *prm,
                        __global uint *keep, __global const float *bx, __global const uint *bstart,
                        __global const int *bcell, uint bmask, uint nb, __global const float *bv,
                        __global const uint *bnbr, __global uint *near_out, __global uint *count,
                        __global const float *bpsi)
{
    const uint i = get_global_id(0);
    if (i == 0) keep[n] = 0u;
    if (i >= n) return;
    const float spacing = prm[P_DX], h = prm[P_H], vmax = prm[P_VMAX];
    float xi[3], vi[3], x0i[3], move[3] = {0.0f, 0.0f, 0.0f}, step2 = 0.0f;
    sph_cl_load(x, i, xi);
    sph_cl_load(v, i, vi);
    sph_cl_load(x0, i, x0i);
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
    {
        vi[d] += a[SPH_DIM * i + d] * dt + 0.0f; /* + 0: the host's XSPH-off term, for its zeros' signs */
        move[d] = xi[d] - x0i[d];
        step2 += move[d] * move[d];
    }
    const int near = bnbr[i] > 0u;
    float plane = 1.0f;
    const float t = sph_cl_pbf_walk(x0i, move, step2, near, prm, bx, bstart, bcell, bmask, nb, bpsi, &plane);
    (void)plane; /* the solve's move: v keeps what the solve gave it, as on the host */
    if (t < 1.0f) {
        step2 = 0.0f;
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d)
        {
            xi[d] = x0i[d] + t * move[d];
            step2 += t * t * move[d] * move[d];
        }
        atomic_inc(count + SPH_PBF_C_APPLY_CUT);
    }
    const float rc = 0.75f * spacing, margin = h - 0.75f * spacing;
    for (int pass = 0; pass < 4; ++pass) {
        const float reach2 = pass ? h * h : step2;
        if (nb == 0u || !(near || !(margin > 0.0f && reach2 < margin * margin)))
            break; /* sph_collide_needed */
        const float before[3] = {xi[0], xi[1], xi[2]};
        float wall[3] = {0.0f, 0.0f, 0.0f}; /* unused: no wall stop under PBF (wall_stop) */
        SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], xi, rc * rc, {
            const float r = sqrt(r2);
            if (r > 1e-6f * spacing) (void)sph_cl_collide(xi, vi, dx, r, r2, rc, bv + SPH_DIM * j, wall, 0);
        });
        int moved = 0;
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) moved |= xi[d] != before[d];
        if (!moved) break;
    }
    float v2 = 0.0f;
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) v2 += vi[d] * vi[d];
    if (v2 > vmax * vmax) { /* the speed guard, after the solve's velocity change */
        const float s = vmax / sqrt(v2);
        SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) vi[d] *= s;
        atomic_inc(count + SPH_PBF_C_APPLY_CLAMPED);
    }
    const float quarter = 0.25f * (h - 0.75f * spacing);
    near_out[i] = (near || step2 > quarter * quarter) ? 1u : 0u; /* see sph_pbf_wall_walk */
#ifdef SPH_PERIODIC /* a periodic axis wraps instead (sph_domain_keep) */
    SPH_CL_UNROLL for (int d = 0; d < SPH_DIM; ++d) xi[d] = sph_cl_wrap_coord(d, xi[d]);
#endif
    keep[i] = sph_cl_store_inside(x, v, i, prm, xi, vi);
}

/* sum over i of max(0, (rho_i - rho0) / rho0) into out[0] (the stats' mean
 * compression, divided by n on the host), by one work-group of L items (a
 * power of two) in a fixed order, so it is the same run after run. */
__kernel void pbf_error(__global const float *rho, uint n, __constant const float *prm, __local float *lsum,
                        __global float *out)
{
    const uint lid = get_local_id(0), L = get_local_size(0);
    const float rho0 = prm[P_RHO0];
    float s = 0.0f;
    for (uint i = lid; i < n; i += L) {
        const float e = (rho[i] - rho0) / rho0;
        if (e > 0.0f) s += e;
    }
    lsum[lid] = s;
    for (uint h = L / 2; h > 0; h >>= 1) {
        barrier(CLK_LOCAL_MEM_FENCE);
        if (lid < h) lsum[lid] += lsum[lid + h];
    }
    if (lid == 0) out[0] = lsum[0];
}

#endif /* SPH_PBF */
