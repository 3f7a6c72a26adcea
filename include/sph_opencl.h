/* SPDX-License-Identifier: MIT */
/* libsph OpenCL interop (optional): include this after sph.h in code that
 * shares device buffers with the library, e.g. to draw particles straight
 * from the simulation's buffers through cl_gl sharing, without a copy through
 * the host. Only in libraries built with OpenCL (make OPENCL=1, the default;
 * CMake SPH_OPENCL=ON); link -lOpenCL too.
 *
 *   sph_world_def def = sph_world_def_default();
 *   def.backend = SPH_BACKEND_OPENCL;
 *   def.opencl_context = my_ctx;   // optional: share the engine's context
 *   def.opencl_queue = my_queue;   //           and queue (both or neither)
 *   ...
 *   sph_world_step(w, dt);
 *   sph_opencl_buffers b;
 *   if (sph_world_opencl_buffers(w, &b) == SPH_OK)
 *       ... enqueue work reading b.positions (b.count * b.dim floats) on b.queue ...
 */
#ifndef SPH_OPENCL_H
#define SPH_OPENCL_H

#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#ifdef __APPLE__
#include <OpenCL/opencl.h>
#else
#include <CL/cl.h>
#endif

#include "sph.h"

#ifdef __cplusplus
extern "C" {
#endif

/// A world's device state. The arrays are in the device's cell-sorted order,
/// not id order (ids[k] is the id of slot k); vectors are `dim` floats per
/// particle, packed as on the host. The handles change on every step and on
/// every add/remove (the library swaps double buffers), so get them again after
/// each; do not release them. Work on other queues must synchronise with
/// `queue` first (the library leaves it idle after each step).
typedef struct sph_opencl_buffers {
    cl_context context;     ///< the world's context
    cl_command_queue queue; ///< the queue its kernels run on
    cl_device_id device;    ///< the device
    cl_mem positions;       ///< count * dim floats
    cl_mem velocities;      ///< count * dim floats
    cl_mem densities;       ///< count floats (as of the last step)
    cl_mem pressures;       ///< count floats (as of the last step)
    cl_mem ids;             ///< count uint32 (sph_particle_id)
    uint32_t count;         ///< live particles
    int dim;                ///< 2 or 3 floats per vector
} sph_opencl_buffers;

/// Fills *out for a world running on SPH_BACKEND_OPENCL;
/// SPH_ERR_BACKEND_UNAVAILABLE (logged) for a world on another backend.
SPH_API sph_status sph_world_opencl_buffers(const sph_world *w, sph_opencl_buffers *out);

/// Releases the process-wide cache of OpenCL contexts and built programs that
/// no live world uses (worlds still alive keep theirs). The cache makes the
/// second world with the same options skip the build; it is not thread-safe:
/// create OpenCL worlds and call this from one thread at a time.
SPH_API void sph_opencl_release_cache(void);

#ifdef __cplusplus
}
#endif

#endif /* SPH_OPENCL_H */
