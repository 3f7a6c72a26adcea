/* SPDX-License-Identifier: MIT */
/* The game's per-particle data: user value, colour and lifetime. They are
 * kept by rank (the id order of rank_id), not by slot: a sort only
 * permutes slots, so the step never touches them; a removal compacts them
 * with rank_id (sph_particles_compact, and the OpenCL host's rank rebuild).
 * Each array exists only when def.particle_data asks for it. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

sph_status sph_pd_alloc(sph_world *w)
{
    const sph_allocator *a = &w->alloc;
    const size_t cap = w->cap, bits = w->def.particle_data;
    if (bits & SPH_PARTICLE_DATA_USER) {
        w->pd_user = (uint32_t *)sph_mem_alloc(a, cap * sizeof(uint32_t));
        w->save_pd_user = (uint32_t *)sph_mem_alloc(a, cap * sizeof(uint32_t));
        if (!w->pd_user || !w->save_pd_user) return SPH_ERR_OUT_OF_MEMORY;
    }
    if (bits & SPH_PARTICLE_DATA_COLOR) {
        w->pd_color = (uint32_t *)sph_mem_alloc(a, cap * sizeof(uint32_t));
        w->save_pd_color = (uint32_t *)sph_mem_alloc(a, cap * sizeof(uint32_t));
        if (!w->pd_color || !w->save_pd_color) return SPH_ERR_OUT_OF_MEMORY;
    }
    if (bits & SPH_PARTICLE_DATA_LIFETIME) {
        w->pd_expire = (double *)sph_mem_alloc(a, cap * sizeof(double));
        w->save_pd_expire = (double *)sph_mem_alloc(a, cap * sizeof(double));
        if (!w->pd_expire || !w->save_pd_expire) return SPH_ERR_OUT_OF_MEMORY;
    }
    return SPH_OK;
}

void sph_pd_free(sph_world *w)
{
    void *arrays[] = {w->pd_user,      w->pd_color,      w->pd_expire,
                      w->save_pd_user, w->save_pd_color, w->save_pd_expire};
    for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; ++i) sph_mem_free(&w->alloc, arrays[i]);
}

sph_status sph_pd_validate(const sph_world *w, const char *fn, uint32_t count,
                           const sph_particle_attrs *attrs)
{
    if (!attrs) return SPH_OK;
    if ((attrs->user_values && !w->pd_user) || (attrs->colors && !w->pd_color) ||
        (attrs->lifetimes && !w->pd_expire))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "%s given, but def.particle_data lacks SPH_PARTICLE_DATA_%s; nothing changed",
                        attrs->user_values && !w->pd_user ? "user_values"
                        : attrs->colors && !w->pd_color   ? "colors"
                                                          : "lifetimes",
                        attrs->user_values && !w->pd_user ? "USER"
                        : attrs->colors && !w->pd_color   ? "COLOR"
                                                          : "LIFETIME");
    for (uint32_t i = 0; attrs->lifetimes && i < count; ++i)
        if (!(attrs->lifetimes[i] > 0.0f)) /* NaN too */
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                            "particle %u: lifetime %g s must be > 0 (INFINITY: forever); nothing changed",
                            (unsigned)i, (double)attrs->lifetimes[i]);
    return SPH_OK;
}

static double expire_time(sph_world *w, float lifetime)
{
    if (isinf(lifetime)) return INFINITY;
    w->pd_any_lifetime = 1;
    return w->stats.simulated_time + (double)lifetime;
}

void sph_pd_init(sph_world *w, uint32_t r, const sph_particle_attrs *attrs, uint32_t i)
{
    if (w->pd_user) w->pd_user[r] = attrs && attrs->user_values ? attrs->user_values[i] : 0u;
    if (w->pd_color) w->pd_color[r] = attrs && attrs->colors ? attrs->colors[i] : SPH_COLOR_DEFAULT;
    if (w->pd_expire)
        w->pd_expire[r] = attrs && attrs->lifetimes ? expire_time(w, attrs->lifetimes[i]) : INFINITY;
}

sph_status sph_world_set_particle_attrs(sph_world *w, uint32_t count, const sph_particle_id *ids,
                                        const sph_particle_attrs *attrs)
{
    static const char *fn = "sph_world_set_particle_attrs";
    if (!w) return SPH_ERR_MISUSE;
    if (count == 0) return SPH_OK;
    if (!ids || !attrs) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "ids and attrs are required");
    sph_status st = sph_pd_validate(w, fn, count, attrs);
    if (st != SPH_OK) return st;
    /* a device backend may have removed particles since the host last looked */
    sph_backend_sync_to_host(w, 0u);
    for (uint32_t i = 0; i < count; ++i)
        if (sph_particles_rank_of_id(w, ids[i]) == UINT32_MAX)
            return sph_fail(&w->log, SPH_ERR_NOT_FOUND, fn, "id %u is not live; nothing changed",
                            (unsigned)ids[i]);
    for (uint32_t i = 0; i < count; ++i) {
        const uint32_t r = sph_particles_rank_of_id(w, ids[i]);
        if (attrs->user_values) w->pd_user[r] = attrs->user_values[i];
        if (attrs->colors) w->pd_color[r] = attrs->colors[i];
        if (attrs->lifetimes) w->pd_expire[r] = expire_time(w, attrs->lifetimes[i]);
    }
    return SPH_OK;
}

uint32_t sph_pd_expire(sph_world *w)
{
    if (!w->pd_expire || !w->pd_any_lifetime || w->n == 0) return 0;
    /* the ranks must match the slots (a device backend removes on its own) */
    sph_backend_sync_to_host(w, 0u);
    const double now = w->stats.simulated_time;
    uint32_t due = 0, finite = 0;
    for (uint32_t r = 0; r < w->n; ++r) {
        due += w->pd_expire[r] <= now;
        finite += !isinf(w->pd_expire[r]);
    }
    if (due == 0) return 0;
    w->pd_any_lifetime = finite > due;
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    memset(w->slot_map, 0, (size_t)w->n * sizeof(uint32_t));
    for (uint32_t r = 0; r < w->n; ++r)
        if (w->pd_expire[r] <= now) w->slot_map[w->rank_slot[r]] = UINT32_MAX;
    const uint32_t removed = sph_particles_compact(w);
    sph_backend_host_changed(w);
    return removed;
}

/* ---- velocities and pushes ------------------------------------------------ */

sph_status sph_world_set_particle_velocities(sph_world *w, uint32_t count, const sph_particle_id *ids,
                                             const float *velocities)
{
    static const char *fn = "sph_world_set_particle_velocities";
    if (!w) return SPH_ERR_MISUSE;
    if (count == 0) return SPH_OK;
    if (!ids || !velocities)
        return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "ids and velocities are required");
    const size_t d = (size_t)w->dim;
    for (uint32_t i = 0; i < count; ++i) {
        if (!sph_all_finite(velocities + d * i, d))
            return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "velocity %u: NaN or Inf; nothing changed",
                            (unsigned)i);
        if (!(sph_norm(velocities + d * i, d) <= SPH_MAX_SPEED))
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                            "velocity %u: speed over SPH_MAX_SPEED (%g m/s); nothing changed", (unsigned)i,
                            (double)SPH_MAX_SPEED);
    }
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    for (uint32_t i = 0; i < count; ++i)
        if (sph_particles_rank_of_id(w, ids[i]) == UINT32_MAX)
            return sph_fail(&w->log, SPH_ERR_NOT_FOUND, fn, "id %u is not live; nothing changed",
                            (unsigned)ids[i]);
    for (uint32_t i = 0; i < count; ++i) {
        const uint32_t s = w->rank_slot[sph_particles_rank_of_id(w, ids[i])];
        memcpy(w->v + d * s, velocities + d * i, d * sizeof(float));
    }
    sph_backend_host_changed(w);
    return SPH_OK;
}

static sph_status check_push(const sph_world *w, const char *fn, const sph_push *p)
{
    const size_t d = (size_t)w->dim;
    if ((unsigned)p->shape > SPH_REGION_BOX || (p->radial != 0 && p->radial != 1))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "unknown shape %d or radial %d",
                        (int)p->shape, p->radial);
    if (!sph_all_finite(p->center, d) || !isfinite(p->strength) ||
        (p->shape == SPH_REGION_SPHERE && !isfinite(p->radius)) ||
        (p->shape == SPH_REGION_BOX && !sph_all_finite(p->half_extents, d)) ||
        (!p->radial && !sph_all_finite(p->direction, d)))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in the push; nothing changed");
    if (!(fabsf(p->strength) <= SPH_MAX_SPEED))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "|strength| %g over SPH_MAX_SPEED",
                        (double)p->strength);
    if (p->shape == SPH_REGION_SPHERE && !(p->radius > 0.0f))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "radius must be > 0");
    for (size_t k = 0; p->shape == SPH_REGION_BOX && k < d; ++k)
        if (!(p->half_extents[k] > 0.0f))
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "half_extents must be > 0");
    if (p->radial && p->shape != SPH_REGION_SPHERE)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "a radial push needs SPH_REGION_SPHERE");
    if (!p->radial && !(sph_norm(p->direction, d) > 0.0))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "direction is zero");
    return SPH_OK;
}

sph_status sph_world_apply_push(sph_world *w, const sph_push *push, uint32_t *out_count)
{
    static const char *fn = "sph_world_apply_push";
    if (!w) return SPH_ERR_MISUSE;
    if (out_count) *out_count = 0;
    if (!push) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "push is NULL");
    const sph_status st = check_push(w, fn, push);
    if (st != SPH_OK) return st;
    const int dim = w->dim;
    const size_t d = (size_t)dim;
    float dir[3] = {0.0f, 0.0f, 0.0f};
    if (!push->radial) {
        const float l = (float)sph_norm(push->direction, d);
        for (int k = 0; k < dim; ++k) dir[k] = push->direction[k] / l;
    }
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    uint32_t changed = 0;
    const float max2 = SPH_MAX_SPEED * SPH_MAX_SPEED;
    for (uint32_t s = 0; s < w->n; ++s) {
        const float *x = w->x + d * s;
        float rel[3] = {0.0f, 0.0f, 0.0f}, r2 = 0.0f;
        int in = 1;
        for (int k = 0; k < dim; ++k) {
            rel[k] = x[k] - push->center[k];
            r2 += rel[k] * rel[k];
            if (push->shape == SPH_REGION_BOX) in &= fabsf(rel[k]) <= push->half_extents[k];
        }
        if (push->shape == SPH_REGION_SPHERE) in = r2 <= push->radius * push->radius;
        if (!in) continue;
        float dv[3] = {0.0f, 0.0f, 0.0f};
        if (push->radial) {
            const float r = sqrtf(r2);
            if (!(r > 0.0f)) continue; /* at the centre: no direction */
            const float mag = push->strength * (1.0f - r / push->radius);
            for (int k = 0; k < dim; ++k) dv[k] = mag * rel[k] / r;
        } else {
            for (int k = 0; k < dim; ++k) dv[k] = push->strength * dir[k];
        }
        float *v = w->v + d * s, v2 = 0.0f;
        for (int k = 0; k < dim; ++k) {
            v[k] += dv[k];
            v2 += v[k] * v[k];
        }
        if (v2 > max2) { /* held to SPH_MAX_SPEED, as every input speed is */
            const float f = SPH_MAX_SPEED / sqrtf(v2);
            for (int k = 0; k < dim; ++k) v[k] *= f;
        }
        ++changed;
    }
    if (changed) sph_backend_host_changed(w);
    if (out_count) *out_count = changed;
    return SPH_OK;
}
