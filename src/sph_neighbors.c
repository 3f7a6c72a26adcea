/* Compact neighbour lists for the SIMD path: once per substep (in the density
 * pass) each particle's fluid and boundary neighbours within the support
 * radius are found and written with their offsets and distances, so the
 * pressure and viscosity passes run full lanes over contiguous entries
 * instead of re-searching 9 (2D) or 27 (3D) cells at a fraction of the lane
 * width each. Measured on the 2D dam break (README, docs/bench.md): the list
 * beat evaluating every pass over per-cell-range batches, whose cells hold
 * about 4 particles in 2D, a quarter of a 16-lane vector.
 *
 * Candidates are tested a vector at a time over each cell's contiguous range
 * of the cell-sorted arrays. Every distinct hash bucket of the neighbouring
 * cells is visited once and only r < h is tested: a point within h of x_i
 * lies in one of the neighbouring cells (cells are h wide), and items of far
 * cells that share a bucket are farther than h, so no cell-coordinate check
 * is needed and no item is seen twice. */
#include "sph_simd.h"
#include "sph_simd_wide.h"

static const float lane_iota[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};

uint32_t sph_neighbors_lanes(void) { return SPH_WF_LANES; }

static inline int lowest_bit(uint32_t b)
{
#if defined(__GNUC__)
    return __builtin_ctz(b);
#else
    int k = 0;
    while (!(b & 1u)) {
        b >>= 1;
        ++k;
    }
    return k;
#endif
}

/* Distinct non-empty buckets of the cells around p (3^dim of them at most). */
static uint32_t around(const sph_grid *g, const float *p, uint32_t out[27])
{
    sph_i32 c[3];
    sph_grid_cell_of(g, p, c);
    const int zr = g->dim == 3 ? 1 : 0;
    uint32_t n = 0;
    for (int oz = -zr; oz <= zr; ++oz)
        for (int oy = -1; oy <= 1; ++oy)
            for (int ox = -1; ox <= 1; ++ox) {
                const uint32_t b = sph_cell_hash(c[0] + ox, c[1] + oy, c[2] + oz, g->table_mask);
                if (g->cell_start[b] == g->cell_start[b + 1]) continue;
                int dup = 0;
                for (uint32_t k = 0; k < n; ++k) dup |= out[k] == b;
                if (!dup) out[n++] = b;
            }
    return n;
}

typedef struct list_out {
    int32_t *nj;
    float *ndx[3], *nr;
    uint32_t at, limit;
} list_out;

/* Appends the items of g's buckets within sqrt(h2) of p; 0 if the list is full. */
static int scan(const sph_grid *g, float *const soa[3], int dim, const float *p, float h2, list_out *o)
{
    uint32_t buckets[27];
    const uint32_t nbk = around(g, p, buckets);
    const sph_wf px = wf_splat(p[0]), py = wf_splat(p[1]), pz = wf_splat(dim == 3 ? p[2] : 0.0f);
    const sph_wf vh2 = wf_splat(h2), iota = wf_load(lane_iota);
    float tdx[3][SPH_WF_LANES], tr[SPH_WF_LANES];
    for (uint32_t q = 0; q < nbk; ++q) {
        const uint32_t e = g->cell_start[buckets[q] + 1];
        for (uint32_t k = g->cell_start[buckets[q]]; k < e; k += SPH_WF_LANES) {
            const sph_wf dx = wf_sub(px, wf_load(soa[0] + k)), dy = wf_sub(py, wf_load(soa[1] + k));
            /* same order as the scalar r2: dx^2 + dy^2 (+ dz^2) */
            sph_wf r2 = wf_add(wf_mul(dx, dx), wf_mul(dy, dy)), dz = wf_splat(0.0f);
            if (dim == 3) {
                dz = wf_sub(pz, wf_load(soa[2] + k));
                r2 = wf_add(r2, wf_mul(dz, dz));
            }
            const sph_wm in = wm_and(wf_lt(iota, wf_splat((float)(e - k))), wf_lt(r2, vh2));
            uint32_t bits = wm_bits(in);
            if (!bits) continue;
            wf_store(tdx[0], dx);
            wf_store(tdx[1], dy);
            wf_store(tdx[2], dz);
            wf_store(tr, wf_sqrt(r2));
            do {
                const int l = lowest_bit(bits);
                bits &= bits - 1u;
                if (o->at >= o->limit) return 0;
                o->nj[o->at] = (int32_t)(k + (uint32_t)l);
                for (int d = 0; d < dim; ++d) o->ndx[d][o->at] = tdx[d][l];
                o->nr[o->at] = tr[l];
                o->at++;
            } while (bits);
        }
    }
    return 1;
}

/* Fills [from, to) with entries that contribute exactly 0: r = h. */
static void pad(list_out *o, uint32_t to, int32_t j, int dim, float h)
{
    for (; o->at < to; o->at++) {
        o->nj[o->at] = j;
        for (int d = 0; d < dim; ++d) o->ndx[d][o->at] = 0.0f;
        o->nr[o->at] = h;
    }
}

static uint32_t round_up(uint32_t v) { return (v + SPH_WF_LANES - 1u) / SPH_WF_LANES * SPH_WF_LANES; }

int sph_neighbors_build(const sph_world *w, sph_simd_state *s, uint32_t i)
{
    const int dim = w->dim;
    const size_t base = (size_t)i * s->slots;
    const float *p = w->x + (size_t)dim * i;
    const float h2 = w->h * w->h;
    list_out o;
    o.nj = s->nj + base;
    o.nr = s->nr + base;
    for (int d = 0; d < 3; ++d) o.ndx[d] = s->ndx[d] ? s->ndx[d] + base : NULL;
    o.at = 0;
    o.limit = s->slots;
    if (!scan(&w->grid, s->xs, dim, p, h2, &o)) goto overflow;
    const uint32_t nf = o.at, fpad = round_up(nf);
    pad(&o, fpad, (int32_t)i, dim, w->h);
    if (w->nb > 0 && !scan(&w->bgrid, s->bxs, dim, p, h2, &o)) goto overflow;
    const uint32_t nbd = o.at - fpad;
    if (fpad + round_up(nbd) > s->slots) goto overflow;
    pad(&o, fpad + round_up(nbd), 0, dim, w->h);
    s->nf[i] = nf;
    s->fpad[i] = fpad;
    s->nbd[i] = nbd;
    return 1;
overflow:
    s->nf[i] = SPH_NBR_OVERFLOW;
    return 0;
}
