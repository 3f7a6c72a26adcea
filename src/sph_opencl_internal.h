/* SPDX-License-Identifier: MIT */
/* Internal to the OpenCL backend (sph_opencl.c, sph_opencl_program.c) and its
 * tests. Not API. */
#ifndef SPH_OPENCL_INTERNAL_H
#define SPH_OPENCL_INTERNAL_H

#include "sph_internal.h"
#include "sph_opencl.h"

/* The sources cl/embed.sh generates (build/gen/sph_cl_embed.c). */
extern const char *const sph_cl_embedded_lines[];
extern const size_t sph_cl_embedded_count;
extern const char *const sph_cl_embedded_files[];
extern const size_t sph_cl_embedded_file_count;
extern const size_t sph_cl_embedded_first_line[];

/* Every OpenCL object the library creates or retains is counted here, and
 * every release uncounted, so a test can prove nothing leaks. */
void sph_cl_track(long delta);
long sph_cl_live_objects(void);
const char *sph_cl_error_name(cl_int err);

/* The process-wide context for a device (created on first use), retained for
 * the caller. */
sph_status sph_cl_context_for(cl_device_id dev, const sph_logger *lg, cl_context *out);
/* The program for these build options, from the in-process cache or built now
 * (build log to the logger; SPH_ERR_KERNEL_BUILD on failure); retained for the
 * caller. src_dir NULL: the embedded sources. */
sph_status sph_cl_program_get(cl_context ctx, cl_device_id dev, const char *options, const char *src_dir,
                              const sph_allocator *a, const sph_logger *lg, cl_program *out, int *out_cached);

/* For tests: runs the sort and the neighbour search on the device and writes,
 * in id order, each particle's neighbour count (itself included) and a
 * checksum of its neighbours' ids (sum of the mix below). */
sph_status sph_opencl_debug_neighbors(sph_world *w, uint32_t *out_count, uint32_t *out_sum);
/* For tests: 1 if the world's current program defines a kernel of this name
 * (so a disabled effect's code can be shown absent), 0 if not, -1 when the
 * world is not on OpenCL. */
int sph_opencl_program_has_kernel(const sph_world *w, const char *name);
static inline uint32_t sph_cl_mix(uint32_t v) /* as cl/sph_debug.cl */
{
    v ^= v >> 16;
    v *= 0x7feb352du;
    v ^= v >> 15;
    v *= 0x846ca68bu;
    v ^= v >> 16;
    return v;
}

#endif
