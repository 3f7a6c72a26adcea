/* SPDX-License-Identifier: MIT */
/* The incompressible pressure solver SPH_SOLVER_DFSPH: Divergence-Free SPH
 * after Bender & Koschier 2015, "Divergence-Free Smoothed Particle
 * Hydrodynamics" (SCA 2015; extended in IEEE TVCG 23(3), 2017), with
 * static boundaries as Akinci et al. 2012 boundary samples (psi_b).
 * Scalar reference passes; the SIMD backend has its own over its neighbour
 * lists (sph_simd_dfsph.c), which call the per-particle functions here for
 * a particle whose list overflowed.
 *
 * Per substep (sph_pipeline_compose has the order):
 *   factor pass       alpha_i (section 3.1), a_i = g
 *   force passes      viscosity, surface tension, adhesion add to a_i
 *   divergence solve  dt from the limits, then v made divergence-free (section 3.1)
 *   density solve     v* = v + dt a, then v* corrected until the predicted
 *                     density is rho0 (section 3.2), then x += dt v*
 *
 * Notation. Both solves use the same pressure velocity change, the
 * symmetric SPH pressure gradient with kappa in the place of p / rho
 * (section 3, "we use p_i = kappa_i rho_i"):
 *   dv_i = -dt sum_j m (kappa_i/rho_i + kappa_j/rho_j) grad W_ij
 *          -dt sum_b psi_b (kappa_i/rho_i) grad W_ib                    (1)
 * We store k_i = kappa_i / rho_i (units of p / rho^2), so (1) needs no
 * division. Keeping only kappa_i and asking that the density change it
 * causes cancels the source s_i gives the paper's stiffness
 *   kappa_i = s_i alpha_i / dt^2,  alpha_i = rho_i / (|sum_j m grad W_ij +
 *             sum_b psi_b grad W_ib|^2 + sum_j |m grad W_ij|^2)
 * (section 3.1; the boundary samples join the first sum, as in the
 * Akinci-boundary DFSPH of SPlisHSPlasH), i.e. k_i = s_i factor_i / dt^2 with
 * factor_i = alpha_i / rho_i. Density solve: s_i = rho*_i - rho0;
 * divergence solve: s_i = dt D rho_i / Dt, so k_i = (D rho_i / Dt) factor_i / dt.
 *
 * The one boundary term (1) uses (kappa_i/rho_i) alone, no mirrored
 * kappa_b: it is the term that matches the boundary's share of the density
 * rate, as in the WCSPH pressure pass (sph_passes_scalar.c), and alpha_i
 * above was derived with it.
 *
 * Rigid bodies (two-way, Akinci et al. 2012 section 4): every
 * fluid-boundary term is in the three functions marked "BOUNDARY" below
 * (gradient sum, density rate, pressure velocity change). A body's samples
 * move with it (the body samples pass re-poses them each substep), so the
 * density rate uses v_i - v_b; and every velocity change (1) gives a fluid
 * particle from a body sample comes back to that body as the opposite
 * impulse, -m dv_i(b), booked as the force -m dv_i(b) / dt over the substep
 * (boundary_pressure_dv). Both solves and the warm start count: each is a
 * velocity change the fluid really receives in this substep, and the
 * driver moves the body by sub_force dt with the same dt, so fluid plus
 * body momentum changes by gravity only (tests/test_bodies.c measures it).
 * The body's pose and velocity are those at the start of the substep
 * throughout the solves (an explicit, "weak" coupling: the body moves after
 * the fluid's solve, as SPlisHSPlasH's DFSPH couples bodies through forces;
 * Gissler et al. 2019 solve them together, which we do not). */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

/* Particles with fewer neighbours (fluid and boundary, self included) are at
 * a free surface or a splash: the divergence solve gives them no source, as
 * SPlisHSPlasH's DFSPH does (its thresholds, for a support of about two
 * spacings, which is ours). */
#define DFSPH_MIN_NEIGHBORS_2D SPH_DFSPH_MIN_NEIGHBORS_2D /* 7, src/sph_formulas.h */
#define DFSPH_MIN_NEIGHBORS_3D SPH_DFSPH_MIN_NEIGHBORS_3D /* 20 */
/* Bender & Koschier 2015, Algorithms 2 and 3: at least two density
 * iterations and one divergence iteration. */
#define DFSPH_MIN_DENSITY_ITERATIONS SPH_DFSPH_MIN_DENSITY_ITERATIONS
#define DFSPH_MIN_DIVERGENCE_ITERATIONS SPH_DFSPH_MIN_DIVERGENCE_ITERATIONS
/* Most a particle may move in one substep, in spacings. The CFL limit sets
 * dt from the speeds before the solve; in a pathological start (coincident
 * particles, overlapping blocks: density far above rho0) the solve itself
 * can give speeds that would carry a particle through a wall in one
 * substep, where WCSPH's CFL (c0 in it) never moves one more than
 * cfl_factor spacings. Such particles are slowed to this (counted in
 * stats.speed_clamped); ordinary flows never reach it (the dam break of
 * tests/test_solver.c counts none). */
#define DFSPH_MAX_STEP SPH_DFSPH_MAX_STEP /* 0.5 */
/* Most density, as a share of rho0, one density solve removes from a
 * particle (our addition, not the paper's). The paper's solve removes any
 * error in one substep. A block compressed everywhere can only relax by
 * expanding from its free sides: taking a share c off the density of a
 * block L wide in one substep moves its far edge about c L in that
 * substep. Above DFSPH_MAX_STEP spacings the displacement guard cuts those
 * speeds, the velocities the solve converged with are no longer the ones
 * the particles get, and the next solves (from jammed particles, more
 * pressure every iteration up to the cap) throw particles through the
 * walls. Measured on the stability suite's overlapping blocks (rho = 2 rho0
 * in a block 15 spacings from a corner), with the cap as a share of rho_i:
 * 0.2 (the earlier cap) put a particle 6 spacings through the floor in the
 * first frame and 46 m below it by frame 90; 0.05 (0.75 spacings a
 * substep) 2 spacings through in the first frame; 0.03, 0.02 and 0.01 kept
 * every particle in the tank. As a share of rho0, 0.05 here (0.025 of a
 * 2 rho0 particle's density: 0.4 spacings a substep for that block; 0.07
 * also passes) keeps the block in the tank and relaxes it to under 2 % in
 * about 15 frames, while a particle up to 5 % over rho0 (every ordinary
 * flow: the dam break's worst is about 2 %) still gets the paper's full
 * correction in one solve. A share of rho_i small enough for the block,
 * 0.02, also cut the dam break's impact peaks and set off the displacement
 * guard once in its splash (tests/test_solver.c asserts it never acts). */
#define DFSPH_MAX_CORRECTION SPH_DFSPH_MAX_CORRECTION /* 0.05, shared with cl/sph_dfsph.cl */
/* ... or, where that is more, this share of rho_i itself: a dense clump
 * (300 particles in one cell, 25 rho0) would need about 480 substeps at
 * 0.05 rho0 a solve, and measured, it pushed a particle through its wall
 * in frame 14; at 2 % of rho_i (about 160 substeps) it stays in. A clump is a few
 * spacings across, so c L stays far below DFSPH_MAX_STEP; between 1 and
 * 2.5 rho0 (the overlapping blocks) the 0.05 rho0 above is the larger. */
#define DFSPH_MAX_CORRECTION_SHARE SPH_DFSPH_MAX_CORRECTION_SHARE /* 0.02 */
/* share of the last substep's pressure the density solve starts from */
#define DFSPH_WARM_START SPH_DFSPH_WARM_START /* 0.5 */

/* ---- BOUNDARY: every fluid-boundary term of the solver ---------------- */

/* sum_b psi_b grad W_ib, added to g[]: the boundary's share of the first sum
 * in alpha_i. Boundary samples have no alpha of their own. */
static void boundary_grad_sum(const sph_world *w, const float *xi, float g[3])
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h;
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
        const float s = w->bpsi[j] * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
        for (size_t k = 0; k < d; ++k) g[k] += s * dx[k];
    });
}

/* sum_b psi_b (v_i - v_b) . grad W_ib: the boundary's share of D rho_i / Dt
 * (Akinci et al. 2012, eq. 4 differentiated in time); v_b is 0 for static
 * samples and the body's point velocity for a body's. Adds to *nbrs the
 * samples within the support. */
static float boundary_density_rate(const sph_world *w, const float *xi, const float *vi, uint32_t *nbrs)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h;
    float rate = 0.0f;
    uint32_t count = 0;
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
        const float s = w->bpsi[j] * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
        float dot = 0.0f;
        const float *vb = w->bv + d * j;
        for (size_t k = 0; k < d; ++k) dot += (vi[k] - vb[k]) * dx[k];
        rate += s * dot;
        ++count;
    });
    *nbrs += count;
    return rate;
}

/* The boundary part of (1): dv_i -= dt sum_b psi_b k_i grad W_ib, added to
 * dv[] (ki_dt = dt k_i). With bodies, the reaction on sample b's body is the
 * opposite impulse -m dv_i(b) spread over the substep as the force
 * F_b = -m dv_i(b) / dt = m psi_b k_i grad W_ib: no dt in it, so the
 * iterations' forces add up to the substep's mean force however many there
 * are (Newton's third law, Akinci et al. 2012 eq. 13-14). It is summed per
 * sample in w->dfsph_bforce (over both solves, particles in ascending
 * index) and booked into the bodies once, by sph_bodies_book_reaction: the order
 * cl/sph_dfsph.cl (dfsph_body_reaction) reproduces, so the two backends'
 * body forces are bitwise the same. */
static void boundary_pressure_dv(sph_world *w, const float *xi, float ki, float ki_dt, int book, float dv[3])
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass;
    const int bodies = book && w->body_live != 0;
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
        const float grad = sph_kernel_grad_factor(&w->kern, sqrtf(r2));
        const float g = w->bpsi[j] * grad;
        const float s = -ki_dt * w->bpsi[j] * grad; /* this order, as cl/sph_dfsph.cl: bitwise parity */
        for (size_t k = 0; k < d; ++k) dv[k] += s * dx[k];
        if (bodies && w->bbody[j] >= 0) { /* dx = x_i - x_b */
            const float c = sph_dfsph_body_reaction(m, ki, g);
            float *f = w->dfsph_bforce + d * j;
            for (size_t k = 0; k < d; ++k) f[k] += c * dx[k];
        }
    });
}

/* Zeroes the per-sample reaction sums (the start of a substep's solves). */
static void clear_body_reaction(sph_world *w)
{
    if (w->body_live) memset(w->dfsph_bforce, 0, (size_t)w->nb * sph_dim(w) * sizeof(float));
}

/* ---- fluid terms ------------------------------------------------------- */

/* D rho_i / Dt = sum_j m (v_i - v_j) . grad W_ij + the boundary's share
 * (the SPH continuity equation the paper's solves are built on). */
float sph_dfsph_density_rate_one(const sph_world *w, uint32_t i, uint32_t *out_nbrs)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass;
    const float *xi = w->x + d * i, *vi = w->v + d * i;
    float rate = 0.0f;
    uint32_t nbrs = 0;
    SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
        const float s = m * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
        const float *vj = w->v + d * j;
        float dot = 0.0f;
        for (size_t k = 0; k < d; ++k) dot += (vi[k] - vj[k]) * dx[k];
        rate += s * dot;
        ++nbrs;
    });
    rate += boundary_density_rate(w, xi, vi, &nbrs);
    *out_nbrs = nbrs;
    return rate;
}

/* Applies (1) with the current w->dfsph_k to particle i's v; with book, the
 * body samples' reaction is summed too. Reads only x and k. */
void sph_dfsph_pressure_dv_one(sph_world *w, uint32_t i, float dt, int book)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass;
    const float *kk = w->dfsph_k;
    const float *xi = w->x + d * i;
    const float ki = kk[i];
    float dv[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
        const float ksum = ki + kk[j];
        if (ksum != 0.0f) {
            const float s = -dt * m * ksum * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
            for (size_t k = 0; k < d; ++k) dv[k] += s * dx[k];
        }
    });
    if (ki != 0.0f) boundary_pressure_dv(w, xi, ki, dt * ki, book, dv);
    for (size_t k = 0; k < d; ++k) w->v[d * i + k] += dv[k];
}

/* (1) for every particle. It reads only k, so updating v in place is the
 * same as a separate pass. */
static void apply_pressure_dv(sph_world *w, float dt)
{
    for (uint32_t i = 0; i < w->n; ++i) sph_dfsph_pressure_dv_one(w, i, dt, 1);
}

/* The largest k = kappa / rho (p / rho^2) a particle takes: p <= rho0 u^2
 * with u the speed guard (def.max_speed, default the WCSPH c0), the
 * pressure of an impact at that speed. Never reached by a solve that can
 * converge; it keeps one that cannot (200 particles at one point: the
 * kernel gradient vanishes between them, so no pressure separates them)
 * from growing k without bound until it overflows (measured: 4e34 after 47
 * frames, then NaN). Our addition, not the paper's. */
static float pressure_cap(const sph_world *w) { return sph_dfsph_pressure_cap(w->max_speed, w->rho0); }

/* ---- the passes --------------------------------------------------------- */

/* alpha_i / rho_i (section 3.1; see the top of this file) and a_i = g, the
 * first non-pressure acceleration: the force passes that follow add to a. */
void sph_dfsph_factor_one(sph_world *w, uint32_t i)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass;
    const float *xi = w->x + d * i;
    float g[3] = {0.0f, 0.0f, 0.0f}, sq = 0.0f;
    SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
        const float s = m * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
        for (size_t k = 0; k < d; ++k) {
            g[k] += s * dx[k];
            sq += s * s * dx[k] * dx[k];
        }
    });
    boundary_grad_sum(w, xi, g);
    float den = sq;
    for (size_t k = 0; k < d; ++k) den += g[k] * g[k];
    /* below eps the particle has (almost) no neighbours: no pressure */
    w->dfsph_factor[i] = sph_dfsph_factor(den, sph_dfsph_factor_eps(w->rho0, w->h));
    memcpy(w->a + d * i, w->def.gravity, d * sizeof(float));
}

void sph_pass_dfsph_factor(sph_world *w, sph_substep_info *info)
{
    (void)info;
    for (uint32_t i = 0; i < w->n; ++i) sph_dfsph_factor_one(w, i);
}

/* Divergence sources s_i = D rho_i / Dt, clamped to compression (>= 0) and
 * 0 for particles with too few neighbours; returns mean(s) dt / rho0. */
static float divergence_sources(sph_world *w, float dt)
{
    const uint32_t min_nbrs = w->dim == 3 ? DFSPH_MIN_NEIGHBORS_3D : DFSPH_MIN_NEIGHBORS_2D;
    double sum = 0.0;
    for (uint32_t i = 0; i < w->n; ++i) {
        uint32_t nbrs = 0;
        const float rate = sph_dfsph_density_rate_one(w, i, &nbrs);
        const float s = sph_dfsph_divergence_source(rate, nbrs, min_nbrs); /* expansion, surface, NaN: 0 */
        w->dfsph_src[i] = s;
        sum += (double)s;
    }
    return w->n ? (float)(sum / (double)w->n * (double)dt / (double)w->rho0) : 0.0f;
}

/* This substep's dt from the limits (sph_timestep.c: CFL on the flow speed,
 * no speed of sound, and the force and viscous limits on the non-pressure
 * accelerations), then the divergence-free solve (Bender & Koschier 2015,
 * Algorithm 3): iterate k_i = (D rho_i / Dt) factor_i / dt and (1) until
 * mean dt (D rho / Dt) / rho0 <= def.solver_divergence_tolerance. */
void sph_pass_divergence_solve(sph_world *w, sph_substep_info *info)
{
    const float dt = sph_host_substep_dt(w, info); /* sets w->substep_dt */
    const float tol = w->def.solver_divergence_tolerance, inv_dt = 1.0f / dt, k_max = pressure_cap(w);
    const uint32_t max_it = w->def.solver_max_iterations;
    const uint32_t min_it =
        max_it < DFSPH_MIN_DIVERGENCE_ITERATIONS ? max_it : DFSPH_MIN_DIVERGENCE_ITERATIONS;
    clear_body_reaction(w);
    float err = divergence_sources(w, dt);
    uint32_t it = 0;
    while ((err > tol || it < min_it) && it < max_it) {
        for (uint32_t i = 0; i < w->n; ++i)
            w->dfsph_k[i] = sph_dfsph_divergence_k(w->dfsph_src[i], w->dfsph_factor[i], inv_dt, k_max);
        apply_pressure_dv(w, dt);
        err = divergence_sources(w, dt);
        ++it;
    }
    info->divergence_iterations += it;
    info->divergence_solve_error = err;
    if (err > tol) info->unconverged++;
}

/* Density sources s_i = rho*_i - rho0 with rho*_i = rho_i + dt D rho_i / Dt
 * the density the predicted velocities would give after dt (Bender &
 * Koschier 2015, section 3.2); where rho_i is more than the larger of
 * DFSPH_MAX_CORRECTION rho0 and DFSPH_MAX_CORRECTION_SHARE rho_i above
 * rho0, the target is that much below rho_i instead. Clamped to compression (a free surface is
 * below rho0 and needs no pull; allowing negative sources in this Jacobi
 * iteration was measured to oscillate and explode a settled tank). Returns
 * mean(s) / rho0. */
static float density_sources(sph_world *w, float dt)
{
    double sum = 0.0;
    for (uint32_t i = 0; i < w->n; ++i) {
        uint32_t nbrs = 0;
        /* the target: rho0, or at most the larger cap below rho_i; expansion
         * (or NaN: the advect step reports it) gives 0 */
        const float s =
            sph_dfsph_density_source(w->rho[i], sph_dfsph_density_rate_one(w, i, &nbrs), dt, w->rho0);
        w->dfsph_src[i] = s;
        sum += (double)s;
    }
    return w->n ? (float)(sum / (double)w->n / (double)w->rho0) : 0.0f;
}

/* One particle's advection at the end of the density solve: the
 * displacement guard (DFSPH_MAX_STEP), then the WCSPH integrate pass's step
 * with a = 0 (v already holds v*: the step only moves), its speed guard and
 * wall collision (book: the bodies' reaction, or NULL), and p = K rho^2,
 * the next substep's warm start. Returns how many guards slowed it;
 * *out_v2 = |v|^2 before the collision. */
uint32_t sph_dfsph_advect_one(sph_world *w, uint32_t i, float dt, sph_wall_near near, sph_world *book,
                              float *out_v2)
{
    static const float zero[3] = {0.0f, 0.0f, 0.0f};
    const size_t d = sph_dim(w);
    const float step_max = DFSPH_MAX_STEP * w->dx;
    float *x = w->x + d * i, *v = w->v + d * i;
    float v2 = 0.0f;
    uint32_t clamped = 0;
    for (size_t k = 0; k < d; ++k) v2 += v[k] * v[k];
    const float s = sph_dfsph_step_scale(v2, dt, step_max);
    if (s > 0.0f) {
        for (size_t k = 0; k < d; ++k) v[k] *= s;
        ++clamped;
    }
    clamped += (uint32_t)sph_integrate_particle(w, x, v, zero, sph_xsph_of(w, i), near, dt, out_v2, book);
    w->p[i] = w->dfsph_ksum[i] * w->rho[i] * w->rho[i];
    return clamped;
}

/* v* = v + dt a (the non-pressure accelerations), the constant-density
 * solve (Bender & Koschier 2015, Algorithm 2), then x += dt v*.
 *
 * Warm start (Bender & Koschier 2017, TVCG, warm-starts both solves; here
 * only the density solve): half the pressure the last substep's solve ended
 * with, p_i = rho_i^2 K_i (K_i = sum of k_i over its iterations, kept in
 * w->p and sorted with the particles), is applied first, so a settled fluid
 * starts each solve nearer its answer. Half, as SPlisHSPlasH's DFSPH does:
 * the sources are clamped to compression, so K only grows within a solve,
 * and the halving is how pressure that is no longer needed decays. Then
 * iterate k_i = (rho*_i - rho0) factor_i / dt^2, K_i += k_i, (1) with k,
 * until mean compression <= def.solver_density_tolerance (at least twice).
 *
 * The advection is that of the WCSPH integrate pass (the same per-particle
 * function): speed guard, wall collision, domain check. */
void sph_pass_density_solve(sph_world *w, sph_substep_info *info)
{
    const size_t d = sph_dim(w);
    const float dt = w->substep_dt; /* chosen by the divergence solve pass */
    int warm = 0;
    for (uint32_t i = 0; i < w->n; ++i) {
        for (size_t k = 0; k < d; ++k) w->v[d * i + k] += dt * w->a[d * i + k];
        const float rho = w->rho[i], p = w->p[i];
        const float k0 = sph_dfsph_warm_k(p, rho, w->dfsph_factor[i]); /* DFSPH_WARM_START p / rho^2 */
        w->dfsph_ksum[i] = k0;
        w->dfsph_k[i] = k0;
        warm |= k0 > 0.0f;
    }
    if (warm) apply_pressure_dv(w, dt);
    const float tol = w->def.solver_density_tolerance, inv_dt2 = 1.0f / (dt * dt), k_max = pressure_cap(w);
    const uint32_t max_it = w->def.solver_max_iterations;
    const uint32_t min_it = max_it < DFSPH_MIN_DENSITY_ITERATIONS ? max_it : DFSPH_MIN_DENSITY_ITERATIONS;
    float err = density_sources(w, dt);
    uint32_t it = 0;
    while ((err > tol || it < min_it) && it < max_it) {
        for (uint32_t i = 0; i < w->n; ++i) {
            const float K =
                sph_dfsph_density_ksum(w->dfsph_ksum[i], w->dfsph_src[i], w->dfsph_factor[i], inv_dt2, k_max);
            w->dfsph_k[i] = K - w->dfsph_ksum[i];
            w->dfsph_ksum[i] = K;
        }
        apply_pressure_dv(w, dt);
        err = density_sources(w, dt);
        ++it;
    }
    info->density_iterations += it;
    info->density_solve_error = err;
    if (err > tol) info->unconverged++;
    sph_bodies_book_reaction(w);

    /* advect: v already holds v* */
    int out = 0;
    float vmax2 = 0.0f;
    uint32_t clamped = 0;
    for (uint32_t i = 0; i < w->n; ++i) {
        float *x = w->x + d * i, v2;
        clamped += sph_dfsph_advect_one(w, i, dt, sph_wall_near_flag(w, i), w, &v2);
        if (v2 > vmax2) vmax2 = v2;
        if (!sph_all_finite(x, d) || !isfinite(v2)) info->nonfinite = 1;
        const int inside = sph_domain_keep(w, x);
        w->slot_map[i] = inside ? 0u : UINT32_MAX;
        out |= !inside;
    }
    info->max_speed = sqrtf(vmax2);
    info->speed_clamped += clamped;
    if (info->nonfinite) return; /* the driver restores the saved state */
    if (out) w->stats.removed_out_of_domain += sph_particles_compact(w);
}
