/* SPDX-License-Identifier: MIT */
/* Surface tension and adhesion, scalar reference passes, after Akinci,
 * Akinci & Teschner 2013, "Versatile surface tension and adhesion for SPH
 * fluids". Each runs only when its effect is on. The per-particle functions
 * are shared with the SIMD path (src/sph_simd_surface.c), which calls them
 * for particles whose neighbour list overflowed. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

#ifndef SPH_EFFECTS_COMPILED_OUT /* the benchmark build without the effects' code */

/* Scaled normals, eq. 5: n_i = h sum_j (m / rho_j) grad W_ij. Large only at
 * the free surface, where the neighbourhood is one-sided. */
void sph_normals_one(sph_world *w, uint32_t i, size_t axis, size_t item)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, hm = w->h * w->mass;
    const float *xi = w->x + d * i;
    float n[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
        const float s = hm / w->rho[j] * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
        for (size_t k = 0; k < d; ++k) n[k] += s * dx[k];
    });
    for (size_t k = 0; k < d; ++k) w->normals[k * axis + i * item] = n[k];
}

void sph_pass_normals(sph_world *w, sph_substep_info *info)
{
    (void)info;
    for (uint32_t i = 0; i < w->n; ++i) sph_normals_one(w, i, 1, sph_dim(w));
}

/* Cohesion and curvature, eqs. 1, 4 and 6, divided by m_i:
 *   a_i += sum_j K_ij ( -gamma m C(r_ij) x_ij / r_ij - gamma (n_i - n_j) ),
 *   K_ij = 2 rho0 / (rho_i + rho_j)   (symmetric, so momentum is conserved).
 * The cohesion kernel is negative below about h/3.4, which repels close
 * pairs; the curvature term pulls the surface toward smaller area. */
void sph_surface_tension_one(sph_world *w, uint32_t i, size_t axis, size_t item)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass, gamma = w->def.surface_tension, rho0 = w->rho0;
    const float *xi = w->x + d * i, *ni = w->normals + i * item;
    float acc[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
        const float r = sqrtf(r2);
        if (r > 1e-6f * w->h) { /* j != i, and no direction for coincident pairs */
            const float kij = 2.0f * rho0 / (w->rho[i] + w->rho[j]);
            const float coh = -gamma * m * sph_cohesion_c(w->dim, w->h, r) / r;
            const float *nj = w->normals + j * item;
            for (size_t k = 0; k < d; ++k)
                acc[k] += kij * (coh * dx[k] - gamma * (ni[k * axis] - nj[k * axis]));
        }
    });
    for (size_t k = 0; k < d; ++k) w->a[d * i + k] += acc[k];
}

void sph_pass_surface_tension(sph_world *w, sph_substep_info *info)
{
    (void)info;
    for (uint32_t i = 0; i < w->n; ++i) sph_surface_tension_one(w, i, 1, sph_dim(w));
}

/* Adhesion to boundary samples, eq. 7, divided by m_i:
 *   a_i -= sum_b beta_b psi_b A(r_ib) x_ib / r_ib
 * (x_ib = x_i - x_b: the force pulls the fluid toward the solid), with
 * beta_b = def.adhesion times the sample's adhesion factor. The bodies'
 * share of it comes back to them in sph_pass_body_forces, not here. */
void sph_adhesion_one(sph_world *w, uint32_t i)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h;
    const float *xi = w->x + d * i;
    float acc[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
        const float s = sph_boundary_adhesion_s(w, w->bbeta[j], w->bpsi[j], sqrtf(r2));
        for (size_t k = 0; k < d; ++k) acc[k] += s * dx[k];
    });
    for (size_t k = 0; k < d; ++k) w->a[d * i + k] += acc[k];
}

void sph_pass_adhesion(sph_world *w, sph_substep_info *info)
{
    (void)info;
    for (uint32_t i = 0; i < w->n; ++i) sph_adhesion_one(w, i);
}

#endif /* SPH_EFFECTS_COMPILED_OUT */
