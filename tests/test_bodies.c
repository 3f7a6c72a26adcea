/* SPDX-License-Identifier: MIT */
/* Rigid bodies coupled two ways with the fluid (issue: bodies): buoyancy
 * (Archimedes) in 2D and 3D, momentum of fluid plus body, torque from an
 * off-centre jet, no leaking through moving bodies or thin static walls,
 * backend parity (SIMD here; OpenCL in tests/test_opencl.c), and bad input. The host's rigid-body engine is played by
 * a few lines of symplectic Euler here, as a game engine would do it. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* SIMD unless SPH_TEST_BACKEND=scalar or opencl: these scenes run for
 * seconds of simulated time, and test_parity_scalar_simd ties SIMD and
 * scalar together (tests/test_opencl.c does OpenCL and scalar). make test
 * runs the DFSPH cases on OpenCL too (SPH_TEST_BACKEND=opencl
 * SPH_TEST_FILTER=test_dfsph*): buoyancy, the heavy box and momentum. */
static sph_backend test_backend(void)
{
    const char *b = getenv("SPH_TEST_BACKEND");
    if (b && !strcmp(b, "opencl")) return SPH_BACKEND_OPENCL;
    return b && b[0] == 's' && b[1] == 'c' ? SPH_BACKEND_SCALAR : SPH_BACKEND_SIMD;
}

/* The host's body: mass, moment of inertia, pose and velocity. */
typedef struct host_body {
    sph_body_id id;
    float mass, inertia;
    float x[3], q[4];
    float v[3], w[3];
    int lock_rotation, pinned;
    float floor_y; /* lowest origin height allowed: the floor's contact */
} host_body;

/* One frame of the coupled loop: pose and velocity in, step the fluid, then
 * integrate the body with the fluid's force (and gravity). */
static void coupled_step(sph_world *w, host_body *b, int dim, const float g[3], float dt)
{
    assert_int_equal(sph_body_set_transform(w, b->id, b->x, b->q), SPH_OK);
    assert_int_equal(sph_body_set_velocity(w, b->id, b->v, b->w), SPH_OK);
    assert_int_equal(sph_world_step(w, dt), SPH_OK);
    float f[3], t[3];
    assert_int_equal(sph_body_get_force(w, b->id, f, t), SPH_OK);
    if (b->pinned) {
        b->w[0] += t[0] / b->inertia * dt;
        b->q[0] += b->w[0] * dt;
        return;
    }
    for (int k = 0; k < dim; ++k) {
        b->v[k] += (f[k] / b->mass + g[k]) * dt;
        b->x[k] += b->v[k] * dt;
    }
    if (b->x[1] < b->floor_y) { /* the host's contact with the floor */
        b->x[1] = b->floor_y;
        if (b->v[1] < 0.0f) b->v[1] = 0.0f;
    }
    if (dim == 2 && !b->lock_rotation) {
        b->w[0] += t[0] / b->inertia * dt;
        b->q[0] += b->w[0] * dt;
    }
}

typedef struct tank {
    sph_world *w;
    sph_world_def def;
    float width, depth;
} tank;

static void make_tank(tank *t, sph_solver solver, int dim, float dx, float width, float depth, float height)
{
    t->def = test_def_wcsph();
    t->def.solver = solver;
    t->def.dim = dim;
    t->def.particle_spacing = dx;
    t->def.particle_capacity = 20000;
    t->def.boundary_capacity = 40000;
    t->def.viscosity = 5.0f; /* settles in a few seconds */
    t->def.backend = test_backend();
    t->width = width;
    t->depth = depth;
    assert_int_equal(sph_world_create(&t->def, &t->w), SPH_OK);
    const float lo[3] = {0, 0, 0}, hi[3] = {width, height, width};
    assert_int_equal(sph_world_add_boundary_box(t->w, lo, hi, 0.05f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
    const float flo[3] = {0, 0, 0}, fhi[3] = {width, depth, width};
    assert_int_equal(sph_world_add_box(t->w, flo, fhi, NULL, NULL), SPH_OK);
}

/* Mean height of the free surface: the top particle of each column more than
 * `keep_out` from x = cx, plus half a spacing. */
static float surface_height(sph_world *w, int dim, float dx, float cx, float keep_out)
{
    static float x[3 * 20000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 20000;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    enum { COLS = 512 };
    float top[COLS];
    for (int c = 0; c < COLS; ++c) top[c] = -1e9f;
    for (uint32_t i = 0; i < n; ++i) {
        const float *p = x + (size_t)dim * i;
        if (fabsf(p[0] - cx) < keep_out) continue;
        int c = (int)floorf(p[0] / dx);
        if (c < 0 || c >= COLS) continue;
        if (p[1] > top[c]) top[c] = p[1];
    }
    double sum = 0.0;
    int cols = 0;
    for (int c = 0; c < COLS; ++c)
        if (top[c] > -1e8f) {
            sum += top[c];
            ++cols;
        }
    assert_true(cols > 0);
    return (float)(sum / cols) + 0.5f * dx;
}

/* Removes the fluid inside [lo, hi] (where a body is put). */
static void clear_region(sph_world *w, const float lo[3], const float hi[3])
{
    static sph_particle_id ids[20000];
    uint32_t n = 0;
    assert_int_equal(sph_world_query_aabb(w, lo, hi, ids, 20000, &n), SPH_OK);
    assert_int_equal(sph_world_remove_particles(w, n, ids), SPH_OK);
}

/* A 2D box of density ratio `ratio` rho0 dropped into a settled tank; returns
 * the submerged fraction of its height after `seconds` (and, if asked, the
 * one with the box's height averaged over the last second). */
static float box_2d(sph_solver solver, float ratio, float seconds, float *out_bottom, float *out_mean_sub)
{
    tank t;
    const float dx = 0.02f;
    make_tank(&t, solver, 2, dx, 1.0f, 0.5f, 1.2f);
    const float hx = 0.15f, hy = 0.1f, cx = 0.5f;
    /* float the box at its expected depth, fluid cleared from under it */
    const float surf0 = 0.5f;
    host_body b;
    memset(&b, 0, sizeof b);
    b.x[0] = cx;
    b.x[1] = surf0 + hy - 2.0f * hy * (ratio < 1.0f ? ratio : 1.0f);
    b.q[3] = 1.0f;
    b.mass = ratio * t.def.rest_density * (2 * hx) * (2 * hy);
    b.inertia = b.mass * ((2 * hx) * (2 * hx) + (2 * hy) * (2 * hy)) / 12.0f;
    b.lock_rotation = 1; /* a box this wide floats flat; rotation is tested by the torque case */
    b.floor_y = hy;
    const float lo[3] = {cx - hx - 0.5f * dx, b.x[1] - hy - 0.5f * dx, -1},
                hi[3] = {cx + hx + 0.5f * dx, 2, 1};
    clear_region(t.w, lo, hi);
    sph_body_def bd = sph_body_def_default();
    bd.shape = SPH_SHAPE_BOX;
    bd.half_extents[0] = hx;
    bd.half_extents[1] = hy;
    memcpy(bd.position, b.x, sizeof b.x);
    bd.mass = b.mass; /* the library moves it within a step too (no rotation: inertia 0) */
    assert_int_equal(sph_world_add_body(t.w, &bd, &b.id), SPH_OK);
    const int frames = (int)(seconds * 60.0f);
    double y_sum = 0.0;
    int y_count = 0;
    for (int f = 0; f < frames; ++f) {
        coupled_step(t.w, &b, 2, t.def.gravity, 1.0f / 60.0f);
        if (f >= frames - 60) {
            y_sum += b.x[1];
            ++y_count;
        }
    }
    const float surface = surface_height(t.w, 2, dx, cx, hx + 3 * dx);
    const float bottom = b.x[1] - hy;
    if (out_bottom) *out_bottom = bottom;
    const float sub = (surface - bottom) / (2 * hy);
    const float mean_sub = (surface - ((float)(y_sum / y_count) - hy)) / (2 * hy);
    if (out_mean_sub) *out_mean_sub = mean_sub;
    printf("%s 2D box %.1f rho0: origin y %.4f, surface %.4f, submerged %.3f of its height (v %.3g; %.3f "
           "with the last second's mean height)\n",
           solver == SPH_SOLVER_DFSPH ? "DFSPH"
           : solver == SPH_SOLVER_PBF ? "PBF"
                                      : "WCSPH",
           (double)ratio, (double)b.x[1], (double)surface, (double)sub, (double)b.v[1], (double)mean_sub);
    sph_world_destroy(t.w);
    return sub;
}

static void test_buoyancy_2d_floats_half_submerged(void **state)
{
    (void)state;
    const float sub = box_2d(SPH_SOLVER_WCSPH, 0.5f, 4.0f, NULL, NULL);
    assert_true(fabsf(sub - 0.5f) < 0.05f); /* within 10 % of 0.5 */
}

static void test_buoyancy_2d_heavy_box_sinks(void **state)
{
    (void)state;
    float bottom = 0.0f;
    const float sub = box_2d(SPH_SOLVER_WCSPH, 2.0f, 2.0f, &bottom, NULL);
    assert_true(sub > 1.0f); /* below the surface */
    /* on the floor, on at most the one-particle film of fluid that the
     * host's contact (bottom = floor) leaves no way out for */
    assert_true(bottom < 1.5f * 0.02f);
}

/* 3D: a cube of density 0.5 rho0 floats half submerged (core API only). */
static void test_buoyancy_3d_floats_half_submerged(void **state)
{
    (void)state;
    tank t;
    const float dx = 0.04f, he = 0.12f, c = 0.3f, ratio = 0.5f;
    make_tank(&t, SPH_SOLVER_WCSPH, 3, dx, 0.6f, 0.36f, 0.9f);
    host_body b;
    memset(&b, 0, sizeof b);
    b.x[0] = b.x[2] = c;
    b.x[1] = 0.36f + he - 2.0f * he * ratio;
    b.q[3] = 1.0f;
    b.mass = ratio * t.def.rest_density * 8.0f * he * he * he;
    b.floor_y = he;
    const float lo[3] = {c - he - 0.5f * dx, b.x[1] - he - 0.5f * dx, c - he - 0.5f * dx},
                hi[3] = {c + he + 0.5f * dx, 2, c + he + 0.5f * dx};
    clear_region(t.w, lo, hi);
    sph_body_def bd = sph_body_def_default();
    for (int k = 0; k < 3; ++k) bd.half_extents[k] = he;
    memcpy(bd.position, b.x, sizeof b.x);
    bd.mass = b.mass;
    assert_int_equal(sph_world_add_body(t.w, &bd, &b.id), SPH_OK);
    for (int f = 0; f < 150; ++f) coupled_step(t.w, &b, 3, t.def.gravity, 1.0f / 60.0f);
    const float surface = surface_height(t.w, 3, dx, c, he + 3 * dx);
    const float sub = (surface - (b.x[1] - he)) / (2 * he);
    printf("3D cube 0.5 rho0: surface %.4f, submerged %.3f of its height\n", (double)surface, (double)sub);
    assert_true(fabsf(sub - 0.5f) < 0.05f);
    sph_world_destroy(t.w);
}

/* Sum of m v over the fluid. */
static void fluid_momentum(sph_world *w, int dim, double out[3])
{
    static float v[3 * 20000];
    sph_query q = {0};
    q.velocities = v;
    q.capacity = 20000;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    const double m = sph_world_particle_mass(w);
    out[0] = out[1] = out[2] = 0.0;
    for (uint32_t i = 0; i < n; ++i)
        for (int k = 0; k < dim; ++k) out[k] += m * v[(size_t)dim * i + k];
}

/* A 2D world without gravity or walls (the def is written to *def). */
static sph_world *free_space(sph_world_def *def, sph_solver solver)
{
    *def = test_def_wcsph();
    def->solver = solver;
    def->particle_spacing = 0.02f;
    def->gravity[1] = 0.0f;
    def->particle_capacity = 4000;
    def->backend = test_backend();
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(def, &w), SPH_OK);
    return w;
}

/* No gravity, no walls: a disc pushed into a block of still fluid. What the
 * body loses the fluid gains: the worst |dP| / P0 over the frames is below
 * `tol`. */
static void momentum_body_through_still_fluid(sph_solver solver, double tol)
{
    sph_world_def def;
    sph_world *w = free_space(&def, solver);
    const float lo[3] = {0, 0, 0}, hi[3] = {0.6f, 0.4f, 0};
    assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
    host_body b;
    memset(&b, 0, sizeof b);
    const float r = 0.06f;
    b.x[0] = -0.08f;
    b.x[1] = 0.2f;
    b.q[3] = 1.0f;
    b.v[0] = 1.0f;
    b.mass = def.rest_density * 3.14159265f * r * r;
    b.floor_y = -1e9f;
    b.lock_rotation = 1;
    sph_body_def bd = sph_body_def_default();
    bd.shape = SPH_SHAPE_CIRCLE;
    bd.radius = r;
    memcpy(bd.position, b.x, sizeof b.x);
    bd.mass = b.mass;
    assert_int_equal(sph_world_add_body(w, &bd, &b.id), SPH_OK);
    const double p0 = b.mass * b.v[0];
    double worst = 0.0, pf[3];
    for (int f = 0; f < 30; ++f) {
        coupled_step(w, &b, 2, def.gravity, 1.0f / 60.0f);
        fluid_momentum(w, 2, pf);
        const double ex = pf[0] + b.mass * b.v[0] - p0, ey = pf[1] + b.mass * b.v[1];
        const double e = sqrt(ex * ex + ey * ey) / p0;
        if (e > worst) worst = e;
    }
    printf("%s momentum: body %.3f -> %.3f m/s, fluid px %.4f, worst |dP|/P0 %.2e\n",
           solver == SPH_SOLVER_DFSPH ? "DFSPH"
           : solver == SPH_SOLVER_PBF ? "PBF"
                                      : "WCSPH",
           1.0, (double)b.v[0], pf[0], worst);
    assert_true(b.v[0] < 0.9f); /* the fluid did push back */
    assert_true(worst < tol);
    sph_world_destroy(w);
}

static void test_momentum_body_through_still_fluid(void **state)
{
    (void)state;
    momentum_body_through_still_fluid(SPH_SOLVER_WCSPH, 0.02);
}

/* A jet hitting the upper half of a box pinned at its centre turns it
 * clockwise (negative torque in 2D). */
static void test_torque_off_centre_jet(void **state)
{
    (void)state;
    sph_world_def def;
    sph_world *w = free_space(&def, SPH_SOLVER_WCSPH);
    host_body b;
    memset(&b, 0, sizeof b);
    b.x[0] = 0.4f;
    b.x[1] = 0.3f;
    b.pinned = 1;
    b.inertia = 5.0f;
    sph_body_def bd = sph_body_def_default();
    bd.half_extents[0] = 0.05f;
    bd.half_extents[1] = 0.15f;
    memcpy(bd.position, b.x, sizeof b.x);
    assert_int_equal(sph_world_add_body(w, &bd, &b.id), SPH_OK);
    const float lo[3] = {0.0f, 0.32f, 0}, hi[3] = {0.3f, 0.44f, 0}, vel[3] = {2.0f, 0, 0};
    assert_int_equal(sph_world_add_box(w, lo, hi, vel, NULL), SPH_OK);
    double torque_sum = 0.0;
    for (int f = 0; f < 20; ++f) {
        coupled_step(w, &b, 2, def.gravity, 1.0f / 60.0f);
        float t[3];
        assert_int_equal(sph_body_get_force(w, b.id, NULL, t), SPH_OK);
        torque_sum += t[0];
    }
    printf("jet: summed torque %.3f N m, angle %.4f rad, omega %.4f rad/s\n", torque_sum, (double)b.q[0],
           (double)b.w[0]);
    assert_true(torque_sum < 0.0);
    assert_true(b.q[0] < 0.0f && b.w[0] < 0.0f);
    sph_world_destroy(w);
}

/* A box driven through a tank at 4 m/s: no particle ever inside it. */
static void test_no_leak_fast_body(void **state)
{
    (void)state;
    tank t;
    const float dx = 0.02f, hx = 0.06f, hy = 0.06f;
    make_tank(&t, SPH_SOLVER_WCSPH, 2, dx, 1.2f, 0.4f, 1.0f);
    const float lo[3] = {0.0f, 0.1f, -1}, hi[3] = {0.2f, 0.3f, 1};
    clear_region(t.w, lo, hi);
    sph_body_def bd = sph_body_def_default();
    bd.half_extents[0] = hx;
    bd.half_extents[1] = hy;
    bd.position[0] = 0.1f;
    bd.position[1] = 0.2f;
    bd.linear_velocity[0] = 4.0f; /* kinematic: mass 0 */
    sph_body_id id = 0;
    assert_int_equal(sph_world_add_body(t.w, &bd, &id), SPH_OK);
    static float x[2 * 20000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 20000;
    int inside = 0;
    for (int f = 0; f < 15; ++f) { /* 0.25 s: 1 m */
        assert_int_equal(sph_world_step(t.w, 1.0f / 60.0f), SPH_OK);
        float pos[3];
        assert_int_equal(sph_body_get_transform(t.w, id, pos, NULL), SPH_OK);
        uint32_t n = 0;
        assert_int_equal(sph_world_query(t.w, &q, &n), SPH_OK);
        for (uint32_t i = 0; i < n; ++i)
            if (fabsf(x[2 * i] - pos[0]) < hx - 0.25f * dx && fabsf(x[2 * i + 1] - pos[1]) < hy - 0.25f * dx)
                ++inside;
    }
    sph_stats s;
    assert_int_equal(sph_world_get_stats(t.w, &s), SPH_OK);
    printf("fast body: %d particle-frames inside, substeps %u\n", inside, (unsigned)s.substeps);
    assert_int_equal(inside, 0);
    sph_world_destroy(t.w);
}

/* A dam break against a thin static wall made from a 2D chain (an edge of a
 * game level): nothing gets through. */
static void test_no_leak_thin_static_wall(void **state)
{
    (void)state;
    tank t;
    const float dx = 0.02f;
    t.def = test_def_wcsph();
    t.def.particle_spacing = dx;
    t.def.particle_capacity = 4000;
    t.def.backend = test_backend();
    assert_int_equal(sph_world_create(&t.def, &t.w), SPH_OK);
    const float lo[3] = {0, 0, 0}, hi[3] = {1.0f, 1.0f, 0};
    assert_int_equal(sph_world_add_boundary_box(t.w, lo, hi, 0.05f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
    const float flo[3] = {0, 0, 0}, fhi[3] = {0.3f, 0.6f, 0};
    assert_int_equal(sph_world_add_box(t.w, flo, fhi, NULL, NULL), SPH_OK);
    const float seg[4] = {0.5f, -0.05f, 0.5f, 4.0f}; /* taller than any splash */
    sph_body_def bd = sph_body_def_default();
    bd.shape = SPH_SHAPE_CHAIN;
    bd.points = seg;
    bd.point_count = 2;
    assert_int_equal(sph_world_add_body(t.w, &bd, NULL), SPH_OK);
    static float x[2 * 4000];
    sph_query q = {0};
    q.positions = x;
    q.capacity = 4000;
    int through = 0;
    float vmax = 0.0f;
    for (int f = 0; f < 60; ++f) {
        assert_int_equal(sph_world_step(t.w, 1.0f / 60.0f), SPH_OK);
        sph_stats s;
        assert_int_equal(sph_world_get_stats(t.w, &s), SPH_OK);
        if (s.max_speed > vmax) vmax = s.max_speed;
        uint32_t n = 0;
        assert_int_equal(sph_world_query(t.w, &q, &n), SPH_OK);
        for (uint32_t i = 0; i < n; ++i)
            if (x[2 * i] > 0.5f) ++through;
    }
    printf("thin wall: %d particle-frames past it, fastest %.2f m/s\n", through, (double)vmax);
    assert_true(vmax > 2.0f); /* it was hit hard */
    assert_int_equal(through, 0);
    sph_world_destroy(t.w);
}

/* SIMD and scalar agree with a moving body in the scene. */
static void parity_scalar_simd(sph_solver solver)
{
    static float xs[2][2 * 4000];
    float fs[2][3];
    uint32_t counts[2] = {0, 0};
    for (int run = 0; run < 2; ++run) {
        sph_world_def def = test_def_wcsph();
        def.particle_spacing = 0.02f;
        def.particle_capacity = 4000;
        def.backend = run ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR;
        def.solver = solver;
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&def, &w), SPH_OK);
        const float lo[3] = {0, 0, 0}, hi[3] = {0.6f, 0.6f, 0};
        assert_int_equal(sph_world_add_boundary_box(w, lo, hi, 0.05f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
        const float flo[3] = {0, 0, 0}, fhi[3] = {0.6f, 0.3f, 0};
        assert_int_equal(sph_world_add_box(w, flo, fhi, NULL, NULL), SPH_OK);
        sph_body_def bd = sph_body_def_default();
        bd.shape = SPH_SHAPE_CIRCLE;
        bd.radius = 0.06f;
        bd.position[0] = 0.3f;
        bd.position[1] = 0.45f;
        bd.linear_velocity[1] = -1.0f;
        sph_body_id id = 0;
        assert_int_equal(sph_world_add_body(w, &bd, &id), SPH_OK);
        for (int f = 0; f < 6; ++f) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        sph_query q = {0};
        q.positions = xs[run];
        q.capacity = 4000;
        assert_int_equal(sph_world_query(w, &q, &counts[run]), SPH_OK);
        assert_int_equal(sph_body_get_force(w, id, fs[run], NULL), SPH_OK);
        sph_world_destroy(w);
    }
    assert_int_equal(counts[0], counts[1]);
    float worst = 0.0f;
    for (uint32_t i = 0; i < 2 * counts[0]; ++i) worst = fmaxf(worst, fabsf(xs[0][i] - xs[1][i]));
    const float df = hypotf(fs[0][0] - fs[1][0], fs[0][1] - fs[1][1]) / hypotf(fs[0][0], fs[0][1]);
    printf("%s parity: worst position difference %.2e m, body force difference %.2e relative\n",
           solver == SPH_SOLVER_DFSPH ? "DFSPH" : "WCSPH", (double)worst, (double)df);
    assert_true(worst < 1e-3f); /* 0.05 spacings after 0.1 s with a body ploughing in */
    assert_true(df < 0.02f);
}

static void test_parity_scalar_simd(void **state)
{
    (void)state;
    parity_scalar_simd(SPH_SOLVER_WCSPH);
}

/* ---- the same under SPH_SOLVER_DFSPH (issue #11): the solves' pressure
 * impulses on body samples come back to the body (sph_dfsph.c) ---------- */

/* Same scene and tolerance as the WCSPH case: 0.5 rho0 floats with half its
 * height under the surface, to within 10 %. The box's height is averaged
 * over the last second: under DFSPH the force the host reads jitters from
 * frame to frame more than under WCSPH (measured: the box's height within
 * +-3 mm, 1.5 % of its height, over the last 3 s, but the host's speed up
 * to 0.23 m/s in single frames), so one frame's height is a noisier
 * sample of where it floats. */
static void test_dfsph_buoyancy_2d_floats_half_submerged(void **state)
{
    (void)state;
    float mean_sub = 0.0f;
    const float sub = box_2d(SPH_SOLVER_DFSPH, 0.5f, 4.0f, NULL, &mean_sub);
    assert_true(fabsf(mean_sub - 0.5f) < 0.05f);
    assert_true(fabsf(sub - 0.5f) < 0.1f); /* and the last frame alone within 20 % */
}

static void test_dfsph_heavy_box_sinks(void **state)
{
    (void)state;
    float bottom = 0.0f;
    const float sub = box_2d(SPH_SOLVER_DFSPH, 2.0f, 2.0f, &bottom, NULL);
    assert_true(sub > 1.0f && sub < 6.0f); /* below the surface, and bounded: the tank is 0.5 m deep */
    assert_true(bottom < 1.5f * 0.02f);    /* on the floor, as under WCSPH */
}

static void test_dfsph_momentum_body_through_still_fluid(void **state)
{
    (void)state;
    momentum_body_through_still_fluid(SPH_SOLVER_DFSPH, 1e-4); /* measured 1.7e-7 */
}

/* SIMD runs the scalar DFSPH passes on its own sort, density and viscosity. */
static void test_dfsph_parity_scalar_simd(void **state)
{
    (void)state;
    parity_scalar_simd(SPH_SOLVER_DFSPH);
}

static void test_bad_input(void **state)
{
    (void)state;
    test_log lg;
    memset(&lg, 0, sizeof lg);
    sph_world_def def = test_def_wcsph();
    def.body_capacity = 2;
    def.body_sample_capacity = 500;
    def.logger.fn = test_log_fn;
    def.logger.user = &lg;
    def.logger.min_level = SPH_LOG_ERROR;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    sph_body_def bd = sph_body_def_default();
    sph_body_id a = 0, b = 0, c = 0;
    sph_body_def raw;
    memset(&raw, 0, sizeof raw);
    assert_int_equal(sph_world_add_body(w, &raw, &a), SPH_ERR_INVALID_DEF);
    assert_int_equal(sph_world_add_body(w, NULL, &a), SPH_ERR_NULL_ARGUMENT);
    bd.half_extents[1] = 0.0f;
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_ERR_INVALID_PARAMETER);
    bd = sph_body_def_default();
    const float line[6] = {0, 0, 0.1f, 0.1f, 0.2f, 0.2f}; /* collinear: zero area */
    bd.shape = SPH_SHAPE_POLYGON;
    bd.points = line;
    bd.point_count = 3;
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_ERR_INVALID_PARAMETER);
    const float nan_tri[6] = {0, 0, 0.1f, 0, NAN, 0.1f};
    bd.points = nan_tri;
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_ERR_NONFINITE_INPUT);
    const float concave[8] = {0, 0, 0.2f, 0, 0.05f, 0.05f, 0, 0.2f};
    bd.points = concave;
    bd.point_count = 4;
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_ERR_INVALID_PARAMETER);
    bd = sph_body_def_default();
    bd.half_extents[0] = bd.half_extents[1] = 1.0f; /* ~ 1100 samples: over 500 */
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_ERR_CAPACITY_EXCEEDED);
    /* the message says what was asked (the whole shape, not the 500 that fit), the capacity, the use */
    uint32_t need = 0;
    assert_int_equal(sph_world_sample_shape(w, &bd, NULL, 0, &need), SPH_OK);
    assert_true(need > 1000);
    char want[160];
    snprintf(want, sizeof want,
             "shape needs %u body samples; capacity 500 (def.body_sample_capacity), 0 in use",
             (unsigned)need);
    if (!strstr(lg.last, want)) fail_msg("log \"%s\" lacks \"%s\"", lg.last, want);
    bd.half_extents[0] = bd.half_extents[1] = 90.0f; /* 9000 spacings a side: stops at capacity, fast */
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_ERR_CAPACITY_EXCEEDED);
    /* 15 km a side, under the 1e6-spacing limit: about 1.8e7 samples. The
     * message's count stops at 2^20 (counted to 2^26, the fuzzer's 33 km
     * box took 7-10 s to refuse under ASan) */
    bd.half_extents[0] = bd.half_extents[1] = 15000.0f;
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_ERR_CAPACITY_EXCEEDED);
    if (!strstr(lg.last, "shape needs more than 1048576 body samples"))
        fail_msg("log \"%s\" lacks the bounded count", lg.last);
    bd.half_extents[0] = 1e9f; /* past 1e6 spacings */
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_ERR_INVALID_PARAMETER);
    sph_stats s;
    assert_int_equal(sph_world_get_stats(w, &s), SPH_OK);
    assert_int_equal(s.boundary_count, 0); /* nothing was added by the refusals */
    bd = sph_body_def_default();
    bd.half_extents[0] = bd.half_extents[1] = 0.05f;
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_OK);
    assert_int_equal(sph_world_add_body(w, &bd, &b), SPH_OK);
    assert_int_equal(sph_world_add_body(w, &bd, &c), SPH_ERR_CAPACITY_EXCEEDED); /* body_capacity 2 */
    assert_non_null(strstr(lg.last, "1 body asked; capacity 2 (def.body_capacity), 2 in use"));
    assert_int_equal(sph_world_remove_body(w, a), SPH_OK);
    assert_int_equal(sph_world_remove_body(w, a), SPH_ERR_NOT_FOUND); /* twice */
    assert_int_equal(sph_world_add_body(w, &bd, &c), SPH_OK);         /* reuses a's slot */
    assert_true(c != a);
    assert_int_equal(sph_body_set_velocity(w, a, bd.linear_velocity, NULL), SPH_ERR_NOT_FOUND); /* stale */
    assert_int_equal(sph_body_get_force(w, 0, NULL, NULL), SPH_ERR_NOT_FOUND);
    const float bad[3] = {NAN, 0, 0};
    assert_int_equal(sph_body_set_transform(w, b, bad, NULL), SPH_ERR_NONFINITE_INPUT);
    float pos[3];
    assert_int_equal(sph_body_get_transform(w, b, pos, NULL), SPH_OK);
    assert_true(isfinite(pos[0]));
    assert_true(lg.count >= 10);
    sph_world_destroy(w);

    def.solver = SPH_SOLVER_DFSPH; /* bodies are coupled to both solvers */
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_int_equal(sph_world_add_body(w, &bd, &a), SPH_OK);
    assert_int_equal(sph_world_add_body(w, &bd, &b), SPH_OK);
    assert_int_equal(sph_world_add_body(w, &bd, &c), SPH_ERR_CAPACITY_EXCEEDED);
    assert_int_equal(sph_world_remove_body(w, a), SPH_OK);
    sph_world_destroy(w);
}

/* SPH_SOLVER_PBF at its defaults and 1/60 s frames: the solve's position
 * corrections on body samples come back to the body as impulses (src/sph_pbf.c). */
static void test_pbf_buoyancy_2d_floats_half_submerged(void **state)
{
    (void)state;
    float mean_sub = 0.0f;
    const float sub = box_2d(SPH_SOLVER_PBF, 0.5f, 4.0f, NULL, &mean_sub);
    assert_true(fabsf(mean_sub - 0.5f) < 0.025f); /* within 5 % of 0.5 */
    assert_true(fabsf(sub - 0.5f) < 0.05f);
}

static void test_pbf_momentum_body_through_still_fluid(void **state)
{
    (void)state;
    momentum_body_through_still_fluid(SPH_SOLVER_PBF, 0.02);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_buoyancy_2d_floats_half_submerged),
        cmocka_unit_test(test_buoyancy_2d_heavy_box_sinks),
        cmocka_unit_test(test_buoyancy_3d_floats_half_submerged),
        cmocka_unit_test(test_momentum_body_through_still_fluid),
        cmocka_unit_test(test_torque_off_centre_jet),
        cmocka_unit_test(test_no_leak_fast_body),
        cmocka_unit_test(test_no_leak_thin_static_wall),
        cmocka_unit_test(test_parity_scalar_simd),
        cmocka_unit_test(test_dfsph_buoyancy_2d_floats_half_submerged),
        cmocka_unit_test(test_dfsph_heavy_box_sinks),
        cmocka_unit_test(test_dfsph_momentum_body_through_still_fluid),
        cmocka_unit_test(test_dfsph_parity_scalar_simd),
        cmocka_unit_test(test_pbf_buoyancy_2d_floats_half_submerged),
        cmocka_unit_test(test_pbf_momentum_body_through_still_fluid),
        cmocka_unit_test(test_bad_input),
    };
    /* SPH_TEST_FILTER=test_dfsph* runs only the tests whose names match
     * (make test: the DFSPH cases again on OpenCL); SPH_TEST_SKIP=*buoyancy*
     * leaves those out (.ci/run: the four long buoyancy cases, under
     * the sanitizers only) */
    const char *filter = getenv("SPH_TEST_FILTER");
    if (filter && *filter) cmocka_set_test_filter(filter);
    const char *skip = getenv("SPH_TEST_SKIP");
    if (skip && *skip) cmocka_set_skip_filter(skip);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
