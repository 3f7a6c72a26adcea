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
 * over this file's sort, density, reductions and compaction (shared
 * through sph_opencl_internal.h).
 *
 * Rollback keeps a device-side copy of x, v, rho, p and ids made at the start
 * of each step (five buffer copies on the device, no transfer): cheaper than
 * reading the state back every step, and exact. */
#include "sph_opencl_internal.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const timer_names[T_COUNT] = {
    "hash_count",          "scan_chunks",       "scan_sums",       "scan_apply",    "scatter",
    "bucket_sort",         "reorder",           "density",         "pressure",      "normals",
    "surface_tension",     "adhesion",          "body_drag",       "body_reaction", "dfsph_factor",
    "dfsph_sources",       "dfsph_pressure_dv", "dfsph_warm",      "dfsph_advect",  "dfsph_sum",
    "dfsph_body_reaction", "dfsph_integrate",   "dfsph_reorder_p", "pbf_predict",   "pbf_reorder_p",
    "pbf_begin",           "pbf_lambda",        "pbf_correct",     "pbf_finish",    "pbf_move",
    "pbf_viscosity",       "pbf_apply",         "pbf_error",       "reduce_pre",    "integrate",
    "reduce_post",         "compact",           "debug_neighbors", "fill",          "copy"};

/* Whether kernel kid is in the program the world's effects build: the
 * effect kernels are compiled only with their -D option. The body kernels
 * do not depend on whether the world has bodies: they are small, cost
 * nothing while no body exists (their pass is not in the pipeline), and a
 * program that had to be rebuilt when the first body is added would stall
 * that step by a build (~0.7 s on PoCL) and could fail there. */
static int kernel_built(const sph_world *w, int kid)
{
    /* the solver's kernels: a DFSPH world's program has its own, not WCSPH's pressure */
    if (kid >= K_DFSPH_FACTOR && kid <= K_DFSPH_REORDER_P) return w->def.solver == SPH_SOLVER_DFSPH;
    if (kid >= K_PBF_PREDICT && kid <= K_PBF_ERROR) return w->def.solver == SPH_SOLVER_PBF;
    if (kid == K_PRESSURE) return w->def.solver == SPH_SOLVER_WCSPH;
    if (kid == K_BODY_DRAG) return (w->def.effects & SPH_EFFECT_VISCOSITY) != 0;
    if (kid == K_NORMALS || kid == K_SURFACE_TENSION)
        return (w->def.effects & SPH_EFFECT_SURFACE_TENSION) != 0;
    if (kid == K_ADHESION) return (w->def.effects & SPH_EFFECT_ADHESION) != 0;
    return 1;
}

static cl_state *state_of(const sph_world *w) { return (cl_state *)w->backend_state; }

static void fail_call(const sph_world *w, cl_state *st, const char *what, cl_int err)
{
    if (!st->failed)
        sph_log(&w->log, SPH_LOG_ERROR, "OpenCL: %s failed: %s; the step is rolled back", what,
                sph_cl_error_name(err));
    st->failed = 1;
}

/* ---- device choice ---------------------------------------------------- */

/* Failures of a probe under AUTO are a fallback, not an error: log them as info. */
static sph_status probe_fail(const sph_world_def *def, const sph_logger *lg, sph_status st, const char *msg)
{
    if (def->backend == SPH_BACKEND_AUTO) {
        sph_log(lg, SPH_LOG_INFO, "OpenCL: %s", msg);
        return st;
    }
    return sph_fail(lg, st, "sph_world_create", "OpenCL: %s", msg);
}

static const char *type_name(sph_device_type t)
{
    switch (t) {
    case SPH_DEVICE_GPU: return "GPU";
    case SPH_DEVICE_CPU: return "CPU";
    case SPH_DEVICE_ANY: return "any";
    default: return "GPU preferred";
    }
}

#define MAX_PLATFORMS 16
#define MAX_DEVICES 64

/* Devices of one type, in platform order (one platform when platform >= 0). */
static cl_uint list_devices(const cl_platform_id *plats, cl_uint np, int platform, cl_device_type type,
                            cl_device_id *out)
{
    cl_uint total = 0;
    for (cl_uint p = 0; p < np; ++p) {
        if (platform >= 0 && (cl_uint)platform != p) continue;
        cl_uint nd = 0;
        if (clGetDeviceIDs(plats[p], type, MAX_DEVICES - total, out + total, &nd) != CL_SUCCESS) continue;
        total += nd < MAX_DEVICES - total ? nd : MAX_DEVICES - total;
    }
    return total;
}

static sph_status pick_device(const sph_world_def *def, const sph_logger *lg, int verbose, cl_device_id *out)
{
    char msg[400];
    if (def->opencl_queue) {
        /* NOLINTNEXTLINE(bugprone-sizeof-expression): cl_device_id is a handle (pointer) type */
        cl_int err = clGetCommandQueueInfo((cl_command_queue)def->opencl_queue, CL_QUEUE_DEVICE, sizeof *out,
                                           out, NULL);
        if (err != CL_SUCCESS) {
            snprintf(msg, sizeof msg, "opencl_queue is not a command queue (%s)", sph_cl_error_name(err));
            return probe_fail(def, lg, SPH_ERR_INVALID_PARAMETER, msg);
        }
        if (verbose) sph_log(lg, SPH_LOG_INFO, "OpenCL: using the device of the queue given in the def");
        return SPH_OK;
    }
    cl_platform_id plats[MAX_PLATFORMS];
    cl_uint np = 0;
    cl_int err = clGetPlatformIDs(MAX_PLATFORMS, plats, &np);
    if (err != CL_SUCCESS || np == 0) {
        snprintf(msg, sizeof msg,
                 "no OpenCL platform (clGetPlatformIDs: %s); install an ICD, e.g. Debian's pocl-opencl-icd",
                 sph_cl_error_name(err));
        return probe_fail(def, lg, SPH_ERR_BACKEND_UNAVAILABLE, msg);
    }
    if (np > MAX_PLATFORMS) np = MAX_PLATFORMS;
    if (def->opencl_platform >= (int)np) {
        snprintf(msg, sizeof msg, "opencl_platform %d, but there %s %u platform%s", def->opencl_platform,
                 np == 1 ? "is" : "are", (unsigned)np, np == 1 ? "" : "s");
        return probe_fail(def, lg, SPH_ERR_INVALID_PARAMETER, msg);
    }
    cl_device_id devs[MAX_DEVICES];
    cl_uint nd = 0;
    const char *why = "";
    switch (def->opencl_device_type) {
    case SPH_DEVICE_GPU: nd = list_devices(plats, np, def->opencl_platform, CL_DEVICE_TYPE_GPU, devs); break;
    case SPH_DEVICE_CPU: nd = list_devices(plats, np, def->opencl_platform, CL_DEVICE_TYPE_CPU, devs); break;
    case SPH_DEVICE_ANY: nd = list_devices(plats, np, def->opencl_platform, CL_DEVICE_TYPE_ALL, devs); break;
    default:
        nd = list_devices(plats, np, def->opencl_platform, CL_DEVICE_TYPE_GPU, devs);
        why = "a GPU, preferred";
        if (nd == 0 && def->backend == SPH_BACKEND_AUTO) {
            /* AUTO on a machine without a GPU: the SIMD path, not an OpenCL
             * CPU device (PoCL's PBF frame was 1.2-1.3x SIMD's at 16k-64k,
             * docs/notes.md); asking for OPENCL or a device type still gets one */
            return probe_fail(def, lg, SPH_ERR_BACKEND_UNAVAILABLE,
                              "no GPU device; AUTO takes the next backend (set opencl_device_type to "
                              "SPH_DEVICE_CPU or SPH_DEVICE_ANY for an OpenCL CPU device)");
        }
        if (nd == 0) {
            nd = list_devices(plats, np, def->opencl_platform, CL_DEVICE_TYPE_ALL, devs);
            why = "no GPU found, so the first device of any type";
        }
    }
    const int index = def->opencl_device < 0 ? 0 : def->opencl_device;
    if (nd == 0 || (cl_uint)index >= nd) {
        snprintf(msg, sizeof msg, "opencl_device %d (type %s): %u such device%s", def->opencl_device,
                 type_name(def->opencl_device_type), (unsigned)nd, nd == 1 ? "" : "s");
        return probe_fail(def, lg, nd == 0 ? SPH_ERR_BACKEND_UNAVAILABLE : SPH_ERR_INVALID_PARAMETER, msg);
    }
    *out = devs[index];
    if (verbose) {
        char name[128] = "?";
        clGetDeviceInfo(*out, CL_DEVICE_NAME, sizeof name, name, NULL);
        name[sizeof name - 1] = '\0';
        sph_log(lg, SPH_LOG_INFO, "OpenCL: device %d of type %s: %s%s%s", index,
                type_name(def->opencl_device_type), name, *why ? " -- " : "", why);
    }
    return SPH_OK;
}

static sph_status cl_probe(const sph_world_def *def, const sph_logger *lg)
{
    cl_device_id dev;
    if (def->effects & SPH_EFFECT_XSPH)
        return sph_fail(lg, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_create",
                        "SPH_EFFECT_XSPH has no OpenCL kernel yet (the scalar and simd backends have it)");
    if (def->wall_friction > 0.0f)
        return sph_fail(lg, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_create",
                        "wall_friction > 0 has no OpenCL kernel yet (the scalar and simd backends have it)");
    return pick_device(def, lg, 1, &dev);
}

/* ---- buffers and commands ---------------------------------------------- */

/* Items of slack past the end of the arrays the density kernel reads 8 at a time. */
#define SPH_CL_PAD 8u

static cl_mem make_buffer(sph_world *w, cl_state *st, size_t bytes)
{
    cl_int err = CL_SUCCESS;
    if (st->failed) return NULL;
    cl_mem m = clCreateBuffer(st->ctx, CL_MEM_READ_WRITE, bytes ? bytes : 4, NULL, &err);
    if (!m || err != CL_SUCCESS) {
        fail_call(w, st, "clCreateBuffer", err);
        return NULL;
    }
    sph_cl_track(1);
    return m;
}

static void release_mem(cl_mem *m)
{
    if (*m) {
        clReleaseMemObject(*m);
        sph_cl_track(-1);
        *m = NULL;
    }
}

static void harvest(cl_state *st)
{
    for (int i = 0; i < st->npending; ++i) {
        pending_event *e = &st->pending[i];
        cl_ulong t0 = 0, t1 = 0;
        if (clGetEventProfilingInfo(e->ev, CL_PROFILING_COMMAND_START, sizeof t0, &t0, NULL) == CL_SUCCESS &&
            clGetEventProfilingInfo(e->ev, CL_PROFILING_COMMAND_END, sizeof t1, &t1, NULL) == CL_SUCCESS &&
            t1 >= t0) {
            const double s = 1e-9 * (double)(t1 - t0);
            st->timer_s[e->timer] += s;
            st->pass_s[e->pass] += s;
        }
        clReleaseEvent(e->ev);
        sph_cl_track(-1);
    }
    st->npending = 0;
}

/* Keeps a command's event for its time; with a full list, waits and harvests. */
static cl_event *event_slot(cl_state *st)
{
    if (!st->profiling) return NULL;
    if (st->npending == PENDING_MAX) {
        clFinish(st->q);
        harvest(st);
    }
    return &st->pending[st->npending].ev;
}

static void event_taken(cl_state *st, int timer, int pass)
{
    if (!st->profiling) return;
    st->pending[st->npending].timer = timer;
    st->pending[st->npending].pass = pass;
    st->npending++;
    sph_cl_track(1);
}

static void run(const sph_world *w, cl_state *st, int kid, int pass, size_t global, size_t local)
{
    if (st->failed || global == 0) return;
    if (local) global = (global + local - 1) / local * local;
    cl_int err = clEnqueueNDRangeKernel(st->q, st->k[kid], 1, NULL, &global, local ? &local : NULL, 0, NULL,
                                        event_slot(st));
    if (err != CL_SUCCESS) {
        fail_call(w, st, timer_names[kid], err);
        return;
    }
    event_taken(st, kid, pass);
}

/* Zeros a buffer; its device time counts in pass, or nowhere when pass < 0
 * (at create, outside any step). */
static void fill_zero(const sph_world *w, cl_state *st, cl_mem m, size_t bytes, int pass)
{
    if (st->failed || bytes == 0) return;
    const cl_uint zero = 0;
    cl_event *ev = pass >= 0 ? event_slot(st) : NULL;
    cl_int err = clEnqueueFillBuffer(st->q, m, &zero, sizeof zero, 0, bytes, 0, NULL, ev);
    if (err != CL_SUCCESS) {
        fail_call(w, st, "clEnqueueFillBuffer", err);
        return;
    }
    if (ev) event_taken(st, T_FILL, pass);
}

static void copy_buf(const sph_world *w, cl_state *st, cl_mem src, cl_mem dst, size_t bytes, int pass)
{
    if (st->failed || bytes == 0) return;
    cl_int err = clEnqueueCopyBuffer(st->q, src, dst, 0, 0, bytes, 0, NULL, event_slot(st));
    if (err != CL_SUCCESS) {
        fail_call(w, st, "clEnqueueCopyBuffer", err);
        return;
    }
    event_taken(st, T_COPY, pass);
}

static void write_buf(const sph_world *w, cl_state *st, cl_mem m, const void *src, size_t bytes)
{
    if (st->failed || bytes == 0) return;
    cl_int err = clEnqueueWriteBuffer(st->q, m, CL_FALSE, 0, bytes, src, 0, NULL, NULL);
    if (err != CL_SUCCESS) fail_call(w, st, "clEnqueueWriteBuffer", err);
}

static void read_buf(const sph_world *w, cl_state *st, cl_mem m, void *dst, size_t bytes, cl_bool blocking)
{
    if (st->failed || bytes == 0) return;
    cl_int err = clEnqueueReadBuffer(st->q, m, blocking, 0, bytes, dst, 0, NULL, NULL);
    if (err != CL_SUCCESS) fail_call(w, st, "clEnqueueReadBuffer", err);
}

/* Kernel arguments, in order: set_args(w, st, kernel, "mmuf", ...) with
 * m = cl_mem, u = uint32, f = float, l = local bytes (size_t). */
static void set_args_v(const sph_world *w, cl_state *st, int kid, const char *types, va_list ap)
{
    for (cl_uint i = 0; types[i] && !st->failed; ++i) {
        cl_int err = CL_SUCCESS;
        if (types[i] == 'm') {
            cl_mem m = va_arg(ap, cl_mem);
            /* NOLINTNEXTLINE(bugprone-sizeof-expression): cl_mem is a handle (pointer) type */
            err = clSetKernelArg(st->k[kid], i, sizeof m, &m);
        } else if (types[i] == 'u') {
            cl_uint u = (cl_uint)va_arg(ap, unsigned);
            err = clSetKernelArg(st->k[kid], i, sizeof u, &u);
        } else if (types[i] == 'f') {
            cl_float f = (cl_float)va_arg(ap, double);
            err = clSetKernelArg(st->k[kid], i, sizeof f, &f);
        } else {
            size_t bytes = va_arg(ap, size_t);
            err = clSetKernelArg(st->k[kid], i, bytes, NULL);
        }
        if (err != CL_SUCCESS) {
            char what[64];
            snprintf(what, sizeof what, "clSetKernelArg(%s, %u)", timer_names[kid], (unsigned)i);
            fail_call(w, st, what, err);
        }
    }
}

static void set_args(const sph_world *w, cl_state *st, int kid, const char *types, ...)
{
    va_list ap;
    va_start(ap, types);
    set_args_v(w, st, kid, types, ap);
    va_end(ap);
}

static void swap_mem(cl_mem *a, cl_mem *b)
{
    cl_mem t = *a;
    *a = *b;
    *b = t;
}

/* Exclusive prefix sum of len uints of buf, in place (cl/sph_scan.cl). */
static void scan(const sph_world *w, cl_state *st, cl_mem buf, uint32_t len, int pass)
{
    const uint32_t chunk = (len + SCAN_GROUPS - 1) / SCAN_GROUPS;
    const uint32_t groups = (len + chunk - 1) / chunk;
    set_args(w, st, K_SCAN_CHUNKS, "muum", buf, len, chunk, st->sums);
    run(w, st, K_SCAN_CHUNKS, pass, groups, 0);
    set_args(w, st, K_SCAN_SUMS, "mu", st->sums, groups);
    run(w, st, K_SCAN_SUMS, pass, 1, 0);
    set_args(w, st, K_SCAN_APPLY, "muum", buf, len, chunk, st->sums);
    run(w, st, K_SCAN_APPLY, pass, groups, 0);
}

/* The helpers under the names src/sph_opencl_pbf.c calls them by. */
void sph_cl_set_args(const sph_world *w, cl_state *st, int kid, const char *types, ...)
{
    va_list ap;
    va_start(ap, types);
    set_args_v(w, st, kid, types, ap);
    va_end(ap);
}
void sph_cl_run(const sph_world *w, cl_state *st, int kid, int pass, size_t global, size_t local)
{
    run(w, st, kid, pass, global, local);
}
void sph_cl_fill_zero(const sph_world *w, cl_state *st, cl_mem m, size_t bytes, int pass)
{
    fill_zero(w, st, m, bytes, pass);
}
void sph_cl_copy(const sph_world *w, cl_state *st, cl_mem src, cl_mem dst, size_t bytes, int pass)
{
    copy_buf(w, st, src, dst, bytes, pass);
}
void sph_cl_read(const sph_world *w, cl_state *st, cl_mem m, void *dst, size_t bytes, cl_bool blocking)
{
    read_buf(w, st, m, dst, bytes, blocking);
}
void sph_cl_write(const sph_world *w, cl_state *st, cl_mem m, const void *src, size_t bytes)
{
    write_buf(w, st, m, src, bytes);
}
cl_mem sph_cl_make_buffer(sph_world *w, cl_state *st, size_t bytes) { return make_buffer(w, st, bytes); }
void sph_cl_harvest(cl_state *st) { harvest(st); }

/* ---- the passes ---------------------------------------------------------- */

static void cl_pass_sort(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = state_of(w);
    const uint32_t n = w->n;
    if (n == 0) return;
    const int P = SPH_PASS_SORT;
    fill_zero(w, st, st->start, ((size_t)st->table + 1) * sizeof(cl_uint), P);
    set_args(w, st, K_HASH, "mumummmm", st->x, n, st->params, st->table - 1, st->cell2, st->bucket, st->start,
             st->rank);
    run(w, st, K_HASH, P, n, 0);
    scan(w, st, st->start, st->table + 1, P);
    set_args(w, st, K_SCATTER, "mummm", st->bucket, n, st->start, st->rank, st->perm);
    run(w, st, K_SCATTER, P, n, 0);
    set_args(w, st, K_BUCKET_SORT, "mum", st->start, st->table, st->perm);
    run(w, st, K_BUCKET_SORT, P, st->table, 0);
    set_args(w, st, K_REORDER, "mummmmmmmmmmu", st->perm, n, st->x, st->v, st->id, st->cell2, st->x2, st->v2,
             st->id2, st->cell, st->xsoa, st->csoa, st->soa_stride);
    run(w, st, K_REORDER, P, n, 0);
    swap_mem(&st->x, &st->x2);
    swap_mem(&st->v, &st->v2);
    swap_mem(&st->id, &st->id2);
    /* DFSPH and PBF: p is the next warm start, so it moves with its particle */
    const int reorder_p = st->k[K_DFSPH_REORDER_P] ? K_DFSPH_REORDER_P : K_PBF_REORDER_P;
    if (st->k[reorder_p]) {
        set_args(w, st, reorder_p, "mumm", st->perm, n, st->p, st->p2);
        run(w, st, reorder_p, P, n, 0);
        swap_mem(&st->p, &st->p2);
    }
    st->host_valid = 0;
    st->ids_stale = 1;
}

static void cl_pass_density(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = state_of(w);
    if (w->n == 0) return;
    set_args(w, st, K_DENSITY, "mummummmummmmmmmmmmmum", st->x, w->n, st->params, st->start, st->table - 1,
             st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->rho, st->p, st->nbr, st->bnbr,
             st->nlist, st->blist, st->pterm, st->mr, st->xsoa, st->csoa, st->soa_stride, st->capped);
    run(w, st, K_DENSITY, SPH_PASS_DENSITY, w->n, st->local);
}

static void cl_pass_pressure(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = state_of(w);
    if (w->n == 0) return;
    set_args(w, st, K_PRESSURE, "mummmummmummmmmmmmmmm", st->x, w->n, st->params, st->start, st->cell,
             st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->rho, st->p, st->v,
             st->nbr, st->bnbr, st->nlist, st->blist, st->a, st->pterm, st->mr);
    run(w, st, K_PRESSURE, SPH_PASS_PRESSURE, w->n, st->local);
}

/* The work-group size for a neighbour kernel: st->local, or less where the
 * kernel allows less (the effect kernels are built after create chose it). */
static size_t group_for(const cl_state *st, int kid)
{
    size_t g = st->local;
    while (g > 1 && st->kwg[kid] && g > st->kwg[kid]) g /= 2;
    return g;
}
size_t sph_cl_group_for(const cl_state *st, int kid) { return group_for(st, kid); }

/* Surface tension (cl/sph_surface_tension.cl): the normals after density,
 * then cohesion and curvature added to a after pressure and viscosity, as
 * the scalar pipeline orders them. */
static void cl_pass_normals(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = state_of(w);
    if (w->n == 0) return;
    set_args(w, st, K_NORMALS, "mummmummmm", st->x, w->n, st->params, st->start, st->cell, st->table - 1,
             st->rho, st->nbr, st->nlist, st->normals);
    run(w, st, K_NORMALS, SPH_PASS_NORMALS, w->n, group_for(st, K_NORMALS));
}

static void cl_pass_surface_tension(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = state_of(w);
    if (w->n == 0) return;
    set_args(w, st, K_SURFACE_TENSION, "mummmummmmm", st->x, w->n, st->params, st->start, st->cell,
             st->table - 1, st->rho, st->nbr, st->nlist, st->normals, st->a);
    run(w, st, K_SURFACE_TENSION, SPH_PASS_SURFACE_TENSION, w->n, group_for(st, K_SURFACE_TENSION));
}

/* Adhesion (cl/sph_adhesion.cl) over the wall samples density listed. */
static void cl_pass_adhesion(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = state_of(w);
    if (w->n == 0) return;
    set_args(w, st, K_ADHESION, "mummmmummmmm", st->x, w->n, st->params, st->bx, st->bstart, st->bcell,
             st->btable - 1, st->bpsi, st->bbeta, st->bnbr, st->blist, st->a);
    run(w, st, K_ADHESION, SPH_PASS_ADHESION, w->n, group_for(st, K_ADHESION));
}

/* The viscosity sum runs inside the pressure kernel (cl/sph_pressure.cl):
 * one neighbour search for both forces. Its time is in the pressure pass.
 * PBF has no pressure pass: its own kernel, after the solve. */
static void cl_pass_viscosity(sph_world *w, sph_substep_info *info)
{
    if (w->def.solver == SPH_SOLVER_PBF) sph_cl_pbf_viscosity(w, info);
}

/* Body forces (cl/sph_bodies.cl): the drag on the fluid added to a, and
 * each body sample's reaction read back (nbs vectors) and summed per body
 * here, in sorted sample order, by the scalar pass's own helper, so the
 * body's force and torque round as on the host. */
static void cl_pass_body_forces(sph_world *w, sph_substep_info *info)
{
    cl_state *st = state_of(w);
    const int P = SPH_PASS_BODY_FORCES;
    sph_bodies_clear_forces(w);
    if (w->n == 0 || st->nlisted == 0) return;
    if (st->k[K_BODY_DRAG]) {
        set_args(w, st, K_BODY_DRAG, "mmmummmmummmmmmm", st->x, st->v, st->rho, w->n, st->params, st->bx,
                 st->bstart, st->bcell, st->btable - 1, st->bpsi, st->bv, st->bowner, st->bfriction, st->bnbr,
                 st->blist, st->a);
        run(w, st, K_BODY_DRAG, P, w->n, group_for(st, K_BODY_DRAG));
    }
    set_args(w, st, K_BODY_REACTION, "mummmmmmmummmmmmm", st->bsamples, st->nlisted, st->params, st->x, st->v,
             st->rho, st->p, st->start, st->cell, st->table - 1, st->bx, st->bpsi,
             st->bbeta ? st->bbeta : st->bpsi, st->bv, st->bowner, st->bfriction, st->bforce);
    run(w, st, K_BODY_REACTION, P, st->nlisted, 0);
    const size_t d = sph_dim(w);
    read_buf(w, st, st->bforce, st->force_host, st->nlisted * d * sizeof(float), CL_TRUE);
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

static float bits_float(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

/* Runs a reduction kernel and reads the REDUCE_GROUPS x REDUCE_WORDS words back (blocking). */
static int reduce(const sph_world *w, cl_state *st, int kid, int pass)
{
    run(w, st, kid, pass, (size_t)REDUCE_GROUPS * st->local, st->local);
    read_buf(w, st, st->partial, st->partial_host, REDUCE_GROUPS * REDUCE_WORDS * sizeof(uint32_t), CL_TRUE);
    harvest(st);
    return !st->failed;
}

/* The reductions before a substep's dt (cl/sph_reduce.cl, reduce_pre): max
 * compression, the neighbour count and the particles the neighbour cap bit
 * into info, the largest |v|^2 and |a|^2 out. 0 after a failure
 * (info->nonfinite set). */
static int reduce_limits(sph_world *w, cl_state *st, sph_substep_info *info, int pass, float *out_v2,
                         float *out_a2);
int sph_cl_reduce_limits(sph_world *w, cl_state *st, sph_substep_info *info, int pass, float *out_v2,
                         float *out_a2)
{
    return reduce_limits(w, st, info, pass, out_v2, out_a2);
}
static int reduce_limits(sph_world *w, cl_state *st, sph_substep_info *info, int pass, float *out_v2,
                         float *out_a2)
{
    const uint32_t n = w->n;
    const size_t L = st->local;
    float err = 0.0f, a2 = 0.0f, v2 = 0.0f;
    uint64_t pairs = 0;
    uint32_t capped = 0;
    if (n > 0) {
        set_args(w, st, K_REDUCE_PRE, "mmmmmumlllm", st->rho, st->nbr, st->capped, st->a, st->v, n,
                 st->params, 3 * L * sizeof(cl_float), L * sizeof(cl_float), L * sizeof(cl_uint),
                 st->partial);
        if (!reduce(w, st, K_REDUCE_PRE, pass)) {
            info->nonfinite = 1;
            return 0;
        }
        for (uint32_t g = 0; g < REDUCE_GROUPS; ++g) {
            const uint32_t *o = st->partial_host + REDUCE_WORDS * g;
            err = fmaxf(err, bits_float(o[0]));
            a2 = fmaxf(a2, bits_float(o[1]));
            v2 = fmaxf(v2, bits_float(o[2]));
            pairs += o[3];
            capped += o[4];
        }
    }
    info->max_density_error = err;
    info->neighbor_pairs = pairs;
    info->neighbor_capped = capped;
    *out_v2 = v2;
    *out_a2 = a2;
    return 1;
}

static void dfsph_integrate_bodies(sph_world *w, cl_state *st, float dt);

/* x += dt (v + dt a) with the guards and the wall collision (cl/sph_integrate.cl),
 * the reductions after it and the removal of particles that left the
 * domain. The caller zeroed st->clamped (the DFSPH advect counts into it
 * first). */
static void advance(sph_world *w, cl_state *st, sph_substep_info *info, float dt, int pass)
{
    const uint32_t n = w->n;
    if (pass == SPH_PASS_DENSITY_SOLVE && w->body_live > 0)
        dfsph_integrate_bodies(w, st, dt); /* DFSPH with bodies: the step plus the collisions' booking */
    else {
        set_args(w, st, K_INTEGRATE, "mmmufmmmmmuummummm", st->x, st->v, st->a, n, (double)dt, st->params,
                 st->keep, st->bx, st->bstart, st->bcell, w->bgrid.table_mask, w->nb, st->bv, st->bowner,
                 (cl_uint)(w->body_live > 0), st->clamped, st->bnbr, st->blist);
        run(w, st, K_INTEGRATE, pass, n, 0);
    }
    cl_uint clamped = 0u;
    read_buf(w, st, st->clamped, &clamped, sizeof clamped, CL_TRUE);
    info->speed_clamped += clamped;
    sph_cl_finish_advance(w, st, info, pass);
}

void sph_cl_finish_advance(sph_world *w, cl_state *st, sph_substep_info *info, int pass)
{
    const uint32_t n = w->n;
    const size_t L = st->local;
    set_args(w, st, K_REDUCE_POST, "mmmulllm", st->x, st->v, st->keep, n, 3 * L * sizeof(cl_float),
             L * sizeof(cl_float), L * sizeof(cl_uint), st->partial);
    if (!reduce(w, st, K_REDUCE_POST, pass)) {
        info->nonfinite = 1;
        return;
    }
    float vmax2 = 0.0f;
    double v2sum = 0.0;
    uint32_t kept = 0, bad = 0;
    for (uint32_t g = 0; g < REDUCE_GROUPS; ++g) {
        const uint32_t *o = st->partial_host + REDUCE_WORDS * g;
        vmax2 = fmaxf(vmax2, bits_float(o[0]));
        v2sum += (double)bits_float(o[1]);
        kept += o[2];
        bad |= o[3];
    }
    info->max_speed = sqrtf(vmax2);
    st->post_vmax2 = vmax2;
    st->post_v2sum = v2sum;
    st->host_valid = 0;
    if (bad) {
        info->nonfinite = 1; /* the driver restores the saved state */
        return;
    }
    if (kept < n) { /* some left the domain: move the rest down, in order */
        scan(w, st, st->keep, n + 1, pass);
        set_args(w, st, K_COMPACT, "mummmmmmmmmm", st->keep, n, st->x, st->v, st->rho, st->p, st->id, st->x2,
                 st->v2, st->rho2, st->p2, st->id2);
        run(w, st, K_COMPACT, pass, n, 0);
        swap_mem(&st->x, &st->x2);
        swap_mem(&st->v, &st->v2);
        swap_mem(&st->rho, &st->rho2);
        swap_mem(&st->p, &st->p2);
        swap_mem(&st->id, &st->id2);
        st->ids_stale = 1;
        w->stats.removed_out_of_domain += n - kept;
        w->n = kept;
        w->stats.particle_count = kept;
    }
    if (st->failed) info->nonfinite = 1;
}

static void cl_pass_integrate(sph_world *w, sph_substep_info *info)
{
    cl_state *st = state_of(w);
    float v2 = 0.0f, a2 = 0.0f;
    if (!reduce_limits(w, st, info, SPH_PASS_INTEGRATE, &v2, &a2)) return;
    const float dt = sph_integrate_dt(w, v2, a2, info); /* the CFL sees bodies' speeds too */
    st->post_vmax2 = 0.0f;
    st->post_v2sum = 0.0;
    if (w->n == 0) return;
    const cl_uint zero = 0u;
    write_buf(w, st, st->clamped, &zero, sizeof zero);
    advance(w, st, info, dt, SPH_PASS_INTEGRATE);
}

/* ---- SPH_SOLVER_DFSPH (cl/sph_dfsph.cl; the scalar passes are src/sph_dfsph.c) ----
 *
 * The passes follow the scalar ones step for step; each solver iteration
 * is the pressure velocity change, the sources and the sum of the sources,
 * then a blocking read of that one float, which the host turns into the
 * mean error exactly as the scalar solve does (in double, divided by n)
 * and tests against the tolerance. The sum is a fixed-order tree in one
 * work-group (dfsph_sum), so it and every decision taken on it are the same
 * run after run. It is a float sum where the scalar path sums in double: the
 * mean errors differ in the last bits, which can move a solve that ends
 * right at its tolerance by one iteration (tests/test_opencl.c compares). */

static void cl_pass_dfsph_factor(sph_world *w, sph_substep_info *info)
{
    (void)info;
    cl_state *st = state_of(w);
    if (w->n == 0) return;
    set_args(w, st, K_DFSPH_FACTOR, "mummmummmummmmmmmmm", st->x, w->n, st->params, st->start, st->cell,
             st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->rho, st->v, st->nbr,
             st->bnbr, st->nlist, st->blist, st->dfactor, st->a);
    run(w, st, K_DFSPH_FACTOR, SPH_PASS_DFSPH_FACTOR, w->n, group_for(st, K_DFSPH_FACTOR));
}

/* The sources (mode 0: divergence, 1: density) and their sum: returns the
 * sum of src over the particles, read back (blocking). */
static double dfsph_sources(sph_world *w, cl_state *st, int pass, unsigned mode, float dt, float inv,
                            float k_max)
{
    const uint32_t n = w->n;
    if (n == 0 || st->failed) return 0.0;
    set_args(w, st, K_DFSPH_SOURCES, "mmummmummmummmmmmmmufffmmmmu", st->x, st->v, n, st->params, st->start,
             st->cell, st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->rho,
             st->nbr, st->bnbr, st->nlist, st->blist, st->dfactor, st->dksum, mode, (double)dt, (double)inv,
             (double)k_max, st->dsrc, st->dk, st->dknext, st->bv, (cl_uint)(w->body_live > 0));
    run(w, st, K_DFSPH_SOURCES, pass, n, group_for(st, K_DFSPH_SOURCES));
    const size_t L = group_for(st, K_DFSPH_SUM);
    set_args(w, st, K_DFSPH_SUM, "mulm", st->dsrc, n, L * (st->fp64 ? sizeof(cl_double) : sizeof(cl_float)),
             st->dsum);
    run(w, st, K_DFSPH_SUM, pass, L, L);
    double sum = 0.0;
    float sumf = 0.0f;
    read_buf(w, st, st->dsum, st->fp64 ? (void *)&sum : (void *)&sumf, st->fp64 ? sizeof sum : sizeof sumf,
             CL_TRUE);
    return st->fp64 ? sum : (double)sumf;
}

/* (1) of src/sph_dfsph.c with st->dk; commit: ksum = knext too. */
static void dfsph_pressure_dv(sph_world *w, cl_state *st, int pass, float dt, unsigned commit)
{
    if (w->n == 0) return;
    set_args(w, st, K_DFSPH_DV, "mmummmummmummmmmmfumm", st->x, st->v, w->n, st->params, st->start, st->cell,
             st->table - 1, st->bx, st->bstart, st->bcell, st->btable - 1, st->bpsi, st->nbr, st->bnbr,
             st->nlist, st->blist, st->dk, (double)dt, commit, st->dksum, st->dknext);
    run(w, st, K_DFSPH_DV, pass, w->n, group_for(st, K_DFSPH_DV));
    if (w->body_live && st->nlisted) { /* the same k's reaction on the bodies' samples */
        set_args(w, st, K_DFSPH_BODY_REACTION, "mummmmummmm", st->bsamples, st->nlisted, st->params, st->x,
                 st->start, st->cell, st->table - 1, st->bx, st->bpsi, st->dk, st->dbforce);
        run(w, st, K_DFSPH_BODY_REACTION, pass, st->nlisted, 0);
    }
}

/* With bodies, the solves' reaction per listed sample (summed on the device
 * over both solves, as src/sph_dfsph.c sums w->dfsph_bforce) is read back
 * and booked in sample order, as sph_bodies_book_reaction does. */
static void dfsph_book_reaction(sph_world *w, cl_state *st)
{
    if (!w->body_live || !st->nlisted) return;
    const size_t d = sph_dim(w);
    read_buf(w, st, st->dbforce, st->force_host, st->nlisted * d * sizeof(float), CL_TRUE);
    if (st->failed) return;
    for (uint32_t k = 0; k < st->nlisted; ++k) {
        float f[3] = {0.0f, 0.0f, 0.0f};
        memcpy(f, st->force_host + d * k, d * sizeof(float));
        sph_body_add_sample_force(w, st->sample_host[k], f);
    }
}

static int rec_order(const void *pa, const void *pb)
{
    const uint32_t *a = (const uint32_t *)pa, *b = (const uint32_t *)pb;
    if (a[0] != b[0]) return a[0] < b[0] ? -1 : 1;
    return a[1] < b[1] ? -1 : (a[1] > b[1] ? 1 : 0);
}

/* The advection of a DFSPH world with bodies (dfsph_integrate): the
 * integrate kernel's step plus a record of each collision with a body
 * sample, booked here in the scalar advection's order (particles
 * ascending, each one's collisions in search order), as sph_wall_collide
 * books them with book set. Collisions are rare (none at rest spacing), so
 * the read is a few records. */
static void dfsph_integrate_bodies(sph_world *w, cl_state *st, float dt)
{
    const int P = SPH_PASS_DENSITY_SOLVE;
    const cl_uint zero = 0u;
    write_buf(w, st, st->dreccount, &zero, sizeof zero);
    set_args(w, st, K_DFSPH_INTEGRATE, "mmmufmmmmmuummmfumm", st->x, st->v, st->a, w->n, (double)dt,
             st->params, st->keep, st->bx, st->bstart, st->bcell, w->bgrid.table_mask, w->nb, st->bv,
             st->bowner, st->clamped, (double)(1.0f / dt), st->drec_cap, st->dreccount, st->drec);
    run(w, st, K_DFSPH_INTEGRATE, P, w->n, 0);
    cl_uint count = 0u;
    read_buf(w, st, st->dreccount, &count, sizeof count, CL_TRUE);
    if (st->failed) return;
    if (count > st->drec_cap) {
        sph_log(&w->log, SPH_LOG_WARN,
                "OpenCL DFSPH: %u wall collisions with body samples in one substep, %u booked",
                (unsigned)count, (unsigned)st->drec_cap);
        count = st->drec_cap;
    }
    if (count == 0u) return;
    read_buf(w, st, st->drec, st->drec_host, (size_t)count * 6u * sizeof(cl_uint), CL_TRUE);
    if (st->failed) return;
    qsort(st->drec_host, count, 6u * sizeof(uint32_t), rec_order);
    const size_t d = sph_dim(w);
    for (uint32_t r = 0; r < count; ++r) {
        const uint32_t *rec = st->drec_host + 6u * r;
        float f[3] = {0.0f, 0.0f, 0.0f};
        memcpy(f, rec + 3, d * sizeof(float));
        sph_body_add_sample_force(w, rec[2], f);
    }
}

/* As sph_pass_divergence_solve: dt from the device's reductions, then
 * Algorithm 3 until mean dt (D rho / Dt) / rho0 <= the tolerance. */
static void cl_pass_divergence_solve(sph_world *w, sph_substep_info *info)
{
    cl_state *st = state_of(w);
    const int P = SPH_PASS_DIVERGENCE_SOLVE;
    float v2 = 0.0f, a2 = 0.0f;
    if (!reduce_limits(w, st, info, P, &v2, &a2)) return;
    const float dt = sph_integrate_dt(w, v2, a2, info); /* sets w->substep_dt */
    const float tol = w->def.solver_divergence_tolerance, inv_dt = 1.0f / dt;
    const float k_max = sph_dfsph_pressure_cap(w->max_speed, w->rho0);
    const uint32_t max_it = w->def.solver_max_iterations;
    const uint32_t min_it =
        max_it < SPH_DFSPH_MIN_DIVERGENCE_ITERATIONS ? max_it : SPH_DFSPH_MIN_DIVERGENCE_ITERATIONS;
    const double n = (double)w->n;
    if (w->body_live && st->nlisted)
        fill_zero(w, st, st->dbforce, st->nlisted * sph_dim(w) * sizeof(float), P);
#define SPH_DIV_ERR_(sum) (w->n ? (float)((sum) / n * (double)dt / (double)w->rho0) : 0.0f)
    float err = SPH_DIV_ERR_(dfsph_sources(w, st, P, 0u, dt, inv_dt, k_max));
    uint32_t it = 0;
    while ((err > tol || it < min_it) && it < max_it && !st->failed) {
        dfsph_pressure_dv(w, st, P, dt, 0u);
        err = SPH_DIV_ERR_(dfsph_sources(w, st, P, 0u, dt, inv_dt, k_max));
        ++it;
    }
#undef SPH_DIV_ERR_
    harvest(st);
    info->divergence_iterations += it;
    info->divergence_solve_error = err;
    if (err > tol) info->unconverged++;
    st->host_valid = 0;
    if (st->failed) info->nonfinite = 1; /* logged; the step is rolled back */
}

/* As sph_pass_density_solve: v* = v + dt a, the warm start, Algorithm 2
 * until mean compression <= the tolerance (at least twice), then the
 * advection of the integrate kernel with a = 0. */
static void cl_pass_density_solve(sph_world *w, sph_substep_info *info)
{
    cl_state *st = state_of(w);
    const int P = SPH_PASS_DENSITY_SOLVE;
    const uint32_t n = w->n;
    const float dt = w->substep_dt; /* chosen by the divergence solve pass */
    if (n > 0) {
        set_args(w, st, K_DFSPH_WARM, "mmmmmufmm", st->v, st->a, st->rho, st->p, st->dfactor, n, (double)dt,
                 st->dksum, st->dk);
        run(w, st, K_DFSPH_WARM, P, n, 0);
        /* The scalar pass skips this when no k0 is positive; with every k 0
         * it adds exactly 0 to each v, so running it always costs one sweep
         * (a fresh world's first substep) and saves a read. */
        dfsph_pressure_dv(w, st, P, dt, 0u);
    }
    const float tol = w->def.solver_density_tolerance, inv_dt2 = 1.0f / (dt * dt);
    const float k_max = sph_dfsph_pressure_cap(w->max_speed, w->rho0);
    const uint32_t max_it = w->def.solver_max_iterations;
    const uint32_t min_it =
        max_it < SPH_DFSPH_MIN_DENSITY_ITERATIONS ? max_it : SPH_DFSPH_MIN_DENSITY_ITERATIONS;
    const double nd = (double)n;
#define SPH_DENS_ERR_(sum) (n ? (float)((sum) / nd / (double)w->rho0) : 0.0f)
    float err = SPH_DENS_ERR_(dfsph_sources(w, st, P, 1u, dt, inv_dt2, k_max));
    uint32_t it = 0;
    while ((err > tol || it < min_it) && it < max_it && !st->failed) {
        dfsph_pressure_dv(w, st, P, dt, 1u);
        err = SPH_DENS_ERR_(dfsph_sources(w, st, P, 1u, dt, inv_dt2, k_max));
        ++it;
    }
#undef SPH_DENS_ERR_
    info->density_iterations += it;
    info->density_solve_error = err;
    if (err > tol) info->unconverged++;
    dfsph_book_reaction(w, st);
    st->post_vmax2 = 0.0f;
    st->post_v2sum = 0.0;
    if (n == 0) return;
    const cl_uint zero = 0u;
    write_buf(w, st, st->clamped, &zero, sizeof zero);
    set_args(w, st, K_DFSPH_ADVECT, "mmmmmuffm", st->v, st->a, st->rho, st->dksum, st->p, n, (double)dt,
             (double)(SPH_DFSPH_MAX_STEP * w->dx), st->clamped);
    run(w, st, K_DFSPH_ADVECT, P, n, 0);
    advance(w, st, info, dt, P);
}

/* ---- host sync, rollback, stats ------------------------------------------ */

/* Rebuilds rank_slot (and drops removed ids from rank_id) from the ids the
 * device holds: the device only reorders and removes, so every device id is
 * in rank_id. w->slot_map is the scratch. */
static void rebuild_ranks(sph_world *w, cl_state *st)
{
    const uint32_t m = st->rank_n, n = w->n;
    for (uint32_t r = 0; r < m; ++r) w->rank_slot[r] = UINT32_MAX;
    for (uint32_t s = 0; s < n; ++s) {
        uint32_t lo = 0, hi = m;
        while (lo < hi) {
            const uint32_t mid = lo + (hi - lo) / 2;
            if (w->rank_id[mid] < w->id[s])
                lo = mid + 1;
            else
                hi = mid;
        }
        if (lo < m) w->rank_slot[lo] = s;
    }
    /* the ranks the device dropped left the domain: their events (no position) */
    const uint32_t reason = w->ev_reason;
    w->ev_reason = SPH_REMOVED_OUT_OF_DOMAIN;
    for (uint32_t r = 0; w->events && r < m; ++r)
        if (w->rank_slot[r] == UINT32_MAX) sph_event_record(w, r, UINT32_MAX);
    w->ev_reason = reason;
    uint32_t out = 0;
    for (uint32_t r = 0; r < m; ++r) {
        if (w->rank_slot[r] == UINT32_MAX) continue;
        w->rank_id[out] = w->rank_id[r];
        sph_pd_move(w, out, r); /* the game data rides with its rank */
        w->rank_slot[out++] = w->rank_slot[r];
    }
    st->rank_n = out;
}

static void cl_sync_to_host(const sph_world *cw, unsigned fields)
{
    sph_world *w = (sph_world *)cw; /* the host arrays are a cache of the device's */
    cl_state *st = state_of(w);
    const size_t n = w->n, d = (size_t)w->dim;
    const unsigned need = fields & ~st->host_valid & SPH_FIELD_ALL;
    if (!st->ids_stale && !need) return;
    st->failed = 0;
    if (st->ids_stale) read_buf(w, st, st->id, w->id, n * sizeof(cl_uint), CL_FALSE);
    if (need & SPH_FIELD_X) read_buf(w, st, st->x, w->x, n * d * sizeof(float), CL_FALSE);
    if (need & SPH_FIELD_V) read_buf(w, st, st->v, w->v, n * d * sizeof(float), CL_FALSE);
    if (need & SPH_FIELD_RHO) read_buf(w, st, st->rho, w->rho, n * sizeof(float), CL_FALSE);
    if (need & SPH_FIELD_P) read_buf(w, st, st->p, w->p, n * sizeof(float), CL_FALSE);
    clFinish(st->q);
    if (st->failed) return; /* logged; the host keeps its old copy */
    if (st->ids_stale) {
        rebuild_ranks(w, st);
        st->ids_stale = 0;
    }
    st->host_valid |= need;
}

/* The sorted boundary as the host holds it: positions, volumes, adhesion
 * factors (while adhesion is on), the hash table, sample velocities and
 * owners, and for bodies the list of their samples (ascending sorted index)
 * and the bodies' friction. The caller waits for the writes. */
static void upload_boundary(sph_world *w, cl_state *st)
{
    const size_t d = (size_t)w->dim, nb = w->nb;
    uint32_t listed = 0;
    for (uint32_t b = 0; b < w->nb && w->nbs; ++b)
        if (w->bbody[b] >= 0 && listed < w->bscap) st->sample_host[listed++] = b;
    st->nlisted = listed;
    for (uint32_t s = 0; s < w->body_cap; ++s) st->friction_host[s] = w->bodies[s].friction;
    write_buf(w, st, st->bx, w->bx, nb * d * sizeof(float));
    write_buf(w, st, st->bpsi, w->bpsi, nb * sizeof(float));
    write_buf(w, st, st->bcell, w->bgrid.cell, nb * 3 * sizeof(cl_int));
    write_buf(w, st, st->bstart, w->bgrid.cell_start, ((size_t)st->btable + 1) * sizeof(cl_uint));
    if (st->bbeta) write_buf(w, st, st->bbeta, w->bbeta, nb * sizeof(float));
    write_buf(w, st, st->bv, w->bv, nb * d * sizeof(float));
    write_buf(w, st, st->bowner, w->bbody, nb * sizeof(cl_int));
    write_buf(w, st, st->bsamples, st->sample_host, listed * sizeof(cl_uint));
    write_buf(w, st, st->bfriction, st->friction_host, (size_t)w->body_cap * sizeof(float));
}

/* Bodies moved (each substep, and at a rollback): the boundary goes up, the
 * particles stay on the device. The wait lets the host re-place the samples
 * next substep (the writes read the host arrays) and is the one sync the
 * bodies add per substep besides the force read. It also waits for the
 * substep's sort, so the host-timed body samples pass shows the sort's
 * device time too (0.7 ms against 0.2 ms without the wait in the 16k dam
 * break), while ms/step was no lower without it (two runs each). */
static void cl_boundary_moved(sph_world *w)
{
    cl_state *st = state_of(w);
    upload_boundary(w, st);
    clFinish(st->q);
}

/* Particles or boundary changed on the host: make the host complete, then
 * upload everything (adds and removals are rare next to steps). */
static void cl_host_changed(sph_world *w)
{
    cl_state *st = state_of(w);
    cl_sync_to_host(w, SPH_FIELD_ALL);
    const size_t n = w->n, d = (size_t)w->dim;
    st->failed = 0;
    write_buf(w, st, st->x, w->x, n * d * sizeof(float));
    write_buf(w, st, st->v, w->v, n * d * sizeof(float));
    write_buf(w, st, st->rho, w->rho, n * sizeof(float));
    write_buf(w, st, st->p, w->p, n * sizeof(float));
    write_buf(w, st, st->id, w->id, n * sizeof(cl_uint));
    upload_boundary(w, st);
    clFinish(st->q); /* the host may change its arrays right after */
    st->host_valid = SPH_FIELD_ALL;
    st->ids_stale = 0;
    st->rank_n = w->n;
}

static void cl_save_state(sph_world *w)
{
    cl_state *st = state_of(w);
    const size_t n = w->n, d = (size_t)w->dim;
    st->failed = 0;
    memset(st->timer_s, 0, sizeof st->timer_s);
    memset(st->pass_s, 0, sizeof st->pass_s);
    const int P = SPH_PASS_SORT; /* counted with the sort: it is per-step bookkeeping */
    copy_buf(w, st, st->x, st->sx, n * d * sizeof(float), P);
    copy_buf(w, st, st->v, st->sv, n * d * sizeof(float), P);
    copy_buf(w, st, st->rho, st->srho, n * sizeof(float), P);
    copy_buf(w, st, st->p, st->sp, n * sizeof(float), P);
    copy_buf(w, st, st->id, st->sid, n * sizeof(cl_uint), P);
    st->save_n = w->n;
    st->save_host_valid = st->host_valid;
    st->save_ids_stale = st->ids_stale;
    st->save_rank_n = st->rank_n;
}

static void cl_restore_state(sph_world *w)
{
    cl_state *st = state_of(w);
    const size_t n = st->save_n, d = (size_t)w->dim;
    st->failed = 0;
    const int P = SPH_PASS_INTEGRATE;
    copy_buf(w, st, st->sx, st->x, n * d * sizeof(float), P);
    copy_buf(w, st, st->sv, st->v, n * d * sizeof(float), P);
    copy_buf(w, st, st->srho, st->rho, n * sizeof(float), P);
    copy_buf(w, st, st->sp, st->p, n * sizeof(float), P);
    copy_buf(w, st, st->sid, st->id, n * sizeof(cl_uint), P);
    clFinish(st->q);
    harvest(st);
    w->n = st->save_n;
    st->host_valid = st->save_host_valid;
    st->ids_stale = st->save_ids_stale;
    st->rank_n = st->save_rank_n;
}

static void cl_finish_step(sph_world *w)
{
    cl_state *st = state_of(w);
    clFinish(st->q);
    harvest(st);
    w->stats.kinetic_energy = (float)(0.5 * (double)w->mass * st->post_v2sum);
    w->stats.max_speed = sqrtf(st->post_vmax2);
    uint32_t k = 0;
    for (int t = 0; t < T_COUNT && k < SPH_MAX_DEVICE_KERNELS; ++t) {
        if (t == K_DEBUG || (t < K_COUNT && !st->k[t])) continue; /* not in this program */
        w->stats.device_kernel_names[k] = timer_names[t];
        w->stats.device_kernel_seconds[k++] = st->timer_s[t];
    }
    w->stats.device_kernel_count = k;
    if (st->profiling)
        for (int p = 0; p < SPH_PASS_COUNT; ++p) {
            if (p == SPH_PASS_BODY_SAMPLES) continue; /* a host pass: the driver's time stays */
            w->stats.pass_seconds[p] = w->stats.pass_enabled[p] ? st->pass_s[p] : 0.0;
        }
}

/* cl/sph_common.cl, P_*: the host's own coefficients, bitwise (at create,
 * and again when sph_world_set_gravity changes def.gravity) */
static void upload_params(sph_world *w, cl_state *st)
{
    const sph_kernel_coeffs *k = &w->kern;
    const float prm[26] = {k->h,
                           k->h2,
                           k->inv_h,
                           k->w_c,
                           k->grad_c,
                           k->visc_c,
                           k->eps_r,
                           w->mass,
                           w->rho0,
                           w->eos_stiff,
                           w->def.viscosity,
                           w->def.gravity[0],
                           w->def.gravity[1],
                           w->def.gravity[2],
                           w->grid.inv_cell,
                           w->def.domain_min[0],
                           w->def.domain_min[1],
                           w->def.domain_min[2],
                           w->def.domain_max[0],
                           w->def.domain_max[1],
                           w->def.domain_max[2],
                           w->dx,
                           w->contact_stiff,
                           w->max_speed,
                           w->def.surface_tension,
                           w->def.adhesion};
    write_buf(w, st, st->params, prm, sizeof prm);
    clFinish(st->q); /* the write reads prm, which lives in this frame */
}

static sph_status cl_params_changed(sph_world *w)
{
    cl_state *st = state_of(w);
    st->failed = 0;
    upload_params(w, st);
    return st->failed ? SPH_ERR_BACKEND_UNAVAILABLE : SPH_OK;
}

/* ---- create and destroy ------------------------------------------------ */

static void cl_destroy(sph_world *w)
{
    cl_state *st = state_of(w);
    if (!st) return;
    if (st->q) clFinish(st->q);
    harvest(st);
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
    for (size_t i = 0; i < sizeof mems / sizeof mems[0]; ++i) release_mem(mems[i]);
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

static sph_status create_queue(sph_world *w, cl_state *st)
{
    const sph_world_def *def = &w->def;
    sph_status s = pick_device(def, &w->log, 0, &st->dev);
    if (s != SPH_OK) return s;
    if (def->opencl_queue) {
        st->ctx = (cl_context)def->opencl_context;
        st->q = (cl_command_queue)def->opencl_queue;
        clRetainContext(st->ctx);
        clRetainCommandQueue(st->q);
        sph_cl_track(2);
        cl_command_queue_properties props = 0;
        clGetCommandQueueInfo(st->q, CL_QUEUE_PROPERTIES, sizeof props, &props, NULL);
        st->profiling = (props & CL_QUEUE_PROFILING_ENABLE) != 0;
        return SPH_OK;
    }
    if ((s = sph_cl_context_for(st->dev, &w->log, &st->ctx)) != SPH_OK) return s;
    cl_int err = CL_SUCCESS;
    st->q = clCreateCommandQueue(st->ctx, st->dev, CL_QUEUE_PROFILING_ENABLE, &err);
    if (!st->q || err != CL_SUCCESS) {
        st->q = NULL;
        return sph_fail(&w->log, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_create", "clCreateCommandQueue: %s",
                        sph_cl_error_name(err));
    }
    sph_cl_track(1);
    st->profiling = 1;
    return SPH_OK;
}

/* The -D options: dimension, kernel, EOS, clamp and each enabled effect, so
 * code for a disabled effect is not in the program; exact division and
 * square root when the device offers them, for parity with the host. */
static void build_options(const sph_world *w, const cl_state *st, cl_device_id dev, char *out, size_t size)
{
    cl_device_fp_config fp = 0;
    clGetDeviceInfo(dev, CL_DEVICE_SINGLE_FP_CONFIG, sizeof fp, &fp, NULL);
    /* Periodic axes (cl/sph_common.cl): the host grid's cells and periods as
     * -D constants, floats in hex (%a) so the device gets the very bits. A
     * world without them gets none of this, so its program is unchanged. */
    char per[400] = "";
    const sph_grid *g = &w->grid;
    if (g->periodic) {
        int at = snprintf(per, sizeof per, " -DSPH_PERIODIC=1");
        for (int a = 0; a < 3 && at > 0 && (size_t)at < sizeof per; ++a)
            at += snprintf(per + at, sizeof per - (size_t)at,
                           " -DSPH_PER_N%d=%d -DSPH_PER_O%d=%af -DSPH_PER_L%d=%af -DSPH_PER_H%d=%af", a,
                           (int)g->ncell[a], a, (double)g->origin[a], a, (double)g->period[a], a,
                           (double)g->half_period[a]);
    }
    const int dfsph = w->def.solver == SPH_SOLVER_DFSPH;
    char pback[64] = ""; /* the background pressure's very bits, as the periodic constants */
    if (w->def.background_pressure != 0.0f)
        snprintf(pback, sizeof pback, " -DSPH_PBACK=%af", (double)w->def.background_pressure);
    snprintf(out, size,
             "-cl-std=CL1.2 -DSPH_DIM=%d -DSPH_KERNEL=%d -DSPH_EOS=%d -DSPH_CLAMP=%d -DSPH_NLIST_K=%u "
             "-DSPH_BLIST_K=%u -DSPH_CELL_CAP=%uu%s%s%s%s%s%s%s%s%s%s",
             w->dim, (int)w->def.kernel, (int)w->def.eos, w->def.clamp_negative_pressure ? 1 : 0,
             (unsigned)st->nlist_k, (unsigned)st->blist_k, (unsigned)w->grid.cell_cap,
             (w->def.effects & SPH_EFFECT_VISCOSITY) ? " -DSPH_VISCOSITY=1" : "",
             (w->def.effects & SPH_EFFECT_SURFACE_TENSION) ? " -DSPH_SURFACE_TENSION=1" : "",
             (w->def.effects & SPH_EFFECT_ADHESION) ? " -DSPH_ADHESION=1" : "", per, pback,
             !dfsph     ? ""
             : st->fp64 ? " -DSPH_DFSPH=1 -DSPH_DFSPH_FP64=1"
                        : " -DSPH_DFSPH=1",
             w->def.solver == SPH_SOLVER_PBF ? " -DSPH_PBF=1" : "",
             (fp & CL_FP_CORRECTLY_ROUNDED_DIVIDE_SQRT) ? " -cl-fp32-correctly-rounded-divide-sqrt" : "",
             w->def.opencl_build_options ? " " : "",
             w->def.opencl_build_options ? w->def.opencl_build_options : "");
}

/* Builds (or takes from the cache) the program for the world's current
 * options and creates its kernels; releases any earlier ones first, so an
 * effect switched on or off gets a program without the other's code. */
static sph_status cl_build_program(sph_world *w, cl_state *st)
{
    for (int i = 0; i < K_COUNT; ++i)
        if (st->k[i]) {
            clReleaseKernel(st->k[i]);
            sph_cl_track(-1);
            st->k[i] = NULL;
        }
    if (st->prog) {
        clReleaseProgram(st->prog);
        sph_cl_track(-1);
        st->prog = NULL;
    }
    sph_status s;
    char options[1024];
    build_options(w, st, st->dev, options, sizeof options);
    const char *dir = w->def.opencl_source_dir ? w->def.opencl_source_dir : getenv("SPH_CL_DIR");
    if (dir && !*dir) dir = NULL;
    int cached = 0;
    const double t0 = sph_seconds_now();
    s = sph_cl_program_get(st->ctx, st->dev, options, dir, &w->alloc, &w->log, &st->prog, &cached);
    w->stats.program_build_seconds = sph_seconds_now() - t0;
    w->stats.program_from_cache = cached;
    if (s != SPH_OK) {
        return s;
    }
    sph_log(&w->log, SPH_LOG_DEBUG, "OpenCL: program %s in %.3f s, options \"%s\"%s%s",
            cached ? "from the cache" : "built", w->stats.program_build_seconds, options,
            dir ? ", sources from " : "", dir ? dir : "");
    for (int i = 0; i < K_COUNT; ++i) {
        cl_int err = CL_SUCCESS;
        st->kwg[i] = 0;
        if (!kernel_built(w, i)) continue; /* its code is not in this program */
        st->k[i] = clCreateKernel(st->prog, timer_names[i], &err);
        if (!st->k[i] || err != CL_SUCCESS) {
            st->k[i] = NULL;
            s = sph_fail(&w->log, SPH_ERR_KERNEL_BUILD, "sph_world_create", "clCreateKernel(%s): %s",
                         timer_names[i], sph_cl_error_name(err));
            return s;
        }
        sph_cl_track(1);
        clGetKernelWorkGroupInfo(st->k[i], st->dev, CL_KERNEL_WORK_GROUP_SIZE, sizeof st->kwg[i], &st->kwg[i],
                                 NULL);
    }
    return SPH_OK;
}

/* Device memory that only an effect needs (the host's arrays for every
 * effect are made at create; the device keeps only those of the effects
 * on): the normals while surface tension is on, the samples' adhesion
 * factors while adhesion is on (uploaded when made; cl_host_changed keeps
 * them current). Released when the effect goes off. */
static sph_status cl_effect_buffers(sph_world *w, cl_state *st)
{
    const uint32_t fx = w->def.effects;
    st->failed = 0;
    if ((fx & SPH_EFFECT_SURFACE_TENSION) && !st->normals)
        st->normals = make_buffer(w, st, (size_t)w->cap * (size_t)w->dim * sizeof(float));
    else if (!(fx & SPH_EFFECT_SURFACE_TENSION))
        release_mem(&st->normals);
    if ((fx & SPH_EFFECT_ADHESION) && !st->bbeta) {
        st->bbeta = make_buffer(w, st, (size_t)(w->bcap ? w->bcap : 1) * sizeof(float));
        write_buf(w, st, st->bbeta, w->bbeta, (size_t)w->nb * sizeof(float));
        clFinish(st->q);
    } else if (!(fx & SPH_EFFECT_ADHESION)) {
        release_mem(&st->bbeta);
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
    cl_state *st = state_of(w);
    clFinish(st->q);
    harvest(st);
    sph_status s = cl_build_program(w, st);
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
    sph_status s = create_queue(w, st);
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
    s = cl_build_program(w, st);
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
    for (size_t i = 0; i < sizeof vecs / sizeof vecs[0]; ++i) *vecs[i] = make_buffer(w, st, fv);
    for (size_t i = 0; i < sizeof scal / sizeof scal[0]; ++i)
        *scal[i] = make_buffer(w, st, fs > us ? fs : us);
    st->bnbr = make_buffer(w, st, us);
    st->capped = make_buffer(w, st, us);
    st->pterm = make_buffer(w, st, fs);
    st->mr = make_buffer(w, st, fs);
    st->nlist = make_buffer(w, st, cap * st->nlist_k * sizeof(cl_uint));
    st->blist = make_buffer(w, st, cap * st->blist_k * sizeof(cl_uint));
    st->cell = make_buffer(w, st, 3 * (cap + SPH_CL_PAD) * sizeof(cl_int));
    st->cell2 = make_buffer(w, st, 3 * (cap + SPH_CL_PAD) * sizeof(cl_int));
    st->soa_stride = (cl_uint)(cap + SPH_CL_PAD);
    st->xsoa = make_buffer(w, st, d * (cap + SPH_CL_PAD) * sizeof(float));
    st->csoa = make_buffer(w, st, d * (cap + SPH_CL_PAD) * sizeof(cl_int));
    st->keep = make_buffer(w, st, (cap + 1) * sizeof(cl_uint));
    st->start = make_buffer(w, st, ((size_t)st->table + 1) * sizeof(cl_uint));
    st->rank = make_buffer(w, st, us);
    st->sums = make_buffer(w, st, SCAN_GROUPS * sizeof(cl_uint));
    st->partial = make_buffer(w, st, REDUCE_GROUPS * REDUCE_WORDS * sizeof(cl_uint));
    st->bx = make_buffer(w, st, (bcap + SPH_CL_PAD) * d * sizeof(float));
    st->bpsi = make_buffer(w, st, (bcap + SPH_CL_PAD) * sizeof(float));
    st->bcell = make_buffer(w, st, 3 * (bcap + SPH_CL_PAD) * sizeof(cl_int));
    st->bstart = make_buffer(w, st, ((size_t)st->btable + 1) * sizeof(cl_uint));
    st->bv = make_buffer(w, st, bcap * d * sizeof(float));
    st->bowner = make_buffer(w, st, bcap * sizeof(cl_int));
    st->bfriction = make_buffer(w, st, bodies * sizeof(float));
    st->bsamples = make_buffer(w, st, bscap * sizeof(cl_uint));
    st->bforce = make_buffer(w, st, bscap * d * sizeof(float));
    st->params = make_buffer(w, st, 26 * sizeof(float));
    st->clamped = make_buffer(w, st, sizeof(cl_uint));
    if (w->def.solver == SPH_SOLVER_DFSPH) {
        cl_mem *dfs[] = {&st->dfactor, &st->dsrc, &st->dk, &st->dksum, &st->dknext};
        for (size_t i = 0; i < sizeof dfs / sizeof dfs[0]; ++i) *dfs[i] = make_buffer(w, st, fs);
        st->dsum = make_buffer(w, st, sizeof(double));
        if (w->body_cap > 0 && w->bscap > 0) { /* a world that can hold bodies */
            st->dbforce = make_buffer(w, st, bscap * d * sizeof(float));
            /* one collision per particle: more than any substep measured
             * (the body parity scenes: at most 3 among 204 particles) */
            st->drec_cap = (uint32_t)cap;
            st->drec = make_buffer(w, st, (size_t)st->drec_cap * 6u * sizeof(cl_uint));
            st->dreccount = make_buffer(w, st, sizeof(cl_uint));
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
    fill_zero(w, st, st->xsoa, d * (cap + SPH_CL_PAD) * sizeof(float), -1);
    fill_zero(w, st, st->csoa, d * (cap + SPH_CL_PAD) * sizeof(cl_int), -1);
    upload_params(w, st);
    if (st->failed) { /* the fills and this upload, logged; cl_host_changed below clears the flag */
        cl_destroy(w);
        return SPH_ERR_BACKEND_UNAVAILABLE;
    }
    if (cl_effect_buffers(w, st) != SPH_OK) {
        cl_destroy(w);
        return SPH_ERR_OUT_OF_MEMORY;
    }
    cl_host_changed(w); /* empty world: uploads the empty boundary table */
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
    .probe = cl_probe,
    .create = cl_create,
    .destroy = cl_destroy,
    .host_changed = cl_host_changed,
    .params_changed = cl_params_changed,
    .sync_to_host = cl_sync_to_host,
    .passes = {[SPH_PASS_SORT] = cl_pass_sort,
               [SPH_PASS_DENSITY] = cl_pass_density,
               [SPH_PASS_PRESSURE] = cl_pass_pressure,
               [SPH_PASS_VISCOSITY] = cl_pass_viscosity,
               [SPH_PASS_NORMALS] = cl_pass_normals,
               [SPH_PASS_SURFACE_TENSION] = cl_pass_surface_tension,
               [SPH_PASS_ADHESION] = cl_pass_adhesion,
               [SPH_PASS_BODY_FORCES] = cl_pass_body_forces, /* the body samples pass is the host's */
               [SPH_PASS_INTEGRATE] = cl_pass_integrate,
               [SPH_PASS_DFSPH_FACTOR] = cl_pass_dfsph_factor,
               [SPH_PASS_DIVERGENCE_SOLVE] = cl_pass_divergence_solve,
               [SPH_PASS_DENSITY_SOLVE] = cl_pass_density_solve,
               [SPH_PASS_PBF_PREDICT] = sph_cl_pbf_predict,
               [SPH_PASS_PBF_SOLVE] = sph_cl_pbf_solve,
               [SPH_PASS_PBF_APPLY] = sph_cl_pbf_apply},
    .save_state = cl_save_state,
    .restore_state = cl_restore_state,
    .finish_step = cl_finish_step,
    .effects_changed = cl_effects_changed,
    .boundary_moved = cl_boundary_moved,
};

/* ---- interop and test hooks ---------------------------------------------- */

sph_status sph_world_opencl_buffers(const sph_world *w, sph_opencl_buffers *out)
{
    if (!w) return SPH_ERR_MISUSE;
    if (!out) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, "sph_world_opencl_buffers", "out is NULL");
    if (w->backend != SPH_BACKEND_OPENCL)
        return sph_fail(&w->log, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_opencl_buffers",
                        "the world runs on another backend");
    const cl_state *st = state_of(w);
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
    cl_kernel k = clCreateKernel(state_of(w)->prog, name, &err);
    if (!k || err != CL_SUCCESS) return 0;
    clReleaseKernel(k);
    return 1;
}

sph_status sph_opencl_debug_neighbors(sph_world *w, uint32_t *out_count, uint32_t *out_sum)
{
    if (w->backend != SPH_BACKEND_OPENCL) return SPH_ERR_BACKEND_UNAVAILABLE;
    cl_state *st = state_of(w);
    sph_substep_info info;
    memset(&info, 0, sizeof info);
    st->failed = 0;
    cl_pass_sort(w, &info);
    const uint32_t n = w->n;
    if (n == 0) return SPH_OK;
    set_args(w, st, K_DEBUG, "mummmummm", st->x, n, st->params, st->start, st->cell, st->table - 1, st->id,
             st->nbr, st->keep);
    run(w, st, K_DEBUG, SPH_PASS_SORT, n, 0);
    /* nbr and keep are scratch between steps; so are these host arrays */
    /* uint32 scratch of capacity size that the sync below does not touch
     * (save_rank_slot is used only inside a step) */
    uint32_t *cnt = w->save_rank_slot, *sum = (uint32_t *)w->scratch_id;
    read_buf(w, st, st->nbr, cnt, n * sizeof(cl_uint), CL_FALSE);
    read_buf(w, st, st->keep, sum, n * sizeof(cl_uint), CL_FALSE);
    clFinish(st->q);
    harvest(st);
    cl_sync_to_host(w, 0); /* ids and ranks */
    if (st->failed) return SPH_ERR_BACKEND_UNAVAILABLE;
    for (uint32_t r = 0; r < n; ++r) {
        out_count[r] = cnt[w->rank_slot[r]];
        out_sum[r] = sum[w->rank_slot[r]];
    }
    return SPH_OK;
}
