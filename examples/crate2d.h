/* SPDX-License-Identifier: MIT */
/* Crates for the 2D examples (render_osmesa.c's splash2d, sdl_fluid.c): a
 * box body coupled to the fluid through the public body API, moved by a few
 * lines of rigid-body integration standing in for a game's physics engine
 * (symplectic Euler on the fluid's force and torque plus gravity, contact
 * with an axis-aligned tank as a clamp). */
#ifndef CRATE2D_H
#define CRATE2D_H

#include "sph.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

typedef struct crate {
    sph_body_id id;
    float hx, hy, mass, inertia;
    float x[3], angle, v[3], omega;
} crate;

/* A box of density ratio * rho0 (the default 1000 kg/m^3) at (x, y), half
 * extents hx, hy; the fluid where it goes (within a spacing dx) is removed.
 * Returns 0 on failure, with a message. */
static inline int crate_add(sph_world *w, float dx, crate *c, float ratio, float x, float y, float hx,
                            float hy)
{
    static sph_particle_id ids[1 << 16];
    const float lo[3] = {x - hx - dx, y - hy - dx, -1}, hi[3] = {x + hx + dx, y + hy + dx, 1};
    uint32_t n = 0;
    if (sph_world_query_aabb(w, lo, hi, ids, 1 << 16, &n) != SPH_OK ||
        sph_world_remove_particles(w, n, ids) != SPH_OK) {
        fprintf(stderr, "crate: clearing the fluid under a crate failed\n");
        return 0;
    }
    memset(c, 0, sizeof *c);
    c->hx = hx;
    c->hy = hy;
    c->mass = ratio * 1000.0f * 4.0f * hx * hy;
    c->inertia = c->mass * (4.0f * hx * hx + 4.0f * hy * hy) / 12.0f; /* a solid rectangle */
    c->x[0] = x;
    c->x[1] = y;
    sph_body_def bd = sph_body_def_default();
    bd.half_extents[0] = hx;
    bd.half_extents[1] = hy;
    bd.position[0] = x;
    bd.position[1] = y;
    bd.mass = c->mass; /* so the library moves it within a step too */
    bd.inertia[0] = c->inertia;
    sph_status st = sph_world_add_body(w, &bd, &c->id);
    if (st != SPH_OK) fprintf(stderr, "crate: sph_world_add_body: %s\n", sph_status_string(st));
    return st == SPH_OK;
}

/* The host's engine for one step of dt under gravity g (2 floats): the
 * fluid's force and gravity, then contact with the tank [tmin, tmax] as a
 * clamp (a game would have its physics engine). */
static inline void crate_step(sph_world *w, crate *c, const float g[2], const float tmin[3],
                              const float tmax[3], float dt)
{
    float f[3], t[3];
    sph_body_get_force(w, c->id, f, t);
    c->v[0] += (f[0] / c->mass + g[0]) * dt;
    c->v[1] += (f[1] / c->mass + g[1]) * dt;
    c->omega += t[0] / c->inertia * dt;
    c->x[0] += c->v[0] * dt;
    c->x[1] += c->v[1] * dt;
    c->angle += c->omega * dt;
    const float r = sqrtf(c->hx * c->hx + c->hy * c->hy);
    const float lo[2] = {tmin[0] + r, tmin[1] + c->hy}, hi[2] = {tmax[0] - r, tmax[1] - r};
    for (int k = 0; k < 2; ++k) {
        if (c->x[k] < lo[k]) c->x[k] = lo[k], c->v[k] = c->v[k] < 0 ? 0 : c->v[k];
        if (c->x[k] > hi[k]) c->x[k] = hi[k], c->v[k] = c->v[k] > 0 ? 0 : c->v[k];
    }
    if (c->x[1] <= lo[1]) c->omega *= 0.9f, c->angle *= 0.9f; /* resting on the floor: settles flat */
    const float rot[4] = {c->angle, 0, 0, 1}, w3[3] = {c->omega, 0, 0};
    sph_body_set_transform(w, c->id, c->x, rot);
    sph_body_set_velocity(w, c->id, c->v, w3);
}

#endif
