/* SPDX-License-Identifier: MIT */
/* The SIMD backend against the scalar reference: densities after one step
 * (every kernel, 2D and 3D), positions after 200 steps of a dam break,
 * surface tension and adhesion (a free drop and a drop on a wall: their
 * accelerations after one substep, positions after N steps), and
 * determinism: the same scene twice, 1 vs 2 pool threads, and a host job
 * system of our own, all bitwise the same (a hash of the particle arrays in
 * id order). Also the def's task fields are validated. */
#include "test_util.h"

#include <math.h>

/* Per-lane partial sums make the SIMD sums round differently from the
 * scalar path's sequential ones (about 1 ulp per term), so the paths agree to
 * rounding, not bitwise. Measured worst cases are printed with
 * SPH_TEST_VERBOSE=1; the bounds below leave a margin over them. */
#define RHO_REL_TOL 1e-5
/* 200 steps of 1/2000 s (0.1 s of a dam break, the column collapsing;
 * one or two substeps each), positions relative to the spacing. Rounding
 * differences grow with time: measured 1.5e-2 spacings worst in 2D, 7e-5 in
 * 3D (SSE2); over a full second of splashing they reach tens of spacings, which
 * is chaos, not error, so the comparison stops before the splash. */
#define PARITY_DT (1.0f / 2000.0f)
#define POS_TOL_2D 0.05
#define POS_TOL_3D 0.05

typedef struct scene {
    int dim;
    uint32_t cap, bcap;
    float dx;
} scene;

static const scene scene_2d = {2, 1200, 2000, 0.02f};
static const scene scene_3d = {3, 3000, 12000, 0.04f};

static sph_world_def scene_def(const scene *sc, sph_backend backend, sph_kernel kernel)
{
    sph_world_def d = test_def_wcsph();
    d.dim = sc->dim;
    d.particle_spacing = sc->dx;
    d.particle_capacity = sc->cap;
    d.boundary_capacity = sc->bcap;
    d.backend = backend;
    d.kernel = kernel;
    return d;
}

/* a dam: column 0.3 x 0.6 (x 0.2 deep in 3D) in a 0.8 x 0.8 tank */
static sph_world *make_scene(const sph_world_def *def)
{
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(def, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.8f, 0.8f, 0.2f};
    const float cmin[3] = {0, 0, 0}, cmax[3] = {0.3f, 0.6f, 0.2f};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.05f, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, cmin, cmax, NULL, &n), SPH_OK);
    assert_true(n > 100);
    return w;
}

typedef struct state {
    uint32_t n;
    float *x, *v, *rho, *p;
    sph_particle_id *id;
} state;

static void read_state(const sph_world *w, int dim, state *s)
{
    const uint32_t cap = 4096;
    s->x = (float *)calloc((size_t)cap * dim, sizeof(float));
    s->v = (float *)calloc((size_t)cap * dim, sizeof(float));
    s->rho = (float *)calloc(cap, sizeof(float));
    s->p = (float *)calloc(cap, sizeof(float));
    s->id = (sph_particle_id *)calloc(cap, sizeof(sph_particle_id));
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = s->x;
    q.velocities = s->v;
    q.densities = s->rho;
    q.pressures = s->p;
    q.ids = s->id;
    q.capacity = cap;
    assert_int_equal(sph_world_query(w, &q, &s->n), SPH_OK);
}

static void free_state(state *s)
{
    free(s->x);
    free(s->v);
    free(s->rho);
    free(s->p);
    free(s->id);
}

/* FNV-1a over the bytes of every particle array, in id order. */
static uint64_t hash_bytes(uint64_t h, const void *data, size_t bytes)
{
    const unsigned char *b = (const unsigned char *)data;
    for (size_t k = 0; k < bytes; ++k) h = (h ^ b[k]) * 1099511628211ull;
    return h;
}

static uint64_t state_hash(const sph_world *w, int dim)
{
    state s;
    read_state(w, dim, &s);
    uint64_t h = 14695981039346656037ull;
    h = hash_bytes(h, &s.n, sizeof s.n);
    h = hash_bytes(h, s.x, (size_t)s.n * dim * sizeof(float));
    h = hash_bytes(h, s.v, (size_t)s.n * dim * sizeof(float));
    h = hash_bytes(h, s.rho, (size_t)s.n * sizeof(float));
    h = hash_bytes(h, s.p, (size_t)s.n * sizeof(float));
    h = hash_bytes(h, s.id, (size_t)s.n * sizeof(sph_particle_id));
    free_state(&s);
    return h;
}

static void run_steps_dt(sph_world *w, int steps, float dt)
{
    for (int k = 0; k < steps; ++k) assert_int_equal(sph_world_step(w, dt), SPH_OK);
}

static void run_steps(sph_world *w, int steps) { run_steps_dt(w, steps, 1.0f / 240.0f); }

static int verbose(void) { return getenv("SPH_TEST_VERBOSE") != NULL; }

/* ---- parity ------------------------------------------------------------- */

static void check_density_parity(const scene *sc, sph_kernel kernel)
{
    sph_world_def ds = scene_def(sc, SPH_BACKEND_SCALAR, kernel),
                  dv = scene_def(sc, SPH_BACKEND_SIMD, kernel);
    sph_world *a = make_scene(&ds), *b = make_scene(&dv);
    assert_int_equal(sph_world_backend(b), SPH_BACKEND_SIMD);
    run_steps(a, 1);
    run_steps(b, 1);
    state sa, sb;
    read_state(a, sc->dim, &sa);
    read_state(b, sc->dim, &sb);
    assert_int_equal(sa.n, sb.n);
    double worst = 0.0;
    int bitwise = 1;
    for (uint32_t i = 0; i < sa.n; ++i) {
        assert_int_equal(sa.id[i], sb.id[i]);
        const double e = fabs((double)sa.rho[i] - (double)sb.rho[i]) / (double)sa.rho[i];
        if (e > worst) worst = e;
        bitwise &= sa.rho[i] == sb.rho[i];
    }
    if (verbose())
        printf("  %dD kernel %d: %u particles, worst density difference %.2e relative%s\n", sc->dim,
               (int)kernel, (unsigned)sa.n, worst, bitwise ? " (bitwise equal)" : "");
    assert_true(worst <= RHO_REL_TOL);
    sph_stats st_a, st_b;
    sph_world_get_stats(a, &st_a);
    sph_world_get_stats(b, &st_b);
    assert_true(st_a.mean_neighbors == st_b.mean_neighbors); /* same neighbour sets */
    free_state(&sa);
    free_state(&sb);
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static void test_density_parity_2d(void **state)
{
    (void)state;
    check_density_parity(&scene_2d, SPH_KERNEL_WENDLAND_C2);
    check_density_parity(&scene_2d, SPH_KERNEL_CUBIC);
    check_density_parity(&scene_2d, SPH_KERNEL_MUELLER);
}

static void test_density_parity_3d(void **state)
{
    (void)state;
    check_density_parity(&scene_3d, SPH_KERNEL_WENDLAND_C2);
    check_density_parity(&scene_3d, SPH_KERNEL_CUBIC);
    check_density_parity(&scene_3d, SPH_KERNEL_MUELLER);
}

static void check_position_parity(const scene *sc, int steps, double tol)
{
    sph_world_def ds = scene_def(sc, SPH_BACKEND_SCALAR, SPH_KERNEL_WENDLAND_C2);
    sph_world_def dv = scene_def(sc, SPH_BACKEND_SIMD, SPH_KERNEL_WENDLAND_C2);
    sph_world *a = make_scene(&ds), *b = make_scene(&dv);
    run_steps_dt(a, steps, PARITY_DT);
    run_steps_dt(b, steps, PARITY_DT);
    state sa, sb;
    read_state(a, sc->dim, &sa);
    read_state(b, sc->dim, &sb);
    assert_int_equal(sa.n, sb.n);
    double worst = 0.0, sum = 0.0;
    for (uint32_t i = 0; i < sa.n; ++i) {
        double d2 = 0.0;
        for (int k = 0; k < sc->dim; ++k) {
            const double d = (double)sa.x[sc->dim * i + k] - (double)sb.x[sc->dim * i + k];
            d2 += d * d;
        }
        const double d = sqrt(d2) / sc->dx;
        sum += d;
        if (d > worst) worst = d;
    }
    if (verbose())
        printf("  %dD after %d steps: worst position difference %.2e spacings, mean %.2e\n", sc->dim, steps,
               worst, sum / sa.n);
    assert_true(worst <= tol);
    free_state(&sa);
    free_state(&sb);
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static void test_position_parity_2d(void **state)
{
    (void)state;
    check_position_parity(&scene_2d, 200, POS_TOL_2D);
}

static void test_position_parity_3d(void **state)
{
    (void)state;
    check_position_parity(&scene_3d, 200, POS_TOL_3D);
}

/* The force passes directly: velocities after 40 substeps of 1/4000 s, before
 * rounding differences have grown, relative to the largest speed. Measured
 * at most 5e-4 (AVX2, 2D cubic); making the Wendland gradient constant 1 %
 * wrong in the SIMD path gave 3e-3, so this catches a wrong constant, which
 * the 200-step position check (chaos-limited) does not. */
#define VEL_REL_TOL 1e-3

static void check_velocity_parity_friction(const scene *sc, sph_kernel kernel, float wall_friction)
{
    sph_world_def ds = scene_def(sc, SPH_BACKEND_SCALAR, kernel),
                  dv = scene_def(sc, SPH_BACKEND_SIMD, kernel);
    ds.wall_friction = dv.wall_friction = wall_friction;
    sph_world *a = make_scene(&ds), *b = make_scene(&dv);
    run_steps_dt(a, 40, 1.0f / 4000.0f);
    run_steps_dt(b, 40, 1.0f / 4000.0f);
    state sa, sb;
    read_state(a, sc->dim, &sa);
    read_state(b, sc->dim, &sb);
    assert_int_equal(sa.n, sb.n);
    double vmax = 0.0, worst = 0.0;
    for (uint32_t i = 0; i < sa.n * (uint32_t)sc->dim; ++i) {
        vmax = fmax(vmax, fabs((double)sa.v[i]));
        worst = fmax(worst, fabs((double)sa.v[i] - (double)sb.v[i]));
    }
    if (verbose())
        printf("  %dD kernel %d: worst velocity difference %.2e of the largest speed %.3f m/s\n", sc->dim,
               (int)kernel, worst / vmax, vmax);
    assert_true(vmax > 0.01);
    assert_true(worst <= VEL_REL_TOL * vmax);
    free_state(&sa);
    free_state(&sb);
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static void check_velocity_parity(const scene *sc, sph_kernel kernel)
{
    check_velocity_parity_friction(sc, kernel, 0.0f);
}

/* The wall drag (def.wall_friction) runs after the viscosity sum, which the
 * SIMD pressure pass does in the same loop when viscosity is on. */
static void test_velocity_parity_wall_friction(void **state)
{
    (void)state;
    check_velocity_parity_friction(&scene_2d, SPH_KERNEL_WENDLAND_C2, 1.0f);
    check_velocity_parity_friction(&scene_3d, SPH_KERNEL_WENDLAND_C2, 1.0f);
}

static void test_velocity_parity(void **state)
{
    (void)state;
    const sph_kernel kernels[3] = {SPH_KERNEL_WENDLAND_C2, SPH_KERNEL_CUBIC, SPH_KERNEL_MUELLER};
    for (int k = 0; k < 3; ++k) {
        check_velocity_parity(&scene_2d, kernels[k]);
        check_velocity_parity(&scene_3d, kernels[k]);
    }
}

/* Surface tension and adhesion (Akinci et al. 2013) on SIMD in the dam
 * break (sph_simd_surface.c; the drop tests below isolate the passes).
 * Velocities after 40 substeps of 1/4000 s with all effects on (gamma 5,
 * beta 50: strong enough to matter), against how much the effects
 * themselves change the velocities, and positions after 200 steps under the
 * position tolerance. Measured (SSE2, AVX2, AVX-512, none): velocities at
 * most 2.0e-4 (2D) and 1.1e-5 (3D) of the largest speed, while the effects
 * change them by 0.97 and 0.92 of it; positions 7.2e-3 and 2.0e-3 spacings. */
static void check_effects_parity(const scene *sc)
{
    state s[3];
    for (int k = 0; k < 3; ++k) { /* scalar with, SIMD with, scalar without */
        sph_world_def d =
            scene_def(sc, k == 1 ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR, SPH_KERNEL_WENDLAND_C2);
        d.effects = k == 2 ? SPH_EFFECT_VISCOSITY : SPH_EFFECT_ALL;
        d.surface_tension = 5.0f;
        d.adhesion = 50.0f;
        sph_world *w = make_scene(&d);
        run_steps_dt(w, 40, 1.0f / 4000.0f);
        read_state(w, sc->dim, &s[k]);
        sph_world_destroy(w);
    }
    assert_int_equal(s[0].n, s[1].n);
    double vmax = 0.0, worst = 0.0, effect = 0.0;
    for (uint32_t i = 0; i < s[0].n * (uint32_t)sc->dim; ++i) {
        vmax = fmax(vmax, fabs((double)s[0].v[i]));
        worst = fmax(worst, fabs((double)s[0].v[i] - (double)s[1].v[i]));
        effect = fmax(effect, fabs((double)s[0].v[i] - (double)s[2].v[i]));
    }
    for (int k = 0; k < 3; ++k) free_state(&s[k]);
    if (verbose())
        printf("  %dD all effects: worst velocity difference %.2e of the largest speed %.3f m/s; the effects "
               "themselves change velocities by %.2e of it\n",
               sc->dim, worst / vmax, vmax, effect / vmax);
    assert_true(effect > 10.0 * VEL_REL_TOL * vmax); /* a missing effect would fail below */
    assert_true(worst <= VEL_REL_TOL * vmax);

    sph_world_def ds = scene_def(sc, SPH_BACKEND_SCALAR, SPH_KERNEL_WENDLAND_C2);
    sph_world_def dv = scene_def(sc, SPH_BACKEND_SIMD, SPH_KERNEL_WENDLAND_C2);
    ds.effects = dv.effects = SPH_EFFECT_ALL;
    ds.surface_tension = dv.surface_tension = 5.0f;
    ds.adhesion = dv.adhesion = 50.0f;
    sph_world *a = make_scene(&ds), *b = make_scene(&dv);
    run_steps_dt(a, 200, PARITY_DT);
    run_steps_dt(b, 200, PARITY_DT);
    read_state(a, sc->dim, &s[0]);
    read_state(b, sc->dim, &s[1]);
    assert_int_equal(s[0].n, s[1].n);
    double pos = 0.0;
    for (uint32_t i = 0; i < s[0].n; ++i) {
        double d2 = 0.0;
        for (int k = 0; k < sc->dim; ++k) {
            const double d = (double)s[0].x[sc->dim * i + k] - (double)s[1].x[sc->dim * i + k];
            d2 += d * d;
        }
        pos = fmax(pos, sqrt(d2) / sc->dx);
    }
    if (verbose())
        printf("  %dD all effects after 200 steps: worst position difference %.2e spacings\n", sc->dim, pos);
    assert_true(pos <= (sc->dim == 2 ? POS_TOL_2D : POS_TOL_3D));
    free_state(&s[0]);
    free_state(&s[1]);
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static void test_effects_parity(void **state)
{
    (void)state;
    check_effects_parity(&scene_2d);
    check_effects_parity(&scene_3d);
}

/* ---- surface tension and adhesion on SIMD lanes ----------------------- */

/* A drop: a disc (2D) or ball (3D) of a square lattice, either free in
 * space without gravity (surface tension only) or resting on the floor of
 * an open box under gravity (a drop on a wall: adhesion too). ~700
 * particles in 2D, ~520 in 3D: three chunks, so two threads share them. */
typedef struct drop_scene {
    int dim, wall;
    float dx, radius;
} drop_scene;

static const drop_scene drop_2d = {2, 0, 0.01f, 0.15f}, drop_3d = {3, 0, 0.02f, 0.1f};
static const drop_scene wall_2d = {2, 1, 0.01f, 0.15f}, wall_3d = {3, 1, 0.02f, 0.1f};

#define DROP_GAMMA 5.0f /* def.surface_tension: strong enough to matter */
#define DROP_BETA 50.0f /* def.adhesion */

static sph_world *make_drop(const drop_scene *sc, sph_backend backend, uint32_t effects, uint32_t workers)
{
    sph_world_def d = test_def_wcsph();
    d.dim = sc->dim;
    d.particle_spacing = sc->dx;
    d.particle_capacity = 4096;
    d.boundary_capacity = sc->wall ? 40000 : 0;
    d.backend = backend;
    d.effects = effects;
    d.surface_tension = DROP_GAMMA;
    d.adhesion = DROP_BETA;
    d.worker_count = workers;
    if (!sc->wall) d.gravity[1] = 0.0f;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float box = 2.0f * sc->radius + 0.1f; /* the drop in the middle of the floor */
    const float c[3] = {0.5f * box, sc->radius, 0.5f * box};
    if (sc->wall) {
        const float tmin[3] = {0, 0, 0}, tmax[3] = {box, box, box};
        assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 2.0f * sc->dx, SPH_BOX_OPEN_TOP, NULL),
                         SPH_OK);
    }
    static float pos[3 * 4096];
    const int half = (int)(sc->radius / sc->dx) + 1;
    uint32_t n = 0;
    for (int k = (sc->dim == 3 ? -half : 0); k < (sc->dim == 3 ? half : 1); ++k)
        for (int j = -half; j < half; ++j)
            for (int i = -half; i < half; ++i) {
                const float o[3] = {((float)i + 0.5f) * sc->dx, ((float)j + 0.5f) * sc->dx,
                                    ((float)k + 0.5f) * sc->dx};
                const float r2 = o[0] * o[0] + o[1] * o[1] + (sc->dim == 3 ? o[2] * o[2] : 0.0f);
                if (r2 > sc->radius * sc->radius) continue;
                for (int a = 0; a < sc->dim; ++a) pos[sc->dim * n + a] = c[a] + o[a];
                ++n;
            }
    assert_true(n > 2 * 256 && n <= 4096);
    assert_int_equal(sph_world_add_particles(w, n, pos, NULL, NULL), SPH_OK);
    return w;
}

/* One substep of 1e-5 s from rest: v = dt a, so a = v / dt (the same
 * division on both paths); densities are those of the initial positions. */
#define ACCEL_DT 1e-5f

static void drop_accel(const drop_scene *sc, sph_backend backend, uint32_t effects, state *out)
{
    sph_world *w = make_drop(sc, backend, effects, 1);
    assert_int_equal(sph_world_step(w, ACCEL_DT), SPH_OK);
    sph_stats st;
    sph_world_get_stats(w, &st);
    assert_int_equal(st.substeps, 1);
    assert_true(st.dt_substep == ACCEL_DT);
    read_state(w, sc->dim, out);
    for (uint32_t i = 0; i < out->n * (uint32_t)sc->dim; ++i) out->v[i] /= ACCEL_DT;
    sph_world_destroy(w);
}

/* Worst difference of two effects' accelerations, (a1 - a0) on the scalar
 * path against the same on SIMD, relative to the largest scalar one. Within
 * one path the density, pressure and viscosity passes give the same bits
 * with and without the effect (same positions, same code), so the
 * difference is the effect's passes and their rounding only. */
static double effect_parity(const state *s0, const state *s1, const state *v0, const state *v1, int dim,
                            double *out_size)
{
    double size = 0.0, worst = 0.0;
    for (uint32_t i = 0; i < s0->n * (uint32_t)dim; ++i) {
        const double es = (double)s1->v[i] - (double)s0->v[i], ev = (double)v1->v[i] - (double)v0->v[i];
        size = fmax(size, fabs(es));
        worst = fmax(worst, fabs(es - ev));
    }
    *out_size = size;
    return worst / size;
}

/* Accelerations of surface tension (normals + cohesion/curvature) and
 * adhesion after one substep, SIMD against scalar, relative to the largest
 * scalar acceleration of the effect (300-500 m/s^2 for surface tension,
 * 170-180 for adhesion). Measured (SSE2, AVX2, AVX-512, none; figures with
 * SPH_TEST_VERBOSE=1): at most 3.5e-7 for surface tension and 1.8e-7 for
 * adhesion. Broken on purpose in the SIMD path only, each by 1 %: the
 * cohesion kernel's constant gave 1.1e-2, gamma in the curvature term or
 * the normals' h m 6.5e-4 (2D) and 2.8e-3 (3D), the adhesion kernel's
 * constant 1.0e-2; all fail the bound below. */
#define EFFECT_ACC_REL_TOL 1e-4

static void check_surface_accel_parity(const drop_scene *sc)
{
    const uint32_t sets[3] = {SPH_EFFECT_VISCOSITY, SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION,
                              SPH_EFFECT_ALL};
    const int nsets = sc->wall ? 3 : 2;
    state s[2][3];
    for (int k = 0; k < nsets; ++k) {
        drop_accel(sc, SPH_BACKEND_SCALAR, sets[k], &s[0][k]);
        drop_accel(sc, SPH_BACKEND_SIMD, sets[k], &s[1][k]);
        assert_int_equal(s[0][k].n, s[1][k].n);
        double worst_rho = 0.0;
        for (uint32_t i = 0; i < s[0][k].n; ++i) {
            assert_int_equal(s[0][k].id[i], s[1][k].id[i]);
            worst_rho = fmax(worst_rho,
                             fabs((double)s[0][k].rho[i] - (double)s[1][k].rho[i]) / (double)s[0][k].rho[i]);
        }
        assert_true(worst_rho <= RHO_REL_TOL);
    }
    double size = 0.0;
    const double st = effect_parity(&s[0][0], &s[0][1], &s[1][0], &s[1][1], sc->dim, &size);
    if (verbose())
        printf("  %dD %s, %u particles: surface tension acceleration up to %.3g m/s^2, SIMD differs by "
               "%.2e of it\n",
               sc->dim, sc->wall ? "drop on a wall" : "free drop", (unsigned)s[0][0].n, size, st);
    assert_true(size > 1.0);
    assert_true(st <= EFFECT_ACC_REL_TOL);
    if (sc->wall) {
        const double ad = effect_parity(&s[0][1], &s[0][2], &s[1][1], &s[1][2], sc->dim, &size);
        if (verbose())
            printf(
                "  %dD drop on a wall: adhesion acceleration up to %.3g m/s^2, SIMD differs by %.2e of it\n",
                sc->dim, size, ad);
        assert_true(size > 1.0);
        assert_true(ad <= EFFECT_ACC_REL_TOL);
    }
    for (int k = 0; k < nsets; ++k) {
        free_state(&s[0][k]);
        free_state(&s[1][k]);
    }
}

static void test_surface_accel_parity_2d(void **state)
{
    (void)state;
    check_surface_accel_parity(&drop_2d);
    check_surface_accel_parity(&wall_2d);
}

static void test_surface_accel_parity_3d(void **state)
{
    (void)state;
    check_surface_accel_parity(&drop_3d);
    check_surface_accel_parity(&wall_3d);
}

/* Positions after N steps of 1/2000 s with all effects on, SIMD against
 * scalar, in spacings; the bound is the dam break's. Measured (SSE2, AVX2,
 * AVX-512, none): free drop after 100 steps at most 5.1e-3 (2D) and 3.0e-4
 * (3D), drop on a wall after 80 steps 1.6e-3 and 5.9e-4. Past that the
 * difference grows about 10x every 30 steps (the drop on a wall splashes
 * at 2-3 m/s): the previous SIMD path, which ran the scalar surface passes
 * and differed only in density, pressure and viscosity, diverged at the
 * same rate (6e-2 spacings after 140 steps on a wall, 2.9e-2 after 200
 * for the free drop), so that is chaos, not error; hence N. */
static void check_surface_position_parity(const drop_scene *sc, int steps)
{
    state s[2];
    for (int b = 0; b < 2; ++b) {
        sph_world *w = make_drop(sc, b ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR, SPH_EFFECT_ALL, 1);
        run_steps_dt(w, steps, PARITY_DT);
        read_state(w, sc->dim, &s[b]);
        sph_world_destroy(w);
    }
    assert_int_equal(s[0].n, s[1].n);
    double worst = 0.0, moved = 0.0;
    for (uint32_t i = 0; i < s[0].n; ++i) {
        double d2 = 0.0, v2 = 0.0;
        for (int k = 0; k < sc->dim; ++k) {
            const double d = (double)s[0].x[sc->dim * i + k] - (double)s[1].x[sc->dim * i + k];
            d2 += d * d;
            v2 += (double)s[0].v[sc->dim * i + k] * (double)s[0].v[sc->dim * i + k];
        }
        worst = fmax(worst, sqrt(d2) / sc->dx);
        moved = fmax(moved, sqrt(v2));
    }
    if (verbose())
        printf("  %dD %s after %d steps: worst position difference %.2e spacings (largest speed %.3f m/s)\n",
               sc->dim, sc->wall ? "drop on a wall" : "free drop", steps, worst, moved);
    assert_true(moved > 0.01); /* the drop did something */
    assert_true(worst <= (sc->dim == 2 ? POS_TOL_2D : POS_TOL_3D));
    free_state(&s[0]);
    free_state(&s[1]);
}

static void test_surface_position_parity(void **state)
{
    (void)state;
    check_surface_position_parity(&drop_2d, 100);
    check_surface_position_parity(&wall_2d, 80);
    check_surface_position_parity(&drop_3d, 100);
    check_surface_position_parity(&wall_3d, 80);
}

static uint64_t drop_hash(const drop_scene *sc, uint32_t workers, int steps)
{
    sph_world *w = make_drop(sc, SPH_BACKEND_SIMD, SPH_EFFECT_ALL, workers);
    run_steps(w, steps);
    const uint64_t h = state_hash(w, sc->dim);
    sph_world_destroy(w);
    return h;
}

/* The surface passes on 1, 2 and 3 pool threads: bitwise the same. */
static void test_surface_deterministic_threads(void **state)
{
    (void)state;
    const drop_scene *scenes[4] = {&drop_2d, &wall_2d, &drop_3d, &wall_3d};
    for (int k = 0; k < 4; ++k) {
        const int steps = scenes[k]->dim == 2 ? 20 : 10;
        const uint64_t one = drop_hash(scenes[k], 1, steps);
        assert_true(drop_hash(scenes[k], 2, steps) == one);
        assert_true(drop_hash(scenes[k], 3, steps) == one);
    }
}

/* Crowded particles (a lattice at half the spacing: 4x the neighbours in
 * 2D, 8x in 3D) overflow the neighbour lists' pools and, in 3D, the
 * candidate buffer; those particles take the scalar reference pass, and the
 * densities and velocities still match the scalar path. */
static void check_crowded(int dim, sph_solver solver)
{
    const float dx = 0.04f;
    sph_world *w[2] = {NULL, NULL};
    state st[2];
    for (int b = 0; b < 2; ++b) {
        sph_world_def d = test_def_wcsph();
        d.solver = solver;
        d.dim = dim;
        d.particle_spacing = dx;
        d.particle_capacity = 4096;
        d.boundary_capacity = 8192;
        d.backend = b ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR;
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
        assert_int_equal(sph_world_step(w[b], 1.0f / 20000.0f), SPH_OK);
        read_state(w[b], dim, &st[b]);
    }
    assert_int_equal(st[0].n, st[1].n);
    double worst_rho = 0.0, worst_v = 0.0, vmax = 0.0;
    for (uint32_t i = 0; i < st[0].n; ++i) {
        worst_rho = fmax(worst_rho, fabs((double)st[0].rho[i] - (double)st[1].rho[i]) / (double)st[0].rho[i]);
        for (int k = 0; k < dim; ++k) {
            vmax = fmax(vmax, fabs((double)st[0].v[dim * i + k]));
            worst_v = fmax(worst_v, fabs((double)st[0].v[dim * i + k] - (double)st[1].v[dim * i + k]));
        }
    }
    sph_stats s;
    sph_world_get_stats(w[1], &s);
    if (verbose())
        printf("  crowded %dD%s: %u particles, %.1f neighbours, density %.2e, velocity %.2e of %.3f m/s\n",
               dim, solver == SPH_SOLVER_DFSPH ? " (DFSPH)" : "", (unsigned)st[0].n, (double)s.mean_neighbors,
               worst_rho, worst_v / vmax, vmax);
    assert_true(s.mean_neighbors > (dim == 2 ? 32.0f : 150.0f)); /* past what the pools hold */
    assert_true(worst_rho <= RHO_REL_TOL);
    assert_true(worst_v <= VEL_REL_TOL * vmax);
    for (int b = 0; b < 2; ++b) {
        free_state(&st[b]);
        sph_world_destroy(w[b]);
    }
}

static void test_crowded_falls_back_to_scalar(void **state)
{
    (void)state;
    check_crowded(2, SPH_SOLVER_WCSPH);
    check_crowded(3, SPH_SOLVER_WCSPH);
}

/* The same lattice under DFSPH: the overflowed particles take sph_dfsph.c's
 * per-particle functions in every pass of the SIMD solves (in 3D all of
 * them, in 2D next to particles with lists). Measured (AVX2) velocities
 * 3.0e-7 of the largest speed in 2D, bitwise equal in 3D, within the
 * bounds above. */
static void test_dfsph_crowded_falls_back_to_scalar(void **state)
{
    (void)state;
    check_crowded(2, SPH_SOLVER_DFSPH);
    check_crowded(3, SPH_SOLVER_DFSPH);
}

/* ---- SPH_SOLVER_PBF ---------------------------------------------------- */

/* The SIMD backend's PBF solve (sph_simd_pbf.c) against the scalar one
 * (sph_pbf.c): the dam break above under PBF, frames of 1/60 s (at
 * Courant 1 and 3 iterations, see make_pbf), also with a free box in the front's way (its
 * samples' reaction is booked serially in particle order on SIMD) and in a
 * channel periodic in x. Viscosity is off: the solve is then the only pass
 * of the PBF pipeline whose SIMD and scalar versions differ (with viscosity
 * the SIMD force passes' own rounding, there before the SIMD solve too,
 * gave 2.3 spacings after 20 frames). Rounding differences grow about 2x a
 * frame, so the fluid's positions (in spacings) are compared tightly after
 * 5 frames, the box's position after 14 (the front reaches it at frame
 * 10), and after 20 frames (the column collapsed, the front at the far
 * wall) the mean over the particles, with a sanity bound on the worst one.
 * The periodic channel only after 5 frames: its two fronts meet head on
 * across the seam at frame 8, where differences grow 40x a frame.
 * Measured (SSE2, AVX2, none): fluid after 5 frames at most 8.9e-6 (2D) and
 * 4.4e-6 (3D), 2.2e-5 and 1.1e-5 periodic; the box after 14 frames 3.2e-4
 * and 1.5e-5; after 20 frames the mean 0.12 and 3.5e-3, the worst 2.6 and
 * 0.06, the box 4.1e-2 and 5.1e-4. That is chaos, not error: the scalar path
 * against itself with gravity 1 ulp smaller gives after 20 frames the mean
 * 0.06 and 3.3e-3, the worst 1.3 and 0.12 (periodic: the mean 1.2 and 0.64,
 * as SIMD against scalar). Broken on purpose in the SIMD solve only, each
 * by 1 %: s_corr's constant gave 2.5e-3 and 3.6e-3 after 5 frames (means
 * 0.58 and 0.33 after 20), the body reaction 8.0e-3 and 4.2e-3 for the box
 * after 14; all fail the bounds below. */
#define PBF_EARLY_FRAMES 5
#define PBF_EARLY_TOL 1e-4
#define PBF_BODY_FRAMES 14
/* The box: the wall test's rule for particles pressed against a wall
 * (src/sph_pbf.c: no move that brings one closer to a sample) is a yes or
 * no that rounding can tip, and the fluid on the box's face tips it: the
 * box after 14 frames differed by 3.2e-4 (2D) before that rule, 2.4e-2
 * and 4.5e-5 with it, and after 20 frames by up to 0.3 spacings; with the
 * solve's pair cache (sph_simd_pbf.c: the correction reuses the lambda
 * pass's gradients, so its sums round differently) 5.3e-2 (SSE2) and
 * 7.9e-2 (AVX2) after 14 frames, 4.5e-5 in 3D. So the box is held to 0.15
 * and 1.0 spacings here, and the body reaction's sums
 * are checked by momentum instead: test_bodies' PBF cases run on SIMD too
 * (make test), fluid plus body momentum within 2 % (measured 3e-3). */
#define PBF_BODY_TOL 0.15
#define PBF_BODY_LATE_TOL 1.0
/* and the fluid around the box after 20 frames: mean 0.25 (SSE2) and 0.29
 * (AVX2) spacings, against 0.13 without the box */
#define PBF_BOX_MEAN_TOL 0.6
#define PBF_FRAMES 20
#define PBF_MEAN_TOL 0.25
#define PBF_WORST_TOL 10.0
#define PBF_RHO_REL_TOL 1e-4

/* The scenes of the PBF checks: the dam break, with a free box in the
 * front's way, or in a channel periodic in x (the column against the seam,
 * so it collapses across it: pairs and boundary samples across the seam). */
typedef enum pbf_scene { PBF_DAM, PBF_BOX, PBF_PERIODIC } pbf_scene;

/* def.pbf_chebyshev and def.pbf_coarse of the worlds make_pbf builds
 * (test_pbf_parity_chebyshev, test_pbf_parity_coarse) */
static float pbf_chebyshev_rho = 0.0f, pbf_coarse_share = 0.0f;
/* check_pbf_parity stops after its early frames (test_pbf_parity_coarse) */
static int pbf_early_only = 0;

/* The world of scene `kind` for def d (the solver's checks set its knobs);
 * with PBF_BOX the box's id in *body_id. */
static sph_world *make_solver_scene(const scene *sc, sph_world_def d, pbf_scene kind, sph_body_id *body_id)
{
    const sph_backend backend = d.backend;
    sph_world *w = NULL;
    if (kind == PBF_PERIODIC) {
        d.periodic[0] = 1;
        d.domain_min[0] = 0.0f;
        d.domain_max[0] = 0.8f;
        assert_int_equal(sph_world_create(&d, &w), SPH_OK);
        const float tmin[3] = {0, 0, 0}, tmax[3] = {0.8f, 0.8f, 0.2f};
        const float cmin[3] = {0.5f, 0, 0}, cmax[3] = {0.8f, 0.6f, 0.2f};
        assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.05f, SPH_BOX_CLOSED, NULL), SPH_OK);
        uint32_t n = 0;
        assert_int_equal(sph_world_add_box(w, cmin, cmax, NULL, &n), SPH_OK);
        assert_true(n > 100);
    } else {
        w = make_scene(&d);
    }
    assert_int_equal(sph_world_backend(w), backend);
    if (kind == PBF_BOX) { /* 0.1 m wide, 500 kg/m^3, no gravity of its own, no rotation */
        sph_body_def bd = sph_body_def_default();
        bd.shape = SPH_SHAPE_BOX;
        bd.half_extents[0] = bd.half_extents[1] = bd.half_extents[2] = 0.05f;
        bd.position[0] = 0.55f;
        bd.position[1] = 0.1f;
        bd.position[2] = 0.1f;
        bd.mass = 500.0f * 0.1f * 0.1f * (sc->dim == 3 ? 0.1f : 1.0f);
        bd.gravity_scale = 0.0f;
        assert_int_equal(sph_world_add_body(w, &bd, body_id), SPH_OK);
    }
    return w;
}

static sph_world *make_pbf(const scene *sc, pbf_scene kind, sph_backend backend, uint32_t workers,
                           sph_body_id *body_id)
{
    sph_world_def d = scene_def(sc, backend, SPH_KERNEL_WENDLAND_C2);
    d.solver = SPH_SOLVER_PBF;
    d.worker_count = workers;
    d.effects = 0; /* see above */
    /* the knobs the bounds above were measured at (the defaults before
     * Chebyshev: Courant 1, 3 plain Jacobi iterations); see
     * test_pbf_parity_chebyshev */
    d.pbf_courant = 1.0f;
    d.pbf_iterations = 3;
    d.pbf_chebyshev = pbf_chebyshev_rho;
    d.pbf_coarse = pbf_coarse_share; /* 0: off, and substeps of 1/240 s at most */
    return make_solver_scene(sc, d, kind, body_id);
}

/* Worst and mean distance between a's and b's particles, in spacings (the
 * nearest image along x with period_x > 0). */
static double position_difference(const sph_world *a, const sph_world *b, const scene *sc, double period_x,
                                  double *mean, double *max_speed)
{
    state sa, sb;
    read_state(a, sc->dim, &sa);
    read_state(b, sc->dim, &sb);
    assert_int_equal(sa.n, sb.n);
    double worst = 0.0, sum = 0.0, moved = 0.0;
    for (uint32_t i = 0; i < sa.n; ++i) {
        assert_int_equal(sa.id[i], sb.id[i]);
        double d2 = 0.0, v2 = 0.0;
        for (int k = 0; k < sc->dim; ++k) {
            double d = (double)sa.x[sc->dim * i + k] - (double)sb.x[sc->dim * i + k];
            if (k == 0 && period_x > 0.0) d -= period_x * floor(d / period_x + 0.5);
            d2 += d * d;
            v2 += (double)sa.v[sc->dim * i + k] * (double)sa.v[sc->dim * i + k];
        }
        const double d = sqrt(d2) / sc->dx;
        sum += d;
        worst = fmax(worst, d);
        moved = fmax(moved, sqrt(v2));
    }
    *mean = sum / sa.n;
    *max_speed = moved;
    free_state(&sa);
    free_state(&sb);
    return worst;
}

/* The box's distance in a and b, and from where it started, in spacings. */
static double body_difference(const sph_world *a, sph_body_id ia, const sph_world *b, sph_body_id ib,
                              const scene *sc, double *moved)
{
    float pa[3], pb[3];
    const float p0[3] = {0.55f, 0.1f, 0.1f};
    assert_int_equal(sph_body_get_transform(a, ia, pa, NULL), SPH_OK);
    assert_int_equal(sph_body_get_transform(b, ib, pb, NULL), SPH_OK);
    double d2 = 0.0, m2 = 0.0;
    for (int k = 0; k < sc->dim; ++k) {
        d2 += ((double)pa[k] - pb[k]) * ((double)pa[k] - pb[k]);
        m2 += ((double)pa[k] - p0[k]) * ((double)pa[k] - p0[k]);
    }
    *moved = sqrt(m2) / sc->dx;
    return sqrt(d2) / sc->dx;
}

static void check_pbf_parity(const scene *sc, pbf_scene kind)
{
    sph_body_id ia = 0, ib = 0;
    sph_world *a = make_pbf(sc, kind, SPH_BACKEND_SCALAR, 1, &ia);
    sph_world *b = make_pbf(sc, kind, SPH_BACKEND_SIMD, 1, &ib);
    const int body = kind == PBF_BOX;
    const char *what = body ? " with a box" : kind == PBF_PERIODIC ? " periodic in x" : "";
    const double period = kind == PBF_PERIODIC ? 0.8 : 0.0;
    double mean, speed, moved = 0.0;
    run_steps_dt(a, PBF_EARLY_FRAMES, 1.0f / 60.0f);
    run_steps_dt(b, PBF_EARLY_FRAMES, 1.0f / 60.0f);
    const double early = position_difference(a, b, sc, period, &mean, &speed);
    if (verbose())
        printf("  PBF %dD%s after %d frames: worst position difference %.2e spacings, mean %.2e\n", sc->dim,
               what, PBF_EARLY_FRAMES, early, mean);
    assert_true(early <= PBF_EARLY_TOL);
    if (kind == PBF_PERIODIC || pbf_early_only) { /* see above and test_pbf_parity_coarse */
        sph_world_destroy(a);
        sph_world_destroy(b);
        return;
    }
    double body_early = 0.0, body_late = 0.0;
    if (body) {
        run_steps_dt(a, PBF_BODY_FRAMES - PBF_EARLY_FRAMES, 1.0f / 60.0f);
        run_steps_dt(b, PBF_BODY_FRAMES - PBF_EARLY_FRAMES, 1.0f / 60.0f);
        body_early = body_difference(a, ia, b, ib, sc, &moved);
        if (verbose())
            printf("    the box after %d frames: moved %.2f spacings, differs by %.2e\n", PBF_BODY_FRAMES,
                   moved, body_early);
    }
    const int done = body ? PBF_BODY_FRAMES : PBF_EARLY_FRAMES;
    run_steps_dt(a, PBF_FRAMES - done, 1.0f / 60.0f);
    run_steps_dt(b, PBF_FRAMES - done, 1.0f / 60.0f);
    sph_stats st;
    sph_world_get_stats(b, &st);
    assert_true(st.density_iterations > 0);
    const double worst = position_difference(a, b, sc, period, &mean, &speed);
    if (verbose())
        printf("  PBF %dD%s after %d frames: worst position difference %.2e spacings, mean %.2e (largest "
               "speed %.2f m/s)\n",
               sc->dim, what, PBF_FRAMES, worst, mean, speed);
    if (body) {
        body_late = body_difference(a, ia, b, ib, sc, &moved);
        if (verbose())
            printf("    the box after %d frames: moved %.2f spacings, differs by %.2e\n", PBF_FRAMES, moved,
                   body_late);
        assert_true(moved > 1.0); /* the front pushed it */
    }
    assert_true(speed > 0.5); /* the dam broke */
    assert_true(body_early <= PBF_BODY_TOL);
    assert_true(mean <= (body ? PBF_BOX_MEAN_TOL : PBF_MEAN_TOL));
    assert_true(worst <= PBF_WORST_TOL);
    assert_true(body_late <= PBF_BODY_LATE_TOL);
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static uint64_t pbf_hash(const scene *sc, uint32_t workers, pbf_scene kind)
{
    const int body = kind == PBF_BOX;
    sph_body_id id = 0;
    sph_world *w = make_pbf(sc, kind, SPH_BACKEND_SIMD, workers, &id);
    run_steps_dt(w, PBF_FRAMES, 1.0f / 60.0f);
    uint64_t h = state_hash(w, sc->dim);
    if (body) {
        float p[3] = {0.0f, 0.0f, 0.0f};
        assert_int_equal(sph_body_get_transform(w, id, p, NULL), SPH_OK);
        h = hash_bytes(h, p, sizeof p);
    }
    sph_world_destroy(w);
    return h;
}

static void test_pbf_parity_2d(void **state)
{
    (void)state;
    check_pbf_parity(&scene_2d, PBF_DAM);
    check_pbf_parity(&scene_2d, PBF_BOX);
    check_pbf_parity(&scene_2d, PBF_PERIODIC);
}

static void test_pbf_parity_3d(void **state)
{
    (void)state;
    check_pbf_parity(&scene_3d, PBF_DAM);
    check_pbf_parity(&scene_3d, PBF_BOX);
    check_pbf_parity(&scene_3d, PBF_PERIODIC);
}

/* Chebyshev-accelerated iterations (def.pbf_chebyshev, Wang 2015, the
 * default): the weights are the same on both paths; with the box the
 * solve's reaction too, and thread counts stay bitwise. The weights amplify
 * the paths' rounding differences with rho: the dam after 5 frames
 * differed by 1.0e-5 (rho 0.01), 2.0e-5 (0.3), 1.0e-5 (0.6), 2.9e-5 (SSE2)
 * and 4.6e-5 (AVX2) at 0.8, 2.2e-3 and 3.0e-3 at 0.9; with rho 0.85,
 * Courant 2 and 5 iterations the periodic channel 1.6e-4 (SSE2) and the
 * dam with the box 14 spacings worst after 20 frames (a splash's chaos:
 * its mean 0.27). So this case runs at 0.8 (the default is 0.75) on
 * make_pbf's pinned Courant number and iterations, inside the bounds above. */
static void test_pbf_parity_chebyshev(void **state)
{
    (void)state;
    pbf_chebyshev_rho = 0.8f;
    check_pbf_parity(&scene_2d, PBF_DAM);
    check_pbf_parity(&scene_3d, PBF_BOX);
    assert_true(pbf_hash(&scene_2d, 2, PBF_BOX) == pbf_hash(&scene_2d, 1, PBF_BOX));
    pbf_chebyshev_rho = 0.0f;
}

/* The coarse projection (src/sph_pbf_coarse.c) is one serial function on
 * both paths, fed the densities each path's density pass computed: the 2D
 * dam at the default share (0.7), Courant 1 and 3 iterations as above,
 * after the early frames only (measured 6.4e-6 to 9.1e-6 spacings): the
 * CG's last iteration, where the residual first falls under its
 * tolerance, and a cell's being fluid are yes-or-no decisions that
 * rounding tips. After 20 frames the means were 0.04 spacings (2D) and
 * 0.97 (3D) against 0.25, and the 3D dam differed by 6e-6 to 0.16
 * spacings after 5 frames from one build to the next, so 3D is left to
 * the determinism check;
 * bitwise the same on 1 and 2 threads in 2D and 3D. */
static void test_pbf_parity_coarse(void **state)
{
    (void)state;
    pbf_coarse_share = 0.7f;
    pbf_early_only = 1;
    check_pbf_parity(&scene_2d, PBF_DAM);
    pbf_early_only = 0;
    assert_true(pbf_hash(&scene_2d, 2, PBF_DAM) == pbf_hash(&scene_2d, 1, PBF_DAM));
    assert_true(pbf_hash(&scene_3d, 2, PBF_DAM) == pbf_hash(&scene_3d, 1, PBF_DAM));
    pbf_coarse_share = 0.0f;
}

/* The PBF solve on 1 and 2 pool threads (the scenes have 2-3 chunks):
 * bitwise the same, the body's reaction included. */
static void test_pbf_deterministic_threads(void **state)
{
    (void)state;
    const scene *scenes[2] = {&scene_2d, &scene_3d};
    for (int k = 0; k < 2; ++k)
        for (int kind = PBF_DAM; kind <= PBF_PERIODIC; ++kind)
            assert_true(pbf_hash(scenes[k], 2, (pbf_scene)kind) == pbf_hash(scenes[k], 1, (pbf_scene)kind));
}

/* Crowded particles (check_crowded's lattice at half the spacing) under
 * PBF: the overflowed particles take the scalar per-particle functions of
 * the solve (in 3D all of them, in 2D about a third, next to particles
 * with lists); one step of 1/4000 s, densities and positions against the
 * scalar path. The lattice explodes (particles move 3.5 spacings in the
 * step's 3 iterations) and differences grow ~10x an iteration: measured
 * (SSE2, AVX2, none) 2D density 1.9e-5, positions 1.3e-4 spacings (2.1e-6
 * with 1 iteration); 3D bitwise equal. */
#define PBF_CROWDED_TOL 1e-2
static void check_pbf_crowded(int dim)
{
    const float dx = 0.04f;
    state st[2];
    float mean_nbrs = 0.0f;
    for (int b = 0; b < 2; ++b) {
        sph_world_def d = test_def_wcsph();
        d.dim = dim;
        d.particle_spacing = dx;
        d.particle_capacity = 4096;
        d.boundary_capacity = 8192;
        d.solver = SPH_SOLVER_PBF;
        d.pbf_iterations = 3;   /* the knobs the bound was measured at: the exploding */
        d.pbf_chebyshev = 0.0f; /* lattice grows differences ~10x an iteration */
        d.pbf_coarse = 0.0f;
        d.worker_count = 2;
        d.backend = b ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR;
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&d, &w), SPH_OK);
        const float tmin[3] = {0, 0, 0}, tmax[3] = {0.6f, 0.6f, 0.6f};
        assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.1f, SPH_BOX_CLOSED, NULL), SPH_OK);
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
        assert_int_equal(sph_world_add_particles(w, n, pos, NULL, NULL), SPH_OK);
        assert_int_equal(sph_world_step(w, 1.0f / 4000.0f), SPH_OK);
        sph_stats s;
        sph_world_get_stats(w, &s);
        if (b) mean_nbrs = s.mean_neighbors;
        read_state(w, dim, &st[b]);
        sph_world_destroy(w);
    }
    assert_int_equal(st[0].n, st[1].n);
    double worst_rho = 0.0, worst_x = 0.0;
    for (uint32_t i = 0; i < st[0].n; ++i) {
        worst_rho = fmax(worst_rho, fabs((double)st[0].rho[i] - (double)st[1].rho[i]) / (double)st[0].rho[i]);
        double d2 = 0.0;
        for (int k = 0; k < dim; ++k) {
            const double d = (double)st[0].x[dim * i + k] - (double)st[1].x[dim * i + k];
            d2 += d * d;
        }
        worst_x = fmax(worst_x, sqrt(d2) / dx);
    }
    if (verbose())
        printf("  PBF crowded %dD: %u particles, %.1f neighbours, density %.2e, positions %.2e spacings\n",
               dim, (unsigned)st[0].n, (double)mean_nbrs, worst_rho, worst_x);
    assert_true(mean_nbrs > (dim == 2 ? 32.0f : 150.0f)); /* past what the pools hold */
    assert_true(worst_rho <= PBF_RHO_REL_TOL);
    assert_true(worst_x <= PBF_CROWDED_TOL);
    for (int b = 0; b < 2; ++b) free_state(&st[b]);
}

static void test_pbf_crowded_falls_back_to_scalar(void **state)
{
    (void)state;
    check_pbf_crowded(2);
    check_pbf_crowded(3);
}

/* ---- SPH_SOLVER_DFSPH -------------------------------------------------- */

/* The SIMD backend's DFSPH passes (sph_simd_dfsph.c) against the scalar
 * ones (sph_dfsph.c) at the solver's defaults (tolerances, iteration cap,
 * substeps of 1/240 s at most, viscosity on): the dam break, with a free
 * box in the front's way (the solves' reaction on it is booked serially in
 * particle order on SIMD), and in a channel periodic in x, steps of 1/240
 * s. The fluid is compared after DFSPH_EARLY_STEPS (the column
 * collapsing, before any front meets a wall or the box): measured (AVX2,
 * SSE2) positions at most 1.8e-5 and 2.0e-5 spacings (2D), 2.7e-5 and
 * 3.3e-5 periodic, 1.3e-5 and 1.5e-5 (3D); velocities at most 2.1e-5,
 * 4.0e-5 periodic and 2.7e-5 (3D) of the largest speed, with the same
 * iteration counts on both paths. The box after DFSPH_BOX_STEPS (the front
 * pushed it 4.6 spacings in 2D, 1.9 in 3D): at most 6.2e-4 and 5.6e-5
 * spacings. Later the splash's chaos takes over (after 80 steps the 2D dam
 * differs by 2 spacings worst, the periodic fronts by 7 after they meet).
 * Broken on purpose in the SIMD passes only, each by 1 %: the density
 * rate's m gave after 20 steps 3.0e-3 to 1.3e-2 spacings and 2.3e-3 to
 * 4.2e-2 in velocity, alpha's denominator 8.8e-3 to 1.9e-2 and 2.7e-2 to
 * 6.8e-2, the body reaction 1.7e-2 (2D) and 6.2e-3 (3D) for the box: all
 * fail the bounds below, which leave 5x or more over the measured ones. */
#define DFSPH_EARLY_STEPS 20
#define DFSPH_POS_TOL 2e-4
#define DFSPH_VEL_TOL 2e-4
#define DFSPH_BOX_STEPS 60
#define DFSPH_BOX_TOL 4e-3
/* the determinism check's steps */
#define DFSPH_STEPS 60

static sph_world *make_dfsph(const scene *sc, pbf_scene kind, sph_backend backend, uint32_t workers,
                             sph_body_id *body_id)
{
    sph_world_def d = scene_def(sc, backend, SPH_KERNEL_WENDLAND_C2);
    d.solver = SPH_SOLVER_DFSPH; /* with the solver's defaults */
    d.worker_count = workers;
    return make_solver_scene(sc, d, kind, body_id);
}

/* The worst difference between a's and b's velocities, relative to a's
 * largest speed (*speed). */
static double velocity_difference(const sph_world *a, const sph_world *b, const scene *sc, double *speed)
{
    state sa, sb;
    read_state(a, sc->dim, &sa);
    read_state(b, sc->dim, &sb);
    assert_int_equal(sa.n, sb.n);
    double worst = 0.0, vmax = 0.0;
    for (uint32_t i = 0; i < sa.n; ++i) {
        assert_int_equal(sa.id[i], sb.id[i]);
        double d2 = 0.0, v2 = 0.0;
        for (int k = 0; k < sc->dim; ++k) {
            const double va = (double)sa.v[sc->dim * i + k], vb = (double)sb.v[sc->dim * i + k];
            d2 += (va - vb) * (va - vb);
            v2 += va * va;
        }
        worst = fmax(worst, sqrt(d2));
        vmax = fmax(vmax, sqrt(v2));
    }
    free_state(&sa);
    free_state(&sb);
    *speed = vmax;
    return vmax > 0.0 ? worst / vmax : worst;
}

/* Steps a and b `steps` steps of 1/240 s; their solve iterations (density
 * and divergence) are added to it[0] and it[1]. */
static void dfsph_steps(sph_world *a, sph_world *b, int steps, uint64_t it[2])
{
    for (int k = 0; k < steps; ++k) {
        sph_world *w[2] = {a, b};
        for (int j = 0; j < 2; ++j) {
            assert_int_equal(sph_world_step(w[j], 1.0f / 240.0f), SPH_OK);
            sph_stats st;
            sph_world_get_stats(w[j], &st);
            it[j] += st.density_iterations + st.divergence_iterations;
        }
    }
}

static void check_dfsph_parity(const scene *sc, pbf_scene kind)
{
    sph_body_id ia = 0, ib = 0;
    sph_world *a = make_dfsph(sc, kind, SPH_BACKEND_SCALAR, 1, &ia);
    sph_world *b = make_dfsph(sc, kind, SPH_BACKEND_SIMD, 1, &ib);
    assert_int_equal(sph_world_backend(b), SPH_BACKEND_SIMD);
    const char *what = kind == PBF_BOX ? " with a box" : kind == PBF_PERIODIC ? " periodic in x" : "";
    const double period = kind == PBF_PERIODIC ? 0.8 : 0.0;
    uint64_t it[2] = {0, 0};
    dfsph_steps(a, b, DFSPH_EARLY_STEPS, it);
    double mean, speed, vspeed;
    const double worst = position_difference(a, b, sc, period, &mean, &speed);
    const double vel = velocity_difference(a, b, sc, &vspeed);
    if (verbose())
        printf("  DFSPH %dD%s after %d steps: positions %.2e spacings worst (mean %.2e), velocities %.2e of "
               "%.2f m/s, iterations %llu and %llu\n",
               sc->dim, what, DFSPH_EARLY_STEPS, worst, mean, vel, vspeed, (unsigned long long)it[0],
               (unsigned long long)it[1]);
    assert_true(vspeed > 1.0); /* the dam is breaking */
    assert_true(it[1] > (uint64_t)(2 * DFSPH_EARLY_STEPS));
    assert_true(worst <= DFSPH_POS_TOL);
    assert_true(vel <= DFSPH_VEL_TOL);
    if (kind == PBF_BOX) {
        dfsph_steps(a, b, DFSPH_BOX_STEPS - DFSPH_EARLY_STEPS, it);
        double moved;
        const double body = body_difference(a, ia, b, ib, sc, &moved);
        if (verbose())
            printf("    the box after %d steps: moved %.2f spacings, differs by %.2e\n", DFSPH_BOX_STEPS,
                   moved, body);
        assert_true(moved > 1.0); /* the front pushed it */
        assert_true(body <= DFSPH_BOX_TOL);
    }
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static uint64_t dfsph_hash(const scene *sc, uint32_t workers, pbf_scene kind)
{
    sph_body_id id = 0;
    sph_world *w = make_dfsph(sc, kind, SPH_BACKEND_SIMD, workers, &id);
    run_steps(w, DFSPH_STEPS);
    uint64_t h = state_hash(w, sc->dim);
    if (kind == PBF_BOX) {
        float p[3] = {0.0f, 0.0f, 0.0f};
        assert_int_equal(sph_body_get_transform(w, id, p, NULL), SPH_OK);
        h = hash_bytes(h, p, sizeof p);
    }
    sph_world_destroy(w);
    return h;
}

static void test_dfsph_parity_2d(void **state)
{
    (void)state;
    check_dfsph_parity(&scene_2d, PBF_DAM);
    check_dfsph_parity(&scene_2d, PBF_BOX);
    check_dfsph_parity(&scene_2d, PBF_PERIODIC);
}

static void test_dfsph_parity_3d(void **state)
{
    (void)state;
    check_dfsph_parity(&scene_3d, PBF_DAM);
    check_dfsph_parity(&scene_3d, PBF_BOX);
}

/* Deep water (issue 26, item 7): the 0.5 m deep 2D tank at 1 cm spacing
 * (50 layers) for a 1/60 s frame, with an iteration cap of 20 so that its
 * solves stop at the cap and the step halves and retries (src/sph_step.c).
 * Both paths must take the same retries and substeps and end within
 * DEEP_POS_TOL spacings. Measured (AVX2): 4 retries and 23 substeps on
 * both, 147 and 148 density iterations (one solve stops at its tolerance
 * an iteration apart), positions 3.4e-3 spacings worst (mean 8.8e-4). The
 * water bursts from its first compression there, so the difference grows
 * fast after it: 0.12 spacings after the second frame with the same
 * counts, 0.30 after the sixth. */
#define DEEP_FRAMES 1
#define DEEP_POS_TOL 1e-2

static sph_world *make_deep_tank(const scene *sc, sph_backend backend)
{
    sph_world_def d = scene_def(sc, backend, SPH_KERNEL_WENDLAND_C2);
    d.solver = SPH_SOLVER_DFSPH;
    d.solver_max_iterations = 20;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float a[3] = {0, 0, 0}, b[3] = {0.2f, 0.7f, 0}, c[3] = {0.2f, 0.5f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, a, b, 0.03f, SPH_BOX_CLOSED, NULL), SPH_OK);
    assert_int_equal(sph_world_add_box(w, a, c, NULL, NULL), SPH_OK);
    return w;
}

static void test_dfsph_deep_water_parity(void **state)
{
    (void)state;
    static const scene deep = {2, 1200, 4000, 0.01f};
    sph_world *a = make_deep_tank(&deep, SPH_BACKEND_SCALAR), *b = make_deep_tank(&deep, SPH_BACKEND_SIMD);
    assert_int_equal(sph_world_backend(b), SPH_BACKEND_SIMD);
    uint32_t retries[2] = {0, 0}, substeps[2] = {0, 0};
    for (int f = 0; f < DEEP_FRAMES; ++f) {
        sph_world *w[2] = {a, b};
        for (int j = 0; j < 2; ++j) {
            assert_int_equal(sph_world_step(w[j], 1.0f / 60.0f), SPH_OK);
            sph_stats st;
            sph_world_get_stats(w[j], &st);
            retries[j] += st.solver_dt_retries;
            substeps[j] += st.substeps;
            if (verbose())
                printf("    frame %d %s: %u substeps, %u density + %u divergence iterations, %u retries\n", f,
                       j ? "simd" : "scalar", (unsigned)st.substeps, (unsigned)st.density_iterations,
                       (unsigned)st.divergence_iterations, (unsigned)st.solver_dt_retries);
        }
    }
    double mean, speed;
    const double worst = position_difference(a, b, &deep, 0.0, &mean, &speed);
    printf("  DFSPH deep tank, %d frames: %u and %u retries, %u and %u substeps, positions %.2e spacings "
           "worst (mean %.2e)\n",
           DEEP_FRAMES, (unsigned)retries[0], (unsigned)retries[1], (unsigned)substeps[0],
           (unsigned)substeps[1], worst, mean);
    assert_true(retries[0] > 0); /* the retry path ran */
    assert_int_equal(retries[0], retries[1]);
    assert_int_equal(substeps[0], substeps[1]);
    assert_true(worst <= DEEP_POS_TOL);
    sph_world_destroy(a);
    sph_world_destroy(b);
}

/* The DFSPH passes on 1 and 2 pool threads (2 and 3 chunks): bitwise the
 * same, the box's reaction included. */
static void test_dfsph_deterministic_threads(void **state)
{
    (void)state;
    const scene *scenes[2] = {&scene_2d, &scene_3d};
    for (int k = 0; k < 2; ++k)
        for (int kind = PBF_DAM; kind <= PBF_PERIODIC; ++kind)
            assert_true(dfsph_hash(scenes[k], 2, (pbf_scene)kind) ==
                        dfsph_hash(scenes[k], 1, (pbf_scene)kind));
}

/* A pile of particles at random in one cell (issue 26, item 4) at the
 * corner of a block at the rest spacing: both paths take the same first particles of
 * the pile's cell (sph_stats.neighbor_cap_hits, the same count on both),
 * the SIMD lists over the capped candidates where they fit, the scalar
 * pass where not, and densities and velocities match the scalar path. */
static void check_capped_pile(int dim)
{
    sph_world *w[2] = {NULL, NULL};
    state st[2];
    sph_stats s[2];
    const uint32_t pile = dim == 2 ? 600 : 400;
    for (int b = 0; b < 2; ++b) {
        sph_world_def d = test_def_wcsph();
        d.dim = dim;
        d.particle_capacity = 4096;
        d.boundary_capacity = 12000;
        d.backend = b ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR;
        assert_int_equal(sph_world_create(&d, &w[b]), SPH_OK);
        const float tmin[3] = {0, 0, 0}, tmax[3] = {0.4f, 0.4f, 0.4f};
        assert_int_equal(sph_world_add_boundary_box(w[b], tmin, tmax, 0.02f, SPH_BOX_CLOSED, NULL), SPH_OK);
        const float bmin[3] = {0, 0, 0}, bmax[3] = {0.2f, 0.2f, 0.2f};
        assert_int_equal(sph_world_add_box(w[b], bmin, bmax, NULL, NULL), SPH_OK);
        static float pos[3 * 4096];
        const float h = sph_world_smoothing_radius(w[b]), corner = 5.01f * h; /* cells are h wide from 0 */
        uint32_t seed = 5u;
        for (uint32_t i = 0; i < pile * (uint32_t)dim; ++i) {
            seed = seed * 1664525u + 1013904223u;
            pos[i] = corner + 0.98f * h * (float)(seed >> 8) / 16777216.0f;
        }
        assert_int_equal(sph_world_add_particles(w[b], pile, pos, NULL, NULL), SPH_OK);
        assert_int_equal(sph_world_step(w[b], 1.0f / 20000.0f), SPH_OK);
        read_state(w[b], dim, &st[b]);
        sph_world_get_stats(w[b], &s[b]);
    }
    assert_int_equal(st[0].n, st[1].n);
    double worst_rho = 0.0, worst_v = 0.0, vmax = 0.0;
    for (uint32_t i = 0; i < st[0].n; ++i) {
        worst_rho = fmax(worst_rho, fabs((double)st[0].rho[i] - (double)st[1].rho[i]) / (double)st[0].rho[i]);
        for (int k = 0; k < dim; ++k) {
            vmax = fmax(vmax, fabs((double)st[0].v[dim * i + k]));
            worst_v = fmax(worst_v, fabs((double)st[0].v[dim * i + k] - (double)st[1].v[dim * i + k]));
        }
    }
    if (verbose())
        printf(
            "  capped pile %dD: %u particles, %llu capped, %.1f neighbours, density %.2e, velocity %.2e of "
            "%.3f m/s\n",
            dim, (unsigned)st[0].n, (unsigned long long)s[1].neighbor_cap_hits, (double)s[1].mean_neighbors,
            worst_rho, worst_v / vmax, vmax);
    assert_true(s[0].neighbor_cap_hits > pile); /* the pile, and the block's corner next to its cell */
    assert_true(s[0].neighbor_cap_hits == s[1].neighbor_cap_hits);
    assert_true(s[0].mean_neighbors == s[1].mean_neighbors);
    assert_true(worst_rho <= RHO_REL_TOL);
    assert_true(worst_v <= VEL_REL_TOL * vmax);
    for (int b = 0; b < 2; ++b) {
        free_state(&st[b]);
        sph_world_destroy(w[b]);
    }
}

static void test_capped_pile_parity(void **state)
{
    (void)state;
    check_capped_pile(2);
    check_capped_pile(3);
}

/* ---- determinism -------------------------------------------------------- */

static uint64_t run_hash(const scene *sc, uint32_t workers, int host_jobs, int steps);

static void test_deterministic_same_scene_twice(void **state)
{
    (void)state;
    assert_true(run_hash(&scene_2d, 1, 0, 50) == run_hash(&scene_2d, 1, 0, 50));
    assert_true(run_hash(&scene_3d, 1, 0, 20) == run_hash(&scene_3d, 1, 0, 20));
}

static void test_deterministic_1_vs_2_threads(void **state)
{
    (void)state;
    const uint64_t one = run_hash(&scene_2d, 1, 0, 50);
    assert_true(run_hash(&scene_2d, 2, 0, 50) == one);
    assert_true(run_hash(&scene_2d, 3, 0, 50) == one);
    const uint64_t one3 = run_hash(&scene_3d, 1, 0, 20);
    assert_true(run_hash(&scene_3d, 2, 0, 20) == one3);
}

/* A host job system: runs every task at once, in ranges of min_range items
 * in reverse order (the library must not depend on order or grouping), and
 * counts the calls. It reports worker indices 0..workers-1. */
typedef struct fake_jobs {
    int enqueued, finished, ranges;
    uint32_t workers;
    uint32_t max_worker_seen;
    int pending;
} fake_jobs;

static void *fake_enqueue(sph_task_fn *task, uint32_t count, uint32_t min_range, void *task_ctx, void *user)
{
    fake_jobs *j = (fake_jobs *)user;
    j->enqueued++;
    assert_true(min_range >= 1);
    uint32_t k = 0;
    for (uint32_t end = count; end > 0; ++k) {
        const uint32_t start = end > min_range ? end - min_range : 0;
        const uint32_t worker = k % j->workers;
        if (worker > j->max_worker_seen) j->max_worker_seen = worker;
        task(start, end, worker, task_ctx);
        j->ranges++;
        end = start;
    }
    /* every other task pretends to be asynchronous and wants finish_task */
    if (j->enqueued % 2) {
        j->pending++;
        return j;
    }
    return NULL;
}

static void fake_finish(void *handle, void *user)
{
    fake_jobs *j = (fake_jobs *)user;
    assert_ptr_equal(handle, j);
    assert_true(j->pending > 0);
    j->pending--;
    j->finished++;
}

static fake_jobs *g_jobs; /* the fake of the current run_hash, if any */

static uint64_t run_hash(const scene *sc, uint32_t workers, int host_jobs, int steps)
{
    sph_world_def d = scene_def(sc, SPH_BACKEND_SIMD, SPH_KERNEL_WENDLAND_C2);
    d.worker_count = workers;
    if (host_jobs) {
        d.enqueue_task = fake_enqueue;
        d.finish_task = fake_finish;
        d.user_task_context = g_jobs;
    }
    sph_world *w = make_scene(&d);
    run_steps(w, steps);
    const uint64_t h = state_hash(w, sc->dim);
    sph_world_destroy(w);
    return h;
}

static void test_host_task_hooks(void **state)
{
    (void)state;
    fake_jobs jobs;
    memset(&jobs, 0, sizeof jobs);
    jobs.workers = 4;
    g_jobs = &jobs;
    const uint64_t with_hooks = run_hash(&scene_2d, 4, 1, 30);
    g_jobs = NULL;
    assert_true(jobs.enqueued > 30 * 4); /* density, pressure, viscosity, integrate per substep */
    assert_int_equal(jobs.pending, 0);
    assert_int_equal(jobs.finished, (jobs.enqueued + 1) / 2);
    assert_true(jobs.ranges >= jobs.enqueued);
    assert_true(jobs.max_worker_seen >= 1 && jobs.max_worker_seen < jobs.workers);
    assert_true(with_hooks == run_hash(&scene_2d, 1, 0, 30));
}

/* ---- def validation ---------------------------------------------------- */

static void test_task_fields_validated(void **state)
{
    (void)state;
    test_log log;
    sph_world *w = NULL;
    sph_world_def d = test_def(2, &log);
    assert_int_equal(d.worker_count, 1);
    assert_null(d.enqueue_task);
    assert_null(d.finish_task);
    assert_null(d.user_task_context);
    d.worker_count = 0;
    assert_int_equal(sph_world_create(&d, &w), SPH_ERR_INVALID_PARAMETER);
    assert_null(w);
    assert_non_null(strstr(log.last, "worker_count"));
    d = test_def(2, &log);
    d.worker_count = 65;
    assert_int_equal(sph_world_create(&d, &w), SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(log.count, 1);
    d = test_def(2, &log);
    d.enqueue_task = fake_enqueue; /* finish_task missing */
    assert_int_equal(sph_world_create(&d, &w), SPH_ERR_INVALID_PARAMETER);
    assert_non_null(strstr(log.last, "finish_task"));
    d = test_def(2, &log);
    d.finish_task = fake_finish;
    assert_int_equal(sph_world_create(&d, &w), SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(log.count, 1);
    /* 64 workers is the documented maximum */
    d = test_def(2, &log);
    d.backend = SPH_BACKEND_SIMD;
    d.worker_count = 64;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    sph_world_destroy(w);
}

/* The memory figure covers every allocation of create. */
static void test_memory_bytes_counted(void **state)
{
    (void)state;
    test_alloc counter;
    memset(&counter, 0, sizeof counter);
    counter.fail_after = -1;
    sph_world_def d = scene_def(&scene_2d, SPH_BACKEND_SIMD, SPH_KERNEL_WENDLAND_C2);
    d.allocator.alloc = test_alloc_fn;
    d.allocator.free = test_free_fn;
    d.allocator.user = &counter;
    sph_world *w = make_scene(&d);
    const size_t bytes = sph_world_memory_bytes(w);
    assert_true(bytes > (size_t)scene_2d.cap * 100);
    run_steps(w, 2);
    assert_int_equal(sph_world_memory_bytes(w), bytes); /* the step allocates nothing */
    sph_world_destroy(w);
    assert_int_equal(counter.live, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_density_parity_2d),
        cmocka_unit_test(test_density_parity_3d),
        cmocka_unit_test(test_position_parity_2d),
        cmocka_unit_test(test_position_parity_3d),
        cmocka_unit_test(test_velocity_parity),
        cmocka_unit_test(test_velocity_parity_wall_friction),
        cmocka_unit_test(test_effects_parity),
        cmocka_unit_test(test_surface_accel_parity_2d),
        cmocka_unit_test(test_surface_accel_parity_3d),
        cmocka_unit_test(test_surface_position_parity),
        cmocka_unit_test(test_surface_deterministic_threads),
        cmocka_unit_test(test_crowded_falls_back_to_scalar),
        cmocka_unit_test(test_pbf_parity_2d),
        cmocka_unit_test(test_pbf_parity_3d),
        cmocka_unit_test(test_pbf_parity_chebyshev),
        cmocka_unit_test(test_pbf_parity_coarse),
        cmocka_unit_test(test_pbf_deterministic_threads),
        cmocka_unit_test(test_pbf_crowded_falls_back_to_scalar),
        cmocka_unit_test(test_dfsph_crowded_falls_back_to_scalar),
        cmocka_unit_test(test_dfsph_parity_2d),
        cmocka_unit_test(test_dfsph_parity_3d),
        cmocka_unit_test(test_dfsph_deep_water_parity),
        cmocka_unit_test(test_dfsph_deterministic_threads),
        cmocka_unit_test(test_capped_pile_parity),
        cmocka_unit_test(test_deterministic_same_scene_twice),
        cmocka_unit_test(test_deterministic_1_vs_2_threads),
        cmocka_unit_test(test_host_task_hooks),
        cmocka_unit_test(test_task_fields_validated),
        cmocka_unit_test(test_memory_bytes_counted),
    };
    /* SPH_TEST_FILTER / SPH_TEST_SKIP: run only, or leave out, the tests
     * whose names match (.ci/run: under qemu-aarch64 the longest PBF cases
     * are left out, the NEON path of the PBF solve runs in the 2D case) */
    const char *filter = getenv("SPH_TEST_FILTER");
    if (filter && *filter) cmocka_set_test_filter(filter);
    const char *skip = getenv("SPH_TEST_SKIP");
    if (skip && *skip) cmocka_set_skip_filter(skip);
    return cmocka_run_group_tests_name("simd", tests, NULL, NULL);
}
