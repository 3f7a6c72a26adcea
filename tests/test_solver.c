/* SPDX-License-Identifier: MIT */
/* The incompressible solver SPH_SOLVER_DFSPH (src/sph_dfsph.c): a settled
 * tank stays within 1 % density at a far longer substep than WCSPH, the dam
 * break front follows Koshizuka & Oka as the WCSPH test asks, tighter
 * tolerances cost iterations and buy accuracy, the SIMD backend (its own
 * passes, src/sph_simd_dfsph.c) matches scalar, snapshots and
 * rollback keep working, and bad parameters are refused.
 * SPH_TEST_VERBOSE=1 prints the measured figures. */
#include "test_util.h"

#include <math.h>

#include "../bench/koshizuka_oka.h" /* the dam-break reference, as test_dam_break */
#include "test_poison.h"

static int verbose(void) { return getenv("SPH_TEST_VERBOSE") != NULL; }

#define CAP 4000
static float xq[3 * CAP], pq[CAP], xr[3 * CAP];

/* ---- hydrostatic tank ------------------------------------------------------ */

typedef struct tank_run {
    float max_density_error; /* worst over the last second */
    float dt_substep;        /* median-free: the substep of the last frame */
    float max_speed;
    double worst_bin;
    int monotone;
    uint32_t count, count_after;
    uint64_t density_iterations, substeps;
    double seconds;
} tank_run;

static tank_run settle_tank(int dim, sph_solver solver, float seconds)
{
    sph_world_def def = test_def_wcsph();
    def.dim = dim;
    def.solver = solver;
    def.particle_spacing = dim == 2 ? 0.02f : 0.04f;
    def.particle_capacity = CAP;
    def.boundary_capacity = 20000;
    def.viscosity = 5.0f; /* as tests/test_hydrostatic.c: settle faster */
    def.logger.min_level = SPH_LOG_ERROR;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float H = 0.4f, Wd = dim == 2 ? 0.4f : 0.32f;
    const float tmin[3] = {0, 0, 0}, tmax[3] = {Wd, H + 0.1f, Wd}, hi[3] = {Wd, H, Wd};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.05f, SPH_BOX_CLOSED, NULL), SPH_OK);
    tank_run r;
    memset(&r, 0, sizeof r);
    assert_int_equal(sph_world_add_box(w, tmin, hi, NULL, &r.count), SPH_OK);
    const int frames = (int)(seconds * 60.0f);
    for (int f = 0; f < frames; ++f) {
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        sph_stats s;
        assert_int_equal(sph_world_get_stats(w, &s), SPH_OK);
        assert_false(s.substep_cap_hit);
        r.density_iterations += s.density_iterations;
        r.substeps += s.substeps;
        if (f >= frames - 60 && s.max_density_error > r.max_density_error)
            r.max_density_error = s.max_density_error;
        r.dt_substep = s.dt_substep;
        r.max_speed = s.max_speed;
        r.count_after = s.particle_count;
    }
    /* pressure profile, as tests/test_hydrostatic.c: mean p of depth bins */
    sph_query q = {0};
    q.positions = xq;
    q.pressures = pq;
    q.capacity = CAP;
    uint32_t got = 0;
    assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
    float top = 0.0f;
    for (uint32_t i = 0; i < got; ++i) top = fmaxf(top, xq[dim * i + 1]);
    const double surface = top + 0.5 * def.particle_spacing, h = sph_world_smoothing_radius(w);
    const double g = 9.81, rho0 = def.rest_density;
    enum { NB = 64 };
    double bp[NB] = {0}, bd[NB] = {0};
    int bn[NB] = {0};
    const double bin_w = (dim == 2 ? 2.0 : 1.0) * def.particle_spacing;
    for (uint32_t i = 0; i < got; ++i) {
        const double depth = surface - xq[dim * i + 1];
        if (depth < 2.0 * h || xq[dim * i + 1] < h) continue;
        const int b = (int)(depth / bin_w);
        if (b >= NB) continue;
        bp[b] += pq[i], bd[b] += depth, bn[b]++;
    }
    r.monotone = 1;
    double prev = -1.0;
    int bins = 0;
    for (int b = 0; b < NB; ++b) {
        if (bn[b] < 3) continue;
        const double pm = bp[b] / bn[b], dm = bd[b] / bn[b];
        r.worst_bin = fmax(r.worst_bin, fabs(pm - rho0 * g * dm) / (rho0 * g * H));
        if (pm < prev - 0.02 * rho0 * g * H) r.monotone = 0;
        prev = pm;
        ++bins;
    }
    assert_true(bins >= 3);
    sph_world_destroy(w);
    return r;
}

static void check_tank_ratio(int dim, float seconds)
{
    const tank_run d = settle_tank(dim, SPH_SOLVER_DFSPH, seconds);
    const tank_run c = settle_tank(dim, SPH_SOLVER_WCSPH, seconds);
    const double ratio = (double)d.dt_substep / (double)c.dt_substep;
    if (verbose())
        printf("  %dD tank, %u particles: DFSPH rho err %.3f%% dt %.2e s (%.1f density iterations/substep, "
               "worst bin %.3f, vmax %.3f), WCSPH rho err %.3f%% dt %.2e s; dt ratio %.1f\n",
               dim, (unsigned)d.count, 100.0 * d.max_density_error, (double)d.dt_substep,
               (double)d.density_iterations / (double)d.substeps, d.worst_bin, (double)d.max_speed,
               100.0 * c.max_density_error, (double)c.dt_substep, ratio);
    assert_int_equal(d.count_after, d.count);
    assert_true(d.max_density_error < 0.01f);                /* below 1 % with the default tolerance */
    assert_true(d.max_density_error <= c.max_density_error); /* at least as accurate as WCSPH... */
    assert_true(ratio >= 5.0);                               /* ...at a 5x longer substep */
    /* settled in 2D; the 3D tank (8 particles across) still sloshes gently
     * after 2 s under DFSPH (measured 0.05-0.15 m/s; WCSPH's damps faster) */
    assert_true(d.max_speed < (dim == 2 ? 0.05f : 0.25f));
    assert_true(d.worst_bin < 0.35 &&
                d.monotone); /* the solve's pressure is hydrostatic (same bound as WCSPH) */
}

static void test_tank_2d(void **state)
{
    (void)state;
    check_tank_ratio(2, 2.0f);
}

static void test_tank_3d(void **state)
{
    (void)state;
    check_tank_ratio(3, 2.0f);
}

/* ---- dam break ----------------------------------------------------------------- */

static const float L = 0.25f, DX = 0.0125f;

static sph_world *dam(sph_backend backend, float tolerance, uint32_t effects)
{
    sph_world_def def = test_def_wcsph();
    def.particle_spacing = DX;
    def.particle_capacity = 1000;
    def.boundary_capacity = 4000;
    def.solver = SPH_SOLVER_DFSPH;
    def.backend = backend;
    def.effects = effects;
    def.solver_density_tolerance = tolerance;
    def.logger.min_level = SPH_LOG_ERROR;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {4 * L, 3 * L, 0}, cmax[3] = {L, 2 * L, 0};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 3 * DX, SPH_BOX_CLOSED, NULL), SPH_OK);
    uint32_t n = 0;
    assert_int_equal(sph_world_add_box(w, tmin, cmax, NULL, &n), SPH_OK);
    assert_int_equal(n, 20 * 40);
    return w;
}

static void test_dam_break_front(void **state)
{
    (void)state;
    sph_world *w = dam(SPH_BACKEND_SCALAR, 0.001f, SPH_EFFECT_VISCOSITY);
    sph_query q = {0};
    q.positions = xq;
    q.capacity = CAP;
    double worst = 0.0, se = 0.0, last = 0.0;
    int compared = 0;
    uint64_t substeps = 0;
    float worst_rho = 0.0f;
    for (int f = 0; f < 60; ++f) {
        assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
        uint32_t got = 0;
        assert_int_equal(sph_world_query(w, &q, &got), SPH_OK);
        assert_int_equal(got, 800);
        float front = 0.0f;
        for (uint32_t i = 0; i < got; ++i) {
            const float px = xq[2 * i], py = xq[2 * i + 1];
            assert_true(isfinite(px) && isfinite(py));
            if (px < -0.5f * DX || px > 4 * L + 0.5f * DX || py < -0.5f * DX || py > 3 * L + 0.5f * DX)
                fail_msg("frame %d: particle at (%.4f, %.4f) left the tank", f, px, py);
            front = fmaxf(front, px);
        }
        sph_stats s;
        sph_world_get_stats(w, &s);
        substeps += s.substeps;
        assert_int_equal(s.speed_clamped, 0); /* neither guard touched an ordinary flow */
        worst_rho = fmaxf(worst_rho, s.max_density_error);
        const double T = s.simulated_time * sqrt(2.0 * 9.81 / L), Z = front / L;
        assert_true(Z >= last - 0.05);
        last = Z;
        if (T > 0.5 && T <= 3.0) {
            const double e = fabs(Z - ko_at(T)) / ko_at(T);
            worst = fmax(worst, e);
            se += e * e;
            ++compared;
        }
    }
    const double rms = sqrt(se / compared);
    if (verbose())
        printf("  DFSPH dam break: front RMS error %.1f%%, worst %.1f%% over %d frames, final front %.2f L, "
               "%llu substeps in 1 s, worst rho err %.2f%%\n",
               100 * rms, 100 * worst, compared, last, (unsigned long long)substeps, 100.0 * worst_rho);
    assert_true(compared >= 12);
    assert_true(last > 2.5);
    assert_true(rms < 0.15); /* the bound of tests/test_dam_break.c */
    sph_world_destroy(w);
}

/* ---- iterations against tolerance ---------------------------------------------- */

static void test_iterations_vs_tolerance(void **state)
{
    (void)state;
    const float tol[] = {0.01f, 0.001f, 0.0001f};
    uint64_t iters[3] = {0};
    double err[3] = {0}, solve_err[3] = {0};
    for (int t = 0; t < 3; ++t) {
        sph_world *w = dam(SPH_BACKEND_SCALAR, tol[t], SPH_EFFECT_VISCOSITY);
        const int frames = 20; /* the collapse, 1/3 s */
        for (int f = 0; f < frames; ++f) {
            assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            sph_stats s;
            sph_world_get_stats(w, &s);
            iters[t] += s.density_iterations;
            err[t] += s.max_density_error / frames;
            solve_err[t] += s.density_solve_error / frames;
            /* converged, or counted as not (a divergence solve may hit the cap in the collapse) */
            assert_true(s.density_solve_error <= tol[t] || s.solver_unconverged > 0);
            assert_true(s.divergence_iterations >= s.substeps);  /* at least one each */
            assert_true(s.density_iterations >= 2 * s.substeps); /* at least two each */
        }
        if (verbose())
            printf(
                "  tolerance %.4f: %llu density iterations, mean max rho err %.4f%%, mean solve err %.5f%%\n",
                (double)tol[t], (unsigned long long)iters[t], 100.0 * err[t], 100.0 * solve_err[t]);
        sph_world_destroy(w);
    }
    for (int t = 1; t < 3; ++t) {
        assert_true(iters[t] > iters[t - 1]);
        assert_true(err[t] < err[t - 1]);
        assert_true(solve_err[t] < solve_err[t - 1]);
    }
}

/* ---- SIMD against scalar ------------------------------------------------------- */

static void test_simd_matches_scalar(void **state)
{
    (void)state;
    /* all effects: SIMD's own density, viscosity, surface and solver
     * passes (tests/test_simd.c compares the solver's more closely) */
    const uint32_t fx[2] = {SPH_EFFECT_VISCOSITY, SPH_EFFECT_ALL};
    for (int e = 0; e < 2; ++e) {
        sph_world *a = dam(SPH_BACKEND_SCALAR, 0.001f, fx[e]), *b = dam(SPH_BACKEND_SIMD, 0.001f, fx[e]);
        sph_stats sa, sb;
        assert_int_equal(sph_world_get_stats(b, &sb), SPH_OK);
        assert_int_equal(sph_world_backend(b), SPH_BACKEND_SIMD);
        double worst = 0.0, worst_early = 0.0, mean = 0.0;
        for (int f = 0; f < 10; ++f) { /* a sixth of a second of the collapse */
            assert_int_equal(sph_world_step(a, 1.0f / 60.0f), SPH_OK);
            assert_int_equal(sph_world_step(b, 1.0f / 60.0f), SPH_OK);
            sph_world_get_stats(a, &sa);
            sph_world_get_stats(b, &sb);
            assert_int_equal(sa.substeps, sb.substeps);
            assert_true(sb.pass_enabled[SPH_PASS_DENSITY_SOLVE] &&
                        sb.pass_seconds[SPH_PASS_DENSITY_SOLVE] > 0.0);
            assert_false(sb.pass_enabled[SPH_PASS_PRESSURE] || sb.pass_enabled[SPH_PASS_INTEGRATE]);
            sph_query q = {0};
            q.capacity = CAP;
            uint32_t na = 0, nb = 0;
            q.positions = xq;
            assert_int_equal(sph_world_query(a, &q, &na), SPH_OK);
            q.positions = xr;
            assert_int_equal(sph_world_query(b, &q, &nb), SPH_OK);
            assert_int_equal(na, nb);
            mean = 0.0;
            for (uint32_t i = 0; i < 2 * na; ++i) {
                const double diff = fabs((double)xq[i] - (double)xr[i]);
                worst = fmax(worst, diff);
                mean += diff / (2.0 * na);
            }
            if (f < 5) worst_early = worst;
        }
        if (verbose())
            printf(
                "  SIMD vs scalar (effects 0x%x): worst position difference %.2e dx after 5 frames, %.2e dx "
                "after 10 (mean %.2e dx)\n",
                (unsigned)fx[e], worst_early / DX, worst / DX, mean / DX);
        /* The sums differ in order only (rounding), but an iterative solve
         * stopped by a tolerance amplifies that: a particle whose solve
         * took one iteration more diverges, and the splash front is
         * chaotic (measured: 1e-4 dx worst after 5 frames, 0.4 dx worst
         * after 15). So: 1e-3 dx worst over the first 5 frames, and a mean
         * under 1 % of a spacing after 10. */
        assert_true(worst_early < 1e-3 * DX);
        assert_true(mean < 0.01 * DX);
        sph_world_destroy(a);
        sph_world_destroy(b);
    }
}

/* ---- snapshots and rollback ---------------------------------------------------- */

static void test_snapshot_resumes_bitwise(void **state)
{
    (void)state;
    sph_world *a = dam(SPH_BACKEND_SCALAR, 0.001f, SPH_EFFECT_VISCOSITY);
    for (int f = 0; f < 10; ++f) assert_int_equal(sph_world_step(a, 1.0f / 60.0f), SPH_OK);
    size_t size = 0;
    assert_int_equal(sph_world_save(a, NULL, 0, &size), SPH_ERR_BUFFER_TOO_SMALL);
    void *buf = malloc(size);
    assert_non_null(buf);
    assert_int_equal(sph_world_save(a, buf, size, &size), SPH_OK);
    sph_world *b = dam(SPH_BACKEND_SCALAR, 0.001f, SPH_EFFECT_VISCOSITY);
    assert_int_equal(sph_world_load(b, buf, size), SPH_OK);
    free(buf);
    for (int f = 0; f < 10; ++f) {
        assert_int_equal(sph_world_step(a, 1.0f / 60.0f), SPH_OK);
        assert_int_equal(sph_world_step(b, 1.0f / 60.0f), SPH_OK);
    }
    sph_query q = {0};
    q.capacity = CAP;
    uint32_t na = 0, nb = 0;
    q.positions = xq;
    assert_int_equal(sph_world_query(a, &q, &na), SPH_OK);
    q.positions = xr;
    assert_int_equal(sph_world_query(b, &q, &nb), SPH_OK);
    assert_int_equal(na, nb);
    assert_memory_equal(xq, xr, 2 * na * sizeof(float)); /* no solver state outlives a substep */
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static void test_nan_rolls_back(void **state)
{
    (void)state;
    sph_world_def def = test_def_wcsph();
    test_log log;
    def = test_def(2, &log);
    def.backend = SPH_BACKEND_SCALAR;
    def.solver = SPH_SOLVER_DFSPH;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float lo[3] = {0.2f, 0.2f, 0}, hi[3] = {0.4f, 0.4f, 0};
    assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
    sph_query q = {0};
    q.positions = xq;
    q.capacity = CAP;
    uint32_t n0 = 0, n1 = 0;
    assert_int_equal(sph_world_query(w, &q, &n0), SPH_OK);
    const float pos[2] = {0.7f, 0.7f};
    assert_int_equal(sph_world_add_particles(w, 1, pos, NULL, NULL), SPH_OK);
    test_poison_last_particle(w); /* a NaN: the API refuses any input that could make one */
    assert_int_equal(sph_world_query(w, &q, &n0), SPH_OK);
    const int before = log.count;
    assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_ERR_NUMERICAL);
    assert_true(log.count > before);
    q.positions = xr;
    assert_int_equal(sph_world_query(w, &q, &n1), SPH_OK);
    assert_int_equal(n1, n0 - 1); /* the poisoned particle removed (tests/test_recover.c) */
    assert_memory_equal(xq, xr, 2 * n1 * sizeof(float)); /* the others restored */
    sph_world_destroy(w);
}

/* ---- bad input ----------------------------------------------------------------- */

static void expect_refused(sph_world_def *d, test_log *log, sph_status want, const char *needle)
{
    sph_world *w = (sph_world *)(uintptr_t)1;
    const int before = log->count;
    assert_int_equal(sph_world_create(d, &w), want);
    assert_null(w);
    assert_true(log->count > before);
    if (!strstr(log->last, needle)) fail_msg("log \"%s\" does not name %s", log->last, needle);
}

static void test_bad_parameters(void **state)
{
    (void)state;
    test_log log;
    sph_world_def d = test_def(2, &log);
    d.backend = SPH_BACKEND_SCALAR;
    d.solver = (sph_solver)7;
    expect_refused(&d, &log, SPH_ERR_INVALID_PARAMETER, "solver");
    d.solver = (sph_solver)-1;
    expect_refused(&d, &log, SPH_ERR_INVALID_PARAMETER, "solver");
    d = test_def(2, &log);
    d.backend = SPH_BACKEND_SCALAR;
    d.solver = SPH_SOLVER_DFSPH;
    d.solver_max_iterations = 0;
    expect_refused(&d, &log, SPH_ERR_INVALID_PARAMETER, "solver_max_iterations");
    const float bad[] = {0.0f, -0.001f, 1.0f, NAN, INFINITY};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        d = test_def(2, &log);
        d.backend = SPH_BACKEND_SCALAR;
        d.solver_density_tolerance = bad[i];
        expect_refused(&d, &log, SPH_ERR_INVALID_PARAMETER, "solver_density_tolerance");
        d = test_def(2, &log);
        d.backend = SPH_BACKEND_SCALAR;
        d.solver_divergence_tolerance = bad[i];
        expect_refused(&d, &log, SPH_ERR_INVALID_PARAMETER, "solver_divergence_tolerance");
    }
    /* the defaults, as documented, are accepted */
    d = test_def_wcsph();
    assert_int_equal(d.solver, SPH_SOLVER_WCSPH);
    assert_int_equal(d.solver_max_iterations, 100);
    assert_true(d.solver_density_tolerance == 0.001f && d.solver_divergence_tolerance == 0.001f);
}

/* OpenCL runs DFSPH too (tests/test_opencl.c compares it with the scalar
 * path): where an OpenCL device exists the world is created on it, and AUTO
 * picks it as it does for WCSPH; where none exists (or OPENCL=0) the refusal
 * names the missing platform, not the solver. */
static void test_opencl_runs_dfsph(void **state)
{
    (void)state;
    test_log log;
    sph_world_def d = test_def(2, &log);
    d.solver = SPH_SOLVER_DFSPH;
    d.backend = SPH_BACKEND_OPENCL;
    sph_world *w = NULL;
    const sph_status st = sph_world_create(&d, &w);
    if (st == SPH_ERR_BACKEND_UNAVAILABLE) {
        assert_null(w);
        assert_null(strstr(log.last, "DFSPH"));
        print_message("  no OpenCL here: %s\n", log.last);
    } else {
        assert_int_equal(st, SPH_OK);
        assert_int_equal(sph_world_backend(w), SPH_BACKEND_OPENCL);
        sph_world_destroy(w);
    }
    d.backend = SPH_BACKEND_AUTO;
    d.opencl_device_type = SPH_DEVICE_ANY; /* AUTO takes a CPU device only when asked */
    w = NULL;
    assert_int_equal(sph_world_create(&d, &w), SPH_OK);
    assert_true(st != SPH_OK || sph_world_backend(w) == SPH_BACKEND_OPENCL);
    sph_world_destroy(w);
}

/* A WCSPH world owns no solver memory and runs no solver pass. A DFSPH
 * world owns 4 floats per particle, and where it can hold bodies the
 * solves' reaction sums (dim floats per boundary sample), made at create. */
static void test_pipeline_and_memory(void **state)
{
    (void)state;
    sph_world_def d = test_def_wcsph();
    d.particle_capacity = 1000;
    d.body_capacity = 0;
    sph_world *c = NULL, *f = NULL, *fb = NULL;
    assert_int_equal(sph_world_create(&d, &c), SPH_OK);
    d.solver = SPH_SOLVER_DFSPH;
    assert_int_equal(sph_world_create(&d, &f), SPH_OK);
    assert_int_equal(sph_world_memory_bytes(f) - sph_world_memory_bytes(c), 4 * 1000 * sizeof(float));
    d.body_capacity = 1; /* the body table is one slot either way */
    assert_int_equal(sph_world_create(&d, &fb), SPH_OK);
    assert_int_equal(sph_world_memory_bytes(fb) - sph_world_memory_bytes(f),
                     (size_t)(d.boundary_capacity + d.body_sample_capacity) * 2 * sizeof(float));
    sph_world_destroy(fb);
    sph_stats sc, sf;
    sph_world_get_stats(c, &sc);
    sph_world_get_stats(f, &sf);
    assert_true(sc.pass_enabled[SPH_PASS_PRESSURE] && sc.pass_enabled[SPH_PASS_INTEGRATE]);
    assert_false(sc.pass_enabled[SPH_PASS_DFSPH_FACTOR] || sc.pass_enabled[SPH_PASS_DENSITY_SOLVE]);
    assert_true(sf.pass_enabled[SPH_PASS_DFSPH_FACTOR] && sf.pass_enabled[SPH_PASS_DIVERGENCE_SOLVE] &&
                sf.pass_enabled[SPH_PASS_DENSITY_SOLVE] && sf.pass_enabled[SPH_PASS_VISCOSITY]);
    assert_false(sf.pass_enabled[SPH_PASS_PRESSURE] || sf.pass_enabled[SPH_PASS_INTEGRATE]);
    assert_string_equal(sph_pass_name(SPH_PASS_DENSITY_SOLVE), "density_solve");
    assert_string_equal(sph_pass_name(SPH_PASS_DIVERGENCE_SOLVE), "divergence_solve");
    assert_string_equal(sph_pass_name(SPH_PASS_DFSPH_FACTOR), "dfsph_factor");
    /* effects switched on a DFSPH world keep its pipeline */
    assert_int_equal(sph_world_set_effects(f, SPH_EFFECT_NONE), SPH_OK);
    sph_world_get_stats(f, &sf);
    assert_true(sf.pass_enabled[SPH_PASS_DENSITY_SOLVE] && !sf.pass_enabled[SPH_PASS_VISCOSITY]);
    sph_world_destroy(c);
    sph_world_destroy(f);
}

/* Every allocation of a DFSPH world can fail cleanly, and its steps allocate nothing. */
static void test_alloc_failures_and_no_step_alloc(void **state)
{
    (void)state;
    test_log log;
    test_alloc ta;
    int created = 0;
    for (long k = 0; k < 200 && !created; ++k) {
        sph_world_def d = test_def(2, &log);
        d.backend = SPH_BACKEND_SCALAR;
        d.solver = SPH_SOLVER_DFSPH;
        d.particle_capacity = 500;
        d.boundary_capacity = 2000;
        memset(&ta, 0, sizeof ta);
        ta.fail_after = k;
        d.allocator.alloc = test_alloc_fn;
        d.allocator.free = test_free_fn;
        d.allocator.user = &ta;
        sph_world *w = NULL;
        const sph_status st = sph_world_create(&d, &w);
        if (st == SPH_OK) {
            created = 1;
            const float tmin[3] = {0, 0, 0}, tmax[3] = {0.4f, 0.4f, 0}, hi[3] = {0.2f, 0.2f, 0};
            assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.05f, SPH_BOX_CLOSED, NULL), SPH_OK);
            assert_int_equal(sph_world_add_box(w, tmin, hi, NULL, NULL), SPH_OK);
            const long before = ta.allocs;
            for (int f = 0; f < 5; ++f) assert_int_equal(sph_world_step(w, 1.0f / 60.0f), SPH_OK);
            assert_int_equal(ta.allocs, before);
            sph_world_destroy(w);
        } else {
            assert_int_equal(st, SPH_ERR_OUT_OF_MEMORY);
            assert_null(w);
        }
        assert_int_equal(ta.live, 0); /* nothing leaked on either path */
    }
    assert_true(created);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_parameters),
        cmocka_unit_test(test_opencl_runs_dfsph),
        cmocka_unit_test(test_pipeline_and_memory),
        cmocka_unit_test(test_tank_2d),
        cmocka_unit_test(test_tank_3d),
        cmocka_unit_test(test_dam_break_front),
        cmocka_unit_test(test_iterations_vs_tolerance),
        cmocka_unit_test(test_simd_matches_scalar),
        cmocka_unit_test(test_snapshot_resumes_bitwise),
        cmocka_unit_test(test_nan_rolls_back),
        cmocka_unit_test(test_alloc_failures_and_no_step_alloc),
    };
    return cmocka_run_group_tests_name("solver", tests, NULL, NULL);
}
