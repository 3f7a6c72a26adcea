/* SPDX-License-Identifier: MIT */
/* Surface tension and adhesion on the SIMD backend: the scalar reference
 * passes of sph_passes_surface.c (Akinci, Akinci & Teschner 2013) over SIMD
 * lanes, on the backend's threads.
 *
 * Like the pressure and viscosity passes (sph_simd_passes.c), each runs full
 * lanes over a particle's compact neighbour list of this substep, which the
 * density pass built (sph_neighbors.c): fluid entries for the normals and
 * the cohesion, the boundary entries after them for the adhesion, so the
 * neighbour sets are exactly the scalar passes' (the same r^2 < h^2 test on
 * the same r^2). The kernels are sph_formulas.h's, written with the wide ops
 * term for term (sph_simd_formulas.h); only the order of the sums differs
 * (lane partial sums, then a fixed lane tree), so results agree with the
 * scalar path to rounding (tests/test_simd.c states the tolerance).
 *
 * Work is split into the backend's fixed chunks and every particle writes
 * only its own normal and acceleration, so a step is bitwise the same on any
 * number of threads. A particle whose list overflowed takes the scalar
 * per-particle function of the same pass.
 *
 * The normals live in w->normals as one array per axis (component k of n_j
 * at normals[k * cap + j]), so the cohesion pass gathers them like any other
 * per-particle field; nothing outside the surface passes reads them.
 *
 * Bodies: the adhesion pass, like the scalar one, only accelerates the
 * fluid; the bodies get the opposite of each sample's adhesion in the
 * (scalar, sequential) body-forces pass, so the coupling is unchanged. */
#include "sph_simd.h"
#include "sph_simd_formulas.h"

#ifndef SPH_EFFECTS_COMPILED_OUT /* the benchmark build without the effects' code */

/* Scaled normals, eq. 5: n_i = h sum_j (m / rho_j) grad W_ij (self included,
 * as in the scalar pass: its x_ij is 0). */
static void normals_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const wide_kernel k = wide_kernel_make(&w->kern);
    const int dim = (int)sph_dim(w);
    const size_t cap = w->cap;
    const sph_wf hm = wf_splat(w->h * w->mass);
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        for (uint32_t i = i0; i < i1; ++i) {
            if (s->nf[i] == SPH_NBR_OVERFLOW) {
                sph_normals_one(w, i, cap, 1);
                continue;
            }
            const size_t base = s->off[i];
            const int32_t *nj = s->nj + base;
            const uint32_t fpad = s->fpad[i];
            sph_wf acc[3] = {k.zero, k.zero, k.zero};
            for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
                const sph_wf f = wf_mul(wf_div(hm, wf_gather(w->rho, nj + q)),
                                        wide_grad(&k, wide_list_r(s->ndx, base + q, dim)));
                for (int d = 0; d < dim; ++d)
                    acc[d] = wf_add(acc[d], wf_mul(f, wf_load(s->ndx[d] + base + q)));
            }
            for (int d = 0; d < dim; ++d) w->normals[(size_t)d * cap + i] = wf_hsum(acc[d]);
        }
    }
}

void sph_simd_normals(sph_world *w, sph_substep_info *info)
{
    (void)info;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    sph_tasks_run(s->tasks, normals_task, chunk_count(w), w);
}

/* Cohesion and curvature, eqs. 1, 4 and 6, divided by m_i:
 *   a_i += sum_j K_ij ( -gamma m C(r_ij) x_ij / r_ij - gamma (n_i - n_j) ),
 *   K_ij = 2 rho0 / (rho_i + rho_j),
 * over j != i (r > 1e-6 h, as the scalar pass). Padding entries (j = i,
 * r = h) add exactly 0. */
static void surface_tension_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const wide_surface ws = wide_surface_make(w->dim, w->h);
    const int dim = (int)sph_dim(w);
    const size_t cap = w->cap;
    const float gamma = w->def.surface_tension;
    const sph_wf two_rho0 = wf_splat(2.0f * w->rho0), neg_gm = wf_splat(-gamma * w->mass);
    const sph_wf vgamma = wf_splat(gamma);
    const float *ns[3] = {w->normals, w->normals + cap, w->normals + (dim == 3 ? 2 * cap : 0)};
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        for (uint32_t i = i0; i < i1; ++i) {
            if (s->nf[i] == SPH_NBR_OVERFLOW) {
                sph_surface_tension_one(w, i, cap, 1);
                continue;
            }
            const size_t base = s->off[i];
            const int32_t *nj = s->nj + base;
            const uint32_t fpad = s->fpad[i];
            const sph_wf rho_i = wf_splat(w->rho[i]);
            sph_wf ni[3], acc[3] = {ws.zero, ws.zero, ws.zero};
            for (int d = 0; d < dim; ++d) ni[d] = wf_splat(ns[d][i]);
            for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
                const sph_wf r = wide_list_r(s->ndx, base + q, dim);
                const sph_wf kij = wf_div(two_rho0, wf_add(rho_i, wf_gather(w->rho, nj + q)));
                const sph_wf coh = wf_div(wf_mul(neg_gm, wide_cohesion(&ws, r)), r);
                const sph_wm other = wf_lt(ws.eps_r, r); /* j != i: coh is 0/0 for the self entry */
                for (int d = 0; d < dim; ++d) {
                    const sph_wf curv = wf_mul(vgamma, wf_sub(ni[d], wf_gather(ns[d], nj + q)));
                    const sph_wf t = wf_mul(kij, wf_sub(wf_mul(coh, wf_load(s->ndx[d] + base + q)), curv));
                    acc[d] = wf_add(acc[d], wf_select(other, t, ws.zero));
                }
            }
            for (int d = 0; d < dim; ++d) w->a[(size_t)dim * i + d] += wf_hsum(acc[d]);
        }
    }
}

void sph_simd_surface_tension(sph_world *w, sph_substep_info *info)
{
    (void)info;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    sph_tasks_run(s->tasks, surface_tension_task, chunk_count(w), w);
}

/* Adhesion to boundary samples, eq. 7, divided by m_i:
 *   a_i -= sum_b beta_b psi_b A(r_ib) x_ib / r_ib,
 * over the list's boundary entries (padding: j = 0, r = h, adds 0). */
static void adhesion_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const wide_surface ws = wide_surface_make(w->dim, w->h);
    const int dim = (int)sph_dim(w);
    const sph_wf neg_beta = wf_splat(-w->def.adhesion);
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        for (uint32_t i = i0; i < i1; ++i) {
            if (s->nf[i] == SPH_NBR_OVERFLOW) {
                sph_adhesion_one(w, i);
                continue;
            }
            if (!s->nbd[i]) continue; /* most particles: no wall within h */
            const size_t base = s->off[i];
            const int32_t *nj = s->nj + base;
            const uint32_t fpad = s->fpad[i], bend = fpad + s->nbd[i];
            sph_wf acc[3] = {ws.zero, ws.zero, ws.zero};
            for (uint32_t q = fpad; q < bend; q += SPH_WF_LANES) {
                const sph_wf f =
                    wide_adhesion_factor(&ws, neg_beta, wf_gather(w->bbeta, nj + q),
                                         wf_gather(w->bpsi, nj + q), wide_list_r(s->ndx, base + q, dim));
                for (int d = 0; d < dim; ++d)
                    acc[d] = wf_add(acc[d], wf_mul(f, wf_load(s->ndx[d] + base + q)));
            }
            for (int d = 0; d < dim; ++d) w->a[(size_t)dim * i + d] += wf_hsum(acc[d]);
        }
    }
}

void sph_simd_adhesion(sph_world *w, sph_substep_info *info)
{
    (void)info;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    sph_tasks_run(s->tasks, adhesion_task, chunk_count(w), w);
}

#endif /* SPH_EFFECTS_COMPILED_OUT */
