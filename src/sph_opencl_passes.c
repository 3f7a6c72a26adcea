/* SPDX-License-Identifier: MIT */
/* The OpenCL backend's passes of the shared pipeline and of SPH_SOLVER_WCSPH:
 * the sort (cl/sph_sort.cl, cl/sph_scan.cl), density (cl/sph_density.cl),
 * WCSPH pressure with viscosity (cl/sph_pressure.cl), surface tension
 * (cl/sph_surface_tension.cl), adhesion (cl/sph_adhesion.cl) and the body
 * forces (cl/sph_bodies.cl). The integration is src/sph_opencl_integrate.c,
 * DFSPH's passes src/sph_opencl_dfsph.c and PBF's src/sph_opencl_pbf.c. */
#include "sph_opencl_internal.h"

#include <string.h>

void sph_cl_pass_sort(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = sph_cl_state(w);
    const uint32_t n = w->n;
    if (n == 0) return;
    const int P = SPH_PASS_SORT;
    sph_cl_fill_zero(w, st, st->start, ((size_t)st->table + 1) * sizeof(cl_uint), P);
    sph_cl_set_args(w, st, K_HASH, "mumummmm", st->x, n, st->params, st->table - 1, st->cell2, st->bucket,
                    st->start, st->rank);
    sph_cl_run(w, st, K_HASH, P, n, 0);
    sph_cl_scan(w, st, st->start, st->table + 1, P);
    sph_cl_set_args(w, st, K_SCATTER, "mummm", st->bucket, n, st->start, st->rank, st->perm);
    sph_cl_run(w, st, K_SCATTER, P, n, 0);
    sph_cl_set_args(w, st, K_BUCKET_SORT, "mum", st->start, st->table, st->perm);
    sph_cl_run(w, st, K_BUCKET_SORT, P, st->table, 0);
    sph_cl_set_args(w, st, K_REORDER, "mummmmmmmmmmu", st->perm, n, st->x, st->v, st->id, st->cell2, st->x2,
                    st->v2, st->id2, st->cell, st->xsoa, st->csoa, st->soa_stride);
    sph_cl_run(w, st, K_REORDER, P, n, 0);
    sph_cl_swap_mem(&st->x, &st->x2);
    sph_cl_swap_mem(&st->v, &st->v2);
    sph_cl_swap_mem(&st->id, &st->id2);
    /* DFSPH and PBF: p is the next warm start, so it moves with its particle */
    const int reorder_p = st->k[K_DFSPH_REORDER_P] ? K_DFSPH_REORDER_P : K_PBF_REORDER_P;
    if (st->k[reorder_p]) {
        sph_cl_set_args(w, st, reorder_p, "mumm", st->perm, n, st->p, st->p2);
        sph_cl_run(w, st, reorder_p, P, n, 0);
        sph_cl_swap_mem(&st->p, &st->p2);
    }
    st->host_valid = 0;
    st->ids_stale = 1;
}

void sph_cl_pass_density(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = sph_cl_state(w);
    if (w->n == 0) return;
    sph_cl_set_args(w, st, K_DENSITY, "mummummmummmmmmmmmmmum", st->x, w->n, st->params, st->start,
                    st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->rho, st->p,
                    st->nbr, st->bnbr, st->nlist, st->blist, st->pterm, st->mr, st->xsoa, st->csoa,
                    st->soa_stride, st->capped);
    sph_cl_run(w, st, K_DENSITY, SPH_PASS_DENSITY, w->n, st->local);
}

void sph_cl_pass_pressure(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = sph_cl_state(w);
    if (w->n == 0) return;
    sph_cl_set_args(w, st, K_PRESSURE, "mummmummmummmmmmmmmmm", st->x, w->n, st->params, st->start, st->cell,
                    st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->rho, st->p,
                    st->v, st->nbr, st->bnbr, st->nlist, st->blist, st->a, st->pterm, st->mr);
    sph_cl_run(w, st, K_PRESSURE, SPH_PASS_PRESSURE, w->n, st->local);
}

/* Surface tension (cl/sph_surface_tension.cl): the normals after density,
 * then cohesion and curvature added to a after pressure and viscosity, as
 * the scalar pipeline orders them. */
void sph_cl_pass_normals(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = sph_cl_state(w);
    if (w->n == 0) return;
    sph_cl_set_args(w, st, K_NORMALS, "mummmummmm", st->x, w->n, st->params, st->start, st->cell,
                    st->table - 1, st->rho, st->nbr, st->nlist, st->normals);
    sph_cl_run(w, st, K_NORMALS, SPH_PASS_NORMALS, w->n, sph_cl_group_for(st, K_NORMALS));
}

void sph_cl_pass_surface_tension(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = sph_cl_state(w);
    if (w->n == 0) return;
    sph_cl_set_args(w, st, K_SURFACE_TENSION, "mummmummmmm", st->x, w->n, st->params, st->start, st->cell,
                    st->table - 1, st->rho, st->nbr, st->nlist, st->normals, st->a);
    sph_cl_run(w, st, K_SURFACE_TENSION, SPH_PASS_SURFACE_TENSION, w->n,
               sph_cl_group_for(st, K_SURFACE_TENSION));
}

/* Adhesion (cl/sph_adhesion.cl) over the wall samples density listed. */
void sph_cl_pass_adhesion(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = sph_cl_state(w);
    if (w->n == 0) return;
    sph_cl_set_args(w, st, K_ADHESION, "mummmmummmmm", st->x, w->n, st->params, st->bx, st->bstart, st->bcell,
                    st->btable - 1, st->bpsi, st->bbeta, st->bnbr, st->blist, st->a);
    sph_cl_run(w, st, K_ADHESION, SPH_PASS_ADHESION, w->n, sph_cl_group_for(st, K_ADHESION));
}

/* The viscosity sum runs inside the pressure kernel (cl/sph_pressure.cl):
 * one neighbour search for both forces. Its time is in the pressure pass.
 * PBF has no pressure pass: its own kernel, after the solve. */
void sph_cl_pass_viscosity(sph_world *w, sph_substep_info *info)
{
    if (w->def.solver == SPH_SOLVER_PBF) sph_cl_pbf_viscosity(w, info);
}

/* Body forces (cl/sph_bodies.cl): the drag on the fluid added to a, and
 * each body sample's reaction read back (nbs vectors) and summed per body
 * here, in sorted sample order, by the scalar pass's own helper, so the
 * body's force and torque round as on the host. */
void sph_cl_pass_body_forces(sph_world *w, sph_substep_info *info)
{
    cl_state *st = sph_cl_state(w);
    const int P = SPH_PASS_BODY_FORCES;
    sph_bodies_clear_forces(w);
    if (w->n == 0 || st->nlisted == 0) return;
    if (st->k[K_BODY_DRAG]) {
        sph_cl_set_args(w, st, K_BODY_DRAG, "mmmummmmummmmmmm", st->x, st->v, st->rho, w->n, st->params,
                        st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->bv, st->bowner,
                        st->bfriction, st->bnbr, st->blist, st->a);
        sph_cl_run(w, st, K_BODY_DRAG, P, w->n, sph_cl_group_for(st, K_BODY_DRAG));
    }
    sph_cl_set_args(w, st, K_BODY_REACTION, "mummmmmmmummmmmmm", st->bsamples, st->nlisted, st->params, st->x,
                    st->v, st->rho, st->p, st->start, st->cell, st->table - 1, st->bx, st->bpsi,
                    st->bbeta ? st->bbeta : st->bpsi, st->bv, st->bowner, st->bfriction, st->bforce);
    sph_cl_run(w, st, K_BODY_REACTION, P, st->nlisted, 0);
    const size_t d = sph_dim(w);
    sph_cl_read(w, st, st->bforce, st->force_host, st->nlisted * d * sizeof(float), CL_TRUE);
    if (st->failed) {
        info->nonfinite = 1; /* logged; the step is rolled back */
        return;
    }
    for (uint32_t k = 0; k < st->nlisted; ++k) {
        float f[3] = {0.0f, 0.0f, 0.0f};
        memcpy(f, st->force_host + d * k, d * sizeof(float));
        sph_body_add_sample_force(w, st->sample_host[k], f);
    }
}
