/* SPDX-License-Identifier: MIT */
/* A game's fixed-timestep loop around libsph: a frame budget, particles read
 * for drawing, an emitter that spawns water and a drain that removes it, and
 * a reaction to the stats when the fluid goes over its budget.
 *
 *   game_loop [--frames N] [--budget-ms MS]
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sph.h"

#define CAPACITY 6000

static double now_ms(void)
{
    struct timespec ts; /* wall clock: clock() would add up every thread's CPU time */
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e3 * (double)ts.tv_sec + 1e-6 * (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    int frames = 240;
    double budget_ms = 4.0; /* what the game gives the fluid per frame */
    int bad = 0;
    for (int i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            printf("usage: game_loop [--frames N] [--budget-ms MS]\n"
                   "  --frames N      frames of 1/60 s, >= 1 (default 240)\n"
                   "  --budget-ms MS  what the game gives the fluid per frame, > 0 (default 4)\n");
            return 0;
        } else if (!strcmp(argv[i], "--frames") && i + 1 < argc)
            frames = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--budget-ms") && i + 1 < argc)
            budget_ms = atof(argv[++i]);
        else
            bad = 1;
    }
    if (bad || frames < 1 || !(budget_ms > 0.0)) {
        fprintf(stderr, "usage: game_loop [--frames N >= 1] [--budget-ms MS > 0]\n");
        return 2;
    }
    /* the frame solver (PBF): a few substeps a frame where WCSPH's speed of
     * sound took 74 (7-9 ms a frame here at 440 particles, over the 4 ms) */
    sph_world_def def = sph_world_def_quality(SPH_QUALITY_REALTIME);
    def.particle_spacing = 0.025f;
    def.particle_capacity = CAPACITY;
    /* SIMD: on a CPU-only machine AUTO picks an OpenCL CPU device (PoCL) when
     * one is installed, which costs ~2 ms per substep in kernel launches:
     * measured 165 ms a frame for 200 particles here */
    def.backend = SPH_BACKEND_SIMD;
    def.logger.min_level = SPH_LOG_ERROR;
    sph_world *w = NULL;
    if (sph_world_create(&def, &w) != SPH_OK) return 1;
    const float tank_min[3] = {0, 0, 0}, tank_max[3] = {2.0f, 1.0f, 0};
    sph_world_add_boundary_box(w, tank_min, tank_max, 0.05f, SPH_BOX_OPEN_TOP, NULL);

    static float draw_xy[2 * CAPACITY];
    static sph_particle_id draw_ids[CAPACITY], drained[CAPACITY];
    const float dt = 1.0f / 60.0f; /* fixed timestep: the game's frame */
    int emit_per_frame = 8, over_budget_frames = 0;
    double fluid_ms_total = 0.0;
    uint64_t spawned = 0, removed = 0;
    for (int frame = 0; frame < frames; ++frame) {
        /* emitter: a short row of particles poured in at the top left */
        float row[2 * 16];
        for (int k = 0; k < emit_per_frame; ++k) {
            row[2 * k] = 0.1f + 0.03f * (float)k;
            row[2 * k + 1] = 0.9f;
        }
        if (sph_world_add_particles(w, (uint32_t)emit_per_frame, row, NULL, NULL) == SPH_OK)
            spawned += (uint32_t)emit_per_frame; /* at capacity it is refused whole: skip a frame */

        const double t0 = now_ms();
        if (sph_world_step(w, dt) != SPH_OK) break;
        const double fluid_ms = now_ms() - t0;
        fluid_ms_total += fluid_ms;

        /* read what to draw, in id order (stable ids: interpolate per id) */
        sph_query q = {0};
        q.positions = draw_xy;
        q.ids = draw_ids;
        q.capacity = CAPACITY;
        uint32_t n = 0;
        sph_world_query(w, &q, &n);

        /* drain: everything in the bottom-right corner leaves the level */
        uint32_t nd = 0;
        for (uint32_t i = 0; i < n; ++i)
            if (draw_xy[2 * i] > 1.8f && draw_xy[2 * i + 1] < 0.15f) drained[nd++] = draw_ids[i];
        if (nd && sph_world_remove_particles(w, nd, drained) == SPH_OK) removed += nd;

        /* over budget: pour less and drop viscosity, the cheapest knobs */
        sph_stats s;
        sph_world_get_stats(w, &s);
        if (fluid_ms > budget_ms) {
            if (++over_budget_frames == 10 && (emit_per_frame > 2 || s.pass_enabled[SPH_PASS_VISCOSITY])) {
                if (emit_per_frame > 2) emit_per_frame /= 2;
                sph_world_set_effects(w, SPH_EFFECT_NONE);
                printf("frame %d: over budget (%.2f ms > %.2f ms, %u substeps): pouring %d a frame, "
                       "viscosity off\n",
                       frame, fluid_ms, budget_ms, (unsigned)s.substeps, emit_per_frame);
                over_budget_frames = 0;
            }
        } else {
            over_budget_frames = 0;
        }
        if (frame % 60 == 59)
            printf("t %5.2f s: %5u particles (spawned %llu, drained %llu), %.2f ms/frame fluid, backend %d\n",
                   s.simulated_time, (unsigned)n, (unsigned long long)spawned, (unsigned long long)removed,
                   fluid_ms_total / (frame + 1), (int)sph_world_backend(w));
    }
    sph_world_destroy(w);
    return 0;
}
