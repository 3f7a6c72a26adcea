/* SPDX-License-Identifier: MIT */
/* The frame-rate pressure solver SPH_SOLVER_PBF: Position Based Fluids after
 * Macklin & Mueller 2013, "Position Based Fluids" (ACM TOG 32(4)), with
 * static walls and bodies as Akinci et al. 2012 boundary samples (psi_b).
 * Scalar reference passes; the SIMD backend has its own solve over its
 * neighbour lists (sph_simd_pbf.c) and shares the other two.
 *
 * Per substep (sph_pipeline_compose has the order):
 *   predict   dt (flow-speed Courant number, no speed of sound), v += dt g,
 *             p* = x + dt v with the displacement limit and the wall test
 *   sort, body samples, density   on the predicted positions (the SIMD
 *             path builds its neighbour lists here, once per substep)
 *   solve     def.pbf_iterations Jacobi passes of the density constraint
 *             over the pairs found at p*: lambda_i, then dp_i, x += dp,
 *             v += dp / dt (the velocity from the position change)
 *   forces    viscosity, surface tension, adhesion and body drag, the
 *             existing passes, evaluated at the solved positions
 *   apply     v += dt a (and the XSPH blend), the wall collision, the
 *             solve's reaction into the bodies, the domain check
 * Evaluating the non-pressure forces after the solve and applying them at
 * the end of the substep is the same splitting as the paper's (forces, then
 * prediction): the forces at x_{n+1} are the next substep's first forces.
 *
 * The constraint (paper eq. 1-2, 8-12, with masses and boundary volumes):
 *   C_i = rho_i / rho0 - 1,  rho_i = sum_j m W_ij + sum_b psi_b W_ib
 *         (clamped at 0 with def.clamp_negative_pressure: a free surface
 *         does not pull)
 *   grad_i C_i = sum_j V grad W_ij + sum_b (psi_b / rho0) grad W_ib,
 *   grad_j C_i = -V grad W_ij,  V = m / rho0
 *   lambda_i = -C_i / (|grad_i C_i|^2 + sum_j |grad_j C_i|^2 + eps)
 *   dp_i = sum_j (lambda_i + lambda_j + s_corr_ij) V grad W_ij
 *          + (lambda_i + lambda_b) sum_b (psi_b / rho0) grad W_ib
 *   s_corr_ij = -k (W_ij / W(0.2 h))^4 (paper eq. 13, n = 4, dq = 0.2 h)
 * with lambda_b = lambda_i: a sample has no constraint of its own, so
 * the projection's own term would be lambda_i alone, but then the wall
 * pushes half as hard as fluid does and the fluid settles into it
 * (measured, 2D tank 40 x 10 at 2 cm, 3 s: depth -2.6 % and the lowest
 * particle 0.24 spacings above the wall surface, against -1.0 % and 0.38
 * spacings mirrored; WCSPH's tank: -1.2 %, 0.37). The WCSPH pass keeps the
 * single term because the mirrored force injected energy at impacts; a
 * position projection conserves no energy to begin with (the dam breaks
 * of docs/notes.md run alike). eps and k are given as shares of the rest
 * lattice's denominator (sph_pbf_init), so they mean the same at every
 * spacing.
 *
 * Bodies: each dp_i a body sample b causes is a velocity change dp_ib / dt
 * of the particle, so the body gets the opposite impulse -m dp_ib / dt,
 * booked as the force -m dp_ib / dt^2 over the substep (summed per sample
 * in w->dfsph_bforce, booked once in the apply pass after the body forces
 * pass has cleared and filled the bodies' substep forces): fluid plus body
 * momentum changes by gravity only (tests/test_pbf.c). */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

/* W(0.2 h): the reference distance of s_corr (paper: dq in 0.1 .. 0.3 h). */
#define PBF_SCORR_DQ 0.2f
/* The boundary term's multiplier: lambda_i + lambda_b with lambda_b =
 * lambda_i (a sample mirrors the particle's multiplier, as pressure
 * mirroring does for p; see the top of this file). */
#define PBF_BMIRROR SPH_PBF_BMIRROR

void sph_pbf_init(sph_world *w)
{
    const sph_kernel_coeffs *k = &w->kern;
    const float dx = w->dx, vol = w->mass / w->rho0;
    const int reach = (int)(w->h / dx) + 1, zr = w->dim == 3 ? reach : 0;
    double g2 = 0.0, lap = 0.0;
    for (int z = -zr; z <= zr; ++z)
        for (int y = -reach; y <= reach; ++y)
            for (int x = -reach; x <= reach; ++x) {
                const float r = dx * sqrtf((float)(x * x + y * y + z * z));
                if (r <= 0.0f || r >= w->h) continue;
                const double g = (double)(vol * sph_kernel_grad_factor(k, r) * r);
                g2 += g * g; /* |grad_j C_i|^2; sum_j grad W_ij is 0 on the lattice */
                lap += (double)(vol * sph_kernel_visc_lap(k, r));
            }
    w->pbf_denom0 = (float)g2;
    w->pbf_eps = w->def.pbf_relaxation * (float)g2;
    w->pbf_scorr_k = g2 > 0.0 ? w->def.pbf_scorr / (float)g2 : 0.0f;
    const float wq = sph_kernel_w(k, PBF_SCORR_DQ * PBF_SCORR_DQ * w->h * w->h);
    w->pbf_scorr_inv_w = wq > 0.0f ? 1.0f / wq : 0.0f;
    w->visc_lap0 = (float)lap;
    w->visc_scale = 1.0f;
}

/* Whether the force passes' accelerations limit the substep (the force
 * limit, Monaghan 1992): surface tension, adhesion and bodies' drag are
 * explicit forces; viscosity alone is not, as the substep caps it
 * (visc_scale below: dt |a_visc| <= 0.5 |v_j - v_i|), so its acceleration
 * limited dt to about 0.125 dx / |v_j - v_i|, a Courant number of 1/8 on
 * the velocity jumps of an impact: dam2d 16k at pbf_courant 3 took 10.5
 * substeps a frame instead of 5 (docs/notes.md). */
int sph_pbf_force_limited(const sph_world *w)
{
    return w->body_live || (w->def.effects & (SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION)) != 0;
}

/* Chebyshev semi-iterative acceleration (Wang 2015, eq. 12 with the
 * delay S = 1): omega_1 = 1, omega_2 = 2 / (2 - rho^2), omega_{k+1} =
 * 4 / (4 - rho^2 omega_k), and each iteration's multipliers
 * l_{k+1} = omega_{k+1} (l^_{k+1} - l_{k-1}) + l_{k-1}. Wang applies it to
 * positions; on the multipliers it keeps the clamp l <= 0 exact and adds one
 * array. it counts from 0 (the first iteration, plain Jacobi). */
float sph_pbf_omega_next(const sph_world *w, uint32_t it, float prev)
{
    const float r2 = w->def.pbf_chebyshev * w->def.pbf_chebyshev;
    if (!(r2 > 0.0f) || it == 0) return 1.0f;
    if (it == 1) return 2.0f / (2.0f - r2);
    return 4.0f / (4.0f - r2 * prev);
}

/* The Jacobi iterations of this substep: the budget's choice, else the
 * def's, twice that when the coarse projection is on but could not run
 * (sph_pbf_coarse_solve says why): the def's count is chosen with it. */
uint32_t sph_pbf_iterations(const sph_world *w)
{
    if (w->budget_iterations) return w->budget_iterations;
    return w->coarse.skipped ? 2u * w->def.pbf_iterations : w->def.pbf_iterations;
}

/* ---- predict -------------------------------------------------------------- */

/* Substeps this step may still take under a fixed count (def.substeps or
 * the budget's choice), or 0 when adaptive. */
static uint32_t planned_substeps_left(const sph_world *w)
{
    uint32_t n = w->def.substeps;
    if (w->budget_substeps && (n == 0 || w->budget_substeps < n)) n = w->budget_substeps;
    if (n == 0) return 0;
    const uint32_t done = w->def.max_substeps - w->substeps_left;
    return n > done ? n - done : 1u;
}

float sph_pbf_substep_dt(sph_world *w, float vmax2)
{
    if (w->body_vmax2 > vmax2) vmax2 = w->body_vmax2;
    /* the force limit sees gravity and the last substep's force passes, and
     * only when an explicit force is on (sph_pbf_force_limited): gravity
     * alone is exact in the prediction, and its limit, 0.25 sqrt(dx / g),
     * took 3 substeps a frame at 16k where the flow asks for 2 */
    const float *gv = w->def.gravity;
    const float gravity = sqrtf(gv[0] * gv[0] + gv[1] * gv[1] + gv[2] * gv[2]);
    float g = 0.0f;
    if (sph_pbf_force_limited(w)) g = w->pbf_amax > gravity ? w->pbf_amax : gravity;
    const uint32_t fixed = planned_substeps_left(w);
    float dt;
    if (fixed && w->def.substeps) {
        dt = w->step_remaining / (float)fixed; /* a fixed count: no limit but the displacement one */
    } else {
        dt = sph_substep_dt(w, sqrtf(vmax2), g);
        /* gravity alone: at most a spacing of free fall a substep (g dt^2 <=
         * dx, spread evenly over the rest of the step; never binding at
         * 9.81 m/s^2 from 2.8 mm spacing up, but at 1000 m/s^2 a 1/60 s
         * substep fell 2.8 m and crossed a two-layer floor) */
        if (!(g > 0.0f) && gravity > 0.0f) {
            const float fall = sqrtf(w->dx / gravity);
            if (dt > fall) {
                const float k = ceilf(w->step_remaining / fall - 1e-4f);
                dt = w->step_remaining / (k > 1.0f ? k : 1.0f);
            }
        }
        /* a budget allows fewer substeps than the flow asks for: take them;
         * the displacement limit (sph_pbf_max_step) slows what would move
         * more than SPH_PBF_BUDGET_COURANT_STRETCH times pbf_courant
         * spacings, and counts it. (Stretching the Courant number by that
         * instead, 64k's 10 m/s spray took the 40 ms budget to 2 substeps
         * a frame and 58 ms.) */
        if (fixed && dt * (float)fixed < w->step_remaining) dt = w->step_remaining / (float)fixed;
    }
    if (dt > w->step_remaining) dt = w->step_remaining;
    w->substep_dt = dt;
    /* Explicit viscosity is stable for dt nu sum_j V L_ij < 1 (a
     * checkerboard mode gains a factor 1 - 2 dt nu S otherwise); PBF's
     * substeps are far longer than WCSPH's, so the viscosity is capped at
     * the non-oscillating 0.5 of that (a fully smoothed velocity per
     * substep) instead of shortening the substep: the viscous time step
     * limit (Morris et al. 1997) would take 18 substeps a frame at 64k. */
    const float nu_dt = w->nu * dt * w->visc_lap0;
    w->visc_scale = nu_dt > 0.5f ? 0.5f / nu_dt : 1.0f;
    return dt;
}

/* The share of a move whose height over a wall's samples is delta and
 * changes by sn that keeps it in front: 1 when it does not head
 * in (sn >= 0) or ends at least half of min(delta, 1/2 spacing) in front,
 * else cut there; 0 when delta <= 0 (at or past them: no move deeper). */
static float plane_cut(float delta, float sn, float dx)
{
    if (!(sn < 0.0f)) return 1.0f;
    if (!(delta > 0.0f)) return 0.0f;
    const float keep = 0.5f * (delta < 0.5f * dx ? delta : 0.5f * dx);
    if (delta + sn >= keep) return 1.0f;
    const float t = (delta - keep) / -sn;
    return t > 0.0f ? t : 0.0f;
}

/* The share of a move from x (pressed against a wall: within 3/4 spacing
 * of a sample) that keeps it in front of the wall's outer samples. The
 * wall's normal n is fitted to the samples within h: the least principal
 * axis of their covariance about their centroid c (weights (1 - r^2 /
 * h^2)^2; 8 power iterations of tr(C) I - C from x - c, so only products
 * and sums: the OpenCL kernel rounds alike). x's height over the wall is
 * (x - c).n less the samples' spread along n, and plane_cut does the rest
 * (with it <= 0 no move goes deeper: the collision, pushing radially from
 * each sample, pushed such a particle on through a two-layer floor at 1 mm
 * spacing). Without it a particle near the middle of a face of a
 * one-sample 3D wall (0.71 spacing from its four samples) could cross it:
 * crossing there brings it no closer to any sample than the 2 % the
 * distance rule of sph_pbf_wall_walk asks (the 3D jet of test_pbf, 1 to 15
 * of 125 through the wall with the coarse projection on). 1 when the
 * samples are not flat (a corner: the least axis' variance over 0.35 of
 * the total, faded from 0.25; two layers within h give about 0.16) or the
 * move does not head into the wall. */
static float wall_plane_share(const sph_world *w, const float *x, const float *step, int dim)
{
    dim = dim == 3 ? 3 : 2;
    const float h2 = w->h * w->h, inv_h2 = 1.0f / h2;
    const float p0[3] = {x[0], x[1], dim == 3 ? x[2] : 0.0f};
    float ws = 0.0f, c[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p0, h2, {
        (void)j;
        const float q = 1.0f - r2 * inv_h2;
        const float wt = q * q;
        ws += wt;
        for (int k = 0; k < dim; ++k) c[k] += wt * dx[k]; /* offsets x - x_j */
    });
    if (!(ws > 0.0f)) return 1.0f;
    for (int k = 0; k < dim; ++k) c[k] /= ws; /* x - centroid */
    float cv[3][3] = {{0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.0f}};
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p0, h2, {
        (void)j;
        const float q = 1.0f - r2 * inv_h2;
        const float wt = q * q;
        float e[3];
        for (int k = 0; k < 3; ++k) e[k] = k < dim ? dx[k] - c[k] : 0.0f; /* centroid - x_j */
        for (int a = 0; a < dim; ++a)
            for (int b = 0; b < dim; ++b) cv[a][b] += wt * e[a] * e[b];
    });
    float tr = 0.0f;
    for (int k = 0; k < dim; ++k) tr += cv[k][k];
    if (!(tr > 0.0f)) return 1.0f;
    float n[3] = {c[0], c[1], dim == 3 ? c[2] : 0.0f}, n2 = 0.0f;
    for (int k = 0; k < dim; ++k) n2 += n[k] * n[k];
    if (!(n2 > 0.0f)) return 1.0f;
    for (int it = 0; it < 8; ++it) {
        float m[3] = {0.0f, 0.0f, 0.0f}, l2 = 0.0f;
        for (int a = 0; a < dim; ++a) {
            m[a] = tr * n[a];
            for (int b = 0; b < dim; ++b) m[a] -= cv[a][b] * n[b];
            l2 += m[a] * m[a];
        }
        if (!(l2 > 0.0f)) return 1.0f;
        const float inv = 1.0f / sqrtf(l2);
        for (int a = 0; a < dim; ++a) n[a] = m[a] * inv;
    }
    float flat = 0.0f, side = 0.0f, sn = 0.0f;
    for (int a = 0; a < dim; ++a) {
        float cn = 0.0f;
        for (int b = 0; b < dim; ++b) cn += cv[a][b] * n[b];
        flat += n[a] * cn;
        side += c[a] * n[a];
        sn += step[a] * n[a];
    }
    /* how flat: the cut fades out as the least axis' share of the variance
     * goes from 0.25 to 0.35 (a yes or no there, rounding tipped it: the
     * SIMD path's 3D dam with a box drifted 0.1 spacings from the scalar
     * one in 5 frames) */
    const float share = flat / tr;
    if (!(share < 0.35f)) return 1.0f;
    const float fade = share > 0.25f ? (share - 0.25f) * 10.0f : 0.0f;
    /* x's height over the wall along n: the samples' weighted mean height
     * less its spread (the mean alone lies between a thick wall's layers,
     * and a burst went past the outer one; their least over those within h
     * jumped as a sample crossed h, a yes or no rounding tipped); the cut
     * with the wall on either side of x (ta: along n, tb: against it), then
     * x's side trusted fully from a quarter spacing off the samples' plane
     * and blended into the stricter of the two nearer (where the side flips) */
    const float spread = sqrtf(flat / ws); /* the heights' spread: 0 for one layer */
    const float ta = plane_cut(side - spread, sn, w->dx), tb = plane_cut(-side - spread, -sn, w->dx);
    const float sure = fabsf(side) < 0.25f * w->dx ? fabsf(side) / (0.25f * w->dx) : 1.0f;
    const float t = sure * (side >= 0.0f ? ta : tb) + (1.0f - sure) * (ta < tb ? ta : tb);
    return t + (1.0f - t) * fade;
}

/* The continuous wall test of a move from x by step (|step|^2 = len2):
 * the fraction t of it that may be taken (1: all). The move is walked in
 * 0.4 spacings (2D) or 0.2 (3D). From outside the 3/4-spacing margin
 * around the samples (where the apply pass's collision leaves particles)
 * it stops at the first point inside it, which those steps keep on the
 * near side of the wall: the margin is 0.25 spacings thick on each side of
 * a 3D face between 2 x 2 samples, 0.56 in 2D between 2; the collision
 * then removes the velocity into the wall. From inside the margin (a
 * particle pressed against a wall) it stops before the first point closer
 * to a sample than the start: a 20 m/s 3D jet got 4 of 125 particles
 * through the middle of a face in small moves otherwise. Samples can be in
 * reach only when the density pass saw one within h (near_wall), with
 * bodies (their samples move), or when the move is longer than the margin
 * h - 3/4 spacing less what the solve moved the particle since (the apply
 * pass sets near_wall when that was more than a quarter of the margin). So
 * no move crosses a thin wall or a gap between samples. */
float sph_pbf_wall_walk(const sph_world *w, const float *x, const float *step, float len2, int dim,
                        int near_wall, float *plane_share)
{
    if (plane_share) *plane_share = 1.0f;
    /* 3/4 of the margin: the apply pass flags a particle near_wall when the
     * solve moved it more than the other quarter since the density pass */
    const float rc = 0.75f * w->dx, margin = 0.75f * (w->h - rc);
    /* steps short enough that the first point within 3/4 spacing is still
     * on the near side of the wall: that margin is 0.25 spacings thick on
     * each side of a 3D face between 2 x 2 samples, 0.56 in 2D between 2 */
    const float lwalk = (dim == 3 ? 0.2f : 0.4f) * w->dx;
    if (!w->nb || !(len2 > 0.0f) || !(near_wall || w->body_live || !(len2 < margin * margin))) return 1.0f;
    if (sph_pbf_wall_clear(w, x, len2, rc)) return 1.0f; /* the coarse grid's map: no sample in reach */
    /* no sample within rc of the move's box: nothing to walk (most moves
     * away from walls; a few hash lookups instead of one query a step) */
    float lo[3] = {0.0f, 0.0f, 0.0f}, hi[3] = {0.0f, 0.0f, 0.0f};
    for (int k = 0; k < dim; ++k) {
        const float e = x[k] + step[k];
        lo[k] = (e < x[k] ? e : x[k]) - rc;
        hi[k] = (e < x[k] ? x[k] : e) + rc;
    }
    if (!sph_grid_any_in_box(&w->bgrid, lo, hi)) return 1.0f;
    /* where the move starts: inside the margin already (pressed against a
     * wall), any move that brings it closer to a sample may take it through
     * the thin middle of the margin, so such a particle may only move where
     * it gets no closer; outside, a move shorter than the walk's step
     * cannot reach that middle. Each query also gives the nearest sample
     * within h, and the walk skips the points that are provably farther
     * than the limit from every sample (the same points are stopped at as
     * with a query at each: no sample is nearer a point than the nearest
     * to the last query point less the distance between the two). */
    const float h2 = w->h * w->h, rc2 = rc * rc;
    float near2 = h2;
    const float p0[3] = {x[0], x[1], dim == 3 ? x[2] : 0.0f};
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p0, h2, {
        (void)dx;
        (void)j;
        if (r2 < near2) near2 = r2;
    });
    const int inside = near2 < rc2;
    /* inside, also the walls' share of the kernel, S = sum_b psi_b W: no
     * point may raise it past SPH_PBF_WALL_SHARE rho0, or 1.02 times the
     * start's where that is more (a corner), but never past
     * SPH_PBF_WALL_SHARE_MAX rho0. A point between two samples of the outer
     * layer lies half a spacing from each, so the distance rule alone let a
     * particle 0.41 spacings from one sample slip through that gap into a
     * floor (dam2d 64k at one substep a frame, the tank's corner); S is 0.82
     * there and below 0.5 half a spacing in front of the layer (smooth
     * along it, as the kernel is wider than the samples' spacing;
     * tests/test_wall_walk.c) */
    float slim = 0.0f;
    if (inside) {
        float s0 = 0.0f;
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p0, h2, {
            (void)dx;
            s0 += w->bpsi[j] * sph_kernel_w(&w->kern, r2);
        });
        slim = 1.02f * s0;
        if (slim < SPH_PBF_WALL_SHARE * w->rho0) slim = SPH_PBF_WALL_SHARE * w->rho0;
        if (slim > SPH_PBF_WALL_SHARE_MAX * w->rho0) slim = SPH_PBF_WALL_SHARE_MAX * w->rho0;
    }
    /* the plane test (wall_plane_share) for a particle pressed against a
     * wall, faded out over the quarter spacing outside the margin (a yes
     * or no at its edge, rounding tipped it: the SIMD path's 3D dam with a
     * box drifted 0.1 spacings from the scalar one in 5 frames) */
    float tmax = 1.0f;
    const float reach = rc + 0.25f * w->dx;
    if (near2 < reach * reach) {
        const float r0 = sqrtf(near2), wgt = r0 <= rc ? 1.0f : (reach - r0) / (0.25f * w->dx);
        tmax = 1.0f - wgt * (1.0f - wall_plane_share(w, x, step, dim));
    }
    if (plane_share) *plane_share = tmax;
    if (!inside && len2 < lwalk * lwalk) return tmax;
    /* inside: a point counts as closer only 1 % of the distance in, so a
     * particle sliding along the wall (at about the same distance) is not
     * stopped, nor decided by rounding (the SIMD path's lane sums put it a
     * few ulp elsewhere) */
    const float lim2 = inside ? 0.98f * near2 : rc2, lim = sqrtf(lim2);
    const int count = (int)ceilf(sqrtf(len2) / lwalk) > 1 ? (int)ceilf(sqrtf(len2) / lwalk) : 1;
    const float seg = sqrtf(len2) / (float)count, slack = 1e-3f * w->dx;
    float near = sqrtf(near2);
    int from = 0; /* the point near was measured at */
    for (int q = 1; q <= count; ++q) {
        /* provably clear (S has no such bound: inside, every point) */
        if (!inside && (float)(q - from) * seg < near - lim - slack) continue;
        const float t = (float)q / (float)count;
        float p[3] = {x[0], x[1], dim == 3 ? x[2] : 0.0f};
        for (int k = 0; k < dim; ++k) p[k] += t * step[k];
        float m2 = h2, s = 0.0f;
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p, h2, {
            (void)dx;
            if (r2 < m2) m2 = r2;
            if (inside) s += w->bpsi[j] * sph_kernel_w(&w->kern, r2);
        });
        if (m2 < lim2 || s > slim) {
            const float hit = inside ? (float)(q - 1) / (float)count : t;
            return hit < tmax ? hit : tmax;
        }
        near = sqrtf(m2);
        from = q;
    }
    return tmax;
}

/* The longest predicted move: pbf_courant spacings, times
 * SPH_PBF_BUDGET_COURANT_STRETCH while a frame budget sets the substeps,
 * and at least h. */
float sph_pbf_max_step(const sph_world *w)
{
    float l = w->def.pbf_courant * w->dx;
    if (w->budget_substeps) l *= SPH_PBF_BUDGET_COURANT_STRETCH;
    return l > w->h ? l : w->h;
}

/* The step p* = x + dt v of one particle, after the speed guard: cut to one
 * support radius (the displacement limit: a step of h cannot pass a wall
 * one support radius thick, whose far samples then still hold it), and
 * walked in half spacings against the boundary samples when a wall can be
 * in reach (the continuous wall test: the particle stops at the first point
 * within 3/4 spacing of a sample, where the collision takes over, so no
 * step crosses a thin wall or a gap between samples). Returns 1 if either
 * cut the step. The first cut slows v to match (a speed limit); the second
 * leaves v, whose part into the wall the collision then removes. */
int sph_pbf_predict_particle(const sph_world *w, float *x, float *v, float dt, int dim, int near_wall)
{
    float step[3] = {0.0f, 0.0f, 0.0f}, len2 = 0.0f;
    for (int k = 0; k < dim; ++k) {
        step[k] = v[k] * dt;
        len2 += step[k] * step[k];
    }
    int cut = 0;
    const float lmax = sph_pbf_max_step(w);
    if (len2 > lmax * lmax) {
        const float s = lmax / sqrtf(len2);
        for (int k = 0; k < dim; ++k) {
            step[k] *= s;
            v[k] *= s;
        }
        len2 = lmax * lmax;
        cut = 1;
    }
    float plane = 1.0f;
    const float t = sph_pbf_wall_walk(w, x, step, len2, dim, near_wall, &plane);
    if (t < 1.0f) {
        for (int k = 0; k < dim; ++k) step[k] *= t;
        cut = 1;
    }
    /* the plane test's share slows v too (the particle may be outside the
     * collision's reach, which removes the velocity into a wall: left, it
     * grew a substep's g dt at a time, 0.5 m/s in the resting tank of
     * test_pbf) */
    if (plane < 1.0f)
        for (int k = 0; k < dim; ++k) v[k] *= plane;
    for (int k = 0; k < dim; ++k) x[k] += step[k];
    return cut;
}

/* Particles [i0, i1) of the predict pass: v += dt g, the speed guard, the
 * predicted step; returns how many the guard slowed, and adds the steps
 * the wall test cut to *cut. */
uint32_t sph_pbf_predict_range(sph_world *w, uint32_t i0, uint32_t i1, float dt, uint32_t *cut)
{
    const size_t d = sph_dim(w);
    const float vclamp2 = w->max_speed * w->max_speed;
    uint32_t clamped = 0, cuts = 0;
    for (uint32_t i = i0; i < i1; ++i) {
        float *x = w->x + d * i, *v = w->v + d * i;
        float v2 = 0.0f;
        for (size_t k = 0; k < d; ++k) {
            v[k] += w->def.gravity[k] * dt;
            v2 += v[k] * v[k];
        }
        if (v2 > vclamp2) { /* the speed guard, as every solver has it */
            const float s = w->max_speed / sqrtf(v2);
            for (size_t k = 0; k < d; ++k) v[k] *= s;
            ++clamped;
        }
        cuts += (uint32_t)sph_pbf_predict_particle(w, x, v, dt, (int)d, w->near_wall[i]);
    }
    *cut = cuts;
    return clamped;
}

void sph_pass_pbf_predict(sph_world *w, sph_substep_info *info)
{
    const size_t d = sph_dim(w);
    float vmax2 = 0.0f;
    for (uint32_t i = 0; i < w->n; ++i) {
        float v2 = 0.0f;
        for (size_t k = 0; k < d; ++k) v2 += w->v[d * i + k] * w->v[d * i + k];
        if (v2 > vmax2) vmax2 = v2;
    }
    const float dt = sph_pbf_substep_dt(w, vmax2);
    uint32_t cut = 0;
    info->speed_clamped += sph_pbf_predict_range(w, 0, w->n, dt, &cut);
    info->displacement_limited += cut;
}

/* ---- solve ---------------------------------------------------------------- */

/* x_i - x_j for the current positions, the nearest image on periodic axes. */
static inline float pair_dx(const sph_grid *g, const float *xi, const float *xj, int dim, float out[3])
{
    float r2 = 0.0f;
    for (int k = 0; k < dim; ++k) {
        float c = xi[k] - xj[k];
        if (g->periodic) c = sph_min_image(c, g->period[k], g->half_period[k]);
        out[k] = c;
        r2 += c * c;
    }
    return r2;
}

/* s_corr_ij in lambda's units (paper eq. 13). */
static inline float pbf_scorr(const sph_world *w, float r2)
{
    if (w->pbf_scorr_k == 0.0f) return 0.0f;
    const float q = sph_kernel_w(&w->kern, r2) * w->pbf_scorr_inv_w;
    const float q2 = q * q;
    return -w->pbf_scorr_k * q2 * q2;
}

/* rho_i over the pairs found at x0 (the predicted positions the sort and
 * the density pass saw), with distances from the current x, and the step
 * dlambda_i = -C_i / (|grad_i C_i|^2 + sum_j |grad_j C_i|^2 + eps) toward
 * C_i = 0 (paper eq. 11). */
float sph_pbf_dlambda_one(sph_world *w, uint32_t i, float *out_rho)
{
    const int d = (int)sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass, vol = m / w->rho0, inv_rho0 = 1.0f / w->rho0;
    const float *x0 = w->pbf_x0, *xi = w->x + (size_t)d * i;
    float rho = 0.0f, g[3] = {0.0f, 0.0f, 0.0f}, s2 = 0.0f;
    int self = 0;
    SPH_FOR_NEIGHBORS(&w->grid, x0, x0 + (size_t)d * i, h2, {
        (void)dx;
        (void)r2;
        float e[3];
        const float q2 = pair_dx(&w->grid, xi, w->x + (size_t)d * j, d, e);
        rho += m * sph_kernel_w(&w->kern, q2);
        const float gw = vol * sph_kernel_grad_factor(&w->kern, sqrtf(q2));
        for (int k = 0; k < d; ++k) g[k] += gw * e[k];
        s2 += gw * gw * q2;
        self |= j == i;
    });
    /* the neighbour cap left i out of its own cell: its own term still
     * counts, so rho > 0 (the viscosity divides by it), as sph_density_one */
    if (!self) rho += m * sph_kernel_w(&w->kern, 0.0f);
    if (w->near_wall[i])
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, x0 + (size_t)d * i, h2, {
            (void)dx;
            (void)r2;
            float e[3];
            const float q2 = pair_dx(&w->bgrid, xi, w->bx + (size_t)d * j, d, e);
            rho += w->bpsi[j] * sph_kernel_w(&w->kern, q2);
            const float gb = w->bpsi[j] * inv_rho0 * sph_kernel_grad_factor(&w->kern, sqrtf(q2));
            for (int k = 0; k < d; ++k) g[k] += gb * e[k];
        });
    float gi2 = 0.0f;
    for (int k = 0; k < d; ++k) gi2 += g[k] * g[k];
    *out_rho = rho;
    return -(rho * inv_rho0 - 1.0f) / (gi2 + s2 + w->pbf_eps);
}

/* dp_i from the multipliers l (paper eq. 12, plus the mirrored boundary term, and
 * s_corr with `scorr`) into out; with bodies, each body sample's share
 * comes back to it as -m dp_ib / dt^2. */
void sph_pbf_correction_one(sph_world *w, const float *l, uint32_t i, int scorr, float inv_dt2, float out[3])
{
    const int d = (int)sph_dim(w);
    const float h2 = w->h * w->h, vol = w->mass / w->rho0, inv_rho0 = 1.0f / w->rho0;
    const float *x0 = w->pbf_x0, *xi = w->x + (size_t)d * i;
    const float li = l[i];
    float dp[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->grid, x0, x0 + (size_t)d * i, h2, {
        (void)dx;
        (void)r2;
        float e[3];
        const float q2 = pair_dx(&w->grid, xi, w->x + (size_t)d * j, d, e);
        const float sc = scorr ? pbf_scorr(w, q2) : 0.0f;
        const float s = (li + l[j] + sc) * vol * sph_kernel_grad_factor(&w->kern, sqrtf(q2));
        for (int k = 0; k < d; ++k) dp[k] += s * e[k];
    });
    if (w->near_wall[i] && li != 0.0f) {
        const int bodies = w->body_live != 0;
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, x0 + (size_t)d * i, h2, {
            (void)dx;
            (void)r2;
            float e[3];
            const float q2 = pair_dx(&w->bgrid, xi, w->bx + (size_t)d * j, d, e);
            const float s =
                PBF_BMIRROR * li * w->bpsi[j] * inv_rho0 * sph_kernel_grad_factor(&w->kern, sqrtf(q2));
            for (int k = 0; k < d; ++k) dp[k] += s * e[k];
            if (bodies && w->bbody[j] >= 0) {
                float *f = w->dfsph_bforce + (size_t)d * j;
                for (int k = 0; k < d; ++k) f[k] -= w->mass * s * e[k] * inv_dt2;
            }
        });
    }
    memcpy(out, dp, (size_t)d * sizeof(float));
}

void sph_pbf_solve_begin(sph_world *w)
{
    memcpy(w->pbf_x0, w->x, (size_t)w->n * sph_dim(w) * sizeof(float));
    if (w->body_live) memset(w->dfsph_bforce, 0, (size_t)w->nb * sph_dim(w) * sizeof(float));
}

/* The multipliers the solve starts from: the last substep's, kept in w->p as
 * the pressure they stand for, p_i = -rho0 lambda_i / dt^2 (dp = grad lambda
 * = dt^2 a with a = -grad p / rho0), so a change of dt keeps the pressure.
 * Our addition to the paper, after the warm starts of IISPH (Ihmsen et al.
 * 2014) and DFSPH (Bender & Koschier 2015): a plain Jacobi solve that
 * starts from 0 every substep reaches only a pressure that grows with
 * depth by the iterations' reach, so a column of N layers compresses about
 * N^2 dt^2 g / (iterations h) (measured: 42 % in the 4k dam break at
 * 4 substeps and 3 iterations a frame); carried over, the multipliers
 * accumulate the hydrostatic pressure over substeps, and each solve only
 * corrects what changed. Returns 1 when any is nonzero. */
int sph_pbf_warm_lambda(sph_world *w, uint32_t i0, uint32_t i1)
{
    const float dt = w->substep_dt, c = -w->def.pbf_warm_start * dt * dt / w->rho0;
    int any = 0;
    for (uint32_t i = i0; i < i1; ++i) {
        w->pbf_lambda[i] = c * w->p[i];
        any |= w->p[i] != 0.0f;
    }
    return any && c != 0.0f; /* no warm start: no correction to make */
}

/* One Jacobi step of the accumulated multipliers: lambda_i += dlambda_i,
 * kept <= 0 (the constraint only pushes: a free surface does not pull),
 * with the change actually made in w->pbf_dl. */
static inline float accumulate(sph_world *w, uint32_t i, float dl)
{
    float l = sph_pbf_chebyshev_weigh(w, i, w->pbf_lambda[i] + dl);
    if (w->def.clamp_negative_pressure && l > 0.0f) l = 0.0f;
    const float change = l - w->pbf_lambda[i];
    w->pbf_lambda[i] = l;
    w->pbf_dl[i] = change;
    return change;
}

/* Most one Jacobi step may move a particle, in spacings, plus twice what
 * gravity asks of the substep (our addition, as DFSPH's
 * DFSPH_MAX_CORRECTION): a block spawned over another (2 rho0) asks for
 * corrections of a spacing at once, and their velocity dp / dt threw
 * particles at the speed guard (31 m/s) and, before the wall test's rule
 * for particles pressed against a wall, through a one-layer floor. 0.1
 * spacings held that block too but slowed the 16k dam's solve (mean
 * compression 7.9 % in frame 9 against 2.1 % at 0.5, where the suite
 * passes as well). Counted in stats.displacement_limited. */
#define PBF_MAX_CORRECTION SPH_PBF_MAX_CORRECTION

/* The longest move one Jacobi step may make in a substep of 1 / inv_dt:
 * PBF_MAX_CORRECTION spacings, never below what gravity asks of one
 * substep (twice g dt^2: the warm start carries a column's weight, a solve
 * of one iteration all of it). The OpenCL kernels take it as an argument. */
float sph_pbf_correction_cap(const sph_world *w, float inv_dt)
{
    const float *g = w->def.gravity, dt = 1.0f / inv_dt;
    return PBF_MAX_CORRECTION * w->dx + 2.0f * sqrtf(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]) * dt * dt;
}

/* x += dp, v += dp / dt for particles [i0, i1), dp (in w->a) cut to
 * sph_pbf_correction_cap; returns how many were cut. */
uint32_t sph_pbf_apply_dp(sph_world *w, uint32_t i0, uint32_t i1, float inv_dt)
{
    const int d = (int)sph_dim(w);
    const float lim = sph_pbf_correction_cap(w, inv_dt);
    uint32_t cut = 0;
    for (uint32_t i = i0; i < i1; ++i) { /* Jacobi: every dp from the same positions */
        float *dp = w->a + (size_t)d * i;
        float l2 = 0.0f;
        for (int k = 0; k < d; ++k) l2 += dp[k] * dp[k];
        if (l2 > lim * lim) {
            const float s = lim / sqrtf(l2);
            for (int k = 0; k < d; ++k) dp[k] *= s;
            ++cut;
        }
        for (int k = 0; k < d; ++k) {
            w->x[(size_t)d * i + k] += dp[k];
            w->v[(size_t)d * i + k] += dp[k] * inv_dt;
        }
    }
    return cut;
}

void sph_pass_pbf_solve(sph_world *w, sph_substep_info *info)
{
    const size_t d = sph_dim(w);
    const float dt = w->substep_dt, inv_dt = 1.0f / dt, inv_dt2 = inv_dt * inv_dt;
    sph_pbf_solve_begin(w);
    /* the warm start's correction and the coarse projection (sph_pbf_coarse.c)
     * first, both from the predicted positions and applied as one move: the
     * SIMD path solves the projection, which is serial, on one thread while
     * the others compute the correction (in turn, the projection's move
     * first and the correction from the moved positions, 64k took 10-20 %
     * longer a frame for the same compression) */
    const int warm = sph_pbf_warm_lambda(w, 0, w->n);
    if (warm)
        for (uint32_t i = 0; i < w->n; ++i)
            sph_pbf_correction_one(w, w->pbf_lambda, i, 0, inv_dt2, w->a + d * i);
    const int coarse = sph_pbf_coarse_solve(w);
    if (coarse) sph_pbf_coarse_displace(w, 0, w->n, warm);
    if (warm || coarse) info->displacement_limited += sph_pbf_apply_dp(w, 0, w->n, inv_dt);
    const uint32_t iters = sph_pbf_iterations(w); /* after the projection: it may double them */
    double err_sum = 0.0;
    float err_max = 0.0f;
    w->pbf_omega = 1.0f;
    const double t_iter = sph_seconds_now(); /* the frame budget's per-iteration cost */
    for (uint32_t it = 0; it < iters; ++it) {
        w->pbf_omega = sph_pbf_omega_next(w, it, w->pbf_omega);
        err_sum = 0.0;
        err_max = 0.0f;
        for (uint32_t i = 0; i < w->n; ++i) {
            float rho;
            accumulate(w, i, sph_pbf_dlambda_one(w, i, &rho));
            w->rho[i] = rho;
            const float e = (rho - w->rho0) / w->rho0;
            if (e > 0.0f) err_sum += e;
            if (e > err_max) err_max = e;
        }
        for (uint32_t i = 0; i < w->n; ++i) sph_pbf_correction_one(w, w->pbf_dl, i, 1, inv_dt2, w->a + d * i);
        info->displacement_limited += sph_pbf_apply_dp(w, 0, w->n, inv_dt);
    }
    w->pbf_iter_seconds += sph_seconds_now() - t_iter;
    const float to_p = -w->rho0 * inv_dt2;
    for (uint32_t i = 0; i < w->n; ++i) w->p[i] = to_p * w->pbf_lambda[i];
    memset(w->a, 0, (size_t)w->n * d * sizeof(float)); /* the force passes add to it */
    info->density_iterations += iters;
    info->coarse_iterations += w->coarse.iterations;
    info->max_density_error = err_max;
    info->density_solve_error = w->n ? (float)(err_sum / (double)w->n) : 0.0f;
}

/* ---- apply ---------------------------------------------------------------- */

/* One particle's end of substep: v += dt a (+ the XSPH blend as a velocity
 * change: PBF's viscosity in the paper, eq. 17), then the wall collision
 * (bodies' share booked: book is the world when bodies are live). Returns
 * |v|^2 through *out_v2. */
void sph_pbf_apply_particle(const sph_world *w, uint32_t i, float dt, int dim, float *out_v2, uint32_t *cut,
                            uint32_t *clamped, sph_world *book)
{
    float *x = w->x + (size_t)dim * i, *v = w->v + (size_t)dim * i;
    const float *a = w->a + (size_t)dim * i, *xs = sph_xsph_of(w, i), *x0 = w->pbf_x0 + (size_t)dim * i;
    float step2 = 0.0f, v2 = 0.0f, move[3] = {0.0f, 0.0f, 0.0f};
    for (int k = 0; k < dim; ++k) {
        v[k] += a[k] * dt + (xs ? xs[k] : 0.0f);
        move[k] = x[k] - x0[k];
        step2 += move[k] * move[k];
    }
    /* the solve's corrections walked like the predicted step: pressure must
     * not push a particle through a wall either */
    const float t = sph_pbf_wall_walk(w, x0, move, step2, dim, w->near_wall[i], NULL);
    if (t < 1.0f) {
        step2 = 0.0f;
        for (int k = 0; k < dim; ++k) {
            x[k] = x0[k] + t * move[k];
            step2 += t * t * move[k] * move[k];
        }
        ++*cut;
    }
    /* the move since the density pass (whose near_wall flag this reads),
     * plus a spacing: the samples that pass saw are those within reach */
    /* In a corner one sample's push can put the particle within 3/4 spacing
     * of another (measured: 4 of 4k particles of the dam break in the
     * first 10 frames, one of them through the floor by frame 12): repeat
     * while a pass still moves it, at most 4 times. */
    for (int pass = 0; pass < 4; ++pass) {
        float before[3] = {x[0], x[1], dim == 3 ? x[2] : 0.0f};
        sph_particle_collide(w, x, v, sph_wall_near_flag(w, i), pass ? w->h * w->h : step2, dt, book);
        int moved = 0;
        for (int k = 0; k < dim; ++k) moved |= x[k] != before[k];
        if (!moved) break;
    }
    for (int k = 0; k < dim; ++k) v2 += v[k] * v[k];
    if (v2 > w->max_speed * w->max_speed) { /* the speed guard, after the solve's velocity change */
        const float s = w->max_speed / sqrtf(v2);
        for (int k = 0; k < dim; ++k) v[k] *= s;
        v2 = w->max_speed * w->max_speed;
        ++*clamped;
    }
    const float quarter = 0.25f * (w->h - 0.75f * w->dx);
    if (step2 > quarter * quarter) w->near_wall[i] = 1; /* see sph_pbf_wall_walk */
    *out_v2 = v2;
}

/* The largest |a|^2 of particles [i0, i1): the force passes' accelerations,
 * for the next substep's force limit. */
float sph_pbf_max_accel2(const sph_world *w, uint32_t i0, uint32_t i1)
{
    const size_t d = sph_dim(w);
    float m = 0.0f;
    for (uint32_t i = i0; i < i1; ++i) {
        float a2 = 0.0f;
        for (size_t k = 0; k < d; ++k) a2 += w->a[d * i + k] * w->a[d * i + k];
        if (a2 > m) m = a2;
    }
    return m;
}

/* Particles [i0, i1) of the apply pass: sph_pbf_apply_particle, the
 * finite and domain checks (slot_map marks those outside); returns whether
 * any left the domain, with the largest |v|^2, the cut steps, the guard's
 * slowed particles and a non-finite value reported through the pointers. */
int sph_pbf_apply_range(sph_world *w, uint32_t i0, uint32_t i1, float dt, float *max_v2, uint32_t *cut,
                        uint32_t *clamped, int *nonfinite, sph_world *book)
{
    const size_t d = sph_dim(w);
    float vmax2 = 0.0f;
    int out = 0, bad = 0;
    for (uint32_t i = i0; i < i1; ++i) {
        float v2;
        sph_pbf_apply_particle(w, i, dt, (int)d, &v2, cut, clamped, book);
        if (v2 > vmax2) vmax2 = v2;
        float *x = w->x + d * i;
        if (!sph_all_finite(x, d) || !isfinite(v2)) bad = 1;
        const int inside = sph_domain_keep(w, x);
        w->slot_map[i] = inside ? 0u : UINT32_MAX;
        out |= !inside;
    }
    *max_v2 = vmax2;
    *nonfinite = bad;
    return out;
}

void sph_pass_pbf_apply(sph_world *w, sph_substep_info *info)
{
    sph_bodies_book_reaction(w); /* the body forces pass (always there with bodies) cleared them */
    /* only a force that limits the substep needs the scan (sph_pbf_force_limited) */
    w->pbf_amax = sph_pbf_force_limited(w) ? sqrtf(sph_pbf_max_accel2(w, 0, w->n)) : 0.0f;
    float vmax2 = 0.0f;
    uint32_t cut = 0, clamped = 0;
    int bad = 0;
    const int out =
        sph_pbf_apply_range(w, 0, w->n, w->substep_dt, &vmax2, &cut, &clamped, &bad, w->body_live ? w : NULL);
    info->nonfinite |= bad;
    info->max_speed = sqrtf(vmax2);
    info->displacement_limited += cut;
    info->speed_clamped += clamped;
    if (info->nonfinite) return; /* the driver restores the saved state */
    if (out) w->stats.removed_out_of_domain += sph_particles_compact(w);
}
