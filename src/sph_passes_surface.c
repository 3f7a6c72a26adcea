/* Surface tension and adhesion, scalar reference passes, after Akinci,
 * Akinci & Teschner 2013, "Versatile surface tension and adhesion for SPH
 * fluids". Each runs only when its effect is on. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

#ifndef SPH_EFFECTS_COMPILED_OUT /* the benchmark build without the effects' code */

/* Scaled normals, eq. 5: n_i = h sum_j (m / rho_j) grad W_ij. Large only at
 * the free surface, where the neighbourhood is one-sided. */
void sph_pass_normals(sph_world *w, sph_substep_info *info)
{
    (void)info;
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, hm = w->h * w->mass;
    for (uint32_t i = 0; i < w->n; ++i) {
        const float *xi = w->x + d * i;
        float n[3] = {0.0f, 0.0f, 0.0f};
        SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
            const float s = hm / w->rho[j] * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
            for (size_t k = 0; k < d; ++k) n[k] += s * dx[k];
        });
        memcpy(w->normals + d * i, n, d * sizeof(float));
    }
}

/* Cohesion and curvature, eqs. 1, 4 and 6, divided by m_i:
 *   a_i += sum_j K_ij ( -gamma m C(r_ij) x_ij / r_ij - gamma (n_i - n_j) ),
 *   K_ij = 2 rho0 / (rho_i + rho_j)   (symmetric, so momentum is conserved).
 * The cohesion kernel is negative below about h/3.4, which repels close
 * pairs; the curvature term pulls the surface toward smaller area. */
void sph_pass_surface_tension(sph_world *w, sph_substep_info *info)
{
    (void)info;
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass, gamma = w->def.surface_tension, rho0 = w->rho0;
    for (uint32_t i = 0; i < w->n; ++i) {
        const float *xi = w->x + d * i, *ni = w->normals + d * i;
        float acc[3] = {0.0f, 0.0f, 0.0f};
        SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
            const float r = sqrtf(r2);
            if (r > 1e-6f * w->h) { /* j != i, and no direction for coincident pairs */
                const float kij = 2.0f * rho0 / (w->rho[i] + w->rho[j]);
                const float coh = -gamma * m * sph_cohesion_c(w->dim, w->h, r) / r;
                const float *nj = w->normals + d * j;
                for (size_t k = 0; k < d; ++k) acc[k] += kij * (coh * dx[k] - gamma * (ni[k] - nj[k]));
            }
        });
        for (size_t k = 0; k < d; ++k) w->a[d * i + k] += acc[k];
    }
}

/* Adhesion to boundary samples, eq. 7, divided by m_i:
 *   a_i -= sum_b beta_b psi_b A(r_ib) x_ib / r_ib
 * (x_ib = x_i - x_b: the force pulls the fluid toward the solid), with
 * beta_b = def.adhesion times the sample's adhesion factor. */
void sph_pass_adhesion(sph_world *w, sph_substep_info *info)
{
    (void)info;
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h;
    for (uint32_t i = 0; i < w->n; ++i) {
        const float *xi = w->x + d * i;
        float acc[3] = {0.0f, 0.0f, 0.0f};
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
            const float s = sph_boundary_adhesion_s(w, w->bbeta[j], w->bpsi[j], sqrtf(r2));
            for (size_t k = 0; k < d; ++k) acc[k] += s * dx[k];
        });
        for (size_t k = 0; k < d; ++k) w->a[d * i + k] += acc[k];
    }
}

#endif /* SPH_EFFECTS_COMPILED_OUT */
