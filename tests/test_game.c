/* SPDX-License-Identifier: MIT */
/* What a game attaches to the fluid (issue 22, docs/game_features.md): the
 * per-particle user value, colour and lifetime ride with their particle
 * through sorts, removals (by id, out of the domain, expiry), rollback and
 * snapshots, on every backend; emitters, drains and removal events; bad
 * input gets a status and changes nothing. The queries, pushes and contacts
 * are in tests/test_game_queries.c. */
#include "test_game.h"
#include "test_poison.h"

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
    /* less the data word and the DFSPH pair (8 bytes before the CRC, version 3) */
    const size_t size1 = size - 4 - 8;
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
    assert_non_null(strstr(log.last, "1 emitter asked; capacity 8 (def.emitter_capacity), 8 in use"));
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

/* Removal order and ids are deterministic: the same inputs twice give the
 * same removal events (ids, reasons, positions) and the same particles. */
static void test_removals_are_deterministic(void **state)
{
    (void)state;
    static sph_removal_event seen[2][2048];
    uint32_t count[2] = {0, 0};
    static sph_particle_id end_id[2][2048];
    static float end_x[2][2 * 2048];
    uint32_t end_n[2] = {0, 0};
    for (int run = 0; run < 2; ++run) {
        test_log log;
        sph_world *w = make_pool(SPH_BACKEND_SIMD, 2048, 64, &log);
        sph_emitter_def e = sph_emitter_def_default();
        e.shape = SPH_EMITTER_DISC;
        e.position[0] = 0.5f;
        e.position[1] = 0.4f;
        e.radius = 0.03f;
        e.velocity[0] = 1.0f;
        e.rate = 400.0f;
        e.lifetime = 0.6f;
        assert_int_equal(sph_world_add_emitter(w, &e, NULL), SPH_OK);
        sph_drain_def d = sph_drain_def_default();
        d.shape = SPH_DRAIN_CIRCLE;
        d.center[0] = 0.9f;
        d.center[1] = 0.05f;
        d.radius = 0.1f;
        assert_int_equal(sph_world_add_drain(w, &d, NULL), SPH_OK);
        for (int s = 0; s < 60; ++s) {
            assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            const sph_removal_event *ev = NULL;
            uint32_t n = 0;
            assert_int_equal(sph_world_removal_events(w, &ev, &n, NULL), SPH_OK);
            for (uint32_t k = 0; k < n && count[run] < 2048; ++k) seen[run][count[run]++] = ev[k];
        }
        sph_query q = {0};
        q.ids = end_id[run];
        q.positions = end_x[run];
        q.capacity = 2048;
        assert_int_equal(sph_world_query(w, &q, &end_n[run]), SPH_OK);
        sph_world_destroy(w);
    }
    print_message("  %u removal events, %u particles left\n", (unsigned)count[0], (unsigned)end_n[0]);
    assert_true(count[0] > 50);
    assert_int_equal(count[0], count[1]);
    assert_memory_equal(seen[0], seen[1], count[0] * sizeof(sph_removal_event));
    assert_int_equal(end_n[0], end_n[1]);
    assert_memory_equal(end_id[0], end_id[1], end_n[0] * sizeof(sph_particle_id));
    assert_memory_equal(end_x[0], end_x[1], 2 * end_n[0] * sizeof(float));
}

/* A fast point nozzle (3 m/s, 5 spacings a step) pours 200 particles a
 * second, more than one a step: its stream keeps them apart. */
static void test_fast_nozzle(void **state)
{
    (void)state;
    test_log log;
    sph_world *w = make_pool(SPH_BACKEND_SIMD, 2048, 0, &log);
    sph_emitter_def e = sph_emitter_def_default();
    e.position[0] = 0.5f;
    e.position[1] = 0.55f;
    e.velocity[0] = 1.0f;
    e.velocity[1] = -2.8f;
    e.rate = 200.0f;
    sph_emitter_id id = 0;
    assert_int_equal(sph_world_add_emitter(w, &e, &id), SPH_OK);
    float worst_gap = INFINITY;
    for (int s = 0; s < 60; ++s) {
        sph_particle_id next = 0;
        assert_int_equal(sph_world_add_particles(w, 0, NULL, NULL, &next), SPH_OK);
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        worst_gap = fminf(worst_gap, min_gap_of_new(w, next));
    }
    sph_emitter_info info;
    assert_int_equal(sph_world_get_emitter_info(w, id, &info), SPH_OK);
    print_message("  fast nozzle: %lu emitted in 1 s (200 asked), %lu blocked, closest new %.2f dx\n",
                  (unsigned long)info.emitted, (unsigned long)info.blocked, (double)(worst_gap / TG_DX));
    assert_true(fabs((double)info.emitted - 200.0) <= 10.0);
    assert_true(worst_gap >= 0.5f * TG_DX);
    sph_world_destroy(w);
}

/* A particle gone NaN is removed after the rollback (issue 26's recovery)
 * and reported as SPH_REMOVED_NUMERICAL; the failed substeps' events are
 * forgotten. */
static void test_numerical_removal_event(void **state)
{
    (void)state;
    const sph_backend bes[2] = {SPH_BACKEND_SCALAR, SPH_BACKEND_SIMD};
    for (int b = 0; b < 2; ++b) {
        test_log log;
        sph_world *w = make_pool(bes[b], 512, 16, &log);
        const float lo[3] = {0.1f, 0.0f, 0}, hi[3] = {0.3f, 0.1f, 0};
        assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        const float one[2] = {0.6f, 0.3f};
        sph_particle_id bad = 0;
        assert_int_equal(sph_world_add_particles(w, 1, one, NULL, &bad), SPH_OK);
        test_poison_last_particle(w);
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_ERR_NUMERICAL);
        const sph_removal_event *ev = NULL;
        uint32_t n = 0;
        assert_int_equal(sph_world_removal_events(w, &ev, &n, NULL), SPH_OK);
        assert_int_equal(n, 1);
        assert_int_equal(ev[0].id, bad);
        assert_int_equal(ev[0].reason, SPH_REMOVED_NUMERICAL);
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        assert_int_equal(sph_world_removal_events(w, &ev, &n, NULL), SPH_OK);
        assert_int_equal(n, 0);
        sph_world_destroy(w);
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
        cmocka_unit_test(test_removals_are_deterministic),
        cmocka_unit_test(test_fast_nozzle),
        cmocka_unit_test(test_numerical_removal_event),
    };
    /* SPH_TEST_FILTER=test_emitter* runs only the tests whose names match */
    const char *filter = getenv("SPH_TEST_FILTER");
    if (filter && *filter) cmocka_set_test_filter(filter);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
