/* SPDX-License-Identifier: MIT */
/* A game's fixed-timestep loop around libsph: a frame budget, particles read
 * for drawing (with their colours), a tap (sph_world_add_emitter) that pours
 * water whose particles live 3 s, a fountain whose drops live 0.5 s, a drain (sph_world_add_drain) that
 * removes it, the removal events counted per kind, a crate under the tap
 * whose contacts and entered/left-water events are counted (a splash sound
 * per entry), and a reaction to the stats when the fluid goes over its
 * budget.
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

static void usage(FILE *f)
{
    fprintf(f, "usage: game_loop [--frames N] [--budget-ms MS]\n"
               "  --frames N      frames of 1/60 s, >= 1 (default 240)\n"
               "  --budget-ms MS  what the game gives the fluid per frame, > 0 (default 4)\n"
               "  --help, -h      this text\n");
}

int main(int argc, char **argv)
{
    int frames = 240;
    double budget_ms = 4.0; /* what the game gives the fluid per frame */
    int bad = 0;
    for (int i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(argv[i], "--frames") && i + 1 < argc)
            frames = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--budget-ms") && i + 1 < argc)
            budget_ms = atof(argv[++i]);
        else {
            fprintf(stderr, "game_loop: unknown flag or missing value: %s\n", argv[i]);
            bad = 1;
            break;
        }
    }
    if (bad || frames < 1 || !(budget_ms > 0.0)) {
        if (!bad) fprintf(stderr, "game_loop: need --frames >= 1 and --budget-ms > 0\n");
        usage(stderr);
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
    def.particle_data = SPH_PARTICLE_DATA_COLOR | SPH_PARTICLE_DATA_LIFETIME;
    def.removal_event_capacity = 1024; /* what one frame can remove, kept; more is counted */
    def.contact_event_capacity = 512;  /* the crate's contacts a frame */
    sph_world *w = NULL;
    if (sph_world_create(&def, &w) != SPH_OK) return 1;
    const float tank_min[3] = {0, 0, 0}, tank_max[3] = {2.0f, 1.0f, 0};
    sph_world_add_boundary_box(w, tank_min, tank_max, 0.05f, SPH_BOX_OPEN_TOP, NULL);

    /* the tap: a row of 8 spots at the top left, 480 particles a second
     * poured down at 2 m/s, blue, each living 3 s */
    sph_emitter_def tap_def = sph_emitter_def_default();
    tap_def.shape = SPH_EMITTER_LINE;
    tap_def.position[0] = 0.2f;
    tap_def.position[1] = 0.9f;
    tap_def.axis[0] = 1.0f;
    tap_def.axis[1] = 0.0f;
    tap_def.half_length = 0.0875f; /* 8 spots at the 2.5 cm spacing */
    tap_def.velocity[1] = -2.0f;
    tap_def.rate = 480.0f;
    tap_def.color = SPH_RGBA(40, 110, 255, 255);
    tap_def.lifetime = 3.0f;
    sph_emitter_id tap = 0;
    /* the drain: the bottom-right corner leaves the level */
    sph_drain_def drain_def = sph_drain_def_default();
    drain_def.min[0] = 1.8f;
    drain_def.max[0] = 2.0f;
    drain_def.min[1] = 0.0f;
    drain_def.max[1] = 0.15f;
    /* a fountain in the middle: 30 drops a second shot up, each gone after
     * 0.5 s (spray that should not pile up) */
    sph_emitter_def spray_def = sph_emitter_def_default();
    spray_def.position[0] = 1.0f;
    spray_def.position[1] = 0.3f;
    spray_def.velocity[0] = 0.3f;
    spray_def.velocity[1] = 2.5f;
    spray_def.rate = 30.0f;
    spray_def.lifetime = 0.5f;
    sph_emitter_id spray = 0;
    if (sph_world_add_emitter(w, &tap_def, &tap) != SPH_OK ||
        sph_world_add_emitter(w, &spray_def, &spray) != SPH_OK ||
        sph_world_add_drain(w, &drain_def, NULL) != SPH_OK)
        return 1;

    /* a crate on a shelf under the tap (kinematic: the game holds it) */
    sph_body_def crate_def = sph_body_def_default();
    crate_def.shape = SPH_SHAPE_BOX;
    crate_def.half_extents[0] = 0.1f;
    crate_def.half_extents[1] = 0.06f;
    crate_def.position[0] = 0.3f;
    crate_def.position[1] = 0.5f;
    if (sph_world_add_body(w, &crate_def, NULL) != SPH_OK) return 1;

    static float draw_xy[2 * CAPACITY];
    static uint32_t draw_rgba[CAPACITY];
    static sph_particle_id draw_ids[CAPACITY];
    const float dt = 1.0f / 60.0f; /* fixed timestep: the game's frame */
    float rate = tap_def.rate;
    int over_budget_frames = 0;
    double fluid_ms_total = 0.0;
    uint64_t by_reason[SPH_REMOVED_NUMERICAL + 1] = {0};
    uint64_t contacts = 0, splashes = 0;
    for (int frame = 0; frame < frames; ++frame) {
        const double t0 = now_ms();
        if (sph_world_step(w, dt) != SPH_OK) break;
        const double fluid_ms = now_ms() - t0;
        fluid_ms_total += fluid_ms;

        /* read what to draw, in id order (stable ids: interpolate per id) */
        sph_query q = {0};
        q.positions = draw_xy;
        q.ids = draw_ids;
        q.colors = draw_rgba;
        q.capacity = CAPACITY;
        uint32_t n = 0;
        sph_world_query(w, &q, &n);

        /* what left this frame, and why (a sound per drained particle...) */
        const sph_removal_event *events = NULL;
        uint32_t nev = 0;
        sph_world_removal_events(w, &events, &nev, NULL);
        for (uint32_t k = 0; k < nev; ++k)
            if (events[k].reason <= SPH_REMOVED_NUMERICAL) by_reason[events[k].reason]++;
        /* the crate: its contacts (impulse, normal: a splash's strength and
         * direction) and its entering the water */
        uint32_t ncontact = 0, nwater = 0;
        const sph_body_water_event *water = NULL;
        sph_world_contact_events(w, NULL, &ncontact, NULL);
        sph_world_body_water_events(w, &water, &nwater);
        contacts += ncontact;
        for (uint32_t k = 0; k < nwater; ++k) splashes += (uint64_t)water[k].entered;

        /* over budget: pour less and drop viscosity, the cheapest knobs */
        sph_stats s;
        sph_world_get_stats(w, &s);
        if (fluid_ms > budget_ms) {
            if (++over_budget_frames == 10 && (rate > 120.0f || s.pass_enabled[SPH_PASS_VISCOSITY])) {
                if (rate > 120.0f) rate *= 0.5f;
                sph_world_set_emitter_rate(w, tap, rate, 1);
                sph_world_set_effects(w, SPH_EFFECT_NONE);
                printf("frame %d: over budget (%.2f ms > %.2f ms, %u substeps): pouring %.0f a second, "
                       "viscosity off\n",
                       frame, fluid_ms, budget_ms, (unsigned)s.substeps, (double)rate);
                over_budget_frames = 0;
            }
        } else {
            over_budget_frames = 0;
        }
        if (frame % 60 == 59)
            printf(
                "t %5.2f s: %5u particles (emitted %llu, drained %llu, expired %llu), %.2f ms/frame fluid, "
                "backend %d\n",
                s.simulated_time, (unsigned)n, (unsigned long long)s.emitted_total,
                (unsigned long long)s.drained_total, (unsigned long long)s.expired_total,
                fluid_ms_total / (frame + 1), (int)sph_world_backend(w));
    }
    sph_stats s;
    sph_world_get_stats(w, &s);
    sph_emitter_info spray_info;
    sph_world_get_emitter_info(w, spray, &spray_info);
    printf("fountain: %llu drops, %llu blocked\n", (unsigned long long)spray_info.emitted,
           (unsigned long long)spray_info.blocked);
    printf(
        "events: emitted %llu, drained %llu, expired %llu, out of domain %llu, contacts %llu, crate entered "
        "the water %llu time(s), events dropped %llu\n",
        (unsigned long long)s.emitted_total, (unsigned long long)by_reason[SPH_REMOVED_DRAIN],
        (unsigned long long)by_reason[SPH_REMOVED_LIFETIME],
        (unsigned long long)by_reason[SPH_REMOVED_OUT_OF_DOMAIN], (unsigned long long)contacts,
        (unsigned long long)splashes, (unsigned long long)(s.events_dropped + s.contacts_dropped));
    sph_world_destroy(w);
    return 0;
}
