/* SPDX-License-Identifier: MIT */
/* The OpenCL backend's host mirror: the host arrays are a cache of the
 * device's (host_valid says which fields match; a query syncs only those),
 * the id ranks rebuilt from the device's ids, uploads after host changes and
 * body moves, the params buffer, the rollback copy and the step's stats. */
#include "sph_opencl_internal.h"

#include <math.h>
#include <string.h>

/* Rebuilds rank_slot (and drops removed ids from rank_id) from the ids the
 * device holds: the device only reorders and removes, so every device id is
 * in rank_id. w->slot_map is the scratch. */
static void rebuild_ranks(sph_world *w, cl_state *st)
{
    const uint32_t m = st->rank_n, n = w->n;
    for (uint32_t r = 0; r < m; ++r) w->rank_slot[r] = UINT32_MAX;
    for (uint32_t s = 0; s < n; ++s) {
        uint32_t lo = 0, hi = m;
        while (lo < hi) {
            const uint32_t mid = lo + (hi - lo) / 2;
            if (w->rank_id[mid] < w->id[s])
                lo = mid + 1;
            else
                hi = mid;
        }
        if (lo < m) w->rank_slot[lo] = s;
    }
    /* the ranks the device dropped left the domain: their events (no position) */
    const uint32_t reason = w->ev_reason;
    w->ev_reason = SPH_REMOVED_OUT_OF_DOMAIN;
    for (uint32_t r = 0; w->events && r < m; ++r)
        if (w->rank_slot[r] == UINT32_MAX) sph_event_record(w, r, UINT32_MAX);
    w->ev_reason = reason;
    uint32_t out = 0;
    for (uint32_t r = 0; r < m; ++r) {
        if (w->rank_slot[r] == UINT32_MAX) continue;
        w->rank_id[out] = w->rank_id[r];
        sph_pd_move(w, out, r); /* the game data rides with its rank */
        w->rank_slot[out++] = w->rank_slot[r];
    }
    st->rank_n = out;
}

void sph_cl_sync_to_host(const sph_world *cw, unsigned fields)
{
    sph_world *w = (sph_world *)cw; /* the host arrays are a cache of the device's */
    cl_state *st = sph_cl_state(w);
    const size_t n = w->n, d = (size_t)w->dim;
    const unsigned need = fields & ~st->host_valid & SPH_FIELD_ALL;
    if (!st->ids_stale && !need) return;
    st->failed = 0;
    if (st->ids_stale) sph_cl_read(w, st, st->id, w->id, n * sizeof(cl_uint), CL_FALSE);
    if (need & SPH_FIELD_X) sph_cl_read(w, st, st->x, w->x, n * d * sizeof(float), CL_FALSE);
    if (need & SPH_FIELD_V) sph_cl_read(w, st, st->v, w->v, n * d * sizeof(float), CL_FALSE);
    if (need & SPH_FIELD_RHO) sph_cl_read(w, st, st->rho, w->rho, n * sizeof(float), CL_FALSE);
    if (need & SPH_FIELD_P) sph_cl_read(w, st, st->p, w->p, n * sizeof(float), CL_FALSE);
    clFinish(st->q);
    if (st->failed) return; /* logged; the host keeps its old copy */
    if (st->ids_stale) {
        rebuild_ranks(w, st);
        st->ids_stale = 0;
    }
    st->host_valid |= need;
}

/* The sorted boundary as the host holds it: positions, volumes, adhesion
 * factors (while adhesion is on), the hash table, sample velocities and
 * owners, and for bodies the list of their samples (ascending sorted index)
 * and the bodies' friction. The caller waits for the writes. */
static void upload_boundary(sph_world *w, cl_state *st)
{
    const size_t d = (size_t)w->dim, nb = w->nb;
    uint32_t listed = 0;
    for (uint32_t b = 0; b < w->nb && w->nbs; ++b)
        if (w->bbody[b] >= 0 && listed < w->bscap) st->sample_host[listed++] = b;
    st->nlisted = listed;
    for (uint32_t s = 0; s < w->body_cap; ++s) st->friction_host[s] = w->bodies[s].friction;
    sph_cl_write(w, st, st->bx, w->bx, nb * d * sizeof(float));
    sph_cl_write(w, st, st->bpsi, w->bpsi, nb * sizeof(float));
    sph_cl_write(w, st, st->bcell, w->bgrid.cell, nb * 3 * sizeof(cl_int));
    sph_cl_write(w, st, st->bstart, w->bgrid.cell_start, ((size_t)st->btable + 1) * sizeof(cl_uint));
    if (st->bbeta) sph_cl_write(w, st, st->bbeta, w->bbeta, nb * sizeof(float));
    sph_cl_write(w, st, st->bv, w->bv, nb * d * sizeof(float));
    sph_cl_write(w, st, st->bowner, w->bbody, nb * sizeof(cl_int));
    sph_cl_write(w, st, st->bsamples, st->sample_host, listed * sizeof(cl_uint));
    sph_cl_write(w, st, st->bfriction, st->friction_host, (size_t)w->body_cap * sizeof(float));
}

/* Bodies moved (each substep, and at a rollback): the boundary goes up, the
 * particles stay on the device. The wait lets the host re-place the samples
 * next substep (the writes read the host arrays) and is the one sync the
 * bodies add per substep besides the force read. It also waits for the
 * substep's sort, so the host-timed body samples pass shows the sort's
 * device time too (0.7 ms against 0.2 ms without the wait in the 16k dam
 * break), while ms/step was no lower without it (two runs each). */
void sph_cl_boundary_moved(sph_world *w)
{
    cl_state *st = sph_cl_state(w);
    upload_boundary(w, st);
    clFinish(st->q);
}

/* Particles or boundary changed on the host: make the host complete, then
 * upload everything (adds and removals are rare next to steps). */
void sph_cl_host_changed(sph_world *w)
{
    cl_state *st = sph_cl_state(w);
    sph_cl_sync_to_host(w, SPH_FIELD_ALL);
    const size_t n = w->n, d = (size_t)w->dim;
    st->failed = 0;
    sph_cl_write(w, st, st->x, w->x, n * d * sizeof(float));
    sph_cl_write(w, st, st->v, w->v, n * d * sizeof(float));
    sph_cl_write(w, st, st->rho, w->rho, n * sizeof(float));
    sph_cl_write(w, st, st->p, w->p, n * sizeof(float));
    sph_cl_write(w, st, st->id, w->id, n * sizeof(cl_uint));
    upload_boundary(w, st);
    clFinish(st->q); /* the host may change its arrays right after */
    st->host_valid = SPH_FIELD_ALL;
    st->ids_stale = 0;
    st->rank_n = w->n;
}

void sph_cl_save_state(sph_world *w)
{
    cl_state *st = sph_cl_state(w);
    const size_t n = w->n, d = (size_t)w->dim;
    st->failed = 0;
    memset(st->timer_s, 0, sizeof st->timer_s);
    memset(st->pass_s, 0, sizeof st->pass_s);
    const int P = SPH_PASS_SORT; /* counted with the sort: it is per-step bookkeeping */
    sph_cl_copy(w, st, st->x, st->sx, n * d * sizeof(float), P);
    sph_cl_copy(w, st, st->v, st->sv, n * d * sizeof(float), P);
    sph_cl_copy(w, st, st->rho, st->srho, n * sizeof(float), P);
    sph_cl_copy(w, st, st->p, st->sp, n * sizeof(float), P);
    sph_cl_copy(w, st, st->id, st->sid, n * sizeof(cl_uint), P);
    st->save_n = w->n;
    st->save_host_valid = st->host_valid;
    st->save_ids_stale = st->ids_stale;
    st->save_rank_n = st->rank_n;
}

void sph_cl_restore_state(sph_world *w)
{
    cl_state *st = sph_cl_state(w);
    const size_t n = st->save_n, d = (size_t)w->dim;
    st->failed = 0;
    const int P = SPH_PASS_INTEGRATE;
    sph_cl_copy(w, st, st->sx, st->x, n * d * sizeof(float), P);
    sph_cl_copy(w, st, st->sv, st->v, n * d * sizeof(float), P);
    sph_cl_copy(w, st, st->srho, st->rho, n * sizeof(float), P);
    sph_cl_copy(w, st, st->sp, st->p, n * sizeof(float), P);
    sph_cl_copy(w, st, st->sid, st->id, n * sizeof(cl_uint), P);
    clFinish(st->q);
    sph_cl_harvest(st);
    w->n = st->save_n;
    st->host_valid = st->save_host_valid;
    st->ids_stale = st->save_ids_stale;
    st->rank_n = st->save_rank_n;
}

void sph_cl_finish_step(sph_world *w)
{
    cl_state *st = sph_cl_state(w);
    clFinish(st->q);
    sph_cl_harvest(st);
    w->stats.kinetic_energy = (float)(0.5 * (double)w->mass * st->post_v2sum);
    w->stats.max_speed = sqrtf(st->post_vmax2);
    uint32_t k = 0;
    for (int t = 0; t < T_COUNT && k < SPH_MAX_DEVICE_KERNELS; ++t) {
        if (t == K_DEBUG || (t < K_COUNT && !st->k[t])) continue; /* not in this program */
        w->stats.device_kernel_names[k] = sph_cl_kernel_names[t];
        w->stats.device_kernel_seconds[k++] = st->timer_s[t];
    }
    w->stats.device_kernel_count = k;
    if (st->profiling)
        for (int p = 0; p < SPH_PASS_COUNT; ++p) {
            if (p == SPH_PASS_BODY_SAMPLES) continue; /* a host pass: the driver's time stays */
            w->stats.pass_seconds[p] = w->stats.pass_enabled[p] ? st->pass_s[p] : 0.0;
        }
}

/* cl/sph_common.cl, P_*: the host's own coefficients, bitwise (at create,
 * and again when sph_world_set_gravity changes def.gravity) */
void sph_cl_upload_params(sph_world *w, cl_state *st)
{
    const sph_kernel_coeffs *k = &w->kern;
    const float prm[26] = {k->h,
                           k->h2,
                           k->inv_h,
                           k->w_c,
                           k->grad_c,
                           k->visc_c,
                           k->eps_r,
                           w->mass,
                           w->rho0,
                           w->eos_stiff,
                           w->def.viscosity,
                           w->def.gravity[0],
                           w->def.gravity[1],
                           w->def.gravity[2],
                           w->grid.inv_cell,
                           w->def.domain_min[0],
                           w->def.domain_min[1],
                           w->def.domain_min[2],
                           w->def.domain_max[0],
                           w->def.domain_max[1],
                           w->def.domain_max[2],
                           w->dx,
                           w->contact_stiff,
                           w->max_speed,
                           w->def.surface_tension,
                           w->def.adhesion};
    sph_cl_write(w, st, st->params, prm, sizeof prm);
    clFinish(st->q); /* the write reads prm, which lives in this frame */
}

sph_status sph_cl_params_changed(sph_world *w)
{
    cl_state *st = sph_cl_state(w);
    st->failed = 0;
    sph_cl_upload_params(w, st);
    return st->failed ? SPH_ERR_BACKEND_UNAVAILABLE : SPH_OK;
}
