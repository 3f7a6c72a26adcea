/* SPDX-License-Identifier: MIT */
/* Spatial hashing of points into cells of the support radius, and a counting
 * sort by bucket (prefix sums, no per-cell cap). Buckets are a power-of-two
 * hash table over an unbounded lattice of cells; lookups compare the true
 * cell coordinates, so two far cells sharing a bucket never mix. */
#include "sph_internal.h"

#include <float.h>
#include <math.h>
#include <string.h>

#define SPH_CELL_LIMIT 1073741824.0f /* 2^30: keeps cell +- 1 inside int32 */

static uint32_t next_pow2(uint32_t v)
{
    uint32_t p = 64;
    while (p < v && p < (1u << 31)) p <<= 1;
    return p;
}

sph_status sph_grid_init(sph_grid *g, const sph_allocator *a, int dim, float cell_size, uint32_t capacity)
{
    memset(g, 0, sizeof *g);
    g->dim = dim;
    g->inv_cell = 1.0f / cell_size;
    g->capacity = capacity;
    uint32_t table = next_pow2(capacity < (1u << 30) ? 2 * capacity : capacity);
    g->table_mask = table - 1;
    g->hash_shift = sph_hash_shift(g->table_mask, dim);
    size_t n = capacity ? capacity : 1;
    g->cell_start = (uint32_t *)sph_mem_alloc(a, ((size_t)table + 1) * sizeof(uint32_t));
    g->cell = (sph_i32 *)sph_mem_alloc(a, 3 * n * sizeof(sph_i32));
    g->cell_scratch = (sph_i32 *)sph_mem_alloc(a, 3 * n * sizeof(sph_i32));
    g->bucket = (uint32_t *)sph_mem_alloc(a, n * sizeof(uint32_t));
    g->perm = (uint32_t *)sph_mem_alloc(a, n * sizeof(uint32_t));
    if (!g->cell_start || !g->cell || !g->cell_scratch || !g->bucket || !g->perm) {
        sph_grid_free(g, a);
        return SPH_ERR_OUT_OF_MEMORY;
    }
    memset(g->cell_start, 0, ((size_t)table + 1) * sizeof(uint32_t));
    for (int a = 0; a < 3; ++a) g->half_period[a] = FLT_MAX;
    g->cell_cap = UINT32_MAX;
    return SPH_OK;
}

uint32_t sph_cell_cap(int dim, float h, float dx)
{
    const double r = (double)h / (double)dx; /* 1.5 to 5 (sph_def_validate) */
    const double lattice = ceil(dim == 3 ? r * r * r : r * r);
    return SPH_CELL_CAP_FACTOR * (uint32_t)lattice;
}

float sph_grid_periodic_cells(float span, float inv_cell) { return floorf(span * inv_cell); }

/* Along a periodic axis the n = floor(L / cell) cells are cell wide except
 * the last, which takes the remainder (< one cell), so every cell is at least
 * the support radius wide and two points closer than it (across the seam
 * too) lie in the same or neighbouring cells, as on the unbounded lattice. */
void sph_grid_set_periodic(sph_grid *g, const sph_world_def *def)
{
    g->periodic = 0;
    for (int a = 0; a < 3; ++a) {
        g->ncell[a] = 0;
        g->origin[a] = 0.0f;
        g->period[a] = 0.0f;
        g->half_period[a] = FLT_MAX;
        if (a >= g->dim || !def->periodic[a]) continue;
        const float span = def->domain_max[a] - def->domain_min[a];
        g->ncell[a] = (sph_i32)sph_grid_periodic_cells(span, g->inv_cell);
        g->origin[a] = def->domain_min[a];
        g->period[a] = span;
        g->half_period[a] = 0.5f * span;
        g->periodic = 1;
    }
}

void sph_grid_wrap_point(const sph_grid *g, float *p)
{
    for (int a = 0; a < g->dim; ++a)
        if (g->ncell[a]) p[a] = g->origin[a] + sph_wrap_offset(p[a] - g->origin[a], g->period[a]);
}

void sph_grid_free(sph_grid *g, const sph_allocator *a)
{
    sph_mem_free(a, g->cell_start);
    sph_mem_free(a, g->cell);
    sph_mem_free(a, g->cell_scratch);
    sph_mem_free(a, g->bucket);
    sph_mem_free(a, g->perm);
    memset(g, 0, sizeof *g);
}

/* floor(v) clamped to [-2^30, 2^30], NaN to -2^30: the values floorf and
 * the clamps gave, without the libm call the default x86-64 build (no
 * SSE4.1 round instruction) makes for floorf, which was most of the hash
 * pass (measured: 1.0 ms of the 2D dam break's 1.8 ms sort at 64k). */
static inline sph_i32 cell_floor(float v)
{
    if (!(v > -SPH_CELL_LIMIT)) v = -SPH_CELL_LIMIT;
    if (v > SPH_CELL_LIMIT) v = SPH_CELL_LIMIT;
    const sph_i32 t = (sph_i32)v; /* toward zero */
    return t - ((float)t > v);
}

/* The cell of p on a grid without periodic axes (dim constant where inlined). */
static inline void cell_plain(float inv_cell, const float *p, int dim, sph_i32 out[3])
{
    out[0] = cell_floor(p[0] * inv_cell);
    out[1] = cell_floor(p[1] * inv_cell);
    out[2] = dim == 3 ? cell_floor(p[2] * inv_cell) : 0;
}

void sph_grid_cell_of(const sph_grid *g, const float *p, sph_i32 out_cell[3])
{
    if (g->periodic) {
        for (int d = 0; d < 3; ++d) {
            const sph_i32 n = g->ncell[d];
            if (n) { /* 0 .. n-1; the last cell is the wider one; NaN goes to 0 */
                sph_i32 c = cell_floor(sph_wrap_offset(p[d] - g->origin[d], g->period[d]) * g->inv_cell);
                if (c < 0) c = 0;
                if (c > n - 1) c = n - 1;
                out_cell[d] = c;
            } else {
                out_cell[d] = d < g->dim ? cell_floor(p[d] * g->inv_cell) : 0;
            }
        }
        return;
    }
    cell_plain(g->inv_cell, p, g->dim, out_cell);
}

int sph_grid_any_in_box(const sph_grid *g, const float *lo, const float *hi)
{
    if (g->periodic) return 1; /* conservative: the caller looks closer */
    sph_i32 a[3], b[3];
    cell_plain(g->inv_cell, lo, g->dim, a);
    cell_plain(g->inv_cell, hi, g->dim, b);
    long cells = 1;
    const int dim = g->dim == 3 ? 3 : 2;
    for (int d = 0; d < dim; ++d) cells *= (long)(b[d] - a[d] + 1);
    if (cells > 64) return 1; /* a long box: cheaper to walk it */
    for (sph_i32 z = a[2]; z <= b[2]; ++z)
        for (sph_i32 y = a[1]; y <= b[1]; ++y)
            for (sph_i32 x = a[0]; x <= b[0]; ++x) {
                const uint32_t bk = sph_cell_hash_sh(x, y, z, g->table_mask, g->hash_shift);
                for (uint32_t j = g->cell_start[bk]; j < g->cell_start[bk + 1]; ++j) {
                    const sph_i32 *c = g->cell + 3 * j;
                    if (c[0] == x && c[1] == y && c[2] == z) return 1;
                }
            }
    return 0;
}

/* Cells and buckets of items [i0, i1) with the dimension a constant (DIM),
 * for grids without periodic axes: straight-line code the compiler can
 * schedule (through sph_grid_cell_of it was a tenth of the SIMD step,
 * perf). The same values as sph_grid_cell_of and sph_cell_hash. */
static inline void build_cells_plain(sph_grid *g, const float *x, uint32_t i0, uint32_t i1, const int DIM)
{
    const uint32_t mask = g->table_mask, sh = g->hash_shift;
    const float inv = g->inv_cell;
    sph_i32 *const cells = g->cell_scratch;
    uint32_t *const bucket = g->bucket;
    for (uint32_t i = i0; i < i1; ++i) {
        sph_i32 *c = cells + 3 * i;
        cell_plain(inv, x + (size_t)DIM * i, DIM, c);
        bucket[i] = sph_cell_hash_sh(c[0], c[1], c[2], mask, sh);
    }
}

void sph_grid_build_cells(sph_grid *g, const float *x, uint32_t i0, uint32_t i1)
{
    if (!g->periodic) {
        if (g->dim == 2)
            build_cells_plain(g, x, i0, i1, 2);
        else
            build_cells_plain(g, x, i0, i1, 3);
        return;
    }
    /* locals: the stores below may alias g's fields */
    const uint32_t mask = g->table_mask, sh = g->hash_shift, dim = (uint32_t)g->dim;
    sph_i32 *const cells = g->cell_scratch;
    uint32_t *const bucket = g->bucket;
    for (uint32_t i = i0; i < i1; ++i) {
        sph_i32 *c = cells + 3 * i;
        sph_grid_cell_of(g, x + (size_t)dim * i, c);
        bucket[i] = sph_cell_hash_sh(c[0], c[1], c[2], mask, sh);
    }
}

void sph_grid_build(sph_grid *g, const float *x, uint32_t n)
{
    sph_grid_build_cells(g, x, 0, n);
    sph_grid_build_sort(g, n);
    sph_grid_sorted_cells(g, 0, n);
}

/* A gather after the sort rather than a copy in its scatter: the scatter is
 * the serial part of a threaded sort, and the copy was a third of it. */
void sph_grid_sorted_cells(sph_grid *g, uint32_t k0, uint32_t k1)
{
    const uint32_t *const perm = g->perm;
    const sph_i32 *const from = g->cell_scratch;
    sph_i32 *const to = g->cell;
    for (uint32_t k = k0; k < k1; ++k)
        memcpy(to + 3 * (size_t)k, from + 3 * (size_t)perm[k], 3 * sizeof(sph_i32));
}

void sph_grid_build_sort(sph_grid *g, uint32_t n)
{
    const uint32_t table = g->table_mask + 1;
    uint32_t *const start = g->cell_start, *const bucket = g->bucket, *const perm = g->perm;
    memset(start, 0, (size_t)table * sizeof(uint32_t));
    for (uint32_t i = 0; i < n; ++i) start[bucket[i]]++;
    for (uint32_t b = 1; b < table; ++b) start[b] += start[b - 1]; /* start[b]: end of bucket b */
    start[table] = n;
    /* Stable scatter from the back: the last item of bucket b takes the
     * last slot, and each decrement moves start[b] down, so it ends at the
     * bucket's first slot with no restoring pass. */
    for (uint32_t i = n; i-- > 0;) perm[--start[bucket[i]]] = i;
}
