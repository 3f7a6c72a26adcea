/* SPDX-License-Identifier: MIT */
/* What accuracy costs in time: runs validation cases over sweeps of the
 * knobs, records error against a reference answer and the time it took,
 * marks the Pareto front (no other setting is both faster and more
 * accurate), and writes a markdown report plus gnuplot data.
 *
 *   sph_accuracy [--full] [--out DIR] [--only CASE] [--settings TEXT]
 *                [--commit HASH] [--command TEXT]
 *
 * --settings TEXT runs only the rows whose label contains TEXT (e.g.
 * "DFSPH", or several as "dx 0.0250|CFL 0.8"), for a quick check; write
 * those to another --out than docs.
 *
 * Cases (their references, with sources: docs/validation.md):
 *   tank2d, tank3d   hydrostatic tank: RMS over depth bins of
 *                    |p - rho0 g d| / (rho0 g H)
 *   dam2d, dam3d     dam break: RMS of (Z - Z_KO) / Z_KO over T in [0.5, 3]
 *                    against Koshizuka & Oka 1996
 *   drop2d           oscillating drop: |period ratio (gamma 2 / gamma 1) /
 *                    (1 / sqrt 2) - 1|, the scaling omega^2 ~ sigma
 *   poiseuille2d     plane Poiseuille flow (periodic in x): worst bin
 *                    |u - u_exact| / u_max after 4 diffusion times
 *   taylorgreen2d    2D Taylor-Green vortex (periodic): |decay rate of the
 *                    kinetic energy / (2 b) - 1|, b = -8 pi^2 / Re
 * Each row changes one knob of the case's base def. */
#define _POSIX_C_SOURCE 199309L
#include "sph.h"
#include "drop_oscillation.h"
#include "koshizuka_oka.h"
#include "martin_moyce.h"
#include "pareto.h"
#include "viscous_flows.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One row: the knobs it changes from the case's base def (0 / -1 = keep). */
typedef struct setting {
    const char *label;
    float spacing_scale; /* particle spacing = base * this; 0 = 1 */
    float h_ratio;       /* support radius / spacing */
    float stiffness_scale;
    float cfl;
    int kernel, eos;           /* -1 = keep */
    int solver;                /* -1 = keep */
    float tolerance;           /* DFSPH density tolerance */
    uint32_t effects;          /* added to the case's effects (XSPH) */
    int backend;               /* -1 = scalar */
    int quality;               /* 0 = none, else the preset applied last */
    float background_pressure; /* Pa; 0 = keep */
} setting;

typedef struct result {
    double error, seconds, ms_per_step;
    uint32_t particles;
    uint64_t substeps;
    int pareto, failed;
    char extra[96]; /* case-specific figures for the table */
} result;

typedef struct study_case {
    const char *name, *title, *error_name;
    sph_world_def (*base)(void);
    result (*run)(const sph_world_def *d);
    int small_sweep;    /* 3D and costly cases: fewer rows */
    int needs_periodic; /* periodic and without a free surface */
} study_case;

static sph_world_def study_def(int dim, float dx)
{
    sph_world_def d = sph_world_def_default();
    d.solver = SPH_SOLVER_WCSPH; /* the study's base: the seed's model on the reference path */
    d.backend = SPH_BACKEND_SCALAR;
    d.dim = dim;
    d.particle_spacing = dx;
    d.particle_capacity = 200000;
    d.boundary_capacity = 200000;
    d.max_substeps = 100000;
    d.logger.min_level = SPH_LOG_ERROR;
    return d;
}

/* The spacing nearest dx that divides the period L. */
static float tiled_spacing(float L, float dx) { return L / roundf(L / dx); }

/* The case's base def with the row's knobs. */
static sph_world_def def_for(const study_case *c, const setting *s)
{
    sph_world_def d = c->base();
    const float ratio =
        (d.smoothing_radius > 0.0f ? d.smoothing_radius : 2.1f * d.particle_spacing) / d.particle_spacing;
    if (s->spacing_scale > 0.0f) d.particle_spacing *= s->spacing_scale;
    if (d.periodic[0]) /* the lattice must tile the period (and the channel): a whole number of spacings */
        d.particle_spacing = tiled_spacing(d.domain_max[0] - d.domain_min[0], d.particle_spacing);
    d.smoothing_radius = (s->h_ratio > 0.0f ? s->h_ratio : ratio) * d.particle_spacing;
    if (s->stiffness_scale > 0.0f) {
        d.stiffness *= s->stiffness_scale;
        d.sound_speed = sqrtf(d.stiffness);
    }
    if (s->cfl > 0.0f) d.cfl_factor = s->cfl;
    if (s->kernel >= 0) d.kernel = (sph_kernel)s->kernel;
    if (s->eos >= 0) {
        d.eos = (sph_eos)s->eos;
        d.sound_speed = sqrtf(d.stiffness); /* the same c0 as the linear EOS */
    }
    if (s->solver >= 0) d.solver = (sph_solver)s->solver;
    if (s->tolerance > 0.0f) d.solver_density_tolerance = s->tolerance;
    d.effects |= s->effects;
    if (s->backend >= 0) d.backend = (sph_backend)s->backend;
    if (s->background_pressure > 0.0f) d.background_pressure = s->background_pressure;
    d.quality = (sph_quality)s->quality; /* the preset's knobs win over the case's (sph_world_create) */
    return d;
}

static float xbuf[3 * 200000], vbuf[3 * 200000], pbuf[200000];

static int step_frames(sph_world *w, float dt, int frames, result *r)
{
    for (int f = 0; f < frames; ++f) {
        if (sph_world_step(w, dt) != SPH_OK) return 0;
        sph_stats st;
        sph_world_get_stats(w, &st);
        r->substeps += st.substeps;
    }
    return 1;
}

static uint32_t query_all(sph_world *w)
{
    sph_query q;
    memset(&q, 0, sizeof q);
    q.positions = xbuf;
    q.velocities = vbuf;
    q.pressures = pbuf;
    q.capacity = 200000;
    uint32_t n = 0;
    sph_world_query(w, &q, &n);
    return n;
}

static void finish(result *r, double t0)
{
    r->seconds = now_s() - t0;
    r->ms_per_step = 1e3 * r->seconds / (double)(r->substeps ? r->substeps : 1);
}

/* A zeroed result and the case's world; NULL (r->failed set) if the def is
 * refused. */
static sph_world *study_world(const sph_world_def *d, result *r)
{
    memset(r, 0, sizeof *r);
    sph_world *w = NULL;
    if (sph_world_create(d, &w) != SPH_OK) {
        r->failed = 1;
        return NULL;
    }
    return w;
}

/* ---- hydrostatic tank ---------------------------------------------------- */

static sph_world_def tank2d_base(void) { return study_def(2, 0.02f); }
static sph_world_def tank3d_base(void) { return study_def(3, 0.03f); }

/* Water H deep settles for `seconds`; over its last quarter second the
 * pressure is averaged per depth bin (2 spacings each, at least a support
 * radius from surface and floor, where the kernel is truncated), which takes out the acoustic
 * ringing of the start, and the error is the RMS over bins of
 * |mean p - rho0 g depth| / (rho0 g H). Also the worst density error and
 * the residual kinetic energy per particle at the end. */
static result run_tank(const sph_world_def *d)
{
    result r;
    sph_world *w = study_world(d, &r);
    if (!w) return r;
    const int dim = d->dim, up = 1;
    const float H = 0.4f, side = dim == 2 ? 0.4f : 0.2f, seconds = dim == 2 ? 1.5f : 1.0f;
    const float a[3] = {0, 0, 0}, b[3] = {side, H + 0.1f, side}, c[3] = {side, H, side};
    sph_world_add_boundary_box(w, a, b, 2.0f * d->particle_spacing, SPH_BOX_CLOSED, NULL);
    sph_world_add_box(w, a, c, NULL, &r.particles);
    const int frames = (int)(seconds * 60.0f + 0.5f), averaged = 15;
    const double dx = d->particle_spacing, h = sph_world_smoothing_radius(w), g = 9.81,
                 rho0 = d->rest_density;
    enum { NB = 256 };
    static double bp[NB], bd[NB];
    static int bn[NB];
    memset(bp, 0, sizeof bp), memset(bd, 0, sizeof bd), memset(bn, 0, sizeof bn);
    double t0 = now_s(), t_query = 0.0;
    for (int f = 0; f < frames && !r.failed; ++f) {
        if (!step_frames(w, 1.0f / 60.0f, 1, &r)) r.failed = 1;
        if (f < frames - averaged) continue;
        const double q0 = now_s();
        const uint32_t n = query_all(w);
        float top = 0.0f;
        for (uint32_t i = 0; i < n; ++i) top = fmaxf(top, xbuf[dim * i + up]);
        const double surface = top + 0.5 * dx;
        for (uint32_t i = 0; i < n; ++i) {
            const double depth = surface - xbuf[dim * i + up];
            if (depth < h || xbuf[dim * i + up] < h) continue;
            const int k = (int)(depth / (2 * dx));
            if (k >= NB) continue;
            bp[k] += pbuf[i], bd[k] += depth, bn[k]++;
        }
        t_query += now_s() - q0;
    }
    finish(&r, t0 + t_query); /* the queries are not the solver's time */
    double se = 0.0;
    int bins = 0;
    for (int k = 0; k < NB; ++k)
        if (bn[k] >= 3 * averaged) {
            const double e = (bp[k] / bn[k] - rho0 * g * bd[k] / bn[k]) / (rho0 * g * H);
            se += e * e;
            ++bins;
        }
    r.error = bins ? sqrt(se / bins) : 1.0;
    if (!bins) r.failed = 1; /* too coarse for a bin a support radius from surface and floor */
    sph_stats st;
    sph_world_get_stats(w, &st);
    const uint32_t n = sph_world_particle_count(w);
    snprintf(r.extra, sizeof r.extra, "max rho err %.2f %%, KE/particle %.1e J", 100.0 * st.max_density_error,
             st.kinetic_energy / (n ? n : 1));
    sph_world_destroy(w);
    return r;
}

/* ---- dam break ----------------------------------------------------------- */

static sph_world_def dam2d_base(void) { return study_def(2, 0.0125f); }
static sph_world_def dam3d_base(void) { return study_def(3, 0.03f); }

/* Column L = 0.25 m wide and 2L high in a 4L tank (3D: L deep), to T = 3. */
static result run_dam(const sph_world_def *d)
{
    result r;
    sph_world *w = study_world(d, &r);
    if (!w) return r;
    const int dim = d->dim;
    const float L = 0.25f, a[3] = {0, 0, 0}, b[3] = {4 * L, 3 * L, L}, c[3] = {L, 2 * L, L};
    sph_world_add_boundary_box(w, a, b, 2.0f * d->particle_spacing, SPH_BOX_CLOSED, NULL);
    sph_world_add_box(w, a, c, NULL, &r.particles);
    const double Tscale = sqrt(2.0 * 9.81 / L);
    double se = 0.0, se_mm = 0.0, t0 = now_s(), t_query = 0.0;
    int m = 0, m_mm = 0;
    for (int f = 0; f < 200; ++f) {
        if (!step_frames(w, 1.0f / 240.0f, 1, &r)) {
            r.failed = 1;
            break;
        }
        sph_stats st;
        sph_world_get_stats(w, &st);
        const double T = st.simulated_time * Tscale;
        if (T < 0.5) continue;
        if (T > 3.0) break;
        const double q0 = now_s();
        const uint32_t n = query_all(w);
        float front = 0.0f;
        for (uint32_t i = 0; i < n; ++i) front = fmaxf(front, xbuf[dim * i]);
        t_query += now_s() - q0;
        const double e = (front / L - ko_at(T)) / ko_at(T);
        se += e * e;
        ++m;
        if (T >= 0.849) {
            const double emm = (front / L - mm_at(T)) / mm_at(T);
            se_mm += emm * emm;
            ++m_mm;
        }
    }
    finish(&r, t0 + t_query); /* the queries are not the solver's time */
    r.error = m ? sqrt(se / m) : 1.0;
    snprintf(r.extra, sizeof r.extra, "vs Martin & Moyce %.4f", m_mm ? sqrt(se_mm / m_mm) : 1.0);
    sph_world_destroy(w);
    return r;
}

/* ---- oscillating drop ---------------------------------------------------- */

/* test_surface_tension's choices (h = 3 spacings, k = 100: see there). */
static sph_world_def drop2d_base(void)
{
    sph_world_def d = study_def(2, 0.01f);
    d.smoothing_radius = 3.0f * d.particle_spacing;
    d.stiffness = 100.0f;
    d.sound_speed = 10.0f;
    return d;
}

static result run_drop(const sph_world_def *d)
{
    result r;
    memset(&r, 0, sizeof r);
    const uint32_t extra = d->effects & SPH_EFFECT_XSPH;
    const double t0 = now_s();
    const drop_result one = drop_oscillate(d, 1.0f, 4.0f, extra), two = drop_oscillate(d, 2.0f, 3.0f, extra);
    finish(&r, t0);
    r.particles = one.n;
    r.substeps = one.substeps + two.substeps; /* the relaxation's are not counted */
    r.ms_per_step = 1e3 * r.seconds / (double)(r.substeps ? r.substeps : 1);
    if (one.failed || two.failed || one.period <= 0.0 || two.period <= 0.0) {
        r.failed = 1;
        return r;
    }
    r.error = fabs(two.period / one.period * sqrt(2.0) - 1.0);
    snprintf(r.extra, sizeof r.extra, "periods %.3f / %.3f s, sigma_eff %.2f N/m at gamma 1", one.period,
             two.period, one.sigma);
    return r;
}

/* ---- periodic cases (bench/viscous_flows.h) ------------------------------- */

static sph_world_def poiseuille_base(void)
{
    sph_world_def d = poiseuille_def(0.005f);
    d.logger.min_level = SPH_LOG_ERROR;
    return d;
}

static sph_world_def taylorgreen_base(void)
{
    sph_world_def d = taylorgreen_def(0.02f);
    d.logger.min_level = SPH_LOG_ERROR;
    return d;
}

static result from_flow(const flow_result *f, double t0, const char *what)
{
    result r;
    memset(&r, 0, sizeof r);
    r.substeps = f->substeps;
    finish(&r, t0);
    r.particles = f->particles;
    r.failed = f->failed;
    r.error = f->error;
    snprintf(r.extra, sizeof r.extra, "%s %.4f (exact %.4f)", what, f->measured, f->expected);
    return r;
}

static result run_poiseuille(const sph_world_def *d)
{
    const double t0 = now_s();
    const flow_result f = poiseuille_run(d);
    return from_flow(&f, t0, "centreline u, m/s:");
}

static result run_taylorgreen(const sph_world_def *d)
{
    const double t0 = now_s();
    const flow_result f = taylorgreen_run(d, 1.0f);
    return from_flow(&f, t0, "KE decay rate, 1/s:");
}

/* ---- the sweep ------------------------------------------------------------ */

#define MAX_SETTINGS 64

static const char *kname[] = {"mueller", "cubic", "wendland"};

/* Appends row s labelled by printf(fmt, ...); returns the new count. */
static int add(setting *out, int n, setting s, const char *fmt, ...)
{
    static char labels[16 * MAX_SETTINGS][64]; /* every sweep's labels live to the end */
    static int used = 0;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(labels[used], 64, fmt, ap);
    va_end(ap);
    s.label = labels[used++];
    out[n] = s;
    return n + 1;
}

static setting none(void)
{
    setting s;
    memset(&s, 0, sizeof s);
    s.kernel = s.eos = s.solver = s.backend = -1;
    return s;
}

static int build_sweep(setting *out, int full, int small, int confined, float base_dx, float period)
{
    int n = 0;
    setting s;
    /* quick: 4 resolutions (small cases 2); FULL=1: 5 (small cases 3) */
    const float spacings_full[] = {2.0f, 1.5f, 1.0f, 0.75f, 0.5f}, spacings[] = {2.0f, 1.5f, 1.0f, 0.75f};
    const float spacings_small[] = {1.5f, 1.0f, 0.75f};
    const float *sp = small ? spacings_small : full ? spacings_full : spacings;
    const int nsp = small ? (full ? 3 : 2) : (full ? 5 : 4);
    for (int i = 0; i < nsp; ++i) {
        s = none();
        s.spacing_scale = sp[i];
        const float dx = period > 0.0f ? tiled_spacing(period, base_dx * sp[i]) : base_dx * sp[i];
        n = add(out, n, s, "dx %.4f", (double)dx);
    }
    if (!small || full) {
        for (int k = 0; k < 2; ++k) {
            s = none();
            s.kernel = k;
            n = add(out, n, s, "kernel %s", kname[k]);
        }
        const float ratios[] = {1.6f, 2.5f};
        for (int i = 0; i < 2; ++i) {
            s = none();
            s.h_ratio = ratios[i];
            n = add(out, n, s, "h %.1f dx", (double)ratios[i]);
        }
        const float stiff[] = {0.25f, 4.0f};
        for (int i = 0; i < 2; ++i) {
            s = none();
            s.stiffness_scale = stiff[i];
            n = add(out, n, s, "k x %g", (double)stiff[i]);
        }
        s = none();
        s.eos = SPH_EOS_TAIT;
        n = add(out, n, s, "Tait EOS, same c0");
        s = none();
        s.cfl = 0.2f;
        n = add(out, n, s, "CFL %.1f", 0.2);
    }
    s = none();
    s.h_ratio = 3.0f;
    n = add(out, n, s, "h %.1f dx", 3.0);
    s = none();
    s.cfl = 0.8f;
    n = add(out, n, s, "CFL %.1f", 0.8);
    s = none();
    s.effects = SPH_EFFECT_XSPH;
    n = add(out, n, s, "XSPH 0.5");
    /* the incompressible solver (src/sph_dfsph.c) at three density tolerances */
    const float tols[] = {0.01f, 0.001f, 0.0001f};
    for (int i = small && !full ? 1 : 0; i < (small && !full ? 2 : 3); ++i) {
        s = none();
        s.solver = SPH_SOLVER_DFSPH;
        s.tolerance = tols[i];
        n = add(out, n, s, "DFSPH tol %g", (double)tols[i]);
    }
    if (confined) { /* no free surface: a background pressure may be used */
        s = none();
        s.background_pressure = 1e4f;
        n = add(out, n, s, "background p 10 kPa");
    }
    /* the API's presets (sph_quality), on the case's scene */
    static const char *qname[] = {"", "fast", "balanced", "accurate"};
    for (int q = SPH_QUALITY_FAST; q <= SPH_QUALITY_ACCURATE; ++q) {
        s = none();
        s.quality = q;
        n = add(out, n, s, "preset %s", qname[q]);
    }
    /* does the answer change with the backend? (one thread each) */
    s = none();
    s.backend = SPH_BACKEND_SIMD;
    n = add(out, n, s, "backend simd");
    s = none();
    s.backend = SPH_BACKEND_OPENCL;
    n = add(out, n, s, "backend opencl");
    return n;
}

/* Marks the settings on the Pareto front of (run time, error). */
static void mark_front(result *r, int n)
{
    sph_pareto_point pts[MAX_SETTINGS];
    for (int i = 0; i < n; ++i) {
        pts[i].time = r[i].seconds;
        pts[i].error = r[i].error;
        pts[i].valid = !r[i].failed;
    }
    sph_pareto_mark(pts, n);
    for (int i = 0; i < n; ++i) r[i].pareto = pts[i].on_front;
}

/* Does label contain one of the '|'-separated texts of list? */
static int label_matches(const char *label, const char *list)
{
    char text[256];
    snprintf(text, sizeof text, "%s", list);
    for (char *t = strtok(text, "|"); t; t = strtok(NULL, "|"))
        if (strstr(label, t)) return 1;
    return 0;
}

static void machine_line(char *out, size_t cap)
{
    snprintf(out, cap, "unknown CPU");
    FILE *f = fopen("/proc/cpuinfo", "r");
    if (!f) return;
    char line[256];
    while (fgets(line, sizeof line, f))
        if (!strncmp(line, "model name", 10)) {
            const char *c = strchr(line, ':');
            if (c) {
                snprintf(out, cap, "%s", c + 2);
                out[strcspn(out, "\n")] = 0;
            }
            break;
        }
    fclose(f);
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: sph_accuracy [flags]   (the comment at the top of bench/sph_accuracy.c lists the cases)\n"
            "  --full           every resolution and knob in every case (default: the quick set)\n"
            "  --out DIR        where the report and gnuplot data go (default docs)\n"
            "  --only CASE      one case: tank2d, tank3d, dam2d, dam3d, drop2d, poiseuille2d,\n"
            "                   taylorgreen2d (default all)\n"
            "  --settings TEXT  only the rows whose label contains TEXT ('|' separates several)\n"
            "  --commit HASH    commit named in the report (default unknown)\n"
            "  --command TEXT   command named in the report (default \"make accuracy\")\n"
            "  --help           this text\n");
}

int main(int argc, char **argv)
{
    int full = 0;
    const char *out_dir = "docs", *only = NULL, *only_settings = NULL, *commit = "unknown";
    const char *command = "make accuracy";
    for (int i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(argv[i], "--full"))
            full = 1;
        else if (!strcmp(argv[i], "--out") && i + 1 < argc)
            out_dir = argv[++i];
        else if (!strcmp(argv[i], "--only") && i + 1 < argc)
            only = argv[++i];
        else if (!strcmp(argv[i], "--settings") && i + 1 < argc)
            only_settings = argv[++i];
        else if (!strcmp(argv[i], "--commit") && i + 1 < argc)
            commit = argv[++i];
        else if (!strcmp(argv[i], "--command") && i + 1 < argc)
            command = argv[++i];
        else {
            fprintf(stderr, "sph_accuracy: unknown flag or missing value: %s\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    static const study_case cases[] = {
        {"tank2d", "Hydrostatic tank (2D, 0.4 m deep, 1.5 s)",
         "RMS over depth bins of |p - rho0 g d| / (rho0 g H)", tank2d_base, run_tank, 0, 0},
        {"tank3d", "Hydrostatic tank (3D, 0.2 x 0.4 x 0.2 m, 1 s)",
         "RMS over depth bins of |p - rho0 g d| / (rho0 g H)", tank3d_base, run_tank, 1, 0},
        {"dam2d", "Dam break (2D, L = 0.25 m, T in [0.5, 3])",
         "RMS of (Z - Z_KO) / Z_KO, Koshizuka & Oka 1996", dam2d_base, run_dam, 0, 0},
        {"dam3d", "Dam break (3D, L = 0.25 m wide and deep, T in [0.5, 3])",
         "RMS of (Z - Z_KO) / Z_KO against the 2D data of Koshizuka & Oka 1996", dam3d_base, run_dam, 1, 0},
        {"drop2d", "Oscillating drop (2D, r0 = 0.1 m, surface tension gamma 1 and 2)",
         "|T(gamma 2) / T(gamma 1) / (1/sqrt 2) - 1|: omega^2 proportional to sigma", drop2d_base, run_drop,
         1, 0},
        {"poiseuille2d", "Poiseuille flow (2D, channel 0.1 m wide, periodic in x, Re 0.5)",
         "worst row |u - u_exact| / u_max after 4 diffusion times", poiseuille_base, run_poiseuille, 1, 1},
        {"taylorgreen2d", "Taylor-Green vortex (2D, periodic 1 m box, Re 100, 1 s)",
         "|kinetic-energy decay rate / (2b) - 1|, b = -8 pi^2 / Re", taylorgreen_base, run_taylorgreen, 1, 1},
    };
    const int ncases = (int)(sizeof cases / sizeof cases[0]);
    char path[512], machine[160];
    machine_line(machine, sizeof machine);
    snprintf(path, sizeof path, "%s/accuracy.md", out_dir);
    FILE *md = fopen(path, "w");
    if (!md) {
        fprintf(stderr, "sph_accuracy: cannot write %s\n", path);
        return 1;
    }
    fprintf(
        md,
        "# What accuracy costs in time\n\nMade by `%s` (bench/sph_accuracy.c) at commit %s on %s, one "
        "thread. Each row changes one knob from the case's base def (the library's defaults: Wendland C2, "
        "h = 2.1 dx, linear EOS k = 1000, CFL 0.4, WCSPH, scalar backend, unless the case says). Time is "
        "wall-clock for the whole run; **bold** rows are on the Pareto front (no other row is both faster "
        "and more accurate). A failed row did not run to the end (or, on OpenCL, was refused: the OpenCL "
        "backend has no XSPH and no wall friction, which the Poiseuille case needs).\n\n",
        command, commit, machine);
    double study_t0 = now_s();
    for (int c = 0; c < ncases; ++c) {
        if (only && strcmp(only, cases[c].name)) continue;
        setting set[MAX_SETTINGS];
        static result res[MAX_SETTINGS];
        const sph_world_def base = cases[c].base();
        const float period = base.periodic[0] ? base.domain_max[0] - base.domain_min[0] : 0.0f;
        int n = build_sweep(set, full, cases[c].small_sweep, cases[c].needs_periodic, base.particle_spacing,
                            period);
        if (only_settings) { /* a quick check of some rows: keep those whose label has one of the texts */
            int kept = 0;
            for (int i = 0; i < n; ++i)
                if (label_matches(set[i].label, only_settings)) set[kept++] = set[i];
            n = kept;
        }
        const double started = now_s();
        for (int i = 0; i < n; ++i) {
            const sph_world_def d = def_for(&cases[c], &set[i]);
            res[i] = cases[c].run(&d);
            const double el = now_s() - started, eta = el / (i + 1) * (n - i - 1);
            printf("%-13s setting %2d/%d  %-18s %s error %.4f  %.1f s  (case %.0f s, ETA %.0f s; study %.0f "
                   "s)\n",
                   cases[c].name, i + 1, n, set[i].label, res[i].failed ? "FAILED" : "", res[i].error,
                   res[i].seconds, el, eta, now_s() - study_t0);
            fflush(stdout);
        }
        mark_front(res, n);
        fprintf(
            md,
            "## %s\n\nError: %s.\n\n| setting | particles | substeps | ms/substep | run s | error | also |\n"
            "|---|---|---|---|---|---|---|\n",
            cases[c].title, cases[c].error_name);
        snprintf(path, sizeof path, "%s/accuracy_%s.dat", out_dir, cases[c].name);
        FILE *dat = fopen(path, "w");
        for (int i = 0; i < n; ++i) {
            const char *bold = res[i].pareto ? "**" : "";
            if (res[i].failed)
                fprintf(md, "| %s | - | - | - | - | failed | |\n", set[i].label);
            else
                fprintf(md, "| %s%s%s | %u | %llu | %.3f | %.2f | %s%.4f%s | %s |\n", bold, set[i].label,
                        bold, (unsigned)res[i].particles, (unsigned long long)res[i].substeps,
                        res[i].ms_per_step, res[i].seconds, bold, res[i].error, bold, res[i].extra);
            if (dat && !res[i].failed)
                fprintf(dat, "%.4f %.6f %d \"%s\"\n", res[i].seconds, res[i].error, res[i].pareto,
                        set[i].label);
        }
        if (dat) fclose(dat);
        fprintf(md, "\n![error vs time](accuracy_%s.png)\n\n", cases[c].name);
    }
    fclose(md);
    printf("wrote %s/accuracy.md (%.0f s)\n", out_dir, now_s() - study_t0);
    return 0;
}
