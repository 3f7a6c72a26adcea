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
    return dt;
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
