/* SPDX-License-Identifier: MIT */
/* The frame solver's coarse density projection: one Poisson solve on a
 * background grid per substep that removes the long-wavelength part of the
 * compression before PBF's Jacobi iterations (sph_pbf.c) remove the rest.
 *
 * Why: a Jacobi iteration of the density constraint reaches about one
 * support radius, so a column of N layers needs about N iterations a frame
 * to carry its weight (the 181-layer column of dam2d 16k: about 30 with
 * Chebyshev, docs/notes.md). A Poisson solve on a grid reaches the whole
 * column at once; the particles' own iterations are then left with the
 * short-wavelength error Jacobi removes fast (a two-level method: the grid
 * is the coarse level, the particle iterations the smoother).
 *
 * The projection (the position-level pressure projection of Kugelstadt,
 * Longva, Thuerey & Bender 2021, "Implicit density projection for volume
 * conserving liquids", IEEE TVCG 27(4), eq. 7-9, here on SPH's own density
 * error): a displacement field dx = grad phi whose divergence removes the
 * cell's mean compression C = rho / rho0 - 1 (div dx = C, since
 * d rho / rho = -div dx to first order):
 *     lap phi = C  in fluid cells,
 *     phi = 0      at faces to empty cells (the free surface),
 *     d phi / dn = 0 at faces to cells that hold wall or body samples.
 * Discretised with the 5-point (7 in 3D) Laplacian on cells of 2 or 3 spacings,
 * solved by conjugate gradients preconditioned with MIC(0) (Saad 2003,
 * Alg. 9.1; Bridson 2008, sec. 4.3) from the last substep's phi, to a
 * loose tolerance (the Jacobi iterations after it remove what is left),
 * and interpolated to the particles from the faces (the MAC layout of
 * Harlow & Welch 1965). Our choices, measured (docs/notes.md): C_i reaches
 * the cells with cloud-in-cell weights and a cell is fluid by its weight
 * (both smooth in the particles' positions: binned to the nearest cell the
 * resting tank jittered at 9-11 cm/s); only the compression counts at the
 * free surface (cells next to an empty one), both signs inside (clamped
 * everywhere, the dam swelled 6-10 %); the def's pbf_coarse (default 0.7)
 * of the move is applied (the whole of it rang in the resting tank). The
 * move is applied as the solve's are (sph_pbf_apply_dp: capped, v += dx /
 * dt, walked against the walls in the apply pass). Periodic worlds skip
 * it. The grid also gives the wall walk a clearance map (sph_pbf_wall_clear). */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

/* Cell size in spacings: 2 (4 particles a cell in 2D, 8 in 3D), or 3 (9,
 * 27) where the fluid is more than COARSE_DEEP spacings deep along gravity
 * (lay_grid; back to 2 under COARSE_SHALLOW: a band, so a depth near the edge does
 * not flip the grid, and its warm start, substep by substep). On 2-spacing
 * cells the 64k dam's solve took 20-25 CG iterations a substep at Courant
 * 16 (10-19 ms of CPU on one thread, more than the rest of the substep),
 * on 3-spacing ones 9 (6 ms), with errors as small (mean compression
 * 0.37 % against 0.51 %; the 16k dam 0.42 % against 0.54 %, the 4k and 3D
 * dams alike); but a resting tank 10 spacings deep, 3 cells of 3, jittered
 * at 10.8 cm/s against 4.2 (docs/notes.md). The Jacobi iterations after
 * the solve reach about 3 h = 6 spacings, the shortest wave 3-spacing
 * cells hold. */
#define COARSE_CELL_FINE 2.0f
#define COARSE_CELL_DEEP 3.0f
#define COARSE_DEEP 66.0f
#define COARSE_SHALLOW 54.0f
/* Dense cells per particle of capacity (the grid covers the fluid's
 * bounding box; a wider spread takes cells twice as large). */
#define COARSE_CELLS_PER_PARTICLE 4u
#define COARSE_MIN_CELLS 4096u
/* CG: stop when the residual's largest entry is this share of the source's
 * (in compression units), or after this many iterations. */
#define COARSE_TOLERANCE 0.3f
#define COARSE_MAX_ITERATIONS 200u
/* A substep's free fall g dt^2, in spacings, from which the projection
 * applies its whole def.pbf_coarse, and up to which it is off (linear
 * between). */
#define COARSE_FULL_FALL 0.008f
#define COARSE_FADE_FALL 0.002f
/* Most compression one cell's source takes (the dam's cells stay under a
 * few %, its impacts 20-30 %). */
#define COARSE_MAX_SOURCE 0.5f
/* A weak tie of every cell to phi = 0 (a share of one face): keeps the
 * Neumann problem of a fluid region with no free surface solvable. */
#define COARSE_REGULARIZE 1e-3f

/* Cloud-in-cell weight a cell needs to count as fluid, as a share of a
 * full cell's (cell / dx)^dim particles: 1/16 (a quarter of a particle in
 * a 2-spacing 2D cell). */
#define COARSE_FLUID_SHARE 0.0625f

#define FLAG_FLUID 1u
#define FLAG_SAMPLE 2u

sph_status sph_pbf_coarse_alloc(sph_world *w)
{
    const sph_allocator *a = &w->alloc;
    sph_pbf_coarse *c = &w->coarse;
    memset(c, 0, sizeof *c);
    c->spacings = COARSE_CELL_FINE;
    if (w->def.solver != SPH_SOLVER_PBF || !(w->def.pbf_coarse > 0.0f)) return SPH_OK;
    const size_t dense = (size_t)w->cap * COARSE_CELLS_PER_PARTICLE < COARSE_MIN_CELLS
                             ? COARSE_MIN_CELLS
                             : (size_t)w->cap * COARSE_CELLS_PER_PARTICLE;
    const size_t compact = w->cap < 16u ? 16u : w->cap, d = (size_t)w->dim;
    c->dense_cap = (uint32_t)dense;
    c->compact_cap = (uint32_t)compact;
    c->phi = (float *)sph_mem_alloc(a, dense * sizeof(float));
    c->phi_prev = (float *)sph_mem_alloc(a, dense * sizeof(float));
    c->grad = (float *)sph_mem_alloc(a, dense * d * sizeof(float));
    c->flag = (uint8_t *)sph_mem_alloc(a, dense);
    c->clear = (uint8_t *)sph_mem_alloc(a, dense);
    c->index = (int32_t *)sph_mem_alloc(a, dense * sizeof(int32_t));
    c->cells = (uint32_t *)sph_mem_alloc(a, compact * sizeof(uint32_t));
    c->nbr = (int32_t *)sph_mem_alloc(a, compact * 2u * d * sizeof(int32_t));
    c->work = (float *)sph_mem_alloc(a, compact * 7u * sizeof(float));
    if (!c->phi || !c->phi_prev || !c->grad || !c->flag || !c->clear || !c->index || !c->cells || !c->nbr ||
        !c->work)
        return SPH_ERR_OUT_OF_MEMORY;
    return SPH_OK;
}

void sph_pbf_coarse_free(sph_world *w)
{
    const sph_allocator *a = &w->alloc;
    sph_pbf_coarse *c = &w->coarse;
    void *arrays[] = {c->phi, c->phi_prev, c->grad, c->flag, c->clear, c->index, c->cells, c->nbr, c->work};
    for (size_t i = 0; i < sizeof arrays / sizeof arrays[0]; ++i) sph_mem_free(a, arrays[i]);
    memset(c, 0, sizeof *c);
}

/* The dense cell of a point, or -1 outside the grid. */
static inline int32_t cell_of(const sph_pbf_coarse *c, const float *x, int dim)
{
    int32_t id = 0, stride = 1;
    for (int k = 0; k < dim; ++k) {
        const float u = (x[k] - c->origin[k]) * c->inv_cell;
        if (!(u >= 0.0f && u < (float)c->n[k])) return -1; /* also NaN */
        const int32_t q = (int32_t)u;                      /* floor: u >= 0 (floorf is a call at -O2) */
        id += q * stride;
        stride *= c->n[k];
    }
    return id;
}

/* Lays the grid over the fluid's bounding box with two cells of padding, on
 * cells aligned to whole multiples of the cell size (so the last substep's
 * phi can be found by world cell); returns 0 when no cell size up to 64
 * times the first fits. */
static int lay_grid(sph_world *w)
{
    sph_pbf_coarse *c = &w->coarse;
    const int d = w->dim == 3 ? 3 : 2;
    const float *g = w->def.gravity;
    int down = 0; /* gravity's largest axis */
    for (int k = 1; k < d; ++k)
        if (fabsf(g[k]) > fabsf(g[down])) down = k;
    float lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    for (int k = 0; k < d; ++k) {
        lo[k] = w->x[k];
        hi[k] = w->x[k];
    }
    double along = 0.0; /* the particles' summed coordinate along it */
    for (uint32_t i = 0; i < w->n; ++i) {
        for (int k = 0; k < d; ++k) {
            const float v = w->x[(size_t)d * i + k];
            lo[k] = v < lo[k] ? v : lo[k];
            hi[k] = v > hi[k] ? v : hi[k];
        }
        along += (double)w->x[(size_t)d * i + (size_t)down];
    }
    /* the fluid's depth in spacings as twice its mean height over its
     * lowest particle (a layer of depth D: D; a few drops of spray move it
     * little, where they set the bounding box: the 1000-particle dam of
     * tests/test_render.c, 11 spacings deep at rest, took 3-spacing cells
     * from a splash's height and had not settled at 4 s) */
    if (g[down] != 0.0f && w->n > 0) {
        const double mean = along / (double)w->n, floor_at = g[down] < 0.0f ? lo[down] : hi[down];
        const float depth = (float)(2.0 * fabs(mean - floor_at)) / w->dx;
        if (c->spacings == COARSE_CELL_FINE && depth > COARSE_DEEP) c->spacings = COARSE_CELL_DEEP;
        if (c->spacings == COARSE_CELL_DEEP && depth < COARSE_SHALLOW) c->spacings = COARSE_CELL_FINE;
    }
    float cell = c->spacings * w->dx;
    for (int k = 0; k < d; ++k) /* cell numbers must fit an int32 (and be finite) */
        if (!(fabsf(lo[k]) / cell < 1e9f && fabsf(hi[k]) / cell < 1e9f)) return 0;
    for (int tries = 0; tries < 7; ++tries, cell *= 2.0f) {
        double total = 1.0;
        int32_t n[3] = {1, 1, 1}, base[3] = {0, 0, 0};
        for (int k = 0; k < d; ++k) {
            base[k] = (int32_t)floorf(lo[k] / cell) - 2;
            n[k] = (int32_t)floorf(hi[k] / cell) + 3 - base[k];
            total *= (double)n[k];
        }
        if (total > (double)c->dense_cap) continue;
        c->cell = cell;
        c->inv_cell = 1.0f / cell;
        for (int k = 0; k < 3; ++k) {
            c->n[k] = n[k];
            c->base[k] = base[k];
            c->origin[k] = (float)base[k] * cell;
        }
        c->total = (uint32_t)total;
        return 1;
    }
    return 0;
}

/* The last substep's phi at the cell with coordinates q on this grid,
 * scaled to this substep's dt (phi is a displacement potential: dt^2 times
 * a pressure). */
static float warm_phi(const sph_pbf_coarse *c, const int32_t q[3], int dim, float scale)
{
    dim = dim == 3 ? 3 : 2;
    if (!c->prev_valid || c->prev_cell != c->cell) return 0.0f;
    int32_t id = 0, stride = 1;
    for (int k = 0; k < dim; ++k) {
        const int32_t p = q[k] + c->base[k] - c->prev_base[k];
        if (p < 0 || p >= c->prev_n[k]) return 0.0f;
        id += p * stride;
        stride *= c->prev_n[k];
    }
    return scale * c->phi_prev[id];
}

/* The face gradient of phi on axis k between dense cells a (below) and b
 * (above): 0 when neither holds fluid or when the face is closed (one side
 * empty and either side holding samples); phi is 0 in empty cells (the
 * free surface). */
static inline float face_grad(const sph_pbf_coarse *c, int32_t a, int32_t b)
{
    const uint8_t fa = c->flag[a], fb = c->flag[b];
    const int wa = (fa & FLAG_FLUID) != 0, wb = (fb & FLAG_FLUID) != 0;
    if (!wa && !wb) return 0.0f;
    if (!(wa && wb) && ((fa | fb) & FLAG_SAMPLE)) return 0.0f;
    return (c->phi[b] - c->phi[a]) * c->inv_cell;
}

/* Corner q (bit k: the upper cell along axis k) of the 2^d cells around a
 * point at base + t (fractions t per axis): its bilinear / trilinear
 * weight, and its cell in *id. The particles' C_i go to the cells and the
 * faces' gradients come back to the particles through it. */
static inline float corner(int q, int32_t base, const float t[3], const int32_t stride[3], int d, int32_t *id)
{
    float wgt = 1.0f;
    int32_t cell = base;
    for (int k = 0; k < d; ++k) {
        const int bit = (q >> k) & 1;
        wgt *= bit ? t[k] : 1.0f - t[k];
        cell += bit ? stride[k] : 0;
    }
    *id = cell;
    return wgt;
}

/* Bins the particles' compression and the samples, compacts the fluid cells
 * with their neighbours; returns the source's largest magnitude. */
static float assemble(sph_world *w, float scale)
{
    sph_pbf_coarse *c = &w->coarse;
    const int d = w->dim == 3 ? 3 : 2, nb = 2 * d; /* 2 or 3 (the analyzer's bound too) */
    const float inv_rho0 = 1.0f / w->rho0;
    float *csum = c->phi;  /* phi's array holds the sums until the solve */
    float *wsum = c->grad; /* and grad's the weights */
    memset(csum, 0, (size_t)c->total * sizeof(float));
    memset(wsum, 0, (size_t)c->total * sizeof(float));
    memset(c->flag, 0, (size_t)c->total);
    /* each particle's C_i to the 2^d cell centres around it with bilinear
     * (cloud-in-cell) weights: a source that changes smoothly as particles
     * move (binned to the nearest cell, a particle crossing a cell face
     * made it jump, and the resting tank jittered at 9 cm/s against 3
     * without the projection) */
    const int32_t stride[3] = {1, c->n[0], c->n[0] * c->n[1]};
    const int corners = 1 << d;
    for (uint32_t i = 0; i < w->n; ++i) {
        const float *x = w->x + (size_t)d * i;
        int32_t base = 0;
        float t[3] = {0.0f, 0.0f, 0.0f};
        int ok = 1;
        for (int k = 0; k < d; ++k) {
            const float u = (x[k] - c->origin[k]) * c->inv_cell - 0.5f;
            if (!(u >= 0.0f && u < (float)(c->n[k] - 1))) ok = 0; /* also NaN */
            const int32_t q = ok ? (int32_t)u : 0;
            base += q * stride[k];
            t[k] = u - (float)q;
        }
        if (!ok) continue;
        const float e = w->rho[i] * inv_rho0 - 1.0f;
        for (int q = 0; q < corners; ++q) {
            int32_t id;
            const float wgt = corner(q, base, t, stride, d, &id);
            csum[id] += wgt * e;
            wsum[id] += wgt;
        }
    }
    /* a cell holds fluid with weight over COARSE_FLUID_SHARE of a full
     * cell's (by the particles in it, the free surface jumped a cell as one
     * crossed, and the resting tank jittered at 11 cm/s) */
    const float per_axis = c->cell / w->dx;
    const float fluid_weight = COARSE_FLUID_SHARE * per_axis * per_axis * (d == 3 ? per_axis : 1.0f);
    for (uint32_t cell = 0; cell < c->total; ++cell)
        if (wsum[cell] > fluid_weight) c->flag[cell] = FLAG_FLUID;
    for (uint32_t j = 0; j < w->nb; ++j) {
        const int32_t cell = cell_of(c, w->bx + (size_t)d * j, d);
        if (cell >= 0) c->flag[cell] |= FLAG_SAMPLE;
    }
    float *diag = c->work, *b = diag + c->compact_cap, *phi = b + 4u * (size_t)c->compact_cap;
    uint32_t nf = 0;
    int32_t q[3] = {0, 0, 0};
    const int32_t nz = d == 3 ? c->n[2] : 1;
    uint32_t cell = 0;
    for (q[2] = 0; q[2] < nz; ++q[2])
        for (q[1] = 0; q[1] < c->n[1]; ++q[1])
            for (q[0] = 0; q[0] < c->n[0]; ++q[0], ++cell) {
                if (!(c->flag[cell] & FLAG_FLUID)) {
                    c->index[cell] = -1;
                    continue;
                }
                if (nf == c->compact_cap) { /* spray lights more cells than particles: skip */
                    c->nfluid = 0;
                    c->skipped = 1;
                    return 0.0f;
                }
                b[nf] = csum[cell] / wsum[cell]; /* the mean compression, for now */
                phi[nf] = warm_phi(c, q, d, scale);
                c->index[cell] = (int32_t)nf;
                c->cells[nf++] = cell;
            }
    c->nfluid = nf;
    /* the padding keeps every fluid cell off the grid's edge */
    const float c2 = c->cell * c->cell;
    float bmax = 0.0f;
    for (uint32_t f = 0; f < nf; ++f) {
        const int32_t here = (int32_t)c->cells[f];
        int32_t *nn = c->nbr + (size_t)nb * f;
        float open = COARSE_REGULARIZE;
        int surface = 0;
        for (int k = 0; k < d; ++k)
            for (int s = 0; s < 2; ++s) {
                const int32_t other = here + (s ? stride[k] : -stride[k]);
                const uint8_t fo = c->flag[other];
                int32_t id = -1; /* the free surface */
                if (fo & FLAG_FLUID)
                    id = c->index[other];
                else if ((fo | c->flag[here]) & FLAG_SAMPLE)
                    id = -2; /* closed: a wall or a body */
                nn[2 * k + s] = id;
                open += id != -2 ? 1.0f : 0.0f;
                surface |= id == -1;
            }
        diag[f] = open;
        /* at the free surface the kernel's missing neighbours read as
         * expansion, so there only compression counts (the constraint's
         * clamp, per cell: clamped per particle first, noise would read as
         * compression and the fluid swell) */
        float e = b[f];
        if (surface && w->def.clamp_negative_pressure && e < 0.0f) e = 0.0f;
        /* the linear response holds for small compressions; a pile (a
         * burst spawned at one point, a thousand particles a cell) asked
         * for moves that threw particles through a wall */
        e = e < COARSE_MAX_SOURCE ? e : COARSE_MAX_SOURCE;
        b[f] = -c2 * e;
        bmax = fabsf(b[f]) > bmax ? fabsf(b[f]) : bmax;
    }
    return bmax;
}

/* The modified incomplete Cholesky preconditioner MIC(0) of the matrix
 * (Bridson 2008, "Fluid Simulation for Computer Graphics", sec. 4.3.2,
 * tau = 0.97, sigma = 0.25): its inverse diagonal factor in prec. The
 * compact cells are in dense-index order, so a cell's lower neighbours
 * (-x, -y, -z) come before it. */
#define MIC_TAU 0.97f
#define MIC_SIGMA 0.25f
static void mic0(sph_pbf_coarse *c, int d, const float *diag, float *prec)
{
    const int nb = 2 * d;
    for (uint32_t f = 0; f < c->nfluid; ++f) {
        const int32_t *nn = c->nbr + (size_t)nb * f;
        float e = diag[f];
        for (int k = 0; k < d; ++k) {
            const int32_t m = nn[2 * k]; /* the lower neighbour along k, whose +k neighbour is f */
            if (m < 0) continue;
            const float pm = prec[m];
            e -= pm * pm; /* (A_{m,f} prec_m)^2 with A_{m,f} = -1 */
            /* MIC's fill: m's other +axis neighbours */
            float other = 0.0f;
            const int32_t *mn = c->nbr + (size_t)nb * (uint32_t)m;
            for (int o = 0; o < d; ++o)
                if (o != k && mn[2 * o + 1] >= 0) other += 1.0f;
            e -= MIC_TAU * other * pm * pm;
        }
        if (e < MIC_SIGMA * diag[f]) e = diag[f];
        prec[f] = 1.0f / sqrtf(e);
    }
}

/* z = M^-1 r with M = (L)(L^T) of MIC(0): L q = r forward, L^T z = q back. */
static void mic0_apply(const sph_pbf_coarse *c, int d, const float *prec, const float *r, float *z)
{
    const int nb = 2 * d;
    const uint32_t nf = c->nfluid;
    for (uint32_t f = 0; f < nf; ++f) {
        const int32_t *nn = c->nbr + (size_t)nb * f;
        float t = r[f];
        for (int k = 0; k < d; ++k) {
            const int32_t m = nn[2 * k];
            if (m >= 0) t += prec[m] * z[m]; /* - A_{m,f} prec_m q_m */
        }
        z[f] = t * prec[f];
    }
    for (uint32_t f = nf; f-- > 0;) {
        const int32_t *nn = c->nbr + (size_t)nb * f;
        float t = z[f];
        for (int k = 0; k < d; ++k) {
            const int32_t m = nn[2 * k + 1];
            if (m >= 0) t += prec[f] * z[m];
        }
        z[f] = t * prec[f];
    }
}

/* Preconditioned conjugate gradients (Saad 2003, Alg. 9.1, with MIC(0)) on
 * A phi = b, A_ff = open faces + regulariser, A_fn = -1 per fluid
 * neighbour; from the warm start in phi. Returns the iterations. */
static uint32_t solve(sph_pbf_coarse *c, int d, float stop)
{
    const int nb = 2 * d;
    const uint32_t nf = c->nfluid, cc = c->compact_cap;
    float *diag = c->work, *b = diag + cc, *r = b + cc, *z = r + cc, *p = z + cc, *phi = p + cc,
          *prec = phi + cc;
    float rmax = 0.0f;
    for (uint32_t f = 0; f < nf; ++f) { /* r = b - A phi */
        const int32_t *nn = c->nbr + (size_t)nb * f;
        float s = diag[f] * phi[f];
        for (int q = 0; q < nb; ++q)
            if (nn[q] >= 0) s -= phi[nn[q]];
        r[f] = b[f] - s;
        rmax = fabsf(r[f]) > rmax ? fabsf(r[f]) : rmax;
    }
    if (!(rmax > stop)) return 0;
    mic0(c, d, diag, prec);
    mic0_apply(c, d, prec, r, z);
    double rz = 0.0;
    for (uint32_t f = 0; f < nf; ++f) {
        p[f] = z[f];
        rz += (double)r[f] * z[f];
    }
    uint32_t it = 0;
    while (rmax > stop && it < COARSE_MAX_ITERATIONS) {
        ++it;
        double pap = 0.0;
        for (uint32_t f = 0; f < nf; ++f) { /* z = A p */
            const int32_t *nn = c->nbr + (size_t)nb * f;
            float s = diag[f] * p[f];
            for (int q = 0; q < nb; ++q)
                if (nn[q] >= 0) s -= p[nn[q]];
            z[f] = s;
            pap += (double)p[f] * s;
        }
        if (!(pap > 0.0)) break;
        const float alpha = (float)(rz / pap);
        rmax = 0.0f;
        for (uint32_t f = 0; f < nf; ++f) {
            phi[f] += alpha * p[f];
            r[f] -= alpha * z[f];
            rmax = fabsf(r[f]) > rmax ? fabsf(r[f]) : rmax;
        }
        if (!(rmax > stop)) break;
        mic0_apply(c, d, prec, r, z);
        double rz_new = 0.0;
        for (uint32_t f = 0; f < nf; ++f) rz_new += (double)r[f] * z[f];
        const float beta = (float)(rz_new / rz);
        rz = rz_new;
        for (uint32_t f = 0; f < nf; ++f) p[f] = z[f] + beta * p[f];
    }
    return it;
}

/* The clearance map: per cell, the Chebyshev distance in cells to the
 * nearest cell holding a boundary sample or on the grid's edge (beyond
 * which samples are not seen), capped at 255; by the two-pass chamfer
 * transform with unit weights over the 3^d neighbourhood (Rosenfeld &
 * Pfaltz 1966), exact for that metric. A sample k cells away (Chebyshev)
 * is at least (k - 1) cells away. */
static void clearance(sph_pbf_coarse *c, int d)
{
    const int32_t nx = c->n[0], ny = c->n[1], nz = d == 3 ? c->n[2] : 1;
    const int32_t sy = nx, sz = nx * ny;
    uint8_t *m = c->clear;
    uint32_t cell = 0;
    for (int32_t z = 0; z < nz; ++z)
        for (int32_t y = 0; y < ny; ++y)
            for (int32_t x = 0; x < nx; ++x, ++cell) {
                const int edge =
                    x == 0 || y == 0 || x == nx - 1 || y == ny - 1 || (d == 3 && (z == 0 || z == nz - 1));
                m[cell] = edge || (c->flag[cell] & FLAG_SAMPLE) ? 0 : 255;
            }
    /* forward: the neighbours before a cell in index order; backward: after */
    for (int pass = 0; pass < 2; ++pass) {
        const int32_t sgn = pass ? -1 : 1;
        for (int32_t zi = 0; zi < nz; ++zi)
            for (int32_t yi = 0; yi < ny; ++yi)
                for (int32_t xi = 0; xi < nx; ++xi) {
                    const int32_t z = pass ? nz - 1 - zi : zi, y = pass ? ny - 1 - yi : yi,
                                  x = pass ? nx - 1 - xi : xi;
                    if (x == 0 || y == 0 || x == nx - 1 || y == ny - 1 || (d == 3 && (z == 0 || z == nz - 1)))
                        continue;
                    const int32_t here = x + y * sy + z * sz;
                    unsigned best = m[here];
                    if (best == 0) continue;
                    /* the half of the 3^d stencil already visited in this pass's order */
                    for (int32_t oz = d == 3 ? -1 : 0; oz <= 0; ++oz)
                        for (int32_t oy = -1; oy <= 1; ++oy)
                            for (int32_t ox = -1; ox <= 1; ++ox) {
                                if (oz == 0 && (oy > 0 || (oy == 0 && ox >= 0))) continue;
                                const unsigned v = m[here + sgn * (ox + oy * sy + oz * sz)] + 1u;
                                best = v < best ? v : best;
                            }
                    m[here] = (uint8_t)best;
                }
    }
    c->clear_valid = 1;
}

int sph_pbf_wall_clear(const sph_world *w, const float *x, float len2, float reach)
{
    const sph_pbf_coarse *c = &w->coarse;
    if (!c->clear_valid || w->body_live) return 0; /* body samples move */
    const int32_t cell = cell_of(c, x, w->dim);
    if (cell < 0) return 0;
    const float room = (float)((int)c->clear[cell] - 1) * c->cell - reach;
    return room > 0.0f && len2 < room * room;
}

/* phi on the dense grid (0 off the fluid), the face gradients each
 * particle's move is interpolated from, and phi kept for the next warm
 * start. */
static void finish(sph_pbf_coarse *c, int d, float dt)
{
    d = d == 3 ? 3 : 2;
    const float *phi = c->work + 5u * (size_t)c->compact_cap;
    memset(c->phi, 0, (size_t)c->total * sizeof(float));
    for (uint32_t f = 0; f < c->nfluid; ++f) c->phi[c->cells[f]] = phi[f];
    /* a face's gradient is nonzero only next to fluid: the lower faces of
     * each fluid cell and of its upper neighbours */
    const int32_t stride[3] = {1, c->n[0], c->n[0] * c->n[1]};
    memset(c->grad, 0, (size_t)c->total * (size_t)d * sizeof(float));
    for (uint32_t f = 0; f < c->nfluid; ++f) {
        const int32_t here = (int32_t)c->cells[f];
        for (int k = 0; k < d; ++k) {
            c->grad[(size_t)d * (size_t)here + (size_t)k] = face_grad(c, here - stride[k], here);
            const int32_t up = here + stride[k];
            c->grad[(size_t)d * (size_t)up + (size_t)k] = face_grad(c, here, up);
        }
    }
    memcpy(c->phi_prev, c->phi, (size_t)c->total * sizeof(float));
    for (int k = 0; k < 3; ++k) {
        c->prev_base[k] = c->base[k];
        c->prev_n[k] = c->n[k];
    }
    c->prev_cell = c->cell;
    c->prev_dt = dt;
    c->prev_valid = 1;
}

/* A move dx = relax grad phi is the impulse of a pressure p with dx = -dt^2
 * grad p / rho0 (the symplectic Euler step of dv/dt = -grad p / rho0), so
 * p = -rho0 relax phi / dt^2, 0 at the free surface like phi; phi is read
 * at x by the cloud-in-cell weights of the cell centres. */
float sph_pbf_coarse_pressure(const sph_world *w, const float *x)
{
    const sph_pbf_coarse *c = &w->coarse;
    if (!c->phi_prev || c->to_pressure == 0.0f || !c->prev_valid) return 0.0f;
    const int d = w->dim == 3 ? 3 : 2;
    const int32_t stride[3] = {1, c->prev_n[0], c->prev_n[0] * c->prev_n[1]};
    int32_t q[3] = {0, 0, 0};
    float t[3] = {0.0f, 0.0f, 0.0f};
    for (int k = 0; k < d; ++k) {
        const float u = (x[k] / c->prev_cell - (float)c->prev_base[k]) - 0.5f;
        if (!(u >= 0.0f && u < (float)(c->prev_n[k] - 1)))
            return 0.0f; /* off the grid (no fluid there), or NaN */
        q[k] = (int32_t)u;
        t[k] = u - (float)q[k];
    }
    int32_t base = 0;
    for (int k = 0; k < d; ++k) base += q[k] * stride[k];
    float phi = 0.0f;
    for (int corner_bits = 0; corner_bits < (1 << d); ++corner_bits) {
        int32_t id;
        const float wgt = corner(corner_bits, base, t, stride, d, &id);
        phi += wgt * c->phi_prev[id];
    }
    return c->to_pressure * phi;
}

int sph_pbf_coarse_usable(const sph_world *w)
{
    return w->def.solver == SPH_SOLVER_PBF && w->coarse.phi && !w->body_live && !w->grid.periodic;
}

static int coarse_solve(sph_world *w);

/* The solve, timed: a cost per substep, not per iteration, to the frame
 * budget (sph_pbf_budget.c). */
int sph_pbf_coarse_solve(sph_world *w)
{
    const double t0 = sph_seconds_now();
    const int ran = coarse_solve(w);
    w->coarse.step_seconds += sph_seconds_now() - t0;
    return ran;
}

static int coarse_solve(sph_world *w)
{
    sph_pbf_coarse *c = &w->coarse;
    c->iterations = 0;
    c->skipped = 0;
    c->to_pressure = 0.0f; /* until this substep's phi is solved */
    c->clear_valid = 0;    /* until this substep's map is made */
    if (!c->phi || w->n == 0) return 0;
    /* Skipped with live bodies: a closed face pushes fluid off a body, and
     * booking that as the body's reaction (-rho0 phi n A / dt^2 per face,
     * the divergence theorem) did not conserve momentum: the particles'
     * moves sum to it only where phi is 0 at their own boundary, and the
     * grid's free surface lies half a cell beyond them (test_bodies' disc
     * pushed into still fluid, 96 % of its momentum gained by the fluid).
     * Skipped on periodic axes too (the grid does not wrap). The Jacobi
     * iterations then take twice def.pbf_iterations (sph_pbf_iterations). */
    if (!sph_pbf_coarse_usable(w)) {
        c->skipped = 1;
        return 0;
    }
    const float dt = w->substep_dt, ratio = c->prev_dt > 0.0f ? dt / c->prev_dt : 0.0f;
    /* It carries the weight the iterations cannot: it is faded out as a
     * substep's free fall g dt^2 drops from 0.008 to 0.002 spacings. Its
     * move is not the particles' density response to the cell's (a resting
     * lattice reads a little off rho0 by the walls and the surface), so
     * each substep it moves them a little against the iterations whatever
     * dt is, and v = dx / dt grows as dt shrinks: the resting tank of
     * test_pbf (2 cm spacing) jittered at 3 cm/s at 1/240 s (0.0085
     * spacings of fall), 10 at 1/500, 27 at 1/2000, 0.2 without it; there
     * the iterations carry the weight alone (a substep's compression falls
     * as dt^2). The 16k dam's substeps fall 0.007 spacings at their
     * shortest (2 ms, a 10 m/s splash), its resting ones 0.07-0.5. */
    const float *gv = w->def.gravity;
    const float fall = sqrtf(gv[0] * gv[0] + gv[1] * gv[1] + gv[2] * gv[2]) * dt * dt / w->dx;
    c->relax = w->def.pbf_coarse * (fall - COARSE_FADE_FALL) / (COARSE_FULL_FALL - COARSE_FADE_FALL);
    if (c->relax > w->def.pbf_coarse) c->relax = w->def.pbf_coarse;
    if (!(c->relax > 0.0f)) {
        c->prev_valid = 0;
        return 0;
    }
    if (!lay_grid(w)) { /* spread too far for the grid's cells */
        c->skipped = 1;
        return 0;
    }
    const float bmax = assemble(w, ratio * ratio);
    if (!(bmax > 0.0f)) {
        c->prev_valid = 0;
        return 0;
    }
    c->iterations = solve(c, w->dim, COARSE_TOLERANCE * bmax);
    finish(c, w->dim, dt);
    c->to_pressure = -w->rho0 * c->relax / (dt * dt);
    clearance(c, w->dim);
    return 1;
}

void sph_pbf_coarse_displace(sph_world *w, uint32_t i0, uint32_t i1, int add)
{
    const sph_pbf_coarse *c = &w->coarse;
    const int d = w->dim == 3 ? 3 : 2;
    const float relax = c->relax;
    const int32_t stride[3] = {1, c->n[0], c->n[0] * c->n[1]};
    const int corners = 1 << d;
    for (uint32_t i = i0; i < i1; ++i) {
        const float *x = w->x + (size_t)d * i;
        float *dp = w->a + (size_t)d * i;
        for (int k = 0; k < d; ++k) {
            /* the faces of axis k sit at whole cells along k, at cell
             * centres along the others */
            int32_t i0c = 0;
            float t[3];
            for (int m = 0; m < d; ++m) {
                float u = (x[m] - c->origin[m]) * c->inv_cell - (m == k ? 0.0f : 0.5f);
                u = u > 0.0f ? u : 0.0f; /* also NaN (a poisoned particle, rolled back later) */
                u = u < (float)(c->n[m] - 2) ? u : (float)(c->n[m] - 2);
                const int32_t fl = (int32_t)u; /* floor: u >= 0 */
                i0c += fl * stride[m];
                t[m] = u - (float)fl;
            }
            float sum = 0.0f;
            for (int q = 0; q < corners; ++q) {
                int32_t id;
                const float wgt = corner(q, i0c, t, stride, d, &id);
                sum += wgt * c->grad[(size_t)d * (size_t)id + (size_t)k];
            }
            dp[k] = add ? dp[k] + relax * sum : relax * sum;
        }
    }
}
