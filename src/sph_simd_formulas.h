/* SPDX-License-Identifier: MIT */
/* Wide versions of the kernels in sph_formulas.h for the SIMD path, term for
 * term in the same order as the scalar formulas, so that lane by lane they
 * give the scalar bits. Private: included only by the SIMD path's .c files. */
#ifndef SPH_SIMD_FORMULAS_H
#define SPH_SIMD_FORMULAS_H

#include "sph_formulas.h"
#include "sph_simd_wide.h"

/* The kernel constants, splatted once per task. */
typedef struct wide_kernel {
    int kind;
    sph_wf h, h2, inv_h, w_c, grad_c, visc_c, eps_r, grad_s, zero, one;
} wide_kernel;

static inline wide_kernel wide_kernel_make(const sph_kernel_coeffs *k)
{
    wide_kernel o;
    o.kind = k->kind;
    o.h = wf_splat(k->h);
    o.h2 = wf_splat(k->h2);
    o.inv_h = wf_splat(k->inv_h);
    o.w_c = wf_splat(k->w_c);
    o.grad_c = wf_splat(k->grad_c);
    o.visc_c = wf_splat(k->visc_c);
    o.eps_r = wf_splat(k->eps_r);
    o.grad_s = wf_splat(k->grad_c * k->inv_h * k->inv_h); /* as in sph_kernel_grad_factor */
    o.zero = wf_splat(0.0f);
    o.one = wf_splat(1.0f);
    return o;
}

/* |x_i - x_j| of a vector of list entries from their stored differences:
 * dx^2 + dy^2 (+ dz^2) and the square root, the density pass's own ops, so
 * the bits of the r it tested. The lists keep no distance array: 4 bytes an
 * entry less to write and read back (sph_neighbors.c). */
static inline sph_wf wide_list_r(float *const ndx[3], size_t at, int dim)
{
    const sph_wf dx = wf_load(ndx[0] + at), dy = wf_load(ndx[1] + at);
    sph_wf r2 = wf_add(wf_mul(dx, dx), wf_mul(dy, dy));
    if (dim == 3) {
        const sph_wf dz = wf_load(ndx[2] + at);
        r2 = wf_add(r2, wf_mul(dz, dz));
    }
    return wf_sqrt(r2);
}

/* sph_kernel_w, from r = sqrt(r^2) (Mueller's poly6 squares it back). */
static inline sph_wf wide_w(const wide_kernel *k, sph_wf r)
{
    sph_wf w;
    if (k->kind == SPH_K_MUELLER) {
        const sph_wf r2 = wf_mul(r, r), d = wf_sub(k->h2, r2);
        w = wf_mul(wf_mul(wf_mul(k->w_c, d), d), d);
        return wf_select(wf_lt(r2, k->h2), w, k->zero);
    }
    const sph_wf q = wf_mul(r, k->inv_h), t = wf_sub(k->one, q);
    if (k->kind == SPH_K_CUBIC) {
        const sph_wf six = wf_splat(6.0f), sq = wf_mul(six, q);
        const sph_wf inner = wf_add(wf_sub(wf_mul(wf_mul(sq, q), q), wf_mul(sq, q)), k->one);
        const sph_wf outer = wf_mul(wf_mul(wf_mul(wf_mul(k->w_c, wf_splat(2.0f)), t), t), t);
        w = wf_select(wf_le(q, wf_splat(0.5f)), wf_mul(k->w_c, inner), outer);
    } else {
        const sph_wf t2 = wf_mul(t, t);
        w = wf_mul(wf_mul(wf_mul(k->w_c, t2), t2), wf_add(wf_mul(wf_splat(4.0f), q), k->one));
    }
    return wf_select(wf_lt(r, k->h), w, k->zero);
}

/* sph_kernel_grad_factor */
static inline sph_wf wide_grad(const wide_kernel *k, sph_wf r)
{
    sph_wf g;
    sph_wm live = wf_lt(r, k->h);
    if (k->kind == SPH_K_MUELLER) {
        const sph_wf d = wf_sub(k->h, r);
        g = wf_div(wf_mul(wf_mul(k->grad_c, d), d), r);
        live = wm_and(live, wf_lt(k->eps_r, r)); /* r <= eps_r: direction undefined, 0 */
        return wf_select(live, g, k->zero);
    }
    const sph_wf q = wf_mul(r, k->inv_h), t = wf_sub(k->one, q);
    if (k->kind == SPH_K_CUBIC) {
        const sph_wf near = wf_mul(k->grad_s, wf_sub(wf_mul(wf_splat(18.0f), q), wf_splat(12.0f)));
        const sph_wf far = wf_mul(k->grad_s, wf_div(wf_mul(wf_mul(wf_splat(-6.0f), t), t), q));
        g = wf_select(wf_le(q, wf_splat(0.5f)), near, far); /* far lanes with q = 0 are discarded */
    } else {
        g = wf_mul(k->grad_s, wf_mul(wf_mul(wf_mul(wf_splat(-20.0f), t), t), t));
    }
    return wf_select(live, g, k->zero);
}

/* sph_kernel_visc_lap */
static inline sph_wf wide_visc_lap(const wide_kernel *k, sph_wf r)
{
    if (k->kind == SPH_K_MUELLER)
        return wf_select(wf_lt(r, k->h), wf_mul(k->visc_c, wf_sub(k->h, r)), k->zero);
    return wf_mul(wf_splat(-2.0f), wide_grad(k, r));
}

/* sph_eos_pressure, op for op (linear: Mueller 2003; Tait: Becker & Teschner 2007) */
static inline sph_wf wide_eos_pressure(int eos, sph_wf rho, float rho0, float stiff, float p_back, int clamp)
{
    sph_wf p;
    if (eos == SPH_EOS_K_TAIT) {
        const sph_wf x = wf_div(rho, wf_splat(rho0)), x2 = wf_mul(x, x), x4 = wf_mul(x2, x2);
        p = wf_mul(wf_splat(stiff), wf_sub(wf_mul(wf_mul(x4, x2), x), wf_splat(1.0f)));
    } else {
        p = wf_mul(wf_splat(stiff), wf_sub(rho, wf_splat(rho0)));
    }
    p = wf_add(p, wf_splat(p_back));
    return clamp ? wf_select(wf_lt(p, wf_splat(0.0f)), wf_splat(0.0f), p) : p;
}

/* ---- surface tension and adhesion (Akinci, Akinci & Teschner 2013) ---- */

/* The per-h constants of sph_cohesion_c and sph_adhesion_a, splatted once
 * per task; each is the scalar formula's subexpression with the same
 * operations in the same order, so it has the same bits. */
typedef struct wide_surface {
    sph_wf h, two_h, zero, coh_k, coh_h6_64, adh_c, adh_den, eps_r;
} wide_surface;

static inline wide_surface wide_surface_make(int dim, float h)
{
    wide_surface o;
    const float h2 = h * h, h4 = h2 * h2, h8 = h4 * h4;
    const float sh = SPH_SQRT(SPH_SQRT(h)); /* h^(1/4) */
    o.h = wf_splat(h);
    o.two_h = wf_splat(2.0f * h);
    o.zero = wf_splat(0.0f);
    o.coh_k = wf_splat(dim == 2 ? (25280.0f / 627.0f) / (SPH_PI_F * h8) : 32.0f / (SPH_PI_F * h8 * h));
    o.coh_h6_64 = wf_splat(h4 * h2 / 64.0f);
    o.adh_c = wf_splat(dim == 2 ? 0.0108333f : 0.007f);
    o.adh_den = wf_splat(dim == 2 ? h * h * sh : h * h * h * sh);
    o.eps_r = wf_splat(1e-6f * h); /* the passes' "r > 1e-6 h" */
    return o;
}

/* sph_cohesion_c: C(r), eq. 2 (0 outside 0 < r < h) */
static inline sph_wf wide_cohesion(const wide_surface *s, sph_wf r)
{
    const sph_wf t = wf_sub(s->h, r), t3 = wf_mul(wf_mul(t, t), t), r3 = wf_mul(wf_mul(r, r), r);
    const sph_wf far = wf_mul(wf_mul(s->coh_k, t3), r3);
    const sph_wf near = wf_mul(s->coh_k, wf_sub(wf_mul(wf_mul(wf_splat(2.0f), t3), r3), s->coh_h6_64));
    const sph_wf c = wf_select(wf_lt(s->h, wf_mul(wf_splat(2.0f), r)), far, near); /* 2r > h */
    return wf_select(wm_and(wf_lt(r, s->h), wf_lt(s->zero, r)), c, s->zero);
}

/* sph_adhesion_a: A(r), eq. 7 (0 outside h/2 < r < h and where the base is
 * not positive; those lanes may hold the root of a negative number, which
 * the select discards) */
static inline sph_wf wide_adhesion(const wide_surface *s, sph_wf r)
{
    const sph_wf base = wf_sub(
        wf_add(wf_div(wf_mul(wf_mul(wf_splat(-4.0f), r), r), s->h), wf_mul(wf_splat(6.0f), r)), s->two_h);
    const sph_wf q = wf_sqrt(wf_sqrt(base)); /* ^(1/4) */
    const sph_wf a = wf_div(wf_mul(s->adh_c, q), s->adh_den);
    const sph_wm live =
        wm_and(wm_and(wf_lt(r, s->h), wf_lt(s->h, wf_mul(wf_splat(2.0f), r))), wf_lt(s->zero, base));
    return wf_select(live, a, s->zero);
}

/* sph_boundary_adhesion_factor with neg_beta = -def.adhesion: s with
 * a_i += s x_ib, 0 unless r > 1e-6 h */
static inline sph_wf wide_adhesion_factor(const wide_surface *s, sph_wf neg_beta, sph_wf beta_b, sph_wf psi_b,
                                          sph_wf r)
{
    const sph_wf f = wf_div(wf_mul(wf_mul(wf_mul(neg_beta, beta_b), psi_b), wide_adhesion(s, r)), r);
    return wf_select(wf_lt(s->eps_r, r), f, s->zero);
}

#endif /* SPH_SIMD_FORMULAS_H */
