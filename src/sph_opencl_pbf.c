/* SPDX-License-Identifier: MIT */
/* SPH_SOLVER_PBF on the OpenCL backend: the host side of cl/sph_pbf.cl.
 * Position Based Fluids after Macklin & Mueller 2013 ("Position Based
 * Fluids", ACM TOG 32(4)); src/sph_pbf.c is the reference these passes
 * follow step for step, and its header comment has the math.
 *
 * Everything but the coarse projection runs on the device; the host picks
 * dt and reads a few words a substep:
 *   predict  reduce_pre for the largest |v|^2 (one read), dt from
 *            sph_pbf_substep_dt as the scalar pass, then pbf_predict
 *            (gravity, speed guard, displacement limit, wall walk)
 *   sort, density   the shared kernels at p* (pbf_reorder_p moves p, the
 *            warm start, with its particle; the density kernel leaves p)
 *   solve    pbf_begin, with def.pbf_coarse the coarse projection (x and
 *            rho read, solved on the host by sph_pbf_coarse.c, the moves
 *            written to a), the warm start's pbf_correct with those moves
 *            added (one move from the same positions), then per iteration
 *            pbf_lambda and pbf_correct (positions ping-pong between x and
 *            x2: a Jacobi step reads every position from one buffer),
 *            pbf_finish (p from lambda, a = 0) and pbf_error; no read
 *   forces   pbf_viscosity (the scalar pass's search at the solved
 *            positions, 8 wide as the density kernel's), the shared effect kernels (over the density
 *            kernel's lists, the pairs at p*: the scalar passes search
 *            again, so with surface tension or adhesion the paths differ
 *            by more than rounding)
 *   apply    reduce_pre for the largest |a|^2 (the next dt's force limit)
 *            and the stats, pbf_apply (v += dt a, the wall walk of the
 *            solve's move, collisions, speed guard, domain), then the
 *            shared reductions and compaction; the counters and the error
 *            sum come back with that read.
 * Live bodies are refused (sph_world_add_body says so): the solve's body
 * reaction and the apply's collision booking are not ported. */
#include "sph_opencl_internal.h"

#include <math.h>
#include <string.h>

#define PBF_COUNTERS 5u /* cl/sph_pbf.cl, SPH_PBF_C_* */

static cl_state *pbf_state(const sph_world *w) { return (cl_state *)w->backend_state; }

sph_status sph_cl_pbf_buffers(sph_world *w, cl_state *st)
{
    const size_t cap = w->cap, d = sph_dim(w);
    st->px0 = sph_cl_make_buffer(w, st, cap * d * sizeof(float));
    st->plambda = sph_cl_make_buffer(w, st, cap * sizeof(float));
    st->pdl = sph_cl_make_buffer(w, st, cap * sizeof(float));
    /* Chebyshev's multipliers two iterations back; one float when off, a valid argument */
    st->plprev = sph_cl_make_buffer(w, st, (w->def.pbf_chebyshev > 0.0f ? cap : 1u) * sizeof(float));
    st->pnear = sph_cl_make_buffer(w, st, cap * sizeof(cl_uint));
    st->pcount = sph_cl_make_buffer(w, st, PBF_COUNTERS * sizeof(cl_uint));
    st->perr = sph_cl_make_buffer(w, st, 2 * sizeof(float));
    st->pvlist = sph_cl_make_buffer(w, st, cap * st->nlist_k * sizeof(cl_uint));
    if (st->failed) return SPH_ERR_OUT_OF_MEMORY; /* logged */
    /* near-wall "search" until a density pass says otherwise, as the host's
     * w->near_wall starts; the multipliers and a start at 0 */
    const cl_uint one = 1u;
    if (clEnqueueFillBuffer(st->q, st->pnear, &one, sizeof one, 0, cap * sizeof(cl_uint), 0, NULL, NULL) !=
        CL_SUCCESS)
        return SPH_ERR_OUT_OF_MEMORY;
    sph_cl_fill_zero(w, st, st->plambda, cap * sizeof(float), -1);
    sph_cl_fill_zero(w, st, st->a, cap * d * sizeof(float), -1);
    return st->failed ? SPH_ERR_OUT_OF_MEMORY : SPH_OK;
}

void sph_cl_pbf_predict(sph_world *w, sph_substep_info *info)
{
    cl_state *st = pbf_state(w);
    const int P = SPH_PASS_PBF_PREDICT;
    sph_substep_info before; /* reduce_pre's other figures are the apply's to report */
    memset(&before, 0, sizeof before);
    float v2 = 0.0f, a2 = 0.0f;
    if (!sph_cl_reduce_limits(w, st, &before, P, &v2, &a2)) {
        info->nonfinite = 1;
        return;
    }
    const float dt = sph_pbf_substep_dt(w, v2); /* sets substep_dt and the viscosity cap */
    sph_cl_fill_zero(w, st, st->pcount, PBF_COUNTERS * sizeof(cl_uint), P);
    if (w->n == 0) return;
    const float lmax = sph_pbf_max_step(w);
    sph_cl_set_args(w, st, K_PBF_PREDICT, "mmumffmmmuummm", st->x, st->v, w->n, st->params, (double)dt,
                    (double)lmax, st->bx, st->bstart, st->bcell, w->bgrid.table_mask, w->nb, st->pnear,
                    st->pcount, st->bpsi);
    sph_cl_run(w, st, K_PBF_PREDICT, P, w->n, 0);
    st->host_valid = 0;
}

/* One pbf_correct from the multipliers l (with s_corr or not), then the
 * new positions swapped in. */
static void correct(sph_world *w, cl_state *st, cl_mem l, unsigned scorr, float lim, float inv_dt,
                    unsigned with_add)
{
    const float vol = w->mass / w->rho0, inv_rho0 = 1.0f / w->rho0;
    sph_cl_set_args(w, st, K_PBF_CORRECT, "mmmmummmummmummmmmmuffffffmmu", st->x, st->px0, st->x2, st->v,
                    w->n, st->params, st->start, st->cell, st->table - 1, st->bx, st->bstart, st->bcell,
                    st->btable - 1, st->bpsi, st->nbr, st->bnbr, st->nlist, st->blist, l, scorr,
                    (double)w->pbf_scorr_k, (double)w->pbf_scorr_inv_w, (double)vol, (double)inv_rho0,
                    (double)lim, (double)inv_dt, st->pcount, st->a, with_add);
    sph_cl_run(w, st, K_PBF_CORRECT, SPH_PASS_PBF_SOLVE, w->n, sph_cl_group_for(st, K_PBF_CORRECT));
    cl_mem t = st->x;
    st->x = st->x2;
    st->x2 = t;
}

void sph_cl_pbf_solve(sph_world *w, sph_substep_info *info)
{
    cl_state *st = pbf_state(w);
    const int P = SPH_PASS_PBF_SOLVE;
    const uint32_t n = w->n;
    const float dt = w->substep_dt, inv_dt = 1.0f / dt, inv_dt2 = inv_dt * inv_dt;
    if (n == 0) {
        info->density_iterations += sph_pbf_iterations(w);
        return;
    }
    /* the warm start (sph_pbf_warm_lambda): its correction always runs; with
     * every p 0 it moves nothing, and skipping it would cost a read */
    const float c = -w->def.pbf_warm_start * dt * dt / w->rho0;
    sph_cl_set_args(w, st, K_PBF_BEGIN, "mmmmuf", st->x, st->px0, st->p, st->plambda, n, (double)c);
    sph_cl_run(w, st, K_PBF_BEGIN, P, n, 0);
    const float lim = sph_pbf_correction_cap(w, inv_dt); /* sph_pbf_apply_dp's cap */
    unsigned coarse = 0;
    if (w->coarse.phi) { /* def.pbf_coarse: the projection on the host, its moves added to the warm start's */
        const size_t d = sph_dim(w);
        sph_cl_read(w, st, st->x, w->x, (size_t)n * d * sizeof(float), CL_FALSE);
        sph_cl_read(w, st, st->rho, w->rho, (size_t)n * sizeof(float), CL_TRUE);
        if (!st->failed && sph_pbf_coarse_solve(w)) {
            sph_pbf_coarse_displace(w, 0, n, 0);
            sph_cl_write(w, st, st->a, w->a, (size_t)n * d * sizeof(float));
            coarse = 1;
        }
        info->coarse_iterations += w->coarse.iterations;
    }
    const uint32_t iters = sph_pbf_iterations(w); /* after the projection: it may double them */
    info->density_iterations += iters;
    correct(w, st, st->plambda, 0u, lim, inv_dt, coarse);
    const float vol = w->mass / w->rho0, inv_rho0 = 1.0f / w->rho0;
    const cl_uint cheb = w->def.pbf_chebyshev > 0.0f;
    float omega = 1.0f;
    for (uint32_t it = 0; it < iters; ++it) {
        omega = sph_pbf_omega_next(w, it, omega);
        sph_cl_set_args(w, st, K_PBF_LAMBDA, "mmummmummmummmmmfffmmmfum", st->x, st->px0, n, st->params,
                        st->start, st->cell, st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1,
                        st->bpsi, st->nbr, st->bnbr, st->nlist, st->blist, (double)vol, (double)inv_rho0,
                        (double)w->pbf_eps, st->plambda, st->pdl, st->rho, (double)omega, cheb, st->plprev);
        sph_cl_run(w, st, K_PBF_LAMBDA, P, n, sph_cl_group_for(st, K_PBF_LAMBDA));
        correct(w, st, st->pdl, 1u, lim, inv_dt, 0u);
    }
    const float to_p = -w->rho0 * inv_dt2;
    sph_cl_set_args(w, st, K_PBF_FINISH, "mmmufmmm", st->plambda, st->p, st->a, n, (double)to_p, st->rho,
                    st->mr, st->params);
    sph_cl_run(w, st, K_PBF_FINISH, P, n, 0);
    const size_t L = sph_cl_group_for(st, K_PBF_ERROR);
    sph_cl_set_args(w, st, K_PBF_ERROR, "mumlm", st->rho, n, st->params, L * sizeof(cl_float), st->perr);
    sph_cl_run(w, st, K_PBF_ERROR, P, L, L);
    st->host_valid = 0;
}

void sph_cl_pbf_viscosity(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = pbf_state(w);
    if (w->n == 0) return;
    const float c = w->visc_scale * w->def.viscosity; /* over rho_i in the kernel, as sph_viscosity_one */
    sph_cl_set_args(w, st, K_PBF_VISCOSITY, "mmmummmufmmmum", st->x, st->v, st->rho, w->n, st->params,
                    st->start, st->cell, st->table - 1, (double)c, st->a, st->mr, st->csoa, st->soa_stride,
                    st->pvlist);
    sph_cl_run(w, st, K_PBF_VISCOSITY, SPH_PASS_VISCOSITY, w->n, sph_cl_group_for(st, K_PBF_VISCOSITY));
}

void sph_cl_pbf_apply(sph_world *w, sph_substep_info *info)
{
    cl_state *st = pbf_state(w);
    const int P = SPH_PASS_PBF_APPLY;
    const uint32_t n = w->n;
    /* the solve's last densities (max compression), the neighbour stats,
     * and the force kernels' largest |a| for the next substep's dt */
    float v2 = 0.0f, a2 = 0.0f;
    if (!sph_cl_reduce_limits(w, st, info, P, &v2, &a2)) return;
    w->pbf_amax = sqrtf(a2);
    st->post_vmax2 = 0.0f;
    st->post_v2sum = 0.0;
    if (n == 0) return;
    sph_cl_set_args(w, st, K_PBF_APPLY, "mmmmufmmmmmuummmmm", st->x, st->px0, st->v, st->a, n,
                    (double)w->substep_dt, st->params, st->keep, st->bx, st->bstart, st->bcell,
                    w->bgrid.table_mask, w->nb, st->bv, st->bnbr, st->pnear, st->pcount, st->bpsi);
    sph_cl_run(w, st, K_PBF_APPLY, P, n, 0);
    /* in queue order: done when the reductions' blocking read returns */
    sph_cl_read(w, st, st->pcount, st->pcount_host, PBF_COUNTERS * sizeof(cl_uint), CL_FALSE);
    sph_cl_read(w, st, st->perr, st->perr_host, sizeof(float), CL_FALSE);
    sph_cl_finish_advance(w, st, info, P);
    if (st->failed) return; /* info->nonfinite is set */
    const uint32_t *c = st->pcount_host;
    info->speed_clamped += c[0] + c[4];
    info->displacement_limited += c[1] + c[2] + c[3];
    info->density_solve_error = (float)((double)st->perr_host[0] / (double)n);
}
