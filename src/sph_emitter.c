/* SPDX-License-Identifier: MIT */
/* Emitters, drains and removal events (issue 22, docs/game_features.md).
 *
 * All of it runs at the end of sph_world_step, after the substeps: expiry
 * (sph_particle_data.c), then the drains, then the emitters, so the solver
 * passes never see it. Every removal goes through sph_particles_compact,
 * which records an event per removed particle (in id order) while
 * w->ev_reason says why; the event buffer is made at create and never
 * grows (what does not fit is counted). Emitter spots are made when the
 * emitter is added; the step allocates nothing. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

#define EMITTER_COOKIE 0x454D4954u /* "EMIT" */
#define DRAIN_COOKIE 0x4452414Eu   /* "DRAN" */
#define GAME_SLOT_BITS 12u         /* capacities <= 4096 */
#define GAME_SLOT_MASK ((1u << GAME_SLOT_BITS) - 1u)
#define EMITTER_MAX_SPOTS 65536u
/* A spot closer than this (in spacings) to a particle is blocked: the
 * distance at which sph_world_add_particles calls a particle overlapping a
 * wall sample, so a new particle is never closer to anything than that. */
#define EMITTER_CLEARANCE 0.75f
/* A spot emits up to this many particles a step, the earlier ones of the
 * step moved downstream by velocity x the time since they were due, one
 * spacing apart at least (so a fast nozzle is not held to one particle a
 * spot a step). */
#define EMITTER_MAX_LAYERS 8u
/* Lattice counts: a length that is a whole number of spacings in decimal
 * (0.175 / 0.025) is a hair under it in float; the slack counts it whole. */
#define LATTICE_SLACK 1e-4

typedef struct sph_emitter_slot {
    sph_emitter_def def;
    uint32_t generation, live, enabled;
    uint32_t spots, cursor;
    float *spot;  /* spots x dim, relative to def.position */
    float *stage; /* spots x (dim positions + dim velocities) + 2 spots words + spots lifetimes */
    double owed;  /* particles due and not yet placed */
    double per_second;
    sph_emitter_info info;
} sph_emitter_slot;

typedef struct sph_drain_slot {
    sph_drain_def def;
    uint32_t generation, live;
    uint64_t removed;
} sph_drain_slot;

static uint32_t make_id(uint32_t slot, uint32_t generation)
{
    return ((generation & 0xFFFFFu) << GAME_SLOT_BITS | slot) + 1u;
}

/* The slot of a live id, else UINT32_MAX. */
static uint32_t slot_of(uint32_t id, uint32_t cap, const uint32_t *gen, const uint32_t *live, size_t stride)
{
    if (id == 0u) return UINT32_MAX;
    const uint32_t raw = id - 1u, slot = raw & GAME_SLOT_MASK;
    if (slot >= cap) return UINT32_MAX;
    const uint32_t g = *(const uint32_t *)((const char *)gen + stride * slot);
    const uint32_t l = *(const uint32_t *)((const char *)live + stride * slot);
    return l && (g & 0xFFFFFu) == raw >> GAME_SLOT_BITS ? slot : UINT32_MAX;
}

static uint32_t emitter_slot(const sph_world *w, sph_emitter_id id)
{
    if (!w->emitters) return UINT32_MAX;
    return slot_of(id, w->def.emitter_capacity, &w->emitters[0].generation, &w->emitters[0].live,
                   sizeof(sph_emitter_slot));
}

static uint32_t drain_slot(const sph_world *w, sph_drain_id id)
{
    if (!w->drains) return UINT32_MAX;
    return slot_of(id, w->def.drain_capacity, &w->drains[0].generation, &w->drains[0].live,
                   sizeof(sph_drain_slot));
}

sph_status sph_emitters_alloc(sph_world *w)
{
    const sph_allocator *a = &w->alloc;
    const uint32_t ne = w->def.emitter_capacity, nd = w->def.drain_capacity,
                   nev = w->def.removal_event_capacity;
    if (ne) {
        w->emitters = (sph_emitter_slot *)sph_mem_alloc(a, ne * sizeof(sph_emitter_slot));
        if (!w->emitters) return SPH_ERR_OUT_OF_MEMORY;
        memset(w->emitters, 0, ne * sizeof(sph_emitter_slot));
    }
    if (nd) {
        w->drains = (sph_drain_slot *)sph_mem_alloc(a, nd * sizeof(sph_drain_slot));
        if (!w->drains) return SPH_ERR_OUT_OF_MEMORY;
        memset(w->drains, 0, nd * sizeof(sph_drain_slot));
    }
    if (nev) {
        w->events = (sph_removal_event *)sph_mem_alloc(a, (size_t)nev * sizeof(sph_removal_event));
        if (!w->events) return SPH_ERR_OUT_OF_MEMORY;
    }
    return SPH_OK;
}

static void emitter_release(sph_world *w, sph_emitter_slot *e)
{
    sph_mem_free(&w->alloc, e->spot);
    sph_mem_free(&w->alloc, e->stage);
    e->spot = e->stage = NULL;
}

void sph_emitters_free(sph_world *w)
{
    for (uint32_t k = 0; w->emitters && k < w->def.emitter_capacity; ++k) emitter_release(w, &w->emitters[k]);
    sph_mem_free(&w->alloc, w->emitters);
    sph_mem_free(&w->alloc, w->drains);
    sph_mem_free(&w->alloc, w->events);
    sph_mem_free(&w->alloc, w->em_scratch);
    w->emitters = NULL;
    w->drains = NULL;
    w->events = NULL;
    w->em_scratch = NULL;
}

void sph_event_record(sph_world *w, uint32_t r, uint32_t s)
{
    if (w->event_count >= w->def.removal_event_capacity) {
        w->events_step_dropped++;
        w->stats.events_dropped++;
        return;
    }
    sph_removal_event *e = &w->events[w->event_count++];
    e->id = w->rank_id[r];
    e->reason = w->ev_reason;
    e->source = w->ev_source;
    e->user_value = w->pd_user ? w->pd_user[r] : 0u;
    for (int k = 0; k < 3; ++k)
        e->position[k] = s == UINT32_MAX ? NAN : k < w->dim ? w->x[(size_t)w->dim * s + (size_t)k] : 0.0f;
}

sph_status sph_world_removal_events(const sph_world *w, const sph_removal_event **out_events,
                                    uint32_t *out_count, uint64_t *out_dropped)
{
    if (!w) return SPH_ERR_MISUSE;
    if (out_events) *out_events = w->events;
    if (out_count) *out_count = w->event_count;
    if (out_dropped) *out_dropped = w->events_step_dropped;
    return SPH_OK;
}

/* ---- emitters ------------------------------------------------------------ */

sph_emitter_def sph_emitter_def_default(void)
{
    sph_emitter_def d;
    memset(&d, 0, sizeof d);
    d.shape = SPH_EMITTER_POINT;
    d.axis[1] = 1.0f;
    d.half_length = 0.1f;
    d.radius = 0.1f;
    for (int k = 0; k < 3; ++k) d.half_extents[k] = 0.1f;
    d.rate = 100.0f;
    d.rate_unit = SPH_RATE_PARTICLES;
    d.color = SPH_COLOR_DEFAULT;
    d.user_value = 0u;
    d.lifetime = INFINITY;
    d.internal_cookie = EMITTER_COOKIE;
    return d;
}

static int inside_domain(const sph_world *w, const float *p)
{
    for (int d = 0; d < w->dim; ++d)
        if (!(p[d] >= w->def.domain_min[d] && p[d] <= w->def.domain_max[d])) return 0;
    return 1;
}

/* Two unit vectors orthogonal to the unit vector n (3D). */
static void tangents(const float n[3], float t1[3], float t2[3])
{
    const float a[3] = {fabsf(n[0]) < 0.9f ? 1.0f : 0.0f, fabsf(n[0]) < 0.9f ? 0.0f : 1.0f, 0.0f};
    t1[0] = n[1] * a[2] - n[2] * a[1];
    t1[1] = n[2] * a[0] - n[0] * a[2];
    t1[2] = n[0] * a[1] - n[1] * a[0];
    const float l = sqrtf(t1[0] * t1[0] + t1[1] * t1[1] + t1[2] * t1[2]);
    for (int k = 0; k < 3; ++k) t1[k] /= l;
    t2[0] = n[1] * t1[2] - n[2] * t1[1];
    t2[1] = n[2] * t1[0] - n[0] * t1[2];
    t2[2] = n[0] * t1[1] - n[1] * t1[0];
}

/* The emitter's spots relative to its position, on a lattice at spacing dx
 * centred on it; out may be NULL (count only). Returns the count, or
 * UINT32_MAX past EMITTER_MAX_SPOTS. */
static uint32_t make_spots(const sph_world *w, const sph_emitter_def *e, float *out)
{
    const int dim = w->dim;
    const float dx = w->dx;
    uint32_t m = 0;
#define EMIT_SPOT(px, py, pz)                                                                                \
    do {                                                                                                     \
        if (m >= EMITTER_MAX_SPOTS) return UINT32_MAX;                                                       \
        if (out) {                                                                                           \
            out[(size_t)dim * m] = (px);                                                                     \
            out[(size_t)dim * m + 1] = (py);                                                                 \
            if (dim == 3) out[(size_t)dim * m + 2] = (pz);                                                   \
        }                                                                                                    \
        ++m;                                                                                                 \
    } while (0)
    if (e->shape == SPH_EMITTER_POINT) {
        EMIT_SPOT(0.0f, 0.0f, 0.0f);
        return m;
    }
    float n[3] = {e->axis[0], e->axis[1], dim == 3 ? e->axis[2] : 0.0f};
    const float nl = sqrtf(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int k = 0; k < 3; ++k) n[k] /= nl;
    if (e->shape == SPH_EMITTER_LINE) {
        const double c = floor(2.0 * (double)e->half_length / (double)dx + LATTICE_SLACK);
        if (c > EMITTER_MAX_SPOTS) return UINT32_MAX;
        const int cnt = (int)c + 1;
        for (int j = 0; j < cnt; ++j) {
            const float t = dx * ((float)j - 0.5f * (float)(cnt - 1));
            EMIT_SPOT(t * n[0], t * n[1], 0.0f);
        }
        return m;
    }
    if (e->shape == SPH_EMITTER_DISC && dim == 3) { /* flat, facing n */
        float t1[3], t2[3];
        tangents(n, t1, t2);
        const double rc = floor((double)e->radius / (double)dx + LATTICE_SLACK);
        if (rc * rc * 4.0 > EMITTER_MAX_SPOTS) return UINT32_MAX;
        const int r = (int)rc;
        for (int i = -r; i <= r; ++i)
            for (int j = -r; j <= r; ++j) {
                const float a = dx * (float)i, b = dx * (float)j;
                const float rr = e->radius * (1.0f + (float)LATTICE_SLACK);
                if (a * a + b * b > rr * rr) continue;
                EMIT_SPOT(a * t1[0] + b * t2[0], a * t1[1] + b * t2[1], a * t1[2] + b * t2[2]);
            }
        return m;
    }
    /* a 2D disc, or a box: an axis-aligned lattice */
    double half[3];
    for (int k = 0; k < 3; ++k)
        half[k] = e->shape == SPH_EMITTER_DISC ? (double)e->radius : (double)e->half_extents[k];
    int cnt[3] = {1, 1, 1};
    double total = 1.0;
    for (int k = 0; k < dim; ++k) {
        const double c = floor(2.0 * half[k] / (double)dx + LATTICE_SLACK) + 1.0;
        total *= c;
        if (total > 4.0 * EMITTER_MAX_SPOTS) return UINT32_MAX;
        cnt[k] = (int)c;
    }
    for (int l = 0; l < cnt[2]; ++l)
        for (int j = 0; j < cnt[1]; ++j)
            for (int i = 0; i < cnt[0]; ++i) {
                const float p[3] = {dx * ((float)i - 0.5f * (float)(cnt[0] - 1)),
                                    dx * ((float)j - 0.5f * (float)(cnt[1] - 1)),
                                    dim == 3 ? dx * ((float)l - 0.5f * (float)(cnt[2] - 1)) : 0.0f};
                const float r = e->radius * (1.0f + (float)LATTICE_SLACK);
                if (e->shape == SPH_EMITTER_DISC && p[0] * p[0] + p[1] * p[1] > r * r) continue;
                EMIT_SPOT(p[0], p[1], p[2]);
            }
#undef EMIT_SPOT
    return m;
}

static sph_status check_velocity(const sph_world *w, const char *fn, const float v[3])
{
    if (!sph_all_finite(v, (size_t)w->dim))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "velocity NaN/Inf");
    if (!(sph_norm(v, (size_t)w->dim) <= SPH_MAX_SPEED))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "speed over SPH_MAX_SPEED (%g m/s)",
                        (double)SPH_MAX_SPEED);
    return SPH_OK;
}

static sph_status check_rate(const sph_world *w, const char *fn, float rate)
{
    if (!isfinite(rate)) return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "rate is NaN/Inf");
    if (!(rate > 0.0f) || !(rate <= 1e9f))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "rate %g must be in (0, 1e9]", (double)rate);
    return SPH_OK;
}

static sph_status check_emitter(const sph_world *w, const char *fn, const sph_emitter_def *e, uint32_t *spots)
{
    const size_t d = (size_t)w->dim;
    if (e->internal_cookie != EMITTER_COOKIE)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "def not from sph_emitter_def_default()");
    if (!sph_all_finite(e->position, d) || !sph_all_finite(e->axis, d) || !isfinite(e->half_length) ||
        !isfinite(e->radius) || !sph_all_finite(e->half_extents, d) || isnan(e->lifetime))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in the emitter def");
    sph_status st = check_rate(w, fn, e->rate);
    if (st == SPH_OK) st = check_velocity(w, fn, e->velocity);
    if (st != SPH_OK) return st;
    if ((unsigned)e->shape > SPH_EMITTER_BOX || (unsigned)e->rate_unit > SPH_RATE_VOLUME)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "unknown shape %d or rate_unit %d",
                        (int)e->shape, (int)e->rate_unit);
    if (e->shape == SPH_EMITTER_LINE && w->dim == 3)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "SPH_EMITTER_LINE is 2D only");
    if ((e->shape == SPH_EMITTER_LINE || (e->shape == SPH_EMITTER_DISC && w->dim == 3)) &&
        !(sph_norm(e->axis, d) > 0.0))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "axis is zero");
    if ((e->shape == SPH_EMITTER_LINE && !(e->half_length > 0.0f)) ||
        (e->shape == SPH_EMITTER_DISC && !(e->radius > 0.0f)))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "half_length / radius must be > 0");
    for (size_t k = 0; e->shape == SPH_EMITTER_BOX && k < d; ++k)
        if (!(e->half_extents[k] > 0.0f))
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "half_extents must be > 0");
    if (!(e->lifetime > 0.0f) || (!isinf(e->lifetime) && !w->pd_expire))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "lifetime %g must be > 0, and a finite one needs SPH_PARTICLE_DATA_LIFETIME",
                        (double)e->lifetime);
    if (!inside_domain(w, e->position))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "position outside the domain");
    *spots = make_spots(w, e, NULL);
    if (*spots == UINT32_MAX || *spots == 0)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "the shape makes %s spots (at most %u)",
                        *spots ? "too many" : "no", (unsigned)EMITTER_MAX_SPOTS);
    return SPH_OK;
}

static double per_second(const sph_world *w, const sph_emitter_def *e)
{
    if (e->rate_unit == SPH_RATE_PARTICLES) return (double)e->rate;
    return (double)e->rate / pow((double)w->dx, (double)w->dim); /* one particle per dx^dim at rest */
}

sph_status sph_world_add_emitter(sph_world *w, const sph_emitter_def *def, sph_emitter_id *out_id)
{
    static const char *fn = "sph_world_add_emitter";
    if (!w) return SPH_ERR_MISUSE;
    if (!def) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "def is NULL");
    uint32_t spots = 0;
    sph_status st = check_emitter(w, fn, def, &spots);
    if (st != SPH_OK) return st;
    uint32_t slot = UINT32_MAX;
    for (uint32_t k = 0; k < w->def.emitter_capacity && slot == UINT32_MAX; ++k)
        if (!w->emitters[k].live) slot = k;
    if (slot == UINT32_MAX)
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "1 emitter asked; capacity %u (def.emitter_capacity), %u in use; nothing added",
                        (unsigned)w->def.emitter_capacity, (unsigned)w->def.emitter_capacity);
    const size_t d = (size_t)w->dim;
    if (!w->em_scratch) {
        w->em_scratch = (uint32_t *)sph_mem_alloc(&w->alloc, (size_t)w->cap * sizeof(uint32_t));
        if (!w->em_scratch) return sph_fail(&w->log, SPH_ERR_OUT_OF_MEMORY, fn, "no memory for the scratch");
    }
    float *spot = (float *)sph_mem_alloc(&w->alloc, (size_t)spots * d * sizeof(float));
    float *stage =
        (float *)sph_mem_alloc(&w->alloc, (size_t)spots * EMITTER_MAX_LAYERS * (2 * d + 3) * sizeof(float));
    if (!spot || !stage) {
        sph_mem_free(&w->alloc, spot);
        sph_mem_free(&w->alloc, stage);
        return sph_fail(&w->log, SPH_ERR_OUT_OF_MEMORY, fn, "no memory for %u spots", (unsigned)spots);
    }
    make_spots(w, def, spot);
    sph_emitter_slot *e = &w->emitters[slot];
    const uint32_t generation = e->generation;
    memset(e, 0, sizeof *e);
    e->generation = generation;
    e->def = *def;
    e->live = 1;
    e->enabled = 1;
    e->spots = spots;
    e->spot = spot;
    e->stage = stage;
    e->per_second = per_second(w, def);
    e->info.spots = spots;
    e->info.enabled = 1;
    w->emitter_live++;
    if (out_id) *out_id = make_id(slot, generation);
    return SPH_OK;
}

static sph_emitter_slot *find_emitter(const sph_world *w, const char *fn, sph_emitter_id id)
{
    const uint32_t s = emitter_slot(w, id);
    if (s == UINT32_MAX) {
        sph_fail(&w->log, SPH_ERR_NOT_FOUND, fn, "emitter %u is not live", (unsigned)id);
        return NULL;
    }
    return &w->emitters[s];
}

sph_status sph_world_remove_emitter(sph_world *w, sph_emitter_id id)
{
    if (!w) return SPH_ERR_MISUSE;
    sph_emitter_slot *e = find_emitter(w, "sph_world_remove_emitter", id);
    if (!e) return SPH_ERR_NOT_FOUND;
    emitter_release(w, e);
    e->live = 0;
    e->generation++;
    w->emitter_live--;
    return SPH_OK;
}

sph_status sph_world_set_emitter_pose(sph_world *w, sph_emitter_id id, const float position[3],
                                      const float velocity[3])
{
    static const char *fn = "sph_world_set_emitter_pose";
    if (!w) return SPH_ERR_MISUSE;
    sph_emitter_slot *e = find_emitter(w, fn, id);
    if (!e) return SPH_ERR_NOT_FOUND;
    if (position && !sph_all_finite(position, (size_t)w->dim))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "position NaN/Inf");
    if (position && !inside_domain(w, position))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "position outside the domain");
    if (velocity) {
        const sph_status st = check_velocity(w, fn, velocity);
        if (st != SPH_OK) return st;
    }
    if (position) memcpy(e->def.position, position, (size_t)w->dim * sizeof(float));
    if (velocity) memcpy(e->def.velocity, velocity, (size_t)w->dim * sizeof(float));
    return SPH_OK;
}

sph_status sph_world_set_emitter_rate(sph_world *w, sph_emitter_id id, float rate, int enabled)
{
    static const char *fn = "sph_world_set_emitter_rate";
    if (!w) return SPH_ERR_MISUSE;
    sph_emitter_slot *e = find_emitter(w, fn, id);
    if (!e) return SPH_ERR_NOT_FOUND;
    const sph_status st = check_rate(w, fn, rate);
    if (st != SPH_OK) return st;
    if (enabled != 0 && enabled != 1)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "enabled must be 0 or 1");
    e->def.rate = rate;
    e->per_second = per_second(w, &e->def);
    e->enabled = (uint32_t)enabled;
    e->info.enabled = enabled;
    if (!enabled) e->owed = 0.0;
    return SPH_OK;
}

sph_status sph_world_get_emitter_info(const sph_world *w, sph_emitter_id id, sph_emitter_info *out)
{
    static const char *fn = "sph_world_get_emitter_info";
    if (!w) return SPH_ERR_MISUSE;
    if (!out) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "out is NULL");
    const sph_emitter_slot *e = find_emitter(w, fn, id);
    if (!e) return SPH_ERR_NOT_FOUND;
    *out = e->info;
    return SPH_OK;
}

/* Places what the emitter owes at its free spots (one particle a spot). */
static uint32_t run_emitter(sph_world *w, sph_emitter_slot *e, double step_time)
{
    const int dim = w->dim;
    const size_t d = (size_t)dim;
    e->owed += e->per_second * step_time;
    /* layers: the places a step has along the velocity from each spot, at
     * least a spacing apart */
    const float speed = (float)sph_norm(e->def.velocity, d);
    const double reach = (double)speed * step_time;
    double lf = floor(reach / (double)w->dx);
    if (lf < 1.0) lf = 1.0;
    if (lf > EMITTER_MAX_LAYERS) lf = EMITTER_MAX_LAYERS;
    const uint32_t layers = (uint32_t)lf, places = e->spots * layers;
    if (places == 0) return 0; /* an emitter without spots places nothing */
    uint32_t want = e->owed >= (double)places ? places : (uint32_t)e->owed;
    if (want == 0) return 0;
    const uint32_t room = w->cap - w->n;
    if (want > room) {
        const uint32_t lost = want - room;
        e->info.capacity_dropped += lost;
        w->stats.emit_dropped += lost;
        e->owed -= (double)lost;
        if (!w->emit_cap_warned)
            sph_log(&w->log, SPH_LOG_WARN,
                    "sph_world_step: an emitter dropped %u particle(s): def.particle_capacity %u is full",
                    (unsigned)lost, (unsigned)w->cap);
        w->emit_cap_warned = 1;
        want = room;
    }
    /* the live particles near the emitter, once (positions are on the host) */
    const float clear = EMITTER_CLEARANCE * w->dx, clear2 = clear * clear;
    float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (int k = 0; k < dim; ++k) lo[k] = hi[k] = e->def.position[k];
    const float stride = layers > 1 ? (float)(step_time / (double)layers) : 0.0f; /* s between layers */
    for (uint32_t m = 0; m < e->spots; ++m)
        for (int k = 0; k < dim; ++k) {
            const float p = e->def.position[k] + e->spot[d * m + (size_t)k];
            const float q = p + e->def.velocity[k] * stride * (float)(layers - 1);
            lo[k] = fminf(lo[k], fminf(p, q) - clear);
            hi[k] = fmaxf(hi[k], fmaxf(p, q) + clear);
        }
    uint32_t near = 0;
    for (uint32_t s = 0; s < w->n; ++s) {
        const float *x = w->x + d * s;
        int in = 1;
        for (int k = 0; k < dim; ++k) in &= x[k] >= lo[k] && x[k] <= hi[k];
        if (in) w->em_scratch[near++] = s;
    }
    const size_t cap_places = (size_t)e->spots * EMITTER_MAX_LAYERS;
    float *pos = e->stage, *vel = e->stage + d * cap_places;
    uint32_t *user = (uint32_t *)(void *)(vel + d * cap_places), *color = user + cap_places;
    float *life = (float *)(void *)(color + cap_places);
    uint32_t placed = 0, walled = 0, next = e->cursor % places;
    const uint32_t start = next;
    for (uint32_t tried = 0; tried < places && placed < want; ++tried) {
        const uint32_t pl = (start + tried) % places, m = pl % e->spots, layer = pl / e->spots;
        float p[3] = {0, 0, 0};
        for (int k = 0; k < dim; ++k)
            p[k] =
                e->def.position[k] + e->spot[d * m + (size_t)k] + e->def.velocity[k] * stride * (float)layer;
        if (!inside_domain(w, p)) continue;
        int blocked = 0;
        for (uint32_t c = 0; c < near && !blocked; ++c) {
            float r2 = 0.0f;
            for (int k = 0; k < dim; ++k) {
                const float dd = w->x[d * w->em_scratch[c] + (size_t)k] - p[k];
                r2 += dd * dd;
            }
            blocked = r2 < clear2;
        }
        for (uint32_t c = 0; c < placed && !blocked; ++c) {
            float r2 = 0.0f;
            for (int k = 0; k < dim; ++k) {
                const float dd = pos[d * c + (size_t)k] - p[k];
                r2 += dd * dd;
            }
            blocked = r2 < clear2;
        }
        if (blocked) continue;
        if (w->nb && sph_particles_overlaps_boundary(w, p)) { /* a wall runs through it */
            ++walled;
            continue;
        }
        memcpy(pos + d * placed, p, d * sizeof(float));
        memcpy(vel + d * placed, e->def.velocity, d * sizeof(float));
        user[placed] = e->def.user_value;
        color[placed] = e->def.color;
        life[placed] = e->def.lifetime;
        ++placed;
        next = (pl + 1) % places; /* the next step starts after the last place used */
    }
    e->cursor = next;
    e->info.wall_rejected += walled;
    uint32_t added = 0;
    if (placed) {
        const sph_particle_attrs attrs = {w->pd_user ? user : NULL, w->pd_color ? color : NULL,
                                          w->pd_expire ? life : NULL};
        if (sph_particles_add(w, "sph_world_step (emitter)", placed, pos, vel, &attrs, NULL, &added) !=
            SPH_OK)
            added = 0; /* logged; cannot happen with checked spots */
    }
    e->owed -= (double)placed;
    e->info.emitted += added;
    if (e->owed > (double)places) { /* one step's places wait, the rest is dropped */
        const double lost = floor(e->owed - (double)places);
        e->info.blocked += (uint64_t)lost;
        w->stats.emit_dropped += (uint64_t)lost;
        e->owed -= lost;
    }
    return added;
}

/* ---- drains -------------------------------------------------------------- */

sph_drain_def sph_drain_def_default(void)
{
    sph_drain_def d;
    memset(&d, 0, sizeof d);
    d.shape = SPH_DRAIN_BOX;
    for (int k = 0; k < 3; ++k) {
        d.min[k] = -0.1f;
        d.max[k] = 0.1f;
    }
    d.radius = 0.1f;
    d.internal_cookie = DRAIN_COOKIE;
    return d;
}

sph_status sph_world_add_drain(sph_world *w, const sph_drain_def *def, sph_drain_id *out_id)
{
    static const char *fn = "sph_world_add_drain";
    if (!w) return SPH_ERR_MISUSE;
    if (!def) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "def is NULL");
    const size_t d = (size_t)w->dim;
    if (def->internal_cookie != DRAIN_COOKIE)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "def not from sph_drain_def_default()");
    if ((unsigned)def->shape > SPH_DRAIN_CIRCLE)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "unknown shape %d", (int)def->shape);
    if (!sph_all_finite(def->min, d) || !sph_all_finite(def->max, d) || !sph_all_finite(def->center, d) ||
        !isfinite(def->radius))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in the drain def");
    for (size_t k = 0; def->shape == SPH_DRAIN_BOX && k < d; ++k)
        if (!(def->max[k] > def->min[k]))
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "max[%u] must be > min[%u]", (unsigned)k,
                            (unsigned)k);
    if (def->shape == SPH_DRAIN_CIRCLE && !(def->radius > 0.0f))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "radius must be > 0");
    uint32_t slot = UINT32_MAX;
    for (uint32_t k = 0; k < w->def.drain_capacity && slot == UINT32_MAX; ++k)
        if (!w->drains[k].live) slot = k;
    if (slot == UINT32_MAX)
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "1 drain asked; capacity %u (def.drain_capacity), %u in use; nothing added",
                        (unsigned)w->def.drain_capacity, (unsigned)w->def.drain_capacity);
    sph_drain_slot *dr = &w->drains[slot];
    const uint32_t generation = dr->generation;
    memset(dr, 0, sizeof *dr);
    dr->generation = generation;
    dr->def = *def;
    dr->live = 1;
    w->drain_live++;
    if (out_id) *out_id = make_id(slot, generation);
    return SPH_OK;
}

sph_status sph_world_remove_drain(sph_world *w, sph_drain_id id)
{
    if (!w) return SPH_ERR_MISUSE;
    const uint32_t s = drain_slot(w, id);
    if (s == UINT32_MAX)
        return sph_fail(&w->log, SPH_ERR_NOT_FOUND, "sph_world_remove_drain", "drain %u is not live",
                        (unsigned)id);
    w->drains[s].live = 0;
    w->drains[s].generation++;
    w->drain_live--;
    return SPH_OK;
}

sph_status sph_world_get_drain_count(const sph_world *w, sph_drain_id id, uint64_t *out_removed)
{
    static const char *fn = "sph_world_get_drain_count";
    if (!w) return SPH_ERR_MISUSE;
    if (!out_removed) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "out_removed is NULL");
    const uint32_t s = drain_slot(w, id);
    if (s == UINT32_MAX)
        return sph_fail(&w->log, SPH_ERR_NOT_FOUND, fn, "drain %u is not live", (unsigned)id);
    *out_removed = w->drains[s].removed;
    return SPH_OK;
}

static int in_drain(const sph_drain_def *dr, int dim, const float *x)
{
    if (dr->shape == SPH_DRAIN_BOX) {
        for (int k = 0; k < dim; ++k)
            if (!(x[k] >= dr->min[k] && x[k] <= dr->max[k])) return 0;
        return 1;
    }
    float r2 = 0.0f;
    for (int k = 0; k < dim; ++k) r2 += (x[k] - dr->center[k]) * (x[k] - dr->center[k]);
    return r2 <= dr->radius * dr->radius;
}

/* Removes what lies in drain k; returns how many. */
static uint32_t run_drain(sph_world *w, uint32_t k)
{
    sph_drain_slot *dr = &w->drains[k];
    const size_t d = (size_t)w->dim;
    uint32_t inside = 0;
    for (uint32_t s = 0; s < w->n; ++s) inside += in_drain(&dr->def, w->dim, w->x + d * s);
    if (!inside) return 0;
    memset(w->slot_map, 0, (size_t)w->n * sizeof(uint32_t));
    for (uint32_t s = 0; s < w->n; ++s)
        if (in_drain(&dr->def, w->dim, w->x + d * s)) w->slot_map[s] = UINT32_MAX;
    w->ev_reason = w->events ? (uint32_t)SPH_REMOVED_DRAIN : 0u;
    w->ev_source = make_id(k, dr->generation);
    const uint32_t removed = sph_particles_compact(w);
    w->ev_source = 0;
    dr->removed += removed;
    return removed;
}

/* ---- the end of a step ---------------------------------------------------- */

void sph_game_end_step(sph_world *w, double step_time)
{
    if (w->contacts) sph_contacts_end_step(w); /* the bodies as the substeps left them */
    const uint32_t ev_on = w->events ? 1u : 0u;
    if (ev_on) sph_backend_sync_to_host(w, 0u); /* a device's removals are found (and recorded) now */
    w->ev_reason = ev_on ? (uint32_t)SPH_REMOVED_LIFETIME : 0u;
    w->stats.expired = sph_pd_expire(w); /* a branch when no particle has a lifetime */
    w->stats.expired_total += w->stats.expired;
    w->stats.drained = 0;
    w->stats.emitted = 0;
    if (w->drain_live || w->emitter_live) {
        uint32_t changed = 0;
        sph_backend_sync_to_host(w, SPH_FIELD_ALL);
        for (uint32_t k = 0; k < w->def.drain_capacity; ++k)
            if (w->drains[k].live) w->stats.drained += run_drain(w, k);
        changed += w->stats.drained;
        w->ev_reason = 0;
        if (changed) sph_backend_host_changed(w);
        for (uint32_t k = 0; k < w->def.emitter_capacity; ++k)
            if (w->emitters[k].live && w->emitters[k].enabled)
                w->stats.emitted += run_emitter(w, &w->emitters[k], step_time);
        w->stats.drained_total += w->stats.drained;
        w->stats.emitted_total += w->stats.emitted;
    }
    w->ev_reason = 0;
}
