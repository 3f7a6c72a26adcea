/* SPDX-License-Identifier: MIT */
/* The frame solver's continuous wall test (sph_pbf_wall_walk, src/sph_pbf.c)
 * from beside a wall: no move, however long, ends past the wall's outer
 * sample layer. The tank is the dam2d bench scene's at its 64k spacing,
 * where the solve's correction once took a particle through the gap
 * between two samples of the floor in the tank's corner. */
#include "test_util.h"

#include <math.h>

#include "sph_internal.h"

#define DX 0.0027621f /* dam2d at 64k particles: sqrt(0.5 m^2 / 65536) */
#define TANK_W 2.0f
#define TANK_H 1.5f

/* The tank with one particle in its middle, stepped once so the boundary
 * samples, their grid and their volumes psi are in place. */
static sph_world *tank(void)
{
    sph_world_def def = sph_world_def_default();
    def.dim = 2;
    def.particle_spacing = DX;
    def.backend = SPH_BACKEND_SCALAR;
    def.particle_capacity = 64;
    def.boundary_capacity = 20000;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float lo[3] = {0.0f, 0.0f, 0.0f}, hi[3] = {TANK_W, TANK_H, 0.0f};
    assert_int_equal(sph_world_add_boundary_box(w, lo, hi, DX, SPH_BOX_CLOSED, NULL), SPH_OK);
    const float p[3] = {1.0f, 0.75f, 0.0f}, v[3] = {0.0f, 0.0f, 0.0f};
    assert_int_equal(sph_world_add_particles(w, 1, p, v, NULL), SPH_OK);
    assert_int_equal(sph_world_step(w, 1.0f / 600.0f), SPH_OK);
    assert_true(w->nb > 0);
    return w;
}

/* The outer sample layers: the floor's at y0, the right wall's at x1. */
static void outer_layers(const sph_world *w, float *y0, float *x1)
{
    *y0 = -1.0f;
    *x1 = 10.0f;
    for (uint32_t b = 0; b < w->nb; ++b) {
        const float *s = w->bx + 2 * b;
        if (s[0] > 0.0f && s[0] < TANK_W && s[1] < 0.0f && s[1] > *y0) *y0 = s[1];
        if (s[1] > 0.0f && s[1] < TANK_H && s[0] > TANK_W && s[0] < *x1) *x1 = s[0];
    }
    assert_true(*y0 < 0.0f && *y0 > -DX);
    assert_true(*x1 > TANK_W && *x1 < TANK_W + DX);
}

/* Where the walk lets a move from x by step end. */
static void walk_end(const sph_world *w, const float x[2], const float step[2], float end[2])
{
    const float len2 = step[0] * step[0] + step[1] * step[1];
    const float t = sph_pbf_wall_walk(w, x, step, len2, 2, 1, NULL);
    assert_true(t >= 0.0f && t <= 1.0f);
    end[0] = x[0] + t * step[0];
    end[1] = x[1] + t * step[1];
}

/* The move measured in the leak (dam2d 64k at one substep a frame, frame
 * 109): from 0.41 spacings off a floor sample, three spacings down into
 * the corner; the walk let 0.375 of it through, to 1.05 spacings under the
 * floor's surface. */
static void test_corner_gap_measured(void **state)
{
    (void)state;
    sph_world *w = tank();
    float y0, x1;
    outer_layers(w, &y0, &x1);
    const float x[2] = {1.99923f, -0.00043f}, step[2] = {0.00412f, -0.00727f};
    float end[2];
    walk_end(w, x, step, end);
    if (!(end[1] > y0) || !(end[0] < x1))
        fail_msg("the move ends at (%.5f, %.5f): past the floor's layer y = %.5f or the wall's x = %.5f",
                 (double)end[0], (double)end[1], (double)y0, (double)x1);
    sph_world_destroy(w);
}

/* Starts within 3/4 spacing over the floor's layer (where the walk asks
 * that no point come closer to a sample), along a flat stretch and into the
 * corner, moves of 0.5 to 4 spacings in 48 directions: none ends at or
 * past the floor's layer or the right wall's. */
static void test_no_move_ends_past_the_layer(void **state)
{
    (void)state;
    sph_world *w = tank();
    float y0, x1;
    outer_layers(w, &y0, &x1);
    const float rc = 0.75f * DX;
    uint32_t moves = 0, cut = 0;
    for (int stretch = 0; stretch < 2; ++stretch)
        for (int ix = 0; ix < 12; ++ix)
            for (int iy = 1; iy <= 6; ++iy) {
                /* x across two sample spacings: mid-tank, or up to the corner */
                const float sx = (stretch ? TANK_W - 2.0f * DX : 1.0f) + (float)ix * (2.0f * DX / 12.0f);
                const float x[2] = {sx, y0 + (float)iy * (rc / 6.0f) - 1e-5f};
                for (int a = 0; a < 48; ++a)
                    for (int l = 1; l <= 8; ++l) {
                        const float ang = 6.2831853f * (float)a / 48.0f, len = 0.5f * (float)l * DX;
                        const float step[2] = {len * cosf(ang), len * sinf(ang)};
                        float end[2];
                        walk_end(w, x, step, end);
                        ++moves;
                        cut += end[0] != x[0] + step[0] || end[1] != x[1] + step[1];
                        if (!(end[1] > y0) || !(end[0] < x1))
                            fail_msg("from (%.5f, %.5f) by (%.5f, %.5f): ends at (%.5f, %.5f), past the "
                                     "floor's layer y = %.5f or the wall's x = %.5f",
                                     (double)x[0], (double)x[1], (double)step[0], (double)step[1],
                                     (double)end[0], (double)end[1], (double)y0, (double)x1);
                    }
            }
    /* the walk did stop moves: it is the walk that kept them in */
    assert_true(cut > moves / 4);
    sph_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_corner_gap_measured),
        cmocka_unit_test(test_no_move_ends_past_the_layer),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
