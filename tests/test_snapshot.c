/* Snapshots: bitwise round trip (also after stepping on), and every kind of
 * damaged snapshot refused with a status and the world unchanged. */
#include "test_util.h"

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
    sph_query q = {s->x, s->v, s->rho, s->p, s->id, 2000};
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip_is_bitwise),
        cmocka_unit_test(test_damaged_snapshots_are_refused),
    };
    return cmocka_run_group_tests_name("snapshot", tests, NULL, NULL);
}
