/* SPDX-License-Identifier: MIT */
/* Compact neighbour lists for the SIMD path: once per substep (in the density
 * pass) each particle's fluid and boundary neighbours within the support
 * radius are found and written with their offsets and distances, so the
 * pressure and viscosity passes run full lanes over contiguous entries
 * instead of re-searching 9 (2D) or 27 (3D) cells. Measured (AVX-512, one
 * thread, the machine shared): the pressure pass reading the list took
 * 1.0-1.3 ms per substep for the 2D dam break at 64k particles, against
 * 5.8-6.2 ms evaluating straight from the per-cell candidate batches below
 * (lanes over the ~40 candidates of the 3x3 cells, a third of them within
 * h); 3D at 16k: 0.64-0.68 ms against 3.3-3.5 ms. So the list is kept, at
 * 12 (2D) to 16 (3D) bytes per entry (index, differences; the passes take
 * the square root again rather than read a stored distance).
 *
 * Candidates are tested a vector at a time over each cell's contiguous range
 * of the cell-sorted arrays. Every distinct hash bucket of the neighbouring
 * cells is visited once and only r < h is tested: a point within h of x_i
 * lies in one of the neighbouring cells (cells are h wide), and items of far
 * cells that share a bucket are farther than h, so no cell-coordinate check
 * is needed and no item is seen twice. Around a bucket holding more than
 * the neighbour cap (sph_cell_cap) the candidates are gathered cell by cell
 * instead, the first g->cell_cap of each cell, as the scalar loop visits
 * them, so a crowded cell stays on the lists at a bounded cost and both
 * paths sum the same neighbours. */
#include "sph_simd.h"
#include "sph_simd_formulas.h"

#include <string.h>

#if defined(__GNUC__)
#define SPH_NBR_INLINE static inline __attribute__((always_inline))
#else
#define SPH_NBR_INLINE static inline
#endif

uint32_t sph_neighbors_lanes(void) { return SPH_WF_LANES; }

/* Where a gather met the neighbour cap: whether it cut a cell, and the last
 * item it took from the gathering cell itself (UINT32_MAX: all of them). */
typedef struct gather_cap {
    int capped;
    uint32_t own_last;
} gather_cap;

/* Where the entries of one chunk's pool go: the list arrays, the next free
 * entry and the pool's end. */
typedef struct list_out {
    int32_t *nj;
    float *ndx[3];
    uint32_t at, limit;
} list_out;

/* Where a task is in building one chunk's lists: the pool and the
 * candidates around the last cell seen (particles of one cell are
 * consecutive after the sort, so they share one gather of candidates). */
typedef struct sph_nbr_cursor {
    list_out out; /* the chunk's pool: next free entry, end, the list arrays */
    int have_cell, direct;
    gather_cap cap; /* what the neighbour cap did to the fluid candidates */
    sph_i32 cell[3];
    uint32_t nfc, nbc; /* fluid / boundary candidates, padded to the lane count */
    float fc[3][SPH_NBR_CANDIDATES], bc[3][SPH_NBR_CANDIDATES], bw[SPH_NBR_CANDIDATES];
    int32_t fj[SPH_NBR_CANDIDATES], bj[SPH_NBR_CANDIDATES];
} sph_nbr_cursor;

static inline uint32_t popcount(uint32_t b)
{
#if defined(__GNUC__)
    return (uint32_t)__builtin_popcount(b);
#else
    uint32_t k = 0;
    for (; b; b &= b - 1u) ++k;
    return k;
#endif
}

/* Distinct non-empty buckets of the cells around cell c (3^dim of them at
 * most), from the separable hash's per-axis parts. */
static uint32_t around(const sph_grid *g, const sph_i32 c[3], uint32_t out[27])
{
    const sph_u32 sh = g->hash_shift;
    const int zr = g->dim == 3 ? 1 : 0;
    sph_u32 m[3][3], t[3][3];
    for (int a = 0; a < 3; ++a)
        for (int o = -1; o <= 1; ++o) {
            const sph_i32 ca = sph_grid_wrap_cell(g, a, c[a] + o); /* a periodic axis wraps */
            m[a][o + 1] = sph_hash_local_part(ca, sh, a);
            t[a][o + 1] = sph_hash_tile_part(ca, sh, a);
        }
    uint32_t n = 0;
    for (int oz = 1 - zr; oz <= 1 + zr; ++oz)
        for (int oy = 0; oy <= 2; ++oy)
            for (int ox = 0; ox <= 2; ++ox) {
                const uint32_t b =
                    ((m[0][ox] | m[1][oy] | m[2][oz]) ^ (t[0][ox] ^ t[1][oy] ^ t[2][oz])) & g->table_mask;
                if (g->cell_start[b] == g->cell_start[b + 1]) continue;
                int dup = 0;
                for (uint32_t k = 0; k < n; ++k) dup |= out[k] == b;
                if (!dup) out[n++] = b;
            }
    return n;
}

/* Far-away padding for candidate lists: (p - 1e30)^2 overflows to +inf, never < h^2
 * (the minimum image leaves -1e30 + L at -1e30). */
#define SPH_FAR 1e30f

/* The rows of cells around cell c as contiguous ranges [s, e) of g's sorted
 * items, z outermost (the scalar search's order), when c is inside its hash
 * tile: then its 3^dim neighbours share the tile, so they have distinct
 * buckets and each row x-1, x, x+1 is three consecutive buckets
 * (sph_cell_hash). Returns the row count (3 in 2D, 9 in 3D), or 0 at a
 * tile's edge or a periodic seam, where around() is used instead. */
SPH_NBR_INLINE uint32_t row_ranges(const sph_grid *g, const sph_i32 c[3], uint32_t s[9], uint32_t e[9],
                                   uint32_t rb[9], const int DIM)
{
    /* locals: the stores to s and e may alias g's fields */
    const sph_u32 sh = g->hash_shift, top = (1u << sh) - 2u, mask = g->table_mask;
    const uint32_t *const start = g->cell_start;
    for (int a = 0; a < DIM; ++a) {
        if (((sph_u32)c[a] & (top + 1u)) - 1u >= top) return 0; /* local 0 or 2^sh - 1 */
        if (g->ncell[a] && (c[a] < 1 || c[a] + 1 >= g->ncell[a])) return 0;
    }
    const int zr = DIM == 3 ? 1 : 0;
    uint32_t n = 0;
    for (int oz = -zr; oz <= zr; ++oz)
        for (int oy = -1; oy <= 1; ++oy) {
            const uint32_t b = sph_cell_hash_sh(c[0] - 1, c[1] + oy, c[2] + oz, mask, sh);
            const uint32_t s0 = start[b], e0 = start[b + 3];
            s[n] = s0;
            e[n] = e0;
            rb[n] = b; /* its first bucket, for the cap */
            n += s0 != e0;
        }
    if (n == 0) { /* every row empty: one empty range (0 means "not a row case") */
        s[0] = e[0] = 0;
        n = 1;
    }
    return n;
}

/* Appends items [s0, e) of the axis arrays (and weights) to the candidates at
 * n; 0 if they would overflow. Whole vectors: the source arrays have
 * SPH_SOA_PAD floats of slack and the check leaves a vector of room, so
 * copying a little past e is safe; the next range or the padding overwrites
 * it. */
SPH_NBR_INLINE int append_range(float *const soa[3], const float *weight, const int DIM, uint32_t s0,
                                uint32_t e, float cand[3][SPH_NBR_CANDIDATES], float *cw, int32_t *cj,
                                uint32_t *n)
{
    const uint32_t at = *n;
    if (e - s0 > SPH_NBR_CANDIDATES - SPH_WF_LANES - at) return 0;
    for (uint32_t k = 0; k < e - s0; k += SPH_WF_LANES) {
        wf_store(cand[0] + at + k, wf_load(soa[0] + s0 + k));
        wf_store(cand[1] + at + k, wf_load(soa[1] + s0 + k));
        if (DIM == 3) wf_store(cand[2] + at + k, wf_load(soa[2] + s0 + k));
        if (weight) wf_store(cw + at + k, wf_load(weight + s0 + k));
    }
    for (uint32_t k = 0; k < e - s0; ++k) cj[at + k] = (int32_t)(s0 + k);
    *n = at + (e - s0);
    return 1;
}

/* Pads candidates [n, ...) to the lane count with far-away entries that
 * no test accepts; returns the padded count. */
SPH_NBR_INLINE uint32_t pad_candidates(float cand[3][SPH_NBR_CANDIDATES], float *cw, int32_t *cj, uint32_t n,
                                       const int DIM)
{
    for (; n % SPH_WF_LANES; ++n) {
        cand[0][n] = SPH_FAR;
        for (int d = 1; d < DIM; ++d) cand[d][n] = 0.0f;
        if (cw) cw[n] = 0.0f;
        cj[n] = 0;
    }
    return n;
}

/* The candidates of cell c cell by cell in the scalar loop's order (z, y,
 * x), each cell's first g->cell_cap items (checking the cell, as a bucket
 * over the cap may hold others), a bucket within it whole (once); for the
 * gathers that meet a bucket over the cap. UINT32_MAX if more than
 * SPH_NBR_CANDIDATES, else the count (unpadded). */
static uint32_t gather_by_cell(const sph_grid *g, float *const soa[3], const float *weight, int dim,
                               const sph_i32 c[3], float cand[3][SPH_NBR_CANDIDATES], float *cw, int32_t *cj,
                               gather_cap *cap)
{
    uint32_t n = 0, whole[27], nwhole = 0;
    const int zr = dim == 3 ? 1 : 0;
    for (int oz = -zr; oz <= zr; ++oz)
        for (int oy = -1; oy <= 1; ++oy)
            for (int ox = -1; ox <= 1; ++ox) {
                const sph_i32 nx = sph_grid_wrap_cell(g, 0, c[0] + ox),
                              ny = sph_grid_wrap_cell(g, 1, c[1] + oy),
                              nz = sph_grid_wrap_cell(g, 2, c[2] + oz);
                const uint32_t b = sph_cell_hash_sh(nx, ny, nz, g->table_mask, g->hash_shift);
                const uint32_t s0 = g->cell_start[b], e = g->cell_start[b + 1];
                if (e - s0 <= g->cell_cap) { /* no cell in it over the cap: whole, as the fast path */
                    int dup = 0;
                    for (uint32_t k = 0; k < nwhole; ++k) dup |= whole[k] == b;
                    if (dup) continue;
                    whole[nwhole++] = b;
                    if (e - s0 > SPH_NBR_CANDIDATES - SPH_WF_LANES - n) return UINT32_MAX;
                    for (uint32_t j = s0; j < e; ++j, ++n) {
                        for (int a = 0; a < dim; ++a) cand[a][n] = soa[a][j];
                        if (weight) cw[n] = weight[j];
                        cj[n] = (int32_t)j;
                    }
                    continue;
                }
                uint32_t left = g->cell_cap, last = 0;
                for (uint32_t j = s0; j < e; ++j) {
                    const sph_i32 *cc = g->cell + 3 * (size_t)j;
                    if (cc[0] != nx || cc[1] != ny || cc[2] != nz) continue;
                    if (left-- == 0) { /* a cell over the cap: the rest of it is left out */
                        cap->capped = 1;
                        if (ox == 0 && oy == 0 && oz == 0) cap->own_last = last;
                        break;
                    }
                    if (n >= SPH_NBR_CANDIDATES - SPH_WF_LANES) return UINT32_MAX;
                    for (int a = 0; a < dim; ++a) cand[a][n] = soa[a][j];
                    if (weight) cw[n] = weight[j];
                    cj[n++] = (int32_t)j;
                    last = j;
                }
            }
    return n;
}

/* Copies the items of g's cells around p into contiguous candidate arrays,
 * padded to the lane count; returns the padded count, or UINT32_MAX if more
 * than SPH_NBR_CANDIDATES. Inside a hash tile a row of cells is one range;
 * elsewhere every distinct bucket is copied once; a bucket over the cap
 * sends the whole gather to gather_by_cell. */
SPH_NBR_INLINE uint32_t gather_candidates(const sph_grid *g, float *const soa[3], const float *weight,
                                          const int DIM, const sph_i32 cell[3],
                                          float cand[3][SPH_NBR_CANDIDATES], float *cw, int32_t *cj,
                                          gather_cap *cap)
{
    uint32_t n = 0, rs[9], re[9], rb[9];
    const uint32_t *const start = g->cell_start, lim = g->cell_cap;
    cap->capped = 0;
    cap->own_last = UINT32_MAX;
    const uint32_t rows = row_ranges(g, cell, rs, re, rb, DIM);
    if (rows) {
        for (uint32_t q = 0; q < rows; ++q) {
            const uint32_t b = rb[q];
            if (re[q] - rs[q] > lim && (start[b + 1] - start[b] > lim || start[b + 2] - start[b + 1] > lim ||
                                        start[b + 3] - start[b + 2] > lim))
                goto by_cell;
            if (!append_range(soa, weight, DIM, rs[q], re[q], cand, cw, cj, &n)) return UINT32_MAX;
        }
    } else {
        uint32_t buckets[27];
        const uint32_t nbk = around(g, cell, buckets);
        for (uint32_t q = 0; q < nbk; ++q)
            if (start[buckets[q] + 1] - start[buckets[q]] > lim) goto by_cell;
        for (uint32_t q = 0; q < nbk; ++q)
            if (!append_range(soa, weight, DIM, start[buckets[q]], start[buckets[q] + 1], cand, cw, cj, &n))
                return UINT32_MAX;
    }
    return pad_candidates(cand, weight ? cw : NULL, cj, n, DIM);
by_cell:
    n = gather_by_cell(g, soa, weight, DIM, cell, cand, cw, cj, cap);
    return n == UINT32_MAX ? n : pad_candidates(cand, weight ? cw : NULL, cj, n, DIM);
}

/* Keeps, in order, the candidates (3D) within h of the box [lo, hi] that
 * holds the particles sharing them, and pads again; returns the new padded
 * count. Every neighbour of those particles is kept: its distance to the
 * box is at most its distance to any of them, and the test has a margin
 * for rounding. A cell's neighbourhood of 27 cells is 27 h^3, the points
 * within h of its particles' box about 16-21 h^3, so the per-particle scan
 * that follows has a quarter to two fifths fewer candidates to test; the
 * cull runs once for all the particles of a cell: 3D dam 64k, density
 * 9.45 -> 8.30 ms (two builds alternating step by step). Not used in 2D,
 * where fewer particles share a cell and 9 cells of h^2 against 6-8 h^2
 * leave little to cull (density 4-7 % slower with it), nor with periodic
 * axes (images). */
static uint32_t cull_to_box(float cand[3][SPH_NBR_CANDIDATES], float *cw, int32_t *cj, uint32_t count,
                            const float lo[3], const float hi[3], float h2)
{
    const sph_wf zero = wf_splat(0.0f), lim = wf_splat(h2 * (1.0f + 1e-5f));
    const sph_wf vlo[3] = {wf_splat(lo[0]), wf_splat(lo[1]), wf_splat(lo[2])};
    const sph_wf vhi[3] = {wf_splat(hi[0]), wf_splat(hi[1]), wf_splat(hi[2])};
    uint32_t n = 0;
    for (uint32_t k = 0; k < count; k += SPH_WF_LANES) {
        sph_wf x[3], d2 = zero;
        for (int a = 0; a < 3; ++a) {
            x[a] = wf_load(cand[a] + k);
            const sph_wf e = wf_select(wf_lt(x[a], vlo[a]), wf_sub(vlo[a], x[a]),
                                       wf_select(wf_lt(vhi[a], x[a]), wf_sub(x[a], vhi[a]), zero));
            d2 = wf_add(d2, wf_mul(e, e));
        }
        const sph_wm keep = wf_lt(d2, lim); /* padding (SPH_FAR) gives inf */
        /* n <= k: the stores land on entries already read */
        for (int a = 0; a < 3; ++a) wf_compress(cand[a] + n, keep, x[a]);
        if (cw) wf_compress(cw + n, keep, wf_load(cw + k));
        wi_compress(cj + n, keep, cj + k);
        n += popcount(wm_bits(keep));
    }
    return pad_candidates(cand, cw, cj, n, 3);
}

/* sph_min_image (sph_formulas.h) on a vector of differences, op for op:
 * dx - L where dx > L/2, then dx + L where dx < -L/2. */
SPH_NBR_INLINE sph_wf wide_min_image(sph_wf dx, sph_wf period, sph_wf half, sph_wf neg_half, sph_wf zero)
{
    dx = wf_sub(dx, wf_select(wf_lt(half, dx), period, zero));
    return wf_add(dx, wf_select(wf_lt(dx, neg_half), period, zero));
}

/* Appends the candidates within sqrt(h2) of p, in candidate order, and adds
 * their density terms weight * W(r) to *acc (the weight is cw[k], or wconst
 * when cw is NULL) while r is in registers; 0 if the pool is full. PER (0 or 1)
 * and dim are constants at each call (build_one), so the loop of a
 * world without periodic axes has no minimum image in it; with them, the
 * stored differences are the nearest images (g's periods). */
SPH_NBR_INLINE int scan_candidates(float cand[3][SPH_NBR_CANDIDATES], const float *cw, sph_wf wconst,
                                   const int32_t *cj, int32_t self, uint32_t count, int dim, const float *p,
                                   float h2, const wide_kernel *kern, sph_wf *acc, list_out *o, const int PER,
                                   const sph_grid *g)
{
    /* locals, not o-> and *acc: the compressed stores could alias them, which
     * kept both in memory and chained every vector through a store */
    int32_t *const nj = o->nj;
    float *const ndx = o->ndx[0], *const ndy = o->ndx[1], *const ndz = o->ndx[2];
    uint32_t at = o->at;
    const uint32_t limit = o->limit;
    /* and a local copy of the kernel constants: sph_wf may alias floats, so
     * through kern they were reloaded after every compressed store, the
     * kernel kind's test too (perf annotate) */
    const wide_kernel kl = *kern;
    sph_wf sum = *acc;
    const sph_wf px = wf_splat(p[0]), py = wf_splat(p[1]), pz = wf_splat(dim == 3 ? p[2] : 0.0f);
    const sph_wf vh2 = wf_splat(h2);
    sph_wf per_l[3], per_h[3], per_nh[3];
    for (int a = 0; a < 3; ++a) {
        per_l[a] = wf_splat(PER ? g->period[a] : 0.0f);
        per_h[a] = wf_splat(PER ? g->half_period[a] : 0.0f);
        per_nh[a] = wf_splat(PER ? -g->half_period[a] : 0.0f);
    }
    int ok = 1;
    for (uint32_t k = 0; k < count; k += SPH_WF_LANES) {
        sph_wf dx = wf_sub(px, wf_load(cand[0] + k)), dy = wf_sub(py, wf_load(cand[1] + k));
        if (PER) {
            dx = wide_min_image(dx, per_l[0], per_h[0], per_nh[0], kl.zero);
            dy = wide_min_image(dy, per_l[1], per_h[1], per_nh[1], kl.zero);
        }
        /* same order as the scalar r2: dx^2 + dy^2 (+ dz^2) */
        sph_wf r2 = wf_add(wf_mul(dx, dx), wf_mul(dy, dy)), dz = dx;
        if (dim == 3) {
            dz = wf_sub(pz, wf_load(cand[2] + k));
            if (PER) dz = wide_min_image(dz, per_l[2], per_h[2], per_nh[2], kl.zero);
            r2 = wf_add(r2, wf_mul(dz, dz));
        }
        const sph_wm in = wf_lt(r2, vh2);
        const uint32_t bits = wm_bits(in);
        if (!bits) continue;
        if (limit - at < SPH_WF_LANES) { /* the compress may write a full vector */
            ok = 0;
            break;
        }
        const sph_wf r = wf_sqrt(r2), wt = cw ? wf_load(cw + k) : wconst;
        /* rho_i += m W_ij (fluid) or psi_b W_ib (Akinci et al. 2012, eq. 4) */
        sum = wf_add(sum, wf_select(in, wf_mul(wt, wide_w(&kl, r)), kl.zero));
        /* the entry of p itself, if self >= 0, is left out (sph_list_has_self;
         * self is the constant -1 wherever the list keeps it) */
        const sph_wm keep = self >= 0 ? wm_andnot(in, wi_eq(cj + k, self)) : in;
        wi_compress(nj + at, keep, cj + k);
        wf_compress(ndx + at, keep, dx);
        wf_compress(ndy + at, keep, dy);
        if (dim == 3) wf_compress(ndz + at, keep, dz);
        at += popcount(wm_bits(keep));
    }
    o->at = at;
    *acc = sum;
    return ok;
}

/* Fills up to `to` with entries that contribute exactly 0: x_ij = (h, 0, 0),
 * so r = h (sqrt(fl(h^2)) is h). */
SPH_NBR_INLINE int pad(list_out *o, uint32_t to, int32_t j, const int DIM, float h)
{
    if (to > o->limit) return 0;
    /* locals: the index stores may alias o->at (int32_t and uint32_t) */
    int32_t *const nj = o->nj;
    float *const nx = o->ndx[0], *const ny = o->ndx[1], *const nz = o->ndx[2];
    for (uint32_t at = o->at; at < to; ++at) {
        nj[at] = j;
        nx[at] = h;
        ny[at] = 0.0f;
        if (DIM == 3) nz[at] = 0.0f;
    }
    o->at = to > o->at ? to : o->at;
    return 1;
}

static uint32_t round_up(uint32_t v) { return (v + SPH_WF_LANES - 1u) / SPH_WF_LANES * SPH_WF_LANES; }

static void cursor_begin(const sph_simd_state *s, uint32_t chunk, sph_nbr_cursor *c)
{
    c->out.nj = s->nj;
    for (int d = 0; d < 3; ++d) c->out.ndx[d] = s->ndx[d];
    c->out.at = chunk * SPH_SIMD_CHUNK * s->slots;
    c->out.limit = c->out.at + SPH_SIMD_CHUNK * s->slots;
    c->have_cell = 0;
}

/* cull_to_box for the candidates of the run of particles from i on that
 * share i's cell (the ones that will use them). Out of line: it runs once a
 * cell, and inlined into the per-particle build (when that still tested for
 * 3D at run time) it made the 2D build 5-8 % slower. */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static void
cull_cell(const sph_world *w, const sph_simd_state *s, sph_nbr_cursor *c, uint32_t i)
{
    const sph_i32 *cell = c->cell;
    float lo[3], hi[3];
    for (int a = 0; a < 3; ++a) lo[a] = hi[a] = s->xs[a][i];
    for (uint32_t k = i + 1; k < w->n; ++k) {
        const sph_i32 *ck = w->grid.cell + 3 * (size_t)k;
        if (ck[0] != cell[0] || ck[1] != cell[1] || ck[2] != cell[2]) break;
        for (int a = 0; a < 3; ++a) {
            const float v = s->xs[a][k];
            lo[a] = v < lo[a] ? v : lo[a];
            hi[a] = v > hi[a] ? v : hi[a];
        }
    }
    const float h2 = w->h * w->h;
    c->nfc = cull_to_box(c->fc, NULL, c->fj, c->nfc, lo, hi, h2);
    if (c->nbc) c->nbc = cull_to_box(c->bc, c->bw, c->bj, c->nbc, lo, hi, h2);
}

/* Gathers the candidates around particle i's cell into the cursor, unless
 * the cursor holds them already (the previous particle shared the cell). */
SPH_NBR_INLINE void cursor_candidates(const sph_world *w, sph_simd_state *s, sph_nbr_cursor *c, uint32_t i,
                                      const int DIM, const int PER)
{
    const sph_i32 *cell =
        w->grid.cell + 3 * (size_t)i; /* the sort's cell of x_i; both grids use cells of h */
    if (c->have_cell && cell[0] == c->cell[0] && cell[1] == c->cell[1] && cell[2] == c->cell[2]) return;
    memcpy(c->cell, cell, sizeof c->cell);
    c->have_cell = 1;
    gather_cap bcap; /* the walls' grid has no cap */
    c->nfc = gather_candidates(&w->grid, s->xs, NULL, DIM, cell, c->fc, NULL, c->fj, &c->cap);
    c->nbc =
        w->nb ? gather_candidates(&w->bgrid, s->bxs, s->bpsi, DIM, cell, c->bc, c->bw, c->bj, &bcap) : 0u;
    c->direct = c->nfc == UINT32_MAX || c->nbc == UINT32_MAX;
    if (DIM == 3 && !PER && !c->direct) cull_cell(w, s, c, i);
}

/* Particle i's list and density sum; 0 (nf[i] = SPH_NBR_OVERFLOW) when it
 * does not fit. DIM and PER (periodic axes) are constants at each call
 * (build_chunk), so the scans are inlined with them: through a call per
 * scan the list build kept its state on the stack. */
SPH_NBR_INLINE int build_one(const sph_world *w, sph_simd_state *s, sph_nbr_cursor *c,
                             const wide_kernel *kern, uint32_t i, float *out_rho, const int DIM,
                             const int PER)
{
    const float *p = w->x + (size_t)DIM * i;
    const float h2 = w->h * w->h;
    list_out *const o = &c->out; /* set up once a chunk (a struct filled per particle cost, perf) */
    const uint32_t at = o->at;
    cursor_candidates(w, s, c, i, DIM, PER);
    if (c->direct) goto overflow; /* a crowded neighbourhood: the scalar pass */
    sph_wf acc = kern->zero;
    const sph_grid *g = &w->grid; /* both grids have the same periods */
    const int32_t self = sph_list_has_self(DIM) ? -1 : (int32_t)i;
    if (!scan_candidates(c->fc, NULL, wf_splat(w->mass), c->fj, self, c->nfc, DIM, p, h2, kern, &acc, o, PER,
                         g))
        goto overflow;
    /* the cap left i out of its own cell: where the list keeps i (2D),
     * list it anyway, so every pass over the list sees rho_i's own term
     * (without it the PBF solve's rho_i of a particle in a pile at a wall
     * read 0 and the viscosity divided by it: dam2d 64k at 40-spacing
     * moves) */
    if (sph_list_has_self(DIM) && i > c->cap.own_last) {
        if (o->at >= o->limit) goto overflow;
        o->nj[o->at] = (int32_t)i;
        for (int d = 0; d < DIM; ++d) o->ndx[d][o->at] = 0.0f;
        ++o->at;
    }
    const uint32_t nf = o->at - at, fpad = round_up(nf);
    if (!pad(o, at + fpad, (int32_t)i, DIM, w->h)) goto overflow;
    if (c->nbc &&
        !scan_candidates(c->bc, c->bw, kern->zero, c->bj, -1, c->nbc, DIM, p, h2, kern, &acc, o, PER, g))
        goto overflow;
    const uint32_t nbd = o->at - at - fpad;
    if (!pad(o, at + fpad + round_up(nbd), 0, DIM, w->h)) goto overflow;
    s->off[i] = at;
    s->nf[i] = nf;
    s->fpad[i] = fpad;
    s->nbd[i] = nbd;
    *out_rho = wf_hsum(acc);
    /* the cap left i out of its own cell: its own term still counts (as sph_density_one) */
    if (i > c->cap.own_last) *out_rho += w->mass * sph_kernel_w(&w->kern, 0.0f);
    return 1;
overflow:
    o->at = at; /* the entries written so far are dropped */
    s->nf[i] = SPH_NBR_OVERFLOW;
    return 0;
}

SPH_NBR_INLINE void build_chunk(const sph_world *w, sph_simd_state *s, const wide_kernel *kern,
                                uint32_t chunk, float *rho, sph_nbr_capped *out, const int DIM, const int PER)
{
    sph_nbr_cursor cur;
    uint32_t i0, i1;
    chunk_range(w, chunk, &i0, &i1);
    cursor_begin(s, chunk, &cur);
    out->listed = 0;
    for (uint32_t i = i0; i < i1; ++i)
        if (build_one(w, s, &cur, kern, i, rho + i, DIM, PER)) {
            w->near_wall[i] = s->nbd[i] != 0;
            if (cur.cap.capped) ++out->listed;
        }
}

void sph_neighbors_build_chunk(const sph_world *w, sph_simd_state *s, const wide_kernel *kern, uint32_t chunk,
                               float *rho, sph_nbr_capped *out)
{
    const int per = w->grid.periodic;
    if (w->dim == 3 && per)
        build_chunk(w, s, kern, chunk, rho, out, 3, 1);
    else if (w->dim == 3)
        build_chunk(w, s, kern, chunk, rho, out, 3, 0);
    else if (per)
        build_chunk(w, s, kern, chunk, rho, out, 2, 1);
    else
        build_chunk(w, s, kern, chunk, rho, out, 2, 0);
}
