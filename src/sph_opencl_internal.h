/* SPDX-License-Identifier: MIT */
/* Internal to the OpenCL backend (src/sph_opencl*.c) and its tests. Not API.
 * sph_opencl.c: create, destroy, the backend table; _device.c: device and
 * queue; _program.c: program cache; _kernels.c: the world's program;
 * _commands.c: buffers and launches; _passes.c: sort, density, forces;
 * _integrate.c: reductions, integration, compaction; _dfsph.c and _pbf.c:
 * the solvers' passes; _sync.c: the host mirror and rollback. */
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

/* Kernels, and the timed commands of a step (kernels plus fills/copies). */
enum {
    K_HASH,
    K_SCAN_CHUNKS,
    K_SCAN_SUMS,
    K_SCAN_APPLY,
    K_SCATTER,
    K_BUCKET_SORT,
    K_REORDER,
    K_DENSITY,
    K_PRESSURE, /* with SPH_EFFECT_VISCOSITY, the viscosity sum too */
    K_NORMALS,  /* the effect kernels: only in the program while their effect is on */
    K_SURFACE_TENSION,
    K_ADHESION,
    K_BODY_DRAG, /* with SPH_EFFECT_VISCOSITY */
    K_BODY_REACTION,
    K_DFSPH_FACTOR, /* the DFSPH kernels (cl/sph_dfsph.cl): only in a DFSPH world's program */
    K_DFSPH_SOURCES,
    K_DFSPH_DV,
    K_DFSPH_WARM,
    K_DFSPH_ADVECT,
    K_DFSPH_SUM,
    K_DFSPH_BODY_REACTION, /* with bodies: the solves' reaction, and the advection's collisions */
    K_DFSPH_INTEGRATE,
    K_DFSPH_REORDER_P,
    K_PBF_PREDICT, /* the PBF kernels (cl/sph_pbf.cl): only in a PBF world's program */
    K_PBF_REORDER_P,
    K_PBF_BEGIN,
    K_PBF_LAMBDA,
    K_PBF_CORRECT,
    K_PBF_FINISH,
    K_PBF_VISCOSITY,
    K_PBF_APPLY,
    K_PBF_ERROR,
    K_REDUCE_PRE,
    K_INTEGRATE,
    K_REDUCE_POST,
    K_COMPACT,
    K_DEBUG,
    K_COUNT,
    T_FILL = K_COUNT,
    T_COPY,
    T_COUNT
};

#define SCAN_GROUPS 1024u /* work-items of the scan; chunk = len / this */
#define REDUCE_GROUPS 64u /* work-groups of the reductions */
#define REDUCE_WORDS 5u   /* words each group writes (cl/sph_reduce.cl, SPH_REDUCE_WORDS) */
#define PENDING_MAX 64

typedef struct pending_event {
    cl_event ev;
    int timer, pass;
} pending_event;

typedef struct cl_state {
    cl_device_id dev;
    cl_context ctx;
    cl_command_queue q;
    cl_program prog;
    cl_kernel k[K_COUNT];
    int profiling, failed;
    cl_mem params;
    cl_mem x, v, a, rho, p, id;   /* live, sorted by cell */
    cl_mem x2, v2, rho2, p2, id2; /* second buffers, swapped in by sort and compaction */
    cl_mem xsoa, csoa;            /* the sort's copies of x and cell, axis by axis (planes of soa_stride) */
    cl_uint soa_stride;
    cl_mem cell, cell2, bucket, rank, perm, nbr, keep, start, sums, partial;
    cl_mem capped; /* per particle: 0, or the neighbour cap bit (1; 2: and left i out of its own cell) */
    cl_mem bnbr, nlist, blist; /* neighbour lists from density for pressure */
    cl_mem pterm, mr;          /* p / rho^2 and m / rho from density, for pressure */
    cl_mem clamped;            /* integrate: how many speeds the guard clamped */
    uint32_t nlist_k, blist_k;
    cl_mem bx, bpsi, bcell, bstart;
    cl_mem normals; /* cap * dim, only while SPH_EFFECT_SURFACE_TENSION is on */
    cl_mem bbeta;   /* bcap adhesion factors (sorted as bx), only while SPH_EFFECT_ADHESION is on */
    /* bodies: per sample (sorted as bx) velocity and owner slot (-1 static),
     * the bodies' friction by slot, the sorted indices of the body samples
     * and one force vector per listed sample */
    cl_mem bv, bowner, bfriction, bsamples, bforce;
    uint32_t *sample_host;        /* bscap: the list uploaded to bsamples */
    float *friction_host;         /* body_cap */
    float *force_host;            /* bscap * dim */
    uint32_t nlisted;             /* body samples in the list */
    cl_mem sx, sv, srho, sp, sid; /* rollback copy */
    uint32_t table, btable;       /* hash buckets (power of two) */
    size_t local;                 /* reduction work-group size */
    size_t kwg[K_COUNT];          /* CL_KERNEL_WORK_GROUP_SIZE of each kernel (0: unknown) */
    uint32_t *partial_host;       /* REDUCE_GROUPS * REDUCE_WORDS */
    unsigned host_valid;          /* SPH_FIELD_* the host arrays hold */
    int ids_stale;                /* device ids reordered or removed since the last sync */
    uint32_t rank_n;              /* entries in the host rank arrays */
    unsigned save_host_valid;
    int save_ids_stale;
    uint32_t save_rank_n, save_n;
    float post_vmax2;
    double post_v2sum;
    pending_event pending[PENDING_MAX];
    int npending;
    double timer_s[T_COUNT], pass_s[SPH_PASS_COUNT];
    /* SPH_SOLVER_DFSPH scratch (cap floats each, only in a DFSPH world), as
     * w->dfsph_*: factor, source, k, the density solve's sum and its next
     * value; and the mean-error sum (one double, or float without fp64) */
    cl_mem dfactor, dsrc, dk, dksum, dknext, dsum;
    /* with bodies: each listed sample's reaction summed over the solves
     * (bscap * dim floats), and the advection's collision records (drec_cap
     * of 6 words: particle, its collision number, sample, force) and their
     * count; drec_host is the host's copy, sorted before booking */
    cl_mem dbforce, drec, dreccount;
    uint32_t drec_cap;
    uint32_t *drec_host;
    /* the device has doubles: dfsph_sum accumulates in double (-DSPH_DFSPH_FP64) */
    int fp64;
    /* SPH_SOLVER_PBF (src/sph_opencl_pbf.c), only in a PBF world: the
     * positions the sort saw (cap * dim), the multipliers and their last
     * change (cap each), the near-wall flag of src/sph_pbf.c (cap uints,
     * by slot as w->near_wall), the substep's counters (PBF_COUNTERS) and
     * the error sum's two floats; the viscosity's pairs at the solved
     * positions (cap * nlist_k) */
    cl_mem px0, plambda, pdl, plprev, pnear, pcount, perr, pvlist;
    uint32_t pcount_host[8]; /* their host copies, read once per substep */
    float perr_host[2];
} cl_state;

static inline cl_state *sph_cl_state(const sph_world *w) { return (cl_state *)w->backend_state; }

/* Items of slack past the end of the arrays the density kernel reads 8 at a time. */
#define SPH_CL_PAD 8u

/* The kernels' names (clCreateKernel's, and the device timers'), then the
 * fill and copy timers (src/sph_opencl_kernels.c). */
extern const char *const sph_cl_kernel_names[T_COUNT];

/* Device choice (src/sph_opencl_device.c): the backend's probe, and the
 * queue of a new world (the def's, or one on the device's shared context). */
sph_status sph_cl_probe(const sph_world_def *def, const sph_logger *lg);
sph_status sph_cl_create_queue(sph_world *w, cl_state *st);

/* The world's program for its current options, and its kernels; releases
 * any earlier ones first (src/sph_opencl_kernels.c). */
sph_status sph_cl_build_program(sph_world *w, cl_state *st);

/* Commands (src/sph_opencl_commands.c). Each does nothing once st->failed
 * is set, and a failure logs once and sets it. pass is where the command's
 * device time counts (fill_zero: nowhere when pass < 0). set_args' types:
 * m = cl_mem, u = uint32, f = float, l = local bytes (size_t). */
void sph_cl_set_args(const sph_world *w, cl_state *st, int kid, const char *types, ...);
void sph_cl_run(const sph_world *w, cl_state *st, int kid, int pass, size_t global, size_t local);
void sph_cl_fill_zero(const sph_world *w, cl_state *st, cl_mem m, size_t bytes, int pass);
void sph_cl_copy(const sph_world *w, cl_state *st, cl_mem src, cl_mem dst, size_t bytes, int pass);
void sph_cl_read(const sph_world *w, cl_state *st, cl_mem m, void *dst, size_t bytes, cl_bool blocking);
void sph_cl_write(const sph_world *w, cl_state *st, cl_mem m, const void *src, size_t bytes);
cl_mem sph_cl_make_buffer(sph_world *w, cl_state *st, size_t bytes);
void sph_cl_release_mem(cl_mem *m);
void sph_cl_swap_mem(cl_mem *a, cl_mem *b);
/* Exclusive prefix sum of len uints of buf, in place (cl/sph_scan.cl). */
void sph_cl_scan(const sph_world *w, cl_state *st, cl_mem buf, uint32_t len, int pass);
size_t sph_cl_group_for(const cl_state *st, int kid);
/* Adds the finished timed commands' device times to the timers. */
void sph_cl_harvest(cl_state *st);

/* The passes of the shared pipeline and WCSPH (src/sph_opencl_passes.c). */
void sph_cl_pass_sort(sph_world *w, sph_substep_info *info);
void sph_cl_pass_density(sph_world *w, sph_substep_info *info);
void sph_cl_pass_pressure(sph_world *w, sph_substep_info *info);
void sph_cl_pass_normals(sph_world *w, sph_substep_info *info);
void sph_cl_pass_surface_tension(sph_world *w, sph_substep_info *info);
void sph_cl_pass_adhesion(sph_world *w, sph_substep_info *info);
void sph_cl_pass_viscosity(sph_world *w, sph_substep_info *info);
void sph_cl_pass_body_forces(sph_world *w, sph_substep_info *info);

/* The integration and its reductions (src/sph_opencl_integrate.c). */
/* The reductions before a substep's dt (reduce_pre): max compression,
 * neighbour count and cap hits into info, the largest |v|^2 and |a|^2 out;
 * 0 after a failure (info->nonfinite set). */
int sph_cl_reduce_limits(sph_world *w, cl_state *st, sph_substep_info *info, int pass, float *out_v2,
                         float *out_a2);
/* The step of x and v by dt (the caller zeroed st->clamped), then
 * sph_cl_finish_advance. */
void sph_cl_advance(sph_world *w, cl_state *st, sph_substep_info *info, float dt, int pass);
/* After a kernel wrote x, v and keep: the reductions (max speed, kinetic
 * energy, kept count, NaN flag) and the removal of the particles that left
 * the domain. */
void sph_cl_finish_advance(sph_world *w, cl_state *st, sph_substep_info *info, int pass);
void sph_cl_pass_integrate(sph_world *w, sph_substep_info *info);

/* The DFSPH passes (src/sph_opencl_dfsph.c), and its advection with live
 * bodies (the step plus the booking of its collisions with body samples). */
void sph_cl_pass_dfsph_factor(sph_world *w, sph_substep_info *info);
void sph_cl_pass_divergence_solve(sph_world *w, sph_substep_info *info);
void sph_cl_pass_density_solve(sph_world *w, sph_substep_info *info);
void sph_cl_dfsph_integrate_bodies(sph_world *w, cl_state *st, float dt);

/* The host mirror (src/sph_opencl_sync.c): the backend's sync_to_host,
 * boundary_moved, host_changed, save_state, restore_state, finish_step and
 * params_changed, and the params buffer's upload. */
void sph_cl_sync_to_host(const sph_world *cw, unsigned fields);
void sph_cl_boundary_moved(sph_world *w);
void sph_cl_host_changed(sph_world *w);
void sph_cl_save_state(sph_world *w);
void sph_cl_restore_state(sph_world *w);
void sph_cl_finish_step(sph_world *w);
void sph_cl_upload_params(sph_world *w, cl_state *st);
sph_status sph_cl_params_changed(sph_world *w);

/* The PBF passes (src/sph_opencl_pbf.c), its viscosity pass, and its
 * buffers made at create (SPH_OK, or SPH_ERR_OUT_OF_MEMORY logged). */
void sph_cl_pbf_predict(sph_world *w, sph_substep_info *info);
void sph_cl_pbf_solve(sph_world *w, sph_substep_info *info);
void sph_cl_pbf_viscosity(sph_world *w, sph_substep_info *info);
void sph_cl_pbf_apply(sph_world *w, sph_substep_info *info);
sph_status sph_cl_pbf_buffers(sph_world *w, cl_state *st);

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
