/* SPDX-License-Identifier: MIT */
/* Memory: sph_world_create allocates everything through the def's allocator;
 * adding, stepping, querying and removing allocate nothing; destroy frees it
 * all; a failing allocator at any point of create leaks nothing; and a
 * failed allocation anywhere in a world's life (the sweep at the end) fails
 * only its own call, leaving a world that steps on. */
#include "test_util.h"

#define NO_FAIL (-1L)

typedef struct scene {
    int dim;
    float tank_min[3], tank_max[3]; /* inner region of the container */
    float fluid_min[3], fluid_max[3];
    uint32_t particle_capacity, boundary_capacity;
} scene;

/* 2D: 10 x 10 = 100 fluid particles; 3D: 6 x 8 x 6 = 288 (spacing 0.02) */
static const scene scene_2d = {2, {0, 0, 0}, {0.4f, 0.3f, 0}, {0, 0, 0}, {0.2f, 0.2f, 0}, 256, 1024};
static const scene scene_3d = {3,   {0, 0, 0}, {0.2f, 0.24f, 0.2f}, {0, 0, 0}, {0.12f, 0.16f, 0.12f},
                               512, 4096};

static sph_world_def scene_def(const scene *sc, test_log *log, test_alloc *counter)
{
    sph_world_def def = test_def(sc->dim, log);
    def.particle_capacity = sc->particle_capacity;
    def.boundary_capacity = sc->boundary_capacity;
    def.allocator.alloc = test_alloc_fn;
    def.allocator.free = test_free_fn;
    def.allocator.user = counter;
    return def;
}

static void reset_counter(test_alloc *c, long fail_after)
{
    c->allocs = c->frees = c->live = 0;
    c->fail_after = fail_after;
}

/* Allocations sph_world_create makes for this scene. */
static long create_alloc_count(const scene *sc)
{
    test_log log;
    test_alloc counter;
    reset_counter(&counter, NO_FAIL);
    sph_world_def def = scene_def(sc, &log, &counter);
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_non_null(w);
    const long n = counter.allocs;
    assert_int_equal(counter.live, n);
    assert_int_equal(counter.frees, 0);
    sph_world_destroy(w);
    assert_int_equal(counter.live, 0);
    assert_int_equal(counter.frees, n);
    assert_int_equal(log.count, 0);
    return n;
}

static void check_no_alloc_after_create(const scene *sc)
{
    test_log log;
    test_alloc counter;
    reset_counter(&counter, NO_FAIL);
    sph_world_def def = scene_def(sc, &log, &counter);
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_non_null(w);
    const long allocs = counter.allocs, live = counter.live;
    assert_true(allocs > 0);
    assert_int_equal(live, allocs);

    uint32_t nb = 0, n = 0;
    assert_int_equal(sph_world_add_boundary_box(w, sc->tank_min, sc->tank_max, 0.04f, SPH_BOX_CLOSED, &nb),
                     SPH_OK);
    assert_true(nb > 0);
    assert_int_equal(sph_world_add_box(w, sc->fluid_min, sc->fluid_max, NULL, &n), SPH_OK);
    assert_int_equal(n, sc->dim == 2 ? 100 : 288);
    const float extra[3] = {0.3f, 0.25f, 0.15f}, post[3] = {-0.5f, -0.5f, -0.5f};
    assert_int_equal(sph_world_add_particles(w, 1, extra, NULL, NULL), SPH_OK);
    assert_int_equal(sph_world_add_boundary_particles(w, 1, post), SPH_OK);
    ++n;
    ++nb;
    /* adding allocates nothing either */
    assert_int_equal(counter.allocs, allocs);

    for (int s = 0; s < 20; ++s) assert_int_equal(sph_world_step(w, 1.0f / 240.0f), SPH_OK);
    assert_int_equal(sph_world_particle_count(w), n);

    const size_t d = (size_t)sc->dim;
    float *x = (float *)calloc(n * d, sizeof(float)), *v = (float *)calloc(n * d, sizeof(float));
    float *rho = (float *)calloc(n, sizeof(float)), *p = (float *)calloc(n, sizeof(float));
    sph_particle_id *ids = (sph_particle_id *)calloc(n, sizeof(sph_particle_id));
    sph_particle_id *box_ids = (sph_particle_id *)calloc(n, sizeof(sph_particle_id));
    float *bx = (float *)calloc(nb * d, sizeof(float));
    assert_true(x && v && rho && p && ids && box_ids && bx);

    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = x;
    q.velocities = v;
    q.densities = rho;
    q.pressures = p;
    q.ids = ids;
    q.capacity = n;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    assert_int_equal(got, n);
    for (uint32_t i = 0; i < n; ++i) assert_true(rho[i] > 0.0f);
    q.capacity = n - 1; /* the error path allocates nothing either */
    assert_int_equal(sph_world_query(w, &q, &got), SPH_ERR_BUFFER_TOO_SMALL);

    const float lo[3] = {-1, -1, -1}, hi[3] = {1, 1, 1};
    assert_int_equal(sph_world_query_aabb(w, lo, hi, box_ids, n, &got), SPH_OK);
    assert_int_equal(got, n);
    assert_memory_equal(box_ids, ids, n * sizeof(sph_particle_id));

    sph_stats st;
    assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
    assert_int_equal(st.steps, 20);
    assert_int_equal(st.particle_count, n);
    assert_int_equal(st.boundary_count, nb);

    assert_int_equal(sph_world_query_boundary(w, bx, nb, &got), SPH_OK);
    assert_int_equal(got, nb);

    const sph_particle_id gone[3] = {ids[0], ids[n / 2], ids[n - 1]};
    assert_int_equal(sph_world_remove_particles(w, 3, gone), SPH_OK);
    assert_int_equal(sph_world_particle_count(w), n - 3);
    assert_int_equal(sph_world_step(w, 1.0f / 240.0f), SPH_OK);

    /* step, queries and removal allocated and freed nothing */
    assert_int_equal(counter.allocs, allocs);
    assert_int_equal(counter.frees, 0);
    assert_int_equal(counter.live, live);
    assert_int_equal(log.count, 1); /* the BUFFER_TOO_SMALL above */

    sph_world_destroy(w);
    assert_int_equal(counter.live, 0);
    assert_int_equal(counter.frees, allocs);
    free(x);
    free(v);
    free(rho);
    free(p);
    free(ids);
    free(box_ids);
    free(bx);
}

static void test_no_alloc_after_create_2d(void **state)
{
    (void)state;
    check_no_alloc_after_create(&scene_2d);
}

static void test_no_alloc_after_create_3d(void **state)
{
    (void)state;
    check_no_alloc_after_create(&scene_3d);
}

/* Failing the N-th allocation of create, for every N, returns
 * OUT_OF_MEMORY, no world, one logged error and no leak. */
static void check_alloc_failure_injection(const scene *sc)
{
    const long total = create_alloc_count(sc);
    assert_true(total > 1);
    for (long fail = 0; fail < total; ++fail) {
        test_log log;
        test_alloc counter;
        reset_counter(&counter, fail);
        sph_world_def def = scene_def(sc, &log, &counter);
        int dummy = 0;
        sph_world *w = (sph_world *)(void *)&dummy;
        assert_int_equal(sph_world_create(&def, &w), SPH_ERR_OUT_OF_MEMORY);
        assert_null(w);
        assert_int_equal(counter.allocs, fail); /* the first `fail` succeeded */
        assert_int_equal(counter.live, 0);
        assert_int_equal(counter.frees, counter.allocs);
        assert_int_equal(log.count, 1);
        assert_int_equal(log.last_level, SPH_LOG_ERROR);
    }
    /* exactly enough allocations, and no limit: both succeed and work */
    const long limits[2] = {total, NO_FAIL};
    for (int k = 0; k < 2; ++k) {
        test_log log;
        test_alloc counter;
        reset_counter(&counter, limits[k]);
        sph_world_def def = scene_def(sc, &log, &counter);
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&def, &w), SPH_OK);
        assert_non_null(w);
        assert_int_equal(counter.allocs, total);
        uint32_t n = 0;
        assert_int_equal(sph_world_add_box(w, sc->fluid_min, sc->fluid_max, NULL, &n), SPH_OK);
        assert_int_equal(sph_world_step(w, 1.0f / 240.0f), SPH_OK);
        assert_int_equal(sph_world_particle_count(w), n);
        assert_int_equal(counter.allocs, total);
        sph_world_destroy(w);
        assert_int_equal(counter.live, 0);
        assert_int_equal(log.count, 0);
    }
}

static void test_alloc_failure_injection_2d(void **state)
{
    (void)state;
    check_alloc_failure_injection(&scene_2d);
}

static void test_alloc_failure_injection_3d(void **state)
{
    (void)state;
    check_alloc_failure_injection(&scene_3d);
}

/* The edge capacities take other paths through create (a boundary of
 * capacity 0 still gets its arrays): failure injection holds there too. */
static void test_alloc_failure_injection_edge_capacities(void **state)
{
    (void)state;
    scene small = scene_2d, empty_boundary = scene_3d;
    small.particle_capacity = 100; /* exactly the fluid box */
    small.boundary_capacity = 1;
    empty_boundary.boundary_capacity = 0;
    check_alloc_failure_injection(&small);
    check_alloc_failure_injection(&empty_boundary);
}

/* Alignment requests are powers of two no larger than 64 (sph.h). */
typedef struct align_probe {
    test_alloc counter;
    size_t max_align, bad;
} align_probe;

static void *probe_alloc(size_t size, size_t align, void *user)
{
    align_probe *pr = (align_probe *)user;
    if (align == 0 || (align & (align - 1)) != 0 || align > 64) pr->bad++;
    if (align > pr->max_align) pr->max_align = align;
    void *ptr = test_alloc_fn(size, align, &pr->counter);
    if (ptr && ((uintptr_t)ptr & (align - 1)) != 0) pr->bad++;
    return ptr;
}

static void probe_free(void *ptr, void *user) { test_free_fn(ptr, &((align_probe *)user)->counter); }

static void test_alloc_alignment_requests(void **state)
{
    (void)state;
    align_probe pr;
    memset(&pr, 0, sizeof pr);
    pr.counter.fail_after = NO_FAIL;
    test_log log;
    sph_world_def def = test_def(3, &log);
    def.particle_capacity = 100;
    def.boundary_capacity = 100;
    def.allocator.alloc = probe_alloc;
    def.allocator.free = probe_free;
    def.allocator.user = &pr;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_true(pr.counter.allocs > 0);
    assert_int_equal(pr.bad, 0);
    assert_true(pr.max_align >= 1 && pr.max_align <= 64);
    sph_world_destroy(w);
    assert_int_equal(pr.counter.live, 0);
}

/* ---- failure injection over a world's whole life ---------------------------- */

/* Fails the fail_at-th allocation (0-based, counted from create on) and, when
 * sticky, every one after it; the rest go to the counting allocator. */
typedef struct injector {
    test_alloc counter;
    long calls, fail_at, failed;
    int sticky;
} injector;

static void *inject_alloc(size_t size, size_t align, void *user)
{
    injector *in = (injector *)user;
    const long k = in->calls++;
    if (in->fail_at >= 0 && (k == in->fail_at || (in->sticky && k > in->fail_at))) {
        in->failed++;
        return NULL;
    }
    return test_alloc_fn(size, align, &in->counter);
}

static void inject_free(void *ptr, void *user) { test_free_fn(ptr, &((injector *)user)->counter); }

typedef struct sweep_case {
    sph_backend backend;
    sph_solver solver;
} sweep_case;

/* What a failed call must leave as it was: the particles and the pipeline. */
typedef struct sweep_state {
    uint32_t n;
    float x[2 * 256], v[2 * 256];
    sph_particle_id id[256];
    int pass_enabled[SPH_PASS_COUNT];
    uint32_t boundary_count;
} sweep_state;

static void sweep_read(const sph_world *w, sweep_state *s)
{
    memset(s, 0, sizeof *s);
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = s->x;
    q.velocities = s->v;
    q.ids = s->id;
    q.capacity = 256;
    assert_int_equal(sph_world_query(w, &q, &s->n), SPH_OK);
    sph_stats st;
    assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
    memcpy(s->pass_enabled, st.pass_enabled, sizeof s->pass_enabled);
    s->boundary_count = st.boundary_count;
}

/* One call of the scenario: if an allocation failed inside it, it returned an
 * error, changed nothing, and the world steps on; if none failed, it worked. */
static void sweep_check(sph_world *w, const injector *in, long failed_before, const sweep_state *before,
                        sph_status st, const char *what)
{
    if (in->failed == failed_before) {
        if (st != SPH_OK) fail_msg("%s: %s with no allocation failed", what, sph_status_name(st));
        return;
    }
    if (st == SPH_OK) fail_msg("%s: an allocation failed but it returned SPH_OK", what);
    sweep_state after;
    sweep_read(w, &after);
    if (memcmp(before, &after, sizeof after) != 0) fail_msg("%s failed but changed the world", what);
    assert_int_equal(sph_world_step(w, 1.0f / 240.0f), SPH_OK);
}

#define SWEEP_CALL(w, in, expr)                                                                              \
    do {                                                                                                     \
        static sweep_state before_;                                                                          \
        sweep_read((w), &before_);                                                                           \
        const long failed_ = (in)->failed;                                                                   \
        sweep_check((w), (in), failed_, &before_, (expr), #expr);                                            \
    } while (0)

/* A 2D world through create, effects switched in several orders (surface
 * tension off while XSPH goes on among them), bodies added and removed, and
 * 100 steps with effect changes between them. Returns the allocations made
 * after create; *out_total (may be NULL) = all the scenario made. */
static long sweep_scenario(const sweep_case *sc, long fail_at, int sticky, long *out_total)
{
    injector in;
    memset(&in, 0, sizeof in);
    in.counter.fail_after = NO_FAIL;
    in.fail_at = fail_at;
    in.sticky = sticky;
    test_log log;
    sph_world_def def = test_def(2, &log);
    def.backend = sc->backend;
    def.solver = sc->solver;
    def.particle_capacity = 256;
    def.boundary_capacity = 1024;
    def.body_capacity = 4;
    def.body_sample_capacity = 512;
    def.effects = SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION;
    def.allocator.alloc = inject_alloc;
    def.allocator.free = inject_free;
    def.allocator.user = &in;
    sph_world *w = NULL;
    const sph_status cst = sph_world_create(&def, &w);
    if (in.failed) {
        assert_int_equal(cst, SPH_ERR_OUT_OF_MEMORY);
        assert_null(w);
        assert_int_equal(in.counter.live, 0);
        if (out_total) *out_total = in.calls;
        return 0;
    }
    assert_int_equal(cst, SPH_OK);
    const long at_create = in.calls;
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.4f, 0.3f, 0}, fmax[3] = {0.2f, 0.2f, 0};
    SWEEP_CALL(w, &in, sph_world_add_boundary_box(w, tmin, tmax, 0.04f, SPH_BOX_CLOSED, NULL));
    SWEEP_CALL(w, &in, sph_world_add_box(w, tmin, fmax, NULL, NULL));
    static const uint32_t orders[] = {
        SPH_EFFECT_VISCOSITY | SPH_EFFECT_XSPH, /* surface tension off, XSPH on: the reported crash */
        SPH_EFFECT_ALL | SPH_EFFECT_XSPH,
        SPH_EFFECT_NONE,
        SPH_EFFECT_SURFACE_TENSION,
        SPH_EFFECT_XSPH,
        SPH_EFFECT_ALL,
        SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_XSPH,
        SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION,
    };
    const size_t n_orders = sizeof orders / sizeof orders[0];
    for (size_t k = 0; k < n_orders; ++k) {
        SWEEP_CALL(w, &in, sph_world_set_effects(w, orders[k]));
        SWEEP_CALL(w, &in, sph_world_step(w, 1.0f / 240.0f));
    }
    sph_body_def box = sph_body_def_default(), disc = sph_body_def_default();
    box.position[0] = 0.3f;
    box.position[1] = 0.1f;
    box.half_extents[0] = box.half_extents[1] = 0.03f;
    disc.shape = SPH_SHAPE_CIRCLE;
    disc.radius = 0.03f;
    disc.position[0] = 0.3f;
    disc.position[1] = 0.22f;
    disc.mass = 1.0f;
    disc.inertia[0] = 0.001f;
    sph_body_id bodies[2] = {0, 0};
    SWEEP_CALL(w, &in, sph_world_add_body(w, &box, &bodies[0]));
    for (int s = 0; s < 100; ++s) {
        if (s % 10 == 5) SWEEP_CALL(w, &in, sph_world_set_effects(w, orders[(size_t)s / 10 % n_orders]));
        if (s == 20) SWEEP_CALL(w, &in, sph_world_add_body(w, &disc, &bodies[1]));
        if (s == 40 && bodies[0]) SWEEP_CALL(w, &in, sph_world_remove_body(w, bodies[0]));
        if (s == 60) SWEEP_CALL(w, &in, sph_world_add_body(w, &box, &bodies[0]));
        SWEEP_CALL(w, &in, sph_world_step(w, 1.0f / 240.0f));
    }
    assert_int_equal(sph_world_particle_count(w), 100);
    const long after_create = in.calls - at_create;
    if (out_total) *out_total = in.calls;
    sph_world_destroy(w);
    assert_int_equal(in.counter.live, 0);
    return after_create;
}

/* Every allocation of the scenario failed in turn, alone and with all after
 * it, on scalar and SIMD, WCSPH and DFSPH: no crash (CI runs this under
 * ASan), every failing call an error that changed nothing, and after
 * create the scenario allocates nothing at all (sph.h, sph_world_create). */
static void test_alloc_failure_sweep_whole_life(void **state)
{
    (void)state;
    const sweep_case cases[] = {{SPH_BACKEND_SCALAR, SPH_SOLVER_WCSPH},
                                {SPH_BACKEND_SIMD, SPH_SOLVER_WCSPH},
                                {SPH_BACKEND_SCALAR, SPH_SOLVER_DFSPH},
                                {SPH_BACKEND_SIMD, SPH_SOLVER_DFSPH}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
        long total = 0;
        const long later = sweep_scenario(&cases[c], -1, 0, &total);
        for (long k = 0; k <= total; ++k) {
            sweep_scenario(&cases[c], k, 0, NULL);
            sweep_scenario(&cases[c], k, 1, NULL);
        }
        if (later != 0) fail_msg("case %u: %ld allocations after create (sph.h: none)", (unsigned)c, later);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_no_alloc_after_create_2d),
        cmocka_unit_test(test_no_alloc_after_create_3d),
        cmocka_unit_test(test_alloc_failure_injection_2d),
        cmocka_unit_test(test_alloc_failure_injection_3d),
        cmocka_unit_test(test_alloc_failure_injection_edge_capacities),
        cmocka_unit_test(test_alloc_alignment_requests),
        cmocka_unit_test(test_alloc_failure_sweep_whole_life),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
