/* SPDX-License-Identifier: MIT */
/* What a game attaches to the fluid (issue 22, docs/game_features.md): the
 * per-particle user value, colour and lifetime ride with their particle
 * through sorts, removals (by id, out of the domain, expiry), rollback and
 * snapshots, on every backend; bad input gets a status and changes nothing. */
#include "test_util.h"

#include <math.h>

#include "sph_internal.h" /* the density pass, for the sampling check */

#define TG_DX 0.01f

static const sph_backend backends[] = {SPH_BACKEND_SCALAR, SPH_BACKEND_SIMD, SPH_BACKEND_OPENCL};
static const char *const backend_names[] = {"scalar", "simd", "opencl"};

/* The data each particle must keep: functions of its id. */
static uint32_t user_of(sph_particle_id id) { return id * 2654435761u ^ 0x5bd1e995u; }
static uint32_t color_of(sph_particle_id id)
{
    return SPH_RGBA(id * 37u, id * 101u, 255u - id, 128u + (id & 127u));
}
/* Every 5th particle lives 1 to 5 s, the others forever. */
static float lifetime_of(sph_particle_id id)
{
    return id % 5u == 0u ? 1.0f + (float)(id % 7u) * 0.5f : INFINITY;
}

static sph_world_def game_def(sph_backend be, uint32_t data, test_log *log)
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
static sph_world *make_tank(sph_backend be, uint32_t data, test_log *log)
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
static void add_with_data(sph_world *w, uint32_t count, const float origin[2], uint32_t per_row,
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

static void read_game_state(const sph_world *w, game_state *s)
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
static void check_own_data(const sph_world *w)
{
    static game_state s;
    read_game_state(w, &s);
    for (uint32_t r = 0; r < s.n; ++r) {
        const sph_particle_id id = s.id[r];
        if (s.user[r] != user_of(id) || s.color[r] != color_of(id))
            fail_msg("id %u: user 0x%08x (want 0x%08x), colour 0x%08x (want 0x%08x)", (unsigned)id,
                     (unsigned)s.user[r], (unsigned)user_of(id), (unsigned)s.color[r],
                     (unsigned)color_of(id));
        if (isinf(lifetime_of(id)))
            assert_true(isinf(s.left[r]));
        else
            assert_true(s.left[r] > 0.0f && s.left[r] <= lifetime_of(id));
    }
}

/* 500 steps with sorting and every kind of removal: by id, out of the
 * domain (jets through the top) and by lifetime. */
static void test_data_rides_through_500_steps(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *w = make_tank(backends[b], SPH_PARTICLE_DATA_ALL, &log);
        if (!w) {
            print_message("  %s: not available, left out\n", backend_names[b]);
            continue;
        }
        const float origin[2] = {0.005f, 0.005f}, jet_at[2] = {0.3f, 0.3f}, up[2] = {0.0f, 12.0f};
        add_with_data(w, 120, origin, 12, NULL);
        uint32_t jets = 0;
        for (int step = 1; step <= 500; ++step) {
            assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            if (step % 50 == 0) { /* the lowest id and one from the middle go */
                static game_state s;
                read_game_state(w, &s);
                const sph_particle_id gone[2] = {s.id[0], s.id[s.n / 2]};
                assert_int_equal(sph_world_remove_particles(w, 2, gone), SPH_OK);
                add_with_data(w, 4, jet_at, 4, up);
                jets += 4;
            }
            if (step % 100 == 0) check_own_data(w);
        }
        check_own_data(w);
        sph_stats st;
        assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
        print_message("  %s: %u left, %lu expired, %lu out of domain\n", backend_names[b],
                      (unsigned)sph_world_particle_count(w), (unsigned long)st.expired_total,
                      (unsigned long)st.removed_out_of_domain);
        assert_true(st.expired_total >= 18); /* 24 of the first 120 had <= 4 s to live */
        assert_true(st.removed_out_of_domain >= jets / 2);
        assert_int_equal(sph_world_particle_count(w), 120 + jets - 20 - st.expired_total -
                                                          st.removed_out_of_domain - st.removed_numerical);
        sph_world_destroy(w);
    }
}

/* Expiry: the step after which the age reaches the lifetime removes it, in
 * that step's stats, and nothing else goes. */
static void test_lifetime_expires_on_time(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *w = make_tank(backends[b], SPH_PARTICLE_DATA_LIFETIME, &log);
        if (!w) continue;
        float x[2 * 10];
        float life[10];
        for (int i = 0; i < 10; ++i) {
            x[2 * i] = 0.005f + TG_DX * (float)i;
            x[2 * i + 1] = 0.005f;
            life[i] = i < 4 ? 0.1f : INFINITY; /* 6 steps of 1/60 s: 0.1 s */
        }
        const sph_particle_attrs attrs = {NULL, NULL, life};
        sph_particle_id first = 0;
        assert_int_equal(sph_world_add_particles_ex(w, 10, x, NULL, &attrs, &first, NULL), SPH_OK);
        sph_stats st;
        for (int step = 1; step <= 5; ++step) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        assert_int_equal(sph_world_particle_count(w), 10);
        /* 5/60 s and a little less than 0.1 s after 6 steps in float: allow a 7th */
        int removed_at = 0;
        for (int step = 6; step <= 7 && !removed_at; ++step) {
            assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
            if (st.expired) removed_at = step;
        }
        assert_true(removed_at != 0);
        assert_int_equal(st.expired, 4);
        assert_int_equal(st.expired_total, 4);
        assert_int_equal(sph_world_particle_count(w), 6);
        sph_particle_id ids[16];
        sph_query q = {0};
        q.ids = ids;
        q.capacity = 16;
        uint32_t n = 0;
        assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
        for (uint32_t r = 0; r < n; ++r) assert_true(ids[r] >= first + 4); /* the right ones went */
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
        assert_int_equal(st.expired, 0);
        sph_world_destroy(w);
    }
}

/* A snapshot keeps the data bitwise: saved again after loading, the bytes
 * are the same, and the loaded world's queries read the same data. */
static void test_snapshot_keeps_data(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *a = make_tank(backends[b], SPH_PARTICLE_DATA_ALL, &log);
        if (!a) continue;
        const float origin[2] = {0.005f, 0.005f};
        add_with_data(a, 200, origin, 20, NULL);
        for (int s = 0; s < 20; ++s) assert_int_equal(sph_world_step(a, 1.0f / 60.0f), SPH_OK);
        const sph_particle_id gone[2] = {5, 17};
        assert_int_equal(sph_world_remove_particles(a, 2, gone), SPH_OK);
        size_t size = 0;
        assert_int_equal(sph_world_save(a, NULL, 0, &size), SPH_ERR_BUFFER_TOO_SMALL);
        unsigned char *buf = malloc(size), *buf2 = malloc(size);
        assert_int_equal(sph_world_save(a, buf, size, &size), SPH_OK);

        sph_world *c = make_tank(backends[b], SPH_PARTICLE_DATA_ALL, &log);
        assert_int_equal(sph_world_load(c, buf, size), SPH_OK);
        size_t size2 = 0;
        assert_int_equal(sph_world_save(c, buf2, size, &size2), SPH_OK);
        assert_int_equal(size2, size);
        assert_memory_equal(buf, buf2, size);
        static game_state sa, sc;
        read_game_state(a, &sa);
        read_game_state(c, &sc);
        assert_int_equal(sa.n, sc.n);
        assert_memory_equal(sa.id, sc.id, sa.n * sizeof(sph_particle_id));
        assert_memory_equal(sa.user, sc.user, sa.n * sizeof(uint32_t));
        assert_memory_equal(sa.color, sc.color, sa.n * sizeof(uint32_t));
        assert_memory_equal(sa.left, sc.left, sa.n * sizeof(float));
        check_own_data(c);

        /* a world without the data refuses the snapshot and is unchanged */
        sph_world *d = make_tank(backends[b], SPH_PARTICLE_DATA_USER, &log);
        assert_int_equal(sph_world_load(d, buf, size), SPH_ERR_SNAPSHOT_MISMATCH);
        assert_int_equal(sph_world_particle_count(d), 0);
        /* a snapshot without data loads into a world with it: the defaults */
        sph_world *e = make_tank(backends[b], 0u, &log);
        const float one[2] = {0.1f, 0.1f};
        assert_int_equal(sph_world_add_particles(e, 1, one, NULL, NULL), SPH_OK);
        size_t esize = 0;
        sph_world_save(e, NULL, 0, &esize);
        assert_true(esize < size);
        assert_int_equal(sph_world_save(e, buf2, size, &esize), SPH_OK);
        assert_int_equal(sph_world_load(c, buf2, esize), SPH_OK);
        read_game_state(c, &sc);
        assert_int_equal(sc.n, 1);
        assert_int_equal(sc.user[0], 0u);
        assert_int_equal(sc.color[0], SPH_COLOR_DEFAULT);
        assert_true(isinf(sc.left[0]));
        free(buf);
        free(buf2);
        sph_world_destroy(a);
        sph_world_destroy(c);
        sph_world_destroy(d);
        sph_world_destroy(e);
    }
}

/* CRC-32 as src/sph_snapshot.c writes it. */
static uint32_t crc32_of(const unsigned char *p, size_t n)
{
    uint32_t crc = ~0u;
    for (size_t i = 0; i < n; ++i) {
        crc ^= p[i];
        for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

/* A version 1 snapshot (no data word, no sections) still loads, with the
 * default data, and is the version 2 one less the word. */
static void test_version_1_snapshot_loads(void **state)
{
    (void)state;
    test_log log;
    sph_world *a = make_tank(SPH_BACKEND_SCALAR, 0u, &log);
    const float x[4] = {0.1f, 0.1f, 0.2f, 0.1f};
    assert_int_equal(sph_world_add_particles(a, 2, x, NULL, NULL), SPH_OK);
    assert_int_equal(sph_world_step(a, 1.0f / 60.0f), SPH_OK);
    size_t size = 0;
    sph_world_save(a, NULL, 0, &size);
    unsigned char *v2 = malloc(size), *v1 = malloc(size);
    assert_int_equal(sph_world_save(a, v2, size, &size), SPH_OK);
    /* the data word is the u32 at 40, after next_id; it is 0 here */
    assert_int_equal(v2[40] | v2[41] | v2[42] | v2[43], 0);
    memcpy(v1, v2, 40);
    memcpy(v1 + 40, v2 + 44, size - 44);
    v1[4] = 1; /* version */
    const size_t size1 = size - 4;
    const uint32_t crc = crc32_of(v1, size1 - 4);
    for (int i = 0; i < 4; ++i) v1[size1 - 4 + (size_t)i] = (unsigned char)(crc >> (8 * i));
    sph_world *b = make_tank(SPH_BACKEND_SCALAR, SPH_PARTICLE_DATA_COLOR, &log);
    assert_int_equal(sph_world_load(b, v1, size1), SPH_OK);
    static game_state s;
    memset(&s, 0, sizeof s);
    sph_query q = {0};
    q.ids = s.id;
    q.colors = s.color;
    q.capacity = 1024;
    assert_int_equal(sph_world_query(b, &q, &s.n), SPH_OK);
    assert_int_equal(s.n, 2);
    assert_int_equal(s.color[1], SPH_COLOR_DEFAULT);
    v1[4] = 3; /* a version from the future */
    assert_int_equal(sph_world_load(b, v1, size1), SPH_ERR_SNAPSHOT_CORRUPT);
    free(v1);
    free(v2);
    sph_world_destroy(a);
    sph_world_destroy(b);
}

/* Bad input: a status, a message, nothing changed. */
static void test_bad_data_input(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = game_def(SPH_BACKEND_SCALAR, 0x80u, &log);
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_INVALID_PARAMETER);
    assert_null(w);

    w = make_tank(SPH_BACKEND_SCALAR, SPH_PARTICLE_DATA_USER, &log);
    const float x[4] = {0.1f, 0.1f, 0.2f, 0.1f};
    const uint32_t user[2] = {7, 8}, color[2] = {1, 2};
    const float bad_life[2] = {1.0f, NAN};
    sph_particle_attrs attrs = {user, color, NULL};
    uint32_t added = 99;
    /* colours without SPH_PARTICLE_DATA_COLOR */
    assert_int_equal(sph_world_add_particles_ex(w, 2, x, NULL, &attrs, NULL, &added),
                     SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(added, 0);
    assert_non_null(strstr(log.last, "COLOR"));
    assert_int_equal(sph_world_particle_count(w), 0);
    attrs.colors = NULL;
    attrs.lifetimes = bad_life;
    assert_int_equal(sph_world_add_particles_ex(w, 2, x, NULL, &attrs, NULL, NULL),
                     SPH_ERR_INVALID_PARAMETER);
    attrs.lifetimes = NULL;
    sph_particle_id first = 0;
    assert_int_equal(sph_world_add_particles_ex(w, 2, x, NULL, &attrs, &first, &added), SPH_OK);
    assert_int_equal(added, 2);

    /* a query of a field the world lacks copies nothing */
    uint32_t colors[4] = {0}, users[4] = {0};
    sph_query q = {0};
    q.colors = colors;
    q.capacity = 4;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_ERR_INVALID_PARAMETER);

    /* set: an unknown id changes nothing, a known one is set */
    const sph_particle_id ids[2] = {first, first + 50};
    const uint32_t new_user[2] = {100, 200};
    const sph_particle_attrs set = {new_user, NULL, NULL};
    assert_int_equal(sph_world_set_particle_attrs(w, 2, ids, &set), SPH_ERR_NOT_FOUND);
    q.colors = NULL;
    q.user_values = users;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    assert_int_equal(users[0], 7);
    assert_int_equal(users[1], 8);
    assert_int_equal(sph_world_set_particle_attrs(w, 1, ids, &set), SPH_OK);
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    assert_int_equal(users[0], 100);
    assert_int_equal(users[1], 8);
    assert_int_equal(sph_world_set_particle_attrs(w, 1, ids, NULL), SPH_ERR_NULL_ARGUMENT);
    sph_world_destroy(w);
}

/* No data asked: no memory for it (the step's cost is one branch). */
static void test_no_data_costs_no_memory(void **state)
{
    (void)state;
    test_log log;
    sph_world *plain = make_tank(SPH_BACKEND_SCALAR, 0u, &log);
    sph_world *all = make_tank(SPH_BACKEND_SCALAR, SPH_PARTICLE_DATA_ALL, &log);
    const size_t cap = 1024, per = 2 * (4 + 4 + 8);
    print_message("  memory: %lu bytes without data, %lu with all (%lu per particle of capacity)\n",
                  (unsigned long)sph_world_memory_bytes(plain), (unsigned long)sph_world_memory_bytes(all),
                  (unsigned long)((sph_world_memory_bytes(all) - sph_world_memory_bytes(plain)) / cap));
    assert_int_equal(sph_world_memory_bytes(all) - sph_world_memory_bytes(plain), cap * per);
    sph_world_destroy(plain);
    sph_world_destroy(all);
}

/* ---- emitters, drains, removal events ---------------------------------- */

/* A closed 1 x 0.6 m tank, 2D, PBF, with events. */
static sph_world *make_pool(sph_backend be, uint32_t capacity, uint32_t events, test_log *log)
{
    sph_world_def def = game_def(be, SPH_PARTICLE_DATA_USER | SPH_PARTICLE_DATA_LIFETIME, log);
    def.particle_capacity = capacity;
    def.removal_event_capacity = events;
    def.domain_max[1] = 1.0f;
    sph_world *w = NULL;
    const sph_status st = sph_world_create(&def, &w);
    if (st == SPH_ERR_BACKEND_UNAVAILABLE) return NULL;
    assert_int_equal(st, SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {1.0f, 0.6f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.03f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
    return w;
}

/* The smallest distance from a particle with id >= first to any other. */
static float min_gap_of_new(const sph_world *w, sph_particle_id first)
{
    static float x[2 * 2048];
    static sph_particle_id id[2048];
    sph_query q = {0};
    q.positions = x;
    q.ids = id;
    q.capacity = 2048;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    float best = INFINITY;
    for (uint32_t i = 0; i < n; ++i) {
        if (id[i] < first) continue;
        for (uint32_t j = 0; j < n; ++j) {
            if (j == i) continue;
            const float dx = x[2 * i] - x[2 * j], dy = x[2 * i + 1] - x[2 * j + 1];
            best = fminf(best, sqrtf(dx * dx + dy * dy));
        }
    }
    return best;
}

/* A tap: 0.01 m^2/s (100 particles a second at 1 cm) for 3 s gives the
 * volume within 5 %, never closer than half a spacing to a particle; a
 * drain on the floor takes what reaches it, each with an event. */
static void test_emitter_and_drain(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *w = make_pool(backends[b], 2048, 64, &log);
        if (!w) continue;
        sph_emitter_def e = sph_emitter_def_default();
        e.shape = SPH_EMITTER_LINE;
        e.position[0] = 0.3f;
        e.position[1] = 0.5f;
        e.axis[0] = 1.0f;
        e.axis[1] = 0.0f;
        e.half_length = 0.05f; /* 11 spots */
        e.velocity[1] = -1.0f;
        e.rate = 0.01f;
        e.rate_unit = SPH_RATE_VOLUME;
        e.user_value = 77u;
        sph_emitter_id tap = 0;
        assert_int_equal(sph_world_add_emitter(w, &e, &tap), SPH_OK);
        assert_true(tap != 0);
        sph_drain_def dd = sph_drain_def_default();
        dd.min[0] = 0.7f;
        dd.max[0] = 1.0f;
        dd.min[1] = 0.0f;
        dd.max[1] = 0.1f;
        sph_drain_id drain = 0;
        assert_int_equal(sph_world_add_drain(w, &dd, &drain), SPH_OK);
        uint64_t events_seen = 0;
        float worst_gap = INFINITY;
        for (int step = 0; step < 180; ++step) {
            sph_particle_id next = 0;
            assert_int_equal(sph_world_add_particles(w, 0, NULL, NULL, &next), SPH_OK);
            assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            sph_stats st;
            assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
            if (st.emitted) worst_gap = fminf(worst_gap, min_gap_of_new(w, next));
            const sph_removal_event *ev = NULL;
            uint32_t count = 0;
            uint64_t dropped = 9;
            assert_int_equal(sph_world_removal_events(w, &ev, &count, &dropped), SPH_OK);
            assert_int_equal(dropped, 0);
            assert_int_equal(count, st.drained + st.expired + 0u);
            for (uint32_t k = 0; k < count; ++k) {
                assert_int_equal(ev[k].reason, SPH_REMOVED_DRAIN);
                assert_int_equal(ev[k].source, drain);
                assert_int_equal(ev[k].user_value, 77u);
                assert_true(ev[k].position[0] >= 0.7f && ev[k].position[1] <= 0.1f);
                if (k) assert_true(ev[k].id > ev[k - 1].id); /* by id */
            }
            events_seen += count;
        }
        sph_stats st;
        assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
        sph_emitter_info info;
        assert_int_equal(sph_world_get_emitter_info(w, tap, &info), SPH_OK);
        uint64_t in_drain = 0;
        assert_int_equal(sph_world_get_drain_count(w, drain, &in_drain), SPH_OK);
        print_message(
            "  %s: emitted %lu (300 asked), blocked %lu, drained %lu, closest new particle %.2f dx\n",
            backend_names[b], (unsigned long)st.emitted_total, (unsigned long)info.blocked,
            (unsigned long)in_drain, (double)(worst_gap / TG_DX));
        assert_int_equal(info.spots, 11);
        assert_int_equal(info.emitted, st.emitted_total);
        assert_true(fabs((double)st.emitted_total - 300.0) <= 15.0);
        assert_true(worst_gap >= 0.5f * TG_DX);
        assert_true(in_drain > 20); /* the fluid spreads along the floor into it */
        assert_int_equal(in_drain, st.drained_total);
        assert_int_equal(events_seen, st.drained_total);
        assert_int_equal(sph_world_particle_count(w), st.emitted_total - st.drained_total);
        /* nothing is left inside the drain */
        static float x[2 * 2048];
        sph_query q = {0};
        q.positions = x;
        q.capacity = 2048;
        uint32_t n = 0;
        assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
        for (uint32_t i = 0; i < n; ++i) assert_false(x[2 * i] >= 0.7f && x[2 * i + 1] <= 0.1f);
        sph_world_destroy(w);
    }
}

/* At capacity the emitter stops, counts what it dropped and warns once;
 * a small event buffer counts its overflow and is never written past. */
static void test_emitter_capacity_and_event_overflow(void **state)
{
    (void)state;
    test_log log;
    sph_world *w = make_pool(SPH_BACKEND_SCALAR, 60, 4, &log);
    sph_emitter_def e = sph_emitter_def_default();
    e.shape = SPH_EMITTER_BOX;
    e.position[0] = 0.5f;
    e.position[1] = 0.3f;
    e.half_extents[0] = e.half_extents[1] = 0.1f; /* 21 x 21 spots */
    e.rate = 1e4f;
    e.lifetime = 0.05f;
    sph_emitter_id id = 0;
    assert_int_equal(sph_world_add_emitter(w, &e, &id), SPH_OK);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    assert_int_equal(sph_world_particle_count(w), 60);
    sph_emitter_info info;
    assert_int_equal(sph_world_get_emitter_info(w, id, &info), SPH_OK);
    assert_int_equal(info.emitted, 60);
    assert_true(info.capacity_dropped > 0);
    assert_non_null(strstr(log.last, "capacity"));
    const int warnings = log.count;
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK); /* full: dropped again, no new warning */
    assert_int_equal(log.count, warnings);
    /* the lifetimes (3 steps) run out together: 60 events, 4 kept */
    sph_stats st;
    for (int k = 0; k < 3; ++k) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
    assert_true(st.expired_total >= 60);
    const sph_removal_event *ev = NULL;
    uint32_t count = 0;
    uint64_t dropped = 0;
    for (int k = 0; k < 3 && st.expired < 60; ++k) {
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
    }
    assert_int_equal(sph_world_removal_events(w, &ev, &count, &dropped), SPH_OK);
    assert_true(count <= 4);
    assert_true(st.events_dropped > 0);
    for (uint32_t k = 0; k < count; ++k) assert_true(ev[k].reason == SPH_REMOVED_LIFETIME);
    sph_world_destroy(w);
}

/* Bad emitter and drain input: a status, the world unchanged; stale ids. */
static void test_bad_emitter_input(void **state)
{
    (void)state;
    test_log log;
    sph_world *w = make_pool(SPH_BACKEND_SCALAR, 256, 0, &log);
    sph_emitter_def e = sph_emitter_def_default();
    e.position[0] = e.position[1] = 0.3f;
    sph_emitter_id id = 0;
    sph_emitter_def bad = e;
    bad.rate = 0.0f;
    assert_int_equal(sph_world_add_emitter(w, &bad, &id), SPH_ERR_INVALID_PARAMETER);
    bad.rate = -5.0f;
    assert_int_equal(sph_world_add_emitter(w, &bad, &id), SPH_ERR_INVALID_PARAMETER);
    bad = e;
    bad.position[0] = NAN;
    assert_int_equal(sph_world_add_emitter(w, &bad, &id), SPH_ERR_NONFINITE_INPUT);
    bad = e;
    bad.position[1] = 50.0f; /* outside the domain */
    assert_int_equal(sph_world_add_emitter(w, &bad, &id), SPH_ERR_INVALID_PARAMETER);
    bad = e;
    bad.shape = SPH_EMITTER_LINE;
    bad.axis[0] = bad.axis[1] = 0.0f;
    assert_int_equal(sph_world_add_emitter(w, &bad, &id), SPH_ERR_INVALID_PARAMETER);
    bad = e;
    bad.shape = SPH_EMITTER_BOX;
    bad.half_extents[0] = 100.0f; /* far over 65536 spots */
    assert_int_equal(sph_world_add_emitter(w, &bad, &id), SPH_ERR_INVALID_PARAMETER);
    bad = e;
    bad.velocity[1] = 1e9f;
    assert_int_equal(sph_world_add_emitter(w, &bad, &id), SPH_ERR_INVALID_PARAMETER);
    bad = e;
    bad.internal_cookie = 0;
    assert_int_equal(sph_world_add_emitter(w, &bad, &id), SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(id, 0);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    assert_int_equal(sph_world_particle_count(w), 0); /* nothing was added */

    /* ids: a removed one is refused, its slot's next id differs */
    assert_int_equal(sph_world_add_emitter(w, &e, &id), SPH_OK);
    assert_int_equal(sph_world_remove_emitter(w, id), SPH_OK);
    assert_int_equal(sph_world_remove_emitter(w, id), SPH_ERR_NOT_FOUND);
    sph_emitter_info info;
    assert_int_equal(sph_world_get_emitter_info(w, id, &info), SPH_ERR_NOT_FOUND);
    assert_int_equal(sph_world_set_emitter_rate(w, id, 10.0f, 1), SPH_ERR_NOT_FOUND);
    assert_int_equal(sph_world_get_emitter_info(w, 12345u, &info), SPH_ERR_NOT_FOUND);
    sph_emitter_id again = 0;
    assert_int_equal(sph_world_add_emitter(w, &e, &again), SPH_OK);
    assert_true(again != id);
    assert_int_equal(sph_world_set_emitter_rate(w, again, NAN, 1), SPH_ERR_NONFINITE_INPUT);
    assert_int_equal(sph_world_set_emitter_rate(w, again, -1.0f, 1), SPH_ERR_INVALID_PARAMETER);
    const float nan_pos[3] = {NAN, 0, 0};
    assert_int_equal(sph_world_set_emitter_pose(w, again, nan_pos, NULL), SPH_ERR_NONFINITE_INPUT);
    assert_int_equal(sph_world_set_emitter_rate(w, again, 60.0f, 0), SPH_OK); /* paused: emits nothing */
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    assert_int_equal(sph_world_particle_count(w), 0);
    assert_int_equal(sph_world_set_emitter_rate(w, again, 60.0f, 1), SPH_OK);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    assert_int_equal(sph_world_particle_count(w), 1);
    /* def.emitter_capacity (8) */
    for (int k = 0; k < 7; ++k) assert_int_equal(sph_world_add_emitter(w, &e, NULL), SPH_OK);
    assert_int_equal(sph_world_add_emitter(w, &e, NULL), SPH_ERR_CAPACITY_EXCEEDED);
    /* a finite lifetime needs SPH_PARTICLE_DATA_LIFETIME: this world has it, a bare one not */
    sph_world *bare = make_tank(SPH_BACKEND_SCALAR, 0u, &log);
    bad = e;
    bad.lifetime = 1.0f;
    assert_int_equal(sph_world_add_emitter(bare, &bad, NULL), SPH_ERR_INVALID_PARAMETER);
    sph_world_destroy(bare);

    sph_drain_def d = sph_drain_def_default();
    sph_drain_def dbad = d;
    dbad.max[0] = dbad.min[0];
    sph_drain_id did = 0;
    assert_int_equal(sph_world_add_drain(w, &dbad, &did), SPH_ERR_INVALID_PARAMETER);
    dbad = d;
    dbad.shape = SPH_DRAIN_CIRCLE;
    dbad.radius = -1.0f;
    assert_int_equal(sph_world_add_drain(w, &dbad, &did), SPH_ERR_INVALID_PARAMETER);
    dbad.radius = NAN;
    assert_int_equal(sph_world_add_drain(w, &dbad, &did), SPH_ERR_NONFINITE_INPUT);
    assert_int_equal(sph_world_add_drain(w, &d, &did), SPH_OK);
    assert_int_equal(sph_world_remove_drain(w, did), SPH_OK);
    uint64_t n = 0;
    assert_int_equal(sph_world_get_drain_count(w, did, &n), SPH_ERR_NOT_FOUND);
    assert_int_equal(sph_world_remove_drain(w, did), SPH_ERR_NOT_FOUND);
    /* no event buffer: no events, and no failure */
    const sph_removal_event *ev = (const sph_removal_event *)&n;
    uint32_t count = 9;
    assert_int_equal(sph_world_removal_events(w, &ev, &count, NULL), SPH_OK);
    assert_null(ev);
    assert_int_equal(count, 0);
    sph_world_destroy(w);

    sph_world_def def = game_def(SPH_BACKEND_SCALAR, 0u, &log);
    def.emitter_capacity = 5000;
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_INVALID_PARAMETER);
}

/* ---- velocities and pushes ------------------------------------------------ */

typedef struct kin_state {
    uint32_t n;
    sph_particle_id id[1024];
    float x[2 * 1024], v[2 * 1024];
} kin_state;

static void read_kin(const sph_world *w, kin_state *s)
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
static void test_velocities_and_pushes(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *w = make_tank(backends[b], 0u, &log);
        if (!w) continue;
        float x[2 * 200];
        for (int i = 0; i < 200; ++i) {
            x[2 * i] = 0.005f + TG_DX * (float)(i % 20);
            x[2 * i + 1] = 0.005f + TG_DX * (float)(i / 20);
        }
        sph_particle_id first = 0;
        assert_int_equal(sph_world_add_particles(w, 200, x, NULL, &first), SPH_OK);
        static kin_state a, c;
        read_kin(w, &a);

        const sph_particle_id ids[3] = {first + 3, first + 40, first + 199};
        const float vel[6] = {1.0f, 2.0f, -0.5f, 0.25f, 0.0f, -3.0f};
        const sph_particle_id bad_ids[2] = {first + 3, first + 999};
        assert_int_equal(sph_world_set_particle_velocities(w, 2, bad_ids, vel), SPH_ERR_NOT_FOUND);
        const float nan_vel[6] = {1.0f, 2.0f, NAN, 0.0f};
        assert_int_equal(sph_world_set_particle_velocities(w, 2, ids, nan_vel), SPH_ERR_NONFINITE_INPUT);
        const float fast[6] = {1e9f, 0.0f};
        assert_int_equal(sph_world_set_particle_velocities(w, 1, ids, fast), SPH_ERR_INVALID_PARAMETER);
        read_kin(w, &c);
        assert_memory_equal(a.v, c.v, sizeof a.v); /* nothing changed */
        assert_int_equal(sph_world_set_particle_velocities(w, 3, ids, vel), SPH_OK);
        read_kin(w, &c);
        for (uint32_t r = 0; r < c.n; ++r) {
            const int k = c.id[r] == ids[0] ? 0 : c.id[r] == ids[1] ? 1 : c.id[r] == ids[2] ? 2 : -1;
            const float want[2] = {k >= 0 ? vel[2 * k] : 0.0f, k >= 0 ? vel[2 * k + 1] : 0.0f};
            assert_true(c.v[2 * r] == want[0] && c.v[2 * r + 1] == want[1]);
        }

        /* a fan: +0.5 m/s along x in a box */
        sph_push fan;
        memset(&fan, 0, sizeof fan);
        fan.shape = SPH_REGION_BOX;
        fan.center[0] = 0.1f;
        fan.center[1] = 0.05f;
        fan.half_extents[0] = 0.05f;
        fan.half_extents[1] = 0.03f;
        fan.direction[0] = 2.0f; /* normalised inside */
        fan.strength = 0.5f;
        sph_push bad = fan;
        bad.direction[0] = 0.0f;
        uint32_t count = 7;
        assert_int_equal(sph_world_apply_push(w, &bad, &count), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(count, 0);
        bad = fan;
        bad.center[1] = NAN;
        assert_int_equal(sph_world_apply_push(w, &bad, NULL), SPH_ERR_NONFINITE_INPUT);
        bad = fan;
        bad.radial = 1; /* radial needs a sphere */
        assert_int_equal(sph_world_apply_push(w, &bad, NULL), SPH_ERR_INVALID_PARAMETER);
        bad = fan;
        bad.half_extents[1] = -1.0f;
        assert_int_equal(sph_world_apply_push(w, &bad, NULL), SPH_ERR_INVALID_PARAMETER);
        read_kin(w, &a);
        assert_memory_equal(a.v, c.v, sizeof a.v);
        assert_int_equal(sph_world_apply_push(w, &fan, &count), SPH_OK);
        read_kin(w, &c);
        uint32_t inside = 0;
        for (uint32_t r = 0; r < c.n; ++r) {
            const int in = fabsf(a.x[2 * r] - 0.1f) <= 0.05f && fabsf(a.x[2 * r + 1] - 0.05f) <= 0.03f;
            inside += (uint32_t)in;
            assert_true(c.v[2 * r] == a.v[2 * r] + (in ? 0.5f : 0.0f));
            assert_true(c.v[2 * r + 1] == a.v[2 * r + 1]);
        }
        assert_true(inside > 20);
        assert_int_equal(count, inside);

        /* an explosion: outward, strength 1 at the centre falling to 0 at 0.06 m */
        sph_push boom;
        memset(&boom, 0, sizeof boom);
        boom.shape = SPH_REGION_SPHERE;
        boom.center[0] = 0.1f;
        boom.center[1] = 0.1f;
        boom.radius = 0.06f;
        boom.radial = 1;
        boom.strength = 1.0f;
        a = c;
        assert_int_equal(sph_world_apply_push(w, &boom, &count), SPH_OK);
        read_kin(w, &c);
        inside = 0;
        for (uint32_t r = 0; r < c.n; ++r) {
            const float rx = a.x[2 * r] - 0.1f, ry = a.x[2 * r + 1] - 0.1f, rr = sqrtf(rx * rx + ry * ry);
            const float dvx = c.v[2 * r] - a.v[2 * r], dvy = c.v[2 * r + 1] - a.v[2 * r + 1];
            if (rr <= 0.06f && rr > 0.0f) {
                ++inside;
                assert_true(dvx * rx + dvy * ry > 0.0f); /* outward */
                assert_true(fabsf(sqrtf(dvx * dvx + dvy * dvy) - (1.0f - rr / 0.06f)) < 1e-5f);
            } else {
                assert_true(dvx == 0.0f && dvy == 0.0f);
            }
        }
        assert_int_equal(count, inside);
        /* the step goes on from the pushed state */
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        sph_world_destroy(w);
    }
}

/* ---- raycast and field sampling ------------------------------------------ */

static uint32_t rng_state = 12345u;
static float rnd(void) /* [0, 1) */
{
    rng_state = rng_state * 1664525u + 1013904223u;
    return (float)(rng_state >> 8) / 16777216.0f;
}

/* A settling block of water in the tank (PBF, 40 steps). */
static sph_world *make_settled(sph_backend be, test_log *log)
{
    sph_world *w = make_tank(be, 0u, log);
    if (!w) return NULL;
    const float lo[3] = {0, 0, 0}, hi[3] = {0.4f, 0.12f, 0};
    assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
    for (int s = 0; s < 40; ++s) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    return w;
}

/* A jittered block of 10k particles, 2 x 0.5 m (no step: the query sees
 * them as added). */
static sph_world *make_block(sph_backend be, test_log *log)
{
    sph_world_def def = game_def(be, 0u, log);
    def.particle_capacity = 12000;
    sph_world *w = NULL;
    const sph_status st = sph_world_create(&def, &w);
    if (st == SPH_ERR_BACKEND_UNAVAILABLE) return NULL;
    assert_int_equal(st, SPH_OK);
    static float x[2 * 10000];
    for (int i = 0; i < 10000; ++i) {
        x[2 * i] = TG_DX * ((float)(i % 200) + 0.6f * (rnd() - 0.5f));
        x[2 * i + 1] = TG_DX * ((float)(i / 200) + 0.6f * (rnd() - 0.5f));
    }
    assert_int_equal(sph_world_add_particles(w, 10000, x, NULL, NULL), SPH_OK);
    return w;
}

/* The first particle along each of 1000 random rays is the brute-force one
 * (the same sphere test in double; a near tie may go either way, then the
 * fractions agree); a ray down onto the top sees an upward normal. */
static void test_raycast_matches_brute_force(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_world *w = make_block(backends[b], &log);
        if (!w) continue;
        static float kx[2 * 10000];
        static sph_particle_id kid[10000];
        sph_query kq = {0};
        kq.positions = kx;
        kq.ids = kid;
        kq.capacity = 10000;
        uint32_t kn = 0;
        assert_int_equal(sph_world_query(w, &kq, &kn), SPH_OK);
        const float radius = 0.5f * TG_DX;
        uint32_t hits = 0;
        const int rays = backends[b] == SPH_BACKEND_SCALAR ? 1000 : 100;
        for (int r = 0; r < rays; ++r) {
            /* rays of up to 0.2 m, from inside and outside the block */
            const float from[3] = {-0.1f + 2.2f * rnd(), -0.05f + 0.6f * rnd(), 0};
            const float to[3] = {from[0] + 0.2f * (rnd() - 0.5f), from[1] + 0.2f * (rnd() - 0.5f), 0};
            sph_raycast_hit hit;
            assert_int_equal(sph_world_raycast(w, from, to, radius, &hit), SPH_OK);
            double best = INFINITY;
            sph_particle_id best_id = 0;
            for (uint32_t i = 0; i < kn; ++i) {
                const double dx = (double)to[0] - from[0], dy = (double)to[1] - from[1];
                const double fx = (double)from[0] - kx[2 * i], fy = (double)from[1] - kx[2 * i + 1];
                const double a = dx * dx + dy * dy, bb = fx * dx + fy * dy;
                const double c = fx * fx + fy * fy - (double)radius * radius;
                double t;
                if (c <= 0.0) {
                    t = 0.0;
                } else {
                    const double disc = bb * bb - a * c;
                    if (bb >= 0.0 || disc < 0.0) continue;
                    t = (-bb - sqrt(disc)) / a;
                    if (t > 1.0) continue;
                }
                if (t < best) {
                    best = t;
                    best_id = kid[i];
                }
            }
            if (isinf(best)) {
                assert_int_equal(hit.hit, 0);
                continue;
            }
            assert_int_equal(hit.hit, 1);
            ++hits;
            if (hit.id != best_id) assert_true(fabs((double)hit.fraction - best) < 1e-5);
            assert_true(fabs((double)hit.fraction - best) < 1e-4);
            const float nl = sqrtf(hit.normal[0] * hit.normal[0] + hit.normal[1] * hit.normal[1]);
            assert_true(fabsf(nl - 1.0f) < 1e-4f);
        }
        assert_true(hits > (uint32_t)rays / 4);
        /* straight down onto the surface: the normal points up */
        const float from[3] = {0.5f, 0.58f, 0}, to[3] = {0.5f, 0.0f, 0};
        sph_raycast_hit hit;
        assert_int_equal(sph_world_raycast(w, from, to, radius, &hit), SPH_OK);
        assert_int_equal(hit.hit, 1);
        assert_true(hit.point[1] > 0.47f && hit.point[1] < 0.51f);
        assert_true(hit.normal[1] > 0.8f);
        /* bad input */
        const float nan3[3] = {NAN, 0, 0};
        assert_int_equal(sph_world_raycast(w, nan3, to, radius, &hit), SPH_ERR_NONFINITE_INPUT);
        assert_int_equal(hit.hit, 0);
        assert_int_equal(sph_world_raycast(w, from, to, 0.0f, &hit), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(sph_world_raycast(w, from, to, -1.0f, &hit), SPH_ERR_INVALID_PARAMETER);
        assert_int_equal(sph_world_raycast(w, from, to, radius, NULL), SPH_ERR_NULL_ARGUMENT);
        sph_world_destroy(w);
    }
}

/* Sampled at the particles, the density is the density pass's there (to
 * 1e-5 relative); in the water the point is inside and at rest, above it
 * outside with nothing near. */
static void test_field_sampling(void **state)
{
    (void)state;
    test_log log;
    sph_world *w = make_settled(SPH_BACKEND_SCALAR, &log);
    /* a density pass at the positions the step left (a sort first: the grid) */
    sph_substep_info info;
    memset(&info, 0, sizeof info);
    sph_pass_sort(w, &info);
    sph_pass_density(w, &info);
    static float x[2 * 1024], rho[1024];
    sph_query q = {0};
    q.positions = x;
    q.densities = rho;
    q.capacity = 1024;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    static sph_field_sample f[1024];
    assert_int_equal(sph_world_sample_field(w, n, x, f), SPH_OK);
    double worst = 0.0;
    for (uint32_t i = 0; i < n; ++i) worst = fmax(worst, fabs((double)f[i].density - rho[i]) / rho[i]);
    print_message("  density at %u particles: worst relative difference %.2e\n", (unsigned)n, worst);
    assert_true(worst <= 1e-5);
    const float pts[6] = {0.2f, 0.05f, 0.2f, 0.35f, 0.05f, 0.02f};
    sph_field_sample g[3];
    assert_int_equal(sph_world_sample_field(w, 3, pts, g), SPH_OK);
    assert_int_equal(g[0].inside, 1);
    assert_true(fabsf(g[0].density - 1000.0f) < 60.0f);
    assert_true(g[0].neighbors > 5);
    assert_true(fabsf(g[0].velocity[1]) < 0.1f);
    assert_true(g[0].pressure >= 0.0f);
    assert_int_equal(g[1].inside, 0);
    assert_int_equal(g[1].neighbors, 0);
    assert_true(g[1].density == 0.0f && g[1].velocity[0] == 0.0f);
    assert_int_equal(g[2].inside, 1);
    /* bad input: nothing written */
    const float bad[4] = {0.1f, 0.1f, INFINITY, 0.0f};
    g[0].density = -7.0f;
    assert_int_equal(sph_world_sample_field(w, 2, bad, g), SPH_ERR_NONFINITE_INPUT);
    assert_true(g[0].density == -7.0f);
    assert_int_equal(sph_world_sample_field(w, 2, NULL, g), SPH_ERR_NULL_ARGUMENT);
    sph_world_destroy(w);

    /* queries between steps change nothing the steps compute: a twin that
     * is never queried stays bitwise equal */
    sph_world *a = make_settled(SPH_BACKEND_SIMD, &log), *t = make_settled(SPH_BACKEND_SIMD, &log);
    for (int s = 0; s < 5; ++s) {
        assert_int_equal(sph_world_sample_field(a, 3, pts, g), SPH_OK);
        const float from[3] = {0.2f, 0.3f, 0}, to[3] = {0.25f, 0.0f, 0};
        sph_raycast_hit hit;
        assert_int_equal(sph_world_raycast(a, from, to, 0.005f, &hit), SPH_OK);
        assert_int_equal(hit.hit, 1);
        assert_int_equal(sph_world_step(a, 1.0f / 60.0f), SPH_OK);
        assert_int_equal(sph_world_step(t, 1.0f / 60.0f), SPH_OK);
    }
    static kin_state ka, kt;
    read_kin(a, &ka);
    read_kin(t, &kt);
    assert_int_equal(ka.n, kt.n);
    assert_memory_equal(ka.x, kt.x, sizeof ka.x);
    assert_memory_equal(ka.v, kt.v, sizeof ka.v);
    sph_world_destroy(a);
    sph_world_destroy(t);

    /* OpenCL: the host reads the device's particles */
    w = make_settled(SPH_BACKEND_OPENCL, &log);
    if (w) {
        assert_int_equal(sph_world_sample_field(w, 3, pts, g), SPH_OK);
        assert_int_equal(g[0].inside, 1);
        assert_int_equal(g[1].inside, 0);
        sph_world_destroy(w);
    }
}

/* ---- particle-body contacts ------------------------------------------------ */

/* A box of half the water's density dropped into a settled pool: contacts
 * name the box, their impulses sum to the momentum it received from the
 * fluid (m dv - m g t, within 5 %), it enters the water once; a small
 * buffer counts its overflow. */
static void test_contacts_of_a_dropped_box(void **state)
{
    (void)state;
    const sph_backend bes[2] = {SPH_BACKEND_SCALAR, SPH_BACKEND_SIMD};
    for (int b = 0; b < 2; ++b) {
        for (int small = 0; small <= (b == 0); ++small) { /* the overflow case on scalar only */
            test_log log;
            sph_world_def def = game_def(bes[b], 0u, &log);
            def.particle_spacing = 0.02f;
            def.contact_event_capacity = small ? 8 : 4096;
            def.domain_max[1] = 2.0f;
            sph_world *w = NULL;
            assert_int_equal(sph_world_create(&def, &w), SPH_OK);
            const float tmin[3] = {0, 0, 0}, tmax[3] = {1.0f, 0.8f, 0};
            assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.06f, SPH_BOX_OPEN_TOP, NULL),
                             SPH_OK);
            const float lo[3] = {0, 0, 0}, hi[3] = {1.0f, 0.3f, 0};
            assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
            for (int s = 0; s < 30; ++s) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            sph_body_def bd = sph_body_def_default();
            bd.shape = SPH_SHAPE_BOX;
            bd.half_extents[0] = 0.1f;
            bd.half_extents[1] = 0.05f;
            bd.position[0] = 0.5f;
            bd.position[1] = 0.45f;
            bd.linear_velocity[1] = -1.0f;
            bd.mass = 0.5f * 1000.0f * 0.2f * 0.1f;
            sph_body_id box = 0;
            assert_int_equal(sph_world_add_body(w, &bd, &box), SPH_OK);
            const sph_body *body = &w->bodies[(box - 1u) & 0xFFFFu];
            const float v0 = body->lin[1];
            double sum[2] = {0, 0}, fluid[2] = {0, 0}, t = 0.0;
            int entered = 0, left = 0;
            uint64_t dropped_total = 0;
            for (int s = 0; s < 45; ++s) {
                assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
                sph_stats st;
                assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
                t += 1.0 / 60.0 - st.dt_dropped;
                const sph_contact_event *ev = NULL;
                uint32_t n = 0;
                uint64_t dropped = 0;
                assert_int_equal(sph_world_contact_events(w, &ev, &n, &dropped), SPH_OK);
                assert_true(n <= def.contact_event_capacity);
                assert_int_equal(n + dropped, st.contacts);
                dropped_total += dropped;
                for (uint32_t k = 0; k < n; ++k) {
                    assert_int_equal(ev[k].body, box);
                    if (k) assert_true(ev[k].particle > ev[k - 1].particle);
                    const float nl =
                        sqrtf(ev[k].normal[0] * ev[k].normal[0] + ev[k].normal[1] * ev[k].normal[1]);
                    assert_true(fabsf(nl - 1.0f) < 1e-4f);
                    sum[0] += ev[k].impulse[0];
                    sum[1] += ev[k].impulse[1];
                }
                float f[3], tq[3];
                assert_int_equal(sph_body_get_force(w, box, f, tq), SPH_OK);
                fluid[0] += (double)f[0] * (1.0 / 60.0 - st.dt_dropped);
                fluid[1] += (double)f[1] * (1.0 / 60.0 - st.dt_dropped);
                const sph_body_water_event *we = NULL;
                uint32_t nw = 0;
                assert_int_equal(sph_world_body_water_events(w, &we, &nw), SPH_OK);
                for (uint32_t k = 0; k < nw; ++k) {
                    assert_int_equal(we[k].body, box);
                    entered += we[k].entered;
                    left += !we[k].entered;
                }
            }
            /* the momentum it received from the fluid: m dv less gravity's */
            const double got =
                (double)bd.mass * ((double)body->lin[1] - v0) - (double)bd.mass * def.gravity[1] * t;
            print_message(
                "  %s, %u-event buffer: contacts' impulse (%.4f, %.4f), fluid's (%.4f, %.4f), m dv - m g t "
                "%.4f N s, %lu dropped, entered %d left %d\n",
                b ? "simd" : "scalar", (unsigned)def.contact_event_capacity, sum[0], sum[1], fluid[0],
                fluid[1], got, (unsigned long)dropped_total, entered, left);
            assert_int_equal(entered, 1);
            assert_int_equal(left, 0);
            if (small) {
                assert_true(dropped_total > 0);
                sph_stats st;
                assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
                assert_int_equal(st.contacts_dropped, dropped_total);
            } else {
                assert_int_equal(dropped_total, 0);
                assert_true(got > 0.5); /* the water held it up */
                assert_true(fabs(sum[1] - got) <= 0.05 * fabs(got));
                assert_true(fabs(sum[0]) <= 0.05 * fabs(got));
            }
            assert_int_equal(sph_world_remove_body(w, box), SPH_OK);
            assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            uint32_t n = 9;
            assert_int_equal(sph_world_contact_events(w, NULL, &n, NULL), SPH_OK);
            assert_int_equal(n, 0);
            sph_world_destroy(w);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_data_input),
        cmocka_unit_test(test_no_data_costs_no_memory),
        cmocka_unit_test(test_lifetime_expires_on_time),
        cmocka_unit_test(test_snapshot_keeps_data),
        cmocka_unit_test(test_version_1_snapshot_loads),
        cmocka_unit_test(test_data_rides_through_500_steps),
        cmocka_unit_test(test_bad_emitter_input),
        cmocka_unit_test(test_emitter_capacity_and_event_overflow),
        cmocka_unit_test(test_emitter_and_drain),
        cmocka_unit_test(test_velocities_and_pushes),
        cmocka_unit_test(test_raycast_matches_brute_force),
        cmocka_unit_test(test_field_sampling),
        cmocka_unit_test(test_contacts_of_a_dropped_box),
    };
    /* SPH_TEST_FILTER=test_emitter* runs only the tests whose names match */
    const char *filter = getenv("SPH_TEST_FILTER");
    if (filter && *filter) cmocka_set_test_filter(filter);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
