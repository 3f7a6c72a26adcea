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

#endif /* SPH_SIMD_FORMULAS_H */
