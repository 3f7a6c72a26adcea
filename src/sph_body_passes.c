/* SPDX-License-Identifier: MIT */
/* The two passes that exist only while bodies do.
 *
 * body samples: each substep, every body's samples go to the pose at that
 * moment of the step and the boundary is re-sorted, so density, pressure,
 * adhesion and the wall collision of every backend see moving bodies
 * through the same arrays as static walls.
 *
 * body forces: the viscous drag of bodies on the fluid, and the force of the
 * fluid on each body as the exact opposite of every sample's force on the
 * fluid (Newton's third law, Akinci et al. 2012 eq. 13-14): pressure,
 * contact guard, adhesion (Akinci, Akinci & Teschner 2013) and drag. The sum
 * runs over the bodies' samples in sorted order, so it is deterministic.
 * SPH_SOLVER_DFSPH: this pass runs before the solves and gives the bodies
 * adhesion and drag only; the solves add their pressure impulses to the
 * same sums (sph_dfsph.c, boundary_pressure_dv); w->p there is the solver's
 * output, already applied, and DFSPH has no contact guard. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

void sph_pass_body_samples(sph_world *w, sph_substep_info *info)
{
    sph_bodies_place_samples(w);
    /* a body driven to Inf/NaN (a host's bad inertia, say) rolls the step back */
    if (!sph_all_finite(w->bx_insert + sph_dim(w) * w->nb_static, (size_t)w->nbs * sph_dim(w)) ||
        !isfinite(w->body_vmax2)) {
        info->nonfinite = 1;
        return;
    }
    sph_boundary_sort(w, 1);
}

/* Viscous drag between fluid particle i and body sample b
 * (sph_body_drag_factor in sph_formulas.h, shared with the OpenCL kernels):
 * the factor c with a_i += c (v_b - v_i). */
static float drag_factor(const sph_world *w, uint32_t i, uint32_t b, float r)
{
    return sph_body_drag_factor(w->def.viscosity, w->bodies[w->bbody[b]].friction, w->rho[i], w->bpsi[b],
                                w->rho0, sph_kernel_visc_lap(&w->kern, r));
}

void sph_bodies_clear_forces(sph_world *w)
{
    for (uint32_t s = 0; s < w->body_cap; ++s) {
        memset(w->bodies[s].sub_force, 0, sizeof w->bodies[s].sub_force);
        memset(w->bodies[s].sub_torque, 0, sizeof w->bodies[s].sub_torque);
    }
}

void sph_body_add_sample_force(sph_world *w, uint32_t b, const float f[3])
{
    const size_t d = sph_dim(w);
    sph_body *body = &w->bodies[w->bbody[b]];
    const float *xb = w->bx + d * b;
    float r[3] = {0.0f, 0.0f, 0.0f};
    for (size_t k = 0; k < d; ++k) {
        body->sub_force[k] += f[k];
        r[k] = xb[k] - body->pos[k];
    }
    if (d == 2) {
        body->sub_torque[0] += r[0] * f[1] - r[1] * f[0];
    } else {
        body->sub_torque[0] += r[1] * f[2] - r[2] * f[1];
        body->sub_torque[1] += r[2] * f[0] - r[0] * f[2];
        body->sub_torque[2] += r[0] * f[1] - r[1] * f[0];
    }
}

void sph_pass_body_forces(sph_world *w, sph_substep_info *info)
{
    (void)info;
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass;
    const int drag = (w->def.effects & SPH_EFFECT_VISCOSITY) != 0;
    const int adhesion = (w->def.effects & SPH_EFFECT_ADHESION) != 0;
    const int wcsph = w->def.solver == SPH_SOLVER_WCSPH; /* DFSPH: pressure from its solves */

    /* one loop over the bodies' samples and their fluid neighbours: the
     * drag goes to the fluid particle, and everything the sample does to
     * the fluid comes back to the body (sequential, so deterministic; a loop
     * over fluid particles instead would visit every particle's boundary
     * cells: 0.97 ms against 0.11 ms in the 16k dam break with 8 boxes) */
    sph_bodies_clear_forces(w);
    for (uint32_t b = 0; b < w->nb; ++b) {
        if (w->bbody[b] < 0) continue;
        const float *xb = w->bx + d * b, *vb = w->bv + d * b;
        float f[3] = {0.0f, 0.0f, 0.0f};
        SPH_FOR_NEIGHBORS(&w->grid, w->x, xb, h2, {
            const float r = sqrtf(r2);
            float s =
                wcsph ? sph_boundary_pressure_s(w, w->bpsi[b], w->p[j] / (w->rho[j] * w->rho[j]), r) : 0.0f;
            if (adhesion) s += sph_boundary_adhesion_s(w, w->bbeta[b], w->bpsi[b], r);
            const float c = drag ? drag_factor(w, j, b, r) : 0.0f;
            const float *vi = w->v + d * j;
            float *ai = w->a + d * j;
            for (size_t k = 0; k < d; ++k) { /* dx = x_b - x_i: the force on i is m s (x_i - x_b) */
                const float drag_k = c * (vb[k] - vi[k]);
                ai[k] += drag_k;
                f[k] -= m * (-s * dx[k] + drag_k);
            }
        });
        sph_body_add_sample_force(w, b, f);
    }
}

/* The pressure solves' per-sample reaction sums (w->dfsph_bforce: DFSPH's
 * two solves, PBF's corrections) into the bodies, samples in sorted order,
 * after the body forces pass has cleared and filled their substep forces
 * (the order cl/sph_dfsph.cl's dfsph_body_reaction reproduces). */
void sph_bodies_book_reaction(sph_world *w)
{
    if (!w->body_live) return;
    const size_t d = sph_dim(w);
    for (uint32_t b = 0; b < w->nb; ++b) {
        if (w->bbody[b] < 0) continue;
        float f[3] = {0.0f, 0.0f, 0.0f};
        memcpy(f, w->dfsph_bforce + d * b, d * sizeof(float));
        sph_body_add_sample_force(w, b, f);
    }
}
