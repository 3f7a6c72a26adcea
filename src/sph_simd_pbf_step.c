/* SPDX-License-Identifier: MIT */
/* The SIMD backend's PBF predict and apply passes (src/sph_pbf.c has the
 * reference passes and the math): the same per-particle steps over chunks
 * on the backend's threads, with the per-chunk figures combined in chunk
 * order, so a step is the same on any number of threads. With live bodies
 * the apply pass runs in particle order on one thread: its collisions book
 * impulses into the bodies, which the reference pass sums in that order. */
#include "sph_simd.h"

#include <math.h>

static void predict_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        s->chunks[c].clamped = sph_pbf_predict_range(w, i0, i1, s->dt, &s->chunks[c].limited);
    }
}

void sph_simd_pbf_predict(sph_world *w, sph_substep_info *info)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    sph_tasks_run(s->tasks, sph_simd_limits_task, nc, w);
    float vmax2 = 0.0f;
    for (uint32_t c = 0; c < nc; ++c)
        if (s->chunks[c].max_v2 > vmax2) vmax2 = s->chunks[c].max_v2;
    s->dt = sph_pbf_substep_dt(w, vmax2);
    sph_tasks_run(s->tasks, predict_task, nc, w);
    for (uint32_t c = 0; c < nc; ++c) {
        info->speed_clamped += s->chunks[c].clamped;
        info->displacement_limited += s->chunks[c].limited;
    }
}

static void apply_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        sph_simd_chunk *ch = &s->chunks[c];
        ch->limited = ch->clamped = 0;
        ch->out = sph_pbf_apply_range(w, i0, i1, w->substep_dt, &ch->max_v2, &ch->limited, &ch->clamped,
                                      &ch->nonfinite, NULL);
    }
}

void sph_simd_pbf_apply(sph_world *w, sph_substep_info *info)
{
    if (w->body_live) { /* the reference pass: collisions book into the bodies in particle order */
        sph_pass_pbf_apply(w, info);
        return;
    }
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    /* the force passes' largest acceleration, for the next substep's limit,
     * where a force limits it (sph_pbf_force_limited) */
    float amax2 = 0.0f;
    if (sph_pbf_force_limited(w)) {
        sph_tasks_run(s->tasks, sph_simd_limits_task, nc, w);
        for (uint32_t c = 0; c < nc; ++c)
            if (s->chunks[c].max_a2 > amax2) amax2 = s->chunks[c].max_a2;
    }
    w->pbf_amax = sqrtf(amax2);
    sph_tasks_run(s->tasks, apply_task, nc, w);
    float vmax2 = 0.0f;
    int out = 0;
    for (uint32_t c = 0; c < nc; ++c) {
        if (s->chunks[c].max_v2 > vmax2) vmax2 = s->chunks[c].max_v2;
        out |= s->chunks[c].out;
        info->nonfinite |= s->chunks[c].nonfinite;
        info->displacement_limited += s->chunks[c].limited;
        info->speed_clamped += s->chunks[c].clamped;
    }
    info->max_speed = sqrtf(vmax2);
    if (info->nonfinite) return; /* the driver restores the saved state */
    if (out) w->stats.removed_out_of_domain += sph_particles_compact(w);
}
