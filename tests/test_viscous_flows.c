/* SPDX-License-Identifier: MIT */
/* The viscous validation cases of the accuracy study at a coarse setting
 * (scenes in bench/viscous_flows.h): plane Poiseuille flow between no-slip
 * walls, periodic in x, a periodic shear wave, and the 2D Taylor-Green
 * vortex, periodic in x and y.
 * The bounds are what the library's viscosity gives at these resolutions
 * (measured, in each test's comment) with a margin; docs/accuracy.md has the
 * sweeps. */
#include "test_util.h"

#include <math.h>

#include "../bench/viscous_flows.h"

static void quiet(sph_world_def *d) { d->logger.min_level = SPH_LOG_ERROR; }

/* 10 rows across the channel (dx = 1 cm). Measured: worst row error 0.24 of
 * u_max, centreline 0.062 m/s for 0.05 (the no-slip plane sits about half a
 * spacing beyond the wall's first layer, so the channel is effectively
 * wider); with free-slip walls the flow does not develop a profile at all. */
static void test_poiseuille_profile(void **state)
{
    (void)state;
    sph_world_def d = poiseuille_def(0.01f);
    quiet(&d);
    const flow_result r = poiseuille_run(&d);
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  poiseuille dx 0.01: error %.4f of u_max, centreline %.4f m/s (exact %.4f), %u particles\n",
               r.error, r.measured, r.expected, (unsigned)r.particles);
    assert_false(r.failed);
    assert_true(r.error < 0.35);
    assert_true(r.measured > 0.8 * r.expected && r.measured < 1.35 * r.expected);

    /* free slip: nothing holds the fluid back, it accelerates as a plug */
    d.wall_friction = 0.0f;
    const flow_result slip = poiseuille_run(&d);
    assert_false(slip.failed);
    assert_true(slip.measured > 2.0 * r.expected);
}

/* A periodic shear wave u = sin(2 pi y), v = 0: an exact Navier-Stokes
 * solution without pressure, whose kinetic energy decays at 2b = -8 pi^2 nu.
 * This isolates the viscosity operator. Measured (dx 0.04, nu 0.01): -0.739
 * against -0.790 /s with Wendland C2 (-6 %: the rest lattice's sum of the
 * Laplacian's second moment at h = 2.1 dx is 0.949 of its integral), -0.790
 * with the cubic spline (h 2.1 dx). */
static void test_shear_wave_decay(void **state)
{
    (void)state;
    for (int k = SPH_KERNEL_CUBIC; k <= SPH_KERNEL_WENDLAND_C2; ++k) {
        sph_world_def d = taylorgreen_def(0.04f);
        quiet(&d);
        d.kernel = (sph_kernel)k;
        d.viscosity = 10.0f; /* nu = 0.01 */
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&d, &w), SPH_OK);
        uint32_t n = 0;
        for (int j = 0; j < 25; ++j)
            for (int i = 0; i < 25; ++i, ++n) {
                flow_x[2 * n] = ((float)i + 0.5f) * 0.04f;
                flow_x[2 * n + 1] = ((float)j + 0.5f) * 0.04f;
                flow_v[2 * n] = sinf(6.28318531f * flow_x[2 * n + 1]);
                flow_v[2 * n + 1] = 0.0f;
            }
        assert_int_equal(sph_world_add_particles(w, n, flow_x, flow_v, NULL), SPH_OK);
        double e0 = 0.0, e1 = 0.0;
        for (int f = 0; f < 50; ++f) {
            assert_int_equal(sph_world_step(w, 0.01f), SPH_OK);
            sph_stats st;
            sph_world_get_stats(w, &st);
            if (f == 0) e0 = st.kinetic_energy;
            e1 = st.kinetic_energy;
        }
        sph_world_destroy(w);
        const double rate = log(e1 / e0) / 0.49, expect = -8.0 * M_PI * M_PI * 0.01;
        if (getenv("SPH_TEST_VERBOSE"))
            printf("  shear wave, kernel %d: KE decay rate %.3f /s (exact %.3f)\n", k, rate, expect);
        assert_true(fabs(rate / expect - 1.0) < 0.1);
    }
}

/* 25 x 25 particles (dx = 4 cm), Re 100, Mach 0.1, 1 s. Weakly compressible
 * SPH without particle shifting dissipates this vortex far too fast: the
 * energy decays at -7.2 /s against 2b = -1.58 /s (measured; -7.7 at dx
 * 0.02, so it is not resolution). The shear wave above shows the viscosity
 * is right, so the excess is the pressure's: particle disorder where the
 * vortex pressure goes negative (tensile instability). A background pressure
 * of 10 kPa keeps p > 0 there and cuts the error from 3.6 to 1.2. The bounds
 * pin both measurements with a margin. */
static void test_taylorgreen_decay(void **state)
{
    (void)state;
    sph_world_def d = taylorgreen_def(0.04f);
    quiet(&d);
    const flow_result r = taylorgreen_run(&d, 1.0f);
    d.background_pressure = 1e4f;
    const flow_result rb = taylorgreen_run(&d, 1.0f);
    if (getenv("SPH_TEST_VERBOSE"))
        printf(
            "  taylor-green dx 0.04: decay rate %.3f /s (exact %.3f), error %.3f; with p_b 10 kPa %.3f /s, "
            "error %.3f\n",
            r.measured, r.expected, r.error, rb.measured, rb.error);
    assert_false(r.failed || rb.failed);
    assert_int_equal(r.particles, 625);
    assert_true(r.measured < 0.0 && rb.measured < 0.0); /* it decays */
    assert_true(r.error < 4.5);
    assert_true(rb.error < 0.6 * r.error);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_poiseuille_profile),
        cmocka_unit_test(test_shear_wave_decay),
        cmocka_unit_test(test_taylorgreen_decay),
    };
    return cmocka_run_group_tests_name("viscous_flows", tests, NULL, NULL);
}
