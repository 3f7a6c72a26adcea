/* SPDX-License-Identifier: MIT */
// The Box2D adapter with real b2World stepping: a level of static Box2D
// boxes holds the water, a crate of density 0.5 rho0 floats half submerged
// and one of 2 rho0 sinks to the floor; bad input gets its status.
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

extern "C" { // cmocka's header has no C++ guard
#include <cmocka.h>
}

#include "sph_box2d.h"

#include <box2d/box2d.h>

#include <cmath>
#include <cstdio>

// The seed's WCSPH on the scalar path, which these cases were written
// against (the frame solver became the default later: issue 21).
static sph_world_def wcsph_def()
{
    sph_world_def d = sph_world_def_default();
    d.solver = SPH_SOLVER_WCSPH;
    d.backend = SPH_BACKEND_SCALAR;
    return d;
}

namespace {

b2Body *add_box(b2World &world, b2BodyType type, float x, float y, float hx, float hy, float density)
{
    b2BodyDef bd;
    bd.type = type;
    bd.position.Set(x, y);
    bd.fixedRotation = type == b2_dynamicBody; // a wide crate floats flat; the core tests cover torque
    b2Body *b = world.CreateBody(&bd);
    b2PolygonShape shape;
    shape.SetAsBox(hx, hy);
    b->CreateFixture(&shape, density);
    return b;
}

void quiet(sph_log_level, const char *, void *) {}

// Tank 1 m wide, water 0.5 m deep, a crate 0.3 x 0.2 m of the given density
// dropped in at its expected height; returns the submerged fraction.
float crate(float density, float seconds, float *out_y)
{
    b2World world(b2Vec2(0.0f, -9.81f));
    sph_world_def def = wcsph_def();
    def.particle_spacing = 0.02f;
    def.particle_capacity = 4000;
    def.viscosity = 5.0f;
    def.backend = SPH_BACKEND_SIMD;
    def.logger.fn = quiet;
    sph_world *w = nullptr;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    sph_b2_adapter *a = nullptr;
    assert_int_equal(sph_b2_create(w, &world, &a), SPH_OK);
    sph_body_id id = 99;
    assert_int_equal(sph_b2_add_body(a, add_box(world, b2_staticBody, 0.5f, -0.05f, 0.6f, 0.05f, 0), &id),
                     SPH_OK);
    assert_int_equal(id, 0u); // static: level geometry, no body id
    assert_int_equal(sph_b2_add_body(a, add_box(world, b2_staticBody, -0.05f, 0.6f, 0.05f, 0.7f, 0), nullptr),
                     SPH_OK);
    assert_int_equal(sph_b2_add_body(a, add_box(world, b2_staticBody, 1.05f, 0.6f, 0.05f, 0.7f, 0), nullptr),
                     SPH_OK);
    const float hx = 0.15f, hy = 0.1f, ratio = density / def.rest_density;
    const float y0 = 0.5f + hy - 2.0f * hy * (ratio < 1.0f ? ratio : 1.0f);
    // water everywhere but where the crate goes
    const float w0[3] = {0, 0, 0}, w1[3] = {1.0f, 0.5f, 0};
    assert_int_equal(sph_world_add_box(w, w0, w1, nullptr, nullptr), SPH_OK);
    const float c0[3] = {0.5f - hx - 0.01f, y0 - hy - 0.01f, -1}, c1[3] = {0.5f + hx + 0.01f, 2, 1};
    static sph_particle_id ids[4000];
    uint32_t inside = 0;
    assert_int_equal(sph_world_query_aabb(w, c0, c1, ids, 4000, &inside), SPH_OK);
    assert_int_equal(sph_world_remove_particles(w, inside, ids), SPH_OK);
    b2Body *box = add_box(world, b2_dynamicBody, 0.5f, y0, hx, hy, density);
    assert_int_equal(sph_b2_add_body(a, box, &id), SPH_OK);
    assert_true(id != 0u);
    for (int f = 0; f < (int)(seconds * 60.0f); ++f)
        assert_int_equal(sph_b2_step(a, 1.0f / 60.0f, 8, 3), SPH_OK);
    // surface: top particle of the columns away from the crate
    static float x[2 * 4000];
    sph_query q = {};
    q.positions = x;
    q.capacity = 4000;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    float top[64];
    for (float &t : top) t = -1.0f;
    for (uint32_t i = 0; i < n; ++i) {
        const int c = (int)std::floor(x[2 * i] / def.particle_spacing);
        if (c >= 0 && c < 64 && std::fabs(x[2 * i] - box->GetPosition().x) > hx + 0.06f &&
            x[2 * i + 1] > top[c])
            top[c] = x[2 * i + 1];
    }
    double sum = 0.0;
    int cols = 0;
    for (float t : top)
        if (t > 0.0f) {
            sum += t;
            ++cols;
        }
    const float surface = (float)(sum / cols) + 0.5f * def.particle_spacing;
    const float y = box->GetPosition().y, sub = (surface - (y - hy)) / (2 * hy);
    std::printf("Box2D crate %.0f kg/m^2: y %.4f, surface %.4f, submerged %.3f of its height\n",
                (double)density, (double)y, (double)surface, (double)sub);
    if (out_y) *out_y = y;
    sph_b2_destroy(a);
    sph_world_destroy(w);
    return sub;
}

struct forwarded {
    b2Body *crate;
    int contacts, other, entered;
    double impulse_y;
};

void on_contact(b2Body *body, const sph_contact_event *c, void *user)
{
    forwarded *f = static_cast<forwarded *>(user);
    if (body == f->crate) {
        ++f->contacts;
        f->impulse_y += c->impulse[1];
    } else {
        ++f->other;
    }
}

void on_water(b2Body *body, int entered, uint32_t, void *user)
{
    forwarded *f = static_cast<forwarded *>(user);
    if (body == f->crate && entered) ++f->entered;
}

// A crate dropped into water: its fluid contacts reach the game with its
// b2Body, their impulses sum to the fluid's on it, it enters once.
void test_box2d_forwards_contacts(void **)
{
    b2World world(b2Vec2(0.0f, -9.81f));
    sph_world_def def = sph_world_def_default();
    def.particle_spacing = 0.02f;
    def.particle_capacity = 2000;
    def.backend = SPH_BACKEND_SIMD;
    def.solver = SPH_SOLVER_PBF;
    def.contact_event_capacity = 2048;
    def.logger.fn = quiet;
    sph_world *w = nullptr;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    sph_b2_adapter *a = nullptr;
    assert_int_equal(sph_b2_create(w, &world, &a), SPH_OK);
    assert_int_equal(sph_b2_add_body(a, add_box(world, b2_staticBody, 0.5f, -0.05f, 0.6f, 0.05f, 0), nullptr),
                     SPH_OK);
    assert_int_equal(sph_b2_add_body(a, add_box(world, b2_staticBody, -0.05f, 0.6f, 0.05f, 0.7f, 0), nullptr),
                     SPH_OK);
    assert_int_equal(sph_b2_add_body(a, add_box(world, b2_staticBody, 1.05f, 0.6f, 0.05f, 0.7f, 0), nullptr),
                     SPH_OK);
    const float w0[3] = {0, 0, 0}, w1[3] = {1.0f, 0.3f, 0};
    assert_int_equal(sph_world_add_box(w, w0, w1, nullptr, nullptr), SPH_OK);
    forwarded f = {};
    f.crate = add_box(world, b2_dynamicBody, 0.5f, 0.5f, 0.1f, 0.05f, 500.0f);
    sph_body_id id = 0;
    assert_int_equal(sph_b2_add_body(a, f.crate, &id), SPH_OK);
    assert_true(sph_b2_body_of(a, id) == f.crate);
    assert_null(sph_b2_body_of(a, id + 12345u));
    double fluid_y = 0.0;
    for (int frame = 0; frame < 45; ++frame) {
        assert_int_equal(sph_b2_step(a, 1.0f / 60.0f, 8, 3), SPH_OK);
        const uint32_t handed = sph_b2_forward_contacts(a, on_contact, on_water, &f);
        uint32_t n = 0;
        sph_world_contact_events(w, nullptr, &n, nullptr);
        assert_int_equal(handed, n);
        float force[3], torque[3];
        sph_body_get_force(w, id, force, torque);
        fluid_y += (double)force[1] / 60.0;
    }
    std::printf("Box2D contacts forwarded: %d, impulse %.4f N s against the fluid's %.4f\n", f.contacts,
                f.impulse_y, fluid_y);
    assert_true(f.contacts > 100);
    assert_int_equal(f.other, 0);
    assert_int_equal(f.entered, 1);
    assert_true(std::fabs(f.impulse_y - fluid_y) <= 0.05 * std::fabs(fluid_y));
    sph_b2_destroy(a);
    sph_world_destroy(w);
}

void test_box2d_light_crate_floats(void **)
{
    const float sub = crate(500.0f, 4.0f, nullptr);
    assert_true(std::fabs(sub - 0.5f) < 0.05f);
}

void test_box2d_heavy_crate_sinks(void **)
{
    float y = 0.0f;
    crate(2000.0f, 2.5f, &y);
    assert_true(y - 0.1f < 0.03f); // bottom on the floor (a film of at most one particle)
}

// No gravity: a drop 1.5 spacings from the right face of a free Box2D box.
// Returns the box's and the fluid's x momentum after 1/120 s with adhesion beta.
void drop_on_box(float beta, double *body_px, double *fluid_px)
{
    b2World world(b2Vec2(0.0f, 0.0f));
    sph_world_def def = wcsph_def();
    def.particle_spacing = 0.02f;
    def.particle_capacity = 2000;
    def.gravity[1] = 0.0f;
    def.effects =
        beta > 0.0f ? (uint32_t)SPH_EFFECT_ADHESION : 0u; /* no viscosity: pressure and adhesion only */
    def.adhesion = beta;
    def.backend = SPH_BACKEND_SIMD;
    def.logger.fn = quiet;
    sph_world *w = nullptr;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    sph_b2_adapter *a = nullptr;
    assert_int_equal(sph_b2_create(w, &world, &a), SPH_OK);
    b2Body *box = add_box(world, b2_dynamicBody, 0.0f, 0.0f, 0.1f, 0.1f, 1000.0f);
    assert_int_equal(sph_b2_add_body(a, box, nullptr), SPH_OK);
    const float lo[3] = {0.1f + 0.01f, -0.06f, 0}, hi[3] = {0.23f, 0.06f, 0};
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, lo, hi, nullptr, &n), SPH_OK);
    assert_true(n > 20);
    /* two steps of 1/240 s: the drop is still on its way in (at 1/80 s its
     * front reaches the contact distance and, with no viscosity, bounces) */
    for (int f = 0; f < 2; ++f) assert_int_equal(sph_b2_step(a, 1.0f / 240.0f, 8, 3), SPH_OK);
    static float v[2 * 2000];
    sph_query q = {};
    q.velocities = v;
    q.capacity = 2000;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    *fluid_px = 0.0;
    for (uint32_t i = 0; i < got; ++i) *fluid_px += (double)sph_world_particle_mass(w) * v[2 * i];
    *body_px = (double)box->GetMass() * box->GetLinearVelocity().x;
    sph_b2_destroy(a);
    sph_world_destroy(w);
}

// Adhesion (Akinci, Akinci & Teschner 2013) pulls the drop onto the box,
// and the adapter passes the reaction back: the box is pulled toward the
// drop (without adhesion nothing moves yet), and box plus fluid momentum
// stays 0.
void test_box2d_adhesion_pulls_the_body(void **)
{
    double body0 = 0, fluid0 = 0, body1 = 0, fluid1 = 0;
    drop_on_box(0.0f, &body0, &fluid0);
    drop_on_box(50.0f, &body1, &fluid1);
    std::printf(
        "drop on a box, x momentum (kg m/s per m): no adhesion box %.4g fluid %.4g; adhesion 50 box %.4g "
        "fluid %.4g\n",
        body0, fluid0, body1, fluid1);
    assert_true(body1 > 0.0 && body1 > 10.0 * std::fabs(body0)); // pulled toward the drop
    assert_true(fluid1 < 0.0);                                   // the drop toward the box
    assert_true(std::fabs(body1 + fluid1) < 1e-3 * body1);       // equal and opposite
}

void test_box2d_bad_input(void **)
{
    b2World world(b2Vec2(0.0f, -9.81f));
    sph_world_def def = wcsph_def();
    def.logger.fn = quiet;
    sph_world *w = nullptr;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    sph_b2_adapter *a = nullptr;
    assert_int_equal(sph_b2_create(w, nullptr, &a), SPH_ERR_NULL_ARGUMENT);
    assert_int_equal(sph_b2_create(w, &world, &a), SPH_OK);
    b2BodyDef bd;
    bd.type = b2_dynamicBody;
    b2Body *empty = world.CreateBody(&bd); // no fixtures
    assert_int_equal(sph_b2_add_body(a, empty, nullptr), SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(sph_b2_add_body(a, nullptr, nullptr), SPH_ERR_NULL_ARGUMENT);
    assert_int_equal(sph_b2_remove_body(a, empty), SPH_ERR_NOT_FOUND);
    b2Body *box = add_box(world, b2_dynamicBody, 0.0f, 1.0f, 0.1f, 0.1f, 500.0f);
    assert_int_equal(sph_b2_add_body(a, box, nullptr), SPH_OK);
    assert_int_equal(sph_b2_step(a, -1.0f, 8, 3), SPH_ERR_INVALID_DT);
    assert_int_equal(sph_b2_remove_body(a, box), SPH_OK);
    assert_int_equal(sph_b2_remove_body(a, box), SPH_ERR_NOT_FOUND);
    sph_b2_destroy(a);
    sph_world_destroy(w);
    sph_world_def d3 = wcsph_def();
    d3.dim = 3;
    d3.logger.fn = quiet;
    assert_int_equal(sph_world_create(&d3, &w), SPH_OK);
    assert_int_equal(sph_b2_create(w, &world, &a), SPH_ERR_INVALID_DIM);
    sph_world_destroy(w);
}

} // namespace

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_box2d_light_crate_floats),      cmocka_unit_test(test_box2d_heavy_crate_sinks),
        cmocka_unit_test(test_box2d_adhesion_pulls_the_body), cmocka_unit_test(test_box2d_bad_input),
        cmocka_unit_test(test_box2d_forwards_contacts),
    };
    return cmocka_run_group_tests(tests, nullptr, nullptr);
}
