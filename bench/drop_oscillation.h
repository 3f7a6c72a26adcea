/* SPDX-License-Identifier: MIT */
/* The oscillating 2D drop (docs/validation.md; tests/test_surface_tension.c
 * explains each choice): a disc of radius 0.1 m cut from a square lattice,
 * relaxed 0.3 s with viscosity, then kicked into mode 2 with the potential
 * flow v = a (x, -y), a = sqrt(gamma) 1/s, and left to oscillate with
 * viscosity off. The period comes from the zero crossings of the
 * second-moment difference Q = <x^2> - <y^2>, and the sigma it implies from
 * Rayleigh's omega^2 = (n^3 - n) sigma / (rho r0^3), n = 2. One copy for the
 * accuracy study and the test. */
#ifndef SPH_DROP_OSCILLATION_H
#define SPH_DROP_OSCILLATION_H

#include "sph.h"

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct drop_result {
    double period;     /* s */
    double sigma;      /* N/m implied by the period */
    double r0;         /* m, radius of a disc of the drop's area */
    double q_max;      /* largest |Q| / <r^2>, the relative deformation */
    int crossings;     /* zero crossings of Q seen */
    uint32_t n, end;   /* particles at the start and at the end */
    uint64_t substeps; /* of the oscillation phase */
    int failed;        /* a create, add or step did not return SPH_OK */
} drop_result;

#define DROP_MAX 4096
#define DROP_HALF_PERIODS 4 /* the period is measured over two full periods */

static inline void drop_moments(const float *x, uint32_t n, double *out_q, double *out_r2)
{
    double cx = 0.0, cy = 0.0, qx = 0.0, qy = 0.0;
    for (uint32_t i = 0; i < n; ++i) {
        cx += x[2 * i];
        cy += x[2 * i + 1];
    }
    cx /= n;
    cy /= n;
    for (uint32_t i = 0; i < n; ++i) {
        qx += (x[2 * i] - cx) * (x[2 * i] - cx);
        qy += (x[2 * i + 1] - cy) * (x[2 * i + 1] - cy);
    }
    *out_q = (qx - qy) / n;
    *out_r2 = (qx + qy) / n;
}

/* The drop's def from the caller's (spacing, kernel, h, stiffness, solver,
 * backend... stay as given): zero gravity, surface tension gamma, the given
 * viscosity (on only when > 0), room for the drop. */
static inline sph_world_def drop_world_def(const sph_world_def *base, float gamma, float viscosity,
                                           uint32_t extra_effects)
{
    sph_world_def d = *base;
    d.dim = 2;
    d.gravity[0] = d.gravity[1] = d.gravity[2] = 0.0f;
    d.particle_capacity = DROP_MAX;
    d.boundary_capacity = 0;
    d.surface_tension = gamma;
    d.viscosity = viscosity;
    d.effects = SPH_EFFECT_SURFACE_TENSION | (viscosity > 0.0f ? SPH_EFFECT_VISCOSITY : 0u) | extra_effects;
    d.domain_min[0] = d.domain_min[1] = -1.0f;
    d.domain_max[0] = d.domain_max[1] = 1.0f;
    return d;
}

/* Runs the drop for at most max_seconds of oscillation. extra_effects (e.g.
 * SPH_EFFECT_XSPH) join both phases. */
static inline drop_result drop_oscillate(const sph_world_def *base, float gamma, float max_seconds,
                                         uint32_t extra_effects)
{
    static float x[2 * DROP_MAX], v[2 * DROP_MAX];
    const float dx = base->particle_spacing, r0 = 0.1f, frame = 1.0f / 500.0f;
    drop_result res;
    memset(&res, 0, sizeof res);
    sph_world_def d = drop_world_def(base, gamma, 5.0f, extra_effects);
    sph_world *w = NULL;
    if (sph_world_create(&d, &w) != SPH_OK) {
        res.failed = 1;
        return res;
    }
    uint32_t n = 0;
    const int half = (int)ceilf(r0 / dx) + 1;
    for (int j = -half; j <= half; ++j)
        for (int i = -half; i <= half; ++i) {
            const float px = ((float)i + 0.5f) * dx, py = ((float)j + 0.5f) * dx;
            if (px * px + py * py <= r0 * r0 && n < DROP_MAX) {
                x[2 * n] = px;
                x[2 * n + 1] = py;
                ++n;
            }
        }
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = x;
    q.capacity = DROP_MAX;
    uint32_t got = 0;
    int ok = sph_world_add_particles(w, n, x, NULL, NULL) == SPH_OK;
    for (int f = 0; ok && f < (int)(0.3f / frame); ++f) ok = sph_world_step(w, frame) == SPH_OK;
    ok = ok && sph_world_query(w, &q, &got) == SPH_OK && got == n;
    sph_world_destroy(w);
    w = NULL;
    if (!ok) {
        res.failed = 1;
        return res;
    }
    double cx = 0.0, cy = 0.0;
    for (uint32_t i = 0; i < n; ++i) {
        cx += x[2 * i] / n;
        cy += x[2 * i + 1] / n;
    }
    const double a = sqrt((double)gamma);
    for (uint32_t i = 0; i < n; ++i) {
        v[2 * i] = (float)(a * (x[2 * i] - cx));
        v[2 * i + 1] = (float)(-a * (x[2 * i + 1] - cy));
    }
    d = drop_world_def(base, gamma, 0.0f, extra_effects);
    if (sph_world_create(&d, &w) != SPH_OK || sph_world_add_particles(w, n, x, v, NULL) != SPH_OK) {
        sph_world_destroy(w);
        res.failed = 1;
        return res;
    }
    double crossing[DROP_HALF_PERIODS + 1], last_q = 0.0;
    int nc = 0;
    for (int f = 1; f <= (int)(max_seconds / frame) && nc <= DROP_HALF_PERIODS; ++f) {
        sph_stats st;
        if (sph_world_step(w, frame) != SPH_OK || sph_world_query(w, &q, &got) != SPH_OK) {
            res.failed = 1;
            break;
        }
        sph_world_get_stats(w, &st);
        res.substeps += st.substeps;
        double qq = 0.0, r2 = 0.0;
        drop_moments(x, got, &qq, &r2);
        res.q_max = fmax(res.q_max, fabs(qq) / r2);
        /* Q starts at 0 with the kick; crossings after the first frame */
        if (f > 1 && (qq > 0.0) != (last_q > 0.0))
            crossing[nc++] = frame * ((f - 1) + last_q / (last_q - qq)); /* linear interpolation */
        last_q = qq;
    }
    res.n = n;
    res.end = got;
    res.crossings = nc;
    res.r0 = sqrt((double)n * dx * dx / M_PI);
    if (nc == DROP_HALF_PERIODS + 1) {
        res.period = 2.0 * (crossing[DROP_HALF_PERIODS] - crossing[0]) / DROP_HALF_PERIODS;
        const double omega = 2.0 * M_PI / res.period;
        res.sigma = omega * omega * d.rest_density * res.r0 * res.r0 * res.r0 / 6.0;
    }
    sph_world_destroy(w);
    return res;
}

#endif /* SPH_DROP_OSCILLATION_H */
