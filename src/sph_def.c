/* SPDX-License-Identifier: MIT */
/* The world definition: documented defaults and their validation. */
#include "sph_internal.h"

#include <math.h>

sph_world_def sph_world_def_default(void)
{
    sph_world_def d;
    /* field by field so padding does not matter and every default is visible */
    d.dim = 2;
    d.particle_spacing = 0.02f;
    d.smoothing_radius = 0.0f; /* 0 = smoothing_ratio * spacing, resolved at create */
    d.smoothing_ratio = 0.0f;  /* 0 = 2.1 */
    d.rest_density = 1000.0f;
    d.stiffness = 1000.0f;
    d.sound_speed = 31.6f;
    d.viscosity = 1.0f;
    d.surface_tension = 1.0f;
    d.adhesion = 1.0f;
    d.xsph_factor = 0.5f;
    d.wall_friction = 0.0f;
    d.gravity[0] = 0.0f;
    d.gravity[1] = -9.81f;
    d.gravity[2] = 0.0f;
    d.background_pressure = 0.0f;
    d.clamp_negative_pressure = 1;
    d.max_speed = 0.0f;
    d.particle_capacity = 16384;
    d.boundary_capacity = 16384;
    d.body_capacity = 16;
    d.body_sample_capacity = 8192;
    d.effects = SPH_EFFECT_VISCOSITY;
    d.kernel = SPH_KERNEL_WENDLAND_C2;
    d.eos = SPH_EOS_LINEAR;
    d.backend = SPH_BACKEND_AUTO; /* issue 21: a game's defaults, SIMD on a CPU */
    d.solver = SPH_SOLVER_PBF;    /* the frame solver (docs/bench_frames.md) */
    d.solver_max_iterations = 100;
    d.solver_density_tolerance = 0.001f;    /* 0.1 % mean compression */
    d.solver_divergence_tolerance = 0.001f; /* 0.1 % of rho0 per substep */
    d.pbf_iterations = 3;                   /* with the coarse projection (docs/notes.md) */
    d.pbf_relaxation = 1.0f;
    d.pbf_scorr = 0.1f;
    d.pbf_courant = 16.0f;
    d.pbf_warm_start = 0.5f;
    d.pbf_chebyshev = 0.75f;
    d.pbf_coarse = 0.7f;
    d.substeps = 0;
    d.frame_budget_ms = 0.0f;
    d.worker_count = 1;
    d.enqueue_task = NULL;
    d.finish_task = NULL;
    d.user_task_context = NULL;
    d.cfl_factor = 0.4f;
    d.force_factor = 0.25f;
    d.viscous_factor = 0.125f;
    d.max_substep_dt = 0.0f; /* the solver's own (sph_timestep_limit) */
    d.max_substeps = 256;
    for (int i = 0; i < 3; ++i) {
        d.domain_min[i] = -1e4f;
        d.domain_max[i] = 1e4f;
        d.periodic[i] = 0;
    }
    d.allocator.alloc = NULL;
    d.allocator.free = NULL;
    d.allocator.user = NULL;
    d.logger.fn = NULL;
    d.logger.user = NULL;
    d.logger.min_level = SPH_LOG_WARN;
    d.opencl_platform = -1;
    d.opencl_device = -1;
    d.opencl_device_type = SPH_DEVICE_PREFER_GPU;
    d.opencl_context = NULL;
    d.opencl_queue = NULL;
    d.opencl_source_dir = NULL;
    d.opencl_build_options = NULL;
    d.quality = SPH_QUALITY_CUSTOM;
    d.particle_data = 0;
    d.emitter_capacity = 8;
    d.drain_capacity = 8;
    d.removal_event_capacity = 0;
    d.contact_event_capacity = 0;
    d.internal_cookie = SPH_DEF_COOKIE;
    return d;
}

/* The presets: knobs chosen from the Pareto fronts of docs/accuracy.md
 * (docs/accuracy_study.md, "Quality presets", says which rows). h is in spacings. */
typedef struct quality_knobs {
    sph_kernel kernel;
    float h_ratio;
    sph_eos eos;
    float stiffness, sound_speed, cfl;
    sph_solver solver;
    float density_tolerance, divergence_tolerance;
    uint32_t xsph;
} quality_knobs;

static const quality_knobs quality_table[] = {
    /* FAST: a softer WCSPH, k / 4 (c0 15.8 m/s): twice the substep. DFSPH at
     * 1 % looked cheaper in the study's small scenes but let a 64k dam
     * break compress 14 % (median frame; docs/accuracy_study.md, "Quality presets") */
    [SPH_QUALITY_FAST] = {SPH_KERNEL_WENDLAND_C2, 2.1f, SPH_EOS_LINEAR, 250.0f, 15.8f, 0.4f, SPH_SOLVER_WCSPH,
                          0.001f, 0.001f, 0u},
    /* BALANCED: the defaults above */
    [SPH_QUALITY_BALANCED] = {SPH_KERNEL_WENDLAND_C2, 2.1f, SPH_EOS_LINEAR, 1000.0f, 31.6f, 0.4f,
                              SPH_SOLVER_WCSPH, 0.001f, 0.001f, 0u},
    /* ACCURATE: a wider support (about 28 neighbours in 2D, 113 in 3D) */
    [SPH_QUALITY_ACCURATE] = {SPH_KERNEL_WENDLAND_C2, 3.0f, SPH_EOS_LINEAR, 1000.0f, 31.6f, 0.4f,
                              SPH_SOLVER_WCSPH, 0.001f, 0.001f, 0u},
    /* REALTIME: the frame solver at its defaults (docs/bench_frames.md: dam2d
     * 16k on SIMD, 2 threads, about 1 % mean compression, the surface within
     * 2 % of the ideal depth after 5 s) */
    [SPH_QUALITY_REALTIME] = {SPH_KERNEL_WENDLAND_C2, 2.1f, SPH_EOS_LINEAR, 1000.0f, 31.6f, 0.4f,
                              SPH_SOLVER_PBF, 0.001f, 0.001f, 0u},
};

static void quality_write(sph_world_def *d, sph_quality q)
{
    const quality_knobs *k = &quality_table[q];
    d->kernel = k->kernel;
    /* h as a ratio, resolved at create: the caller may still change the
     * spacing (an h fixed in metres here became another ratio, or one out of
     * range, when they did; issue 26, item 8) */
    d->smoothing_radius = 0.0f;
    d->smoothing_ratio = k->h_ratio;
    d->eos = k->eos;
    d->stiffness = k->stiffness;
    d->sound_speed = k->sound_speed;
    d->cfl_factor = k->cfl;
    d->solver = k->solver;
    d->solver_density_tolerance = k->density_tolerance;
    d->solver_divergence_tolerance = k->divergence_tolerance;
    d->effects = (d->effects & ~(uint32_t)SPH_EFFECT_XSPH) | k->xsph;
}

sph_world_def sph_world_def_quality(sph_quality quality)
{
    sph_world_def d = sph_world_def_default();
    if (quality > SPH_QUALITY_CUSTOM && quality <= SPH_QUALITY_REALTIME) quality_write(&d, quality);
    return d;
}

sph_status sph_def_resolve_quality(const sph_world_def *in, sph_world_def *out, const sph_logger *lg)
{
    static const char *fn = "sph_world_create";
    *out = *in;
    if (in->quality == SPH_QUALITY_CUSTOM) return SPH_OK;
    if ((unsigned)in->quality > SPH_QUALITY_REALTIME)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "unknown quality %d", (int)in->quality);
    static const char *names[] = {"custom", "fast", "balanced", "accurate", "realtime"};
    const sph_world_def dflt = sph_world_def_default();
    quality_write(out, in->quality);
    /* the caller changed a knob the preset owns: say that it is overridden */
#define SPH_QUALITY_CHECK_(field)                                                                            \
    if (in->field != dflt.field && in->field != out->field)                                                  \
        sph_log(lg, SPH_LOG_WARN, "sph_world_create: quality %s overrides " #field " (%g -> %g)",            \
                names[in->quality], (double)in->field, (double)out->field);
    SPH_QUALITY_CHECK_(kernel)
    SPH_QUALITY_CHECK_(eos)
    SPH_QUALITY_CHECK_(stiffness)
    SPH_QUALITY_CHECK_(sound_speed)
    SPH_QUALITY_CHECK_(cfl_factor)
    SPH_QUALITY_CHECK_(solver)
    SPH_QUALITY_CHECK_(solver_density_tolerance)
    SPH_QUALITY_CHECK_(solver_divergence_tolerance)
    SPH_QUALITY_CHECK_(smoothing_ratio)
#undef SPH_QUALITY_CHECK_
    const float h = sph_def_resolved_h(out);
    if (in->smoothing_radius != 0.0f && in->smoothing_radius != h)
        sph_log(lg, SPH_LOG_WARN, "sph_world_create: quality %s overrides smoothing_radius (%g -> %g)",
                names[in->quality], (double)in->smoothing_radius, (double)h);
    if ((in->effects ^ out->effects) & SPH_EFFECT_XSPH)
        sph_log(lg, SPH_LOG_WARN, "sph_world_create: quality %s turns SPH_EFFECT_XSPH %s", names[in->quality],
                (out->effects & SPH_EFFECT_XSPH) ? "on" : "off");
    sph_log(lg, SPH_LOG_INFO, "sph_world_create: quality %s: %s solver, h %.2f spacings, CFL %.2f",
            names[in->quality],
            out->solver == SPH_SOLVER_DFSPH ? "DFSPH"
            : out->solver == SPH_SOLVER_PBF ? "PBF"
                                            : "WCSPH",
            (double)(h / out->particle_spacing), (double)out->cfl_factor);
    return SPH_OK;
}

#define SPH_DEFAULT_H_RATIO 2.1f

static int positive_finite(float x) { return isfinite(x) && x > 0.0f; }
static int in_unit(float x) { return isfinite(x) && x > 0.0f && x <= 1.0f; }

/* The physical fields' ranges (sph.h states each with its field): finite
 * values far outside them (1e30) would overflow float in the first step,
 * or make it fail every time. lo_open: x must be > lo, else >= lo. */
static sph_status check_range(const sph_logger *lg, const char *field, float x, float lo, int lo_open,
                              float hi)
{
    if (isfinite(x) && (lo_open ? x > lo : x >= lo) && x <= hi) return SPH_OK;
    return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, "sph_world_create", "%s %g must be %s %g and <= %g", field,
                    (double)x, lo_open ? ">" : ">=", (double)lo, (double)hi);
}

sph_status sph_def_validate(const sph_world_def *d, const sph_logger *lg)
{
    static const char *fn = "sph_world_create";
    if (d->internal_cookie != SPH_DEF_COOKIE)
        return sph_fail(lg, SPH_ERR_INVALID_DEF, fn, "start from sph_world_def_default()");
    if (d->dim != 2 && d->dim != 3) return sph_fail(lg, SPH_ERR_INVALID_DIM, fn, "dim is %d", d->dim);
    sph_status st;
    if ((st = check_range(lg, "particle_spacing", d->particle_spacing, 0.0f, 1, 1e3f)) != SPH_OK) return st;
    if (d->smoothing_radius != 0.0f) {
        float ratio = d->smoothing_radius / d->particle_spacing;
        if (!isfinite(d->smoothing_radius) || !(ratio >= 1.5f && ratio <= 5.0f))
            return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                            "smoothing_radius %g must be 0 (default) or 1.5 to 5 spacings",
                            (double)d->smoothing_radius);
    }
    if (d->smoothing_ratio != 0.0f && !(d->smoothing_ratio >= 1.5f && d->smoothing_ratio <= 5.0f))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "smoothing_ratio %g must be 0 (default 2.1) or 1.5 to 5 (h in spacings)",
                        (double)d->smoothing_ratio);
    /* c0 = sqrt(stiffness) or sound_speed, and max_speed, at most SPH_MAX_SPEED:
     * no world's speed guard lets a particle go faster than the library takes */
    if ((st = check_range(lg, "rest_density", d->rest_density, 0.0f, 1, 1e6f)) != SPH_OK ||
        (st = check_range(lg, "stiffness", d->stiffness, 0.0f, 1, SPH_MAX_SPEED * SPH_MAX_SPEED)) != SPH_OK ||
        (st = check_range(lg, "sound_speed", d->sound_speed, 0.0f, 1, SPH_MAX_SPEED)) != SPH_OK ||
        (st = check_range(lg, "surface_tension", d->surface_tension, 0.0f, 0, 1e6f)) != SPH_OK ||
        (st = check_range(lg, "adhesion", d->adhesion, 0.0f, 0, 1e6f)) != SPH_OK)
        return st;
    if (!(d->xsph_factor >= 0.0f && d->xsph_factor <= 1.0f)) /* also refuses NaN */
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "xsph_factor %g must be in [0, 1]",
                        (double)d->xsph_factor);
    if ((st = check_range(lg, "background_pressure", d->background_pressure, 0.0f, 0, 1e12f)) != SPH_OK)
        return st;
    if (!(d->wall_friction >= 0.0f && d->wall_friction <= 1.0f))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "wall_friction %g must be in [0, 1]",
                        (double)d->wall_friction);
    if ((st = check_range(lg, "max_speed (0 = c0)", d->max_speed, 0.0f, 0, SPH_MAX_SPEED)) != SPH_OK ||
        (st = check_range(lg, "viscosity", d->viscosity, 0.0f, 0, 1e6f)) != SPH_OK)
        return st;
    for (int i = 0; i < 3; ++i)
        if (!isfinite(d->gravity[i]) || !isfinite(d->domain_min[i]) || !isfinite(d->domain_max[i]))
            return sph_fail(lg, SPH_ERR_NONFINITE_INPUT, fn, "gravity and domain must be finite");
    const double g = sph_norm(d->gravity, (size_t)d->dim);
    if (!(g <= 1e4))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "gravity: |gravity| = %g m/s^2 must be <= 1e4", g);
    for (int i = 0; i < d->dim; ++i)
        if (!(d->domain_min[i] < d->domain_max[i]))
            return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "domain_min[%d] >= domain_max[%d]", i, i);
    /* A periodic axis holds n = floor(L / h) cells of the hash grid (the last
     * one wider). The 3-cell stencil must not reach one cell twice, so n >= 3
     * (then a pair within h also has exactly one image within h, since
     * L / 2 >= 1.5 h); n is computed as sph_grid_set_periodic does. The upper
     * bound keeps cell numbers small and the wrap x +- L exact enough. */
    const float h = sph_def_resolved_h(d);
    for (int i = 0; i < d->dim; ++i) {
        if (d->periodic[i] != 0 && d->periodic[i] != 1)
            return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "periodic[%d] is %d, must be 0 or 1", i,
                            d->periodic[i]);
        if (!d->periodic[i]) continue;
        const float span = d->domain_max[i] - d->domain_min[i];
        const float cells = sph_grid_periodic_cells(span, 1.0f / h);
        if (!isfinite(span) || !(cells >= 3.0f) || !(cells <= SPH_PERIODIC_MAX_CELLS))
            return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                            "periodic[%d]: the period domain_max - domain_min = %g m must be 3 to %g support "
                            "radii (h = %g m)",
                            i, (double)span, (double)SPH_PERIODIC_MAX_CELLS, (double)h);
    }
    for (int i = 0; i < d->dim; ++i) /* after the periodic checks: those name their axis */
        if (!(fabsf(d->domain_min[i]) <= SPH_MAX_COORDINATE && fabsf(d->domain_max[i]) <= SPH_MAX_COORDINATE))
            return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                            "domain_min[%d] %g / domain_max[%d] %g: coordinates must be within +-%g m", i,
                            (double)d->domain_min[i], i, (double)d->domain_max[i],
                            (double)SPH_MAX_COORDINATE);
    if (d->particle_capacity < 1 || d->particle_capacity > (1u << 28))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "particle_capacity %u not in [1, 2^28]",
                        (unsigned)d->particle_capacity);
    if (d->boundary_capacity > (1u << 28))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "boundary_capacity %u over 2^28",
                        (unsigned)d->boundary_capacity);
    if (d->body_sample_capacity > (1u << 26) || d->body_capacity > (1u << 16))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "body_sample_capacity %u over 2^26 or body_capacity %u over 65536",
                        (unsigned)d->body_sample_capacity, (unsigned)d->body_capacity);
#ifdef SPH_EFFECTS_COMPILED_OUT
    if (d->effects & (SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "surface tension and adhesion are compiled out of this build");
#endif
    if (d->particle_data & ~(uint32_t)SPH_PARTICLE_DATA_ALL)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "unknown particle_data bits 0x%x",
                        (unsigned)(d->particle_data & ~(uint32_t)SPH_PARTICLE_DATA_ALL));
    if (d->emitter_capacity > 4096u || d->drain_capacity > 4096u || d->removal_event_capacity > (1u << 24) ||
        d->contact_event_capacity > (1u << 24))
        return sph_fail(
            lg, SPH_ERR_INVALID_PARAMETER, fn,
            "emitter_capacity %u or drain_capacity %u over 4096, or removal_event_capacity %u over 2^24",
            (unsigned)d->emitter_capacity, (unsigned)d->drain_capacity, (unsigned)d->removal_event_capacity);
    if (d->effects & ~SPH_EFFECTS_KNOWN)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "unknown effect bits 0x%x",
                        (unsigned)(d->effects & ~SPH_EFFECTS_KNOWN));
    if ((unsigned)d->kernel > SPH_KERNEL_WENDLAND_C2)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "unknown kernel %d", (int)d->kernel);
    if ((unsigned)d->eos > SPH_EOS_TAIT)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "unknown eos %d", (int)d->eos);
    if ((unsigned)d->backend > SPH_BACKEND_AUTO)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "unknown backend %d", (int)d->backend);
    if ((unsigned)d->solver > SPH_SOLVER_PBF)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "unknown solver %d", (int)d->solver);
    if (d->solver_max_iterations < 1 || d->solver_max_iterations > 100000)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "solver_max_iterations %u not in [1, 100000]",
                        (unsigned)d->solver_max_iterations);
    if (!positive_finite(d->solver_density_tolerance) || !(d->solver_density_tolerance < 1.0f) ||
        !positive_finite(d->solver_divergence_tolerance) || !(d->solver_divergence_tolerance < 1.0f))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "solver_density_tolerance %g and solver_divergence_tolerance %g must be in (0, 1)",
                        (double)d->solver_density_tolerance, (double)d->solver_divergence_tolerance);
    if (d->pbf_iterations < 1 || d->pbf_iterations > 100)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "pbf_iterations %u not in [1, 100]",
                        (unsigned)d->pbf_iterations);
    if (!(d->pbf_relaxation >= 0.0f && d->pbf_relaxation <= 10.0f) ||
        !(d->pbf_scorr >= 0.0f && d->pbf_scorr <= 1.0f) ||
        !(d->pbf_courant > 0.0f && d->pbf_courant <= 40.0f) ||
        !(d->pbf_warm_start >= 0.0f && d->pbf_warm_start <= 1.0f) ||
        !(d->pbf_chebyshev >= 0.0f && d->pbf_chebyshev < 0.99f) ||
        !(d->pbf_coarse >= 0.0f && d->pbf_coarse <= 1.5f)) /* also refuses NaN */
        return sph_fail(
            lg, SPH_ERR_INVALID_PARAMETER, fn,
            "pbf_relaxation %g must be in [0, 10], pbf_scorr %g in [0, 1], pbf_courant %g in (0, 40], "
            "pbf_warm_start %g in [0, 1], pbf_chebyshev %g in [0, 0.99), pbf_coarse %g in [0, 1.5]",
            (double)d->pbf_relaxation, (double)d->pbf_scorr, (double)d->pbf_courant,
            (double)d->pbf_warm_start, (double)d->pbf_chebyshev, (double)d->pbf_coarse);
    if (d->substeps > d->max_substeps)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "substeps %u over max_substeps %u (0 = adaptive)",
                        (unsigned)d->substeps, (unsigned)d->max_substeps);
    if (!(d->frame_budget_ms >= 0.0f && d->frame_budget_ms <= 1e6f))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "frame_budget_ms %g must be in [0, 1e6] (0 = off)",
                        (double)d->frame_budget_ms);
    if (!in_unit(d->cfl_factor) || !in_unit(d->force_factor) || !in_unit(d->viscous_factor))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "cfl_factor, force_factor and viscous_factor must be in (0, 1]");
    if (!(d->max_substep_dt == 0.0f || positive_finite(d->max_substep_dt)) || d->max_substeps < 1)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "max_substep_dt must be > 0 (or 0: the solver's own) and max_substeps >= 1");
    if ((unsigned)d->opencl_device_type > SPH_DEVICE_ANY || d->opencl_platform < -1 || d->opencl_device < -1)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "opencl_device_type %d unknown or opencl_platform %d / opencl_device %d below -1",
                        (int)d->opencl_device_type, d->opencl_platform, d->opencl_device);
    if ((d->opencl_context == NULL) != (d->opencl_queue == NULL))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "opencl_context and opencl_queue: both or neither");
    if (d->worker_count < 1 || d->worker_count > SPH_MAX_WORKERS)
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "worker_count %u not in [1, %d]",
                        (unsigned)d->worker_count, SPH_MAX_WORKERS);
    if ((d->enqueue_task == NULL) != (d->finish_task == NULL))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn,
                        "task hooks need both enqueue_task and finish_task, or neither");
    if ((d->allocator.alloc == NULL) != (d->allocator.free == NULL))
        return sph_fail(lg, SPH_ERR_INVALID_PARAMETER, fn, "allocator needs both alloc and free");
    return SPH_OK;
}

/* The radius if given, else the ratio (def_quality's presets) times the
 * spacing the def has now. */
float sph_def_resolved_h(const sph_world_def *d)
{
    if (d->smoothing_radius != 0.0f) return d->smoothing_radius;
    return (d->smoothing_ratio != 0.0f ? d->smoothing_ratio : SPH_DEFAULT_H_RATIO) * d->particle_spacing;
}
