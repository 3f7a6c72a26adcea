/* SPDX-License-Identifier: MIT */
/* The world's OpenCL program and its kernels: the -D build options taken
 * from the def (dimension, kernel, EOS, effects, solver, periodic axes) and
 * the device, the kernels each option set builds, and their names (which are
 * the profiling timers' names too). The program cache itself is
 * src/sph_opencl_program.c. */
#include "sph_opencl_internal.h"

#include <stdio.h>
#include <stdlib.h>

/* clang-format off */
const char *const sph_cl_kernel_names[T_COUNT] = {
    "hash_count", "scan_chunks", "scan_sums", "scan_apply", "scatter",
    "bucket_sort", "reorder", "density", "pressure", "normals",
    "surface_tension", "adhesion", "body_drag", "body_reaction", "dfsph_factor",
    "dfsph_sources", "dfsph_pressure_dv", "dfsph_warm", "dfsph_advect", "dfsph_sum",
    "dfsph_body_reaction", "dfsph_integrate", "dfsph_reorder_p", "pbf_predict", "pbf_reorder_p",
    "pbf_begin", "pbf_lambda", "pbf_correct", "pbf_finish", "pbf_viscosity",
    "pbf_apply", "pbf_error", "reduce_pre", "integrate", "reduce_post",
    "compact", "debug_neighbors", "fill", "copy",
};
/* clang-format on */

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
sph_status sph_cl_build_program(sph_world *w, cl_state *st)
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
        st->k[i] = clCreateKernel(st->prog, sph_cl_kernel_names[i], &err);
        if (!st->k[i] || err != CL_SUCCESS) {
            st->k[i] = NULL;
            s = sph_fail(&w->log, SPH_ERR_KERNEL_BUILD, "sph_world_create", "clCreateKernel(%s): %s",
                         sph_cl_kernel_names[i], sph_cl_error_name(err));
            return s;
        }
        sph_cl_track(1);
        clGetKernelWorkGroupInfo(st->k[i], st->dev, CL_KERNEL_WORK_GROUP_SIZE, sizeof st->kwg[i], &st->kwg[i],
                                 NULL);
    }
    return SPH_OK;
}
