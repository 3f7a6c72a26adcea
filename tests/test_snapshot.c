/* SPDX-License-Identifier: MIT */
/* Snapshots: bitwise round trip (also after stepping on), every kind of
 * damaged or absurd snapshot refused with a status and the world unchanged,
 * and loads into worlds whose def differs where sph.h allows it. */
#include "test_util.h"

#include <float.h>
#include <math.h>

static sph_world *make_world(int dim, test_log *log)
{
    sph_world_def def = test_def(dim, log);
    def.particle_capacity = 2000;
    def.boundary_capacity = dim == 2 ? 2000 : 20000;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.3f, 0.3f, 0.2f}, fmax[3] = {0.15f, 0.2f, 0.1f};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.04f, SPH_BOX_CLOSED, NULL), SPH_OK);
    assert_int_equal(sph_world_add_box(w, tmin, fmax, NULL, NULL), SPH_OK);
    return w;
}

typedef struct state {
    uint32_t n;
    float x[3 * 2000], v[3 * 2000], rho[2000], p[2000];
    sph_particle_id id[2000];
} state;

static void read_state(const sph_world *w, state *s)
{
    memset(s, 0, sizeof *s);
    sph_query q = {.positions = s->x,
                   .velocities = s->v,
                   .densities = s->rho,
                   .pressures = s->p,
                   .ids = s->id,
                   .capacity = 2000};
    assert_int_equal(sph_world_query(w, &q, &s->n), SPH_OK);
}

static void test_round_trip_is_bitwise(void **st)
{
    (void)st;
    for (int dim = 2; dim <= 3; ++dim) {
        test_log log;
        sph_world *a = make_world(dim, &log);
        for (int i = 0; i < 5; ++i) assert_int_equal(sph_world_step(a, 1.0f / 120.0f), SPH_OK);
        const sph_particle_id gone[2] = {3, 7};
        assert_int_equal(sph_world_remove_particles(a, 2, gone), SPH_OK);
        size_t size = 0;
        assert_int_equal(sph_world_save(a, NULL, 0, &size), SPH_ERR_BUFFER_TOO_SMALL);
        assert_true(size > 100);
        unsigned char *buf = malloc(size);
        assert_int_equal(sph_world_save(a, buf, size, &size), SPH_OK);

        test_log log_b;
        sph_world_def def = test_def(dim, &log_b);
        def.particle_capacity = 2000;
        def.boundary_capacity = dim == 2 ? 2000 : 20000;
        sph_world *b = NULL;
        assert_int_equal(sph_world_create(&def, &b), SPH_OK);
        assert_int_equal(sph_world_load(b, buf, size), SPH_OK);
        static state sa, sb;
        read_state(a, &sa);
        read_state(b, &sb);
        assert_int_equal(sa.n, sb.n);
        assert_memory_equal(&sa, &sb, sizeof sa);
        /* both step on identically, to the bit */
        for (int i = 0; i < 5; ++i) {
            assert_int_equal(sph_world_step(a, 1.0f / 120.0f), SPH_OK);
            assert_int_equal(sph_world_step(b, 1.0f / 120.0f), SPH_OK);
        }
        read_state(a, &sa);
        read_state(b, &sb);
        assert_memory_equal(&sa, &sb, sizeof sa);
        sph_stats ta, tb;
        sph_world_get_stats(a, &ta);
        sph_world_get_stats(b, &tb);
        assert_true(ta.steps == tb.steps && ta.simulated_time == tb.simulated_time);
        /* new ids continue after the saved ones */
        const float p[3] = {0.2f, 0.25f, 0.1f};
        sph_particle_id ia = 0, ib = 0;
        assert_int_equal(sph_world_add_particles(a, 1, p, NULL, &ia), SPH_OK);
        assert_int_equal(sph_world_add_particles(b, 1, p, NULL, &ib), SPH_OK);
        assert_int_equal(ia, ib);
        free(buf);
        sph_world_destroy(a);
        sph_world_destroy(b);
    }
}

static void test_damaged_snapshots_are_refused(void **st)
{
    (void)st;
    test_log log;
    sph_world *a = make_world(2, &log);
    assert_int_equal(sph_world_step(a, 1.0f / 120.0f), SPH_OK);
    size_t size = 0;
    sph_world_save(a, NULL, 0, &size);
    unsigned char *buf = malloc(size), *bad = malloc(size);
    assert_int_equal(sph_world_save(a, buf, size, NULL), SPH_OK);
    static state before, after;
    read_state(a, &before);
    /* every truncation */
    for (size_t cut = 0; cut < size; cut += (cut < 200 ? 1 : 97)) {
        int n0 = log.count;
        assert_int_equal(sph_world_load(a, buf, cut), SPH_ERR_SNAPSHOT_CORRUPT);
        assert_int_equal(log.count, n0 + 1);
    }
    /* every single-bit flip in the header and a spread of them in the body */
    for (size_t byte = 0; byte < size; byte += (byte < 100 ? 1 : 53)) {
        memcpy(bad, buf, size);
        bad[byte] ^= 0x10;
        assert_int_equal(sph_world_load(a, bad, size), SPH_ERR_SNAPSHOT_CORRUPT);
    }
    /* garbage and a wrong world */
    memset(bad, 0xAB, size);
    assert_int_equal(sph_world_load(a, bad, size), SPH_ERR_SNAPSHOT_CORRUPT);
    assert_int_equal(sph_world_load(a, NULL, size), SPH_ERR_NULL_ARGUMENT);
    read_state(a, &after);
    assert_memory_equal(&before, &after, sizeof before);

    test_log log3;
    sph_world *c = make_world(3, &log3);
    assert_int_equal(sph_world_load(c, buf, size), SPH_ERR_SNAPSHOT_MISMATCH);
    sph_world_destroy(c);
    sph_world_def small = test_def(2, &log3);
    small.particle_capacity = 10;
    small.boundary_capacity = 2000;
    assert_int_equal(sph_world_create(&small, &c), SPH_OK);
    assert_int_equal(sph_world_load(c, buf, size), SPH_ERR_SNAPSHOT_MISMATCH);
    assert_int_equal(sph_world_particle_count(c), 0);
    sph_world_destroy(c);
    assert_int_equal(sph_world_save(a, buf, size - 1, NULL), SPH_ERR_BUFFER_TOO_SMALL);
    free(buf);
    free(bad);
    sph_world_destroy(a);
}

/* ---- loads into other worlds, absurd contents ---------------------------- */

/* Everything a failed load must leave as it was, bodies included. */
typedef struct world_state {
    state particles;
    uint32_t nb;
    float bx[3 * 4000];
    sph_stats stats;
    float body_pos[3], body_rot[4];
} world_state;

static void read_world(const sph_world *w, sph_body_id body, world_state *s)
{
    memset(s, 0, sizeof *s);
    read_state(w, &s->particles);
    assert_int_equal(sph_world_query_boundary(w, s->bx, 4000, &s->nb), SPH_OK);
    assert_int_equal(sph_world_get_stats(w, &s->stats), SPH_OK);
    memset(s->stats.pass_seconds, 0, sizeof s->stats.pass_seconds); /* timings differ run to run */
    if (body) assert_int_equal(sph_body_get_transform(w, body, s->body_pos, s->body_rot), SPH_OK);
}

/* A 2D world with a tank, fluid and a body, stepped: the world a load is
 * tried on. The def's physics differs from make_world's, as sph.h allows. */
static sph_world *make_target(uint32_t boundary_capacity, test_log *log, sph_body_id *body)
{
    sph_world_def def = test_def(2, log);
    def.particle_capacity = 2000;
    def.boundary_capacity = boundary_capacity;
    def.stiffness = 2000.0f;
    def.gravity[0] = 1.0f;
    def.gravity[1] = -5.0f;
    def.viscosity = 2.0f;
    def.effects = SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.2f, 0.2f, 0}, fmax[3] = {0.1f, 0.1f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.04f, SPH_BOX_CLOSED, NULL), SPH_OK);
    assert_int_equal(sph_world_add_box(w, tmin, fmax, NULL, NULL), SPH_OK);
    sph_body_def bd = sph_body_def_default();
    bd.position[0] = 0.15f;
    bd.position[1] = 0.1f;
    bd.half_extents[0] = bd.half_extents[1] = 0.02f;
    bd.linear_velocity[1] = 0.1f;
    assert_int_equal(sph_world_add_body(w, &bd, body), SPH_OK);
    for (int i = 0; i < 3; ++i) assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_OK);
    return w;
}

/* The refused load changed nothing: same state now, and the same steps
 * after as a twin the load was never tried on. */
static void expect_untouched(sph_world *w, sph_world *twin, sph_body_id body, sph_body_id twin_body,
                             const world_state *before)
{
    static world_state now, other;
    read_world(w, body, &now);
    assert_memory_equal(&now, before, sizeof now);
    for (int i = 0; i < 5; ++i) {
        assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_OK);
        assert_int_equal(sph_world_step(twin, 1.0f / 120.0f), SPH_OK);
    }
    read_world(w, body, &now);
    read_world(twin, twin_body, &other);
    assert_memory_equal(&now.particles, &other.particles, sizeof now.particles);
    assert_memory_equal(now.body_pos, other.body_pos, sizeof now.body_pos);
}

static unsigned char *save_of(const sph_world *w, size_t *size)
{
    assert_int_equal(sph_world_save(w, NULL, 0, size), SPH_ERR_BUFFER_TOO_SMALL);
    unsigned char *buf = malloc(*size);
    assert_non_null(buf);
    assert_int_equal(sph_world_save(w, buf, *size, NULL), SPH_OK);
    return buf;
}

/* Into a world too small for its boundary (whose stiffness and gravity also
 * differ): SPH_ERR_SNAPSHOT_MISMATCH and the world, bodies included, as it
 * was. Into one that differs only in fields sph.h lets differ (stiffness,
 * gravity, viscosity, effects, a body of its own): it loads and steps. */
static void test_load_into_other_worlds(void **st)
{
    (void)st;
    test_log log;
    sph_world *src = make_world(2, &log);
    for (int i = 0; i < 3; ++i) assert_int_equal(sph_world_step(src, 1.0f / 120.0f), SPH_OK);
    size_t size = 0;
    unsigned char *buf = save_of(src, &size);
    static state saved;
    read_state(src, &saved);
    sph_stats src_stats;
    sph_world_get_stats(src, &src_stats);

    test_log lt, lw;
    sph_body_id body = 0, twin_body = 0;
    /* the tank of make_world has 216 static samples, this one 156 */
    sph_world *small = make_target(200, &lt, &body), *twin = make_target(200, &lw, &twin_body);
    static world_state before;
    read_world(small, body, &before);
    const int n0 = lt.count;
    assert_int_equal(sph_world_load(small, buf, size), SPH_ERR_SNAPSHOT_MISMATCH);
    assert_int_equal(lt.count, n0 + 1);
    expect_untouched(small, twin, body, twin_body, &before);
    sph_world_destroy(small);
    sph_world_destroy(twin);

    /* enough capacity, other physics: the load takes, the body stays */
    sph_world *other = make_target(2000, &lt, &body);
    assert_int_equal(sph_world_load(other, buf, size), SPH_OK);
    static state loaded;
    read_state(other, &loaded);
    assert_memory_equal(&loaded, &saved, sizeof loaded);
    sph_stats os;
    sph_world_get_stats(other, &os);
    uint32_t body_samples = 0; /* the static samples are the snapshot's, the body's stay */
    assert_int_equal(sph_body_get_samples(other, body, NULL, 0, &body_samples), SPH_ERR_BUFFER_TOO_SMALL);
    assert_true(body_samples > 0);
    assert_int_equal(os.boundary_count, src_stats.boundary_count + body_samples);
    assert_true(os.simulated_time == src_stats.simulated_time);
    float p[3];
    assert_int_equal(sph_body_get_transform(other, body, p, NULL), SPH_OK);
    for (int i = 0; i < 5; ++i) assert_int_equal(sph_world_step(other, 1.0f / 120.0f), SPH_OK);
    sph_world_destroy(other);
    free(buf);
    sph_world_destroy(src);
}

/* CRC-32 as src/sph_snapshot.c writes it, to make damaged snapshots that
 * pass the checksum. */
static uint32_t crc32_of(const unsigned char *p, size_t n)
{
    uint32_t crc = ~0u;
    for (size_t i = 0; i < n; ++i) {
        crc ^= p[i];
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static void put_bytes(unsigned char *buf, size_t size, size_t at, const void *value, size_t n)
{
    memcpy(buf + at, value, n); /* little-endian host, as the format */
    const uint32_t crc = crc32_of(buf, size - 4);
    for (int i = 0; i < 4; ++i) buf[size - 4 + (size_t)i] = (unsigned char)(crc >> (8 * i));
}

/* Snapshots with a valid checksum but contents no world holds: a speed of
 * FLT_MAX (loaded, it made every step fail), a position of 1e30, a NaN or
 * negative simulated time. SPH_ERR_SNAPSHOT_CORRUPT, a message, the world
 * unchanged. A fast but possible speed still loads. */
static void test_absurd_snapshots_refused(void **st)
{
    (void)st;
    test_log log;
    sph_world *src = make_world(2, &log);
    assert_int_equal(sph_world_step(src, 1.0f / 120.0f), SPH_OK);
    size_t size = 0;
    unsigned char *buf = save_of(src, &size), *bad = malloc(size);
    assert_non_null(bad);
    /* the layout of src/sph_snapshot.c (version 2): a 76-byte header
     * (simulated time at 68), then per particle id, x, v, rho, p (28 bytes
     * in 2D) */
    const size_t header = 76, rec = 28, k = 5;
    const size_t vx = header + rec * k + 4 + 8, x = header + rec * k + 4 + 4;
    const float huge_v = FLT_MAX, far = 1e30f, neg_v = -1e30f;
    const double nan_t = NAN, neg_t = -1.0, inf_t = INFINITY;
    /* version 3's DFSPH pair, the 8 bytes before the CRC: the substep
     * factor in [SPH_DFSPH_DT_SCALE_MIN, 1] and its iterations' mean in
     * [0, 1e6] (loaded as they are, a factor of 0 or NaN would make every
     * DFSPH substep 0 or NaN long) */
    const size_t scale_at = size - 12, avg_at = size - 8;
    const float nan_f = NAN, zero_f = 0.0f, two_f = 2.0f, neg_f = -1.0f, big_f = 1e30f;
    const struct {
        size_t at;
        const void *value;
        size_t n;
        const char *word;
    } cases[] = {
        {vx, &huge_v, 4, "speed"},      {vx + 4, &neg_v, 4, "speed"},    {x, &far, 4, "coordinate"},
        {68, &nan_t, 8, "simulated"},   {68, &neg_t, 8, "simulated"},    {68, &inf_t, 8, "simulated"},
        {scale_at, &nan_f, 4, "DFSPH"}, {scale_at, &zero_f, 4, "DFSPH"}, {scale_at, &two_f, 4, "DFSPH"},
        {avg_at, &neg_f, 4, "DFSPH"},   {avg_at, &big_f, 4, "DFSPH"},    {avg_at, &nan_f, 4, "DFSPH"},
    };
    test_log lt, lw;
    sph_body_id body = 0, twin_body = 0;
    sph_world *w = make_target(2000, &lt, &body), *twin = make_target(2000, &lw, &twin_body);
    static world_state before;
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
        memcpy(bad, buf, size);
        put_bytes(bad, size, cases[c].at, cases[c].value, cases[c].n);
        read_world(w, body, &before);
        const int n0 = lt.count;
        assert_int_equal(sph_world_load(w, bad, size), SPH_ERR_SNAPSHOT_CORRUPT);
        assert_int_equal(lt.count, n0 + 1);
        assert_int_equal(lt.last_level, SPH_LOG_ERROR);
        if (!strstr(lt.last, cases[c].word))
            fail_msg("case %u: log \"%s\" lacks \"%s\"", (unsigned)c, lt.last, cases[c].word);
        expect_untouched(w, twin, body, twin_body, &before);
    }
    /* 1e5 m/s: over SPH_MAX_SPEED, but a body's push can make it for a substep */
    const float fast = 1e5f;
    memcpy(bad, buf, size);
    put_bytes(bad, size, vx, &fast, 4);
    assert_int_equal(sph_world_load(w, bad, size), SPH_OK);
    assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_OK);
    sph_world_destroy(w);
    sph_world_destroy(twin);
    free(buf);
    free(bad);
    sph_world_destroy(src);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip_is_bitwise),
        cmocka_unit_test(test_damaged_snapshots_are_refused),
        cmocka_unit_test(test_load_into_other_worlds),
        cmocka_unit_test(test_absurd_snapshots_refused),
    };
    return cmocka_run_group_tests_name("snapshot", tests, NULL, NULL);
}
