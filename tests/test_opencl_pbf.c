/* SPDX-License-Identifier: MIT */
/* SPH_SOLVER_PBF on the OpenCL backend (src/sph_opencl_pbf.c,
 * cl/sph_pbf.cl) against the scalar reference (src/sph_pbf.c): a dam
 * break in 2D and 3D with and without viscosity and in a channel periodic
 * in x, frames of 1/60 s at the def's substeps and iterations, and a
 * crowded lattice whose neighbour lists overflow; two runs
 * bitwise the same; a settled tank's depth; live bodies refused with a
 * reason. Every test skips, saying why, when there is no OpenCL platform
 * (or the library was built with OPENCL=0). */
#include "test_util.h"

#include <math.h>

static char skip_reason[512];

static void reason_logger(sph_log_level level, const char *message, void *user)
{
    (void)user;
    if (level >= SPH_LOG_ERROR) snprintf(skip_reason, sizeof skip_reason, "%s", message);
}

static int opencl_missing(void)
{
    sph_world_def def = test_def_wcsph();
    def.backend = SPH_BACKEND_OPENCL;
    def.solver = SPH_SOLVER_PBF;
    def.particle_capacity = 16;
    def.boundary_capacity = 16;
    def.logger.fn = reason_logger;
    sph_world *w = NULL;
    const sph_status st = sph_world_create(&def, &w);
    sph_world_destroy(w);
    if (st == SPH_ERR_BACKEND_UNAVAILABLE) {
        print_message("SKIP: no OpenCL platform/device (or built with OPENCL=0): %s\n", skip_reason);
        return 1;
    }
    assert_int_equal(st, SPH_OK);
    return 0;
}

#define REQUIRE_OPENCL()                                                                                     \
    do {                                                                                                     \
        if (opencl_missing()) {                                                                              \
            skip();                                                                                          \
            return;                                                                                          \
        }                                                                                                    \
    } while (0)

static int verbose(void) { return getenv("SPH_TEST_VERBOSE") != NULL; }

/* The dam: a column 0.25 x 0.35 (x 0.16) m in a closed tank 0.8 x 0.5 (x
 * 0.16) m, walls two samples thick; with `periodic` the channel is periodic
 * in x over 0.8 m (no side walls) and the column stands against the seam. */
/* def.pbf_chebyshev of the dams make_dam builds, negative: the def's
 * default (test_pbf_parity_plain_jacobi) */
static float chebyshev_rho = -1.0f;

static sph_world *make_dam(int dim, sph_backend backend, uint32_t effects, int periodic, float *out_dx)
{
    const float dx = dim == 2 ? 0.02f : 0.04f;
    sph_world_def d = test_def_wcsph();
    d.dim = dim;
    d.solver = SPH_SOLVER_PBF;
    d.backend = backend;
    d.effects = effects;
    d.particle_spacing = dx;
    d.particle_capacity = 8192;
    d.boundary_capacity = 20000;
    if (chebyshev_rho >= 0.0f) d.pbf_chebyshev = chebyshev_rho;
    d.logger.min_level = SPH_LOG_ERROR;
    if (periodic) {
        d.periodic[0] = 1;
        d.domain_min[0] = 0.0f;
        d.domain_max[0] = 0.8f;
    }
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    assert_int_equal(sph_world_backend(w), backend);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.8f, 0.5f, 0.16f};
    const float cmin[3] = {periodic ? 0.55f : 0.0f, 0, 0}, cmax[3] = {periodic ? 0.8f : 0.25f, 0.35f, 0.16f};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 2 * dx, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, cmin, cmax, NULL, &n), SPH_OK);
    assert_true(n > 100);
    *out_dx = dx;
    return w;
}

typedef struct fields {
    uint32_t n;
    float *x, *v, *rho;
    sph_particle_id *id;
} fields;

static void read_fields(const sph_world *w, fields *f)
{
    const uint32_t n = sph_world_particle_count(w);
    f->n = n;
    f->x = calloc((size_t)n * 3 + 1, sizeof(float));
    f->v = calloc((size_t)n * 3 + 1, sizeof(float));
    f->rho = calloc((size_t)n + 1, sizeof(float));
    f->id = calloc((size_t)n + 1, sizeof(sph_particle_id));
    sph_query q = {.positions = f->x, .velocities = f->v, .densities = f->rho, .ids = f->id, .capacity = n};
    uint32_t c = 0;
    assert_int_equal(sph_world_query(w, &q, &c), SPH_OK);
    assert_int_equal(c, n);
}

static void free_fields(fields *f)
{
    free(f->x);
    free(f->v);
    free(f->rho);
    free(f->id);
}

/* Worst and mean distance between a's and b's particles in spacings (the
 * nearest image along x over `period` when it is > 0), the largest
 * relative density difference and the largest speed in a. */
static double difference(const sph_world *a, const sph_world *b, int dim, double dx, double period,
                         double *mean, double *rho_rel, double *speed)
{
    fields fa, fb;
    read_fields(a, &fa);
    read_fields(b, &fb);
    assert_int_equal(fa.n, fb.n);
    assert_memory_equal(fa.id, fb.id, fa.n * sizeof(sph_particle_id));
    double worst = 0.0, sum = 0.0, drho = 0.0, vmax = 0.0;
    for (uint32_t i = 0; i < fa.n; ++i) {
        double d2 = 0.0, v2 = 0.0;
        for (int k = 0; k < dim; ++k) {
            assert_true(isfinite(fb.x[dim * i + k]) && isfinite(fb.v[dim * i + k]));
            double d = (double)fa.x[dim * i + k] - (double)fb.x[dim * i + k];
            if (k == 0 && period > 0.0) d -= period * floor(d / period + 0.5);
            d2 += d * d;
            v2 += (double)fa.v[dim * i + k] * (double)fa.v[dim * i + k];
        }
        worst = fmax(worst, sqrt(d2) / dx);
        sum += sqrt(d2) / dx;
        vmax = fmax(vmax, sqrt(v2));
        drho = fmax(drho, fabs((double)fa.rho[i] - (double)fb.rho[i]) / (double)fa.rho[i]);
    }
    *mean = fa.n ? sum / fa.n : 0.0;
    *rho_rel = drho;
    *speed = vmax;
    free_fields(&fa);
    free_fields(&fb);
    return worst;
}

static void frames(sph_world *w, int count)
{
    for (int f = 0; f < count; ++f) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
}

/* Stated tolerances. The kernels evaluate the scalar pass's operations in
 * its order (the density kernel's lists hold the grid loop's pairs in its
 * order; same formulas from src/sph_formulas.h, no contraction, correctly
 * rounded division and sqrt where the device has them), so on PoCL the
 * two paths agree bitwise: measured 0 after 5 and 20 frames in every
 * case below. A device that rounds sqrt otherwise differs by rounding,
 * which PBF's frame-size steps amplify about 2x a frame (tests/test_simd.c
 * measured SIMD against scalar: at most 2.2e-5 spacings after 5 frames,
 * mean 0.12 after 20), hence the bounds of that test: after 5 frames every
 * particle within 1e-4 spacings, after 20 the mean within 0.25 spacings
 * and the worst within 10. The periodic channel only after 5 frames (its
 * fronts meet head on at frame 8). Broken on purpose in the device's
 * sources only (SPH_CL_DIR), worst after 5 frames in 2D and 3D: s_corr's
 * constant 1 % larger 2.8e-3 and 2.4e-3 spacings, the boundary term with
 * lambda_i once instead of mirrored 0.78 and 0.46, the viscosity's
 * acceleration left out 6.6e-2 and 9.3e-3; each fails the first bound. */
#define PBF_EARLY_FRAMES 5
#define PBF_EARLY_TOL 1e-4
#define PBF_FRAMES 20
#define PBF_MEAN_TOL 0.25
#define PBF_WORST_TOL 10.0
#define PBF_RHO_REL_TOL 1e-4

static void check_parity(int dim, uint32_t effects, int periodic)
{
    float dx = 0.0f;
    sph_world *a = make_dam(dim, SPH_BACKEND_SCALAR, effects, periodic, &dx);
    sph_world *b = make_dam(dim, SPH_BACKEND_OPENCL, effects, periodic, &dx);
    const double period = periodic ? 0.8 : 0.0;
    double mean, rho_rel, speed;
    frames(a, PBF_EARLY_FRAMES);
    frames(b, PBF_EARLY_FRAMES);
    sph_stats sa, sb;
    sph_world_get_stats(a, &sa);
    sph_world_get_stats(b, &sb);
    const double early = difference(a, b, dim, dx, period, &mean, &rho_rel, &speed);
    if (verbose())
        printf("  PBF %dD%s%s after %d frames: worst %.2e spacings, mean %.2e, density %.2e; substeps %u and "
               "%u, mean compression %.4f %% and %.4f %%\n",
               dim, effects ? " viscosity" : "", periodic ? " periodic" : "", PBF_EARLY_FRAMES, early, mean,
               rho_rel, (unsigned)sa.substeps, (unsigned)sb.substeps, 100.0 * sa.density_solve_error,
               100.0 * sb.density_solve_error);
    assert_true(early <= PBF_EARLY_TOL);
    assert_true(rho_rel <= PBF_RHO_REL_TOL);
    assert_int_equal(sa.substeps, sb.substeps);
    assert_int_equal(sa.density_iterations, sb.density_iterations);
    assert_true(sb.density_iterations > 0);
    assert_true(fabs((double)sa.max_density_error - (double)sb.max_density_error) <= 1e-4);
    /* a float sum on the device, a double one on the host */
    assert_true(fabs((double)sa.density_solve_error - (double)sb.density_solve_error) <= 1e-5);
    if (!periodic) {
        frames(a, PBF_FRAMES - PBF_EARLY_FRAMES);
        frames(b, PBF_FRAMES - PBF_EARLY_FRAMES);
        const double worst = difference(a, b, dim, dx, period, &mean, &rho_rel, &speed);
        if (verbose())
            printf("  PBF %dD%s after %d frames: worst %.2e spacings, mean %.2e (largest speed %.2f m/s)\n",
                   dim, effects ? " viscosity" : "", PBF_FRAMES, worst, mean, speed);
        assert_true(mean <= PBF_MEAN_TOL);
        assert_true(worst <= PBF_WORST_TOL);
    }
    assert_true(speed > 0.5); /* the dam broke: the comparison is of moving water */
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static void test_pbf_parity_2d(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    check_parity(2, SPH_EFFECT_NONE, 0);
    check_parity(2, SPH_EFFECT_VISCOSITY, 0);
    check_parity(2, SPH_EFFECT_NONE, 1);
}

static void test_pbf_parity_3d(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    check_parity(3, SPH_EFFECT_NONE, 0);
    check_parity(3, SPH_EFFECT_VISCOSITY, 0);
    check_parity(3, SPH_EFFECT_VISCOSITY, 1);
}

/* The cases above run the def's Chebyshev-accelerated iterations
 * (def.pbf_chebyshev, Wang 2015: the host computes each iteration's weight
 * for the kernel, which weighs the multipliers in the scalar path's
 * operations); this one the plain Jacobi solve (pbf_chebyshev 0), which
 * leaves the extra array out (measured bitwise on PoCL). */
static void test_pbf_parity_plain_jacobi(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    chebyshev_rho = 0.0f;
    check_parity(2, SPH_EFFECT_VISCOSITY, 0);
    chebyshev_rho = -1.0f;
}

/* Crowded particles (a lattice at half the spacing, tests/test_simd.c's
 * check_pbf_crowded): the density kernel's lists overflow (2D: for some
 * particles, 3D: for all), so the solve searches the grid again at x0.
 * One step of 1/4000 s against the scalar path; measured bitwise on PoCL.
 * The lattice explodes (3.5 spacings in the step's 3 iterations), so a
 * device that rounds otherwise gets test_simd's bound, 1e-2 spacings. */
static void check_crowded(int dim)
{
    const float dx = 0.04f;
    sph_world *w[2];
    for (int b = 0; b < 2; ++b) {
        sph_world_def d = test_def_wcsph();
        d.dim = dim;
        d.particle_spacing = dx;
        d.particle_capacity = 4096;
        d.boundary_capacity = 8192;
        d.solver = SPH_SOLVER_PBF;
        d.backend = b ? SPH_BACKEND_OPENCL : SPH_BACKEND_SCALAR;
        assert_int_equal(sph_world_create(&d, &w[b]), SPH_OK);
        const float tmin[3] = {0, 0, 0}, tmax[3] = {0.6f, 0.6f, 0.6f};
        assert_int_equal(sph_world_add_boundary_box(w[b], tmin, tmax, 0.1f, SPH_BOX_CLOSED, NULL), SPH_OK);
        static float pos[3 * 4096];
        const int side = dim == 2 ? 24 : 12;
        uint32_t n = 0;
        for (int z = 0; z < (dim == 3 ? side : 1); ++z)
            for (int y = 0; y < side; ++y)
                for (int x = 0; x < side; ++x) {
                    const float p[3] = {0.1f + 0.5f * dx * x, 0.1f + 0.5f * dx * y, 0.1f + 0.5f * dx * z};
                    for (int k = 0; k < dim; ++k) pos[dim * n + k] = p[k];
                    ++n;
                }
        assert_int_equal(sph_world_add_particles(w[b], n, pos, NULL, NULL), SPH_OK);
        assert_int_equal(sph_world_step(w[b], 1.0f / 4000.0f), SPH_OK);
    }
    sph_stats s;
    sph_world_get_stats(w[1], &s);
    double mean, rho_rel, speed;
    const double worst = difference(w[0], w[1], dim, dx, 0.0, &mean, &rho_rel, &speed);
    if (verbose())
        printf("  PBF crowded %dD: %.1f neighbours, density %.2e, positions %.2e spacings (largest speed "
               "%.2f)\n",
               dim, (double)s.mean_neighbors, rho_rel, worst, speed);
    assert_true(s.mean_neighbors > (dim == 2 ? 32.0f : 150.0f)); /* past the lists' 32 and 64 */
    assert_true(rho_rel <= PBF_RHO_REL_TOL);
    assert_true(worst <= 1e-2);
    sph_world_destroy(w[0]);
    sph_world_destroy(w[1]);
}

static void test_pbf_parity_crowded(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    check_crowded(2);
    check_crowded(3);
}

static uint64_t state_hash(const sph_world *w, int dim)
{
    fields f;
    read_fields(w, &f);
    uint64_t h = 1469598103934665603ull; /* FNV-1a */
    const unsigned char *parts[3] = {(const unsigned char *)f.x, (const unsigned char *)f.v,
                                     (const unsigned char *)f.id};
    const size_t bytes[3] = {(size_t)f.n * dim * sizeof(float), (size_t)f.n * dim * sizeof(float),
                             (size_t)f.n * sizeof(sph_particle_id)};
    for (int p = 0; p < 3; ++p)
        for (size_t k = 0; k < bytes[p]; ++k) h = (h ^ parts[p][k]) * 1099511628211ull;
    free_fields(&f);
    return h;
}

/* Two runs of the same scene: bitwise the same (the kernels' sums are in
 * fixed orders; the counters' atomics only count). */
static void test_pbf_deterministic(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    for (int dim = 2; dim <= 3; ++dim) {
        uint64_t h[2];
        float dx;
        for (int r = 0; r < 2; ++r) {
            sph_world *w = make_dam(dim, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 0, &dx);
            frames(w, PBF_FRAMES);
            h[r] = state_hash(w, dim);
            sph_world_destroy(w);
        }
        assert_true(h[0] == h[1]);
    }
}

/* The settled tank of tests/test_pbf.c on OpenCL: 40 x 10 particles at 2 cm
 * in a 2D tank, 3 s of 1/60 s frames: the depth (twice the mean height)
 * within 2 % of the filled depth, none lost, and at rest up to PBD's
 * jitter (measured -1.05 %, rms 3.5 cm/s, max 0.17 m/s). */
static void test_pbf_settled_tank_depth(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    const float dx = 0.02f, W = 0.8f, H = 0.2f;
    sph_world_def d = test_def_wcsph();
    d.solver = SPH_SOLVER_PBF;
    d.backend = SPH_BACKEND_OPENCL;
    d.particle_spacing = dx;
    d.particle_capacity = 1000;
    d.boundary_capacity = 20000;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {W, 0.5f, 0}, cmax[3] = {W, H, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 3 * dx, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, tmin, cmax, NULL, &n), SPH_OK);
    frames(w, 180);
    sph_stats s;
    sph_world_get_stats(w, &s);
    static float x[2 * 1000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 1000;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    assert_int_equal(got, n);
    double ysum = 0.0;
    for (uint32_t i = 0; i < got; ++i) ysum += x[2 * i + 1];
    const double depth = 2.0 * ysum / got, ideal = (double)n * dx * dx / W, err = depth / ideal - 1.0;
    const double v_rms = sqrt(2.0 * s.kinetic_energy / (got * (double)sph_world_particle_mass(w)));
    if (verbose())
        printf("  tank on OpenCL: depth %.4f m (ideal %.4f, %+.2f %%), speed rms %.4f, max %.3f m/s, %u "
               "substeps "
               "in the last frame\n",
               depth, ideal, 100.0 * err, v_rms, (double)s.max_speed, (unsigned)s.substeps);
    assert_true(fabs(err) < 0.02);
    assert_true(v_rms < 0.05); /* at rest up to PBD's jitter, test_pbf's bounds */
    assert_true(s.max_speed < 0.3f);
    sph_world_destroy(w);
}

/* Live bodies: their coupling is not ported (src/sph_opencl_pbf.c), so
 * sph_world_add_body refuses with a reason and the world keeps running. */
static void test_pbf_bodies_refused(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    test_log lg;
    sph_world_def d = test_def(2, &lg);
    d.backend = SPH_BACKEND_OPENCL;
    d.solver = SPH_SOLVER_PBF;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    sph_body_def bd = sph_body_def_default();
    bd.shape = SPH_SHAPE_BOX;
    bd.half_extents[0] = bd.half_extents[1] = 0.05f;
    bd.mass = 1.0f;
    sph_body_id id = 0;
    assert_int_equal(sph_world_add_body(w, &bd, &id), SPH_ERR_BACKEND_UNAVAILABLE);
    assert_true(lg.count > 0);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    sph_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pbf_parity_2d),           cmocka_unit_test(test_pbf_parity_3d),
        cmocka_unit_test(test_pbf_parity_plain_jacobi), cmocka_unit_test(test_pbf_parity_crowded),
        cmocka_unit_test(test_pbf_deterministic),       cmocka_unit_test(test_pbf_settled_tank_depth),
        cmocka_unit_test(test_pbf_bodies_refused),
    };
    return cmocka_run_group_tests_name("opencl_pbf", tests, NULL, NULL);
}
