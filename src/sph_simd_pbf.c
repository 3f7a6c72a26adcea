/* SPDX-License-Identifier: MIT */
/* The SIMD backend's PBF solve (SPH_SOLVER_PBF, Macklin & Mueller 2013):
 * sph_pass_pbf_solve of sph_pbf.c, term for term, over the compact
 * neighbour lists this substep's density pass built (sph_neighbors.c), on
 * the backend's threads. sph_pbf.c's header comment has the math.
 *
 * Pairs: the list holds the pairs within h at the predicted positions, the
 * set the scalar solve finds on w->pbf_x0. The solve moves the particles,
 * so every distance comes from the current positions: x_j gathered from
 * the axis arrays (kept up to date after each Jacobi step), boundary
 * samples from s->bxs (they do not move during the solve); the list's
 * stored differences (s->ndx, list build time) are never read here, and
 * padding lanes are set to the list's own padding, x_ij = (h, 0, 0), which
 * every kernel maps to 0. In 3D the list leaves i itself out
 * (sph_list_has_self), so its m W(0) is added to rho_i separately; its
 * gradient terms are 0 (x_ii = 0).
 *
 * Per Jacobi iteration, three tasks over the fixed chunks: lambda (rho_i,
 * dlambda_i, the accumulated multiplier, per-chunk error figures, combined
 * in chunk order), the correction dp_i into w->a, and the apply x += dp,
 * v += dp / dt with the axis copies. The positions do not change between
 * an iteration's lambda and correction, so the lambda task keeps each
 * entry's weighted gradient and s_corr (s->pg, s->psc) and the correction
 * reads them back instead of gathering x_j and evaluating the kernels again
 * (dam2d 16k, 4 substeps and 4 iterations a frame, 1 thread, CPU time:
 * 72-82 -> 58-63 ms a frame). The warm start's correction, before any
 * lambda pass, still evaluates its pairs. Every particle writes only its own
 * entries, so a step is bitwise the same on any number of threads. A
 * particle whose list overflowed takes the scalar per-particle functions
 * (sph_pbf_dlambda_one, sph_pbf_correction_one).
 *
 * Bodies: the body reaction (w->dfsph_bforce, per boundary sample) would
 * be written by several threads at once, so with live bodies it is summed
 * after the parallel correction, serially in particle order (the scalar
 * pass's order, hence its bits per sample): the boundary entries of each
 * particle that has any, and the whole correction of overflowed particles,
 * whose scalar function books the reaction itself.
 *
 * The lane sums round differently from the scalar path's sequential ones,
 * so the results agree to rounding, not bitwise (tests/test_simd.c). */
#include "sph_simd.h"
#include "sph_simd_formulas.h"

#include <math.h>
#include <string.h>

#if defined(__GNUC__)
#define SPH_SIMD_INLINE static inline __attribute__((always_inline))
#else
#define SPH_SIMD_INLINE static inline
#endif

/* What the tasks of one solve read, set up once per pass. */
typedef struct pbf_ctx {
    sph_world *w;
    sph_simd_state *s;
    const float *l; /* the correction's multipliers: lambda (warm start) or dlambda */
    int scorr;      /* the correction with s_corr */
    int cached;     /* the lambda pass just filled the pair cache at these positions */
    float inv_dt, inv_dt2;
    int *coarse_ran; /* warm_coarse_task: whether the projection ran */
    int add;         /* coarse_task adds its moves to the warm start's */
} pbf_ctx;

/* The constants of the wide loops, splatted once per task. */
typedef struct pbf_wide {
    wide_kernel k;
    sph_wf iota; /* lane l holds l */
    sph_wf period[3], half[3], neg_half[3];
    sph_wf h, m, vol, inv_rho0, neg_scorr_k, scorr_inv_w;
} pbf_wide;

static pbf_wide pbf_wide_make(const sph_world *w)
{
    pbf_wide c;
    c.k = wide_kernel_make(&w->kern);
    float lanes[SPH_WF_LANES];
    for (int l = 0; l < SPH_WF_LANES; ++l) lanes[l] = (float)l;
    c.iota = wf_load(lanes);
    for (int a = 0; a < 3; ++a) {
        c.period[a] = wf_splat(w->grid.period[a]);
        c.half[a] = wf_splat(w->grid.half_period[a]);
        c.neg_half[a] = wf_splat(-w->grid.half_period[a]);
    }
    c.h = wf_splat(w->h);
    c.m = wf_splat(w->mass);
    c.vol = wf_splat(w->mass / w->rho0);
    c.inv_rho0 = wf_splat(1.0f / w->rho0);
    c.neg_scorr_k = wf_splat(-w->pbf_scorr_k);
    c.scorr_inv_w = wf_splat(w->pbf_scorr_inv_w);
    return c;
}

/* sph_min_image on a vector of differences, as sph_neighbors.c has it. */
SPH_SIMD_INLINE sph_wf pbf_min_image(sph_wf dx, sph_wf period, sph_wf half, sph_wf neg_half, sph_wf zero)
{
    dx = wf_sub(dx, wf_select(wf_lt(half, dx), period, zero));
    return wf_add(dx, wf_select(wf_lt(dx, neg_half), period, zero));
}

/* sph_kernel_w from r^2 (r = sqrt(r^2) for the kernels that need it), op
 * for op: Mueller's poly6 from r^2 itself, as the scalar formula. */
SPH_SIMD_INLINE sph_wf pbf_w(const wide_kernel *k, sph_wf r2, sph_wf r)
{
    sph_wf w;
    if (k->kind == SPH_K_MUELLER) {
        const sph_wf d = wf_sub(k->h2, r2);
        w = wf_mul(wf_mul(wf_mul(k->w_c, d), d), d);
    } else {
        w = wide_w(k, r);
    }
    return wf_select(wf_lt(r2, k->h2), w, k->zero);
}

/* x_i - x_j for the list entries nj[0 .. lanes) from the current positions:
 * x_j from the interleaved array xj (stride DIM) or its axis copies axes
 * (the same values; pairs gathered where the ISA has them), the nearest
 * image with PER; lanes not in `valid` (padding) get (h, 0, 0). Returns
 * |x_ij|^2, summed in pair_dx's order. */
SPH_SIMD_INLINE sph_wf pair_e(const pbf_wide *c, const float *xj, float *const axes[3], const int32_t *nj,
                              const sph_wf xi[3], sph_wm valid, sph_wf e[3], const int DIM, const int PER)
{
    sph_wf p[3];
#ifdef SPH_WF_HAS_PAIRS
    wf_gather2(xj, nj, DIM, &p[0], &p[1]);
    if (DIM == 3) p[2] = wf_gather(axes[2], nj);
    (void)axes;
#else
    (void)xj;
    for (int d = 0; d < DIM; ++d) p[d] = wf_gather(axes[d], nj);
#endif
    sph_wf r2 = c->k.zero;
    for (int d = 0; d < DIM; ++d) {
        sph_wf v = wf_sub(xi[d], p[d]);
        if (PER) v = pbf_min_image(v, c->period[d], c->half[d], c->neg_half[d], c->k.zero);
        v = wf_select(valid, v, d == 0 ? c->h : c->k.zero);
        e[d] = v;
        r2 = d == 0 ? wf_mul(v, v) : wf_add(r2, wf_mul(v, v));
    }
    return r2;
}

/* Lanes [0, count - q) of the vector at entry q. */
SPH_SIMD_INLINE sph_wm lanes_below(const pbf_wide *c, uint32_t count, uint32_t q)
{
    return wf_lt(c->iota, wf_splat((float)(int32_t)(count - q)));
}

/* One Jacobi step of the accumulated multiplier, as sph_pbf.c's accumulate. */
static inline void accumulate(sph_world *w, uint32_t i, float dl)
{
    float l = sph_pbf_chebyshev_weigh(w, i, w->pbf_lambda[i] + dl);
    if (w->def.clamp_negative_pressure && l > 0.0f) l = 0.0f;
    w->pbf_dl[i] = l - w->pbf_lambda[i];
    w->pbf_lambda[i] = l;
}

/* rho_i and dlambda_i of a particle with a list (sph_pbf_dlambda_one over
 * the list's entries). */
SPH_SIMD_INLINE float dlambda_list(const sph_world *w, sph_simd_state *s, const pbf_wide *c, float self_rho,
                                   uint32_t i, float *out_rho, const int DIM, const int PER)
{
    const size_t base = s->off[i];
    const int32_t *nj = s->nj + base;
    const uint32_t nf = s->nf[i], fpad = s->fpad[i], nbd = s->nbd[i];
    sph_wf xi[3], g[3] = {c->k.zero, c->k.zero, c->k.zero}, rho = c->k.zero, s2 = c->k.zero;
    for (int d = 0; d < DIM; ++d) xi[d] = wf_splat(w->x[(size_t)DIM * i + d]);
    /* rho_i += m W_ij, grad_i C_i += V grad W_ij, sum_j |grad_j C_i|^2 */
    for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
        sph_wf e[3];
        const sph_wf q2 = pair_e(c, w->x, s->xs, nj + q, xi, lanes_below(c, nf, q), e, DIM, PER);
        const sph_wf r = wf_sqrt(q2), wij = pbf_w(&c->k, q2, r);
        rho = wf_add(rho, wf_mul(c->m, wij));
        const sph_wf gw = wf_mul(c->vol, wide_grad(&c->k, r));
        for (int d = 0; d < DIM; ++d) {
            const sph_wf gd = wf_mul(gw, e[d]);
            g[d] = wf_add(g[d], gd);
            wf_store(s->pg[d] + base + q, gd); /* the correction pass's V grad W_ij */
        }
        s2 = wf_add(s2, wf_mul(wf_mul(gw, gw), q2));
        /* s_corr = -k (W_ij / W(0.2 h))^4 (paper eq. 13), pbf_scorr's ops */
        const sph_wf wq = wf_mul(wij, c->scorr_inv_w), wq2 = wf_mul(wq, wq);
        wf_store(s->psc + base + q, wf_mul(wf_mul(c->neg_scorr_k, wq2), wq2));
    }
    /* rho_i += psi_b W_ib, grad_i C_i += (psi_b / rho0) grad W_ib */
    const uint32_t bend = fpad + nbd;
    for (uint32_t q = fpad; q < bend; q += SPH_WF_LANES) {
        sph_wf e[3];
        const sph_wf q2 = pair_e(c, w->bx, s->bxs, nj + q, xi, lanes_below(c, bend, q), e, DIM, PER);
        const sph_wf r = wf_sqrt(q2), psi = wf_gather(w->bpsi, nj + q);
        rho = wf_add(rho, wf_mul(psi, pbf_w(&c->k, q2, r)));
        const sph_wf gb = wf_mul(wf_mul(psi, c->inv_rho0), wide_grad(&c->k, r));
        for (int d = 0; d < DIM; ++d) {
            const sph_wf gd = wf_mul(gb, e[d]);
            g[d] = wf_add(g[d], gd);
            wf_store(s->pg[d] + base + q, gd); /* (psi_b / rho0) grad W_ib */
        }
    }
    sph_wf lanes[5] = {rho, s2, g[0], g[1], g[2]};
    float sum[5];
    wf_hsum_n(lanes, 2 + DIM, sum);
    const float rho_i = sum[0] + self_rho;
    float gi2 = 0.0f;
    for (int d = 0; d < DIM; ++d) gi2 += sum[2 + d] * sum[2 + d];
    *out_rho = rho_i;
    return -(rho_i * (1.0f / w->rho0) - 1.0f) / (gi2 + sum[1] + w->pbf_eps);
}

SPH_SIMD_INLINE void lambda_chunk(const pbf_ctx *x, const pbf_wide *c, uint32_t chunk, const int DIM,
                                  const int PER)
{
    sph_world *w = x->w;
    sph_simd_state *s = x->s;
    /* i's own m W(0): in the list in 2D (its x_ii = 0 gives it), not in 3D */
    const float self_rho = sph_list_has_self(DIM) ? 0.0f : w->mass * sph_kernel_w(&w->kern, 0.0f);
    const float rho0 = w->rho0;
    uint32_t i0, i1;
    chunk_range(w, chunk, &i0, &i1);
    double err_sum = 0.0;
    float err_max = 0.0f;
    for (uint32_t i = i0; i < i1; ++i) {
        float rho, dl;
        if (s->nf[i] == SPH_NBR_OVERFLOW)
            dl = sph_pbf_dlambda_one(w, i, &rho);
        else
            dl = dlambda_list(w, s, c, self_rho, i, &rho, DIM, PER);
        accumulate(w, i, dl);
        w->rho[i] = rho;
        const float e = (rho - rho0) / rho0;
        if (e > 0.0f) err_sum += e;
        if (e > err_max) err_max = e;
    }
    x->s->chunks[chunk].err_sum = err_sum;
    x->s->chunks[chunk].max_err = err_max;
}

static void lambda_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const pbf_ctx *x = (const pbf_ctx *)ctx;
    const pbf_wide c = pbf_wide_make(x->w);
    const int d3 = x->w->dim == 3, per = x->w->grid.periodic;
    for (uint32_t k = c0; k < c1; ++k) {
        if (d3 && per)
            lambda_chunk(x, &c, k, 3, 1);
        else if (d3)
            lambda_chunk(x, &c, k, 3, 0);
        else if (per)
            lambda_chunk(x, &c, k, 2, 1);
        else
            lambda_chunk(x, &c, k, 2, 0);
    }
}

/* dp_i of a particle with a list into out (sph_pbf_correction_one over the
 * list's entries, without the body reaction: body_reaction books it). */
SPH_SIMD_INLINE void correction_list(const pbf_ctx *x, const pbf_wide *c, uint32_t i, float *out,
                                     const int DIM, const int PER)
{
    const sph_world *w = x->w;
    const sph_simd_state *s = x->s;
    const size_t base = s->off[i];
    const int32_t *nj = s->nj + base;
    const uint32_t nf = s->nf[i], fpad = s->fpad[i], nbd = s->nbd[i];
    const float *l = x->l;
    const float li = l[i];
    const sph_wf vli = wf_splat(li);
    sph_wf xi[3], acc[3] = {c->k.zero, c->k.zero, c->k.zero};
    for (int d = 0; d < DIM; ++d) xi[d] = wf_splat(w->x[(size_t)DIM * i + d]);
    /* dp_i += (lambda_i + lambda_j + s_corr_ij) V grad W_ij */
    for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
        sph_wf e[3];
        const sph_wf q2 = pair_e(c, w->x, s->xs, nj + q, xi, lanes_below(c, nf, q), e, DIM, PER);
        const sph_wf r = wf_sqrt(q2);
        sph_wf sc = c->k.zero;
        if (x->scorr) { /* s_corr = -k (W_ij / W(0.2 h))^4, pbf_scorr's ops */
            const sph_wf wq = wf_mul(pbf_w(&c->k, q2, r), c->scorr_inv_w), wq2 = wf_mul(wq, wq);
            sc = wf_mul(wf_mul(c->neg_scorr_k, wq2), wq2);
        }
        const sph_wf f =
            wf_mul(wf_mul(wf_add(wf_add(vli, wf_gather(l, nj + q)), sc), c->vol), wide_grad(&c->k, r));
        for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(f, e[d]));
    }
    /* dp_i += (lambda_i + lambda_b) (psi_b / rho0) grad W_ib, lambda_b = lambda_i */
    const uint32_t bend = fpad + nbd;
    if (li != 0.0f)
        for (uint32_t q = fpad; q < bend; q += SPH_WF_LANES) {
            sph_wf e[3];
            const sph_wf q2 = pair_e(c, w->bx, s->bxs, nj + q, xi, lanes_below(c, bend, q), e, DIM, PER);
            const sph_wf psi = wf_gather(w->bpsi, nj + q);
            const sph_wf f = wf_mul(wf_mul(wf_mul(wf_mul(wf_splat(SPH_PBF_BMIRROR), vli), psi), c->inv_rho0),
                                    wide_grad(&c->k, wf_sqrt(q2)));
            for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(f, e[d]));
        }
    wf_hsum_n(acc, DIM, out);
}

/* dp_i of a particle with a list from the pair cache the lambda pass of
 * this iteration filled at the same positions (s->pg, s->psc): the sums of
 * correction_list without a gather of x_j, a square root or a kernel. */
SPH_SIMD_INLINE void correction_cached(const pbf_ctx *x, const pbf_wide *c, uint32_t i, float *out,
                                       const int DIM)
{
    const sph_simd_state *s = x->s;
    const size_t base = s->off[i];
    const int32_t *nj = s->nj + base;
    const uint32_t fpad = s->fpad[i], nbd = s->nbd[i];
    const float *l = x->l;
    const float li = l[i];
    const sph_wf vli = wf_splat(li);
    sph_wf acc[3] = {c->k.zero, c->k.zero, c->k.zero}, gb[3] = {c->k.zero, c->k.zero, c->k.zero};
    /* dp_i += (lambda_i + lambda_j + s_corr_ij) V grad W_ij */
    for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
        sph_wf f = wf_add(vli, wf_gather(l, nj + q));
        if (x->scorr) f = wf_add(f, wf_load(s->psc + base + q));
        for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(f, wf_load(s->pg[d] + base + q)));
    }
    /* dp_i += (lambda_i + lambda_b) sum_b (psi_b / rho0) grad W_ib, lambda_b = lambda_i */
    const uint32_t bend = fpad + nbd;
    if (li != 0.0f && nbd) {
        for (uint32_t q = fpad; q < bend; q += SPH_WF_LANES)
            for (int d = 0; d < DIM; ++d) gb[d] = wf_add(gb[d], wf_load(s->pg[d] + base + q));
        const sph_wf coef = wf_splat(SPH_PBF_BMIRROR * li);
        for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(coef, gb[d]));
    }
    wf_hsum_n(acc, DIM, out);
}

SPH_SIMD_INLINE void correction_chunk(const pbf_ctx *x, const pbf_wide *c, uint32_t chunk, const int DIM,
                                      const int PER)
{
    sph_world *w = x->w;
    uint32_t i0, i1;
    chunk_range(w, chunk, &i0, &i1);
    for (uint32_t i = i0; i < i1; ++i) {
        float *out = w->a + (size_t)DIM * i;
        if (x->s->nf[i] != SPH_NBR_OVERFLOW && x->cached)
            correction_cached(x, c, i, out, DIM);
        else if (x->s->nf[i] != SPH_NBR_OVERFLOW)
            correction_list(x, c, i, out, DIM, PER);
        else if (!w->body_live) /* with bodies it books their reaction: body_reaction, in order */
            sph_pbf_correction_one(w, x->l, i, x->scorr, x->inv_dt2, out);
    }
}

static void correction_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const pbf_ctx *x = (const pbf_ctx *)ctx;
    const pbf_wide c = pbf_wide_make(x->w);
    const int d3 = x->w->dim == 3, per = x->w->grid.periodic;
    for (uint32_t k = c0; k < c1; ++k) {
        if (d3 && per)
            correction_chunk(x, &c, k, 3, 1);
        else if (d3)
            correction_chunk(x, &c, k, 3, 0);
        else if (per)
            correction_chunk(x, &c, k, 2, 1);
        else
            correction_chunk(x, &c, k, 2, 0);
    }
}

/* The body reaction of one correction, serially in particle order (see the
 * top): -m dp_ib / dt^2 per body sample, with the scalar pass's ops on the
 * same positions, then the overflowed particles' whole correction. */
static void body_reaction(const pbf_ctx *x)
{
    sph_world *w = x->w;
    const sph_simd_state *s = x->s;
    const int d = w->dim;
    const float inv_rho0 = 1.0f / w->rho0;
    for (uint32_t i = 0; i < w->n; ++i) {
        if (s->nf[i] == SPH_NBR_OVERFLOW) {
            sph_pbf_correction_one(w, x->l, i, x->scorr, x->inv_dt2, w->a + (size_t)d * i);
            continue;
        }
        const float li = x->l[i];
        if (li == 0.0f || !s->nbd[i]) continue;
        const float *xi = w->x + (size_t)d * i;
        const int32_t *nj = s->nj + s->off[i] + s->fpad[i];
        for (uint32_t q = 0; q < s->nbd[i]; ++q) {
            const int32_t j = nj[q];
            if (w->bbody[j] < 0) continue;
            float e[3], q2 = 0.0f;
            for (int k = 0; k < d; ++k) {
                float v = xi[k] - w->bx[(size_t)d * j + k];
                if (w->grid.periodic) v = sph_min_image(v, w->grid.period[k], w->grid.half_period[k]);
                e[k] = v;
                q2 += v * v;
            }
            const float f =
                SPH_PBF_BMIRROR * li * w->bpsi[j] * inv_rho0 * sph_kernel_grad_factor(&w->kern, sqrtf(q2));
            float *bf = w->dfsph_bforce + (size_t)d * j;
            for (int k = 0; k < d; ++k) bf[k] -= w->mass * f * e[k] * x->inv_dt2;
        }
    }
}

/* x += dp, v += dp / dt with the correction cap (sph_pbf_apply_dp, per
 * chunk: its count is the chunk's), and the axis copy of x the next lambda
 * and correction gather from. */
static void apply_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const pbf_ctx *x = (const pbf_ctx *)ctx;
    sph_world *w = x->w;
    const int d = w->dim;
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        x->s->chunks[c].limited += sph_pbf_apply_dp(w, i0, i1, x->inv_dt);
        for (uint32_t i = i0; i < i1; ++i)
            for (int k = 0; k < d; ++k) x->s->xs[k][i] = w->x[(size_t)d * i + k];
    }
}

/* The coarse projection's moves (sph_pbf_coarse.c), applied as apply_task's. */
static void coarse_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    const pbf_ctx *x = (const pbf_ctx *)ctx;
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(x->w, c, &i0, &i1);
        sph_pbf_coarse_displace(x->w, i0, i1, x->add);
    }
    apply_task(c0, c1, worker, ctx);
}

/* Chunk 0: the coarse solve, which is serial, on one worker while the
 * others take chunks 1..nc, the warm start's correction of chunks 0..nc-1
 * (both from the predicted positions; they write different arrays). */
static void warm_coarse_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    const pbf_ctx *x = (const pbf_ctx *)ctx;
    if (c0 == 0) {
        *x->coarse_ran = sph_pbf_coarse_solve(x->w);
        c0 = 1;
    }
    if (c0 < c1) correction_task(c0 - 1, c1 - 1, worker, ctx);
}

/* The positions the sort and density pass saw (sph_pbf_solve_begin's copy)
 * and the warm-started multipliers, per chunk; whether any is nonzero. */
static void warm_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const pbf_ctx *x = (const pbf_ctx *)ctx;
    sph_world *w = x->w;
    const size_t d = sph_dim(w);
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        memcpy(w->pbf_x0 + d * i0, w->x + d * i0, (i1 - i0) * d * sizeof(float));
        x->s->chunks[c].warm = sph_pbf_warm_lambda(w, i0, i1);
    }
}

/* The pressure the multipliers stand for, a cleared for the force passes,
 * and the axis copies and the list's m / rho_j (the SIMD viscosity pass's)
 * brought up to the solved state, as the scalar force passes see it. */
static void finish_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const pbf_ctx *x = (const pbf_ctx *)ctx;
    sph_world *w = x->w;
    sph_simd_state *s = x->s;
    const int d = w->dim;
    const float to_p = -w->rho0 * x->inv_dt2, m = w->mass;
    uint32_t i0, i1;
    chunks_range(w, c0, c1, &i0, &i1);
    for (uint32_t i = i0; i < i1; ++i) {
        w->p[i] = to_p * w->pbf_lambda[i];
        s->pm[2 * (size_t)i + 1] = m / w->rho[i];
        for (int k = 0; k < d; ++k) {
            s->xs[k][i] = w->x[(size_t)d * i + k];
            s->vs[k][i] = w->v[(size_t)d * i + k];
        }
    }
    memset(w->a + (size_t)d * i0, 0,
           (size_t)(i1 - i0) * (size_t)d * sizeof(float)); /* the force passes add */
}

/* One correction (multipliers l, s_corr with scorr) and its apply. */
static void correct(pbf_ctx *x, uint32_t nc, const float *l, int scorr, int cached)
{
    x->l = l;
    x->cached = cached;
    x->scorr = scorr && x->w->pbf_scorr_k != 0.0f; /* pbf_scorr's 0 without k */
    sph_tasks_run(x->s->tasks, correction_task, nc, x);
    if (x->w->body_live) body_reaction(x);
    sph_tasks_run(x->s->tasks, apply_task, nc, x);
}

void sph_simd_pbf_solve(sph_world *w, sph_substep_info *info)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    const float dt = w->substep_dt, inv_dt = 1.0f / dt;
    pbf_ctx x = {w, s, NULL, 0, 0, inv_dt, inv_dt * inv_dt, NULL, 0};
    if (w->body_live) memset(w->dfsph_bforce, 0, (size_t)w->nb * sph_dim(w) * sizeof(float));
    for (uint32_t c = 0; c < nc; ++c) s->chunks[c].limited = 0;
    sph_tasks_run(s->tasks, warm_task, nc, &x);
    int warm = 0, coarse_ran = 0;
    for (uint32_t c = 0; c < nc; ++c) warm |= s->chunks[c].warm;
    x.coarse_ran = &coarse_ran;
    if (warm) { /* the warm start's correction and the coarse projection, one move (sph_pass_pbf_solve) */
        x.l = w->pbf_lambda;
        sph_tasks_run(s->tasks, warm_coarse_task, nc + 1, &x);
        if (w->body_live) body_reaction(&x);
        x.add = 1;
        sph_tasks_run(s->tasks, coarse_ran ? coarse_task : apply_task, nc, &x);
    } else if (sph_pbf_coarse_solve(w)) {
        sph_tasks_run(s->tasks, coarse_task, nc, &x);
    }
    const uint32_t iters = sph_pbf_iterations(w); /* after the projection: it may double them */
    double err_sum = 0.0;
    float err_max = 0.0f;
    w->pbf_omega = 1.0f;
    const double t_iter = sph_seconds_now(); /* the frame budget's per-iteration cost */
    for (uint32_t it = 0; it < iters; ++it) {
        w->pbf_omega = sph_pbf_omega_next(w, it, w->pbf_omega);
        sph_tasks_run(s->tasks, lambda_task, nc, &x);
        err_sum = 0.0;
        err_max = 0.0f;
        for (uint32_t c = 0; c < nc; ++c) { /* in chunk order: the same on any thread count */
            err_sum += s->chunks[c].err_sum;
            if (s->chunks[c].max_err > err_max) err_max = s->chunks[c].max_err;
        }
        correct(&x, nc, w->pbf_dl, 1, 1);
    }
    w->pbf_iter_seconds += sph_seconds_now() - t_iter;
    if (nc) sph_tasks_run(s->tasks, finish_task, nc, &x);
    for (uint32_t c = 0; c < nc; ++c) info->displacement_limited += s->chunks[c].limited;
    info->density_iterations += iters;
    info->coarse_iterations += w->coarse.iterations;
    info->max_density_error = err_max;
    info->density_solve_error = w->n ? (float)(err_sum / (double)w->n) : 0.0f;
}
