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
    return SPH_OK;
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

void sph_grid_cell_of(const sph_grid *g, const float *p, sph_i32 out_cell[3])
{
    if (g->periodic) {
        for (int d = 0; d < 3; ++d) {
            const sph_i32 n = g->ncell[d];
            float c;
            if (n) { /* 0 .. n-1; the last cell is the wider one; NaN goes to 0 */
                c = floorf(sph_wrap_offset(p[d] - g->origin[d], g->period[d]) * g->inv_cell);
                if (!(c >= 0.0f)) c = 0.0f;
                if (c > (float)(n - 1)) c = (float)(n - 1);
            } else {
                c = d < g->dim ? floorf(p[d] * g->inv_cell) : 0.0f;
                if (!(c > -SPH_CELL_LIMIT)) c = -SPH_CELL_LIMIT;
                if (c > SPH_CELL_LIMIT) c = SPH_CELL_LIMIT;
            }
            out_cell[d] = (sph_i32)c;
        }
        return;
    }
    for (int d = 0; d < 3; ++d) {
        float c = d < g->dim ? floorf(p[d] * g->inv_cell) : 0.0f;
        if (!(c > -SPH_CELL_LIMIT)) c = -SPH_CELL_LIMIT; /* also maps NaN somewhere valid */
        if (c > SPH_CELL_LIMIT) c = SPH_CELL_LIMIT;
        out_cell[d] = (sph_i32)c;
    }
}

void sph_grid_build_cells(sph_grid *g, const float *x, uint32_t i0, uint32_t i1)
{
    for (uint32_t i = i0; i < i1; ++i) {
        sph_i32 *c = g->cell_scratch + 3 * i;
        sph_grid_cell_of(g, x + (size_t)g->dim * i, c);
        g->bucket[i] = sph_cell_hash(c[0], c[1], c[2], g->table_mask, g->dim);
    }
}

void sph_grid_build(sph_grid *g, const float *x, uint32_t n)
{
    sph_grid_build_cells(g, x, 0, n);
    sph_grid_build_sort(g, n);
}

void sph_grid_build_sort(sph_grid *g, uint32_t n)
{
    const uint32_t table = g->table_mask + 1;
    uint32_t *start = g->cell_start;
    memset(start, 0, ((size_t)table + 1) * sizeof(uint32_t));
    for (uint32_t i = 0; i < n; ++i) start[g->bucket[i] + 1]++;
    for (uint32_t b = 0; b < table; ++b) start[b + 1] += start[b]; /* prefix sum */
    /* Stable scatter: bucket b's items land in [start[b], start[b+1]) in input
     * order. start[b] is used as the cursor, then restored from start[b+1]. */
    for (uint32_t i = 0; i < n; ++i) {
        uint32_t k = start[g->bucket[i]]++;
        g->perm[k] = i;
        memcpy(g->cell + 3 * k, g->cell_scratch + 3 * i, 3 * sizeof(sph_i32));
    }
    for (uint32_t b = table; b > 0; --b) start[b] = start[b - 1];
    start[0] = 0;
}
