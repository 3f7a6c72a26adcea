/* SPDX-License-Identifier: MIT */
/* Static solid boundaries as boundary samples with volumes (Akinci, Ihmsen,
 * Akinci, Solenthaler & Teschner 2012, "Versatile rigid-fluid coupling for
 * incompressible SPH"): each sample b gets V_b = 1 / sum_k W(x_b - x_k) over
 * the boundary samples k (itself included), and psi_b = rho0 V_b, so sparse
 * and dense samplings push equally hard.
 *
 * One change to the paper: V_b is capped at the rest-lattice volume m / rho0.
 * Akinci's volume is exact inside a wall whose samples surround b, but the
 * fluid-facing layer of a multi-layer wall has neighbours on one side only
 * and would count about twice (measured: +6 % density next to a two-layer
 * wall, +18 % next to a single layer, with poly6 at h = 2.1 dx). With the cap
 * and walls at least one support radius thick, a fluid lattice next to a wall
 * sees density rho0. sph_world_add_boundary_box makes walls that thick. */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

void sph_boundary_volumes(sph_world *w, const float *x, uint32_t count, float *out_psi)
{
    const size_t d = sph_dim(w);
    const float h2 = w->h * w->h;
    sph_grid_build(&w->bgrid, x, count);
    for (uint32_t k = 0; k < count; ++k) { /* the group, sorted, for the neighbour loop */
        memcpy(w->bx + d * k, x + d * w->bgrid.perm[k], d * sizeof(float));
        if (w->bgrid.periodic) sph_grid_wrap_point(&w->bgrid, w->bx + d * k);
    }
    for (uint32_t k = 0; k < count; ++k) {
        const float *p = w->bx + d * k;
        float sum = 0.0f;
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p, h2, { sum += sph_kernel_w(&w->kern, r2); });
        const float psi = w->rho0 / sum; /* sum >= W(0) > 0: the sample itself */
        out_psi[w->bgrid.perm[k]] = psi < w->mass ? psi : w->mass;
    }
}

void sph_boundary_sort(sph_world *w, int moved_only)
{
    const size_t d = sph_dim(w);
    sph_grid_build(&w->bgrid, w->bx_insert, w->nb);
    for (uint32_t k = 0; k < w->nb; ++k) {
        const uint32_t s = w->bgrid.perm[k];
        memcpy(w->bx + d * k, w->bx_insert + d * s, d * sizeof(float));
        /* the passes' copy lies in the period, as the particles do (the
         * minimum image needs |x_i - x_b| < 1.5 L); queries keep the caller's */
        if (w->bgrid.periodic) sph_grid_wrap_point(&w->bgrid, w->bx + d * k);
        memcpy(w->bv + d * k, w->bv_insert + d * s, d * sizeof(float));
        w->bpsi[k] = w->bpsi_insert[s];
        w->bbeta[k] = w->bbeta_insert[s];
        w->bbody[k] = w->bbody_insert[s];
    }
    w->stats.boundary_count = w->nb;
    if (moved_only && w->impl->boundary_moved) {
        w->impl->boundary_moved(w);
        return;
    }
    sph_pipeline_compose(w); /* adhesion and the body passes exist only with samples */
    sph_backend_host_changed(w);
}

void sph_boundary_rebuild(sph_world *w)
{
    w->coarse.clear_valid = 0; /* the wall clearance map saw the old samples */
    sph_boundary_volumes(w, w->bx_insert, w->nb_static, w->bpsi_insert);
    sph_boundary_sort(w, 0);
}

void sph_boundary_shift_bodies(sph_world *w, uint32_t new_static)
{
    const size_t d = sph_dim(w), from = w->nb_static, n = w->nbs;
    if (new_static == from || n == 0) return;
    memmove(w->bx_insert + d * new_static, w->bx_insert + d * from, n * d * sizeof(float));
    memmove(w->bv_insert + d * new_static, w->bv_insert + d * from, n * d * sizeof(float));
    memmove(w->bpsi_insert + new_static, w->bpsi_insert + from, n * sizeof(float));
    memmove(w->bbeta_insert + new_static, w->bbeta_insert + from, n * sizeof(float));
    memmove(w->bbody_insert + new_static, w->bbody_insert + from, n * sizeof(int32_t));
}

/* Adding static samples: make room after the existing ones (the bodies'
 * block moves up) and return where the caller writes `count` positions;
 * then commit_static gives them their factors and volumes. */
static float *reserve_static(sph_world *w, uint32_t count)
{
    sph_boundary_shift_bodies(w, w->nb_static + count);
    return w->bx_insert + sph_dim(w) * w->nb_static;
}

static void commit_static(sph_world *w, uint32_t count)
{
    const size_t d = sph_dim(w);
    for (uint32_t k = w->nb_static; k < w->nb_static + count; ++k) {
        w->bbeta_insert[k] = w->boundary_adhesion;
        w->bbody_insert[k] = -1;
        for (size_t c = 0; c < d; ++c) w->bv_insert[d * k + c] = 0.0f;
    }
    w->nb_static += count;
    w->nb += count;
    sph_boundary_rebuild(w);
}

static sph_status append_samples(sph_world *w, const char *fn, uint32_t count)
{
    if (count > w->bcap_static - w->nb_static)
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "%u boundary samples asked; capacity %u (def.boundary_capacity), %u in use; nothing "
                        "added",
                        (unsigned)count, (unsigned)w->bcap_static, (unsigned)w->nb_static);
    return SPH_OK;
}

sph_status sph_world_add_boundary_particles(sph_world *w, uint32_t count, const float *positions)
{
    static const char *fn = "sph_world_add_boundary_particles";
    if (!w) return SPH_ERR_MISUSE;
    if (count == 0) return SPH_OK;
    if (!positions) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "positions is NULL");
    sph_status st = append_samples(w, fn, count);
    if (st != SPH_OK) return st;
    const size_t d = (size_t)w->dim;
    if (!sph_all_finite(positions, count * d))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in the input; nothing added");
    memcpy(reserve_static(w, count), positions, count * d * sizeof(float));
    commit_static(w, count);
    return SPH_OK;
}

/* Per axis, the sample coordinates of a container: `layers` wall layers below
 * min and above max at the fluid spacing (so a fluid lattice half a spacing
 * inside meets the first layer one spacing away), and the inner span split
 * evenly at no more than one spacing. */
typedef struct box_axis {
    int layers, inner;
    float min, max, dx, inner_step;
} box_axis;

static float axis_coord(const box_axis *a, int i, int *is_wall, int *is_upper)
{
    *is_upper = 0;
    if (i < a->layers) {
        *is_wall = 1;
        return a->min - a->dx * (0.5f + (float)(a->layers - 1 - i));
    }
    i -= a->layers;
    if (i < a->inner) {
        *is_wall = 0;
        return a->min + a->inner_step * (0.5f + (float)i);
    }
    i -= a->inner;
    *is_wall = 1;
    *is_upper = 1;
    return a->max + a->dx * (0.5f + (float)i);
}

/* Samples of a container, in closed form: the whole lattice minus the
 * interior, minus the top wall when it is open. */
static uint64_t box_sample_count(const box_axis ax[3], int dim, int open_top)
{
    uint64_t all = 1, inner = 1, top = (uint64_t)ax[1].layers;
    for (int d = 0; d < dim; ++d) {
        all *= (uint64_t)(ax[d].inner + 2 * ax[d].layers);
        inner *= (uint64_t)ax[d].inner;
        if (d != 1) top *= (uint64_t)(ax[d].inner + 2 * ax[d].layers);
    }
    return all - inner - (open_top ? top : 0u);
}

/* Writes the samples of a container (box_sample_count of them). */
static uint64_t box_samples(const box_axis ax[3], int dim, int open_top, float *out)
{
    int n[3] = {1, 1, 1};
    for (int d = 0; d < dim; ++d) n[d] = ax[d].inner + 2 * ax[d].layers;
    uint64_t k = 0;
    for (int iz = 0; iz < n[2]; ++iz)
        for (int iy = 0; iy < n[1]; ++iy)
            for (int ix = 0; ix < n[0]; ++ix) {
                int idx[3] = {ix, iy, iz}, any_wall = 0, top = 0;
                float p[3];
                for (int d = 0; d < dim; ++d) {
                    int wall, upper;
                    p[d] = axis_coord(&ax[d], idx[d], &wall, &upper);
                    any_wall |= wall;
                    if (d == 1 && upper) top = 1;
                }
                if (!any_wall) { /* jump over the interior run along x */
                    ix += ax[0].inner - 1;
                    continue;
                }
                if (open_top && top) continue;
                for (int d = 0; d < dim; ++d) out[(size_t)dim * k + d] = p[d];
                ++k;
            }
    return k;
}

sph_status sph_world_add_boundary_box(sph_world *w, const float inner_min[3], const float inner_max[3],
                                      float thickness, uint32_t flags, uint32_t *out_count)
{
    static const char *fn = "sph_world_add_boundary_box";
    if (!w) return SPH_ERR_MISUSE;
    if (!inner_min || !inner_max)
        return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "inner_min and inner_max are required");
    const int dim = w->dim;
    if (!sph_all_finite(inner_min, (size_t)dim) || !sph_all_finite(inner_max, (size_t)dim) ||
        !isfinite(thickness))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in the box");
    if (!(thickness > 0.0f) || (flags & ~(uint32_t)SPH_BOX_OPEN_TOP))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "thickness must be > 0, flags known");
    box_axis ax[3];
    memset(ax, 0, sizeof ax);
    if (thickness / w->dx > 1000.0f)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "thickness %g is over 1000 spacings",
                        (double)thickness);
    /* at least one support radius of wall, so the kernel never sees past it */
    int layers = (int)floorf(thickness / w->dx + 0.5f);
    const int min_layers = (int)ceilf(w->h / w->dx - 1e-3f);
    if (layers < min_layers) layers = min_layers;
    for (int d = 0; d < dim; ++d) {
        float span = inner_max[d] - inner_min[d];
        if (!(span > 0.0f))
            return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "inner_max[%d] <= inner_min[%d]", d, d);
        double inner = ceil((double)span / (double)w->dx - 1e-4);
        if (inner > 1e6)
            return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                            "box spans %g spacings; at most 1e6 an axis", inner);
        /* along a periodic axis the box has no end walls: the side walls run
         * through [inner_min, inner_max] evenly spaced, so given the period
         * they join across the seam (a channel: sph.h) */
        ax[d].layers = w->grid.ncell[d] ? 0 : layers;
        ax[d].inner = (int)inner;
        ax[d].min = inner_min[d];
        ax[d].max = inner_max[d];
        ax[d].dx = w->dx;
        ax[d].inner_step = span / (float)inner;
    }
    const int open_top = (flags & SPH_BOX_OPEN_TOP) != 0;
    uint64_t count = box_sample_count(ax, dim, open_top);
    if (count > (uint64_t)(w->bcap_static - w->nb_static))
        return sph_fail(&w->log, SPH_ERR_CAPACITY_EXCEEDED, fn,
                        "box needs %llu boundary samples; capacity %u (def.boundary_capacity), %u in use; "
                        "nothing added",
                        (unsigned long long)count, (unsigned)w->bcap_static, (unsigned)w->nb_static);
    box_samples(ax, dim, open_top, reserve_static(w, (uint32_t)count)); /* writes `count` */
    commit_static(w, (uint32_t)count);
    if (out_count) *out_count = (uint32_t)count;
    return SPH_OK;
}

sph_status sph_world_set_boundary_adhesion(sph_world *w, float factor)
{
    if (!w) return SPH_ERR_MISUSE;
    if (!isfinite(factor) || factor < 0.0f)
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, "sph_world_set_boundary_adhesion",
                        "factor %g must be finite and >= 0", (double)factor);
    w->boundary_adhesion = factor;
    return SPH_OK;
}

sph_status sph_world_query_boundary(const sph_world *w, float *out_positions, uint32_t capacity,
                                    uint32_t *out_count)
{
    static const char *fn = "sph_world_query_boundary";
    if (!w) return SPH_ERR_MISUSE;
    if (out_count) *out_count = w->nb;
    if (capacity < w->nb)
        return sph_fail(&w->log, SPH_ERR_BUFFER_TOO_SMALL, fn, "%u samples, buffer holds %u", (unsigned)w->nb,
                        (unsigned)capacity);
    if (!out_positions && w->nb) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "out_positions is NULL");
    if (w->nb) memcpy(out_positions, w->bx_insert, (size_t)w->nb * (size_t)w->dim * sizeof(float));
    return SPH_OK;
}
