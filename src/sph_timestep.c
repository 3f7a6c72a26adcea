/* Time step limits (REFERENCE.md section 5), with the particle spacing dx as
 * the length scale:
 *   CFL      dt <= lambda dx / (c0 + v_max)   (Monaghan 1992)
 *   force    dt <= f sqrt(dx / |a|_max)        (Monaghan 1992)
 *   viscous  dt <= f dx^2 / nu                 (Morris et al. 1997)
 * The speed of sound is sqrt(k) for p = k (rho - rho0) (dp/drho = k) and the
 * def's c0 for Tait. */
#include "sph_internal.h"

#include <math.h>

float sph_timestep_limit(const sph_world *w, float max_speed, float max_accel)
{
    const sph_world_def *d = &w->def;
    const float c0 = w->c0;
    float dt = d->max_substep_dt;
    const float cfl = d->cfl_factor * w->dx / (c0 + max_speed);
    if (cfl < dt) dt = cfl;
    if (max_accel > 0.0f) {
        const float force = d->force_factor * sqrtf(w->dx / max_accel);
        if (force < dt) dt = force;
    }
    if ((d->effects & SPH_EFFECT_VISCOSITY) && w->nu > 0.0f) {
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
    const float needed = ceilf(w->step_remaining / limit);
    if (needed <= (float)w->substeps_left) dt = w->step_remaining / (needed > 1.0f ? needed : 1.0f);
    return dt;
}
