/* SPDX-License-Identifier: MIT */
/* The frame budget of SPH_SOLVER_PBF (def.frame_budget_ms): after each step
 * the cost of a substep is split, from the passes' measured times, into a
 * base (sort, lists, forces, predict, apply and the coarse projection) and
 * a share per constraint iteration; both are smoothed over steps, and the
 * next step takes the most substeps and iterations that fit the budget.
 * Substeps are kept before iterations: a shorter substep cuts the
 * compression of a Jacobi solve with the square of dt, an iteration only
 * in proportion (Macklin et al. 2019, "Small steps in physics
 * simulation"). The coarse projection and the warm start's correction
 * run once a substep inside the solve pass: counted per iteration, at 64k
 * they made a 1-iteration substep look 40 % cheaper than it was and the
 * 40 ms budget ran to 67 ms at p95 (docs/notes.md). */
#include "sph_internal.h"

/* weight of the newest step in the smoothed costs */
#define BUDGET_SMOOTHING 0.3

void sph_pbf_budget_update(sph_world *w, const double pass_seconds[SPH_PASS_COUNT])
{
    const uint32_t substeps = w->stats.substeps, iters = w->stats.density_iterations;
    if (substeps == 0 || iters == 0) return;
    double total = 0.0;
    for (int p = 0; p < SPH_PASS_COUNT; ++p) total += pass_seconds[p];
    /* the iterations' own time where the backend times them (scalar,
     * SIMD): the solve pass also holds a fixed part (the warm start's
     * correction, the coarse projection), and split per iteration it made
     * one iteration at 16k look twice what it costs (2.0 ms against 1.0
     * measured at 3), so the 8 ms budget kept 1 iteration where 3 fit;
     * else (OpenCL, whose passes are queued) the solve pass less the
     * coarse projection */
    double coarse = w->coarse.step_seconds;
    if (coarse > pass_seconds[SPH_PASS_PBF_SOLVE]) coarse = pass_seconds[SPH_PASS_PBF_SOLVE];
    double solve = pass_seconds[SPH_PASS_PBF_SOLVE] - coarse;
    if (w->pbf_iter_seconds > 0.0 && w->pbf_iter_seconds < solve) solve = w->pbf_iter_seconds;
    /* the step's wall time beyond its passes (rollback copy, stats) is base cost */
    const double other = (double)w->stats.step_ms * 1e-3 - total;
    const double base = (total - solve + (other > 0.0 ? other : 0.0)) / (double)substeps;
    const double per_iter = solve / (double)iters;
    if (w->budget_base_s <= 0.0) {
        w->budget_base_s = base;
        w->budget_iter_s = per_iter;
    } else {
        w->budget_base_s += BUDGET_SMOOTHING * (base - w->budget_base_s);
        w->budget_iter_s += BUDGET_SMOOTHING * (per_iter - w->budget_iter_s);
    }
    const double budget = 1e-3 * (double)w->def.frame_budget_ms;
    const uint32_t max_iters = w->def.pbf_iterations;
    /* the substeps the flow asked for in this step (or the fixed count) */
    uint32_t want = w->def.substeps ? w->def.substeps : substeps;
    if (w->budget_substeps && want >= w->budget_substeps) {
        /* the budget held this step to budget_substeps: the flow may want
         * more than it got; try one more each step while it fits */
        want = w->budget_substeps + 1u;
    }
    if (want > w->def.max_substeps) want = w->def.max_substeps;
    uint32_t best_s = 1, best_i = 1;
    for (uint32_t it = max_iters; it >= 1; --it) {
        const double cost = w->budget_base_s + (double)it * w->budget_iter_s;
        uint32_t s = cost > 0.0 ? (uint32_t)(budget / cost) : want;
        if (s > want) s = want;
        if (s >= 1) {
            /* keep substeps first: take the largest iteration count that
             * still allows the most substeps */
            if (s > best_s || (s == best_s && it > best_i) || best_s == 1) {
                if (s > best_s || best_s == 1) {
                    best_s = s;
                    best_i = it;
                }
            }
        }
        if (it == 1) break;
    }
    /* the most iterations the chosen substeps allow */
    for (uint32_t it = max_iters; it >= 1; --it) {
        const double cost = (double)best_s * (w->budget_base_s + (double)it * w->budget_iter_s);
        if (cost <= budget || it == 1) {
            best_i = it;
            break;
        }
    }
    w->budget_substeps = best_s;
    w->budget_iterations = best_i;
    w->stats.budget_substeps = best_s;
    w->stats.budget_iterations = best_i;
}
