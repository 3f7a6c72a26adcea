/* SPDX-License-Identifier: MIT */
/* A step that goes NaN/Inf does not brick the world (issue 26, item 2): the
 * step is rolled back, the particles at fault are removed, counted in
 * stats.removed_numerical and named in a warning, and the next steps go on.
 * The bad states are planted from inside (tests/test_poison.h): the API
 * refuses every input that could make one. Every solver, scalar and SIMD
 * (OpenCL in test_opencl.c's rollback cases). */
#include "test_util.h"

#include <float.h>
#include <math.h>
#include <stdio.h>

#include "test_poison.h"

typedef enum poison { POISON_V_NAN, POISON_V_INF, POISON_X_NAN, POISON_COUNT } poison;
static const char *const poison_names[POISON_COUNT] = {"v NaN", "v Inf", "x NaN"};

static const sph_solver solvers[] = {SPH_SOLVER_WCSPH, SPH_SOLVER_DFSPH, SPH_SOLVER_PBF};
static const sph_backend backends[] = {SPH_BACKEND_SCALAR, SPH_BACKEND_SIMD};

/* A 2D tank with a block of water (two steps taken) and one more particle
 * at (0.3, 0.3) whose state is then poisoned; *bad is its id. */
static sph_world *make_poisoned(sph_backend be, sph_solver solver, poison kind, test_log *log,
                                sph_particle_id *bad)
{
    sph_world_def def = test_def(2, log);
    def.backend = be;
    def.solver = solver;
    def.particle_capacity = 512;
    def.boundary_capacity = 512;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.4f, 0.4f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.04f, SPH_BOX_CLOSED, NULL), SPH_OK);
    const float lo[3] = {0, 0, 0}, hi[3] = {0.2f, 0.2f, 0};
    assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
    for (int s = 0; s < 2; ++s) assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_OK);
    const float pos[2] = {0.3f, 0.3f};
    assert_int_equal(sph_world_add_particles(w, 1, pos, NULL, bad), SPH_OK);
    if (kind == POISON_V_NAN) {
        test_poison_last_particle(w);
    } else {
        sph_backend_sync_to_host(w, SPH_FIELD_ALL);
        float *slot = kind == POISON_V_INF ? w->v : w->x;
        slot[(size_t)w->dim * (w->n - 1) + 1] = kind == POISON_V_INF ? INFINITY : NAN;
        sph_backend_host_changed(w);
    }
    return w;
}

static void test_poisoned_particle_is_removed(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b)
        for (size_t s = 0; s < sizeof solvers / sizeof solvers[0]; ++s)
            for (int k = 0; k < POISON_COUNT; ++k) {
                test_log log;
                sph_particle_id bad = 0;
                sph_world *w = make_poisoned(backends[b], solvers[s], (poison)k, &log, &bad);
                const uint32_t n = sph_world_particle_count(w);
                print_message("  backend %d solver %d, %s\n", (int)backends[b], (int)solvers[s],
                              poison_names[k]);
                /* the step that meets it fails and is rolled back ... */
                assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_ERR_NUMERICAL);
                /* ... and the next steps go on without the particle */
                for (int t = 0; t < 5; ++t) assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_OK);
                assert_int_equal(sph_world_particle_count(w), n - 1);
                sph_stats st;
                assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
                assert_int_equal(st.removed_numerical, 1);
                assert_int_equal(st.removed_out_of_domain, 0);
                assert_int_equal(st.steps, 7);
                sph_world_destroy(w);
            }
}

/* The warning names the particle, and the failed call's state is the one
 * before it less that particle: nothing else moved. */
static void test_removal_is_named_and_exact(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b) {
        test_log log;
        sph_particle_id bad = 0;
        sph_world *w = make_poisoned(backends[b], SPH_SOLVER_WCSPH, POISON_V_NAN, &log, &bad);
        enum { CAP = 512 };
        static float x0[2 * CAP], x1[2 * CAP];
        static sph_particle_id id0[CAP], id1[CAP];
        sph_query q = {0};
        q.positions = x0;
        q.ids = id0;
        q.capacity = CAP;
        uint32_t n0 = 0, n1 = 0;
        assert_int_equal(sph_world_query(w, &q, &n0), SPH_OK);
        char needle[32];
        snprintf(needle, sizeof needle, "%u", (unsigned)bad);
        int warned = 0;
        test_log *lg = &log;
        const int before = lg->count;
        assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_ERR_NUMERICAL);
        /* the last message: the warning after the error */
        assert_true(lg->count >= before + 2);
        warned = lg->last_level == SPH_LOG_WARN && strstr(lg->last, needle) != NULL;
        if (!warned) fail_msg("last log \"%s\" is no warning naming particle %s", lg->last, needle);
        q.positions = x1;
        q.ids = id1;
        assert_int_equal(sph_world_query(w, &q, &n1), SPH_OK);
        assert_int_equal(n1, n0 - 1);
        /* ids ascending: the bad one was added last, so it was the last */
        assert_int_equal(id0[n0 - 1], bad);
        assert_memory_equal(id0, id1, n1 * sizeof(sph_particle_id));
        assert_memory_equal(x0, x1, 2 * n1 * sizeof(float));
        sph_world_destroy(w);
    }
}

/* A state every check passes that blows up in the step (the library's
 * limits leave no such state the API can make: every def field at its
 * largest accepted value steps without a NaN on every solver, measured):
 * the lid's samples near the lone particle, moved to (0.3, 0.38), get a NaN volume.
 * The particle goes NaN in the substep and is removed; the fluid below is
 * out of the samples' reach and goes on. */
static void test_blow_up_is_removed(void **state)
{
    (void)state;
    for (size_t b = 0; b < sizeof backends / sizeof backends[0]; ++b)
        for (size_t s = 0; s < sizeof solvers / sizeof solvers[0]; ++s) {
            test_log log;
            sph_particle_id bad = 0;
            sph_world *w = make_poisoned(backends[b], solvers[s], POISON_COUNT, &log, &bad);
            sph_backend_sync_to_host(w, SPH_FIELD_ALL);
            float *x = w->x + (size_t)w->dim * (w->n - 1);
            x[1] = 0.38f; /* for the helper's NaN: sound, near the lid */
            uint32_t poisoned = 0;
            for (uint32_t j = 0; j < w->nb; ++j) {
                const float dx = w->bx[2 * j] - x[0], dy = w->bx[2 * j + 1] - x[1];
                if (dx * dx + dy * dy < 4.0f * w->h * w->h) {
                    w->bpsi[j] = NAN;
                    ++poisoned;
                }
            }
            sph_backend_host_changed(w);
            const uint32_t n = sph_world_particle_count(w);
            print_message("  backend %d solver %d: %u samples poisoned\n", (int)backends[b], (int)solvers[s],
                          (unsigned)poisoned);
            assert_true(poisoned > 0);
            assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_ERR_NUMERICAL);
            sph_stats st;
            assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
            assert_int_equal(st.removed_numerical, 1);
            char needle[48];
            snprintf(needle, sizeof needle, "went NaN/Inf (ids %u)", (unsigned)bad);
            if (!strstr(log.last, needle)) fail_msg("last log \"%s\" lacks \"%s\"", log.last, needle);
            for (int t = 0; t < 5; ++t) assert_int_equal(sph_world_step(w, 1.0f / 120.0f), SPH_OK);
            assert_int_equal(sph_world_particle_count(w), n - 1);
            sph_world_destroy(w);
        }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_poisoned_particle_is_removed),
        cmocka_unit_test(test_removal_is_named_and_exact),
        cmocka_unit_test(test_blow_up_is_removed),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
