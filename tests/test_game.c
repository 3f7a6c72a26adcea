/* SPDX-License-Identifier: MIT */
/* What a game attaches to the fluid (issue 22, docs/game_features.md): the
 * per-particle user value, colour and lifetime ride with their particle
 * through sorts, removals (by id, out of the domain, expiry), rollback and
 * snapshots, on every backend; bad input gets a status and changes nothing. */
#include "test_util.h"

#include <math.h>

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
        add_with_data(w, 200, origin, 20, NULL);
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
        assert_true(st.expired_total >= 30); /* 40 of the first 200 had <= 4 s to live */
        assert_true(st.removed_out_of_domain >= jets / 2);
        assert_int_equal(sph_world_particle_count(w), 200 + jets - 20 - st.expired_total -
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_data_input),           cmocka_unit_test(test_no_data_costs_no_memory),
        cmocka_unit_test(test_lifetime_expires_on_time), cmocka_unit_test(test_snapshot_keeps_data),
        cmocka_unit_test(test_version_1_snapshot_loads), cmocka_unit_test(test_data_rides_through_500_steps),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
