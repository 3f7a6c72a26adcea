/* SPDX-License-Identifier: MIT */
/* The OpenCL backend's commands: buffers, kernel launches with their
 * arguments, fills, copies, reads and writes, the profiling events each
 * timed command leaves (harvested into per-kernel and per-pass seconds),
 * and the device-side prefix sum. A failed call is logged once and sets
 * st->failed; every later command of the step is then skipped. */
#include "sph_opencl_internal.h"

#include <stdarg.h>
#include <stdio.h>

static void fail_call(const sph_world *w, cl_state *st, const char *what, cl_int err)
{
    if (!st->failed)
        sph_log(&w->log, SPH_LOG_ERROR, "OpenCL: %s failed: %s; the step is rolled back", what,
                sph_cl_error_name(err));
    st->failed = 1;
}

cl_mem sph_cl_make_buffer(sph_world *w, cl_state *st, size_t bytes)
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

void sph_cl_release_mem(cl_mem *m)
{
    if (*m) {
        clReleaseMemObject(*m);
        sph_cl_track(-1);
        *m = NULL;
    }
}

void sph_cl_harvest(cl_state *st)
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
        sph_cl_harvest(st);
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

void sph_cl_run(const sph_world *w, cl_state *st, int kid, int pass, size_t global, size_t local)
{
    if (st->failed || global == 0) return;
    if (local) global = (global + local - 1) / local * local;
    cl_int err = clEnqueueNDRangeKernel(st->q, st->k[kid], 1, NULL, &global, local ? &local : NULL, 0, NULL,
                                        event_slot(st));
    if (err != CL_SUCCESS) {
        fail_call(w, st, sph_cl_kernel_names[kid], err);
        return;
    }
    event_taken(st, kid, pass);
}

/* Zeros a buffer; its device time counts in pass, or nowhere when pass < 0
 * (at create, outside any step). */
void sph_cl_fill_zero(const sph_world *w, cl_state *st, cl_mem m, size_t bytes, int pass)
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

void sph_cl_copy(const sph_world *w, cl_state *st, cl_mem src, cl_mem dst, size_t bytes, int pass)
{
    if (st->failed || bytes == 0) return;
    cl_int err = clEnqueueCopyBuffer(st->q, src, dst, 0, 0, bytes, 0, NULL, event_slot(st));
    if (err != CL_SUCCESS) {
        fail_call(w, st, "clEnqueueCopyBuffer", err);
        return;
    }
    event_taken(st, T_COPY, pass);
}

void sph_cl_write(const sph_world *w, cl_state *st, cl_mem m, const void *src, size_t bytes)
{
    if (st->failed || bytes == 0) return;
    cl_int err = clEnqueueWriteBuffer(st->q, m, CL_FALSE, 0, bytes, src, 0, NULL, NULL);
    if (err != CL_SUCCESS) fail_call(w, st, "clEnqueueWriteBuffer", err);
}

void sph_cl_read(const sph_world *w, cl_state *st, cl_mem m, void *dst, size_t bytes, cl_bool blocking)
{
    if (st->failed || bytes == 0) return;
    cl_int err = clEnqueueReadBuffer(st->q, m, blocking, 0, bytes, dst, 0, NULL, NULL);
    if (err != CL_SUCCESS) fail_call(w, st, "clEnqueueReadBuffer", err);
}

/* Kernel arguments, in order: sph_cl_set_args(w, st, kernel, "mmuf", ...) with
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
            snprintf(what, sizeof what, "clSetKernelArg(%s, %u)", sph_cl_kernel_names[kid], (unsigned)i);
            fail_call(w, st, what, err);
        }
    }
}

void sph_cl_set_args(const sph_world *w, cl_state *st, int kid, const char *types, ...)
{
    va_list ap;
    va_start(ap, types);
    set_args_v(w, st, kid, types, ap);
    va_end(ap);
}

void sph_cl_swap_mem(cl_mem *a, cl_mem *b)
{
    cl_mem t = *a;
    *a = *b;
    *b = t;
}

/* Exclusive prefix sum of len uints of buf, in place (cl/sph_scan.cl). */
void sph_cl_scan(const sph_world *w, cl_state *st, cl_mem buf, uint32_t len, int pass)
{
    const uint32_t chunk = (len + SCAN_GROUPS - 1) / SCAN_GROUPS;
    const uint32_t groups = (len + chunk - 1) / chunk;
    sph_cl_set_args(w, st, K_SCAN_CHUNKS, "muum", buf, len, chunk, st->sums);
    sph_cl_run(w, st, K_SCAN_CHUNKS, pass, groups, 0);
    sph_cl_set_args(w, st, K_SCAN_SUMS, "mu", st->sums, groups);
    sph_cl_run(w, st, K_SCAN_SUMS, pass, 1, 0);
    sph_cl_set_args(w, st, K_SCAN_APPLY, "muum", buf, len, chunk, st->sums);
    sph_cl_run(w, st, K_SCAN_APPLY, pass, groups, 0);
}

/* The work-group size for a neighbour kernel: st->local, or less where the
 * kernel allows less (the effect kernels are built after create chose it). */
size_t sph_cl_group_for(const cl_state *st, int kid)
{
    size_t g = st->local;
    while (g > 1 && st->kwg[kid] && g > st->kwg[kid]) g /= 2;
    return g;
}
