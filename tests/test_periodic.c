/* SPDX-License-Identifier: MIT */
/* Periodic boundaries (def.periodic): the neighbour search wraps across the
 * seam with the minimum image, integration wraps positions instead of
 * removing particles, and bad periods are refused. Each check is one that
 * fails without the wrap: a lattice cut by a non-periodic seam has a surface
 * there (density about 0.8 rho0 at the edge), and a particle leaving the
 * domain is removed. */
#include "test_util.h"

#include <math.h>

#define DX 0.02f

static uint32_t rng = 12345u;
static float frand(void) /* in [-0.5, 0.5) */
{
    rng = rng * 1664525u + 1013904223u;
    return (float)(rng >> 8) / 16777216.0f - 0.5f;
}

/* A def without gravity whose domain is [0, cells * DX) on every axis, each
 * axis periodic as asked. */
static sph_world_def box_def(int dim, const int cells[3], const int periodic[3], test_log *log)
{
    sph_world_def d = test_def(dim, log);
    d.gravity[1] = 0.0f;
    d.particle_spacing = DX;
    for (int a = 0; a < 3; ++a) {
        d.domain_min[a] = 0.0f;
        d.domain_max[a] = (float)cells[a] * DX;
        d.periodic[a] = periodic[a];
    }
    return d;
}

/* Fills the domain with the rest lattice, a particle at (i + 0.5) DX per axis. */
static uint32_t fill_lattice(sph_world *w, int dim, const int cells[3], const float vel[3])
{
    const int nz = dim == 3 ? cells[2] : 1;
    const uint32_t n = (uint32_t)(cells[0] * cells[1] * nz);
    float *x = (float *)malloc(sizeof(float) * 3 * n), *v = (float *)malloc(sizeof(float) * 3 * n);
    assert_non_null(x);
    assert_non_null(v);
    uint32_t k = 0;
    for (int iz = 0; iz < nz; ++iz)
        for (int iy = 0; iy < cells[1]; ++iy)
            for (int ix = 0; ix < cells[0]; ++ix, ++k) {
                const int idx[3] = {ix, iy, iz};
                for (int a = 0; a < dim; ++a) {
                    x[(size_t)dim * k + a] = ((float)idx[a] + 0.5f) * DX;
                    v[(size_t)dim * k + a] = vel ? vel[a] : 0.0f;
                }
            }
    assert_int_equal(sph_world_add_particles(w, n, x, v, NULL), SPH_OK);
    free(x);
    free(v);
    return n;
}

typedef struct snapshot_q {
    float *x, *v, *rho;
    uint32_t n;
} snapshot_q;

static snapshot_q query_all(const sph_world *w, uint32_t cap)
{
    snapshot_q s;
    s.x = (float *)malloc(sizeof(float) * 3 * cap);
    s.v = (float *)malloc(sizeof(float) * 3 * cap);
    s.rho = (float *)malloc(sizeof(float) * cap);
    assert_true(s.x && s.v && s.rho);
    sph_query q = {0};
    q.positions = s.x;
    q.velocities = s.v;
    q.densities = s.rho;
    q.capacity = cap;
    assert_int_equal(sph_world_query(w, &q, &s.n), SPH_OK);
    return s;
}

static void snapshot_free(snapshot_q *s)
{
    free(s->x);
    free(s->v);
    free(s->rho);
}

/* Largest |rho / rho0 - 1| over the particles. */
static double worst_density(const snapshot_q *s, float rho0)
{
    double worst = 0.0;
    for (uint32_t i = 0; i < s->n; ++i) {
        const double e = fabs((double)s->rho[i] / rho0 - 1.0);
        if (e > worst) worst = e;
    }
    return worst;
}

/* One measured figure, for the record (docs/periodic.md quotes them). */
static void print_measure(const char *what, double value) { printf("   %-58s %.3g\n", what, value); }

/* (2) A fully periodic 2D lattice at rest has density rho0 everywhere, the
 * seam included, and stays at rest; (6) the same in 3D. */
static void lattice_at_rest(int dim, sph_solver solver, sph_backend backend, uint32_t effects,
                            const char *label)
{
    const int cells[3] = {dim == 3 ? 10 : 24, dim == 3 ? 9 : 16, 8};
    const int per[3] = {1, 1, 1};
    sph_world_def def = box_def(dim, cells, per, NULL);
    def.solver = solver;
    def.backend = backend;
    def.effects = effects;
    def.particle_capacity = 1024;
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const uint32_t n = fill_lattice(w, dim, cells, NULL);
    for (int s = 0; s < 50; ++s) assert_int_equal(sph_world_step(w, 1.0f / 500.0f), SPH_OK);
    snapshot_q q = query_all(w, 1024);
    assert_int_equal(q.n, n);
    const double err = worst_density(&q, def.rest_density);
    double vmax = 0.0;
    for (uint32_t i = 0; i < q.n * (uint32_t)dim; ++i)
        if (fabs(q.v[i]) > vmax) vmax = fabs(q.v[i]);
    sph_stats st;
    sph_world_get_stats(w, &st);
    char line[128];
    snprintf(line, sizeof line, "%s: worst |rho/rho0 - 1| after 0.1 s", label);
    print_measure(line, err);
    snprintf(line, sizeof line, "%s: largest |v| after 0.1 s, m/s", label);
    print_measure(line, vmax);
    /* at rest to float round-off: the lattice's density error of a few 1e-6
     * is a pressure of a few Pa, which moves it by 1e-5 m/s (without the wrap
     * the seam is a free surface and the lattice moves at 0.1 m/s and more) */
    assert_true(err < 1e-5);
    assert_true(vmax < 1e-4);
    /* every particle has the interior's neighbours: 12 in 2D, 32 in 3D (h = 2.1 dx) */
    assert_true(fabsf(st.mean_neighbors - (dim == 3 ? 32.0f : 12.0f)) < 1e-3f);
    assert_int_equal(st.removed_out_of_domain, 0);
    snapshot_free(&q);
    sph_world_destroy(w);
}

static void test_lattice_2d_at_rest(void **state)
{
    (void)state;
    lattice_at_rest(2, SPH_SOLVER_WCSPH, SPH_BACKEND_SCALAR, SPH_EFFECT_VISCOSITY, "2D WCSPH");
}

/* With surface tension and adhesion on: a periodic lattice has no surface,
 * so its normals vanish (Akinci et al. 2013, eq. 5) and cohesion cancels
 * pairwise; it stays at rest on scalar and on SIMD's surface passes. */
static void test_lattice_2d_at_rest_surface_tension(void **state)
{
    (void)state;
    const uint32_t fx = SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION;
    lattice_at_rest(2, SPH_SOLVER_WCSPH, SPH_BACKEND_SCALAR, fx, "2D WCSPH, surface tension");
    lattice_at_rest(2, SPH_SOLVER_WCSPH, SPH_BACKEND_SIMD, fx, "SIMD 2D WCSPH, surface tension");
}

static void test_lattice_3d_at_rest(void **state)
{
    (void)state;
    lattice_at_rest(3, SPH_SOLVER_WCSPH, SPH_BACKEND_SCALAR, SPH_EFFECT_VISCOSITY, "3D WCSPH");
}

static void test_lattice_2d_at_rest_dfsph(void **state)
{
    (void)state;
    lattice_at_rest(2, SPH_SOLVER_DFSPH, SPH_BACKEND_SCALAR, SPH_EFFECT_VISCOSITY, "2D DFSPH");
}

/* (1) and (3) A periodic lattice translating at 1 m/s: every particle
 * crosses the seam within the run (0.6 s, 1.25 periods), keeps its
 * neighbours and density the whole time, stays inside [min, max), and none
 * is removed. */
static void translating_lattice(sph_solver solver, const char *label)
{
    const int cells[3] = {24, 16, 1};
    const int per[3] = {1, 1, 0};
    sph_world_def def = box_def(2, cells, per, NULL);
    def.solver = solver;
    def.particle_capacity = 512;
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float u[3] = {1.0f, 0.25f, 0.0f};
    const uint32_t n = fill_lattice(w, 2, cells, u);
    const float L = (float)cells[0] * DX;
    snapshot_q q0 = query_all(w, 512);
    double worst = 0.0, worst_nbr = 0.0;
    int crossed_x = 0;
    float prev_x = q0.x[0];
    for (int s = 0; s < 60; ++s) {
        assert_int_equal(sph_world_step(w, 0.01f), SPH_OK);
        snapshot_q q = query_all(w, 512);
        assert_int_equal(q.n, n);
        const double e = worst_density(&q, def.rest_density);
        if (e > worst) worst = e;
        sph_stats st;
        sph_world_get_stats(w, &st);
        if (fabs(st.mean_neighbors - 12.0) > worst_nbr) worst_nbr = fabs(st.mean_neighbors - 12.0);
        for (uint32_t i = 0; i < q.n; ++i)
            for (int a = 0; a < 2; ++a) {
                const float x = q.x[2 * i + a];
                assert_true(x >= def.domain_min[a] && x < def.domain_max[a]);
            }
        /* particle 0 moves +x: it crossed the seam when x jumps back by about L */
        if (q.x[0] < prev_x - 0.5f * L) crossed_x = 1;
        prev_x = q.x[0];
        snapshot_free(&q);
    }
    snapshot_q q = query_all(w, 512);
    /* t = 0.6 s: x moved 0.6 m = 1.25 L, y 0.15 m = 0.47 of its 0.32 m period */
    const double expect_x = fmod(q0.x[0] + 0.6, (double)L);
    char line[128];
    snprintf(line, sizeof line, "%s: translating lattice, worst |rho/rho0 - 1|", label);
    print_measure(line, worst);
    snprintf(line, sizeof line, "%s: translating lattice, worst |mean neighbours - 12|", label);
    print_measure(line, worst_nbr);
    snprintf(line, sizeof line, "%s: particle 0, |x - wrapped x0 + u t|, m", label);
    print_measure(line, fabs(q.x[0] - expect_x));
    assert_true(crossed_x);
    assert_true(fabs(q.x[0] - expect_x) < 1e-4);
    /* float round-off in the sums, which depends on the neighbour order: seen
     * 9.2e-6 and, after the hash's tile order changed from Morton to
     * row-major, 1.0e-5; a seam that broke the lattice gives 1e-3 and more */
    assert_true(worst < 2e-5);
    assert_true(worst_nbr < 1e-3);
    sph_stats st;
    sph_world_get_stats(w, &st);
    assert_int_equal(st.removed_out_of_domain, 0);
    assert_int_equal(st.particle_count, n);
    snapshot_free(&q);
    snapshot_free(&q0);
    sph_world_destroy(w);
}

static void test_translating_lattice(void **state)
{
    (void)state;
    translating_lattice(SPH_SOLVER_WCSPH, "WCSPH");
}

static void test_translating_lattice_dfsph(void **state)
{
    (void)state;
    translating_lattice(SPH_SOLVER_DFSPH, "DFSPH");
}

/* (1) One particle's neighbourhood across the seam: a lattice periodic in x
 * only (walls of nothing in y: the top and bottom rows have a surface). The
 * column at x = 0.5 dx sees the column at x = L - 0.5 dx as its left
 * neighbour, so its densities equal those of a middle column row by row. */
static void test_seam_column_matches_middle(void **state)
{
    (void)state;
    const int cells[3] = {20, 12, 1};
    const int per[3] = {1, 0, 0};
    sph_world_def def = box_def(2, cells, per, NULL);
    def.domain_min[1] = -1.0f; /* y is not periodic: room above and below */
    def.domain_max[1] = 1.0f;
    def.particle_capacity = 512;
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const uint32_t n = fill_lattice(w, 2, cells, NULL);
    assert_int_equal(sph_world_step(w, 1e-4f), SPH_OK);
    snapshot_q q = query_all(w, 512);
    assert_int_equal(q.n, n);
    double worst = 0.0, surface = 1.0;
    for (int iy = 0; iy < cells[1]; ++iy) {
        const uint32_t seam = (uint32_t)(iy * cells[0]), last = seam + (uint32_t)cells[0] - 1u,
                       mid = seam + (uint32_t)cells[0] / 2u;
        const double e0 = fabs((double)q.rho[seam] / q.rho[mid] - 1.0);
        const double e1 = fabs((double)q.rho[last] / q.rho[mid] - 1.0);
        if (e0 > worst) worst = e0;
        if (e1 > worst) worst = e1;
        if (q.rho[seam] / def.rest_density < surface) surface = q.rho[seam] / def.rest_density;
    }
    print_measure("seam columns against the middle column, worst |rho ratio - 1|", worst);
    print_measure("lowest rho/rho0 on the seam column (the y surface rows)", surface);
    assert_true(worst < 1e-5);
    assert_true(surface < 0.9); /* y is not periodic: its free surface is still there */
    snapshot_free(&q);
    sph_world_destroy(w);
}

/* (3) A lone particle flying through a world periodic in x, not in y: it
 * wraps in x (kept, inside [min, max)) and is removed when it leaves in y. */
static void test_wrap_not_removed(void **state)
{
    (void)state;
    const int cells[3] = {10, 10, 1};
    const int per[3] = {1, 0, 0};
    sph_world_def def = box_def(2, cells, per, NULL);
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float x[4] = {0.19f, 0.05f, 0.01f, 0.15f}, v[4] = {3.0f, 0.0f, -3.0f, 0.0f};
    assert_int_equal(sph_world_add_particles(w, 2, x, v, NULL), SPH_OK);
    for (int s = 0; s < 10; ++s) assert_int_equal(sph_world_step(w, 0.01f), SPH_OK);
    snapshot_q q = query_all(w, 16);
    assert_int_equal(q.n, 2);
    const float L = 0.2f;
    /* 0.3 m in 0.1 s: both crossed the seam once and a half periods; far
     * apart, so no force moved them */
    const double e0 = fabs(q.x[0] - fmod(0.19 + 0.3, L)), e1 = fabs(q.x[2] - fmod(0.01 - 0.3 + 2 * L, L));
    print_measure("two particles at +-3 m/s through the x seam: |x - expected|, m", e0 > e1 ? e0 : e1);
    assert_true(e0 < 1e-4 && e1 < 1e-4);
    for (int i = 0; i < 2; ++i) assert_true(q.x[2 * i] >= 0.0f && q.x[2 * i] < L);
    sph_stats st;
    sph_world_get_stats(w, &st);
    assert_int_equal(st.removed_out_of_domain, 0);
    snapshot_free(&q);
    /* y is not periodic: a particle leaving there is still removed */
    const float y[2] = {0.1f, 0.19f}, vy[2] = {0.0f, 3.0f};
    assert_int_equal(sph_world_add_particles(w, 1, y, vy, NULL), SPH_OK);
    for (int s = 0; s < 5; ++s) assert_int_equal(sph_world_step(w, 0.01f), SPH_OK);
    sph_world_get_stats(w, &st);
    assert_int_equal(st.removed_out_of_domain, 1);
    assert_int_equal(st.particle_count, 2);
    sph_world_destroy(w);
}

/* (4) Momentum of a fully periodic box with random velocities (no walls,
 * no gravity) is conserved: pairwise antisymmetric forces, and the minimum
 * image keeps the pair's dx antisymmetric across the seam. Returns the
 * worst drift relative to sum |m v|. */
static double periodic_momentum_drift(int dim, sph_backend backend, sph_solver solver)
{
    const int cells[3] = {dim == 3 ? 8 : 20, dim == 3 ? 8 : 20, 8};
    const int per[3] = {1, 1, 1};
    sph_world_def def = box_def(dim, cells, per, NULL);
    def.backend = backend;
    def.solver = solver;
    def.particle_capacity = 1024;
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const int nz = dim == 3 ? cells[2] : 1;
    const uint32_t n = (uint32_t)(cells[0] * cells[1] * nz);
    float *x = (float *)malloc(sizeof(float) * 3 * n), *v = (float *)malloc(sizeof(float) * 3 * n);
    assert_true(x && v);
    rng = 777u;
    uint32_t k = 0;
    for (int iz = 0; iz < nz; ++iz)
        for (int iy = 0; iy < cells[1]; ++iy)
            for (int ix = 0; ix < cells[0]; ++ix, ++k) {
                const int idx[3] = {ix, iy, iz};
                for (int a = 0; a < dim; ++a) {
                    x[(size_t)dim * k + a] = ((float)idx[a] + 0.5f + 0.2f * frand()) * DX;
                    v[(size_t)dim * k + a] = 0.5f * frand();
                }
            }
    assert_int_equal(sph_world_add_particles(w, n, x, v, NULL), SPH_OK);
    const float m = sph_world_particle_mass(w);
    double p0[3] = {0, 0, 0}, scale = 0.0;
    for (uint32_t i = 0; i < n; ++i)
        for (int a = 0; a < dim; ++a) {
            p0[a] += (double)m * v[(size_t)dim * i + a];
            scale += fabs((double)m * v[(size_t)dim * i + a]);
        }
    double worst = 0.0;
    for (int s = 0; s < 100; ++s) {
        assert_int_equal(sph_world_step(w, 1.0f / 1000.0f), SPH_OK);
        snapshot_q q = query_all(w, 1024);
        assert_int_equal(q.n, n);
        for (int a = 0; a < dim; ++a) {
            double p = 0.0;
            for (uint32_t i = 0; i < n; ++i) p += (double)m * q.v[(size_t)dim * i + a];
            if (fabs(p - p0[a]) / scale > worst) worst = fabs(p - p0[a]) / scale;
        }
        snapshot_free(&q);
    }
    sph_stats st;
    sph_world_get_stats(w, &st);
    assert_int_equal(st.removed_out_of_domain, 0);
    free(x);
    free(v);
    sph_world_destroy(w);
    return worst;
}

static void test_momentum_conserved(void **state)
{
    (void)state;
    const double d2 = periodic_momentum_drift(2, SPH_BACKEND_SCALAR, SPH_SOLVER_WCSPH);
    const double d3 = periodic_momentum_drift(3, SPH_BACKEND_SCALAR, SPH_SOLVER_WCSPH);
    const double df = periodic_momentum_drift(2, SPH_BACKEND_SCALAR, SPH_SOLVER_DFSPH);
    print_measure("random velocities, 100 ms: momentum drift / sum|m v|, 2D", d2);
    print_measure("random velocities, 100 ms: momentum drift / sum|m v|, 3D", d3);
    print_measure("random velocities, 100 ms: momentum drift / sum|m v|, 2D DFSPH", df);
    assert_true(d2 < 1e-5);
    assert_true(d3 < 1e-5);
    assert_true(df < 1e-5);
}

/* (5) Bad periods are refused at create with SPH_ERR_INVALID_PARAMETER and a
 * logged reason, and no world is made. */
static void expect_refused(sph_world_def def, test_log *log, sph_status status, const char *word)
{
    sph_world *w = (sph_world *)&def; /* must come back NULL */
    assert_int_equal(sph_world_create(&def, &w), status);
    assert_null(w);
    assert_true(log->count > 0);
    assert_non_null(strstr(log->last, word));
    log->count = 0;
}

static void test_invalid_defs_refused(void **state)
{
    (void)state;
    test_log log;
    const int cells[3] = {10, 10, 10};
    const int per[3] = {1, 0, 0};
    sph_world_def ok = box_def(2, cells, per, &log);
    ok.backend = SPH_BACKEND_SCALAR;
    sph_world_def d = ok;
    d.periodic[0] = 2; /* not 0 or 1 */
    expect_refused(d, &log, SPH_ERR_INVALID_PARAMETER, "periodic[0]");
    d = ok;
    d.periodic[1] = -1;
    expect_refused(d, &log, SPH_ERR_INVALID_PARAMETER, "periodic[1]");
    /* shorter than 3 support radii (h = 2.1 dx = 0.042 m: 3h = 0.126 m) */
    d = ok;
    d.domain_max[0] = 0.12f;
    expect_refused(d, &log, SPH_ERR_INVALID_PARAMETER, "periodic[0]");
    /* too long for the grid: 2e30 m is finite but far over 2^20 support radii */
    d = ok;
    d.domain_min[0] = -1e30f;
    d.domain_max[0] = 1e30f;
    expect_refused(d, &log, SPH_ERR_INVALID_PARAMETER, "periodic[0]");
    /* the period overflows to infinity although both ends are finite */
    d = ok;
    d.domain_min[0] = -3e38f;
    d.domain_max[0] = 3e38f;
    expect_refused(d, &log, SPH_ERR_INVALID_PARAMETER, "periodic[0]");
    /* a non-finite domain is refused as before, periodic or not */
    d = ok;
    d.domain_max[0] = INFINITY;
    expect_refused(d, &log, SPH_ERR_NONFINITE_INPUT, "finite");
    /* 3D: z counts */
    d = ok;
    d.dim = 3;
    d.periodic[2] = 1;
    d.domain_max[2] = 0.1f;
    expect_refused(d, &log, SPH_ERR_INVALID_PARAMETER, "periodic[2]");
    /* just long enough: 3 cells of h */
    d = ok;
    d.domain_max[0] = 3.0f * 2.1f * DX * 1.0001f;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    sph_world_destroy(w);
    /* 2D ignores z, whatever it holds */
    d = ok;
    d.periodic[2] = 7;
    d.domain_max[2] = -5.0f;
    w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    sph_world_destroy(w);
}

/* Rigid bodies are refused in a periodic world, and the world is unchanged. */
static void test_body_refused(void **state)
{
    (void)state;
    test_log log;
    const int cells[3] = {20, 20, 1};
    const int per[3] = {0, 1, 0};
    sph_world_def def = box_def(2, cells, per, &log);
    def.backend = SPH_BACKEND_SCALAR;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    sph_body_def bd = sph_body_def_default();
    bd.shape = SPH_SHAPE_BOX;
    bd.half_extents[0] = bd.half_extents[1] = 0.05f;
    bd.position[0] = bd.position[1] = 0.2f;
    bd.mass = 1.0f;
    sph_body_id id = 0;
    assert_int_equal(sph_world_add_body(w, &bd, &id), SPH_ERR_INVALID_PARAMETER);
    assert_non_null(strstr(log.last, "periodic"));
    assert_int_equal(id, 0);
    sph_stats st;
    sph_world_get_stats(w, &st);
    assert_int_equal(st.body_count, 0);
    assert_int_equal(st.boundary_count, 0);
    sph_world_destroy(w);
}

/* (7) SIMD against scalar: a periodic box with a hole on the seam row and a
 * uniform drift, so every particle's neighbourhood crosses the seam and the
 * forces are not zero. The first step's densities agree to 1e-5 relative
 * (a list that missed the wrap would miss a third of a seam particle's
 * neighbours); positions after 30 steps to the drift the lane sums' order
 * allows (tests/test_simd.c: 7e-3 spacings after 200 steps). */
static void simd_parity(int dim)
{
    const int cells[3] = {dim == 3 ? 10 : 20, dim == 3 ? 9 : 16, 8};
    const int per[3] = {1, 1, 1};
    snapshot_q first[2], last[2];
    for (int b = 0; b < 2; ++b) {
        sph_world_def def = box_def(dim, cells, per, NULL);
        def.backend = b ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR;
        def.particle_capacity = 1024;
        def.boundary_capacity = 0;
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&def, &w), SPH_OK);
        assert_int_equal(sph_world_backend(w), def.backend);
        const float u[3] = {0.7f, -0.3f, 0.2f};
        fill_lattice(w, dim, cells, u);
        sph_particle_id ids[1024];
        sph_query iq = {0};
        iq.ids = ids;
        iq.capacity = 1024;
        uint32_t count = 0;
        assert_int_equal(sph_world_query(w, &iq, &count), SPH_OK);
        /* the last particle of the first row: on the x seam and the y seam */
        assert_int_equal(sph_world_remove_particles(w, 1, ids + cells[0] - 1), SPH_OK);
        assert_int_equal(sph_world_step(w, 0.005f), SPH_OK);
        first[b] = query_all(w, 1024);
        for (int s = 0; s < 29; ++s) assert_int_equal(sph_world_step(w, 0.005f), SPH_OK);
        last[b] = query_all(w, 1024);
        sph_stats st;
        sph_world_get_stats(w, &st);
        assert_int_equal(st.removed_out_of_domain, 0);
        sph_world_destroy(w);
    }
    assert_int_equal(first[0].n, first[1].n);
    assert_int_equal(last[0].n, last[1].n);
    double rho_err = 0.0, x_err = 0.0, moved = 0.0;
    for (uint32_t i = 0; i < first[0].n; ++i) {
        const double e = fabs((double)first[1].rho[i] / first[0].rho[i] - 1.0);
        if (e > rho_err) rho_err = e;
        if (fabs(first[0].rho[i] / 1000.0 - 1.0) > moved) moved = fabs(first[0].rho[i] / 1000.0 - 1.0);
    }
    for (uint32_t i = 0; i < (uint32_t)dim * last[0].n; ++i) {
        double e = fabs(last[0].x[i] - last[1].x[i]);
        const double L = (double)cells[i % (uint32_t)dim] * DX;
        if (e > 0.5 * L) e = L - e; /* the same point on either side of the seam */
        if (e > x_err) x_err = e;
    }
    char line[128];
    snprintf(line, sizeof line, "SIMD vs scalar %dD: first step, worst relative density difference", dim);
    print_measure(line, rho_err);
    snprintf(line, sizeof line, "SIMD vs scalar %dD: after 0.15 s, worst position difference / dx", dim);
    print_measure(line, x_err / DX);
    assert_true(moved > 1e-3); /* the hole is felt: the densities are not all rho0 */
    assert_true(rho_err < 1e-5);
    assert_true(x_err < 1e-2 * DX);
    for (int b = 0; b < 2; ++b) {
        snapshot_free(&first[b]);
        snapshot_free(&last[b]);
    }
}

static void test_simd_matches_scalar(void **state)
{
    (void)state;
    simd_parity(2);
    simd_parity(3);
    const double d = periodic_momentum_drift(2, SPH_BACKEND_SIMD, SPH_SOLVER_WCSPH);
    print_measure("SIMD: random velocities, momentum drift / sum|m v|, 2D", d);
    assert_true(d < 1e-5);
}

static void test_simd_lattice_at_rest(void **state)
{
    (void)state;
    lattice_at_rest(2, SPH_SOLVER_WCSPH, SPH_BACKEND_SIMD, SPH_EFFECT_VISCOSITY, "SIMD 2D WCSPH");
    lattice_at_rest(3, SPH_SOLVER_WCSPH, SPH_BACKEND_SIMD, SPH_EFFECT_VISCOSITY, "SIMD 3D WCSPH");
    lattice_at_rest(2, SPH_SOLVER_DFSPH, SPH_BACKEND_SIMD, SPH_EFFECT_VISCOSITY, "SIMD 2D DFSPH");
}

/* A channel periodic in x (and z in 3D) between walls of three sample layers
 * below and above, driven along x, with a hole next to the seam and the
 * lower wall, run on the scalar path and on `backend`: the first step's
 * densities and the positions after 10 steps of 5 ms (the fluid falling
 * into the hole amplifies rounding differences about 1.6x a step: SIMD's
 * 3e-6 dx after one step is 1e-2 dx after 20). Returns 0 (and says why)
 * when the backend cannot run here (no OpenCL platform). */
static int channel_parity(int dim, sph_backend backend, sph_solver solver, double *out_rho, double *out_x)
{
    const int nx = dim == 3 ? 10 : 16, ny = 8, nz = dim == 3 ? 8 : 1, layers = 3;
    const int cells[3] = {nx, ny, nz};
    const int per[3] = {1, 0, 1};
    snapshot_q first[2], last[2];
    for (int b = 0; b < 2; ++b) {
        test_log log;
        sph_world_def def = box_def(dim, cells, per, &log);
        def.backend = b ? backend : SPH_BACKEND_SCALAR;
        def.solver = solver;
        def.domain_min[1] = -1.0f;
        def.domain_max[1] = 1.0f;
        def.gravity[0] = 2.0f;
        def.gravity[1] = -1.0f;
        def.particle_capacity = 1024;
        def.boundary_capacity = 2048;
        sph_world *w = NULL;
        const sph_status st = sph_world_create(&def, &w);
        if (b && st == SPH_ERR_BACKEND_UNAVAILABLE) {
            print_message("SKIP: backend %d unavailable here: %s\n", (int)backend, log.last);
            snapshot_free(&first[0]);
            snapshot_free(&last[0]);
            return 0;
        }
        if (st != SPH_OK) print_message("create failed: %s\n", log.last);
        assert_int_equal(st, SPH_OK);
        float *walls = (float *)malloc(sizeof(float) * 3 * 2 * (size_t)(layers * nx * nz));
        assert_non_null(walls);
        uint32_t nb = 0;
        for (int k = 0; k < layers; ++k)
            for (int iz = 0; iz < nz; ++iz)
                for (int ix = 0; ix < nx; ++ix)
                    for (int side = 0; side < 2; ++side, ++nb) {
                        float *q = walls + (size_t)dim * nb;
                        q[0] = ((float)ix + 0.5f) * DX;
                        q[1] = side ? ((float)ny + 0.5f + (float)k) * DX : -(0.5f + (float)k) * DX;
                        if (dim == 3) q[2] = ((float)iz + 0.5f) * DX;
                    }
        assert_int_equal(sph_world_add_boundary_particles(w, nb, walls), SPH_OK);
        free(walls);
        fill_lattice(w, dim, cells, NULL);
        sph_particle_id ids[1024];
        sph_query iq = {0};
        iq.ids = ids;
        iq.capacity = 1024;
        uint32_t count = 0;
        assert_int_equal(sph_world_query(w, &iq, &count), SPH_OK);
        /* the last particle of the bottom row: on the x seam, next to the wall */
        assert_int_equal(sph_world_remove_particles(w, 1, ids + nx - 1), SPH_OK);
        assert_int_equal(sph_world_step(w, 0.005f), SPH_OK);
        first[b] = query_all(w, 1024);
        for (int s = 0; s < 9; ++s) assert_int_equal(sph_world_step(w, 0.005f), SPH_OK);
        last[b] = query_all(w, 1024);
        sph_stats stats;
        sph_world_get_stats(w, &stats);
        assert_int_equal(stats.removed_out_of_domain, 0);
        sph_world_destroy(w);
    }
    assert_int_equal(first[0].n, first[1].n);
    assert_int_equal(last[0].n, last[1].n);
    double rho_err = 0.0, x_err = 0.0;
    for (uint32_t i = 0; i < first[0].n; ++i) {
        const double e = fabs((double)first[1].rho[i] / first[0].rho[i] - 1.0);
        if (e > rho_err) rho_err = e;
    }
    for (uint32_t i = 0; i < (uint32_t)dim * last[0].n; ++i) {
        double e = fabs(last[0].x[i] - last[1].x[i]);
        const double L = (double)cells[i % (uint32_t)dim] * DX;
        if (i % (uint32_t)dim != 1 && e > 0.5 * L) e = L - e; /* either side of the seam */
        if (e > x_err) x_err = e;
    }
    for (int b = 0; b < 2; ++b) {
        snapshot_free(&first[b]);
        snapshot_free(&last[b]);
    }
    *out_rho = rho_err;
    *out_x = x_err;
    return 1;
}

/* (7) OpenCL: the kernels' neighbour loop wraps and takes the minimum image
 * as the host does (-DSPH_PERIODIC), and integrate wraps on the device.
 * Stated tolerances are test_opencl's (1e-5 relative density, 1e-4 m). */
static void test_opencl_matches_scalar(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim) {
        double rho = 0.0, x = 0.0;
        if (!channel_parity(dim, SPH_BACKEND_OPENCL, SPH_SOLVER_WCSPH, &rho, &x)) {
            skip();
            return;
        }
        char line[128];
        snprintf(line, sizeof line, "OpenCL vs scalar %dD channel: first step, worst relative density", dim);
        print_measure(line, rho);
        snprintf(line, sizeof line, "OpenCL vs scalar %dD channel: after 0.05 s, worst position diff, m",
                 dim);
        print_measure(line, x);
        assert_true(rho < 1e-5);
        assert_true(x < 1e-4);
    }
}

/* The same with DFSPH, which OpenCL runs through the same neighbour loops
 * and the shared integrate kernel. */
static void test_opencl_dfsph_matches_scalar(void **state)
{
    (void)state;
    double rho = 0.0, x = 0.0;
    if (!channel_parity(2, SPH_BACKEND_OPENCL, SPH_SOLVER_DFSPH, &rho, &x)) {
        skip();
        return;
    }
    print_measure("OpenCL vs scalar 2D channel, DFSPH: first step, worst relative density", rho);
    print_measure("OpenCL vs scalar 2D channel, DFSPH: after 0.05 s, worst position diff, m", x);
    assert_true(rho < 1e-5);
    assert_true(x < 1e-4);
}

static void test_simd_channel_matches_scalar(void **state)
{
    (void)state;
    for (int dim = 2; dim <= 3; ++dim) {
        double rho = 0.0, x = 0.0;
        assert_true(channel_parity(dim, SPH_BACKEND_SIMD, SPH_SOLVER_WCSPH, &rho, &x));
        char line[128];
        snprintf(line, sizeof line, "SIMD vs scalar %dD channel: first step, worst relative density", dim);
        print_measure(line, rho);
        snprintf(line, sizeof line, "SIMD vs scalar %dD channel: after 0.05 s, worst position diff / dx",
                 dim);
        print_measure(line, x / DX);
        assert_true(rho < 1e-5);
        assert_true(x < 1e-3 * DX);
    }
}

/* Channel walls parallel to the periodic axis are seen across the seam:
 * a channel periodic in x between three layers of wall samples below and
 * above. At rest the fluid next to a wall has the same density at the seam
 * as mid-channel (the samples' volumes and the density sums wrap). Then a
 * body force along x drives it: the flow is the same in every column (no
 * seam effect), the walls hold and none is lost. The library's walls are
 * free-slip, so the fluid slides at g_x t as a whole: a Poiseuille profile
 * needs a no-slip wall model, which is not part of this test. */
static void test_channel_walls_across_seam(void **state)
{
    (void)state;
    const int nx = 16, ny = 10, layers = 3;
    const int cells[3] = {nx, ny, 1};
    const int per[3] = {1, 0, 0};
    sph_world_def def = box_def(2, cells, per, NULL);
    def.domain_min[1] = -1.0f;
    def.domain_max[1] = 1.0f;
    def.particle_capacity = 512;
    def.boundary_capacity = 512;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    float walls[2 * 2 * 3 * 16];
    uint32_t nb = 0;
    for (int k = 0; k < layers; ++k)
        for (int ix = 0; ix < nx; ++ix)
            for (int side = 0; side < 2; ++side, ++nb) {
                walls[2 * nb] = ((float)ix + 0.5f) * DX;
                walls[2 * nb + 1] = side ? ((float)ny + 0.5f + (float)k) * DX : -(0.5f + (float)k) * DX;
            }
    assert_int_equal(sph_world_add_boundary_particles(w, nb, walls), SPH_OK);
    const uint32_t n = fill_lattice(w, 2, cells, NULL);
    assert_int_equal(sph_world_step(w, 1e-5f), SPH_OK);
    snapshot_q q = query_all(w, 512);
    double worst_col = 0.0, worst_rho = 0.0;
    for (int iy = 0; iy < ny; ++iy)
        for (int ix = 0; ix < nx; ++ix) {
            const uint32_t i = (uint32_t)(iy * nx + ix), mid = (uint32_t)(iy * nx + nx / 2);
            const double e = fabs((double)q.rho[i] / q.rho[mid] - 1.0);
            if (e > worst_col) worst_col = e;
            const double r = fabs((double)q.rho[i] / def.rest_density - 1.0);
            if (r > worst_rho) worst_rho = r;
        }
    snapshot_free(&q);
    print_measure("channel at rest: worst |rho / rho(middle column) - 1|", worst_col);
    print_measure("channel at rest: worst |rho/rho0 - 1| (walls one h thick)", worst_rho);
    assert_true(worst_col < 1e-5);
    assert_true(worst_rho < 1e-5);
    sph_world_destroy(w);

    /* sph_world_add_boundary_box over the period makes the same walls: no
     * end walls along x, the same samples, the same densities */
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float bmin[3] = {0.0f, 0.0f, 0.0f}, bmax[3] = {(float)nx * DX, (float)ny * DX, 0.0f};
    uint32_t box_count = 0;
    assert_int_equal(sph_world_add_boundary_box(w, bmin, bmax, 3.0f * DX, 0, &box_count), SPH_OK);
    assert_int_equal(box_count, nb);
    fill_lattice(w, 2, cells, NULL);
    assert_int_equal(sph_world_step(w, 1e-5f), SPH_OK);
    snapshot_q qb = query_all(w, 512);
    double worst_box = 0.0;
    for (uint32_t i = 0; i < qb.n; ++i) {
        const double r = fabs((double)qb.rho[i] / def.rest_density - 1.0);
        if (r > worst_box) worst_box = r;
    }
    snapshot_free(&qb);
    print_measure("channel from sph_world_add_boundary_box: worst |rho/rho0 - 1|", worst_box);
    assert_true(worst_box < 1e-5);
    sph_world_destroy(w);

    /* driven: the same channel under a body force along x */
    def.gravity[0] = 2.0f;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_int_equal(sph_world_add_boundary_particles(w, nb, walls), SPH_OK);
    fill_lattice(w, 2, cells, NULL);
    for (int s = 0; s < 25; ++s) assert_int_equal(sph_world_step(w, 0.02f), SPH_OK);
    q = query_all(w, 512);
    assert_int_equal(q.n, n);
    /* x velocity and density in bands of y: their spread over the columns */
    double su[10] = {0}, su2[10] = {0}, sr[10] = {0}, sr2[10] = {0}, ymin = 1.0;
    int cnt[10] = {0};
    for (uint32_t i = 0; i < q.n; ++i) {
        const float y = q.x[2 * i + 1];
        if (y < ymin) ymin = y;
        int b = (int)floorf(y / DX);
        b = b < 0 ? 0 : (b >= ny ? ny - 1 : b);
        su[b] += q.v[2 * i];
        su2[b] += (double)q.v[2 * i] * q.v[2 * i];
        sr[b] += q.rho[i];
        sr2[b] += (double)q.rho[i] * q.rho[i];
        cnt[b]++;
    }
    double u_spread = 0.0, rho_spread = 0.0, u_mean = 0.0;
    int bands = 0;
    for (int b = 0; b < ny; ++b) {
        if (cnt[b] < nx / 2) continue; /* a band the fluid has left */
        const double mu = su[b] / cnt[b], mr = sr[b] / cnt[b];
        const double vu = su2[b] / cnt[b] - mu * mu, vr = sr2[b] / cnt[b] - mr * mr;
        if (vu > 0.0 && sqrt(vu) > u_spread) u_spread = sqrt(vu);
        if (vr > 0.0 && sqrt(vr) / mr > rho_spread) rho_spread = sqrt(vr) / mr;
        u_mean += mu;
        ++bands;
    }
    u_mean /= bands;
    print_measure("channel driven 0.5 s: mean u (free slip: g_x t = 1), m/s", u_mean);
    print_measure("channel driven 0.5 s: worst spread of u within a y band, m/s", u_spread);
    print_measure("channel driven 0.5 s: worst spread of rho within a y band, relative", rho_spread);
    print_measure("channel driven 0.5 s: lowest particle y (wall surface at 0), m", ymin);
    assert_true(bands >= ny - 2);
    assert_true(fabs(u_mean - 1.0) < 0.05);
    /* the rows slide over the walls' bumps (samples one spacing apart), which
     * is what spreads u and rho a little: measured 0.008 m/s and 0.1 % */
    assert_true(u_spread < 0.02);
    assert_true(rho_spread < 5e-3);
    assert_true(ymin > 0.25f * DX);
    sph_stats st;
    sph_world_get_stats(w, &st);
    assert_int_equal(st.removed_out_of_domain, 0);
    snapshot_free(&q);
    sph_world_destroy(w);
}

/* A snapshot round trip of a periodic world steps on bitwise alike. */
static void test_snapshot_round_trip(void **state)
{
    (void)state;
    const int cells[3] = {16, 16, 1};
    const int per[3] = {1, 1, 0};
    test_log log; /* the size query below logs its BUFFER_TOO_SMALL */
    sph_world_def def = box_def(2, cells, per, &log);
    def.particle_capacity = 512;
    def.boundary_capacity = 0;
    sph_world *a = NULL, *b = NULL;
    assert_int_equal(sph_world_create(&def, &a), SPH_OK);
    assert_int_equal(sph_world_create(&def, &b), SPH_OK);
    const float u[3] = {1.5f, 0.5f, 0.0f};
    fill_lattice(a, 2, cells, u);
    for (int s = 0; s < 5; ++s) assert_int_equal(sph_world_step(a, 0.01f), SPH_OK);
    size_t size = 0;
    assert_int_equal(sph_world_save(a, NULL, 0, &size), SPH_ERR_BUFFER_TOO_SMALL);
    void *buf = malloc(size);
    assert_non_null(buf);
    assert_int_equal(sph_world_save(a, buf, size, &size), SPH_OK);
    assert_int_equal(sph_world_load(b, buf, size), SPH_OK);
    free(buf);
    for (int s = 0; s < 5; ++s) {
        assert_int_equal(sph_world_step(a, 0.01f), SPH_OK);
        assert_int_equal(sph_world_step(b, 0.01f), SPH_OK);
    }
    snapshot_q qa = query_all(a, 512), qb = query_all(b, 512);
    assert_int_equal(qa.n, qb.n);
    assert_memory_equal(qa.x, qb.x, sizeof(float) * 2 * qa.n);
    snapshot_free(&qa);
    snapshot_free(&qb);
    sph_world_destroy(a);
    sph_world_destroy(b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lattice_2d_at_rest),
        cmocka_unit_test(test_lattice_3d_at_rest),
        cmocka_unit_test(test_lattice_2d_at_rest_surface_tension),
        cmocka_unit_test(test_lattice_2d_at_rest_dfsph),
        cmocka_unit_test(test_translating_lattice),
        cmocka_unit_test(test_translating_lattice_dfsph),
        cmocka_unit_test(test_seam_column_matches_middle),
        cmocka_unit_test(test_wrap_not_removed),
        cmocka_unit_test(test_momentum_conserved),
        cmocka_unit_test(test_invalid_defs_refused),
        cmocka_unit_test(test_body_refused),
        cmocka_unit_test(test_simd_matches_scalar),
        cmocka_unit_test(test_simd_lattice_at_rest),
        cmocka_unit_test(test_simd_channel_matches_scalar),
        cmocka_unit_test(test_opencl_matches_scalar),
        cmocka_unit_test(test_opencl_dfsph_matches_scalar),
        cmocka_unit_test(test_channel_walls_across_seam),
        cmocka_unit_test(test_snapshot_round_trip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
