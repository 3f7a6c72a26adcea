/* SPDX-License-Identifier: MIT */
/* The step driver: runs the pipeline's substeps until the caller's dt is
 * covered (or the substep cap is reached), times each pass, and rolls the
 * world back if a NaN/Inf appears. It sits above what it drives: the
 * pipeline (sph_pipeline.c), the rollback copy (sph_state.c), the bodies,
 * the recovery and the game features; none of them calls back up here. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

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

/* Counters a rolled-back step puts back as they were at its start. */
typedef struct step_marks {
    uint64_t removed, clamped, capped, events_dropped;
} step_marks;

/* The state saved at the step's start back in place: particles (every
 * backend's own copy), bodies, the step's removal events and counters. */
static void step_rollback(sph_world *w, const step_marks *m)
{
    if (w->impl->restore_state) {
        w->impl->restore_state(w);
        w->stats.removed_out_of_domain = m->removed;
        w->stats.particle_count = w->n;
    } else {
        sph_state_restore(w, m->removed);
    }
    w->stats.speed_clamped = m->clamped;
    w->stats.neighbor_cap_hits = m->capped;
    sph_bodies_rollback(w);
    w->event_count = 0; /* the failed substeps' removals are undone */
    w->events_step_dropped = 0;
    w->stats.events_dropped = m->events_dropped;
}

sph_status sph_world_step(sph_world *w, float dt)
{
    if (!w) return SPH_ERR_MISUSE;
    if (!isfinite(dt) || !(dt >= SPH_MIN_STEP_DT))
        return sph_fail(&w->log, SPH_ERR_INVALID_DT, "sph_world_step", "dt = %g (must be finite and >= %g s)",
                        (double)dt, (double)SPH_MIN_STEP_DT);
    const step_marks marks = {w->stats.removed_out_of_domain, w->stats.speed_clamped,
                              w->stats.neighbor_cap_hits, w->stats.events_dropped};
    /* the removals of this step are recorded from here on (when asked) */
    w->event_count = 0;
    w->events_step_dropped = 0;
    w->ev_reason = w->events ? (uint32_t)SPH_REMOVED_OUT_OF_DOMAIN : 0u;
    w->qgrid_valid = 0; /* the substeps sort the grid their own way and move the particles */
    if (w->impl->save_state)
        w->impl->save_state(w);
    else
        sph_state_save(w);

    double pass_seconds[SPH_PASS_COUNT] = {0};
    w->coarse.step_seconds = 0.0;
    w->pbf_iter_seconds = 0.0;
    sph_substep_info info;
    memset(&info, 0, sizeof info);
    w->step_remaining = dt;
    w->substeps_left = w->def.max_substeps;
    sph_bodies_begin_step(w);
    uint32_t substeps = 0, dens_it = 0, div_it = 0, coarse_it = 0, unconverged = 0, limited = 0, retries = 0;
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
            /* the worst a solve can end: the next steps take half the substep */
            if (w->def.solver == SPH_SOLVER_DFSPH) sph_dfsph_halve_dt(w);
            const uint32_t failed = sph_recover_collect(w);
            step_rollback(w, &marks);
            sph_fail(&w->log, SPH_ERR_NUMERICAL, "sph_world_step",
                     "NaN/Inf after substep %u (dt %g); state before the step restored",
                     (unsigned)substeps + 1, (double)w->substep_dt);
            w->ev_reason = w->events ? (uint32_t)SPH_REMOVED_NUMERICAL : 0u;
            sph_recover_remove(w, failed); /* or every later step fails the same way */
            w->ev_reason = 0;
            return SPH_ERR_NUMERICAL;
        }
        if (w->def.solver == SPH_SOLVER_DFSPH) {
            const float scale = w->dfsph_dt_scale;
            sph_dfsph_adapt_dt(w, &info);
            if (info.unconverged && w->dfsph_dt_scale < scale && retries < SPH_DFSPH_MAX_RETRIES) {
                /* halve and retry: a solve that stopped at its cap left its
                 * compression in the fluid, so the step starts again from
                 * the saved state with half the substep (at most
                 * SPH_DFSPH_MAX_RETRIES times a step; the scale may have
                 * grown back between two) */
                step_rollback(w, &marks);
                sph_bodies_begin_step(w);
                w->step_remaining = dt;
                w->substeps_left = w->def.max_substeps;
                substeps = dens_it = div_it = coarse_it = unconverged = limited = 0;
                ++retries;
                continue;
            }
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
    if (w->def.solver == SPH_SOLVER_DFSPH) {
        w->stats.solver_dt_scale = w->dfsph_dt_scale;
        w->stats.solver_dt_cuts = w->dfsph_dt_cuts;
        w->stats.solver_dt_retries = retries;
    }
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
