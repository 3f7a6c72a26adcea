/* SPDX-License-Identifier: MIT */
/* State of the SIMD backend, shared by its files (sph_simd_passes.c,
 * sph_simd_surface.c, sph_simd_pbf.c, sph_simd_dfsph.c and sph_neighbors.c). No intrinsics
 * here: the wide type is in sph_simd_wide.h. */
#ifndef SPH_SIMD_H
#define SPH_SIMD_H

/* The AVX2 + FMA copy of the SIMD files that a default x86-64 build adds
 * beside its SSE2 baseline (the Makefile's SIMD_DISPATCH; sph_backend.c
 * takes it where the CPU has AVX2 and FMA): the same sources with other
 * flags, so their external names get a suffix here. */
#ifdef SPH_SIMD_VARIANT_AVX2
#define sph_backend_simd_impl sph_backend_simd_avx2_impl
#define sph_neighbors_build_chunk sph_neighbors_build_chunk_avx2
#define sph_neighbors_lanes sph_neighbors_lanes_avx2
#define sph_simd_limits_task sph_simd_limits_task_avx2
#define sph_simd_pbf_solve sph_simd_pbf_solve_avx2
#define sph_simd_dfsph_factor sph_simd_dfsph_factor_avx2
#define sph_simd_divergence_solve sph_simd_divergence_solve_avx2
#define sph_simd_density_solve sph_simd_density_solve_avx2
#define sph_simd_normals sph_simd_normals_avx2
#define sph_simd_surface_tension sph_simd_surface_tension_avx2
#define sph_simd_adhesion sph_simd_adhesion_avx2
#endif

#include "sph_internal.h"

/* Particles per work item. Fixed, never derived from the thread count, so
 * the per-chunk partial results (and their in-order combination) are the
 * same on any number of threads. */
#define SPH_SIMD_CHUNK 256u
/* Neighbour-list slots per particle, pooled per chunk: a chunk's particles
 * share SPH_SIMD_CHUNK * slots entries, written one after the other (fluid,
 * then boundary, each padded to the lane count). The rest lattice at
 * h = 2.1 dx has 12 fluid neighbours in 2D and 32 in 3D, plus in 2D the
 * particle itself (sph_list_has_self); a particle whose entries no longer
 * fit its chunk's pool takes the scalar reference pass for that substep
 * (correct, slower). */
#define SPH_NBR_SLOTS_2D 32u
#define SPH_NBR_SLOTS_3D 80u
/* candidates one cell's neighbourhood may gather; more: scan buckets directly */
#define SPH_NBR_CANDIDATES 512u
#define SPH_NBR_OVERFLOW UINT32_MAX
/* extra floats after every SoA array: a full-width load may start at the last item */
#define SPH_SOA_PAD 16u

typedef struct sph_simd_chunk {
    float max_err, max_v2, max_a2;
    double ke;      /* the end of step's kinetic energy over the chunk */
    double err_sum; /* the PBF solve's sum of positive density errors */
    int warm;       /* the PBF solve: a warm-started multiplier is nonzero */
    uint64_t pairs;
    uint32_t capped; /* particles the neighbour cap bit */
    int nonfinite, out;
    uint32_t clamped; /* speeds the guard slowed */
    uint32_t limited; /* SPH_SOLVER_PBF: steps the wall test or the limits cut */
} sph_simd_chunk;

typedef struct sph_simd_state {
    uint32_t slots;       /* list slots per particle */
    float *xs[3], *vs[3]; /* sorted fluid positions / velocities, one array per axis */
    float *bxs[3];        /* sorted boundary positions, one array per axis */
    float *bpsi;          /* w->bpsi with SPH_SOA_PAD floats of slack */
    float *pm;            /* pairs (p_i / rho_i^2, m / rho_i) from the density pass (gathered as pairs) */
    /* Compact neighbour list, built in the density pass and reused by the
     * pressure and viscosity passes of the same substep. Particle i's entries
     * start at off[i]: nf[i] fluid entries, i itself among them only in 2D
     * (sph_list_has_self), padded to fpad[i], a multiple of the lane count,
     * with j = i and x_ij = (h, 0, 0): r = h, which every kernel maps to 0;
     * then nbd[i] boundary entries, padded likewise with j = 0. r is not
     * stored: wide_list_r recomputes it from x_ij. */
    uint32_t *off, *nf, *nbd, *fpad;
    int32_t *nj;   /* neighbour index (fluid slot or boundary sample) */
    float *ndx[3]; /* x_i - x_j per axis (the nearest image) */
    /* SPH_SOLVER_PBF only (NULL otherwise): per list entry, what the lambda
     * pass of a Jacobi iteration found at the positions the correction pass
     * of the same iteration reads again: the weighted gradient G_d (fluid:
     * V grad W_ij, boundary: psi_b / rho0 grad W_ib) and, for fluid entries,
     * s_corr_ij (sph_simd_pbf.c). pg also under SPH_SOLVER_DFSPH, whose
     * solves move no particle: the factor pass's kernel gradients (fluid:
     * grad W_ij, boundary: psi_b grad W_ib), read by every iteration of the
     * substep's solves (sph_simd_dfsph.c). */
    float *pg[3], *psc;
    /* SPH_SOLVER_DFSPH only (NULL otherwise): the density solve's next
     * K_i, waiting for the velocity change that commits it (sph_simd_dfsph.c) */
    float *dks;
    sph_simd_chunk *chunks; /* one per SPH_SIMD_CHUNK particles */
    sph_tasks *tasks;
    float dt;       /* the integrate pass's dt, read by its second task */
    int visc_fused; /* the pressure pass did this substep's viscosity (simd_pressure) */
} sph_simd_state;

/* Whether particle i's fluid list holds i itself (r = 0, which adds exactly
 * 0 to every pass over the lists). Left out in 3D, where the 32 neighbours
 * of the rest lattice then fill two 16-lane vectors instead of three (the
 * pressure pass 21 % faster, 3D dam 64k); kept in 2D, where its 12-13
 * entries fill one vector either way and the extra test made the list
 * build 1-5 % slower (two builds alternating step by step). */
static inline int sph_list_has_self(int dim) { return dim == 2; }

struct wide_kernel; /* sph_simd_formulas.h */
/* What the neighbour cap (sph_cell_cap) did to a chunk's listed
 * particles: how many it capped (a list that keeps self, 2D, lists i
 * even where the cap left it out of its own bucket). */
typedef struct sph_nbr_capped {
    uint32_t listed;
} sph_nbr_capped;
/* Builds the lists of chunk `chunk`'s particles (ascending) and writes each
 * one's density sum to rho[i] and w->near_wall[i]; a particle whose list
 * does not fit gets nf[i] = SPH_NBR_OVERFLOW and neither (the caller runs
 * the scalar pass for it). Reads xs, bxs, bpsi and both grids. */
void sph_neighbors_build_chunk(const sph_world *w, sph_simd_state *s, const struct wide_kernel *kern,
                               uint32_t chunk, float *rho, sph_nbr_capped *out);
/* The lane count of this build (list entries are padded to it). */
uint32_t sph_neighbors_lanes(void);

/* Chunks of the n particles, and the particles [i0, i1) of chunk c. */
static inline uint32_t chunk_count(const sph_world *w)
{
    return (w->n + SPH_SIMD_CHUNK - 1u) / SPH_SIMD_CHUNK;
}

static inline void chunk_range(const sph_world *w, uint32_t c, uint32_t *i0, uint32_t *i1)
{
    *i0 = c * SPH_SIMD_CHUNK;
    *i1 = *i0 + SPH_SIMD_CHUNK < w->n ? *i0 + SPH_SIMD_CHUNK : w->n;
}

/* The particles [i0, i1) of chunks [c0, c1) (c0 < c1), for tasks whose work
 * needs no per-chunk figures. */
static inline void chunks_range(const sph_world *w, uint32_t c0, uint32_t c1, uint32_t *i0, uint32_t *i1)
{
    uint32_t end0, start1;
    chunk_range(w, c0, i0, &end0);
    chunk_range(w, c1 - 1, &start1, i1);
}

/* sph_simd_surface.c: surface tension and adhesion over the lists */
void sph_simd_normals(sph_world *w, sph_substep_info *info);
void sph_simd_surface_tension(sph_world *w, sph_substep_info *info);
void sph_simd_adhesion(sph_world *w, sph_substep_info *info);
/* sph_simd_pbf.c: the PBF solve over the lists */
void sph_simd_pbf_solve(sph_world *w, sph_substep_info *info);
/* sph_simd_dfsph.c: the DFSPH passes over the lists */
void sph_simd_dfsph_factor(sph_world *w, sph_substep_info *info);
void sph_simd_divergence_solve(sph_world *w, sph_substep_info *info);
void sph_simd_density_solve(sph_world *w, sph_substep_info *info);

/* The boundary entries of particle i's neighbour list: every sample within
 * h at the density pass (the collision's candidates, sph_integrate_particle) */
static inline sph_wall_near sph_simd_wall_near(const sph_world *w, const sph_simd_state *s, uint32_t i)
{
    sph_wall_near n = sph_wall_near_flag(w, i);
    if (n.any && s->nf[i] != SPH_NBR_OVERFLOW) {
        n.samples = s->nj + s->off[i] + s->fpad[i];
        n.count = s->nbd[i];
    }
    return n;
}

/* Each chunk's largest |v|^2 and |a|^2 into chunks[c].max_v2 / max_a2
 * (sph_simd_passes.c; a task over chunks, ctx the world). */
void sph_simd_limits_task(uint32_t c0, uint32_t c1, uint32_t worker, void *ctx);
/* sph_simd_pbf_step.c: the PBF predict and apply passes on the threads */
void sph_simd_pbf_predict(sph_world *w, sph_substep_info *info);
void sph_simd_pbf_apply(sph_world *w, sph_substep_info *info);

#endif /* SPH_SIMD_H */
