/* SPDX-License-Identifier: MIT */
/* Internal declarations shared by the library's source files. Not API. */
#ifndef SPH_INTERNAL_H
#define SPH_INTERNAL_H

#include "sph.h"
#include "sph_formulas.h"

#include <stdint.h>

#define SPH_DEF_COOKIE 0x53504844u /* "SPHD" */
#define SPH_MAX_DIM 3
#define SPH_MAX_WORKERS 64 /* largest def.worker_count */

/* ---- memory (sph_alloc.c) ---- */
void *sph_mem_alloc(const sph_allocator *a, size_t size);
void sph_mem_free(const sph_allocator *a, void *ptr);

/* ---- threads (sph_tasks.c): host job system, built-in pool, or inline ---- */
typedef struct sph_tasks sph_tasks;
/* Starts def->worker_count - 1 pool threads when the def gives no job system. */
sph_status sph_tasks_create(const sph_world_def *def, const sph_allocator *a, const sph_logger *lg,
                            sph_tasks **out);
void sph_tasks_destroy(sph_tasks *t, const sph_allocator *a);
/* Runs fn over items [0, count) and returns when all have run. */
void sph_tasks_run(sph_tasks *t, sph_task_fn *fn, uint32_t count, void *ctx);

/* ---- logging (sph_log.c) ---- */
#if defined(__GNUC__)
#define SPH_PRINTF_LIKE(f, a) __attribute__((format(printf, f, a)))
#else
#define SPH_PRINTF_LIKE(f, a)
#endif
void sph_log(const sph_logger *lg, sph_log_level level, const char *fmt, ...) SPH_PRINTF_LIKE(3, 4);
/* Logs an error naming the function and returns status, for `return sph_fail(...)`. */
sph_status sph_fail(const sph_logger *lg, sph_status status, const char *func, const char *fmt, ...)
    SPH_PRINTF_LIKE(4, 5);

/* ---- timing (sph_timer.c) ---- */
double sph_seconds_now(void);

/* ---- spatial hash grid (sph_grid.c) ---- */
typedef struct sph_grid {
    int dim;
    float inv_cell;        /* 1 / cell size; cell size = support radius */
    uint32_t capacity;     /* items the arrays hold */
    uint32_t table_mask;   /* table size - 1 (power of two) */
    uint32_t hash_shift;   /* sph_hash_shift(table_mask, dim): log2 of a hash tile's side */
    uint32_t *cell_start;  /* table size + 1: bucket b holds sorted items [start[b], start[b+1]) */
    sph_i32 *cell;         /* capacity * 3: true cell coordinates of each sorted item */
    sph_i32 *cell_scratch; /* capacity * 3: unsorted coordinates during a build */
    uint32_t *bucket;      /* capacity: bucket of each unsorted item during a build */
    uint32_t *perm;        /* capacity: sorted position k holds unsorted item perm[k] */
    /* The neighbour loops visit only the first cell_cap items of a cell, in
     * sorted order (UINT32_MAX, the default: all; the fluid grid's is
     * sph_cell_cap). */
    uint32_t cell_cap;
    /* Periodic axes (sph_grid_set_periodic; all zero without any): cells
     * along one are numbered 0 .. ncell-1 from origin and wrap around. */
    int periodic;         /* any axis periodic: the neighbour loops take the wrapping path */
    sph_i32 ncell[3];     /* cells along a periodic axis, 0 along the others */
    float origin[3];      /* domain_min along a periodic axis */
    float period[3];      /* L = domain_max - domain_min along a periodic axis, 0 along the others */
    float half_period[3]; /* L / 2 along a periodic axis, FLT_MAX along the others */
} sph_grid;

/* Most cells along a periodic axis (sph_def_validate refuses longer periods). */
#define SPH_PERIODIC_MAX_CELLS 1048576.0f /* 2^20 */

sph_status sph_grid_init(sph_grid *g, const sph_allocator *a, int dim, float cell_size, uint32_t capacity);
void sph_grid_free(sph_grid *g, const sph_allocator *a);
/* Cells along a periodic axis of length span with cells of 1 / inv_cell:
 * floor(span * inv_cell), the last cell taking the remainder. */
float sph_grid_periodic_cells(float span, float inv_cell);
/* Makes the def's periodic axes wrap (call after sph_grid_init; the def is
 * validated, so every periodic axis has 3 to 2^20 cells). */
void sph_grid_set_periodic(sph_grid *g, const sph_world_def *def);
/* Counting sort of n points (dim floats each) by bucket; fills perm and the
 * sorted cell coordinates. No per-cell cap, no allocation. */
void sph_grid_build(sph_grid *g, const float *x, uint32_t n);
/* The three parts of sph_grid_build, for callers that run the first and
 * the last on several threads: cells and buckets of items [i0, i1)
 * (independent per item); the counting sort of all n, which fills
 * cell_start and perm; the sorted cell coordinates of sorted items [k0, k1)
 * (independent per item, after the sort). */
void sph_grid_build_cells(sph_grid *g, const float *x, uint32_t i0, uint32_t i1);
void sph_grid_build_sort(sph_grid *g, uint32_t n);
void sph_grid_sorted_cells(sph_grid *g, uint32_t k0, uint32_t k1);
/* Cell coordinates of a point, clamped so integer conversion never overflows;
 * along a periodic axis the point is first wrapped into the period. */
void sph_grid_cell_of(const sph_grid *g, const float *p, sph_i32 out_cell[3]);
/* Whether any item may lie in the box [lo, hi] (1 also on periodic grids
 * and for boxes over 64 cells: a cheap conservative test; 0 is exact). */
int sph_grid_any_in_box(const sph_grid *g, const float *lo, const float *hi);
/* Wraps a periodic point into [origin, origin + L) on every periodic axis
 * (other axes untouched). */
void sph_grid_wrap_point(const sph_grid *g, float *p);

/* A neighbouring cell coordinate along axis a, wrapped on a periodic axis
 * (c is at most one cell outside 0 .. ncell-1: the stencil's reach). */
static inline sph_i32 sph_grid_wrap_cell(const sph_grid *g, int a, sph_i32 c)
{
    const sph_i32 n = g->ncell[a];
    if (n == 0) return c;
    return c < 0 ? c + n : (c >= n ? c - n : c);
}
/* sph_min_image and sph_wrap_offset (periodic axes): src/sph_formulas.h. */

/* The neighbour cap (issue 26, item 4). Particles piled into one cell (20k
 * spawned at a point, 100k in one cell) made every neighbour loop
 * quadratic: one substep of 20k at a point took 3.4 s (OpenCL) to 12 s
 * (scalar, SIMD), 100k in a cell ran past 60 s. So the neighbour loops
 * visit at most the first sph_cell_cap particles of a cell (in sorted
 * order, the cell's own: hash collisions do not count), which bounds a
 * particle's cost at 3^dim times that whatever the arrangement. The cap is
 * SPH_CELL_CAP_FACTOR times the rest lattice's particles per cell, (h /
 * dx)^dim rounded up (5 in 2D, 10 in 3D at h = 2.1 dx, against at most 9
 * and 27 lattice points a cell holds), so the fluid must be compressed
 * about three times over, far beyond what any of the solvers lets through,
 * before it bites; sph_stats.neighbor_cap_hits counts the particle-substeps
 * it did. In a capped cell only its first particles interact (the rest see
 * them, not each other, and a particle left out of its own cell still
 * counts its own density term): a crude answer to a state that has no good
 * one, whose pressure pushes the pile apart until the cap no longer bites.
 * Measured after it (2D, 20k particles at random in one cell, one substep,
 * the machine shared): 76-89 ms scalar, 68-69 ms SIMD (its lists overflow:
 * the scalar pass), 38 ms OpenCL (PoCL), against 15-16 and 7 ms for a 20k
 * dam break on scalar and SIMD; the quadratic loops took 8.1 s (scalar,
 * SIMD) and 3.6 s (OpenCL); 100k in one cell 0.35-0.4 s. The first 1/60 s
 * frame of that pile bursts at the speed guard, 180 substeps of 4-9 times
 * a normal one's cost (20-25 s against 1-1.5 s); a pile at one point is
 * laid out before it can burst (sph_world_add_particles,
 * src/sph_particles.c). */
#define SPH_CELL_CAP_FACTOR 8u
uint32_t sph_cell_cap(int dim, float h, float dx);

/* Visits every item j of grid g within distance sqrt(r2max) of point p,
 * of the first g->cell_cap items of each cell (sph_cell_cap).
 * Written as a macro so the inner loop inlines in every pass; BODY sees
 * `j` (sorted index), `dx[3]` (p - x_j, the nearest periodic image) and
 * `r2`. The loop is spelled out twice, without and with the periodic wrap,
 * and chosen once per query point, so a world without periodic axes pays
 * one well-predicted branch per query and nothing per neighbour. */
#define SPH_FOR_NEIGHBORS(g, xs, p, r2max, BODY)                                                             \
    do {                                                                                                     \
        int sph_capped_ = 0;                                                                                 \
        SPH_FOR_NEIGHBORS_CAPPED(g, xs, p, r2max, sph_capped_, BODY);                                        \
        (void)sph_capped_;                                                                                   \
    } while (0)
/* SPH_FOR_NEIGHBORS that also sets the int `capped` to 1 when a cell it
 * visited held more than the cap (the density passes count them). */
#define SPH_FOR_NEIGHBORS_CAPPED(g, xs, p, r2max, capped, BODY)                                              \
    do {                                                                                                     \
        const sph_grid *g_ = (g);                                                                            \
        if (!g_->periodic)                                                                                   \
            SPH_NEIGHBORS_LOOP_(g_, xs, p, r2max, 0, capped, BODY);                                          \
        else                                                                                                 \
            SPH_NEIGHBORS_LOOP_(g_, xs, p, r2max, 1, capped, BODY);                                          \
    } while (0)

/* One version of the loop of SPH_FOR_NEIGHBORS; PER_ is the constant 0 or 1. */
#define SPH_NEIGHBORS_LOOP_(g_, xs, p, r2max, PER_, capped, BODY)                                            \
    do {                                                                                                     \
        const int dim_ = g_->dim == 3 ? 3 : 2;                                                               \
        sph_i32 c_[3];                                                                                       \
        sph_grid_cell_of(g_, (p), c_);                                                                       \
        const int zr_ = dim_ == 3 ? 1 : 0;                                                                   \
        for (int oz_ = -zr_; oz_ <= zr_; ++oz_)                                                              \
            for (int oy_ = -1; oy_ <= 1; ++oy_)                                                              \
                for (int ox_ = -1; ox_ <= 1; ++ox_) {                                                        \
                    sph_i32 nx_ = c_[0] + ox_, ny_ = c_[1] + oy_, nz_ = c_[2] + oz_;                         \
                    if (PER_) {                                                                              \
                        nx_ = sph_grid_wrap_cell(g_, 0, nx_);                                                \
                        ny_ = sph_grid_wrap_cell(g_, 1, ny_);                                                \
                        nz_ = sph_grid_wrap_cell(g_, 2, nz_);                                                \
                    }                                                                                        \
                    const sph_u32 b_ = sph_cell_hash_sh(nx_, ny_, nz_, g_->table_mask, g_->hash_shift);      \
                    const uint32_t e_ = g_->cell_start[b_ + 1];                                              \
                    uint32_t left_ = g_->cell_cap;                                                           \
                    for (uint32_t j = g_->cell_start[b_]; j < e_; ++j) {                                     \
                        const sph_i32 *cj_ = g_->cell + 3 * j;                                               \
                        if (cj_[0] != nx_ || cj_[1] != ny_ || cj_[2] != nz_) continue;                       \
                        if (left_-- == 0) {                                                                  \
                            (capped) = 1;                                                                    \
                            break;                                                                           \
                        }                                                                                    \
                        float dx[3] = {0.0f, 0.0f, 0.0f};                                                    \
                        float r2 = 0.0f;                                                                     \
                        for (int d_ = 0; d_ < dim_; ++d_) {                                                  \
                            dx[d_] = (p)[d_] - (xs)[dim_ * j + d_];                                          \
                            if (PER_) dx[d_] = sph_min_image(dx[d_], g_->period[d_], g_->half_period[d_]);   \
                            r2 += dx[d_] * dx[d_];                                                           \
                        }                                                                                    \
                        if (r2 >= (r2max)) continue;                                                         \
                        BODY                                                                                 \
                    }                                                                                        \
                }                                                                                            \
    } while (0)

/* Every effect bit there is (SPH_EFFECT_ALL is the force effects only). */
#define SPH_EFFECTS_KNOWN ((uint32_t)(SPH_EFFECT_ALL | SPH_EFFECT_XSPH))

/* ---- the world ---- */

/* Per-substep figures a pass reports. */
typedef struct sph_substep_info {
    float max_density_error;
    float max_speed;
    float max_accel;
    uint64_t neighbor_pairs;
    int nonfinite;                 /* a NaN/Inf appeared: the step rolls back */
    uint32_t speed_clamped;        /* particles whose speed the guard clamped */
    uint32_t neighbor_capped;      /* particles whose density pass met a cell over the cap */
    uint32_t displacement_limited; /* SPH_SOLVER_PBF: predicted steps cut (sph_pbf.c) */
    /* SPH_SOLVER_DFSPH (sph_dfsph.c) */
    uint32_t density_iterations, divergence_iterations;
    uint32_t unconverged; /* solves that stopped at the iteration cap */
    float density_solve_error, divergence_solve_error;
    uint32_t coarse_iterations; /* SPH_SOLVER_PBF with def.pbf_coarse: the projection's CG iterations */
} sph_substep_info;

typedef void (*sph_pass_fn)(sph_world *w, sph_substep_info *info);

/* Fields a backend may have to copy back to the host arrays before a query. */
enum {
    SPH_FIELD_X = 1u << 0,
    SPH_FIELD_V = 1u << 1,
    SPH_FIELD_RHO = 1u << 2,
    SPH_FIELD_P = 1u << 3,
    SPH_FIELD_ALL = 0xFu
};

/* A compute path. Every backend reads and writes the world's host arrays
 * through these hooks; a backend whose data lives elsewhere (OpenCL) keeps
 * them in sync. Hooks left NULL mean "nothing to do" and passes left NULL
 * run the scalar reference pass (sph_backend.c resolves them). */
typedef struct sph_backend_impl {
    sph_backend kind;
    const char *name;
    const char *isa; /* instruction set of its passes; NULL = "scalar" */
    /* Whether this path can run here; on failure logs why and returns a status. */
    sph_status (*probe)(const sph_world_def *def, const sph_logger *lg);
    /* Allocates per-world state in w->backend_state (all memory at create). */
    sph_status (*create)(sph_world *w);
    void (*destroy)(sph_world *w);
    /* Host arrays changed outside a step (particles or boundary added/removed). */
    void (*host_changed)(sph_world *w);
    /* Copy `fields` (SPH_FIELD_*) of the live particles into the host arrays. */
    void (*sync_to_host)(const sph_world *w, unsigned fields);
    sph_pass_fn passes[SPH_PASS_COUNT];
    /* Rollback: save the state at the start of a step and restore it after a
     * NaN (w->n included). NULL: the driver copies the host arrays. */
    void (*save_state)(sph_world *w);
    void (*restore_state)(sph_world *w);
    /* End of a step: fill w->stats.kinetic_energy and max_speed (and any
     * backend figures). NULL: the driver computes them from the host v. */
    void (*finish_step)(sph_world *w);
    /* The effects bitmask changed (w->def.effects is already the new one):
     * rebuild whatever depends on it. On failure the caller restores the old
     * mask and calls it again. */
    sph_status (*effects_changed)(sph_world *w);
    /* Boundary samples moved or were re-sorted (bodies, each substep); the
     * particles did not change. NULL: host_changed is called instead. */
    void (*boundary_moved)(sph_world *w);
    /* Def fields a setter changed between steps (def.gravity): upload what
     * depends on them. NULL: the passes read w->def each substep. */
    sph_status (*params_changed)(sph_world *w);
} sph_backend_impl;

/* The frame solver's coarse projection grid (sph_pbf_coarse.c), allocated
 * at create with def.pbf_coarse only, laid anew each substep over the
 * fluid's bounding box. */
typedef struct sph_pbf_coarse {
    uint32_t dense_cap, compact_cap; /* cells of the dense grid; fluid cells */
    float *phi;                      /* dense: the potential (the compression sums while assembling) */
    float *phi_prev;                 /* dense: the last substep's, by its grid (the warm start) */
    float *grad;                     /* dense * dim: phi's gradient at each cell's lower face per axis */
    uint8_t *flag;                   /* dense: fluid, samples */
    uint8_t *clear;                  /* dense: cells (Chebyshev) to the nearest sample cell or the edge */
    int32_t *index;                  /* dense: compact index of a fluid cell, -1 otherwise */
    uint32_t *cells;                 /* compact: the dense cell */
    int32_t *nbr;                    /* compact * 2 dim: neighbour (>= 0), -1 free surface, -2 closed */
    float *work;                     /* compact * 7: diagonal, b, r, z, p, phi, MIC(0) factor */
    float origin[3], cell, inv_cell; /* origin = base * cell */
    int32_t base[3], n[3];
    uint32_t total, nfluid;
    int32_t prev_base[3], prev_n[3]; /* the last substep's grid */
    float prev_cell, prev_dt;
    float spacings; /* the cell size in spacings, 2 or 3 (COARSE_CELL_FINE, lay_grid) */
    int prev_valid;
    int skipped; /* this substep's projection could not run (bodies, periodic axes, spread) */
    float relax; /* the share of the move this substep applies (def.pbf_coarse, faded for short substeps) */
    float to_pressure;   /* phi_prev to the pressure its move stands for, -rho0 relax / dt^2; 0: none */
    int clear_valid;     /* clear[] describes the current samples (sph_pbf_wall_clear) */
    uint32_t iterations; /* the last solve's CG iterations */
    double step_seconds; /* this step's time in sph_pbf_coarse_solve (the budget's per-substep cost) */
} sph_pbf_coarse;

struct sph_world {
    sph_world_def def;        /* as given, with defaults resolved */
    sph_allocator alloc;      /* counts bytes into mem_bytes, then calls user_alloc */
    sph_allocator user_alloc; /* the def's allocator */
    size_t mem_bytes;
    sph_logger log;
    int dim;
    float h, dx, mass, rho0, eos_stiff, nu;
    float c0;            /* speed of sound: sqrt(k) (linear EOS) or the def's (Tait) */
    float max_speed;     /* speed guard, m/s */
    float contact_stiff; /* wall contact stiffness, m^2/s^2 (= c0^2) */
    sph_kernel_coeffs kern;
    sph_backend backend;          /* resolved kind (AUTO never stays) */
    const sph_backend_impl *impl; /* its hooks and passes */
    void *backend_state;          /* owned by impl */

    /* fluid, structure of arrays, sorted by cell after each sort pass */
    uint32_t n, cap;
    float *x, *v, *a;    /* cap * dim */
    float *rho, *p;      /* cap */
    float *normals;      /* cap * dim, made at create (set_effects never allocates) */
    float *xsph;         /* cap * dim, as normals: the XSPH pass's velocity blend */
    sph_particle_id *id; /* cap */
    float *scratch_vec;  /* cap * dim, for reordering */
    sph_particle_id *scratch_id;
    /* id order: rank_id ascending, rank_slot[r] = slot of the r-th id */
    sph_particle_id *rank_id;
    uint32_t *rank_slot;
    uint32_t *slot_map; /* cap: old slot -> new slot (sort) or UINT32_MAX (removal) */
    /* cap: 1 if a boundary sample was within h of the particle in this
     * substep's density pass; lets the wall collision skip its search
     * (sph_integrate_particle) */
    uint8_t *near_wall;
    sph_particle_id next_id;
    sph_grid grid;
    /* game data by rank (id order, so sorts never move it), made at create
     * per def.particle_data, NULL otherwise (src/sph_particle_data.c) */
    uint32_t *pd_user, *pd_color;
    double *pd_expire;   /* simulated time at which the particle expires; INFINITY = never */
    int pd_any_lifetime; /* some particle was given a finite lifetime */

    /* emitters, drains and removal events (src/sph_emitter.c): the slot
     * tables and the event buffer are made at create (def.emitter_capacity,
     * drain_capacity, removal_event_capacity), an emitter's spots when it
     * is added; the step allocates nothing */
    struct sph_emitter_slot *emitters;
    struct sph_drain_slot *drains;
    uint32_t emitter_live, drain_live;
    uint32_t *em_scratch;          /* cap words: slots near an emitter (made at the first add) */
    sph_removal_event *events;     /* def.removal_event_capacity of them */
    uint32_t event_count;          /* this step's */
    uint64_t events_step_dropped;  /* this step's */
    uint32_t ev_reason, ev_source; /* what sph_particles_compact records now (0: nothing) */
    int emit_cap_warned;
    /* w->grid was sorted over the current positions by a query
     * (src/sph_query.c); cleared whenever positions change */
    int qgrid_valid;
    /* particle-body contacts (src/sph_contacts.c), made at create when
     * def.contact_event_capacity > 0 */
    sph_contact_event *contacts;
    float *contact_weight; /* contact_event_capacity */
    uint32_t contact_count;
    uint64_t contacts_step_dropped;
    sph_body_water_event *water_events; /* body_capacity */
    uint32_t water_count;
    uint32_t
        *body_wet; /* body_capacity: the slot's body id if it touched fluid at the last step's end, else 0 */

    /* boundary samples (Akinci et al. 2012): the static ones [0, nb_static)
     * in insertion order, then every body's samples at its pose this
     * substep. Passes see only the sorted arrays, so static walls and
     * bodies go through the same code on every backend. */
    uint32_t nb, bcap; /* all samples; capacity = static + body samples */
    uint32_t nb_static, bcap_static;
    float *bx_insert;        /* bcap * dim, in insertion order (queries) */
    float *bx;               /* bcap * dim, sorted by cell */
    float *bpsi_insert;      /* bcap: psi_b = rho0 V_b, from the sample's own group */
    float *bpsi;             /* bcap, sorted */
    float *bbeta_insert;     /* bcap, adhesion factor per sample, insertion order */
    float *bbeta;            /* bcap, sorted */
    float *bv_insert;        /* bcap * dim: sample velocity (0 for static samples) */
    float *bv;               /* bcap * dim, sorted */
    int32_t *bbody_insert;   /* bcap: body slot of the sample, -1 for static */
    int32_t *bbody;          /* bcap, sorted */
    float boundary_adhesion; /* factor for samples added next */
    sph_grid bgrid;

    /* rigid bodies (sph_body.c): slots [0, body_cap), samples in body space */
    struct sph_body *bodies;
    uint32_t body_cap, body_live;
    uint32_t nbs, bscap; /* body samples in use / capacity */
    float *bs_local;     /* bscap * dim: body-space positions, grouped by body */
    float body_vmax2;    /* largest squared sample speed: the CFL sees bodies too */

    /* SPH_SOLVER_DFSPH scratch (cap each, allocated at create only for that
     * solver, recomputed every substep: nothing here outlives a substep, so
     * snapshots and rollback need none of it; what the solver carries from
     * one substep to the next, its pressure (the warm start), is w->p, which
     * the sorts, snapshots and rollback already keep) */
    float *dfsph_factor; /* 1 / (|sum_j m grad W_ij + sum_b psi_b grad W_ib|^2 + sum_j |m grad W_ij|^2) */
    float *dfsph_src;    /* the solve's source: rho* - rho0, or D rho / Dt (clamped >= 0) */
    float *dfsph_k;      /* change of kappa_i / rho_i this iteration (a p / rho^2, m^5 kg^-1 s^-2) */
    float *dfsph_ksum;   /* the density solve's kappa_i / rho_i so far (warm start + iterations) */
    float *dfsph_bforce; /* bcap * dim where body_cap > 0: each sample's reaction summed over the solves */

    /* SPH_SOLVER_PBF (sph_pbf.c): scratch allocated at create only for that
     * solver, recomputed every substep (snapshots and rollback need none) */
    float *pbf_x0;     /* cap * dim: the positions the sort and density pass saw */
    float *pbf_lambda; /* cap: the constraint's accumulated multiplier lambda_i */
    float *pbf_dl;     /* cap: its change in the current iteration */
    float *pbf_lprev;  /* cap, with def.pbf_chebyshev only: the multipliers two iterations back */
    float pbf_omega;   /* the current iteration's Chebyshev weight (1: plain Jacobi) */
    float pbf_denom0;  /* the rest lattice's sum_k |grad_k C_i|^2 */
    float pbf_eps, pbf_scorr_k, pbf_scorr_inv_w; /* relaxation, s_corr's k and 1 / W(0.2 h) */
    float pbf_amax;        /* the last substep's largest force-pass acceleration, m/s^2 */
    sph_pbf_coarse coarse; /* with def.pbf_coarse (sph_pbf_coarse.c) */
    float visc_lap0;       /* the rest lattice's sum_j V L(r_ij): explicit viscosity's stability */
    float visc_scale;      /* factor on def.viscosity this substep (1 except under PBF's cap) */
    /* def.frame_budget_ms: what the budget chose for the next steps (0 = the def's) */
    uint32_t budget_substeps, budget_iterations;
    double budget_base_s, budget_iter_s; /* smoothed cost of a substep without / of one iteration */
    double pbf_iter_seconds; /* this step's time in the Jacobi iterations (scalar, SIMD; 0: not timed) */
    int cap_warned;          /* the substep cap's warning was logged once */
    /* SPH_SOLVER_DFSPH: the factor on its substep limit that follows the
     * solves' convergence (sph_dfsph_adapt_dt), in [SPH_DFSPH_DT_SCALE_MIN, 1];
     * 1 at create; kept in snapshots (version 3) */
    float dfsph_dt_scale;
    uint64_t dfsph_dt_cuts; /* cumulative substeps after which it was cut */
    float dfsph_iter_avg;   /* running mean of its density solves' iterations */
    int dfsph_dt_warned;    /* its info line was logged once */

    /* the step pipeline, composed from the effects at create */
    sph_pass_fn passes[SPH_PASS_COUNT];
    sph_pass pass_ids[SPH_PASS_COUNT];
    int pass_count;

    /* substep plan the integrate pass reads and updates */
    float step_remaining;   /* s of the caller's dt still to simulate */
    uint32_t substeps_left; /* substeps the cap still allows */
    float substep_dt;       /* dt the last integrate pass took */

    /* rollback copy of the state at the start of a step */
    float *save_x, *save_v, *save_rho, *save_p;
    sph_particle_id *save_id, *save_rank_id;
    uint32_t *save_rank_slot;
    uint32_t *save_pd_user, *save_pd_color; /* with their pd_ arrays only */
    double *save_pd_expire;
    uint32_t save_n;
    sph_particle_id save_next_id;

    sph_stats stats;
};

/* The dimension as a loop bound that provably stays within float[3]. */
static inline size_t sph_dim(const sph_world *w) { return w->dim == 3 ? 3u : 2u; }

/* The end of every integrate pass: wraps x (a particle's position) into the
 * period along periodic axes, then returns whether it is inside the domain
 * (closed, as sph_world_add_particles checks it) on the others; a particle
 * outside is removed by the caller. */
static inline int sph_domain_keep(const sph_world *w, float *x)
{
    const size_t d = sph_dim(w);
    if (w->grid.periodic) sph_grid_wrap_point(&w->grid, x);
    int inside = 1;
    for (size_t k = 0; k < d; ++k) inside &= (x[k] >= w->def.domain_min[k]) & (x[k] <= w->def.domain_max[k]);
    return inside;
}

/* sph_def.c */
sph_status sph_def_validate(const sph_world_def *def, const sph_logger *lg);
/* A copy of *in with its quality preset's knobs written in (warning about
 * knobs the caller had changed); refuses an unknown quality. */
sph_status sph_def_resolve_quality(const sph_world_def *in, sph_world_def *out, const sph_logger *lg);
float sph_def_resolved_h(const sph_world_def *def);

/* sph_particles.c */
int sph_all_finite(const float *v, size_t count);
/* Removes the slots marked UINT32_MAX in w->slot_map (others must hold 0),
 * keeping slot and id order; returns how many were removed. */
uint32_t sph_particles_compact(sph_world *w);
/* Binary search of a live id; returns its rank or UINT32_MAX. */
uint32_t sph_particles_rank_of_id(const sph_world *w, sph_particle_id id);
/* Reorders the particle arrays by w->grid.perm and keeps the id order valid. */
void sph_particles_apply_sort(sph_world *w);

/* sph_particle_data.c: the per-particle game data (by rank) */
sph_status sph_pd_alloc(sph_world *w);
void sph_pd_free(sph_world *w);
/* Checks attrs (count values) against the world's arrays; fn names the caller. */
sph_status sph_pd_validate(const sph_world *w, const char *fn, uint32_t count,
                           const sph_particle_attrs *attrs);
/* Rank r gets attrs' i-th values (the defaults where attrs or an array is NULL). */
void sph_pd_init(sph_world *w, uint32_t r, const sph_particle_attrs *attrs, uint32_t i);
/* End of a step: removes the particles whose lifetime has run out (in id
 * order, through sph_particles_compact); returns how many. */
uint32_t sph_pd_expire(sph_world *w);
/* Rank `to` takes rank `from`'s data (compaction, to <= from). */
static inline void sph_pd_move(sph_world *w, uint32_t to, uint32_t from)
{
    if (w->pd_user) w->pd_user[to] = w->pd_user[from];
    if (w->pd_color) w->pd_color[to] = w->pd_color[from];
    if (w->pd_expire) w->pd_expire[to] = w->pd_expire[from];
}

/* sph_emitter.c */
sph_status sph_emitters_alloc(sph_world *w);
void sph_emitters_free(sph_world *w);
/* Records one removal event (id order is the caller's) at slot s, rank r. */
void sph_event_record(sph_world *w, uint32_t r, uint32_t s);
/* The end of a step: expiry, drains, emitters, in that order. */
void sph_game_end_step(sph_world *w, double step_time);
/* Whether a point lies within 3/4 spacing of a boundary sample (sph_particles.c). */
int sph_particles_overlaps_boundary(const sph_world *w, const float *p);
/* sph_world_add_particles_ex without the logging of wall rejections when quiet. */
sph_status sph_particles_add(sph_world *w, const char *fn, uint32_t count, const float *positions,
                             const float *velocities, const sph_particle_attrs *attrs,
                             sph_particle_id *out_first_id, uint32_t *out_added);

/* sph_query.c: sorts w->grid over the current positions unless it is */
void sph_query_grid(const sph_world *w);
/* sph_contacts.c */
sph_status sph_contacts_alloc(sph_world *w);
void sph_contacts_free(sph_world *w);
void sph_contacts_end_step(sph_world *w);
/* A body's public id (sph_body.c) */
sph_body_id sph_body_public_id(const sph_world *w, uint32_t slot);

/* sph_boundary.c */
/* Static samples changed: recomputes their volumes, then sorts all samples. */
void sph_boundary_rebuild(sph_world *w);
/* Sorts all samples (static and bodies) by cell into the arrays passes read
 * and tells the backend; volumes are not recomputed. */
void sph_boundary_sort(sph_world *w, int moved_only);
/* Akinci volumes psi = rho0 / sum_k W(x_b - x_k), capped at the lattice
 * volume, over the `count` samples at x (one group: the static walls or one
 * body); uses w->bgrid as scratch, so sph_boundary_sort must follow. */
void sph_boundary_volumes(sph_world *w, const float *x, uint32_t count, float *out_psi);
/* Moves the body samples' block of the insertion arrays so it starts at
 * new_static (static samples were added or replaced). */
void sph_boundary_shift_bodies(sph_world *w, uint32_t new_static);

/* sph_body.c / sph_body_passes.c: rigid bodies */
typedef struct sph_body {
    uint32_t generation; /* bumped at removal: stale ids are refused */
    int live;
    uint32_t first, count;                    /* samples [first, first + count) of bs_local */
    float pos[3], rot[4];                     /* pose now (2D: rot[0] = angle; 3D: quaternion x,y,z,w) */
    float lin[3], ang[3];                     /* velocity (2D: ang[0] = omega) */
    float pos0[3], rot0[4], lin0[3], ang0[3]; /* at the start of the step: rollback */
    float mass, inertia[3], gravity_scale;    /* mass 0: kinematic */
    float sub_force[3], sub_torque[3];        /* fluid on body, this substep */
    double impulse[3], ang_impulse[3];        /* summed force*dt over this step */
    float force[3], torque[3];                /* the last step's averages */
    float friction, adhesion;
    float radius; /* largest |sample| in body space, for the speed bound */
} sph_body;
sph_status sph_bodies_alloc(sph_world *w);
/* A body-space point placed by a pose; the body's velocity at offset r from
 * its origin. */
void sph_body_place(const sph_world *w, const float pos[3], const float rot[4], const float *local,
                    float out[3]);
void sph_body_point_velocity(const sph_world *w, const sph_body *b, const float r[3], float out[3]);
/* Every body's samples (insertion arrays) at its pose and velocity now. */
void sph_bodies_place_samples(sph_world *w);
void sph_bodies_free(sph_world *w);
/* Step driver hooks: before the first substep, after each, at the end, and
 * when a step is rolled back. */
void sph_bodies_begin_step(sph_world *w);
void sph_bodies_end_substep(sph_world *w, float dt);
void sph_bodies_end_step(sph_world *w, float simulated);
void sph_bodies_rollback(sph_world *w);
/* Passes: samples to this substep's pose, and the coupling forces. */
void sph_pass_body_samples(sph_world *w, sph_substep_info *info);
void sph_pass_body_forces(sph_world *w, sph_substep_info *info);
/* Shared by every backend's body-forces pass: zero each body's substep force
 * and torque, then add sample b's force f (the fluid's on it) and its
 * torque about the body origin; callers go through the samples in sorted
 * order, so the sums are deterministic and alike on every backend. */
void sph_bodies_clear_forces(sph_world *w);
void sph_body_add_sample_force(sph_world *w, uint32_t b, const float f[3]);
/* The DFSPH / PBF solves' per-sample reaction sums (w->dfsph_bforce) into
 * the bodies, samples in sorted order (sph_body_passes.c). */
void sph_bodies_book_reaction(sph_world *w);
/* Body-space shapes to samples (sph_body_shapes.c): writes at most `cap`
 * samples (dim floats each) to out and sets *count to the number needed,
 * except that generation stops once it passes `stop` (then *count is just
 * over stop: the shape does not fit). A shape reaching past 1e6 spacings is
 * SPH_ERR_INVALID_PARAMETER. */
sph_status sph_body_shape_samples(const sph_world *w, const sph_body_def *def, float *out, uint32_t cap,
                                  uint32_t *count, uint32_t stop);

/* The fluid-boundary terms, one place for every pass that needs them
 * (x_ib = x_i - x_b, r = |x_ib|): each returns s with a_i += s x_ib. */
/* Pressure of Akinci et al. 2012, eq. 10, plus the contact guard (the math
 * is in sph_formulas.h, shared with the OpenCL kernels). */
static inline float sph_boundary_pressure_s(const sph_world *w, float psi_b, float pi_term, float r)
{
    return sph_boundary_pressure_factor(&w->kern, psi_b, pi_term, r, w->dx, w->contact_stiff);
}
/* Adhesion of Akinci, Akinci & Teschner 2013 (ACM TOG 32(6)), eq. 7. */
static inline float sph_boundary_adhesion_s(const sph_world *w, float beta_b, float psi_b, float r)
{
    return sph_boundary_adhesion_factor(w->def.adhesion, beta_b, psi_b, w->dim, w->h, r);
}

/* sph_passes_scalar.c: the reference passes */
void sph_pass_sort(sph_world *w, sph_substep_info *info);
void sph_pass_density(sph_world *w, sph_substep_info *info);
void sph_pass_pressure(sph_world *w, sph_substep_info *info);
void sph_pass_viscosity(sph_world *w, sph_substep_info *info);
void sph_pass_integrate(sph_world *w, sph_substep_info *info);
void sph_pass_normals(sph_world *w, sph_substep_info *info);
void sph_pass_surface_tension(sph_world *w, sph_substep_info *info);
void sph_pass_adhesion(sph_world *w, sph_substep_info *info);
/* sph_xsph.c */
void sph_pass_xsph(sph_world *w, sph_substep_info *info);
/* sph_passes_surface.c: one particle of those three passes, for the SIMD
 * path's particles whose neighbour list overflowed. Component k of the
 * normal n_j is w->normals[k * axis + j * item]: (1, dim) is the scalar
 * passes' interleaved layout, (cap, 1) the SIMD path's one array per axis. */
void sph_normals_one(sph_world *w, uint32_t i, size_t axis, size_t item);
void sph_surface_tension_one(sph_world *w, uint32_t i, size_t axis, size_t item);
void sph_adhesion_one(sph_world *w, uint32_t i);

/* sph_dfsph.c: the DFSPH solver's reference passes (Bender & Koschier 2015) */
void sph_pass_dfsph_factor(sph_world *w, sph_substep_info *info);
void sph_pass_divergence_solve(sph_world *w, sph_substep_info *info);
void sph_pass_density_solve(sph_world *w, sph_substep_info *info);

/* sph_pbf.c: the PBF solver's reference passes (Macklin & Mueller 2013) */
/* How far def.frame_budget_ms may stretch the flow's Courant number
 * (def.pbf_courant): under a budget the substeps are the budget's, and a
 * predicted move is cut (v slowed to match, counted in
 * stats.displacement_limited) at this many times pbf_courant spacings
 * instead of pbf_courant (sph_pbf_max_step). */
#define SPH_PBF_BUDGET_COURANT_STRETCH 4.0f
float sph_pbf_max_step(const sph_world *w);
void sph_pbf_init(sph_world *w);
uint32_t sph_pbf_iterations(const sph_world *w);
int sph_pbf_force_limited(const sph_world *w);
/* This substep's dt from the largest squared speed (sets w->substep_dt and
 * the viscosity cap w->visc_scale). */
float sph_pbf_substep_dt(sph_world *w, float vmax2);
int sph_pbf_predict_particle(const sph_world *w, float *x, float *v, float dt, int dim, int near_wall);
void sph_pbf_solve_begin(sph_world *w);
int sph_pbf_warm_lambda(sph_world *w, uint32_t i0, uint32_t i1);
float sph_pbf_correction_cap(const sph_world *w, float inv_dt);
uint32_t sph_pbf_apply_dp(sph_world *w, uint32_t i0, uint32_t i1, float inv_dt);
sph_status sph_pbf_coarse_alloc(sph_world *w);
void sph_pbf_coarse_free(sph_world *w);
/* The coarse projection of this substep's compression (w->rho at w->x):
 * solve lays the grid and solves for the potential (0: nothing to move);
 * displace writes particles [i0, i1)'s moves into w->a, or with add adds
 * them to what a holds (the warm start's correction from the same
 * positions; the caller applies them as the solve's, sph_pbf_apply_dp). */
int sph_pbf_coarse_solve(sph_world *w);
/* Whether the projection can run in this world (PBF with def.pbf_coarse,
 * no live bodies, no periodic axes): PBF's substeps may then be a frame. */
int sph_pbf_coarse_usable(const sph_world *w);
void sph_pbf_coarse_displace(sph_world *w, uint32_t i0, uint32_t i1, int add);
/* The pressure the last substep's coarse move stands for at x (Pa; 0
 * where it did not run): what PBF reports beside the multipliers' share,
 * w->p (sph_world_query, sph_world_sample_field). */
float sph_pbf_coarse_pressure(const sph_world *w, const float *x);
/* Whether a move of length sqrt(len2) from x stays farther than reach from
 * every boundary sample, by the coarse grid's clearance map (0: unknown). */
int sph_pbf_wall_clear(const sph_world *w, const float *x, float len2, float reach);
/* The Chebyshev weight of iteration it (from 0) after prev (Wang 2015);
 * 1 when def.pbf_chebyshev is 0. */
float sph_pbf_omega_next(const sph_world *w, uint32_t it, float prev);
/* l, an iteration's Jacobi update of lambda_i, weighed against lambda_i two
 * iterations back by the iteration's weight w->pbf_omega (Wang 2015, eq.
 * 12), which it keeps for the next; l as it is without def.pbf_chebyshev.
 * The scalar and SIMD solves' accumulate (cl/sph_pbf.cl does the same). */
static inline float sph_pbf_chebyshev_weigh(sph_world *w, uint32_t i, float l)
{
    if (!w->pbf_lprev) return l;
    if (w->pbf_omega != 1.0f) l = w->pbf_omega * (l - w->pbf_lprev[i]) + w->pbf_lprev[i];
    w->pbf_lprev[i] = w->pbf_lambda[i];
    return l;
}
/* One particle's rho_i (into *out_rho) and multiplier step dlambda_i over the
 * pairs within h at w->pbf_x0, distances from the current w->x; and its
 * correction dp_i from the multipliers l into out (s_corr with scorr), the
 * body samples' reaction added to w->dfsph_bforce when bodies are live. The
 * scalar solve's per-particle functions; the SIMD solve takes them for a
 * particle whose neighbour list overflowed. */
float sph_pbf_dlambda_one(sph_world *w, uint32_t i, float *out_rho);
void sph_pbf_correction_one(sph_world *w, const float *l, uint32_t i, int scorr, float inv_dt2, float out[3]);
void sph_pbf_apply_particle(const sph_world *w, uint32_t i, float dt, int dim, float *out_v2, uint32_t *cut,
                            uint32_t *clamped, sph_world *book);
float sph_pbf_max_accel2(const sph_world *w, uint32_t i0, uint32_t i1);
float sph_pbf_wall_walk(const sph_world *w, const float *x, const float *step, float len2, int dim,
                        int near_wall, float *plane_share);
uint32_t sph_pbf_predict_range(sph_world *w, uint32_t i0, uint32_t i1, float dt, uint32_t *cut);
int sph_pbf_apply_range(sph_world *w, uint32_t i0, uint32_t i1, float dt, float *max_v2, uint32_t *cut,
                        uint32_t *clamped, int *nonfinite, sph_world *book);
void sph_pass_pbf_predict(sph_world *w, sph_substep_info *info);
void sph_pass_pbf_solve(sph_world *w, sph_substep_info *info);
void sph_pass_pbf_apply(sph_world *w, sph_substep_info *info);
/* sph_pbf_budget.c: after a step, the substeps and iterations of the next
 * ones from the measured cost of this one's passes (def.frame_budget_ms) */
void sph_pbf_budget_update(sph_world *w, const double pass_seconds[SPH_PASS_COUNT]);

/* This substep's dt from the largest squared speed and acceleration (sets
 * info->max_accel and w->substep_dt); shared by every backend's integrate. */
float sph_integrate_dt(sph_world *w, float vmax2, float amax2, sph_substep_info *info);
/* sph_integrate_dt with the largest squared speed and acceleration reduced
 * over the host arrays v and a. */
float sph_host_substep_dt(sph_world *w, sph_substep_info *info);
/* What a density pass saw of the boundary samples within h of a particle:
 * any at all (w->near_wall), and, where the backend kept them (the SIMD
 * neighbour list), which: the samples' sorted indices, or NULL. */
typedef struct sph_wall_near {
    int any;
    const int32_t *samples;
    uint32_t count;
} sph_wall_near;
static inline sph_wall_near sph_wall_near_flag(const sph_world *w, uint32_t i)
{
    sph_wall_near n;
    n.any = w->near_wall[i];
    n.samples = NULL;
    n.count = 0;
    return n;
}
/* One particle's step, shared by every host-array backend: v += a dt with
 * the speed guard (speeds over max_speed scaled down to it), then x += v dt
 * (plus the XSPH blend xsph, sph_xsph.c, or NULL). *out_v2 = |v|^2 after
 * the guard, *out_step2 = the step's squared length; returns 1 if the guard
 * slowed it. Inline, so a caller that passes a constant dim gets
 * straight-line code. */
static inline int sph_particle_advance(const sph_world *w, float *x, float *v, const float *a,
                                       const float *xsph, float dt, int dim, float *out_v2, float *out_step2)
{
    const float vclamp2 = w->max_speed * w->max_speed;
    int clamped = 0;
    float v2 = 0.0f, step2 = 0.0f;
    for (int k = 0; k < dim; ++k) {
        v[k] += a[k] * dt;
        v2 += v[k] * v[k];
    }
    if (v2 > vclamp2) {
        const float s = w->max_speed / sqrtf(v2);
        for (int k = 0; k < dim; ++k) v[k] *= s;
        v2 = vclamp2;
        clamped = 1;
    }
    for (int k = 0; k < dim; ++k) {
        const float step = (xsph ? v[k] + xsph[k] : v[k]) * dt;
        x[k] += step;
        step2 += step * step;
    }
    *out_v2 = v2;
    *out_step2 = step2;
    return clamped;
}
/* 0 when the wall collision after a step of squared length step2 can find
 * nothing: no live bodies, no sample within h at the density pass
 * (near_any 0), and a step shorter than h - 3/4 dx (sph_particle_collide). */
static inline int sph_collide_needed(const sph_world *w, int near_any, float step2)
{
    if (!w->nb) return 0;
    const float margin = w->h - 0.75f * w->dx;
    return w->body_live || near_any || !(margin > 0.0f && step2 < margin * margin);
}
/* The wall collision after sph_particle_advance (sph_passes_scalar.c). near:
 * see sph_wall_near. book: see the wall collision (sph_passes_scalar.c);
 * NULL under WCSPH. */
void sph_particle_collide(const sph_world *w, float *x, float *v, sph_wall_near near, float step2, float dt,
                          sph_world *book);
/* sph_particle_advance, then sph_particle_collide; *out_v2 is |v|^2 before
 * the collision. */
int sph_integrate_particle(const sph_world *w, float *x, float *v, const float *a, const float *xsph,
                           sph_wall_near near, float dt, float *out_v2, sph_world *book);
/* |v| of n floats, in double so that a finite 1e30 does not overflow: the
 * input limits of sph.h (SPH_MAX_SPEED...) compare it. */
static inline double sph_norm(const float *v, size_t n)
{
    double s2 = 0.0;
    for (size_t k = 0; k < n; ++k) s2 += (double)v[k] * (double)v[k];
    return sqrt(s2);
}
/* The particle's XSPH blend, or NULL when the effect is off. */
static inline const float *sph_xsph_of(const sph_world *w, uint32_t i)
{
    return (w->def.effects & SPH_EFFECT_XSPH) ? w->xsph + (size_t)w->dim * i : NULL;
}
/* One particle of the reference density / pressure / viscosity passes; the
 * SIMD path calls them for particles whose neighbour list overflowed. The
 * density returns rho_i, counts the fluid neighbours (self excluded), says
 * whether the neighbour cap bit (sph_cell_cap) and sets w->near_wall[i]. */
float sph_density_one(const sph_world *w, uint32_t i, uint32_t *out_nbrs, int *out_capped);
void sph_pressure_one(sph_world *w, uint32_t i);
void sph_viscosity_one(sph_world *w, uint32_t i);
/* The static walls' drag on particle i (def.wall_friction > 0), after its viscosity. */
void sph_wall_drag_one(sph_world *w, uint32_t i);
/* sph_dfsph.c: the DFSPH passes' per-particle steps, which the SIMD backend
 * (sph_simd_dfsph.c) calls
 * for a particle whose neighbour list overflowed: alpha_i / rho_i into
 * w->dfsph_factor[i] and a_i = g; D rho_i / Dt (*nbrs: the fluid and
 * boundary neighbours, self included); the pressure velocity change of
 * w->dfsph_k added to v_i (with book, the body samples' reaction summed
 * into w->dfsph_bforce); the advection at the end of the density solve
 * (returns the guards that acted, *out_v2 = |v|^2 before the collision). */
void sph_dfsph_factor_one(sph_world *w, uint32_t i);
float sph_dfsph_density_rate_one(const sph_world *w, uint32_t i, uint32_t *nbrs);
void sph_dfsph_pressure_dv_one(sph_world *w, uint32_t i, float dt, int book);
uint32_t sph_dfsph_advect_one(sph_world *w, uint32_t i, float dt, sph_wall_near near, sph_world *book,
                              float *out_v2);

/* sph_timestep.c */
float sph_timestep_limit(const sph_world *w, float max_speed, float max_accel);
/* This substep's dt from the limits and the substep plan (step_remaining,
 * substeps_left); every backend's integrate pass calls it. */
float sph_substep_dt(const sph_world *w, float max_speed, float max_accel);
/* SPH_SOLVER_DFSPH's substep scale (sph_timestep.c has the rule and why) */
#define SPH_DFSPH_DT_SCALE_MIN (1.0f / 16.0f)
#define SPH_DFSPH_MAX_RETRIES 4u /* halve-and-retry runs of one step (sph_world_step) */
/* SPH_SOLVER_DFSPH: updates w->dfsph_dt_scale from a substep's solves (the
 * step driver calls it after every substep, on every backend). */
void sph_dfsph_adapt_dt(sph_world *w, const sph_substep_info *info);
/* Halves it, down to SPH_DFSPH_DT_SCALE_MIN (a step that failed with NaN/Inf). */
void sph_dfsph_halve_dt(sph_world *w);

/* sph_recover.c: after a step rolled back (SPH_ERR_NUMERICAL). Before the
 * restore, the ids of the particles the failed substep left NaN/Inf (into
 * w->scratch_id; 0 where the host arrays are not the live state); after
 * it, removes the particles at fault (sph_world_step in sph.h says which),
 * counts and names them. */
uint32_t sph_recover_collect(sph_world *w);
void sph_recover_remove(sph_world *w, uint32_t failed);

/* sph_pipeline.c: w->passes for the world's solver, effects, bodies and
 * walls (again after any of them changes). */
void sph_pipeline_compose(sph_world *w);

/* sph_state.c: the rollback's copy (the start of a step) of particles
 * [i0, i1), for backends that split it over threads (then they set
 * w->save_n = w->n); the whole copy (w->save_n set); and its restore, which
 * puts the step's starting removed_out_of_domain back. */
void sph_state_save_range(sph_world *w, uint32_t i0, uint32_t i1);
void sph_state_save(sph_world *w);
void sph_state_restore(sph_world *w, uint64_t removed_before);
/* The kinetic energy term 0.5 m |v_i|^2 summed over particles [i0, i1) in
 * order, in double, and the largest |v_i|^2: the end-of-step figures. */
double sph_kinetic_energy_range(const sph_world *w, uint32_t i0, uint32_t i1, float *max_v2);

/* sph_backend.c: the registry of compute paths */
extern const sph_backend_impl sph_backend_scalar_impl;
#ifdef SPH_HAVE_OPENCL
extern const sph_backend_impl sph_backend_opencl_impl; /* sph_opencl.c */
#endif
extern const sph_backend_impl sph_backend_simd_impl; /* sph_simd_passes.c */
#ifdef SPH_SIMD_DISPATCH_AVX2
/* sph_simd_passes.c built again for AVX2 + FMA (sph_simd.h renames it) */
extern const sph_backend_impl sph_backend_simd_avx2_impl;
#endif
/* Picks the implementation for def->backend (AUTO: the best that probes
 * fine, logged); SPH_ERR_BACKEND_UNAVAILABLE with a logged reason otherwise. */
sph_status sph_backend_resolve(const sph_world_def *def, const sph_logger *lg, const sph_backend_impl **out);
/* Hook calls that tolerate NULL hooks. */
void sph_backend_host_changed(sph_world *w);
void sph_backend_sync_to_host(const sph_world *w, unsigned fields);

#endif /* SPH_INTERNAL_H */
