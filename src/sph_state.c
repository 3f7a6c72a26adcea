/* SPDX-License-Identifier: MIT */
/* The per-particle state a rolled-back step restores (positions, velocities,
 * densities, pressures, ids, ranks and the game data that exists): the copy
 * made at the start of each step and its restore, and the end-of-step
 * kinetic energy sum. Backends that split the copy or the sum over threads
 * call the range functions. */
#include "sph_internal.h"

#include <string.h>

/* The arrays a rollback restores, as (live, saved, bytes per particle). */
typedef struct state_array {
    void *live, *saved;
    size_t bytes;
} state_array;

#define SPH_STATE_ARRAYS 10

static int state_arrays(sph_world *w, state_array out[SPH_STATE_ARRAYS])
{
    const size_t vec = (size_t)w->dim * sizeof(float);
    const state_array a[7] = {{w->x, w->save_x, vec},
                              {w->v, w->save_v, vec},
                              {w->rho, w->save_rho, sizeof(float)},
                              {w->p, w->save_p, sizeof(float)},
                              {w->id, w->save_id, sizeof(sph_particle_id)},
                              {w->rank_id, w->save_rank_id, sizeof(sph_particle_id)},
                              {w->rank_slot, w->save_rank_slot, sizeof(uint32_t)}};
    memcpy(out, a, sizeof a);
    int n = 7; /* then the game data that exists (by rank, as rank_id) */
    if (w->pd_user) out[n++] = (state_array){w->pd_user, w->save_pd_user, sizeof(uint32_t)};
    if (w->pd_color) out[n++] = (state_array){w->pd_color, w->save_pd_color, sizeof(uint32_t)};
    if (w->pd_expire) out[n++] = (state_array){w->pd_expire, w->save_pd_expire, sizeof(double)};
    return n;
}

void sph_state_save_range(sph_world *w, uint32_t i0, uint32_t i1)
{
    state_array a[SPH_STATE_ARRAYS];
    for (int k = 0, n = state_arrays(w, a); k < n; ++k)
        memcpy((char *)a[k].saved + i0 * a[k].bytes, (const char *)a[k].live + i0 * a[k].bytes,
               (i1 - i0) * a[k].bytes);
}

void sph_state_save(sph_world *w)
{
    sph_state_save_range(w, 0, w->n);
    w->save_n = w->n;
}

void sph_state_restore(sph_world *w, uint64_t removed_before)
{
    state_array a[SPH_STATE_ARRAYS];
    w->n = w->save_n;
    for (int k = 0, n = state_arrays(w, a); k < n; ++k) memcpy(a[k].live, a[k].saved, w->n * a[k].bytes);
    w->stats.removed_out_of_domain = removed_before;
    w->stats.particle_count = w->n;
}

double sph_kinetic_energy_range(const sph_world *w, uint32_t i0, uint32_t i1, float *max_v2)
{
    const size_t d = (size_t)w->dim;
    double ke = 0.0;
    float vmax2 = 0.0f;
    for (uint32_t i = i0; i < i1; ++i) {
        float v2 = 0.0f;
        for (size_t k = 0; k < d; ++k) v2 += w->v[d * i + k] * w->v[d * i + k];
        ke += 0.5 * (double)w->mass * (double)v2;
        if (v2 > vmax2) vmax2 = v2;
    }
    *max_v2 = vmax2;
    return ke;
}
