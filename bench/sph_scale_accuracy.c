/* SPDX-License-Identifier: MIT */
/* What accuracy costs at game scale (issue 25): the 2D cases of
 * docs/accuracy.md at 2k-64k particles, with every solver on the SIMD
 * backend at one thread, their cost per 1/60 s frame, and
 *   dam      the dam break against Koshizuka & Oka 1996 and Martin & Moyce
 *            1952 by the floor-contact front (bench/dam_front.h), with one
 *            declared time shift fitted at the finest resolution of the
 *            defaults and applied to every row
 *   wave     a standing wave in a periodic tank against the linear
 *            dispersion relation (bench/standing_wave.h)
 *   hydro    the hydrostatic pressure of a settled tank against
 *            rho0 g (H - y), with the terms that may bias it measured
 *   budget   the dam at 16k and 64k under def.frame_budget_ms
 * Writes its sections into DIR/accuracy.md, replacing those of an earlier
 * run (everything from the line "## At game scale" on).
 *
 *   sph_scale_accuracy [--full] [--out DIR] [--only CASE] [--commit HASH]
 *                      [--command TEXT]
 */
#define _POSIX_C_SOURCE 199309L
#include "sph.h"
#include "dam_front.h"
#include "koshizuka_oka.h"
#include "martin_moyce.h"
#include "standing_wave.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define MAX_PARTICLES 80000
#define MAX_FRAMES 400
#define SECTION_MARK "## At game scale"

static const double gravity = 9.81;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static float xbuf[3 * MAX_PARTICLES], pbuf[MAX_PARTICLES], rbuf[MAX_PARTICLES];
static double scratch[3 * MAX_PARTICLES];

static uint32_t query_positions(sph_world *w, int with_pressure)
{
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = xbuf;
    if (with_pressure) q.pressures = pbuf, q.densities = rbuf;
    q.capacity = MAX_PARTICLES;
    uint32_t n = 0;
    return sph_world_query(w, &q, &n) == SPH_OK ? n : 0;
}

/* The subsections, in the report's order; a run replaces those it made and
 * keeps the others (each names the command and commit that made it). */
static const char *const subsection_titles[] = {"### Dam break, reference-grade",
                                                "### Standing wave against the dispersion relation",
                                                "### Hydrostatic pressure", "### Frame budget"};
enum { SUBSECTIONS = 4 };

/* "Made by ..." under each subsection's title (main sets it). */
static char provenance[600];

static void subsection(FILE *md, int which)
{
    fprintf(md, "%s\n\n%s\n\n", subsection_titles[which], provenance);
}

/* ---- the solvers ---------------------------------------------------------- */

typedef struct solver_row {
    const char *label;
    sph_quality quality; /* CUSTOM: the default def with `solver` */
    sph_solver solver;
} solver_row;

static const solver_row solvers[] = {
    {"PBF (defaults)", SPH_QUALITY_CUSTOM, SPH_SOLVER_PBF},
    {"DFSPH", SPH_QUALITY_CUSTOM, SPH_SOLVER_DFSPH},
    {"WCSPH FAST", SPH_QUALITY_FAST, SPH_SOLVER_WCSPH},
    {"WCSPH BALANCED", SPH_QUALITY_BALANCED, SPH_SOLVER_WCSPH},
    {"WCSPH ACCURATE", SPH_QUALITY_ACCURATE, SPH_SOLVER_WCSPH},
};
enum { SOLVERS = sizeof solvers / sizeof solvers[0] };

/* The library's def for the row (a preset through sph_world_def_quality),
 * SIMD at one thread, room for n particles and the walls. */
static sph_world_def row_def(const solver_row *s, float dx, uint32_t n)
{
    sph_world_def d =
        s->quality == SPH_QUALITY_CUSTOM ? sph_world_def_default() : sph_world_def_quality(s->quality);
    if (s->quality == SPH_QUALITY_CUSTOM) d.solver = s->solver;
    d.dim = 2;
    d.particle_spacing = dx;
    d.backend = SPH_BACKEND_SIMD;
    d.worker_count = 1;
    d.particle_capacity = n + n / 5 + 64;
    d.boundary_capacity = 200000;
    d.max_substeps = 1000000; /* a 1/60 s frame of WCSPH at 64k needs over a hundred */
    d.logger.min_level = SPH_LOG_ERROR;
    return d;
}

typedef struct run_cost {
    double step_seconds; /* wall time in sph_world_step */
    int frames;
    uint64_t substeps;
    int failed;
} run_cost;

static int step_frame(sph_world *w, run_cost *c)
{
    const double t0 = now_s();
    const sph_status st = sph_world_step(w, 1.0f / 60.0f);
    c->step_seconds += now_s() - t0;
    if (st != SPH_OK) return c->failed = 1, 0;
    sph_stats s;
    sph_world_get_stats(w, &s);
    c->substeps += s.substeps;
    if (s.dt_dropped > 0.0f) return c->failed = 1, 0; /* simulated time lost: not the same run */
    ++c->frames;
    return 1;
}

static double ms_per_frame(const run_cost *c) { return c->frames ? 1e3 * c->step_seconds / c->frames : 0.0; }

/* ---- dam break ------------------------------------------------------------- */

/* Column L x 2L in a tank 4L wide and 3L high (bench/sph_bench.c's dam2d). */
static const double dam_L = 0.5;
/* T = t sqrt(2 g / L), as Koshizuka & Oka and Martin & Moyce (koshizuka_oka.h). */
static double dam_T_scale(void) { return sqrt(2.0 * gravity / dam_L); }
/* The fitted shift may be up to this (s) either way; the run goes that far past T = 3. */
static const double max_shift = 0.1;

typedef struct dam_run {
    uint32_t particles, target;
    float dx;
    int frames;
    double t[MAX_FRAMES + 1], contact[MAX_FRAMES + 1], foremost[MAX_FRAMES + 1], wall[MAX_FRAMES + 1];
    double compression_sum; /* over frames, of the mean over particles of max(0, rho / rho0 - 1) */
    run_cost cost;
} dam_run;

/* The mean over particles of max(0, rho / rho0 - 1), from the last query:
 * the compression every solver can be compared by (a free surface's
 * missing neighbours read below rho0 and are not error). */
static double mean_compression(uint32_t n, double rho0)
{
    double sum = 0.0;
    for (uint32_t i = 0; i < n; ++i) sum += rbuf[i] > rho0 ? rbuf[i] / rho0 - 1.0 : 0.0;
    return n ? sum / n : 0.0;
}

static void dam_world(const sph_world_def *d, sph_world **w, uint32_t *count)
{
    *w = NULL;
    if (sph_world_create(d, w) != SPH_OK) return;
    const float L = (float)dam_L, tmin[3] = {0, 0, 0}, tmax[3] = {4 * L, 3 * L, 0}, cmax[3] = {L, 2 * L, 0};
    if (sph_world_add_boundary_box(*w, tmin, tmax, d->particle_spacing, SPH_BOX_CLOSED, NULL) != SPH_OK ||
        sph_world_add_box(*w, tmin, cmax, NULL, count) != SPH_OK) {
        sph_world_destroy(*w);
        *w = NULL;
    }
}

static float dam_spacing(uint32_t n) { return (float)sqrt(2.0 * dam_L * dam_L / n); }

/* Runs the dam to T = 3 + the largest shift, recording the fronts each frame. */
static void run_dam(const sph_world_def *d, uint32_t target, dam_run *r)
{
    memset(r, 0, sizeof *r);
    r->target = target;
    r->dx = d->particle_spacing;
    sph_world *w;
    dam_world(d, &w, &r->particles);
    if (!w) {
        r->cost.failed = 1;
        return;
    }
    const double t_end = 3.0 / dam_T_scale() + max_shift;
    r->t[0] = 0.0, r->contact[0] = r->foremost[0] = dam_L, r->wall[0] = 2.0 * dam_L;
    while (r->frames < MAX_FRAMES && r->t[r->frames] < t_end && step_frame(w, &r->cost)) {
        const uint32_t n = query_positions(w, 1);
        r->compression_sum += mean_compression(n, d->rest_density);
        const dam_front f = dam_front_measure(xbuf, n, 0.0, 0.0, r->dx, scratch);
        ++r->frames;
        r->t[r->frames] = r->frames / 60.0;
        r->contact[r->frames] = f.contact, r->foremost[r->frames] = f.foremost,
        r->wall[r->frames] = f.wall_height;
    }
    sph_world_destroy(w);
}

/* The recorded series at time t (linear between frames). */
static double at_time(const dam_run *r, const double *v, double t)
{
    if (t <= 0.0) return v[0];
    const int i = (int)(t * 60.0);
    if (i >= r->frames) return v[r->frames];
    const double s = t * 60.0 - i;
    return v[i] + s * (v[i + 1] - v[i]);
}

/* RMS of (Z - Z_ref) / Z_ref over T in [T0, 3] (every 0.01), the
 * simulation read at t = T / scale + shift: shift > 0 says the experiment's
 * clock started `shift` after the simulation's. */
static double dam_error(const dam_run *r, const double *v, double shift, int martin_moyce)
{
    const double T0 = martin_moyce ? mm_T[0] : 0.5;
    double se = 0.0;
    int m = 0;
    for (double T = T0; T <= 3.0 + 1e-9; T += 0.01) {
        const double z = at_time(r, v, T / dam_T_scale() + shift) / dam_L,
                     ref = martin_moyce ? mm_at(T) : ko_at(T);
        se += (z - ref) * (z - ref) / (ref * ref);
        ++m;
    }
    return sqrt(se / m);
}

/* The shift in [-max_shift, max_shift] (0.5 ms steps) that minimises the
 * floor-contact front's error against Koshizuka & Oka. */
static double fit_shift(const dam_run *r)
{
    double best = 0.0, best_e = 1e30;
    for (double s = -max_shift; s <= max_shift + 1e-9; s += 0.0005) {
        const double e = dam_error(r, r->contact, s, 0);
        if (e < best_e) best_e = e, best = s;
    }
    return best;
}

static dam_run dam_runs[SOLVERS][5];

static void dam_case(FILE *md, const uint32_t *sizes, int nsizes, int full)
{
    /* the slow solvers stop at 8k in the quick run and at 32k in the full one */
    const int slow = full ? 3 : 2, max_size_index[SOLVERS] = {nsizes, slow, slow, slow, slow};
    for (int s = 0; s < SOLVERS; ++s)
        for (int i = 0; i < nsizes && i < max_size_index[s]; ++i) {
            const sph_world_def d = row_def(&solvers[s], dam_spacing(sizes[i]), sizes[i]);
            run_dam(&d, sizes[i], &dam_runs[s][i]);
            printf("dam %-15s %6u particles: %d frames, %.1f ms a frame%s\n", solvers[s].label,
                   dam_runs[s][i].particles, dam_runs[s][i].frames, ms_per_frame(&dam_runs[s][i].cost),
                   dam_runs[s][i].cost.failed ? " FAILED" : "");
            fflush(stdout);
        }
    int finest = 0;
    for (int i = 0; i < nsizes; ++i)
        if (dam_runs[0][i].frames) finest = i;
    const double shift = fit_shift(&dam_runs[0][finest]), scale = dam_T_scale();
    subsection(md, 0);
    fprintf(
        md,
        "Column L x 2L, L = 0.5 m, in a tank 4L wide (bench/sph_bench.c's dam2d), 1/60 s frames, "
        "SIMD at one thread. The front is the floor-contact front (bench/dam_front.h: the largest x of the "
        "particles within 2 spacings of the floor that have at least 3 others within 2 spacings); the "
        "foremost particle is the second figure. Errors: RMS of (Z - Z_ref) / Z_ref, T = t sqrt(2 g / L), "
        "over T in [0.5, 3] against Koshizuka & Oka 1996 (K&O) and T in [0.849, 3] against Martin & Moyce "
        "1952 (M&M; their table starts at 0.849); the references' tables are in docs/validation.md. Mean "
        "compression: the mean over particles of max(0, rho / rho0 - 1) (the queried densities), averaged "
        "over the frames.\n\n"
        "**Declared time origin:** one shift, fitted once to the floor-contact front of the finest "
        "defaults row (%u particles) against K&O and applied to every row: the experiment's t = 0 is the "
        "simulation's t = %+.4f s (T %+.3f). Raw errors use no shift.\n\n"
        "| solver | particles | substeps/frame | ms/frame | s wall per simulated s | K&O raw | K&O shifted "
        "| M&M raw | M&M shifted | foremost: K&O raw / shifted | mean compression |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n",
        dam_runs[0][finest].particles, shift, shift * scale);
    for (int s = 0; s < SOLVERS; ++s)
        for (int i = 0; i < nsizes; ++i) {
            const dam_run *r = &dam_runs[s][i];
            if (!r->particles && !r->cost.failed) continue;
            if (r->cost.failed && r->t[r->frames] < 3.0 / scale + shift) {
                fprintf(md, "| %s | %u | - | - | - | failed at t %.3f s | | | | | |\n", solvers[s].label,
                        r->particles, r->t[r->frames]);
                continue;
            }
            const double msf = ms_per_frame(&r->cost);
            fprintf(
                md,
                "| %s | %u | %.1f | %.1f | %.2f | %.1f %% | %.1f %% | %.1f %% | %.1f %% | %.1f / %.1f %% | "
                "%.1f %% |\n",
                solvers[s].label, r->particles, (double)r->cost.substeps / r->cost.frames, msf, msf * 60e-3,
                100 * dam_error(r, r->contact, 0.0, 0), 100 * dam_error(r, r->contact, shift, 0),
                100 * dam_error(r, r->contact, 0.0, 1), 100 * dam_error(r, r->contact, shift, 1),
                100 * dam_error(r, r->foremost, 0.0, 0), 100 * dam_error(r, r->foremost, shift, 0),
                100.0 * r->compression_sum / r->frames);
        }
    /* the front itself, for the finest defaults row, against both references */
    const dam_run *r = &dam_runs[0][finest];
    fprintf(md,
            "\nThe finest defaults row's front (Z = x / L) against the references at their own T (the "
            "simulation read at t = T / sqrt(2 g / L) + shift), and the water's height at the left wall "
            "(bench/dam_front.h) over L:\n\n| T | K&O | floor contact raw | shifted | M&M | foremost raw | "
            "wall height / L raw |\n|---|---|---|---|---|---|---|\n");
    for (int k = 1; k < 9; ++k) {
        const double T = ko_T[k];
        char mm[16] = "-";
        if (T >= mm_T[0] && T <= mm_T[MM_POINTS - 1]) snprintf(mm, sizeof mm, "%.3f", mm_at(T));
        fprintf(md, "| %.3f | %.3f | %.3f | %.3f | %s | %.3f | %.3f |\n", T, ko_Z[k],
                at_time(r, r->contact, T / scale) / dam_L, at_time(r, r->contact, T / scale + shift) / dam_L,
                mm, at_time(r, r->foremost, T / scale) / dam_L, at_time(r, r->wall, T / scale) / dam_L);
    }
    fprintf(md, "\nThe residual water height at the left wall is measured (above) but not compared: the "
                "reference data the project holds (docs/validation.md) has only the two fronts.\n\n");
}

/* ---- the frame budget ------------------------------------------------------ */

typedef struct budget_result {
    dam_run run;
    double median_ms, worst_ms, mean_compression;
    double substeps, iterations;
} budget_result;

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static budget_result budget_runs[2][5];

/* PBF with def.frame_budget_ms: the dam to T = 3 + the largest shift, the
 * frame times and what the budget chose. */
static void run_budget(uint32_t target, float budget_ms, budget_result *b)
{
    memset(b, 0, sizeof *b);
    sph_world_def d = row_def(&solvers[0], dam_spacing(target), target);
    d.frame_budget_ms = budget_ms;
    dam_run *r = &b->run;
    r->target = target, r->dx = d.particle_spacing;
    sph_world *w;
    dam_world(&d, &w, &r->particles);
    if (!w) {
        r->cost.failed = 1;
        return;
    }
    static double frame_ms[MAX_FRAMES];
    const double t_end = 3.0 / dam_T_scale() + max_shift;
    r->t[0] = 0.0, r->contact[0] = r->foremost[0] = dam_L;
    uint64_t iterations = 0;
    while (r->frames < MAX_FRAMES && r->t[r->frames] < t_end) {
        const double before = r->cost.step_seconds;
        if (!step_frame(w, &r->cost)) break;
        frame_ms[r->frames] = 1e3 * (r->cost.step_seconds - before);
        sph_stats s;
        sph_world_get_stats(w, &s);
        iterations += s.density_iterations;
        const uint32_t n = query_positions(w, 1);
        r->compression_sum += mean_compression(n, d.rest_density);
        const dam_front f = dam_front_measure(xbuf, n, 0.0, 0.0, r->dx, scratch);
        ++r->frames;
        r->t[r->frames] = r->frames / 60.0;
        r->contact[r->frames] = f.contact, r->foremost[r->frames] = f.foremost;
    }
    sph_world_destroy(w);
    if (!r->frames) return;
    b->mean_compression = r->compression_sum / r->frames;
    b->substeps = (double)r->cost.substeps / r->frames;
    b->iterations = r->cost.substeps ? (double)iterations / r->cost.substeps : 0.0;
    qsort(frame_ms, r->frames, sizeof(double), cmp_double);
    b->median_ms = frame_ms[r->frames / 2];
    b->worst_ms = frame_ms[r->frames - 1];
}

/* The other solvers' cost of a frame at n particles (the first 6 frames of
 * the dam, the column's fall): what decides whether they fit a budget. */
static double other_solver_ms(const solver_row *s, uint32_t n)
{
    const sph_world_def d = row_def(s, dam_spacing(n), n);
    sph_world *w;
    uint32_t count;
    dam_world(&d, &w, &count);
    if (!w) return -1.0;
    run_cost c;
    memset(&c, 0, sizeof c);
    for (int f = 0; f < 6 && step_frame(w, &c);) ++f;
    sph_world_destroy(w);
    return c.failed ? -1.0 : ms_per_frame(&c);
}

static void budget_case(FILE *md, double shift, int full)
{
    const uint32_t sizes[2] = {16000, 64000};
    const float budgets[5] = {2, 4, 8, 16, 0};
    const int nsizes = full ? 2 : 1;
    subsection(md, 3);
    fprintf(
        md,
        "The dam break (as above) with PBF at its defaults and def.frame_budget_ms (0: no budget), SIMD at "
        "one thread; the front's error against K&O, raw and with the declared shift (%+.4f s); mean "
        "compression as in the dam table; the median and worst frame's "
        "wall ms; the substeps a frame and iterations a substep the budget chose (means).\n\n"
        "| particles | budget ms | median ms | held | worst ms | substeps/frame | iterations/substep | mean "
        "compression | K&O raw | K&O shifted |\n|---|---|---|---|---|---|---|---|---|---|\n",
        shift);
    for (int i = 0; i < nsizes; ++i)
        for (int k = 0; k < 5; ++k) {
            budget_result *b = &budget_runs[i][k];
            run_budget(sizes[i], budgets[k], b);
            printf("budget %u particles %.0f ms: median %.1f ms\n", b->run.particles, (double)budgets[k],
                   b->median_ms);
            fflush(stdout);
            if (b->run.cost.failed) {
                fprintf(md, "| %u | %.0f | failed | | | | | | | |\n", b->run.particles, (double)budgets[k]);
                continue;
            }
            char budget_text[16] = "none";
            if (budgets[k] > 0) snprintf(budget_text, sizeof budget_text, "%.0f", (double)budgets[k]);
            const char *held = budgets[k] <= 0 ? "-" : b->median_ms <= budgets[k] ? "yes" : "no";
            fprintf(md, "| %u | %s | %.1f | %s | %.1f | %.2f | %.2f | %.2f %% | %.1f %% | %.1f %% |\n",
                    b->run.particles, budget_text, b->median_ms, held, b->worst_ms, b->substeps,
                    b->iterations, 100.0 * b->mean_compression,
                    100 * dam_error(&b->run, b->run.contact, 0.0, 0),
                    100 * dam_error(&b->run, b->run.contact, shift, 0));
        }
    fprintf(md,
            "\nHeld: the median frame within the budget. The other solvers have no budget: their cost of a "
            "frame (mean of the first 6 frames of the same dam, SIMD, one thread; the column's fall, cheaper "
            "than the splash after it, so a lower bound) against the budgets:\n\n| solver | particles | "
            "ms/frame | fits 2 / 4 / 8 / "
            "16 ms |\n|---|---|---|---|\n");
    for (int s = 1; s < SOLVERS; ++s)
        for (int i = 0; i < nsizes; ++i) {
            const double ms = other_solver_ms(&solvers[s], sizes[i]);
            printf("budget %s %u: %.1f ms a frame\n", solvers[s].label, sizes[i], ms);
            fflush(stdout);
            if (ms < 0.0) {
                fprintf(md, "| %s | %u | failed | |\n", solvers[s].label, sizes[i]);
                continue;
            }
            fprintf(md, "| %s | %u | %.0f | %s / %s / %s / %s |\n", solvers[s].label, sizes[i], ms,
                    ms <= 2 ? "yes" : "no", ms <= 4 ? "yes" : "no", ms <= 8 ? "yes" : "no",
                    ms <= 16 ? "yes" : "no");
        }
    fprintf(md, "\n");
}

/* ---- standing wave --------------------------------------------------------- */

typedef struct wave_result {
    uint32_t particles;
    double period, period_mode, theory, amplitude_ratio, compression_sum;
    int crossings;
    run_cost cost;
} wave_result;

/* The wave of bench/standing_wave.h at `cells` spacings a wavelength: a
 * wavelength of 0.5 m, 0.25 m deep, amplitude 0.0125 m (a k = 0.16), for
 * four periods. Measured: the period of eta(0) - eta(lambda / 2) (the two
 * antinodes; their difference cancels a drift of the mean level), and of
 * the wave's Fourier mode sum y_i cos(k x_i) over every particle. */
static wave_result run_wave(const solver_row *s, int cells, uint32_t substeps, int scorr_off)
{
    wave_result r;
    memset(&r, 0, sizeof r);
    const standing_wave sw = {0.5f, 0.25f, 0.0125f};
    const float dx = sw.wavelength / cells;
    static float lattice[2 * MAX_PARTICLES];
    const uint32_t n0 = standing_wave_lattice(&sw, dx, lattice);
    sph_world_def d = row_def(s, dx, n0);
    d.substeps = substeps; /* PBF: 0 = adaptive (the default) */
    if (scorr_off) d.pbf_scorr = 0.0f;
    d.periodic[0] = 1;
    d.domain_min[0] = 0.0f, d.domain_max[0] = sw.wavelength;
    d.domain_min[1] = -1.0f, d.domain_max[1] = 2.0f;
    sph_world *w = NULL;
    const float lo[3] = {0, 0, 0}, hi[3] = {sw.wavelength, 4 * sw.depth, 0};
    if (sph_world_create(&d, &w) != SPH_OK ||
        sph_world_add_boundary_box(w, lo, hi, dx, SPH_BOX_OPEN_TOP, NULL) != SPH_OK ||
        sph_world_add_particles(w, n0, lattice, NULL, NULL) != SPH_OK) {
        if (w) sph_world_destroy(w);
        r.cost.failed = 1;
        return r;
    }
    r.particles = sph_world_particle_count(w);
    r.theory = standing_wave_period(&sw, gravity);
    const double k = 2.0 * STUDY_PI / sw.wavelength;
    const int frames = (int)(4.0 * r.theory * 60.0) + 1;
    static double t[MAX_FRAMES + 1], diff[MAX_FRAMES + 1], mode[MAX_FRAMES + 1];
    int m = 0;
    double first_amp = 0.0, last_amp = 0.0;
    for (int f = 0; f <= frames && f <= MAX_FRAMES; ++f) {
        if (f > 0 && !step_frame(w, &r.cost)) break;
        const uint32_t n = query_positions(w, 1);
        if (f > 0) r.compression_sum += mean_compression(n, d.rest_density);
        t[m] = f / 60.0;
        diff[m] = standing_wave_elevation(&sw, xbuf, n, dx, 0.0) -
                  standing_wave_elevation(&sw, xbuf, n, dx, 0.5 * sw.wavelength);
        double sum = 0.0;
        for (uint32_t i = 0; i < n; ++i) sum += xbuf[2 * i + 1] * cos(k * xbuf[2 * i]);
        mode[m] = sum / (n ? n : 1);
        if (t[m] < r.theory) first_amp = fmax(first_amp, fabs(diff[m]));
        if (t[m] > 3.0 * r.theory) last_amp = fmax(last_amp, fabs(diff[m]));
        ++m;
    }
    sph_world_destroy(w);
    int c2;
    r.period = signal_period(t, diff, m, &r.crossings);
    r.period_mode = signal_period(t, mode, m, &c2);
    r.amplitude_ratio = first_amp > 0.0 ? last_amp / first_amp : 0.0;
    return r;
}

static void wave_case(FILE *md, int full)
{
    const int cells[] = {40, 80, 160};
    const int ncells = full ? 3 : 2;
    const standing_wave sw = {0.5f, 0.25f, 0.0125f};
    subsection(md, 1);
    fprintf(
        md,
        "A wavelength of 0.5 m in a tank periodic in x, 0.25 m deep (k H = pi), amplitude 0.0125 m (a k = "
        "0.16), over a floor of boundary samples, started at rest from the linear theory's displacement "
        "(bench/standing_wave.h); 1/60 s frames for four periods, SIMD at one thread. Theory: omega^2 = g k "
        "tanh(k H) (Lamb, Hydrodynamics, 1932, sec. 228): period %.4f s. Measured: the period of the "
        "elevation difference of the two antinodes (x = 0 and lambda / 2) from its zero crossings, and of "
        "the Fourier mode sum y_i cos(k x_i); decay: the largest |difference| in the fourth period over "
        "that in the first; mean compression as in the dam table. The coarse projection of PBF does not "
        "run on a periodic axis (sph.h, pbf_coarse), so PBF's deep water here rests on its Jacobi iterations "
        "alone. Other PBF rows: without its artificial pressure (def.pbf_scorr 0), and at 8 fixed "
        "substeps a frame (def.substeps).\n\n"
        "| solver | spacings a wavelength | particles | ms/frame | period s | error | crossings | mode "
        "period error | amplitude ratio, 4th / 1st period | mean compression |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n",
        standing_wave_period(&sw, gravity));
    /* s_corr (def.pbf_scorr), PBF's artificial pressure, is a position
     * correction each substep: it acts as a surface tension that grows with
     * the substeps a frame, and raises omega (capillary-gravity waves:
     * omega^2 = g k + sigma k^3 / rho, Lamb 1932 sec. 266) */
    static const struct {
        const char *label;
        int solver;
        uint32_t substeps;
        int scorr_off;
    } rows[] = {{"PBF (defaults)", 0, 0, 0},
                {"PBF, s_corr 0", 0, 0, 1},
                {"PBF, 8 substeps", 0, 8, 0},
                {"PBF, 8 substeps, s_corr 0", 0, 8, 1},
                {"WCSPH BALANCED", 3, 0, 0}};
    for (int q = 0; q < (int)(sizeof rows / sizeof rows[0]); ++q)
        for (int i = 0; i < ncells; ++i) {
            const wave_result r =
                run_wave(&solvers[rows[q].solver], cells[i], rows[q].substeps, rows[q].scorr_off);
            printf("wave %-15s %d cells: period %.4f (theory %.4f)%s\n", rows[q].label, cells[i], r.period,
                   r.theory, r.cost.failed ? " FAILED" : "");
            fflush(stdout);
            if (r.cost.failed || r.period <= 0.0) {
                fprintf(md, "| %s | %d | %u | - | failed | | | | | |\n", rows[q].label, cells[i],
                        r.particles);
                continue;
            }
            fprintf(md, "| %s | %d | %u | %.1f | %.4f | %+.2f %% | %d | %+.2f %% | %.2f | %.2f %% |\n",
                    rows[q].label, cells[i], r.particles, ms_per_frame(&r.cost), r.period,
                    100.0 * (r.period / r.theory - 1.0), r.crossings,
                    100.0 * (r.period_mode / r.theory - 1.0), r.amplitude_ratio,
                    100.0 * r.compression_sum / (r.cost.frames ? r.cost.frames : 1));
        }
    fprintf(md, "\n");
}

/* ---- hydrostatic pressure ------------------------------------------------- */

/* The 2D Wendland C2 kernel (Wendland 1995; the library's default, support
 * radius h): W = 7 / (pi h^2) (1 - q)^4 (1 + 4 q), dW/dr = -140 / (pi h^2) q
 * (1 - q)^3 / h. */
static double wendland2d(double r, double h)
{
    const double q = r / h;
    return q >= 1.0 ? 0.0 : 7.0 / (STUDY_PI * h * h) * pow(1.0 - q, 4) * (1.0 + 4.0 * q);
}
static double wendland2d_dr(double r, double h)
{
    const double q = r / h;
    return q >= 1.0 ? 0.0 : -140.0 / (STUDY_PI * h * h * h) * q * pow(1.0 - q, 3);
}

/* On the square lattice of spacing 1 at h = ratio spacings, the two sums
 * the pressure depends on: the density sum dx^2 sum_j W_ij (1 for an exact
 * kernel; the fluid then rests compressed or stretched by its inverse), and
 * the gradient's normalisation -dx^2 sum_j y_ij dW/dy_ij (1 for an exact
 * gradient of a linear field: the symmetric pressure force of a field
 * p = rho0 g d is rho0 g times it, so the field that holds the fluid up is
 * rho0 g d over it). */
static void lattice_sums(double ratio, double *density_sum, double *gradient_sum)
{
    const int R = (int)ceil(ratio) + 1;
    double s = 0.0, gsum = 0.0;
    for (int i = -R; i <= R; ++i)
        for (int j = -R; j <= R; ++j) {
            const double r = sqrt((double)(i * i + j * j));
            s += wendland2d(r, ratio);
            if (r > 0.0) gsum += j * wendland2d_dr(r, ratio) * j / r;
        }
    *density_sum = s;
    *gradient_sum = -gsum;
}

/* The symmetric SPH pressure acceleration (Monaghan 1992, Annu. Rev.
 * Astron. Astrophys. 30, eq. 3.3; the library's WCSPH form,
 * src/sph_passes_scalar.c, sph_pressure_one)
 *     a_i = -sum_j m (p_i / rho_i^2 + p_j / rho_j^2) grad W_ij
 * evaluated on the particles of the last query (positions, densities) for
 * the interior ones (a support radius from surface, floor and walls, so
 * only fluid neighbours), with p_j the exact rho0 g d_j and with the
 * solver's own p_j. Adds to sums[0], sums[1] the upward a_y / g of each
 * particle (what the discrete operator makes of the exact field, 1 if it
 * were consistent; and the balance the solver holds, 1 at rest) and to
 * sums[2] the count. order: scratch for n indices. */
static const float *sort_x;
static int cmp_by_x(const void *a, const void *b)
{
    const float x = sort_x[2 * *(const uint32_t *)a], y = sort_x[2 * *(const uint32_t *)b];
    return (x > y) - (x < y);
}

static void pressure_operator(uint32_t n, double h, double mass, double surface, double rho0, double width,
                              uint32_t *order, double sums[3])
{
    for (uint32_t i = 0; i < n; ++i) order[i] = i;
    sort_x = xbuf;
    qsort(order, n, sizeof *order, cmp_by_x);
    for (uint32_t a = 0; a < n; ++a) {
        const uint32_t i = order[a];
        const double xi = xbuf[2 * i], yi = xbuf[2 * i + 1], di = surface - yi;
        if (di < h || yi < h || xi < h || width - xi < h) continue;
        const double ri = rbuf[i], pi_exact = rho0 * gravity * di, pi_solver = pbuf[i];
        double ae = 0.0, as = 0.0;
        uint32_t b0 = a;
        while (b0 > 0 && xi - xbuf[2 * order[b0 - 1]] < h) --b0;
        for (uint32_t b = b0; b < n && xbuf[2 * order[b]] - xi < h; ++b) {
            const uint32_t j = order[b];
            const double ex = xi - xbuf[2 * j], ey = yi - xbuf[2 * j + 1], r = sqrt(ex * ex + ey * ey);
            if (j == i || r >= h) continue;
            const double rj = rbuf[j], dj = surface - xbuf[2 * j + 1], gy = wendland2d_dr(r, h) * ey / r;
            ae -= mass * (pi_exact / (ri * ri) + rho0 * gravity * dj / (rj * rj)) * gy;
            as -= mass * (pi_solver / (ri * ri) + pbuf[j] / (rj * rj)) * gy;
        }
        sums[0] += ae / gravity, sums[1] += as / gravity, sums[2] += 1.0;
        sums[3] += pi_solver, sums[4] += pi_exact;
    }
}

typedef struct hydro_result {
    uint32_t particles;
    double rms_interior, rms_all, slope, offset, mean_density_error, density_rms;
    double operator_exact, operator_solver, interior_ratio;
    double h_ratio;
    run_cost cost;
} hydro_result;

/* A tank 0.5 m wide with water 0.5 m deep (at rest on a lattice) settles
 * for 2 s; over the last 0.5 s the pressure (what the solver reports: the
 * EOS's k (rho - rho0) for WCSPH, the multipliers' -rho0 lambda / dt^2 for
 * PBF, DFSPH's solve) is averaged in depth bins of 2 spacings below the
 * surface (the top particle + half a spacing). Errors are RMS over bins of
 * (p - rho0 g d) / (rho0 g H), over the interior (d and y at least a
 * support radius) and over every bin; slope and offset: the least-squares
 * line p / (rho0 g H) = slope d / H + offset through the interior bins;
 * also the mean of (rho - rho0) / rho0 and the RMS over bins of the
 * density's departure from the EOS's hydrostatic rho0 (1 + g d / k) where
 * the solver has an EOS. */
/* A row of the hydrostatic table: a solver and the knob it changes to
 * find where a bias comes from. */
typedef struct hydro_row {
    const char *label;
    int solver;            /* index in solvers[] */
    int coarse_off;        /* PBF: def.pbf_coarse = 0 */
    float stiffness_scale; /* WCSPH: k (and c0^2) times this; 0 = keep */
    int coarsest_only;     /* 1: only the coarsest resolution */
} hydro_row;

static hydro_result run_hydro(const hydro_row *row, int cells)
{
    const solver_row *s = &solvers[row->solver];
    hydro_result r;
    memset(&r, 0, sizeof r);
    const double W = 0.5, H = 0.5;
    const float dx = (float)(H / cells);
    sph_world_def d = row_def(s, dx, (uint32_t)(cells * cells));
    if (row->coarse_off) d.pbf_coarse = 0.0f;
    if (row->stiffness_scale > 0.0f) {
        d.quality = SPH_QUALITY_CUSTOM; /* the preset's knobs are in d already: keep the changed k */
        d.stiffness *= row->stiffness_scale;
        d.sound_speed = sqrtf(d.stiffness);
    }
    sph_world *w = NULL;
    const float lo[3] = {0, 0, 0}, tank[3] = {(float)W, (float)(1.5 * H), 0},
                water[3] = {(float)W, (float)H, 0};
    if (sph_world_create(&d, &w) != SPH_OK ||
        sph_world_add_boundary_box(w, lo, tank, dx, SPH_BOX_CLOSED, NULL) != SPH_OK ||
        sph_world_add_box(w, lo, water, NULL, &r.particles) != SPH_OK) {
        if (w) sph_world_destroy(w);
        r.cost.failed = 1;
        return r;
    }
    const double h = sph_world_smoothing_radius(w), rho0 = d.rest_density, pg = rho0 * gravity * H;
    r.h_ratio = h / dx;
    enum { NB = 512 };
    static double bp[NB], bd[NB], brho[NB];
    static int bn[NB];
    memset(bp, 0, sizeof bp), memset(bd, 0, sizeof bd), memset(brho, 0, sizeof brho),
        memset(bn, 0, sizeof bn);
    const int frames = 120, averaged = 30;
    double rho_sum = 0.0, operator_sums[5] = {0, 0, 0, 0, 0}, density_sum, gradient_sum;
    long rho_n = 0;
    lattice_sums(r.h_ratio, &density_sum, &gradient_sum);
    const double mass = rho0 * dx * dx / density_sum; /* src/sph_world.c, lattice_mass */
    static uint32_t order[MAX_PARTICLES];
    for (int f = 0; f < frames; ++f) {
        if (!step_frame(w, &r.cost)) break;
        if (f < frames - averaged) continue;
        const uint32_t n = query_positions(w, 1);
        float top = 0.0f;
        for (uint32_t i = 0; i < n; ++i) top = fmaxf(top, xbuf[2 * i + 1]);
        const double surface = top + 0.5 * dx;
        for (uint32_t i = 0; i < n; ++i) {
            const double depth = surface - xbuf[2 * i + 1];
            const int k = (int)(depth / (2 * dx));
            if (k < 0 || k >= NB) continue;
            bp[k] += pbuf[i], bd[k] += depth, brho[k] += rbuf[i], bn[k]++;
            if (depth >= h && xbuf[2 * i + 1] >= h) rho_sum += rbuf[i] / rho0 - 1.0, ++rho_n;
        }
        pressure_operator(n, h, mass, surface, rho0, W, order, operator_sums);
    }
    sph_world_destroy(w);
    if (r.cost.failed) return r;
    if (operator_sums[2] > 0.0)
        r.operator_exact = operator_sums[0] / operator_sums[2],
        r.operator_solver = operator_sums[1] / operator_sums[2],
        r.interior_ratio = operator_sums[3] / operator_sums[4];
    double se_in = 0.0, se_all = 0.0, sx = 0, sy = 0, sxx = 0, sxy = 0, se_rho = 0.0;
    int n_in = 0, n_all = 0;
    const int eos = d.solver == SPH_SOLVER_WCSPH;
    const double stiffness = d.stiffness;
    for (int k = 0; k < NB; ++k) {
        if (bn[k] < 3 * averaged) continue;
        const double depth = bd[k] / bn[k], p = bp[k] / bn[k], e = (p - rho0 * gravity * depth) / pg;
        se_all += e * e, ++n_all;
        if (eos) {
            const double er = (brho[k] / bn[k] - rho0 * (1.0 + gravity * depth / stiffness)) / rho0;
            se_rho += er * er;
        }
        if (depth < h || H - depth < h) continue;
        se_in += e * e, ++n_in;
        const double x = depth / H, y = p / pg;
        sx += x, sy += y, sxx += x * x, sxy += x * y;
    }
    r.rms_all = n_all ? sqrt(se_all / n_all) : 1.0;
    r.rms_interior = n_in ? sqrt(se_in / n_in) : 1.0;
    if (n_in >= 2) {
        r.slope = (n_in * sxy - sx * sy) / (n_in * sxx - sx * sx);
        r.offset = (sy - r.slope * sx) / n_in;
    }
    r.mean_density_error = rho_n ? rho_sum / rho_n : 0.0;
    r.density_rms = eos && n_all ? sqrt(se_rho / n_all) : -1.0;
    return r;
}

static void hydro_case(FILE *md, int full)
{
    const int cells[] = {50, 100, 150};
    const int ncells = full ? 3 : 2;
    subsection(md, 2);
    fprintf(
        md,
        "Water 0.5 m deep in a tank 0.5 m wide, from rest on a lattice, settled for 2 s (1/60 s frames, "
        "SIMD, one thread); the pressure the solver reports averaged over the last 0.5 s in depth bins of "
        "2 spacings. RMS of (p - rho0 g d) / (rho0 g H) over the interior bins (a support radius from "
        "surface and floor) and over all; the least-squares line p / (rho0 g H) = slope d / H + offset "
        "through the interior; the interior's mean (rho - rho0) / rho0; for WCSPH the RMS of the "
        "density against the EOS's hydrostatic rho0 (1 + g d / k). Over the particles a support radius "
        "from surface, floor and side walls (every frame averaged): the mean p over the mean rho0 g d, and "
        "the symmetric SPH pressure acceleration (the library's form) re-evaluated on the settled particles "
        "as a multiple of g, with the exact field p = rho0 g d (1 if the operator were exact on it) and with "
        "the solver's own p (1 at rest: checks the re-evaluation).\n\n"
        "| solver | particles | h / dx | ms/frame | RMS interior | RMS all bins | slope | offset | mean "
        "density error | density vs EOS, RMS | interior mean p / mean rho0 g d | operator on exact p | "
        "operator on solver's p |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    /* the defaults, PBF without its coarse projection (which carries the
     * deep water's weight without a pressure: the multipliers, the reported
     * pressure, are then only the Jacobi iterations' share), WCSPH at h 2.1
     * and 3 spacings, DFSPH */
    static const hydro_row rows[] = {
        {"PBF (defaults)", 0, 0, 0.0f, 0},
        {"PBF, pbf_coarse 0", 0, 1, 0.0f, 0},
        {"WCSPH BALANCED (h 2.1 dx)", 3, 0, 0.0f, 0},
        {"WCSPH BALANCED, k x 4", 3, 0, 4.0f, 1},
        {"WCSPH BALANCED, k / 4", 3, 0, 0.25f, 1},
        {"WCSPH ACCURATE (h 3 dx)", 4, 0, 0.0f, 0},
        {"DFSPH", 1, 0, 0.0f, 1},
    };
    for (int q = 0; q < (int)(sizeof rows / sizeof rows[0]); ++q)
        for (int i = 0; i < ncells; ++i) {
            if (rows[q].coarsest_only && i > 0) continue;
            const hydro_result r = run_hydro(&rows[q], cells[i]);
            const char *label = rows[q].label;
            printf("hydro %-17s %d cells: RMS %.4f (all %.4f), slope %.4f, operator %.4f / %.4f, p ratio "
                   "%.4f%s\n",
                   label, cells[i], r.rms_interior, r.rms_all, r.slope, r.operator_exact, r.operator_solver,
                   r.interior_ratio, r.cost.failed ? " FAILED" : "");
            fflush(stdout);
            if (r.cost.failed) {
                fprintf(md, "| %s | %u | | | failed | | | | | | | | |\n", label, r.particles);
                continue;
            }
            char rho_vs_eos[32] = "-";
            if (r.density_rms >= 0.0)
                snprintf(rho_vs_eos, sizeof rho_vs_eos, "%.3f %%", 100.0 * r.density_rms);
            fprintf(
                md,
                "| %s | %u | %.1f | %.1f | %.2f %% | %.2f %% | %.4f | %+.4f | %+.3f %% | %s | %.4f | %.4f | "
                "%.4f |\n",
                label, r.particles, r.h_ratio, ms_per_frame(&r.cost), 100.0 * r.rms_interior,
                100.0 * r.rms_all, r.slope, r.offset, 100.0 * r.mean_density_error, rho_vs_eos,
                r.interior_ratio, r.operator_exact, r.operator_solver);
        }
    fprintf(md,
            "\nThe Wendland C2 kernel's sums on the square lattice (bench/sph_scale_accuracy.c, "
            "lattice_sums): dx^2 sum W (1 if exact) and the gradient normalisation -dx^2 sum y dW/dy (1 if "
            "exact; the symmetric pressure force of a field rho0 g d is rho0 g times it):\n\n"
            "| h / dx | density sum | gradient normalisation |\n|---|---|---|\n");
    const double ratios[] = {2.1, 2.5, 3.0};
    for (int i = 0; i < 3; ++i) {
        double ds, gs;
        lattice_sums(ratios[i], &ds, &gs);
        fprintf(md, "| %.1f | %.4f | %.4f |\n", ratios[i], ds, gs);
    }
    fprintf(md, "\n");
}

/* ---- the report ------------------------------------------------------------ */

static char *read_text(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    const long size = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *text = (char *)malloc((size_t)size + 1);
    if (!text) {
        fclose(f);
        return NULL;
    }
    const size_t got = fread(text, 1, (size_t)size, f);
    text[got] = 0;
    fclose(f);
    return text;
}

/* The subsection `which` of an earlier report's game-scale part (from its
 * title to the next "### " or the end), copied; NULL if it has none. */
static char *old_subsection(const char *game_part, int which)
{
    if (!game_part) return NULL;
    const char *start = strstr(game_part, subsection_titles[which]);
    if (!start) return NULL;
    const char *end = strstr(start + 4, "\n### ");
    const size_t len = end ? (size_t)(end - start) + 1 : strlen(start);
    char *out = (char *)malloc(len + 1);
    if (out) memcpy(out, start, len), out[len] = 0;
    return out;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: sph_scale_accuracy [flags]   (the comment at the top of bench/sph_scale_accuracy.c)\n"
            "  --full           32k for every solver, 64k for PBF, the finest wave and tank, the 64k budget\n"
            "  --smoke          the dam alone, every solver at 2k (bench/accuracy_smoke.sh)\n"
            "  --out DIR        whose accuracy.md gets the sections (default docs)\n"
            "  --only CASE      dam, wave, hydro or budget (default all; budget needs dam's shift: with\n"
            "                   --only budget the shift is fitted from a PBF dam at 32k first)\n"
            "  --commit HASH    commit named in the report\n"
            "  --command TEXT   command named in the report\n");
}

int main(int argc, char **argv)
{
    int full = 0, smoke = 0;
    const char *out_dir = "docs", *only = NULL, *commit = "unknown", *command = "make accuracy";
    for (int i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(argv[i], "--full"))
            full = 1;
        else if (!strcmp(argv[i], "--smoke"))
            smoke = 1;
        else if (!strcmp(argv[i], "--out") && i + 1 < argc)
            out_dir = argv[++i];
        else if (!strcmp(argv[i], "--only") && i + 1 < argc)
            only = argv[++i];
        else if (!strcmp(argv[i], "--commit") && i + 1 < argc)
            commit = argv[++i];
        else if (!strcmp(argv[i], "--command") && i + 1 < argc)
            command = argv[++i];
        else {
            fprintf(stderr, "sph_scale_accuracy: unknown flag or missing value: %s\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    char path[512];
    snprintf(path, sizeof path, "%s/accuracy.md", out_dir);
    snprintf(
        provenance, sizeof provenance,
        "Made by `%s` (bench/sph_scale_accuracy.c) at commit %s, SIMD backend at one thread, `nice -n 19` "
        "on a shared 2-core machine (the ms are upper bounds of an idle machine's).",
        command, commit);
    char *before = read_text(path), *game_part = NULL;
    if (before) { /* the study's report, then the game-scale part of an earlier run */
        char *mark = strstr(before, "\n" SECTION_MARK);
        if (mark) game_part = mark + 1 + strlen(SECTION_MARK), mark[1] = 0;
    }
    /* each subsection this run makes goes to its own buffer (tmpfile), then
     * the report is put together in order */
    FILE *made[SUBSECTIONS] = {NULL, NULL, NULL, NULL};
    const int run_case[SUBSECTIONS] = {
        smoke || !only || !strcmp(only, "dam"), !smoke && (!only || !strcmp(only, "wave")),
        !smoke && (!only || !strcmp(only, "hydro")), !smoke && (!only || !strcmp(only, "budget"))};
    for (int k = 0; k < SUBSECTIONS; ++k)
        if (run_case[k] && !(made[k] = tmpfile())) {
            fprintf(stderr, "sph_scale_accuracy: no temporary file\n");
            return 1;
        }
    const double t0 = now_s();
    const uint32_t sizes_full[] = {2000, 8000, 32000, 64000}, sizes[] = {2000, 8000, 32000};
    double shift = 0.0;
    if (smoke)
        dam_case(made[0], sizes, 1, 1);
    else if (run_case[0]) {
        dam_case(made[0], full ? sizes_full : sizes, full ? 4 : 3, full);
        int finest = 0;
        for (int i = 0; i < 4; ++i)
            if (dam_runs[0][i].frames) finest = i;
        shift = fit_shift(&dam_runs[0][finest]);
    } else if (run_case[3]) { /* the budget's errors need the declared shift: fitted as the dam case does */
        const uint32_t n = full ? 64000 : 32000;
        const sph_world_def d = row_def(&solvers[0], dam_spacing(n), n);
        run_dam(&d, n, &dam_runs[0][0]);
        shift = fit_shift(&dam_runs[0][0]);
    }
    if (run_case[1]) wave_case(made[1], full);
    if (run_case[2]) hydro_case(made[2], full);
    if (run_case[3]) budget_case(made[3], shift, full);
    FILE *md = fopen(path, "w");
    if (!md) {
        fprintf(stderr, "sph_scale_accuracy: cannot write %s\n", path);
        return 1;
    }
    if (before) fputs(before, md);
    fprintf(md, SECTION_MARK
            " (2k-64k particles, 1/60 s frames)\n\n"
            "bench/sph_scale_accuracy.c; `make accuracy` runs it after the study above (`FULL=1`: "
            "`--full`). PBF is the library's default def; DFSPH the default def with def.solver = "
            "SPH_SOLVER_DFSPH; WCSPH the presets (sph_world_def_quality); every row on the SIMD "
            "backend at one thread.\n\n");
    for (int k = 0; k < SUBSECTIONS; ++k) {
        if (made[k]) {
            rewind(made[k]);
            char buf[4096];
            size_t got;
            while ((got = fread(buf, 1, sizeof buf, made[k])) > 0) fwrite(buf, 1, got, md);
            fclose(made[k]);
        } else {
            char *old = old_subsection(game_part, k);
            if (old) fputs(old, md);
            free(old);
        }
    }
    fclose(md);
    free(before);
    printf("wrote the game-scale sections of %s (%.0f s)\n", path, now_s() - t0);
    return 0;
}
