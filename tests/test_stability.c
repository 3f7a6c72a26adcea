/* SPDX-License-Identifier: MIT */
/* Hard cases known to break SPH (docs/validation.md) stay numerically
 * stable. Every case runs under the same invariants, checked after every
 * frame: no NaN/Inf, no particle outside its container, particle count
 * conserved or every loss counted, speed bounded by the guard, substeps
 * within the cap. Each case also asserts what is specific to it.
 * SPH_TEST_BACKEND=simd|opencl and SPH_TEST_SOLVER=dfsph run it on another
 * backend or with the DFSPH pressure solver (make test does both). */
#include "test_util.h"

#include <math.h>

#include "sph_formulas.h" /* the hash, to build a colliding cloud */

#define CAP 4000
#define TANK 0.6f

typedef struct bounds {
    float max_density_error, max_speed, max_ke;
    uint32_t lost;
} bounds;

static float x_buf[3 * CAP], v_buf[3 * CAP];

/* Runs frames of dt and checks the invariants; returns the worst figures. */
static bounds run_checked(sph_world *w, const sph_world_def *def, int frames, float dt, float lo, float hi)
{
    bounds b;
    memset(&b, 0, sizeof b);
    sph_stats s0;
    sph_world_get_stats(w, &s0);
    const uint64_t n0 = s0.particle_count + s0.removed_out_of_domain;
    const float vmax = def->max_speed > 0
                           ? def->max_speed
                           : (def->eos == SPH_EOS_TAIT ? def->sound_speed : sqrtf(def->stiffness));
    const float slack = 0.5f * def->particle_spacing;
    for (int f = 0; f < frames; ++f) {
        assert_int_equal(sph_world_step(w, dt), SPH_OK);
        sph_stats s;
        assert_int_equal(sph_world_get_stats(w, &s), SPH_OK);
        assert_true(s.substeps >= 1 && s.substeps <= def->max_substeps);
        assert_true(s.particle_count + s.removed_out_of_domain == n0); /* lost only if counted */
        assert_true(s.max_speed <= vmax * 1.0001f);
        sph_query q = {0};
        q.positions = x_buf;
        q.velocities = v_buf;
        q.capacity = CAP;
        uint32_t n = 0;
        assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
        for (uint32_t i = 0; i < n * (uint32_t)def->dim; ++i) {
            assert_true(isfinite(x_buf[i]) && isfinite(v_buf[i]));
            if (x_buf[i] < lo - slack || x_buf[i] > hi + slack)
                fail_msg("frame %d: coordinate %g outside [%g, %g]", f, x_buf[i], lo, hi);
        }
        b.max_density_error = fmaxf(b.max_density_error, s.max_density_error);
        b.max_speed = fmaxf(b.max_speed, s.max_speed);
        b.max_ke = fmaxf(b.max_ke, s.kinetic_energy);
        b.lost = (uint32_t)s.removed_out_of_domain;
    }
    return b;
}

static void note(const char *name, const bounds *b)
{
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  %-30s max rho err %8.3f  max speed %6.2f  max KE %9.2f  lost %u\n", name,
               (double)b->max_density_error, (double)b->max_speed, (double)b->max_ke, (unsigned)b->lost);
}

/* SPH_TEST_BACKEND=scalar|simd|opencl runs the whole suite on that backend. */
static sph_backend test_backend(void)
{
    const char *b = getenv("SPH_TEST_BACKEND");
    if (b && !strcmp(b, "simd")) return SPH_BACKEND_SIMD;
    if (b && !strcmp(b, "opencl")) return SPH_BACKEND_OPENCL;
    if (b && !strcmp(b, "auto")) return SPH_BACKEND_AUTO;
    return SPH_BACKEND_SCALAR;
}

/* SPH_TEST_SOLVER=wcsph|dfsph|pbf runs the whole suite with that pressure
 * solver (PBF at its defaults: a 1/60 s frame takes a few substeps). */
static sph_solver test_solver(void)
{
    const char *s = getenv("SPH_TEST_SOLVER");
    if (s && !strcmp(s, "pbf")) return SPH_SOLVER_PBF;
    return s && !strcmp(s, "dfsph") ? SPH_SOLVER_DFSPH : SPH_SOLVER_WCSPH;
}

/* PBF's worst particle in a substep's last iteration (its mean is far
 * lower): with frame-size substeps (one or two a frame, the coarse
 * projection) the worst over a 20-frame collapse was 12 % (scalar) and
 * 22 % (SIMD), one particle at the impact; 0.15 held at 4-12 substeps */
#define PBF_MAX_ERR 0.3f

static sph_world_def base_def(int dim)
{
    sph_world_def d = test_def_wcsph();
    d.backend = test_backend();
    d.solver = test_solver();
    d.dim = dim;
    d.particle_capacity = CAP;
    d.boundary_capacity = 40000;
    d.logger.min_level = SPH_LOG_ERROR;
    return d;
}

/* a closed tank [0, TANK]^dim with water [0, fx] x [0, fy] */
static sph_world *tank(const sph_world_def *d, float fx, float fy)
{
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(d, &w), SPH_OK);
    const float a[3] = {0, 0, 0}, b[3] = {TANK, TANK, TANK}, c[3] = {fx, fy, 0.2f};
    assert_int_equal(sph_world_add_boundary_box(w, a, b, 0.02f, SPH_BOX_CLOSED, NULL), SPH_OK);
    if (fx > 0) assert_int_equal(sph_world_add_box(w, a, c, NULL, NULL), SPH_OK);
    return w;
}

static void test_stiff_eos_adaptive_dt(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    d.stiffness *= 100.0f; /* c0 = 316 m/s */
    d.max_substeps = 100000;
    sph_world *w = tank(&d, 0.3f, 0.4f);
    bounds b = run_checked(w, &d, 20, 1.0f / 60.0f, 0.0f, TANK);
    note("stiff EOS x100", &b);
    if (d.solver == SPH_SOLVER_WCSPH)
        assert_true(b.max_density_error < 0.01f); /* stiffer: less compression */
    else if (d.solver == SPH_SOLVER_DFSPH)
        assert_true(b.max_density_error < 0.03f); /* DFSPH ignores stiffness: its tolerance holds */
    else
        assert_true(b.max_density_error <
                    PBF_MAX_ERR); /* PBF ignores it too: its iterations' worst particle */
    sph_stats s;
    sph_world_get_stats(w, &s);
    assert_false(s.substep_cap_hit);
    if (d.solver == SPH_SOLVER_WCSPH)
        assert_true(s.substeps > 100); /* the CFL limit followed c0 */
    else
        /* DFSPH: no speed of sound in its limit, stiffness unused; the
         * column collapses at about 4 m/s, which its CFL limit follows
         * (measured 8 to 10 substeps a frame over frames 12 to 19) */
        assert_true(s.substeps <= 12);
    sph_world_destroy(w);
}

static void test_caller_dt_too_large_and_too_small(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    /* DFSPH covers 0.1 s in 24 of its substeps (1/240 s), PBF in 6 (1/60 s): a cap below that */
    if (d.solver == SPH_SOLVER_DFSPH) d.max_substeps = 16;
    if (d.solver == SPH_SOLVER_PBF) d.max_substeps = 4;
    sph_world *w = tank(&d, 0.3f, 0.4f);
    bounds b = run_checked(w, &d, 10, 0.1f, 0.0f, TANK);
    note("dt = 0.1 s", &b);
    sph_stats s;
    sph_world_get_stats(w, &s);
    assert_true(s.substep_cap_hit && s.dt_dropped > 0.0f); /* dropped time, not unstable steps */
    assert_true(b.max_density_error < 0.2f);
    bounds c = run_checked(w, &d, 50, 1e-7f, 0.0f, TANK);
    note("dt = 1e-7 s", &c);
    sph_world_get_stats(w, &s);
    assert_int_equal(s.substeps, 1);
    sph_world_destroy(w);
}

static void test_coincident_particles(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    sph_world *w = tank(&d, 0.3f, 0.2f);
    float p[2 * 200];
    for (int i = 0; i < 400; i += 2) {
        p[i] = 0.45f;
        p[i + 1] = 0.1f;
    }
    assert_int_equal(sph_world_add_particles(w, 200, p, NULL, NULL), SPH_OK);
    bounds b = run_checked(w, &d, 90, 1.0f / 60.0f, 0.0f, TANK);
    note("200 coincident particles", &b);
    sph_world_destroy(w);
}

/* Copies of a point added one call at a time (issue 26, item 5): no
 * gravity, so nothing but their own pressure could part them, which is
 * zero between particles at one point. They part and spread over a disc
 * (200 at the rest spacing: radius 8 spacings); before, after 30 frames,
 * the spread was 0. */
static void test_coincident_across_calls(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    d.gravity[1] = 0.0f;
    sph_world *w = tank(&d, 0.0f, 0.0f);
    const float p[2] = {0.3f, 0.3f};
    for (int i = 0; i < 200; ++i) assert_int_equal(sph_world_add_particles(w, 1, p, NULL, NULL), SPH_OK);
    bounds b = run_checked(w, &d, 30, 1.0f / 60.0f, 0.0f, TANK);
    note("200 coincident, one call each", &b);
    sph_query q = {0};
    q.positions = x_buf;
    q.capacity = CAP;
    uint32_t n = 0;
    assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
    assert_int_equal(n, 200);
    float spread = 0.0f;
    for (uint32_t i = 0; i < n; ++i)
        spread = fmaxf(spread, hypotf(x_buf[2 * i] - 0.3f, x_buf[2 * i + 1] - 0.3f));
    if (!(spread > 4.0f * d.particle_spacing))
        fail_msg("spread %g m after 30 frames (4 spacings: %g)", (double)spread, 4.0 * d.particle_spacing);
    sph_world_destroy(w);
}

static void test_overlapping_block(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    sph_world *w = tank(&d, 0.3f, 0.3f);
    const float a[3] = {0.01f, 0.01f, 0}, c[3] = {0.3f, 0.3f, 0}; /* half a spacing off the first */
    assert_int_equal(sph_world_add_box(w, a, c, NULL, NULL), SPH_OK);
    bounds b = run_checked(w, &d, 90, 1.0f / 60.0f, 0.0f, TANK);
    note("block overlapping a block", &b);
    sph_world_destroy(w);
}

static void test_spawned_inside_a_wall(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    sph_world *w = tank(&d, 0.0f, 0.0f);
    const float a[3] = {-0.05f, -0.05f, 0}, c[3] = {0.25f, 0.25f, 0}; /* reaches into two walls */
    assert_int_equal(sph_world_add_box(w, a, c, NULL, NULL), SPH_OK);
    /* the walls are 3 layers (0.06 m) thick: nothing may end up beyond them */
    bounds b = run_checked(w, &d, 90, 1.0f / 60.0f, -0.06f, TANK + 0.06f);
    note("fluid spawned inside a wall", &b);
    sph_stats s;
    sph_world_get_stats(w, &s);
    assert_true(s.rejected_in_boundary > 0); /* the overlapping ones were refused and counted */
    assert_true(s.particle_count > 100);
    sph_world_destroy(w);
}

/* A wall one sample thick at x = 0.5: 30 samples (2D) or 30 x 30 (3D) at
 * 0.02 m from -0.3 m in y (and z). */
static void add_one_sample_wall(sph_world *w, int dim)
{
    static float wall[3 * 900];
    uint32_t k = 0;
    for (int iz = 0; iz < (dim == 3 ? 30 : 1); ++iz)
        for (int iy = 0; iy < 30; ++iy, ++k) {
            wall[dim * k] = 0.5f;
            wall[dim * k + 1] = -0.3f + 0.02f * (float)iy;
            if (dim == 3) wall[dim * k + 2] = -0.3f + 0.02f * (float)iz;
        }
    assert_int_equal(sph_world_add_boundary_particles(w, k, wall), SPH_OK);
}

/* Particles of n that crossed that wall between two frames' positions: in
 * front of it (x < 0.5) in before and behind it in now, 5 spacings or more
 * inside its edges both times. */
static uint32_t wall_crossings(int dim, uint32_t n, const float *before, const float *now)
{
    const float lo = -0.3f + 5 * 0.02f, hi = 0.28f - 5 * 0.02f;
    uint32_t through = 0;
    for (uint32_t i = 0; i < n; ++i) {
        const float *p = now + dim * i, *o = before + dim * i;
        const int span = p[1] > lo && p[1] < hi && o[1] > lo && o[1] < hi &&
                         (dim == 2 || (p[2] > lo && p[2] < hi && o[2] > lo && o[2] < hi));
        through += span && o[0] < 0.5f && p[0] > 0.5f;
    }
    return through;
}

static void test_fast_jet_into_thin_wall(void **st)
{
    (void)st;
    for (int dim = 2; dim <= 3; ++dim) {
        sph_world_def d = base_def(dim);
        d.gravity[1] = 0.0f;
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&d, &w), SPH_OK);
        add_one_sample_wall(w, dim);
        const float a[3] = {0.2f, -0.05f, -0.05f}, c[3] = {0.3f, 0.05f, 0.05f}, v[3] = {20.0f, 0, 0};
        uint32_t n = 0;
        assert_int_equal(sph_world_add_box(w, a, c, v, &n), SPH_OK);
        /* a tunnel: in front of the wall one frame (1/120 s) and behind it
         * the next, 5 spacings or more inside the wall's edges both times;
         * the sheet the jet spreads into runs around the edges and curls in
         * behind the wall (with PBF's frame-size substeps, 2 of 125 ended
         * up behind it near an edge), which is flow, and going around in a
         * frame would take 10 spacings (24 m/s, over the jet's speed) */
        static float before[3 * CAP];
        sph_query q = {0};
        q.positions = x_buf;
        q.capacity = CAP;
        uint32_t got = 0, through = 0;
        assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
        assert_int_equal(got, n);
        bounds b;
        memset(&b, 0, sizeof b);
        for (int f = 0; f < 20; ++f) {
            memcpy(before, x_buf, sizeof(float) * (size_t)dim * got);
            const bounds fb = run_checked(w, &d, 1, 1.0f / 120.0f, -1e3f, 1e3f);
            b.max_density_error = fmaxf(b.max_density_error, fb.max_density_error);
            b.max_speed = fmaxf(b.max_speed, fb.max_speed);
            uint32_t now = 0;
            assert_int_equal(sph_world_query(w, &q, &now), SPH_OK);
            assert_int_equal(now, got); /* none removed: the same index is the same particle */
            through += wall_crossings(dim, got, before, x_buf);
        }
        note(dim == 2 ? "20 m/s jet, one-sample wall 2D" : "20 m/s jet, one-sample wall 3D", &b);
        if (through) fail_msg("%dD: %u of %u particles tunnelled through the wall", dim, through, got);
        sph_world_destroy(w);
    }
}

/* Issue 26, item 5 (tunnelling in 3D): a 3D jet aimed between the samples
 * of the one-sample wall above (half a spacing off them in y and z: the
 * middle of a face between 2 x 2 samples, 0.71 spacing from each, where
 * the wall collision reaches only 0.25 spacings either side of the face),
 * at 40 and 100 m/s with the speed guard raised to 150 m/s. A crossing is
 * as above. WCSPH and DFSPH take substeps of about 1e-4 s whatever the
 * frame, so their frames are 1/1200 s (6 spacings at 150 m/s: going around
 * the wall's edge into the span takes 10); PBF's substeps follow the frame,
 * so its frames are the 1/120 s above. Measured before the collision's
 * wall stop (src/sph_passes_scalar.c, wall_stop): WCSPH 26 of 375 through
 * at 40 m/s (25 with 1/120 s frames); 0 after, on every backend. WCSPH at
 * 100 m/s is left out: its substep moves 0.3 spacings there, past the
 * middle of the collision's reach, and 192 of 375 still go through
 * (docs/notes.md); the guard's default, the speed of sound, keeps its
 * substeps under 0.2 spacings. */
static uint32_t jet_between_samples(float speed, uint32_t *out_n)
{
    sph_world_def d = base_def(3);
    d.gravity[1] = 0.0f;
    d.max_speed = 150.0f;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    add_one_sample_wall(w, 3);
    /* 15 x 5 x 5, at y and z = -0.03 ... 0.05: between the samples */
    const float a[3] = {0.0f, -0.04f, -0.04f}, c[3] = {0.3f, 0.06f, 0.06f}, v[3] = {speed, 0, 0};
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, a, c, v, &n), SPH_OK);
    static float before[3 * CAP];
    sph_query q = {0};
    q.positions = x_buf;
    q.capacity = CAP;
    uint32_t got = 0, through = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    assert_int_equal(got, n);
    const int pbf = d.solver == SPH_SOLVER_PBF;
    const int frames = pbf ? 6 : 60;
    const float dt = pbf ? 1.0f / 120.0f : 1.0f / 1200.0f;
    for (int f = 0; f < frames; ++f) {
        memcpy(before, x_buf, sizeof(float) * 3 * got);
        (void)run_checked(w, &d, 1, dt, -1e3f, 1e3f);
        uint32_t now = 0;
        assert_int_equal(sph_world_query(w, &q, &now), SPH_OK);
        assert_int_equal(now, got); /* none removed: the same index is the same particle */
        through += wall_crossings(3, got, before, x_buf);
    }
    sph_world_destroy(w);
    *out_n = got;
    return through;
}

static void test_fast_jet_between_samples_3d(void **st)
{
    (void)st;
    const float speeds[2] = {40.0f, 100.0f};
    for (int s = 0; s < 2; ++s) {
        if (test_solver() == SPH_SOLVER_WCSPH && speeds[s] > 50.0f) {
            printf("  %3.0f m/s jet between samples: not run under WCSPH (known to tunnel: 0.3 spacings a "
                   "substep)\n",
                   (double)speeds[s]);
            continue;
        }
        uint32_t n = 0;
        const uint32_t through = jet_between_samples(speeds[s], &n);
        printf("  %3.0f m/s jet between samples, one-sample wall 3D: %u of %u through\n", (double)speeds[s],
               (unsigned)through, (unsigned)n);
        if (through)
            fail_msg("%.0f m/s: %u of %u particles tunnelled through the wall", (double)speeds[s], through,
                     n);
    }
}

/* Issue 26, item 5: a 9 x 9 x 9 block at 100 m/s in a closed box, no
 * gravity, the box's inner side 0.4 m and the block half a spacing off its
 * samples (between them). Two boxes: sph_world_add_boundary_box at the
 * thinnest it makes (a thickness of one spacing gives ceil(h / dx) = 3
 * layers), and one layer of samples (sph_world_add_boundary_particles);
 * with the default speed guard (the speed of sound, 31.6 m/s) and with it
 * at 150 m/s. A particle is out when a coordinate passes the plane of the
 * box's inner layer, in any frame of 1/3 s (the tunnelling measured
 * happened in the first frame, at the impact). Measured before the
 * collision's wall stop: WCSPH, one-sample box, default guard, 12 of 729
 * out; 0 after, on every backend. Left out, as they still tunnel
 * (docs/notes.md): WCSPH with the guard at 150 m/s (0.3 spacings a
 * substep: 423 of 729 out of the 3-layer box's inner layer, 12 of them
 * past all three, 426 out of the one-sample box) and DFSPH in the
 * one-sample box at the default guard (1 of 729 through the middle of a
 * face at the impact: its substep moves 0.4 spacings, against the
 * collision's reach of 0.25 either side of the face there). */
static uint32_t block_in_box(int one_layer, float guard, uint32_t *out_n)
{
    const float L = 0.4f;
    sph_world_def d = base_def(3);
    d.gravity[1] = 0.0f;
    d.max_speed = guard;
    const float dx = d.particle_spacing;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    if (one_layer) {
        static float wall[3 * 4000];
        const int m = 22; /* samples at -dx/2 + i dx: -0.01 ... 0.41 */
        uint32_t k = 0;
        for (int iz = 0; iz < m; ++iz)
            for (int iy = 0; iy < m; ++iy)
                for (int ix = 0; ix < m; ++ix)
                    if (ix == 0 || iy == 0 || iz == 0 || ix == m - 1 || iy == m - 1 || iz == m - 1) {
                        wall[3 * k] = dx * ((float)ix - 0.5f);
                        wall[3 * k + 1] = dx * ((float)iy - 0.5f);
                        wall[3 * k + 2] = dx * ((float)iz - 0.5f);
                        ++k;
                    }
        assert_int_equal(k, 22 * 22 * 22 - 20 * 20 * 20);
        assert_int_equal(sph_world_add_boundary_particles(w, k, wall), SPH_OK);
    } else {
        const float a[3] = {0, 0, 0}, b[3] = {L, L, L};
        assert_int_equal(sph_world_add_boundary_box(w, a, b, dx, SPH_BOX_CLOSED, NULL), SPH_OK);
    }
    const float a[3] = {0.11f, 0.11f, 0.11f}, c[3] = {0.29f, 0.29f, 0.29f}, v[3] = {100.0f, 0, 0};
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, a, c, v, &n), SPH_OK);
    assert_int_equal(n, 729);
    static unsigned char out[CAP];
    memset(out, 0, sizeof out);
    uint32_t escaped = 0;
    for (int f = 0; f < 20; ++f) {
        (void)run_checked(w, &d, 1, 1.0f / 60.0f, -1e3f, 1e3f);
        sph_query q = {0};
        q.positions = x_buf;
        q.capacity = CAP;
        uint32_t now = 0;
        assert_int_equal(sph_world_query(w, &q, &now), SPH_OK);
        assert_int_equal(now, n);
        for (uint32_t i = 0; i < n; ++i)
            for (int k = 0; k < 3; ++k) {
                const float p = x_buf[3 * i + k];
                if (!out[i] && (p < -0.5f * dx || p > L + 0.5f * dx)) {
                    out[i] = 1;
                    ++escaped;
                }
            }
    }
    sph_world_destroy(w);
    *out_n = n;
    return escaped;
}

static void test_fast_block_in_closed_box_3d(void **st)
{
    (void)st;
    const sph_solver solver = test_solver();
    for (int one = 0; one <= 1; ++one)
        for (int g = 0; g < 2; ++g) {
            const float guard = g ? 150.0f : 0.0f;
            const char *box = one ? "one-sample box" : "3-layer box (thinnest)";
            if ((solver == SPH_SOLVER_WCSPH && g) || (solver == SPH_SOLVER_DFSPH && one && !g)) {
                printf("  9x9x9 block at 100 m/s, %s, guard %s: not run (known to tunnel, docs/notes.md)\n",
                       box, g ? "150 m/s" : "default");
                continue;
            }
            uint32_t n = 0;
            const uint32_t escaped = block_in_box(one, guard, &n);
            printf("  9x9x9 block at 100 m/s, %s, guard %s: %u of %u out\n", box, g ? "150 m/s" : "default",
                   (unsigned)escaped, (unsigned)n);
            if (escaped)
                fail_msg("%s, guard %s: %u of %u particles out", box, g ? "150" : "default", escaped, n);
        }
}

static void test_crowded_cell_and_hash_collisions(void **st)
{
    (void)st;
    sph_world_def d = base_def(3);
    sph_world *w = tank(&d, 0.0f, 0.0f);
    float p[3 * 600];
    uint32_t seed = 7u;
    for (int i = 0; i < 3 * 300; ++i) { /* 300 particles inside one cell (h = 0.042 m) */
        seed = seed * 1664525u + 1013904223u;
        p[i] = 0.3f + 0.04f * (float)(seed >> 8) / 16777216.0f;
    }
    assert_int_equal(sph_world_add_particles(w, 300, p, NULL, NULL), SPH_OK);
    bounds b = run_checked(w, &d, 40, 1.0f / 60.0f, 0.0f, TANK);
    note("300 particles in one cell (3D)", &b);
    sph_world_destroy(w);

    /* a cloud in far cells that all share one bucket of the world's table
     * (CAP 4000 -> 8192 buckets), weightless so it stays where it was put */
    sph_world_def g = base_def(2);
    g.gravity[1] = 0.0f;
    assert_int_equal(sph_world_create(&g, &w), SPH_OK);
    const float h = sph_world_smoothing_radius(w);
    const sph_u32 mask = 8191u, target = sph_cell_hash(10, 10, 0, mask, 2);
    uint32_t n = 0;
    for (sph_i32 cy = -300; cy <= 300 && n < 600; ++cy)
        for (sph_i32 cx = -300; cx <= 300 && n < 600; ++cx)
            if (sph_cell_hash(cx, cy, 0, mask, 2) == target)
                for (int k = 0; k < 4; ++k, ++n) { /* four particles a cell, at rest spacing */
                    p[2 * n] = ((float)cx + 0.25f + 0.5f * (float)(k & 1)) * h;
                    p[2 * n + 1] = ((float)cy + 0.25f + 0.5f * (float)(k >> 1)) * h;
                }
    assert_true(n >= 40);
    assert_int_equal(sph_world_add_particles(w, n, p, NULL, NULL), SPH_OK);
    bounds c = run_checked(w, &g, 20, 1.0f / 60.0f, -400.0f * h, 400.0f * h);
    note("cloud colliding in the hash table", &c);
    assert_true(c.max_speed < 1.0f); /* clusters far apart: no spurious neighbours pushing */
    sph_world_destroy(w);
}

/* Issue 26, item 4: particles piled into one place. Before, every
 * neighbour loop took the whole pile: 20k at a point cost 12 s a substep,
 * the first 1/60 s frame did not end within 60 s. These piles are 2000
 * (2D) and 1000 (3D) particles, a few seconds in all. */

/* A world of dim with the closed tank [0, side]^dim. */
static sph_world *pile_tank(const sph_world_def *d, float side)
{
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(d, &w), SPH_OK);
    const float a[3] = {0, 0, 0}, b[3] = {side, side, side};
    assert_int_equal(sph_world_add_boundary_box(w, a, b, 0.02f, SPH_BOX_CLOSED, NULL), SPH_OK);
    return w;
}

/* Copies of a point added in one call are laid out around it at the rest
 * spacing (sph_world_add_particles): a disc (ball) of water at rest
 * density, with the neighbours of the rest lattice, not n - 1. */
static void test_spawned_at_one_point(void **st)
{
    (void)st;
    for (int dim = 2; dim <= 3; ++dim) {
        const uint32_t n = dim == 2 ? 2000 : 1000;
        const float side = dim == 2 ? 1.2f : TANK; /* the disc's radius: 0.5 m (2D), 0.12 m (3D) */
        sph_world_def d = base_def(dim);
        sph_world *w = pile_tank(&d, side);
        for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) x_buf[i] = 0.5f * side;
        assert_int_equal(sph_world_add_particles(w, n, x_buf, NULL, NULL), SPH_OK);
        assert_int_equal(sph_world_particle_count(w), n); /* none laid into a wall */
        /* a first frame, not a tiny step: DFSPH's and PBF's first
         * corrections over a dt of 1e-5 s are speeds of 10 m/s */
        bounds r = run_checked(w, &d, 1, 1.0f / 60.0f, 0.0f, side);
        sph_stats s;
        sph_world_get_stats(w, &s);
        /* the rest lattice has 12 (2D) or 32 (3D) */
        if (s.mean_neighbors > (dim == 2 ? 20.0f : 50.0f) || s.max_density_error > 0.5f)
            fail_msg("%dD, %u at a point: %.0f neighbours, max density error %.2f", dim, n,
                     (double)s.mean_neighbors, (double)s.max_density_error);
        const bounds r2 = run_checked(w, &d, 5, 1.0f / 60.0f, 0.0f, side);
        r.max_density_error = fmaxf(r.max_density_error, r2.max_density_error);
        r.max_speed = fmaxf(r.max_speed, r2.max_speed);
        r.max_ke = fmaxf(r.max_ke, r2.max_ke);
        note(dim == 2 ? "2000 at a point, 2D" : "1000 at a point, 3D", &r);
        sph_world_get_stats(w, &s);
        assert_true(r.max_density_error < 0.5f && r.max_speed < 3.0f); /* no burst: falling, 0.1 s */
        assert_true(s.neighbor_cap_hits == 0);
        sph_world_destroy(w);
    }
}

/* Distinct particles at random in one cell of the grid keep their places
 * and meet the neighbour cap (sph_stats.neighbor_cap_hits): 8 x 5 (2D) or
 * 8 x 10 (3D) neighbours of the pile's cell at most, whatever it holds;
 * the pile then bursts, within the invariants. */
static void test_pile_in_one_cell(void **st)
{
    (void)st;
    for (int dim = 2; dim <= 3; ++dim) {
        /* half the point case's: its burst is dearer (DFSPH's solves at their cap) */
        const uint32_t n = dim == 2 ? 1000 : 500;
        const float side = dim == 2 ? 1.2f : TANK;
        sph_world_def d = base_def(dim);
        sph_world *w = pile_tank(&d, side);
        /* cells are h wide from the origin */
        const float h = sph_world_smoothing_radius(w), corner = (floorf(0.5f * side / h) + 0.01f) * h;
        uint32_t seed = 11u;
        for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) {
            seed = seed * 1664525u + 1013904223u;
            x_buf[i] = corner + 0.98f * h * (float)(seed >> 8) / 16777216.0f;
        }
        assert_int_equal(sph_world_add_particles(w, n, x_buf, NULL, NULL), SPH_OK);
        assert_int_equal(sph_world_step(w, 1e-5f), SPH_OK);
        sph_stats s;
        sph_world_get_stats(w, &s);
        if (!(s.mean_neighbors <= (dim == 2 ? 40.0f : 80.0f)))
            fail_msg("%dD, %u in one cell: %.0f neighbours", dim, n, (double)s.mean_neighbors);
        assert_int_equal(s.neighbor_cap_hits, n);
        bounds r = run_checked(w, &d, 2, 1.0f / 60.0f, 0.0f, side);
        note(dim == 2 ? "1000 in one cell, 2D" : "500 in one cell, 3D", &r);
        sph_world_destroy(w);
    }
}

/* A deep tank under DFSPH at its defaults (issue 26, item 7): 50 layers
 * of water (0.5 m at dx 0.01) start at rest in a tank as wide as the
 * water. Its first substeps' density solves, at the 1/240 s limit and
 * from no pressure, stopped at the iteration cap; the compression they
 * left set the column ringing (measured on this tank before the substep
 * followed the solves: on SIMD its worst particle 50 % compressed, 5.9
 * m/s, 1.1 m/s at 2 s; on scalar and SIMD a particle a spacing through
 * the left wall in frame 9, which failed the invariants). The
 * substep now halves and retries on a capped solve and follows the
 * iteration count (sph_timestep.c, sph_dfsph_adapt_dt), so the tank
 * settles: within the invariants, little compression, slow at 2 s. Run
 * only with SPH_TEST_SOLVER=dfsph (make test runs it on every backend). */
#define DEEP_W 0.2f
#define DEEP_H 0.5f
static void test_deep_tank_dfsph(void **st)
{
    (void)st;
    if (test_solver() != SPH_SOLVER_DFSPH) skip();
    sph_world_def d = base_def(2);
    d.particle_spacing = 0.01f;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    const float a[3] = {0, 0, 0}, b[3] = {DEEP_W, TANK + 0.1f, 0}, c[3] = {DEEP_W, DEEP_H, 0};
    assert_int_equal(sph_world_add_boundary_box(w, a, b, 0.03f, SPH_BOX_CLOSED, NULL), SPH_OK);
    assert_int_equal(sph_world_add_box(w, a, c, NULL, NULL), SPH_OK);
    const uint32_t n = sph_world_particle_count(w);
    assert_true(n >= 950 && n <= CAP); /* 20 x 50 */
    bounds first = run_checked(w, &d, 10, 1.0f / 60.0f, 0.0f, TANK + 0.1f), all = first;
    for (int chunk = 0; chunk < 11; ++chunk) { /* to 2 s, the walls' x checked every 10 frames */
        const bounds r = run_checked(w, &d, 10, 1.0f / 60.0f, 0.0f, TANK + 0.1f);
        all.max_density_error = fmaxf(all.max_density_error, r.max_density_error);
        all.max_speed = fmaxf(all.max_speed, r.max_speed);
        all.lost = r.lost;
        for (uint32_t i = 0; i < n; ++i)
            if (x_buf[2 * i] > DEEP_W + 0.5f * d.particle_spacing)
                fail_msg("x %g past the wall", x_buf[2 * i]);
    }
    sph_stats s;
    assert_int_equal(sph_world_get_stats(w, &s), SPH_OK);
    if (getenv("SPH_TEST_VERBOSE"))
        printf("  deep tank: first 10 frames max rho err %.3f max speed %.2f; to 2 s %.3f, %.2f; at 2 s %.3f "
               "m/s, "
               "%u substeps x %.1f iterations, dt scale %.3f, %llu cuts, %u retries\n",
               (double)first.max_density_error, (double)first.max_speed, (double)all.max_density_error,
               (double)all.max_speed, (double)s.max_speed, (unsigned)s.substeps,
               (double)s.density_iterations / (double)(s.substeps ? s.substeps : 1),
               (double)s.solver_dt_scale, (unsigned long long)s.solver_dt_cuts,
               (unsigned)s.solver_dt_retries);
    note("deep tank, DFSPH", &all);
    assert_int_equal(all.lost, 0);
    assert_true(all.max_density_error < 0.05f); /* the worst particle of any frame */
    assert_true(all.max_speed < 1.5f);          /* water let go at rest: no burst */
    assert_true(s.max_speed < 0.5f);            /* settling at 2 s */
    /* the adaptation is what did it, and says so */
    assert_true(s.solver_dt_cuts > 0);
    assert_true(s.solver_dt_scale > 0.0f && s.solver_dt_scale < 1.0f);
    sph_world_destroy(w);
}

/* The halve-and-retry path of DFSPH (src/sph_step.c): the deep tank's
 * first frames stop a density solve at a small iteration cap, so the step
 * is rolled back and run again with half the substep. The retried step
 * still covers the whole frame (no time dropped), loses nothing, and is
 * deterministic: a twin world stepped alike ends bitwise the same. */
static void test_dfsph_retry_path(void **st)
{
    (void)st;
    if (test_solver() != SPH_SOLVER_DFSPH) skip();
    sph_world_def d = base_def(2);
    d.particle_spacing = 0.01f;
    d.solver_max_iterations = 20; /* the deep tank's first solves take more */
    sph_world *w[2] = {NULL, NULL};
    for (int k = 0; k < 2; ++k) {
        assert_int_equal(sph_world_create(&d, &w[k]), SPH_OK);
        const float a[3] = {0, 0, 0}, b[3] = {DEEP_W, TANK + 0.1f, 0}, c[3] = {DEEP_W, DEEP_H, 0};
        assert_int_equal(sph_world_add_boundary_box(w[k], a, b, 0.03f, SPH_BOX_CLOSED, NULL), SPH_OK);
        assert_int_equal(sph_world_add_box(w[k], a, c, NULL, NULL), SPH_OK);
    }
    const uint32_t n = sph_world_particle_count(w[0]);
    uint32_t retried = 0, frames_retried = 0;
    for (int f = 0; f < 10; ++f) {
        for (int k = 0; k < 2; ++k) assert_int_equal(sph_world_step(w[k], 1.0f / 60.0f), SPH_OK);
        sph_stats s;
        assert_int_equal(sph_world_get_stats(w[0], &s), SPH_OK);
        retried += s.solver_dt_retries;
        frames_retried += s.solver_dt_retries > 0;
        assert_true(s.solver_dt_retries <= 4);
        assert_true(s.dt_dropped == 0.0f); /* the retried frame still covers 1/60 s */
        assert_int_equal(s.particle_count, n);
    }
    sph_stats s;
    assert_int_equal(sph_world_get_stats(w[0], &s), SPH_OK);
    printf("  DFSPH retry path: %u retries in %u of 10 frames, dt scale %.3f, simulated %.6f s\n",
           (unsigned)retried, (unsigned)frames_retried, (double)s.solver_dt_scale, s.simulated_time);
    assert_true(retried > 0); /* the path did run */
    assert_true(fabs(s.simulated_time - 10.0 / 60.0) < 1e-6);
    static float xa[2 * CAP], xb[2 * CAP];
    sph_query q = {0};
    q.capacity = CAP;
    uint32_t got = 0;
    q.positions = xa;
    assert_int_equal(sph_world_query(w[0], &q, &got), SPH_OK);
    q.positions = xb;
    assert_int_equal(sph_world_query(w[1], &q, &got), SPH_OK);
    assert_memory_equal(xa, xb, sizeof(float) * 2 * got);
    for (int k = 0; k < 2; ++k) sph_world_destroy(w[k]);
}

static void test_flung_outside_domain(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    for (int i = 0; i < 3; ++i) {
        d.domain_min[i] = -2.0f;
        d.domain_max[i] = 2.0f;
    }
    d.max_speed = 200.0f;
    sph_world *w = tank(&d, 0.3f, 0.3f);
    float p[2 * 50], v[2 * 50];
    for (int i = 0; i < 50; ++i) { /* above the open air of the tank, flung upward and out */
        p[2 * i] = 0.1f + 0.01f * (float)i;
        p[2 * i + 1] = 1.0f;
        v[2 * i] = 0.0f;
        v[2 * i + 1] = 150.0f;
    }
    uint32_t n0 = sph_world_particle_count(w);
    assert_int_equal(sph_world_add_particles(w, 50, p, v, NULL), SPH_OK);
    bounds b = run_checked(w, &d, 10, 1.0f / 60.0f, -2.0f, 2.0f);
    note("50 flung out of the domain", &b);
    if (d.solver == SPH_SOLVER_PBF) {
        /* the row is at half a spacing, 2 rho0: PBF's first solve spreads it
         * sideways and down as well (measured: 1 of 50 lands on the lid) */
        assert_true(b.lost >= 45 && b.lost <= 50);
        assert_int_equal(sph_world_particle_count(w), n0 + 50 - b.lost);
    } else {
        assert_int_equal(b.lost, 50);
        assert_int_equal(sph_world_particle_count(w), n0);
    }
    sph_world_destroy(w);
}

static void test_effects_toggled_and_churn_at_capacity(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    d.particle_capacity = 600;
    sph_world *w = tank(&d, 0.3f, 0.3f); /* 225 particles */
    const uint32_t start = sph_world_particle_count(w);
    float p[2 * 600];
    for (int i = 0; i < 600; ++i) {
        p[2 * i] = 0.35f + 0.02f * (float)(i % 10);
        p[2 * i + 1] = 0.05f + 0.02f * (float)(i / 10 % 25);
    }
    sph_particle_id first = 0;
    uint32_t room = 600 - start;
    assert_int_equal(sph_world_add_particles(w, room, p, NULL, &first), SPH_OK); /* full */
    assert_int_equal(sph_world_add_particles(w, 1, p, NULL, NULL), SPH_ERR_CAPACITY_EXCEEDED);
    for (int f = 0; f < 60; ++f) {
        assert_int_equal(sph_world_set_effects(w, (f % 2) ? SPH_EFFECT_NONE : SPH_EFFECT_VISCOSITY), SPH_OK);
        sph_stats s;
        sph_world_get_stats(w, &s);
        /* remove five of the newest batch and add five back at the top */
        sph_particle_id ids[5];
        sph_query q = {0};
        q.ids = (sph_particle_id *)v_buf;
        q.capacity = CAP;
        uint32_t n = 0;
        assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
        assert_int_equal(n, 600);
        for (int k = 0; k < 5; ++k) ids[k] = q.ids[n - 1 - (uint32_t)k];
        assert_int_equal(sph_world_remove_particles(w, 5, ids), SPH_OK);
        float top[10];
        for (int k = 0; k < 5; ++k) {
            top[2 * k] = 0.1f + 0.05f * (float)k;
            top[2 * k + 1] = 0.55f;
        }
        assert_int_equal(sph_world_add_particles(w, 5, top, NULL, NULL), SPH_OK);
        bounds b = run_checked(w, &d, 1, 1.0f / 60.0f, 0.0f, TANK);
        (void)b;
        sph_world_get_stats(w, &s);
        assert_int_equal(s.pass_enabled[SPH_PASS_VISCOSITY], (f % 2) ? 0 : 1);
    }
    assert_int_equal(sph_world_set_effects(w, 0x80000000u), SPH_ERR_INVALID_PARAMETER);
    sph_world_destroy(w);
}

/* Strong cohesion (50x) and adhesion (100x) in a tank with a splash: stable,
 * nothing leaves the tank, speeds stay under the guard. */
static void test_strong_surface_tension_and_adhesion(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    d.effects = SPH_EFFECT_ALL;
    d.surface_tension = 50.0f;
    d.adhesion = 100.0f;
    sph_world *w = tank(&d, 0.3f, 0.4f);
    bounds b = run_checked(w, &d, 60, 1.0f / 60.0f, 0.0f, TANK);
    note("gamma x50, beta x100", &b);
    assert_true(b.max_speed < 0.5f * sqrtf(d.stiffness)); /* well under the guard */
    sph_world_destroy(w);
}

/* Parameters at their documented limits: stable, or refused at create. */
static void test_extreme_parameters(void **st)
{
    (void)st;
    struct {
        const char *name;
        float viscosity, gravity, spacing, ratio;
    } cases[] = {
        {"viscosity 1e4 Pa s", 1e4f, -9.81f, 0.02f, 0.0f},
        {"gravity 1000 m/s^2", 1.0f, -1000.0f, 0.02f, 0.0f},
        {"support 1.5 spacings", 1.0f, -9.81f, 0.02f, 1.5f},
        {"support 5 spacings", 1.0f, -9.81f, 0.02f, 5.0f},
        {"spacing 1 mm", 1.0f, -9.81f, 0.001f, 0.0f},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; ++i) {
        sph_world_def d = base_def(2);
        d.viscosity = cases[i].viscosity;
        d.gravity[1] = cases[i].gravity;
        d.particle_spacing = cases[i].spacing;
        if (cases[i].ratio > 0) d.smoothing_radius = cases[i].ratio * cases[i].spacing;
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&d, &w), SPH_OK);
        const float s = cases[i].spacing / 0.02f; /* scale the scene with the spacing */
        const float a[3] = {0, 0, 0}, b[3] = {TANK * s, TANK * s, 0}, c[3] = {0.3f * s, 0.4f * s, 0};
        assert_int_equal(sph_world_add_boundary_box(w, a, b, 0.02f * s, SPH_BOX_CLOSED, NULL), SPH_OK);
        assert_int_equal(sph_world_add_box(w, a, c, NULL, NULL), SPH_OK);
        bounds r = run_checked(w, &d, 20, 1.0f / 60.0f, 0.0f, TANK * s);
        note(cases[i].name, &r);
        sph_world_destroy(w);
    }
    /* beyond the limits: refused at create */
    sph_world_def d = base_def(2);
    d.smoothing_radius = 6.0f * d.particle_spacing;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_ERR_INVALID_PARAMETER);
    d = base_def(2);
    d.viscosity = -1.0f;
    assert_int_equal(sph_world_create(&d, &w), SPH_ERR_INVALID_PARAMETER);
    d = base_def(2);
    d.gravity[1] = INFINITY;
    assert_int_equal(sph_world_create(&d, &w), SPH_ERR_NONFINITE_INPUT);
    assert_null(w);
}

/* Adds a body; every backend takes bodies (OpenCL too, as the stability
 * suite runs with SPH_TEST_BACKEND=opencl in make test), except OpenCL
 * under PBF, whose body coupling is not ported (sph_world_add_body refuses
 * it; bodies_refused skips those cases, saying so). */
static void add_body(sph_world *w, const sph_body_def *bd, sph_body_id *id)
{
    assert_int_equal(sph_world_add_body(w, bd, id), SPH_OK);
}

/* The host's part for a body of the 2D tank (the library moves it within
 * the step): keeps its pose, checked finite, and stops it 5 cm from the
 * tank's walls. */
static void host_keeps_in_tank(sph_world *w, sph_body_id id)
{
    float p[3], r[4];
    assert_int_equal(sph_body_get_transform(w, id, p, r), SPH_OK);
    assert_true(isfinite(p[0]) && isfinite(p[1]) && isfinite(r[0]));
    int hit = 0;
    for (int c = 0; c < 2; ++c) {
        if (p[c] < 0.05f) p[c] = 0.05f, hit = 1;
        if (p[c] > TANK - 0.05f) p[c] = TANK - 0.05f, hit = 1;
    }
    if (hit) {
        const float zero[3] = {0, 0, 0};
        assert_int_equal(sph_body_set_transform(w, id, p, NULL), SPH_OK);
        assert_int_equal(sph_body_set_velocity(w, id, zero, zero), SPH_OK);
    }
}

static int bodies_refused(const sph_world_def *d)
{
    if (d->backend != SPH_BACKEND_OPENCL || d->solver != SPH_SOLVER_PBF) return 0;
    print_message("SKIP: OpenCL refuses rigid bodies under SPH_SOLVER_PBF (src/sph_opencl_pbf.c)\n");
    return 1;
}

/* Issue 26, item 6: a full world whose bodies and effects change every
 * frame. An outside tester found particles two sample layers into a wall
 * after 325 (scalar) and 475 (SIMD) such frames, with adhesion and XSPH
 * in the mix. Here: 600 particles at capacity; each frame the effects take
 * the next of the 16 sets of viscosity, surface tension, adhesion and
 * XSPH (8 on OpenCL, which has no XSPH), a box body is added near the top (kinematic or with a mass, in
 * turn) while fewer than 4 exist, the oldest removed every third frame,
 * and 5 particles swapped; run_checked's bounds say no particle is half a
 * spacing into a wall. CHURN_FRAMES frames (a third on OpenCL;
 * SPH_TEST_CHURN_FRAMES sets another count). Before bodies kept off the
 * static walls within a step (wall_contact, src/sph_body.c), WCSPH on SIMD
 * put a particle two sample layers into the floor between frames 40 and
 * 60: a floating box pressed onto the floor squeezed it through. */
#define CHURN_FRAMES 60
static void test_bodies_and_effects_churn_at_capacity(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    if (bodies_refused(&d)) {
        skip();
        return;
    }
    d.particle_capacity = 600;
    d.body_capacity = 4;
    d.body_sample_capacity = 4096;
    /* XSPH has no OpenCL kernel (sph_world_create says so): left out there */
    const uint32_t xsph = d.backend == SPH_BACKEND_OPENCL ? 0u : (uint32_t)SPH_EFFECT_XSPH;
    d.effects = SPH_EFFECT_ALL | xsph;
    sph_world *w = tank(&d, 0.3f, 0.3f);
    const uint32_t start = sph_world_particle_count(w);
    float p[2 * 600];
    for (int i = 0; i < 600; ++i) {
        p[2 * i] = 0.35f + 0.02f * (float)(i % 10);
        p[2 * i + 1] = 0.05f + 0.02f * (float)(i / 10 % 25);
    }
    assert_int_equal(sph_world_add_particles(w, 600 - start, p, NULL, NULL), SPH_OK); /* full */
    const char *env = getenv("SPH_TEST_CHURN_FRAMES");
    /* a third of it on OpenCL, whose small passes cost most there (PoCL) */
    const int frames = env && atoi(env) > 0              ? atoi(env)
                       : d.backend == SPH_BACKEND_OPENCL ? CHURN_FRAMES / 3
                                                         : CHURN_FRAMES;
    sph_body_id live[4];
    int nlive = 0, added = 0;
    bounds all;
    memset(&all, 0, sizeof all);
    for (int f = 0; f < frames; ++f) {
        const uint32_t fx = ((f & 1) ? SPH_EFFECT_VISCOSITY : 0u) |
                            ((f & 2) ? SPH_EFFECT_SURFACE_TENSION : 0u) |
                            ((f & 4) ? SPH_EFFECT_ADHESION : 0u) | ((f & 8) ? xsph : 0u);
        assert_int_equal(sph_world_set_effects(w, fx), SPH_OK);
        if (f % 3 == 2 && nlive > 0) { /* the oldest goes */
            assert_int_equal(sph_world_remove_body(w, live[0]), SPH_OK);
            memmove(live, live + 1, sizeof live[0] * (size_t)(nlive - 1));
            --nlive;
        }
        if (nlive < 4) {
            sph_body_def bd = sph_body_def_default();
            bd.half_extents[0] = 0.04f;
            bd.half_extents[1] = 0.03f;
            bd.position[0] = 0.1f + 0.13f * (float)(added % 4);
            bd.position[1] = 0.5f;
            bd.mass = (added & 1) ? 0.5f * d.rest_density * 0.08f * 0.06f : 0.0f; /* kinematic or floating */
            add_body(w, &bd, &live[nlive++]);
            ++added;
        }
        sph_particle_id ids[5];
        sph_query q = {0};
        q.ids = (sph_particle_id *)v_buf;
        q.capacity = CAP;
        uint32_t n = 0;
        assert_int_equal(sph_world_query(w, &q, &n), SPH_OK);
        for (int k = 0; k < 5; ++k) ids[k] = q.ids[n - 1 - (uint32_t)k];
        assert_int_equal(sph_world_remove_particles(w, 5, ids), SPH_OK);
        float top[10];
        for (int k = 0; k < 5; ++k) {
            top[2 * k] = 0.1f + 0.1f * (float)k;
            top[2 * k + 1] = 0.58f;
        }
        assert_int_equal(sph_world_add_particles(w, 5, top, NULL, NULL), SPH_OK);
        for (int k = 0; k < nlive; ++k) host_keeps_in_tank(w, live[k]);
        const bounds b = run_checked(w, &d, 1, 1.0f / 60.0f, 0.0f, TANK);
        all.max_density_error = fmaxf(all.max_density_error, b.max_density_error);
        all.max_speed = fmaxf(all.max_speed, b.max_speed);
        all.lost = b.lost;
    }
    note("bodies and effects churn", &all);
    printf("  churn: %d frames, %d bodies added, %u particles left the domain\n", frames, added,
           (unsigned)all.lost);
    sph_world_destroy(w);
}

/* 4b. A body placed onto fluid that is already there (the host forgot to
 * clear it): the overlapped particles are shot out but stay in the tank,
 * nothing turns NaN, the speed guard holds. */
static void test_body_spawned_in_fluid(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    if (bodies_refused(&d)) {
        skip();
        return;
    }
    sph_world *w = tank(&d, TANK, 0.4f);
    sph_body_def bd = sph_body_def_default();
    bd.half_extents[0] = bd.half_extents[1] = 0.08f;
    bd.position[0] = 0.3f;
    bd.position[1] = 0.2f;
    sph_body_id id = 0;
    add_body(w, &bd, &id);
    bounds b = run_checked(w, &d, 30, 1.0f / 60.0f, 0.0f, TANK);
    note("body spawned in fluid", &b);
    float f[3];
    assert_int_equal(sph_body_get_force(w, id, f, NULL), SPH_OK);
    assert_true(isfinite(f[0]) && isfinite(f[1]));
    sph_world_destroy(w);
}

/* 8. Very light and very heavy bodies (0.05 and 20 times the fluid's
 * density) moved by the fluid within the step: both stay finite and in the
 * tank, and the fluid stays within the invariants. */
static void test_very_light_and_very_heavy_bodies(void **st)
{
    (void)st;
    sph_world_def d = base_def(2);
    if (bodies_refused(&d)) {
        skip();
        return;
    }
    sph_world *w = tank(&d, TANK, 0.3f);
    const float ratios[2] = {0.05f, 20.0f}, xs[2] = {0.15f, 0.45f};
    sph_body_id ids[2] = {0, 0};
    for (int k = 0; k < 2; ++k) {
        sph_body_def bd = sph_body_def_default();
        bd.shape = SPH_SHAPE_CIRCLE;
        bd.radius = 0.05f;
        bd.position[0] = xs[k];
        bd.position[1] = 0.45f; /* above the water: dropped in */
        bd.mass = ratios[k] * d.rest_density * 3.14159265f * bd.radius * bd.radius;
        bd.inertia[0] = 0.5f * bd.mass * bd.radius * bd.radius;
        add_body(w, &bd, &ids[k]);
    }
    for (int f = 0; f < 60; ++f) {
        for (int k = 0; k < 2; ++k) host_keeps_in_tank(w, ids[k]);
        bounds b = run_checked(w, &d, 1, 1.0f / 60.0f, 0.0f, TANK);
        if (f == 59) note("very light and very heavy bodies", &b);
    }
    float light[3], heavy[3];
    assert_int_equal(sph_body_get_transform(w, ids[0], light, NULL), SPH_OK);
    assert_int_equal(sph_body_get_transform(w, ids[1], heavy, NULL), SPH_OK);
    assert_true(light[1] > heavy[1]); /* the light one floats above the heavy one */
    sph_world_destroy(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_stiff_eos_adaptive_dt),
        cmocka_unit_test(test_caller_dt_too_large_and_too_small),
        cmocka_unit_test(test_coincident_particles),
        cmocka_unit_test(test_coincident_across_calls),
        cmocka_unit_test(test_overlapping_block),
        cmocka_unit_test(test_spawned_inside_a_wall),
        cmocka_unit_test(test_fast_jet_into_thin_wall),
        cmocka_unit_test(test_fast_jet_between_samples_3d),
        cmocka_unit_test(test_fast_block_in_closed_box_3d),
        cmocka_unit_test(test_crowded_cell_and_hash_collisions),
        cmocka_unit_test(test_spawned_at_one_point),
        cmocka_unit_test(test_pile_in_one_cell),
        cmocka_unit_test(test_deep_tank_dfsph),
        cmocka_unit_test(test_dfsph_retry_path),
        cmocka_unit_test(test_flung_outside_domain),
        cmocka_unit_test(test_effects_toggled_and_churn_at_capacity),
        cmocka_unit_test(test_bodies_and_effects_churn_at_capacity),
        cmocka_unit_test(test_strong_surface_tension_and_adhesion),
        cmocka_unit_test(test_extreme_parameters),
        cmocka_unit_test(test_body_spawned_in_fluid),
        cmocka_unit_test(test_very_light_and_very_heavy_bodies),
    };
    /* SPH_TEST_FILTER=test_deep* runs only the tests whose names match */
    const char *filter = getenv("SPH_TEST_FILTER");
    if (filter && *filter) cmocka_set_test_filter(filter);
    return cmocka_run_group_tests_name("stability", tests, NULL, NULL);
}
