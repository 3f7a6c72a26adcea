/* SPDX-License-Identifier: MIT */
/* Snapshots: the world's particles and boundary in a caller buffer, so a
 * game can save and restore a world.
 *
 * Format (version 3), all integers and floats little-endian, floats as
 * IEEE-754 binary32 (f64: binary64) bit patterns:
 *   u32 magic "SPHS" (0x53485053), u32 version, u32 dim, u32 kernel,
 *   f32 spacing, f32 support radius, f32 rest density,
 *   u32 n, u32 nb, u32 next_id, u32 data (sph_particle_data bits saved),
 *   u64 steps, u64 removed_out_of_domain, u64 speed_clamped, f64 simulated_time,
 *   n x (u32 id, dim x f32 x, dim x f32 v, f32 rho, f32 p)   in slot order
 *   n x u32 rank_slot                                         (id order)
 *   n x u32 user value, if data has SPH_PARTICLE_DATA_USER    (id order)
 *   n x u32 colour, if SPH_PARTICLE_DATA_COLOR                (id order)
 *   n x f64 expiry time, if SPH_PARTICLE_DATA_LIFETIME        (id order)
 *   nb x (dim x f32)                                          boundary samples
 *   f32 DFSPH substep factor, f32 its iterations' running mean  (version 3)
 *   u32 CRC-32 (IEEE 802.3, reflected 0xEDB88320) of every byte before it.
 * Version 1 is version 2 without the data word and sections, version 2 is
 * version 3 without the DFSPH pair (sph_dfsph_adapt_dt's state: a loaded
 * world then starts at 1 and 0); both load too.
 * Slot order and ranks are kept so a loaded world steps bitwise like the
 * saved one. The def is not stored (the header's fields must match the
 * loading world's): its periodic axes are the loading world's, and loaded
 * positions are wrapped into its period (a periodic world's own positions
 * already are, so its round trip stays bitwise). CRC-32 is written here (ten lines) so the library keeps to
 * libc and libm alone. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

#define SNAP_MAGIC 0x53485053u
#define SNAP_VERSION 3u
#define SNAP_HEADER_V1 (4 * 10 + 8 * 4)
#define SNAP_HEADER(version) (SNAP_HEADER_V1 + ((version) >= 2u ? 4 : 0))
/* A loaded speed above this is absurd, not a world's: every world's speed
 * guard is at most SPH_MAX_SPEED (a body's push can add its own speed on
 * top for a substep, hence the wide margin). Its square stays far inside
 * float, so the step cannot overflow on it. */
#define SNAP_MAX_SPEED (1000.0 * (double)SPH_MAX_SPEED)

static uint32_t crc32_update(uint32_t crc, const unsigned char *p, size_t n)
{
    crc = ~crc;
    for (size_t i = 0; i < n; ++i) {
        crc ^= p[i];
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

typedef struct writer {
    unsigned char *p;
} writer;

static void put_u32(writer *wr, uint32_t v)
{
    for (int i = 0; i < 4; ++i) *wr->p++ = (unsigned char)(v >> (8 * i));
}
static void put_u64(writer *wr, uint64_t v)
{
    for (int i = 0; i < 8; ++i) *wr->p++ = (unsigned char)(v >> (8 * i));
}
static void put_f32(writer *wr, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    put_u32(wr, u);
}
static void put_f64(writer *wr, double f)
{
    uint64_t u;
    memcpy(&u, &f, 8);
    put_u64(wr, u);
}

typedef struct reader {
    const unsigned char *p;
} reader;

static uint32_t get_u32(reader *rd)
{
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= (uint32_t)*rd->p++ << (8 * i);
    return v;
}
static uint64_t get_u64(reader *rd)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= (uint64_t)*rd->p++ << (8 * i);
    return v;
}
static float get_f32(reader *rd)
{
    uint32_t u = get_u32(rd);
    float f;
    memcpy(&f, &u, 4);
    return f;
}
static double get_f64(reader *rd)
{
    uint64_t u = get_u64(rd);
    double f;
    memcpy(&f, &u, 8);
    return f;
}

/* Bytes per particle of the game data sections for these data bits. */
static size_t data_bytes(uint32_t data)
{
    return (data & SPH_PARTICLE_DATA_USER ? 4u : 0u) + (data & SPH_PARTICLE_DATA_COLOR ? 4u : 0u) +
           (data & SPH_PARTICLE_DATA_LIFETIME ? 8u : 0u);
}

static size_t snapshot_size(uint32_t version, uint32_t dim, uint32_t n, uint32_t nb, uint32_t data)
{
    const size_t particle = 4u * (1u + 2u * dim + 2u + 1u); /* id, x, v, rho, p, rank_slot */
    return SNAP_HEADER(version) + (size_t)n * (particle + data_bytes(data)) + (size_t)nb * 4u * dim +
           (version >= 3u ? 8u : 0u) + 4u;
}

/* The data bits this world has arrays for. */
static uint32_t world_data(const sph_world *w)
{
    return (w->pd_user ? (uint32_t)SPH_PARTICLE_DATA_USER : 0u) |
           (w->pd_color ? (uint32_t)SPH_PARTICLE_DATA_COLOR : 0u) |
           (w->pd_expire ? (uint32_t)SPH_PARTICLE_DATA_LIFETIME : 0u);
}

sph_status sph_world_save(const sph_world *w, void *buffer, size_t capacity, size_t *out_size)
{
    static const char *fn = "sph_world_save";
    if (!w) return SPH_ERR_MISUSE;
    const uint32_t data = world_data(w);
    const size_t need =
        snapshot_size(SNAP_VERSION, (uint32_t)w->dim, w->n, w->nb_static, data); /* bodies are the host's */
    if (out_size) *out_size = need;
    if (!buffer || capacity < need)
        return sph_fail(&w->log, SPH_ERR_BUFFER_TOO_SMALL, fn, "snapshot needs %lu bytes, buffer has %lu",
                        (unsigned long)need, (unsigned long)capacity);
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    const size_t d = (size_t)w->dim;
    writer wr = {(unsigned char *)buffer};
    put_u32(&wr, SNAP_MAGIC);
    put_u32(&wr, SNAP_VERSION);
    put_u32(&wr, (uint32_t)w->dim);
    put_u32(&wr, (uint32_t)w->def.kernel);
    put_f32(&wr, w->dx);
    put_f32(&wr, w->h);
    put_f32(&wr, w->rho0);
    put_u32(&wr, w->n);
    put_u32(&wr, w->nb_static);
    put_u32(&wr, w->next_id);
    put_u32(&wr, data);
    put_u64(&wr, w->stats.steps);
    put_u64(&wr, w->stats.removed_out_of_domain);
    put_u64(&wr, w->stats.speed_clamped);
    put_f64(&wr, w->stats.simulated_time);
    for (uint32_t s = 0; s < w->n; ++s) {
        put_u32(&wr, w->id[s]);
        for (size_t k = 0; k < d; ++k) put_f32(&wr, w->x[d * s + k]);
        for (size_t k = 0; k < d; ++k) put_f32(&wr, w->v[d * s + k]);
        put_f32(&wr, w->rho[s]);
        put_f32(&wr, w->p[s]);
    }
    for (uint32_t r = 0; r < w->n; ++r) put_u32(&wr, w->rank_slot[r]);
    for (uint32_t r = 0; w->pd_user && r < w->n; ++r) put_u32(&wr, w->pd_user[r]);
    for (uint32_t r = 0; w->pd_color && r < w->n; ++r) put_u32(&wr, w->pd_color[r]);
    for (uint32_t r = 0; w->pd_expire && r < w->n; ++r) put_f64(&wr, w->pd_expire[r]);
    for (size_t k = 0; k < (size_t)w->nb_static * d; ++k) put_f32(&wr, w->bx_insert[k]);
    put_f32(&wr, w->dfsph_dt_scale);
    put_f32(&wr, w->dfsph_iter_avg);
    put_u32(&wr, crc32_update(0u, (const unsigned char *)buffer, need - 4u));
    return SPH_OK;
}

static int same_bits(float a, float b)
{
    uint32_t ua, ub;
    memcpy(&ua, &a, sizeof ua);
    memcpy(&ub, &b, sizeof ub);
    return ua == ub;
}

sph_status sph_world_load(sph_world *w, const void *buffer, size_t size)
{
    static const char *fn = "sph_world_load";
    if (!w) return SPH_ERR_MISUSE;
    if (!buffer) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "buffer is NULL");
    if (size < SNAP_HEADER_V1 + 4u)
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "%lu bytes is shorter than a header",
                        (unsigned long)size);
    reader rd = {(const unsigned char *)buffer};
    const uint32_t magic = get_u32(&rd), version = get_u32(&rd), dim = get_u32(&rd), kernel = get_u32(&rd);
    const float dx = get_f32(&rd), h = get_f32(&rd), rho0 = get_f32(&rd);
    const uint32_t n = get_u32(&rd), nb = get_u32(&rd), next_id = get_u32(&rd);
    if (magic != SNAP_MAGIC || version < 1u || version > SNAP_VERSION)
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "not a version 1 to %u libsph snapshot",
                        SNAP_VERSION);
    if (size < SNAP_HEADER(version) + 4u)
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "%lu bytes is shorter than a header",
                        (unsigned long)size);
    const uint32_t data = version >= 2u ? get_u32(&rd) : 0u;
    if (data & ~(uint32_t)SPH_PARTICLE_DATA_ALL)
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "unknown data bits 0x%x", (unsigned)data);
    if (dim != 2u && dim != 3u)
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "dim %u in the header", (unsigned)dim);
    /* sizes are checked in 64 bits before anything is read past the header */
    if (n > (1u << 28) || nb > (1u << 28) || snapshot_size(version, dim, n, nb, data) != size)
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "size %lu does not match the header",
                        (unsigned long)size);
    reader tail = {(const unsigned char *)buffer + size - 4u};
    if (get_u32(&tail) != crc32_update(0u, (const unsigned char *)buffer, size - 4u))
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "checksum mismatch");
    if ((int)dim != w->dim || kernel != (uint32_t)w->def.kernel || !same_bits(dx, w->dx) ||
        !same_bits(h, w->h) || !same_bits(rho0, w->rho0))
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_MISMATCH, fn,
                        "saved by a world with other dim, kernel, spacing, radius or density");
    if (data & ~world_data(w))
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_MISMATCH, fn,
                        "the snapshot has particle data (0x%x) this world's def.particle_data (0x%x) lacks",
                        (unsigned)data, (unsigned)world_data(w));
    if (n > w->cap || nb > w->bcap_static)
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_MISMATCH, fn, "%u particles / %u samples exceed capacity",
                        (unsigned)n, (unsigned)nb);
    const uint64_t steps = get_u64(&rd), removed = get_u64(&rd), clamped = get_u64(&rd);
    const double sim_time = get_f64(&rd);
    if (!isfinite(sim_time) || sim_time < 0.0)
        return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "simulated time %g is not finite and >= 0",
                        sim_time);
    const size_t d = dim;
    /* Everything is validated in place before the world is touched: a
     * failed load leaves it as it was, scratch arrays included. Values a
     * world never holds are refused too (a speed of FLT_MAX would make every
     * later step fail): positions inside +-SPH_MAX_COORDINATE (every
     * domain is), speeds up to SNAP_MAX_SPEED. */
    reader body = rd;
    for (uint32_t s = 0; s < n; ++s) {
        const uint32_t id = get_u32(&body);
        if (id >= next_id)
            return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "particle %u: id %u >= next id",
                            (unsigned)s, (unsigned)id);
        float f[2 * 3 + 2]; /* x, v, rho, p */
        for (size_t k = 0; k < 2 * d + 2; ++k) f[k] = get_f32(&body);
        if (!sph_all_finite(f, 2 * d + 2))
            return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "particle %u: non-finite data",
                            (unsigned)s);
        for (size_t k = 0; k < d; ++k)
            if (!(fabsf(f[k]) <= SPH_MAX_COORDINATE))
                return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn,
                                "particle %u: coordinate %g beyond +-SPH_MAX_COORDINATE (%g m)", (unsigned)s,
                                (double)f[k], (double)SPH_MAX_COORDINATE);
        if (!(sph_norm(f + d, d) <= SNAP_MAX_SPEED))
            return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn,
                            "particle %u: speed %g m/s is absurd (> %g)", (unsigned)s, sph_norm(f + d, d),
                            SNAP_MAX_SPEED);
    }
    /* Ranks: slots below n whose ids strictly ascend, so no slot repeats
     * (it would repeat its id) and n of them are a permutation. */
    const unsigned char *ids_base = rd.p;
    const size_t rec = 4u * (1u + 2u * d + 2u);
    uint32_t prev_id = 0;
    for (uint32_t r = 0; r < n; ++r) {
        const uint32_t slot = get_u32(&body);
        if (slot >= n)
            return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "rank table is not a permutation");
        reader idr = {ids_base + rec * slot};
        const uint32_t id = get_u32(&idr);
        if (r > 0 && id <= prev_id)
            return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "ids are not ascending in rank order");
        prev_id = id;
    }
    const unsigned char *data_base = body.p;
    for (uint32_t r = 0; r < n && (data & SPH_PARTICLE_DATA_USER); ++r) (void)get_u32(&body);
    for (uint32_t r = 0; r < n && (data & SPH_PARTICLE_DATA_COLOR); ++r) (void)get_u32(&body);
    for (uint32_t r = 0; r < n && (data & SPH_PARTICLE_DATA_LIFETIME); ++r) {
        const double t = get_f64(&body); /* NaN never; INFINITY = no lifetime */
        if (isnan(t))
            return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "rank %u: expiry time is NaN",
                            (unsigned)r);
    }
    for (size_t k = 0; k < (size_t)nb * d; ++k)
        if (!isfinite(get_f32(&body)))
            return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn, "non-finite boundary sample");
    float dt_scale = 1.0f, iter_avg = 0.0f;
    if (version >= 3u) {
        dt_scale = get_f32(&body);
        iter_avg = get_f32(&body);
        if (!(dt_scale >= SPH_DFSPH_DT_SCALE_MIN && dt_scale <= 1.0f) ||
            !(iter_avg >= 0.0f && iter_avg <= 1e6f))
            return sph_fail(&w->log, SPH_ERR_SNAPSHOT_CORRUPT, fn,
                            "DFSPH substep factor %g or mean %g out of range", (double)dt_scale,
                            (double)iter_avg);
    }

    /* valid: replace the world's state. A device backend's host arrays are
     * a cache: fill it first, or the upload below (host_changed) would
     * fetch the device's old particles over the loaded ones. */
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    for (uint32_t s = 0; s < n; ++s) {
        w->id[s] = get_u32(&rd);
        for (size_t k = 0; k < d; ++k) w->x[d * s + k] = get_f32(&rd);
        if (w->grid.periodic) sph_grid_wrap_point(&w->grid, w->x + d * s); /* no-op for its own saves */
        for (size_t k = 0; k < d; ++k) w->v[d * s + k] = get_f32(&rd);
        w->rho[s] = get_f32(&rd);
        w->p[s] = get_f32(&rd);
    }
    for (uint32_t r = 0; r < n; ++r) {
        w->rank_slot[r] = get_u32(&rd);
        w->rank_id[r] = w->id[w->rank_slot[r]];
    }
    /* the game data: the snapshot's sections, else the defaults */
    reader dr = {data_base};
    w->pd_any_lifetime = 0;
    for (uint32_t r = 0; r < n; ++r) sph_pd_init(w, r, NULL, 0);
    for (uint32_t r = 0; r < n && (data & SPH_PARTICLE_DATA_USER); ++r) w->pd_user[r] = get_u32(&dr);
    for (uint32_t r = 0; r < n && (data & SPH_PARTICLE_DATA_COLOR); ++r) w->pd_color[r] = get_u32(&dr);
    for (uint32_t r = 0; r < n && (data & SPH_PARTICLE_DATA_LIFETIME); ++r) {
        w->pd_expire[r] = get_f64(&dr);
        if (!isinf(w->pd_expire[r])) w->pd_any_lifetime = 1;
    }
    rd.p = dr.p;
    sph_boundary_shift_bodies(w, nb); /* the world's bodies stay as they are */
    for (size_t k = 0; k < (size_t)nb * d; ++k) w->bx_insert[k] = get_f32(&rd);
    for (uint32_t k = 0; k < nb; ++k) {
        w->bbody_insert[k] = -1;
        w->bbeta_insert[k] = w->boundary_adhesion; /* factors are not in the format */
        for (size_t c = 0; c < d; ++c) w->bv_insert[d * k + c] = 0.0f;
    }
    memset(w->a, 0, (size_t)n * d * sizeof(float));
    w->n = n;
    w->nb = nb + w->nbs;
    w->nb_static = nb;
    w->next_id = next_id;
    w->stats.steps = steps;
    w->stats.removed_out_of_domain = removed;
    w->stats.speed_clamped = clamped;
    w->stats.simulated_time = sim_time;
    w->stats.particle_count = n;
    /* the coarse projection's last potential is not in the format: start it
     * afresh, as in a new world (its warm start and its reported pressure) */
    w->coarse.prev_valid = 0;
    w->coarse.to_pressure = 0.0f;
    w->dfsph_dt_scale = dt_scale;
    w->dfsph_iter_avg = iter_avg;
    sph_boundary_rebuild(w); /* also tells the backend the host arrays changed */
    sph_backend_host_changed(w);
    return SPH_OK;
}
