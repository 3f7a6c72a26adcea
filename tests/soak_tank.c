/* SPDX-License-Identifier: MIT */
/* Soak (make test-soak, not part of make test): a resting 2D tank for 100k
 * substeps. Energy must not creep up and volume must be kept. */
#include "test_util.h"

#include <math.h>

static void test_resting_tank_100k_steps(void **st)
{
    (void)st;
    sph_world_def d = test_def_wcsph();
    d.particle_capacity = 1000;
    d.boundary_capacity = 4000;
    d.max_substeps = 1;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float a[3] = {0, 0, 0}, b[3] = {0.4f, 0.5f, 0}, c[3] = {0.4f, 0.3f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, a, b, 0.04f, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, a, c, NULL, &n), SPH_OK);
    const float dt = 2e-4f; /* under the CFL limit of this tank: one substep a step */
    const long steps = 100000, settle = 20000;
    static float x[2 * 1000];
    double ke_settled = 0.0, ke_max_late = 0.0, top_settled = 0.0, top_end = 0.0;
    float err_max_late = 0.0f;
    for (long s = 1; s <= steps; ++s) {
        assert_int_equal(sph_world_step(w, dt), SPH_OK);
        if (s < settle || s % 100) continue;
        sph_stats t;
        sph_world_get_stats(w, &t);
        assert_int_equal(t.particle_count, n);
        sph_query q = {0};
        q.positions = x;
        q.capacity = 1000;
        uint32_t got = 0;
        assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
        double top = 0.0; /* mean height of the fluid: volume proxy */
        for (uint32_t i = 0; i < got; ++i) top += x[2 * i + 1];
        top /= got;
        if (s == settle) {
            ke_settled = t.kinetic_energy;
            top_settled = top;
        } else {
            ke_max_late = fmax(ke_max_late, t.kinetic_energy);
            err_max_late = fmaxf(err_max_late, t.max_density_error);
        }
        top_end = top;
    }
    printf("  soak: KE after settling %.3g J, max KE later %.3g J, mean height %.5f -> %.5f m, "
           "max density error %.3f %%\n",
           ke_settled, ke_max_late, top_settled, top_end, 100.0 * err_max_late);
    assert_true(ke_max_late <= fmax(2.0 * ke_settled, 1e-3)); /* no creeping energy */
    assert_true(fabs(top_end - top_settled) < 0.002);         /* volume kept within 2 mm of mean height */
    assert_true(err_max_late < 0.03f);
    sph_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_resting_tank_100k_steps)};
    return cmocka_run_group_tests_name("soak", tests, NULL, NULL);
}
