/* Fluid particles: adding, removing, the stable id order, and reordering by
 * cell. Ids grow monotonically; rank_id lists live ids ascending and
 * rank_slot[r] is where the r-th of them sits in the cell-sorted arrays. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

int sph_all_finite(const float *v, size_t count)
{
    for (size_t i = 0; i < count; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static int inside_domain(const sph_world *w, const float *p)
{
    for (int d = 0; d < w->dim; ++d)
        if (!(p[d] >= w->def.domain_min[d] && p[d] <= w->def.domain_max[d])) return 0;
    return 1;
}

/* A particle closer than 3/4 spacing to a boundary sample overlaps the wall:
 * spawned there it would be shot out of either side of the wall (REFERENCE.md
 * section 7, "fluid spawned inside a solid"), so it is not added. */
static int overlaps_boundary(const sph_world *w, const float *p)
{
    const float r = 0.75f * w->dx;
    int hit = 0;
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p, r * r, { hit = 1; });
    return hit;
}

static sph_status add_particles(sph_world *w, const char *fn, uint32_t count, const float *positions,
                                const float *velocities, sph_particle_id *out_first_id, uint32_t *out_added)
{
    if (!w) return SPH_ERR_MISUSE;
    if (count == 0) {
        if (out_first_id) *out_first_id = w->next_id;
        return SPH_OK;
    }
    if (!positions) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "positions is NULL");
    const size_t d = (size_t)w->dim;
    if (count > w->cap - w->n)
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "%u particles asked, %u of %u free; nothing added", (unsigned)count,
                        (unsigned)(w->cap - w->n), (unsigned)w->cap);
    if ((uint64_t)w->next_id + count > (uint64_t)UINT32_MAX)
        return sph_fail(&w->log, SPH_ERR_ID_EXHAUSTED, fn, "ids would pass 2^32 - 1");
    for (uint32_t i = 0; i < count; ++i)
        if (!sph_all_finite(positions + d * i, d) || (velocities && !sph_all_finite(velocities + d * i, d)))
            return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "particle %u: NaN or Inf; nothing added",
                            (unsigned)i);
    for (uint32_t i = 0; i < count; ++i)
        if (!inside_domain(w, positions + d * i))
            return sph_fail(&w->log, SPH_ERR_OUTSIDE_DOMAIN, fn,
                            "particle %u lies outside the domain; nothing added", (unsigned)i);
    /* a finite but absurd speed (1e30: its square overflows float) would make
     * every step fail, and the rollback keep it */
    for (uint32_t i = 0; velocities && i < count; ++i) {
        const double speed = sph_norm(velocities + d * i, d);
        if (!(speed <= SPH_MAX_SPEED))
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                            "particle %u: speed %g m/s is over SPH_MAX_SPEED (%g); nothing added",
                            (unsigned)i, speed, (double)SPH_MAX_SPEED);
    }

    /* a device backend's data must be on the host before the host appends */
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    const uint32_t base = w->n;
    uint32_t added = 0;
    for (uint32_t i = 0; i < count; ++i) {
        const float *p = positions + d * i;
        if (w->nb && overlaps_boundary(w, p)) continue;
        const uint32_t s = base + added;
        memcpy(w->x + d * s, p, d * sizeof(float));
        if (velocities)
            memcpy(w->v + d * s, velocities + d * i, d * sizeof(float));
        else
            memset(w->v + d * s, 0, d * sizeof(float));
        memset(w->a + d * s, 0, d * sizeof(float));
        w->id[s] = w->next_id + added;
        w->rho[s] = w->rho0;
        w->p[s] = 0.0f;
        /* new ids are the largest, so appending keeps rank_id ascending */
        w->rank_id[s] = w->next_id + added;
        w->rank_slot[s] = s;
        ++added;
    }
    if (added < count) {
        w->stats.rejected_in_boundary += count - added;
        sph_log(&w->log, SPH_LOG_WARN, "%s: %u of %u particles overlap a wall and were not added", fn,
                (unsigned)(count - added), (unsigned)count);
    }
    if (out_first_id) *out_first_id = w->next_id;
    if (out_added) *out_added = added;
    w->next_id += added;
    w->n += added;
    w->stats.particle_count = w->n;
    sph_backend_host_changed(w);
    return SPH_OK;
}

sph_status sph_world_add_particles(sph_world *w, uint32_t count, const float *positions,
                                   const float *velocities, sph_particle_id *out_first_id)
{
    return add_particles(w, "sph_world_add_particles", count, positions, velocities, out_first_id, NULL);
}

sph_status sph_world_add_box(sph_world *w, const float min[3], const float max[3], const float velocity[3],
                             uint32_t *out_count)
{
    static const char *fn = "sph_world_add_box";
    if (!w) return SPH_ERR_MISUSE;
    if (!min || !max) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "min and max are required");
    const int dim = w->dim;
    if (!sph_all_finite(min, (size_t)dim) || !sph_all_finite(max, (size_t)dim) ||
        (velocity && !sph_all_finite(velocity, (size_t)dim)))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in the box");
    if (velocity && !(sph_norm(velocity, (size_t)dim) <= SPH_MAX_SPEED))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "velocity: speed %g m/s is over SPH_MAX_SPEED (%g)", sph_norm(velocity, (size_t)dim),
                        (double)SPH_MAX_SPEED);
    uint64_t counts[3] = {1, 1, 1}, total = 1;
    for (int d = 0; d < dim; ++d) {
        if (!(max[d] > min[d]))
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "max[%d] <= min[%d]", d, d);
        double c = floor((double)(max[d] - min[d]) / (double)w->dx + 1e-4);
        if (c < 1.0) c = 1.0;
        if (c > (double)w->cap) c = (double)w->cap + 1.0;
        counts[d] = (uint64_t)c;
        total *= counts[d];
        if (total > w->cap) total = (uint64_t)w->cap + 1;
    }
    if (total > (uint64_t)(w->cap - w->n))
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "box needs %llu particles, %u free; nothing added", (unsigned long long)total,
                        (unsigned)(w->cap - w->n));
    /* Write the lattice straight into the free tail of the arrays, then let
     * add_particles validate and register it (it copies onto itself: no
     * scratch memory needed). */
    const size_t d3 = (size_t)dim;
    float *px = w->scratch_vec, *pv = w->save_v;
    uint32_t k = 0;
    for (uint64_t iz = 0; iz < counts[2]; ++iz)
        for (uint64_t iy = 0; iy < counts[1]; ++iy)
            for (uint64_t ix = 0; ix < counts[0]; ++ix, ++k) {
                uint64_t idx[3] = {ix, iy, iz};
                for (int d = 0; d < dim; ++d) {
                    px[d3 * k + d] = min[d] + w->dx * (0.5f + (float)idx[d]);
                    pv[d3 * k + d] = velocity ? velocity[d] : 0.0f;
                }
            }
    uint32_t added = 0;
    sph_status st = add_particles(w, fn, k, px, pv, NULL, &added);
    if (st == SPH_OK && out_count) *out_count = added;
    return st;
}

/* Binary search of a live id; returns its rank or UINT32_MAX. */
static uint32_t rank_of_id(const sph_world *w, sph_particle_id id)
{
    uint32_t lo = 0, hi = w->n;
    while (lo < hi) {
        uint32_t mid = lo + (hi - lo) / 2;
        if (w->rank_id[mid] < id)
            lo = mid + 1;
        else
            hi = mid;
    }
    return (lo < w->n && w->rank_id[lo] == id) ? lo : UINT32_MAX;
}

uint32_t sph_particles_compact(sph_world *w)
{
    const size_t d = (size_t)w->dim;
    uint32_t out = 0;
    for (uint32_t s = 0; s < w->n; ++s) {
        if (w->slot_map[s] == UINT32_MAX) continue;
        if (out != s) {
            memcpy(w->x + d * out, w->x + d * s, d * sizeof(float));
            memcpy(w->v + d * out, w->v + d * s, d * sizeof(float));
            memcpy(w->a + d * out, w->a + d * s, d * sizeof(float));
            w->rho[out] = w->rho[s];
            w->p[out] = w->p[s];
            w->id[out] = w->id[s];
        }
        w->slot_map[s] = out++;
    }
    uint32_t r_out = 0;
    for (uint32_t r = 0; r < w->n; ++r) {
        uint32_t ns = w->slot_map[w->rank_slot[r]];
        if (ns == UINT32_MAX) continue;
        w->rank_id[r_out] = w->rank_id[r];
        w->rank_slot[r_out++] = ns;
    }
    uint32_t removed = w->n - out;
    w->n = out;
    w->stats.particle_count = out;
    return removed;
}

sph_status sph_world_remove_particles(sph_world *w, uint32_t count, const sph_particle_id *ids)
{
    static const char *fn = "sph_world_remove_particles";
    if (!w) return SPH_ERR_MISUSE;
    if (count == 0) return SPH_OK;
    if (!ids) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "ids is NULL");
    /* a device backend may have removed particles since the host last looked */
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    for (uint32_t i = 0; i < count; ++i)
        if (rank_of_id(w, ids[i]) == UINT32_MAX)
            return sph_fail(&w->log, SPH_ERR_NOT_FOUND, fn, "id %u is not live; nothing removed",
                            (unsigned)ids[i]);
    memset(w->slot_map, 0, (size_t)w->n * sizeof(uint32_t));
    for (uint32_t i = 0; i < count; ++i) w->slot_map[w->rank_slot[rank_of_id(w, ids[i])]] = UINT32_MAX;
    sph_particles_compact(w);
    sph_backend_host_changed(w);
    return SPH_OK;
}

static void reorder_vec(float *dst_scratch, float *arr, const uint32_t *perm, uint32_t n, size_t d)
{
    for (uint32_t k = 0; k < n; ++k) memcpy(dst_scratch + d * k, arr + d * perm[k], d * sizeof(float));
    memcpy(arr, dst_scratch, (size_t)n * d * sizeof(float));
}

void sph_particles_apply_sort(sph_world *w)
{
    const uint32_t n = w->n, *perm = w->grid.perm;
    const size_t d = (size_t)w->dim;
    reorder_vec(w->scratch_vec, w->x, perm, n, d);
    reorder_vec(w->scratch_vec, w->v, perm, n, d);
    /* DFSPH keeps p from substep to substep: the density solve's warm start */
    if (w->def.solver != SPH_SOLVER_WCSPH) reorder_vec(w->scratch_vec, w->p, perm, n, 1);
    for (uint32_t k = 0; k < n; ++k) {
        w->scratch_id[k] = w->id[perm[k]];
        w->slot_map[perm[k]] = k;
    }
    memcpy(w->id, w->scratch_id, n * sizeof(sph_particle_id));
    for (uint32_t r = 0; r < n; ++r) w->rank_slot[r] = w->slot_map[w->rank_slot[r]];
    /* a and rho (and p with WCSPH) are recomputed by the passes that follow the sort */
}

/* ---- queries (allocate nothing) ---- */

sph_status sph_world_query(const sph_world *w, const sph_query *q, uint32_t *out_count)
{
    static const char *fn = "sph_world_query";
    if (!w) return SPH_ERR_MISUSE;
    if (!q) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "query is NULL");
    if (out_count) *out_count = w->n;
    if (q->capacity < w->n)
        return sph_fail(&w->log, SPH_ERR_BUFFER_TOO_SMALL, fn, "%u particles, buffers hold %u",
                        (unsigned)w->n, (unsigned)q->capacity);
    const size_t d = (size_t)w->dim;
    sph_backend_sync_to_host(w, (q->positions ? SPH_FIELD_X : 0u) | (q->velocities ? SPH_FIELD_V : 0u) |
                                    (q->densities ? SPH_FIELD_RHO : 0u) | (q->pressures ? SPH_FIELD_P : 0u));
    for (uint32_t r = 0; r < w->n; ++r) {
        uint32_t s = w->rank_slot[r];
        if (q->positions) memcpy(q->positions + d * r, w->x + d * s, d * sizeof(float));
        if (q->velocities) memcpy(q->velocities + d * r, w->v + d * s, d * sizeof(float));
        if (q->densities) q->densities[r] = w->rho[s];
        if (q->pressures) q->pressures[r] = w->p[s];
        if (q->ids) q->ids[r] = w->rank_id[r];
    }
    return SPH_OK;
}

sph_status sph_world_query_aabb(const sph_world *w, const float min[3], const float max[3],
                                sph_particle_id *out_ids, uint32_t capacity, uint32_t *out_count)
{
    static const char *fn = "sph_world_query_aabb";
    if (!w) return SPH_ERR_MISUSE;
    if (!min || !max || !out_count || (!out_ids && capacity > 0))
        return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "min, max, out_count (and out_ids) required");
    if (!sph_all_finite(min, (size_t)w->dim) || !sph_all_finite(max, (size_t)w->dim))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in the box");
    const size_t d = (size_t)w->dim;
    sph_backend_sync_to_host(w, SPH_FIELD_X);
    uint32_t found = 0;
    for (uint32_t r = 0; r < w->n; ++r) {
        const float *p = w->x + d * w->rank_slot[r];
        int in = 1;
        for (size_t k = 0; k < d; ++k) in &= (p[k] >= min[k]) & (p[k] <= max[k]);
        if (!in) continue;
        if (found < capacity) out_ids[found] = w->rank_id[r];
        ++found;
    }
    *out_count = found;
    if (found > capacity)
        return sph_fail(&w->log, SPH_ERR_BUFFER_TOO_SMALL, fn,
                        "%u ids match, buffer holds %u; first %u written", (unsigned)found,
                        (unsigned)capacity, (unsigned)capacity);
    return SPH_OK;
}

sph_status sph_world_get_stats(const sph_world *w, sph_stats *out_stats)
{
    if (!w) return SPH_ERR_MISUSE;
    if (!out_stats)
        return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, "sph_world_get_stats", "out_stats is NULL");
    *out_stats = w->stats;
    return SPH_OK;
}
