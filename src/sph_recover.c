/* SPDX-License-Identifier: MIT */
/* Recovery after a step that went NaN/Inf (issue 26, item 2). The rollback
 * alone restored the state that failed, so one bad particle (a NaN planted
 * by a host writing through a stale pointer, a speed that overflows, a
 * blow-up) made every later step fail too. After the rollback the particles
 * at fault are removed: those whose restored state cannot step, or when the
 * restored state is sound (the blow-up came from the dynamics), those the
 * failed substep left NaN/Inf. */
#include "sph_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define SPH_RECOVER_NAMED 8 /* ids the warning lists */

/* 1 if slot s cannot step: what sph_world_add_particles refuses (NaN/Inf,
 * a speed over SPH_MAX_SPEED, outside the domain on a non-periodic axis),
 * or a NaN/Inf density or pressure (DFSPH and PBF carry p). */
static int cannot_step(const sph_world *w, uint32_t s)
{
    const size_t d = sph_dim(w);
    const float *x = w->x + d * s, *v = w->v + d * s;
    if (!sph_all_finite(x, d) || !sph_all_finite(v, d) || !isfinite(w->rho[s]) || !isfinite(w->p[s]))
        return 1;
    if (!(sph_norm(v, d) <= SPH_MAX_SPEED)) return 1;
    for (size_t k = 0; k < d; ++k)
        if (w->grid.ncell[k] == 0 && !(x[k] >= w->def.domain_min[k] && x[k] <= w->def.domain_max[k]))
            return 1;
    return 0;
}

uint32_t sph_recover_collect(sph_world *w)
{
    /* a device backend's host arrays are a cache; reading the failed state
     * back would rebuild the id ranks from it (sph_opencl_sync.c), which the
     * restore does not undo */
    if (w->impl->sync_to_host) return 0;
    const size_t d = sph_dim(w);
    uint32_t count = 0;
    for (uint32_t s = 0; s < w->n; ++s)
        if (!sph_all_finite(w->x + d * s, d) || !sph_all_finite(w->v + d * s, d))
            w->scratch_id[count++] = w->id[s];
    return count;
}

void sph_recover_remove(sph_world *w, uint32_t failed)
{
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    memset(w->slot_map, 0, (size_t)w->n * sizeof(uint32_t));
    uint32_t marked = 0;
    for (uint32_t s = 0; s < w->n; ++s)
        if (cannot_step(w, s)) {
            w->slot_map[s] = UINT32_MAX;
            ++marked;
        }
    const char *why = "could not step";
    if (marked == 0) {
        why = "went NaN/Inf";
        for (uint32_t k = 0; k < failed; ++k) {
            const uint32_t r = sph_particles_rank_of_id(w, w->scratch_id[k]);
            if (r == UINT32_MAX) continue; /* removed at the domain edge in an earlier substep */
            w->slot_map[w->rank_slot[r]] = UINT32_MAX;
            ++marked;
        }
    }
    if (marked == 0) {
        sph_log(&w->log, SPH_LOG_WARN, "sph_world_step: no particle explains the NaN/Inf; nothing removed");
        return;
    }
    /* the ids, in id order, before the compaction renumbers the slots */
    char list[SPH_RECOVER_NAMED * 12 + 8] = "";
    size_t len = 0;
    uint32_t named = 0;
    for (uint32_t r = 0; r < w->n && named < SPH_RECOVER_NAMED; ++r) {
        if (w->slot_map[w->rank_slot[r]] != UINT32_MAX) continue;
        len += (size_t)snprintf(list + len, sizeof list - len, "%s%u", named ? ", " : "",
                                (unsigned)w->rank_id[r]);
        ++named;
    }
    if (marked > named) snprintf(list + len, sizeof list - len, ", ...");
    const uint32_t removed = sph_particles_compact(w);
    w->stats.removed_numerical += removed;
    sph_backend_host_changed(w);
    sph_log(&w->log, SPH_LOG_WARN,
            "sph_world_step: removed %u particle(s) that %s (ids %s); the next step goes on",
            (unsigned)removed, why, list);
}
