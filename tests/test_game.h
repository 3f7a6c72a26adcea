/* SPDX-License-Identifier: MIT */
/* Helpers shared by tests/test_game.c and tests/test_game_queries.c (issue
 * 22): the worlds, the id-derived particle data and the reads. */
#ifndef SPH_TEST_GAME_H
#define SPH_TEST_GAME_H

#include "test_util.h"

#include <math.h>

#include "sph_internal.h"

#define TG_DX 0.01f

static const sph_backend backends[] = {SPH_BACKEND_SCALAR, SPH_BACKEND_SIMD, SPH_BACKEND_OPENCL};
static const char *const backend_names[] = {"scalar", "simd", "opencl"};

/* The data each particle must keep: functions of its id. */
static inline uint32_t user_of(sph_particle_id id) { return id * 2654435761u ^ 0x5bd1e995u; }
static inline uint32_t color_of(sph_particle_id id)
{
    return SPH_RGBA(id * 37u, id * 101u, 255u - id, 128u + (id & 127u));
}
/* Every 5th particle lives 1 to 5 s, the others forever. */
static inline float lifetime_of(sph_particle_id id)
{
    return id % 5u == 0u ? 1.0f + (float)(id % 7u) * 0.5f : INFINITY;
}

static inline sph_world_def game_def(sph_backend be, uint32_t data, test_log *log)
{
    sph_world_def def = test_def(2, log);
    def.backend = be;
    def.solver = SPH_SOLVER_PBF;
    def.particle_spacing = TG_DX;
    def.particle_capacity = 1024;
    def.boundary_capacity = 2048;
    def.particle_data = data;
    def.domain_min[1] = -0.1f;
    def.domain_max[1] = 0.6f; /* the jets below leave through the top */
    return def;
}

/* NULL when the backend is missing (OpenCL without a device). */
static inline sph_world *make_tank(sph_backend be, uint32_t data, test_log *log)
{
    sph_world_def def = game_def(be, data, log);
    sph_world *w = NULL;
    const sph_status st = sph_world_create(&def, &w);
    if (st == SPH_ERR_BACKEND_UNAVAILABLE) return NULL;
    assert_int_equal(st, SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.4f, 0.4f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.03f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
    return w;
}

/* Adds count particles on a lattice (or at one spot with a speed, a jet)
 * with the id-derived data; every one must be added. */
static inline void add_with_data(sph_world *w, uint32_t count, const float origin[2], uint32_t per_row,
                                 const float vel[2])
{
    float x[2 * 512], v[2 * 512];
    uint32_t user[512], color[512];
    float life[512];
    assert_true(count <= 512);
    sph_particle_id next = 0;
    assert_int_equal(sph_world_add_particles(w, 0, NULL, NULL, &next), SPH_OK); /* the next id */
    for (uint32_t i = 0; i < count; ++i) {
        x[2 * i] = origin[0] + TG_DX * (float)(i % per_row);
        x[2 * i + 1] = origin[1] + TG_DX * (float)(i / per_row);
        v[2 * i] = vel ? vel[0] : 0.0f;
        v[2 * i + 1] = vel ? vel[1] : 0.0f;
        user[i] = user_of(next + i);
        color[i] = color_of(next + i);
        life[i] = lifetime_of(next + i);
    }
    const sph_particle_attrs attrs = {user, color, life};
    sph_particle_id first = 0;
    uint32_t added = 0;
    assert_int_equal(sph_world_add_particles_ex(w, count, x, v, &attrs, &first, &added), SPH_OK);
    assert_int_equal(first, next);
    assert_int_equal(added, count);
}

typedef struct game_state {
    uint32_t n;
    sph_particle_id id[1024];
    uint32_t user[1024], color[1024];
    float left[1024];
} game_state;

static inline void read_game_state(const sph_world *w, game_state *s)
{
    memset(s, 0, sizeof *s);
    sph_query q = {0};
    q.ids = s->id;
    q.user_values = s->user;
    q.colors = s->color;
    q.lifetimes_left = s->left;
    q.capacity = 1024;
    assert_int_equal(sph_world_query(w, &q, &s->n), SPH_OK);
}

/* Each particle still has its own data, and no lifetime is overdue. */

/* ---- velocities and pushes ------------------------------------------------ */

typedef struct kin_state {
    uint32_t n;
    sph_particle_id id[1024];
    float x[2 * 1024], v[2 * 1024];
} kin_state;

static inline void read_kin(const sph_world *w, kin_state *s)
{
    memset(s, 0, sizeof *s);
    sph_query q = {0};
    q.ids = s->id;
    q.positions = s->x;
    q.velocities = s->v;
    q.capacity = 1024;
    assert_int_equal(sph_world_query(w, &q, &s->n), SPH_OK);
}

/* Velocities set by id, and pushes in a box (a fan) and a disc (an
 * explosion) change exactly the particles inside by exactly their amount;
 * bad input changes nothing. */

#endif
