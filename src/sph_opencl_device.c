/* SPDX-License-Identifier: MIT */
/* The OpenCL backend's device choice: the probe (can this def run here, and
 * on which device), the pick under the def's platform, type and index, and
 * the command queue (the def's own, or one on the shared context). */
#include "sph_opencl_internal.h"

#include <stdio.h>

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

sph_status sph_cl_probe(const sph_world_def *def, const sph_logger *lg)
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

sph_status sph_cl_create_queue(sph_world *w, cl_state *st)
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
