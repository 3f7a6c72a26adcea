/* SPDX-License-Identifier: MIT */
// A level built in Box2D holds the fluid: a tank of static boxes, a heavy
// crate dropped into the water, a light crate floating, and a paddle turned
// by a Box2D motor joint. Prints the bodies' positions once a second.
//   build/examples/box2d_splash [--seconds S]
#include "sph_box2d.h"

#include <box2d/box2d.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <initializer_list>

static b2Body *add_box(b2World &world, b2BodyType type, float x, float y, float hx, float hy, float density)
{
    b2BodyDef bd;
    bd.type = type;
    bd.position.Set(x, y);
    b2Body *b = world.CreateBody(&bd);
    b2PolygonShape shape;
    shape.SetAsBox(hx, hy);
    b2FixtureDef fd;
    fd.shape = &shape;
    fd.density = density; // kg/m^2, on the fluid's scale (water 1000)
    fd.friction = 0.5f;
    b->CreateFixture(&fd);
    return b;
}

static void check(sph_status st, const char *what)
{
    if (st != SPH_OK) {
        std::fprintf(stderr, "box2d_splash: %s: %s\n", what, sph_status_string(st));
        std::exit(1);
    }
}

static void usage(std::FILE *f)
{
    std::fprintf(f, "usage: box2d_splash [--seconds S]\n"
                    "  --seconds S  simulated seconds, > 0 (default 6)\n"
                    "  --help, -h   this text\n");
}

int main(int argc, char **argv)
{
    float seconds = 6.0f;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        }
        if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) {
            seconds = (float)std::atof(argv[++i]);
        } else {
            std::fprintf(stderr, "box2d_splash: unknown flag or missing value: %s\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    if (!(seconds > 0.0f)) {
        std::fprintf(stderr, "box2d_splash: --seconds must be > 0\n");
        return 2;
    }

    b2World world(b2Vec2(0.0f, -9.81f));
    sph_world_def def = sph_world_def_default();
    def.particle_spacing = 0.02f;
    def.particle_capacity = 8000;
    def.viscosity = 5.0f;
    def.backend = SPH_BACKEND_SIMD;
    sph_world *w = nullptr;
    check(sph_world_create(&def, &w), "sph_world_create");
    sph_b2_adapter *a = nullptr;
    check(sph_b2_create(w, &world, &a), "sph_b2_create");

    // the tank: floor and two walls, 1.6 m wide, as static Box2D bodies
    check(sph_b2_add_body(a, add_box(world, b2_staticBody, 0.8f, -0.05f, 0.9f, 0.05f, 0), nullptr), "floor");
    check(sph_b2_add_body(a, add_box(world, b2_staticBody, -0.05f, 0.6f, 0.05f, 0.7f, 0), nullptr), "left");
    check(sph_b2_add_body(a, add_box(world, b2_staticBody, 1.65f, 0.6f, 0.05f, 0.7f, 0), nullptr), "right");
    const float lo[3] = {0.0f, 0.0f, 0.0f}, hi[3] = {1.6f, 0.45f, 0.0f};
    uint32_t n = 0;
    check(sph_world_add_box(w, lo, hi, nullptr, &n), "water");

    b2Body *heavy = add_box(world, b2_dynamicBody, 0.3f, 0.9f, 0.08f, 0.08f, 2500.0f);
    b2Body *light = add_box(world, b2_dynamicBody, 1.3f, 0.6f, 0.12f, 0.06f, 400.0f);
    b2Body *paddle = add_box(world, b2_dynamicBody, 0.8f, 0.2f, 0.1f, 0.02f, 1000.0f);
    b2Body *ground = world.GetBodyList(); // any static body works as the joint's anchor
    while (ground && ground->GetType() != b2_staticBody) ground = ground->GetNext();
    b2RevoluteJointDef jd;
    jd.Initialize(ground, paddle, paddle->GetPosition());
    jd.enableMotor = true;
    jd.motorSpeed = 2.0f; // rad/s
    jd.maxMotorTorque = 500.0f;
    world.CreateJoint(&jd);
    for (b2Body *b : {heavy, light, paddle}) check(sph_b2_add_body(a, b, nullptr), "body"); // after the joint

    std::printf(
        "box2d_splash: %u particles; heavy crate 2.5x water, light crate 0.4x water, paddle on a motor\n",
        (unsigned)n);
    std::printf("  t [s]  heavy (x, y)      light (x, y)      paddle angle [rad]\n");
    const int fps = 60;
    for (int f = 0; f <= (int)(seconds * fps); ++f) {
        if (f % (getenv("SPLASH_DEBUG") ? 6 : fps) == 0)
            std::printf("  %4.1f   (%.3f, %.3f)    (%.3f, %.3f)    %.2f\n", (double)f / fps,
                        (double)heavy->GetPosition().x, (double)heavy->GetPosition().y,
                        (double)light->GetPosition().x, (double)light->GetPosition().y,
                        (double)paddle->GetAngle());
        check(sph_b2_step(a, 1.0f / fps, 8, 3), "sph_b2_step");
        if (getenv("SPLASH_DEBUG") && f > 200 && f < 300) {
            sph_stats st;
            sph_world_get_stats(w, &st);
            std::printf(
                "f %d heavy y %.3f vy %.2f w %.2f | light y %.3f w %.2f | vmax %.2f sub %u clamp %llu\n", f,
                (double)heavy->GetPosition().y, (double)heavy->GetLinearVelocity().y,
                (double)heavy->GetAngularVelocity(), (double)light->GetPosition().y,
                (double)light->GetAngularVelocity(), (double)st.max_speed, (unsigned)st.substeps,
                (unsigned long long)st.speed_clamped);
        }
    }
    // particles in a wall or under the floor (leaked) and beyond the walls
    // (splashed over them: the jets of a crate hitting the water at 3 m/s)
    static float xy[2 * 8000];
    sph_query q = {};
    q.positions = xy;
    q.capacity = 8000;
    uint32_t live = 0, out = 0, over = 0;
    check(sph_world_query(w, &q, &live), "sph_world_query");
    for (uint32_t i = 0; i < live; ++i) {
        const float x = xy[2 * i], y = xy[2 * i + 1];
        if ((x > -0.1f && x < 1.7f && y < 0.0f && y > -0.1f) || (x > -0.1f && x < 0.0f && y < 1.3f) ||
            (x > 1.6f && x < 1.7f && y < 1.3f) || (x > 0.0f && x < 1.6f && y < -0.1f))
            ++out;
        else if (x < -0.1f || x > 1.7f)
            ++over;
    }
    std::printf("%u of %u particles leaked into or through the walls; %u splashed over them\n", (unsigned)out,
                (unsigned)live, (unsigned)over);
    const bool floats = light->GetPosition().y > 0.4f, sunk = heavy->GetPosition().y < 0.15f;
    std::printf("light crate %s (y %.3f, water surface ~0.45); heavy crate %s (y %.3f, floor at 0)\n",
                floats ? "floats" : "does NOT float", (double)light->GetPosition().y,
                sunk ? "is on the bottom" : "is NOT on the bottom", (double)heavy->GetPosition().y);
    sph_b2_destroy(a);
    sph_world_destroy(w);
    return floats && sunk && out == 0 ? 0 : 2;
}
