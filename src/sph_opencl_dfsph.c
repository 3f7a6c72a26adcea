/* SPDX-License-Identifier: MIT */
/* SPH_SOLVER_DFSPH on the OpenCL backend: the host side of cl/sph_dfsph.cl
 * (the factor, the divergence and density solves, the body reaction and
 * the advection's collision booking). */
#include "sph_opencl_internal.h"

#include <stdlib.h>
#include <string.h>

/* ---- SPH_SOLVER_DFSPH (cl/sph_dfsph.cl; the scalar passes are src/sph_dfsph.c) ----
 *
 * The passes follow the scalar ones step for step; each solver iteration
 * is the pressure velocity change, the sources and the sum of the sources,
 * then a blocking read of that one float, which the host turns into the
 * mean error exactly as the scalar solve does (in double, divided by n)
 * and tests against the tolerance. The sum is a fixed-order tree in one
 * work-group (dfsph_sum), so it and every decision taken on it are the same
 * run after run. It is a float sum where the scalar path sums in double: the
 * mean errors differ in the last bits, which can move a solve that ends
 * right at its tolerance by one iteration (tests/test_opencl.c compares). */

void sph_cl_pass_dfsph_factor(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = sph_cl_state(w);
    if (w->n == 0) return;
    sph_cl_set_args(w, st, K_DFSPH_FACTOR, "mummmummmummmmmmmmm", st->x, w->n, st->params, st->start,
                    st->cell, st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->rho,
                    st->v, st->nbr, st->bnbr, st->nlist, st->blist, st->dfactor, st->a);
    sph_cl_run(w, st, K_DFSPH_FACTOR, SPH_PASS_DFSPH_FACTOR, w->n, sph_cl_group_for(st, K_DFSPH_FACTOR));
}

/* The sources (mode 0: divergence, 1: density) and their sum: returns the
 * sum of src over the particles, read back (blocking). */
static double dfsph_sources(sph_world *w, cl_state *st, int pass, unsigned mode, float dt, float inv,
                            float k_max)
{
    const uint32_t n = w->n;
    if (n == 0 || st->failed) return 0.0;
    sph_cl_set_args(w, st, K_DFSPH_SOURCES, "mmummmummmummmmmmmmufffmmmmu", st->x, st->v, n, st->params,
                    st->start, st->cell, st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1,
                    st->bpsi, st->rho, st->nbr, st->bnbr, st->nlist, st->blist, st->dfactor, st->dksum, mode,
                    (double)dt, (double)inv, (double)k_max, st->dsrc, st->dk, st->dknext, st->bv,
                    (cl_uint)(w->body_live > 0));
    sph_cl_run(w, st, K_DFSPH_SOURCES, pass, n, sph_cl_group_for(st, K_DFSPH_SOURCES));
    const size_t L = sph_cl_group_for(st, K_DFSPH_SUM);
    sph_cl_set_args(w, st, K_DFSPH_SUM, "mulm", st->dsrc, n,
                    L * (st->fp64 ? sizeof(cl_double) : sizeof(cl_float)), st->dsum);
    sph_cl_run(w, st, K_DFSPH_SUM, pass, L, L);
    double sum = 0.0;
    float sumf = 0.0f;
    sph_cl_read(w, st, st->dsum, st->fp64 ? (void *)&sum : (void *)&sumf, st->fp64 ? sizeof sum : sizeof sumf,
                CL_TRUE);
    return st->fp64 ? sum : (double)sumf;
}

/* (1) of src/sph_dfsph.c with st->dk; commit: ksum = knext too. */
static void dfsph_pressure_dv(sph_world *w, cl_state *st, int pass, float dt, unsigned commit)
{
    if (w->n == 0) return;
    sph_cl_set_args(w, st, K_DFSPH_DV, "mmummmummmummmmmmfumm", st->x, st->v, w->n, st->params, st->start,
                    st->cell, st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->nbr,
                    st->bnbr, st->nlist, st->blist, st->dk, (double)dt, commit, st->dksum, st->dknext);
    sph_cl_run(w, st, K_DFSPH_DV, pass, w->n, sph_cl_group_for(st, K_DFSPH_DV));
    if (w->body_live && st->nlisted) { /* the same k's reaction on the bodies' samples */
        sph_cl_set_args(w, st, K_DFSPH_BODY_REACTION, "mummmmummmm", st->bsamples, st->nlisted, st->params,
                        st->x, st->start, st->cell, st->table - 1, st->bx, st->bpsi, st->dk, st->dbforce);
        sph_cl_run(w, st, K_DFSPH_BODY_REACTION, pass, st->nlisted, 0);
    }
}

/* With bodies, the solves' reaction per listed sample (summed on the device
 * over both solves, as src/sph_dfsph.c sums w->dfsph_bforce) is read back
 * and booked in sample order, as sph_bodies_book_reaction does. */
static void dfsph_book_reaction(sph_world *w, cl_state *st)
{
    if (!w->body_live || !st->nlisted) return;
    const size_t d = sph_dim(w);
    sph_cl_read(w, st, st->dbforce, st->force_host, st->nlisted * d * sizeof(float), CL_TRUE);
    if (st->failed) return;
    for (uint32_t k = 0; k < st->nlisted; ++k) {
        float f[3] = {0.0f, 0.0f, 0.0f};
        memcpy(f, st->force_host + d * k, d * sizeof(float));
        sph_body_add_sample_force(w, st->sample_host[k], f);
    }
}

static int rec_order(const void *pa, const void *pb)
{
    const uint32_t *a = (const uint32_t *)pa, *b = (const uint32_t *)pb;
    if (a[0] != b[0]) return a[0] < b[0] ? -1 : 1;
    return a[1] < b[1] ? -1 : (a[1] > b[1] ? 1 : 0);
}

/* The advection of a DFSPH world with bodies (dfsph_integrate): the
 * integrate kernel's step plus a record of each collision with a body
 * sample, booked here in the scalar advection's order (particles
 * ascending, each one's collisions in search order), as sph_wall_collide
 * books them with book set. Collisions are rare (none at rest spacing), so
 * the read is a few records. */
void sph_cl_dfsph_integrate_bodies(sph_world *w, cl_state *st, float dt)
{
    const int P = SPH_PASS_DENSITY_SOLVE;
    const cl_uint zero = 0u;
    sph_cl_write(w, st, st->dreccount, &zero, sizeof zero);
    sph_cl_set_args(w, st, K_DFSPH_INTEGRATE, "mmmufmmmmmuummmfumm", st->x, st->v, st->a, w->n, (double)dt,
                    st->params, st->keep, st->bx, st->bstart, st->bcell, w->bgrid.table_mask, w->nb, st->bv,
                    st->bowner, st->clamped, (double)(1.0f / dt), st->drec_cap, st->dreccount, st->drec);
    sph_cl_run(w, st, K_DFSPH_INTEGRATE, P, w->n, 0);
    cl_uint count = 0u;
    sph_cl_read(w, st, st->dreccount, &count, sizeof count, CL_TRUE);
    if (st->failed) return;
    if (count > st->drec_cap) {
        sph_log(&w->log, SPH_LOG_WARN,
                "OpenCL DFSPH: %u wall collisions with body samples in one substep, %u booked",
                (unsigned)count, (unsigned)st->drec_cap);
        count = st->drec_cap;
    }
    if (count == 0u) return;
    sph_cl_read(w, st, st->drec, st->drec_host, (size_t)count * 6u * sizeof(cl_uint), CL_TRUE);
    if (st->failed) return;
    qsort(st->drec_host, count, 6u * sizeof(uint32_t), rec_order);
    const size_t d = sph_dim(w);
    for (uint32_t r = 0; r < count; ++r) {
        const uint32_t *rec = st->drec_host + 6u * r;
        float f[3] = {0.0f, 0.0f, 0.0f};
        memcpy(f, rec + 3, d * sizeof(float));
        sph_body_add_sample_force(w, rec[2], f);
    }
}

/* As sph_pass_divergence_solve: dt from the device's reductions, then
 * Algorithm 3 until mean dt (D rho / Dt) / rho0 <= the tolerance. */
void sph_cl_pass_divergence_solve(sph_world *w, sph_substep_info *info)
{
    cl_state *st = sph_cl_state(w);
    const int P = SPH_PASS_DIVERGENCE_SOLVE;
    float v2 = 0.0f, a2 = 0.0f;
    if (!sph_cl_reduce_limits(w, st, info, P, &v2, &a2)) return;
    const float dt = sph_integrate_dt(w, v2, a2, info); /* sets w->substep_dt */
    const float tol = w->def.solver_divergence_tolerance, inv_dt = 1.0f / dt;
    const float k_max = sph_dfsph_pressure_cap(w->max_speed, w->rho0);
    const uint32_t max_it = w->def.solver_max_iterations;
    const uint32_t min_it =
        max_it < SPH_DFSPH_MIN_DIVERGENCE_ITERATIONS ? max_it : SPH_DFSPH_MIN_DIVERGENCE_ITERATIONS;
    const double n = (double)w->n;
    if (w->body_live && st->nlisted)
        sph_cl_fill_zero(w, st, st->dbforce, st->nlisted * sph_dim(w) * sizeof(float), P);
#define SPH_DIV_ERR_(sum) (w->n ? (float)((sum) / n * (double)dt / (double)w->rho0) : 0.0f)
    float err = SPH_DIV_ERR_(dfsph_sources(w, st, P, 0u, dt, inv_dt, k_max));
    uint32_t it = 0;
    while ((err > tol || it < min_it) && it < max_it && !st->failed) {
        dfsph_pressure_dv(w, st, P, dt, 0u);
        err = SPH_DIV_ERR_(dfsph_sources(w, st, P, 0u, dt, inv_dt, k_max));
        ++it;
    }
#undef SPH_DIV_ERR_
    sph_cl_harvest(st);
    info->divergence_iterations += it;
    info->divergence_solve_error = err;
    if (err > tol) info->unconverged++;
    st->host_valid = 0;
    if (st->failed) info->nonfinite = 1; /* logged; the step is rolled back */
}

/* As sph_pass_density_solve: v* = v + dt a, the warm start, Algorithm 2
 * until mean compression <= the tolerance (at least twice), then the
 * advection of the integrate kernel with a = 0. */
void sph_cl_pass_density_solve(sph_world *w, sph_substep_info *info)
{
    cl_state *st = sph_cl_state(w);
    const int P = SPH_PASS_DENSITY_SOLVE;
    const uint32_t n = w->n;
    const float dt = w->substep_dt; /* chosen by the divergence solve pass */
    if (n > 0) {
        sph_cl_set_args(w, st, K_DFSPH_WARM, "mmmmmufmm", st->v, st->a, st->rho, st->p, st->dfactor, n,
                        (double)dt, st->dksum, st->dk);
        sph_cl_run(w, st, K_DFSPH_WARM, P, n, 0);
        /* The scalar pass skips this when no k0 is positive; with every k 0
         * it adds exactly 0 to each v, so running it always costs one sweep
         * (a fresh world's first substep) and saves a read. */
        dfsph_pressure_dv(w, st, P, dt, 0u);
    }
    const float tol = w->def.solver_density_tolerance, inv_dt2 = 1.0f / (dt * dt);
    const float k_max = sph_dfsph_pressure_cap(w->max_speed, w->rho0);
    const uint32_t max_it = w->def.solver_max_iterations;
    const uint32_t min_it =
        max_it < SPH_DFSPH_MIN_DENSITY_ITERATIONS ? max_it : SPH_DFSPH_MIN_DENSITY_ITERATIONS;
    const double nd = (double)n;
#define SPH_DENS_ERR_(sum) (n ? (float)((sum) / nd / (double)w->rho0) : 0.0f)
    float err = SPH_DENS_ERR_(dfsph_sources(w, st, P, 1u, dt, inv_dt2, k_max));
    uint32_t it = 0;
    while ((err > tol || it < min_it) && it < max_it && !st->failed) {
        dfsph_pressure_dv(w, st, P, dt, 1u);
        err = SPH_DENS_ERR_(dfsph_sources(w, st, P, 1u, dt, inv_dt2, k_max));
        ++it;
    }
#undef SPH_DENS_ERR_
    info->density_iterations += it;
    info->density_solve_error = err;
    if (err > tol) info->unconverged++;
    dfsph_book_reaction(w, st);
    st->post_vmax2 = 0.0f;
    st->post_v2sum = 0.0;
    if (n == 0) return;
    const cl_uint zero = 0u;
    sph_cl_write(w, st, st->clamped, &zero, sizeof zero);
    sph_cl_set_args(w, st, K_DFSPH_ADVECT, "mmmmmuffm", st->v, st->a, st->rho, st->dksum, st->p, n,
                    (double)dt, (double)(SPH_DFSPH_MAX_STEP * w->dx), st->clamped);
    sph_cl_run(w, st, K_DFSPH_ADVECT, P, n, 0);
    sph_cl_advance(w, st, info, dt, P);
}
