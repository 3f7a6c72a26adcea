/* The scalar reference passes of one substep. Every other backend is tested
 * against these; they favour plain loops over speed. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>


void sph_pass_sort(sph_world *w, sph_substep_info *info)
{
    (void)info;
    sph_grid_build(&w->grid, w->x, w->n);
    sph_particles_apply_sort(w);
}

/* Density by summation, fluid and boundary (Akinci et al. 2012, eq. 4):
 * rho_i = sum_j m W_ij + sum_b psi_b W_ib; then p_i from the EOS. */
void sph_pass_density(sph_world *w, sph_substep_info *info)
{
    const size_t d = (size_t)w->dim;
    const float h2 = w->h * w->h, m = w->mass, rho0 = w->rho0;
    const int eos = (int)w->def.eos, clamp = w->def.clamp_negative_pressure;
    uint64_t pairs = 0;
    float max_err = 0.0f;
    for (uint32_t i = 0; i < w->n; ++i) {
        const float *xi = w->x + d * i;
        float rho = 0.0f;
        uint32_t nbrs = 0;
        SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
            rho += m * sph_kernel_w(&w->kern, r2);
            ++nbrs;
        });
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, { rho += w->bpsi[j] * sph_kernel_w(&w->kern, r2); });
        w->rho[i] = rho;
        w->p[i] = sph_eos_pressure(eos, rho, rho0, w->eos_stiff, clamp);
        pairs += nbrs - 1; /* self excluded */
        float err = (rho - rho0) / rho0; /* compression only: see sph_stats */
        if (err > max_err) max_err = err;
    }
    info->neighbor_pairs = pairs;
    info->max_density_error = max_err;
}

/* Gravity plus the symmetric pressure acceleration (Mueller 2003, eq. 10 in
 * the symmetric form of Monaghan 1992):
 *   a_i = g - sum_j m (p_i/rho_i^2 + p_j/rho_j^2) grad W_ij
 * and from boundary samples (Akinci et al. 2012, eq. 10):
 *   a_i -= sum_b psi_b (p_i/rho_i^2) grad W_ib.
 * This single term is the force that matches the boundary's share of the
 * density sum (d rho_i/dt has sum_b psi_b v_ib . grad W_ib), so walls do no
 * net work over an impact. The doubled "mirrored pressure" variant some codes
 * use pushes twice as hard and was measured to inject energy at every impact
 * (+13 % total energy when a 2D dam break hits the far wall). */
void sph_pass_pressure(sph_world *w, sph_substep_info *info)
{
    (void)info;
    const size_t d = (size_t)w->dim;
    const float h2 = w->h * w->h, m = w->mass;
    for (uint32_t i = 0; i < w->n; ++i) {
        const float *xi = w->x + d * i;
        const float pi_term = w->p[i] / (w->rho[i] * w->rho[i]);
        float acc[3] = {w->def.gravity[0], w->def.gravity[1], w->def.gravity[2]};
        SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
            const float pj_term = w->p[j] / (w->rho[j] * w->rho[j]);
            const float s = -m * (pi_term + pj_term) * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
            for (size_t k = 0; k < d; ++k) acc[k] += s * dx[k];
        });
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
            const float s = -w->bpsi[j] * pi_term * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
            for (size_t k = 0; k < d; ++k) acc[k] += s * dx[k];
        });
        memcpy(w->a + d * i, acc, d * sizeof(float));
    }
}

/* Viscosity by the kernel Laplacian (Mueller 2003, eq. 14):
 *   a_i += (mu / rho_i) sum_j m (v_j - v_i) / rho_j  L(r_ij)
 * Pairwise antisymmetric (the factor 1/(rho_i rho_j) is symmetric), so it
 * conserves momentum. Walls are free-slip. */
void sph_pass_viscosity(sph_world *w, sph_substep_info *info)
{
    (void)info;
    const size_t d = (size_t)w->dim;
    const float h2 = w->h * w->h, m = w->mass, mu = w->def.viscosity;
    for (uint32_t i = 0; i < w->n; ++i) {
        const float *xi = w->x + d * i, *vi = w->v + d * i;
        float acc[3] = {0.0f, 0.0f, 0.0f};
        SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
            const float s = m / w->rho[j] * sph_kernel_visc_lap(&w->kern, sqrtf(r2));
            const float *vj = w->v + d * j;
            for (size_t k = 0; k < d; ++k) acc[k] += s * (vj[k] - vi[k]);
        });
        const float c = mu / w->rho[i];
        for (size_t k = 0; k < d; ++k) w->a[d * i + k] += c * acc[k];
    }
}

float sph_integrate_dt(sph_world *w, float vmax2, float amax2, sph_substep_info *info)
{
    info->max_accel = sqrtf(amax2);
    const float limit = sph_timestep_limit(w, sqrtf(vmax2), info->max_accel);
    /* Spread the rest of the caller's dt evenly over the substeps it needs;
     * when the cap allows fewer, take the limit and let the rest drop. */
    float dt = limit;
    const float needed = ceilf(w->step_remaining / limit);
    if (needed <= (float)w->substeps_left) dt = w->step_remaining / (needed > 1.0f ? needed : 1.0f);
    w->substep_dt = dt;
    return dt;
}

/* Chooses this substep's dt from the limits, then symplectic Euler:
 * v += a dt, x += v dt. Particles that leave the domain are removed. */
void sph_pass_integrate(sph_world *w, sph_substep_info *info)
{
    const size_t d = (size_t)w->dim;
    float vmax2 = 0.0f, amax2 = 0.0f;
    for (uint32_t i = 0; i < w->n; ++i) {
        float v2 = 0.0f, a2 = 0.0f;
        for (size_t k = 0; k < d; ++k) {
            v2 += w->v[d * i + k] * w->v[d * i + k];
            a2 += w->a[d * i + k] * w->a[d * i + k];
        }
        if (v2 > vmax2) vmax2 = v2;
        if (a2 > amax2) amax2 = a2;
    }
    const float dt = sph_integrate_dt(w, vmax2, amax2, info);

    int out = 0;
    float new_vmax2 = 0.0f;
    for (uint32_t i = 0; i < w->n; ++i) {
        float *x = w->x + d * i, *v = w->v + d * i;
        const float *a = w->a + d * i;
        float v2 = 0.0f;
        for (size_t k = 0; k < d; ++k) {
            v[k] += a[k] * dt;
            x[k] += v[k] * dt;
            v2 += v[k] * v[k];
        }
        if (v2 > new_vmax2) new_vmax2 = v2;
        if (!sph_all_finite(x, d) || !isfinite(v2)) info->nonfinite = 1;
        int inside = 1;
        for (size_t k = 0; k < d; ++k)
            inside &= (x[k] >= w->def.domain_min[k]) & (x[k] <= w->def.domain_max[k]);
        w->slot_map[i] = inside ? 0u : UINT32_MAX;
        out |= !inside;
    }
    info->max_speed = sqrtf(new_vmax2);
    if (info->nonfinite) return; /* the driver restores the saved state */
    if (out) w->stats.removed_out_of_domain += sph_particles_compact(w);
}
