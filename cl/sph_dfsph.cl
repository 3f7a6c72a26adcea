/* SPDX-License-Identifier: MIT */
/* The DFSPH solver (Bender & Koschier 2015) on the device, as the scalar
 * passes of src/sph_dfsph.c (its header comment has the derivation and the
 * notation: k_i = kappa_i / rho_i, factor_i = alpha_i / rho_i) with the
 * per-particle steps from src/sph_formulas.h (sph_dfsph_*), the loops in
 * the scalar order (fluid neighbours as listed by the density kernel, then
 * the boundary samples, each in its own accumulator where the scalar code
 * has one), so the two paths round alike. Only in the program when the
 * world uses SPH_SOLVER_DFSPH (-DSPH_DFSPH).
 *
 * Per substep the host runs: dfsph_factor (after density; a = g, plus the
 * viscosity sum with SPH_VISCOSITY), the effect kernels (add to a), the
 * divergence solve (dfsph_sources in mode 0, then per iteration
 * dfsph_pressure_dv and dfsph_sources again, each followed by dfsph_sum and
 * a read of its one float), the density solve (dfsph_warm, dfsph_pressure_dv
 * with the warm start, then dfsph_sources in mode 1 and the same loop) and
 * dfsph_advect before the shared integrate kernel. With rigid bodies
 * (Akinci et al. 2012 two-way coupling), dfsph_sources uses the samples'
 * velocities, dfsph_body_reaction follows every dfsph_pressure_dv, and
 * dfsph_integrate replaces integrate (it records the collisions with body
 * samples for the host to book). */
#ifdef SPH_DFSPH

/* One fluid neighbour or boundary sample visit with the listed-or-search
 * choice of cl/sph_pressure.cl: lists when they did not overflow. */
#define SPH_DFSPH_FLUID_LOOP_(BODY)                                                                          \
    do {                                                                                                     \
        const uint nf_ = nbr[i] + 1;                                                                         \
        if (nf_ <= SPH_NLIST_K)                                                                              \
            SPH_CL_FOR_LISTED(nlist, SPH_NLIST_K, nf_, x, xi, BODY);                                         \
        else                                                                                                 \
            SPH_CL_FOR_NEIGHBORS(start, cell, x, mask, prm[P_INV_CELL], xi, prm[P_H2], BODY);                \
    } while (0)
#define SPH_DFSPH_WALL_LOOP_(BODY)                                                                           \
    do {                                                                                                     \
        const uint nw_ = bnbr[i];                                                                            \
        if (nw_ <= SPH_BLIST_K)                                                                              \
            SPH_CL_FOR_LISTED(blist, SPH_BLIST_K, nw_, bx, xi, BODY);                                        \
        else                                                                                                 \
            SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], xi, prm[P_H2], BODY);              \
    } while (0)

/* alpha_i / rho_i (section 3.1) as sph_pass_dfsph_factor, and a_i = g, the
 * first non-pressure acceleration; with SPH_VISCOSITY the same loop sums
 * the viscosity term (cl/sph_viscosity.cl), added as sph_pass_viscosity
 * adds it (a = g, then a += (mu / rho_i) sum). */
__kernel void dfsph_factor(__global const float *x, uint n, __constant const float *prm,
                           __global const uint *start, __global const int *cell, uint mask,
                           __global const float *bx, __global const uint *bstart, __global const int *bcell,
                           uint bmask, __global const float *bpsi, __global const float *rho,
                           __global const float *v, __global const uint *nbr, __global const uint *bnbr,
                           __global const uint *nlist, __global const uint *blist, __global float *factor,
                           __global float *a)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float m = prm[P_MASS];
    float xi[3];
    sph_cl_load(x, i, xi);
    float g[3] = {0.0f, 0.0f, 0.0f}, sq = 0.0f;
#ifdef SPH_VISCOSITY
    float vi[3], vacc[3] = {0.0f, 0.0f, 0.0f};
    sph_cl_load(v, i, vi);
#define SPH_DFSPH_VISC_(r) SPH_VISCOSITY_PAIR(vacc, m / rho[j])
#else
#define SPH_DFSPH_VISC_(r) (void)(r)
    (void)v;
#endif
    SPH_DFSPH_FLUID_LOOP_({
        const float r = sqrt(r2);
        const float s = m * sph_kernel_grad_factor(&k, r);
        for (int d = 0; d < SPH_DIM; ++d) {
            g[d] += s * dx[d];
            sq += s * s * dx[d] * dx[d];
        }
        SPH_DFSPH_VISC_(r);
    });
#undef SPH_DFSPH_VISC_
    SPH_DFSPH_WALL_LOOP_({
        const float s = bpsi[j] * sph_kernel_grad_factor(&k, sqrt(r2));
        for (int d = 0; d < SPH_DIM; ++d) g[d] += s * dx[d];
    });
    float den = sq;
    for (int d = 0; d < SPH_DIM; ++d) den += g[d] * g[d];
    factor[i] = sph_dfsph_factor(den, sph_dfsph_factor_eps(prm[P_RHO0], prm[P_H]));
#ifdef SPH_VISCOSITY
    const float c = prm[P_MU] / rho[i];
    for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = prm[P_GRAVITY + d] + c * vacc[d];
#else
    for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = prm[P_GRAVITY + d];
    (void)rho;
#endif
}

/* The sources of both solves and this iteration's k, from D rho_i / Dt =
 * sum_j m (v_i - v_j) . grad W_ij + sum_b psi_b (v_i - v_b) . grad W_ib
 * (as density_rate in src/sph_dfsph.c; Akinci et al. 2012, eq. 4
 * differentiated in time: v_b is a body sample's velocity, 0 for static
 * samples, whose bv is not read while bodies is 0). mode 0, the divergence
 * solve: src = D rho / Dt (clamped, 0 at the surface), k = src factor / dt.
 * mode 1, the density solve: src = rho* - target, K = ksum + src factor /
 * dt^2 (capped) into knext and k = K - ksum; dfsph_pressure_dv commits K
 * into ksum only if the host iterates again, as the scalar loop does. */
__kernel void dfsph_sources(__global const float *x, __global const float *v, uint n,
                            __constant const float *prm, __global const uint *start, __global const int *cell,
                            uint mask, __global const float *bx, __global const uint *bstart,
                            __global const int *bcell, uint bmask, __global const float *bpsi,
                            __global const float *rho, __global const uint *nbr, __global const uint *bnbr,
                            __global const uint *nlist, __global const uint *blist,
                            __global const float *factor, __global const float *ksum, uint mode, float dt,
                            float inv_dt_or_dt2, float k_max, __global float *src, __global float *kk,
                            __global float *knext, __global const float *bv, uint bodies)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float m = prm[P_MASS];
    float xi[3], vi[3];
    sph_cl_load(x, i, xi);
    sph_cl_load(v, i, vi);
    float rate = 0.0f, brate = 0.0f;
    SPH_DFSPH_FLUID_LOOP_({
        const float s = m * sph_kernel_grad_factor(&k, sqrt(r2));
        float dot = 0.0f;
        for (int d = 0; d < SPH_DIM; ++d) dot += (vi[d] - v[SPH_DIM * j + d]) * dx[d];
        rate += s * dot;
    });
    if (bodies)
        SPH_DFSPH_WALL_LOOP_({
            const float s = bpsi[j] * sph_kernel_grad_factor(&k, sqrt(r2));
            float dot = 0.0f;
            for (int d = 0; d < SPH_DIM; ++d) dot += (vi[d] - bv[SPH_DIM * j + d]) * dx[d];
            brate += s * dot;
        });
    else
        SPH_DFSPH_WALL_LOOP_({
            const float s = bpsi[j] * sph_kernel_grad_factor(&k, sqrt(r2));
            float dot = 0.0f;
            for (int d = 0; d < SPH_DIM; ++d) dot += vi[d] * dx[d]; /* (v_i - v_b) with v_b = 0 */
            brate += s * dot;
        });
    rate += brate;
    if (mode == 0u) {
        const uint min_nbrs = SPH_DIM == 3 ? SPH_DFSPH_MIN_NEIGHBORS_3D : SPH_DFSPH_MIN_NEIGHBORS_2D;
        const float s = sph_dfsph_divergence_source(rate, nbr[i] + 1u + bnbr[i], min_nbrs);
        src[i] = s;
        kk[i] = sph_dfsph_divergence_k(s, factor[i], inv_dt_or_dt2, k_max);
    } else {
        const float s = sph_dfsph_density_source(rho[i], rate, dt, prm[P_RHO0]);
        const float K = sph_dfsph_density_ksum(ksum[i], s, factor[i], inv_dt_or_dt2, k_max);
        src[i] = s;
        knext[i] = K;
        kk[i] = K - ksum[i];
    }
}

/* The pressure velocity change (1) of src/sph_dfsph.c with this
 * iteration's k: dv_i = -dt sum_j m (k_i + k_j) grad W_ij
 * - dt sum_b psi_b k_i grad W_ib. Reads only k and x of the neighbours, so
 * v is updated in place; commit != 0 also takes the density solve's new sum
 * (ksum = knext). */
__kernel void dfsph_pressure_dv(__global const float *x, __global float *v, uint n,
                                __constant const float *prm, __global const uint *start,
                                __global const int *cell, uint mask, __global const float *bx,
                                __global const uint *bstart, __global const int *bcell, uint bmask,
                                __global const float *bpsi, __global const uint *nbr,
                                __global const uint *bnbr, __global const uint *nlist,
                                __global const uint *blist, __global const float *kk, float dt, uint commit,
                                __global float *ksum, __global const float *knext)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float m = prm[P_MASS];
    float xi[3];
    sph_cl_load(x, i, xi);
    const float ki = kk[i];
    float dv[3] = {0.0f, 0.0f, 0.0f};
    SPH_DFSPH_FLUID_LOOP_({
        const float ks = ki + kk[j];
        if (ks != 0.0f) {
            const float s = -dt * m * ks * sph_kernel_grad_factor(&k, sqrt(r2));
            for (int d = 0; d < SPH_DIM; ++d) dv[d] += s * dx[d];
        }
    });
    if (ki != 0.0f) {
        const float ki_dt = dt * ki;
        SPH_DFSPH_WALL_LOOP_({
            const float s = -ki_dt * bpsi[j] * sph_kernel_grad_factor(&k, sqrt(r2));
            for (int d = 0; d < SPH_DIM; ++d) dv[d] += s * dx[d];
        });
    }
    for (int d = 0; d < SPH_DIM; ++d) v[SPH_DIM * i + d] += dv[d];
    if (commit) ksum[i] = knext[i];
}

/* Two-way coupling (Akinci et al. 2012, eq. 13-14): the reaction of (1)'s
 * boundary term on the bodies, as boundary_pressure_dv in src/sph_dfsph.c.
 * Per listed body sample b (ascending sorted index), after each
 * dfsph_pressure_dv with the same k: acc_b += m k_i psi_b grad W_ib (x_i -
 * x_b) over the fluid particles i with k_i != 0 within h, in ascending i,
 * the order in which the scalar loop over particles adds them (its
 * per-sample sum, w->dfsph_bforce). Ascending i: the 3^dim cells' hash
 * buckets, each once, in ascending order (the sort keeps every bucket
 * contiguous and the buckets in order), keeping the particles whose cell
 * is one of those cells; so the sums round as on the host and the host
 * books acc in sample order once per substep. */
__kernel void dfsph_body_reaction(__global const uint *samples, uint count, __constant const float *prm,
                                  __global const float *x, __global const uint *start,
                                  __global const int *cell, uint mask, __global const float *bx,
                                  __global const float *bpsi, __global const float *kk, __global float *acc)
{
    const uint s = get_global_id(0);
    if (s >= count) return;
    const uint b = samples[s];
    const sph_kernel_coeffs k = sph_cl_coeffs(prm);
    const float m = prm[P_MASS], h2 = prm[P_H2], inv_cell = prm[P_INV_CELL], psi = bpsi[b];
    float xb[3];
    sph_cl_load(bx, b, xb);
    const int cx = sph_cl_cell_coord(xb[0], inv_cell), cy = sph_cl_cell_coord(xb[1], inv_cell);
    const int cz = SPH_DIM == 3 ? sph_cl_cell_coord(xb[2], inv_cell) : 0;
    uint buckets[27];
    int nbk = 0;
    for (int oz = -SPH_CL_ZR; oz <= SPH_CL_ZR; ++oz)
        for (int oy = -1; oy <= 1; ++oy)
            for (int ox = -1; ox <= 1; ++ox) {
                const uint h = sph_cell_hash(cx + ox, cy + oy, cz + oz, mask, SPH_DIM);
                int at = nbk; /* insertion into the sorted list, once */
                while (at > 0 && buckets[at - 1] > h) --at;
                if (at > 0 && buckets[at - 1] == h) continue;
                for (int q = nbk; q > at; --q) buckets[q] = buckets[q - 1];
                buckets[at] = h;
                ++nbk;
            }
    float f[3];
    for (int d = 0; d < SPH_DIM; ++d) f[d] = acc[SPH_DIM * s + d];
    uint left[27]; /* the neighbour cap, per cell of the 3^dim (SPH_CL_FOR_NEIGHBORS) */
    for (int c = 0; c < 27; ++c) left[c] = SPH_CELL_CAP;
    for (int q = 0; q < nbk; ++q) {
        const uint e = start[buckets[q] + 1];
        for (uint j = start[buckets[q]]; j < e; ++j) {
            int out = abs(cell[3 * j] - cx) > 1u || abs(cell[3 * j + 1] - cy) > 1u;
#if SPH_DIM == 3 /* in 2D every z is 0 */
            out = out || abs(cell[3 * j + 2] - cz) > 1u;
#endif
            if (out) continue; /* a hash collision: a cell outside the 3^dim */
            const int oc = (cell[3 * j] - cx + 1) + 3 * (cell[3 * j + 1] - cy + 1) +
                           (SPH_DIM == 3 ? 9 * (cell[3 * j + 2] - cz + 1) : 0);
            if (left[oc] == 0u) continue; /* items of one cell come in sorted order: its first ones taken */
            --left[oc];
            const float kj = kk[j];
            if (kj == 0.0f) continue;         /* the scalar pass skips the boundary loop of k_i = 0 */
            float dx[3] = {0.0f, 0.0f, 0.0f}; /* x_j - x_b, as the scalar loop's dx */
            float r2 = 0.0f;
            for (int d = 0; d < SPH_DIM; ++d) {
                dx[d] = x[SPH_DIM * j + d] - xb[d];
                r2 += dx[d] * dx[d];
            }
            if (r2 >= h2) continue;
            const float c = sph_dfsph_body_reaction(m, kj, psi * sph_kernel_grad_factor(&k, sqrt(r2)));
            for (int d = 0; d < SPH_DIM; ++d) f[d] += c * dx[d];
        }
    }
    for (int d = 0; d < SPH_DIM; ++d) acc[SPH_DIM * s + d] = f[d];
}

/* The integrate kernel (cl/sph_integrate.cl) for a DFSPH world with bodies:
 * the same step, plus the booking of the wall collision's reaction on the
 * bodies that src/sph_passes_scalar.c (sph_wall_collide with book) does in
 * the scalar advection, so fluid plus body momentum is conserved (Akinci
 * et al. 2012, eq. 13-14, for the collision's impulse). Each collision
 * with a body sample appends a record (particle i, its collision number c,
 * sample b, force): the host sorts them by (i, c), the scalar loop's order,
 * and books them; cap records at most (*count counts them all). */
__kernel void dfsph_integrate(__global float *x, __global float *v, __global const float *a, uint n, float dt,
                              __constant const float *prm, __global uint *keep, __global const float *bx,
                              __global const uint *bstart, __global const int *bcell, uint bmask, uint nb,
                              __global const float *bv, __global const int *owner, __global uint *clamped,
                              float inv_dt, uint cap, __global uint *count, __global uint *rec)
{
    const uint i = get_global_id(0);
    if (i == 0) keep[n] = 0u;
    if (i >= n) return;
    float xi[3] = {0.0f, 0.0f, 0.0f}, vi[3] = {0.0f, 0.0f, 0.0f};
    (void)sph_cl_advance(x, v, a, i, dt, prm[P_VMAX], clamped, xi, vi); /* bodies: every particle searches */
    uint hits = 0u;
    for (int pass = 0; nb > 0u && pass <= 1; ++pass) { /* the bodies' samples, then the static walls */
        const float rc = 0.75f * prm[P_DX];
        float wall[3] = {0.0f, 0.0f, 0.0f};
        SPH_CL_FOR_SAMPLES(bstart, bcell, bx, bmask, prm[P_INV_CELL], xi, rc * rc, {
            const float r = sqrt(r2);
            if (r > 1e-6f * prm[P_DX] && (owner[j] < 0) == (pass == 1)) {
                const float vn = sph_cl_collide(xi, vi, dx, r, r2, rc, bv + SPH_DIM * j, wall, owner[j] < 0);
                if (vn < 0.0f) { /* moved into the sample: a body's is recorded for booking */
                    const uint slot = pass == 0 ? atomic_inc(count) : cap;
                    for (int d = 0; d < SPH_DIM; ++d)
                        if (slot < cap)
                            rec[6 * slot + 3 + d] =
                                as_uint(sph_collision_reaction(prm[P_MASS], vn, r2, dx[d], inv_dt));
                    if (slot < cap) {
                        rec[6 * slot] = i;
                        rec[6 * slot + 1] = hits;
                        rec[6 * slot + 2] = j;
                    }
                    hits += pass == 0 ? 1u : 0u;
                }
            }
        });
        sph_cl_wall_stop(vi, wall);
    }
    const uint inside = sph_cl_store_inside(x, v, i, prm, xi, vi);
    keep[i] = inside;
}

/* The density solve's start: v* = v + dt a, and the warm start k0 (half the
 * last substep's pressure) in ksum and k. */
__kernel void dfsph_warm(__global float *v, __global const float *a, __global const float *rho,
                         __global const float *p, __global const float *factor, uint n, float dt,
                         __global float *ksum, __global float *kk)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    for (int d = 0; d < SPH_DIM; ++d) v[SPH_DIM * i + d] += dt * a[SPH_DIM * i + d];
    const float k0 = sph_dfsph_warm_k(p[i], rho[i], factor[i]);
    ksum[i] = k0;
    kk[i] = k0;
}

/* Before the shared integrate kernel: the displacement guard on v*
 * (counted in *clamped), p = ksum rho^2 (the next warm start and the
 * queries' pressure) and a = 0, so integrate only moves, collides and checks
 * the domain, as the scalar advect calls sph_integrate_particle with a = 0. */
__kernel void dfsph_advect(__global float *v, __global float *a, __global const float *rho,
                           __global const float *ksum, __global float *p, uint n, float dt, float step_max,
                           __global uint *clamped)
{
    const uint i = get_global_id(0);
    if (i >= n) return;
    float v2 = 0.0f;
    for (int d = 0; d < SPH_DIM; ++d) v2 += v[SPH_DIM * i + d] * v[SPH_DIM * i + d];
    const float s = sph_dfsph_step_scale(v2, dt, step_max);
    if (s > 0.0f) {
        for (int d = 0; d < SPH_DIM; ++d) v[SPH_DIM * i + d] *= s;
        atomic_inc(clamped);
    }
    p[i] = ksum[i] * rho[i] * rho[i];
    for (int d = 0; d < SPH_DIM; ++d) a[SPH_DIM * i + d] = 0.0f;
}

/* The sort's gather for p, which only DFSPH carries from one substep to
 * the next (the warm start; WCSPH's density kernel recomputes it): sorted
 * slot k takes unsorted particle perm[k]'s, as the reorder kernel does for
 * x, v and the ids (and sph_particles_apply_sort on the host). */
__kernel void dfsph_reorder_p(__global const uint *perm, uint n, __global const float *p, __global float *p2)
{
    const uint k = get_global_id(0);
    if (k >= n) return;
    p2[k] = p[perm[k]];
}

/* sum of src over [0, n) into out[0], by one work-group of L items (a power
 * of two): item l sums l, l + L, l + 2L, ... in order, then a fixed tree in
 * local memory. The order of every addition is fixed by n and L alone, so
 * the result does not depend on how the device schedules the work: the
 * solve's convergence test, and with it the whole run, is deterministic.
 * In double where the device has it (SPH_DFSPH_FP64), as the scalar solve
 * sums in double: the mean errors then agree with the host's to float
 * precision and the solves stop at the same iteration. */
#ifdef SPH_DFSPH_FP64
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
typedef double sph_dfsph_acc;
#else
typedef float sph_dfsph_acc;
#endif
__kernel void dfsph_sum(__global const float *src, uint n, __local sph_dfsph_acc *lsum,
                        __global sph_dfsph_acc *out)
{
    const uint lid = get_local_id(0), L = get_local_size(0);
    sph_dfsph_acc s = 0.0f;
    for (uint i = lid; i < n; i += L) s += (sph_dfsph_acc)src[i];
    lsum[lid] = s;
    for (uint h = L / 2; h > 0; h >>= 1) {
        barrier(CLK_LOCAL_MEM_FENCE);
        if (lid < h) lsum[lid] += lsum[lid + h];
    }
    if (lid == 0) out[0] = lsum[0];
}

#endif /* SPH_DFSPH */
