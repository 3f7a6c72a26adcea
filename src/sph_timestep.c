/* SPDX-License-Identifier: MIT */
/* Time step limits, with the particle spacing dx as
 * the length scale:
 *   CFL      dt <= lambda dx / (c0 + v_max)   (Monaghan 1992)
 *            SPH_SOLVER_DFSPH: dt <= lambda dx / v_max (the solver enforces
 *            incompressibility itself, so no speed of sound; Bender &
 *            Koschier 2015 adapt dt by this CFL condition alone)
 *            SPH_SOLVER_PBF: the same with def.pbf_courant for lambda
 *            (Macklin & Mueller 2013 take a frame-size step; the displacement
 *            limit of src/sph_pbf.c guards what the Courant number allows)
 *   force    dt <= f sqrt(dx / |a|_max)        (Monaghan 1992)
 *   viscous  dt <= f dx^2 / nu                 (Morris et al. 1997)
 * The speed of sound is sqrt(k) for p = k (rho - rho0) (dp/drho = k) and the
 * def's c0 for Tait. */
#include "sph_internal.h"

#include <math.h>

float sph_timestep_limit(const sph_world *w, float max_speed, float max_accel)
{
    const sph_world_def *d = &w->def;
    /* The force and viscous limits below stay with DFSPH: the non-pressure
     * accelerations (gravity, viscosity, surface tension, adhesion) are still
     * explicit. */
    const float c0 = d->solver == SPH_SOLVER_WCSPH ? w->c0 : 0.0f;
    const float courant = d->solver == SPH_SOLVER_PBF ? d->pbf_courant : d->cfl_factor;
    /* 0: the solver's own largest substep; PBF's frame-size one needs its
     * coarse projection (src/sph_pbf_coarse.c), which bodies and periodic
     * axes turn off */
    float dt = d->max_substep_dt > 0.0f
                   ? d->max_substep_dt
                   : (sph_pbf_coarse_usable(w) ? SPH_PBF_MAX_SUBSTEP_DT : SPH_MAX_SUBSTEP_DT);
    if (c0 + max_speed > 0.0f) {
        const float cfl = courant * w->dx / (c0 + max_speed);
        if (cfl < dt) dt = cfl;
    }
    if (max_accel > 0.0f) {
        const float force = d->force_factor * sqrtf(w->dx / max_accel);
        if (force < dt) dt = force;
    }
    /* PBF caps the viscosity to its substep instead (sph_pbf_substep_dt) */
    if ((d->effects & SPH_EFFECT_VISCOSITY) && w->nu > 0.0f && d->solver != SPH_SOLVER_PBF) {
        const float visc = d->viscous_factor * w->dx * w->dx / w->nu;
        if (visc < dt) dt = visc;
    }
    if (d->solver == SPH_SOLVER_DFSPH) dt *= w->dfsph_dt_scale; /* sph_dfsph_adapt_dt */
    return dt;
}

/* SPH_SOLVER_DFSPH: a substep tied to the solves' convergence as well as
 * the CFL. The Jacobi-style density solve (Bender & Koschier 2015,
 * Algorithm 2) removes the compression a substep of gravity makes at the
 * bottom of a column, g dt^2 over a spacing, by carrying pressure up the
 * column a few spacings an iteration; deep water therefore needs many
 * more iterations per substep, and past some depth it ends at the cap
 * (def.solver_max_iterations) with its error left in the fluid, which then
 * rings and does not settle. Measured on a 2D tank 0.5 m deep at dx 0.01
 * (50 layers, SIMD): at rest a density solve took 20 iterations at a 1/480
 * s substep, 32 at 1/420, 45 at 1/360 and 63 at 1/300; at 1/240 the first
 * frame hit the cap and the tank never settled. A shorter substep is then
 * both stabler and cheaper per frame.
 *
 * The rule is after SPlisHSPlasH's CFL method 2 (Bender et al., its
 * Simulation::updateTimeStepSize: dt x 0.9 after a solve of more than 10
 * iterations, x 1.1 after one of fewer than 5), kept as a factor on our
 * limit so that the CFL, force and viscous limits still apply: after each
 * substep, a solve that stopped at the cap halves the factor (and
 * sph_world_step then runs the step again from its start: halve and
 * retry; a step that failed with NaN/Inf halves it too); while the
 * running mean of the density solves' iterations (DFSPH_ITER_SMOOTH of
 * each new count) is over DFSPH_ITER_HIGH it takes 10 % off; at most
 * DFSPH_ITER_LOW, 5 % back, up to 1. Between the two it stays. 5 %, not
 * 10 %: a fluid that rebounds solves in 2 iterations, and at 10 % the
 * factor was back at 1 within a frame and the deep tank's compression
 * came back; the 40-layer dam break of tests/test_solver.c then also
 * changed its splash enough for the displacement guard to act once.
 * (Thresholds of 20 and 8 kept that dam at the full limit but let the 16k
 * dam break's worst particle reach 43-53 %.) It reads only iteration
 * counts and the substep's largest density error, so it is the same on
 * every thread count, and on every backend as far as their counts agree. */
#define DFSPH_ITER_HIGH 10u
#define DFSPH_ITER_LOW 5u
#define DFSPH_DT_CUT 0.9f
#define DFSPH_DT_GROW 1.05f
#define DFSPH_DT_HALVE 0.5f
#define DFSPH_OVERDENSE 0.05f
#define DFSPH_JAMMED 1.0f
#define DFSPH_ITER_SMOOTH 0.5f

void sph_dfsph_halve_dt(sph_world *w)
{
    const float s = w->dfsph_dt_scale * DFSPH_DT_HALVE;
    w->dfsph_dt_scale = s < SPH_DFSPH_DT_SCALE_MIN ? SPH_DFSPH_DT_SCALE_MIN : s;
}

void sph_dfsph_adapt_dt(sph_world *w, const sph_substep_info *info)
{
    /* A substep that began with a particle more than the density solve's
     * correction cap above rho0 (SPH_DFSPH_MAX_CORRECTION, src/sph_dfsph.c:
     * overlapping blocks, fluid inside a new body, a pile) cannot converge
     * in one substep by design, and a shorter substep only removes the same
     * share of its density in less time, i.e. throws it apart faster.
     * Measured in the stability suite (SPH_TEST_SOLVER=dfsph) with no such
     * exception: a body spawned in fluid reached 7.2-27 m/s against 1.7,
     * and the flung row's over-dense start took the factor to its floor
     * and its steps to the substep cap. So a capped solve halves the factor
     * only if no particle began more than DFSPH_OVERDENSE above rho0, and
     * a long one cuts it only below DFSPH_JAMMED (the overlapping blocks,
     * 1.6 rho0 over, reached the speed guard, 31.6 m/s against 14.9, with
     * the cut alone); 0.05 for both cost the 16k dam break, whose splash
     * has single particles over 5 %, its benefit (worst particle 53 %). */
    const float e = info->max_density_error;
    /* the iterations' running mean, not one substep's count: a single
     * impact's solve, or two backends one iteration apart there, must not
     * set the substep (the SIMD parity test's box, hit by the front, moved
     * 8e-3 spacings apart from scalar with the count itself) */
    float avg = w->dfsph_iter_avg;
    avg += DFSPH_ITER_SMOOTH * ((float)info->density_iterations - avg);
    w->dfsph_iter_avg = avg;
    float s = w->dfsph_dt_scale;
    if (info->unconverged > 0) {
        if (e <= DFSPH_OVERDENSE) s *= DFSPH_DT_HALVE;
    } else if (avg > (float)DFSPH_ITER_HIGH) {
        if (e <= DFSPH_JAMMED) s *= DFSPH_DT_CUT;
    } else if (avg <= (float)DFSPH_ITER_LOW)
        s *= DFSPH_DT_GROW;
    if (s > 1.0f) s = 1.0f;
    if (s < SPH_DFSPH_DT_SCALE_MIN) s = SPH_DFSPH_DT_SCALE_MIN;
    if (s < w->dfsph_dt_scale) {
        w->dfsph_dt_cuts++;
        if (!w->dfsph_dt_warned) {
            sph_log(&w->log, SPH_LOG_INFO,
                    "DFSPH: substep cut to %.2f of its limit after a solve of %u iterations (cap %u): "
                    "deep water or a hard start; stats.solver_dt_scale follows it",
                    (double)s,
                    (unsigned)(info->density_iterations > info->divergence_iterations
                                   ? info->density_iterations
                                   : info->divergence_iterations),
                    (unsigned)w->def.solver_max_iterations);
            w->dfsph_dt_warned = 1;
        }
    }
    w->dfsph_dt_scale = s;
}

float sph_substep_dt(const sph_world *w, float max_speed, float max_accel)
{
    const float limit = sph_timestep_limit(w, max_speed, max_accel);
    /* Spread the rest of the caller's dt evenly over the substeps it needs;
     * when the cap allows fewer, take the limit and let the rest drop. */
    float dt = limit;
    /* A ratio that is a whole number up to float rounding (a 1/60 s frame
     * over a 1/240 s cap gives 4.0000005) takes that many substeps, not one
     * more: the limit is then exceeded by at most 1e-4 of itself. */
    const float needed = ceilf(w->step_remaining / limit - 1e-4f);
    if (needed <= (float)w->substeps_left) dt = w->step_remaining / (needed > 1.0f ? needed : 1.0f);
    return dt;
}
