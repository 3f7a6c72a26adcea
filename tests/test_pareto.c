/* SPDX-License-Identifier: MIT */
/* The accuracy study's Pareto front, on made-up points. */
#include "test_util.h"

#include "../bench/pareto.h"

static void test_front_of_made_up_points(void **st)
{
    (void)st;
    /* (time, error): A and C and E are the front; B is beaten by A, D by C,
     * F failed, G ties A on time with a worse error. */
    sph_pareto_point p[] = {
        {1.0, 0.50, 1, 0}, /* A: fastest */
        {2.0, 0.60, 1, 0}, /* B: slower and worse than A */
        {3.0, 0.20, 1, 0}, /* C */
        {4.0, 0.25, 1, 0}, /* D: beaten by C */
        {9.0, 0.05, 1, 0}, /* E: most accurate */
        {0.5, 0.01, 0, 0}, /* F: failed, would beat all */
        {1.0, 0.55, 1, 0}, /* G: same time as A, worse */
    };
    sph_pareto_mark(p, 7);
    const int want[] = {1, 0, 1, 0, 1, 0, 0};
    for (int i = 0; i < 7; ++i) assert_int_equal(p[i].on_front, want[i]);
    /* identical points are both on the front (neither is strictly better) */
    sph_pareto_point q[] = {{1.0, 0.1, 1, 0}, {1.0, 0.1, 1, 0}};
    sph_pareto_mark(q, 2);
    assert_true(q[0].on_front && q[1].on_front);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_front_of_made_up_points)};
    return cmocka_run_group_tests_name("pareto", tests, NULL, NULL);
}
