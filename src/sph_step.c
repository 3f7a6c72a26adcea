/* SPDX-License-Identifier: MIT */
/* The step driver: composes the pipeline from the effects, runs substeps
 * until the caller's dt is covered (or the substep cap is reached), times
 * each pass, and rolls the world back if a NaN/Inf appears. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

/* The pipeline is the backend's passes for what the scene asks for: a
 * disabled effect has no entry, so it costs nothing per substep. */
static void add_pass(sph_world *w, int *n, sph_pass id)
{
    const sph_backend_impl *b = w->impl;
    w->pass_ids[*n] = id;
    w->passes[(*n)++] = b->passes[id] ? b->passes[id] : sph_backend_scalar_impl.passes[id];
}

/* Every solver's neighbour search: the sort, the bodies' samples at this
 * substep's pose, the density (with the SIMD path's lists). */
static void add_sort_density(sph_world *w, int *n)
{
    add_pass(w, n, SPH_PASS_SORT);
    if (w->body_live) add_pass(w, n, SPH_PASS_BODY_SAMPLES);
    add_pass(w, n, SPH_PASS_DENSITY);
}

/* The non-pressure passes, which add to a (WCSPH's pressure pass, which
 * writes a, comes after the normals: `first`, else SPH_PASS_COUNT), then
 * the body forces (drag on the fluid, adhesion's reaction on the bodies;
 * it clears the bodies' forces, to which the DFSPH and PBF solves' reaction
 * is added later) and the XSPH blend of this substep's v. */
static void add_force_passes(sph_world *w, int *n, sph_pass first)
{
    const uint32_t fx = w->def.effects;
#ifndef SPH_EFFECTS_COMPILED_OUT
    if (fx & SPH_EFFECT_SURFACE_TENSION) add_pass(w, n, SPH_PASS_NORMALS);
#endif
    if (first != SPH_PASS_COUNT) add_pass(w, n, first);
    if (fx & SPH_EFFECT_VISCOSITY) add_pass(w, n, SPH_PASS_VISCOSITY);
#ifndef SPH_EFFECTS_COMPILED_OUT
    if (fx & SPH_EFFECT_SURFACE_TENSION) add_pass(w, n, SPH_PASS_SURFACE_TENSION);
    if ((fx & SPH_EFFECT_ADHESION) && w->nb) add_pass(w, n, SPH_PASS_ADHESION);
#endif
    if (w->body_live) add_pass(w, n, SPH_PASS_BODY_FORCES);
    if (fx & SPH_EFFECT_XSPH) add_pass(w, n, SPH_PASS_XSPH);
}

void sph_pipeline_compose(sph_world *w)
{
    int n = 0;
    if (w->def.solver == SPH_SOLVER_PBF) {
        /* Macklin & Mueller 2013, Algorithm 1 (src/sph_pbf.c): predict, then
         * neighbours on the predicted positions, the constraint iterations,
         * and the non-pressure forces at the solved positions, applied to v
         * at the end of the substep (the next substep's first forces). */
        add_pass(w, &n, SPH_PASS_PBF_PREDICT); /* dt, v += dt g, x = p* */
        add_sort_density(w, &n);               /* at p* */
        add_pass(w, &n, SPH_PASS_PBF_SOLVE);
        add_force_passes(w, &n, SPH_PASS_COUNT);
        add_pass(w, &n, SPH_PASS_PBF_APPLY); /* v += dt a + xsph, collisions, bodies, domain */
    } else if (w->def.solver == SPH_SOLVER_DFSPH) {
        /* Bender & Koschier 2015, Algorithm 1, with the divergence solve of
         * the previous step's end moved to this substep (after the sort and
         * the density, as the paper's loop has it). It runs after the
         * non-pressure accelerations are summed, so those see the velocity
         * before the correction (the paper's order has them after it); this
         * keeps every backend's force passes valid as they are (SIMD's
         * viscosity reads the copy of v its sort made), and the correction,
         * the prediction and the density solve share one dt. */
        add_sort_density(w, &n);                    /* rho (its EOS pressure is unused) */
        add_pass(w, &n, SPH_PASS_DFSPH_FACTOR);     /* alpha, and a = gravity */
        add_force_passes(w, &n, SPH_PASS_COUNT);    /* XSPH blends the velocities the solves start from */
        add_pass(w, &n, SPH_PASS_DIVERGENCE_SOLVE); /* dt, then v made divergence-free */
        add_pass(w, &n, SPH_PASS_DENSITY_SOLVE);    /* v* = v + dt a, density solve, x += dt v* */
    } else {
        add_sort_density(w, &n);
        add_force_passes(w, &n, SPH_PASS_PRESSURE); /* pressure writes a; the passes after it add to a */
        add_pass(w, &n, SPH_PASS_INTEGRATE);
    }
    w->pass_count = n;
    memset(w->stats.pass_enabled, 0, sizeof w->stats.pass_enabled);
    for (int i = 0; i < n; ++i) w->stats.pass_enabled[w->pass_ids[i]] = 1;
}

/* The arrays a rollback restores, as (live, saved, bytes per particle). */
typedef struct state_array {
    void *live, *saved;
    size_t bytes;
} state_array;

#define SPH_STATE_ARRAYS 10

static int state_arrays(sph_world *w, state_array out[SPH_STATE_ARRAYS])
{
    const size_t vec = (size_t)w->dim * sizeof(float);
    const state_array a[7] = {{w->x, w->save_x, vec},
                              {w->v, w->save_v, vec},
                              {w->rho, w->save_rho, sizeof(float)},
                              {w->p, w->save_p, sizeof(float)},
                              {w->id, w->save_id, sizeof(sph_particle_id)},
                              {w->rank_id, w->save_rank_id, sizeof(sph_particle_id)},
                              {w->rank_slot, w->save_rank_slot, sizeof(uint32_t)}};
    memcpy(out, a, sizeof a);
    int n = 7; /* then the game data that exists (by rank, as rank_id) */
    if (w->pd_user) out[n++] = (state_array){w->pd_user, w->save_pd_user, sizeof(uint32_t)};
    if (w->pd_color) out[n++] = (state_array){w->pd_color, w->save_pd_color, sizeof(uint32_t)};
    if (w->pd_expire) out[n++] = (state_array){w->pd_expire, w->save_pd_expire, sizeof(double)};
    return n;
}

sph_status sph_world_set_effects(sph_world *w, uint32_t effects)
{
    if (!w) return SPH_ERR_MISUSE;
    if (effects & ~SPH_EFFECTS_KNOWN)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, "sph_world_set_effects",
                        "unknown effect bits 0x%x", (unsigned)(effects & ~SPH_EFFECTS_KNOWN));
#ifdef SPH_EFFECTS_COMPILED_OUT
    if (effects & (SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, "sph_world_set_effects",
                        "surface tension and adhesion are compiled out of this build");
#endif
    const uint32_t old = w->def.effects;
    if (effects == old) return SPH_OK;
    /* every effect's host arrays exist from create: nothing to allocate */
    w->def.effects = effects;
    if (w->impl->effects_changed) {
        sph_status st = w->impl->effects_changed(w);
        if (st != SPH_OK) {
            w->def.effects = old;
            w->impl->effects_changed(w);
            return sph_fail(&w->log, st, "sph_world_set_effects", "backend %s could not switch effects",
                            w->impl->name);
        }
    }
    sph_pipeline_compose(w); /* particle state is untouched */
    return SPH_OK;
}

void sph_state_save_range(sph_world *w, uint32_t i0, uint32_t i1)
{
    state_array a[SPH_STATE_ARRAYS];
    for (int k = 0, n = state_arrays(w, a); k < n; ++k)
        memcpy((char *)a[k].saved + i0 * a[k].bytes, (const char *)a[k].live + i0 * a[k].bytes,
               (i1 - i0) * a[k].bytes);
}

static void save_state(sph_world *w)
{
    sph_state_save_range(w, 0, w->n);
    w->save_n = w->n;
}

static void restore_state(sph_world *w, uint64_t removed_before)
{
    state_array a[SPH_STATE_ARRAYS];
    w->n = w->save_n;
    for (int k = 0, n = state_arrays(w, a); k < n; ++k) memcpy(a[k].live, a[k].saved, w->n * a[k].bytes);
    w->stats.removed_out_of_domain = removed_before;
    w->stats.particle_count = w->n;
}

static void finish_stats(sph_world *w, const sph_substep_info *last)
{
    w->stats.max_density_error = last->max_density_error;
    w->stats.mean_neighbors = w->n ? (float)((double)last->neighbor_pairs / (double)w->n) : 0.0f;
    if (w->impl->finish_step) { /* the backend's own reduction: on the device, or on its threads */
        w->impl->finish_step(w);
        return;
    }
    sph_backend_sync_to_host(w, SPH_FIELD_V);
    float vmax2 = 0.0f;
    w->stats.kinetic_energy = (float)sph_kinetic_energy_range(w, 0, w->n, &vmax2);
    w->stats.max_speed = sqrtf(vmax2);
}

double sph_kinetic_energy_range(const sph_world *w, uint32_t i0, uint32_t i1, float *max_v2)
{
    const size_t d = (size_t)w->dim;
    double ke = 0.0;
    float vmax2 = 0.0f;
    for (uint32_t i = i0; i < i1; ++i) {
        float v2 = 0.0f;
        for (size_t k = 0; k < d; ++k) v2 += w->v[d * i + k] * w->v[d * i + k];
        ke += 0.5 * (double)w->mass * (double)v2;
        if (v2 > vmax2) vmax2 = v2;
    }
    *max_v2 = vmax2;
    return ke;
}

sph_status sph_world_step(sph_world *w, float dt)
{
    if (!w) return SPH_ERR_MISUSE;
    if (!isfinite(dt) || !(dt > 0.0f))
        return sph_fail(&w->log, SPH_ERR_INVALID_DT, "sph_world_step", "dt = %g", (double)dt);
    const uint64_t removed_before = w->stats.removed_out_of_domain;
    const uint64_t clamped_before = w->stats.speed_clamped;
    const uint64_t capped_before = w->stats.neighbor_cap_hits;
    const uint64_t events_dropped_before = w->stats.events_dropped;
    /* the removals of this step are recorded from here on (when asked) */
    w->event_count = 0;
    w->events_step_dropped = 0;
    w->ev_reason = w->events ? (uint32_t)SPH_REMOVED_OUT_OF_DOMAIN : 0u;
    w->qgrid_valid = 0; /* the substeps sort the grid their own way and move the particles */
    if (w->impl->save_state)
        w->impl->save_state(w);
    else
        save_state(w);

    double pass_seconds[SPH_PASS_COUNT] = {0};
    w->coarse.step_seconds = 0.0;
    sph_substep_info info;
    memset(&info, 0, sizeof info);
    w->step_remaining = dt;
    w->substeps_left = w->def.max_substeps;
    sph_bodies_begin_step(w);
    uint32_t substeps = 0, dens_it = 0, div_it = 0, coarse_it = 0, unconverged = 0, limited = 0;
    const double step_t0 = sph_seconds_now();
    /* stop when what is left is round-off of dt */
    while (w->step_remaining > 1e-6f * dt && w->substeps_left > 0) {
        memset(&info, 0, sizeof info);
        for (int k = 0; k < w->pass_count; ++k) {
            double t0 = sph_seconds_now();
            w->passes[k](w, &info);
            pass_seconds[w->pass_ids[k]] += sph_seconds_now() - t0;
        }
        if (info.nonfinite) {
            const uint32_t failed = sph_recover_collect(w);
            if (w->impl->restore_state) {
                w->impl->restore_state(w);
                w->stats.removed_out_of_domain = removed_before;
                w->stats.particle_count = w->n;
            } else {
                restore_state(w, removed_before);
            }
            w->stats.speed_clamped = clamped_before;
            w->stats.neighbor_cap_hits = capped_before;
            sph_bodies_rollback(w);
            w->event_count = 0; /* the failed substeps' removals are undone */
            w->events_step_dropped = 0;
            w->stats.events_dropped = events_dropped_before;
            sph_fail(&w->log, SPH_ERR_NUMERICAL, "sph_world_step",
                     "NaN/Inf after substep %u (dt %g); state before the step restored",
                     (unsigned)substeps + 1, (double)w->substep_dt);
            w->ev_reason = w->events ? (uint32_t)SPH_REMOVED_NUMERICAL : 0u;
            sph_recover_remove(w, failed); /* or every later step fails the same way */
            w->ev_reason = 0;
            return SPH_ERR_NUMERICAL;
        }
        w->stats.speed_clamped += info.speed_clamped;
        w->stats.neighbor_cap_hits += info.neighbor_capped;
        limited += info.displacement_limited;
        sph_bodies_end_substep(w, w->substep_dt);
        dens_it += info.density_iterations;
        div_it += info.divergence_iterations;
        coarse_it += info.coarse_iterations;
        unconverged += info.unconverged;
        w->step_remaining -= w->substep_dt;
        w->substeps_left--;
        ++substeps;
    }
    w->stats.substeps = substeps;
    w->stats.density_iterations = dens_it;
    w->stats.divergence_iterations = div_it;
    w->stats.coarse_iterations = coarse_it;
    w->stats.solver_unconverged = unconverged;
    w->stats.displacement_limited = limited;
    w->stats.density_solve_error = info.density_solve_error; /* the last substep's */
    w->stats.divergence_solve_error = info.divergence_solve_error;
    w->stats.dt_substep = w->substep_dt;
    w->stats.dt_dropped = w->step_remaining > 1e-6f * dt ? w->step_remaining : 0.0f;
    w->stats.substep_cap_hit = w->stats.dt_dropped > 0.0f;
    if (w->stats.substep_cap_hit) {
        /* slow motion the game should hear about: a warning the first time,
         * then a debug line (stats.substep_cap_hit says it every step) */
        sph_log(&w->log, w->cap_warned ? SPH_LOG_DEBUG : SPH_LOG_WARN,
                "substep cap %u hit: %g s of %g dropped (simulated time lags; raise max_substeps or "
                "use SPH_SOLVER_PBF)",
                (unsigned)w->def.max_substeps, (double)w->stats.dt_dropped, (double)dt);
        w->cap_warned = 1;
    }
    memcpy(w->stats.pass_seconds, pass_seconds, sizeof pass_seconds);
    w->stats.simulated_time += (double)(dt - w->stats.dt_dropped);
    sph_bodies_end_step(w, dt - w->step_remaining);
    sph_game_end_step(w, (double)(dt - w->stats.dt_dropped)); /* expiry, drains, emitters */
    w->stats.body_count = w->body_live;
    w->stats.steps++;
    finish_stats(w, &info);
    w->stats.step_ms = (float)(1e3 * (sph_seconds_now() - step_t0));
    if (w->def.solver == SPH_SOLVER_PBF && w->def.frame_budget_ms > 0.0f)
        sph_pbf_budget_update(w, pass_seconds);
    return SPH_OK;
}
