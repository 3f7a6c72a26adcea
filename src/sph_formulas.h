/* SPDX-License-Identifier: MIT */
/* The SPH math, written once: smoothing kernels, equations of state and the
 * spatial hash. Plain C99 and OpenCL C 1.2 both compile this header (no libc
 * beyond sqrt, float only), so every backend evaluates the same formulas.
 *
 * Convention: h is the support radius (W = 0 for r >= h). Gradients are
 * returned as a factor g with grad_i W(x_i - x_j) = g * (x_i - x_j), which makes
 * grad W(0) = 0 exactly: never NaN at r = 0 (docs/validation.md).
 */
#ifndef SPH_FORMULAS_H
#define SPH_FORMULAS_H

#ifdef __OPENCL_VERSION__
/* No fused multiply-add in these formulas either (OpenCL C contracts by
 * default, and this header comes before cl/sph_common.cl's pragma): the host
 * builds with -ffp-contract=off, so both paths round alike. Without it the
 * cohesion and adhesion kernels (a*b - c forms) differed from the host by
 * an ulp on PoCL. */
#pragma OPENCL FP_CONTRACT OFF
#define SPH_FN inline
#define SPH_SQRT(x) sqrt(x)
#define SPH_FMIN(a, b) fmin(a, b)
#define SPH_FMAX(a, b) fmax(a, b)
#define SPH_FLOOR(x) floor(x)
typedef uint sph_u32;
typedef int sph_i32;
#else
#include <math.h>
#include <stdint.h>
#define SPH_FN static inline
#define SPH_SQRT(x) sqrtf(x)
#define SPH_FMIN(a, b) fminf(a, b)
#define SPH_FMAX(a, b) fmaxf(a, b)
#define SPH_FLOOR(x) floorf(x)
typedef uint32_t sph_u32;
typedef int32_t sph_i32;
#endif

#define SPH_PI_F 3.14159265358979323846f

/* ---- periodic axes ---- */

/* u (a coordinate relative to a periodic axis's origin) wrapped into
 * [0, period). A particle is at most a substep's motion outside, so one add
 * or subtract does it; anything farther (a boundary sample placed anywhere,
 * a loaded snapshot) takes the floor. */
SPH_FN float sph_wrap_offset(float u, float period)
{
    if (u < 0.0f)
        u += period;
    else if (u >= period)
        u -= period;
    if (u >= 0.0f && u < period) return u;
    u -= period * SPH_FLOOR(u / period);
    return u >= 0.0f && u < period ? u : 0.0f; /* u + L may round up to L; NaN goes to 0 */
}

/* Minimum image convention (Allen & Tildesley, "Computer Simulation of
 * Liquids", 1987, section 1.5.2): of the periodic images of a difference
 * dx, take the nearest, dx - L round(dx / L). Positions are kept in the
 * period (a query point at most a substep's motion outside it), so |dx| <
 * 1.5 L and one conditional correction is that rounding. On a non-periodic
 * axis half_period = FLT_MAX and nothing changes. (Not `half`: a type in
 * OpenCL C.) */
SPH_FN float sph_min_image(float dx, float period, float half_period)
{
    return dx > half_period ? dx - period : (dx < -half_period ? dx + period : dx);
}

/* Kernel families, numbered as the public sph_kernel enum. */
#define SPH_K_MUELLER 0
#define SPH_K_CUBIC 1
#define SPH_K_WENDLAND 2

/* Precomputed constants of one kernel family in one dimension. */
typedef struct sph_kernel_coeffs {
    int kind;
    int dim;
    float h, h2, inv_h;
    float w_c;    /* density kernel normalisation */
    float grad_c; /* gradient kernel (spiky for Mueller) normalisation */
    float visc_c; /* viscosity Laplacian normalisation (Mueller only) */
    float eps_r;  /* below this distance a unit vector is undefined: gradient = 0 */
} sph_kernel_coeffs;

SPH_FN sph_kernel_coeffs sph_kernel_coeffs_make(int kind, int dim, float h)
{
    sph_kernel_coeffs k;
    float h2 = h * h, h3 = h2 * h, h5 = h3 * h2, h6 = h3 * h3, h8 = h6 * h2, h9 = h8 * h;
    k.kind = kind;
    k.dim = dim;
    k.h = h;
    k.h2 = h2;
    k.inv_h = 1.0f / h;
    k.eps_r = 1e-6f * h;
    k.visc_c = 0.0f;
    if (kind == SPH_K_MUELLER) {
        /* Mueller, Charypar & Gross 2003, eqs. 20-22 (3D); 2D constants from
         * the same normalisation over a disc (docs/validation.md). */
        k.w_c = dim == 2 ? 4.0f / (SPH_PI_F * h8) : 315.0f / (64.0f * SPH_PI_F * h9);
        k.grad_c = dim == 2 ? -30.0f / (SPH_PI_F * h5) : -45.0f / (SPH_PI_F * h6);
        k.visc_c = dim == 2 ? 40.0f / (SPH_PI_F * h5) : 45.0f / (SPH_PI_F * h6);
    } else if (kind == SPH_K_CUBIC) {
        /* Monaghan 1992 cubic B-spline with compact support h. */
        k.w_c = dim == 2 ? 40.0f / (7.0f * SPH_PI_F * h2) : 8.0f / (SPH_PI_F * h3);
        k.grad_c = k.w_c;
    } else {
        /* Wendland 1995 C2, normalised as in Dehnen & Aly 2012, table 1. */
        k.w_c = dim == 2 ? 7.0f / (SPH_PI_F * h2) : 21.0f / (2.0f * SPH_PI_F * h3);
        k.grad_c = k.w_c;
    }
    return k;
}

/* Density kernel W(r) from r^2 (poly6 for Mueller). */
SPH_FN float sph_kernel_w(const sph_kernel_coeffs *k, float r2)
{
    if (r2 >= k->h2) return 0.0f;
    if (k->kind == SPH_K_MUELLER) {
        float d = k->h2 - r2; /* poly6: c (h^2 - r^2)^3 */
        return k->w_c * d * d * d;
    } else {
        float q = SPH_SQRT(r2) * k->inv_h;
        if (k->kind == SPH_K_CUBIC) {
            if (q <= 0.5f) return k->w_c * (6.0f * q * q * q - 6.0f * q * q + 1.0f);
            float t = 1.0f - q;
            return k->w_c * 2.0f * t * t * t;
        } else {
            float t = 1.0f - q, t2 = t * t;
            return k->w_c * t2 * t2 * (4.0f * q + 1.0f);
        }
    }
}

/* Value of the kernel whose gradient the forces use: spiky for Mueller, the
 * density kernel otherwise. Only tests need it (finite-difference checks). */
SPH_FN float sph_kernel_grad_source_w(const sph_kernel_coeffs *k, float r)
{
    if (r >= k->h) return 0.0f;
    if (k->kind == SPH_K_MUELLER) {
        float d = k->h - r; /* spiky: c (h - r)^3, Desbrun & Gascuel 1996 */
        float c = k->dim == 2 ? 10.0f / (SPH_PI_F * k->h2 * k->h2 * k->h)
                              : 15.0f / (SPH_PI_F * k->h2 * k->h2 * k->h2);
        return c * d * d * d;
    }
    return sph_kernel_w(k, r * r);
}

/* Gradient factor g(r): grad_i W_ij = g * (x_i - x_j). g = (dW/dr) / r. */
SPH_FN float sph_kernel_grad_factor(const sph_kernel_coeffs *k, float r)
{
    if (r >= k->h) return 0.0f;
    if (k->kind == SPH_K_MUELLER) {
        /* spiky gradient: c (h - r)^2 r_hat; undefined direction at r = 0 */
        if (r <= k->eps_r) return 0.0f;
        float d = k->h - r;
        return k->grad_c * d * d / r;
    }
    float q = r * k->inv_h;
    float s = k->grad_c * k->inv_h * k->inv_h; /* dW/dr / r = c/h^2 f'(q)/q */
    if (k->kind == SPH_K_CUBIC) {
        if (q <= 0.5f) return s * (18.0f * q - 12.0f); /* f' = 18q^2 - 12q */
        float t = 1.0f - q;                            /* q > 1/2 here: no division by zero */
        return s * (-6.0f * t * t / q);                /* f' = -6 (1-q)^2 */
    }
    {
        float t = 1.0f - q; /* Wendland C2: f' = -20 q (1-q)^3 */
        return s * (-20.0f * t * t * t);
    }
}

/* Viscosity Laplacian L(r) >= 0 for a_i = nu sum_j V_j (v_j - v_i) L(r_ij).
 * Mueller: the Laplacian of the viscosity kernel (Mueller 2003, eq. 22).
 * Others: the Brookshaw 1985 / Morris et al. 1997 form L = -2 (dW/dr) / r,
 * which is positive (stable) where the kernel's own Laplacian changes sign.
 * Both satisfy (1 / 2d) integral r^2 L dV = 1 (consistency for a quadratic field). */
SPH_FN float sph_kernel_visc_lap(const sph_kernel_coeffs *k, float r)
{
    if (r >= k->h) return 0.0f;
    if (k->kind == SPH_K_MUELLER) return k->visc_c * (k->h - r);
    return -2.0f * sph_kernel_grad_factor(k, r);
}

/* The exact Laplacian of the density kernel; only tests use it. */
SPH_FN float sph_kernel_lap_w(const sph_kernel_coeffs *k, float r)
{
    if (r >= k->h) return 0.0f;
    float d = (float)k->dim;
    if (k->kind == SPH_K_MUELLER) {
        float r2 = r * r, t = k->h2 - r2; /* -6c t (d t - 4 r^2) */
        return -6.0f * k->w_c * t * (d * t - 4.0f * r2);
    }
    float q = r * k->inv_h, s = k->w_c * k->inv_h * k->inv_h;
    if (k->kind == SPH_K_CUBIC) {
        if (q <= 0.5f) return s * ((36.0f * q - 12.0f) + (d - 1.0f) * (18.0f * q - 12.0f));
        float t = 1.0f - q;
        return s * (12.0f * t - (d - 1.0f) * 6.0f * t * t / q);
    }
    {
        float t = 1.0f - q;
        return s * (t * t * (80.0f * q - 20.0f) - 20.0f * (d - 1.0f) * t * t * t);
    }
}

/* ---- equations of state ---------------------------------------------- */

#define SPH_EOS_K_LINEAR 0
#define SPH_EOS_K_TAIT 1

/* Pressure from density. Linear: p = k (rho - rho0) (Mueller 2003, eq. 12).
 * Tait: p = B ((rho/rho0)^7 - 1), B = rho0 c0^2 / 7 (Becker & Teschner 2007,
 * eq. 6). stiff is k (linear) or B (Tait). p_back is a background pressure
 * added to either (Morris et al. 1997, eq. 13 writes p = c^2 rho as the same
 * kind of offset; it keeps p > 0 in confined flows, against the tensile
 * instability). Negative pressures are clamped to 0 when clamp != 0 (removes
 * tensile instability at the free surface). */
SPH_FN float sph_eos_pressure(int eos, float rho, float rho0, float stiff, float p_back, int clamp)
{
    float p;
    if (eos == SPH_EOS_K_TAIT) {
        float x = rho / rho0, x2 = x * x, x4 = x2 * x2;
        p = stiff * (x4 * x2 * x - 1.0f);
    } else {
        p = stiff * (rho - rho0);
    }
    p += p_back;
    return (clamp && p < 0.0f) ? 0.0f : p;
}

/* ---- surface tension and adhesion (Akinci, Akinci & Teschner 2013) ---- */

/* Cohesion kernel C(r), eq. 2 of the paper (3D):
 *   C(r) = 32/(pi h^9) { (h-r)^3 r^3            h/2 < r <= h
 *                      { 2(h-r)^3 r^3 - h^6/64   0 < r <= h/2
 * Its integral over the 3D support is 79/336 (not 1). The paper gives no 2D
 * form; ours keeps the same shape and the same integral over the 2D support:
 *   integral_0^h 2 pi r shape(r) dr = 209/71680 h^8 (exact, by polynomial
 *   integration), so k2 / (pi h^8) * 2 pi * 209/71680 h^8 = 79/336 gives
 *   k2 = 25280/627 (~40.32):  C_2D(r) = (25280/627) / (pi h^8) * shape(r).
 * tests/test_surface_tension.c checks both integrals numerically. */
SPH_FN float sph_cohesion_c(int dim, float h, float r)
{
    if (r >= h || r <= 0.0f) return 0.0f;
    float h2 = h * h, h4 = h2 * h2, h8 = h4 * h4;
    float k = dim == 2 ? (25280.0f / 627.0f) / (SPH_PI_F * h8) : 32.0f / (SPH_PI_F * h8 * h);
    float t = h - r, t3 = t * t * t, r3 = r * r * r;
    if (2.0f * r > h) return k * t3 * r3;
    return k * (2.0f * t3 * r3 - h4 * h2 / 64.0f);
}

/* Adhesion kernel A(r), eq. 7 of the paper (3D):
 *   A(r) = 0.007 / h^3.25 (-4 r^2/h + 6 r - 2 h)^(1/4)   for h/2 < r <= h.
 * Its 3D integral is 0.0157754. Our 2D form keeps the shape and that integral:
 *   A_2D(r) = a2 / h^2.25 (...)^(1/4), a2 = 0.0108333 (numerical quadrature of
 *   the shape over the disc; checked by the tests). */
SPH_FN float sph_adhesion_a(int dim, float h, float r)
{
    if (r >= h || 2.0f * r <= h) return 0.0f;
    float base = -4.0f * r * r / h + 6.0f * r - 2.0f * h;
    if (base <= 0.0f) return 0.0f;
    float q = SPH_SQRT(SPH_SQRT(base)); /* ^(1/4) */
    float sh = SPH_SQRT(SPH_SQRT(h));   /* h^(1/4) */
    return dim == 2 ? 0.0108333f * q / (h * h * sh) : 0.007f * q / (h * h * h * sh);
}

/* ---- wall contact ------------------------------------------------------ */

/* Short-range repulsion from a boundary sample, after the particle-boundary
 * forces of Monaghan & Kajtar 2009 (a repulsive force that grows as a fluid
 * particle comes closer than its rest spacing d0 to a wall sample, zero
 * beyond). Pressure alone cannot stop a fast, isolated particle: its density
 * stays below rho0, so its clamped pressure is 0 and it tunnels. Here
 *   a_i += stiff (1 - r/d0)^2 / d0 * x_ib / r   for r < d0,
 * a function of distance only (conservative: walls do no net work). Returns
 * the factor that multiplies x_ib = x_i - x_b. */
SPH_FN float sph_wall_contact_factor(float r, float d0, float stiff)
{
    if (r >= d0 || r <= 1e-6f * d0) return 0.0f;
    float t = 1.0f - r / d0;
    return stiff * t * t / (d0 * r);
}

/* ---- fluid-boundary terms (x_ib = x_i - x_b, r = |x_ib|) ---------------
 * Each returns s with a_i += s x_ib, for the passes of every backend and the
 * rigid-body coupling, which takes their exact opposite as the force of the
 * fluid on the sample (Akinci et al. 2012, eq. 13-14). */

/* Pressure of Akinci et al. 2012, eq. 10, with the sample's psi_b and the
 * fluid particle's p_i / rho_i^2, plus the contact guard above (d0 the
 * spacing). */
SPH_FN float sph_boundary_pressure_factor(const sph_kernel_coeffs *k, float psi_b, float pi_term, float r,
                                          float d0, float contact_stiff)
{
    return -psi_b * pi_term * sph_kernel_grad_factor(k, r) + sph_wall_contact_factor(r, d0, contact_stiff);
}

/* Adhesion of Akinci, Akinci & Teschner 2013, eq. 7, divided by m_i: beta
 * is def.adhesion, beta_b the sample's factor. */
SPH_FN float sph_boundary_adhesion_factor(float beta, float beta_b, float psi_b, int dim, float h, float r)
{
    if (!(r > 1e-6f * h)) return 0.0f;
    return -beta * beta_b * psi_b * sph_adhesion_a(dim, h, r) / r;
}

/* Viscous drag of a body sample on fluid particle i, a_i += c (v_b - v_i):
 * the fluid's viscosity term (Mueller 2003, eq. 14) with the sample's volume
 * V_b = psi_b / rho0 in place of m_j / rho_j, the substitution Akinci et al.
 * 2012 make for their boundary viscosity; mu is def.viscosity, friction the
 * body's factor, lap = sph_kernel_visc_lap(r). Returns c. */
SPH_FN float sph_body_drag_factor(float mu, float friction, float rho_i, float psi_b, float rho0, float lap)
{
    return mu * friction / rho_i * (psi_b / rho0) * lap;
}

/* ---- DFSPH (Bender & Koschier 2015; src/sph_dfsph.c has the derivation) --
 * The per-particle steps of the solver, shared by the scalar passes and
 * cl/sph_dfsph.cl. k is kappa_i / rho_i (p / rho^2). */

/* Particles with fewer neighbours (fluid and boundary, self included) are at
 * a free surface or a splash: the divergence solve gives them no source, as
 * SPlisHSPlasH's DFSPH does (its thresholds, for a support of about two
 * spacings, which is ours). */
#define SPH_DFSPH_MIN_NEIGHBORS_2D 7u
#define SPH_DFSPH_MIN_NEIGHBORS_3D 20u
/* Bender & Koschier 2015, Algorithms 2 and 3: at least two density
 * iterations and one divergence iteration. */
#define SPH_DFSPH_MIN_DENSITY_ITERATIONS 2u
#define SPH_DFSPH_MIN_DIVERGENCE_ITERATIONS 1u
/* Most a particle may move in one substep, in spacings (src/sph_dfsph.c says
 * why; counted in stats.speed_clamped). */
#define SPH_DFSPH_MAX_STEP 0.5f
/* Most density one density solve removes from a particle: this share of
 * rho0, or this share of rho_i where that is more (our addition;
 * src/sph_dfsph.c has the measurements). */
#define SPH_DFSPH_MAX_CORRECTION 0.05f
/* def.max_substep_dt 0: the largest substep, WCSPH and DFSPH, and PBF (a
 * frame; its substeps follow the flow speed, src/sph_timestep.c) */
#define SPH_MAX_SUBSTEP_DT (1.0f / 240.0f)
#define SPH_PBF_MAX_SUBSTEP_DT (1.0f / 60.0f)
/* SPH_SOLVER_PBF: most one constraint iteration moves a particle, in spacings (src/sph_pbf.c) */
#define SPH_PBF_MAX_CORRECTION 0.5f
/* SPH_SOLVER_PBF's wall walk: a move from within 3/4 spacing of a sample
 * may not take a particle where the walls' share of its kernel, sum_b
 * psi_b W / rho0 (Akinci et al. 2012), passes the first, or 1.02 times the
 * start's where that is more, but never the second (0.82 on a wall's outer
 * sample layer, 0.48 half a spacing in front of it: src/sph_pbf.c) */
#define SPH_PBF_WALL_SHARE 0.7f
#define SPH_PBF_WALL_SHARE_MAX 0.78f
/* lambda_i + lambda_b over a boundary sample, lambda_b = lambda_i (src/sph_pbf.c) */
#define SPH_PBF_BMIRROR 2.0f
#define SPH_DFSPH_MAX_CORRECTION_SHARE 0.02f
/* share of the last substep's pressure the density solve starts from */
#define SPH_DFSPH_WARM_START 0.5f

/* Below this denominator of alpha the particle has (almost) no neighbours:
 * no pressure. */
SPH_FN float sph_dfsph_factor_eps(float rho0, float h) { return 1e-6f * (rho0 / h) * (rho0 / h); }

/* factor_i = alpha_i / rho_i = 1 / den, den = |sum grad|^2 + sum |grad|^2. */
SPH_FN float sph_dfsph_factor(float den, float eps) { return den > eps ? 1.0f / den : 0.0f; }

/* The largest k a particle takes: p <= rho0 u^2 with u the speed guard
 * (src/sph_dfsph.c, pressure_cap). */
SPH_FN float sph_dfsph_pressure_cap(float max_speed, float rho0) { return max_speed * max_speed / rho0; }

/* Divergence source s_i = D rho_i / Dt, clamped to compression and 0 for a
 * particle with fewer than min_nbrs neighbours (or NaN). */
SPH_FN float sph_dfsph_divergence_source(float rate, sph_u32 nbrs, sph_u32 min_nbrs)
{
    return (!(rate > 0.0f) || nbrs < min_nbrs) ? 0.0f : rate;
}

/* Density source s_i = rho*_i - target, rho*_i = rho_i + dt D rho_i / Dt,
 * target rho0 or at most the larger cap above below rho_i;
 * clamped to compression (and NaN to 0). */
SPH_FN float sph_dfsph_density_source(float rho, float rate, float dt, float rho0)
{
    const float most = SPH_FMAX(SPH_DFSPH_MAX_CORRECTION * rho0, SPH_DFSPH_MAX_CORRECTION_SHARE * rho);
    const float target = SPH_FMAX(rho0, rho - most);
    const float s = rho + dt * rate - target;
    return s > 0.0f ? s : 0.0f;
}

/* Divergence solve: k_i = s_i factor_i / dt, capped. */
SPH_FN float sph_dfsph_divergence_k(float src, float factor, float inv_dt, float k_max)
{
    return SPH_FMIN(src * factor * inv_dt, k_max);
}

/* Density solve: the new sum K_i = ksum_i + s_i factor_i / dt^2, capped
 * (this iteration's k_i is K_i - ksum_i). */
SPH_FN float sph_dfsph_density_ksum(float ksum, float src, float factor, float inv_dt2, float k_max)
{
    return SPH_FMIN(ksum + src * factor * inv_dt2, k_max);
}

/* Warm start: SPH_DFSPH_WARM_START of last substep's p_i = rho_i^2 K_i. */
SPH_FN float sph_dfsph_warm_k(float p, float rho, float factor)
{
    return p > 0.0f && rho > 0.0f && factor > 0.0f ? SPH_DFSPH_WARM_START * p / (rho * rho) : 0.0f;
}

/* The displacement guard: the factor that slows a particle of speed^2 v2 to
 * step_max (SPH_DFSPH_MAX_STEP spacings) in dt, or 0 when it is within it
 * (no change). */
SPH_FN float sph_dfsph_step_scale(float v2, float dt, float step_max)
{
    return v2 * dt * dt > step_max * step_max ? step_max / (SPH_SQRT(v2) * dt) : 0.0f;
}

/* Two-way coupling (Akinci et al. 2012, eq. 13-14, with the DFSPH pressure
 * of Bender & Koschier 2015): the pressure velocity change a body sample b
 * gives fluid particle i in one solve iteration, -dt psi_b k_i grad W_ib,
 * comes back to b's body as the force m psi_b k_i grad W_ib: this factor
 * times x_i - x_b, with psi_grad = psi_b grad W_ib (the factor of the
 * kernel gradient). src/sph_dfsph.c and cl/sph_dfsph.cl, in this order. */
SPH_FN float sph_dfsph_body_reaction(float m, float k, float psi_grad) { return m * k * psi_grad; }

/* The wall collision's reaction on a body (src/sph_passes_scalar.c,
 * sph_wall_collide; cl/sph_dfsph.cl): the velocity vn / r^2 dx it removes
 * from a particle of mass m comes back as the force -m dv / dt, one
 * component dx of x_i - x_b at a time. */
SPH_FN float sph_collision_reaction(float m, float vn, float r2, float dx, float inv_dt)
{
    return m * vn / r2 * dx * inv_dt;
}

/* ---- spatial hash ------------------------------------------------------ */

/* Hash of integer cell coordinates; table_mask = size - 1 for a power-of-two
 * table. Callers compare the true cell coordinates, so collisions cost time,
 * never correctness.
 *
 * The low bits of the coordinates (a tile of 2^s cells per axis, s = the
 * table's bits / dim) index the tile row-major, x fastest, so within a tile
 * no two cells share a bucket and the cells x-1, x, x+1 of a row have three
 * consecutive buckets: after the counting sort by bucket their particles are
 * one contiguous range, which the SIMD path reads as a whole
 * (sph_neighbors.c) instead of visiting 3 buckets, and rows near each other
 * stay near each other in memory. The tile coordinates (the high bits) go
 * through the Teschner et al. 2003 hash and are XORed on above the x bits,
 * which moves a whole tile's rows without breaking them and keeps distant
 * tiles from aliasing. (This replaced a Morton order inside the tile, whose
 * x neighbours were not contiguous.) */
SPH_FN sph_u32 sph_hash_shift(sph_u32 table_mask, int dim)
{
    sph_u32 bits = table_mask - ((table_mask >> 1) & 0x55555555u); /* popcount: log2(size) */
    bits = (bits & 0x33333333u) + ((bits >> 2) & 0x33333333u);
    bits = (((bits + (bits >> 4)) & 0x0F0F0F0Fu) * 0x01010101u) >> 24;
    return bits / (sph_u32)dim;
}

/* The hash is separable: one local part and one tile part per axis, so a
 * neighbourhood search computes 3 of each per axis instead of 27 hashes. */
SPH_FN sph_u32 sph_hash_local_part(sph_i32 c, sph_u32 sh, int axis)
{
    return ((sph_u32)c & ((1u << sh) - 1u)) << (sh * (sph_u32)axis);
}

SPH_FN sph_u32 sph_hash_tile_part(sph_i32 c, sph_u32 sh, int axis)
{
    const sph_u32 prime = axis == 0 ? 73856093u : axis == 1 ? 19349663u : 83492791u;
    return (((sph_u32)c >> sh) * prime) << sh;
}

/* sph_cell_hash with the shift sh = sph_hash_shift(table_mask, dim) given:
 * for loops that hash many cells of one grid (the shift has a division). */
SPH_FN sph_u32 sph_cell_hash_sh(sph_i32 cx, sph_i32 cy, sph_i32 cz, sph_u32 table_mask, sph_u32 sh)
{
    const sph_u32 in_tile = /* not "local": an OpenCL keyword */
        sph_hash_local_part(cx, sh, 0) | sph_hash_local_part(cy, sh, 1) | sph_hash_local_part(cz, sh, 2);
    const sph_u32 tile =
        sph_hash_tile_part(cx, sh, 0) ^ sph_hash_tile_part(cy, sh, 1) ^ sph_hash_tile_part(cz, sh, 2);
    return (in_tile ^ tile) & table_mask;
}

SPH_FN sph_u32 sph_cell_hash(sph_i32 cx, sph_i32 cy, sph_i32 cz, sph_u32 table_mask, int dim)
{
    return sph_cell_hash_sh(cx, cy, cz, table_mask, sph_hash_shift(table_mask, dim));
}

#endif /* SPH_FORMULAS_H */
