/* SPDX-License-Identifier: MIT */
/* The OpenCL backend: the whole substep on the device (the kernels in cl/), particles
 * resident there between steps.
 *
 * Per substep: sort (hash, count, scan, scatter, in-bucket order, gather),
 * density (which also lists the neighbours it finds), with surface tension
 * the normals, pressure (+ viscosity), then surface tension and adhesion when
 * they are on, each over those lists (the neighbour search runs once per
 * substep), then one small read of the reductions
 * (max density error, |a|, |v|, neighbour count) so the host can pick dt with
 * the same sph_substep_dt as the scalar path, the integration, and a second
 * small read (kept count, NaN flag, |v|^2 max and sum). Particles that left
 * the domain are compacted on the device; nothing else crosses the bus.
 *
 * Host arrays are a cache: host_valid says which fields match the device;
 * sync_to_host reads only the fields a query asks for. Ids live on the
 * device too (the sort reorders them) and the host's id order (rank arrays)
 * is rebuilt from them lazily at the next sync.
 *
 * Rigid bodies: the samples are placed and sorted on the host (the body
 * samples pass) and only the boundary arrays go up (boundary_moved); the
 * body forces pass runs on the device (cl/sph_bodies.cl) and reads back one
 * small vector per body sample, which the host sums per body in sample
 * order, as the scalar pass does. In a DFSPH world the solves' reaction is
 * summed per sample on the device and read once per substep, and the
 * advection's collisions with body samples come back as a few records
 * (dfsph_book_reaction, dfsph_integrate_bodies).
 *
 * SPH_SOLVER_DFSPH (cl/sph_dfsph.cl): the density kernel leaves p alone
 * (the solver's, sorted with the particles), the factor kernel replaces
 * pressure, and the divergence and density solves iterate on the device,
 * each iteration reading back one number (the fixed-order sum of the
 * sources) for the host's convergence test, as the scalar solver decides
 * it; the density solve ends with the integrate kernel (a = 0).
 *
 * SPH_SOLVER_PBF (cl/sph_pbf.cl): its passes are src/sph_opencl_pbf.c's,
 * over the shared sort, density, reductions and compaction.
 *
 * Rollback keeps a device-side copy of x, v, rho, p and ids made at the start
 * of each step (five buffer copies on the device, no transfer): cheaper than
 * reading the state back every step, and exact.
 *
 * This file: the world's device state made and released, the effect set
 * changed, the backend's table and the interop and test hooks. The host side
 * of each kernel is in the file named after its part of the pipeline
 * (sph_opencl_internal.h lists them). */
#include "sph_opencl_internal.h"

#include <string.h>

/* ---- create and destroy ------------------------------------------------ */

static void cl_destroy(sph_world *w)
{
    cl_state *st = sph_cl_state(w);
    if (!st) return;
    if (st->q) clFinish(st->q);
    sph_cl_harvest(st);
    cl_mem *mems[] = {&st->params,  &st->x,      &st->v,         &st->a,         &st->rho,      &st->p,
                      &st->id,      &st->x2,     &st->v2,        &st->rho2,      &st->p2,       &st->id2,
                      &st->cell,    &st->cell2,  &st->bucket,    &st->perm,      &st->nbr,      &st->keep,
                      &st->start,   &st->rank,   &st->sums,      &st->partial,   &st->bx,       &st->bpsi,
                      &st->bcell,   &st->bstart, &st->sx,        &st->sv,        &st->srho,     &st->sp,
                      &st->sid,     &st->bnbr,   &st->nlist,     &st->blist,     &st->clamped,  &st->normals,
                      &st->bbeta,   &st->bv,     &st->bowner,    &st->bfriction, &st->bsamples, &st->bforce,
                      &st->dfactor, &st->dsrc,   &st->dk,        &st->dksum,     &st->dknext,   &st->dsum,
                      &st->dbforce, &st->drec,   &st->dreccount, &st->pterm,     &st->mr,       &st->xsoa,
                      &st->csoa,    &st->capped, &st->px0,       &st->plambda,   &st->pdl,      &st->plprev,
                      &st->pnear,   &st->pcount, &st->perr,      &st->pvlist};
    for (size_t i = 0; i < sizeof mems / sizeof mems[0]; ++i) sph_cl_release_mem(mems[i]);
    for (int i = 0; i < K_COUNT; ++i)
        if (st->k[i]) {
            clReleaseKernel(st->k[i]);
            sph_cl_track(-1);
        }
    if (st->prog) {
        clReleaseProgram(st->prog);
        sph_cl_track(-1);
    }
    if (st->q) {
        clReleaseCommandQueue(st->q);
        sph_cl_track(-1);
    }
    if (st->ctx) {
        clReleaseContext(st->ctx);
        sph_cl_track(-1);
    }
    sph_mem_free(&w->alloc, st->partial_host);
    sph_mem_free(&w->alloc, st->sample_host);
    sph_mem_free(&w->alloc, st->friction_host);
    sph_mem_free(&w->alloc, st->force_host);
    sph_mem_free(&w->alloc, st->drec_host);
    sph_mem_free(&w->alloc, st);
    w->backend_state = NULL;
}

/* Device memory that only an effect needs (the host's arrays for every
 * effect are made at create; the device keeps only those of the effects
 * on): the normals while surface tension is on, the samples' adhesion
 * factors while adhesion is on (uploaded when made; sph_cl_host_changed keeps
 * them current). Released when the effect goes off. */
static sph_status cl_effect_buffers(sph_world *w, cl_state *st)
{
    const uint32_t fx = w->def.effects;
    st->failed = 0;
    if ((fx & SPH_EFFECT_SURFACE_TENSION) && !st->normals)
        st->normals = sph_cl_make_buffer(w, st, (size_t)w->cap * (size_t)w->dim * sizeof(float));
    else if (!(fx & SPH_EFFECT_SURFACE_TENSION))
        sph_cl_release_mem(&st->normals);
    if ((fx & SPH_EFFECT_ADHESION) && !st->bbeta) {
        st->bbeta = sph_cl_make_buffer(w, st, (size_t)(w->bcap ? w->bcap : 1) * sizeof(float));
        sph_cl_write(w, st, st->bbeta, w->bbeta, (size_t)w->nb * sizeof(float));
        clFinish(st->q);
    } else if (!(fx & SPH_EFFECT_ADHESION)) {
        sph_cl_release_mem(&st->bbeta);
    }
    if (st->failed) return SPH_ERR_OUT_OF_MEMORY; /* logged */
    return SPH_OK;
}

/* A new program for the new effect set (a disabled effect's code leaves
 * it) and the effect buffers; the particle buffers are untouched. */
static sph_status cl_effects_changed(sph_world *w)
{
    if (w->def.effects & SPH_EFFECT_XSPH)
        return sph_fail(&w->log, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_set_effects",
                        "SPH_EFFECT_XSPH has no OpenCL kernel yet (the scalar and simd backends have it)");
    cl_state *st = sph_cl_state(w);
    clFinish(st->q);
    sph_cl_harvest(st);
    sph_status s = sph_cl_build_program(w, st);
    if (s != SPH_OK) return s;
    return cl_effect_buffers(w, st);
}

static sph_status cl_create(sph_world *w)
{
    cl_state *st = (cl_state *)sph_mem_alloc(&w->alloc, sizeof *st);
    if (!st) return SPH_ERR_OUT_OF_MEMORY;
    memset(st, 0, sizeof *st);
    w->backend_state = st;
    const size_t bscap = w->bscap ? w->bscap : 1u, bodies = w->body_cap ? w->body_cap : 1u;
    st->partial_host = (uint32_t *)sph_mem_alloc(&w->alloc, REDUCE_GROUPS * REDUCE_WORDS * sizeof(uint32_t));
    st->sample_host = (uint32_t *)sph_mem_alloc(&w->alloc, bscap * sizeof(uint32_t));
    st->friction_host = (float *)sph_mem_alloc(&w->alloc, bodies * sizeof(float));
    st->force_host = (float *)sph_mem_alloc(&w->alloc, bscap * sph_dim(w) * sizeof(float));
    if (!st->partial_host || !st->sample_host || !st->friction_host || !st->force_host) {
        cl_destroy(w);
        return SPH_ERR_OUT_OF_MEMORY;
    }
    sph_status s = sph_cl_create_queue(w, st);
    if (s != SPH_OK) {
        cl_destroy(w);
        return s;
    }

    /* List lengths: room for the rest-lattice neighbours (12 in 2D, 32 in 3D,
     * self included) and compression; longer ones are searched again. */
    /* doubles for the DFSPH mean-error sum, where the device has them */
    cl_device_fp_config fp64 = 0;
    if (clGetDeviceInfo(st->dev, CL_DEVICE_DOUBLE_FP_CONFIG, sizeof fp64, &fp64, NULL) != CL_SUCCESS)
        fp64 = 0;
    st->fp64 = fp64 != 0;
    st->nlist_k = w->dim == 2 ? 32u : 64u;
    st->blist_k = w->dim == 2 ? 32u : 64u;
    s = sph_cl_build_program(w, st);
    if (s != SPH_OK) {
        cl_destroy(w);
        return s;
    }
    /* Work-group size of the reductions and the neighbour kernels: a power of
     * two the kernels and device allow, at most 64. On PoCL an explicit 64
     * made the neighbour kernels ~25 % faster than letting it choose
     * (density, 16k particles in 2D: 3.4 ms against 4.7 ms). */
    size_t wg = 64, kwg = 0;
    clGetKernelWorkGroupInfo(st->k[K_REDUCE_PRE], st->dev, CL_KERNEL_WORK_GROUP_SIZE, sizeof kwg, &kwg, NULL);
    if (kwg > 0 && kwg < wg) wg = kwg;
    const int sized[] = {K_REDUCE_POST, K_DENSITY, K_PRESSURE};
    for (size_t i = 0; i < sizeof sized / sizeof sized[0]; ++i) {
        if (!st->k[sized[i]]) continue;
        kwg = 0;
        clGetKernelWorkGroupInfo(st->k[sized[i]], st->dev, CL_KERNEL_WORK_GROUP_SIZE, sizeof kwg, &kwg, NULL);
        if (kwg > 0 && kwg < wg) wg = kwg;
    }
    st->local = 1;
    while (st->local * 2 <= wg) st->local *= 2;

    const size_t cap = w->cap, bcap = w->bcap ? w->bcap : 1, d = (size_t)w->dim;
    st->table = w->grid.table_mask + 1;
    st->btable = w->bgrid.table_mask + 1;
    /* Positions, cells and wall weights have SPH_CL_PAD items of slack: the
     * density kernel reads a bucket's items 8 at a time (cl/sph_density.cl)
     * and leaves out the lanes past its end. */
    const size_t fv = (cap + SPH_CL_PAD) * d * sizeof(float), fs = cap * sizeof(float),
                 us = cap * sizeof(cl_uint);
    cl_mem *vecs[] = {&st->x, &st->v, &st->a, &st->x2, &st->v2, &st->sx, &st->sv};
    cl_mem *scal[] = {&st->rho,    &st->p,    &st->id,  &st->rho2, &st->p2, &st->id2,
                      &st->bucket, &st->perm, &st->nbr, &st->srho, &st->sp, &st->sid};
    for (size_t i = 0; i < sizeof vecs / sizeof vecs[0]; ++i) *vecs[i] = sph_cl_make_buffer(w, st, fv);
    for (size_t i = 0; i < sizeof scal / sizeof scal[0]; ++i)
        *scal[i] = sph_cl_make_buffer(w, st, fs > us ? fs : us);
    st->bnbr = sph_cl_make_buffer(w, st, us);
    st->capped = sph_cl_make_buffer(w, st, us);
    st->pterm = sph_cl_make_buffer(w, st, fs);
    st->mr = sph_cl_make_buffer(w, st, fs);
    st->nlist = sph_cl_make_buffer(w, st, cap * st->nlist_k * sizeof(cl_uint));
    st->blist = sph_cl_make_buffer(w, st, cap * st->blist_k * sizeof(cl_uint));
    st->cell = sph_cl_make_buffer(w, st, 3 * (cap + SPH_CL_PAD) * sizeof(cl_int));
    st->cell2 = sph_cl_make_buffer(w, st, 3 * (cap + SPH_CL_PAD) * sizeof(cl_int));
    st->soa_stride = (cl_uint)(cap + SPH_CL_PAD);
    st->xsoa = sph_cl_make_buffer(w, st, d * (cap + SPH_CL_PAD) * sizeof(float));
    st->csoa = sph_cl_make_buffer(w, st, d * (cap + SPH_CL_PAD) * sizeof(cl_int));
    st->keep = sph_cl_make_buffer(w, st, (cap + 1) * sizeof(cl_uint));
    st->start = sph_cl_make_buffer(w, st, ((size_t)st->table + 1) * sizeof(cl_uint));
    st->rank = sph_cl_make_buffer(w, st, us);
    st->sums = sph_cl_make_buffer(w, st, SCAN_GROUPS * sizeof(cl_uint));
    st->partial = sph_cl_make_buffer(w, st, REDUCE_GROUPS * REDUCE_WORDS * sizeof(cl_uint));
    st->bx = sph_cl_make_buffer(w, st, (bcap + SPH_CL_PAD) * d * sizeof(float));
    st->bpsi = sph_cl_make_buffer(w, st, (bcap + SPH_CL_PAD) * sizeof(float));
    st->bcell = sph_cl_make_buffer(w, st, 3 * (bcap + SPH_CL_PAD) * sizeof(cl_int));
    st->bstart = sph_cl_make_buffer(w, st, ((size_t)st->btable + 1) * sizeof(cl_uint));
    st->bv = sph_cl_make_buffer(w, st, bcap * d * sizeof(float));
    st->bowner = sph_cl_make_buffer(w, st, bcap * sizeof(cl_int));
    st->bfriction = sph_cl_make_buffer(w, st, bodies * sizeof(float));
    st->bsamples = sph_cl_make_buffer(w, st, bscap * sizeof(cl_uint));
    st->bforce = sph_cl_make_buffer(w, st, bscap * d * sizeof(float));
    st->params = sph_cl_make_buffer(w, st, 26 * sizeof(float));
    st->clamped = sph_cl_make_buffer(w, st, sizeof(cl_uint));
    if (w->def.solver == SPH_SOLVER_DFSPH) {
        cl_mem *dfs[] = {&st->dfactor, &st->dsrc, &st->dk, &st->dksum, &st->dknext};
        for (size_t i = 0; i < sizeof dfs / sizeof dfs[0]; ++i) *dfs[i] = sph_cl_make_buffer(w, st, fs);
        st->dsum = sph_cl_make_buffer(w, st, sizeof(double));
        if (w->body_cap > 0 && w->bscap > 0) { /* a world that can hold bodies */
            st->dbforce = sph_cl_make_buffer(w, st, bscap * d * sizeof(float));
            /* one collision per particle: more than any substep measured
             * (the body parity scenes: at most 3 among 204 particles) */
            st->drec_cap = (uint32_t)cap;
            st->drec = sph_cl_make_buffer(w, st, (size_t)st->drec_cap * 6u * sizeof(cl_uint));
            st->dreccount = sph_cl_make_buffer(w, st, sizeof(cl_uint));
            st->drec_host =
                (uint32_t *)sph_mem_alloc(&w->alloc, (size_t)st->drec_cap * 6u * sizeof(uint32_t));
            if (!st->drec_host) st->failed = 1;
        }
    }
    if (w->def.solver == SPH_SOLVER_PBF && sph_cl_pbf_buffers(w, st) != SPH_OK) st->failed = 1;
    if (st->failed) {
        cl_destroy(w);
        return SPH_ERR_OUT_OF_MEMORY; /* CL_MEM_OBJECT_ALLOCATION_FAILURE and the like, logged */
    }
    /* The density kernel loads the axis-by-axis copies 8 items at a time
     * and masks the lanes past a range, up to SPH_CL_PAD items past the live
     * ones: zeros there rather than whatever the allocation held. */
    sph_cl_fill_zero(w, st, st->xsoa, d * (cap + SPH_CL_PAD) * sizeof(float), -1);
    sph_cl_fill_zero(w, st, st->csoa, d * (cap + SPH_CL_PAD) * sizeof(cl_int), -1);
    sph_cl_upload_params(w, st);
    if (st->failed) { /* the fills and this upload, logged; sph_cl_host_changed below clears the flag */
        cl_destroy(w);
        return SPH_ERR_BACKEND_UNAVAILABLE;
    }
    if (cl_effect_buffers(w, st) != SPH_OK) {
        cl_destroy(w);
        return SPH_ERR_OUT_OF_MEMORY;
    }
    sph_cl_host_changed(w); /* empty world: uploads the empty boundary table */
    if (st->failed) {
        cl_destroy(w);
        return SPH_ERR_BACKEND_UNAVAILABLE;
    }
    return SPH_OK;
}

const sph_backend_impl sph_backend_opencl_impl = {
    .kind = SPH_BACKEND_OPENCL,
    .name = "opencl",
    .isa = "opencl",
    .probe = sph_cl_probe,
    .create = cl_create,
    .destroy = cl_destroy,
    .host_changed = sph_cl_host_changed,
    .params_changed = sph_cl_params_changed,
    .sync_to_host = sph_cl_sync_to_host,
    .passes = {[SPH_PASS_SORT] = sph_cl_pass_sort,
               [SPH_PASS_DENSITY] = sph_cl_pass_density,
               [SPH_PASS_PRESSURE] = sph_cl_pass_pressure,
               [SPH_PASS_VISCOSITY] = sph_cl_pass_viscosity,
               [SPH_PASS_NORMALS] = sph_cl_pass_normals,
               [SPH_PASS_SURFACE_TENSION] = sph_cl_pass_surface_tension,
               [SPH_PASS_ADHESION] = sph_cl_pass_adhesion,
               [SPH_PASS_BODY_FORCES] = sph_cl_pass_body_forces, /* the body samples pass is the host's */
               [SPH_PASS_INTEGRATE] = sph_cl_pass_integrate,
               [SPH_PASS_DFSPH_FACTOR] = sph_cl_pass_dfsph_factor,
               [SPH_PASS_DIVERGENCE_SOLVE] = sph_cl_pass_divergence_solve,
               [SPH_PASS_DENSITY_SOLVE] = sph_cl_pass_density_solve,
               [SPH_PASS_PBF_PREDICT] = sph_cl_pbf_predict,
               [SPH_PASS_PBF_SOLVE] = sph_cl_pbf_solve,
               [SPH_PASS_PBF_APPLY] = sph_cl_pbf_apply},
    .save_state = sph_cl_save_state,
    .restore_state = sph_cl_restore_state,
    .finish_step = sph_cl_finish_step,
    .effects_changed = cl_effects_changed,
    .boundary_moved = sph_cl_boundary_moved,
};

/* ---- interop and test hooks ---------------------------------------------- */

sph_status sph_world_opencl_buffers(const sph_world *w, sph_opencl_buffers *out)
{
    if (!w) return SPH_ERR_MISUSE;
    if (!out) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, "sph_world_opencl_buffers", "out is NULL");
    if (w->backend != SPH_BACKEND_OPENCL)
        return sph_fail(&w->log, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_opencl_buffers",
                        "the world runs on another backend");
    const cl_state *st = sph_cl_state(w);
    out->context = st->ctx;
    out->queue = st->q;
    out->device = st->dev;
    out->positions = st->x;
    out->velocities = st->v;
    out->densities = st->rho;
    out->pressures = st->p;
    out->ids = st->id;
    out->count = w->n;
    out->dim = w->dim;
    return SPH_OK;
}

int sph_opencl_program_has_kernel(const sph_world *w, const char *name)
{
    if (w->backend != SPH_BACKEND_OPENCL) return -1;
    cl_int err = CL_SUCCESS;
    cl_kernel k = clCreateKernel(sph_cl_state(w)->prog, name, &err);
    if (!k || err != CL_SUCCESS) return 0;
    clReleaseKernel(k);
    return 1;
}

sph_status sph_opencl_debug_neighbors(sph_world *w, uint32_t *out_count, uint32_t *out_sum)
{
    if (w->backend != SPH_BACKEND_OPENCL) return SPH_ERR_BACKEND_UNAVAILABLE;
    cl_state *st = sph_cl_state(w);
    sph_substep_info info;
    memset(&info, 0, sizeof info);
    st->failed = 0;
    sph_cl_pass_sort(w, &info);
    const uint32_t n = w->n;
    if (n == 0) return SPH_OK;
    sph_cl_set_args(w, st, K_DEBUG, "mummmummm", st->x, n, st->params, st->start, st->cell, st->table - 1,
                    st->id, st->nbr, st->keep);
    sph_cl_run(w, st, K_DEBUG, SPH_PASS_SORT, n, 0);
    /* nbr and keep are scratch between steps; so are these host arrays */
    /* uint32 scratch of capacity size that the sync below does not touch
     * (save_rank_slot is used only inside a step) */
    uint32_t *cnt = w->save_rank_slot, *sum = (uint32_t *)w->scratch_id;
    sph_cl_read(w, st, st->nbr, cnt, n * sizeof(cl_uint), CL_FALSE);
    sph_cl_read(w, st, st->keep, sum, n * sizeof(cl_uint), CL_FALSE);
    clFinish(st->q);
    sph_cl_harvest(st);
    sph_cl_sync_to_host(w, 0); /* ids and ranks */
    if (st->failed) return SPH_ERR_BACKEND_UNAVAILABLE;
    for (uint32_t r = 0; r < n; ++r) {
        out_count[r] = cnt[w->rank_slot[r]];
        out_sum[r] = sum[w->rank_slot[r]];
    }
    return SPH_OK;
}
