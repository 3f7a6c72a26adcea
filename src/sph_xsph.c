/* SPDX-License-Identifier: MIT */
/* XSPH, the scalar reference pass (Monaghan 1989, "On the problem of
 * penetration in particle methods", J. Comput. Phys. 82, eq. 2.6): particles
 * move with
 *   dx_i/dt = v_i + epsilon sum_j (m / rho_ij) (v_j - v_i) W_ij,
 *   rho_ij = (rho_i + rho_j) / 2,
 * a velocity blended toward the neighbours'. The blend enters only the
 * position update (sph_integrate_particle), never v, so momentum is kept;
 * it damps particle disorder and interpenetration at fast fronts. Walls do
 * not take part (their samples would act as a no-slip drag). */
#include "sph_internal.h"

void sph_pass_xsph(sph_world *w, sph_substep_info *info)
{
    (void)info;
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, em2 = 2.0f * w->def.xsph_factor * w->mass;
    for (uint32_t i = 0; i < w->n; ++i) {
        const float *xi = w->x + d * i, *vi = w->v + d * i;
        float blend[3] = {0.0f, 0.0f, 0.0f};
        SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
            const float s = em2 / (w->rho[i] + w->rho[j]) * sph_kernel_w(&w->kern, r2);
            for (size_t k = 0; k < d; ++k) blend[k] += s * (w->v[d * j + k] - vi[k]);
        });
        for (size_t k = 0; k < d; ++k) w->xsph[d * i + k] = blend[k];
    }
}
