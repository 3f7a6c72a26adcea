/* SPDX-License-Identifier: MIT */
/* A 2D dam break (column L x 2L in a tank 4L wide) runs 1 s of simulated
 * time: no NaN, no particle leaves the container, the surge front moves and
 * follows Koshizuka & Oka 1996 loosely (their data: docs/validation.md). */
#include "test_util.h"

#include <math.h>

#include "../bench/koshizuka_oka.h"

static void test_dam_break_2d(void **state)
{
    (void)state;
    const float L = 0.25f, g = 9.81f, dx = 0.0125f;
    sph_world_def def = test_def_wcsph();
    def.particle_spacing = dx;
    def.particle_capacity = 1000;
    def.boundary_capacity = 4000;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    float tmin[3] = {0, 0, 0}, tmax[3] = {4 * L, 3 * L, 0};
    float cmin[3] = {0, 0, 0}, cmax[3] = {L, 2 * L, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 3 * dx, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, cmin, cmax, NULL, &n), SPH_OK);
    assert_int_equal(n, 20 * 40);

    static float x[2 * 1000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 1000;
    double worst_err = 0.0, sum_err2 = 0.0;
    int compared = 0;
    double last_front = 0.0;
    for (int f = 0; f < 60; ++f) {
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        uint32_t got = 0;
        assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
        assert_int_equal(got, n);
        float front = 0.0f;
        for (uint32_t i = 0; i < got; ++i) {
            const float px = x[2 * i], py = x[2 * i + 1];
            assert_true(isfinite(px) && isfinite(py));
            /* inside the container: never past the first wall layer */
            if (px < -0.5f * dx || px > 4 * L + 0.5f * dx || py < -0.5f * dx || py > 3 * L + 0.5f * dx)
                fail_msg("frame %d: particle %u at (%.4f, %.4f) left the tank", f, (unsigned)i, px, py);
            front = fmaxf(front, px);
        }
        sph_stats s;
        sph_world_get_stats(w, &s);
        double T = s.simulated_time * sqrt(2.0 * g / L), Z = front / L;
        assert_true(Z >= last_front - 0.05); /* the front does not run backwards before the wall */
        last_front = Z;
        if (T > 0.5 && T <= 3.0) { /* K&O's range, before the wave hits the far wall */
            double e = fabs(Z - ko_at(T)) / ko_at(T);
            worst_err = fmax(worst_err, e);
            sum_err2 += e * e;
            ++compared;
        }
    }
    sph_stats s;
    sph_world_get_stats(w, &s);
    assert_true(s.simulated_time > 0.99 && s.simulated_time < 1.01);
    assert_int_equal(s.removed_out_of_domain, 0);
    double rms = sqrt(sum_err2 / compared);
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  dam break: front RMS error %.1f%%, worst %.1f%% over %d frames, final front %.2f L\n",
               100 * rms, 100 * worst_err, compared, last_front);
    assert_true(compared >= 12);
    assert_true(last_front > 2.5); /* the surge really travelled */
    assert_true(rms < 0.15);       /* loose: within 15 % RMS of K&O at 20 x 40 particles */
    sph_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_dam_break_2d),
    };
    return cmocka_run_group_tests_name("dam_break", tests, NULL, NULL);
}
