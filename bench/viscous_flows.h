/* SPDX-License-Identifier: MIT */
/* The two periodic validation scenes (docs/validation.md), one copy for
 * the accuracy study and tests/test_viscous_flows.c:
 *   plane Poiseuille flow, periodic in x between no-slip walls, and
 *   the 2D Taylor-Green vortex, periodic in x and y.
 * Each takes the caller's def (from *_def(), knobs changed as wished) and
 * returns its error figure. */
#ifndef SPH_VISCOUS_FLOWS_H
#define SPH_VISCOUS_FLOWS_H

#include "sph.h"

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct flow_result {
    double error;    /* the case's figure (below) */
    double measured; /* Poiseuille: centreline u, m/s; Taylor-Green: KE decay rate, 1/s */
    double expected; /* the same, exact */
    uint32_t particles;
    uint64_t substeps;
    int failed; /* a create, add or step did not return SPH_OK */
} flow_result;

#define FLOW_MAX 20000
static float flow_x[2 * FLOW_MAX], flow_v[2 * FLOW_MAX];

#define POIS_D 0.05f    /* half-width d of the channel, m */
#define POIS_L 0.1f     /* period along x, m */
#define POIS_NU 0.01f   /* kinematic viscosity, m^2/s (docs/validation.md) */
#define POIS_UMAX 0.05f /* centreline speed, m/s: Re = 2 d u_max / nu = 0.5 */

/* What both flows share: a slow flow at c0 = 10 m/s (k = 100), room for
 * FLOW_MAX particles and `boundary` samples. */
static inline sph_world_def flow_def(float dx, uint32_t boundary)
{
    sph_world_def d = sph_world_def_default();
    d.solver = SPH_SOLVER_WCSPH; /* the study's base: the seed's model on the reference path */
    d.backend = SPH_BACKEND_SCALAR;
    d.particle_spacing = dx;
    d.particle_capacity = FLOW_MAX;
    d.boundary_capacity = boundary;
    d.max_substeps = 100000;
    d.stiffness = 100.0f;
    d.sound_speed = 10.0f;
    return d;
}

/* Plane Poiseuille flow: fluid between no-slip walls at y = 0 and 2d,
 * periodic in x, driven from rest by a body force f along x, so that
 * u(y) = f / (2 nu) (d^2 - (y - d)^2). */
static inline sph_world_def poiseuille_def(float dx)
{
    sph_world_def d = flow_def(dx, 20000); /* c0 = 10 m/s, 200 u_max */
    d.viscosity = POIS_NU * d.rest_density;
    d.wall_friction = 1.0f; /* no slip */
    d.gravity[0] = 2.0f * POIS_NU * POIS_UMAX / (POIS_D * POIS_D);
    d.gravity[1] = 0.0f;
    d.periodic[0] = 1;
    d.domain_min[0] = 0.0f;
    d.domain_max[0] = POIS_L;
    return d;
}

/* Runs 4 diffusion times d^2 / nu (the slowest start-up mode is then down to
 * 5e-5); error = the worst row of |mean u_x - u(y)| / u_max, the rows
 * averaged over the last 0.1 s. */
static inline flow_result poiseuille_run(const sph_world_def *d)
{
    flow_result r;
    memset(&r, 0, sizeof r);
    r.error = 1.0;
    r.expected = POIS_UMAX;
    sph_world *w = NULL;
    if (sph_world_create(d, &w) != SPH_OK) {
        r.failed = 1;
        return r;
    }
    const float dx = d->particle_spacing, lo[3] = {0, 0, 0}, hi[3] = {POIS_L, 2 * POIS_D, 0};
    if (sph_world_add_boundary_box(w, lo, hi, 3.0f * dx, SPH_BOX_CLOSED, NULL) != SPH_OK ||
        sph_world_add_box(w, lo, hi, NULL, &r.particles) != SPH_OK)
        r.failed = 1;
    const float frame = 1.0f / 100.0f;
    const int frames = (int)(4.0f * POIS_D * POIS_D / POIS_NU / frame + 0.5f), averaged = 10;
    enum { NB = 512 };
    static double bu[NB], by[NB];
    static int bn[NB];
    memset(bu, 0, sizeof bu), memset(by, 0, sizeof by), memset(bn, 0, sizeof bn);
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = flow_x;
    q.velocities = flow_v;
    q.capacity = FLOW_MAX;
    for (int f = 0; f < frames && !r.failed; ++f) {
        sph_stats st;
        uint32_t n = 0;
        if (sph_world_step(w, frame) != SPH_OK) r.failed = 1;
        sph_world_get_stats(w, &st);
        r.substeps += st.substeps;
        if (r.failed || f < frames - averaged) continue;
        if (sph_world_query(w, &q, &n) != SPH_OK) r.failed = 1;
        for (uint32_t i = 0; i < n; ++i) {
            const int k = (int)floorf(flow_x[2 * i + 1] / dx);
            if (k < 0 || k >= NB) continue;
            bu[k] += flow_v[2 * i], by[k] += flow_x[2 * i + 1], bn[k]++;
        }
    }
    double worst = 0.0;
    for (int k = 0; k < NB; ++k)
        if (bn[k] >= averaged) {
            const double y = by[k] / bn[k] - POIS_D, u = bu[k] / bn[k];
            const double exact = POIS_UMAX * (1.0 - y * y / ((double)POIS_D * POIS_D));
            worst = fmax(worst, fabs(u - exact) / POIS_UMAX);
            if (fabs(y) < dx) r.measured = u;
        }
    if (!r.failed) r.error = worst;
    sph_world_destroy(w);
    return r;
}

#define TG_L 1.0f /* period in x and y, m */
#define TG_U 1.0f /* velocity scale, m/s: with L = 1 the reference's b = -8 pi^2 / Re holds */
#define TG_RE 100.0f

/* The 2D Taylor-Green vortex, periodic in x and y:
 * u = -U cos(2 pi x) sin(2 pi y), v = U sin(2 pi x) cos(2 pi y), decaying as
 * e^{bt}, b = -8 pi^2 nu / L^2 = -8 pi^2 / Re (U = L = 1), so the kinetic
 * energy decays as e^{2bt}.
 * Negative pressures are kept (the vortex needs them); nu = U L / Re. */
static inline sph_world_def taylorgreen_def(float dx)
{
    sph_world_def d = flow_def(dx, 0); /* c0 = 10 m/s = 10 U (Mach 0.1) */
    d.viscosity = TG_U * TG_L / TG_RE * d.rest_density;
    d.gravity[1] = 0.0f;
    d.clamp_negative_pressure = 0;
    d.periodic[0] = d.periodic[1] = 1;
    d.domain_min[0] = d.domain_min[1] = 0.0f;
    d.domain_max[0] = d.domain_max[1] = TG_L;
    return d;
}

/* `seconds` of decay (1 s: the energy falls to e^{2b} = 0.21); error =
 * |least-squares slope of ln KE over t in [0.05, seconds] / (2b) - 1|. */
static inline flow_result taylorgreen_run(const sph_world_def *d, float seconds)
{
    flow_result r;
    memset(&r, 0, sizeof r);
    r.error = 1.0;
    r.expected = 2.0 * (-8.0 * M_PI * M_PI * (TG_U / TG_L) / TG_RE); /* 2b, b = -8 pi^2 nu / L^2 */
    sph_world *w = NULL;
    if (sph_world_create(d, &w) != SPH_OK) {
        r.failed = 1;
        return r;
    }
    const float dx = d->particle_spacing, two_pi = 6.28318531f;
    const int side = (int)(TG_L / dx + 0.5f);
    uint32_t n = 0;
    for (int j = 0; j < side; ++j)
        for (int i = 0; i < side && n < FLOW_MAX; ++i, ++n) {
            const float x = ((float)i + 0.5f) * dx, y = ((float)j + 0.5f) * dx;
            flow_x[2 * n] = x;
            flow_x[2 * n + 1] = y;
            flow_v[2 * n] = -TG_U * cosf(two_pi * x) * sinf(two_pi * y);
            flow_v[2 * n + 1] = TG_U * sinf(two_pi * x) * cosf(two_pi * y);
        }
    if (sph_world_add_particles(w, n, flow_x, flow_v, NULL) != SPH_OK) r.failed = 1;
    r.particles = n;
    const float frame = 1.0f / 100.0f;
    double st_ = 0.0, sl = 0.0, stt = 0.0, stl = 0.0;
    int m = 0;
    for (int f = 1; f <= (int)(seconds / frame + 0.5f) && !r.failed; ++f) {
        sph_stats st;
        if (sph_world_step(w, frame) != SPH_OK) {
            r.failed = 1;
            break;
        }
        sph_world_get_stats(w, &st);
        r.substeps += st.substeps;
        const double t = st.simulated_time;
        if (t < 0.05 || !(st.kinetic_energy > 0.0f)) continue;
        const double l = log((double)st.kinetic_energy);
        st_ += t, sl += l, stt += t * t, stl += t * l;
        ++m;
    }
    r.measured = m > 2 ? (m * stl - st_ * sl) / (m * stt - st_ * st_) : 0.0;
    if (!r.failed && m > 2) r.error = fabs(r.measured / r.expected - 1.0);
    sph_world_destroy(w);
    return r;
}

#endif /* SPH_VISCOUS_FLOWS_H */
