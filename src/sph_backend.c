/* SPDX-License-Identifier: MIT */
/* The registry of compute paths: which backends this build has, and how
 * SPH_BACKEND_AUTO chooses among them. */
#include "sph_internal.h"

/* The host arrays are all the scalar path reads: nothing to refresh. */
static void scalar_boundary_moved(sph_world *w) { (void)w; }

/* Designated initializers: a hook added to sph_backend_impl later is NULL
 * here without touching this table. */
const sph_backend_impl sph_backend_scalar_impl = {
    .kind = SPH_BACKEND_SCALAR,
    .name = "scalar",
    .isa = NULL,    /* "scalar" */
    .probe = NULL,  /* always available */
    .create = NULL, /* uses only the world's host arrays */
    .passes = {[SPH_PASS_SORT] = sph_pass_sort,
               [SPH_PASS_DENSITY] = sph_pass_density,
               [SPH_PASS_PRESSURE] = sph_pass_pressure,
               [SPH_PASS_VISCOSITY] = sph_pass_viscosity,
               [SPH_PASS_INTEGRATE] = sph_pass_integrate,
#ifndef SPH_EFFECTS_COMPILED_OUT /* the benchmark build without them (bench/effects_compiled_out.sh) */
               [SPH_PASS_NORMALS] = sph_pass_normals,
               [SPH_PASS_SURFACE_TENSION] = sph_pass_surface_tension,
               [SPH_PASS_ADHESION] = sph_pass_adhesion,
#endif
               [SPH_PASS_XSPH] = sph_pass_xsph,
               [SPH_PASS_BODY_SAMPLES] = sph_pass_body_samples,
               [SPH_PASS_BODY_FORCES] = sph_pass_body_forces,
               [SPH_PASS_DFSPH_FACTOR] = sph_pass_dfsph_factor,
               [SPH_PASS_DIVERGENCE_SOLVE] = sph_pass_divergence_solve,
               [SPH_PASS_DENSITY_SOLVE] = sph_pass_density_solve,
               [SPH_PASS_PBF_PREDICT] = sph_pass_pbf_predict,
               [SPH_PASS_PBF_SOLVE] = sph_pass_pbf_solve,
               [SPH_PASS_PBF_APPLY] = sph_pass_pbf_apply},
    .boundary_moved = scalar_boundary_moved,
};

/* Compiled-in paths, best first; AUTO takes the first that probes fine.
 * Later backends add themselves here behind their build switch. */
static const sph_backend_impl *const registry[] = {
#ifdef SPH_HAVE_OPENCL
    &sph_backend_opencl_impl, /* under AUTO a GPU only, unless a device type is asked for */
#endif
#ifdef SPH_SIMD_DISPATCH_AVX2
    &sph_backend_simd_avx2_impl, /* probes the CPU; else the SSE2 baseline next */
#endif
    &sph_backend_simd_impl,
    &sph_backend_scalar_impl,
};

static const char *kind_name(sph_backend kind)
{
    switch (kind) {
    case SPH_BACKEND_SCALAR: return "scalar";
    case SPH_BACKEND_SIMD: return "simd";
    case SPH_BACKEND_OPENCL: return "opencl";
    default: return "auto";
    }
}

sph_status sph_backend_resolve(const sph_world_def *def, const sph_logger *lg, const sph_backend_impl **out)
{
    const size_t count = sizeof registry / sizeof registry[0];
    if (def->backend == SPH_BACKEND_AUTO) {
        for (size_t i = 0; i < count; ++i) {
            const sph_backend_impl *b = registry[i];
            if (b->probe && b->probe(def, lg) != SPH_OK) {
                sph_log(lg, SPH_LOG_INFO, "backend AUTO: %s unavailable, trying the next", b->name);
                continue;
            }
            sph_log(lg, SPH_LOG_INFO, "backend AUTO: using %s", b->name);
            *out = b;
            return SPH_OK;
        }
        return sph_fail(lg, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_create", "no backend can run");
    }
    sph_status failed = SPH_OK; /* a probe's refusal, if no later path of the kind runs */
    for (size_t i = 0; i < count; ++i) {
        const sph_backend_impl *b = registry[i];
        if (b->kind != def->backend) continue;
        if (b->probe) {
            sph_status st = b->probe(def, lg); /* the probe logs its reason */
            if (st != SPH_OK) {
                failed = st;
                continue;
            }
        }
        *out = b;
        return SPH_OK;
    }
    if (failed != SPH_OK) return failed;
    return sph_fail(lg, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_create",
                    "the %s backend is not part of this build", kind_name(def->backend));
}

void sph_backend_host_changed(sph_world *w)
{
    w->qgrid_valid = 0; /* the host's particles changed: the query grid is stale */
    if (w->impl->host_changed) w->impl->host_changed(w);
}

void sph_backend_sync_to_host(const sph_world *w, unsigned fields)
{
    if (w->impl->sync_to_host) w->impl->sync_to_host(w, fields);
}
