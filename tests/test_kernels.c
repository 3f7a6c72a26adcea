/* SPDX-License-Identifier: MIT */
/* Smoothing kernels and EOS (src/sph_formulas.h): normalisation, gradients
 * and Laplacians against finite differences, viscosity-Laplacian consistency,
 * and r = 0. Catches the known wrong-constant bugs (docs/validation.md). */
#include "test_util.h"

#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#include "sph_formulas.h"

static const int kinds[] = {SPH_K_MUELLER, SPH_K_CUBIC, SPH_K_WENDLAND};
static const char *const kind_names[] = {"mueller", "cubic", "wendland"};

/* Integral of f(r) * (2 pi r or 4 pi r^2) over [0, h] by composite Simpson. */
static double radial_integral(double (*f)(const sph_kernel_coeffs *, double), const sph_kernel_coeffs *k)
{
    const int n = 4000;
    const double hstep = k->h / n;
    double sum = 0.0;
    for (int i = 0; i <= n; ++i) {
        double r = i * hstep, wgt = (i == 0 || i == n) ? 1.0 : (i % 2 ? 4.0 : 2.0);
        double shell = k->dim == 2 ? 2.0 * M_PI * r : 4.0 * M_PI * r * r;
        sum += wgt * f(k, r) * shell;
    }
    return sum * hstep / 3.0;
}

static double w_of_r(const sph_kernel_coeffs *k, double r) { return sph_kernel_w(k, (float)(r * r)); }
static double grad_source_of_r(const sph_kernel_coeffs *k, double r)
{
    return sph_kernel_grad_source_w(k, (float)r);
}
static double visc_moment(const sph_kernel_coeffs *k, double r)
{
    return r * r * sph_kernel_visc_lap(k, (float)r) / (2.0 * k->dim);
}

static void test_normalisation(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim)
        for (int i = 0; i < 3; ++i) {
            sph_kernel_coeffs k = sph_kernel_coeffs_make(kinds[i], dim, 0.7f);
            double integral = radial_integral(w_of_r, &k);
            if (fabs(integral - 1.0) > 1e-4)
                fail_msg("%s %dD: integral of W = %.6f", kind_names[i], dim, integral);
            /* the spiky kernel behind Mueller's gradient integrates to 1 too */
            double gi = radial_integral(grad_source_of_r, &k);
            if (fabs(gi - 1.0) > 1e-4)
                fail_msg("%s %dD: gradient kernel integral %.6f", kind_names[i], dim, gi);
        }
}

static void test_gradient_matches_finite_difference(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim)
        for (int i = 0; i < 3; ++i) {
            const float h = 1.0f, e = 1e-3f;
            sph_kernel_coeffs k = sph_kernel_coeffs_make(kinds[i], dim, h);
            double worst = 0.0, scale = 0.0;
            for (float r = 0.02f; r < 0.98f; r += 0.01f) {
                double fd =
                    (sph_kernel_grad_source_w(&k, r + e) - sph_kernel_grad_source_w(&k, r - e)) / (2.0 * e);
                double an = sph_kernel_grad_factor(&k, r) * r; /* dW/dr */
                worst = fmax(worst, fabs(fd - an));
                scale = fmax(scale, fabs(an));
            }
            if (worst > 2e-3 * scale)
                fail_msg("%s %dD: gradient off by %.3g (scale %.3g)", kind_names[i], dim, worst, scale);
        }
}

static void test_laplacian_matches_finite_difference(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim)
        for (int i = 0; i < 3; ++i) {
            sph_kernel_coeffs k = sph_kernel_coeffs_make(kinds[i], dim, 1.0f);
            double worst = 0.0, scale = 0.0;
            for (double r = 0.05; r < 0.95; r += 0.01) {
                if (kinds[i] == SPH_K_CUBIC && fabs(r - 0.5) < 0.03) continue; /* W'' jumps at q = 1/2 */
                const double e = 1e-2;
                double wp = w_of_r(&k, r + e), w0 = w_of_r(&k, r), wm = w_of_r(&k, r - e);
                double fd = (wp - 2.0 * w0 + wm) / (e * e) + (dim - 1) / r * (wp - wm) / (2.0 * e);
                double an = sph_kernel_lap_w(&k, (float)r);
                worst = fmax(worst, fabs(fd - an));
                scale = fmax(scale, fabs(an));
            }
            if (worst > 1e-2 * scale)
                fail_msg("%s %dD: Laplacian off by %.3g (scale %.3g)", kind_names[i], dim, worst, scale);
        }
}

/* Mueller 2003's viscosity kernel (3D), whose Laplacian is 45/(pi h^6)(h - r). */
static double mueller_visc_w3(double r, double h)
{
    return 15.0 / (2.0 * M_PI * h * h * h) *
           (-r * r * r / (2 * h * h * h) + r * r / (h * h) + h / (2 * r) - 1.0);
}

static void test_mueller_viscosity_laplacian_3d(void **state)
{
    (void)state;
    const double h = 1.0, e = 1e-3;
    sph_kernel_coeffs k = sph_kernel_coeffs_make(SPH_K_MUELLER, 3, (float)h);
    for (double r = 0.1; r < 0.95; r += 0.05) {
        double wp = mueller_visc_w3(r + e, h), w0 = mueller_visc_w3(r, h), wm = mueller_visc_w3(r - e, h);
        double fd = (wp - 2 * w0 + wm) / (e * e) + 2.0 / r * (wp - wm) / (2 * e);
        double an = sph_kernel_visc_lap(&k, (float)r);
        if (fabs(fd - an) > 1e-3 * fabs(an) + 1e-4) fail_msg("r %.2f: fd %.6f analytic %.6f", r, fd, an);
    }
}

/* sum_j V_j (v_j - v_i) L(r_ij) must give lap v for a quadratic v; the
 * condition is (1 / 2d) integral r^2 L dV = 1 (Taylor expansion). */
static void test_viscosity_laplacian_consistency(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim)
        for (int i = 0; i < 3; ++i) {
            sph_kernel_coeffs k = sph_kernel_coeffs_make(kinds[i], dim, 0.5f);
            double m = radial_integral(visc_moment, &k);
            if (fabs(m - 1.0) > 1e-3) fail_msg("%s %dD: moment %.5f", kind_names[i], dim, m);
            for (float r = 0.0f; r < 0.5f; r += 0.01f)
                if (sph_kernel_visc_lap(&k, r) < 0.0f) fail_msg("%s %dD: L(%g) < 0", kind_names[i], dim, r);
        }
}

static void test_zero_distance_and_support(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim)
        for (int i = 0; i < 3; ++i) {
            sph_kernel_coeffs k = sph_kernel_coeffs_make(kinds[i], dim, 0.1f);
            const float rs[] = {0.0f, 1e-12f, 1e-8f};
            for (int j = 0; j < 3; ++j) {
                float g = sph_kernel_grad_factor(&k, rs[j]);
                assert_true(isfinite(g));
                assert_true(isfinite(g * rs[j]));
                assert_true(fabsf(g * rs[j]) < 1e-3f * fabsf(k.grad_c));
            }
            assert_true(sph_kernel_w(&k, 0.0f) > 0.0f);
            assert_true(sph_kernel_w(&k, k.h2) == 0.0f); /* r = h */
            assert_true(sph_kernel_w(&k, 0.02f) == 0.0f);
            assert_true(sph_kernel_grad_factor(&k, 0.1f) == 0.0f);
            assert_true(sph_kernel_visc_lap(&k, 0.15f) == 0.0f);
        }
}

static void test_kernels_decrease_and_are_continuous(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim)
        for (int i = 0; i < 3; ++i) {
            sph_kernel_coeffs k = sph_kernel_coeffs_make(kinds[i], dim, 1.0f);
            float prev = sph_kernel_w(&k, 0.0f);
            for (float r = 0.001f; r < 1.0f; r += 0.001f) {
                float w = sph_kernel_w(&k, r * r);
                assert_true(w <= prev + 1e-6f * prev);
                assert_true(prev - w < 0.01f * sph_kernel_w(&k, 0.0f)); /* no jumps */
                prev = w;
            }
        }
}

static void test_eos(void **state)
{
    (void)state;
    assert_float_equal(sph_eos_pressure(SPH_EOS_K_LINEAR, 1010.0f, 1000.0f, 1000.0f, 0.0f, 1), 10000.0f,
                       1e-2f);
    assert_float_equal(sph_eos_pressure(SPH_EOS_K_LINEAR, 990.0f, 1000.0f, 1000.0f, 0.0f, 0), -10000.0f,
                       1e-2f);
    assert_true(sph_eos_pressure(SPH_EOS_K_LINEAR, 990.0f, 1000.0f, 1000.0f, 0.0f, 1) == 0.0f);
    const float B = 1000.0f * 20.0f * 20.0f / 7.0f;
    assert_float_equal(sph_eos_pressure(SPH_EOS_K_TAIT, 1010.0f, 1000.0f, B, 0.0f, 1),
                       B * (powf(1.01f, 7.0f) - 1.0f), 1e-2f);
    assert_true(sph_eos_pressure(SPH_EOS_K_TAIT, 1000.0f, 1000.0f, B, 0.0f, 1) == 0.0f);
    /* Tait's slope at rho0 is c0^2, like the linear EOS with k = c0^2 */
    /* a background pressure shifts either EOS; the clamp applies to the sum */
    assert_float_equal(sph_eos_pressure(SPH_EOS_K_LINEAR, 990.0f, 1000.0f, 1000.0f, 25000.0f, 1), 15000.0f,
                       1e-2f);
    assert_true(sph_eos_pressure(SPH_EOS_K_LINEAR, 960.0f, 1000.0f, 1000.0f, 25000.0f, 1) == 0.0f);
    float dp = sph_eos_pressure(SPH_EOS_K_TAIT, 1000.1f, 1000.0f, B, 0.0f, 0) / 0.1f;
    assert_float_equal(dp, 400.0f, 4.0f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_normalisation),
        cmocka_unit_test(test_gradient_matches_finite_difference),
        cmocka_unit_test(test_laplacian_matches_finite_difference),
        cmocka_unit_test(test_mueller_viscosity_laplacian_3d),
        cmocka_unit_test(test_viscosity_laplacian_consistency),
        cmocka_unit_test(test_zero_distance_and_support),
        cmocka_unit_test(test_kernels_decrease_and_are_continuous),
        cmocka_unit_test(test_eos),
    };
    return cmocka_run_group_tests_name("kernels", tests, NULL, NULL);
}
