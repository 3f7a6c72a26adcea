/* SPDX-License-Identifier: MIT */
/* A hydrostatic tank settles: density error within 1-3 %, pressure follows
 * rho0 g depth, and the fluid comes to rest (docs/validation.md). */
#include "test_util.h"

#include <math.h>

typedef struct tank_result {
    float max_density_error;
    float max_speed;
    double worst_bin; /* worst |mean p of a depth bin - rho0 g depth| / (rho0 g H) */
    int bins, monotone;
    uint32_t count, count_after;
    float min_pos[3], max_pos[3];
} tank_result;

static tank_result settle_tank(int dim, sph_kernel kernel, float seconds)
{
    sph_world_def def = test_def_wcsph();
    def.dim = dim;
    def.kernel = kernel;
    def.particle_spacing = dim == 2 ? 0.02f : 0.04f;
    def.particle_capacity = 2000;
    def.boundary_capacity = 20000;
    def.viscosity = 5.0f; /* settle faster */
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float H = 0.4f, Wd = dim == 2 ? 0.4f : 0.32f;
    float tmin[3] = {0, 0, 0}, tmax[3] = {Wd, H + 0.1f, Wd};
    float fluid_lo[3] = {0, 0, 0}, fluid_hi[3] = {Wd, H, Wd};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.05f, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, fluid_lo, fluid_hi, NULL, &n), SPH_OK);
    const int frames = (int)(seconds * 60.0f);
    for (int f = 0; f < frames; ++f) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);

    tank_result r;
    memset(&r, 0, sizeof r);
    r.count = n;
    sph_stats s;
    assert_int_equal(sph_world_get_stats(w, &s), SPH_OK);
    r.max_density_error = s.max_density_error;
    r.max_speed = s.max_speed;
    r.count_after = s.particle_count;
    static float x[3 * 2000], p[2000];
    sph_query q = {0};
    q.positions = x;
    q.pressures = p;
    q.capacity = 2000;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    /* free surface = mean height of the topmost particles + dx/2 */
    float top = 0.0f;
    for (uint32_t i = 0; i < got; ++i) top = fmaxf(top, x[dim * i + 1]);
    double surface = top + 0.5 * def.particle_spacing;
    const double g = 9.81, rho0 = def.rest_density, h = sph_world_smoothing_radius(w);
    /* mean pressure in depth bins of two spacings (particle pressures are
     * noisy; a profile is a mean), skipping the truncated kernel at the free
     * surface (depth < 2h) and next to the floor (height < h) */
    enum { NB = 64 };
    double bin_p[NB] = {0}, bin_d[NB] = {0};
    int bin_n[NB] = {0};
    const double bin_w = (dim == 2 ? 2.0 : 1.0) * def.particle_spacing; /* 3D tank is 10 deep */
    int m = 0;
    for (int d = 0; d < 3; ++d) {
        r.min_pos[d] = 1e9f;
        r.max_pos[d] = -1e9f;
    }
    for (uint32_t i = 0; i < got; ++i) {
        for (int d = 0; d < dim; ++d) {
            r.min_pos[d] = fminf(r.min_pos[d], x[dim * i + d]);
            r.max_pos[d] = fmaxf(r.max_pos[d], x[dim * i + d]);
        }
        double depth = surface - x[dim * i + 1];
        if (depth < 2.0 * h || x[dim * i + 1] < h) continue; /* kernel truncated by surface or floor */
        int b = (int)(depth / bin_w);
        if (b >= NB) continue;
        bin_p[b] += p[i];
        bin_d[b] += depth;
        bin_n[b]++;
        ++m;
    }
    r.worst_bin = 0.0;
    r.monotone = 1;
    double prev = -1.0;
    for (int b = 0; b < NB; ++b) {
        if (bin_n[b] < 3) continue;
        double pm = bin_p[b] / bin_n[b], dm = bin_d[b] / bin_n[b];
        r.worst_bin = fmax(r.worst_bin, fabs(pm - rho0 * g * dm) / (rho0 * g * H));
        if (pm < prev - 0.02 * rho0 * g * H) r.monotone = 0; /* 2 % slack for noise */
        prev = pm;
        r.bins++;
    }
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  %dD kernel %d: %u particles, rho err %.3f%%, vmax %.4f, worst bin %.3f rho0 g H, %d bins "
               "%s (%d interior)\n",
               dim, (int)kernel, (unsigned)n, 100.0 * r.max_density_error, (double)r.max_speed, r.worst_bin,
               r.bins, r.monotone ? "monotone" : "NOT monotone", m);
    sph_world_destroy(w);
    return r;
}

static void check_tank(const tank_result *r, int dim, int check_profile)
{
    assert_int_equal(r->count_after, r->count);
    assert_true(r->max_density_error < 0.03f);  /* 1-3 % band of the issue */
    assert_true(r->max_density_error > 0.001f); /* gravity compresses: a real pressure field */
    /* The mean pressure of every depth bin is within 35 % of the bottom
     * pressure rho0 g H from rho0 g depth, and grows with depth. This is a
     * coarse tank (10-20 particles deep); measured worst bins: 0.33 (2D
     * Wendland), 0.31 (2D cubic), 0.22 (3D). WCSPH pressure is noisy: settled
     * particles pack differently from the lattice the mass was calibrated on,
     * which shifts density by ~0.1 % and so pressure by ~0.1 % k rho0. */
    if (check_profile) {
        assert_true(r->bins >= 3);
        assert_true(r->worst_bin < 0.35);
        assert_true(r->monotone);
    }
    assert_true(r->max_speed < 0.05f); /* settled */
    for (int d = 0; d < dim; ++d) assert_true(r->min_pos[d] > 0.0f);
}

static void test_tank_2d(void **state)
{
    (void)state;
    tank_result r = settle_tank(2, SPH_KERNEL_WENDLAND_C2, 2.0f);
    check_tank(&r, 2, 1);
}

static void test_tank_2d_cubic(void **state)
{
    (void)state;
    tank_result r = settle_tank(2, SPH_KERNEL_CUBIC, 2.0f);
    check_tank(&r, 2, 1);
}

static void test_tank_3d(void **state)
{
    (void)state;
    tank_result r = settle_tank(3, SPH_KERNEL_WENDLAND_C2, 3.0f);
    check_tank(&r, 3, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tank_2d),
        cmocka_unit_test(test_tank_2d_cubic),
        cmocka_unit_test(test_tank_3d),
    };
    return cmocka_run_group_tests_name("hydrostatic", tests, NULL, NULL);
}
