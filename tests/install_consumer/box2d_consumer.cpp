/* SPDX-License-Identifier: MIT */
// The Box2D adapter as an installed package's user sees it: a tank from a
// static b2Body, a crate, water, ten coupled frames. Exits 0 when every call
// succeeds and the crate has moved.
#include "sph_box2d.h"

#include <box2d/box2d.h>

#include <cstdio>

static b2Body *box(b2World &world, b2BodyType type, float x, float y, float hx, float hy)
{
    b2BodyDef bd;
    bd.type = type;
    bd.position.Set(x, y);
    b2Body *b = world.CreateBody(&bd);
    b2PolygonShape shape;
    shape.SetAsBox(hx, hy);
    b->CreateFixture(&shape, 500.0f);
    return b;
}

int main()
{
    b2World world(b2Vec2(0.0f, -9.81f));
    sph_world_def def = sph_world_def_default();
    sph_world *w = nullptr;
    sph_b2_adapter *a = nullptr;
    if (sph_world_create(&def, &w) != SPH_OK || sph_b2_create(w, &world, &a) != SPH_OK) return 1;
    b2Body *crate = box(world, b2_dynamicBody, 0.5f, 0.6f, 0.1f, 0.1f);
    const float lo[3] = {0.0f, 0.0f, 0.0f}, hi[3] = {1.0f, 0.3f, 0.0f};
    if (sph_b2_add_body(a, box(world, b2_staticBody, 0.5f, -0.05f, 0.6f, 0.05f), nullptr) != SPH_OK ||
        sph_b2_add_body(a, crate, nullptr) != SPH_OK ||
        sph_world_add_box(w, lo, hi, nullptr, nullptr) != SPH_OK)
        return 1;
    for (int i = 0; i < 10; ++i)
        if (sph_b2_step(a, 1.0f / 60.0f, 8, 3) != SPH_OK) return 1;
    const float y = crate->GetPosition().y;
    std::printf("crate at y = %.3f after 10 frames\n", y);
    sph_b2_destroy(a);
    sph_world_destroy(w);
    return y < 0.6f ? 0 : 1;
}
