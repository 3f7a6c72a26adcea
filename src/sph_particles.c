/* SPDX-License-Identifier: MIT */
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
 * spawned there it would be shot out of either side of the wall (a known
 * hard case of SPH, docs/validation.md), so it is not added. */
int sph_particles_overlaps_boundary(const sph_world *w, const float *p)
{
    const float r = 0.75f * w->dx;
    int hit = 0;
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p, r * r, { hit = 1; });
    return hit;
}

/* Coincident spawns (issue 26, item 4). Particles at one point feel no
 * pressure from each other (x_ij = 0 in every gradient) and the same forces
 * from everything else, so a pile of them never comes apart: 20k added at
 * one point fell and lay as one point, a cell far over the neighbour cap
 * for good; spread by a small jitter instead they blew apart at the speed
 * of sound, a first frame of 21 s against 1 s for a dam break of 20k
 * (scalar; SIMD the same, the pile's lists overflowing). So within one call
 * the copies of a point, particles within SPH_SPAWN_SAME spacings of the
 * first particle there (the same cell of a lattice that fine: bitwise
 * copies always), are laid out around it at the rest spacing, the k-th
 * copy where k particles fill the rest volume: in 2D on a sunflower spiral
 * (Vogel 1979), in 3D on shells one spacing apart, each a spherical
 * Fibonacci lattice (spawn_place), clamped into the domain. 20k at a point
 * become a disc of water at rest density (the densest particle 0.7 % over
 * rho0; a 3D ball 6 %), before the wall test (copies laid into a wall are
 * not added). Measured (2D, 20k at a point in a 4 m tank, default knobs,
 * first 1/60 s frame, 67 substeps): scalar 1.51 s, SIMD 0.28 s, OpenCL
 * (PoCL) 0.35 s, against 0.98, 0.21 and 0.27 s for a 20k dam break in the
 * same tank (1.3-1.5x; before, the frame did not end within 60 s). The copies are found through a hash
 * table of the call's points in the grid's build scratch (cell_scratch, 3
 * x capacity words, and bucket, capacity words, for the counts: both unused
 * between steps, so nothing is allocated). */
#define SPH_SPAWN_SAME 1e-3

static uint32_t mix32(uint32_t x)
{
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

/* The cell of p on the lattice of SPH_SPAWN_SAME spacings (in double: no
 * overflow within SPH_MAX_COORDINATE). */
static void spawn_cell(const sph_world *w, const float *p, double out[3])
{
    const double inv = 1.0 / (SPH_SPAWN_SAME * (double)w->dx);
    for (int k = 0; k < 3; ++k) out[k] = k < w->dim ? floor((double)p[k] * inv) : 0.0;
}

static uint32_t spawn_hash(const double c[3])
{
    uint32_t h = 0x811c9dc5u;
    for (int k = 0; k < 3; ++k) {
        const double v = c[k] + 0.0; /* -0 as +0 */
        uint32_t u[2];
        memcpy(u, &v, sizeof u);
        h = mix32(h ^ u[0]);
        h = mix32(h ^ u[1]);
    }
    return h;
}

typedef struct spawn_table {
    uint32_t *slot;  /* 0 empty, else 1 + the index in positions of the first particle there */
    uint32_t *count; /* by that index: the copies of it so far */
    uint32_t mask;
} spawn_table;

static spawn_table spawn_table_make(sph_world *w, uint32_t count)
{
    spawn_table t;
    uint32_t size = 64;
    while (size < 2u * count && size < (1u << 31)) size <<= 1;
    /* at most the scratch's 3 x capacity words (still over 1.5 x count) */
    while ((uint64_t)size > 3u * (uint64_t)w->grid.capacity) size >>= 1;
    t.slot = (uint32_t *)(void *)w->grid.cell_scratch;
    t.count = w->grid.bucket;
    t.mask = size - 1u;
    memset(t.slot, 0, (size_t)size * sizeof(uint32_t));
    return t;
}

/* How many particles before i of this call are at its point (0: i is the
 * first, and is recorded); *first = the first of them. */
static uint32_t spawn_copies(const sph_world *w, spawn_table *t, const float *positions, uint32_t i,
                             uint32_t *first)
{
    const size_t d = (size_t)w->dim;
    double c[3], e[3];
    spawn_cell(w, positions + d * i, c);
    for (uint32_t b = spawn_hash(c) & t->mask;; b = (b + 1u) & t->mask) {
        const uint32_t s = t->slot[b];
        if (s == 0) {
            t->slot[b] = i + 1u;
            t->count[i] = 0;
            return 0;
        }
        spawn_cell(w, positions + d * (s - 1u), e);
        if (c[0] == e[0] && c[1] == e[1] && c[2] == e[2]) {
            *first = s - 1u;
            return ++t->count[s - 1u];
        }
    }
}

/* The k-th copy's place around p (see above), clamped into the domain. */
static void spawn_place(const sph_world *w, const float *p, uint32_t k, float *out)
{
    const double pi = 3.14159265358979323846, golden = pi * (3.0 - sqrt(5.0)), kd = (double)k;
    const double dx = (double)w->dx;
    double off[3] = {0.0, 0.0, 0.0};
    if (w->dim == 2) {
        /* k + pi - 1: the first copy one spacing out (from k alone the
         * innermost copies were 0.56 dx apart, 24 % over rho0) */
        const double r = dx * sqrt((kd + pi - 1.0) / pi), a = kd * golden;
        off[0] = r * cos(a);
        off[1] = r * sin(a);
    } else {
        /* shell s >= 1, the spherical shell from s to s + 1 spacings, holds
         * its volume's worth, 4 pi (s + 1/2)^2 + pi / 3 copies, at radius
         * (s + 1/2) dx, spread as a spherical Fibonacci lattice (Gonzalez
         * 2010) */
        uint32_t at = k - 1u, in_shell;
        double rs = 1.5;
        for (;;) {
            in_shell = (uint32_t)floor(4.0 * pi * rs * rs + pi / 3.0 + 0.5);
            if (at < in_shell) break;
            at -= in_shell;
            rs += 1.0;
        }
        const double r = dx * rs, z = 1.0 - (2.0 * (double)at + 1.0) / (double)in_shell;
        const double a = (double)at * golden, rho = sqrt(1.0 - z * z);
        off[0] = r * rho * cos(a);
        off[1] = r * rho * sin(a);
        off[2] = r * z;
    }
    for (int j = 0; j < (int)sph_dim(w); ++j) {
        float q = (float)((double)p[j] + off[j]);
        if (q < w->def.domain_min[j]) q = w->def.domain_min[j];
        if (q > w->def.domain_max[j]) q = w->def.domain_max[j];
        out[j] = q;
    }
}

/* Copies across calls (issue 26, item 5). The layout above sees one call;
 * a particle added at the exact place of a live one (the same point added
 * one call at a time, or copies clamped onto one domain corner) felt no
 * pressure from it, ever: 200 added one by one without gravity kept a
 * spread of 0 m. Such a particle is moved 0.1 spacing (enough for the
 * kernel gradient to have a direction) along a direction from its id, so
 * the copies part the same way on every backend and every run. */
static void nudge_by_id(const sph_world *w, float *x, sph_particle_id id)
{
    const double pi = 3.14159265358979323846, golden = pi * (3.0 - sqrt(5.0));
    const double a = (double)id * golden;
    /* 3D: the id's point of a spherical Fibonacci lattice of 1024 (Gonzalez 2010) */
    const double z = w->dim == 3 ? 1.0 - (2.0 * (double)(id % 1024u) + 1.0) / 1024.0 : 0.0;
    const double dir[3] = {sqrt(1.0 - z * z) * cos(a), sqrt(1.0 - z * z) * sin(a), z};
    const float x0[3] = {x[0], x[1], w->dim == 3 ? x[2] : 0.0f};
    double r = 0.1 * (double)w->dx;
    for (int doubling = 0; doubling < 14; ++doubling, r *= 2.0) { /* up to 1600 spacings */
        int moved = 0;
        for (int k = 0; k < (int)sph_dim(w); ++k) {
            double q = (double)x0[k] + r * dir[k];
            if (q < w->def.domain_min[k]) q = w->def.domain_min[k];
            if (q > w->def.domain_max[k]) q = w->def.domain_max[k];
            x[k] = (float)q;
            moved |= x[k] != x0[k];
        }
        if (moved) return; /* else the offset was under the coordinates' rounding */
    }
}

static uint32_t exact_hash(const float *p, size_t d)
{
    uint32_t h = 0x811c9dc5u;
    for (size_t k = 0; k < d; ++k) {
        const float v = p[k] + 0.0f; /* -0 as +0 */
        uint32_t u;
        memcpy(&u, &v, sizeof u);
        h = mix32(h ^ u);
    }
    return h;
}

/* Slot of a new particle in [base, base + count) whose position equals p
 * exactly, else UINT32_MAX; with insert, p's slot s goes in if absent. */
static uint32_t exact_find(const sph_world *w, spawn_table *t, const float *p, uint32_t s, int insert)
{
    const size_t d = (size_t)w->dim;
    for (uint32_t b = exact_hash(p, d) & t->mask;; b = (b + 1u) & t->mask) {
        const uint32_t e = t->slot[b];
        if (e == 0) {
            if (insert) t->slot[b] = s + 1u;
            return UINT32_MAX;
        }
        const float *q = w->x + d * (e - 1u);
        int same = 1;
        for (size_t k = 0; k < d; ++k) same &= q[k] == p[k];
        if (same && e - 1u != s) return e - 1u;
        if (e - 1u == s) return UINT32_MAX;
    }
}

/* The new particles [base, base + count) that sit exactly on a live
 * particle or an earlier new one are nudged (nudge_by_id): one pass over
 * the live particles against a table of the new ones. */
static void separate_exact_copies(sph_world *w, uint32_t base, uint32_t count)
{
    if (count == 0) return;
    const size_t d = (size_t)w->dim;
    spawn_table t = spawn_table_make(w, count);
    uint32_t *hit = w->slot_map + base; /* scratch between steps */
    memset(hit, 0, (size_t)count * sizeof(uint32_t));
    for (uint32_t s = base; s < base + count; ++s)
        if (exact_find(w, &t, w->x + d * s, s, 1) != UINT32_MAX) hit[s - base] = 1;
    for (uint32_t s = 0; s < base; ++s) {
        const uint32_t c = exact_find(w, &t, w->x + d * s, UINT32_MAX, 0);
        if (c != UINT32_MAX) hit[c - base] = 1;
    }
    for (uint32_t s = base; s < base + count; ++s)
        if (hit[s - base]) nudge_by_id(w, w->x + d * s, w->id[s]);
}

sph_status sph_particles_add(sph_world *w, const char *fn, uint32_t count, const float *positions,
                             const float *velocities, const sph_particle_attrs *attrs,
                             sph_particle_id *out_first_id, uint32_t *out_added)
{
    if (!w) return SPH_ERR_MISUSE;
    if (out_added) *out_added = 0;
    if (count == 0) {
        if (out_first_id) *out_first_id = w->next_id;
        return SPH_OK;
    }
    if (!positions) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "positions is NULL");
    const size_t d = (size_t)w->dim;
    if (count > w->cap - w->n)
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "%u particles asked; capacity %u (def.particle_capacity), %u in use; nothing added",
                        (unsigned)count, (unsigned)w->cap, (unsigned)w->n);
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
    const sph_status attr_st = sph_pd_validate(w, fn, count, attrs);
    if (attr_st != SPH_OK) return attr_st;

    /* a device backend's data must be on the host before the host appends */
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    const uint32_t base = w->n;
    uint32_t added = 0;
    spawn_table seen = spawn_table_make(w, count);
    for (uint32_t i = 0; i < count; ++i) {
        const float *p = positions + d * i;
        float moved[3] = {0.0f, 0.0f, 0.0f};
        uint32_t first = 0;
        const uint32_t copy = spawn_copies(w, &seen, positions, i, &first);
        if (copy) { /* the copy-th copy of positions[first]: laid out around it */
            spawn_place(w, positions + d * first, copy, moved);
            p = moved;
        }
        if (w->nb && sph_particles_overlaps_boundary(w, p)) continue;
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
        sph_pd_init(w, s, attrs, i); /* rank s: the ranks of new particles are their slots */
        ++added;
    }
    if (added < count) {
        w->stats.rejected_in_boundary += count - added;
        sph_log(&w->log, SPH_LOG_WARN, "%s: %u of %u particles overlap a wall and were not added", fn,
                (unsigned)(count - added), (unsigned)count);
    }
    separate_exact_copies(w, base, added);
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
    return sph_particles_add(w, "sph_world_add_particles", count, positions, velocities, NULL, out_first_id,
                             NULL);
}

sph_status sph_world_add_particles_ex(sph_world *w, uint32_t count, const float *positions,
                                      const float *velocities, const sph_particle_attrs *attrs,
                                      sph_particle_id *out_first_id, uint32_t *out_added)
{
    return sph_particles_add(w, "sph_world_add_particles_ex", count, positions, velocities, attrs,
                             out_first_id, out_added);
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
    double asked = 1.0;
    for (int d = 0; d < dim; ++d) {
        if (!(max[d] > min[d]))
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "max[%d] <= min[%d]", d, d);
        double c = floor((double)(max[d] - min[d]) / (double)w->dx + 1e-4);
        if (c < 1.0) c = 1.0;
        asked *= c; /* unclamped, for the message */
        if (c > (double)w->cap) c = (double)w->cap + 1.0;
        counts[d] = (uint64_t)c;
        total *= counts[d];
        if (total > w->cap) total = (uint64_t)w->cap + 1;
    }
    if (total > (uint64_t)(w->cap - w->n))
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "box needs %.0f particles; capacity %u (def.particle_capacity), %u in use; nothing "
                        "added",
                        asked, (unsigned)w->cap, (unsigned)w->n);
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
    sph_status st = sph_particles_add(w, fn, k, px, pv, NULL, NULL, &added);
    if (st == SPH_OK && out_count) *out_count = added;
    return st;
}

uint32_t sph_particles_rank_of_id(const sph_world *w, sph_particle_id id)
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
    w->qgrid_valid = 0;
    /* the removal events first, in id order, while the positions are there */
    for (uint32_t r = 0; w->ev_reason && r < w->n; ++r)
        if (w->slot_map[w->rank_slot[r]] == UINT32_MAX) sph_event_record(w, r, w->rank_slot[r]);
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
        sph_pd_move(w, r_out, r);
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
        if (sph_particles_rank_of_id(w, ids[i]) == UINT32_MAX)
            return sph_fail(&w->log, SPH_ERR_NOT_FOUND, fn, "id %u is not live; nothing removed",
                            (unsigned)ids[i]);
    memset(w->slot_map, 0, (size_t)w->n * sizeof(uint32_t));
    for (uint32_t i = 0; i < count; ++i)
        w->slot_map[w->rank_slot[sph_particles_rank_of_id(w, ids[i])]] = UINT32_MAX;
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
    if ((q->user_values && !w->pd_user) || (q->colors && !w->pd_color) ||
        (q->lifetimes_left && !w->pd_expire))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn,
                        "a data field was asked that def.particle_data did not make; nothing copied");
    if (q->capacity < w->n)
        return sph_fail(&w->log, SPH_ERR_BUFFER_TOO_SMALL, fn, "%u particles, buffers hold %u",
                        (unsigned)w->n, (unsigned)q->capacity);
    const size_t d = (size_t)w->dim;
    /* PBF's pressure is its multipliers' (w->p) and the coarse move's, read at x */
    const int coarse_p = q->pressures && w->coarse.to_pressure != 0.0f;
    sph_backend_sync_to_host(w, (q->positions || coarse_p ? SPH_FIELD_X : 0u) |
                                    (q->velocities ? SPH_FIELD_V : 0u) | (q->densities ? SPH_FIELD_RHO : 0u) |
                                    (q->pressures ? SPH_FIELD_P : 0u));
    for (uint32_t r = 0; r < w->n; ++r) {
        uint32_t s = w->rank_slot[r];
        if (q->positions) memcpy(q->positions + d * r, w->x + d * s, d * sizeof(float));
        if (q->velocities) memcpy(q->velocities + d * r, w->v + d * s, d * sizeof(float));
        if (q->densities) q->densities[r] = w->rho[s];
        if (q->pressures)
            q->pressures[r] = w->p[s] + (coarse_p ? sph_pbf_coarse_pressure(w, w->x + d * s) : 0.0f);
        if (q->ids) q->ids[r] = w->rank_id[r];
        if (q->user_values) q->user_values[r] = w->pd_user[r];
        if (q->colors) q->colors[r] = w->pd_color[r];
        if (q->lifetimes_left) q->lifetimes_left[r] = (float)(w->pd_expire[r] - w->stats.simulated_time);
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
