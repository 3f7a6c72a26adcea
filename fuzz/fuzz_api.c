/* SPDX-License-Identifier: MIT */
/* libFuzzer target: random sequences of API calls with random arguments
 * (NaN, huge and negative values included) and random snapshot bytes.
 * Any crash, sanitizer report or broken invariant is a finding.
 *
 *   make fuzz [FUZZ_SECONDS=60]   (clang -fsanitize=fuzzer,address,undefined)
 *
 * Regression inputs live in fuzz/corpus/ and are replayed by the test suite
 * through fuzz_replay.c. */
#include "sph.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct input {
    const uint8_t *p;
    size_t n;
} input;

static uint8_t take_u8(input *in)
{
    if (!in->n) return 0;
    in->n--;
    return *in->p++;
}

static uint32_t take_u32(input *in)
{
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= (uint32_t)take_u8(in) << (8 * i);
    return v;
}

/* A float that is usually sane but may be NaN, Inf, huge, tiny or negative. */
static float take_float(input *in)
{
    const uint8_t kind = take_u8(in);
    switch (kind % 8) {
    case 0: {
        uint32_t u = take_u32(in);
        float f;
        memcpy(&f, &u, sizeof f); /* any bit pattern */
        return f;
    }
    case 1: return (float)(int8_t)take_u8(in) * 1e3f;
    default: return (float)take_u8(in) / 255.0f - 0.1f; /* inside a unit tank */
    }
}

static void silent(sph_log_level level, const char *message, void *user)
{
    (void)level;
    (void)message;
    (void)user;
}

#define FZ_CAP 256
#define FZ_BCAP 2048

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    input in = {data, size};
    sph_world_def def = sph_world_def_default();
    def.dim = 2 + (take_u8(&in) & 1);
    def.particle_capacity = FZ_CAP;
    def.boundary_capacity = FZ_BCAP;
    def.particle_spacing = 0.05f;
    def.max_substeps = 8; /* keep each input fast */
    def.body_capacity = 4;
    def.body_sample_capacity = 1024;
    def.logger.fn = silent;
    def.kernel = (sph_kernel)(take_u8(&in) % 3);
    def.eos = (sph_eos)(take_u8(&in) % 2);
    def.particle_data = take_u8(&in) & (uint32_t)SPH_PARTICLE_DATA_ALL; /* issue 22: the game features */
    def.removal_event_capacity = take_u8(&in) & 15u;
    def.contact_event_capacity = take_u8(&in) & 15u;
    def.emitter_capacity = 2;
    def.drain_capacity = 2;
    sph_world *w = NULL;
    if (sph_world_create(&def, &w) != SPH_OK) abort(); /* a valid def must create */
    static float buf[3 * FZ_CAP * 2];
    static sph_particle_id ids[FZ_CAP * 2];
    static unsigned char snap[1 << 16];
    const int dim = def.dim;
    sph_body_id bodies[4] = {0, 0, 0, 0};
    uint32_t emitters[2] = {0, 0}, drains[2] = {0, 0};
    for (int op = 0; op < 64 && in.n; ++op) {
        const uint8_t code = take_u8(&in);
        switch (code % 16) {
        case 0: { /* add particles */
            uint32_t count = take_u8(&in) % 40;
            for (uint32_t i = 0; i < count * (uint32_t)dim; ++i) buf[i] = take_float(&in);
            float *vel = (take_u8(&in) & 1) ? buf + 3 * FZ_CAP : NULL;
            if (vel)
                for (uint32_t i = 0; i < count * (uint32_t)dim; ++i) vel[i] = take_float(&in);
            uint32_t before = sph_world_particle_count(w);
            sph_status st = sph_world_add_particles(w, count, buf, vel, NULL);
            if (st != SPH_OK && sph_world_particle_count(w) != before) abort(); /* refused whole */
            break;
        }
        case 1: {
            float a[3] = {take_float(&in), take_float(&in), take_float(&in)};
            float b[3] = {take_float(&in), take_float(&in), take_float(&in)};
            sph_world_add_box(w, a, b, NULL, NULL);
            break;
        }
        case 2: {
            float a[3] = {take_float(&in), take_float(&in), take_float(&in)};
            float b[3] = {take_float(&in), take_float(&in), take_float(&in)};
            sph_world_add_boundary_box(w, a, b, take_float(&in), take_u8(&in) & 1, NULL);
            break;
        }
        case 3: {
            uint32_t count = take_u8(&in) % 8;
            for (uint32_t i = 0; i < count * (uint32_t)dim; ++i) buf[i] = take_float(&in);
            sph_world_add_boundary_particles(w, count, buf);
            break;
        }
        case 4: {
            uint32_t count = take_u8(&in) % 8;
            for (uint32_t i = 0; i < count; ++i) ids[i] = take_u8(&in);
            sph_world_remove_particles(w, count, ids);
            break;
        }
        case 5:
        case 6: {
            sph_status st = sph_world_step(w, take_float(&in));
            sph_stats s;
            sph_world_get_stats(w, &s);
            if (st == SPH_OK && !(s.max_speed >= 0.0f && isfinite(s.kinetic_energy))) abort();
            break;
        }
        case 7: {
            sph_query q = {0};
            q.positions = buf;
            q.velocities = buf + 3 * FZ_CAP;
            q.ids = ids;
            q.capacity = take_u8(&in) & 1 ? FZ_CAP : take_u8(&in);
            uint32_t n = 0;
            if (sph_world_query(w, &q, &n) == SPH_OK)
                for (uint32_t i = 0; i < n * (uint32_t)dim; ++i)
                    if (!isfinite(buf[i])) abort(); /* no NaN ever reaches the user */
            float a[3] = {take_float(&in), take_float(&in), take_float(&in)};
            float b[3] = {take_float(&in), take_float(&in), take_float(&in)};
            sph_world_query_aabb(w, a, b, ids, take_u8(&in), &n);
            break;
        }
        case 8: sph_world_set_effects(w, take_u32(&in) & 3u); break;
        case 10: { /* add a body of any shape, any parameters */
            sph_body_def bd = sph_body_def_default();
            bd.shape = (sph_shape)(take_u8(&in) % 6); /* 5 is not a shape */
            for (int k = 0; k < 3; ++k) bd.half_extents[k] = take_float(&in);
            bd.radius = take_float(&in);
            bd.point_count = take_u8(&in) % 12;
            for (uint32_t i = 0; i < 3 * bd.point_count; ++i) buf[i] = take_float(&in);
            bd.points = (take_u8(&in) & 7) ? buf : NULL;
            bd.chain_loop = take_u8(&in) & 1;
            for (int k = 0; k < 3; ++k) bd.position[k] = take_float(&in);
            for (int k = 0; k < 4; ++k) bd.rotation[k] = take_float(&in);
            for (int k = 0; k < 3; ++k) bd.linear_velocity[k] = take_float(&in);
            bd.mass = (take_u8(&in) & 1) ? take_float(&in) : 0.0f;
            bd.inertia[0] = take_float(&in);
            bd.friction = take_float(&in);
            sph_stats before, after;
            sph_world_get_stats(w, &before);
            sph_body_id id = 0;
            sph_status st = sph_world_add_body(w, &bd, &id);
            sph_world_get_stats(w, &after);
            if (st != SPH_OK && after.boundary_count != before.boundary_count) abort(); /* refused whole */
            if (st == SPH_OK) bodies[take_u8(&in) & 3] = id;
            break;
        }
        case 11: { /* use a body: maybe stale, maybe never made */
            sph_body_id id = (take_u8(&in) & 7) ? bodies[take_u8(&in) & 3] : take_u32(&in);
            float a[4] = {take_float(&in), take_float(&in), take_float(&in), take_float(&in)};
            float f[3], t[3];
            switch (take_u8(&in) % 5) {
            case 0: sph_body_set_transform(w, id, a, (take_u8(&in) & 1) ? a : NULL); break;
            case 1: sph_body_set_velocity(w, id, a, a + 1); break;
            case 2:
                if (sph_body_get_force(w, id, f, t) == SPH_OK && (!isfinite(f[0]) || !isfinite(t[0])))
                    abort();
                break;
            case 3: sph_body_get_samples(w, id, buf, take_u8(&in) & 1 ? FZ_CAP : take_u8(&in), NULL); break;
            default: sph_world_remove_body(w, id); break;
            }
            break;
        }
        case 12: { /* an emitter of any def, or one used: maybe stale */
            sph_emitter_def e = sph_emitter_def_default();
            e.shape = (sph_emitter_shape)(take_u8(&in) % 5); /* 4 is not a shape */
            for (int k = 0; k < 3; ++k) e.position[k] = take_float(&in);
            for (int k = 0; k < 3; ++k) e.axis[k] = take_float(&in);
            e.half_length = take_float(&in);
            e.radius = take_float(&in);
            for (int k = 0; k < 3; ++k) e.half_extents[k] = take_float(&in);
            e.rate = take_float(&in);
            e.rate_unit = (sph_rate_unit)(take_u8(&in) % 3);
            for (int k = 0; k < 3; ++k) e.velocity[k] = take_float(&in);
            e.lifetime = (take_u8(&in) & 1) ? take_float(&in) : INFINITY;
            const uint8_t how = take_u8(&in) % 4;
            const uint32_t id = emitters[take_u8(&in) & 1];
            if (how == 0) {
                uint32_t nid = 0;
                if (sph_world_add_emitter(w, &e, &nid) == SPH_OK) emitters[take_u8(&in) & 1] = nid;
            } else if (how == 1) {
                sph_world_remove_emitter(w, id);
            } else if (how == 2) {
                sph_world_set_emitter_rate(w, id, take_float(&in), take_u8(&in) % 3);
            } else {
                sph_world_set_emitter_pose(w, id, e.position, (take_u8(&in) & 1) ? e.velocity : NULL);
            }
            break;
        }
        case 13: { /* a drain, or one removed; then the events */
            sph_drain_def d = sph_drain_def_default();
            d.shape = (sph_drain_shape)(take_u8(&in) % 3);
            for (int k = 0; k < 3; ++k) d.min[k] = take_float(&in);
            for (int k = 0; k < 3; ++k) d.max[k] = take_float(&in);
            for (int k = 0; k < 3; ++k) d.center[k] = take_float(&in);
            d.radius = take_float(&in);
            if (take_u8(&in) & 1) {
                uint32_t nid = 0;
                if (sph_world_add_drain(w, &d, &nid) == SPH_OK) drains[take_u8(&in) & 1] = nid;
            } else {
                sph_world_remove_drain(w, drains[take_u8(&in) & 1]);
            }
            const sph_removal_event *ev = NULL;
            uint32_t n = 0;
            sph_world_removal_events(w, &ev, &n, NULL);
            if (n > 15u || (n && !ev)) abort(); /* never past the buffer */
            const sph_contact_event *ce = NULL;
            sph_world_contact_events(w, &ce, &n, NULL);
            if (n > 15u || (n && !ce)) abort();
            break;
        }
        case 14: { /* pushes, velocities, data set by id */
            sph_push p;
            memset(&p, 0, sizeof p);
            p.shape = (sph_region_shape)(take_u8(&in) % 3);
            for (int k = 0; k < 3; ++k) p.center[k] = take_float(&in);
            p.radius = take_float(&in);
            for (int k = 0; k < 3; ++k) p.half_extents[k] = take_float(&in);
            p.radial = take_u8(&in) % 3;
            for (int k = 0; k < 3; ++k) p.direction[k] = take_float(&in);
            p.strength = take_float(&in);
            uint32_t hit = 0;
            sph_world_apply_push(w, &p, &hit);
            uint32_t count = take_u8(&in) % 8;
            for (uint32_t i = 0; i < count; ++i) ids[i] = take_u8(&in);
            for (uint32_t i = 0; i < count * (uint32_t)dim; ++i) buf[i] = take_float(&in);
            sph_world_set_particle_velocities(w, count, ids, buf);
            uint32_t vals[8];
            float life[8];
            for (uint32_t i = 0; i < count; ++i) {
                vals[i] = take_u32(&in);
                life[i] = take_float(&in);
            }
            const sph_particle_attrs at = {(take_u8(&in) & 1) ? vals : NULL, (take_u8(&in) & 1) ? vals : NULL,
                                           (take_u8(&in) & 1) ? life : NULL};
            sph_world_set_particle_attrs(w, count, ids, &at);
            break;
        }
        case 15: { /* a raycast and samples anywhere */
            float a[3] = {take_float(&in), take_float(&in), take_float(&in)};
            float b[3] = {take_float(&in), take_float(&in), take_float(&in)};
            sph_raycast_hit hit;
            if (sph_world_raycast(w, a, b, take_float(&in), &hit) == SPH_OK && hit.hit &&
                !(hit.fraction >= 0.0f && hit.fraction <= 1.0f))
                abort();
            uint32_t count = take_u8(&in) % 8;
            for (uint32_t i = 0; i < count * (uint32_t)dim; ++i) buf[i] = take_float(&in);
            static sph_field_sample fs[8];
            sph_world_sample_field(w, count, buf, fs);
            break;
        }
        case 9: { /* snapshot: save, maybe damage, load */
            size_t sz = 0;
            if (sph_world_save(w, snap, sizeof snap, &sz) == SPH_OK && sz > 0) {
                uint8_t flips = take_u8(&in) % 4;
                for (uint8_t k = 0; k < flips; ++k)
                    snap[take_u32(&in) % sz] ^= (unsigned char)(1u + take_u8(&in));
                size_t cut = (take_u8(&in) & 1) ? sz : take_u32(&in) % (sz + 1);
                sph_world_load(w, snap, cut);
            } else {
                size_t n = in.n < sizeof snap ? in.n : sizeof snap;
                memcpy(snap, in.p, n);
                sph_world_load(w, snap, n); /* raw bytes as a snapshot */
            }
            break;
        }
        }
    }
    sph_world_destroy(w);
    return 0;
}
