/* SPDX-License-Identifier: MIT */
/* The substep pipeline: the backend's passes, in order, for the solver and
 * the effects, bodies and walls the world has now. Composed at create and
 * again when the effects change (both in sph_world.c) and when walls or
 * bodies are added or removed (sph_boundary_sort); the step driver
 * (sph_step.c) only runs it. */
#include "sph_internal.h"

#include <string.h>

/* The pipeline is the backend's passes for what the scene asks for: a
 * disabled effect has no entry, so it costs nothing per substep. */
static void add_pass(sph_world *w, int *n, sph_pass id)
{
    const sph_backend_impl *b = w->impl;
    w->pass_ids[*n] = id;
    w->passes[(*n)++] = b->passes[id] ? b->passes[id] : sph_backend_scalar_impl.passes[id];
}

/* Every solver's neighbour search: the sort, the bodies' samples at this
 * substep's pose, the density (with the SIMD path's lists). */
static void add_sort_density(sph_world *w, int *n)
{
    add_pass(w, n, SPH_PASS_SORT);
    if (w->body_live) add_pass(w, n, SPH_PASS_BODY_SAMPLES);
    add_pass(w, n, SPH_PASS_DENSITY);
}

/* The non-pressure passes, which add to a (WCSPH's pressure pass, which
 * writes a, comes after the normals: `first`, else SPH_PASS_COUNT), then
 * the body forces (drag on the fluid, adhesion's reaction on the bodies;
 * it clears the bodies' forces, to which the DFSPH and PBF solves' reaction
 * is added later) and the XSPH blend of this substep's v. */
static void add_force_passes(sph_world *w, int *n, sph_pass first)
{
    const uint32_t fx = w->def.effects;
#ifndef SPH_EFFECTS_COMPILED_OUT
    if (fx & SPH_EFFECT_SURFACE_TENSION) add_pass(w, n, SPH_PASS_NORMALS);
#endif
    if (first != SPH_PASS_COUNT) add_pass(w, n, first);
    if (fx & SPH_EFFECT_VISCOSITY) add_pass(w, n, SPH_PASS_VISCOSITY);
#ifndef SPH_EFFECTS_COMPILED_OUT
    if (fx & SPH_EFFECT_SURFACE_TENSION) add_pass(w, n, SPH_PASS_SURFACE_TENSION);
    if ((fx & SPH_EFFECT_ADHESION) && w->nb) add_pass(w, n, SPH_PASS_ADHESION);
#endif
    if (w->body_live) add_pass(w, n, SPH_PASS_BODY_FORCES);
    if (fx & SPH_EFFECT_XSPH) add_pass(w, n, SPH_PASS_XSPH);
}

void sph_pipeline_compose(sph_world *w)
{
    int n = 0;
    if (w->def.solver == SPH_SOLVER_PBF) {
        /* Macklin & Mueller 2013, Algorithm 1 (src/sph_pbf.c): predict, then
         * neighbours on the predicted positions, the constraint iterations,
         * and the non-pressure forces at the solved positions, applied to v
         * at the end of the substep (the next substep's first forces). */
        add_pass(w, &n, SPH_PASS_PBF_PREDICT); /* dt, v += dt g, x = p* */
        add_sort_density(w, &n);               /* at p* */
        add_pass(w, &n, SPH_PASS_PBF_SOLVE);
        add_force_passes(w, &n, SPH_PASS_COUNT);
        add_pass(w, &n, SPH_PASS_PBF_APPLY); /* v += dt a + xsph, collisions, bodies, domain */
    } else if (w->def.solver == SPH_SOLVER_DFSPH) {
        /* Bender & Koschier 2015, Algorithm 1, with the divergence solve of
         * the previous step's end moved to this substep (after the sort and
         * the density, as the paper's loop has it). It runs after the
         * non-pressure accelerations are summed, so those see the velocity
         * before the correction (the paper's order has them after it); this
         * keeps every backend's force passes valid as they are (SIMD's
         * viscosity reads the copy of v its sort made), and the correction,
         * the prediction and the density solve share one dt. */
        add_sort_density(w, &n);                    /* rho (its EOS pressure is unused) */
        add_pass(w, &n, SPH_PASS_DFSPH_FACTOR);     /* alpha, and a = gravity */
        add_force_passes(w, &n, SPH_PASS_COUNT);    /* XSPH blends the velocities the solves start from */
        add_pass(w, &n, SPH_PASS_DIVERGENCE_SOLVE); /* dt, then v made divergence-free */
        add_pass(w, &n, SPH_PASS_DENSITY_SOLVE);    /* v* = v + dt a, density solve, x += dt v* */
    } else {
        add_sort_density(w, &n);
        add_force_passes(w, &n, SPH_PASS_PRESSURE); /* pressure writes a; the passes after it add to a */
        add_pass(w, &n, SPH_PASS_INTEGRATE);
    }
    w->pass_count = n;
    memset(w->stats.pass_enabled, 0, sizeof w->stats.pass_enabled);
    for (int i = 0; i < n; ++i) w->stats.pass_enabled[w->pass_ids[i]] = 1;
}
