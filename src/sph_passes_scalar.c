/* SPDX-License-Identifier: MIT */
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

/* Density by summation at particle i, fluid and boundary (Akinci et al.
 * 2012, eq. 4): rho_i = sum_j m W_ij + sum_b psi_b W_ib. Sets
 * w->near_wall[i]; *out_nbrs = fluid neighbours other than i (under the
 * cap, i itself may be left out too), *out_capped = 1 if the cap bit. Also
 * the SIMD path's fallback for a crowded neighbourhood. */
float sph_density_one(const sph_world *w, uint32_t i, uint32_t *out_nbrs, int *out_capped)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass;
    const float *xi = w->x + d * i;
    float rho = 0.0f;
    uint32_t nbrs = 0;
    int capped = 0, self = 0;
    SPH_FOR_NEIGHBORS_CAPPED(&w->grid, w->x, xi, h2, capped, {
        rho += m * sph_kernel_w(&w->kern, r2);
        nbrs += j != i;
        self |= j == i;
    });
    /* the cap left i out of its own cell: its own term still counts, so rho > 0 */
    if (!self) rho += m * sph_kernel_w(&w->kern, 0.0f);
    int near = 0;
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
        rho += w->bpsi[j] * sph_kernel_w(&w->kern, r2);
        near = 1;
    });
    w->near_wall[i] = (uint8_t)near;
    *out_nbrs = nbrs;
    *out_capped = capped;
    return rho;
}

/* The density of every particle, then p_i from the EOS (WCSPH only: a DFSPH
 * world's p is its solver's, kept between substeps). */
void sph_pass_density(sph_world *w, sph_substep_info *info)
{
    const float rho0 = w->rho0;
    const int eos = (int)w->def.eos, clamp = w->def.clamp_negative_pressure;
    const int dfsph = w->def.solver != SPH_SOLVER_WCSPH; /* DFSPH and PBF keep p: their solver's */
    uint64_t pairs = 0;
    uint32_t capped = 0;
    float max_err = 0.0f;
    for (uint32_t i = 0; i < w->n; ++i) {
        uint32_t nbrs;
        int cap_hit;
        const float rho = sph_density_one(w, i, &nbrs, &cap_hit);
        capped += (uint32_t)cap_hit;
        w->rho[i] = rho;
        if (!dfsph)
            w->p[i] = sph_eos_pressure(eos, rho, rho0, w->eos_stiff, w->def.background_pressure,
                                       clamp); /* DFSPH: the solver's */
        pairs += nbrs;
        float err = (rho - rho0) / rho0; /* compression only: see sph_stats */
        if (err > max_err) max_err = err;
    }
    info->neighbor_pairs = pairs;
    info->neighbor_capped = capped;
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
void sph_pressure_one(sph_world *w, uint32_t i)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass;
    const float *xi = w->x + d * i;
    const float pi_term = w->p[i] / (w->rho[i] * w->rho[i]);
    float acc[3] = {w->def.gravity[0], w->def.gravity[1], w->def.gravity[2]};
    SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
        const float pj_term = w->p[j] / (w->rho[j] * w->rho[j]);
        const float s = -m * (pi_term + pj_term) * sph_kernel_grad_factor(&w->kern, sqrtf(r2));
        for (size_t k = 0; k < d; ++k) acc[k] += s * dx[k];
    });
    if (w->near_wall[i]) /* else no sample is within h: the density pass saw none at these positions */
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
            const float s = sph_boundary_pressure_s(w, w->bpsi[j], pi_term, sqrtf(r2));
            for (size_t k = 0; k < d; ++k) acc[k] += s * dx[k];
        });
    memcpy(w->a + d * i, acc, d * sizeof(float));
}

void sph_pass_pressure(sph_world *w, sph_substep_info *info)
{
    (void)info;
    for (uint32_t i = 0; i < w->n; ++i) sph_pressure_one(w, i);
}

/* Viscosity by the kernel Laplacian (Mueller 2003, eq. 14):
 *   a_i += (mu / rho_i) sum_j m (v_j - v_i) / rho_j  L(r_ij)
 * Pairwise antisymmetric (the factor 1/(rho_i rho_j) is symmetric), so it
 * conserves momentum. Walls are free-slip. */
void sph_viscosity_one(sph_world *w, uint32_t i)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h, m = w->mass;
    const float *xi = w->x + d * i, *vi = w->v + d * i;
    float acc[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->grid, w->x, xi, h2, {
        const float s = m / w->rho[j] * sph_kernel_visc_lap(&w->kern, sqrtf(r2));
        const float *vj = w->v + d * j;
        for (size_t k = 0; k < d; ++k) acc[k] += s * (vj[k] - vi[k]);
    });
    const float c = w->visc_scale * w->def.viscosity / w->rho[i]; /* visc_scale: PBF's cap, else 1 */
    for (size_t k = 0; k < d; ++k) w->a[d * i + k] += c * acc[k];
}

void sph_pass_viscosity(sph_world *w, sph_substep_info *info)
{
    (void)info;
    for (uint32_t i = 0; i < w->n; ++i) sph_viscosity_one(w, i);
    if (w->def.wall_friction > 0.0f)
        for (uint32_t i = 0; i < w->n; ++i) sph_wall_drag_one(w, i);
}

/* The static walls' viscous drag (def.wall_friction > 0; walls are free-slip
 * without it): each static sample acts as a fluid neighbour at rest, with its
 * volume psi_b / rho0 for m_j / rho_j (Akinci et al. 2012's boundary
 * viscosity, as sph_body_drag_factor for bodies, whose samples the body
 * forces pass drags instead). */
void sph_wall_drag_one(sph_world *w, uint32_t i)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h;
    const float *xi = w->x + d * i, *vi = w->v + d * i;
    float acc[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, xi, h2, {
        if (w->bbody[j] < 0) {
            const float c =
                sph_body_drag_factor(w->def.viscosity, w->def.wall_friction, w->rho[i], w->bpsi[j], w->rho0,
                                     sph_kernel_visc_lap(&w->kern, sqrtf(r2)));
            for (size_t k = 0; k < d; ++k) acc[k] -= c * vi[k];
        }
    });
    for (size_t k = 0; k < d; ++k) w->a[d * i + k] += acc[k];
}

/* The collision with sample j at dx = x - x_j, r2 = |dx|^2 < rc^2; returns
 * how far it pushed x. A static sample adds its push (rc - r) dx / r to
 * wall (see wall_stop). */
static inline float collide_sample(const sph_world *w, float *x, float *v, uint32_t j, const float *dx,
                                   float r2, float rc, int statics, sph_world *book, float inv_dt,
                                   float wall[3])
{
    const int d = (int)sph_dim(w);
    const float r = sqrtf(r2);
    if (!(r > 1e-6f * w->dx && (statics < 0 || (w->bbody[j] < 0) == statics))) return 0.0f;
    const float push = (rc - r) / r;
    const float *vb = w->bv + (size_t)d * j;
    float vn = 0.0f;
    const int fixed = w->bbody[j] < 0;
    for (int k = 0; k < d; ++k) {
        x[k] += push * dx[k];
        vn += (v[k] - vb[k]) * dx[k];
        if (fixed) wall[k] += push * dx[k];
    }
    if (vn < 0.0f) { /* moving into the sample */
        float f[3] = {0.0f, 0.0f, 0.0f};
        for (int k = 0; k < d; ++k) {
            v[k] -= vn / r2 * dx[k];
            f[k] = sph_collision_reaction(w->mass, vn, r2, dx[k], inv_dt); /* -m dv / dt */
        }
        if (book && w->bbody[j] >= 0) sph_body_add_sample_force(book, j, f);
    }
    return rc - r;
}

/* After the collisions with the static samples in reach: removes what is
 * left of the velocity into the wall along the sum of their pushes, n =
 * sum_j (rc - r_j) dx_j / r_j (cl/sph_common.cl has the same,
 * sph_cl_wall_stop, op for op). Each sample removes only the velocity
 * along its own direction, and in front of the middle of a 3D face between
 * 2 x 2 samples (0.71 spacing from each, so within their 3/4 spacing reach
 * only 0.25 spacings either side of the face) those directions lie nearly
 * in the face: a particle heading straight in kept most of its speed, and
 * the next substep took it on through (issue 26, item 5: a 9 x 9 x 9 block
 * at 100 m/s in a closed one-sample box, 12 of 729 out under WCSPH at the
 * default speed guard; a 3D jet aimed between the samples of a one-sample
 * wall). The pushes' in-face parts cancel there, so n points out of the
 * face and the particle stops. With one sample in reach n is that
 * sample's direction, whose velocity the sample already removed: nothing
 * is left to remove (but rounding). Not under PBF, whose wall walk (sph_pbf_wall_walk) keeps its
 * moves in front of the wall and held these cases already; its velocity
 * is the position change, and the stop changed the settled 2D tank of
 * tests/test_render.c (fluid left in the tank's upper half). */
static inline void wall_stop(const sph_world *w, float *v, const float wall[3], int d)
{
    if (w->def.solver == SPH_SOLVER_PBF) return;
    float n2 = 0.0f, vn = 0.0f;
    for (int k = 0; k < d; ++k) {
        n2 += wall[k] * wall[k];
        vn += v[k] * wall[k];
    }
    if (n2 > 0.0f && vn < 0.0f)
        for (int k = 0; k < d; ++k) v[k] -= vn / n2 * wall[k];
}

/* Keeps a particle at least 3/4 spacing from every boundary sample: pushes it
 * back out along the sample's direction and removes the velocity into it
 * (relative to the sample's: a moving body carries the fluid before it).
 * This is the collision step games use for containers (Mueller et al. 2003,
 * section 6); it is what stops tunnelling where a one-sample wall or the gap
 * between samples (0.71 spacing from each in a 3D face) lets the contact
 * force through. At rest spacing (1 dx) it never acts. */
/* statics: -1 all samples, 0 the bodies' only, 1 the static walls' only.
 * book (NULL or the world itself, with the substep's 1/dt): the velocity a
 * body sample removes is that body's, booked as the force -m dv / dt, so
 * the collision conserves momentum (SPH_SOLVER_DFSPH, which has no contact
 * guard to keep particles out of the collision's reach; WCSPH's guard does,
 * and its passes pass NULL). */
static void sph_wall_collide(const sph_world *w, float *x, float *v, int statics, sph_world *book,
                             float inv_dt)
{
    const float rc = 0.75f * w->dx;
    float wall[3] = {0.0f, 0.0f, 0.0f};
    SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, x, rc * rc,
                      { (void)collide_sample(w, x, v, j, dx, r2, rc, statics, book, inv_dt, wall); });
    wall_stop(w, v, wall, (int)sph_dim(w));
}

/* sph_wall_collide over the given samples only, in their order, with the
 * difference and distance computed as the grid loop does. The samples are
 * all those within h of where the particle was at the density pass; that
 * holds every sample in reach as long as the particle stays within
 * h - 3/4 dx of there: `budget` is what the step left of that distance.
 * Returns 0 if the pushes used it up (the caller then searches the grid). */
static int wall_collide_samples(const sph_world *w, float *x, float *v, const int32_t *samples,
                                uint32_t count, float budget)
{
    const float rc = 0.75f * w->dx;
    const int dim = (int)sph_dim(w), per = w->bgrid.periodic;
    float pushed = 0.0f, wall[3] = {0.0f, 0.0f, 0.0f};
    for (uint32_t q = 0; q < count; ++q) {
        const uint32_t j = (uint32_t)samples[q];
        float dx[3] = {0.0f, 0.0f, 0.0f}, r2 = 0.0f;
        for (int k = 0; k < dim; ++k) {
            dx[k] = x[k] - w->bx[(size_t)dim * j + k];
            if (per) dx[k] = sph_min_image(dx[k], w->bgrid.period[k], w->bgrid.half_period[k]);
            r2 += dx[k] * dx[k];
        }
        if (r2 < rc * rc) pushed += collide_sample(w, x, v, j, dx, r2, rc, -1, NULL, 0.0f, wall);
    }
    wall_stop(w, v, wall, dim);
    return pushed < budget;
}

/* The wall collision after a particle's step (sph_integrate_particle's
 * second half). Static samples do not move, so a particle that moved less
 * than h - 3/4 dx can reach only samples that were within h at the density
 * pass: none (sph_collide_needed says so: the search would find nothing,
 * and it was a quarter of the SIMD step at 64k particles, measured with
 * perf), or those the caller listed. Bodies' samples move, so a world with
 * live bodies always searches. */
void sph_particle_collide(const sph_world *w, float *x, float *v, sph_wall_near near, float step2, float dt,
                          sph_world *book)
{
    if (!sph_collide_needed(w, near.any, step2)) return;
    const size_t d = sph_dim(w);
    const float margin = w->h - 0.75f * w->dx;
    if (!w->body_live && margin > 0.0f && step2 < margin * margin && near.samples) {
        float x0[3], v0[3];
        memcpy(x0, x, d * sizeof(float));
        memcpy(v0, v, d * sizeof(float));
        if (wall_collide_samples(w, x, v, near.samples, near.count, margin - sqrtf(step2))) return;
        memcpy(x, x0, d * sizeof(float)); /* pushed too far for the list: search as below */
        memcpy(v, v0, d * sizeof(float));
    }
    if (!w->body_live)
        sph_wall_collide(w, x, v, -1, NULL, 0.0f);
    else {
        /* the bodies' samples first, then the static walls, so the walls
         * have the last word: a heavy body pressing fluid against a wall
         * pushed a particle into it otherwise (test_stability's very heavy
         * body, measured) */
        sph_wall_collide(w, x, v, 0, book, 1.0f / dt);
        sph_wall_collide(w, x, v, 1, NULL, 0.0f);
    }
}

int sph_integrate_particle(const sph_world *w, float *x, float *v, const float *a, const float *xsph,
                           sph_wall_near near, float dt, float *out_v2, sph_world *book)
{
    float step2;
    const int clamped = sph_particle_advance(w, x, v, a, xsph, dt, w->dim, out_v2, &step2);
    sph_particle_collide(w, x, v, near, step2, dt, book);
    return clamped;
}

/* This substep's dt from the largest squared speed and acceleration; shared
 * by every host-array backend's integrate pass (sph_substep_dt picks it). */
float sph_integrate_dt(sph_world *w, float vmax2, float amax2, sph_substep_info *info)
{
    info->max_accel = sqrtf(amax2);
    if (w->body_vmax2 > vmax2) vmax2 = w->body_vmax2; /* a fast body must not skip past particles */
    const float dt = sph_substep_dt(w, sqrtf(vmax2), info->max_accel);
    w->substep_dt = dt;
    return dt;
}

/* Chooses this substep's dt from the limits, then symplectic Euler:
 * v += a dt, x += v dt, with speeds clamped to def.max_speed (a guard: weakly
 * compressible SPH is not valid near the speed of sound, and an unbounded
 * speed is how a bad configuration explodes). Particles that leave the
 * domain are removed. */
/* This substep's dt from the host arrays' largest speed and acceleration
 * (the reduction the scalar integrate and the scalar DFSPH divergence solve
 * share). */
float sph_host_substep_dt(sph_world *w, sph_substep_info *info)
{
    const size_t d = sph_dim(w);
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
    return sph_integrate_dt(w, vmax2, amax2, info);
}

void sph_pass_integrate(sph_world *w, sph_substep_info *info)
{
    const size_t d = sph_dim(w);
    const float dt = sph_host_substep_dt(w, info);

    int out = 0;
    float new_vmax2 = 0.0f;
    uint32_t clamped = 0;
    for (uint32_t i = 0; i < w->n; ++i) {
        float *x = w->x + d * i;
        float v2 = 0.0f;
        clamped += (uint32_t)sph_integrate_particle(w, x, w->v + d * i, w->a + d * i, sph_xsph_of(w, i),
                                                    sph_wall_near_flag(w, i), dt, &v2, NULL);
        if (v2 > new_vmax2) new_vmax2 = v2;
        if (!sph_all_finite(x, d) || !isfinite(v2)) info->nonfinite = 1;
        const int inside = sph_domain_keep(w, x);
        w->slot_map[i] = inside ? 0u : UINT32_MAX;
        out |= !inside;
    }
    info->max_speed = sqrtf(new_vmax2);
    info->speed_clamped += clamped;
    if (info->nonfinite) return; /* the driver restores the saved state */
    if (out) w->stats.removed_out_of_domain += sph_particles_compact(w);
}
