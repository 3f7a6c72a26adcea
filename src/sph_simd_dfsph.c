/* SPDX-License-Identifier: MIT */
/* The SIMD backend's DFSPH passes (SPH_SOLVER_DFSPH, Bender & Koschier
 * 2015, "Divergence-Free Smoothed Particle Hydrodynamics", and TVCG 2017):
 * the factor pass, the divergence solve and the density solve of
 * sph_dfsph.c, term for term, over the compact neighbour lists this
 * substep's density pass built (sph_neighbors.c), on the backend's
 * threads. sph_dfsph.c's header comment has the math and the caps.
 *
 * The solves change only velocities, so the list's stored differences
 * x_i - x_j (s->ndx, with the nearest image) hold for all three passes, and
 * so does each entry's kernel gradient: the factor pass keeps them in the
 * pair cache s->pg (fluid grad W_ij, boundary psi_b grad W_ib), and every
 * iteration of both solves reads them back and gathers only v_j and k_j,
 * with no square root or kernel (dam2d 16k, 2 threads: a DFSPH substep
 * 2.6x a WCSPH substep with the cache, 4.3x without it, each measured side
 * by side with WCSPH in one process). v is updated in place in w->v (x and y of v_j are
 * gathered as pairs from it) and in the axis copies s->vs (z in 3D), which
 * every pass that changes v keeps equal to w->v.
 *
 * Per Jacobi iteration two tasks over the fixed chunks: the pressure
 * velocity change (1) of sph_dfsph.c from k, then the sources s_i (D rho_i
 * / Dt, or rho*_i - rho0) with the next iteration's k_i, computed right
 * away from s_i (k_i needs only s_i and alpha_i; the driver loop discards
 * it when the solve stops). The density solve's new sum K_i waits in
 * s->dks until the velocity change that uses k commits it, so the warm
 * start's velocity change, which must not, reads the same arrays. Each
 * chunk sums its sources in particle order and the chunks are summed in
 * chunk order, so a step is bitwise the same on any number of threads.
 *
 * A particle whose list overflowed takes sph_dfsph.c's per-particle
 * functions. Bodies: the reaction of a body sample (w->dfsph_bforce)
 * would be summed by several threads at once, so with live bodies it is
 * booked after each parallel velocity change, serially in particle order
 * as the scalar pass sums it (and the overflowed particles' whole change
 * with it); the advection's collisions book into the bodies too, so with
 * live bodies it runs on one thread, in particle order.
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

/* What the tasks of one pass read, set up once per pass. */
typedef struct dfsph_ctx {
    sph_world *w;
    sph_simd_state *s;
    float dt, inv_dt, inv_dt2, k_max;
    int density; /* sources: the density solve's (else the divergence solve's) */
    int commit;  /* velocity change: K_i of s->dks becomes ksum_i (density iterations) */
} dfsph_ctx;

/* The constants of the wide loops, splatted once per task. */
typedef struct dfsph_wide {
    wide_kernel k;
    sph_wf m, neg_dt_m;
} dfsph_wide;

static dfsph_wide dfsph_wide_make(const sph_world *w, float dt)
{
    dfsph_wide c;
    c.k = wide_kernel_make(&w->kern);
    c.m = wf_splat(w->mass);
    c.neg_dt_m = wf_splat(-dt * w->mass); /* (1)'s -dt m, as the scalar pass groups it */
    return c;
}

/* base[stride idx[l]] per lane (the third axis of a body sample's velocity). */
SPH_SIMD_INLINE sph_wf gather_strided(const float *base, const int32_t *idx, int stride)
{
    float t[SPH_WF_LANES];
    for (int l = 0; l < SPH_WF_LANES; ++l) t[l] = base[stride * idx[l]];
    return wf_load(t);
}

/* v_j of a vector of fluid entries: x and y as pairs from w->v, z from the
 * axis copy (the same values). */
SPH_SIMD_INLINE void gather_v(const sph_world *w, const sph_simd_state *s, const int32_t *nj, sph_wf vj[3],
                              const int DIM)
{
    wf_gather2(w->v, nj, DIM, &vj[0], &vj[1]);
    if (DIM == 3) vj[2] = wf_gather(s->vs[2], nj);
}

/* ---- the factor pass ------------------------------------------------------ */

/* The denominator of alpha_i (section 3.1): |sum_j m grad W_ij + sum_b psi_b
 * grad W_ib|^2 + sum_j |m grad W_ij|^2, from particle i's list (padding and,
 * in 2D, i itself add 0: r = h gives no gradient, x_ii = 0 no direction).
 * Each entry's gradient goes into the pair cache s->pg on the way. */
SPH_SIMD_INLINE float factor_den(const sph_simd_state *s, const dfsph_wide *c, const float *bpsi, uint32_t i,
                                 const int DIM)
{
    const size_t base = s->off[i];
    const int32_t *nj = s->nj + base;
    const uint32_t fpad = s->fpad[i], bend = fpad + s->nbd[i];
    sph_wf g[3] = {c->k.zero, c->k.zero, c->k.zero}, sq = c->k.zero;
    for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
        const sph_wf gw = wide_grad(&c->k, wide_list_r(s->ndx, base + q, DIM));
        const sph_wf sg = wf_mul(c->m, gw), sg2 = wf_mul(sg, sg);
        for (int d = 0; d < DIM; ++d) {
            const sph_wf e = wf_load(s->ndx[d] + base + q);
            g[d] = wf_add(g[d], wf_mul(sg, e));
            sq = wf_add(sq, wf_mul(wf_mul(sg2, e), e));   /* s s dx dx, the scalar pass's order */
            wf_store(s->pg[d] + base + q, wf_mul(gw, e)); /* grad W_ij */
        }
    }
    for (uint32_t q = fpad; q < bend; q += SPH_WF_LANES) {
        const sph_wf sb =
            wf_mul(wf_gather(bpsi, nj + q), wide_grad(&c->k, wide_list_r(s->ndx, base + q, DIM)));
        for (int d = 0; d < DIM; ++d) {
            const sph_wf gb = wf_mul(sb, wf_load(s->ndx[d] + base + q));
            g[d] = wf_add(g[d], gb);
            wf_store(s->pg[d] + base + q, gb); /* psi_b grad W_ib */
        }
    }
    const sph_wf lanes[4] = {sq, g[0], g[1], g[2]};
    float sum[4];
    wf_hsum_n(lanes, 1 + DIM, sum);
    float den = sum[0];
    for (int d = 0; d < DIM; ++d) den += sum[1 + d] * sum[1 + d];
    return den;
}

SPH_SIMD_INLINE void factor_chunk(sph_world *w, const sph_simd_state *s, const dfsph_wide *c, uint32_t chunk,
                                  const int DIM)
{
    const float eps = sph_dfsph_factor_eps(w->rho0, w->h);
    uint32_t i0, i1;
    chunk_range(w, chunk, &i0, &i1);
    for (uint32_t i = i0; i < i1; ++i) {
        if (s->nf[i] == SPH_NBR_OVERFLOW) {
            sph_dfsph_factor_one(w, i);
            continue;
        }
        w->dfsph_factor[i] = sph_dfsph_factor(factor_den(s, c, w->bpsi, i, DIM), eps);
        for (int d = 0; d < DIM; ++d) w->a[(size_t)DIM * i + d] = w->def.gravity[d]; /* a_i = g */
    }
}

static void factor_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    const sph_simd_state *s = (const sph_simd_state *)w->backend_state;
    const dfsph_wide c = dfsph_wide_make(w, 0.0f);
    for (uint32_t k = c0; k < c1; ++k) {
        if (w->dim == 3)
            factor_chunk(w, s, &c, k, 3);
        else
            factor_chunk(w, s, &c, k, 2);
    }
}

/* alpha_i / rho_i and a_i = g, as sph_pass_dfsph_factor. */
void sph_simd_dfsph_factor(sph_world *w, sph_substep_info *info)
{
    (void)info;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    sph_tasks_run(s->tasks, factor_task, chunk_count(w), w);
}

/* ---- the sources ------------------------------------------------------------ */

/* D rho_i / Dt = m sum_j (v_i - v_j) . grad W_ij + sum_b psi_b (v_i - v_b) .
 * grad W_ib (the continuity equation; Akinci et al. 2012 for the samples),
 * from particle i's list and the pair cache; v_b is 0 without live bodies
 * (BODIES 0), as cl/sph_dfsph.cl has it. *nbrs: the fluid and boundary
 * neighbours, i itself included, as the scalar pass counts them. */
SPH_SIMD_INLINE float rate_list(const sph_world *w, const sph_simd_state *s, const dfsph_wide *c, uint32_t i,
                                uint32_t *nbrs, const int DIM, const int BODIES)
{
    const size_t base = s->off[i];
    const int32_t *nj = s->nj + base;
    const uint32_t fpad = s->fpad[i], bend = fpad + s->nbd[i];
    sph_wf vi[3], acc[2] = {c->k.zero, c->k.zero};
    for (int d = 0; d < DIM; ++d) vi[d] = wf_splat(w->v[(size_t)DIM * i + d]);
    for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
        sph_wf vj[3];
        gather_v(w, s, nj + q, vj, DIM);
        for (int d = 0; d < DIM; ++d)
            acc[0] = wf_add(acc[0], wf_mul(wf_sub(vi[d], vj[d]), wf_load(s->pg[d] + base + q)));
    }
    for (uint32_t q = fpad; q < bend; q += SPH_WF_LANES) {
        sph_wf vb[3] = {c->k.zero, c->k.zero, c->k.zero};
        if (BODIES) {
            wf_gather2(w->bv, nj + q, DIM, &vb[0], &vb[1]);
            if (DIM == 3) vb[2] = gather_strided(w->bv + 2, nj + q, 3);
        }
        for (int d = 0; d < DIM; ++d)
            acc[1] = wf_add(acc[1], wf_mul(wf_sub(vi[d], vb[d]), wf_load(s->pg[d] + base + q)));
    }
    *nbrs = s->nf[i] + (sph_list_has_self(DIM) ? 0u : 1u) + s->nbd[i];
    float sum[2];
    wf_hsum_n(acc, 2, sum);
    return w->mass * sum[0] + sum[1];
}

/* Each particle's source (sph_dfsph.c: divergence_sources and
 * density_sources) and, from it, the k of the iteration that may follow;
 * the chunk's sum of sources into chunks[].err_sum. */
SPH_SIMD_INLINE void sources_chunk(const dfsph_ctx *x, const dfsph_wide *c, uint32_t chunk, const int DIM,
                                   const int BODIES)
{
    sph_world *w = x->w;
    sph_simd_state *s = x->s;
    const uint32_t min_nbrs = DIM == 3 ? SPH_DFSPH_MIN_NEIGHBORS_3D : SPH_DFSPH_MIN_NEIGHBORS_2D;
    uint32_t i0, i1;
    chunk_range(w, chunk, &i0, &i1);
    double sum = 0.0;
    for (uint32_t i = i0; i < i1; ++i) {
        uint32_t nbrs;
        const float rate = s->nf[i] == SPH_NBR_OVERFLOW ? sph_dfsph_density_rate_one(w, i, &nbrs)
                                                        : rate_list(w, s, c, i, &nbrs, DIM, BODIES);
        float src;
        if (x->density) {
            src = sph_dfsph_density_source(w->rho[i], rate, x->dt, w->rho0);
            const float K =
                sph_dfsph_density_ksum(w->dfsph_ksum[i], src, w->dfsph_factor[i], x->inv_dt2, x->k_max);
            s->dks[i] = K;
            w->dfsph_k[i] = K - w->dfsph_ksum[i];
        } else {
            src = sph_dfsph_divergence_source(rate, nbrs, min_nbrs); /* expansion, surface, NaN: 0 */
            w->dfsph_k[i] = sph_dfsph_divergence_k(src, w->dfsph_factor[i], x->inv_dt, x->k_max);
        }
        w->dfsph_src[i] = src;
        sum += (double)src;
    }
    s->chunks[chunk].err_sum = sum;
}

static void sources_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const dfsph_ctx *x = (const dfsph_ctx *)ctx;
    const dfsph_wide c = dfsph_wide_make(x->w, x->dt);
    const int d3 = x->w->dim == 3, bodies = x->w->body_live != 0;
    for (uint32_t k = c0; k < c1; ++k) {
        if (d3 && bodies)
            sources_chunk(x, &c, k, 3, 1);
        else if (d3)
            sources_chunk(x, &c, k, 3, 0);
        else if (bodies)
            sources_chunk(x, &c, k, 2, 1);
        else
            sources_chunk(x, &c, k, 2, 0);
    }
}

/* The sources on the threads; returns their sum over the particles, the
 * chunks' sums added in chunk order. */
static double sources(dfsph_ctx *x, uint32_t nc)
{
    sph_tasks_run(x->s->tasks, sources_task, nc, x);
    double sum = 0.0;
    for (uint32_t c = 0; c < nc; ++c) sum += x->s->chunks[c].err_sum;
    return sum;
}

/* ---- the pressure velocity change (1) -------------------------------------- */

/* dv_i of (1) from particle i's list and the pair cache: -dt m (k_i + k_j)
 * grad W_ij over the fluid entries, -dt k_i psi_b grad W_ib over the
 * boundary ones (without the bodies' reaction: book_reaction sums it). */
SPH_SIMD_INLINE void dv_list(const sph_world *w, const sph_simd_state *s, const dfsph_wide *c, uint32_t i,
                             float dt, float dv[3], const int DIM)
{
    const size_t base = s->off[i];
    const int32_t *nj = s->nj + base;
    const uint32_t fpad = s->fpad[i], bend = fpad + s->nbd[i];
    const float *kk = w->dfsph_k;
    const float ki = kk[i];
    const sph_wf vki = wf_splat(ki);
    sph_wf acc[3] = {c->k.zero, c->k.zero, c->k.zero};
    for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
        const sph_wf f = wf_mul(c->neg_dt_m, wf_add(vki, wf_gather(kk, nj + q)));
        for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(f, wf_load(s->pg[d] + base + q)));
    }
    if (ki != 0.0f && bend > fpad) { /* the samples' gradients summed, then times -dt k_i */
        sph_wf gb[3] = {c->k.zero, c->k.zero, c->k.zero};
        for (uint32_t q = fpad; q < bend; q += SPH_WF_LANES)
            for (int d = 0; d < DIM; ++d) gb[d] = wf_add(gb[d], wf_load(s->pg[d] + base + q));
        const sph_wf neg_ki_dt = wf_splat(-(dt * ki));
        for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(neg_ki_dt, gb[d]));
    }
    wf_hsum_n(acc, DIM, dv);
}

/* v_i into the axis copies (and K_i into ksum_i with commit). */
static inline void sync_one(const dfsph_ctx *x, uint32_t i, int dim)
{
    for (int d = 0; d < dim; ++d) x->s->vs[d][i] = x->w->v[(size_t)dim * i + d];
    if (x->commit) x->w->dfsph_ksum[i] = x->s->dks[i];
}

SPH_SIMD_INLINE void dv_chunk(const dfsph_ctx *x, const dfsph_wide *c, uint32_t chunk, const int DIM)
{
    sph_world *w = x->w;
    const sph_simd_state *s = x->s;
    const int bodies = w->body_live != 0;
    uint32_t i0, i1;
    chunk_range(w, chunk, &i0, &i1);
    for (uint32_t i = i0; i < i1; ++i) {
        if (s->nf[i] == SPH_NBR_OVERFLOW) {
            if (bodies) continue; /* it books the bodies' reaction: book_reaction, in order */
            sph_dfsph_pressure_dv_one(w, i, x->dt, 0);
        } else {
            float dv[3];
            dv_list(w, s, c, i, x->dt, dv, DIM);
            for (int d = 0; d < DIM; ++d) w->v[(size_t)DIM * i + d] += dv[d];
        }
        sync_one(x, i, DIM);
    }
}

static void dv_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const dfsph_ctx *x = (const dfsph_ctx *)ctx;
    const dfsph_wide c = dfsph_wide_make(x->w, x->dt);
    for (uint32_t k = c0; k < c1; ++k) {
        if (x->w->dim == 3)
            dv_chunk(x, &c, k, 3);
        else
            dv_chunk(x, &c, k, 2);
    }
}

/* The bodies' reaction to one velocity change, serially in particle order
 * (see the top): the scalar pass's per-sample sum m k_i psi_b grad W_ib
 * (x_i - x_b), its ops on the list's differences, then the overflowed
 * particles' whole change, which books its own. */
static void book_reaction(const dfsph_ctx *x)
{
    sph_world *w = x->w;
    const sph_simd_state *s = x->s;
    const int d = w->dim;
    for (uint32_t i = 0; i < w->n; ++i) {
        if (s->nf[i] == SPH_NBR_OVERFLOW) {
            sph_dfsph_pressure_dv_one(w, i, x->dt, 1);
            sync_one(x, i, d);
            continue;
        }
        const float ki = w->dfsph_k[i];
        if (ki == 0.0f) continue;
        const size_t at = s->off[i] + s->fpad[i];
        for (uint32_t q = 0; q < s->nbd[i]; ++q) {
            const int32_t j = s->nj[at + q];
            if (w->bbody[j] < 0) continue;
            float r2 = 0.0f;
            for (int k = 0; k < d; ++k) r2 += s->ndx[k][at + q] * s->ndx[k][at + q];
            const float g = w->bpsi[j] * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
            const float cf = sph_dfsph_body_reaction(w->mass, ki, g);
            float *f = w->dfsph_bforce + (size_t)d * j;
            for (int k = 0; k < d; ++k) f[k] += cf * s->ndx[k][at + q];
        }
    }
}

/* (1) with w->dfsph_k on every particle. */
static void velocity_change(dfsph_ctx *x, uint32_t nc, int commit)
{
    x->commit = commit;
    sph_tasks_run(x->s->tasks, dv_task, nc, x);
    if (x->w->body_live) book_reaction(x);
}

/* ---- the divergence solve ----------------------------------------------------- */

/* Each chunk's largest |v|^2 and |a|^2 (sph_simd_limits_task's), and the
 * axis copies of v brought up to w->v, which the solves keep equal. */
static void limits_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    sph_simd_limits_task(c0, c1, worker, ctx);
    uint32_t i0, i1;
    chunks_range(w, c0, c1, &i0, &i1);
    for (uint32_t i = i0; i < i1; ++i)
        for (int d = 0; d < w->dim; ++d) s->vs[d][i] = w->v[(size_t)w->dim * i + d];
}

/* As sph_pass_divergence_solve: dt from the limits, then Bender & Koschier
 * 2015, Algorithm 3, until mean dt (D rho / Dt) / rho0 is within
 * def.solver_divergence_tolerance. */
void sph_simd_divergence_solve(sph_world *w, sph_substep_info *info)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    sph_tasks_run(s->tasks, limits_task, nc, w);
    float vmax2 = 0.0f, amax2 = 0.0f;
    for (uint32_t c = 0; c < nc; ++c) {
        if (s->chunks[c].max_v2 > vmax2) vmax2 = s->chunks[c].max_v2;
        if (s->chunks[c].max_a2 > amax2) amax2 = s->chunks[c].max_a2;
    }
    const float dt = sph_integrate_dt(w, vmax2, amax2, info); /* sets w->substep_dt */
    dfsph_ctx x = {w, s, dt, 1.0f / dt, 0.0f, sph_dfsph_pressure_cap(w->max_speed, w->rho0), 0, 0};
    const float tol = w->def.solver_divergence_tolerance;
    const uint32_t max_it = w->def.solver_max_iterations;
    const uint32_t min_it =
        max_it < SPH_DFSPH_MIN_DIVERGENCE_ITERATIONS ? max_it : SPH_DFSPH_MIN_DIVERGENCE_ITERATIONS;
    if (w->body_live) memset(w->dfsph_bforce, 0, (size_t)w->nb * sph_dim(w) * sizeof(float));
    const double scale = (double)dt / (double)w->rho0;
    float err = w->n ? (float)(sources(&x, nc) / (double)w->n * scale) : 0.0f;
    uint32_t it = 0;
    while ((err > tol || it < min_it) && it < max_it) {
        velocity_change(&x, nc, 0); /* with the k the sources left */
        err = w->n ? (float)(sources(&x, nc) / (double)w->n * scale) : 0.0f;
        ++it;
    }
    info->divergence_iterations += it;
    info->divergence_solve_error = err;
    if (err > tol) info->unconverged++;
}

/* ---- the density solve ------------------------------------------------------------ */

/* v* = v + dt a and the warm start k_i = K_i (sph_dfsph.c), per chunk;
 * whether any k is nonzero into chunks[].warm. */
static void predict_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const dfsph_ctx *x = (const dfsph_ctx *)ctx;
    sph_world *w = x->w;
    const int d = w->dim;
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        int warm = 0;
        for (uint32_t i = i0; i < i1; ++i) {
            float *v = w->v + (size_t)d * i;
            const float *a = w->a + (size_t)d * i;
            for (int k = 0; k < d; ++k) {
                v[k] += x->dt * a[k];
                x->s->vs[k][i] = v[k];
            }
            const float k0 = sph_dfsph_warm_k(w->p[i], w->rho[i], w->dfsph_factor[i]);
            w->dfsph_ksum[i] = k0;
            w->dfsph_k[i] = k0;
            warm |= k0 > 0.0f;
        }
        x->s->chunks[c].warm = warm;
    }
}

/* The advection of particles [i0, i1) (sph_dfsph_advect_one, the collision
 * with the list's wall samples as the SIMD integrate pass has it) into
 * chunk figures ch. */
static void advect_range(sph_world *w, const sph_simd_state *s, uint32_t i0, uint32_t i1, float dt,
                         sph_simd_chunk *ch)
{
    const size_t d = sph_dim(w);
    int out = 0, nonfinite = 0;
    float vmax2 = 0.0f;
    uint32_t clamped = 0;
    for (uint32_t i = i0; i < i1; ++i) {
        float *xi = w->x + d * i, v2;
        clamped += sph_dfsph_advect_one(w, i, dt, sph_simd_wall_near(w, s, i), w, &v2);
        if (v2 > vmax2) vmax2 = v2;
        if (!sph_all_finite(xi, d) || !isfinite(v2)) nonfinite = 1;
        const int inside = sph_domain_keep(w, xi);
        w->slot_map[i] = inside ? 0u : UINT32_MAX;
        out |= !inside;
    }
    ch->max_v2 = vmax2;
    ch->out = out;
    ch->nonfinite = nonfinite;
    ch->clamped = clamped;
}

static void advect_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    const dfsph_ctx *x = (const dfsph_ctx *)ctx;
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(x->w, c, &i0, &i1);
        advect_range(x->w, x->s, i0, i1, x->dt, &x->s->chunks[c]);
    }
}

/* As sph_pass_density_solve: v* = v + dt a, the warm start, Bender &
 * Koschier 2015, Algorithm 2, until the mean compression is within
 * def.solver_density_tolerance (at least twice), then x += dt v*. */
void sph_simd_density_solve(sph_world *w, sph_substep_info *info)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    const float dt = w->substep_dt; /* chosen by the divergence solve pass */
    dfsph_ctx x = {w, s, dt, 1.0f / dt, 1.0f / (dt * dt), sph_dfsph_pressure_cap(w->max_speed, w->rho0),
                   1, 0};
    sph_tasks_run(s->tasks, predict_task, nc, &x);
    int warm = 0;
    for (uint32_t c = 0; c < nc; ++c) warm |= s->chunks[c].warm;
    if (warm) velocity_change(&x, nc, 0); /* k = K: nothing to commit */
    const float tol = w->def.solver_density_tolerance;
    const uint32_t max_it = w->def.solver_max_iterations;
    const uint32_t min_it =
        max_it < SPH_DFSPH_MIN_DENSITY_ITERATIONS ? max_it : SPH_DFSPH_MIN_DENSITY_ITERATIONS;
    const double inv = 1.0 / (double)w->rho0;
    float err = w->n ? (float)(sources(&x, nc) / (double)w->n * inv) : 0.0f;
    uint32_t it = 0;
    while ((err > tol || it < min_it) && it < max_it) {
        velocity_change(&x, nc, 1);
        err = w->n ? (float)(sources(&x, nc) / (double)w->n * inv) : 0.0f;
        ++it;
    }
    info->density_iterations += it;
    info->density_solve_error = err;
    if (err > tol) info->unconverged++;
    sph_bodies_book_reaction(w);

    /* advect: on the threads, or with live bodies (collisions book into
     * them) in particle order on this one */
    uint32_t parts = nc;
    if (w->body_live && nc) {
        advect_range(w, s, 0, w->n, dt, &s->chunks[0]);
        parts = 1; /* every figure is in chunks[0] */
    } else {
        sph_tasks_run(s->tasks, advect_task, nc, &x);
    }
    int out = 0;
    float vmax2 = 0.0f;
    for (uint32_t c = 0; c < parts; ++c) {
        if (s->chunks[c].max_v2 > vmax2) vmax2 = s->chunks[c].max_v2;
        out |= s->chunks[c].out;
        info->nonfinite |= s->chunks[c].nonfinite;
        info->speed_clamped += s->chunks[c].clamped;
    }
    info->max_speed = sqrtf(vmax2);
    if (info->nonfinite) return; /* the driver restores the saved state */
    if (out) w->stats.removed_out_of_domain += sph_particles_compact(w);
}
