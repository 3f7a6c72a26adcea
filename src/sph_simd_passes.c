/* SPDX-License-Identifier: MIT */
/* The SIMD backend: the scalar reference passes (sph_passes_scalar.c) over
 * SIMD lanes, on as many threads as the def asks for.
 *
 * Lanes run over the entries of a particle's compact neighbour list
 * (sph_neighbors.c), so each pass is a few full-width loads, gathers of
 * per-particle fields and the kernel formula per vector. The formulas are
 * those of sph_formulas.h written with the wide ops, term for term in the
 * same order; only the order of the sums differs from the scalar path (lane
 * partial sums, then a fixed-order lane sum), so results agree to rounding,
 * not bitwise (tests/test_simd.c states the tolerance).
 *
 * Work is split into fixed chunks of SPH_SIMD_CHUNK particles; each chunk
 * writes its own partial figures, combined in chunk order, so a step is
 * bitwise the same on any number of threads. */
#include "sph_simd.h"
#include "sph_simd_formulas.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#if defined(__GNUC__)
#define SPH_SIMD_INLINE static inline __attribute__((always_inline))
#else
#define SPH_SIMD_INLINE static inline
#endif

/* ---- passes ------------------------------------------------------------- */

static void cells_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    uint32_t i0, i1;
    chunks_range(w, c0, c1, &i0, &i1);
    sph_grid_build_cells(&w->grid, w->x, i0, i1);
}

/* The sorted cell coordinates, and x and v reordered by the sort's
 * permutation into the axis arrays the lanes load from. DIM is a constant
 * at each call here and below (the axis loops unrolled). */
SPH_SIMD_INLINE void reorder_range(sph_world *w, sph_simd_state *s, uint32_t i0, uint32_t i1, const int DIM)
{
    const uint32_t *perm = w->grid.perm;
    for (uint32_t k = i0; k < i1; ++k) {
        const size_t src = (size_t)DIM * perm[k];
        for (int d = 0; d < DIM; ++d) {
            s->xs[d][k] = w->x[src + d];
            s->vs[d][k] = w->v[src + d];
        }
    }
    /* a loop of its own: with the scattered slot_map store in the loop
     * above, the 3D reorder took 1.35 ms of the dam's 2.5 ms sort at 64k
     * (AMD EPYC Zen 2; perf put it all on the instruction after that
     * store), split 0.4-0.65 */
    for (uint32_t k = i0; k < i1; ++k) {
        w->scratch_id[k] = w->id[perm[k]];
        w->slot_map[perm[k]] = k;
    }
}

static void reorder_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    uint32_t i0, i1;
    chunks_range(w, c0, c1, &i0, &i1);
    sph_grid_sorted_cells(&w->grid, i0, i1);
    if (w->dim == 2)
        reorder_range(w, s, i0, i1, 2);
    else
        reorder_range(w, s, i0, i1, 3);
    if (w->def.solver != SPH_SOLVER_WCSPH) /* p is the DFSPH / PBF solve's warm start: keep it */
        for (uint32_t k = i0; k < i1; ++k) w->scratch_vec[k] = w->p[w->grid.perm[k]];
}

SPH_SIMD_INLINE void writeback_range(sph_world *w, const sph_simd_state *s, uint32_t i0, uint32_t i1,
                                     const int DIM)
{
    for (uint32_t k = i0; k < i1; ++k) {
        for (int d = 0; d < DIM; ++d) {
            w->x[(size_t)DIM * k + d] = s->xs[d][k];
            w->v[(size_t)DIM * k + d] = s->vs[d][k];
        }
        w->id[k] = w->scratch_id[k];
        w->rank_slot[k] = w->slot_map[w->rank_slot[k]];
    }
}

static void writeback_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    uint32_t i0, i1;
    chunks_range(w, c0, c1, &i0, &i1);
    if (w->dim == 2)
        writeback_range(w, s, i0, i1, 2);
    else
        writeback_range(w, s, i0, i1, 3);
    if (w->def.solver != SPH_SOLVER_WCSPH)
        for (uint32_t k = i0; k < i1; ++k) w->p[k] = w->scratch_vec[k];
}

/* sph_pass_sort (hash, counting sort, sorted cells, reorder) with the
 * per-particle parts on the task system; only the counting sort itself is
 * serial. Same result as the scalar pass, plus the axis arrays. */
static void simd_sort(sph_world *w, sph_substep_info *info)
{
    (void)info;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    sph_tasks_run(s->tasks, cells_task, nc, w);
    sph_grid_build_sort(&w->grid, w->n);
    sph_tasks_run(s->tasks, reorder_task, nc, w);
    /* rank_slot[r] (r < n) maps through slot_map, which reorder_task has
     * completed; a, rho and p are recomputed by the passes that follow */
    sph_tasks_run(s->tasks, writeback_task, nc, w);
}

static void density_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const wide_kernel k = wide_kernel_make(&w->kern);
    const float m = w->mass, rho0 = w->rho0;
    const int eos = (int)w->def.eos, clamp = w->def.clamp_negative_pressure;
    const int dfsph = w->def.solver != SPH_SOLVER_WCSPH; /* DFSPH and PBF: p is the solver's */
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        sph_nbr_capped capped;
        sph_neighbors_build_chunk(w, s, &k, c, w->rho, &capped);
        uint64_t pairs = 0; /* self is not a pair: a list that keeps it always has it */
        const uint32_t self = (uint32_t)sph_list_has_self(w->dim);
        for (uint32_t i = i0; i < i1; ++i) {
            uint32_t nbrs = s->nf[i];
            if (nbrs == SPH_NBR_OVERFLOW) {
                int cap_hit;
                w->rho[i] = sph_density_one(w, i, &nbrs, &cap_hit); /* the scalar pass's */
                pairs += nbrs;
                capped.listed += (uint32_t)cap_hit;
            } else {
                pairs += nbrs - self;
            }
        }
        s->chunks[c].capped = capped.listed;
        /* the EOS and the pressure factors a vector at a time (the scalar
         * loop was a few per cent of the step), the rest one by one: the
         * world's arrays have no slack past the capacity */
        const uint32_t iv = i0 + (i1 - i0) / SPH_WF_LANES * SPH_WF_LANES;
        sph_wf verr = k.zero;
        for (uint32_t i = i0; i < iv; i += SPH_WF_LANES) {
            const sph_wf rho = wf_load(w->rho + i);
            const sph_wf p =
                wide_eos_pressure(eos, rho, rho0, w->eos_stiff, w->def.background_pressure, clamp);
            if (!dfsph) wf_store(w->p + i, p); /* DFSPH: p is the solver's (sph_dfsph.c) */
            wf_store2(s->pm + 2 * (size_t)i, wf_div(p, wf_mul(rho, rho)), wf_div(wf_splat(m), rho));
            const sph_wf err = wf_div(wf_sub(rho, wf_splat(rho0)), wf_splat(rho0));
            verr = wf_select(wf_lt(verr, err), err, verr); /* NaN never wins, as below */
        }
        float lanes[SPH_WF_LANES], max_err = 0.0f;
        wf_store(lanes, verr);
        for (uint32_t l = 0; l < SPH_WF_LANES; ++l)
            if (lanes[l] > max_err) max_err = lanes[l];
        for (uint32_t i = iv; i < i1; ++i) {
            const float rho = w->rho[i];
            const float p = sph_eos_pressure(eos, rho, rho0, w->eos_stiff, w->def.background_pressure, clamp);
            if (!dfsph) w->p[i] = p;
            s->pm[2 * (size_t)i] = p / (rho * rho);
            s->pm[2 * (size_t)i + 1] = m / rho;
            const float err = (rho - rho0) / rho0;
            if (err > max_err) max_err = err;
        }
        s->chunks[c].pairs = pairs;
        s->chunks[c].max_err = max_err;
    }
}

/* Density by summation with boundary samples (Akinci et al. 2012, eq. 4) and
 * the EOS, as sph_pass_density; builds the neighbour lists on the way. */
static void simd_density(sph_world *w, sph_substep_info *info)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    sph_tasks_run(s->tasks, density_task, nc, w);
    uint64_t pairs = 0;
    uint32_t capped = 0;
    float max_err = 0.0f;
    for (uint32_t c = 0; c < nc; ++c) { /* in chunk order: same on any thread count */
        pairs += s->chunks[c].pairs;
        capped += s->chunks[c].capped;
        if (s->chunks[c].max_err > max_err) max_err = s->chunks[c].max_err;
    }
    info->neighbor_pairs = pairs;
    info->neighbor_capped = capped;
    info->max_density_error = max_err;
}

/* One vector of list entries' viscosity terms (Mueller 2003, eq. 14):
 * acc += (m / rho_j) L(r_ij) (v_j - v_i), for pressure_one and viscosity_one,
 * with mr = m / rho_j gathered. v_j comes from w->v, two axes a gather
 * (wf_gather2): the sort wrote it from vs and nothing changes v before the
 * passes over the lists. */
SPH_SIMD_INLINE void viscosity_add(const sph_world *w, const sph_simd_state *s, const wide_kernel *k,
                                   const int32_t *nj, sph_wf r, sph_wf mr, const sph_wf vi[3], sph_wf acc[3],
                                   const int DIM)
{
    const sph_wf f = wf_mul(mr, wide_visc_lap(k, r));
    sph_wf vj[3];
    wf_gather2(w->v, nj, DIM, &vj[0], &vj[1]);
    if (DIM == 3) vj[2] = wf_gather(s->vs[2], nj);
    for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(f, wf_sub(vj[d], vi[d])));
}

/* The def's figures pressure_one uses, copied once a task: read through w,
 * they were reloaded after every store to a (floats may alias them). */
typedef struct pressure_consts {
    float gravity[3], mu, dx, contact_stiff;
} pressure_consts;

/* One particle's pressure force from its list and, with VISC, its viscosity
 * term from the same entries (the viscosity pass then has nothing left to
 * do: one pass over the lists instead of two, as the OpenCL pressure kernel
 * does); the additions to a are those of the two passes, in their order, so
 * the bits are the same. DIM and VISC are constants at each call, so the
 * accumulators stay in registers (with a runtime dim they lived on the
 * stack: perf showed the adds reading and writing memory). */
SPH_SIMD_INLINE void pressure_one(sph_world *w, const sph_simd_state *s, const wide_kernel *k, sph_wf neg_m,
                                  const pressure_consts *pc, uint32_t i, const int DIM, const int VISC)
{
    const size_t base = s->off[i];
    const int32_t *nj = s->nj + base;
    const uint32_t fpad = s->fpad[i], bend = fpad + s->nbd[i];
    const sph_wf pi = wf_splat(s->pm[2 * (size_t)i]);
    sph_wf acc[3] = {k->zero, k->zero, k->zero}, vacc[3] = {k->zero, k->zero, k->zero}, vi[3];
    if (VISC)
        for (int d = 0; d < DIM; ++d) vi[d] = wf_splat(s->vs[d][i]);
    for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
        /* a_i -= sum_j m (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij (Monaghan 1992) */
        const sph_wf r = wide_list_r(s->ndx, base + q, DIM), g = wide_grad(k, r);
        sph_wf pj, mr;
        wf_gather2(s->pm, nj + q, 2, &pj, &mr);
        const sph_wf f = wf_mul(wf_mul(neg_m, wf_add(pi, pj)), g);
        for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(f, wf_load(s->ndx[d] + base + q)));
        if (VISC) viscosity_add(w, s, k, nj + q, r, mr, vi, vacc, DIM);
    }
    /* a_i -= sum_b psi_b (p_i/rho_i^2) grad W_ib (Akinci et al. 2012, eq. 10) */
    for (uint32_t q = fpad; q < bend; q += SPH_WF_LANES) {
        const sph_wf g = wide_grad(k, wide_list_r(s->ndx, base + q, DIM));
        const sph_wf f = wf_mul(wf_mul(wf_sub(k->zero, wf_gather(w->bpsi, nj + q)), pi), g);
        for (int d = 0; d < DIM; ++d) acc[d] = wf_add(acc[d], wf_mul(f, wf_load(s->ndx[d] + base + q)));
    }
    /* the wall contact force (sph_wall_contact_factor), zero beyond one
     * spacing: few entries, so a plain loop (padding has r = h > dx) */
    float contact[3] = {0.0f, 0.0f, 0.0f};
    for (uint32_t q = fpad; q < bend; ++q) {
        float r2 = 0.0f;
        for (int d = 0; d < DIM; ++d) r2 += s->ndx[d][base + q] * s->ndx[d][base + q];
        const float f = sph_wall_contact_factor(sqrtf(r2), pc->dx, pc->contact_stiff);
        if (f != 0.0f)
            for (int d = 0; d < DIM; ++d) contact[d] += f * s->ndx[d][base + q];
    }
    sph_wf lanes[6];
    float sum[6];
    for (int d = 0; d < DIM; ++d) {
        lanes[d] = acc[d];
        lanes[DIM + d] = vacc[d];
    }
    wf_hsum_n(lanes, VISC ? 2 * DIM : DIM, sum);
    float *a = w->a + (size_t)DIM * i;
    for (int d = 0; d < DIM; ++d) a[d] = pc->gravity[d] + sum[d] + contact[d];
    if (VISC) {
        const float cf = pc->mu / w->rho[i];
        for (int d = 0; d < DIM; ++d) a[d] += cf * sum[DIM + d];
    }
}

/* One particle's viscosity term from its list, DIM constant as in pressure_one
 * (the DFSPH solver's viscosity pass, which has no pressure pass before it). */
SPH_SIMD_INLINE void viscosity_one(sph_world *w, const sph_simd_state *s, const wide_kernel *k, float mu,
                                   uint32_t i, const int DIM)
{
    const size_t base = s->off[i];
    const int32_t *nj = s->nj + base;
    const uint32_t fpad = s->fpad[i];
    sph_wf vi[3], acc[3] = {k->zero, k->zero, k->zero};
    for (int d = 0; d < DIM; ++d) vi[d] = wf_splat(s->vs[d][i]);
    /* a_i += (mu / rho_i) sum_j (m / rho_j) (v_j - v_i) L(r_ij) (Mueller 2003, eq. 14) */
    for (uint32_t q = 0; q < fpad; q += SPH_WF_LANES) {
        sph_wf pj, mr;
        wf_gather2(s->pm, nj + q, 2, &pj, &mr);
        viscosity_add(w, s, k, nj + q, wide_list_r(s->ndx, base + q, DIM), mr, vi, acc, DIM);
    }
    const float cf = mu / w->rho[i];
    for (int d = 0; d < DIM; ++d) w->a[(size_t)DIM * i + d] += cf * wf_hsum(acc[d]);
}

static void pressure_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const wide_kernel k = wide_kernel_make(&w->kern);
    const sph_wf neg_m = wf_splat(-w->mass);
    const int visc = s->visc_fused, d3 = w->dim == 3;
    const pressure_consts pc = {
        {w->def.gravity[0], w->def.gravity[1], w->def.gravity[2]}, w->def.viscosity, w->dx, w->contact_stiff};
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        for (uint32_t i = i0; i < i1; ++i) {
            if (s->nf[i] == SPH_NBR_OVERFLOW) {
                sph_pressure_one(w, i);
                if (visc) sph_viscosity_one(w, i);
            } else if (visc) {
                if (d3)
                    pressure_one(w, s, &k, neg_m, &pc, i, 3, 1);
                else
                    pressure_one(w, s, &k, neg_m, &pc, i, 2, 1);
            } else if (d3) {
                pressure_one(w, s, &k, neg_m, &pc, i, 3, 0);
            } else {
                pressure_one(w, s, &k, neg_m, &pc, i, 2, 0);
            }
        }
        if (visc && w->def.wall_friction > 0.0f) /* as viscosity_task */
            for (uint32_t i = i0; i < i1; ++i) sph_wall_drag_one(w, i);
    }
}

/* The pressure pass; with viscosity on, it also does the viscosity pass's
 * work (pressure_one), which the viscosity pass that follows in the same
 * substep then skips, so the pass timings put viscosity's time in
 * pressure's. */
static void simd_pressure(sph_world *w, sph_substep_info *info)
{
    (void)info;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    s->visc_fused = (w->def.effects & SPH_EFFECT_VISCOSITY) != 0;
    sph_tasks_run(s->tasks, pressure_task, chunk_count(w), w);
}

static void viscosity_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const wide_kernel k = wide_kernel_make(&w->kern);
    const float mu = w->visc_scale * w->def.viscosity; /* visc_scale: PBF's cap, else 1 */
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        for (uint32_t i = i0; i < i1; ++i) {
            if (s->nf[i] == SPH_NBR_OVERFLOW)
                sph_viscosity_one(w, i);
            else if (w->dim == 2)
                viscosity_one(w, s, &k, mu, i, 2);
            else
                viscosity_one(w, s, &k, mu, i, 3);
        }
        if (w->def.wall_friction > 0.0f) /* rare (validation scenes): the scalar loop */
            for (uint32_t i = i0; i < i1; ++i) sph_wall_drag_one(w, i);
    }
}

static void simd_viscosity(sph_world *w, sph_substep_info *info)
{
    (void)info;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    if (s->visc_fused) { /* this substep's pressure pass did it */
        s->visc_fused = 0;
        return;
    }
    sph_tasks_run(s->tasks, viscosity_task, chunk_count(w), w);
}

/* The largest |v|^2 and |a|^2 of particles [i0, i1), for the substep's dt. */
SPH_SIMD_INLINE void limits_range(const sph_world *w, uint32_t i0, uint32_t i1, float *max_v2, float *max_a2,
                                  const int DIM)
{
    float vmax2 = 0.0f, amax2 = 0.0f;
    for (uint32_t i = i0; i < i1; ++i) {
        const float *v = w->v + (size_t)DIM * i, *a = w->a + (size_t)DIM * i;
        float v2 = 0.0f, a2 = 0.0f;
        for (int k = 0; k < DIM; ++k) {
            v2 += v[k] * v[k];
            a2 += a[k] * a[k];
        }
        if (v2 > vmax2) vmax2 = v2;
        if (a2 > amax2) amax2 = a2;
    }
    *max_v2 = vmax2;
    *max_a2 = amax2;
}

void sph_simd_limits_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        if (w->dim == 2)
            limits_range(w, i0, i1, &s->chunks[c].max_v2, &s->chunks[c].max_a2, 2);
        else
            limits_range(w, i0, i1, &s->chunks[c].max_v2, &s->chunks[c].max_a2, 3);
    }
}

/* sph_all_finite and sph_domain_keep's test for a world without periodic
 * axes, on x's values in registers: reading x back as one vector right
 * after its scalar stores stalled on store forwarding (perf: a quarter of
 * the pass). */
static inline int finite_inside(const sph_world *w, const float *x, const int DIM, int *finite)
{
    int inside = 1, fin = 1;
    for (int k = 0; k < DIM; ++k) {
        const float c = x[k];
        fin &= isfinite(c) != 0;
        inside &= (c >= w->def.domain_min[k]) & (c <= w->def.domain_max[k]);
    }
    *finite = fin;
    return inside;
}

/* One chunk of the symplectic Euler step, exactly as sph_pass_integrate
 * (the same per-particle step and wall collision): the step inlined with
 * DIM a constant, and the collision called only where it can find
 * something. */
SPH_SIMD_INLINE void advance_chunk(sph_world *w, sph_simd_state *s, uint32_t c, const int DIM)
{
    const float dt = s->dt;
    uint32_t i0, i1;
    chunk_range(w, c, &i0, &i1);
    int out = 0, nonfinite = 0;
    float vmax2 = 0.0f;
    uint32_t clamped = 0;
    for (uint32_t i = i0; i < i1; ++i) {
        float *x = w->x + (size_t)DIM * i, *v = w->v + (size_t)DIM * i;
        const float *a = w->a + (size_t)DIM * i;
        const float *xsph = sph_xsph_of(w, i);
        float v2, step2;
        clamped += (uint32_t)sph_particle_advance(w, x, v, a, xsph, dt, DIM, &v2, &step2);
        if (sph_collide_needed(w, w->near_wall[i], step2))
            sph_particle_collide(w, x, v, sph_simd_wall_near(w, s, i), step2, dt, NULL);
        if (v2 > vmax2) vmax2 = v2;
        int finite, inside;
        if (w->grid.periodic) {
            finite = sph_all_finite(x, (size_t)DIM);
            inside = sph_domain_keep(w, x);
        } else {
            inside = finite_inside(w, x, DIM, &finite);
        }
        if (!finite || !isfinite(v2)) nonfinite = 1;
        w->slot_map[i] = inside ? 0u : UINT32_MAX;
        out |= !inside;
    }
    s->chunks[c].max_v2 = vmax2;
    s->chunks[c].out = out;
    s->chunks[c].nonfinite = nonfinite;
    s->chunks[c].clamped = clamped;
}

static void advance_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    for (uint32_t c = c0; c < c1; ++c) {
        if (w->dim == 2)
            advance_chunk(w, s, c, 2);
        else
            advance_chunk(w, s, c, 3);
    }
}

static void simd_integrate(sph_world *w, sph_substep_info *info)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    sph_tasks_run(s->tasks, sph_simd_limits_task, nc, w);
    float vmax2 = 0.0f, amax2 = 0.0f;
    for (uint32_t c = 0; c < nc; ++c) {
        if (s->chunks[c].max_v2 > vmax2) vmax2 = s->chunks[c].max_v2;
        if (s->chunks[c].max_a2 > amax2) amax2 = s->chunks[c].max_a2;
    }
    s->dt = sph_integrate_dt(w, vmax2, amax2, info);
    sph_tasks_run(s->tasks, advance_task, nc, w);
    int out = 0;
    float new_vmax2 = 0.0f;
    for (uint32_t c = 0; c < nc; ++c) {
        if (s->chunks[c].max_v2 > new_vmax2) new_vmax2 = s->chunks[c].max_v2;
        out |= s->chunks[c].out;
        info->nonfinite |= s->chunks[c].nonfinite;
        info->speed_clamped += s->chunks[c].clamped;
    }
    info->max_speed = sqrtf(new_vmax2);
    if (info->nonfinite) return; /* the driver restores the saved state */
    if (out) w->stats.removed_out_of_domain += sph_particles_compact(w);
}

/* ---- the step's bookkeeping ----------------------------------------------- */

/* The rollback copy, split over the threads (serial, it was a few per cent
 * of the 2-thread step, perf). */
static void save_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    uint32_t i0, i1;
    chunks_range(w, c0, c1, &i0, &i1);
    sph_state_save_range(w, i0, i1);
}

static void simd_save_state(sph_world *w)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    sph_tasks_run(s->tasks, save_task, chunk_count(w), w);
    w->save_n = w->n;
}

static void energy_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx)
{
    (void)worker;
    sph_world *w = (sph_world *)ctx;
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    for (uint32_t c = c0; c < c1; ++c) {
        uint32_t i0, i1;
        chunk_range(w, c, &i0, &i1);
        s->chunks[c].ke = sph_kinetic_energy_range(w, i0, i1, &s->chunks[c].max_v2);
    }
}

/* The end-of-step kinetic energy and top speed, per chunk on the threads
 * and combined in chunk order (the same on any thread count). */
static void simd_finish_step(sph_world *w)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    const uint32_t nc = chunk_count(w);
    sph_tasks_run(s->tasks, energy_task, nc, w);
    double ke = 0.0;
    float vmax2 = 0.0f;
    for (uint32_t c = 0; c < nc; ++c) {
        ke += s->chunks[c].ke;
        if (s->chunks[c].max_v2 > vmax2) vmax2 = s->chunks[c].max_v2;
    }
    w->stats.kinetic_energy = (float)ke;
    w->stats.max_speed = sqrtf(vmax2);
}

/* ---- lifetime ------------------------------------------------------------ */

static void simd_host_changed(sph_world *w)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    for (uint32_t b = 0; b < w->nb; ++b) {
        for (int d = 0; d < w->dim; ++d) s->bxs[d][b] = w->bx[(size_t)w->dim * b + d];
        s->bpsi[b] = w->bpsi[b];
    }
}

static void simd_destroy(sph_world *w)
{
    sph_simd_state *s = (sph_simd_state *)w->backend_state;
    if (!s) return;
    const sph_allocator *a = &w->alloc;
    for (int d = 0; d < 3; ++d) {
        sph_mem_free(a, s->xs[d]);
        sph_mem_free(a, s->vs[d]);
        sph_mem_free(a, s->bxs[d]);
        sph_mem_free(a, s->ndx[d]);
        sph_mem_free(a, s->pg[d]);
    }
    void *arrays[] = {s->psc, s->dks, s->bpsi, s->pm, s->off, s->nf, s->nbd, s->fpad, s->nj, s->chunks};
    for (size_t k = 0; k < sizeof arrays / sizeof arrays[0]; ++k) sph_mem_free(a, arrays[k]);
    sph_tasks_destroy(s->tasks, a);
    sph_mem_free(a, s);
    w->backend_state = NULL;
}

static sph_status simd_create(sph_world *w)
{
    const sph_allocator *a = &w->alloc;
    sph_simd_state *s = (sph_simd_state *)sph_mem_alloc(a, sizeof *s);
    if (!s) return SPH_ERR_OUT_OF_MEMORY;
    memset(s, 0, sizeof *s);
    w->backend_state = s;
    s->slots = w->dim == 3 ? SPH_NBR_SLOTS_3D : SPH_NBR_SLOTS_2D;
    const size_t cap = (size_t)w->cap + SPH_SOA_PAD, bcap = (size_t)w->bcap + SPH_SOA_PAD;
    /* whole chunks: the last chunk's pool is as large as the others */
    const size_t list = ((size_t)w->cap + SPH_SIMD_CHUNK - 1u) / SPH_SIMD_CHUNK * SPH_SIMD_CHUNK * s->slots;
    int ok = 1;
    for (int d = 0; d < w->dim; ++d) {
        ok &= (s->xs[d] = (float *)sph_mem_alloc(a, cap * sizeof(float))) != NULL;
        ok &= (s->vs[d] = (float *)sph_mem_alloc(a, cap * sizeof(float))) != NULL;
        ok &= (s->bxs[d] = (float *)sph_mem_alloc(a, bcap * sizeof(float))) != NULL;
        ok &= (s->ndx[d] = (float *)sph_mem_alloc(a, list * sizeof(float))) != NULL;
        if (w->def.solver != SPH_SOLVER_WCSPH) /* the solves' pair cache (sph_simd_pbf.c, sph_simd_dfsph.c) */
            ok &= (s->pg[d] = (float *)sph_mem_alloc(a, list * sizeof(float))) != NULL;
        if (!ok) return SPH_ERR_OUT_OF_MEMORY;
        memset(s->xs[d], 0, cap * sizeof(float));
        memset(s->bxs[d], 0, bcap * sizeof(float));
    }
    ok &= (s->bpsi = (float *)sph_mem_alloc(a, bcap * sizeof(float))) != NULL;
    if (w->def.solver == SPH_SOLVER_PBF)
        ok &= (s->psc = (float *)sph_mem_alloc(a, list * sizeof(float))) != NULL;
    if (w->def.solver == SPH_SOLVER_DFSPH) /* the density solve's next K (sph_simd_dfsph.c) */
        ok &= (s->dks = (float *)sph_mem_alloc(a, cap * sizeof(float))) != NULL;
    if (!ok) return SPH_ERR_OUT_OF_MEMORY;
    memset(s->bpsi, 0, bcap * sizeof(float));
    ok &= (s->pm = (float *)sph_mem_alloc(a, 2 * cap * sizeof(float))) != NULL;
    ok &= (s->off = (uint32_t *)sph_mem_alloc(a, cap * sizeof(uint32_t))) != NULL;
    ok &= (s->nf = (uint32_t *)sph_mem_alloc(a, cap * sizeof(uint32_t))) != NULL;
    ok &= (s->nbd = (uint32_t *)sph_mem_alloc(a, cap * sizeof(uint32_t))) != NULL;
    ok &= (s->fpad = (uint32_t *)sph_mem_alloc(a, cap * sizeof(uint32_t))) != NULL;
    ok &= (s->nj = (int32_t *)sph_mem_alloc(a, list * sizeof(int32_t))) != NULL;
    ok &= (s->chunks = (sph_simd_chunk *)sph_mem_alloc(a, ((size_t)w->cap / SPH_SIMD_CHUNK + 1) *
                                                              sizeof(sph_simd_chunk))) != NULL;
    if (!ok) return SPH_ERR_OUT_OF_MEMORY;
    return sph_tasks_create(&w->def, a, &w->log, &s->tasks);
}

#ifdef SPH_SIMD_VARIANT_AVX2
/* The AVX2 copy runs where the CPU has AVX2 and FMA, unless the
 * environment asks for the baseline (SPH_SIMD_ISA=sse2: tests and
 * comparisons of the two); otherwise sph_backend.c takes the SSE2 one. */
static sph_status simd_avx2_probe(const sph_world_def *def, const sph_logger *lg)
{
    (void)def;
    const char *want = getenv("SPH_SIMD_ISA");
    if (want && strcmp(want, "avx2") != 0) {
        sph_log(lg, SPH_LOG_INFO, "simd: SPH_SIMD_ISA=%s, AVX2 path not used", want);
        return SPH_ERR_BACKEND_UNAVAILABLE;
    }
    __builtin_cpu_init();
    if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) {
        sph_log(lg, SPH_LOG_INFO, "simd: this CPU has no AVX2 + FMA, the SSE2 path runs");
        return SPH_ERR_BACKEND_UNAVAILABLE;
    }
    return SPH_OK;
}
#endif

const sph_backend_impl sph_backend_simd_impl = {
    .kind = SPH_BACKEND_SIMD,
    .name = "simd",
    .isa = SPH_WF_ISA,
#ifdef SPH_SIMD_VARIANT_AVX2
    .probe = simd_avx2_probe,
#else
    .probe = NULL, /* compiled for this build's instruction set, always runs */
#endif
    .create = simd_create,
    .destroy = simd_destroy,
    .host_changed = simd_host_changed,
    .boundary_moved = simd_host_changed, /* it copies only the boundary */
    .sync_to_host = NULL,                /* works on the host arrays */
    .save_state = simd_save_state,       /* the driver's copy, on the threads */
    .restore_state = NULL,               /* the driver's (rare: after a NaN) */
    .finish_step = simd_finish_step,
    /* the body passes: the scalar passes, on the same arrays */
    .passes = {[SPH_PASS_SORT] = simd_sort,
               [SPH_PASS_DENSITY] = simd_density,
               [SPH_PASS_PRESSURE] = simd_pressure,
               [SPH_PASS_VISCOSITY] = simd_viscosity,
#ifndef SPH_EFFECTS_COMPILED_OUT /* sph_simd_surface.c */
               [SPH_PASS_NORMALS] = sph_simd_normals,
               [SPH_PASS_SURFACE_TENSION] = sph_simd_surface_tension,
               [SPH_PASS_ADHESION] = sph_simd_adhesion,
#endif
               [SPH_PASS_INTEGRATE] = simd_integrate,
               [SPH_PASS_DFSPH_FACTOR] = sph_simd_dfsph_factor,
               [SPH_PASS_DIVERGENCE_SOLVE] = sph_simd_divergence_solve,
               [SPH_PASS_DENSITY_SOLVE] = sph_simd_density_solve,
               [SPH_PASS_PBF_PREDICT] = sph_simd_pbf_predict,
               [SPH_PASS_PBF_SOLVE] = sph_simd_pbf_solve,
               [SPH_PASS_PBF_APPLY] = sph_simd_pbf_apply},
};
