/* SPDX-License-Identifier: MIT */
/* A small-amplitude standing wave in a 2D tank periodic in x, one
 * wavelength long, over a floor of boundary samples: the dynamics of a free
 * surface against an exact answer. Linear water-wave theory (Lamb,
 * Hydrodynamics, 6th ed. 1932, sec. 228) gives the dispersion relation
 *     omega^2 = g k tanh(k H),
 * k = 2 pi / lambda, H the still depth, so the period 2 pi / omega; the
 * standing wave is two progressive waves of that relation, and its
 * displacement field (from the velocity potential phi ~ cosh(k y) cos(k x)
 * of the same section, y up from the floor)
 *     xi_x = -a sin(k x) cosh(k y) / sinh(k H),
 *     xi_y =  a cos(k x) sinh(k y) / sinh(k H)
 * is divergence-free, so the lattice displaced by it starts at rest density
 * (to first order in a k) with the surface at H + a cos(k x). */
#ifndef SPH_STANDING_WAVE_H
#define SPH_STANDING_WAVE_H

#include "sph.h"

#include <math.h>
#include <stdlib.h>

#ifndef STUDY_PI
#define STUDY_PI 3.14159265358979323846
#endif

typedef struct standing_wave {
    float wavelength, depth, amplitude; /* m */
} standing_wave;

/* Lamb (1932), sec. 228: the period of the wave, s. */
static inline double standing_wave_period(const standing_wave *s, double g)
{
    const double k = 2.0 * STUDY_PI / s->wavelength;
    return 2.0 * STUDY_PI / sqrt(g * k * tanh(k * s->depth));
}

/* Fills positions (2 floats a particle, room for (wavelength / dx) (depth /
 * dx)) with the displaced lattice; returns the count. dx must divide both. */
static inline uint32_t standing_wave_lattice(const standing_wave *s, float dx, float *positions)
{
    const int nx = (int)lroundf(s->wavelength / dx), ny = (int)lroundf(s->depth / dx);
    const double k = 2.0 * STUDY_PI / s->wavelength, sh = sinh(k * s->depth);
    uint32_t n = 0;
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
            const double x = (i + 0.5) * dx, y = (j + 0.5) * dx;
            const double px = x - s->amplitude * sin(k * x) * cosh(k * y) / sh;
            positions[2 * n] = (float)(px < 0.0 ? px + s->wavelength : px);
            positions[2 * n + 1] = (float)(y + s->amplitude * cos(k * x) * sinh(k * y) / sh);
            ++n;
        }
    return n;
}

/* The surface elevation at x = at (periodic): the top of the particles
 * within 1.5 spacings of it, plus half a spacing, less the depth. */
static inline double standing_wave_elevation(const standing_wave *s, const float *x, uint32_t n, float dx,
                                             double at)
{
    double top = 0.0;
    for (uint32_t i = 0; i < n; ++i) {
        double ex = fabs(x[2 * i] - at);
        if (ex > 0.5 * s->wavelength) ex = s->wavelength - ex;
        if (ex <= 1.5 * dx && x[2 * i + 1] > top) top = x[2 * i + 1];
    }
    return top + 0.5 * dx - s->depth;
}

/* The period of a sampled signal v(t) (m samples) about its mean: twice the
 * mean spacing of its zero crossings (linearly interpolated), from the first
 * to the last; 0 with fewer than 3 crossings. *crossings: how many. */
static inline double signal_period(const double *t, const double *v, int m, int *crossings)
{
    double mean = 0.0;
    for (int i = 0; i < m; ++i) mean += v[i];
    mean /= m > 0 ? m : 1;
    double first = 0.0, last = 0.0;
    int c = 0;
    for (int i = 0; i + 1 < m; ++i) {
        const double a = v[i] - mean, b = v[i + 1] - mean;
        if ((a < 0.0) == (b < 0.0)) continue;
        const double tc = t[i] + (t[i + 1] - t[i]) * a / (a - b);
        if (!c) first = tc;
        last = tc;
        ++c;
    }
    *crossings = c;
    return c >= 3 ? 2.0 * (last - first) / (c - 1) : 0.0;
}

#endif /* SPH_STANDING_WAVE_H */
