/* SPDX-License-Identifier: MIT */
/* World lifetime: every array is allocated here, from the def's capacities. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

/* Mass that makes a particle on the rest lattice (square in 2D, cubic in 3D,
 * spacing dx) have density rho0 exactly: m = rho0 / sum_j W(x_i - x_j). */
static float lattice_mass(const sph_kernel_coeffs *k, int dim, float dx, float rho0)
{
    int reach = (int)(k->h / dx) + 1;
    double sum = 0.0;
    int zr = dim == 3 ? reach : 0;
    for (int z = -zr; z <= zr; ++z)
        for (int y = -reach; y <= reach; ++y)
            for (int x = -reach; x <= reach; ++x) {
                float r2 = dx * dx * (float)(x * x + y * y + z * z);
                sum += sph_kernel_w(k, r2);
            }
    return (float)(rho0 / sum);
}

/* The world's allocator hook: counts what the world takes (all of it at
 * create) for sph_world_memory_bytes, then uses the def's allocator. */
static void *counting_alloc(size_t size, size_t align, void *user)
{
    sph_world *w = (sph_world *)user;
    (void)align; /* sph_mem_alloc aligns to the same 64 bytes below */
    void *p = sph_mem_alloc(&w->user_alloc, size);
    if (p) w->mem_bytes += size;
    return p;
}

static void counting_free(void *ptr, void *user)
{
    sph_world *w = (sph_world *)user;
    sph_mem_free(&w->user_alloc, ptr);
}

static void world_free_arrays(sph_world *w)
{
    const sph_allocator *a = &w->alloc;
    void *arrays[] = {w->x,
                      w->v,
                      w->a,
                      w->rho,
                      w->p,
                      w->id,
                      w->scratch_vec,
                      w->scratch_id,
                      w->rank_id,
                      w->rank_slot,
                      w->slot_map,
                      w->near_wall,
                      w->bx_insert,
                      w->bx,
                      w->bpsi,
                      w->bbeta_insert,
                      w->bbeta,
                      w->bpsi_insert,
                      w->bv_insert,
                      w->bv,
                      w->bbody_insert,
                      w->bbody,
                      w->normals,
                      w->xsph,
                      w->save_x,
                      w->save_v,
                      w->save_rho,
                      w->save_p,
                      w->save_id,
                      w->save_rank_id,
                      w->save_rank_slot,
                      w->dfsph_factor,
                      w->dfsph_src,
                      w->dfsph_k,
                      w->dfsph_ksum,
                      w->dfsph_bforce,
                      w->pbf_x0,
                      w->pbf_lambda,
                      w->pbf_dl,
                      w->pbf_lprev};
    for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; ++i) sph_mem_free(a, arrays[i]);
    sph_pd_free(w);
    sph_pbf_coarse_free(w);
    sph_emitters_free(w);
    sph_contacts_free(w);
    sph_grid_free(&w->grid, a);
    sph_grid_free(&w->bgrid, a);
    sph_bodies_free(w);
}

static sph_status world_alloc_arrays(sph_world *w)
{
    const sph_allocator *a = &w->alloc;
    size_t cap = w->cap, bcap = w->bcap ? w->bcap : 1, d = (size_t)w->dim;
    size_t fv = cap * d * sizeof(float), fs = cap * sizeof(float), us = cap * sizeof(uint32_t);
    w->x = (float *)sph_mem_alloc(a, fv);
    w->v = (float *)sph_mem_alloc(a, fv);
    w->a = (float *)sph_mem_alloc(a, fv);
    w->rho = (float *)sph_mem_alloc(a, fs);
    w->p = (float *)sph_mem_alloc(a, fs);
    w->id = (sph_particle_id *)sph_mem_alloc(a, us);
    w->scratch_vec = (float *)sph_mem_alloc(a, fv);
    w->scratch_id = (sph_particle_id *)sph_mem_alloc(a, us);
    w->rank_id = (sph_particle_id *)sph_mem_alloc(a, us);
    w->rank_slot = (uint32_t *)sph_mem_alloc(a, us);
    w->slot_map = (uint32_t *)sph_mem_alloc(a, us);
    w->near_wall = (uint8_t *)sph_mem_alloc(a, cap);
    w->save_x = (float *)sph_mem_alloc(a, fv);
    w->save_v = (float *)sph_mem_alloc(a, fv);
    w->save_rho = (float *)sph_mem_alloc(a, fs);
    w->save_p = (float *)sph_mem_alloc(a, fs);
    w->save_id = (sph_particle_id *)sph_mem_alloc(a, us);
    w->save_rank_id = (sph_particle_id *)sph_mem_alloc(a, us);
    w->save_rank_slot = (uint32_t *)sph_mem_alloc(a, us);
    /* the effects' arrays whether the effects are on or not: switching an
     * effect on between steps then allocates nothing and cannot fail (sph.h,
     * sph_world_create, states the cost) */
    w->normals = (float *)sph_mem_alloc(a, fv);
    w->xsph = (float *)sph_mem_alloc(a, fv);
    w->bx_insert = (float *)sph_mem_alloc(a, bcap * d * sizeof(float));
    w->bx = (float *)sph_mem_alloc(a, bcap * d * sizeof(float));
    w->bpsi = (float *)sph_mem_alloc(a, bcap * sizeof(float));
    w->bbeta_insert = (float *)sph_mem_alloc(a, bcap * sizeof(float));
    w->bbeta = (float *)sph_mem_alloc(a, bcap * sizeof(float));
    w->bpsi_insert = (float *)sph_mem_alloc(a, bcap * sizeof(float));
    w->bv_insert = (float *)sph_mem_alloc(a, bcap * d * sizeof(float));
    w->bv = (float *)sph_mem_alloc(a, bcap * d * sizeof(float));
    w->bbody_insert = (int32_t *)sph_mem_alloc(a, bcap * sizeof(int32_t));
    w->bbody = (int32_t *)sph_mem_alloc(a, bcap * sizeof(int32_t));
    if (!w->bpsi_insert || !w->bv_insert || !w->bv || !w->bbody_insert || !w->bbody ||
        sph_bodies_alloc(w) != SPH_OK)
        return SPH_ERR_OUT_OF_MEMORY;
    if (!w->x || !w->v || !w->a || !w->rho || !w->p || !w->id || !w->scratch_vec || !w->scratch_id ||
        !w->rank_id || !w->rank_slot || !w->slot_map || !w->near_wall || !w->save_x || !w->save_v ||
        !w->save_rho || !w->save_p || !w->save_id || !w->save_rank_id || !w->save_rank_slot ||
        !w->bx_insert || !w->bx || !w->bpsi || !w->bbeta_insert || !w->bbeta || !w->normals || !w->xsph)
        return SPH_ERR_OUT_OF_MEMORY;
    memset(w->near_wall, 1, cap);            /* "search": only a density pass may clear it */
    if (w->def.solver == SPH_SOLVER_DFSPH) { /* the solver's scratch: WCSPH worlds own none */
        w->dfsph_factor = (float *)sph_mem_alloc(a, fs);
        w->dfsph_src = (float *)sph_mem_alloc(a, fs);
        w->dfsph_k = (float *)sph_mem_alloc(a, fs);
        w->dfsph_ksum = (float *)sph_mem_alloc(a, fs);
        if (!w->dfsph_factor || !w->dfsph_src || !w->dfsph_k || !w->dfsph_ksum) return SPH_ERR_OUT_OF_MEMORY;
        /* the solves' per-sample reaction on bodies (src/sph_dfsph.c), here
         * and not at the first body, so adding a body never allocates */
        if (w->body_cap > 0) {
            w->dfsph_bforce = (float *)sph_mem_alloc(a, bcap * d * sizeof(float));
            if (!w->dfsph_bforce) return SPH_ERR_OUT_OF_MEMORY;
        }
    }
    if (w->def.solver == SPH_SOLVER_PBF) {
        w->pbf_x0 = (float *)sph_mem_alloc(a, fv);
        w->pbf_lambda = (float *)sph_mem_alloc(a, fs);
        w->pbf_dl = (float *)sph_mem_alloc(a, fs);
        if (w->def.pbf_chebyshev > 0.0f) w->pbf_lprev = (float *)sph_mem_alloc(a, fs);
        if (!w->pbf_x0 || !w->pbf_lambda || !w->pbf_dl || (w->def.pbf_chebyshev > 0.0f && !w->pbf_lprev))
            return SPH_ERR_OUT_OF_MEMORY;
        if (w->body_cap > 0) { /* the solve's reaction on bodies, as DFSPH's above */
            w->dfsph_bforce = (float *)sph_mem_alloc(a, bcap * d * sizeof(float));
            if (!w->dfsph_bforce) return SPH_ERR_OUT_OF_MEMORY;
        }
    }
    if (sph_pbf_coarse_alloc(w) != SPH_OK) return SPH_ERR_OUT_OF_MEMORY;
    if (sph_pd_alloc(w) != SPH_OK) return SPH_ERR_OUT_OF_MEMORY; /* only what def.particle_data asks */
    if (sph_emitters_alloc(w) != SPH_OK || sph_contacts_alloc(w) != SPH_OK) return SPH_ERR_OUT_OF_MEMORY;
    if (sph_grid_init(&w->grid, a, w->dim, w->h, w->cap) != SPH_OK ||
        sph_grid_init(&w->bgrid, a, w->dim, w->h, w->bcap) != SPH_OK)
        return SPH_ERR_OUT_OF_MEMORY;
    sph_grid_set_periodic(&w->grid, &w->def); /* both grids wrap alike: passes mix their cells */
    /* the fluid's neighbour loops are capped; the walls' are the caller's layout, left as laid */
    w->grid.cell_cap = sph_cell_cap(w->dim, w->h, w->dx);
    sph_grid_set_periodic(&w->bgrid, &w->def);
    memset(w->a, 0, fv);
    memset(w->rho, 0, fs);
    memset(w->p, 0, fs);
    return SPH_OK;
}

sph_status sph_world_create(const sph_world_def *def, sph_world **out_world)
{
    if (!def || !out_world) {
        sph_logger lg = {NULL, NULL, SPH_LOG_WARN};
        if (out_world) *out_world = NULL;
        return sph_fail(def ? &def->logger : &lg, SPH_ERR_NULL_ARGUMENT, "sph_world_create",
                        "def and out_world must not be NULL");
    }
    *out_world = NULL;
    if (def->internal_cookie != SPH_DEF_COOKIE) return sph_def_validate(def, &def->logger);
    sph_world_def resolved; /* the quality preset's knobs in place */
    sph_status st = sph_def_resolve_quality(def, &resolved, &def->logger);
    if (st != SPH_OK) return st;
    def = &resolved;
    st = sph_def_validate(def, &def->logger);
    if (st != SPH_OK) return st;
    const sph_backend_impl *impl = NULL;
    st = sph_backend_resolve(def, &def->logger, &impl);
    if (st != SPH_OK) return st;

    sph_world *w = (sph_world *)sph_mem_alloc(&def->allocator, sizeof *w);
    if (!w)
        return sph_fail(&def->logger, SPH_ERR_OUT_OF_MEMORY, "sph_world_create", "world struct (%u bytes)",
                        (unsigned)sizeof *w);
    memset(w, 0, sizeof *w);
    w->def = *def;
    w->user_alloc = def->allocator;
    w->alloc.alloc = counting_alloc;
    w->alloc.free = counting_free;
    w->alloc.user = w;
    w->mem_bytes = sizeof *w;
    w->log = def->logger;
    w->impl = impl;
    w->backend = impl->kind;
    w->dim = def->dim;
    w->dx = def->particle_spacing;
    w->h = sph_def_resolved_h(def);
    w->def.smoothing_radius = w->h;
    w->rho0 = def->rest_density;
    w->nu = def->viscosity / def->rest_density;
    w->eos_stiff = def->eos == SPH_EOS_TAIT ? def->rest_density * def->sound_speed * def->sound_speed / 7.0f
                                            : def->stiffness;
    w->c0 = def->eos == SPH_EOS_TAIT ? def->sound_speed : sqrtf(def->stiffness);
    w->max_speed = def->max_speed > 0.0f ? def->max_speed : w->c0;
    w->contact_stiff = 10.0f * w->c0 * w->c0;
    w->kern = sph_kernel_coeffs_make((int)def->kernel, w->dim, w->h);
    w->mass = lattice_mass(&w->kern, w->dim, w->dx, w->rho0);
    sph_pbf_init(w); /* its lattice constants; visc_scale = 1 for every solver */
    w->dfsph_dt_scale = 1.0f;
    w->cap = def->particle_capacity;
    w->boundary_adhesion = 1.0f;
    w->bcap_static = def->boundary_capacity;
    w->bcap = def->boundary_capacity + def->body_sample_capacity;
    w->body_cap = def->body_capacity;
    w->bscap = def->body_sample_capacity;

    st = world_alloc_arrays(w);
    if (st != SPH_OK) {
        world_free_arrays(w);
        sph_mem_free(&def->allocator, w);
        return sph_fail(&def->logger, st, "sph_world_create",
                        "arrays for %u particles and %u boundary samples", (unsigned)def->particle_capacity,
                        (unsigned)def->boundary_capacity);
    }
    if (impl->create && (st = impl->create(w)) != SPH_OK) {
        if (impl->destroy) impl->destroy(w);
        world_free_arrays(w);
        sph_mem_free(&def->allocator, w);
        return sph_fail(&def->logger, st, "sph_world_create", "backend %s could not start", impl->name);
    }
    sph_pipeline_compose(w);
    *out_world = w;
    return SPH_OK;
}

void sph_world_destroy(sph_world *w)
{
    if (!w) return;
    sph_allocator a = w->user_alloc;
    if (w->impl && w->impl->destroy) w->impl->destroy(w);
    world_free_arrays(w);
    sph_mem_free(&a, w);
}

float sph_world_particle_mass(const sph_world *w) { return w ? w->mass : 0.0f; }
float sph_world_smoothing_radius(const sph_world *w) { return w ? w->h : 0.0f; }
sph_backend sph_world_backend(const sph_world *w) { return w ? w->backend : SPH_BACKEND_SCALAR; }
const char *sph_world_isa(const sph_world *w)
{
    if (!w || !w->impl->isa) return "scalar";
    return w->impl->isa;
}
size_t sph_world_memory_bytes(const sph_world *w) { return w ? w->mem_bytes : 0u; }
uint32_t sph_world_particle_count(const sph_world *w) { return w ? w->n : 0u; }

/* After a setter changed w->def, a device backend uploads its parameters
 * again; if it cannot, the def is put back as it was (nu with it, uploaded
 * again) and the setter fails, naming what it set. */
static sph_status commit_params(sph_world *w, const sph_world_def *old, const char *fn, const char *what)
{
    if (!w->impl->params_changed || w->impl->params_changed(w) == SPH_OK) return SPH_OK;
    w->def = *old;
    w->nu = w->def.viscosity / w->rho0;
    (void)w->impl->params_changed(w);
    return sph_fail(&w->log, SPH_ERR_BACKEND_UNAVAILABLE, fn, "the device did not take the new %s", what);
}

sph_status sph_world_set_gravity(sph_world *w, const float g[3])
{
    static const char *fn = "sph_world_set_gravity";
    if (!w) return SPH_ERR_MISUSE;
    if (!g) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "g is NULL");
    for (int i = 0; i < 3; ++i)
        if (!isfinite(g[i])) return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "gravity must be finite");
    const double norm = sph_norm(g, (size_t)w->dim);
    if (!(norm <= 1e4))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "|gravity| = %g m/s^2 must be <= 1e4", norm);
    /* every CPU pass reads def.gravity each substep, so the next step uses it */
    const sph_world_def old = w->def;
    memcpy(w->def.gravity, g, 3 * sizeof(float));
    return commit_params(w, &old, fn, "gravity");
}

sph_status sph_world_set_viscosity(sph_world *w, float viscosity)
{
    static const char *fn = "sph_world_set_viscosity";
    if (!w) return SPH_ERR_MISUSE;
    if (!isfinite(viscosity)) return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "viscosity is NaN/Inf");
    if (!(viscosity >= 0.0f && viscosity <= 1e6f))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "viscosity %g Pa s must be in [0, 1e6]",
                        (double)viscosity);
    /* the passes read def.viscosity and nu (the viscous substep limit, PBF's
     * cap) each substep */
    const sph_world_def old = w->def;
    w->def.viscosity = viscosity;
    w->nu = viscosity / w->rho0;
    return commit_params(w, &old, fn, "viscosity");
}

sph_status sph_world_set_surface_tension(sph_world *w, float surface_tension, float adhesion)
{
    static const char *fn = "sph_world_set_surface_tension";
    if (!w) return SPH_ERR_MISUSE;
    if (!isfinite(surface_tension) || !isfinite(adhesion))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "surface_tension or adhesion is NaN/Inf");
    if (!(surface_tension >= 0.0f && surface_tension <= 1e6f) || !(adhesion >= 0.0f && adhesion <= 1e6f))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "surface_tension %g and adhesion %g must be in [0, 1e6]", (double)surface_tension,
                        (double)adhesion);
    /* the passes read both each substep */
    const sph_world_def old = w->def;
    w->def.surface_tension = surface_tension;
    w->def.adhesion = adhesion;
    return commit_params(w, &old, fn, "surface tension and adhesion");
}

/* The effect set at run time: the backend switches its programs or buffers,
 * then the pipeline is composed again. */
sph_status sph_world_set_effects(sph_world *w, uint32_t effects)
{
    if (!w) return SPH_ERR_MISUSE;
    if (effects & ~SPH_EFFECTS_KNOWN)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, "sph_world_set_effects",
                        "unknown effect bits 0x%x", (unsigned)(effects & ~SPH_EFFECTS_KNOWN));
#ifdef SPH_EFFECTS_COMPILED_OUT
    if (effects & (SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, "sph_world_set_effects",
                        "surface tension and adhesion are compiled out of this build");
#endif
    const uint32_t old = w->def.effects;
    if (effects == old) return SPH_OK;
    /* every effect's host arrays exist from create: nothing to allocate */
    w->def.effects = effects;
    if (w->impl->effects_changed) {
        sph_status st = w->impl->effects_changed(w);
        if (st != SPH_OK) {
            w->def.effects = old;
            w->impl->effects_changed(w);
            return sph_fail(&w->log, st, "sph_world_set_effects", "backend %s could not switch effects",
                            w->impl->name);
        }
    }
    sph_pipeline_compose(w); /* particle state is untouched */
    return SPH_OK;
}
