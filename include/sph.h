/* SPDX-License-Identifier: MIT */
/* libsph: Smoothed Particle Hydrodynamics for games, in plain C99.
 *
 * Usage guide
 * -----------
 *   sph_world_def def = sph_world_def_default();   // always start from this
 *   def.dim = 2;
 *   def.particle_capacity = 20000;
 *   sph_world *w = NULL;
 *   if (sph_world_create(&def, &w) != SPH_OK) { ... }
 *   float tank_min[3] = {0, 0, 0}, tank_max[3] = {2, 1, 0};
 *   sph_world_add_boundary_box(w, tank_min, tank_max, 0.04f, SPH_BOX_CLOSED, NULL);
 *   float lo[3] = {0, 0, 0}, hi[3] = {0.5f, 0.8f, 0};
 *   sph_world_add_box(w, lo, hi, NULL, NULL);
 *   for (;;) {
 *       sph_world_step(w, 1.0f / 60.0f);        // substeps chosen inside
 *       sph_query q = {0};
 *       q.positions = my_buffer; q.capacity = my_capacity;
 *       sph_world_query(w, &q, &count);          // id order, no allocation
 *   }
 *   sph_world_destroy(w);
 *
 * Conventions
 * -----------
 * - SI units: metres, kilograms, seconds. In 2D, "density" is per unit depth
 *   (kg/m^3 over a slab of 1 m), so 2D and 3D worlds share the same numbers.
 * - Vectors are `dim` floats per particle, packed: x0 y0 x1 y1 ... in 2D,
 *   x0 y0 z0 x1 ... in 3D. Fixed 3-float arrays (gravity, box corners) ignore
 *   the z component in 2D.
 * - Every call that can fail returns an sph_status. On failure the world is
 *   unchanged and a message goes to the def's logger.
 * - Nothing in this header is thread-safe on one world; separate worlds are
 *   independent. The library's only global state is the OpenCL backend's
 *   cache of built programs (include/sph_opencl.h): create OpenCL worlds from
 *   one thread at a time.
 * - Everything not declared in this header is internal.
 */
#ifndef SPH_H
#define SPH_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SPH_VERSION_MAJOR 0
#define SPH_VERSION_MINOR 1
#define SPH_VERSION_PATCH 0
/// Header version as one number: major * 10000 + minor * 100 + patch.
#define SPH_VERSION (SPH_VERSION_MAJOR * 10000 + SPH_VERSION_MINOR * 100 + SPH_VERSION_PATCH)

/// Marks the functions the library exports. Building the library (its own
/// sources define SPH_BUILD_SHARED): __declspec(dllexport) on Windows
/// (_WIN32), visibility("default") with GCC and Clang elsewhere (the build
/// passes -fvisibility=hidden, so nothing else is exported). A program that
/// links the Windows DLL defines SPH_DLL to get __declspec(dllimport) (CMake's
/// shared target does it for its users); static use, and any use on other
/// platforms, needs no define.
#if defined(_WIN32) && defined(SPH_BUILD_SHARED)
#define SPH_API __declspec(dllexport)
#elif defined(_WIN32) && defined(SPH_DLL)
#define SPH_API __declspec(dllimport)
#elif defined(__GNUC__) && defined(SPH_BUILD_SHARED)
#define SPH_API __attribute__((visibility("default")))
#else
#define SPH_API
#endif

/// The library's version as SPH_VERSION computes it; compare with SPH_VERSION
/// to check that header and library agree.
SPH_API int sph_version(void);

/* ---- status codes ------------------------------------------------------ */

/// One list generates the enum, sph_status_name() and sph_status_string().
#define SPH_STATUS_LIST(X)                                                                                   \
    X(SPH_OK, "success")                                                                                     \
    X(SPH_ERR_MISUSE, "NULL world or call out of sequence (a programming error)")                            \
    X(SPH_ERR_NULL_ARGUMENT, "a required pointer argument is NULL")                                          \
    X(SPH_ERR_INVALID_DEF, "the def did not come from sph_world_def_default()")                              \
    X(SPH_ERR_INVALID_DIM, "dim must be 2 or 3")                                                             \
    X(SPH_ERR_INVALID_PARAMETER, "a parameter is out of its documented range")                               \
    X(SPH_ERR_NONFINITE_INPUT, "an input value is NaN or infinite")                                          \
    X(SPH_ERR_INVALID_DT, "dt must be finite and at least SPH_MIN_STEP_DT")                                  \
    X(SPH_ERR_CAPACITY_EXCEEDED, "the request does not fit the capacity set in the def")                     \
    X(SPH_ERR_OUT_OF_MEMORY, "the allocator returned NULL")                                                  \
    X(SPH_ERR_BACKEND_UNAVAILABLE, "the requested backend is not available")                                 \
    X(SPH_ERR_NOT_FOUND, "no live particle has this id")                                                     \
    X(SPH_ERR_BUFFER_TOO_SMALL, "the caller's buffer is too small")                                          \
    X(SPH_ERR_ID_EXHAUSTED, "the 32-bit particle id space is used up")                                       \
    X(SPH_ERR_OUTSIDE_DOMAIN, "a position lies outside the world's domain")                                  \
    X(SPH_ERR_NUMERICAL, "the step produced NaN/Inf; the world was rolled back")                             \
    X(SPH_ERR_SNAPSHOT_CORRUPT, "the snapshot is truncated, corrupted or not a snapshot")                    \
    X(SPH_ERR_SNAPSHOT_MISMATCH, "the snapshot was saved by an incompatible world")                          \
    X(SPH_ERR_KERNEL_BUILD, "the OpenCL program failed to build; its log went to the logger")

typedef enum sph_status {
#define SPH_STATUS_ENUM_(name, text) name,
    SPH_STATUS_LIST(SPH_STATUS_ENUM_)
#undef SPH_STATUS_ENUM_
        SPH_STATUS_COUNT
} sph_status;

/// A sentence describing the status (never NULL; "unknown status" if out of range).
SPH_API const char *sph_status_string(sph_status status);
/// The enum name as a string, e.g. "SPH_ERR_INVALID_DT".
SPH_API const char *sph_status_name(sph_status status);

/* ---- choices ----------------------------------------------------------- */

typedef enum sph_backend {
    SPH_BACKEND_SCALAR = 0, ///< readable reference path; every other path is tested against it
    SPH_BACKEND_SIMD, ///< wide-float CPU path (SSE2/AVX2/AVX-512/NEON, chosen at build time), multi-core
    /// The whole step on an OpenCL 1.2 device (GPU, or PoCL on the CPU); see
    /// the opencl_* def fields and include/sph_opencl.h. Built when the library
    /// is (make OPENCL=1, the default; CMake SPH_OPENCL=ON). No platform:
    /// SPH_ERR_BACKEND_UNAVAILABLE with the reason logged.
    SPH_BACKEND_OPENCL,
    /// Best available, logged with the reason: an OpenCL GPU, then SIMD, then
    /// SCALAR. An OpenCL CPU device (PoCL) only when opencl_device_type says
    /// SPH_DEVICE_CPU or SPH_DEVICE_ANY: on a CPU the SIMD path is faster.
    SPH_BACKEND_AUTO
} sph_backend;

/// Which OpenCL device SPH_BACKEND_OPENCL takes (with opencl_platform and
/// opencl_device, see sph_world_def).
typedef enum sph_device_type {
    SPH_DEVICE_PREFER_GPU = 0, ///< the first GPU of any platform, else the first device
    SPH_DEVICE_GPU,            ///< GPUs only
    SPH_DEVICE_CPU,            ///< CPU devices only (e.g. PoCL)
    SPH_DEVICE_ANY             ///< any device, in platform order
} sph_device_type;

typedef enum sph_kernel {
    /// Mueller et al. 2003: poly6 for density, spiky gradient for pressure,
    /// the viscosity kernel's Laplacian for viscosity.
    SPH_KERNEL_MUELLER = 0,
    /// Monaghan 1992 cubic B-spline (compact support h) for everything.
    SPH_KERNEL_CUBIC,
    /// Wendland 1995 C2 for everything (no pairing instability, Dehnen & Aly 2012).
    SPH_KERNEL_WENDLAND_C2
} sph_kernel;

typedef enum sph_eos {
    SPH_EOS_LINEAR = 0, ///< p = k (rho - rho0)  (seed, Mueller 2003); k = def.stiffness
    SPH_EOS_TAIT        ///< p = B ((rho/rho0)^7 - 1), B = rho0 c0^2 / 7 (Becker & Teschner 2007)
} sph_eos;

/// Quality presets: points on the Pareto front of error against time that
/// docs/accuracy.md measured (docs/accuracy_study.md, "Quality presets"). A preset sets the
/// def's numerical knobs (kernel, h as smoothing_ratio, eos, stiffness and
/// sound_speed, cfl_factor, solver and its tolerances, the SPH_EFFECT_XSPH
/// bit) at sph_world_create; the scene's fields (spacing, densities,
/// effects otherwise, capacities...) stay the caller's.
typedef enum sph_quality {
    SPH_QUALITY_CUSTOM = 0, ///< the def's own knobs (default)
    SPH_QUALITY_FAST,       ///< about half the cost; the fluid compresses a few % (k / 4)
    SPH_QUALITY_BALANCED,   ///< WCSPH at the seed's knobs (the default def's numerics, solver WCSPH)
    SPH_QUALITY_ACCURATE,   ///< the lowest error the study found, at a few times the cost
    /// The frame solver (SPH_SOLVER_PBF at its defaults, the default def's
    /// solver): 5-9x less wall time a 1/60 s frame than BALANCED on the dam
    /// breaks of docs/bench_frames.md, at a mean compression of about 1 %
    SPH_QUALITY_REALTIME
} sph_quality;

/// How pressure is computed (docs/solvers.md).
typedef enum sph_solver {
    /// Weakly compressible SPH: pressure from the EOS (def.eos), one pass per
    /// substep; substeps are limited by the speed of sound.
    SPH_SOLVER_WCSPH = 0,
    /// Divergence-free SPH (Bender & Koschier 2015): an iterative
    /// divergence-free solve and a constant-density solve per substep, to
    /// def.solver_density_tolerance; substeps are limited by the flow speed
    /// only (no speed of sound), so they are much longer, and shortened
    /// where the solves need many iterations (deep water;
    /// stats.solver_dt_scale). def.eos, stiffness
    /// and sound_speed are then unused. Every backend: scalar, SIMD (its own
    /// passes over the neighbour lists, on its threads) and OpenCL (the
    /// whole solve on the device, cl/sph_dfsph.cl). Rigid bodies couple
    /// two ways as under WCSPH on every backend (the solves' pressure on
    /// body samples is returned to the bodies).
    SPH_SOLVER_DFSPH,
    /// Position Based Fluids (Macklin & Mueller 2013): the density constraint
    /// rho_i = rho0 projected on predicted positions by def.pbf_iterations
    /// Jacobi passes per substep, velocities from the position change. No
    /// speed of sound in the time step: a 1/60 s frame takes a few substeps
    /// (def.substeps, or adaptive from the flow speed), so it runs at game
    /// frame rates; the constraint is met only as far as the iterations get
    /// (stats.density_solve_error). def.frame_budget_ms fits substeps and
    /// iterations into a wall-time budget. Scalar, SIMD and OpenCL (bitwise
    /// the scalar path's on PoCL); OpenCL does not couple rigid bodies to it
    /// yet: sph_world_add_body refuses them there (plain walls work).
    SPH_SOLVER_PBF
} sph_solver;

/// Effects a scene asks for; pressure and gravity are always on.
/// A disabled effect has no pass in the step and costs no time. Its
/// per-particle arrays are made at create all the same, so that switching it
/// on later cannot fail for memory (sph_world_create states the cost).
typedef enum sph_effect {
    SPH_EFFECT_NONE = 0,
    SPH_EFFECT_VISCOSITY = 1u << 0, ///< viscosity by the kernel Laplacian (Mueller 2003)
    /// cohesion + curvature (Akinci, Akinci & Teschner 2013); adds the normals pass
    SPH_EFFECT_SURFACE_TENSION = 1u << 1,
    /// fluid-solid adhesion to boundary samples (Akinci, Akinci & Teschner 2013)
    SPH_EFFECT_ADHESION = 1u << 2,
    /// XSPH velocity smoothing of the position update (Monaghan 1989):
    /// particles move with their velocity blended toward their neighbours'
    /// (def.xsph_factor); orders the flow, does not change momentum. Scalar
    /// and SIMD (through the scalar pass); OpenCL refuses it.
    SPH_EFFECT_XSPH = 1u << 3,
    /// the three force effects (every backend has them); XSPH is not in it
    SPH_EFFECT_ALL = SPH_EFFECT_VISCOSITY | SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION
} sph_effect;

/// Flags for sph_world_add_boundary_box.
typedef enum sph_box_flags {
    SPH_BOX_CLOSED = 0,        ///< walls on every side
    SPH_BOX_OPEN_TOP = 1u << 0 ///< no wall at max y (2D) / max y (3D, y is up by convention)
} sph_box_flags;

typedef enum sph_log_level { SPH_LOG_DEBUG = 0, SPH_LOG_INFO, SPH_LOG_WARN, SPH_LOG_ERROR } sph_log_level;

/* ---- hooks (per world, never global) --------------------------------- */

/// Allocator: both functions or neither (then malloc/free are used).
/// `alloc` returns memory aligned to `align` (a power of two, at most 64) or NULL.
typedef struct sph_allocator {
    void *(*alloc)(size_t size, size_t align, void *user); ///< returns aligned memory or NULL
    void (*free)(void *ptr, void *user);                   ///< frees what alloc returned
    void *user;                                            ///< passed to both
} sph_allocator;

/// Logger: called with a complete, NUL-terminated message (no newline).
/// fn = NULL: warnings and errors are written to stderr.
/// To silence the library, pass a function that does nothing.
typedef struct sph_logger {
    void (*fn)(sph_log_level level, const char *message, void *user); ///< NULL: stderr
    void *user;                                                       ///< passed to fn
    sph_log_level min_level; ///< messages below this level are not formatted. Default WARN.
} sph_logger;

/// Task callback (Box2D v3's parallel-for form): process items [start, end).
/// worker_index < the def's worker_count and is unique among the calls running
/// at the same time. The library splits its work into items of fixed size, so
/// results never depend on how a job system groups them.
typedef void sph_task_fn(uint32_t start, uint32_t end, uint32_t worker_index, void *task_context);
/// Runs task over [0, item_count) in ranges of at least min_range items, on
/// any threads, and returns a handle for finish_task; or runs it all before
/// returning and returns NULL (finish_task is then not called).
typedef void *sph_enqueue_task_fn(sph_task_fn *task, uint32_t item_count, uint32_t min_range,
                                  void *task_context, void *user_context);
/// Waits until every range of the task behind handle has run.
typedef void sph_finish_task_fn(void *handle, void *user_context);

/* ---- input limits ----------------------------------------------------- */

/// Largest speed in m/s the library takes: for particles
/// (sph_world_add_particles, sph_world_add_box) and bodies' linear velocity
/// (sph_body_def, sph_body_set_velocity), and as the most def.sound_speed,
/// sqrt(def.stiffness) and def.max_speed may be, so that no world's speed
/// guard is above it. Above every material's speed of sound (water 1480,
/// steel about 6000 m/s); a finite but absurd speed (1e30, whose square
/// overflows float) would otherwise make every step fail.
#define SPH_MAX_SPEED 1.0e4f
/// Largest angular speed in rad/s a body takes (sph_body_def,
/// sph_body_set_velocity): about 1600 turns per second.
#define SPH_MAX_ANGULAR_SPEED 1.0e4f
/// Largest |coordinate| in m of def.domain_min and def.domain_max, so every
/// particle's position (always inside the domain) is within it too.
#define SPH_MAX_COORDINATE 1.0e6f
/// Shortest dt in s that sph_world_step takes (one nanosecond; a game frame
/// is 1/60 s). The solvers divide by dt squared: a dt of 1e-30 s overflows
/// float there and failed the step, 1.6e-38 s ended it with a NaN energy
/// (1e-20 s still stepped).
#define SPH_MIN_STEP_DT 1.0e-9f

/* ---- world definition ----------------------------------------------- */

/// Create a world from this. Get one from sph_world_def_default() and change
/// fields; sph_world_create rejects a def that did not come from it, and a
/// field outside its range (stated with each field below; finite but absurd
/// values such as 1e30 included) with SPH_ERR_INVALID_PARAMETER, the field
/// named in the logged message.
typedef struct sph_world_def {
    /// Spatial dimension, 2 or 3. Default 2.
    int dim;
    /// Distance between neighbouring particles at rest, in m; > 0 and <= 1e3. Default 0.02.
    /// Particle mass is derived: m = rho0 / (kernel sum over the rest lattice),
    /// so a resting lattice has density rho0 exactly (see sph_world_particle_mass).
    float particle_spacing;
    /// Support radius h of the kernel (W = 0 for r >= h), in m. 0 = default:
    /// smoothing_ratio * particle_spacing, resolved at create. Must be in
    /// [1.5, 5] * spacing. When set (non-zero) it wins over smoothing_ratio.
    float smoothing_radius;
    /// h in spacings, used when smoothing_radius is 0, so that h follows the
    /// spacing the def has at create (sph_world_def_quality() sets it; change
    /// particle_spacing afterwards and h scales with it). 0 = default 2.1,
    /// which gives 12 neighbours per interior particle in 2D and 32 in 3D on
    /// the rest lattice; else in [1.5, 5].
    float smoothing_ratio;
    /// Rest density rho0 in kg/m^3; > 0 and <= 1e6. Default 1000 (water).
    float rest_density;
    /// k in p = k (rho - rho0), in m^2/s^2 (it is the squared speed of sound
    /// c0^2); > 0 and <= 1e8 (c0 <= SPH_MAX_SPEED). Default 1000 (c0 = 31.6
    /// m/s, ~1 % compression under 1 m of water at g = 9.81). Used by SPH_EOS_LINEAR.
    float stiffness;
    /// Speed of sound c0 for SPH_EOS_TAIT, in m/s; > 0 and <= SPH_MAX_SPEED. Default 31.6.
    float sound_speed;
    /// Dynamic viscosity mu in Pa s (kinematic nu = mu / rho0); >= 0 and <= 1e6.
    /// Default 1.0 (nu = 1e-3 m^2/s, thicker than water: SPH needs some
    /// dissipation at game resolutions). Used when SPH_EFFECT_VISCOSITY is on.
    float viscosity;
    /// Surface tension coefficient gamma of Akinci et al. 2013 (their model's
    /// own unit, not sigma in N/m: docs and tests calibrate it); >= 0 and <= 1e6.
    /// Default 1.0. Used when SPH_EFFECT_SURFACE_TENSION is on.
    float surface_tension;
    /// Adhesion coefficient beta of Akinci et al. 2013; >= 0 and <= 1e6. Default 1.0.
    /// Each boundary sample scales it by its adhesion factor
    /// (sph_world_set_boundary_adhesion). Used with SPH_EFFECT_ADHESION.
    float adhesion;
    /// epsilon of XSPH (Monaghan 1989): dx_i/dt = v_i + epsilon sum_j
    /// (2 m / (rho_i + rho_j)) (v_j - v_i) W_ij; in [0, 1]. Default 0.5
    /// (Monaghan's value). Used when SPH_EFFECT_XSPH is on.
    float xsph_factor;
    /// Friction of the static walls in [0, 1], used with SPH_EFFECT_VISCOSITY:
    /// 0 = free slip (the fluid slides along walls), 1 = no slip (walls drag
    /// the fluid with the full viscosity, as bodies' friction does). Default 0.
    /// Scalar and SIMD; OpenCL refuses a value > 0.
    float wall_friction;
    /// Gravity in m/s^2, |gravity| <= 1e4 (a thousand g); z ignored in 2D.
    /// Default {0, -9.81, 0}.
    float gravity[3];
    /// Background pressure p_b in Pa added to the equation of state's
    /// pressure, >= 0 and <= 1e12. Default 0. For confined and periodic flows (the
    /// Taylor-Green vortex of docs/accuracy.md): it keeps p > 0 and the
    /// particles ordered. Never with a free surface: there it pushes the
    /// surface particles out.
    float background_pressure;
    /// Clamp negative pressures to 0 (removes tensile instability at free
    /// surfaces). Default 1.
    int clamp_negative_pressure;
    /// Speed guard in m/s: faster particles are slowed to this speed each
    /// substep (stats.speed_clamped counts them). 0 = the speed of sound c0
    /// (sqrt(stiffness) or sound_speed), beyond which weakly compressible SPH
    /// is not valid anyway. >= 0 and <= SPH_MAX_SPEED. Default 0.
    float max_speed;
    /// Maximum number of fluid particles; >= 1. Default 16384. Fixed at create.
    uint32_t particle_capacity;
    /// Maximum number of static boundary (wall) samples; may be 0. Default 16384.
    uint32_t boundary_capacity;
    /// Maximum number of rigid bodies alive at once (sph_world_add_body); may
    /// be 0. Default 16.
    uint32_t body_capacity;
    /// Maximum number of boundary samples of all bodies together; may be 0.
    /// Default 8192 (a 2D box of side 0.4 m at the default spacing takes ~240).
    uint32_t body_sample_capacity;
    /// Bitmask of sph_effect. Default SPH_EFFECT_VISCOSITY.
    uint32_t effects;
    /// Default SPH_KERNEL_WENDLAND_C2: energy-consistent and free of pairing.
    /// SPH_KERNEL_MUELLER is the seed's choice; poly6 density with a spiky
    /// gradient is not energy-consistent and was measured to gain energy in a
    /// 2D dam break (docs/numerics.md).
    sph_kernel kernel;
    /// Default SPH_EOS_LINEAR.
    sph_eos eos;
    /// Default SPH_BACKEND_AUTO: an OpenCL GPU where there is one, else SIMD
    /// (SPH_BACKEND_SCALAR is the readable reference every path is tested
    /// against).
    sph_backend backend;

    /* Pressure solver (docs/solvers.md). */
    /// Default SPH_SOLVER_PBF, the frame solver: dam2d 16k takes 12.5 substeps
    /// a 1/60 s frame against WCSPH's 268 (docs/bench_frames.md).
    /// SPH_SOLVER_WCSPH is the seed's weakly compressible model, DFSPH the
    /// divergence-free one; both stay selectable and tested.
    sph_solver solver;
    /// SPH_SOLVER_DFSPH: most iterations of each solve (density and
    /// divergence) per substep; >= 1. Default 100. A solve that reaches it
    /// stops there (stats.solver_unconverged counts it); the substep is
    /// then halved and the step run again from its start, up to 4 times a
    /// step, and later substeps follow the iteration counts
    /// (stats.solver_dt_scale, solver_dt_retries; docs/solvers.md, "Deep
    /// water"): deep water takes shorter substeps than max_substep_dt.
    uint32_t solver_max_iterations;
    /// SPH_SOLVER_DFSPH: the constant-density solve iterates until the mean
    /// predicted compression (rho* - rho0) / rho0 is at most this; in (0, 1).
    /// Default 0.001 (0.1 %). At least 2 iterations run (Bender & Koschier 2015).
    float solver_density_tolerance;
    /// SPH_SOLVER_DFSPH: the divergence-free solve iterates until the mean
    /// dt (D rho / Dt) / rho0 (the compression the velocity field would cause
    /// over one substep) is at most this; in (0, 1). Default 0.001 (0.1 %).
    /// At least 1 iteration runs.
    float solver_divergence_tolerance;
    /// SPH_SOLVER_PBF: Jacobi iterations of the density constraint per
    /// substep, in [1, 100]. Default 3 (with pbf_coarse doing the deep
    /// water's share; a substep the projection cannot run, with live bodies
    /// or periodic axes, takes twice as many). 2 is faster and looser: the
    /// 16k dam at 6.5-7.4 ms a frame against 9.8, mean compression 0.6 %
    /// against 0.5 %, but single particles up to 39 % compressed in the
    /// median frame against 8 % (docs/notes.md).
    uint32_t pbf_iterations;
    /// SPH_SOLVER_PBF: the constraint relaxation epsilon of Macklin & Mueller
    /// 2013 (eq. 11), as a share of the rest lattice's denominator sum_k
    /// |grad_k C_i|^2, so it does not depend on the spacing; in [0, 10].
    /// Larger is softer and steadier (1 halves each Jacobi step in the bulk,
    /// the under-relaxation Jacobi needs with a warm start). Default 1.
    float pbf_relaxation;
    /// SPH_SOLVER_PBF: k of the artificial pressure s_corr = -k (W(r) /
    /// W(0.2 h))^4 (Macklin & Mueller 2013, eq. 13), in units of the rest
    /// lattice's 1 / sum_k |grad_k C_i|^2 (a share of rho0 of compression it
    /// stands for); in [0, 1]. It keeps particles from clumping. Default 0.1.
    float pbf_scorr;
    /// SPH_SOLVER_PBF: share of the last substep's multipliers (kept as the
    /// pressure p) the constraint solve starts from, in [0, 1]. Default 0.5.
    /// 0 is the paper's solve from scratch, which compresses deep water
    /// more; 1 leaves the least error but its integral action oscillates
    /// (docs/notes.md has the measurements).
    float pbf_warm_start;
    /// SPH_SOLVER_PBF: Chebyshev semi-iterative acceleration of the Jacobi
    /// iterations (Wang 2015, "A Chebyshev semi-iterative approach for
    /// accelerating projective and position-based dynamics"), applied to
    /// the multipliers: rho, the estimated spectral radius of one Jacobi
    /// iteration, in [0, 0.99); 0 = off (plain Jacobi, no extra memory
    /// traffic). Larger reaches deeper water in fewer iterations but
    /// overshoots: with 3 iterations, or rho >= 0.95, the 16k dam did not
    /// settle, and from 0.8 up particles got through one-sample walls (a 3D
    /// jet at 10 m/s, a 5-spacing support). Default 0.75: with 5 iterations
    /// and pbf_courant 2, the 16k dam's mean compression 1.6 % at 6.7
    /// substeps a frame, against 1.2 % at 12.5 with 3 plain iterations at
    /// Courant 1 (docs/notes.md has the measurements).
    float pbf_chebyshev;
    /// SPH_SOLVER_PBF: the coarse density projection, our addition to the
    /// paper: one Poisson solve a substep on a background grid of cells 2
    /// spacings wide (3 where the fluid is over 66 spacings deep; after Kugelstadt et al. 2021, on SPH's own density error)
    /// moves the particles to remove the compression a Jacobi solve cannot
    /// reach in a few iterations, that of deep water; the iterations then
    /// remove the rest (src/sph_pbf_coarse.c). The share of its move
    /// applied, in [0, 1.5]; 0 = off (no grid allocated). Default 0.7 (the
    /// whole move rang in a resting tank). It is what lets the substep be a
    /// frame: dam2d 16k at about 8 ms a frame and 0.5 % mean compression
    /// against 41 ms and 1.6 % without it (docs/bench_frames.md). It runs only
    /// where it can: not with live bodies (the grid's pressure on a body
    /// does not conserve momentum), not on periodic axes, and fades out
    /// for substeps whose free fall g dt^2 is under 0.008 spacings.
    /// Memory: about 150 bytes per particle of capacity.
    float pbf_coarse;
    /// SPH_SOLVER_PBF: the Courant number of its adaptive substep,
    /// dt <= pbf_courant dx / v_max (flow speed only); in (0, 40]. Default 16:
    /// a particle may move up to sixteen spacings a substep (the walls' test
    /// walks every move, so none crosses a wall; and a substep falls at most
    /// a spacing under gravity alone): dam2d 16k at 1.2 substeps a frame
    /// (1.6 at 10), 64k at 2.2 (3.7). Above about 20 the splash's fastest
    /// particles grow faster and the substeps do not fall further (64k: 1.9
    /// at 24). Ignored when def.substeps > 0.
    float pbf_courant;
    /// SPH_SOLVER_PBF: substeps per sph_world_step, a fixed count in
    /// [1, max_substeps]; 0 = adaptive (pbf_courant, max_substep_dt and the
    /// force limit). Default 0.
    uint32_t substeps;
    /// SPH_SOLVER_PBF: wall-time budget of one sph_world_step in ms, 0 = off.
    /// With a budget the step measures what its passes cost and picks the
    /// substeps and iterations of the next steps to fit it (never more than
    /// the def's own, never fewer than 1 and 1); stats.budget_substeps and
    /// budget_iterations say what it chose, stats.density_solve_error what
    /// that left of the constraint. A substep's move stays within 4 times
    /// pbf_courant spacings. dam2d 16k at 8 ms: 7.3-7.5 ms a frame (median;
    /// p95 9.1-9.4), 0.6-0.9 % mean compression, nothing lost; 64k at 40
    /// ms: 32 ms (p95 45), 1.2-1.4 %. A budget below one substep of one
    /// iteration is not held and the fluid compresses: 16k at 4 ms took 5.3
    /// ms (2.2 %), 64k at 8 ms 25 ms with its surface 9-16 % low
    /// (docs/bench_frames.md). In [0, 1e6].
    /// Default 0.
    float frame_budget_ms;

    /* Threads (used by SPH_BACKEND_SIMD; the scalar reference path always runs
     * on the calling thread). Results do not depend on the thread count. */
    /// Workers that may run a step's work at once, in [1, 64]. Default 1.
    /// With enqueue_task/finish_task set: how many workers the host's job
    /// system has (worker_index runs below it). Without them: worker_count - 1
    /// threads of a small built-in pthread pool, started at create and joined
    /// at destroy, plus the calling thread; 1 starts no thread at all.
    uint32_t worker_count;
    /// The host's job system: both or neither (default NULL: none). The
    /// library then starts no thread of its own.
    sph_enqueue_task_fn *enqueue_task; ///< starts a parallel-for (see sph_enqueue_task_fn)
    sph_finish_task_fn *finish_task;   ///< waits for one (see sph_finish_task_fn)
    /// Passed to enqueue_task and finish_task as user_context. Default NULL.
    void *user_task_context;

    /* Time step control: the CFL (Monaghan 1992), force (Monaghan 1992) and
     * viscous (Morris et al. 1997) limits of src/sph_timestep.c. Lengths in these limits use
     * the particle spacing dx (not the support radius). */
    /// CFL factor lambda in dt <= lambda dx / (c0 + v_max); (0, 1]. Default 0.4.
    float cfl_factor;
    /// Factor in the force limit dt <= f sqrt(dx / |a|_max); (0, 1]. Default 0.25.
    float force_factor;
    /// Factor in the viscous limit dt <= f dx^2 / nu; (0, 1]. Default 0.125.
    float viscous_factor;
    /// Largest substep in s; >= 0. Default 0: the solver's own, 1/240 s for
    /// WCSPH and DFSPH, 1/60 s for PBF (a frame: its substeps follow the
    /// flow speed, pbf_courant).
    float max_substep_dt;
    /// Most substeps one sph_world_step takes; >= 1. Default 256. When a dt
    /// needs more, the step still takes only stable substeps and the rest of
    /// dt is dropped (simulated time lags); stats report it (dt_dropped).
    uint32_t max_substeps;

    /// Axis-aligned domain in m; particles that leave it are removed and
    /// counted (stats.removed_out_of_domain), except along a periodic axis.
    /// Default +-1e4 on every axis; each coordinate within +-SPH_MAX_COORDINATE.
    float domain_min[3]; ///< lower corner, m
    float domain_max[3]; ///< upper corner, m
    /// Periodic boundaries per axis, 0 or 1 (z ignored in 2D). Default 0 on
    /// every axis. Along a periodic axis the domain repeats with period
    /// L = domain_max - domain_min: a particle leaving at one end comes back
    /// at the other (wrapped into [domain_min, domain_max), not removed), and
    /// particles and boundary samples interact with the nearest image across
    /// the seam (minimum image convention). L must be at least 3 support
    /// radii and at most 2^20 support radii (SPH_ERR_INVALID_PARAMETER
    /// otherwise). Walls along a periodic axis are the caller's (e.g. with
    /// sph_world_add_boundary_particles); rigid bodies are refused in a
    /// periodic world. All three backends, both solvers.
    int periodic[3];

    sph_allocator allocator; ///< memory hooks (both or neither); default malloc/free
    sph_logger logger;       ///< log hook; default: warnings and errors to stderr

    /* OpenCL (SPH_BACKEND_OPENCL, and AUTO when it picks OpenCL). */
    /// Platform index (clGetPlatformIDs order), -1 = any. Default -1.
    int opencl_platform;
    /// Device index among the devices of opencl_device_type (on opencl_platform,
    /// or across all platforms in order when that is -1); -1 = the first that
    /// fits. Default -1. An index past the last device: SPH_ERR_INVALID_PARAMETER.
    int opencl_device;
    /// Default SPH_DEVICE_PREFER_GPU (with SPH_BACKEND_AUTO and no GPU, the
    /// SIMD path runs).
    sph_device_type opencl_device_type;
    /// An existing cl_context and cl_command_queue (as void pointers, so this
    /// header needs no CL headers) to run on, e.g. one shared with the game's
    /// GL context; both or neither. The world retains them and uses the
    /// queue's device (the index fields are then ignored). Enable
    /// CL_QUEUE_PROFILING_ENABLE on the queue for per-kernel times. Default NULL.
    void *opencl_context; ///< a cl_context, or NULL
    void *opencl_queue;   ///< a cl_command_queue on it, or NULL
    /// Directory to load the .cl sources from instead of the copies embedded at
    /// build time (for kernel development); NULL = the SPH_CL_DIR environment
    /// variable if set, else the embedded ones. src/sph_formulas.h is always
    /// the embedded copy, so host and device math cannot drift. Default NULL.
    const char *opencl_source_dir;
    /// Extra options appended to the OpenCL compiler's (e.g. "-cl-nv-verbose");
    /// a bad option gives SPH_ERR_KERNEL_BUILD. Default NULL.
    const char *opencl_build_options;

    /// A preset for the numerical knobs (sph_quality); default
    /// SPH_QUALITY_CUSTOM. Other values override the knobs listed at
    /// sph_quality at create; a knob the caller changed from its default is
    /// still overridden, with a warning naming it. To tune a preset, start
    /// from sph_world_def_quality() instead.
    sph_quality quality;

    /* What a game attaches to the fluid (docs/game_features.md); all fixed
     * at create, all off by default (no memory, no cost in the step). */
    /// Bitmask of sph_particle_data: the per-particle arrays to make (user
    /// value, colour, lifetime). Default 0: none.
    uint32_t particle_data;
    /// Emitters alive at once (sph_world_add_emitter), <= 4096. Default 8.
    uint32_t emitter_capacity;
    /// Drains alive at once (sph_world_add_drain), <= 4096. Default 8.
    uint32_t drain_capacity;
    /// Removal events one step records (sph_world_removal_events), <= 2^24;
    /// more are counted, not kept. Default 0: none recorded.
    uint32_t removal_event_capacity;
    /// Particle-body contact events one step records (sph_world_contact_events),
    /// <= 2^24; more are counted, not kept. Default 0: none recorded, no
    /// per-body water events either.
    uint32_t contact_event_capacity;

    /// Set by sph_world_def_default(); do not touch.
    uint32_t internal_cookie;
} sph_world_def;

/// The default def; every field is documented above with its default.
SPH_API sph_world_def sph_world_def_default(void);
/// The default def with a preset's knobs written into it (and quality left
/// SPH_QUALITY_CUSTOM), so any of them can still be changed. h is written
/// as smoothing_ratio (smoothing_radius stays 0), so a particle_spacing set
/// afterwards gets the preset's h in its own spacings. An unknown value
/// gives the default def.
SPH_API sph_world_def sph_world_def_quality(sph_quality quality);

/* ---- world ------------------------------------------------------------ */

typedef struct sph_world sph_world;
typedef uint32_t sph_particle_id;

/// Allocates every array from the def's capacities; nothing is allocated
/// later (no step, add, remove, load or set_effects call allocates, so none
/// can fail for memory), except that an OpenCL world's sph_world_set_effects
/// builds a program and device buffers. This includes the arrays of
/// effects that are off: the surface normals and the XSPH blend, 2 * dim
/// floats per particle of capacity (16 bytes in 2D, 24 in 3D), whatever
/// def.effects says; and with SPH_SOLVER_DFSPH and body_capacity > 0 the
/// solves' reaction sums on bodies, dim floats per boundary sample of
/// capacity (boundary_capacity + body_sample_capacity).
SPH_API sph_status sph_world_create(const sph_world_def *def, sph_world **out_world);
/// Frees everything; NULL is ignored.
SPH_API void sph_world_destroy(sph_world *w);

/// Adds `count` particles; positions (count*dim floats) required, velocities
/// optional (NULL = at rest). Ids are consecutive from *out_first_id (may be
/// NULL). All or nothing: capacity overflow, a non-finite value
/// (SPH_ERR_NONFINITE_INPUT), a position outside the domain
/// (SPH_ERR_OUTSIDE_DOMAIN; the domain is within +-SPH_MAX_COORDINATE) or a
/// speed over SPH_MAX_SPEED (1e4 m/s; SPH_ERR_INVALID_PARAMETER) refuses the
/// whole batch, with the first such particle's index logged. count = 0 is
/// allowed and does nothing. A particle closer than
/// 3/4 spacing to a boundary sample overlaps a wall and is not added (fluid
/// spawned inside a solid would be shot out of it): it gets no id, a warning
/// is logged and stats.rejected_in_boundary counts it. Copies of one point in
/// one call (particles within 1e-3 spacings of the first there) are laid
/// out around it at the rest spacing before that test, the k-th where k
/// particles fill the rest volume (a sunflower spiral in 2D, spherical
/// shells in 3D), clamped into the domain: particles at one point feel no
/// pressure from each other and would never come apart, so 20k given at a
/// point become a disc (ball) of water at rest density. A particle that
/// still lands exactly on a live particle or an earlier one of the call
/// (the same point added one call at a time, copies clamped onto one domain
/// corner) is moved 0.1 spacing along a direction from its id, so that the
/// two part the same way on every backend.
SPH_API sph_status sph_world_add_particles(sph_world *w, uint32_t count, const float *positions,
                                           const float *velocities, sph_particle_id *out_first_id);
/// Fills the box [min, max] (3 floats each; z ignored in 2D) with particles on a
/// lattice at the world's spacing, the first half a spacing in from min.
/// velocity (3 floats) may be NULL; a speed over SPH_MAX_SPEED is refused
/// (SPH_ERR_INVALID_PARAMETER). *out_count (may be NULL) = particles
/// added, after the wall-overlap rule of sph_world_add_particles.
SPH_API sph_status sph_world_add_box(sph_world *w, const float min[3], const float max[3],
                                     const float velocity[3], uint32_t *out_count);
/// Removes particles by id. All or nothing: an unknown id returns
/// SPH_ERR_NOT_FOUND and removes none. An id repeated in the list is removed once.
SPH_API sph_status sph_world_remove_particles(sph_world *w, uint32_t count, const sph_particle_id *ids);

/* ---- game data carried by particles (docs/game_features.md) ---------- */

/// def.particle_data bits: which per-particle arrays the world makes. Each
/// rides with its particle through sorts, removals, rollback and snapshots
/// (stored in id order, so the step never touches them).
typedef enum sph_particle_data {
    SPH_PARTICLE_DATA_NONE = 0,
    SPH_PARTICLE_DATA_USER = 1u << 0,     ///< a uint32_t the game owns (default 0); 4 bytes x 2 per particle
    SPH_PARTICLE_DATA_COLOR = 1u << 1,    ///< an RGBA8 colour, SPH_RGBA (default opaque white); 4 x 2 bytes
    SPH_PARTICLE_DATA_LIFETIME = 1u << 2, ///< a lifetime in s (default forever); 8 x 2 bytes
    SPH_PARTICLE_DATA_ALL = SPH_PARTICLE_DATA_USER | SPH_PARTICLE_DATA_COLOR | SPH_PARTICLE_DATA_LIFETIME
} sph_particle_data;

/// An RGBA8 colour as one uint32_t: r in the low byte, a in the high one
/// (so an array of them is r, g, b, a bytes on a little-endian machine,
/// GL_RGBA / GL_UNSIGNED_BYTE).
#define SPH_RGBA(r, g, b, a)                                                                                 \
    ((uint32_t)(uint8_t)(r) | (uint32_t)(uint8_t)(g) << 8 | (uint32_t)(uint8_t)(b) << 16 |                   \
     (uint32_t)(uint8_t)(a) << 24)
/// The colour a particle gets when none is given.
#define SPH_COLOR_DEFAULT SPH_RGBA(255, 255, 255, 255)

/// Per-particle data for sph_world_add_particles_ex and
/// sph_world_set_particle_attrs: count values each, any pointer NULL (the
/// default for adds, left as it is for sets). A non-NULL array whose bit is
/// not in def.particle_data: SPH_ERR_INVALID_PARAMETER.
typedef struct sph_particle_attrs {
    const uint32_t *user_values; ///< SPH_PARTICLE_DATA_USER
    const uint32_t *colors;      ///< SPH_PARTICLE_DATA_COLOR, SPH_RGBA
    /// SPH_PARTICLE_DATA_LIFETIME: seconds of simulated time from now, > 0
    /// (INFINITY: forever). The particle is removed at the end of the first
    /// sph_world_step after which its age is at least this (counted in
    /// stats.expired).
    const float *lifetimes;
} sph_particle_attrs;

/// sph_world_add_particles with per-particle data (attrs may be NULL) and
/// *out_added (may be NULL): the particles added, after the wall-overlap
/// rule; attrs[i] goes with positions[i]. A lifetime <= 0 or NaN:
/// SPH_ERR_INVALID_PARAMETER, nothing added.
SPH_API sph_status sph_world_add_particles_ex(sph_world *w, uint32_t count, const float *positions,
                                              const float *velocities, const sph_particle_attrs *attrs,
                                              sph_particle_id *out_first_id, uint32_t *out_added);
/// Sets the data of live particles by id (attrs[i] for ids[i]; NULL arrays
/// are left as they are). All or nothing: an unknown id SPH_ERR_NOT_FOUND,
/// a bad lifetime or a bit missing from def.particle_data
/// SPH_ERR_INVALID_PARAMETER; nothing is changed then.
SPH_API sph_status sph_world_set_particle_attrs(sph_world *w, uint32_t count, const sph_particle_id *ids,
                                                const sph_particle_attrs *attrs);

/// Adds a container: walls of boundary samples of the given thickness (m,
/// at least one layer) around the open region [inner_min, inner_max]. flags:
/// sph_box_flags. Samples get volumes psi (Akinci et al. 2012). Along a
/// periodic axis (def.periodic) the box has no end walls, and its other
/// walls run through [inner_min, inner_max] on it: give the domain's extent
/// there and they join across the seam (a channel periodic in x, walled in y).
SPH_API sph_status sph_world_add_boundary_box(sph_world *w, const float inner_min[3],
                                              const float inner_max[3], float thickness, uint32_t flags,
                                              uint32_t *out_count);
/// Adhesion factor (>= 0, default 1) that boundary samples added from now on
/// multiply def.adhesion by: 0 for a water-repellent wall, 3 for a sticky one.
SPH_API sph_status sph_world_set_boundary_adhesion(sph_world *w, float factor);
/// Adds arbitrary static boundary samples (count*dim floats), spaced about one
/// particle spacing apart. Their volumes psi are recomputed with all samples.
SPH_API sph_status sph_world_add_boundary_particles(sph_world *w, uint32_t count, const float *positions);

/* ---- emitters, drains and removal events (docs/game_features.md) ----- */

/// Handles of emitters and drains: slot and generation, as sph_body_id (a
/// removed one is refused with SPH_ERR_NOT_FOUND). 0 is never an id.
typedef uint32_t sph_emitter_id;
typedef uint32_t sph_drain_id;

/// Where an emitter places particles: its spots, on a lattice at the
/// particle spacing inside the shape (centred on def.position).
typedef enum sph_emitter_shape {
    SPH_EMITTER_POINT = 0, ///< one spot
    SPH_EMITTER_LINE,      ///< 2D: a segment of 2 half_length along axis (a nozzle)
    /// 2D: a filled disc of radius; 3D: a flat disc of radius facing axis (a nozzle)
    SPH_EMITTER_DISC,
    SPH_EMITTER_BOX ///< 3D (and 2D): a filled box of half_extents
} sph_emitter_shape;

/// What sph_emitter_def.rate counts.
typedef enum sph_rate_unit {
    SPH_RATE_PARTICLES = 0, ///< particles per second
    /// m^3 of fluid at rest per second (2D: m^2 per metre of depth), one
    /// particle per spacing^dim
    SPH_RATE_VOLUME
} sph_rate_unit;

/// Get one from sph_emitter_def_default() and change fields.
typedef struct sph_emitter_def {
    sph_emitter_shape shape; ///< default SPH_EMITTER_POINT
    float position[3];       ///< centre, m, inside the domain; default 0
    /// LINE: the segment's direction; 3D DISC: its normal. Non-zero. Default (0, 1, 0)
    float axis[3];
    float half_length;       ///< LINE, m, > 0; default 0.1
    float radius;            ///< DISC, m, > 0; default 0.1
    float half_extents[3];   ///< BOX, m, > 0 each; default 0.1
    float rate;              ///< > 0 and <= 1e9, in rate_unit; default 100
    sph_rate_unit rate_unit; ///< default SPH_RATE_PARTICLES
    float velocity[3];       ///< of the new particles, m/s, speed <= SPH_MAX_SPEED; default 0
    uint32_t color;          ///< their colour (with SPH_PARTICLE_DATA_COLOR); default SPH_COLOR_DEFAULT
    uint32_t user_value;     ///< their user value (with SPH_PARTICLE_DATA_USER); default 0
    /// Their lifetime in s, > 0; INFINITY = forever (default). A finite one
    /// needs SPH_PARTICLE_DATA_LIFETIME.
    float lifetime;
    uint32_t internal_cookie; ///< set by sph_emitter_def_default(); do not touch
} sph_emitter_def;

/// The default emitter def; every field is documented above with its default.
SPH_API sph_emitter_def sph_emitter_def_default(void);
/// Adds an emitter. At the end of every sph_world_step (after expiry and the
/// drains) it owes rate x (simulated time of the step) particles more (the
/// fraction carried to the next step) and places them going round its
/// places, with the def's velocity, colour, user value and lifetime. A spot
/// has one place a step, or, where |velocity| dt spans L >= 2 spacings, L
/// places (at most 8) along the velocity, the earlier ones of the step
/// moved downstream: a fast nozzle pours a stream one spacing apart. A
/// place closer than 0.75 spacing to a live particle (or one just emitted)
/// is blocked: its particle waits for the next step; what is owed beyond
/// one step's places is dropped and counted as blocked. At
/// capacity the rest is dropped and counted (a warning the first time);
/// walls reject as in sph_world_add_particles. sph_world_get_emitter_info
/// has the counts. The check reads all positions once a step (an O(n) scan;
/// on OpenCL a read of the positions).
/// All or nothing: SPH_ERR_CAPACITY_EXCEEDED (def.emitter_capacity), NaN or
/// Inf SPH_ERR_NONFINITE_INPUT, a field out of its range
/// SPH_ERR_INVALID_PARAMETER (LINE in 3D, DISC's axis zero, a lattice of
/// more than 65536 spots, a position outside the domain...).
SPH_API sph_status sph_world_add_emitter(sph_world *w, const sph_emitter_def *def, sph_emitter_id *out_id);
/// Removes an emitter (its particles stay). Unknown or removed: SPH_ERR_NOT_FOUND.
SPH_API sph_status sph_world_remove_emitter(sph_world *w, sph_emitter_id id);
/// Moves an emitter and/or changes its particles' velocity (NULL keeps
/// one), checked as in sph_world_add_emitter.
SPH_API sph_status sph_world_set_emitter_pose(sph_world *w, sph_emitter_id id, const float position[3],
                                              const float velocity[3]);
/// Changes an emitter's rate (> 0, its rate_unit), or pauses it (enabled 0)
/// or resumes it (1).
SPH_API sph_status sph_world_set_emitter_rate(sph_world *w, sph_emitter_id id, float rate, int enabled);

/// What an emitter has done since it was added.
typedef struct sph_emitter_info {
    uint64_t emitted;          ///< particles it added
    uint64_t blocked;          ///< particles dropped: their places stayed blocked
    uint64_t capacity_dropped; ///< particles dropped: def.particle_capacity was full
    uint64_t wall_rejected;    ///< particles not added: they overlapped a wall
    uint32_t spots;            ///< places it emits at
    int enabled;               ///< 1 unless paused
} sph_emitter_info;
SPH_API sph_status sph_world_get_emitter_info(const sph_world *w, sph_emitter_id id, sph_emitter_info *out);

typedef enum sph_drain_shape {
    SPH_DRAIN_BOX = 0, ///< [min, max]
    SPH_DRAIN_CIRCLE   ///< centre and radius: a disc in 2D, a ball in 3D
} sph_drain_shape;

/// Get one from sph_drain_def_default() and change fields.
typedef struct sph_drain_def {
    sph_drain_shape shape;    ///< default SPH_DRAIN_BOX
    float min[3];             ///< BOX lower corner, m; default -0.1 each
    float max[3];             ///< BOX upper corner, m, > min; default 0.1 each
    float center[3];          ///< CIRCLE centre, m; default 0
    float radius;             ///< CIRCLE, m, > 0; default 0.1
    uint32_t internal_cookie; ///< set by sph_drain_def_default(); do not touch
} sph_drain_def;

SPH_API sph_drain_def sph_drain_def_default(void);
/// Adds a drain: at the end of every sph_world_step the particles inside it
/// (the box closed, the circle's boundary included) are removed, each as an
/// SPH_REMOVED_DRAIN event. SPH_ERR_CAPACITY_EXCEEDED (def.drain_capacity),
/// SPH_ERR_NONFINITE_INPUT, SPH_ERR_INVALID_PARAMETER as for emitters.
SPH_API sph_status sph_world_add_drain(sph_world *w, const sph_drain_def *def, sph_drain_id *out_id);
/// Removes a drain. Unknown or removed: SPH_ERR_NOT_FOUND.
SPH_API sph_status sph_world_remove_drain(sph_world *w, sph_drain_id id);
/// Particles the drain has removed since it was added.
SPH_API sph_status sph_world_get_drain_count(const sph_world *w, sph_drain_id id, uint64_t *out_removed);

/// Why a particle left (sph_removal_event.reason).
typedef enum sph_removal_reason {
    SPH_REMOVED_DRAIN = 1,     ///< it was inside a drain at the end of a step
    SPH_REMOVED_LIFETIME,      ///< its lifetime ran out
    SPH_REMOVED_OUT_OF_DOMAIN, ///< it left def.domain (during a substep)
    SPH_REMOVED_NUMERICAL      ///< it went NaN/Inf and was removed (stats.removed_numerical)
} sph_removal_reason;

/// One particle the last step removed.
typedef struct sph_removal_event {
    sph_particle_id id;  ///< the particle removed
    uint32_t reason;     ///< sph_removal_reason
    uint32_t source;     ///< the drain's id for SPH_REMOVED_DRAIN, else 0
    uint32_t user_value; ///< its user value (0 without SPH_PARTICLE_DATA_USER)
    /// where it was (OpenCL, out of domain: NaN, the device does not keep it;
    /// 3D: z, 2D: 0)
    float position[3];
} sph_removal_event;

/// The removal events of the last sph_world_step, in a fixed buffer of
/// def.removal_event_capacity made at create: *out_events (valid until the
/// next step; NULL when the capacity is 0), *out_count of them, in the
/// order of the removals: out of domain (each substep's by id; on OpenCL
/// all of the step's together, by id, found when the step ends), NaN/Inf,
/// lifetime (by id), then the drains (drain by drain in slot order, each by
/// id); *out_dropped (may be NULL) the events of that step that did not fit
/// (stats.events_dropped counts them all). sph_world_remove_particles
/// records none. out_events and out_count may be NULL too.
SPH_API sph_status sph_world_removal_events(const sph_world *w, const sph_removal_event **out_events,
                                            uint32_t *out_count, uint64_t *out_dropped);

/* ---- changing particles between steps (docs/game_features.md) -------- */

/// Sets the velocities (dim floats each) of live particles by id. All or
/// nothing: an unknown id SPH_ERR_NOT_FOUND, NaN or Inf
/// SPH_ERR_NONFINITE_INPUT, a speed over SPH_MAX_SPEED SPH_ERR_INVALID_PARAMETER.
SPH_API sph_status sph_world_set_particle_velocities(sph_world *w, uint32_t count, const sph_particle_id *ids,
                                                     const float *velocities);

typedef enum sph_region_shape {
    SPH_REGION_SPHERE = 0, ///< centre and radius: a disc in 2D
    SPH_REGION_BOX         ///< centre and half_extents
} sph_region_shape;

/// A velocity change given to the particles in a region: an explosion
/// (radial, from the centre) or a fan or jet (along direction). For a
/// steady push (a fan's acceleration a), call it every step with
/// strength = |a| dt.
typedef struct sph_push {
    sph_region_shape shape; ///< the region
    float center[3];        ///< m
    float radius;           ///< SPHERE, m, > 0
    float half_extents[3];  ///< BOX, m, > 0 each
    /// 0: along direction (normalised inside); 1: away from the centre,
    /// strength falling linearly from the centre to 0 at radius (SPHERE only)
    int radial;
    float direction[3]; ///< non-zero unless radial
    float strength;     ///< m/s of velocity change (an impulse per unit mass), finite, |.| <= SPH_MAX_SPEED
} sph_push;
/// Adds the push to the particles inside its region (the box closed, the
/// sphere's boundary included; a radial push leaves a particle exactly at
/// the centre as it is; speeds stay within SPH_MAX_SPEED); *out_count (may
/// be NULL) = how many changed. A bad field: SPH_ERR_NONFINITE_INPUT or
/// SPH_ERR_INVALID_PARAMETER, no particle changed.
SPH_API sph_status sph_world_apply_push(sph_world *w, const sph_push *push, uint32_t *out_count);

/* ---- rigid bodies: two-way coupling (Akinci et al. 2012) ------------- */

/// A body's handle: slot and generation, so a removed body's id is refused
/// (SPH_ERR_NOT_FOUND) even after its slot is reused. 0 is never an id.
typedef uint32_t sph_body_id;

/// How a body's boundary samples are made. All shapes are in body space,
/// around the body origin (the point its transform places); generated
/// samples lie on a lattice at the world's particle spacing, filling a shell
/// at least one support radius thick inside the shape (a thin body is solid),
/// with the outer layer half a spacing inside the surface, as the walls of
/// sph_world_add_boundary_box. Resting fluid then touches the surface.
typedef enum sph_shape {
    SPH_SHAPE_SAMPLES = 0, ///< the caller's samples: points, point_count * dim floats
    SPH_SHAPE_BOX,         ///< half_extents (x, y; z in 3D)
    SPH_SHAPE_CIRCLE,      ///< radius: a disc in 2D, a ball in 3D
    SPH_SHAPE_POLYGON,     ///< 2D only: a convex polygon, points = point_count (3..64) x,y vertices
    /// 2D only: segments through point_count (>= 2) x,y vertices, closed when
    /// chain_loop; each becomes a wall one support radius thick centred on it.
    SPH_SHAPE_CHAIN
} sph_shape;

/// Get one from sph_body_def_default() and change fields.
typedef struct sph_body_def {
    sph_shape shape;       ///< default SPH_SHAPE_BOX
    float half_extents[3]; ///< SPH_SHAPE_BOX, m; default 0.1 each
    float radius;          ///< SPH_SHAPE_CIRCLE, m; default 0.1
    const float *points;   ///< SAMPLES / POLYGON / CHAIN (see sph_shape); default NULL
    uint32_t point_count;  ///< how many points; default 0
    int chain_loop;        ///< SPH_SHAPE_CHAIN: 1 joins the last vertex to the first. Default 0
    float position[3];     ///< initial origin in world space, m; default 0
    /// Initial rotation: 2D rotation[0] = angle in rad (counter-clockwise);
    /// 3D a unit quaternion (x, y, z, w). Default identity (0, 0, 0, 1).
    float rotation[4];
    float linear_velocity[3]; ///< m/s, speed <= SPH_MAX_SPEED; default 0
    /// rad/s: 2D [0] (counter-clockwise); 3D a vector; |angular| <=
    /// SPH_MAX_ANGULAR_SPEED. Default 0
    float angular_velocity[3];
    /// Adhesion factor of the body's samples (x def.adhesion; see
    /// sph_world_set_boundary_adhesion): 0 repels water, 3 is sticky. Default 1.
    float adhesion;
    /// Factor on def.viscosity for the viscous (no-slip) drag between fluid
    /// and body, used with SPH_EFFECT_VISCOSITY; 0 = free slip. Default 1.
    float friction;
    /// Mass in kg (kg per metre of depth in 2D); >= 0. Default 0: kinematic,
    /// the fluid does not change its velocity within a step. With a mass, the
    /// library also moves the body within each step by the fluid's force,
    /// gravity * gravity_scale and inertia, substep by substep: the host
    /// engine stays in charge at step boundaries (set_transform and
    /// set_velocity), but the fluid sees the body respond at once. Without
    /// this, a light body coupled only once a frame is unstable (added mass:
    /// a floating box's force swung +-400 % frame to frame in our tests).
    /// Within the step it is also kept a spacing from the static walls'
    /// samples (moved back, its velocity into the wall removed; not turned).
    float mass;
    /// Moment of inertia about the origin, kg m^2: 2D inertia[0]; 3D the
    /// principal moments in body axes. > 0 where mass > 0; 0 = no rotation
    /// from the fluid within a step. Default 0.
    float inertia[3];
    /// Factor on def.gravity for the motion within a step (Box2D's
    /// gravityScale). Default 1.
    float gravity_scale;
    uint32_t internal_cookie; ///< set by sph_body_def_default(); do not touch
} sph_body_def;

/// The default body def; every field is documented above with its default.
SPH_API sph_body_def sph_body_def_default(void);
/// Adds a body: samples from the def's shape, with volumes psi from the
/// body's own samples (Akinci et al. 2012). All or nothing: too many bodies
/// or samples give SPH_ERR_CAPACITY_EXCEEDED; a degenerate shape (zero
/// size, collinear or non-convex polygon) or a velocity over the limits of
/// sph_body_def SPH_ERR_INVALID_PARAMETER; NaN or
/// Inf SPH_ERR_NONFINITE_INPUT; a world with periodic axes (def.periodic)
/// SPH_ERR_INVALID_PARAMETER; an OpenCL world with SPH_SOLVER_PBF (its body
/// coupling is not ported yet) SPH_ERR_BACKEND_UNAVAILABLE, with the reason
/// logged. Fluid inside the new body is not removed.
SPH_API sph_status sph_world_add_body(sph_world *w, const sph_body_def *def, sph_body_id *out_id);
/// The body-space samples sph_world_add_body would make from def's shape
/// (count * dim floats), e.g. to join several shapes into one
/// SPH_SHAPE_SAMPLES body. *out_count (required) is the number needed: with
/// out NULL that is all it does; with capacity below it,
/// SPH_ERR_BUFFER_TOO_SMALL.
SPH_API sph_status sph_world_sample_shape(const sph_world *w, const sph_body_def *def, float *out,
                                          uint32_t capacity, uint32_t *out_count);
/// Removes a body and its samples. A removed or unknown id: SPH_ERR_NOT_FOUND.
SPH_API sph_status sph_world_remove_body(sph_world *w, sph_body_id id);
/// Sets the body's pose (rotation as in sph_body_def; NULL keeps it). Call
/// before each step with the host engine's pose. During a step the library
/// moves the body on by its velocity substep by substep, and leaves it there.
SPH_API sph_status sph_body_set_transform(sph_world *w, sph_body_id id, const float position[3],
                                          const float rotation[4]);
/// Sets the linear and angular velocity (as in sph_body_def; NULL keeps one).
/// A speed over SPH_MAX_SPEED or an angular speed over SPH_MAX_ANGULAR_SPEED:
/// SPH_ERR_INVALID_PARAMETER, the body unchanged.
SPH_API sph_status sph_body_set_velocity(sph_world *w, sph_body_id id, const float linear[3],
                                         const float angular[3]);
/// The pose now (either pointer may be NULL).
SPH_API sph_status sph_body_get_transform(const sph_world *w, sph_body_id id, float position[3],
                                          float rotation[4]);
/// Force (N; N per metre of depth in 2D) and torque about the body origin
/// (N m; 2D: torque[0]) that the fluid exerted on the body: the impulse
/// summed over the last step's substeps divided by the simulated time, so a
/// host applying it for its own step conserves momentum. Either may be NULL.
SPH_API sph_status sph_body_get_force(const sph_world *w, sph_body_id id, float force[3], float torque[3]);
/// The body's samples in world space at its pose now (count * dim floats),
/// e.g. for drawing. Like sph_world_query_boundary on capacity.
SPH_API sph_status sph_body_get_samples(const sph_world *w, sph_body_id id, float *out_positions,
                                        uint32_t capacity, uint32_t *out_count);

/// Switches effects (sph_effect bits) between steps; the pipeline is
/// recomposed and all particle state is kept. Scalar and SIMD allocate
/// nothing here (the arrays exist from create). On OpenCL the program is
/// rebuilt (or taken from the cache) for the new effect set, with the
/// effect's device buffers; if that fails, the old effect set is rebuilt and
/// the error returned. Unknown bits: SPH_ERR_INVALID_PARAMETER. On any
/// error the effects are unchanged.
SPH_API sph_status sph_world_set_effects(sph_world *w, uint32_t effects);

/// Advances the world by dt seconds (finite, >= SPH_MIN_STEP_DT; else
/// SPH_ERR_INVALID_DT and nothing changes), in substeps chosen from the
/// CFL, force and viscous limits, at most def.max_substeps of them.
/// SPH_ERR_NUMERICAL: a NaN/Inf appeared; the world is restored to its state
/// before the call, less the particles at fault, so that the next call goes
/// on: those whose state before the call could not step (a NaN/Inf in
/// position, velocity, density or pressure, a speed over SPH_MAX_SPEED, a
/// position outside the domain), or if there were none, those whose
/// position or velocity went NaN/Inf in the substep that failed (on OpenCL
/// only the first kind). They are removed, counted in
/// stats.removed_numerical and their ids logged in a warning after the
/// error. A failure that no particle explains (a body driven to NaN, a
/// device error) removes nothing.
SPH_API sph_status sph_world_step(sph_world *w, float dt);

/// What sph_world_query copies. Each pointer may be NULL (field not wanted).
/// Vector fields take dim floats per particle. Output is in ascending id order.
typedef struct sph_query {
    float *positions;  ///< dim floats per particle, or NULL
    float *velocities; ///< dim floats per particle, or NULL
    float *densities;  ///< one float per particle (kg/m^3), or NULL
    /// one float per particle (Pa), or NULL. WCSPH: the EOS's; DFSPH: its
    /// solve's. SPH_SOLVER_PBF: the constraint multipliers as a pressure,
    /// -rho0 lambda / dt^2, plus, where the coarse projection ran in the
    /// last substep (def.pbf_coarse, the default), the pressure its move
    /// stands for at the particle, -rho0 relax phi / dt^2, which carries
    /// most of the weight (the multipliers alone read 0.2-0.5 % of rho0 g d
    /// in a settled tank). A settled 10-layer tank reads 1.19-1.24 of
    /// hydrostatic in its lower half, a 50-layer one a slope of 1.09 and
    /// +250 Pa: phi is 0 at the grid's free surface, up to a cell above the
    /// water's (docs/accuracy.md, "Hydrostatic pressure"). Right after
    /// sph_world_load, before a step, only the multipliers' share.
    float *pressures;
    sph_particle_id *ids; ///< one id per particle, or NULL
    uint32_t capacity;    ///< particles the buffers hold
    /// one value per particle, or NULL; needs SPH_PARTICLE_DATA_USER
    uint32_t *user_values;
    uint32_t *colors; ///< one SPH_RGBA per particle, or NULL; needs SPH_PARTICLE_DATA_COLOR
    /// seconds each particle has left (INFINITY: no lifetime), or NULL;
    /// needs SPH_PARTICLE_DATA_LIFETIME
    float *lifetimes_left;
} sph_query;

/// Copies the requested fields of all live particles in id order. If
/// capacity < particle count, copies nothing, sets *out_count to the count
/// and returns SPH_ERR_BUFFER_TOO_SMALL. A data field the world was not made
/// with (def.particle_data): SPH_ERR_INVALID_PARAMETER, nothing copied.
/// Allocates nothing.
SPH_API sph_status sph_world_query(const sph_world *w, const sph_query *q, uint32_t *out_count);
/// Ids of the particles inside [min, max] (3 floats each), in ascending id
/// order. Returns SPH_ERR_BUFFER_TOO_SMALL (with *out_count = total) when
/// more than `capacity` match; then the first `capacity` are written.
SPH_API sph_status sph_world_query_aabb(const sph_world *w, const float min[3], const float max[3],
                                        sph_particle_id *out_ids, uint32_t capacity, uint32_t *out_count);

/* ---- particle-body contacts (docs/game_features.md) ------------------- */

/// One fluid particle touching a body at the end of a step.
typedef struct sph_contact_event {
    sph_body_id body;         ///< the body touched
    sph_particle_id particle; ///< the particle touching it
    float position[3];        ///< midway between the particle and the body's nearest sample, m
    float normal[3];          ///< unit, from that sample towards the particle (out of the body)
    /// N s (2D: per metre of depth): the fluid's impulse on the body over
    /// the step (its force x dt summed over the substeps, what moved it),
    /// shared among the body's contacts in proportion to their kernel
    /// weight sum_b W(|x_particle - x_b|) over the body's samples b: an
    /// attribution, so that a body's contacts sum to what it received
    float impulse[3];
} sph_contact_event;

/// A body whose contact with the fluid began or ended in the last step.
typedef struct sph_body_water_event {
    sph_body_id body;  ///< the body
    int entered;       ///< 1: it touched no fluid at the end of the step before; 0: it left the fluid
    uint32_t contacts; ///< particles touching it now
} sph_body_water_event;

/// The last step's contacts (def.contact_event_capacity > 0): every fluid
/// particle within the support radius of a body's sample, body by body in
/// slot order, each body's by particle id; *out_dropped (may be NULL) those
/// that did not fit (stats.contacts_dropped counts them all); valid until
/// the next step; out_events NULL when the capacity is 0. The scan runs at
/// the end of a step with live bodies only.
SPH_API sph_status sph_world_contact_events(const sph_world *w, const sph_contact_event **out_events,
                                            uint32_t *out_count, uint64_t *out_dropped);
/// The last step's entered/left events (def.contact_event_capacity > 0), in
/// body slot order; a removed body leaves none.
SPH_API sph_status sph_world_body_water_events(const sph_world *w, const sph_body_water_event **out_events,
                                               uint32_t *out_count);

/* ---- raycast and field sampling (src/sph_query.c, docs/game_features.md) */

/// What sph_world_raycast found.
typedef struct sph_raycast_hit {
    int hit;            ///< 1 if a particle was hit, else 0 (the rest is then 0)
    sph_particle_id id; ///< the particle hit first
    /// where along the segment, 0 (from) to 1 (to): the first point within
    /// radius of the particle's centre (0 when from already is)
    float fraction;
    float point[3]; ///< from + fraction (to - from), m (z 0 in 2D)
    /// the fluid surface's outward normal there: -grad c / |grad c| of the
    /// colour field c = sum_j m / rho_j W(|x - x_j|) (Mueller et al. 2003,
    /// sec. 4.4); where that gradient vanishes, the particle sphere's normal
    float normal[3];
} sph_raycast_hit;

/// The first live particle along the segment from -> to, each particle a
/// sphere of the given radius (m, > 0, <= 1e3; e.g. half the spacing, plus
/// a bullet's own radius). Ties go to the lower id. Deterministic;
/// allocates nothing. The first query after the particles moved sorts the
/// neighbour grid over them (O(n), particles unmoved); a ray then walks its
/// cells and stops after its first hit (a ray thicker than the support
/// radius, a periodic world or a very long ray scans every particle);
/// figures in docs/game_features.md. NaN/Inf: SPH_ERR_NONFINITE_INPUT; a bad radius:
/// SPH_ERR_INVALID_PARAMETER; *out is then cleared.
SPH_API sph_status sph_world_raycast(const sph_world *w, const float from[3], const float to[3], float radius,
                                     sph_raycast_hit *out);

/// The fluid at one point (sph_world_sample_field).
typedef struct sph_field_sample {
    /// kg/m^3: sum_j m W + sum_b psi_b W, the density pass's sum (Akinci et
    /// al. 2012, eq. 4) at this point
    float density;
    /// Pa and m/s: Shepard-normalised SPH interpolations sum_j (m / rho_j)
    /// A_j W / sum_j (m / rho_j) W (Monaghan 1992, sec. 2); 0 where no
    /// particle is within the support radius
    float pressure;
    float velocity[3]; ///< m/s, interpolated as pressure is
    /// the colour field sum_j (m / rho_j) W, about 1 inside the fluid
    float color_field;
    int inside;         ///< 1 when color_field >= 0.5 (the surface at c = 1/2)
    uint32_t neighbors; ///< fluid particles within the support radius
} sph_field_sample;

/// Samples the fluid at count points (dim floats each) into out[count], for
/// the buoyancy of objects that are not coupled bodies, AI and rendering.
/// Reads the particles as the last step left them (densities and pressures
/// are the last density pass's). Each point visits the grid cells around
/// it (the grid sorted as for sph_world_raycast); allocates nothing. A NaN/Inf point:
/// SPH_ERR_NONFINITE_INPUT, nothing written.
SPH_API sph_status sph_world_sample_field(const sph_world *w, uint32_t count, const float *points,
                                          sph_field_sample *out);
/// Positions of boundary samples (count*dim floats) in insertion order.
SPH_API sph_status sph_world_query_boundary(const sph_world *w, float *out_positions, uint32_t capacity,
                                            uint32_t *out_count);

/// Saves the world's particles (with ids, in their internal order), static
/// boundary samples and cumulative stats into buffer (bodies are not saved:
/// their state belongs to the host's rigid-body engine, and a load keeps the
/// world's bodies as they are): a versioned, CRC-32 checked,
/// little-endian format (src/sph_snapshot.c). With buffer NULL or capacity too
/// small: SPH_ERR_BUFFER_TOO_SMALL and *out_size = the bytes needed.
SPH_API sph_status sph_world_save(const sph_world *w, void *buffer, size_t capacity, size_t *out_size);
/// Replaces the world's particles and static boundary with a snapshot's
/// (the world's bodies stay). The world must have the same dim, kernel,
/// spacing, smoothing radius and rest density and enough capacity
/// (particle_capacity and boundary_capacity for the snapshot's particles
/// and static samples), else SPH_ERR_SNAPSHOT_MISMATCH; every other def field
/// (stiffness, gravity, effects, solver, backend...) may differ, and the
/// loaded state then steps under the loading world's. A truncated or
/// corrupted snapshot, or one holding what no world holds (NaN or Inf, a
/// coordinate beyond +-SPH_MAX_COORDINATE, a speed over 1000 *
/// SPH_MAX_SPEED, a negative simulated time), gives SPH_ERR_SNAPSHOT_CORRUPT
/// with the reason logged. The whole snapshot is checked before anything is
/// written: on any error the world is unchanged. A loaded world steps
/// bitwise like the one saved (with the same def).
SPH_API sph_status sph_world_load(sph_world *w, const void *buffer, size_t size);

/// The passes of a step, for timing. Only passes in the world's pipeline run,
/// in this order: sort, body samples, density, normals, pressure, viscosity,
/// surface tension, adhesion, body forces, integrate (the enum order is only
/// their identity). With SPH_SOLVER_DFSPH: sort, body samples, density,
/// dfsph_factor, normals, viscosity, surface tension, adhesion, body forces,
/// divergence_solve, density_solve (which also advances the particles, in
/// place of integrate). With SPH_SOLVER_PBF: pbf_predict, sort, body
/// samples, density, pbf_solve, normals, viscosity, surface tension,
/// adhesion, body forces, xsph, pbf_apply.
typedef enum sph_pass {
    SPH_PASS_SORT = 0, ///< cell hashing and counting sort
    SPH_PASS_DENSITY,  ///< density summation and EOS
    SPH_PASS_PRESSURE, ///< pressure acceleration (+ gravity)
    SPH_PASS_VISCOSITY, ///< only with SPH_EFFECT_VISCOSITY (OpenCL: summed inside the pressure kernel, 0 s here)
    SPH_PASS_INTEGRATE,       ///< time step limits, symplectic Euler, domain check
    SPH_PASS_NORMALS,         ///< scaled surface normals, only with SPH_EFFECT_SURFACE_TENSION
    SPH_PASS_SURFACE_TENSION, ///< cohesion and curvature forces
    SPH_PASS_ADHESION,        ///< fluid-solid adhesion, only with SPH_EFFECT_ADHESION
    SPH_PASS_BODY_SAMPLES,    ///< body samples to this substep's pose, re-sorted; only with bodies
    SPH_PASS_BODY_FORCES, ///< body friction on the fluid and the fluid's force on bodies; only with bodies
    /// SPH_SOLVER_DFSPH: the solver's per-particle factor alpha, and gravity
    /// as the first non-pressure acceleration
    SPH_PASS_DFSPH_FACTOR,
    /// SPH_SOLVER_DFSPH: time step limits, then the divergence-free solve (velocities)
    SPH_PASS_DIVERGENCE_SOLVE,
    /// SPH_SOLVER_DFSPH: predicted velocities, the constant-density solve,
    /// then positions, speed guard, wall collision and domain check
    SPH_PASS_DENSITY_SOLVE,
    /// the XSPH position-update velocity, only with SPH_EFFECT_XSPH
    SPH_PASS_XSPH,
    /// SPH_SOLVER_PBF: dt, gravity into v, and the predicted positions (with
    /// the displacement limit and the wall test)
    SPH_PASS_PBF_PREDICT,
    /// SPH_SOLVER_PBF: the Jacobi iterations of the density constraint, the
    /// velocity from the position change, wall collision and domain check
    SPH_PASS_PBF_SOLVE,
    /// SPH_SOLVER_PBF: the force passes' accelerations (viscosity, surface
    /// tension, adhesion, body drag: evaluated after the solve) and the XSPH
    /// blend into v, and the solve's reaction booked into the bodies
    SPH_PASS_PBF_APPLY,
    SPH_PASS_COUNT
} sph_pass;

/// Name of a pass ("sort", "density", ...).
SPH_API const char *sph_pass_name(sph_pass pass);

/// Size of the per-kernel arrays in sph_stats.
#define SPH_MAX_DEVICE_KERNELS 32

/// Figures from the last sph_world_step (cumulative where said).
typedef struct sph_stats {
    uint32_t particle_count; ///< live fluid particles
    uint32_t boundary_count; ///< boundary samples: static walls and bodies
    uint32_t body_count;     ///< live rigid bodies
    uint32_t substeps;       ///< substeps the last step took
    int substep_cap_hit;     ///< 1 if max_substeps limited the last step
    float dt_substep;        ///< the last substep's dt, s
    float dt_dropped;        ///< simulated time dropped by the cap in the last step, s
    /// max (rho - rho0) / rho0 over particles at the last substep: the
    /// compression error of a weakly compressible fluid. Particles below rho0
    /// (free surface, splashes: missing neighbours, not error) count as 0.
    float max_density_error;
    float max_speed;                ///< m/s after the last step
    float kinetic_energy;           ///< J (per metre of depth in 2D)
    float mean_neighbors;           ///< mean fluid neighbours per particle (self excluded)
    uint64_t removed_out_of_domain; ///< cumulative
    /// Cumulative particles removed after a step failed with
    /// SPH_ERR_NUMERICAL (see sph_world_step): those at fault, each named in
    /// a warning. Not kept in snapshots.
    uint64_t removed_numerical;
    uint64_t speed_clamped; ///< cumulative particle-substeps slowed by max_speed
    /// Cumulative particle-substeps whose neighbour search met the cap: a
    /// grid cell (h wide) holding more than 8 x the rest lattice's particles
    /// per cell ((h / dx)^dim rounded up: 40 in 2D, 80 in 3D at h = 2.1 dx),
    /// of which only the first that many are visited, so that particles
    /// piled up in one place cost a bounded multiple of a normal substep
    /// instead of a quadratic one (docs/numerics.md, "Piles"). Zero in any flow
    /// that is not compressed about three times over. The same on every
    /// backend.
    uint64_t neighbor_cap_hits;
    uint64_t rejected_in_boundary; ///< cumulative particles not added: they overlapped a wall
    uint64_t steps;                ///< cumulative calls of sph_world_step that succeeded
    double simulated_time;         ///< cumulative, s
    /* SPH_SOLVER_DFSPH only (zero with WCSPH). */
    /// Iterations of the constant-density solve, summed over the last step's substeps.
    uint32_t density_iterations;
    /// Iterations of the divergence-free solve, summed over the last step's substeps.
    uint32_t divergence_iterations;
    /// Solves (of either kind) in the last step that stopped at
    /// def.solver_max_iterations before reaching their tolerance.
    uint32_t solver_unconverged;
    /// Final mean predicted compression (rho* - rho0) / rho0 of the last substep's density solve.
    float density_solve_error;
    /// Final mean dt (D rho / Dt) / rho0 of the last substep's divergence solve.
    float divergence_solve_error;
    /// The factor in (0, 1] DFSPH's substep limit (max_substep_dt, CFL,
    /// force and viscous limits) is multiplied by for the next substep:
    /// it follows the solves' convergence, halved after a solve that
    /// stopped at def.solver_max_iterations (the step is then run again,
    /// solver_dt_retries) or a step that failed with NaN/Inf, x 0.9 while
    /// the density solves' running mean (half the last count, half the
    /// mean before) is over 10 iterations, x 1.05 (up to 1) while it is at
    /// most 5; never below 1/16. Over-dense starts are left alone: no
    /// halving while a particle began the substep over 5 % above rho0, no
    /// cut while one was over 100 %. Deep water takes it below 1
    /// (docs/solvers.md, "Deep water"); 1 where the solves stay short.
    float solver_dt_scale;
    /// Cumulative substeps after which solver_dt_scale was cut.
    uint64_t solver_dt_cuts;
    /// Times the last step was rolled back to its start and run again
    /// because a solve stopped at def.solver_max_iterations while
    /// solver_dt_scale could still be halved (at most 4 a step); the
    /// figures above are those of the run that was kept.
    uint32_t solver_dt_retries;
    /* SPH_SOLVER_PBF only (zero otherwise); density_iterations and
     * density_solve_error above count its constraint iterations and give the
     * mean compression left at the last substep's last iteration. */
    /// Particle-substeps whose predicted step was cut to the displacement
    /// limit (a support radius) or stopped short of a wall sample, last step.
    uint32_t displacement_limited;
    /// With def.pbf_coarse: conjugate-gradient iterations of the coarse
    /// projection, summed over the last step's substeps.
    uint32_t coarse_iterations;
    /// With def.frame_budget_ms: the substeps the budget chose for the next
    /// step (0 without a budget).
    uint32_t budget_substeps;
    /// With def.frame_budget_ms: the iterations per substep it chose (0 without).
    uint32_t budget_iterations;
    /// Wall time of the last sph_world_step, ms (every solver).
    float step_ms;
    /// Seconds spent in each pass during the last step (0 for passes not in
    /// the pipeline).
    double pass_seconds[SPH_PASS_COUNT];
    /// 1 for each pass in the world's pipeline.
    int pass_enabled[SPH_PASS_COUNT];

    /* OpenCL only (zero on other backends). pass_seconds above are then the
     * device time of each pass's kernels (profiling events), not host time;
     * the viscosity sum shares the pressure kernel's neighbour loop, so its
     * time is in SPH_PASS_PRESSURE. */
    /// Kernels (and buffer fills/copies) with a time below, in pipeline order;
    /// an effect's kernels are listed only while the effect is on.
    uint32_t device_kernel_count;
    /// Their names (static strings, e.g. "density", "scan_apply").
    const char *device_kernel_names[SPH_MAX_DEVICE_KERNELS];
    /// Device seconds each took in the last step (all substeps), from OpenCL
    /// profiling events; 0 when the queue was made without profiling.
    double device_kernel_seconds[SPH_MAX_DEVICE_KERNELS];
    /// Seconds sph_world_create spent getting this world's program: a build,
    /// or a cache hit when another world in the process built the same options.
    double program_build_seconds;
    /// 1 if that program came from the in-process cache.
    int program_from_cache;

    /// Particles whose lifetime ran out at the end of the last step
    /// (SPH_PARTICLE_DATA_LIFETIME), and their total since create.
    uint32_t expired;
    uint64_t expired_total; ///< cumulative expired
    /* Emitters and drains (docs/game_features.md). */
    uint32_t emitted;          ///< particles the emitters added at the end of the last step
    uint32_t drained;          ///< particles the drains removed at the end of the last step
    uint64_t emitted_total;    ///< cumulative emitted
    uint64_t drained_total;    ///< cumulative drained
    uint64_t emit_dropped;     ///< cumulative particles emitters dropped (blocked or at capacity)
    uint64_t events_dropped;   ///< cumulative removal events that did not fit their buffer
    uint32_t contacts;         ///< particle-body contacts at the end of the last step
    uint64_t contacts_dropped; ///< cumulative contact events that did not fit their buffer
} sph_stats;

SPH_API sph_status sph_world_get_stats(const sph_world *w, sph_stats *out_stats);

/// Particle mass in kg (derived at create, see particle_spacing).
SPH_API float sph_world_particle_mass(const sph_world *w);
/// The support radius h in use (after applying the default), m.
SPH_API float sph_world_smoothing_radius(const sph_world *w);
/// Sets gravity (m/s^2, as def.gravity: finite, |g| <= 1e4, z ignored in 2D)
/// from the next step on, e.g. to tilt a tank. Bad values give
/// SPH_ERR_NONFINITE_INPUT or SPH_ERR_INVALID_PARAMETER and leave gravity
/// as it was. An OpenCL world uploads it to the device (a failed upload:
/// SPH_ERR_BACKEND_UNAVAILABLE, gravity as it was).
SPH_API sph_status sph_world_set_gravity(sph_world *w, const float g[3]);
/// Sets def.viscosity (Pa s, as at create: finite, in [0, 1e6]) from the
/// next step on (with SPH_EFFECT_VISCOSITY; a thicker fluid takes shorter
/// substeps on WCSPH and DFSPH). Bad values: a status, viscosity unchanged.
SPH_API sph_status sph_world_set_viscosity(sph_world *w, float viscosity);
/// Sets def.surface_tension and def.adhesion (as at create: finite, in [0,
/// 1e6]) from the next step on; they act where SPH_EFFECT_SURFACE_TENSION /
/// SPH_EFFECT_ADHESION are on (sph_world_set_effects). Bad values: a
/// status, both unchanged.
SPH_API sph_status sph_world_set_surface_tension(sph_world *w, float surface_tension, float adhesion);
/// The backend the world runs on (AUTO resolved).
SPH_API sph_backend sph_world_backend(const sph_world *w);
/// The instruction set the world's passes use: "scalar" for SPH_BACKEND_SCALAR,
/// else the SIMD path's ("sse2", "avx2", "avx512", "neon", "none"). A default
/// x86-64 build has an SSE2 path and an AVX2 + FMA one and runs the second
/// where the CPU has both (the environment's SPH_SIMD_ISA=sse2 picks the
/// first). Never NULL.
SPH_API const char *sph_world_isa(const sph_world *w);
/// Bytes the world allocated (all of it at create, from its capacities); 0 for NULL.
SPH_API size_t sph_world_memory_bytes(const sph_world *w);
/// Number of live particles (0 for NULL).
SPH_API uint32_t sph_world_particle_count(const sph_world *w);

#ifdef __cplusplus
}
#endif

#endif /* SPH_H */
