/* SPDX-License-Identifier: MIT */
/* SPH_SOLVER_PBF (src/sph_pbf.c) at frame-size steps: a settled tank keeps
 * its depth, the dam-break front follows Koshizuka & Oka as the WCSPH test
 * asks, a 10 m/s jet does not pass a one-sample wall, the frame budget
 * takes fewer iterations when it shrinks and says what error it left, and
 * the OpenCL backend runs the solver (tests/test_opencl_pbf.c compares it
 * with this path). SPH_TEST_BACKEND=simd or opencl runs it on that
 * backend. */
#include "test_util.h"

#include <math.h>
#include <string.h>

#include "../bench/koshizuka_oka.h"

static sph_backend test_backend(void)
{
    const char *b = getenv("SPH_TEST_BACKEND");
    if (b && !strcmp(b, "opencl")) return SPH_BACKEND_OPENCL;
    return b && !strcmp(b, "simd") ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR;
}

static sph_world_def pbf_def(float dx, uint32_t cap)
{
    sph_world_def d = test_def_wcsph();
    d.solver = SPH_SOLVER_PBF;
    d.backend = test_backend();
    d.particle_spacing = dx;
    d.particle_capacity = cap;
    d.boundary_capacity = 20000;
    return d;
}

/* A 2D tank 0.8 m wide filled 0.2 m deep (40 x 10 particles at 2 cm) settles
 * for 3 s of 1/60 s frames: its depth (twice the mean height of a uniform
 * column) within 2 % of the filled depth, and it comes to rest (measured
 * -1.0 %; -2.6 % before the boundary term mirrored the multiplier); the
 * pressure it reports carries the water's weight. */
static void test_pbf_settled_tank_depth(void **state)
{
    (void)state;
    const float dx = 0.02f, W = 0.8f, H = 0.2f;
    sph_world_def d = pbf_def(dx, 1000);
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {W, 0.5f, 0}, cmax[3] = {W, H, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 3 * dx, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, tmin, cmax, NULL, &n), SPH_OK);
    uint32_t substeps = 0;
    for (int f = 0; f < 180; ++f) {
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        sph_stats s;
        sph_world_get_stats(w, &s);
        substeps += s.substeps;
    }
    static float x[2 * 1000], p[1000];
    sph_query q = {0};
    q.positions = x;
    q.pressures = p;
    q.capacity = 1000;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    assert_int_equal(got, n);
    double ysum = 0.0;
    for (uint32_t i = 0; i < got; ++i) ysum += x[2 * i + 1];
    const double depth = 2.0 * ysum / got, ideal = (double)n * dx * dx / W;
    /* the pressure it reports carries the water's weight: the multipliers'
     * share and the coarse move's (sph_pbf_coarse_pressure; the
     * multipliers alone read 0.4 % of it), over the lower half away from
     * the side walls */
    double p_sum = 0.0, hydro_sum = 0.0;
    for (uint32_t i = 0; i < got; ++i) {
        const double xi = x[2 * i], yi = x[2 * i + 1];
        if (yi > 0.5 * ideal || xi < 3.0 * dx || xi > W - 3.0 * dx) continue;
        p_sum += p[i];
        hydro_sum += 1000.0 * 9.81 * (ideal - yi);
    }
    const double p_ratio = p_sum / hydro_sum;
    sph_stats s;
    sph_world_get_stats(w, &s);
    const double v_rms = sqrt(2.0 * s.kinetic_energy / (got * (double)sph_world_particle_mass(w)));
    printf(
        "  PBF tank: depth %.4f m (ideal %.4f, %+.2f %%), mean compression %.3f %%, speed rms %.4f, max %.3f "
        "m/s, %.1f substeps a frame, pressure %.3f of hydrostatic in the lower half\n",
        depth, ideal, 100.0 * (depth / ideal - 1.0), 100.0 * (double)s.density_solve_error, v_rms,
        (double)s.max_speed, substeps / 180.0, p_ratio);
    assert_true(fabs(depth / ideal - 1.0) < 0.02);
    /* measured 1.19 (scalar, OpenCL), 1.24 (SIMD): the grid's free surface,
     * where phi is 0, lies up to a cell above the water's */
    assert_true(p_ratio > 0.8 && p_ratio < 1.4);
    /* at rest up to PBD's jitter: a residual correction of 0.5 % of a
     * spacing a substep is 2.5 cm/s (measured rms 2.7 cm/s, max 0.12-0.15) */
    assert_true(v_rms < 0.05);
    assert_true(s.max_speed < 0.3f);
    assert_true(substeps <= 180 * 5); /* a few substeps a frame, not hundreds */
    sph_world_destroy(w);
}

/* The dam break of tests/test_dam_break.c (20 x 40 particles) under PBF at
 * its defaults: the front within the WCSPH test's 15 % RMS of K&O, nothing
 * leaves the tank. */
static void test_pbf_dam_break_front(void **state)
{
    (void)state;
    const float L = 0.25f, g = 9.81f, dx = 0.0125f;
    sph_world_def d = pbf_def(dx, 1000);
    d.boundary_capacity = 4000;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {4 * L, 3 * L, 0}, cmax[3] = {L, 2 * L, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 3 * dx, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, tmin, cmax, NULL, &n), SPH_OK);
    static float x[2 * 1000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 1000;
    double sum_err2 = 0.0;
    int compared = 0;
    for (int f = 0; f < 60; ++f) {
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        uint32_t got = 0;
        assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
        assert_int_equal(got, n);
        float front = 0.0f;
        for (uint32_t i = 0; i < got; ++i) {
            const float px = x[2 * i], py = x[2 * i + 1];
            if (px < -0.5f * dx || px > 4 * L + 0.5f * dx || py < -0.5f * dx || py > 3 * L + 0.5f * dx)
                fail_msg("frame %d: particle %u at (%.4f, %.4f) left the tank", f, (unsigned)i, px, py);
            front = fmaxf(front, px);
        }
        sph_stats s;
        sph_world_get_stats(w, &s);
        const double T = s.simulated_time * sqrt(2.0 * g / L), Z = front / L;
        if (T > 0.5 && T <= 3.0) {
            const double e = (Z - ko_at(T)) / ko_at(T);
            sum_err2 += e * e;
            ++compared;
        }
    }
    const double rms = sqrt(sum_err2 / compared);
    printf("  PBF dam break: front RMS error %.1f %% against Koshizuka & Oka over %d frames\n", 100 * rms,
           compared);
    assert_true(compared >= 12);
    assert_true(rms < 0.15);
    sph_world_destroy(w);
}

/* 2D and 3D: a block at 10 m/s into a wall one sample thick, zero gravity,
 * 1/60 s frames: no particle crosses the wall within its span (3D: 5 of
 * 125 got through the middle of a face before the wall test's rule for
 * particles pressed against a wall, and 1 to 15 with the coarse projection
 * before the rule's plane test, src/sph_pbf.c). A crossing is a particle
 * in front of the wall one frame and behind it the next, at least 5
 * spacings inside the wall's edges both times: the sheet the jet spreads
 * into runs around the edges and curls in behind the wall, which is flow,
 * not tunnelling, and going around takes 10 spacings or more in a frame
 * (12 m/s, over the jet's speed). */
static void test_pbf_jet_does_not_tunnel(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim) {
        sph_world_def d = pbf_def(0.02f, 2000);
        d.dim = dim;
        d.gravity[1] = 0.0f;
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&d, &w), SPH_OK);
        static float wall[3 * 1000];
        uint32_t k = 0;
        for (int iz = 0; iz < (dim == 3 ? 30 : 1); ++iz)
            for (int iy = 0; iy < 30; ++iy, ++k) {
                wall[dim * k] = 0.5f;
                wall[dim * k + 1] = -0.3f + 0.02f * (float)iy;
                if (dim == 3) wall[dim * k + 2] = -0.3f + 0.02f * (float)iz;
            }
        assert_int_equal(sph_world_add_boundary_particles(w, k, wall), SPH_OK);
        const float a[3] = {0.2f, -0.05f, -0.05f}, c[3] = {0.3f, 0.05f, 0.05f}, v[3] = {10.0f, 0, 0};
        uint32_t n = 0;
        assert_int_equal(sph_world_add_box(w, a, c, v, &n), SPH_OK);
        static float x[3 * 2000], before[3 * 2000];
        sph_query q = {0};
        q.positions = x;
        q.capacity = 2000;
        uint32_t got = 0, crossed = 0, limited = 0;
        assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
        const float lo = -0.3f + 5 * 0.02f, hi = 0.28f - 5 * 0.02f;
        for (int f = 0; f < 30; ++f) {
            memcpy(before, x, sizeof(float) * (size_t)dim * got);
            assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            sph_stats s;
            sph_world_get_stats(w, &s);
            limited += s.displacement_limited;
            uint32_t now = 0;
            assert_int_equal(sph_world_query(w, &q, &now), SPH_OK);
            assert_int_equal(now, got); /* none removed: the same index is the same particle */
            for (uint32_t i = 0; i < got; ++i) {
                const float *p = x + dim * i, *b = before + dim * i;
                const int span = p[1] > lo && p[1] < hi && b[1] > lo && b[1] < hi &&
                                 (dim == 2 || (p[2] > lo && p[2] < hi && b[2] > lo && b[2] < hi));
                crossed += span && b[0] < 0.5f && p[0] > 0.5f;
            }
        }
        printf("  PBF %dD 10 m/s jet: %u of %u crossed the wall, %u steps cut by the wall test\n", dim,
               (unsigned)crossed, (unsigned)got, (unsigned)limited);
        assert_int_equal(crossed, 0);
        assert_true(limited > 0); /* the wall test did act */
        sph_world_destroy(w);
    }
}

/* The frame budget: a budget far below what the def's substeps and
 * iterations cost takes fewer iterations than a generous one, and stats
 * report the choice and the compression it left. No timing is asserted:
 * only the direction of the choice. */
static void test_pbf_budget_takes_fewer_iterations(void **state)
{
    (void)state;
    uint32_t iters[2] = {0, 0}, subs[2] = {0, 0};
    float err[2] = {0, 0};
    const float budgets[2] = {1e5f, 1e-3f}; /* ms */
    for (int k = 0; k < 2; ++k) {
        sph_world_def d = pbf_def(0.02f, 1000);
        d.pbf_iterations = 6;
        d.frame_budget_ms = budgets[k];
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&d, &w), SPH_OK);
        const float tmin[3] = {0, 0, 0}, tmax[3] = {0.6f, 0.6f, 0}, cmax[3] = {0.2f, 0.4f, 0};
        assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.06f, SPH_BOX_CLOSED, NULL), SPH_OK);
        assert_int_equal(sph_world_add_box(w, tmin, cmax, NULL, NULL), SPH_OK);
        sph_stats s;
        for (int f = 0; f < 20; ++f) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        sph_world_get_stats(w, &s);
        iters[k] = s.budget_iterations;
        subs[k] = s.budget_substeps;
        err[k] = s.density_solve_error;
        printf("  budget %g ms: %u substeps x %u iterations chosen, mean compression left %.3f %%\n",
               (double)budgets[k], (unsigned)subs[k], (unsigned)iters[k], 100.0 * (double)err[k]);
        sph_world_destroy(w);
    }
    assert_int_equal(iters[0], 6); /* generous: the def's own */
    assert_true(iters[1] < iters[0]);
    assert_true(subs[1] <= subs[0]);
    assert_true(subs[1] >= 1 && iters[1] >= 1);
    assert_true(err[1] > 0.0f); /* the error it accepted is reported */
}

/* The OpenCL backend runs PBF (it refused it before src/sph_opencl_pbf.c):
 * a small column in a tank steps 10 frames with the solver's iterations,
 * or the test skips, saying why, where no OpenCL world can be made. */
static void test_pbf_opencl_runs(void **state)
{
    (void)state;
    test_log lg = {0};
    sph_world_def d = pbf_def(0.02f, 400);
    d.backend = SPH_BACKEND_OPENCL;
    d.logger.fn = test_log_fn;
    d.logger.user = &lg;
    sph_world *w = NULL;
    const sph_status st = sph_world_create(&d, &w);
    if (st == SPH_ERR_BACKEND_UNAVAILABLE) {
        print_message("SKIP: no OpenCL world here: %s\n", lg.count ? lg.last : "(no message)");
        skip();
        return;
    }
    assert_int_equal(st, SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.4f, 0.5f, 0}, cmax[3] = {0.2f, 0.3f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 2 * 0.02f, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, tmin, cmax, NULL, &n), SPH_OK);
    for (int f = 0; f < 10; ++f) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    sph_stats s;
    sph_world_get_stats(w, &s);
    assert_int_equal(s.particle_count, n);
    assert_true(s.density_iterations >= s.substeps * d.pbf_iterations);
    assert_true(s.max_speed > 0.1f); /* the column is collapsing */
    sph_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pbf_settled_tank_depth),
        cmocka_unit_test(test_pbf_dam_break_front),
        cmocka_unit_test(test_pbf_jet_does_not_tunnel),
        cmocka_unit_test(test_pbf_budget_takes_fewer_iterations),
        cmocka_unit_test(test_pbf_opencl_runs),
    };
    return cmocka_run_group_tests_name("pbf", tests, NULL, NULL);
}
