/* SPDX-License-Identifier: MIT */
/* The OpenCL backend's integration (cl/sph_integrate.cl) and the reductions
 * around it (cl/sph_reduce.cl): reduce_pre before dt (max compression, |v|,
 * |a|, neighbour counts), the step, reduce_post after it (max speed, kinetic
 * energy, kept count, NaN flag) and the compaction of the particles that
 * left the domain. Every solver ends its substep here. */
#include "sph_opencl_internal.h"

#include <math.h>
#include <string.h>

static float bits_float(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

/* Runs a reduction kernel and reads the REDUCE_GROUPS x REDUCE_WORDS words back (blocking). */
static int reduce(const sph_world *w, cl_state *st, int kid, int pass)
{
    sph_cl_run(w, st, kid, pass, (size_t)REDUCE_GROUPS * st->local, st->local);
    sph_cl_read(w, st, st->partial, st->partial_host, REDUCE_GROUPS * REDUCE_WORDS * sizeof(uint32_t),
                CL_TRUE);
    sph_cl_harvest(st);
    return !st->failed;
}

/* The reductions before a substep's dt (cl/sph_reduce.cl, reduce_pre): max
 * compression, the neighbour count and the particles the neighbour cap bit
 * into info, the largest |v|^2 and |a|^2 out. 0 after a failure
 * (info->nonfinite set). */
int sph_cl_reduce_limits(sph_world *w, cl_state *st, sph_substep_info *info, int pass, float *out_v2,
                         float *out_a2)
{
    const uint32_t n = w->n;
    const size_t L = st->local;
    float err = 0.0f, a2 = 0.0f, v2 = 0.0f;
    uint64_t pairs = 0;
    uint32_t capped = 0;
    if (n > 0) {
        sph_cl_set_args(w, st, K_REDUCE_PRE, "mmmmmumlllm", st->rho, st->nbr, st->capped, st->a, st->v, n,
                        st->params, 3 * L * sizeof(cl_float), L * sizeof(cl_float), L * sizeof(cl_uint),
                        st->partial);
        if (!reduce(w, st, K_REDUCE_PRE, pass)) {
            info->nonfinite = 1;
            return 0;
        }
        for (uint32_t g = 0; g < REDUCE_GROUPS; ++g) {
            const uint32_t *o = st->partial_host + REDUCE_WORDS * g;
            err = fmaxf(err, bits_float(o[0]));
            a2 = fmaxf(a2, bits_float(o[1]));
            v2 = fmaxf(v2, bits_float(o[2]));
            pairs += o[3];
            capped += o[4];
        }
    }
    info->max_density_error = err;
    info->neighbor_pairs = pairs;
    info->neighbor_capped = capped;
    *out_v2 = v2;
    *out_a2 = a2;
    return 1;
}

/* x += dt (v + dt a) with the guards and the wall collision (cl/sph_integrate.cl),
 * the reductions after it and the removal of particles that left the
 * domain. The caller zeroed st->clamped (the DFSPH advect counts into it
 * first). */
void sph_cl_advance(sph_world *w, cl_state *st, sph_substep_info *info, float dt, int pass)
{
    const uint32_t n = w->n;
    if (pass == SPH_PASS_DENSITY_SOLVE && w->body_live > 0)
        sph_cl_dfsph_integrate_bodies(w, st,
                                      dt); /* DFSPH with bodies: the step plus the collisions' booking */
    else {
        sph_cl_set_args(w, st, K_INTEGRATE, "mmmufmmmmmuummummm", st->x, st->v, st->a, n, (double)dt,
                        st->params, st->keep, st->bx, st->bstart, st->bcell, w->bgrid.table_mask, w->nb,
                        st->bv, st->bowner, (cl_uint)(w->body_live > 0), st->clamped, st->bnbr, st->blist);
        sph_cl_run(w, st, K_INTEGRATE, pass, n, 0);
    }
    cl_uint clamped = 0u;
    sph_cl_read(w, st, st->clamped, &clamped, sizeof clamped, CL_TRUE);
    info->speed_clamped += clamped;
    sph_cl_finish_advance(w, st, info, pass);
}

void sph_cl_finish_advance(sph_world *w, cl_state *st, sph_substep_info *info, int pass)
{
    const uint32_t n = w->n;
    const size_t L = st->local;
    sph_cl_set_args(w, st, K_REDUCE_POST, "mmmulllm", st->x, st->v, st->keep, n, 3 * L * sizeof(cl_float),
                    L * sizeof(cl_float), L * sizeof(cl_uint), st->partial);
    if (!reduce(w, st, K_REDUCE_POST, pass)) {
        info->nonfinite = 1;
        return;
    }
    float vmax2 = 0.0f;
    double v2sum = 0.0;
    uint32_t kept = 0, bad = 0;
    for (uint32_t g = 0; g < REDUCE_GROUPS; ++g) {
        const uint32_t *o = st->partial_host + REDUCE_WORDS * g;
        vmax2 = fmaxf(vmax2, bits_float(o[0]));
        v2sum += (double)bits_float(o[1]);
        kept += o[2];
        bad |= o[3];
    }
    info->max_speed = sqrtf(vmax2);
    st->post_vmax2 = vmax2;
    st->post_v2sum = v2sum;
    st->host_valid = 0;
    if (bad) {
        info->nonfinite = 1; /* the driver restores the saved state */
        return;
    }
    if (kept < n) { /* some left the domain: move the rest down, in order */
        sph_cl_scan(w, st, st->keep, n + 1, pass);
        sph_cl_set_args(w, st, K_COMPACT, "mummmmmmmmmm", st->keep, n, st->x, st->v, st->rho, st->p, st->id,
                        st->x2, st->v2, st->rho2, st->p2, st->id2);
        sph_cl_run(w, st, K_COMPACT, pass, n, 0);
        sph_cl_swap_mem(&st->x, &st->x2);
        sph_cl_swap_mem(&st->v, &st->v2);
        sph_cl_swap_mem(&st->rho, &st->rho2);
        sph_cl_swap_mem(&st->p, &st->p2);
        sph_cl_swap_mem(&st->id, &st->id2);
        st->ids_stale = 1;
        w->stats.removed_out_of_domain += n - kept;
        w->n = kept;
        w->stats.particle_count = kept;
    }
    if (st->failed) info->nonfinite = 1;
}

void sph_cl_pass_integrate(sph_world *w, sph_substep_info *info)
{
    cl_state *st = sph_cl_state(w);
    float v2 = 0.0f, a2 = 0.0f;
    if (!sph_cl_reduce_limits(w, st, info, SPH_PASS_INTEGRATE, &v2, &a2)) return;
    const float dt = sph_integrate_dt(w, v2, a2, info); /* the CFL sees bodies' speeds too */
    st->post_vmax2 = 0.0f;
    st->post_v2sum = 0.0;
    if (w->n == 0) return;
    const cl_uint zero = 0u;
    sph_cl_write(w, st, st->clamped, &zero, sizeof zero);
    sph_cl_advance(w, st, info, dt, SPH_PASS_INTEGRATE);
}
