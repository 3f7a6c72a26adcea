/* What accuracy costs in time: runs validation cases over sweeps of the
 * knobs, records error against a reference answer and the time it took,
 * marks the Pareto front (no other setting is both faster and more
 * accurate), and writes a markdown report plus gnuplot data.
 *
 *   sph_accuracy [--full] [--out DIR] [--only CASE] [--settings TEXT]
 *
 * --settings TEXT runs only the rows whose label contains TEXT (e.g.
 * "DFSPH"), for a quick check; write those to another --out than docs.
 *
 * Cases (references in ../shared/reference/REFERENCE.md section 6):
 *   tank2d   hydrostatic tank: worst depth-bin pressure error / (rho0 g H)
 *   dam2d    dam break: RMS of (Z - Z_KO) / Z_KO over T in [0.5, 3] against
 *            Koshizuka & Oka 1996
 * Periodic cases (Poiseuille, Taylor-Green) need periodic boundaries, which
 * the library does not have yet. */
#define _POSIX_C_SOURCE 199309L
#include "sph.h"
#include "koshizuka_oka.h"
#include "pareto.h"

#include <math.h>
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

typedef struct setting {
    const char *label;
    float spacing, h_ratio, stiffness, cfl;
    sph_kernel kernel;
    sph_eos eos;
    sph_solver solver; /* SPH_SOLVER_WCSPH unless a DFSPH row */
    float tolerance;   /* DFSPH density tolerance; 0 = the default */
} setting;

typedef struct result {
    double error, seconds, ms_per_step;
    uint32_t particles;
    uint64_t substeps;
    int pareto, failed;
} result;

static sph_world_def def_for(const setting *s)
{
    sph_world_def d = sph_world_def_default();
    d.particle_spacing = s->spacing;
    d.smoothing_radius = s->h_ratio * s->spacing;
    d.stiffness = s->stiffness;
    d.sound_speed = sqrtf(s->stiffness);
    d.cfl_factor = s->cfl;
    d.kernel = s->kernel;
    d.eos = s->eos;
    d.solver = s->solver;
    if (s->tolerance > 0.0f) d.solver_density_tolerance = s->tolerance;
    d.particle_capacity = 200000;
    d.boundary_capacity = 100000;
    d.max_substeps = 100000;
    d.logger.min_level = SPH_LOG_ERROR;
    return d;
}

static float xbuf[2 * 200000], pbuf[200000];

/* Hydrostatic tank 0.4 m deep: settle 1.5 s, then the worst |mean p of a
 * depth bin - rho0 g depth| / (rho0 g H) (bins of 2 spacings, away from the
 * truncated kernel at the surface and floor). */
static result run_tank(const setting *s)
{
    result r;
    memset(&r, 0, sizeof r);
    sph_world_def d = def_for(s);
    sph_world *w = NULL;
    if (sph_world_create(&d, &w) != SPH_OK) {
        r.failed = 1;
        return r;
    }
    const float H = 0.4f, a[3] = {0, 0, 0}, b[3] = {0.4f, 0.5f, 0}, c[3] = {0.4f, H, 0};
    sph_world_add_boundary_box(w, a, b, 0.05f, SPH_BOX_CLOSED, NULL);
    sph_world_add_box(w, a, c, NULL, &r.particles);
    double t0 = now_s();
    for (int f = 0; f < 90; ++f) {
        if (sph_world_step(w, 1.0f / 60.0f) != SPH_OK) {
            r.failed = 1;
            break;
        }
        sph_stats st;
        sph_world_get_stats(w, &st);
        r.substeps += st.substeps;
    }
    r.seconds = now_s() - t0;
    sph_query q = {0};
    q.positions = xbuf;
    q.pressures = pbuf;
    q.capacity = 200000;
    uint32_t n = 0;
    sph_world_query(w, &q, &n);
    float top = 0.0f;
    for (uint32_t i = 0; i < n; ++i) top = fmaxf(top, xbuf[2 * i + 1]);
    const double surface = top + 0.5 * s->spacing, h = sph_world_smoothing_radius(w), g = 9.81, rho0 = 1000.0;
    enum { NB = 256 };
    static double bp[NB], bd[NB];
    static int bn[NB];
    memset(bp, 0, sizeof bp), memset(bd, 0, sizeof bd), memset(bn, 0, sizeof bn);
    for (uint32_t i = 0; i < n; ++i) {
        double depth = surface - xbuf[2 * i + 1];
        if (depth < 2 * h || xbuf[2 * i + 1] < h) continue;
        int k = (int)(depth / (2 * s->spacing));
        if (k >= NB) continue;
        bp[k] += pbuf[i], bd[k] += depth, bn[k]++;
    }
    for (int k = 0; k < NB; ++k)
        if (bn[k] >= 3)
            r.error = fmax(r.error, fabs(bp[k] / bn[k] - rho0 * g * bd[k] / bn[k]) / (rho0 * g * H));
    r.ms_per_step = 1e3 * r.seconds / (double)(r.substeps ? r.substeps : 1);
    sph_world_destroy(w);
    return r;
}

/* Dam break, column L = 0.25 m x 2L in a 4L tank, to T = 3. */
static result run_dam(const setting *s)
{
    result r;
    memset(&r, 0, sizeof r);
    sph_world_def d = def_for(s);
    sph_world *w = NULL;
    if (sph_world_create(&d, &w) != SPH_OK) {
        r.failed = 1;
        return r;
    }
    const float L = 0.25f, a[3] = {0, 0, 0}, b[3] = {4 * L, 3 * L, 0}, c[3] = {L, 2 * L, 0};
    sph_world_add_boundary_box(w, a, b, 0.05f, SPH_BOX_CLOSED, NULL);
    sph_world_add_box(w, a, c, NULL, &r.particles);
    const double Tscale = sqrt(2.0 * 9.81 / L);
    double se = 0.0, t0 = now_s();
    int m = 0;
    for (int f = 0; f < 200; ++f) {
        if (sph_world_step(w, 1.0f / 240.0f) != SPH_OK) {
            r.failed = 1;
            break;
        }
        sph_stats st;
        sph_world_get_stats(w, &st);
        r.substeps += st.substeps;
        const double T = st.simulated_time * Tscale;
        if (T < 0.5) continue;
        if (T > 3.0) break;
        sph_query q = {0};
        q.positions = xbuf;
        q.capacity = 200000;
        uint32_t n = 0;
        sph_world_query(w, &q, &n);
        float front = 0.0f;
        for (uint32_t i = 0; i < n; ++i) front = fmaxf(front, xbuf[2 * i]);
        const double e = (front / L - ko_at(T)) / ko_at(T);
        se += e * e;
        ++m;
    }
    r.seconds = now_s() - t0; /* includes the queries, small next to the steps */
    r.error = m ? sqrt(se / m) : 1.0;
    r.ms_per_step = 1e3 * r.seconds / (double)(r.substeps ? r.substeps : 1);
    sph_world_destroy(w);
    return r;
}

/* Marks the settings on the Pareto front of (run time, error). */
static void mark_front(result *r, int n)
{
    sph_pareto_point pts[64];
    for (int i = 0; i < n; ++i) {
        pts[i].time = r[i].seconds;
        pts[i].error = r[i].error;
        pts[i].valid = !r[i].failed;
    }
    sph_pareto_mark(pts, n);
    for (int i = 0; i < n; ++i) r[i].pareto = pts[i].on_front;
}

static const char *kname[] = {"mueller", "cubic", "wendland"};

#define MAX_SETTINGS 64

static int build_sweep(setting *out, int full, float base_dx)
{
    int n = 0;
    const setting base = {
        "", base_dx, 2.1f, 1000.0f, 0.4f, SPH_KERNEL_WENDLAND_C2, SPH_EOS_LINEAR, SPH_SOLVER_WCSPH, 0.0f};
    static char labels[MAX_SETTINGS][64];
    const float spacings[] = {2.0f, 1.5f, 1.0f, 0.75f, 0.5f};
    for (int i = 0; i < (full ? 5 : 4); ++i) {
        out[n] = base;
        out[n].spacing = base_dx * spacings[i];
        snprintf(labels[n], 64, "dx %.4f", (double)out[n].spacing);
        out[n].label = labels[n];
        ++n;
    }
    for (int k = 0; k < 3; ++k) {
        if (k == SPH_KERNEL_WENDLAND_C2) continue;
        out[n] = base;
        out[n].kernel = (sph_kernel)k;
        snprintf(labels[n], 64, "kernel %s", kname[k]);
        out[n].label = labels[n];
        ++n;
    }
    const float ratios[] = {1.6f, 2.5f, 3.0f};
    for (int i = 0; i < 3; ++i) {
        out[n] = base;
        out[n].h_ratio = ratios[i];
        snprintf(labels[n], 64, "h %.1f dx", (double)ratios[i]);
        out[n].label = labels[n];
        ++n;
    }
    const float stiff[] = {250.0f, 4000.0f};
    for (int i = 0; i < 2; ++i) {
        out[n] = base;
        out[n].stiffness = stiff[i];
        snprintf(labels[n], 64, "k %.0f", (double)stiff[i]);
        out[n].label = labels[n];
        ++n;
    }
    out[n] = base;
    out[n].eos = SPH_EOS_TAIT;
    out[n].label = "Tait, c0 = 31.6";
    ++n;
    const float cfls[] = {0.2f, 0.8f};
    for (int i = 0; i < 2; ++i) {
        out[n] = base;
        out[n].cfl = cfls[i];
        snprintf(labels[n], 64, "CFL %.1f", (double)cfls[i]);
        out[n].label = labels[n];
        ++n;
    }
    /* the incompressible solver (src/sph_dfsph.c) at three density tolerances */
    const float tols[] = {0.01f, 0.001f, 0.0001f};
    for (int i = 0; i < 3; ++i) {
        out[n] = base;
        out[n].solver = SPH_SOLVER_DFSPH;
        out[n].tolerance = tols[i];
        snprintf(labels[n], 64, "DFSPH tol %g", (double)tols[i]);
        out[n].label = labels[n];
        ++n;
    }
    return n;
}

int main(int argc, char **argv)
{
    int full = 0;
    const char *out_dir = "docs", *only = NULL, *only_settings = NULL;
    for (int i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--full"))
            full = 1;
        else if (!strcmp(argv[i], "--out") && i + 1 < argc)
            out_dir = argv[++i];
        else if (!strcmp(argv[i], "--only") && i + 1 < argc)
            only = argv[++i];
        else if (!strcmp(argv[i], "--settings") && i + 1 < argc)
            only_settings = argv[++i];
        else {
            fprintf(stderr, "usage: %s [--full] [--out DIR] [--only tank2d|dam2d] [--settings TEXT]\n",
                    argv[0]);
            return 2;
        }
    }
    struct {
        const char *name, *title, *error_name;
        result (*run)(const setting *);
        float base_dx;
    } cases[] = {
        {"tank2d", "Hydrostatic tank (2D, 0.4 m deep, 1.5 s)", "worst bin |p - rho0 g d| / (rho0 g H)",
         run_tank, 0.02f},
        {"dam2d", "Dam break (2D, L = 0.25 m, T in [0.5, 3])", "RMS front error vs Koshizuka & Oka", run_dam,
         0.0125f},
    };
    char path[512];
    snprintf(path, sizeof path, "%s/accuracy.md", out_dir);
    FILE *md = fopen(path, "w");
    if (!md) {
        fprintf(stderr, "sph_accuracy: cannot write %s\n", path);
        return 1;
    }
    fprintf(
        md,
        "# What accuracy costs in time\n\nMade by `make accuracy%s` (bench/sph_accuracy.c). Scalar backend, "
        "one core. Each row changes one knob from the default def (Wendland C2, h = 2.1 dx, linear EOS k = "
        "1000, CFL 0.4); the DFSPH rows switch to the incompressible solver at the tolerance given. Time is "
        "wall-clock for the whole run. **Bold** rows are on the Pareto front.\n\n",
        full ? " FULL=1" : "");
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; ++c) {
        if (only && strcmp(only, cases[c].name)) continue;
        setting set[MAX_SETTINGS];
        result res[MAX_SETTINGS];
        int n = build_sweep(set, full, cases[c].base_dx);
        if (only_settings) { /* a quick check of some rows: keep those whose label has the text */
            int kept = 0;
            for (int i = 0; i < n; ++i)
                if (strstr(set[i].label, only_settings)) set[kept++] = set[i];
            n = kept;
        }
        double started = now_s();
        for (int i = 0; i < n; ++i) {
            res[i] = cases[c].run(&set[i]);
            double el = now_s() - started, eta = el / (i + 1) * (n - i - 1);
            printf("%s  setting %2d/%d  %-18s error %.4f  %.1f s  (elapsed %.0f s, ETA %.0f s)\n",
                   cases[c].name, i + 1, n, set[i].label, res[i].error, res[i].seconds, el, eta);
            fflush(stdout);
        }
        mark_front(res, n);
        fprintf(md,
                "## %s\n\nError: %s.\n\n| setting | particles | substeps | ms/substep | run s | error |\n"
                "|---|---|---|---|---|---|\n",
                cases[c].title, cases[c].error_name);
        snprintf(path, sizeof path, "%s/accuracy_%s.dat", out_dir, cases[c].name);
        FILE *dat = fopen(path, "w");
        for (int i = 0; i < n; ++i) {
            const char *bold = res[i].pareto ? "**" : "";
            if (res[i].failed)
                fprintf(md, "| %s | - | - | - | - | failed |\n", set[i].label);
            else
                fprintf(md, "| %s%s%s | %u | %llu | %.3f | %.2f | %s%.4f%s |\n", bold, set[i].label, bold,
                        (unsigned)res[i].particles, (unsigned long long)res[i].substeps, res[i].ms_per_step,
                        res[i].seconds, bold, res[i].error, bold);
            if (dat && !res[i].failed)
                fprintf(dat, "%.4f %.6f %d \"%s\"\n", res[i].seconds, res[i].error, res[i].pareto,
                        set[i].label);
        }
        if (dat) fclose(dat);
        fprintf(md, "\n![error vs time](accuracy_%s.png)\n\n", cases[c].name);
    }
    fprintf(md, "Not yet measured: Poiseuille flow and Taylor-Green decay (they need periodic boundaries), "
                "XSPH (not implemented), the SIMD and OpenCL backends.\n");
    fclose(md);
    printf("wrote %s/accuracy.md\n", out_dir);
    return 0;
}
