/* SPDX-License-Identifier: MIT */
/* Rigid bodies: the public API, body poses, and the step hooks.
 *
 * A body is a group of boundary samples in body space (Akinci et al. 2012).
 * The host's rigid-body engine owns the motion: it sets pose and velocity
 * before a step and reads back the force and torque the fluid exerted. Within
 * a step the library moves the body on by its velocity at every substep, so
 * a fast body sweeps through the fluid instead of jumping a frame at a time. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

#define SPH_BODY_COOKIE 0x53504842u /* "SPHB" */
#define BODY_SLOT_BITS 16u
#define BODY_SLOT_MASK ((1u << BODY_SLOT_BITS) - 1u)

sph_body_def sph_body_def_default(void)
{
    sph_body_def d;
    memset(&d, 0, sizeof d);
    d.shape = SPH_SHAPE_BOX;
    d.half_extents[0] = d.half_extents[1] = d.half_extents[2] = 0.1f;
    d.radius = 0.1f;
    d.points = NULL;
    d.point_count = 0;
    d.chain_loop = 0;
    d.rotation[3] = 1.0f;
    d.adhesion = 1.0f;
    d.friction = 1.0f;
    d.gravity_scale = 1.0f;
    d.internal_cookie = SPH_BODY_COOKIE;
    return d;
}

sph_status sph_bodies_alloc(sph_world *w)
{
    const size_t bodies = w->body_cap ? w->body_cap : 1u, samples = w->bscap ? w->bscap : 1u;
    w->bodies = (sph_body *)sph_mem_alloc(&w->alloc, bodies * sizeof(sph_body));
    w->bs_local = (float *)sph_mem_alloc(&w->alloc, samples * sph_dim(w) * sizeof(float));
    if (!w->bodies || !w->bs_local) return SPH_ERR_OUT_OF_MEMORY;
    memset(w->bodies, 0, bodies * sizeof(sph_body));
    return SPH_OK;
}

void sph_bodies_free(sph_world *w)
{
    sph_mem_free(&w->alloc, w->bodies);
    sph_mem_free(&w->alloc, w->bs_local);
    w->bodies = NULL;
    w->bs_local = NULL;
}

/* ---- pose math ---------------------------------------------------------- */

static void quat_normalize(float q[4])
{
    const float n = sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int k = 0; k < 4; ++k) q[k] /= n;
}

/* v' = q v q* for a unit quaternion (x, y, z, w). */
static void quat_rotate(const float q[4], const float v[3], float out[3])
{
    const float t[3] = {2.0f * (q[1] * v[2] - q[2] * v[1]), 2.0f * (q[2] * v[0] - q[0] * v[2]),
                        2.0f * (q[0] * v[1] - q[1] * v[0])};
    out[0] = v[0] + q[3] * t[0] + (q[1] * t[2] - q[2] * t[1]);
    out[1] = v[1] + q[3] * t[1] + (q[2] * t[0] - q[0] * t[2]);
    out[2] = v[2] + q[3] * t[2] + (q[0] * t[1] - q[1] * t[0]);
}

/* Turns the pose on by the angular velocity over dt (2D: the angle; 3D:
 * q <- exp(omega dt / 2) q, omega in world axes). */
static void rotate_by(const sph_world *w, float rot[4], const float ang[3], float dt)
{
    if (w->dim == 2) {
        rot[0] += ang[0] * dt;
        return;
    }
    const float wn = sqrtf(ang[0] * ang[0] + ang[1] * ang[1] + ang[2] * ang[2]);
    if (!(wn * dt > 1e-12f)) return;
    const float half = 0.5f * wn * dt, s = sinf(half) / wn;
    const float dq[4] = {ang[0] * s, ang[1] * s, ang[2] * s, cosf(half)};
    const float q[4] = {rot[0], rot[1], rot[2], rot[3]};
    rot[0] = dq[3] * q[0] + dq[0] * q[3] + dq[1] * q[2] - dq[2] * q[1];
    rot[1] = dq[3] * q[1] - dq[0] * q[2] + dq[1] * q[3] + dq[2] * q[0];
    rot[2] = dq[3] * q[2] + dq[0] * q[1] - dq[1] * q[0] + dq[2] * q[3];
    rot[3] = dq[3] * q[3] - dq[0] * q[0] - dq[1] * q[1] - dq[2] * q[2];
    quat_normalize(rot);
}

/* d omega = I^-1 torque dt with I diagonal in body axes: R I^-1 R^T torque. */
static void angular_kick(const sph_world *w, sph_body *b, float dt)
{
    if (w->dim == 2) {
        if (b->inertia[0] > 0.0f) b->ang[0] += b->sub_torque[0] / b->inertia[0] * dt;
        return;
    }
    const float qc[4] = {-b->rot[0], -b->rot[1], -b->rot[2], b->rot[3]};
    float tb[3], wb[3], dw[3];
    quat_rotate(qc, b->sub_torque, tb);
    for (int k = 0; k < 3; ++k) wb[k] = b->inertia[k] > 0.0f ? tb[k] / b->inertia[k] : 0.0f;
    quat_rotate(b->rot, wb, dw);
    for (int k = 0; k < 3; ++k) b->ang[k] += dw[k] * dt;
}

void sph_body_place(const sph_world *w, const float pos[3], const float rot[4], const float *local,
                    float out[3])
{
    if (w->dim == 2) {
        const float c = cosf(rot[0]), s = sinf(rot[0]);
        out[0] = pos[0] + c * local[0] - s * local[1];
        out[1] = pos[1] + s * local[0] + c * local[1];
        out[2] = 0.0f;
        return;
    }
    quat_rotate(rot, local, out);
    for (int k = 0; k < 3; ++k) out[k] += pos[k];
}

/* Velocity of the body at offset r from its origin: v + omega x r. */
void sph_body_point_velocity(const sph_world *w, const sph_body *b, const float r[3], float out[3])
{
    if (w->dim == 2) {
        out[0] = b->lin[0] - b->ang[0] * r[1];
        out[1] = b->lin[1] + b->ang[0] * r[0];
        out[2] = 0.0f;
        return;
    }
    out[0] = b->lin[0] + b->ang[1] * r[2] - b->ang[2] * r[1];
    out[1] = b->lin[1] + b->ang[2] * r[0] - b->ang[0] * r[2];
    out[2] = b->lin[2] + b->ang[0] * r[1] - b->ang[1] * r[0];
}

/* ---- ids ------------------------------------------------------------------ */

static sph_body_id make_id(uint32_t slot, uint32_t generation);
sph_body_id sph_body_public_id(const sph_world *w, uint32_t slot)
{
    return make_id(slot, w->bodies[slot].generation);
}

static sph_body_id make_id(uint32_t slot, uint32_t generation)
{
    return ((generation & 0xFFFFu) << BODY_SLOT_BITS | slot) + 1u;
}

/* The live body behind id, or NULL (logged) for a stale or unknown id. */
static sph_body *body_of(const sph_world *w, sph_body_id id, const char *fn)
{
    const uint32_t raw = id - 1u, slot = raw & BODY_SLOT_MASK, gen = raw >> BODY_SLOT_BITS;
    if (id == 0 || slot >= w->body_cap || !w->bodies[slot].live ||
        (w->bodies[slot].generation & 0xFFFFu) != gen) {
        sph_fail(&w->log, SPH_ERR_NOT_FOUND, fn, "body id %u is not a live body", (unsigned)id);
        return NULL;
    }
    return &w->bodies[slot];
}

/* ---- samples in the boundary arrays -------------------------------------- */

/* Writes the world positions and velocities of every body's samples into
 * the insertion arrays, at each body's pose and velocity now. */
void sph_bodies_place_samples(sph_world *w)
{
    const size_t d = sph_dim(w);
    float vmax2 = 0.0f;
    for (uint32_t s = 0; s < w->body_cap; ++s) {
        sph_body *b = &w->bodies[s];
        if (!b->live) continue;
        for (uint32_t k = 0; k < b->count; ++k) {
            const uint32_t local = b->first + k, slot = w->nb_static + local;
            float lp[3] = {0.0f, 0.0f, 0.0f}, xp[3], r[3], vp[3];
            memcpy(lp, w->bs_local + d * local, d * sizeof(float));
            sph_body_place(w, b->pos, b->rot, lp, xp);
            for (int c = 0; c < 3; ++c) r[c] = xp[c] - b->pos[c];
            sph_body_point_velocity(w, b, r, vp);
            float v2 = 0.0f;
            for (size_t c = 0; c < d; ++c) {
                w->bx_insert[d * slot + c] = xp[c];
                w->bv_insert[d * slot + c] = vp[c];
                v2 += vp[c] * vp[c];
            }
            if (v2 > vmax2) vmax2 = v2;
        }
    }
    w->body_vmax2 = vmax2;
}

/* ---- the API ---------------------------------------------------------------- */

static sph_status check_vec(const sph_world *w, const float *v, size_t n, const char *fn, const char *what)
{
    if (v && !sph_all_finite(v, n))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in %s", what);
    return SPH_OK;
}

/* A finite velocity within the limits of sph.h: an absurd one (1e30) moves
 * the samples so far in one substep that the step fails, again and again. */
static sph_status check_speeds(const sph_world *w, const float *lin, const float *ang, const char *fn)
{
    const size_t d = sph_dim(w), da = w->dim == 2 ? 1u : 3u;
    if (lin && !(sph_norm(lin, d) <= SPH_MAX_SPEED))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "linear velocity: speed %g m/s is over SPH_MAX_SPEED (%g)", sph_norm(lin, d),
                        (double)SPH_MAX_SPEED);
    if (ang && !(sph_norm(ang, da) <= SPH_MAX_ANGULAR_SPEED))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "angular velocity: %g rad/s is over SPH_MAX_ANGULAR_SPEED (%g)", sph_norm(ang, da),
                        (double)SPH_MAX_ANGULAR_SPEED);
    return SPH_OK;
}

/* The rotation as stored: 2D an angle, 3D a unit quaternion (a zero one is refused). */
static sph_status take_rotation(const sph_world *w, const float *in, float out[4], const char *fn)
{
    if (w->dim == 2) {
        out[0] = in[0];
        out[1] = out[2] = 0.0f;
        out[3] = 1.0f;
        return SPH_OK;
    }
    memcpy(out, in, 4 * sizeof(float));
    const float n2 = out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3];
    if (!(n2 > 1e-12f))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "rotation quaternion is zero");
    quat_normalize(out);
    return SPH_OK;
}

/* Most samples sph_world_add_body counts of a shape that does not fit, for
 * its message (2^20: a few ms at -O2). */
#define ADD_BODY_COUNT_LIMIT (1u << 20)

sph_status sph_world_add_body(sph_world *w, const sph_body_def *def, sph_body_id *out_id)
{
    static const char *fn = "sph_world_add_body";
    if (!w) return SPH_ERR_MISUSE;
    if (!def) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "def is NULL");
    if (def->internal_cookie != SPH_BODY_COOKIE)
        return sph_fail(&w->log, SPH_ERR_INVALID_DEF, fn,
                        "body def did not come from sph_body_def_default()");
    if (w->grid.periodic) /* a body's samples, pose and torque would all need the minimum image */
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "rigid bodies are not supported in a world with periodic axes (def.periodic)");
    if (w->backend == SPH_BACKEND_OPENCL && w->def.solver == SPH_SOLVER_PBF) /* src/sph_opencl_pbf.c */
        return sph_fail(&w->log, SPH_ERR_BACKEND_UNAVAILABLE, fn,
                        "rigid bodies have no OpenCL coupling under SPH_SOLVER_PBF yet (the scalar and simd "
                        "backends have it)");
    const size_t d = sph_dim(w);
    sph_status st;
    if ((st = check_vec(w, def->position, 3, fn, "position")) != SPH_OK ||
        (st = check_vec(w, def->rotation, 4, fn, "rotation")) != SPH_OK ||
        (st = check_vec(w, def->linear_velocity, 3, fn, "linear_velocity")) != SPH_OK ||
        (st = check_vec(w, def->angular_velocity, 3, fn, "angular_velocity")) != SPH_OK ||
        (st = check_vec(w, def->half_extents, 3, fn, "half_extents")) != SPH_OK ||
        (st = check_vec(w, &def->radius, 1, fn, "radius")) != SPH_OK ||
        (st = check_speeds(w, def->linear_velocity, def->angular_velocity, fn)) != SPH_OK)
        return st;
    if (def->points && def->point_count > 0 &&
        (def->point_count > (1u << 26) ||
         !sph_all_finite(def->points, (size_t)def->point_count * (def->shape == SPH_SHAPE_SAMPLES ? d : 2u))))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in points");
    if (!isfinite(def->adhesion) || def->adhesion < 0.0f || !isfinite(def->friction) || def->friction < 0.0f)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "adhesion %g and friction %g must be >= 0",
                        (double)def->adhesion, (double)def->friction);
    if (!isfinite(def->mass) || def->mass < 0.0f || !isfinite(def->gravity_scale) ||
        !sph_all_finite(def->inertia, 3) || def->inertia[0] < 0.0f || def->inertia[1] < 0.0f ||
        def->inertia[2] < 0.0f)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "mass %g and inertia must be finite and >= 0, gravity_scale finite",
                        (double)def->mass);
    uint32_t slot = 0;
    while (slot < w->body_cap && w->bodies[slot].live) ++slot;
    if (slot >= w->body_cap)
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "1 body asked; capacity %u (def.body_capacity), %u in use; nothing added",
                        (unsigned)w->body_cap, (unsigned)w->body_live);
    float rot[4];
    if ((st = take_rotation(w, def->rotation, rot, fn)) != SPH_OK) return st;
    uint32_t count = 0;
    st = sph_body_shape_samples(w, def, w->bs_local + d * w->nbs, w->bscap - w->nbs, &count,
                                w->bscap - w->nbs);
    if (st != SPH_OK)
        return sph_fail(&w->log, st, fn, "degenerate shape %d (zero size, too few points, or not convex)",
                        (int)def->shape);
    if (count > w->bscap - w->nbs) {
        /* the sampling above stopped at the free room: count the whole shape
         * (no output, at most ADD_BODY_COUNT_LIMIT) so the message says what
         * was asked. Counted to 2^26, a 33 km box took 7-10 s to refuse
         * (the fuzzer's slowest inputs, under ASan). */
        uint32_t needed = 0;
        if (sph_body_shape_samples(w, def, NULL, 0u, &needed, ADD_BODY_COUNT_LIMIT) != SPH_OK ||
            needed > ADD_BODY_COUNT_LIMIT)
            return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                            "shape needs more than %u body samples; capacity %u (def.body_sample_capacity), "
                            "%u in use; nothing added",
                            (unsigned)ADD_BODY_COUNT_LIMIT, (unsigned)w->bscap, (unsigned)w->nbs);
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "shape needs %u body samples; capacity %u (def.body_sample_capacity), %u in use; "
                        "nothing added",
                        (unsigned)needed, (unsigned)w->bscap, (unsigned)w->nbs);
    }

    sph_body *b = &w->bodies[slot];
    const uint32_t generation = b->generation;
    memset(b, 0, sizeof *b);
    b->generation = generation;
    b->live = 1;
    b->first = w->nbs;
    b->count = count;
    memcpy(b->pos0, def->position, sizeof b->pos0);
    memcpy(b->rot0, rot, sizeof b->rot0);
    memcpy(b->pos, b->pos0, sizeof b->pos);
    memcpy(b->rot, b->rot0, sizeof b->rot);
    memcpy(b->lin, def->linear_velocity, sizeof b->lin);
    memcpy(b->ang, def->angular_velocity, sizeof b->ang);
    if (w->dim == 2) b->lin[2] = b->ang[1] = b->ang[2] = 0.0f;
    b->friction = def->friction;
    b->adhesion = def->adhesion;
    b->mass = def->mass;
    memcpy(b->inertia, def->inertia, sizeof b->inertia);
    b->gravity_scale = def->gravity_scale;
    for (uint32_t k = 0; k < count; ++k) {
        const float *p = w->bs_local + d * (b->first + k);
        float r2 = 0.0f;
        for (size_t c = 0; c < d; ++c) r2 += p[c] * p[c];
        if (r2 > b->radius * b->radius) b->radius = sqrtf(r2);
    }
    /* volumes from the body's own samples, in body space (they move rigidly) */
    const uint32_t base = w->nb_static + w->nbs;
    sph_boundary_volumes(w, w->bs_local + d * b->first, count, w->bpsi_insert + base);
    for (uint32_t k = 0; k < count; ++k) {
        w->bbeta_insert[base + k] = def->adhesion;
        w->bbody_insert[base + k] = (int32_t)slot;
    }
    w->nbs += count;
    w->nb += count;
    w->body_live++;
    sph_bodies_place_samples(w);
    sph_boundary_sort(w, 0);
    if (out_id) *out_id = make_id(slot, generation);
    return SPH_OK;
}

sph_status sph_world_sample_shape(const sph_world *w, const sph_body_def *def, float *out, uint32_t capacity,
                                  uint32_t *out_count)
{
    static const char *fn = "sph_world_sample_shape";
    if (!w) return SPH_ERR_MISUSE;
    if (!def || !out_count)
        return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "def and out_count are required");
    if (def->internal_cookie != SPH_BODY_COOKIE)
        return sph_fail(&w->log, SPH_ERR_INVALID_DEF, fn,
                        "body def did not come from sph_body_def_default()");
    const size_t per = def->shape == SPH_SHAPE_SAMPLES ? sph_dim(w) : 2u;
    if (!sph_all_finite(def->half_extents, 3) || !isfinite(def->radius) ||
        (def->points &&
         (def->point_count > (1u << 26) || !sph_all_finite(def->points, def->point_count * per))))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in the shape");
    sph_status st = sph_body_shape_samples(w, def, out, out ? capacity : 0u, out_count, 1u << 26);
    if (st != SPH_OK) return sph_fail(&w->log, st, fn, "degenerate or oversized shape %d", (int)def->shape);
    if (*out_count > (1u << 26))
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn, "the shape needs more than 2^26 samples");
    if (!out) return SPH_OK; /* a count query */
    if (*out_count > capacity)
        return sph_fail(&w->log, SPH_ERR_BUFFER_TOO_SMALL, fn, "%u samples, buffer holds %u",
                        (unsigned)*out_count, (unsigned)(out ? capacity : 0u));
    return SPH_OK;
}

sph_status sph_world_remove_body(sph_world *w, sph_body_id id)
{
    if (!w) return SPH_ERR_MISUSE;
    sph_body *b = body_of(w, id, "sph_world_remove_body");
    if (!b) return SPH_ERR_NOT_FOUND;
    const size_t d = sph_dim(w);
    const uint32_t first = b->first, count = b->count, tail = w->nbs - first - count;
    const uint32_t slot = (uint32_t)(b - w->bodies), at = w->nb_static + first;
    memmove(w->bs_local + d * first, w->bs_local + d * (first + count), (size_t)tail * d * sizeof(float));
    memmove(w->bx_insert + d * at, w->bx_insert + d * (at + count), (size_t)tail * d * sizeof(float));
    memmove(w->bv_insert + d * at, w->bv_insert + d * (at + count), (size_t)tail * d * sizeof(float));
    memmove(w->bpsi_insert + at, w->bpsi_insert + at + count, (size_t)tail * sizeof(float));
    memmove(w->bbeta_insert + at, w->bbeta_insert + at + count, (size_t)tail * sizeof(float));
    memmove(w->bbody_insert + at, w->bbody_insert + at + count, (size_t)tail * sizeof(int32_t));
    for (uint32_t s = 0; s < w->body_cap; ++s)
        if (w->bodies[s].live && w->bodies[s].first > first) w->bodies[s].first -= count;
    b->live = 0;
    b->generation++;
    w->nbs -= count;
    w->nb -= count;
    w->body_live--;
    (void)slot;
    if (!w->body_live) w->body_vmax2 = 0.0f;
    sph_boundary_sort(w, 0);
    return SPH_OK;
}

sph_status sph_body_set_transform(sph_world *w, sph_body_id id, const float position[3],
                                  const float rotation[4])
{
    static const char *fn = "sph_body_set_transform";
    if (!w) return SPH_ERR_MISUSE;
    sph_body *b = body_of(w, id, fn);
    if (!b) return SPH_ERR_NOT_FOUND;
    sph_status st;
    if ((st = check_vec(w, position, 3, fn, "position")) != SPH_OK ||
        (st = check_vec(w, rotation, w->dim == 2 ? 1u : 4u, fn, "rotation")) != SPH_OK)
        return st;
    float rot[4];
    memcpy(rot, b->rot, sizeof rot);
    if (rotation && (st = take_rotation(w, rotation, rot, fn)) != SPH_OK) return st;
    if (position) memcpy(b->pos, position, sizeof b->pos);
    if (w->dim == 2) b->pos[2] = 0.0f;
    memcpy(b->rot, rot, sizeof rot);
    return SPH_OK;
}

sph_status sph_body_set_velocity(sph_world *w, sph_body_id id, const float linear[3], const float angular[3])
{
    static const char *fn = "sph_body_set_velocity";
    if (!w) return SPH_ERR_MISUSE;
    sph_body *b = body_of(w, id, fn);
    if (!b) return SPH_ERR_NOT_FOUND;
    sph_status st;
    if ((st = check_vec(w, linear, w->dim == 2 ? 2u : 3u, fn, "linear")) != SPH_OK ||
        (st = check_vec(w, angular, w->dim == 2 ? 1u : 3u, fn, "angular")) != SPH_OK ||
        (st = check_speeds(w, linear, angular, fn)) != SPH_OK)
        return st;
    if (linear) memcpy(b->lin, linear, (w->dim == 2 ? 2u : 3u) * sizeof(float));
    if (angular) memcpy(b->ang, angular, (w->dim == 2 ? 1u : 3u) * sizeof(float));
    return SPH_OK;
}

sph_status sph_body_get_transform(const sph_world *w, sph_body_id id, float position[3], float rotation[4])
{
    if (!w) return SPH_ERR_MISUSE;
    const sph_body *b = body_of(w, id, "sph_body_get_transform");
    if (!b) return SPH_ERR_NOT_FOUND;
    if (position) memcpy(position, b->pos, 3 * sizeof(float));
    if (rotation) memcpy(rotation, b->rot, 4 * sizeof(float));
    return SPH_OK;
}

sph_status sph_body_get_force(const sph_world *w, sph_body_id id, float force[3], float torque[3])
{
    if (!w) return SPH_ERR_MISUSE;
    const sph_body *b = body_of(w, id, "sph_body_get_force");
    if (!b) return SPH_ERR_NOT_FOUND;
    if (force) memcpy(force, b->force, 3 * sizeof(float));
    if (torque) memcpy(torque, b->torque, 3 * sizeof(float));
    return SPH_OK;
}

sph_status sph_body_get_samples(const sph_world *w, sph_body_id id, float *out_positions, uint32_t capacity,
                                uint32_t *out_count)
{
    static const char *fn = "sph_body_get_samples";
    if (!w) return SPH_ERR_MISUSE;
    const sph_body *b = body_of(w, id, fn);
    if (!b) return SPH_ERR_NOT_FOUND;
    if (out_count) *out_count = b->count;
    if (capacity < b->count)
        return sph_fail(&w->log, SPH_ERR_BUFFER_TOO_SMALL, fn, "%u samples, buffer holds %u",
                        (unsigned)b->count, (unsigned)capacity);
    if (!out_positions) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "out_positions is NULL");
    const size_t d = sph_dim(w);
    for (uint32_t k = 0; k < b->count; ++k) {
        float lp[3] = {0.0f, 0.0f, 0.0f}, xp[3];
        memcpy(lp, w->bs_local + d * (b->first + k), d * sizeof(float));
        sph_body_place(w, b->pos, b->rot, lp, xp);
        memcpy(out_positions + d * k, xp, d * sizeof(float));
    }
    return SPH_OK;
}

/* ---- step hooks ------------------------------------------------------------ */

void sph_bodies_begin_step(sph_world *w)
{
    if (!w->body_live) return;
    for (uint32_t s = 0; s < w->body_cap; ++s) {
        sph_body *b = &w->bodies[s];
        if (!b->live) continue;
        memcpy(b->pos0, b->pos, sizeof b->pos0);
        memcpy(b->rot0, b->rot, sizeof b->rot0);
        memcpy(b->lin0, b->lin, sizeof b->lin0);
        memcpy(b->ang0, b->ang, sizeof b->ang0);
        for (int k = 0; k < 3; ++k) b->impulse[k] = b->ang_impulse[k] = 0.0;
    }
}

/* A body with a mass moves by itself within a step, and only the host
 * stopped it at the static walls: a floating box pressed onto the floor
 * between two frames squeezed the water under it through the floor (issue
 * 26, item 6: a particle two sample layers down, WCSPH on SIMD, in
 * test_stability's churn case). So after its move each of its samples
 * keeps a spacing from the static samples (the distance between two walls
 * that touch, each sampled half a spacing inside its surface): the body
 * goes back by the largest push one of its samples needs (that sample's
 * pushes from the static samples within a spacing, summed as the
 * particles' collision sums them), and loses its velocity into the wall
 * along it. Translation only: the contact does not turn the body. */
static void wall_contact(sph_world *w, sph_body *b)
{
    const int d = w->dim == 3 ? 3 : 2;
    const float rc = w->dx;
    float best[3] = {0.0f, 0.0f, 0.0f}, best2 = 0.0f;
    for (uint32_t k = 0; k < b->count; ++k) {
        float lp[3] = {0.0f, 0.0f, 0.0f}, p[3];
        memcpy(lp, w->bs_local + (size_t)d * (b->first + k), (size_t)d * sizeof(float));
        sph_body_place(w, b->pos, b->rot, lp, p);
        float push[3] = {0.0f, 0.0f, 0.0f};
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p, rc * rc, {
            if (w->bbody[j] >= 0) continue; /* a body's own (or another body's) sample */
            const float r = sqrtf(r2);
            if (!(r > 1e-6f * rc)) continue;
            for (int c = 0; c < d; ++c) push[c] += (rc - r) / r * dx[c];
        });
        float p2 = 0.0f;
        for (int c = 0; c < d; ++c) p2 += push[c] * push[c];
        if (p2 > best2) {
            best2 = p2;
            memcpy(best, push, sizeof best);
        }
    }
    if (!(best2 > 0.0f)) return;
    float vn = 0.0f;
    for (int c = 0; c < d; ++c) {
        b->pos[c] += best[c];
        vn += b->lin[c] * best[c];
    }
    if (vn < 0.0f)
        for (int c = 0; c < d; ++c) b->lin[c] -= vn / best2 * best[c];
}

/* After a substep of length dt: sum the impulse, then move the body on by
 * symplectic Euler (velocity first; a massless body keeps its velocity),
 * and out of the static walls (wall_contact). */
void sph_bodies_end_substep(sph_world *w, float dt)
{
    if (!w->body_live) return; /* a world without bodies pays nothing per substep */
    const size_t d = sph_dim(w);
    for (uint32_t s = 0; s < w->body_cap; ++s) {
        sph_body *b = &w->bodies[s];
        if (!b->live) continue;
        for (int k = 0; k < 3; ++k) {
            b->impulse[k] += (double)b->sub_force[k] * (double)dt;
            b->ang_impulse[k] += (double)b->sub_torque[k] * (double)dt;
        }
        if (b->mass > 0.0f) {
            for (size_t k = 0; k < d; ++k)
                b->lin[k] += (b->sub_force[k] / b->mass + w->def.gravity[k] * b->gravity_scale) * dt;
            angular_kick(w, b, dt);
        }
        for (size_t k = 0; k < d; ++k) b->pos[k] += b->lin[k] * dt;
        rotate_by(w, b->rot, b->ang, dt);
        if (b->mass > 0.0f && w->nb_static) wall_contact(w, b);
    }
}

void sph_bodies_end_step(sph_world *w, float simulated)
{
    if (!w->body_live) return; /* a world without bodies pays nothing per substep */
    for (uint32_t s = 0; s < w->body_cap; ++s) {
        sph_body *b = &w->bodies[s];
        if (!b->live) continue;
        for (int k = 0; k < 3; ++k) {
            b->force[k] = simulated > 0.0f ? (float)(b->impulse[k] / (double)simulated) : 0.0f;
            b->torque[k] = simulated > 0.0f ? (float)(b->ang_impulse[k] / (double)simulated) : 0.0f;
        }
    }
}

void sph_bodies_rollback(sph_world *w)
{
    if (!w->body_live) return;
    for (uint32_t s = 0; s < w->body_cap; ++s) {
        sph_body *b = &w->bodies[s];
        if (!b->live) continue;
        memcpy(b->pos, b->pos0, sizeof b->pos);
        memcpy(b->rot, b->rot0, sizeof b->rot);
        memcpy(b->lin, b->lin0, sizeof b->lin);
        memcpy(b->ang, b->ang0, sizeof b->ang);
        memset(b->force, 0, sizeof b->force);
        memset(b->torque, 0, sizeof b->torque);
    }
    sph_bodies_place_samples(w);
    sph_boundary_sort(w, 1);
}
