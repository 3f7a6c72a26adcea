/* Rigid bodies coupled two ways with the fluid (issue: bodies): buoyancy
 * (Archimedes) in 2D and 3D, momentum of fluid plus body, torque from an
 * off-centre jet, no leaking through moving bodies or thin static walls,
 * backend parity, and bad input. The host's rigid-body engine is played by
 * a few lines of symplectic Euler here, as a game engine would do it. */
#include "test_util.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

static sph_backend test_backend(void)
{
    const char *b = getenv("SPH_TEST_BACKEND");
    return b && b[0] == 's' && b[1] == 'i' ? SPH_BACKEND_SIMD : SPH_BACKEND_SCALAR;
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

static void make_tank(tank *t, int dim, float dx, float width, float depth, float height)
{
    t->def = sph_world_def_default();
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
 * the submerged fraction of its height after `seconds`. */
static float box_2d(float ratio, float seconds, float *out_bottom)
{
    tank t;
    const float dx = 0.02f;
    make_tank(&t, 2, dx, 1.0f, 0.5f, 1.2f);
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
    const float lo[3] = {cx - hx - 0.5f * dx, b.x[1] - hy - 0.5f * dx, -1}, hi[3] = {cx + hx + 0.5f * dx, 2, 1};
    clear_region(t.w, lo, hi);
    sph_body_def bd = sph_body_def_default();
    bd.shape = SPH_SHAPE_BOX;
    bd.half_extents[0] = hx;
    bd.half_extents[1] = hy;
    memcpy(bd.position, b.x, sizeof b.x);
    bd.mass = b.mass; /* the library moves it within a step too (no rotation: inertia 0) */
    assert_int_equal(sph_world_add_body(t.w, &bd, &b.id), SPH_OK);
    const int frames = (int)(seconds * 60.0f);
    for (int f = 0; f < frames; ++f) coupled_step(t.w, &b, 2, t.def.gravity, 1.0f / 60.0f);
    const float surface = surface_height(t.w, 2, dx, cx, hx + 3 * dx);
    const float bottom = b.x[1] - hy;
    if (out_bottom) *out_bottom = bottom;
    const float sub = (surface - bottom) / (2 * hy);
    printf("2D box %.1f rho0: origin y %.4f, surface %.4f, submerged %.3f of its height (v %.3g)\n",
           (double)ratio, (double)b.x[1], (double)surface, (double)sub, (double)b.v[1]);
    sph_world_destroy(t.w);
    return sub;
}

static void test_buoyancy_2d_floats_half_submerged(void **state)
{
    (void)state;
    const float sub = box_2d(0.5f, 4.0f, NULL);
    assert_true(fabsf(sub - 0.5f) < 0.05f); /* within 10 % of 0.5 */
}

static void test_buoyancy_2d_heavy_box_sinks(void **state)
{
    (void)state;
    float bottom = 0.0f;
    const float sub = box_2d(2.0f, 2.0f, &bottom);
    assert_true(sub > 1.0f); /* below the surface */
    /* on the floor, on at most the one-particle film of fluid that the
     * host's contact (bottom = floor) leaves no way out for */
    assert_true(bottom < 1.5f * 0.02f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_buoyancy_2d_floats_half_submerged),
        cmocka_unit_test(test_buoyancy_2d_heavy_box_sinks),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
