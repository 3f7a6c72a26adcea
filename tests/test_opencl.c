/* SPDX-License-Identifier: MIT */
/* The OpenCL backend against the scalar reference: parity in 2D and 3D with
 * and without viscosity, with surface tension and with adhesion (Akinci et
 * al. 2013) and per-sample adhesion factors, effects switched between
 * steps (a disabled effect's kernels absent from the program), domain
 * removal and host-side removal, rigid bodies (a kinematic and a dynamic
 * body, with and without viscosity and adhesion, and a rollback with
 * bodies), the device sort and neighbour search
 * against brute force, rollback, interop buffers, the DFSPH solver (parity
 * with scalar in 2D and 3D with every effect set, determinism, its stats,
 * bodies refused),
 * and the failures (no platform, bad device index, a kernel that does not
 * build, 100 worlds without leaking OpenCL objects).
 *
 * Every test skips, saying why, only when there is no OpenCL platform (or the
 * library was built with OPENCL=0). */
#define _POSIX_C_SOURCE 200809L /* mkdtemp */
#include "test_util.h"

#include <math.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#ifdef SPH_HAVE_OPENCL
#include "sph_opencl_internal.h"
#endif
#include "test_poison.h"

static char skip_reason[512];

static void reason_logger(sph_log_level level, const char *message, void *user)
{
    (void)user;
    if (level >= SPH_LOG_ERROR) snprintf(skip_reason, sizeof skip_reason, "%s", message);
}

/* Skips the calling test when no OpenCL world can be created here. */
static int opencl_missing(void)
{
    sph_world_def def = test_def_wcsph();
    def.backend = SPH_BACKEND_OPENCL;
    def.particle_capacity = 16;
    def.boundary_capacity = 16;
    def.logger.fn = reason_logger;
    sph_world *w = NULL;
    sph_status st = sph_world_create(&def, &w);
    sph_world_destroy(w);
    if (st == SPH_ERR_BACKEND_UNAVAILABLE) {
        print_message("SKIP: no OpenCL platform/device (or built with OPENCL=0): %s\n", skip_reason);
        return 1;
    }
    assert_int_equal(st, SPH_OK);
    return 0;
}

#define REQUIRE_OPENCL()                                                                                     \
    do {                                                                                                     \
        if (opencl_missing()) {                                                                              \
            skip();                                                                                          \
            return;                                                                                          \
        }                                                                                                    \
    } while (0)

/* A small dam break: a fluid column in a closed tank. */
static sph_solver make_dam_solver = SPH_SOLVER_WCSPH;
static sph_kernel make_dam_kernel = SPH_KERNEL_WENDLAND_C2; /* the default def's */
/* Effect strengths of the parity scenes: well above the defaults (1 and 1),
 * so that cohesion and adhesion move the particles far more than the
 * tolerance (each effect test measures how far) and a wrong term shows. */
static const float parity_gamma = 5.0f, parity_beta = 50.0f;

static sph_world *make_dam(int dim, sph_backend backend, uint32_t effects, float dx, test_log *log)
{
    sph_world_def def = test_def(dim, log);
    def.solver = make_dam_solver;
    def.kernel = make_dam_kernel;
    def.backend = backend;
    def.effects = effects;
    def.surface_tension = parity_gamma;
    def.adhesion = parity_beta;
    def.particle_spacing = dx;
    def.particle_capacity = 8192;
    def.boundary_capacity = 16384;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.8f, 0.5f, 0.16f};
    const float cmin[3] = {0, 0, 0}, cmax[3] = {0.25f, 0.35f, 0.16f};
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, dx, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
    assert_int_equal(sph_world_add_box(w, cmin, cmax, NULL, NULL), SPH_OK);
    return w;
}

typedef struct fields {
    uint32_t n;
    float *x, *v, *rho;
    sph_particle_id *id;
} fields;

static void read_fields(const sph_world *w, fields *f)
{
    uint32_t n = sph_world_particle_count(w);
    f->n = n;
    f->x = calloc((size_t)n * 3 + 1, sizeof(float));
    f->v = calloc((size_t)n * 3 + 1, sizeof(float));
    f->rho = calloc((size_t)n + 1, sizeof(float));
    f->id = calloc((size_t)n + 1, sizeof(sph_particle_id));
    sph_query q = {.positions = f->x, .velocities = f->v, .densities = f->rho, .ids = f->id, .capacity = n};
    uint32_t c = 0;
    assert_int_equal(sph_world_query(w, &q, &c), SPH_OK);
    assert_int_equal(c, n);
}

static void free_fields(fields *f)
{
    free(f->x);
    free(f->v);
    free(f->rho);
    free(f->id);
}

/* Compares two worlds; returns the largest position difference (m) and
 * writes the largest relative density difference. */
static double compare(const sph_world *a, const sph_world *b, int dim, double *out_rho_rel)
{
    fields fa, fb;
    read_fields(a, &fa);
    read_fields(b, &fb);
    assert_int_equal(fa.n, fb.n);
    assert_memory_equal(fa.id, fb.id, fa.n * sizeof(sph_particle_id));
    double dx = 0.0, drho = 0.0;
    for (uint32_t i = 0; i < fa.n; ++i) {
        for (int d = 0; d < dim; ++d) {
            assert_true(isfinite(fb.x[dim * i + d]) && isfinite(fb.v[dim * i + d]));
            dx = fmax(dx, fabs((double)fa.x[dim * i + d] - (double)fb.x[dim * i + d]));
        }
        assert_true(isfinite(fb.rho[i]));
        drho = fmax(drho, fabs((double)fa.rho[i] - (double)fb.rho[i]) / (double)fa.rho[i]);
    }
    free_fields(&fa);
    free_fields(&fb);
    *out_rho_rel = drho;
    return dx;
}

/* Stated tolerances, the same with surface tension and adhesion on. On PoCL
 * the two paths agree bitwise (same formulas from src/sph_formulas.h, same
 * sort order, no contraction, correctly rounded division and sqrt; measured
 * 0 after 1 and 200 steps, 2D and 3D, every effect set); devices without
 * correctly rounded sqrt differ by rounding, which a dam break amplifies,
 * hence the margin. */
#define RHO_REL_TOL 1e-4
#define POS_TOL_200 1e-4 /* m, 200 steps; the spacing is 4e-2 */

static const char *effects_label(uint32_t effects)
{
    switch (effects) {
    case SPH_EFFECT_NONE: return "no viscosity";
    case SPH_EFFECT_VISCOSITY: return "viscosity";
    case SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION: return "viscosity + surface tension";
    case SPH_EFFECT_VISCOSITY | SPH_EFFECT_ADHESION: return "viscosity + adhesion";
    case SPH_EFFECT_ALL: return "all effects";
    default: return "effects";
    }
}

/* Returns the largest position difference after 200 steps. */
static double parity(int dim, uint32_t effects, float dx)
{
    test_log la, lb;
    sph_world *a = make_dam(dim, SPH_BACKEND_SCALAR, effects, dx, &la);
    sph_world *b = make_dam(dim, SPH_BACKEND_OPENCL, effects, dx, &lb);
    const float dt = 1.0f / 1000.0f;
    assert_int_equal(sph_world_step(a, dt), SPH_OK);
    assert_int_equal(sph_world_step(b, dt), SPH_OK);
    double rho_rel = 0.0;
    double pos = compare(a, b, dim, &rho_rel);
    print_message("  %dD %s, 1 step: density rel. diff %.3g, position diff %.3g m\n", dim,
                  effects_label(effects), rho_rel, pos);
    assert_true(rho_rel <= RHO_REL_TOL);
    sph_stats sa, sb;
    sph_world_get_stats(a, &sa);
    sph_world_get_stats(b, &sb);
    assert_int_equal(sa.substeps, sb.substeps);
    assert_true(fabs(sa.kinetic_energy - sb.kinetic_energy) <= 1e-4 * sa.kinetic_energy + 1e-9);
    assert_true(fabs(sa.mean_neighbors - sb.mean_neighbors) <= 1e-4f);
    assert_true(fabs(sa.max_density_error - sb.max_density_error) <= 1e-5f);
    for (int s = 1; s < 200; ++s) {
        assert_int_equal(sph_world_step(a, dt), SPH_OK);
        assert_int_equal(sph_world_step(b, dt), SPH_OK);
    }
    pos = compare(a, b, dim, &rho_rel);
    print_message("  %dD %s, 200 steps (%u particles): density rel. diff %.3g, position diff %.3g m\n", dim,
                  effects_label(effects), sph_world_particle_count(a), rho_rel, pos);
    assert_true(pos <= POS_TOL_200);
    if (effects & (SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION)) {
        /* the effect kernels ran on the device, each with its own time */
        sph_world_get_stats(b, &sb);
        const int want[3] = {SPH_PASS_NORMALS, SPH_PASS_SURFACE_TENSION, SPH_PASS_ADHESION};
        const uint32_t need[3] = {SPH_EFFECT_SURFACE_TENSION, SPH_EFFECT_SURFACE_TENSION,
                                  SPH_EFFECT_ADHESION};
        for (int k = 0; k < 3; ++k) {
            assert_int_equal(sb.pass_enabled[want[k]], (effects & need[k]) ? 1 : 0);
            assert_true((sb.pass_seconds[want[k]] > 0.0) == ((effects & need[k]) != 0));
        }
    }
    sph_world_destroy(a);
    sph_world_destroy(b);
    return pos;
}

/* How far an effect moves the particles: the scalar path with and without
 * it after 200 steps. A parity tolerance far below this means a wrong or
 * missing term on the device would fail the parity test. */
static double effect_displacement(int dim, uint32_t with, uint32_t without, float dx)
{
    test_log la, lb;
    sph_world *a = make_dam(dim, SPH_BACKEND_SCALAR, with, dx, &la);
    sph_world *b = make_dam(dim, SPH_BACKEND_SCALAR, without, dx, &lb);
    for (int s = 0; s < 200; ++s) {
        assert_int_equal(sph_world_step(a, 1.0f / 1000.0f), SPH_OK);
        assert_int_equal(sph_world_step(b, 1.0f / 1000.0f), SPH_OK);
    }
    double rho_rel = 0.0;
    const double pos = compare(a, b, dim, &rho_rel);
    sph_world_destroy(a);
    sph_world_destroy(b);
    return pos;
}

static void effect_parity(int dim, uint32_t effect, float dx)
{
    const uint32_t with = SPH_EFFECT_VISCOSITY | effect;
    const double moved = effect_displacement(dim, with, SPH_EFFECT_VISCOSITY, dx);
    const double pos = parity(dim, with, dx);
    print_message(
        "  %dD: the effect itself moves particles up to %.3g m in 200 steps (%.0fx the tolerance)\n", dim,
        moved, moved / POS_TOL_200);
    assert_true(moved > 100.0 * POS_TOL_200);
    assert_true(pos <= POS_TOL_200);
}

static void test_parity_2d_viscosity(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    parity(2, SPH_EFFECT_VISCOSITY, 0.02f);
}

static void test_parity_2d_no_viscosity(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    parity(2, SPH_EFFECT_NONE, 0.02f);
}

static void test_parity_3d_viscosity(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    parity(3, SPH_EFFECT_VISCOSITY, 0.04f);
}

static void test_parity_3d_no_viscosity(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    parity(3, SPH_EFFECT_NONE, 0.04f);
}

/* The other kernel families, each with its own float8 kernel value in the
 * density search (cl/sph_density.cl, sph_cl_kernel_w8), 2D and 3D. */
static void test_parity_kernels(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    const sph_kernel kinds[2] = {SPH_KERNEL_MUELLER, SPH_KERNEL_CUBIC};
    for (int k = 0; k < 2; ++k) {
        make_dam_kernel = kinds[k];
        print_message("  kernel %d:\n", (int)kinds[k]);
        parity(2, SPH_EFFECT_VISCOSITY, 0.02f);
        parity(3, SPH_EFFECT_VISCOSITY, 0.04f);
    }
    make_dam_kernel = SPH_KERNEL_WENDLAND_C2;
}

static void test_parity_2d_surface_tension(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    effect_parity(2, SPH_EFFECT_SURFACE_TENSION, 0.02f);
}

static void test_parity_3d_surface_tension(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    effect_parity(3, SPH_EFFECT_SURFACE_TENSION, 0.04f);
}

static void test_parity_2d_adhesion(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    effect_parity(2, SPH_EFFECT_ADHESION, 0.02f);
}

static void test_parity_3d_adhesion(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    effect_parity(3, SPH_EFFECT_ADHESION, 0.04f);
}

static void test_parity_all_effects(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    parity(2, SPH_EFFECT_ALL, 0.02f);
    parity(3, SPH_EFFECT_ALL, 0.04f);
}

/* Per-sample adhesion factors reach the device in the samples' sorted
 * order: a tank with factor 0.2 and a vertical plate of samples with factor
 * 4 inside it, fluid falling beside the plate. OpenCL matches scalar, and
 * the result differs from the same scene with every factor 1 (so a factor
 * array that were ignored, or read in insertion order, would fail). */
static sph_world *make_plate_scene(sph_backend backend, int mixed, test_log *log)
{
    sph_world_def def = test_def(2, log);
    def.backend = backend;
    def.effects = SPH_EFFECT_VISCOSITY | SPH_EFFECT_ADHESION;
    def.adhesion = parity_beta;
    def.particle_capacity = 2048;
    def.boundary_capacity = 8192;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float tmin[3] = {0, 0, 0}, tmax[3] = {0.6f, 0.5f, 0};
    assert_int_equal(sph_world_set_boundary_adhesion(w, mixed ? 0.2f : 1.0f), SPH_OK);
    assert_int_equal(sph_world_add_boundary_box(w, tmin, tmax, 0.04f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
    float plate[2 * 20];
    for (int k = 0; k < 20; ++k) {
        plate[2 * k] = 0.3f;
        plate[2 * k + 1] = 0.02f * (float)k;
    }
    assert_int_equal(sph_world_set_boundary_adhesion(w, mixed ? 4.0f : 1.0f), SPH_OK);
    assert_int_equal(sph_world_add_boundary_particles(w, 20, plate), SPH_OK);
    const float cmin[3] = {0.15f, 0.1f, 0}, cmax[3] = {0.27f, 0.3f, 0};
    assert_int_equal(sph_world_add_box(w, cmin, cmax, NULL, NULL), SPH_OK);
    return w;
}

static void test_parity_adhesion_factors(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    test_log la, lb, lc;
    sph_world *a = make_plate_scene(SPH_BACKEND_SCALAR, 1, &la);
    sph_world *b = make_plate_scene(SPH_BACKEND_OPENCL, 1, &lb);
    sph_world *c = make_plate_scene(SPH_BACKEND_SCALAR, 0, &lc);
    for (int s = 0; s < 150; ++s) {
        assert_int_equal(sph_world_step(a, 1.0f / 1000.0f), SPH_OK);
        assert_int_equal(sph_world_step(b, 1.0f / 1000.0f), SPH_OK);
        assert_int_equal(sph_world_step(c, 1.0f / 1000.0f), SPH_OK);
    }
    double rho_rel = 0.0;
    const double pos = compare(a, b, 2, &rho_rel);
    const double factors = compare(a, c, 2, &rho_rel);
    print_message(
        "  factors 0.2 (tank) and 4 (plate): OpenCL vs scalar %.3g m; against all factors 1: %.3g m\n", pos,
        factors);
    assert_true(pos <= POS_TOL_200);
    assert_true(factors > 100.0 * POS_TOL_200);
    sph_world_destroy(a);
    sph_world_destroy(b);
    sph_world_destroy(c);
}

static int has_kernel(const sph_stats *s, const char *name)
{
    for (uint32_t k = 0; k < s->device_kernel_count; ++k)
        if (!strcmp(s->device_kernel_names[k], name)) return 1;
    return 0;
}

/* Effects switched on and off between steps: the device particle state is
 * kept across the switch (bitwise), the program is rebuilt with and without
 * the effect kernels (a disabled one's kernel is not in it), and the world
 * keeps matching a scalar world that switches at the same steps. */
static void test_effects_switched_between_steps(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    test_log la, lb;
    sph_world *a = make_dam(2, SPH_BACKEND_SCALAR, SPH_EFFECT_VISCOSITY, 0.02f, &la);
    sph_world *b = make_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 0.02f, &lb);
    const uint32_t plan[4] = {SPH_EFFECT_ALL, SPH_EFFECT_VISCOSITY | SPH_EFFECT_ADHESION,
                              SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION, SPH_EFFECT_VISCOSITY};
    for (int phase = 0; phase < 4; ++phase) {
        for (int s = 0; s < 40; ++s) {
            assert_int_equal(sph_world_step(a, 1.0f / 1000.0f), SPH_OK);
            assert_int_equal(sph_world_step(b, 1.0f / 1000.0f), SPH_OK);
        }
        fields before, after;
        read_fields(b, &before);
        assert_int_equal(sph_world_set_effects(a, plan[phase]), SPH_OK);
        assert_int_equal(sph_world_set_effects(b, plan[phase]), SPH_OK);
        read_fields(b, &after);
        assert_int_equal(before.n, after.n);
        assert_memory_equal(before.id, after.id, before.n * sizeof(sph_particle_id));
        assert_memory_equal(before.x, after.x, before.n * 2 * sizeof(float));
        assert_memory_equal(before.v, after.v, before.n * 2 * sizeof(float));
        assert_memory_equal(before.rho, after.rho, before.n * sizeof(float));
        free_fields(&before);
        free_fields(&after);
        assert_int_equal(sph_world_step(a, 1.0f / 1000.0f), SPH_OK);
        assert_int_equal(sph_world_step(b, 1.0f / 1000.0f), SPH_OK);
        sph_stats sb;
        sph_world_get_stats(b, &sb);
        const int st_on = (plan[phase] & SPH_EFFECT_SURFACE_TENSION) != 0;
        const int ad_on = (plan[phase] & SPH_EFFECT_ADHESION) != 0;
        assert_int_equal(sb.pass_enabled[SPH_PASS_SURFACE_TENSION], st_on);
        assert_int_equal(sb.pass_enabled[SPH_PASS_ADHESION], ad_on);
        assert_int_equal(has_kernel(&sb, "normals"), st_on);
        assert_int_equal(has_kernel(&sb, "surface_tension"), st_on);
        assert_int_equal(has_kernel(&sb, "adhesion"), ad_on);
#ifdef SPH_HAVE_OPENCL
        /* a disabled effect's code is not in the program at all */
        assert_int_equal(sph_opencl_program_has_kernel(b, "normals"), st_on);
        assert_int_equal(sph_opencl_program_has_kernel(b, "surface_tension"), st_on);
        assert_int_equal(sph_opencl_program_has_kernel(b, "adhesion"), ad_on);
        assert_int_equal(sph_opencl_program_has_kernel(b, "density"), 1);
#endif
        double rho_rel = 0.0;
        const double pos = compare(a, b, 2, &rho_rel);
        print_message("  after switching to %s: position diff %.3g m, density rel. diff %.3g\n",
                      effects_label(plan[phase]), pos, rho_rel);
        assert_true(pos <= POS_TOL_200 && rho_rel <= RHO_REL_TOL);
    }
    sph_world_destroy(a);
    sph_world_destroy(b);
}

/* Particles leaving the domain (removed on the device) and removal by id
 * (on the host, uploaded) keep the two paths equal, ids included. */
static void test_parity_removal(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    sph_world *w[2];
    const sph_backend be[2] = {SPH_BACKEND_SCALAR, SPH_BACKEND_OPENCL};
    test_log logs[2];
    for (int k = 0; k < 2; ++k) {
        sph_world_def def = test_def(2, &logs[k]);
        def.backend = be[k];
        def.domain_min[1] = -0.1f; /* a falling block without walls leaves it */
        assert_int_equal(sph_world_create(&def, &w[k]), SPH_OK);
        const float lo[3] = {0, 0, 0}, hi[3] = {0.4f, 0.3f, 0};
        assert_int_equal(sph_world_add_box(w[k], lo, hi, NULL, NULL), SPH_OK);
        const sph_particle_id gone[3] = {5, 77, 120};
        assert_int_equal(sph_world_remove_particles(w[k], 3, gone), SPH_OK);
    }
    for (int s = 0; s < 30; ++s) { /* 0.25 s: the lower part of the block has left */
        for (int k = 0; k < 2; ++k) assert_int_equal(sph_world_step(w[k], 1.0f / 120.0f), SPH_OK);
        if (s == 10) /* t = 0.09 s: these two are still inside */
            for (int k = 0; k < 2; ++k) {
                const sph_particle_id more[2] = {250, 280};
                assert_int_equal(sph_world_remove_particles(w[k], 2, more), SPH_OK);
                const float p[2] = {0.2f, 0.5f};
                assert_int_equal(sph_world_add_particles(w[k], 1, p, NULL, NULL), SPH_OK);
            }
    }
    /* id 0 (bottom row) left the domain on the device: unknown now, on both */
    for (int k = 0; k < 2; ++k) {
        const sph_particle_id first = 0;
        assert_int_equal(sph_world_remove_particles(w[k], 1, &first), SPH_ERR_NOT_FOUND);
    }
    sph_stats sa, sb;
    sph_world_get_stats(w[0], &sa);
    sph_world_get_stats(w[1], &sb);
    assert_true(sa.removed_out_of_domain > 0 && sa.particle_count > 0);
    assert_int_equal(sa.removed_out_of_domain, sb.removed_out_of_domain);
    assert_int_equal(sa.particle_count, sb.particle_count);
    double rho_rel = 0.0;
    const double pos = compare(w[0], w[1], 2, &rho_rel);
    print_message("  %u left the domain, %u remain; position diff %.3g m\n",
                  (unsigned)sa.removed_out_of_domain, (unsigned)sa.particle_count, pos);
    assert_true(pos <= POS_TOL_200);
    for (int k = 0; k < 2; ++k) sph_world_destroy(w[k]);
}

/* A cluster far denser than the rest lattice: every particle has more
 * neighbours than the device's neighbour lists hold (32 in 2D, 64 in 3D),
 * so the pressure kernel (and, with all effects on, the normals, surface
 * tension and adhesion kernels) searches the grid again; still equal to
 * scalar. Under both solvers (DFSPH's kernels search again too, and its
 * pressure cap and displacement guard act here). */
static void test_parity_dense_cluster(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    for (int run = 0; run < 8; ++run) {
        const int dim = 2 + run % 2;
        const uint32_t effects = run % 4 < 2 ? SPH_EFFECT_VISCOSITY : SPH_EFFECT_ALL;
        const sph_solver solver = run < 4 ? SPH_SOLVER_WCSPH : SPH_SOLVER_DFSPH;
        sph_world *w[2];
        const sph_backend be[2] = {SPH_BACKEND_SCALAR, SPH_BACKEND_OPENCL};
        test_log logs[2];
        const uint32_t n = 150;
        float x[450];
        uint32_t r = 7u;
        for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) {
            r = r * 1664525u + 1013904223u;
            x[i] = 0.5f + 0.02f * (float)(r >> 8) / 16777216.0f; /* 150 in one 2 cm box, h = 4.2 cm */
        }
        for (int k = 0; k < 2; ++k) {
            sph_world_def def = test_def(dim, &logs[k]);
            def.backend = be[k];
            def.solver = solver;
            def.effects = effects;
            def.surface_tension = parity_gamma;
            def.adhesion = parity_beta;
            assert_int_equal(sph_world_create(&def, &w[k]), SPH_OK);
            const float tmin[3] = {0.44f, 0.44f, 0.44f}, tmax[3] = {0.58f, 0.58f, 0.58f};
            assert_int_equal(sph_world_add_boundary_box(w[k], tmin, tmax, 0.02f, SPH_BOX_CLOSED, NULL),
                             SPH_OK);
            assert_int_equal(sph_world_add_particles(w[k], n, x, NULL, NULL), SPH_OK);
            assert_int_equal(sph_world_step(w[k], 1e-5f), SPH_OK);
        }
        double rho_rel = 0.0;
        const double pos = compare(w[0], w[1], dim, &rho_rel);
        print_message(
            "  %s %dD %s, 150 particles in one cell: density rel. diff %.3g, position diff %.3g m\n",
            solver == SPH_SOLVER_DFSPH ? "DFSPH" : "WCSPH", dim, effects_label(effects), rho_rel, pos);
        assert_true(rho_rel <= RHO_REL_TOL && pos <= 1e-6);
        for (int k = 0; k < 2; ++k) sph_world_destroy(w[k]);
    }
}

/* A pile of 300 particles at random in one cell (issue 26, item 4): the
 * kernels take the same first particles of the cell as the host's loops
 * (the neighbour cap, SPH_CELL_CAP), so the paths still agree, and count
 * the particles it bit (sph_stats.neighbor_cap_hits) and the pairs alike. */
static void test_parity_capped_pile(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    for (int run = 0; run < 4; ++run) {
        const int dim = 2 + run % 2;
        const sph_solver solver = run < 2 ? SPH_SOLVER_WCSPH : SPH_SOLVER_DFSPH;
        sph_world *w[2];
        const sph_backend be[2] = {SPH_BACKEND_SCALAR, SPH_BACKEND_OPENCL};
        test_log logs[2];
        sph_stats st[2];
        const uint32_t n = 300;
        static float x[3 * 300];
        for (int k = 0; k < 2; ++k) {
            sph_world_def def = test_def(dim, &logs[k]);
            def.backend = be[k];
            def.solver = solver;
            def.effects = SPH_EFFECT_ALL;
            def.surface_tension = parity_gamma;
            def.adhesion = parity_beta;
            assert_int_equal(sph_world_create(&def, &w[k]), SPH_OK);
            const float h = sph_world_smoothing_radius(w[k]),
                        corner = 12.01f * h; /* one cell: h wide from 0 */
            uint32_t r = 3u;
            for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) {
                r = r * 1664525u + 1013904223u;
                x[i] = corner + 0.98f * h * (float)(r >> 8) / 16777216.0f;
            }
            const float tmin[3] = {0.44f, 0.44f, 0.44f}, tmax[3] = {0.58f, 0.58f, 0.58f};
            assert_int_equal(sph_world_add_boundary_box(w[k], tmin, tmax, 0.02f, SPH_BOX_CLOSED, NULL),
                             SPH_OK);
            assert_int_equal(sph_world_add_particles(w[k], n, x, NULL, NULL), SPH_OK);
            assert_int_equal(sph_world_step(w[k], 1e-5f), SPH_OK);
            sph_world_get_stats(w[k], &st[k]);
        }
        double rho_rel = 0.0;
        const double pos = compare(w[0], w[1], dim, &rho_rel);
        print_message(
            "  %s %dD, 300 in one cell: %llu capped (%llu), %.2f neighbours (%.2f), density rel. diff "
            "%.3g, position diff %.3g m\n",
            solver == SPH_SOLVER_DFSPH ? "DFSPH" : "WCSPH", dim, (unsigned long long)st[1].neighbor_cap_hits,
            (unsigned long long)st[0].neighbor_cap_hits, (double)st[1].mean_neighbors,
            (double)st[0].mean_neighbors, rho_rel, pos);
        assert_true(st[0].neighbor_cap_hits == n && st[1].neighbor_cap_hits == n);
        assert_true(st[0].mean_neighbors == st[1].mean_neighbors);
        assert_true(rho_rel <= RHO_REL_TOL && pos <= 1e-6);
        for (int k = 0; k < 2; ++k) sph_world_destroy(w[k]);
    }
}

/* A NaN inside the step rolls the device state back, ids and count too. */
static void test_rollback(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    test_log log;
    sph_world *w = make_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 0.02f, &log);
    assert_int_equal(sph_world_step(w, 0.01f), SPH_OK);
    const float pos[2] = {0.7f, 0.4f};
    assert_int_equal(sph_world_add_particles(w, 1, pos, NULL, NULL), SPH_OK);
    test_poison_last_particle(w); /* a NaN: the API refuses any input that could make one */
    fields before, after;
    read_fields(w, &before);
    assert_int_equal(sph_world_step(w, 0.01f), SPH_ERR_NUMERICAL);
    read_fields(w, &after);
    /* restored, less the bad particle (the last id), which the step removed */
    assert_int_equal(after.n, before.n - 1);
    assert_memory_equal(before.id, after.id, after.n * sizeof(sph_particle_id));
    assert_memory_equal(before.x, after.x, after.n * 2 * sizeof(float));
    assert_memory_equal(before.v, after.v, after.n * 2 * sizeof(float));
    assert_memory_equal(before.rho, after.rho, after.n * sizeof(float));
    free_fields(&before);
    free_fields(&after);
    /* and it goes on */
    assert_int_equal(sph_world_step(w, 0.01f), SPH_OK);
    sph_world_destroy(w);
}

/* ---- rigid bodies (Akinci et al. 2012 coupling) on the device ------------ */

/* The dam break with two bodies: a kinematic disc (ball in 3D) driven
 * through the fluid column while turning, and a box with mass dropped onto
 * it, which the library moves within each step by the fluid's force and
 * gravity. friction scales both bodies' drag (0: free slip). */
static sph_world *make_body_dam(int dim, sph_backend backend, uint32_t effects, float friction,
                                sph_body_id ids[2], test_log *log)
{
    const float dx = dim == 2 ? 0.02f : 0.04f;
    sph_world *w = make_dam(dim, backend, effects, dx, log);
    sph_body_def kin = sph_body_def_default();
    kin.shape = SPH_SHAPE_CIRCLE;
    kin.radius = 0.06f;
    kin.position[0] = 0.40f;
    kin.position[1] = 0.10f;
    kin.position[2] = 0.08f;
    kin.linear_velocity[0] = -1.5f;
    kin.angular_velocity[dim == 2 ? 0 : 2] = 4.0f;
    kin.friction = friction;
    kin.adhesion = 2.0f;
    assert_int_equal(sph_world_add_body(w, &kin, &ids[0]), SPH_OK);
    sph_body_def box = sph_body_def_default();
    box.half_extents[0] = 0.06f;
    box.half_extents[1] = 0.04f;
    box.half_extents[2] = 0.06f;
    box.position[0] = 0.12f;
    box.position[1] = 0.42f;
    box.position[2] = 0.08f;
    box.rotation[dim == 2 ? 0 : 3] = dim == 2 ? 0.3f : 1.0f;
    box.linear_velocity[1] = -1.0f;
    const float vol =
        4.0f * box.half_extents[0] * box.half_extents[1] * (dim == 3 ? 2.0f * box.half_extents[2] : 1.0f);
    box.mass = 0.8f * 1000.0f * vol;
    const float a = 2.0f * box.half_extents[0], b = 2.0f * box.half_extents[1],
                c = 2.0f * box.half_extents[2];
    box.inertia[0] = dim == 2 ? box.mass * (a * a + b * b) / 12.0f : box.mass * (b * b + c * c) / 12.0f;
    box.inertia[1] = box.mass * (a * a + c * c) / 12.0f;
    box.inertia[2] = box.mass * (a * a + b * b) / 12.0f;
    box.friction = friction;
    assert_int_equal(sph_world_add_body(w, &box, &ids[1]), SPH_OK);
    return w;
}

/* Relative difference of two bodies' forces and their largest pose
 * difference (position and rotation components). */
static double body_diff(const sph_world *a, const sph_world *b, sph_body_id id, double *out_pose,
                        float *out_f)
{
    float fa[3], fb[3], ta[3], tb[3], pa[3], pb[3], qa[4], qb[4];
    assert_int_equal(sph_body_get_force(a, id, fa, ta), SPH_OK);
    assert_int_equal(sph_body_get_force(b, id, fb, tb), SPH_OK);
    assert_int_equal(sph_body_get_transform(a, id, pa, qa), SPH_OK);
    assert_int_equal(sph_body_get_transform(b, id, pb, qb), SPH_OK);
    double df = 0.0, fn = 0.0, pose = 0.0;
    for (int k = 0; k < 3; ++k) {
        assert_true(isfinite(fb[k]) && isfinite(tb[k]));
        df += ((double)fa[k] - fb[k]) * ((double)fa[k] - fb[k]);
        fn += (double)fa[k] * fa[k];
        pose = fmax(pose, fabs((double)pa[k] - pb[k]));
    }
    for (int k = 0; k < 4; ++k) pose = fmax(pose, fabs((double)qa[k] - qb[k]));
    *out_pose = pose;
    *out_f = (float)sqrt(fn);
    return fn > 0.0 ? sqrt(df / fn) : sqrt(df);
}

/* Stated tolerance of the bodies' force (relative) and pose (m, rad) after
 * 200 steps; measured 0 on PoCL (bitwise), like the particles. */
#define BODY_FORCE_REL_TOL 1e-3
#define BODY_POSE_TOL 1e-5

/* OpenCL against scalar with both bodies for 200 steps of 1 ms: particles
 * within the parity tolerances above, every body's force within
 * BODY_FORCE_REL_TOL and its pose within BODY_POSE_TOL; the body pass ran
 * on the device. Returns the final particle position difference. */
static double body_parity(int dim, uint32_t effects)
{
    test_log la, lb;
    sph_body_id ia[2], ib[2];
    sph_world *a = make_body_dam(dim, SPH_BACKEND_SCALAR, effects, 1.0f, ia, &la);
    sph_world *b = make_body_dam(dim, SPH_BACKEND_OPENCL, effects, 1.0f, ib, &lb);
    assert_int_equal(ia[0], ib[0]);
    assert_int_equal(ia[1], ib[1]);
    double pos = 0.0, rho_rel = 0.0, worst_f = 0.0, worst_pose = 0.0;
    float fmax_kin = 0.0f, fmax_box = 0.0f;
    for (int s = 1; s <= 200; ++s) {
        assert_int_equal(sph_world_step(a, 1.0f / 1000.0f), SPH_OK);
        assert_int_equal(sph_world_step(b, 1.0f / 1000.0f), SPH_OK);
        if (s % 20) continue;
        for (int k = 0; k < 2; ++k) {
            double pose = 0.0;
            float fa = 0.0f;
            worst_f = fmax(worst_f, body_diff(a, b, ia[k], &pose, &fa));
            worst_pose = fmax(worst_pose, pose);
            if (k == 0)
                fmax_kin = fmaxf(fmax_kin, fa);
            else
                fmax_box = fmaxf(fmax_box, fa);
        }
        pos = fmax(pos, compare(a, b, dim, &rho_rel));
        assert_true(rho_rel <= RHO_REL_TOL);
    }
    sph_stats sa, sb;
    sph_world_get_stats(a, &sa);
    sph_world_get_stats(b, &sb);
    print_message(
        "  %dD bodies, %s, 200 steps (%u particles, %u samples): position diff %.3g m, density rel. "
        "diff %.3g, body force rel. diff %.3g, pose diff %.3g; |F| up to %.3g (disc), %.3g (box)\n",
        dim, effects_label(effects), sph_world_particle_count(a), (unsigned)sb.boundary_count, pos, rho_rel,
        worst_f, worst_pose, (double)fmax_kin, (double)fmax_box);
    assert_int_equal(sa.substeps, sb.substeps);
    assert_int_equal(sb.body_count, 2);
    assert_true(pos <= POS_TOL_200);
    assert_true(worst_f <= BODY_FORCE_REL_TOL);
    assert_true(worst_pose <= BODY_POSE_TOL);
    assert_true(fmax_kin > 1.0f && fmax_box > 1.0f); /* both bodies were in the fluid */
    assert_int_equal(sb.pass_enabled[SPH_PASS_BODY_FORCES], 1);
    assert_true(sb.pass_seconds[SPH_PASS_BODY_FORCES] > 0.0); /* device kernels, timed */
    sph_world_destroy(a);
    sph_world_destroy(b);
    return pos;
}

/* The drag is a large effect in this scene: without it (friction 0) the
 * particles end up far from where they do with it, so a wrong drag on the
 * device would fail the parity test. */
static void test_parity_bodies_2d_viscosity(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    test_log la, lb;
    sph_body_id ia[2], ib[2];
    sph_world *a = make_body_dam(2, SPH_BACKEND_SCALAR, SPH_EFFECT_VISCOSITY, 1.0f, ia, &la);
    sph_world *b = make_body_dam(2, SPH_BACKEND_SCALAR, SPH_EFFECT_VISCOSITY, 0.0f, ib, &lb);
    for (int s = 0; s < 200; ++s) {
        assert_int_equal(sph_world_step(a, 1.0f / 1000.0f), SPH_OK);
        assert_int_equal(sph_world_step(b, 1.0f / 1000.0f), SPH_OK);
    }
    double rho_rel = 0.0;
    const double moved = compare(a, b, 2, &rho_rel);
    sph_world_destroy(a);
    sph_world_destroy(b);
    const double pos = body_parity(2, SPH_EFFECT_VISCOSITY);
    print_message("  2D: the bodies' drag itself moves particles up to %.3g m in 200 steps (%.0fx the "
                  "tolerance)\n",
                  moved, moved / POS_TOL_200);
    assert_true(moved > 100.0 * POS_TOL_200);
    assert_true(pos <= POS_TOL_200);
}

static void test_parity_bodies_2d_no_viscosity(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    body_parity(2, SPH_EFFECT_NONE);
}

static void test_parity_bodies_3d_viscosity(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    body_parity(3, SPH_EFFECT_VISCOSITY);
}

/* Adhesion sees the body samples (their factor is 2) in the adhesion
 * kernel, and the body feels the opposite pull in its reaction. */
static void test_parity_bodies_adhesion(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    body_parity(2, SPH_EFFECT_VISCOSITY | SPH_EFFECT_ADHESION);
    body_parity(3, SPH_EFFECT_VISCOSITY | SPH_EFFECT_ADHESION);
}

/* A box driven through a tank at 4 m/s (as test_no_leak_fast_body in
 * tests/test_bodies.c), started half inside the fluid: the particles it
 * overlaps are pushed out by the wall collision relative to the body's
 * velocity (v - v_b, as sph_wall_collide), which the scenes above, where
 * contact and pressure keep the fluid off the bodies, barely reach. (With
 * the device collision using v alone, the particles end up to 1.2 m
 * apart.) */
static void test_parity_fast_body(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    sph_world *w[2];
    sph_body_id id[2];
    for (int k = 0; k < 2; ++k) {
        sph_world_def def = test_def(2, NULL);
        def.backend = k ? SPH_BACKEND_OPENCL : SPH_BACKEND_SCALAR;
        def.viscosity = 5.0f;
        assert_int_equal(sph_world_create(&def, &w[k]), SPH_OK);
        const float lo[3] = {0, 0, 0}, hi[3] = {1.2f, 1.0f, 0}, fhi[3] = {1.2f, 0.4f, 0};
        assert_int_equal(sph_world_add_boundary_box(w[k], lo, hi, 0.05f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
        const float flo[3] = {0.25f, 0.0f, 0};
        assert_int_equal(sph_world_add_box(w[k], flo, fhi, NULL, NULL), SPH_OK);
        sph_body_def bd = sph_body_def_default();
        bd.half_extents[0] = bd.half_extents[1] = 0.06f;
        bd.position[0] = 0.3f; /* half in the fluid: the particles inside are pushed out */
        bd.position[1] = 0.2f;
        bd.linear_velocity[0] = 4.0f;
        assert_int_equal(sph_world_add_body(w[k], &bd, &id[k]), SPH_OK);
        for (int f = 0; f < 8; ++f) assert_int_equal(sph_world_step(w[k], 1.0f / 60.0f), SPH_OK);
    }
    double rho_rel = 0.0, pose = 0.0;
    float fn = 0.0f;
    const double pos = compare(w[0], w[1], 2, &rho_rel);
    const double df = body_diff(w[0], w[1], id[0], &pose, &fn);
    print_message("  box at 4 m/s, 8 frames (%u particles): position diff %.3g m, density rel. diff %.3g, "
                  "force rel. diff %.3g (|F| %.3g)\n",
                  sph_world_particle_count(w[0]), pos, rho_rel, df, (double)fn);
    assert_true(pos <= POS_TOL_200 && rho_rel <= RHO_REL_TOL);
    assert_true(df <= BODY_FORCE_REL_TOL);
    assert_true(fn > 10.0f);
    for (int k = 0; k < 2; ++k) sph_world_destroy(w[k]);
}

/* A fast body sets the substep: the CFL limit sees its sample speed on the
 * device path as on the host (dt 2.5e-4 s from the fluid alone, half that
 * with a body at 30 m/s next to it). */
static void test_bodies_in_cfl(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    uint32_t substeps[2][2];
    for (int k = 0; k < 2; ++k) {
        sph_world_def def = test_def(2, NULL);
        def.backend = k ? SPH_BACKEND_OPENCL : SPH_BACKEND_SCALAR;
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&def, &w), SPH_OK);
        const float lo[3] = {0, 0, 0}, hi[3] = {0.25f, 0.35f, 0};
        assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
        sph_stats s;
        assert_int_equal(sph_world_step(w, 1e-3f), SPH_OK);
        assert_int_equal(sph_world_get_stats(w, &s), SPH_OK);
        substeps[k][0] = s.substeps;
        sph_body_def bd = sph_body_def_default();
        bd.shape = SPH_SHAPE_CIRCLE;
        bd.radius = 0.05f;
        bd.position[0] = 0.6f;
        bd.position[1] = 0.2f;
        bd.linear_velocity[0] = 30.0f;
        assert_int_equal(sph_world_add_body(w, &bd, NULL), SPH_OK);
        assert_int_equal(sph_world_step(w, 1e-3f), SPH_OK);
        assert_int_equal(sph_world_get_stats(w, &s), SPH_OK);
        substeps[k][1] = s.substeps;
        sph_world_destroy(w);
    }
    print_message("  substeps of 1 ms: %u without a body, %u with one at 30 m/s (scalar %u, %u)\n",
                  (unsigned)substeps[1][0], (unsigned)substeps[1][1], (unsigned)substeps[0][0],
                  (unsigned)substeps[0][1]);
    assert_int_equal(substeps[1][0], substeps[0][0]);
    assert_int_equal(substeps[1][1], substeps[0][1]);
    assert_true(substeps[1][1] >= 2 * substeps[1][0]); /* (c0 + 30) / c0 ~ 1.95, rounded up */
}

/* A NaN inside a step with bodies: the device particles and the bodies go
 * back to the start of the step (the samples are placed again and uploaded
 * through boundary_moved), and the world goes on exactly as the scalar one
 * put through the same failure. */
static void test_rollback_with_bodies(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    test_log la, lb;
    sph_body_id ids[2][2];
    sph_world *w[2] = {make_body_dam(2, SPH_BACKEND_SCALAR, SPH_EFFECT_VISCOSITY, 1.0f, ids[0], &la),
                       make_body_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 1.0f, ids[1], &lb)};
    for (int k = 0; k < 2; ++k) {
        for (int s = 0; s < 30; ++s) assert_int_equal(sph_world_step(w[k], 1.0f / 1000.0f), SPH_OK);
        float p0[3], q0[4], p1[3], q1[4];
        assert_int_equal(sph_body_get_transform(w[k], ids[k][1], p0, q0), SPH_OK);
        const float pos[2] = {0.7f, 0.4f};
        assert_int_equal(sph_world_add_particles(w[k], 1, pos, NULL, NULL), SPH_OK);
        test_poison_last_particle(w[k]); /* a NaN, as in test_rollback */
        fields before, after;
        read_fields(w[k], &before);
        assert_int_equal(sph_world_step(w[k], 1.0f / 1000.0f), SPH_ERR_NUMERICAL);
        read_fields(w[k], &after);
        assert_int_equal(after.n, before.n - 1); /* less the bad particle, removed by the step */
        assert_memory_equal(before.x, after.x, after.n * 2 * sizeof(float));
        assert_memory_equal(before.v, after.v, after.n * 2 * sizeof(float));
        free_fields(&before);
        free_fields(&after);
        assert_int_equal(sph_body_get_transform(w[k], ids[k][1], p1, q1), SPH_OK);
        assert_memory_equal(p0, p1, sizeof p0);
        assert_memory_equal(q0, q1, sizeof q0);
        for (int s = 0; s < 30; ++s) assert_int_equal(sph_world_step(w[k], 1.0f / 1000.0f), SPH_OK);
    }
    double rho_rel = 0.0, pose = 0.0;
    float f = 0.0f;
    const double pos = compare(w[0], w[1], 2, &rho_rel);
    const double df = body_diff(w[0], w[1], ids[0][1], &pose, &f);
    print_message("  rollback with bodies, 30 steps on: position diff %.3g m, box force rel. diff %.3g, pose "
                  "diff %.3g\n",
                  pos, df, pose);
    assert_true(pos <= POS_TOL_200 && rho_rel <= RHO_REL_TOL);
    assert_true(df <= BODY_FORCE_REL_TOL && pose <= BODY_POSE_TOL);
    for (int k = 0; k < 2; ++k) sph_world_destroy(w[k]);
}

/* ---- neighbour search on the device against brute force ------------------ */

#ifdef SPH_HAVE_OPENCL
static uint32_t rng = 99u;
static float frand(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 17;
    rng ^= rng << 5;
    return (float)(rng >> 8) / 16777216.0f;
}

static void check_neighbors(int dim, uint32_t capacity, const float *x, uint32_t n)
{
    sph_world_def def = test_def(dim, NULL);
    def.backend = SPH_BACKEND_OPENCL;
    def.particle_capacity = capacity; /* small capacity: a small hash table, many collisions */
    def.boundary_capacity = 0;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_int_equal(sph_world_add_particles(w, n, x, NULL, NULL), SPH_OK);
    uint32_t *cnt = calloc(n, sizeof *cnt), *sum = calloc(n, sizeof *sum);
    assert_int_equal(sph_opencl_debug_neighbors(w, cnt, sum), SPH_OK);
    const float h = sph_world_smoothing_radius(w), h2 = h * h;
    uint64_t total = 0;
    for (uint32_t i = 0; i < n; ++i) {
        uint32_t c = 0, s = 0;
        for (uint32_t j = 0; j < n; ++j) {
            float r2 = 0.0f;
            for (int d = 0; d < dim; ++d) {
                const float dd = x[dim * i + d] - x[dim * j + d];
                r2 += dd * dd;
            }
            if (r2 < h2) {
                ++c;
                s += sph_cl_mix(j); /* ids are 0..n-1 in insertion order */
            }
        }
        if (c != cnt[i] || s != sum[i])
            fail_msg("particle %u: device %u neighbours (sum %08x), brute force %u (sum %08x)", (unsigned)i,
                     (unsigned)cnt[i], (unsigned)sum[i], (unsigned)c, (unsigned)s);
        total += c;
    }
    assert_true(total >= n);
    free(cnt);
    free(sum);
    sph_world_destroy(w);
}
#endif

static void test_neighbors_brute_force(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
#ifdef SPH_HAVE_OPENCL
    const float h = 2.1f * 0.02f;
    for (int dim = 2; dim <= 3; ++dim) {
        const uint32_t n = 600;
        float *x = malloc(sizeof(float) * 3 * n);
        /* a random cloud over a few dozen cells */
        for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) x[i] = 0.3f * frand();
        check_neighbors(dim, 4096, x, n);
        /* all particles in one cell: one bucket holds them all (no cap) */
        for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) x[i] = 0.1f * h + 0.8f * h * frand();
        check_neighbors(dim, n, x, n);
        /* capacity n: a 2048-bucket table for ~2300 (2D) or ~110000 (3D)
         * occupied cells, so buckets mix far-apart cells and only the
         * true-coordinate test keeps them apart */
        for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) x[i] = 2.0f * frand() - 1.0f;
        check_neighbors(dim, n, x, n);
        /* far from the origin, negative coordinates */
        for (uint32_t i = 0; i < n * (uint32_t)dim; ++i) x[i] = -5000.0f + 0.5f * frand();
        check_neighbors(dim, 4096, x, n);
        free(x);
    }
    /* the smallest table (64 buckets) with 40 particles over ~1000 cells */
    {
        const uint32_t n = 40;
        float x[80];
        for (uint32_t i = 0; i < 2 * n; ++i) x[i] = 1.5f * frand();
        check_neighbors(2, n, x, n);
    }
#endif
}

/* ---- interop ------------------------------------------------------------ */

static void test_interop_buffers(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
#ifdef SPH_HAVE_OPENCL
    test_log log;
    sph_world *w = make_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 0.02f, &log);
    assert_int_equal(sph_world_step(w, 0.005f), SPH_OK);
    sph_opencl_buffers b;
    assert_int_equal(sph_world_opencl_buffers(w, &b), SPH_OK);
    assert_int_equal(b.count, sph_world_particle_count(w));
    assert_int_equal(b.dim, 2);
    float *xd = malloc(sizeof(float) * 2 * b.count);
    uint32_t *idd = malloc(sizeof(uint32_t) * b.count);
    assert_int_equal(
        clEnqueueReadBuffer(b.queue, b.positions, CL_TRUE, 0, sizeof(float) * 2 * b.count, xd, 0, NULL, NULL),
        CL_SUCCESS);
    assert_int_equal(
        clEnqueueReadBuffer(b.queue, b.ids, CL_TRUE, 0, sizeof(uint32_t) * b.count, idd, 0, NULL, NULL),
        CL_SUCCESS);
    fields f;
    read_fields(w, &f);
    for (uint32_t k = 0; k < b.count; ++k) { /* slot k holds id idd[k]; ids are 0..n-1 here */
        assert_true(idd[k] < f.n && f.id[idd[k]] == idd[k]);
        assert_memory_equal(xd + 2 * k, f.x + 2 * idd[k], 2 * sizeof(float));
    }
    free_fields(&f);
    free(xd);
    free(idd);
    /* a scalar world has no buffers */
    sph_world_def def = test_def(2, &log);
    sph_world *s = NULL;
    assert_int_equal(sph_world_create(&def, &s), SPH_OK);
    assert_int_equal(sph_world_opencl_buffers(s, &b), SPH_ERR_BACKEND_UNAVAILABLE);
    sph_world_destroy(s);
    sph_world_destroy(w);
#endif
}

/* An engine's own context and queue, given in the def. */
static void test_external_queue(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
#ifdef SPH_HAVE_OPENCL
    cl_platform_id plat;
    cl_device_id dev;
    assert_int_equal(clGetPlatformIDs(1, &plat, NULL), CL_SUCCESS);
    assert_int_equal(clGetDeviceIDs(plat, CL_DEVICE_TYPE_ALL, 1, &dev, NULL), CL_SUCCESS);
    cl_int err;
    cl_context ctx = clCreateContext(NULL, 1, &dev, NULL, NULL, &err);
    assert_int_equal(err, CL_SUCCESS);
    cl_command_queue q = clCreateCommandQueue(ctx, dev, 0, &err); /* no profiling: times are 0 */
    assert_int_equal(err, CL_SUCCESS);
    test_log log;
    sph_world_def def = test_def(2, &log);
    def.backend = SPH_BACKEND_OPENCL;
    def.opencl_context = ctx;
    assert_int_equal(sph_world_create(&def, &(sph_world *){NULL}),
                     SPH_ERR_INVALID_PARAMETER); /* both or neither */
    def.opencl_queue = q;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float p[4] = {0.1f, 0.1f, 0.12f, 0.1f};
    assert_int_equal(sph_world_add_particles(w, 2, p, NULL, NULL), SPH_OK);
    assert_int_equal(sph_world_step(w, 0.01f), SPH_OK);
    sph_opencl_buffers b;
    assert_int_equal(sph_world_opencl_buffers(w, &b), SPH_OK);
    assert_ptr_equal(b.queue, q);
    assert_ptr_equal(b.context, ctx);
    sph_world_destroy(w);
    clReleaseCommandQueue(q);
    clReleaseContext(ctx);
#endif
}

/* ---- failures ------------------------------------------------------------- */

static void test_invalid_device_index(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    test_log log;
    sph_world_def def = test_def(2, &log);
    def.backend = SPH_BACKEND_OPENCL;
    def.opencl_device = 99;
    sph_world *w = (sph_world *)&log;
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_INVALID_PARAMETER);
    assert_null(w);
    assert_non_null(strstr(log.last, "opencl_device 99"));
    def = test_def(2, &log);
    def.backend = SPH_BACKEND_OPENCL;
    def.opencl_platform = 42;
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_INVALID_PARAMETER);
    assert_non_null(strstr(log.last, "opencl_platform 42"));
    def.opencl_platform = -3;
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_INVALID_PARAMETER);
    /* AUTO takes OpenCL only on a GPU (on a CPU the SIMD path is faster),
     * and an OpenCL CPU device when a device type asks for one */
    def = test_def(2, &log);
    def.backend = SPH_BACKEND_OPENCL;
    def.opencl_device_type = SPH_DEVICE_GPU;
    const int have_gpu = sph_world_create(&def, &w) == SPH_OK;
    if (have_gpu) sph_world_destroy(w);
    def = test_def(2, &log);
    def.backend = SPH_BACKEND_AUTO;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_int_equal(sph_world_backend(w), have_gpu ? SPH_BACKEND_OPENCL : SPH_BACKEND_SIMD);
    sph_world_destroy(w);
    def.opencl_device_type = SPH_DEVICE_ANY;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_int_equal(sph_world_backend(w), SPH_BACKEND_OPENCL);
    sph_world_destroy(w);
    /* AUTO with a bad index falls back to the next backend (simd), logged as info */
    def = test_def(2, &log);
    def.backend = SPH_BACKEND_AUTO;
    def.opencl_device = 99;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_int_equal(sph_world_backend(w), SPH_BACKEND_SIMD);
    sph_world_destroy(w);
    /* a good index afterwards works: nothing was left broken */
    def = test_def(2, &log);
    def.backend = SPH_BACKEND_OPENCL;
    def.opencl_device = 0;
    def.opencl_device_type = SPH_DEVICE_ANY;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    assert_int_equal(sph_world_backend(w), SPH_BACKEND_OPENCL);
    sph_world_destroy(w);
}

typedef struct build_log {
    int lines, errors;
    char last[512];
} build_log;

static void build_log_fn(sph_log_level level, const char *message, void *user)
{
    build_log *b = (build_log *)user;
    if (strstr(message, "OpenCL build log:")) b->lines++;
    if (level >= SPH_LOG_ERROR) b->errors++;
    snprintf(b->last, sizeof b->last, "%s", message);
}

static void test_kernel_build_failure(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    build_log b = {0, 0, ""};
    sph_world_def def = test_def_wcsph();
    def.backend = SPH_BACKEND_OPENCL;
    def.logger.fn = build_log_fn;
    def.logger.user = &b;
    def.opencl_build_options = "-DSPH_KERNEL=no_such_kernel(";
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_KERNEL_BUILD);
    assert_null(w);
    assert_true(b.lines > 0); /* the compiler's messages reached the logger */
    print_message("  %d build log lines logged, last message: %s\n", b.lines, b.last);
    /* a missing source directory fails the same way */
    memset(&b, 0, sizeof b);
    def.opencl_build_options = NULL;
    def.opencl_source_dir = "/nonexistent/cl";
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_KERNEL_BUILD);
    assert_non_null(strstr(b.last, "could not start"));
    /* the process is fine: a good world builds and steps */
    def.opencl_source_dir = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    const float p[2] = {0.1f, 0.1f};
    assert_int_equal(sph_world_add_particles(w, 1, p, NULL, NULL), SPH_OK);
    assert_int_equal(sph_world_step(w, 0.01f), SPH_OK);
    sph_world_destroy(w);
}

/* SPH_CL_DIR-style loading from a directory: the tests run from the source
 * tree root (make) or the build directory (ctest sets CL_DIR). */
static void test_source_dir(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
#ifdef SPH_TEST_CL_DIR
    const char *dir = SPH_TEST_CL_DIR;
#else
    const char *dir = "cl";
#endif
    test_log log;
    sph_world_def def = test_def(2, &log);
    def.backend = SPH_BACKEND_OPENCL;
    def.opencl_source_dir = dir;
    sph_world *w = NULL;
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    sph_stats st;
    sph_world_get_stats(w, &st);
    assert_true(st.program_build_seconds > 0.0);
    sph_world_destroy(w);
    /* the environment variable does the same; a bad directory fails the build */
    def.opencl_source_dir = NULL;
    setenv("SPH_CL_DIR", "/nonexistent/cl", 1);
    assert_int_equal(sph_world_create(&def, &w), SPH_ERR_KERNEL_BUILD);
    setenv("SPH_CL_DIR", dir, 1);
    assert_int_equal(sph_world_create(&def, &w), SPH_OK);
    sph_world_destroy(w);
    unsetenv("SPH_CL_DIR");
}

static void test_stats_and_cache(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    test_log la, lb;
    sph_world *a = make_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 0.02f, &la);
    sph_world *b = make_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 0.02f, &lb);
    sph_stats sa, sb;
    sph_world_get_stats(b, &sb);
    assert_int_equal(sb.program_from_cache, 1); /* the same options as a: no second build */
    assert_int_equal(sph_world_step(a, 0.005f), SPH_OK);
    sph_world_get_stats(a, &sa);
    assert_true(sa.device_kernel_count > 10 && sa.device_kernel_count <= SPH_MAX_DEVICE_KERNELS);
    double total = 0.0;
    int saw_pressure = 0;
    for (uint32_t k = 0; k < sa.device_kernel_count; ++k) {
        assert_non_null(sa.device_kernel_names[k]);
        assert_true(sa.device_kernel_seconds[k] >= 0.0);
        total += sa.device_kernel_seconds[k];
        saw_pressure |= !strcmp(sa.device_kernel_names[k], "pressure");
    }
    assert_true(saw_pressure);
    assert_true(total > 0.0);
    assert_true(sa.pass_seconds[SPH_PASS_DENSITY] > 0.0);
    sph_world_destroy(a);
    sph_world_destroy(b);
    /* no viscosity: the pass is not in the pipeline */
    sph_world *c = make_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_NONE, 0.02f, &la);
    assert_int_equal(sph_world_step(c, 0.005f), SPH_OK);
    sph_world_get_stats(c, &sa);
    assert_int_equal(sa.pass_enabled[SPH_PASS_VISCOSITY], 0);
    sph_world_destroy(c);
}

/* ---- SPH_SOLVER_DFSPH on the device (cl/sph_dfsph.cl) ------------------ */

/* Stated tolerances of the DFSPH parity. The kernels evaluate the scalar
 * passes' formulas in their order, so per iteration the two paths agree as
 * WCSPH's do; the one designed difference is the mean error, a float tree
 * sum on the device against a double sum on the host, which can end a solve
 * that lands right at its tolerance one iteration apart (then the
 * particles differ by a fraction of that iteration's correction). */
#define DFSPH_STEPS 60
#define DFSPH_POS_TOL 1e-3 /* m, after DFSPH_STEPS steps of 1/250 s; the spacing is 2e-2 (2D), 4e-2 (3D) */

static void dfsph_stats_equal(const sph_stats *sa, const sph_stats *sb, int *worst_it)
{
    assert_int_equal(sa->substeps, sb->substeps);
    const int dd = abs((int)sa->density_iterations - (int)sb->density_iterations);
    const int dv = abs((int)sa->divergence_iterations - (int)sb->divergence_iterations);
    assert_true(dd <= (int)sa->substeps && dv <= (int)sa->substeps); /* within 1 per solve */
    if (dd > *worst_it) *worst_it = dd;
    if (dv > *worst_it) *worst_it = dv;
    if (getenv("SPH_TEST_VERBOSE"))
        print_message("    it %u+%u / %u+%u, err %.9g %.9g / %.9g %.9g\n", sa->density_iterations,
                      sa->divergence_iterations, sb->density_iterations, sb->divergence_iterations,
                      (double)sa->density_solve_error, (double)sa->divergence_solve_error,
                      (double)sb->density_solve_error, (double)sb->divergence_solve_error);
    assert_int_equal(sa->solver_unconverged, sb->solver_unconverged);
    assert_true(isfinite(sb->density_solve_error) && isfinite(sb->divergence_solve_error));
    assert_true(fabsf(sa->density_solve_error - sb->density_solve_error) <=
                1e-3f * sa->density_solve_error + 1e-7f + (dd ? sa->density_solve_error : 0.0f));
    assert_true(fabsf(sa->divergence_solve_error - sb->divergence_solve_error) <=
                1e-3f * sa->divergence_solve_error + 1e-7f + (dv ? sa->divergence_solve_error : 0.0f));
}

/* Scalar and OpenCL DFSPH on the same dam break: densities after one step,
 * iteration counts and solve errors every step, positions after
 * DFSPH_STEPS. Returns the position difference. */
static double dfsph_parity(int dim, uint32_t effects, float dx)
{
    test_log la, lb;
    make_dam_solver = SPH_SOLVER_DFSPH;
    sph_world *a = make_dam(dim, SPH_BACKEND_SCALAR, effects, dx, &la);
    sph_world *b = make_dam(dim, SPH_BACKEND_OPENCL, effects, dx, &lb);
    make_dam_solver = SPH_SOLVER_WCSPH;
    assert_int_equal(sph_world_backend(b), SPH_BACKEND_OPENCL);
    const float dt = 1.0f / 250.0f;
    assert_int_equal(sph_world_step(a, dt), SPH_OK);
    assert_int_equal(sph_world_step(b, dt), SPH_OK);
    double rho_rel = 0.0, pos = compare(a, b, dim, &rho_rel);
    sph_stats sa, sb;
    sph_world_get_stats(a, &sa);
    sph_world_get_stats(b, &sb);
    int worst_it = 0;
    uint64_t its_a = 0, its_b = 0;
    print_message("  DFSPH %dD %s, 1 step: density rel. diff %.3g, position diff %.3g m, iterations %u+%u "
                  "(scalar) %u+%u (OpenCL)\n",
                  dim, effects_label(effects), rho_rel, pos, sa.density_iterations, sa.divergence_iterations,
                  sb.density_iterations, sb.divergence_iterations);
    assert_true(rho_rel <= RHO_REL_TOL);
    dfsph_stats_equal(&sa, &sb, &worst_it);
    assert_true(sb.density_iterations >= 2 * sb.substeps && sb.divergence_iterations >= sb.substeps);
    assert_true(fabs(sa.mean_neighbors - sb.mean_neighbors) <= 1e-4f);
    assert_true(fabs(sa.max_density_error - sb.max_density_error) <= 1e-5f);
    assert_true(fabs(sa.kinetic_energy - sb.kinetic_energy) <= 1e-3 * sa.kinetic_energy + 1e-9);
    for (int s = 1; s < DFSPH_STEPS; ++s) {
        assert_int_equal(sph_world_step(a, dt), SPH_OK);
        assert_int_equal(sph_world_step(b, dt), SPH_OK);
        sph_world_get_stats(a, &sa);
        sph_world_get_stats(b, &sb);
        dfsph_stats_equal(&sa, &sb, &worst_it);
        its_a += sa.density_iterations + sa.divergence_iterations;
        its_b += sb.density_iterations + sb.divergence_iterations;
    }
    pos = compare(a, b, dim, &rho_rel);
    print_message("  DFSPH %dD %s, %d steps (%u particles): density rel. diff %.3g, position diff %.3g m; "
                  "iterations %llu (scalar) %llu (OpenCL), worst step apart by %d\n",
                  dim, effects_label(effects), DFSPH_STEPS, sph_world_particle_count(a), rho_rel, pos,
                  (unsigned long long)its_a, (unsigned long long)its_b, worst_it);
    assert_true(pos <= DFSPH_POS_TOL);
    /* the solver ran on the device, pass by pass */
    assert_true(sb.pass_enabled[SPH_PASS_DENSITY_SOLVE] && sb.pass_seconds[SPH_PASS_DENSITY_SOLVE] > 0.0);
    assert_true(sb.pass_seconds[SPH_PASS_DIVERGENCE_SOLVE] > 0.0 &&
                sb.pass_seconds[SPH_PASS_DFSPH_FACTOR] > 0.0);
    assert_false(sb.pass_enabled[SPH_PASS_PRESSURE] || sb.pass_enabled[SPH_PASS_INTEGRATE]);
    sph_world_destroy(a);
    sph_world_destroy(b);
    return pos;
}

static void test_dfsph_parity_2d(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    dfsph_parity(2, SPH_EFFECT_VISCOSITY, 0.02f);
    dfsph_parity(2, SPH_EFFECT_NONE, 0.02f);
    dfsph_parity(2, SPH_EFFECT_VISCOSITY, 0.01f); /* 875 particles: 14 items per lane of the sum */
}

static void test_dfsph_parity_3d(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    dfsph_parity(3, SPH_EFFECT_VISCOSITY, 0.04f);
    dfsph_parity(3, SPH_EFFECT_NONE, 0.04f);
}

static void test_dfsph_parity_effects(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    dfsph_parity(2, SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION, 0.02f);
    dfsph_parity(2, SPH_EFFECT_VISCOSITY | SPH_EFFECT_ADHESION, 0.02f);
    dfsph_parity(3, SPH_EFFECT_ALL, 0.04f);
}

/* Rigid bodies in a DFSPH world on the device (cl/sph_dfsph.cl: the moving
 * samples in the divergence source, the solves' reaction per sample, the
 * advection's collisions booked), against the scalar path: the dam break
 * with the kinematic disc (ball) and the dropped box of make_body_dam for
 * DFSPH_BODY_STEPS steps of 2 ms. Measured bitwise equal on PoCL (0 for
 * every difference below); the tolerances are those of the WCSPH body
 * parity. The box's velocity is its pose's change over the last step. */
#define DFSPH_BODY_STEPS 100
static void dfsph_body_parity(int dim, uint32_t effects)
{
    test_log la, lb;
    sph_body_id ia[2], ib[2];
    make_dam_solver = SPH_SOLVER_DFSPH;
    sph_world *a = make_body_dam(dim, SPH_BACKEND_SCALAR, effects, 1.0f, ia, &la);
    sph_world *b = make_body_dam(dim, SPH_BACKEND_OPENCL, effects, 1.0f, ib, &lb);
    make_dam_solver = SPH_SOLVER_WCSPH;
    assert_int_equal(sph_world_backend(b), SPH_BACKEND_OPENCL);
    const float dt = 1.0f / 500.0f;
    double pos = 0.0, rho_rel = 0.0, worst_f = 0.0, worst_pose = 0.0, dv = 0.0;
    float fmax_kin = 0.0f, fmax_box = 0.0f, prev[2][3] = {{0}}, vbox = 0.0f;
    int worst_it = 0;
    for (int s = 1; s <= DFSPH_BODY_STEPS; ++s) {
        for (int k = 0; k < 2; ++k) {
            float q[4];
            assert_int_equal(sph_body_get_transform(k ? b : a, k ? ib[1] : ia[1], prev[k], q), SPH_OK);
        }
        assert_int_equal(sph_world_step(a, dt), SPH_OK);
        assert_int_equal(sph_world_step(b, dt), SPH_OK);
        sph_stats sa, sb;
        sph_world_get_stats(a, &sa);
        sph_world_get_stats(b, &sb);
        dfsph_stats_equal(&sa, &sb, &worst_it);
        assert_int_equal(sa.substeps, sb.substeps);
        if (s % 10 && s != DFSPH_BODY_STEPS) continue;
        for (int k = 0; k < 2; ++k) {
            double pose = 0.0;
            float fa = 0.0f;
            worst_f = fmax(worst_f, body_diff(a, b, ia[k], &pose, &fa));
            worst_pose = fmax(worst_pose, pose);
            if (k == 0)
                fmax_kin = fmaxf(fmax_kin, fa);
            else
                fmax_box = fmaxf(fmax_box, fa);
        }
        pos = fmax(pos, compare(a, b, dim, &rho_rel));
        assert_true(rho_rel <= RHO_REL_TOL);
    }
    float pa[3], pb[3], q[4];
    assert_int_equal(sph_body_get_transform(a, ia[1], pa, q), SPH_OK);
    assert_int_equal(sph_body_get_transform(b, ib[1], pb, q), SPH_OK);
    for (int k = 0; k < dim; ++k) {
        const double va = (pa[k] - prev[0][k]) / dt, vb = (pb[k] - prev[1][k]) / dt;
        assert_true(isfinite(vb));
        dv = fmax(dv, fabs(va - vb));
        if (k == 1) vbox = (float)va;
    }
    sph_stats sa, sb;
    sph_world_get_stats(a, &sa);
    sph_world_get_stats(b, &sb);
    print_message("  DFSPH %dD bodies, %s, %d steps (%u particles, %u samples): position diff %.3g m, "
                  "density rel. diff %.3g, body force rel. diff %.3g, pose diff %.3g, box velocity diff "
                  "%.3g m/s (box vy %.3g m/s); |F| up to %.3g (disc), %.3g (box), worst step apart by %d\n",
                  dim, effects_label(effects), DFSPH_BODY_STEPS, sph_world_particle_count(a),
                  (unsigned)sb.boundary_count, pos, rho_rel, worst_f, worst_pose, dv, (double)vbox,
                  (double)fmax_kin, (double)fmax_box, worst_it);
    assert_int_equal(sph_world_particle_count(a), sph_world_particle_count(b));
    assert_int_equal(sb.body_count, 2);
    assert_true(pos <= POS_TOL_200);
    assert_true(worst_f <= BODY_FORCE_REL_TOL);
    assert_true(worst_pose <= BODY_POSE_TOL);
    assert_true(dv <= 1e-3);
    assert_true(fmax_kin > 1.0f && fmax_box > 1.0f); /* both bodies were in the fluid */
    assert_true(sb.pass_enabled[SPH_PASS_BODY_FORCES] && sb.pass_enabled[SPH_PASS_DENSITY_SOLVE]);
    int saw = 0;
    for (uint32_t k = 0; k < sb.device_kernel_count; ++k)
        saw += (!strcmp(sb.device_kernel_names[k], "dfsph_body_reaction") ||
                !strcmp(sb.device_kernel_names[k], "dfsph_integrate")) &&
               sb.device_kernel_seconds[k] > 0.0;
    assert_int_equal(saw, 2); /* the coupling ran on the device */
    sph_world_destroy(a);
    sph_world_destroy(b);
}

static void test_dfsph_parity_bodies_2d(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    dfsph_body_parity(2, SPH_EFFECT_VISCOSITY);
    dfsph_body_parity(2, SPH_EFFECT_NONE);
}

static void test_dfsph_parity_bodies_3d(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    dfsph_body_parity(3, SPH_EFFECT_VISCOSITY);
}

/* With adhesion, whose reaction the body forces pass books before the
 * solves' pressure. */
static void test_dfsph_parity_bodies_adhesion(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    dfsph_body_parity(2, SPH_EFFECT_VISCOSITY | SPH_EFFECT_ADHESION);
}

/* The same OpenCL DFSPH run twice: bitwise the same particles and stats
 * (the solves' sums are fixed-order trees, so no decision depends on how
 * the device scheduled its work-groups). */
static void test_dfsph_deterministic(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    for (int dim = 2; dim <= 3; ++dim) {
        test_log la, lb;
        const float dx = dim == 2 ? 0.02f : 0.04f;
        make_dam_solver = SPH_SOLVER_DFSPH;
        sph_world *a = make_dam(dim, SPH_BACKEND_OPENCL, SPH_EFFECT_ALL, dx, &la);
        sph_world *b = make_dam(dim, SPH_BACKEND_OPENCL, SPH_EFFECT_ALL, dx, &lb);
        make_dam_solver = SPH_SOLVER_WCSPH;
        for (int s = 0; s < 40; ++s) {
            assert_int_equal(sph_world_step(a, 1.0f / 250.0f), SPH_OK);
            assert_int_equal(sph_world_step(b, 1.0f / 250.0f), SPH_OK);
            sph_stats sa, sb;
            sph_world_get_stats(a, &sa);
            sph_world_get_stats(b, &sb);
            assert_int_equal(sa.density_iterations, sb.density_iterations);
            assert_int_equal(sa.divergence_iterations, sb.divergence_iterations);
            assert_memory_equal(&sa.density_solve_error, &sb.density_solve_error, sizeof(float));
            assert_memory_equal(&sa.divergence_solve_error, &sb.divergence_solve_error, sizeof(float));
        }
        fields fa, fb;
        read_fields(a, &fa);
        read_fields(b, &fb);
        assert_int_equal(fa.n, fb.n);
        assert_memory_equal(fa.x, fb.x, (size_t)fa.n * dim * sizeof(float));
        assert_memory_equal(fa.v, fb.v, (size_t)fa.n * dim * sizeof(float));
        assert_memory_equal(fa.rho, fb.rho, (size_t)fa.n * sizeof(float));
        assert_memory_equal(fa.id, fb.id, (size_t)fa.n * sizeof(sph_particle_id));
        print_message("  DFSPH %dD, all effects, 40 steps twice: %u particles bitwise equal\n", dim, fa.n);
        free_fields(&fa);
        free_fields(&fb);
        sph_world_destroy(a);
        sph_world_destroy(b);
    }
}

/* The stats fields as the scalar path reports them: an iteration cap of 2
 * with a tolerance no solve reaches counts every solve unconverged on both
 * paths; the DFSPH kernels are in a DFSPH world's program only; rigid
 * bodies stay refused on a DFSPH world, with the reason logged. */
static void test_dfsph_stats(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
    sph_world *w[2];
    sph_stats st[2];
    for (int k = 0; k < 2; ++k) {
        test_log log;
        sph_world_def def = test_def(2, &log);
        def.backend = k ? SPH_BACKEND_OPENCL : SPH_BACKEND_SCALAR;
        def.solver = SPH_SOLVER_DFSPH;
        def.solver_max_iterations = 2;
        def.effects = SPH_EFFECT_ALL; /* every kernel in the program: the stats list holds them all */
        def.solver_density_tolerance = 1e-7f;
        def.solver_divergence_tolerance = 1e-7f;
        def.particle_spacing = 0.02f;
        assert_int_equal(sph_world_create(&def, &w[k]), SPH_OK);
        const float tmin[3] = {0, 0, 0}, tmax[3] = {0.8f, 0.5f, 0.16f};
        const float cmin[3] = {0, 0, 0}, cmax[3] = {0.25f, 0.35f, 0.16f};
        assert_int_equal(sph_world_add_boundary_box(w[k], tmin, tmax, 0.02f, SPH_BOX_OPEN_TOP, NULL), SPH_OK);
        assert_int_equal(sph_world_add_box(w[k], cmin, cmax, NULL, NULL), SPH_OK);
        for (int s = 0; s < 3; ++s) assert_int_equal(sph_world_step(w[k], 1.0f / 250.0f), SPH_OK);
        sph_world_get_stats(w[k], &st[k]);
    }
    print_message("  capped at 2 iterations: %u substeps, unconverged %u (scalar) %u (OpenCL), density error "
                  "%.3g / %.3g, divergence error %.3g / %.3g\n",
                  st[0].substeps, st[0].solver_unconverged, st[1].solver_unconverged,
                  st[0].density_solve_error, st[1].density_solve_error, st[0].divergence_solve_error,
                  st[1].divergence_solve_error);
    for (int k = 0; k < 2; ++k) {
        assert_int_equal(st[k].density_iterations, 2 * st[k].substeps);
        assert_int_equal(st[k].divergence_iterations, 2 * st[k].substeps);
        assert_int_equal(st[k].solver_unconverged, 2 * st[k].substeps);
        assert_true(st[k].density_solve_error > 1e-7f && st[k].divergence_solve_error > 1e-7f);
    }
    assert_int_equal(st[0].substeps, st[1].substeps);
    assert_true(fabsf(st[0].density_solve_error - st[1].density_solve_error) <=
                1e-3f * st[0].density_solve_error);
    assert_true(fabsf(st[0].divergence_solve_error - st[1].divergence_solve_error) <=
                1e-3f * st[0].divergence_solve_error);
#ifdef SPH_HAVE_OPENCL
    int saw = 0, timed = 0;
    for (uint32_t k = 0; k < st[1].device_kernel_count; ++k) {
        saw += !strcmp(st[1].device_kernel_names[k], "dfsph_pressure_dv") &&
               st[1].device_kernel_seconds[k] > 0.0;
        timed += !strcmp(st[1].device_kernel_names[k], "integrate") && st[1].device_kernel_seconds[k] > 0.0;
        assert_true(strcmp(st[1].device_kernel_names[k], "pressure")); /* WCSPH's: not in this program */
    }
    assert_int_equal(timed, 1); /* the list did not run out before the last kernels */
    assert_int_equal(saw, 1);
    assert_int_equal(sph_opencl_program_has_kernel(w[1], "dfsph_sources"), 1);
    assert_int_equal(sph_opencl_program_has_kernel(w[1], "pressure"), 0);
    test_log lw;
    sph_world *wc = make_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 0.02f, &lw);
    assert_int_equal(sph_opencl_program_has_kernel(wc, "dfsph_sources"), 0); /* WCSPH: not compiled */
    sph_world_destroy(wc);
#endif
    /* rigid bodies: taken by an OpenCL DFSPH world (once refused), and
     * coupled (test_dfsph_parity_bodies compares it with the scalar path) */
    test_log lb;
    make_dam_solver = SPH_SOLVER_DFSPH;
    sph_world *wb = make_dam(2, SPH_BACKEND_OPENCL, SPH_EFFECT_VISCOSITY, 0.02f, &lb);
    make_dam_solver = SPH_SOLVER_WCSPH;
    sph_body_def body = sph_body_def_default();
    body.position[0] = 0.5f;
    body.position[1] = 0.3f;
    sph_body_id id;
    assert_int_equal(sph_world_add_body(wb, &body, &id), SPH_OK);
    assert_int_equal(sph_world_step(wb, 1.0f / 250.0f), SPH_OK);
    sph_world_destroy(wb);
    sph_world_destroy(w[0]);
    sph_world_destroy(w[1]);
}

/* 100 worlds, each stepped, without leaking OpenCL objects: the library
 * counts every create/retain and release (sph_cl_track). */
static void test_no_leaks_100_worlds(void **state)
{
    (void)state;
    REQUIRE_OPENCL();
#ifdef SPH_HAVE_OPENCL
    sph_opencl_release_cache();
    assert_int_equal(sph_cl_live_objects(), 0);
    long after_first = -1;
    for (int i = 0; i < 100; ++i) {
        test_log log;
        sph_world_def def = test_def(2, &log);
        def.backend = SPH_BACKEND_OPENCL;
        def.particle_capacity = 256;
        def.boundary_capacity = 1024;
        sph_world *w = NULL;
        assert_int_equal(sph_world_create(&def, &w), SPH_OK);
        const float lo[3] = {0, 0, 0}, hi[3] = {0.1f, 0.1f, 0};
        assert_int_equal(sph_world_add_box(w, lo, hi, NULL, NULL), SPH_OK);
        assert_int_equal(sph_world_step(w, 0.002f), SPH_OK);
        sph_world_destroy(w);
        if (i == 0) after_first = sph_cl_live_objects(); /* the cache: a context and a program */
        assert_int_equal(sph_cl_live_objects(), after_first);
    }
    print_message("  live OpenCL objects between worlds: %ld (the cache)\n", after_first);
    assert_true(after_first <= 4);
    sph_opencl_release_cache();
    assert_int_equal(sph_cl_live_objects(), 0);
#endif
}

/* No platform at all: run this program again with an empty ICD vendor
 * directory (ocl-icd reads OCL_ICD_VENDORS), in a fresh process, since the
 * ICD loader reads its vendors once per process. */
static int no_platform_child(void)
{
    test_log log;
    sph_world_def def = test_def(2, &log);
    def.backend = SPH_BACKEND_OPENCL;
    sph_world *w = NULL;
    if (sph_world_create(&def, &w) != SPH_ERR_BACKEND_UNAVAILABLE || w) return 2;
    if (!strstr(log.last, "no OpenCL platform") && !strstr(log.last, "not part of this build")) return 3;
    def.backend = SPH_BACKEND_AUTO;
    if (sph_world_create(&def, &w) != SPH_OK || sph_world_backend(w) != SPH_BACKEND_SIMD) return 4;
    sph_world_destroy(w);
    return 0;
}

static const char *self_path;

static void test_no_platform(void **state)
{
    (void)state;
    char dir[] = "/tmp/sph_no_icd_XXXXXX";
    assert_non_null(mkdtemp(dir));
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        setenv("OCL_ICD_VENDORS", dir, 1);
        execl(self_path, self_path, "--no-platform-child", (char *)NULL);
        _exit(5);
    }
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    rmdir(dir);
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), 0);
}

int main(int argc, char **argv)
{
    if (argc > 1 && !strcmp(argv[1], "--no-platform-child")) return no_platform_child();
    self_path = argv[0];
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_no_platform),
        cmocka_unit_test(test_parity_2d_viscosity),
        cmocka_unit_test(test_parity_2d_no_viscosity),
        cmocka_unit_test(test_parity_3d_viscosity),
        cmocka_unit_test(test_parity_3d_no_viscosity),
        cmocka_unit_test(test_parity_kernels),
        cmocka_unit_test(test_parity_2d_surface_tension),
        cmocka_unit_test(test_parity_3d_surface_tension),
        cmocka_unit_test(test_parity_2d_adhesion),
        cmocka_unit_test(test_parity_3d_adhesion),
        cmocka_unit_test(test_parity_all_effects),
        cmocka_unit_test(test_parity_adhesion_factors),
        cmocka_unit_test(test_effects_switched_between_steps),
        cmocka_unit_test(test_parity_removal),
        cmocka_unit_test(test_parity_dense_cluster),
        cmocka_unit_test(test_parity_capped_pile),
        cmocka_unit_test(test_rollback),
        cmocka_unit_test(test_parity_bodies_2d_viscosity),
        cmocka_unit_test(test_parity_bodies_2d_no_viscosity),
        cmocka_unit_test(test_parity_bodies_3d_viscosity),
        cmocka_unit_test(test_parity_bodies_adhesion),
        cmocka_unit_test(test_parity_fast_body),
        cmocka_unit_test(test_bodies_in_cfl),
        cmocka_unit_test(test_rollback_with_bodies),
        cmocka_unit_test(test_neighbors_brute_force),
        cmocka_unit_test(test_interop_buffers),
        cmocka_unit_test(test_external_queue),
        cmocka_unit_test(test_invalid_device_index),
        cmocka_unit_test(test_kernel_build_failure),
        cmocka_unit_test(test_source_dir),
        cmocka_unit_test(test_stats_and_cache),
        cmocka_unit_test(test_dfsph_parity_2d),
        cmocka_unit_test(test_dfsph_parity_3d),
        cmocka_unit_test(test_dfsph_parity_effects),
        cmocka_unit_test(test_dfsph_parity_bodies_2d),
        cmocka_unit_test(test_dfsph_parity_bodies_3d),
        cmocka_unit_test(test_dfsph_parity_bodies_adhesion),
        cmocka_unit_test(test_dfsph_deterministic),
        cmocka_unit_test(test_dfsph_stats),
        cmocka_unit_test(test_no_leaks_100_worlds),
    };
    /* SPH_TEST_FILTER=test_dfsph* runs only the tests whose names match */
    const char *filter = getenv("SPH_TEST_FILTER");
    if (filter && *filter) cmocka_set_test_filter(filter);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
