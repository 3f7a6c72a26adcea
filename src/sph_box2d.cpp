/* SPDX-License-Identifier: MIT */
// The Box2D 2.4 adapter: the library's only C++ file (Box2D 2.4 is C++).
// It turns b2Fixtures into boundary samples through the core C API and, per
// frame, moves poses and velocities in and forces out (include/sph_box2d.h).
#include "sph_box2d.h"

#include <box2d/box2d.h>

#include <cmath>
#include <cstdlib>
#include <new>
#include <vector>

namespace {

const int kMaxBodies = 256;

struct Coupled {
    b2Body *body;
    sph_body_id id;
};

} // namespace

struct sph_b2_adapter {
    sph_world *world;
    b2World *b2world;
    int count;
    Coupled bodies[kMaxBodies];
};

namespace {

// Appends the body-space samples of one fixture's shape to out.
sph_status fixture_samples(sph_world *w, const b2Fixture *f, std::vector<float> &out)
{
    sph_body_def def = sph_body_def_default();
    float offset[2] = {0.0f, 0.0f};
    std::vector<float> points;
    const b2Shape *shape = f->GetShape();
    switch (shape->GetType()) {
    case b2Shape::e_polygon: {
        const b2PolygonShape *p = static_cast<const b2PolygonShape *>(shape);
        for (int i = 0; i < p->m_count; ++i) {
            points.push_back(p->m_vertices[i].x);
            points.push_back(p->m_vertices[i].y);
        }
        def.shape = SPH_SHAPE_POLYGON;
        break;
    }
    case b2Shape::e_circle: {
        const b2CircleShape *c = static_cast<const b2CircleShape *>(shape);
        def.shape = SPH_SHAPE_CIRCLE;
        def.radius = c->m_radius;
        offset[0] = c->m_p.x;
        offset[1] = c->m_p.y;
        break;
    }
    case b2Shape::e_edge: {
        const b2EdgeShape *e = static_cast<const b2EdgeShape *>(shape);
        points = {e->m_vertex1.x, e->m_vertex1.y, e->m_vertex2.x, e->m_vertex2.y};
        def.shape = SPH_SHAPE_CHAIN;
        break;
    }
    case b2Shape::e_chain: { // a loop repeats its first vertex at the end
        const b2ChainShape *c = static_cast<const b2ChainShape *>(shape);
        for (int i = 0; i < c->m_count; ++i) {
            points.push_back(c->m_vertices[i].x);
            points.push_back(c->m_vertices[i].y);
        }
        def.shape = SPH_SHAPE_CHAIN;
        break;
    }
    default: return SPH_ERR_INVALID_PARAMETER;
    }
    def.points = points.empty() ? nullptr : points.data();
    def.point_count = static_cast<uint32_t>(points.size() / 2);
    uint32_t n = 0;
    sph_status st = sph_world_sample_shape(w, &def, nullptr, 0, &n); // the count
    if (st != SPH_OK) return st;
    if (n == 0) return SPH_ERR_INVALID_PARAMETER;
    const size_t at = out.size();
    out.resize(at + 2 * static_cast<size_t>(n));
    st = sph_world_sample_shape(w, &def, out.data() + at, n, &n);
    if (st != SPH_OK) return st;
    for (uint32_t k = 0; k < n; ++k) {
        out[at + 2 * k] += offset[0];
        out[at + 2 * k + 1] += offset[1];
    }
    return SPH_OK;
}

// Velocity of the body origin: Box2D gives the centre of mass's.
b2Vec2 origin_velocity(const b2Body *b)
{
    const b2Vec2 r = b->GetPosition() - b->GetWorldCenter();
    const float w = b->GetAngularVelocity();
    const b2Vec2 v = b->GetLinearVelocity();
    return b2Vec2(v.x - w * r.y, v.y + w * r.x);
}

} // namespace

extern "C" {

sph_status sph_b2_create(sph_world *w, b2World *world, sph_b2_adapter **out)
{
    if (!w || !world || !out) return w ? SPH_ERR_NULL_ARGUMENT : SPH_ERR_MISUSE;
    *out = nullptr;
    // polygons exist only in 2D: a 3D world refuses this probe
    sph_body_def probe = sph_body_def_default();
    probe.shape = SPH_SHAPE_POLYGON;
    const float tri[6] = {0, 0, 1, 0, 0, 1};
    probe.points = tri;
    probe.point_count = 3;
    uint32_t n = 0;
    if (sph_world_sample_shape(w, &probe, nullptr, 0, &n) == SPH_ERR_INVALID_PARAMETER)
        return SPH_ERR_INVALID_DIM;
    sph_b2_adapter *a = static_cast<sph_b2_adapter *>(std::calloc(1, sizeof(sph_b2_adapter)));
    if (!a) return SPH_ERR_OUT_OF_MEMORY;
    a->world = w;
    a->b2world = world;
    *out = a;
    return SPH_OK;
}

void sph_b2_destroy(sph_b2_adapter *a)
{
    if (!a) return;
    for (int i = 0; i < a->count; ++i) sph_world_remove_body(a->world, a->bodies[i].id);
    std::free(a);
}

sph_status sph_b2_add_body(sph_b2_adapter *a, b2Body *body, sph_body_id *out_id)
{
    if (!a) return SPH_ERR_MISUSE;
    if (!body) return SPH_ERR_NULL_ARGUMENT;
    if (out_id) *out_id = 0;
    std::vector<float> samples;
    try {
        for (const b2Fixture *f = body->GetFixtureList(); f; f = f->GetNext()) {
            if (f->IsSensor()) continue;
            sph_status st = fixture_samples(a->world, f, samples);
            if (st != SPH_OK) return st;
        }
    } catch (const std::bad_alloc &) {
        return SPH_ERR_OUT_OF_MEMORY;
    }
    if (samples.empty()) return SPH_ERR_INVALID_PARAMETER;
    const uint32_t count = static_cast<uint32_t>(samples.size() / 2);
    if (body->GetType() == b2_staticBody) { // level geometry: static samples in world space
        const b2Transform &t = body->GetTransform();
        for (uint32_t k = 0; k < count; ++k) {
            const b2Vec2 p = b2Mul(t, b2Vec2(samples[2 * k], samples[2 * k + 1]));
            samples[2 * k] = p.x;
            samples[2 * k + 1] = p.y;
        }
        return sph_world_add_boundary_particles(a->world, count, samples.data());
    }
    if (a->count >= kMaxBodies) return SPH_ERR_CAPACITY_EXCEEDED;
    sph_body_def def = sph_body_def_default();
    def.shape = SPH_SHAPE_SAMPLES;
    def.points = samples.data();
    def.point_count = count;
    def.position[0] = body->GetPosition().x;
    def.position[1] = body->GetPosition().y;
    def.rotation[0] = body->GetAngle();
    const b2Vec2 v = origin_velocity(body);
    def.linear_velocity[0] = v.x;
    def.linear_velocity[1] = v.y;
    def.angular_velocity[0] = body->GetAngularVelocity();
    // Kinematic b2Bodies, and dynamic ones held by joints (a motor, a hinge),
    // keep mass 0: the library moves them within a step by the velocity
    // Box2D gave, because it cannot see the joint; integrating their fluid
    // force alone would pull them off the joint until Box2D snaps them back
    // each frame (a motor-driven paddle sent the fluid to c0 that way).
    // Their force and torque still go to Box2D.
    if (body->GetType() == b2_dynamicBody && !body->GetJointList()) {
        def.mass = body->GetMass();
        // about the body origin, as libsph wants; a fixed-rotation body reports
        // round-off (1e-15) here, which would spin it up without bound
        def.inertia[0] = body->IsFixedRotation() ? 0.0f : body->GetInertia();
        def.gravity_scale = body->GetGravityScale();
    }
    sph_body_id id = 0;
    sph_status st = sph_world_add_body(a->world, &def, &id);
    if (st != SPH_OK) return st;
    a->bodies[a->count].body = body;
    a->bodies[a->count].id = id;
    a->count++;
    if (out_id) *out_id = id;
    return SPH_OK;
}

sph_status sph_b2_remove_body(sph_b2_adapter *a, b2Body *body)
{
    if (!a) return SPH_ERR_MISUSE;
    for (int i = 0; i < a->count; ++i)
        if (a->bodies[i].body == body) {
            sph_status st = sph_world_remove_body(a->world, a->bodies[i].id);
            a->bodies[i] = a->bodies[--a->count];
            return st;
        }
    return SPH_ERR_NOT_FOUND;
}

sph_status sph_b2_step(sph_b2_adapter *a, float dt, int velocity_iterations, int position_iterations)
{
    if (!a) return SPH_ERR_MISUSE;
    if (!(dt > 0.0f) || !std::isfinite(dt)) return SPH_ERR_INVALID_DT;
    for (int i = 0; i < a->count; ++i) {
        b2Body *b = a->bodies[i].body;
        const float pos[3] = {b->GetPosition().x, b->GetPosition().y, 0.0f};
        const float rot[4] = {b->GetAngle(), 0.0f, 0.0f, 1.0f};
        const b2Vec2 v = origin_velocity(b);
        const float lin[3] = {v.x, v.y, 0.0f}, ang[3] = {b->GetAngularVelocity(), 0.0f, 0.0f};
        sph_body_set_transform(a->world, a->bodies[i].id, pos, rot);
        sph_body_set_velocity(a->world, a->bodies[i].id, lin, ang);
    }
    sph_status st = sph_world_step(a->world, dt);
    if (st != SPH_OK) return st;
    for (int i = 0; i < a->count; ++i) {
        b2Body *b = a->bodies[i].body;
        if (b->GetType() != b2_dynamicBody) continue;
        float f[3], t[3];
        sph_body_get_force(a->world, a->bodies[i].id, f, t);
        // torque about the origin + the force applied at the origin = the torque about the centre of mass
        b->ApplyForce(b2Vec2(f[0], f[1]), b->GetPosition(), true);
        b->ApplyTorque(t[0], true);
    }
    a->b2world->Step(dt, velocity_iterations, position_iterations);
    return SPH_OK;
}

b2Body *sph_b2_body_of(const sph_b2_adapter *a, sph_body_id id)
{
    if (!a || id == 0u) return nullptr;
    for (int i = 0; i < a->count; ++i)
        if (a->bodies[i].id == id) return a->bodies[i].body;
    return nullptr;
}

uint32_t sph_b2_forward_contacts(const sph_b2_adapter *a, sph_b2_contact_fn contact_fn,
                                 sph_b2_water_fn water_fn, void *user)
{
    if (!a) return 0u;
    const sph_body_water_event *we = nullptr;
    uint32_t nwe = 0;
    sph_world_body_water_events(a->world, &we, &nwe);
    for (uint32_t k = 0; water_fn && k < nwe; ++k)
        if (b2Body *b = sph_b2_body_of(a, we[k].body)) water_fn(b, we[k].entered, we[k].contacts, user);
    const sph_contact_event *ev = nullptr;
    uint32_t n = 0, handed = 0;
    sph_world_contact_events(a->world, &ev, &n, nullptr);
    b2Body *last = nullptr;
    sph_body_id last_id = 0u;
    for (uint32_t k = 0; k < n; ++k) {
        if (ev[k].body != last_id) { // events come body by body
            last_id = ev[k].body;
            last = sph_b2_body_of(a, last_id);
        }
        if (!last) continue;
        if (contact_fn) contact_fn(last, &ev[k], user);
        ++handed;
    }
    return handed;
}

} // extern "C"
