/* SPDX-License-Identifier: MIT */
/* The public API's contract: every bad input returns its specific status,
 * logs one error and leaves the world unchanged; ids, queries, stats and the
 * status strings behave as sph.h documents. */
#include "test_util.h"

#include <float.h>
#include <math.h>

#include "test_poison.h"

/* ---- a small 2D world: a tank, 100 fluid particles, one step taken ---- */

#define FIX_CAP 128u   /* fluid capacity of the fixture world */
#define FIX_BCAP 300u  /* boundary capacity (the tank takes 276) */
#define SNAP_MAX 1024u /* particles a snapshot holds */
#define SNAP_BMAX 1024u

typedef struct snapshot {
    uint32_t n, nb;
    float x[SNAP_MAX * 3], v[SNAP_MAX * 3], rho[SNAP_MAX], p[SNAP_MAX];
    sph_particle_id id[SNAP_MAX];
    float bx[SNAP_BMAX * 3];
    sph_stats stats;
} snapshot;

typedef struct fixture {
    test_log log;
    sph_world_def def;
    sph_world *w;
    uint32_t tank_samples;
    snapshot before, after;
} fixture;

static void take_snapshot(const sph_world *w, snapshot *s)
{
    memset(s, 0, sizeof *s);
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = s->x;
    q.velocities = s->v;
    q.densities = s->rho;
    q.pressures = s->p;
    q.ids = s->id;
    q.capacity = SNAP_MAX;
    assert_int_equal(sph_world_query(w, &q, &s->n), SPH_OK);
    assert_int_equal(sph_world_query_boundary(w, s->bx, SNAP_BMAX, &s->nb), SPH_OK);
    assert_int_equal(sph_world_get_stats(w, &s->stats), SPH_OK);
}

/* The world must match f->before exactly. */
static void assert_unchanged(fixture *f)
{
    snapshot *a = &f->before, *b = &f->after;
    take_snapshot(f->w, b);
    assert_int_equal(b->n, a->n);
    assert_int_equal(sph_world_particle_count(f->w), a->n);
    assert_memory_equal(b->x, a->x, sizeof a->x);
    assert_memory_equal(b->v, a->v, sizeof a->v);
    assert_memory_equal(b->rho, a->rho, sizeof a->rho);
    assert_memory_equal(b->p, a->p, sizeof a->p);
    assert_memory_equal(b->id, a->id, sizeof a->id);
    assert_int_equal(b->nb, a->nb);
    assert_memory_equal(b->bx, a->bx, sizeof a->bx);
    assert_int_equal(b->stats.particle_count, a->stats.particle_count);
    assert_int_equal(b->stats.boundary_count, a->stats.boundary_count);
    assert_int_equal(b->stats.steps, a->stats.steps);
    assert_int_equal(b->stats.substeps, a->stats.substeps);
    assert_int_equal(b->stats.removed_out_of_domain, a->stats.removed_out_of_domain);
    assert_true(b->stats.simulated_time == a->stats.simulated_time);
}

/* status is `want`, exactly one error was logged since `log_before`, and the
 * world is as it was. */
static void expect_refused(fixture *f, sph_status got, sph_status want, int log_before)
{
    assert_int_equal(got, want);
    assert_int_equal(f->log.count, log_before + 1);
    assert_int_equal(f->log.last_level, SPH_LOG_ERROR);
    assert_true(strlen(f->log.last) > 0);
    assert_unchanged(f);
}

static int fixture_make(void **state, float max_speed)
{
    fixture *f = (fixture *)calloc(1, sizeof *f);
    if (!f) return -1;
    f->def = test_def(2, &f->log);
    f->def.max_speed = max_speed;
    f->def.particle_capacity = FIX_CAP;
    f->def.boundary_capacity = FIX_BCAP;
    for (int i = 0; i < 3; ++i) {
        f->def.domain_min[i] = -1.0f;
        f->def.domain_max[i] = 1.0f;
    }
    if (sph_world_create(&f->def, &f->w) != SPH_OK) return -1;
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.4f, 0.4f, 0};
    if (sph_world_add_boundary_box(f->w, tmin, tmax, 0.04f, SPH_BOX_CLOSED, &f->tank_samples) != SPH_OK)
        return -1;
    const float lo[3] = {0, 0, 0}, hi[3] = {0.2f, 0.2f, 0};
    uint32_t n = 0;
    if (sph_world_add_box(f->w, lo, hi, NULL, &n) != SPH_OK || n != 100) return -1;
    if (sph_world_step(f->w, 1.0f / 120.0f) != SPH_OK) return -1;
    if (f->log.count != 0) return -1;
    take_snapshot(f->w, &f->before);
    *state = f;
    return 0;
}

static int fixture_setup(void **state) { return fixture_make(state, 0.0f); }

static int fixture_teardown(void **state)
{
    fixture *f = (fixture *)*state;
    if (f) {
        sph_world_destroy(f->w);
        free(f);
    }
    return 0;
}

/* a standalone world for tests that need their own def */
static sph_world *make_world(const sph_world_def *def)
{
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(def, &w), SPH_OK);
    assert_non_null(w);
    return w;
}

/* ---- sph_world_create ------------------------------------------------- */

static void test_create_null_def(void **state)
{
    (void)state;
    sph_world *w = NULL;
    /* no def, so no logger: the message goes to stderr (captured here) */
    test_stderr err;
    test_stderr_begin(&err);
    assert_int_equal(sph_world_create(NULL, &w), SPH_ERR_NULL_ARGUMENT);
    assert_null(w);
    assert_int_equal(sph_world_create(NULL, NULL), SPH_ERR_NULL_ARGUMENT);
    assert_non_null(strstr(test_stderr_end(&err), "libsph error: sph_world_create: def and out_world"));
}

static void test_create_null_out_world(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = test_def(2, &log);
    assert_int_equal(sph_world_create(&def, NULL), SPH_ERR_NULL_ARGUMENT);
    assert_int_equal(log.count, 1);
    assert_int_equal(log.last_level, SPH_LOG_ERROR);
}

static void test_create_zeroed_def(void **state)
{
    (void)state;
    test_log log;
    memset(&log, 0, sizeof log);
    sph_world_def def;
    memset(&def, 0, sizeof def);
    def.dim = 2;
    def.particle_spacing = 0.02f;
    def.rest_density = 1000.0f;
    def.logger.fn = test_log_fn;
    def.logger.user = &log;
    int dummy = 0;
    sph_world *w = (sph_world *)(void *)&dummy;
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_INVALID_DEF);
    assert_null(w);
    assert_int_equal(log.count, 1);
    assert_int_equal(log.last_level, SPH_LOG_ERROR);

    /* all zero, logger included (so the message goes to stderr, captured) */
    memset(&def, 0, sizeof def);
    w = (sph_world *)(void *)&dummy;
    test_stderr err;
    test_stderr_begin(&err);
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_INVALID_DEF);
    assert_null(w);
    assert_non_null(strstr(test_stderr_end(&err), "start from sph_world_def_default()"));

    /* a default def with the cookie damaged is refused too */
    def = test_def(2, &log);
    def.internal_cookie ^= 1u;
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_INVALID_DEF);
    assert_null(w);
    assert_int_equal(log.count, 1);
}

/* Creates with `def`, expecting `want`, one logged error and no world. */
static void expect_create_fails(sph_world_def *def, test_log *log, sph_status want)
{
    int before = log->count, dummy = 0;
    sph_world *w = (sph_world *)(void *)&dummy;
    assert_int_equal(sph_world_create(def, &w), want);
    assert_null(w);
    assert_int_equal(log->count, before + 1);
    assert_int_equal(log->last_level, SPH_LOG_ERROR);
}

static void test_create_invalid_dim(void **state)
{
    (void)state;
    const int bad[] = {1, 4, 0, -1, 100};
    test_log log;
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        sph_world_def def = test_def(bad[i], &log);
        expect_create_fails(&def, &log, SPH_ERR_INVALID_DIM);
    }
    for (int dim = 2; dim <= 3; ++dim) {
        sph_world_def def = test_def(dim, &log);
        sph_world *w = make_world(&def);
        sph_world_destroy(w);
        assert_int_equal(log.count, 0);
    }
}

static void test_create_invalid_spacing(void **state)
{
    (void)state;
    const float bad[] = {0.0f, -0.0f, -0.02f, NAN, INFINITY, -INFINITY};
    test_log log;
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        sph_world_def def = test_def(2, &log);
        def.particle_spacing = bad[i];
        expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
    }
}

/* Finite but absurd physical fields (1e30, FLT_MAX) are refused with the
 * field named: the world they made failed its first step (sph.h states each
 * bound). Values at the bounds still create. */
static void test_create_absurd_parameters(void **state)
{
    (void)state;
    static const char *fields[] = {"particle_spacing", "rest_density",    "stiffness",          "sound_speed",
                                   "viscosity",        "surface_tension", "adhesion",           "gravity",
                                   "max_speed",        "domain_max[0]",   "background_pressure"};
    const size_t n_fields = sizeof fields / sizeof fields[0];
    const float absurd[] = {1e30f, FLT_MAX};
    test_log log;
    for (size_t i = 0; i < n_fields; ++i)
        for (size_t k = 0; k < 2; ++k) {
            sph_world_def def = test_def(2, &log);
            const float x = absurd[k];
            switch (i) {
            case 0: def.particle_spacing = x; break;
            case 1: def.rest_density = x; break;
            case 2: def.stiffness = x; break;
            case 3: def.sound_speed = x; break;
            case 4: def.viscosity = x; break;
            case 5: def.surface_tension = x; break;
            case 6: def.adhesion = x; break;
            case 7: def.gravity[1] = -x; break;
            case 8: def.max_speed = x; break;
            case 9: def.domain_max[0] = x; break;
            default: def.background_pressure = x; break;
            }
            expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
            if (!strstr(log.last, fields[i])) fail_msg("log \"%s\" does not name %s", log.last, fields[i]);
        }
    /* |gravity| is bounded, not each component */
    sph_world_def def = test_def(2, &log);
    def.gravity[0] = def.gravity[1] = 8e3f;
    expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
    assert_non_null(strstr(log.last, "gravity"));
    /* the bounds themselves are in range */
    def = test_def(3, &log);
    def.particle_capacity = 64;
    def.boundary_capacity = 64;
    def.particle_spacing = 1e3f;
    def.rest_density = 1e6f;
    def.stiffness = SPH_MAX_SPEED * SPH_MAX_SPEED;
    def.sound_speed = SPH_MAX_SPEED;
    def.max_speed = SPH_MAX_SPEED;
    def.viscosity = def.surface_tension = def.adhesion = 1e6f;
    def.gravity[2] = -1e4f;
    def.gravity[1] = 0.0f;
    def.background_pressure = 1e12f;
    for (int a = 0; a < 3; ++a) {
        def.domain_min[a] = -SPH_MAX_COORDINATE;
        def.domain_max[a] = SPH_MAX_COORDINATE;
    }
    sph_world *w = make_world(&def);
    assert_int_equal(log.count, 0);
    sph_world_destroy(w);
}

static void test_create_invalid_rest_density(void **state)
{
    (void)state;
    const float bad[] = {0.0f, -1000.0f, NAN, INFINITY};
    test_log log;
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        sph_world_def def = test_def(3, &log);
        def.rest_density = bad[i];
        expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
    }
}

static void test_create_invalid_smoothing_radius(void **state)
{
    (void)state;
    /* must be 0 or 1.5 to 5 spacings (spacing 0.02); the ratio 0 or 1.5 to 5 */
    const float bad[] = {0.02f, 0.029f, 0.101f, -0.04f, NAN, INFINITY};
    const float bad_ratio[] = {1.0f, 1.49f, 5.01f, -2.1f, NAN, INFINITY};
    test_log log;
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        sph_world_def def = test_def(2, &log);
        def.smoothing_radius = bad[i];
        expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
        def.smoothing_radius = 0.0f;
        def.smoothing_ratio = bad_ratio[i];
        expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
        assert_non_null(strstr(log.last, "smoothing_ratio"));
    }
    sph_world_def def = test_def(2, &log);
    sph_world *w = make_world(&def);
    assert_float_equal(sph_world_smoothing_radius(w), 2.1f * 0.02f, 1e-7f);
    assert_true(sph_world_particle_mass(w) > 0.0f);
    sph_world_destroy(w);
    def.smoothing_radius = 0.05f;
    w = make_world(&def);
    assert_true(sph_world_smoothing_radius(w) == 0.05f);
    sph_world_destroy(w);
    def.smoothing_radius = 0.0f; /* the ratio, in spacings */
    def.smoothing_ratio = 3.0f;
    w = make_world(&def);
    assert_true(sph_world_smoothing_radius(w) == 3.0f * 0.02f);
    sph_world_destroy(w);
}

static void test_create_invalid_xsph(void **state)
{
    (void)state;
    const float bad[] = {-0.1f, 1.01f, NAN, INFINITY};
    test_log log;
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        sph_world_def def = test_def(2, &log);
        def.effects |= SPH_EFFECT_XSPH;
        def.xsph_factor = bad[i];
        expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
    }
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        sph_world_def def = test_def(2, &log);
        def.wall_friction = bad[i];
        expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
    }
    {
        sph_world_def def = test_def(2, &log);
        def.wall_friction = 1.0f;
        def.backend = SPH_BACKEND_OPENCL;
        expect_create_fails(&def, &log, SPH_ERR_BACKEND_UNAVAILABLE);
    }
    /* OpenCL has no XSPH kernel: refused at create, and set_effects on an
     * OpenCL world leaves the effects as they were (tests/test_opencl.c
     * covers the world; here the create, with or without OpenCL built) */
    sph_world_def def = test_def(2, &log);
    def.effects |= SPH_EFFECT_XSPH;
    def.backend = SPH_BACKEND_OPENCL;
    expect_create_fails(&def, &log, SPH_ERR_BACKEND_UNAVAILABLE);
    /* scalar: on and off at run time */
    def = test_def(2, &log);
    def.backend = SPH_BACKEND_SCALAR; /* also under SPH_TEST_BACKEND=opencl */
    sph_world *w = make_world(&def);
    assert_int_equal(sph_world_set_effects(w, SPH_EFFECT_VISCOSITY | SPH_EFFECT_XSPH), SPH_OK);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    assert_int_equal(sph_world_set_effects(w, SPH_EFFECT_VISCOSITY), SPH_OK);
    sph_world_destroy(w);
}

/* Quality presets: BALANCED is the default def's numerics with the seed's
 * WCSPH, REALTIME the default def's solver (the frame solver); FAST and
 * ACCURATE change only the knobs sph_quality lists; a changed knob is
 * overridden with a warning; an unknown preset is refused. */
static void test_quality_presets(void **state)
{
    (void)state;
    const sph_world_def dflt = sph_world_def_default();
    assert_int_equal(dflt.solver, SPH_SOLVER_PBF); /* a game's defaults (issue 21) */
    assert_int_equal(dflt.backend, SPH_BACKEND_AUTO);
    assert_int_equal(sph_world_def_quality(SPH_QUALITY_REALTIME).solver, dflt.solver);
    sph_world_def b = sph_world_def_quality(SPH_QUALITY_BALANCED);
    assert_int_equal(b.quality, SPH_QUALITY_CUSTOM);
    assert_int_equal(b.kernel, dflt.kernel);
    assert_int_equal(b.solver, SPH_SOLVER_WCSPH);
    assert_int_equal(b.eos, dflt.eos);
    assert_true(b.stiffness == dflt.stiffness && b.cfl_factor == dflt.cfl_factor);
    assert_true(b.solver_density_tolerance == dflt.solver_density_tolerance);
    assert_int_equal(b.effects, dflt.effects);
    /* h as a ratio, so that it follows a spacing set later (smoothing_radius 0 = use it) */
    assert_true(b.smoothing_radius == 0.0f && b.smoothing_ratio == 2.1f);
    const sph_world_def f = sph_world_def_quality(SPH_QUALITY_FAST),
                        a = sph_world_def_quality(SPH_QUALITY_ACCURATE);
    assert_true(f.solver_density_tolerance != a.solver_density_tolerance ||
                f.smoothing_ratio != a.smoothing_ratio);
    /* scene fields stay */
    assert_true(f.particle_spacing == dflt.particle_spacing && f.particle_capacity == dflt.particle_capacity);
    assert_true(a.viscosity == dflt.viscosity && a.gravity[1] == dflt.gravity[1]);
    assert_true(sph_world_def_quality((sph_quality)77).solver == dflt.solver); /* unknown: the default */

    test_log log;
    for (int q = SPH_QUALITY_FAST; q <= SPH_QUALITY_REALTIME; ++q) {
        sph_world_def def = test_def(2, &log);
        def.backend = SPH_BACKEND_SCALAR;
        def.solver = dflt.solver; /* test_def's WCSPH would count as a changed knob */
        def.quality = (sph_quality)q;
        sph_world *w = make_world(&def);
        assert_int_equal(log.count, 0); /* nothing overridden: no warning (INFO is below the default level) */
        const float lo[3] = {0, 0, 0}, hi[3] = {0.3f, 0.3f, 0}, c[3] = {0.1f, 0.1f, 0};
        assert_int_equal(sph_world_add_boundary_box(w, lo, hi, 0.04f, SPH_BOX_CLOSED, NULL), SPH_OK);
        assert_int_equal(sph_world_add_box(w, lo, c, NULL, NULL), SPH_OK);
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        sph_stats st;
        sph_world_get_stats(w, &st);
        const sph_world_def want = sph_world_def_quality((sph_quality)q);
        assert_int_equal(st.density_iterations > 0,
                         want.solver != SPH_SOLVER_WCSPH); /* the preset's solver runs */
        assert_int_equal(want.solver == SPH_SOLVER_PBF, q == SPH_QUALITY_REALTIME);
        assert_float_equal(sph_world_smoothing_radius(w), want.smoothing_ratio * def.particle_spacing, 1e-7f);
        sph_world_destroy(w);
    }
    /* a knob the preset owns, changed by the caller: overridden, with a warning */
    sph_world_def def = test_def(2, &log);
    def.backend = SPH_BACKEND_SCALAR;
    def.solver = dflt.solver;
    def.quality = SPH_QUALITY_FAST;
    def.cfl_factor = 0.3f;
    sph_world *w = make_world(&def);
    assert_int_equal(log.count, 1);
    assert_int_equal(log.last_level, SPH_LOG_WARN);
    assert_non_null(strstr(log.last, "cfl_factor"));
    sph_world_destroy(w);
    def.quality = (sph_quality)(SPH_QUALITY_REALTIME + 1);
    expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
    def.quality = (sph_quality)-1;
    expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
}

/* The default def is a game's (issue 21): the frame solver on SIMD (an
 * OpenCL GPU where there is one), and a 1/60 s frame of a small dam takes
 * a few substeps, not WCSPH's hundreds, with the water kept in its tank. */
static void test_default_def_is_the_frame_solver(void **state)
{
    (void)state;
    sph_world_def def = sph_world_def_default();
    def.particle_capacity = 2048;
    def.boundary_capacity = 4096;
    sph_world *w = make_world(&def);
    assert_true(sph_world_backend(w) == SPH_BACKEND_SIMD || sph_world_backend(w) == SPH_BACKEND_OPENCL);
    const float lo[3] = {0, 0, 0}, hi[3] = {0.8f, 0.5f, 0}, c[3] = {0.25f, 0.35f, 0};
    assert_int_equal(sph_world_add_boundary_box(w, lo, hi, 0.04f, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, lo, c, NULL, &n), SPH_OK);
    assert_true(n > 150);
    uint32_t substeps = 0;
    for (int f = 0; f < 30; ++f) {
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        sph_stats st;
        sph_world_get_stats(w, &st);
        substeps += st.substeps;
        assert_int_equal(st.substep_cap_hit, 0);
    }
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  default def: %s, %.1f substeps a frame over 30 frames\n",
               sph_world_backend(w) == SPH_BACKEND_SIMD ? "SIMD" : "OpenCL", substeps / 30.0);
    assert_true(substeps <= 30 * 16); /* measured 4.0 a frame on SIMD; the bound is 4 times that */
    assert_int_equal(sph_world_particle_count(w), n);
    sph_world_destroy(w);
}

/* A preset's h follows the spacing the def has at create, not the one it had
 * when sph_world_def_quality was called (issue 26, item 8): ACCURATE at
 * dx 0.0078 was refused (its h of 3 x 0.02 = 7.7 spacings) and a finer or
 * coarser spacing within range silently kept the old h. */
static void test_quality_preset_follows_spacing(void **state)
{
    (void)state;
    const float spacings[] = {0.0078f, 0.015f, 0.03f};
    const sph_quality presets[] = {SPH_QUALITY_FAST, SPH_QUALITY_BALANCED, SPH_QUALITY_ACCURATE};
    const float ratio[] = {2.1f, 2.1f, 3.0f};
    test_log log;
    for (int q = 0; q < 3; ++q)
        for (int s = 0; s < 3; ++s) {
            sph_world_def def = sph_world_def_quality(presets[q]);
            def.logger = test_def(2, &log).logger;
            def.backend = SPH_BACKEND_SCALAR;
            def.particle_capacity = 64;
            def.boundary_capacity = 64;
            def.particle_spacing = spacings[s];
            sph_world *w = NULL;
            assert_int_equal(sph_world_create(&def, &w), SPH_OK);
            const float want = ratio[q] * spacings[s];
            assert_float_equal(sph_world_smoothing_radius(w), want, 1e-6f * want);
            sph_world_destroy(w);
        }
    /* an explicit radius still wins over the preset's ratio */
    sph_world_def def = sph_world_def_quality(SPH_QUALITY_ACCURATE);
    def.logger = test_def(2, &log).logger;
    def.backend = SPH_BACKEND_SCALAR;
    def.particle_spacing = 0.01f;
    def.smoothing_radius = 0.025f;
    sph_world *w = make_world(&def);
    assert_true(sph_world_smoothing_radius(w) == 0.025f);
    sph_world_destroy(w);
}

static void test_create_half_allocator(void **state)
{
    (void)state;
    test_log log;
    test_alloc counter = {0, 0, 0, -1};
    sph_world_def def = test_def(2, &log);
    def.allocator.alloc = test_alloc_fn;
    def.allocator.user = &counter;
    expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
    def = test_def(2, &log);
    def.allocator.free = test_free_fn;
    def.allocator.user = &counter;
    expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(counter.allocs, 0);
    /* both given: they are used */
    def.allocator.alloc = test_alloc_fn;
    counter.fail_after = 0;
    expect_create_fails(&def, &log, SPH_ERR_OUT_OF_MEMORY);
    assert_int_equal(counter.live, 0);
    counter.fail_after = -1;
    sph_world *w = make_world(&def);
    assert_true(counter.allocs > 0);
    assert_int_equal(counter.live, counter.allocs);
    sph_world_destroy(w);
    assert_int_equal(counter.live, 0);
}

static void test_create_backend_unavailable(void **state)
{
    (void)state;
#ifdef SPH_HAVE_OPENCL
    /* every backend is built: unavailability is tested by tests/test_opencl.c
     * (no platform) and the OPENCL=0 build; here an out-of-range value */
    const sph_backend bad[] = {(sph_backend)99};
    const sph_status want = SPH_ERR_INVALID_PARAMETER;
#else
    const sph_backend bad[] = {SPH_BACKEND_OPENCL};
    const sph_status want = SPH_ERR_BACKEND_UNAVAILABLE;
#endif
    test_log log;
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        sph_world_def def = test_def(2, &log);
        def.backend = bad[i];
        expect_create_fails(&def, &log, want);
    }
}

/* AUTO takes OpenCL when this build has it and a platform exists, else
 * SIMD; either way the choice is logged below error level. */
static void test_create_backend_auto(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = test_def(2, &log);
    def.backend = SPH_BACKEND_AUTO;
    def.logger.min_level = SPH_LOG_INFO;
    sph_world *w = make_world(&def);
#ifdef SPH_HAVE_OPENCL
    assert_true(sph_world_backend(w) == SPH_BACKEND_SIMD || sph_world_backend(w) == SPH_BACKEND_OPENCL);
    assert_true(log.count >= 1);
#else
    assert_int_equal(sph_world_backend(w), SPH_BACKEND_SIMD);
    assert_string_not_equal(sph_world_isa(w), "scalar");
    assert_int_equal(log.count, 1);
#endif
    assert_int_equal(log.last_level, SPH_LOG_INFO);
    assert_non_null(strstr(log.last, "backend AUTO: using"));
    sph_world_destroy(w);

    def = test_def(3, &log);
    if (getenv("SPH_TEST_BACKEND")) return; /* the default below is overridden */
    assert_int_equal(def.backend, SPH_BACKEND_SCALAR);
    w = make_world(&def);
    assert_int_equal(sph_world_backend(w), SPH_BACKEND_SCALAR);
    assert_int_equal(log.count, 0);
    sph_world_destroy(w);
}

/* ---- NULL world --------------------------------------------------------- */

static void test_null_world_is_misuse(void **state)
{
    (void)state;
    const float p[3] = {0.1f, 0.1f, 0.1f}, lo[3] = {0, 0, 0}, hi[3] = {0.1f, 0.1f, 0.1f};
    sph_particle_id ids[4] = {0, 1, 2, 3}, first = 77;
    uint32_t count = 77;
    float buf[12];
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = buf;
    q.capacity = 4;
    sph_stats stats;

    assert_int_equal(sph_world_add_particles(NULL, 1, p, NULL, &first), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_add_box(NULL, lo, hi, NULL, &count), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_remove_particles(NULL, 1, ids), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_add_boundary_box(NULL, lo, hi, 0.04f, SPH_BOX_CLOSED, &count), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_add_boundary_particles(NULL, 1, p), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_step(NULL, 0.01f), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_query(NULL, &q, &count), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_query_aabb(NULL, lo, hi, ids, 4, &count), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_query_boundary(NULL, buf, 4, &count), SPH_ERR_MISUSE);
    assert_int_equal(sph_world_get_stats(NULL, &stats), SPH_ERR_MISUSE);
    assert_int_equal(first, 77);
    assert_int_equal(count, 77);

    assert_int_equal(sph_world_particle_count(NULL), 0);
    assert_true(sph_world_particle_mass(NULL) == 0.0f);
    assert_true(sph_world_smoothing_radius(NULL) == 0.0f);
    assert_int_equal(sph_world_backend(NULL), SPH_BACKEND_SCALAR);
    sph_world_destroy(NULL); /* no-op */
}

/* ---- bad arguments on a live world ------------------------------------ */

static void test_step_invalid_dt(void **state)
{
    fixture *f = (fixture *)*state;
    /* the fuzzer's 1.6e-38 s ended a step with a NaN energy and 1e-30 s
     * failed it (the solvers divide by dt squared): under SPH_MIN_STEP_DT
     * is refused */
    const float bad[] = {0.0f,         -0.0f,  -1.0f / 60.0f, -1e-30f,
                         NAN,          -NAN,   INFINITY,      -INFINITY,
                         1.61975e-38f, 1e-30f, 1e-12f,        nextafterf(SPH_MIN_STEP_DT, 0.0f)};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        int before = f->log.count;
        expect_refused(f, sph_world_step(f->w, bad[i]), SPH_ERR_INVALID_DT, before);
    }
    assert_int_equal(sph_world_step(f->w, SPH_MIN_STEP_DT), SPH_OK);
    sph_stats s;
    assert_int_equal(sph_world_get_stats(f->w, &s), SPH_OK);
    assert_true(isfinite(s.kinetic_energy));
}

static void test_null_arguments(void **state)
{
    fixture *f = (fixture *)*state;
    const float lo[3] = {0, 0, 0}, hi[3] = {0.1f, 0.1f, 0};
    uint32_t count = 0;
    sph_particle_id ids[4];
    int b = f->log.count;
    expect_refused(f, sph_world_add_particles(f->w, 2, NULL, NULL, NULL), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, NULL, hi, NULL, NULL), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, lo, NULL, NULL, NULL), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_remove_particles(f->w, 1, NULL), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_boundary_box(f->w, NULL, hi, 0.04f, 0, NULL), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_boundary_particles(f->w, 3, NULL), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_query(f->w, NULL, &count), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_query_aabb(f->w, lo, hi, ids, 4, NULL), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_query_aabb(f->w, lo, hi, NULL, 4, &count), SPH_ERR_NULL_ARGUMENT, b);
    b = f->log.count;
    expect_refused(f, sph_world_get_stats(f->w, NULL), SPH_ERR_NULL_ARGUMENT, b);
}

static void test_add_particles_nonfinite_position(void **state)
{
    fixture *f = (fixture *)*state;
    const float bad[] = {NAN, INFINITY, -INFINITY};
    for (size_t k = 0; k < 3; ++k) {
        /* five good particles, the last coordinate of the last one bad */
        float pos[10];
        for (int i = 0; i < 5; ++i) {
            pos[2 * i] = 0.1f + 0.02f * (float)i;
            pos[2 * i + 1] = 0.3f;
        }
        pos[9] = bad[k];
        sph_particle_id first = 12345;
        int b = f->log.count;
        expect_refused(f, sph_world_add_particles(f->w, 5, pos, NULL, &first), SPH_ERR_NONFINITE_INPUT, b);
        assert_int_equal(first, 12345);
        /* and a bad first particle */
        pos[9] = 0.3f;
        pos[0] = bad[k];
        b = f->log.count;
        expect_refused(f, sph_world_add_particles(f->w, 5, pos, NULL, NULL), SPH_ERR_NONFINITE_INPUT, b);
    }
}

static void test_add_particles_nonfinite_velocity(void **state)
{
    fixture *f = (fixture *)*state;
    const float bad[] = {NAN, INFINITY, -INFINITY};
    for (size_t k = 0; k < 3; ++k) {
        float pos[8], vel[8];
        for (int i = 0; i < 4; ++i) {
            pos[2 * i] = 0.1f + 0.02f * (float)i;
            pos[2 * i + 1] = 0.3f;
            vel[2 * i] = 1.0f;
            vel[2 * i + 1] = -1.0f;
        }
        vel[7] = bad[k];
        int b = f->log.count;
        expect_refused(f, sph_world_add_particles(f->w, 4, pos, vel, NULL), SPH_ERR_NONFINITE_INPUT, b);
    }
}

/* A finite but absurd speed (FLT_MAX, 1e30, or just over SPH_MAX_SPEED) is
 * refused at the door with the particle named: accepted, it made every later
 * step fail with SPH_ERR_NUMERICAL (the rollback restored it each time). */
static void test_add_particles_absurd_velocity(void **state)
{
    fixture *f = (fixture *)*state;
    const float bad[] = {FLT_MAX, -1e30f, SPH_MAX_SPEED * 1.01f};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
        float pos[6], vel[6];
        for (int i = 0; i < 3; ++i) {
            pos[2 * i] = 0.1f + 0.02f * (float)i;
            pos[2 * i + 1] = 0.3f;
            vel[2 * i] = 1.0f;
            vel[2 * i + 1] = -1.0f;
        }
        vel[2 * 2 + 1] = bad[k]; /* particle 2 */
        int b = f->log.count;
        expect_refused(f, sph_world_add_particles(f->w, 3, pos, vel, NULL), SPH_ERR_INVALID_PARAMETER, b);
        if (!strstr(f->log.last, "particle 2")) fail_msg("log \"%s\" does not name particle 2", f->log.last);
    }
    const float lo[3] = {0.25f, 0.25f, 0}, hi[3] = {0.3f, 0.3f, 0}, fast[3] = {1e30f, 0, 0};
    int b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, lo, hi, fast, NULL), SPH_ERR_INVALID_PARAMETER, b);
    /* SPH_MAX_SPEED itself is taken (and clamped to the guard): the world steps on */
    const float pos[2] = {0.3f, 0.3f}, vel[2] = {0.0f, SPH_MAX_SPEED};
    assert_int_equal(sph_world_add_particles(f->w, 1, pos, vel, NULL), SPH_OK);
    for (int s = 0; s < 3; ++s) assert_int_equal(sph_world_step(f->w, 1.0f / 120.0f), SPH_OK);
}

/* Bodies: a linear speed over SPH_MAX_SPEED or an angular one over
 * SPH_MAX_ANGULAR_SPEED, in the def or set later, is refused and the body
 * keeps its velocity. */
static void test_body_absurd_velocity(void **state)
{
    fixture *f = (fixture *)*state;
    sph_body_def bd = sph_body_def_default();
    bd.position[0] = 0.3f;
    bd.position[1] = 0.3f;
    bd.half_extents[0] = bd.half_extents[1] = 0.03f;
    int b = f->log.count;
    bd.linear_velocity[0] = 1e30f;
    expect_refused(f, sph_world_add_body(f->w, &bd, NULL), SPH_ERR_INVALID_PARAMETER, b);
    bd.linear_velocity[0] = 0.0f;
    bd.angular_velocity[0] = -1e30f;
    b = f->log.count;
    expect_refused(f, sph_world_add_body(f->w, &bd, NULL), SPH_ERR_INVALID_PARAMETER, b);
    bd.angular_velocity[0] = 0.0f;
    bd.linear_velocity[1] = 0.5f;
    sph_body_id id = 0;
    assert_int_equal(sph_world_add_body(f->w, &bd, &id), SPH_OK);
    const float huge[3] = {FLT_MAX, 0, 0}, over[3] = {SPH_MAX_ANGULAR_SPEED * 1.01f, 0, 0};
    b = f->log.count;
    assert_int_equal(sph_body_set_velocity(f->w, id, huge, NULL), SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(sph_body_set_velocity(f->w, id, NULL, huge), SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(sph_body_set_velocity(f->w, id, NULL, over), SPH_ERR_INVALID_PARAMETER);
    assert_int_equal(f->log.count, b + 3);
    assert_non_null(strstr(f->log.last, "angular"));
    /* the body still moves at 0.5 m/s up, as before */
    float p0[3], p1[3];
    assert_int_equal(sph_body_get_transform(f->w, id, p0, NULL), SPH_OK);
    assert_int_equal(sph_world_step(f->w, 0.01f), SPH_OK);
    assert_int_equal(sph_body_get_transform(f->w, id, p1, NULL), SPH_OK);
    assert_true(fabsf(p1[0] - p0[0]) < 1e-6f);
    assert_true(fabsf(p1[1] - p0[1] - 0.005f) < 1e-5f);
}

static void test_add_box_invalid(void **state)
{
    fixture *f = (fixture *)*state;
    const float lo[3] = {0.1f, 0.1f, 0}, hi[3] = {0.2f, 0.2f, 0};
    const float flat[3] = {0.2f, 0.1f, 0}; /* max y == min y */
    const float nan_lo[3] = {0.1f, NAN, 0}, inf_hi[3] = {INFINITY, 0.2f, 0};
    const float bad_v[3] = {0, NAN, 0};
    int b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, lo, flat, NULL, NULL), SPH_ERR_INVALID_PARAMETER, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, hi, lo, NULL, NULL), SPH_ERR_INVALID_PARAMETER, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, nan_lo, hi, NULL, NULL), SPH_ERR_NONFINITE_INPUT, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, lo, inf_hi, NULL, NULL), SPH_ERR_NONFINITE_INPUT, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, lo, hi, bad_v, NULL), SPH_ERR_NONFINITE_INPUT, b);
}

static void test_add_boundary_box_invalid(void **state)
{
    fixture *f = (fixture *)*state;
    const float lo[3] = {0.5f, 0.5f, 0}, hi[3] = {0.6f, 0.6f, 0}, nan_hi[3] = {0.6f, NAN, 0};
    const float thick_bad[] = {0.0f, -0.04f};
    for (size_t i = 0; i < 2; ++i) {
        int b = f->log.count;
        expect_refused(f, sph_world_add_boundary_box(f->w, lo, hi, thick_bad[i], 0, NULL),
                       SPH_ERR_INVALID_PARAMETER, b);
    }
    int b = f->log.count;
    expect_refused(f, sph_world_add_boundary_box(f->w, lo, hi, NAN, 0, NULL), SPH_ERR_NONFINITE_INPUT, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_boundary_box(f->w, lo, nan_hi, 0.04f, 0, NULL), SPH_ERR_NONFINITE_INPUT,
                   b);
    b = f->log.count;
    expect_refused(f, sph_world_add_boundary_box(f->w, lo, hi, 0.04f, 1u << 5, NULL),
                   SPH_ERR_INVALID_PARAMETER, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_boundary_box(f->w, hi, lo, 0.04f, 0, NULL), SPH_ERR_INVALID_PARAMETER, b);
    const float pts[4] = {0.5f, 0.5f, INFINITY, 0.5f};
    b = f->log.count;
    expect_refused(f, sph_world_add_boundary_particles(f->w, 2, pts), SPH_ERR_NONFINITE_INPUT, b);
}

/* ---- capacity ----------------------------------------------------------- */

static void test_add_particles_capacity_exceeded(void **state)
{
    fixture *f = (fixture *)*state;
    const uint32_t n = f->before.n, free_slots = FIX_CAP - n;
    assert_int_equal(n, 100);
    float pos[2 * FIX_CAP];
    for (uint32_t i = 0; i < FIX_CAP; ++i) {
        pos[2 * i] = 0.5f + 0.02f * (float)(i % 16);
        pos[2 * i + 1] = 0.5f + 0.02f * (float)(i / 16);
    }
    int b = f->log.count;
    expect_refused(f, sph_world_add_particles(f->w, free_slots + 1, pos, NULL, NULL),
                   SPH_ERR_CAPACITY_EXCEEDED, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_particles(f->w, FIX_CAP, pos, NULL, NULL), SPH_ERR_CAPACITY_EXCEEDED, b);
    b = f->log.count;
    expect_refused(f, sph_world_add_particles(f->w, UINT32_MAX, pos, NULL, NULL), SPH_ERR_CAPACITY_EXCEEDED,
                   b);

    /* what fits still goes in, exactly to capacity */
    sph_particle_id first = 0;
    assert_int_equal(sph_world_add_particles(f->w, free_slots, pos, NULL, &first), SPH_OK);
    assert_int_equal(sph_world_particle_count(f->w), FIX_CAP);
    assert_true(first > f->before.id[n - 1]);
    b = f->log.count;
    assert_int_equal(sph_world_add_particles(f->w, 1, pos, NULL, NULL), SPH_ERR_CAPACITY_EXCEEDED);
    assert_int_equal(f->log.count, b + 1);
    assert_int_equal(f->log.last_level, SPH_LOG_ERROR);
    assert_int_equal(sph_world_particle_count(f->w), FIX_CAP);
}

static void test_add_box_capacity_exceeded(void **state)
{
    fixture *f = (fixture *)*state;
    const uint32_t free_slots = FIX_CAP - f->before.n; /* 28 */
    /* 6 x 5 = 30 particles: two too many */
    const float lo[3] = {0.5f, 0.5f, 0}, hi[3] = {0.62f, 0.6f, 0};
    uint32_t count = 999;
    int b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, lo, hi, NULL, &count), SPH_ERR_CAPACITY_EXCEEDED, b);
    assert_int_equal(count, 999);
    assert_non_null(
        strstr(f->log.last, "box needs 30 particles; capacity 128 (def.particle_capacity), 100 in use"));
    /* a huge box is refused without trying to build it */
    const float big_lo[3] = {-0.9f, -0.9f, 0}, big_hi[3] = {0.9f, 0.9f, 0};
    b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, big_lo, big_hi, NULL, &count), SPH_ERR_CAPACITY_EXCEEDED, b);

    /* 7 x 4 = 28 fits exactly */
    const float hi2[3] = {0.64f, 0.58f, 0};
    assert_int_equal(sph_world_add_box(f->w, lo, hi2, NULL, &count), SPH_OK);
    assert_int_equal(count, free_slots);
    assert_int_equal(sph_world_particle_count(f->w), FIX_CAP);
}

static void test_boundary_capacity_exceeded(void **state)
{
    fixture *f = (fixture *)*state;
    const uint32_t nb = f->before.nb, free_samples = FIX_BCAP - nb;
    assert_int_equal(nb, f->tank_samples);
    assert_true(free_samples > 0 && free_samples < f->tank_samples);
    /* a second tank like the first does not fit */
    const float tmin[3] = {0.5f, 0.5f, 0}, tmax[3] = {0.9f, 0.9f, 0};
    uint32_t count = 999;
    int b = f->log.count;
    expect_refused(f, sph_world_add_boundary_box(f->w, tmin, tmax, 0.04f, SPH_BOX_CLOSED, &count),
                   SPH_ERR_CAPACITY_EXCEEDED, b);
    assert_int_equal(count, 999);

    float pts[2 * FIX_BCAP];
    for (uint32_t i = 0; i < FIX_BCAP; ++i) {
        pts[2 * i] = -0.5f + 0.02f * (float)(i % 40);
        pts[2 * i + 1] = -0.9f + 0.02f * (float)(i / 40);
    }
    b = f->log.count;
    expect_refused(f, sph_world_add_boundary_particles(f->w, free_samples + 1, pts),
                   SPH_ERR_CAPACITY_EXCEEDED, b);
    /* what fits goes in */
    assert_int_equal(sph_world_add_boundary_particles(f->w, free_samples, pts), SPH_OK);
    sph_stats st;
    assert_int_equal(sph_world_get_stats(f->w, &st), SPH_OK);
    assert_int_equal(st.boundary_count, FIX_BCAP);
    uint32_t got = 0;
    static float out[2 * FIX_BCAP];
    assert_int_equal(sph_world_query_boundary(f->w, out, FIX_BCAP, &got), SPH_OK);
    assert_int_equal(got, FIX_BCAP);
    /* insertion order: the tank first, then the new samples */
    assert_memory_equal(out, f->before.bx, (size_t)nb * 2 * sizeof(float));
    assert_memory_equal(out + 2 * nb, pts, (size_t)free_samples * 2 * sizeof(float));
    b = f->log.count;
    assert_int_equal(sph_world_add_boundary_particles(f->w, 1, pts), SPH_ERR_CAPACITY_EXCEEDED);
    assert_int_equal(f->log.count, b + 1);
}

static void test_boundary_capacity_zero(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = test_def(2, &log);
    def.boundary_capacity = 0;
    sph_world *w = make_world(&def);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.2f, 0.2f, 0}, pt[2] = {0, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.04f, 0, NULL), SPH_ERR_CAPACITY_EXCEEDED);
    assert_int_equal(sph_world_add_boundary_particles(w, 1, pt), SPH_ERR_CAPACITY_EXCEEDED);
    assert_int_equal(log.count, 2);
    uint32_t nb = 7;
    assert_int_equal(sph_world_query_boundary(w, NULL, 0, &nb), SPH_OK);
    assert_int_equal(nb, 0);
    /* fluid without walls still steps */
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, tmin, tmax, NULL, &n), SPH_OK);
    assert_int_equal(n, 100);
    assert_int_equal(sph_world_step(w, 1.0f / 240.0f), SPH_OK);
    assert_int_equal(sph_world_particle_count(w), 100);
    sph_world_destroy(w);
}

/* ---- domain --------------------------------------------------------------- */

static void test_add_outside_domain(void **state)
{
    fixture *f = (fixture *)*state;
    float pos[6] = {0.5f, 0.5f, 0.6f, 0.6f, 1.5f, 0.5f}; /* the last one is out (domain +-1) */
    int b = f->log.count;
    expect_refused(f, sph_world_add_particles(f->w, 3, pos, NULL, NULL), SPH_ERR_OUTSIDE_DOMAIN, b);
    pos[4] = 0.7f;
    pos[5] = -1.01f;
    b = f->log.count;
    expect_refused(f, sph_world_add_particles(f->w, 3, pos, NULL, NULL), SPH_ERR_OUTSIDE_DOMAIN, b);
    /* a box reaching past domain_max */
    const float lo[3] = {0.9f, 0.5f, 0}, hi[3] = {1.1f, 0.54f, 0};
    b = f->log.count;
    expect_refused(f, sph_world_add_box(f->w, lo, hi, NULL, NULL), SPH_ERR_OUTSIDE_DOMAIN, b);
    /* on the boundary is inside (closed domain); z is ignored in 2D */
    const float edge[2] = {1.0f, -1.0f};
    assert_int_equal(sph_world_add_particles(f->w, 1, edge, NULL, NULL), SPH_OK);
    assert_int_equal(sph_world_particle_count(f->w), f->before.n + 1);
}

static void test_step_removes_out_of_domain(void **state)
{
    fixture *f = (fixture *)*state;
    /* one particle far from the tank, flying at the +x edge of the domain */
    const float pos[2] = {0.95f, 0.9f}, vel[2] = {1000.0f, 0.0f};
    sph_particle_id fast = 0;
    assert_int_equal(sph_world_add_particles(f->w, 1, pos, vel, &fast), SPH_OK);
    assert_int_equal(sph_world_particle_count(f->w), f->before.n + 1);
    assert_int_equal(sph_world_step(f->w, 1.0f / 60.0f), SPH_OK);
    sph_stats st;
    assert_int_equal(sph_world_get_stats(f->w, &st), SPH_OK);
    assert_int_equal(st.removed_out_of_domain, 1);
    assert_int_equal(st.particle_count, f->before.n);
    assert_int_equal(sph_world_particle_count(f->w), f->before.n);
    take_snapshot(f->w, &f->after);
    assert_int_equal(f->after.n, f->before.n);
    /* the fluid in the tank is all still there, the fast one gone */
    assert_memory_equal(f->after.id, f->before.id, f->before.n * sizeof(sph_particle_id));
    for (uint32_t i = 0; i < f->after.n; ++i) assert_int_not_equal(f->after.id[i], fast);
    /* cumulative */
    const float pos2[4] = {-0.95f, 0.0f, 0.95f, 0.0f}, vel2[4] = {-1000.0f, 0.0f, 1000.0f, 0.0f};
    assert_int_equal(sph_world_add_particles(f->w, 2, pos2, vel2, NULL), SPH_OK);
    assert_int_equal(sph_world_step(f->w, 1.0f / 60.0f), SPH_OK);
    assert_int_equal(sph_world_get_stats(f->w, &st), SPH_OK);
    assert_int_equal(st.removed_out_of_domain, 3);
    assert_int_equal(sph_world_particle_count(f->w), f->before.n);
}

static void test_step_numerical_rolls_back(void **state)
{
    fixture *f = (fixture *)*state;
    /* a NaN inside the world (planted: the API refuses any input that could
     * make one): the step must fail and restore the world */
    const float pos[2] = {0.7f, 0.7f};
    assert_int_equal(sph_world_add_particles(f->w, 1, pos, NULL, NULL), SPH_OK);
    test_poison_last_particle(f->w);
    int b = f->log.count;
    assert_int_equal(sph_world_step(f->w, 1.0f / 60.0f), SPH_ERR_NUMERICAL);
    /* the error, then the warning that names the particle removed for it
     * (tests/test_recover.c): the world is as before that particle came */
    assert_int_equal(f->log.count, b + 2);
    assert_int_equal(f->log.last_level, SPH_LOG_WARN);
    assert_unchanged(f);
}

/* A speed over the guard (c0 = 31.6 m/s here) but within SPH_MAX_SPEED is
 * slowed to the speed of sound: the step succeeds and the clamp is counted. */
static void test_speed_guard_clamps(void **state)
{
    fixture *f = (fixture *)*state;
    const float pos[2] = {0.3f, 0.3f}, vel[2] = {1e3f, 0.0f};
    assert_int_equal(sph_world_add_particles(f->w, 1, pos, vel, NULL), SPH_OK);
    assert_int_equal(sph_world_step(f->w, 1.0f / 60.0f), SPH_OK);
    sph_stats s;
    assert_int_equal(sph_world_get_stats(f->w, &s), SPH_OK);
    assert_true(s.speed_clamped >= 1);
    assert_true(s.max_speed <= sqrtf(f->def.stiffness) * 1.0001f);
    assert_int_equal(s.particle_count, 101);
}

/* sph_world_set_gravity: bad values are refused and change nothing; a valid
 * one (sideways, a tilted tank) pushes the resting particles along +x from
 * the next step on, on every backend (OpenCL uploads its parameters again). */
static void test_set_gravity(void **state)
{
    fixture *f = (fixture *)*state;
    const float nan_g[3] = {0.0f, NAN, 0.0f}, huge[3] = {0.0f, -2e4f, 0.0f}, tilt[3] = {5.0f, -8.5f, 0.0f};
    assert_int_equal(sph_world_set_gravity(NULL, tilt), SPH_ERR_MISUSE);
    int b = f->log.count;
    expect_refused(f, sph_world_set_gravity(f->w, NULL), SPH_ERR_NULL_ARGUMENT, b);
    expect_refused(f, sph_world_set_gravity(f->w, nan_g), SPH_ERR_NONFINITE_INPUT, b + 1);
    expect_refused(f, sph_world_set_gravity(f->w, huge), SPH_ERR_INVALID_PARAMETER, b + 2);
    /* a twin world keeps the default gravity; after the refused calls one
     * step moves both alike, then the tilted one gains g_x dt in x velocity
     * (0.083 m/s for a free particle; the right wall holds some back) */
    void *twin_state = NULL;
    assert_int_equal(fixture_make(&twin_state, 0.0f), 0);
    fixture *twin = (fixture *)twin_state;
    const float dt = 1.0f / 60.0f;
    double vx[2][2];
    for (int k = 0; k < 2; ++k) {
        if (k == 1) assert_int_equal(sph_world_set_gravity(f->w, tilt), SPH_OK);
        for (int which = 0; which < 2; ++which) {
            fixture *x = which ? twin : f;
            assert_int_equal(sph_world_step(x->w, dt), SPH_OK);
            take_snapshot(x->w, &x->after);
            double sum = 0.0;
            for (uint32_t i = 0; i < x->after.n; ++i) sum += x->after.v[2 * i];
            vx[k][which] = sum / x->after.n;
        }
    }
    assert_int_equal(f->log.count, b + 3);
    assert_true(fabs(vx[0][0] - vx[0][1]) < 1e-6);
    assert_true(vx[1][0] > vx[1][1] + 0.3 * tilt[0] * dt);
    fixture_teardown(&twin_state);
}

/* ---- removal and ids -------------------------------------------------------- */

static void test_remove_unknown_id(void **state)
{
    fixture *f = (fixture *)*state;
    const snapshot *s = &f->before;
    const sph_particle_id unknown = s->id[s->n - 1] + 1000, removed = s->id[5];
    const sph_particle_id id0 = s->id[0], id10 = s->id[10], id20 = s->id[20];
    /* the unknown id in the middle, first, last */
    const sph_particle_id lists[3][4] = {
        {id0, id10, unknown, id20}, {unknown, id0, id10, id20}, {id0, id10, id20, unknown}};
    for (int k = 0; k < 3; ++k) {
        int b = f->log.count;
        expect_refused(f, sph_world_remove_particles(f->w, 4, lists[k]), SPH_ERR_NOT_FOUND, b);
    }
    /* an id removed before is unknown too */
    assert_int_equal(sph_world_remove_particles(f->w, 1, &removed), SPH_OK);
    take_snapshot(f->w, &f->before);
    assert_int_equal(f->before.n, 99);
    const sph_particle_id again[3] = {id0, removed, id20};
    int b = f->log.count;
    expect_refused(f, sph_world_remove_particles(f->w, 3, again), SPH_ERR_NOT_FOUND, b);
    /* count 0 is a no-op, even with NULL ids */
    assert_int_equal(sph_world_remove_particles(f->w, 0, NULL), SPH_OK);
    assert_unchanged(f);
}

static int id_in(sph_particle_id id, const sph_particle_id *set, uint32_t n)
{
    for (uint32_t i = 0; i < n; ++i)
        if (set[i] == id) return 1;
    return 0;
}

static void test_remove_keeps_ids_stable(void **state)
{
    fixture *f = (fixture *)*state;
    const snapshot *s = &f->before;
    /* ids in no particular order */
    const sph_particle_id gone[5] = {s->id[57], s->id[0], s->id[99], s->id[3], s->id[42]};
    assert_int_equal(sph_world_remove_particles(f->w, 5, gone), SPH_OK);
    assert_int_equal(sph_world_particle_count(f->w), s->n - 5);
    take_snapshot(f->w, &f->after);
    const snapshot *a = &f->after;
    assert_int_equal(a->n, s->n - 5);
    assert_int_equal(a->stats.particle_count, s->n - 5);
    uint32_t k = 0;
    for (uint32_t i = 0; i < s->n; ++i) {
        if (id_in(s->id[i], gone, 5)) continue;
        assert_true(k < a->n);
        assert_int_equal(a->id[k], s->id[i]);
        assert_memory_equal(a->x + 2 * k, s->x + 2 * i, 2 * sizeof(float));
        assert_memory_equal(a->v + 2 * k, s->v + 2 * i, 2 * sizeof(float));
        ++k;
    }
    assert_int_equal(k, a->n);
    for (uint32_t i = 1; i < a->n; ++i) assert_true(a->id[i] > a->id[i - 1]);

    /* after a step (which reorders memory) ids keep their order and new ids
     * are never reused */
    assert_int_equal(sph_world_step(f->w, 1.0f / 120.0f), SPH_OK);
    const float p[4] = {0.3f, 0.3f, 0.32f, 0.3f};
    sph_particle_id first = 0;
    assert_int_equal(sph_world_add_particles(f->w, 2, p, NULL, &first), SPH_OK);
    assert_true(first > s->id[s->n - 1]);
    take_snapshot(f->w, &f->after);
    assert_int_equal(a->n, s->n - 3);
    for (uint32_t i = 1; i < a->n; ++i) assert_true(a->id[i] > a->id[i - 1]);
    assert_int_equal(a->id[a->n - 2], first);
    assert_int_equal(a->id[a->n - 1], first + 1);
    assert_memory_equal(a->x + 2 * (a->n - 2), p, sizeof p);
    for (uint32_t i = 0; i < 5; ++i) assert_false(id_in(gone[i], a->id, a->n));
}

static void test_add_particles_ids_consecutive(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = test_def(3, &log);
    sph_world *w = make_world(&def);
    const float p[9] = {0, 0, 0, 0.1f, 0, 0, 0.2f, 0, 0}, v[9] = {1, 2, 3, 4, 5, 6, 7, 8, 9};
    sph_particle_id first = 99, second = 99, zero = 99;
    assert_int_equal(sph_world_add_particles(w, 3, p, v, &first), SPH_OK);
    assert_int_equal(sph_world_add_particles(w, 0, NULL, NULL, &zero), SPH_OK);
    assert_int_equal(zero, first + 3);
    assert_int_equal(sph_world_add_particles(w, 2, p, NULL, &second), SPH_OK);
    assert_int_equal(second, first + 3);
    assert_int_equal(sph_world_particle_count(w), 5);
    float x[15], vel[15];
    sph_particle_id ids[5];
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = x;
    q.velocities = vel;
    q.ids = ids;
    q.capacity = 5;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    assert_int_equal(n, 5);
    for (uint32_t i = 0; i < 5; ++i) assert_int_equal(ids[i], first + i);
    assert_memory_equal(x, p, sizeof p);
    /* the second call's two sit on the first call's: each moved 0.1 spacing */
    for (int i = 0; i < 2; ++i) {
        const float *a = x + 9 + 3 * i, *b = p + 3 * i;
        const double r = sqrt((double)(a[0] - b[0]) * (a[0] - b[0]) + (double)(a[1] - b[1]) * (a[1] - b[1]) +
                              (double)(a[2] - b[2]) * (a[2] - b[2]));
        assert_float_equal(r, 0.1 * def.particle_spacing, 1e-3 * def.particle_spacing);
    }
    assert_memory_equal(vel, v, sizeof v);
    for (int i = 9; i < 15; ++i) assert_true(vel[i] == 0.0f);
    assert_int_equal(log.count, 0);
    sph_world_destroy(w);
}

/* ---- queries ---------------------------------------------------------------- */

static void test_query_buffer_too_small(void **state)
{
    fixture *f = (fixture *)*state;
    const uint32_t n = f->before.n;
    float x[2 * 128], rho[128];
    sph_particle_id ids[128];
    for (int i = 0; i < 2 * 128; ++i) x[i] = -7.0f;
    for (int i = 0; i < 128; ++i) {
        rho[i] = -7.0f;
        ids[i] = 0xdeadbeefu;
    }
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = x;
    q.densities = rho;
    q.ids = ids;
    q.capacity = n - 1;
    uint32_t count = 0;
    int b = f->log.count;
    expect_refused(f, sph_world_query(f->w, &q, &count), SPH_ERR_BUFFER_TOO_SMALL, b);
    assert_int_equal(count, n);
    /* nothing copied */
    for (int i = 0; i < 2 * 128; ++i) assert_true(x[i] == -7.0f);
    for (int i = 0; i < 128; ++i) {
        assert_true(rho[i] == -7.0f);
        assert_int_equal(ids[i], 0xdeadbeefu);
    }
    q.capacity = 0;
    count = 0;
    b = f->log.count;
    expect_refused(f, sph_world_query(f->w, &q, &count), SPH_ERR_BUFFER_TOO_SMALL, b);
    assert_int_equal(count, n);
    /* exactly n fits */
    q.capacity = n;
    assert_int_equal(sph_world_query(f->w, &q, &count), SPH_OK);
    assert_int_equal(count, n);
    assert_memory_equal(x, f->before.x, (size_t)n * 2 * sizeof(float));
    assert_memory_equal(ids, f->before.id, (size_t)n * sizeof(sph_particle_id));
    assert_int_equal(ids[n], 0xdeadbeefu);
}

static void test_query_boundary_buffer_too_small(void **state)
{
    fixture *f = (fixture *)*state;
    const uint32_t nb = f->before.nb;
    static float out[2 * FIX_BCAP];
    uint32_t count = 0;
    int b = f->log.count;
    expect_refused(f, sph_world_query_boundary(f->w, out, nb - 1, &count), SPH_ERR_BUFFER_TOO_SMALL, b);
    assert_int_equal(count, nb);
    b = f->log.count;
    expect_refused(f, sph_world_query_boundary(f->w, NULL, nb, &count), SPH_ERR_NULL_ARGUMENT, b);
    assert_int_equal(sph_world_query_boundary(f->w, out, nb, &count), SPH_OK);
    assert_memory_equal(out, f->before.bx, (size_t)nb * 2 * sizeof(float));
}

/* ids of s's particles inside [lo, hi] (first dim axes), ascending */
static uint32_t brute_aabb(const snapshot *s, int dim, const float lo[3], const float hi[3],
                           sph_particle_id *out)
{
    uint32_t k = 0;
    for (uint32_t i = 0; i < s->n; ++i) {
        int in = 1;
        for (int d = 0; d < dim; ++d) {
            const float c = s->x[(size_t)dim * i + d];
            in = in && c >= lo[d] && c <= hi[d];
        }
        if (in) out[k++] = s->id[i];
    }
    return k;
}

static void test_query_aabb_matches_brute_force(void **state)
{
    fixture *f = (fixture *)*state;
    const float boxes[][2][3] = {
        {{-1, -1, 0}, {1, 1, 0}},     /* everything */
        {{0, 0, 0}, {0.1f, 0.1f, 0}}, /* a corner */
        {{0.05f, 0.02f, 0}, {0.13f, 0.17f, 0}},
        {{0.1f, -1, 0}, {0.1001f, 1, 0}},   /* a thin slab */
        {{0.5f, 0.5f, 0}, {0.9f, 0.9f, 0}}, /* empty */
        {{0, 0, 5}, {0.2f, 0.2f, -5}},      /* z is ignored in 2D */
    };
    static sph_particle_id want[SNAP_MAX], got[SNAP_MAX];
    for (size_t k = 0; k < sizeof boxes / sizeof boxes[0]; ++k) {
        const uint32_t nw = brute_aabb(&f->before, 2, boxes[k][0], boxes[k][1], want);
        uint32_t ng = 12345;
        assert_int_equal(sph_world_query_aabb(f->w, boxes[k][0], boxes[k][1], got, SNAP_MAX, &ng), SPH_OK);
        assert_int_equal(ng, nw);
        if (nw) assert_memory_equal(got, want, nw * sizeof(sph_particle_id));
    }
    assert_int_equal(f->log.count, 0);
    /* the everything box has all, the empty one none */
    uint32_t ng = 0;
    assert_int_equal(sph_world_query_aabb(f->w, boxes[0][0], boxes[0][1], got, SNAP_MAX, &ng), SPH_OK);
    assert_int_equal(ng, f->before.n);
    assert_int_equal(sph_world_query_aabb(f->w, boxes[4][0], boxes[4][1], got, SNAP_MAX, &ng), SPH_OK);
    assert_int_equal(ng, 0);
    assert_unchanged(f);
}

static void test_query_aabb_inclusive_edges(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = test_def(3, &log);
    sph_world *w = make_world(&def);
    const float lo[3] = {0, 0, 0}, hi[3] = {0.1f, 0.1f, 0.1f};
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, lo, hi, NULL, &n), SPH_OK);
    assert_int_equal(n, 125);
    float x[3 * 125];
    sph_particle_id ids[125];
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = x;
    q.ids = ids;
    q.capacity = 125;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    /* lattice index (i, j, k) is particle i + 5 j + 25 k; a box whose corners
     * are exactly the particles (1, 1, 2) and (3, 2, 4) holds 3 x 2 x 3 */
    const float *a = x + 3 * (1 + 5 * 1 + 25 * 2), *b = x + 3 * (3 + 5 * 2 + 25 * 4);
    const float bmin[3] = {a[0], a[1], a[2]}, bmax[3] = {b[0], b[1], b[2]};
    sph_particle_id got[125];
    uint32_t ng = 0;
    assert_int_equal(sph_world_query_aabb(w, bmin, bmax, got, 125, &ng), SPH_OK);
    assert_int_equal(ng, 18);
    uint32_t k = 0;
    for (uint32_t kz = 2; kz <= 4; ++kz)
        for (uint32_t jy = 1; jy <= 2; ++jy)
            for (uint32_t ix = 1; ix <= 3; ++ix) assert_int_equal(got[k++], ids[ix + 5 * jy + 25 * kz]);
    sph_world_destroy(w);
}

static void test_query_aabb_buffer_too_small(void **state)
{
    fixture *f = (fixture *)*state;
    const float lo[3] = {-1, -1, 0}, hi[3] = {1, 1, 0};
    sph_particle_id got[SNAP_MAX];
    for (uint32_t i = 0; i < SNAP_MAX; ++i) got[i] = 0xdeadbeefu;
    uint32_t ng = 0;
    const uint32_t cap = 10;
    assert_int_equal(sph_world_query_aabb(f->w, lo, hi, got, cap, &ng), SPH_ERR_BUFFER_TOO_SMALL);
    assert_int_equal(ng, f->before.n);
    /* the first `cap` ids are written, nothing past them */
    assert_memory_equal(got, f->before.id, cap * sizeof(sph_particle_id));
    assert_int_equal(got[cap], 0xdeadbeefu);
    /* capacity 0 with no buffer: only counts */
    ng = 0;
    assert_int_equal(sph_world_query_aabb(f->w, lo, hi, NULL, 0, &ng), SPH_ERR_BUFFER_TOO_SMALL);
    assert_int_equal(ng, f->before.n);
    /* exactly enough */
    assert_int_equal(sph_world_query_aabb(f->w, lo, hi, got, f->before.n, &ng), SPH_OK);
    assert_int_equal(ng, f->before.n);
    assert_unchanged(f);
}

/* sph.h: "On failure the world is unchanged and a message goes to the def's
 * logger" -- BUFFER_TOO_SMALL from query_aabb is a failure like the same
 * status from sph_world_query, which logs. */
static void test_query_aabb_buffer_too_small_logs(void **state)
{
    fixture *f = (fixture *)*state;
    const float lo[3] = {-1, -1, 0}, hi[3] = {1, 1, 0};
    sph_particle_id got[4];
    uint32_t ng = 0;
    int b = f->log.count;
    expect_refused(f, sph_world_query_aabb(f->w, lo, hi, got, 4, &ng), SPH_ERR_BUFFER_TOO_SMALL, b);
}

static void test_query_aabb_nonfinite(void **state)
{
    fixture *f = (fixture *)*state;
    const float lo[3] = {NAN, 0, 0}, hi[3] = {1, 1, 0}, ok[3] = {0, 0, 0};
    sph_particle_id got[4];
    uint32_t ng = 0;
    int b = f->log.count;
    expect_refused(f, sph_world_query_aabb(f->w, lo, hi, got, 4, &ng), SPH_ERR_NONFINITE_INPUT, b);
    b = f->log.count;
    expect_refused(f, sph_world_query_aabb(f->w, ok, lo, got, 4, &ng), SPH_ERR_NONFINITE_INPUT, b);
}

/* ---- strings, version, passes ------------------------------------------- */

static void test_status_strings(void **state)
{
    (void)state;
    assert_int_equal(SPH_OK, 0);
    for (int i = 0; i < SPH_STATUS_COUNT; ++i) {
        const char *s = sph_status_string((sph_status)i), *n = sph_status_name((sph_status)i);
        assert_non_null(s);
        assert_non_null(n);
        assert_true(strlen(s) > 0);
        assert_true(strncmp(n, "SPH_", 4) == 0);
        assert_string_not_equal(s, "unknown status");
        for (int j = 0; j < i; ++j) {
            assert_string_not_equal(s, sph_status_string((sph_status)j));
            assert_string_not_equal(n, sph_status_name((sph_status)j));
        }
    }
    assert_string_equal(sph_status_name(SPH_OK), "SPH_OK");
    assert_string_equal(sph_status_name(SPH_ERR_INVALID_DT), "SPH_ERR_INVALID_DT");
    assert_string_equal(sph_status_name(SPH_ERR_NUMERICAL), "SPH_ERR_NUMERICAL");
    assert_string_equal(sph_status_string(SPH_OK), "success");
    assert_string_equal(sph_status_string((sph_status)SPH_STATUS_COUNT), "unknown status");
    assert_string_equal(sph_status_string((sph_status)9999), "unknown status");
    assert_string_equal(sph_status_string((sph_status)-1), "unknown status");
    assert_non_null(sph_status_name((sph_status)SPH_STATUS_COUNT));
    assert_non_null(sph_status_name((sph_status)-1));
}

static void test_version(void **state)
{
    (void)state;
    assert_int_equal(sph_version(), SPH_VERSION);
    assert_int_equal(SPH_VERSION, SPH_VERSION_MAJOR * 10000 + SPH_VERSION_MINOR * 100 + SPH_VERSION_PATCH);
}

static void test_pass_names(void **state)
{
    (void)state;
    assert_string_equal(sph_pass_name(SPH_PASS_SORT), "sort");
    assert_string_equal(sph_pass_name(SPH_PASS_DENSITY), "density");
    assert_string_equal(sph_pass_name(SPH_PASS_PRESSURE), "pressure");
    assert_string_equal(sph_pass_name(SPH_PASS_VISCOSITY), "viscosity");
    assert_string_equal(sph_pass_name(SPH_PASS_INTEGRATE), "integrate");
    assert_non_null(sph_pass_name(SPH_PASS_COUNT));
    assert_non_null(sph_pass_name((sph_pass)-1));
}

static void test_pass_enabled_by_effects(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = test_def(2, &log);
    assert_int_equal(def.effects, SPH_EFFECT_VISCOSITY);
    for (int variant = 0; variant < 2; ++variant) {
        if (variant == 1) def.effects = SPH_EFFECT_NONE;
        sph_world *w = make_world(&def);
        const float lo[3] = {0, 0, 0}, hi[3] = {0.1f, 0.1f, 0};
        assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
        for (int run = 0; run < 2; ++run) { /* before and after a step */
            sph_stats st;
            assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
            assert_int_equal(st.pass_enabled[SPH_PASS_SORT], 1);
            assert_int_equal(st.pass_enabled[SPH_PASS_DENSITY], 1);
            assert_int_equal(st.pass_enabled[SPH_PASS_PRESSURE], 1);
            assert_int_equal(st.pass_enabled[SPH_PASS_VISCOSITY], variant == 0 ? 1 : 0);
            assert_int_equal(st.pass_enabled[SPH_PASS_INTEGRATE], 1);
            if (run == 1 && variant == 1) assert_true(st.pass_seconds[SPH_PASS_VISCOSITY] == 0.0);
            if (run == 1)
                for (int p = 0; p < SPH_PASS_COUNT; ++p) assert_true(st.pass_seconds[p] >= 0.0);
            assert_int_equal(sph_world_step(w, 1.0f / 240.0f), SPH_OK);
        }
        sph_world_destroy(w);
    }
    /* an unknown effect bit is refused */
    def.effects = 1u << 7;
    expect_create_fails(&def, &log, SPH_ERR_INVALID_PARAMETER);
}

/* ---- stats ------------------------------------------------------------------ */

static void test_stats_after_step(void **state)
{
    fixture *f = (fixture *)*state;
    const sph_stats *s0 = &f->before.stats;
    assert_int_equal(s0->steps, 1);
    assert_int_equal(s0->particle_count, 100);
    assert_int_equal(s0->boundary_count, f->tank_samples);
    const float dt = 1.0f / 60.0f;
    assert_int_equal(sph_world_step(f->w, dt), SPH_OK);
    sph_stats st;
    assert_int_equal(sph_world_get_stats(f->w, &st), SPH_OK);
    assert_int_equal(st.steps, 2);
    assert_true(st.substeps >= 1);
    assert_true(st.substeps <= f->def.max_substeps);
    assert_int_equal(st.substep_cap_hit, 0);
    assert_true(st.dt_dropped == 0.0f);
    /* no substep exceeds the CFL limit lambda dx / (c0 + v_max) <= lambda dx / c0
     * (c0 = sqrt(stiffness) for the linear EOS), so dt needs at least
     * dt / that many; 66 here */
    const double cfl = (double)f->def.cfl_factor * f->def.particle_spacing / sqrt(f->def.stiffness);
    assert_true(st.dt_substep > 0.0f && st.dt_substep <= cfl * 1.0001);
    assert_true(st.substeps >= (uint32_t)ceil(dt / cfl * 0.9999));
    assert_true(st.substeps >= 66);
    assert_float_equal(st.simulated_time, s0->simulated_time + dt, 1e-6);
    assert_true(st.max_speed >= 0.0f && isfinite(st.max_speed));
    assert_true(st.kinetic_energy >= 0.0f && isfinite(st.kinetic_energy));
    assert_true(st.mean_neighbors > 0.0f);
    assert_true(st.max_density_error >= 0.0f);
    assert_int_equal(st.particle_count, 100);
    assert_int_equal(st.removed_out_of_domain, 0);
    double total = 0.0;
    for (int p = 0; p < SPH_PASS_COUNT; ++p) total += st.pass_seconds[p];
    assert_true(total > 0.0);
}

static void test_stats_substep_cap(void **state)
{
    (void)state;
    test_log log;
    sph_world_def def = test_def(2, &log);
    def.max_substeps = 1;
    sph_world *w = make_world(&def);
    const float lo[3] = {0, 0, 0}, hi[3] = {0.1f, 0.1f, 0};
    assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
    const float dt = 0.1f;
    assert_int_equal(sph_world_step(w, dt), SPH_OK);
    sph_stats st;
    assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
    assert_int_equal(st.substeps, 1);
    assert_int_equal(st.substep_cap_hit, 1);
    assert_true(st.dt_dropped > 0.0f);
    const float cap = def.max_substep_dt > 0.0f ? def.max_substep_dt : 1.0f / 240.0f; /* 0: WCSPH's own */
    assert_true(st.dt_substep > 0.0f && st.dt_substep <= cap * 1.0001f);
    assert_float_equal(st.dt_dropped + st.dt_substep, dt, 1e-6);
    assert_float_equal(st.simulated_time, st.dt_substep, 1e-6);
    assert_int_equal(st.steps, 1);
    /* hitting the cap is not an error: one warning per world (the game hears
     * of its slow motion), then stats only */
    assert_int_equal(log.count, 1);
    assert_int_equal(log.last_level, SPH_LOG_WARN);
    assert_int_equal(sph_world_step(w, dt), SPH_OK);
    assert_int_equal(log.count, 1);
    /* a dt below every limit (CFL ~2.5e-4 s here) clears the flag */
    assert_int_equal(sph_world_step(w, 1e-4f), SPH_OK);
    assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
    assert_int_equal(st.substeps, 1);
    assert_int_equal(st.substep_cap_hit, 0);
    assert_true(st.dt_dropped == 0.0f);
    sph_world_destroy(w);
}

/* ---- 2D and 3D worlds --------------------------------------------------------- */

/* dx = 1/32 so that the box sides divide exactly where meant to */
static void check_box_world(int dim)
{
    test_log log;
    sph_world_def def = test_def(dim, &log);
    def.particle_spacing = 1.0f / 32.0f;
    sph_world *w = make_world(&def);
    const float tmin[3] = {-0.1f, -0.05f, -0.1f}, tmax[3] = {0.5f, 0.5f, 0.3f};
    uint32_t nb = 0;
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.07f, SPH_BOX_OPEN_TOP, &nb), SPH_OK);
    assert_true(nb > 0);
    /* sides: 10 spacings, 9.6 spacings (floor 9), 6 spacings */
    const float lo[3] = {-0.0625f, 0.0f, 0.0f}, hi[3] = {0.25f, 0.3f, 0.1875f};
    uint32_t per[3] = {1, 1, 1}, want = 1;
    for (int d = 0; d < dim; ++d) {
        per[d] = (uint32_t)floor(((double)hi[d] - (double)lo[d]) / (double)def.particle_spacing);
        want *= per[d];
    }
    assert_int_equal(per[0], 10);
    assert_int_equal(per[1], 9);
    if (dim == 3) assert_int_equal(per[2], 6);
    uint32_t n = 0;
    const float vel[3] = {0.5f, 0.0f, -0.25f};
    assert_int_equal(sph_world_add_box(w, lo, hi, vel, &n), SPH_OK);
    assert_int_equal(n, want);
    assert_int_equal(sph_world_particle_count(w), want);

    /* lattice: half a spacing in from min, one spacing apart, inside the box */
    static float x[3 * 1024], v[3 * 1024];
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = x;
    q.velocities = v;
    q.capacity = 1024;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    assert_int_equal(got, want);
    for (int d = 0; d < dim; ++d) assert_float_equal(x[d], lo[d] + 0.5f * def.particle_spacing, 1e-6f);
    for (uint32_t i = 0; i < got; ++i)
        for (int d = 0; d < dim; ++d) {
            const float c = x[(size_t)dim * i + d];
            assert_true(c > lo[d] && c < hi[d]);
            assert_true(v[(size_t)dim * i + d] == vel[d]);
        }

    uint32_t total_nb = 0;
    assert_int_equal(sph_world_query_boundary(w, NULL, 0, &total_nb), nb ? SPH_ERR_BUFFER_TOO_SMALL : SPH_OK);
    assert_int_equal(total_nb, nb);
    assert_int_equal(log.count, 1); /* the BUFFER_TOO_SMALL above */

    for (int s = 0; s < 3; ++s) assert_int_equal(sph_world_step(w, 1.0f / 240.0f), SPH_OK);
    sph_stats st;
    assert_int_equal(sph_world_get_stats(w, &st), SPH_OK);
    assert_int_equal(st.steps, 3);
    assert_true(st.substeps >= 1);
    assert_int_equal(st.particle_count, want);
    assert_int_equal(st.boundary_count, nb);
    assert_true(st.mean_neighbors > 1.0f);
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    for (uint32_t i = 0; i < got * (uint32_t)dim; ++i) assert_true(isfinite(x[i]) && isfinite(v[i]));
    sph_world_destroy(w);
}

static void test_world_2d(void **state)
{
    (void)state;
    check_box_world(2);
}

static void test_world_3d(void **state)
{
    (void)state;
    check_box_world(3);
}

static void test_add_box_2d_ignores_z(void **state)
{
    fixture *f = (fixture *)*state;
    /* z of min above z of max: ignored in 2D */
    const float lo[3] = {0.5f, 0.5f, 3.0f}, hi[3] = {0.6f, 0.56f, -3.0f}, vel[3] = {0, 0, NAN};
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(f->w, lo, hi, vel, &n), SPH_OK);
    assert_int_equal(n, 5 * 3);
    assert_int_equal(sph_world_particle_count(f->w), f->before.n + 15);
    assert_int_equal(f->log.count, 0);
}

int main(void)
{
#define FX(t) cmocka_unit_test_setup_teardown(t, fixture_setup, fixture_teardown)
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_create_null_def),
        cmocka_unit_test(test_create_null_out_world),
        cmocka_unit_test(test_create_zeroed_def),
        cmocka_unit_test(test_create_invalid_dim),
        cmocka_unit_test(test_create_invalid_spacing),
        cmocka_unit_test(test_create_invalid_rest_density),
        cmocka_unit_test(test_create_absurd_parameters),
        cmocka_unit_test(test_create_invalid_smoothing_radius),
        cmocka_unit_test(test_quality_preset_follows_spacing),
        cmocka_unit_test(test_create_invalid_xsph),
        cmocka_unit_test(test_quality_presets),
        cmocka_unit_test(test_default_def_is_the_frame_solver),
        cmocka_unit_test(test_create_half_allocator),
        cmocka_unit_test(test_create_backend_unavailable),
        cmocka_unit_test(test_create_backend_auto),
        cmocka_unit_test(test_null_world_is_misuse),
        FX(test_step_invalid_dt),
        FX(test_null_arguments),
        FX(test_add_particles_nonfinite_position),
        FX(test_add_particles_nonfinite_velocity),
        FX(test_add_particles_absurd_velocity),
        FX(test_body_absurd_velocity),
        FX(test_add_box_invalid),
        FX(test_add_boundary_box_invalid),
        FX(test_add_particles_capacity_exceeded),
        FX(test_add_box_capacity_exceeded),
        FX(test_boundary_capacity_exceeded),
        cmocka_unit_test(test_boundary_capacity_zero),
        FX(test_add_outside_domain),
        FX(test_step_removes_out_of_domain),
        FX(test_step_numerical_rolls_back),
        FX(test_speed_guard_clamps),
        FX(test_set_gravity),
        FX(test_remove_unknown_id),
        FX(test_remove_keeps_ids_stable),
        cmocka_unit_test(test_add_particles_ids_consecutive),
        FX(test_query_buffer_too_small),
        FX(test_query_boundary_buffer_too_small),
        FX(test_query_aabb_matches_brute_force),
        cmocka_unit_test(test_query_aabb_inclusive_edges),
        FX(test_query_aabb_buffer_too_small),
        FX(test_query_aabb_buffer_too_small_logs),
        FX(test_query_aabb_nonfinite),
        cmocka_unit_test(test_status_strings),
        cmocka_unit_test(test_version),
        cmocka_unit_test(test_pass_names),
        cmocka_unit_test(test_pass_enabled_by_effects),
        FX(test_stats_after_step),
        cmocka_unit_test(test_stats_substep_cap),
        cmocka_unit_test(test_world_2d),
        cmocka_unit_test(test_world_3d),
        FX(test_add_box_2d_ignores_z),
    };
#undef FX
    return cmocka_run_group_tests(tests, NULL, NULL);
}
