/* SPDX-License-Identifier: MIT */
/* Pairwise pressure and viscosity forces are antisymmetric: with no gravity
 * and no walls, total momentum stays at its initial value to float round-off
 * over 100 steps, for every kernel, in 2D and 3D. */
#include "test_util.h"

#include <math.h>

static uint32_t rng = 99u;
static float frand(void)
{
    rng = rng * 1664525u + 1013904223u;
    return (float)(rng >> 8) / 16777216.0f - 0.5f;
}

/* A compressed blob (spacing 0.85 dx, so pressure acts) with random
 * velocities; returns the worst drift of total momentum relative to the sum
 * of |m v| (the scale round-off works at). */
static double momentum_drift(int dim, sph_kernel kernel, uint32_t effects)
{
    sph_world_def def = test_def_wcsph();
    def.dim = dim;
    def.kernel = kernel;
    def.effects = effects;
    def.gravity[1] = 0.0f;
    def.particle_capacity = 1000;
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const int side = dim == 2 ? 20 : 8;
    const float dx = 0.85f * def.particle_spacing;
    float x[3 * 1000], v[3 * 1000];
    uint32_t n = 0;
    for (int k = 0; k < (dim == 3 ? side : 1); ++k)
        for (int j = 0; j < side; ++j)
            for (int i = 0; i < side; ++i, ++n) {
                int idx[3] = {i, j, k};
                for (int d = 0; d < dim; ++d) {
                    x[dim * n + d] = dx * (float)idx[d] + 0.002f * frand();
                    v[dim * n + d] = 0.5f * frand();
                }
            }
    assert_int_equal(sph_world_add_particles(w, n, x, v, NULL), SPH_OK);
    const float m = sph_world_particle_mass(w);
    double p0[3] = {0, 0, 0}, scale = 0.0;
    for (uint32_t i = 0; i < n; ++i)
        for (int d = 0; d < dim; ++d) {
            p0[d] += m * v[dim * i + d];
            scale += fabs(m * v[dim * i + d]);
        }
    double worst = 0.0;
    int pressure_seen = 0;
    sph_query q = {0};
    q.velocities = v;
    q.capacity = 1000;
    for (int step = 0; step < 100; ++step) {
        assert_int_equal(sph_world_step(w, 1.0f / 1000.0f), SPH_OK);
        sph_stats s;
        sph_world_get_stats(w, &s);
        pressure_seen |= s.max_density_error > 0.05f; /* the blob really pushes */
        uint32_t got = 0;
        assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
        assert_int_equal(got, n);
        for (int d = 0; d < dim; ++d) {
            double p = 0.0;
            for (uint32_t i = 0; i < n; ++i) p += m * v[dim * i + d];
            worst = fmax(worst, fabs(p - p0[d]) / scale);
        }
    }
    assert_true(pressure_seen);
    sph_world_destroy(w);
    if (getenv("SPH_TEST_VERBOSE")) printf("  dim %d kernel %d: drift %.3g\n", dim, (int)kernel, worst);
    return worst;
}

static void test_momentum_2d(void **state)
{
    (void)state;
    for (int k = 0; k < 3; ++k) {
        double drift = momentum_drift(2, (sph_kernel)k, SPH_EFFECT_VISCOSITY);
        if (drift > 1e-5) fail_msg("kernel %d: momentum drift %.3g", k, drift);
    }
}

static void test_momentum_3d(void **state)
{
    (void)state;
    for (int k = 0; k < 3; ++k) {
        double drift = momentum_drift(3, (sph_kernel)k, SPH_EFFECT_VISCOSITY);
        if (drift > 1e-5) fail_msg("kernel %d: momentum drift %.3g", k, drift);
    }
}

static void test_momentum_pressure_only(void **state)
{
    (void)state;
    double drift = momentum_drift(2, SPH_KERNEL_WENDLAND_C2, SPH_EFFECT_NONE);
    if (drift > 1e-5) fail_msg("momentum drift %.3g", drift);
}

static void test_momentum_xsph(void **state)
{
    (void)state;
    /* XSPH changes only the position update, so the force pairs stay
     * antisymmetric and v's momentum is kept */
    double drift = momentum_drift(2, SPH_KERNEL_WENDLAND_C2, SPH_EFFECT_VISCOSITY | SPH_EFFECT_XSPH);
    if (drift > 1e-5) fail_msg("momentum drift %.3g with XSPH", drift);
}

/* One substep of a resting lattice (no gravity, no pressure) where particle
 * `odd` moves at 1 m/s and the rest stand still; returns the positions. */
static void xsph_one_step(uint32_t effects, float xsph_factor, float *out_x, uint32_t *out_n, uint32_t *odd)
{
    sph_world_def def = test_def_wcsph();
    def.gravity[1] = 0.0f;
    def.effects = effects;
    def.xsph_factor = xsph_factor;
    def.particle_capacity = 400;
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    float x[2 * 400], v[2 * 400] = {0};
    uint32_t n = 0;
    for (int j = 0; j < 15; ++j)
        for (int i = 0; i < 15; ++i, ++n) {
            x[2 * n] = 0.02f * (float)i;
            x[2 * n + 1] = 0.02f * (float)j;
        }
    *odd = 7 * 15 + 7; /* the middle */
    v[2 * *odd] = 1.0f;
    assert_int_equal(sph_world_add_particles(w, n, x, v, NULL), SPH_OK);
    assert_int_equal(sph_world_step(w, 1e-4f), SPH_OK);
    sph_stats st;
    sph_world_get_stats(w, &st);
    assert_int_equal(st.substeps, 1);
    assert_int_equal(st.pass_enabled[SPH_PASS_XSPH], (effects & SPH_EFFECT_XSPH) != 0);
    sph_query q = {0};
    q.positions = out_x;
    q.capacity = 400;
    assert_int_equal(sph_world_query(w, &q, out_n), SPH_OK);
    sph_world_destroy(w);
}

/* Monaghan's XSPH blends the moving particle's position velocity toward its
 * still neighbours': it moves less than v dt, they move along with it, and
 * the blend is antisymmetric, so the centre of mass moves exactly as far
 * as without it. */
static void test_xsph_blends_and_keeps_centre(void **state)
{
    (void)state;
    float xa[2 * 400], xb[2 * 400];
    uint32_t na = 0, nb = 0, odd = 0;
    xsph_one_step(SPH_EFFECT_NONE, 0.5f, xa, &na, &odd);
    xsph_one_step(SPH_EFFECT_XSPH, 0.5f, xb, &nb, &odd);
    assert_int_equal(na, nb);
    double ca = 0.0, cb = 0.0;
    uint32_t moved_with = 0;
    for (uint32_t i = 0; i < na; ++i) {
        ca += xa[2 * i];
        cb += xb[2 * i];
        if (i != odd && xb[2 * i] > xa[2 * i] + 1e-9f) ++moved_with;
    }
    const double step_a = xa[2 * odd] - 0.02 * 7, step_b = xb[2 * odd] - 0.02 * 7;
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  odd particle moved %.4g m without XSPH, %.4g with; %u neighbours dragged; centre shift "
               "%.3g vs %.3g\n",
               step_a, step_b, (unsigned)moved_with, (ca - cb) / na, ca / na);
    assert_true(step_b < 0.9 * step_a); /* its own blend is a real fraction of v */
    assert_true(step_b > 0.2 * step_a);
    assert_true(moved_with >= 4); /* every neighbour inside the support is pulled along */
    assert_true(fabs(ca - cb) < 1e-5 * fabs(step_a) * na + 1e-6 * fabs(ca));
}

/* Viscosity alone damps relative motion: kinetic energy of a shear flow
 * falls, and falls faster with a larger mu. */
static double shear_energy_after(float mu)
{
    sph_world_def def = test_def_wcsph();
    def.gravity[1] = 0.0f;
    def.viscosity = mu;
    def.particle_capacity = 500;
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    float x[2 * 400], v[2 * 400];
    for (int j = 0, n = 0; j < 20; ++j)
        for (int i = 0; i < 20; ++i, ++n) {
            x[2 * n] = 0.02f * (float)i;
            x[2 * n + 1] = 0.02f * (float)j;
            v[2 * n] = j < 10 ? 0.2f : -0.2f;
            v[2 * n + 1] = 0.0f;
        }
    assert_int_equal(sph_world_add_particles(w, 400, x, v, NULL), SPH_OK);
    for (int s = 0; s < 20; ++s) assert_int_equal(sph_world_step(w, 0.005f), SPH_OK);
    sph_stats st;
    sph_world_get_stats(w, &st);
    sph_world_destroy(w);
    return st.kinetic_energy;
}

static void test_viscosity_dissipates(void **state)
{
    (void)state;
    const double e0 = 400 * 0.5 * 0.4 * 0.04; /* about m v^2 / 2 per particle, m ~ 0.4 kg */
    double e_low = shear_energy_after(0.5f), e_high = shear_energy_after(5.0f);
    assert_true(e_high < e_low);
    assert_true(e_low < e0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_momentum_2d),
        cmocka_unit_test(test_momentum_3d),
        cmocka_unit_test(test_momentum_pressure_only),
        cmocka_unit_test(test_momentum_xsph),
        cmocka_unit_test(test_xsph_blends_and_keeps_centre),
        cmocka_unit_test(test_viscosity_dissipates),
    };
    return cmocka_run_group_tests_name("conservation", tests, NULL, NULL);
}
