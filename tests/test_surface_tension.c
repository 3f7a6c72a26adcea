/* SPDX-License-Identifier: MIT */
/* Surface tension and adhesion (Akinci, Akinci & Teschner 2013): the 2D
 * kernel normalisations we derived, square to circle, the mode-2 oscillation
 * of a drop (period against gamma, effective sigma), adhesion slowing a drop
 * on a wall, strong cohesion staying stable, and zero cost when off. */
#include "test_util.h"

#include <math.h>

#include "sph_formulas.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#include "../bench/drop_oscillation.h" /* the oscillating drop, as the accuracy study runs it */

static double radial(int dim, double h, int adhesion)
{
    const int n = 20000;
    double sum = 0.0, step = h / n;
    for (int i = 0; i <= n; ++i) {
        double r = i * step, wgt = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
        double f =
            adhesion ? sph_adhesion_a(dim, (float)h, (float)r) : sph_cohesion_c(dim, (float)h, (float)r);
        sum += wgt * f * (dim == 2 ? 2 * M_PI * r : 4 * M_PI * r * r);
    }
    return sum * step / 3.0;
}

/* The 2D forms keep the paper's 3D integrals (79/336 for C, 0.0157754 for A)
 * at every h: see the derivation in src/sph_formulas.h. */
static void test_2d_normalisations(void **st)
{
    (void)st;
    const double hs[] = {0.05, 0.3, 1.0};
    for (int k = 0; k < 3; ++k) {
        double c3 = radial(3, hs[k], 0), c2 = radial(2, hs[k], 0);
        double a3 = radial(3, hs[k], 1), a2 = radial(2, hs[k], 1);
        if (fabs(c3 - 79.0 / 336.0) > 1e-3 * c3) fail_msg("3D cohesion integral %.6f", c3);
        if (fabs(c2 - c3) > 1e-3 * c3) fail_msg("2D cohesion integral %.6f vs 3D %.6f", c2, c3);
        if (fabs(a3 - 0.0157754) > 2e-3 * a3) fail_msg("3D adhesion integral %.6f", a3);
        if (fabs(a2 - a3) > 2e-3 * a3) fail_msg("2D adhesion integral %.6f vs 3D %.6f", a2, a3);
    }
    /* shapes: cohesion repels close pairs and attracts far ones; A only beyond h/2 */
    assert_true(sph_cohesion_c(2, 1.0f, 0.1f) < 0.0f);
    assert_true(sph_cohesion_c(2, 1.0f, 0.7f) > 0.0f);
    assert_true(sph_adhesion_a(3, 1.0f, 0.4f) == 0.0f && sph_adhesion_a(3, 1.0f, 0.75f) > 0.0f);
}

/* circularity 4 pi A / P^2 of the convex hull (Andrew's monotone chain) */
static int cmp_pt(const void *a, const void *b)
{
    const float *p = (const float *)a, *q = (const float *)b;
    if (p[0] != q[0]) return p[0] < q[0] ? -1 : 1;
    return (p[1] > q[1]) - (p[1] < q[1]);
}
static double turn(const float *o, const float *a, const float *b)
{
    return (double)(a[0] - o[0]) * (b[1] - o[1]) - (double)(a[1] - o[1]) * (b[0] - o[0]);
}
static double circularity(float *p, int n)
{
    static float hull[2 * 8192];
    qsort(p, (size_t)n, 2 * sizeof(float), cmp_pt);
    int k = 0;
    for (int i = 0; i < n; ++i) {
        while (k >= 2 && turn(hull + 2 * (k - 2), hull + 2 * (k - 1), p + 2 * i) <= 0) k--;
        memcpy(hull + 2 * k++, p + 2 * i, 2 * sizeof(float));
    }
    for (int i = n - 2, t = k + 1; i >= 0; --i) {
        while (k >= t && turn(hull + 2 * (k - 2), hull + 2 * (k - 1), p + 2 * i) <= 0) k--;
        memcpy(hull + 2 * k++, p + 2 * i, 2 * sizeof(float));
    }
    k--;
    double area = 0.0, perim = 0.0;
    for (int i = 0; i < k; ++i) {
        int j = (i + 1) % k;
        area += (double)hull[2 * i] * hull[2 * j + 1] - (double)hull[2 * j] * hull[2 * i + 1];
        perim += hypot(hull[2 * j] - hull[2 * i], hull[2 * j + 1] - hull[2 * i + 1]);
    }
    return 4.0 * M_PI * fabs(area) / 2.0 / (perim * perim);
}

static double square_circularity_after(uint32_t effects, float seconds)
{
    sph_world_def d = test_def_wcsph();
    d.gravity[1] = 0.0f;
    d.particle_spacing = 0.01f;
    d.particle_capacity = 1000;
    d.boundary_capacity = 0;
    d.effects = effects;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float a[3] = {0, 0, 0}, b[3] = {0.2f, 0.2f, 0};
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, a, b, NULL, &n), SPH_OK);
    for (int f = 0; f < (int)(seconds * 60.0f); ++f)
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    static float x[2 * 1000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 1000;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    sph_world_destroy(w);
    return circularity(x, (int)got);
}

static void test_square_becomes_round(void **st)
{
    (void)st;
    /* measured: 0.785 (a square) -> 0.946 after 1/6 s with gamma = 1 */
    const double with = square_circularity_after(SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION, 0.5f);
    const double without = square_circularity_after(SPH_EFFECT_VISCOSITY, 0.5f);
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  circularity after 0.5 s: %.3f with, %.3f without\n", with, without);
    assert_true(with > 0.9);
    assert_true(without < 0.85);
}

/* ---- oscillating 2D drop (Rayleigh 1879; docs/validation.md) ----------
 *
 * A drop of radius r0 in zero gravity, perturbed in mode 2, oscillates with
 *   omega^2 = (n^3 - n) sigma / (rho r0^3) = 6 sigma / (rho r0^3)   (n = 2)
 * (Rayleigh's 2D result, gas neglected). Akinci's gamma is not sigma, but
 * both of its forces are linear in gamma, so sigma_eff should be too and
 * the period should scale as 1 / sqrt(gamma): doubling gamma divides it by
 * sqrt(2). The test measures the period from the zero crossings of the
 * second-moment difference Q = <x^2> - <y^2> (about the centre of mass),
 * prints the sigma the period implies, and checks the ratio.
 *
 * The choices, and why (each measured on this scene, scalar path):
 * - r0 = 0.1 m at spacing 1 cm: 316 particles, cheap (about 12 s for both
 *   runs on one core).
 * - Support radius h = 3 spacings instead of the default 2.1. At 2.1 the
 *   drop behaves like an elastic solid that yields: at gamma = 2 it swung
 *   once, then crept (zero crossings at 0.21, 1.16 and 1.55 s where a
 *   period of about 0.7 s was expected, Q stalled for tenths of a second at
 *   each extreme), and at gamma = 1 it stuck on such plateaus between
 *   swings (crossings at 0.40 and 1.46 s only, in 1.5 s). The cohesion
 *   kernel is repulsive below 0.273 h, which is 0.57 spacings at h = 2.1:
 *   cohesion squeezes neighbours well inside the lattice spacing and, with
 *   only 12 neighbours, each particle sits in a deep well, so the lattice
 *   resists shear. At h = 3 spacings (0.82 spacings, 28 neighbours) the
 *   forces are smoother, the particles slide, and gamma = 1 and 2 give clean
 *   oscillations (gamma = 4: two clean periods, then damped into noise).
 * - Stiffness k = 100 (c0 = 10 m/s, 100x the flow speed): the Laplace
 *   pressure sigma / r0 is under 1 kPa, so compression stays below 0.1 %, and
 *   the CFL step is 3x longer than at the default k = 1000.
 * - Viscosity off while oscillating (a physical nu would damp mode 2 at
 *   4 nu / r0^2: negligible, and the effect only adds cost); on at 5 Pa s
 *   for 0.3 s of relaxation first, which damps the ripples of the square
 *   lattice cut into a disc.
 * - The perturbation is the mode-2 potential flow v = a (x, -y), with
 *   a = sqrt(gamma) 1/s, so both runs reach the same deformation (about
 *   10 % of the radius); the same amplitude at gamma = 2 came out noisier. */
/* The drop's base def: what the study's choices above set; the scene is in
 * bench/drop_oscillation.h, shared with the accuracy study. */
static drop_result oscillating_drop(float gamma, float max_seconds)
{
    const float dx = 0.01f;
    sph_world_def d = test_def_wcsph();
    d.particle_spacing = dx;
    d.smoothing_radius = 3.0f * dx;
    d.stiffness = 100.0f;
    drop_result r = drop_oscillate(&d, gamma, max_seconds, 0u);
    assert_false(r.failed);
    return r;
}

/* Measured (scalar, gcc -O2): gamma 1: period 1.032 s, sigma_eff 6.23 N/m;
 * gamma 2: 0.726 s, 12.6 N/m; ratio 0.703 against 1/sqrt(2) = 0.707
 * (-0.6 %). The period is sensitive at the 10 % level: moving the scene
 * into bench/drop_oscillation.h changed nothing but rounding (Q agreed to 8
 * digits for the first 0.4 s), yet the gamma = 1 period went from 0.948 s
 * to 1.032 s and the ratio from 0.737 to 0.703. Hence the 15 % bound. */
static void test_drop_oscillation_period(void **st)
{
    (void)st;
    const drop_result one = oscillating_drop(1.0f, 4.0f), two = oscillating_drop(2.0f, 3.0f);
    const drop_result *r[2] = {&one, &two};
    for (int k = 0; k < 2; ++k) {
        print_message("  gamma %d: %u particles, r0 %.4f m, deformation up to %.3f, period %.4f s "
                      "(%d zero crossings), effective sigma %.3f N/m\n",
                      k + 1, r[k]->n, r[k]->r0, r[k]->q_max, r[k]->period, r[k]->crossings, r[k]->sigma);
        assert_int_equal(r[k]->end, r[k]->n);                     /* nothing lost */
        assert_int_equal(r[k]->crossings, DROP_HALF_PERIODS + 1); /* it oscillated, two full periods */
        assert_true(r[k]->q_max > 0.05 && r[k]->q_max < 0.5);     /* a real but moderate deformation */
    }
    const double ratio = two.period / one.period, expect = 1.0 / sqrt(2.0);
    print_message("  period ratio gamma 2 / gamma 1: %.3f (1/sqrt(2) = %.3f, %+.1f %%); sigma ratio %.3f\n",
                  ratio, expect, 100.0 * (ratio / expect - 1.0), two.sigma / one.sigma);
    assert_true(fabs(ratio / expect - 1.0) < 0.15);
}

/* A block of water on a vertical wall: with strong adhesion it slides down
 * more slowly than without. Returns the mean height after `seconds`. */
static double mean_height_on_wall(float beta, uint32_t effects, float wall_factor)
{
    sph_world_def d = test_def_wcsph();
    d.particle_spacing = 0.01f;
    d.particle_capacity = 1000;
    d.boundary_capacity = 20000;
    d.adhesion = beta;
    d.effects = effects;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    assert_int_equal(sph_world_set_boundary_adhesion(w, wall_factor), SPH_OK);
    const float a[3] = {0, 0, 0}, b[3] = {0.5f, 0.5f, 0}, c[3] = {0, 0.3f, 0}, e[3] = {0.06f, 0.36f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, a, b, 0.03f, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, c, e, NULL, &n), SPH_OK);
    for (int f = 0; f < 10; ++f) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    static float x[2 * 1000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 1000;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    double y = 0.0;
    for (uint32_t i = 0; i < got; ++i) y += x[2 * i + 1];
    sph_world_destroy(w);
    return y / got;
}

static void test_adhesion_holds_a_drop_on_a_wall(void **st)
{
    (void)st;
    const uint32_t on = SPH_EFFECT_VISCOSITY | SPH_EFFECT_ADHESION;
    const double free_fall = mean_height_on_wall(20.0f, SPH_EFFECT_VISCOSITY, 1.0f);
    const double sticky = mean_height_on_wall(20.0f, on, 1.0f);
    const double repellent = mean_height_on_wall(20.0f, on, 0.0f); /* factor 0: no adhesion */
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  mean height after 1/6 s: %.4f without, %.4f with adhesion, %.4f on a repellent wall\n",
               free_fall, sticky, repellent);
    assert_true(sticky > free_fall + 0.01); /* measured 0.2255 vs 0.1936 m */
    assert_true(fabs(repellent - free_fall) < 0.002);
}

static void test_strong_cohesion_stays_stable(void **st)
{
    (void)st;
    sph_world_def d = test_def_wcsph();
    d.gravity[1] = 0.0f;
    d.particle_spacing = 0.01f;
    d.particle_capacity = 1000;
    d.boundary_capacity = 0;
    d.surface_tension = 50.0f; /* 50x the default */
    d.effects = SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION;
    d.max_substeps = 1;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float a[3] = {0, 0, 0}, b[3] = {0.2f, 0.2f, 0};
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, a, b, NULL, &n), SPH_OK);
    float vmax = 0.0f;
    for (int s = 0; s < 2000; ++s) {
        assert_int_equal(sph_world_step(w, 1.0f / 4000.0f), SPH_OK);
        sph_stats t;
        sph_world_get_stats(w, &t);
        vmax = fmaxf(vmax, t.max_speed);
        assert_int_equal(t.particle_count, n);
    }
    static float x[2 * 1000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 1000;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    double cx = 0.0, cy = 0.0, far = 0.0;
    for (uint32_t i = 0; i < got; ++i) {
        assert_true(isfinite(x[2 * i]) && isfinite(x[2 * i + 1]));
        cx += x[2 * i] / got;
        cy += x[2 * i + 1] / got;
    }
    for (uint32_t i = 0; i < got; ++i) far = fmax(far, hypot(x[2 * i] - cx, x[2 * i + 1] - cy));
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  gamma 50: max speed %.3f m/s over 2000 steps, farthest particle %.3f m from the centre\n",
               (double)vmax, far);
    assert_true(vmax < sqrtf(d.stiffness)); /* below the guard: never clamped */
    assert_true(far < 0.2);                 /* one blob (the square's half-diagonal is 0.14 m) */
    sph_world_destroy(w);
}

/* Off means absent from the step: no pass. Its arrays are made at create
 * (sph.h, sph_world_create), so switching on and off allocates and frees
 * nothing, and particle state is kept. */
static void test_zero_cost_when_off(void **st)
{
    (void)st;
    test_alloc counter = {0, 0, 0, -1};
    sph_world_def d = test_def_wcsph();
    d.particle_capacity = 500;
    d.boundary_capacity = 2000;
    d.allocator.alloc = test_alloc_fn;
    d.allocator.free = test_free_fn;
    d.allocator.user = &counter;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const long allocs_off = counter.allocs;
    const float a[3] = {0, 0, 0}, b[3] = {0.3f, 0.3f, 0}, c[3] = {0.1f, 0.1f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, a, b, 0.04f, SPH_BOX_CLOSED, NULL), SPH_OK);
    assert_int_equal(sph_world_add_box(w, a, c, NULL, NULL), SPH_OK);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    sph_stats s;
    sph_world_get_stats(w, &s);
    assert_int_equal(s.pass_enabled[SPH_PASS_NORMALS], 0);
    assert_int_equal(s.pass_enabled[SPH_PASS_SURFACE_TENSION], 0);
    assert_int_equal(s.pass_enabled[SPH_PASS_ADHESION], 0);
    assert_true(s.pass_seconds[SPH_PASS_SURFACE_TENSION] == 0.0);
    assert_int_equal(counter.allocs, allocs_off);

    static float before[2 * 500], after[2 * 500];
    sph_query q = {0};
    q.positions = before;
    q.capacity = 500;
    uint32_t n = 0;
    sph_world_query(w, &q, &n);
    assert_int_equal(sph_world_set_effects(w, SPH_EFFECT_ALL), SPH_OK);
    assert_int_equal(counter.allocs, allocs_off); /* the normals were made at create */
    q.positions = after;
    sph_world_query(w, &q, &n);
    assert_memory_equal(before, after, sizeof before);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    assert_int_equal(counter.allocs, allocs_off); /* the step allocates nothing */
    sph_world_get_stats(w, &s);
    assert_int_equal(s.pass_enabled[SPH_PASS_NORMALS], 1);
    assert_int_equal(s.pass_enabled[SPH_PASS_SURFACE_TENSION], 1);
    assert_int_equal(s.pass_enabled[SPH_PASS_ADHESION], 1);
    assert_true(s.pass_seconds[SPH_PASS_SURFACE_TENSION] > 0.0);
    const long live_on = counter.live;
    assert_int_equal(sph_world_set_effects(w, SPH_EFFECT_VISCOSITY), SPH_OK);
    assert_int_equal(counter.live, live_on); /* kept for the next switch */
    sph_world_destroy(w);
    assert_int_equal(counter.live, 0);

    /* with the allocator failing, switching on still works: it needs none */
    counter.fail_after = -1;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    counter.fail_after = 0;
    assert_int_equal(sph_world_set_effects(w, SPH_EFFECT_ALL | SPH_EFFECT_XSPH), SPH_OK);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    sph_world_get_stats(w, &s);
    assert_int_equal(s.pass_enabled[SPH_PASS_NORMALS], 1);
    counter.fail_after = -1;
    sph_world_destroy(w);
    assert_int_equal(sph_world_set_boundary_adhesion(NULL, 1.0f), SPH_ERR_MISUSE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_2d_normalisations),
        cmocka_unit_test(test_square_becomes_round),
        cmocka_unit_test(test_drop_oscillation_period),
        cmocka_unit_test(test_adhesion_holds_a_drop_on_a_wall),
        cmocka_unit_test(test_strong_cohesion_stays_stable),
        cmocka_unit_test(test_zero_cost_when_off),
    };
    return cmocka_run_group_tests_name("surface_tension", tests, NULL, NULL);
}
