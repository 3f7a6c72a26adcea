/* SPDX-License-Identifier: MIT */
/* Where a 2D dam break's surge front is, read from particle positions.
 *
 * The floor-contact front: the largest x of the particles within 2 spacings
 * of the floor (y < floor + 2 dx) that have at least 3 other particles within
 * 2 spacings, so that a lone droplet skidding ahead is not the front (the
 * experiments of Koshizuka & Oka 1996 and Martin & Moyce 1952 read the
 * front of the water touching the floor). Also the foremost particle (the
 * largest x of all), and the height of the water at the left wall. */
#ifndef SPH_DAM_FRONT_H
#define SPH_DAM_FRONT_H

#include <stdint.h>
#include <stdlib.h>

typedef struct dam_front {
    double contact;     /* floor-contact front, m (0 if none) */
    double foremost;    /* largest x of any particle, m */
    double wall_height; /* top of the water at the left wall, m */
} dam_front;

static int dam_cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* x: 2 floats (x, y) per particle; n particles; floor at y = floor_y; dx the
 * particle spacing. scratch: room for 3 n doubles. The neighbours of a
 * candidate are looked for among the particles below floor + 4 dx (all that
 * can be within 2 dx of one below floor + 2 dx), sorted by x. The wall height
 * is the top of the particles within 2 spacings of the left wall (x <
 * wall_x + 2 dx) that reach up from the floor without a gap of 3 spacings
 * (spray above a gap is not the column), plus half a spacing. */
static dam_front dam_front_measure(const float *x, uint32_t n, double floor_y, double wall_x, double dx,
                                   double *scratch)
{
    dam_front f = {0.0, 0.0, 0.0};
    double *band = scratch, *wall = scratch + 2 * (size_t)n; /* band: (x, y) pairs, sorted by x */
    uint32_t m = 0, w = 0;
    for (uint32_t i = 0; i < n; ++i) {
        const double px = x[2 * i], py = x[2 * i + 1];
        if (px > f.foremost) f.foremost = px;
        if (py < floor_y + 4.0 * dx) band[2 * m] = px, band[2 * m + 1] = py, ++m;
        if (px < wall_x + 2.0 * dx) wall[w++] = py;
    }
    qsort(band, m, 2 * sizeof(double), dam_cmp_double); /* by x: the first double of each pair */
    const double r2 = 4.0 * dx * dx;
    for (uint32_t i = m; i-- > 0;) { /* from the right: the first that qualifies is the front */
        const double px = band[2 * i], py = band[2 * i + 1];
        if (py >= floor_y + 2.0 * dx) continue;
        int near = 0;
        for (uint32_t j = i; j-- > 0 && px - band[2 * j] <= 2.0 * dx && near < 3;) {
            const double ex = px - band[2 * j], ey = py - band[2 * j + 1];
            near += ex * ex + ey * ey <= r2;
        }
        for (uint32_t j = i + 1; j < m && band[2 * j] - px <= 2.0 * dx && near < 3; ++j) {
            const double ex = px - band[2 * j], ey = py - band[2 * j + 1];
            near += ex * ex + ey * ey <= r2;
        }
        if (near >= 3) {
            f.contact = px;
            break;
        }
    }
    qsort(wall, w, sizeof(double), dam_cmp_double);
    double prev = floor_y;
    for (uint32_t q = 0; q < w && wall[q] - prev <= 3.0 * dx; ++q) {
        prev = wall[q];
        f.wall_height = prev + 0.5 * dx - floor_y;
    }
    return f;
}

#endif /* SPH_DAM_FRONT_H */
