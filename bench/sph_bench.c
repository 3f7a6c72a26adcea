/* SPDX-License-Identifier: MIT */
/* Speed benchmark: runs a standard scene for a number of steps and prints
 * the median time per step (one substep per step, so figures compare across
 * resolutions), per particle, and per pass.
 *
 *   sph_bench [--scene dam2d|dam3d|tank2d|tank3d] [--n N] [--backend LIST]
 *             [--threads LIST] [--steps S] [--warmup W] [--effects LIST]...
 *             [--json] [--solver LIST] [--tolerance T] [--stiffness K] [--frames F]
 *             [--quality fast|balanced|accurate]
 *
 * --solver takes a comma list too (wcsph,dfsph): every backend run is made
 * once per solver. --tolerance sets def.solver_density_tolerance and
 * --stiffness def.stiffness (WCSPH's k, hence its c0 and its dt).
 * --quality sets def.quality: the preset's knobs win over --solver and the
 * others (sph_world_create warns about each it overrides).
 *
 * --frames F switches from fixed one-substep steps to real time: every run
 * steps F frames of 1/60 s with the substeps its solver needs (no cap),
 * alternating frame by frame, and prints per run the wall ms per 1/60 s
 * frame (median, p95, max), substeps a frame and iterations a substep, the
 * worst particle's density error (median frame, worst frame) and the mean
 * one the solve left (median frame), the depth at the end (the mean height
 * of the surface, and twice the mean height, against the tank's floor
 * area: run 300 frames and more for a settled depth; the surface's also
 * averaged over the last 2.5 s, depth_error_last_2_5s, as the tank still
 * sloshes then) and the particles lost
 * (removed or outside the tank); with --json one line per run with those
 * as ms_per_frame_median, settled_depth_error, lost, ... --solver
 * wcsph,dfsph,pbf compares the solvers frame for frame. For PBF,
 * --substeps S (def.substeps), --iterations I (def.pbf_iterations),
 * --courant C (def.pbf_courant) and --budget MS (def.frame_budget_ms) set
 * the frame solver's knobs.
 *
 * --backend takes a comma list (scalar,simd,opencl,...) and --threads too
 * (1,2): one run per backend and thread count (the scalar path runs once, on
 * 1 thread), all in one process, alternating step by step, and the ratio of
 * medians to the first run is printed, so comparisons are side by side.
 * Threads come from the library's built-in pool (def.worker_count).
 *
 * --effects takes a comma list of none, viscosity, surface_tension, adhesion,
 * xsph (default viscosity). Given more than once, every effect set runs
 * with every backend, still side by side in one process, and each set's
 * median is compared with the first set's on the same backend (the cost of
 * the effects). Output names a set with '+' (viscosity+adhesion). The
 * token "bodies" in a set is not an effect but a scene option: 8 rigid
 * boxes (kinematic, at rest) sit in the fluid, so --effects viscosity
 * --effects viscosity,bodies gives the cost of two-way coupling.
 *
 * OpenCL rows also give the program build time, first (this process's first
 * build of these options; PoCL may still hit its own disk cache, set
 * POCL_KERNEL_CACHE=0 for a cold compile) and cached (a second world with the
 * same options), apart from the step time, and the mean device time of each
 * kernel per step (profiling events, sph_stats.device_kernel_seconds). */
#define _POSIX_C_SOURCE 199309L
#include "sph.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define MAX_BACKENDS 32 /* runs: effect sets x backends x thread counts */
#define MAX_EFFECT_SETS 8

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* process CPU time, all threads */
static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static int parse_backend(const char *s, sph_backend *out)
{
    if (!strcmp(s, "scalar"))
        *out = SPH_BACKEND_SCALAR;
    else if (!strcmp(s, "simd"))
        *out = SPH_BACKEND_SIMD;
    else if (!strcmp(s, "opencl"))
        *out = SPH_BACKEND_OPENCL;
    else if (!strcmp(s, "auto"))
        *out = SPH_BACKEND_AUTO;
    else
        return 0;
    return 1;
}

static int parse_solver(const char *s, sph_solver *out)
{
    if (!strcmp(s, "wcsph"))
        *out = SPH_SOLVER_WCSPH;
    else if (!strcmp(s, "dfsph"))
        *out = SPH_SOLVER_DFSPH;
    else if (!strcmp(s, "pbf"))
        *out = SPH_SOLVER_PBF;
    else
        return 0;
    return 1;
}

#define BENCH_BODIES (1u << 30) /* not an effect: 8 bodies in the scene */

/* A comma list of effects; writes the mask and its name with '+' between
 * the effects in a fixed order ("none" for none), so the JSON stays one
 * comma-separated object per run. */
static int parse_effects(const char *s, uint32_t *out, char *name, size_t name_size)
{
    static const struct {
        const char *name;
        uint32_t bit;
    } known[] = {{"viscosity", SPH_EFFECT_VISCOSITY},
                 {"surface_tension", SPH_EFFECT_SURFACE_TENSION},
                 {"adhesion", SPH_EFFECT_ADHESION},
                 {"xsph", SPH_EFFECT_XSPH},
                 {"bodies", BENCH_BODIES}};
    char buf[256];
    snprintf(buf, sizeof buf, "%s", s);
    *out = 0;
    for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
        if (!strcmp(tok, "none")) continue;
        size_t k = 0;
        while (k < sizeof known / sizeof known[0] && strcmp(tok, known[k].name)) ++k;
        if (k == sizeof known / sizeof known[0]) return 0;
        *out |= known[k].bit;
    }
    name[0] = '\0';
    for (size_t k = 0; k < sizeof known / sizeof known[0]; ++k)
        if (*out & known[k].bit) {
            const size_t len = strlen(name);
            snprintf(name + len, name_size - len, "%s%s", len ? "+" : "", known[k].name);
        }
    if (!*out) snprintf(name, name_size, "none");
    return 1;
}

typedef struct scene {
    const char *name;
    int dim, dam; /* dam: column L x 2L in a 4L tank; else a full tank at rest */
} scene;

static const scene scenes[] = {{"dam2d", 2, 1}, {"dam3d", 3, 1}, {"tank2d", 2, 0}, {"tank3d", 3, 0}};

/* 8 boxes of side L/10 in a 2 x 4 grid inside the fluid (the fluid where
 * they go is removed first), kinematic and at rest: what coupling costs. */
static sph_status add_bodies(sph_world *w, int dim, float fw, float fh, float depth, uint32_t *count)
{
    static sph_particle_id ids[1 << 16];
    const float he = 0.025f;
    for (int k = 0; k < 8; ++k) {
        const float c[3] = {fw * (0.25f + 0.5f * (float)(k % 2)), fh * (0.125f + 0.25f * (float)(k / 2)),
                            0.5f * depth};
        const float lo[3] = {c[0] - he, c[1] - he, c[2] - he}, hi[3] = {c[0] + he, c[1] + he, c[2] + he};
        uint32_t n = 0;
        sph_status st = sph_world_query_aabb(w, lo, hi, ids, 1 << 16, &n);
        if (st == SPH_OK) st = sph_world_remove_particles(w, n, ids);
        if (st != SPH_OK) return st;
        *count -= n;
        sph_body_def bd = sph_body_def_default();
        for (int d = 0; d < 3; ++d) {
            bd.half_extents[d] = he;
            bd.position[d] = dim == 2 && d == 2 ? 0.0f : c[d];
        }
        if ((st = sph_world_add_body(w, &bd, NULL)) != SPH_OK) return st;
    }
    return SPH_OK;
}

/* solver settings shared by every run (--solver picks the solver per run) */
typedef struct solver_opts {
    sph_solver solver;
    float tolerance, stiffness; /* 0: the def's default */
    int realtime;               /* --frames: real substeps, no cap */
    sph_quality quality;        /* --quality: a preset's knobs (SPH_QUALITY_CUSTOM: none) */
    /* PBF: --substeps, --iterations, --courant, --budget (0: the def's default) */
    uint32_t substeps, iterations;
    float courant, budget_ms;
    float warm, relaxation, chebyshev,
        coarse;   /* PBF: --warm, --relaxation, --chebyshev, --coarse (negative: the def's default) */
    float max_dt; /* --max-dt: def.max_substep_dt (0: the def's default) */
} solver_opts;

/* Builds the scene with about n particles; the def is the library default
 * except dim, spacing, capacities, the solver and the effects asked for. */
static sph_status build(const scene *sc, int n, sph_backend backend, uint32_t effects, int threads,
                        const solver_opts *so, sph_world **out, uint32_t *out_count, uint32_t *out_capacity)
{
    const float L = 0.5f;
    const double depth = sc->dim == 3 ? 0.5 * L : 1.0;
    const double fluid_w = sc->dam ? L : 4.0 * L;
    const double vol = fluid_w * 2.0 * L * (sc->dim == 3 ? depth : 1.0);
    const float dx = (float)pow(vol / n, 1.0 / sc->dim);
    sph_world_def def = sph_world_def_default();
    def.dim = sc->dim;
    def.particle_spacing = dx;
    def.backend = backend;
    def.effects = effects & ~BENCH_BODIES;
    def.worker_count = (uint32_t)threads; /* the built-in pool; the scalar path ignores it */
    def.particle_capacity = (uint32_t)(n * 1.2) + 64;
    *out_capacity = def.particle_capacity;
    /* wall samples: tank surface (perimeter in 2D) over dx^(dim-1), times a
     * generous 6 layers (walls are one support radius thick, about 3) */
    const double surface =
        sc->dim == 2 ? 2.0 * (4 * L + 3 * L) : 2.0 * (4 * L * 3 * L + 4 * L * depth + 3 * L * depth);
    def.boundary_capacity = (uint32_t)(6.0 * surface / pow(dx, sc->dim - 1)) + 1024;
    def.max_substeps = so->realtime ? 1000000 : 1; /* one substep per step: dt below is under every limit */
    def.solver = so->solver;
    if (so->tolerance > 0.0f) def.solver_density_tolerance = so->tolerance;
    if (so->stiffness > 0.0f) def.stiffness = so->stiffness;
    def.quality = so->quality;
    if (so->substeps) def.substeps = so->substeps;
    if (so->iterations) def.pbf_iterations = so->iterations;
    if (so->courant > 0.0f) def.pbf_courant = so->courant;
    def.frame_budget_ms = so->budget_ms;
    if (so->warm >= 0.0f) def.pbf_warm_start = so->warm;
    if (so->relaxation >= 0.0f) def.pbf_relaxation = so->relaxation;
    if (so->chebyshev >= 0.0f) def.pbf_chebyshev = so->chebyshev;
    if (so->coarse >= 0.0f) def.pbf_coarse = so->coarse;
    if (so->max_dt > 0.0f) def.max_substep_dt = so->max_dt;
    sph_status st = sph_world_create(&def, out);
    if (st != SPH_OK) return st;
    float tmin[3] = {0, 0, 0}, tmax[3] = {4 * L, 3 * L, (float)depth};
    float cmin[3] = {0, 0, 0}, cmax[3] = {(float)fluid_w, 2 * L, (float)depth};
    if ((st = sph_world_add_boundary_box(*out, tmin, tmax, dx, SPH_BOX_CLOSED, NULL)) != SPH_OK ||
        (st = sph_world_add_box(*out, cmin, cmax, NULL, out_count)) != SPH_OK ||
        ((effects & BENCH_BODIES) &&
         (st = add_bodies(*out, sc->dim, (float)fluid_w, 2 * L, (float)depth, out_count)) != SPH_OK)) {
        sph_world_destroy(*out);
        *out = NULL;
    }
    return st;
}

static const char *solver_name(sph_solver s)
{
    return s == SPH_SOLVER_DFSPH ? "dfsph" : s == SPH_SOLVER_PBF ? "pbf" : "wcsph";
}

/* The depth of the layer as its mean surface height: the tank's width in
 * columns 4 spacings wide; in each, the top of the particles that reach
 * up from the floor without a gap of 3 spacings (spray above a gap is not
 * the surface), plus half a spacing. Twice the mean height, the other
 * figure, reads a wave as extra depth (a column of height H holds H^2 / 2
 * of height sum, so the mean over a sloshing surface exceeds the layer's
 * own half: +5 % on the 4k dam at 5 s where this reads +0.8 %). */
static int cmp_float(const void *a, const void *b)
{
    float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

static int column_of(const float *p, int dim, int cx, int cz, double cw, double cd)
{
    int a = (int)(p[0] / cw), c = dim == 3 ? (int)(p[2] / cd) : 0;
    a = a < 0 ? 0 : a >= cx ? cx - 1 : a;
    c = c < 0 ? 0 : c >= cz ? cz - 1 : c;
    return a + cx * c;
}

static double surface_depth(const float *x, uint32_t n, int dim, double dx, double width, double depth_z)
{
    const int cx = width / (4.0 * dx) < 1.0 ? 1 : (int)(width / (4.0 * dx)),
              cz = dim == 2 || depth_z / (4.0 * dx) < 1.0 ? 1 : (int)(depth_z / (4.0 * dx)), cols = cx * cz;
    const double cw = width / cx, cd = depth_z / cz;
    float *y = (float *)malloc(sizeof(float) * (n ? n : 1));
    uint32_t *start = (uint32_t *)calloc((size_t)cols + 1, sizeof(uint32_t)), *fill = NULL;
    double sum = 0.0;
    if (y && start && (fill = (uint32_t *)calloc((size_t)cols, sizeof(uint32_t))) != NULL) {
        for (uint32_t i = 0; i < n; ++i) ++start[column_of(x + (size_t)dim * i, dim, cx, cz, cw, cd) + 1];
        for (int c = 0; c < cols; ++c) start[c + 1] += start[c];
        for (uint32_t i = 0; i < n; ++i) {
            const int c = column_of(x + (size_t)dim * i, dim, cx, cz, cw, cd);
            y[start[c] + fill[c]++] = x[(size_t)dim * i + 1];
        }
        for (int c = 0; c < cols; ++c) {
            float *col = y + start[c];
            const uint32_t k = start[c + 1] - start[c];
            qsort(col, k, sizeof *col, cmp_float);
            double top = 0.0, prev = 0.0;
            for (uint32_t q = 0; q < k && col[q] - prev <= 3.0 * dx; ++q) {
                prev = col[q];
                top = prev + 0.5 * dx;
            }
            sum += top;
        }
    }
    free(fill);
    free(start);
    free(y);
    return sum / cols;
}

/* --frames: each world steps frames of 1/60 s with its own substeps,
 * alternating frame by frame; median wall seconds per simulated second. */
/* --budget, for the JSON lines (0: none) */
static float budget_printed;

static int run_realtime(const scene *sc, sph_world **w, const char **be_name, const sph_solver *sol,
                        const int *thr, const uint32_t *count, int nb, int frames, int json)
{
    const float frame = 1.0f / 60.0f;
    double *t[MAX_BACKENDS], *e[MAX_BACKENDS], *me[MAX_BACKENDS], med[MAX_BACKENDS], med_err[MAX_BACKENDS],
        med_mean_err[MAX_BACKENDS];
    float max_err[MAX_BACKENDS] = {0};
    uint64_t substeps[MAX_BACKENDS] = {0}, iters[MAX_BACKENDS] = {0}, coarse[MAX_BACKENDS] = {0};
    /* where a frame goes: each pass's seconds summed over the frames, and
     * the process CPU time (all threads) beside the wall time, which a
     * loaded machine stretches less */
    double pass[MAX_BACKENDS][SPH_PASS_COUNT] = {{0}}, cpu[MAX_BACKENDS] = {0};
    /* the surface depth averaged over the last 2.5 s (150 frames, or the
     * second half of a shorter run): the tank's sloshing, period about
     * 2.5 s at this depth, moves the depth at one instant by +-5 % between
     * 5 and 10 s (dam2d 16k), which a mean over a period mostly removes */
    const int avg_from = frames > 300 ? frames - 150 : frames / 2;
    double surf_sum[MAX_BACKENDS] = {0};
    uint32_t qcap = 64;
    for (int b = 0; b < nb; ++b) qcap = count[b] + 64 > qcap ? count[b] + 64 : qcap;
    float *qx = (float *)malloc(sizeof(float) * 3 * (size_t)qcap);
    for (int b = 0; b < nb; ++b) {
        t[b] = (double *)malloc(sizeof(double) * (size_t)frames);
        e[b] = (double *)malloc(sizeof(double) * (size_t)frames);
        me[b] = (double *)malloc(sizeof(double) * (size_t)frames);
    }
    for (int f = 0; f < frames; ++f)
        for (int b = 0; b < nb; ++b) {
            double t0 = now_s(), c0 = cpu_s();
            sph_status st = sph_world_step(w[b], frame);
            t[b][f] = (now_s() - t0) / frame;
            cpu[b] += cpu_s() - c0;
            if (st != SPH_OK) {
                fprintf(stderr, "sph_bench: step: %s\n", sph_status_string(st));
                return 1;
            }
            sph_stats s;
            sph_world_get_stats(w[b], &s);
            if (s.max_density_error > max_err[b]) max_err[b] = s.max_density_error;
            e[b][f] = s.max_density_error;
            me[b][f] = s.density_solve_error; /* the mean compression the solve left (PBF, DFSPH) */
            substeps[b] += s.substeps;
            iters[b] += s.density_iterations + s.divergence_iterations;
            coarse[b] += s.coarse_iterations;
            for (int p = 0; p < SPH_PASS_COUNT; ++p) pass[b][p] += s.pass_seconds[p];
            if (f >= avg_from) { /* outside the timed call */
                const double dxs = sph_world_smoothing_radius(w[b]) / 2.1;
                sph_query q = {0};
                q.positions = qx;
                q.capacity = qcap;
                uint32_t got = 0;
                if (sph_world_query(w[b], &q, &got) == SPH_OK)
                    surf_sum[b] += surface_depth(qx, got, sc->dim, dxs, 2.0, sc->dim == 3 ? 0.25 : 1.0);
            }
        }
    for (int b = 0; b < nb; ++b) {
        /* per frame: t holds wall s per simulated s; ms per 1/60 s frame is t * frame * 1e3 */
        double *ms = (double *)malloc(sizeof(double) * (size_t)frames);
        for (int f = 0; f < frames; ++f) ms[f] = 1e3 * t[b][f] * frame;
        qsort(ms, (size_t)frames, sizeof *ms, cmp_double);
        const double ms_med = median(ms, frames), ms_p95 = ms[(int)(0.95 * (frames - 1))],
                     ms_max = ms[frames - 1];
        free(ms);
        med[b] = median(t[b], frames);
        med_err[b] = median(e[b], frames);
        med_mean_err[b] = median(me[b], frames);
        /* the depth now, as the mean surface height (surface_depth) and as
         * twice the mean height, against the tank's floor area; lost =
         * removed or outside the tank */
        sph_stats s;
        sph_world_get_stats(w[b], &s);
        const uint32_t cnt = s.particle_count;
        float *x = (float *)malloc(sizeof(float) * 3 * (cnt ? cnt : 1));
        sph_query q = {0};
        q.positions = x;
        q.capacity = cnt;
        uint32_t got = 0;
        sph_world_query(w[b], &q, &got);
        const double L = 0.5, dx = sph_world_smoothing_radius(w[b]) / 2.1;
        double ysum = 0.0;
        uint32_t outside = 0;
        for (uint32_t i = 0; i < got; ++i) {
            const float *p = x + sc->dim * i;
            ysum += p[1];
            outside += p[0] < -dx || p[0] > 4 * L + dx || p[1] < -dx || p[1] > 3 * L + dx;
        }
        const double depth = got ? 2.0 * ysum / got : 0.0,
                     surface = surface_depth(x, got, sc->dim, dx, 4 * L, sc->dim == 3 ? 0.5 * L : 1.0);
        free(x);
        const double ideal = (double)count[b] * pow(dx, sc->dim) / (4 * L * (sc->dim == 3 ? 0.5 * L : 1.0));
        const uint64_t lost = s.removed_out_of_domain + outside;
        if (json)
            printf(
                "{\"scene\":\"%s\",\"dim\":%d,\"n\":%u,\"backend\":\"%s\",\"solver\":\"%s\",\"threads\":%d,"
                "\"frames\":%d,\"ms_per_frame_median\":%.3f,\"ms_per_frame_p95\":%.3f,\"ms_per_frame_max\":%."
                "3f,"
                "\"substeps_per_frame\":%.2f,\"iterations_per_substep\":%.2f,\"coarse_iterations_per_"
                "substep\":%.2f,"
                "\"realtime_factor\":%.3f,"
                "\"wall_s_per_sim_s\":%.4f,\"max_density_error\":%.5f,\"median_frame_density_error\":%.5f,"
                "\"median_frame_mean_density_error\":%.5f,"
                "\"settled_depth\":%.4f,\"ideal_depth\":%.4f,\"settled_depth_error\":%.4f,"
                "\"mean_height_depth_error\":%.4f,\"depth_error_last_2_5s\":%.4f,\"budget_ms\":%g,"
                "\"lost\":%llu}\n",
                sc->name, sc->dim, (unsigned)count[b], be_name[b], solver_name(sol[b]), thr[b], frames,
                ms_med, ms_p95, ms_max, (double)substeps[b] / frames, (double)iters[b] / (double)substeps[b],
                (double)coarse[b] / (double)substeps[b], 1.0 / med[b], med[b], (double)max_err[b], med_err[b],
                med_mean_err[b], surface, ideal, surface / ideal - 1.0, depth / ideal - 1.0,
                surf_sum[b] / (frames - avg_from) / ideal - 1.0, (double)budget_printed,
                (unsigned long long)lost);
        else
            printf("%-7s %-7s %-5s T%d n %7u  %8.2f ms a 1/60 s frame (median of %d; p95 %.2f, max %.2f)  "
                   "%6.1f substeps/frame  %5.1f iterations/substep  density error %.2f%% worst, %.2f%% "
                   "median frame, mean %.2f%% median frame  depth %.4f m (ideal %.4f, %+.1f%%; over the "
                   "last 2.5 s %+.1f%%; twice the mean height %+.1f%%)  lost %llu\n",
                   sc->name, be_name[b], solver_name(sol[b]), thr[b], (unsigned)count[b], ms_med, frames,
                   ms_p95, ms_max, (double)substeps[b] / frames, (double)iters[b] / (double)substeps[b],
                   100.0 * (double)max_err[b], 100.0 * med_err[b], 100.0 * med_mean_err[b], surface, ideal,
                   100.0 * (surface / ideal - 1.0), 100.0 * (surf_sum[b] / (frames - avg_from) / ideal - 1.0),
                   100.0 * (depth / ideal - 1.0), (unsigned long long)lost);
        /* the split: mean ms a frame per pass (wall), and CPU ms a frame */
        if (json) {
            printf("{\"split\":\"%s-%s-T%d\",\"cpu_ms_per_frame_mean\":%.3f", be_name[b], solver_name(sol[b]),
                   thr[b], 1e3 * cpu[b] / frames);
            for (int p = 0; p < SPH_PASS_COUNT; ++p)
                if (pass[b][p] > 0)
                    printf(",\"ms_%s\":%.4f", sph_pass_name((sph_pass)p), 1e3 * pass[b][p] / frames);
            printf("}\n");
        } else {
            printf("  a frame's mean split, ms:");
            for (int p = 0; p < SPH_PASS_COUNT; ++p)
                if (pass[b][p] > 0) printf(" %s %.2f", sph_pass_name((sph_pass)p), 1e3 * pass[b][p] / frames);
            printf("  (CPU %.1f ms a frame, all threads)\n", 1e3 * cpu[b] / frames);
        }
    }
    for (int b = 1; b < nb; ++b) {
        if (json)
            printf("{\"ratio\":\"%s-%s/%s-%s\",\"speedup\":%.3f}\n", be_name[0], solver_name(sol[0]),
                   be_name[b], solver_name(sol[b]), med[0] / med[b]);
        else
            printf("speedup %s %s over %s %s: %.2fx (ratio of medians)\n", be_name[b], solver_name(sol[b]),
                   be_name[0], solver_name(sol[0]), med[0] / med[b]);
    }
    for (int b = 0; b < nb; ++b) {
        free(t[b]);
        free(e[b]);
        free(me[b]);
        sph_world_destroy(w[b]);
    }
    free(qx);
    return 0;
}

static void usage(FILE *f)
{
    fprintf(f, "usage: sph_bench [flags]   (the comment at the top of bench/sph_bench.c has the details)\n"
               "  --scene S        dam2d, dam3d, tank2d or tank3d (default dam2d)\n"
               "  --n N            particles, >= 100 (default 16384)\n"
               "  --backend LIST   comma list of scalar, simd, opencl, auto (default scalar)\n"
               "  --threads LIST   comma list of worker counts, 1 to 64 (default 1)\n"
               "  --solver LIST    comma list of wcsph, dfsph, pbf (default wcsph)\n"
               "  --steps S        timed one-substep steps (default 50)\n"
               "  --warmup W       untimed steps first (default 10)\n"
               "  --frames F       time F frames of 1/60 s instead of fixed steps (default 0: off)\n"
               "  --effects LIST   comma list of none, viscosity, surface_tension, adhesion, xsph,\n"
               "                   bodies (default viscosity); repeat to compare sets\n"
               "  --tolerance T    def.solver_density_tolerance (default 0: the library's)\n"
               "  --stiffness K    def.stiffness, WCSPH's k (default 0: the library's)\n"
               "  --quality Q      custom, fast, balanced, accurate or realtime (default custom)\n"
               "  --substeps S     PBF: def.substeps, a fixed count a frame (default 0: adaptive)\n"
               "  --iterations I   PBF: def.pbf_iterations (default 0: the library's)\n"
               "  --courant C      PBF: def.pbf_courant (default 0: the library's)\n"
               "  --warm W         PBF: def.pbf_warm_start, in [0, 1] (default: the library's)\n"
               "  --chebyshev R    PBF: def.pbf_chebyshev, in [0, 0.99) (default: the library's)\n"
               "  --coarse R       PBF: def.pbf_coarse, in [0, 1.5] (default: the library's)\n"
               "  --max-dt S       def.max_substep_dt in s (default: the library's)\n"
               "  --relaxation R   PBF: def.pbf_relaxation, in [0, 10] (default: the library's)\n"
               "  --budget MS      PBF: def.frame_budget_ms (default 0: off)\n"
               "  --json           one JSON line per run\n"
               "  --help           this text\n");
}

int main(int argc, char **argv)
{
    const char *scene_name = "dam2d", *backends_arg = "scalar", *threads_arg = "1";
    const char *effects_args[MAX_EFFECT_SETS] = {"viscosity"};
    int n_effect_sets = 0; /* --effects given so far; none given: the default above */
    const char *solvers_arg = "wcsph";
    int n = 16384, steps = 50, warmup = 10, json = 0, frames = 0;
    float tolerance = 0.0f, stiffness = 0.0f, courant = 0.0f, budget = 0.0f, warm = -1.0f, relaxation = -1.0f,
          chebyshev = -1.0f, coarse = -1.0f, max_dt = 0.0f;
    int quality = 0, substeps = 0, iterations = 0;
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(a, "--json")) {
            json = 1;
            continue;
        }
        static const char *value_flags[] = {
            "--scene",     "--n",          "--backend",   "--threads",   "--steps",  "--warmup",
            "--effects",   "--solver",     "--tolerance", "--stiffness", "--frames", "--quality",
            "--substeps",  "--iterations", "--courant",   "--budget",    "--warm",   "--relaxation",
            "--chebyshev", "--coarse",     "--max-dt"};
        int known = 0;
        for (size_t k = 0; k < sizeof value_flags / sizeof value_flags[0]; ++k)
            known |= !strcmp(a, value_flags[k]);
        if (!known) {
            fprintf(stderr, "sph_bench: unknown flag %s\n", a);
            usage(stderr);
            return 2;
        }
        if (!v) {
            fprintf(stderr, "sph_bench: %s needs a value (--help lists the flags)\n", a);
            return 2;
        }
        if (!strcmp(a, "--scene"))
            scene_name = v;
        else if (!strcmp(a, "--n"))
            n = atoi(v);
        else if (!strcmp(a, "--backend"))
            backends_arg = v;
        else if (!strcmp(a, "--threads"))
            threads_arg = v;
        else if (!strcmp(a, "--steps"))
            steps = atoi(v);
        else if (!strcmp(a, "--warmup"))
            warmup = atoi(v);
        else if (!strcmp(a, "--effects")) {
            if (n_effect_sets == MAX_EFFECT_SETS) {
                fprintf(stderr, "sph_bench: at most %d --effects\n", MAX_EFFECT_SETS);
                return 2;
            }
            effects_args[n_effect_sets++] = v;
        } else if (!strcmp(a, "--solver"))
            solvers_arg = v;
        else if (!strcmp(a, "--tolerance"))
            tolerance = (float)atof(v);
        else if (!strcmp(a, "--stiffness"))
            stiffness = (float)atof(v);
        else if (!strcmp(a, "--frames"))
            frames = atoi(v);
        else if (!strcmp(a, "--substeps"))
            substeps = atoi(v);
        else if (!strcmp(a, "--iterations"))
            iterations = atoi(v);
        else if (!strcmp(a, "--courant"))
            courant = (float)atof(v);
        else if (!strcmp(a, "--budget"))
            budget = (float)atof(v);
        else if (!strcmp(a, "--warm"))
            warm = (float)atof(v);
        else if (!strcmp(a, "--relaxation"))
            relaxation = (float)atof(v);
        else if (!strcmp(a, "--chebyshev"))
            chebyshev = (float)atof(v);
        else if (!strcmp(a, "--coarse"))
            coarse = (float)atof(v);
        else if (!strcmp(a, "--max-dt"))
            max_dt = (float)atof(v);
        else if (!strcmp(a, "--quality")) {
            static const char *qn[] = {"custom", "fast", "balanced", "accurate", "realtime"};
            quality = -1;
            for (int q = 0; q < 5; ++q)
                if (!strcmp(v, qn[q])) quality = q;
            if (quality < 0) {
                fprintf(stderr, "sph_bench: --quality takes custom, fast, balanced, accurate or realtime\n");
                return 2;
            }
        } else {
            fprintf(stderr, "sph_bench: unknown flag %s\n", a);
            usage(stderr);
            return 2;
        }
        ++i;
    }
    const scene *sc = NULL;
    for (size_t k = 0; k < sizeof scenes / sizeof scenes[0]; ++k)
        if (!strcmp(scenes[k].name, scene_name)) sc = &scenes[k];
    if (n_effect_sets == 0) n_effect_sets = 1;
    uint32_t effect_sets[MAX_EFFECT_SETS] = {0};
    char effect_names[MAX_EFFECT_SETS][64];
    int effects_ok = 1;
    for (int e = 0; e < n_effect_sets; ++e)
        effects_ok &=
            parse_effects(effects_args[e], &effect_sets[e], effect_names[e], sizeof effect_names[e]);
    if (!sc || n < 100 || steps < 1 || warmup < 0 || !effects_ok || frames < 0 || tolerance < 0.0f ||
        stiffness < 0.0f || substeps < 0 || iterations < 0 || courant < 0.0f || budget < 0.0f) {
        fprintf(stderr,
                "sph_bench: bad --scene, --n (>= 100), --steps (>= 1), --warmup, --frames, --tolerance, "
                "--stiffness or --effects (a comma list of none, viscosity, surface_tension, adhesion, xsph, "
                "bodies)\n");
        return 2;
    }
    sph_solver solver_list[MAX_BACKENDS];
    int ns = 0;
    char slist[128];
    snprintf(slist, sizeof slist, "%s", solvers_arg);
    for (char *tok = strtok(slist, ","); tok && ns < MAX_BACKENDS; tok = strtok(NULL, ","))
        if (!parse_solver(tok, &solver_list[ns++])) {
            fprintf(stderr, "sph_bench: unknown solver %s (wcsph, dfsph, pbf)\n", tok);
            return 2;
        }
    int thread_list[MAX_BACKENDS], nt = 0;
    char tlist[128];
    snprintf(tlist, sizeof tlist, "%s", threads_arg);
    for (char *tok = strtok(tlist, ","); tok && nt < MAX_BACKENDS; tok = strtok(NULL, ",")) {
        thread_list[nt] = atoi(tok);
        if (thread_list[nt] < 1 || thread_list[nt] > 64) {
            fprintf(stderr, "sph_bench: --threads %s: each must be 1 to 64\n", tok);
            return 2;
        }
        ++nt;
    }
    /* one run per effect set, backend and thread count; the scalar path is
     * single-threaded, so it runs once, at 1 thread */
    sph_backend be[MAX_BACKENDS];
    const char *be_name[MAX_BACKENDS];
    int thr[MAX_BACKENDS], fx[MAX_BACKENDS];
    sph_solver sol[MAX_BACKENDS];
    int nb = 0;
    char list[128];
    for (int e = 0; e < n_effect_sets; ++e) {
        snprintf(list, sizeof list, "%s", backends_arg);
        for (char *tok = strtok(list, ","); tok; tok = strtok(NULL, ",")) {
            sph_backend kind;
            if (!parse_backend(tok, &kind)) {
                fprintf(stderr, "sph_bench: unknown backend %s\n", tok);
                return 2;
            }
            for (int k = 0; k < nt && nb < MAX_BACKENDS; ++k) {
                if (kind == SPH_BACKEND_SCALAR && k > 0) break;
                for (int q = 0; q < ns && nb < MAX_BACKENDS; ++q) {
                    be[nb] = kind;
                    be_name[nb] = tok; /* into list, which every set refills with the same text */
                    thr[nb] = kind == SPH_BACKEND_SCALAR ? 1 : thread_list[k];
                    sol[nb] = solver_list[q];
                    fx[nb++] = e;
                }
            }
        }
    }
    sph_world *w[MAX_BACKENDS] = {NULL};
    uint32_t count[MAX_BACKENDS] = {0}, capacity[MAX_BACKENDS] = {0};
    double build_first[MAX_BACKENDS] = {0}, build_cached[MAX_BACKENDS] = {0};
    for (int b = 0; b < nb; ++b) {
        const solver_opts so = {sol[b],
                                tolerance,
                                stiffness,
                                frames > 0,
                                (sph_quality)quality,
                                (uint32_t)substeps,
                                (uint32_t)iterations,
                                courant,
                                budget,
                                warm,
                                relaxation,
                                chebyshev,
                                coarse,
                                max_dt};
        sph_status st = build(sc, n, be[b], effect_sets[fx[b]], thr[b], &so, &w[b], &count[b], &capacity[b]);
        if (st != SPH_OK) {
            fprintf(stderr, "sph_bench: backend %s: %s\n", be_name[b], sph_status_string(st));
            return 1;
        }
        if (sph_world_backend(w[b]) == SPH_BACKEND_OPENCL) {
            sph_stats s0;
            sph_world_get_stats(w[b], &s0);
            build_first[b] = s0.program_build_seconds;
            sph_world *again = NULL; /* same options: the in-process cache */
            uint32_t c2 = 0, cap2 = 0;
            if (build(sc, 128, be[b], effect_sets[fx[b]], thr[b], &so, &again, &c2, &cap2) == SPH_OK) {
                sph_world_get_stats(again, &s0);
                build_cached[b] = s0.program_build_seconds;
                sph_world_destroy(again);
            }
        }
    }
    budget_printed = budget;
    if (frames > 0) return run_realtime(sc, w, be_name, sol, thr, count, nb, frames, json);
    double *t[MAX_BACKENDS], pass[MAX_BACKENDS][SPH_PASS_COUNT];
    double kern[MAX_BACKENDS][SPH_MAX_DEVICE_KERNELS];
    const char *kern_name[MAX_BACKENDS][SPH_MAX_DEVICE_KERNELS];
    uint32_t kern_count[MAX_BACKENDS] = {0};
    memset(kern, 0, sizeof kern);
    float neighbors[MAX_BACKENDS] = {0}, max_err[MAX_BACKENDS] = {0};
    memset(pass, 0, sizeof pass);
    for (int b = 0; b < nb; ++b) t[b] = (double *)malloc(sizeof(double) * (size_t)steps);
    const float dt = 1e-5f; /* under every limit of these scenes: exactly one substep */
    for (int s = -warmup; s < steps; ++s)
        for (int b = 0; b < nb; ++b) { /* alternate backends step by step */
            double t0 = now_s();
            sph_status st = sph_world_step(w[b], dt);
            double el = now_s() - t0;
            if (st != SPH_OK) {
                fprintf(stderr, "sph_bench: step: %s\n", sph_status_string(st));
                return 1;
            }
            if (s < 0) continue;
            t[b][s] = el;
            sph_stats stt;
            sph_world_get_stats(w[b], &stt);
            for (int p = 0; p < SPH_PASS_COUNT; ++p) pass[b][p] += stt.pass_seconds[p] / steps;
            kern_count[b] = stt.device_kernel_count;
            for (uint32_t k = 0; k < stt.device_kernel_count; ++k) {
                kern_name[b][k] = stt.device_kernel_names[k];
                kern[b][k] += stt.device_kernel_seconds[k] / steps;
            }
            neighbors[b] = stt.mean_neighbors;
            if (stt.max_density_error > max_err[b]) max_err[b] = stt.max_density_error;
        }
    double med[MAX_BACKENDS];
    for (int b = 0; b < nb; ++b) {
        med[b] = median(t[b], steps);
        const double ms = 1e3 * med[b], ns = 1e9 * med[b] / count[b];
        if (json) {
            printf("{\"scene\":\"%s\",\"dim\":%d,\"n\":%u,\"backend\":\"%s\",\"solver\":\"%s\","
                   "\"isa\":\"%s\",\"threads\":%d,\"effects\":\"%s\",\"steps\":%d,\"neighbors\":%.2f,"
                   "\"ms_per_step\":%.4f,\"ns_per_particle_step\":%.2f,\"max_density_error\":%.5f,"
                   "\"bytes_per_particle\":%.1f",
                   sc->name, sc->dim, (unsigned)count[b], be_name[b], solver_name(sol[b]),
                   sph_world_isa(w[b]), thr[b], effect_names[fx[b]], steps, (double)neighbors[b], ms, ns,
                   (double)max_err[b], (double)sph_world_memory_bytes(w[b]) / (double)capacity[b]);
            for (int p = 0; p < SPH_PASS_COUNT; ++p)
                printf(",\"ms_%s\":%.4f", sph_pass_name((sph_pass)p), 1e3 * pass[b][p]);
            if (kern_count[b])
                printf(",\"build_first_s\":%.4f,\"build_cached_s\":%.5f", build_first[b], build_cached[b]);
            for (uint32_t k = 0; k < kern_count[b]; ++k)
                printf(",\"k_%s\":%.4f", kern_name[b][k], 1e3 * kern[b][k]);
            printf("}\n");
        } else {
            printf(
                "%-7s %-7s %-5s %-6s T%d n %7u %s  %8.3f ms/step  %7.1f ns/particle/step  neighbours %.1f  ",
                sc->name, be_name[b], solver_name(sol[b]), sph_world_isa(w[b]), thr[b], (unsigned)count[b],
                effect_names[fx[b]], ms, ns, (double)neighbors[b]);
            for (int p = 0; p < SPH_PASS_COUNT; ++p)
                if (pass[b][p] > 0) printf(" %s %.2f", sph_pass_name((sph_pass)p), 1e3 * pass[b][p]);
            printf(" (ms, mean)\n");
            if (kern_count[b]) {
                printf("        %s: program build %.3f s first, %.5f s cached; device ms/step:", be_name[b],
                       build_first[b], build_cached[b]);
                for (uint32_t k = 0; k < kern_count[b]; ++k)
                    if (kern[b][k] > 0) printf(" %s %.3f", kern_name[b][k], 1e3 * kern[b][k]);
                printf("\n");
            }
        }
    }
    /* several effect sets: each set against the first on the same backend */
    for (int b = 0; b < nb && n_effect_sets > 1; ++b) {
        if (fx[b] == 0) continue;
        for (int a = 0; a < nb; ++a) {
            if (fx[a] != 0 || be[a] != be[b] || thr[a] != thr[b] || sol[a] != sol[b]) continue;
            if (json)
                printf("{\"ratio\":\"%s@%d %s/%s\",\"cost\":%.3f}\n", be_name[b], thr[b], effect_names[fx[b]],
                       effect_names[0], med[b] / med[a]);
            else
                printf("cost %s@%d %s over %s: %.2fx (ratio of medians)\n", be_name[b], thr[b],
                       effect_names[fx[b]], effect_names[0], med[b] / med[a]);
        }
    }
    for (int b = 1; b < nb && n_effect_sets == 1; ++b) {
        char la[64], lb[64];
        snprintf(la, sizeof la, nt > 1 ? "%s@%d" : "%s", be_name[0], thr[0]);
        snprintf(lb, sizeof lb, nt > 1 ? "%s@%d" : "%s", be_name[b], thr[b]);
        if (json)
            printf("{\"ratio\":\"%s/%s\",\"speedup\":%.3f}\n", la, lb, med[0] / med[b]);
        else
            printf("speedup %s over %s: %.2fx (ratio of medians)\n", lb, la, med[0] / med[b]);
        /* thread scaling: against the same backend's first thread count */
        for (int a = 1; a < b; ++a)
            if (be[a] == be[b] && thr[a] != thr[b] && (a == 1 || be[a - 1] != be[a])) {
                if (json)
                    printf("{\"ratio\":\"%s@%d/%s@%d\",\"speedup\":%.3f}\n", be_name[a], thr[a], be_name[b],
                           thr[b], med[a] / med[b]);
                else
                    printf("speedup %s@%d over %s@%d: %.2fx (ratio of medians)\n", be_name[b], thr[b],
                           be_name[a], thr[a], med[a] / med[b]);
            }
    }
    for (int b = 0; b < nb; ++b) {
        free(t[b]);
        sph_world_destroy(w[b]);
    }
    return 0;
}
