/* SPDX-License-Identifier: MIT */
/* Raycasts against the fluid and field sampling at arbitrary points (issue
 * 22). Both read the particles as the last step left them, on the host (a
 * device backend copies them back first), allocate nothing, and visit the
 * particles in slot order with ties broken by id, so equal inputs give
 * equal answers.
 *
 * The step's neighbour grid describes where the particles were at its last
 * sort, not where the integration moved them, so the first query after a
 * change of the positions (w->qgrid_valid is cleared by the step, by
 * sph_backend_host_changed and by every compaction) sorts the grid again
 * over the current positions, without moving the particles: the grid's
 * perm maps its sorted items to slots. The next step's sort rebuilds the
 * grid anyway, so this only reuses its arrays. A point visits the cells
 * around it; a ray walks its segment a cell length at a time and stops
 * after the chunk in which its best hit lies. The fluid sums at a point are
 * the density pass's (Akinci et al. 2012, eq. 4), and the interpolations are
 * SPH's (Monaghan 1992, sec. 2) normalised by the kernel sum (Shepard's
 * correction). */
#include "sph_internal.h"

#include <math.h>
#include <string.h>

/* The grid over the current positions (a cache; const queries fill it). */
void sph_query_grid(const sph_world *cw)
{
    sph_world *w = (sph_world *)cw;
    if (w->qgrid_valid) return;
    sph_grid_build(&w->grid, w->x, w->n);
    w->qgrid_valid = 1;
}

/* Calls fn(ctx, slot, r[3] = p - x (nearest image), r2) for every particle
 * within `reach` cells of p's cell and closer than sqrt(r2max). */
typedef void (*visit_fn)(void *ctx, uint32_t s, const float *r, float r2);
static void visit(const sph_world *w, const float *p, int reach, float r2max, visit_fn fn, void *ctx)
{
    const sph_grid *g = &w->grid;
    const int dim = w->dim, zr = dim == 3 ? reach : 0;
    sph_i32 c[3];
    sph_grid_cell_of(g, p, c);
    for (int oz = -zr; oz <= zr; ++oz)
        for (int oy = -reach; oy <= reach; ++oy)
            for (int ox = -reach; ox <= reach; ++ox) {
                sph_i32 nx = c[0] + ox, ny = c[1] + oy, nz = c[2] + oz;
                if (g->periodic) {
                    nx = sph_grid_wrap_cell(g, 0, nx);
                    ny = sph_grid_wrap_cell(g, 1, ny);
                    nz = sph_grid_wrap_cell(g, 2, nz);
                }
                const uint32_t b = sph_cell_hash_sh(nx, ny, nz, g->table_mask, g->hash_shift);
                for (uint32_t j = g->cell_start[b]; j < g->cell_start[b + 1]; ++j) {
                    const sph_i32 *cj = g->cell + 3 * j;
                    if (cj[0] != nx || cj[1] != ny || cj[2] != nz) continue;
                    const uint32_t s = g->perm[j];
                    float r[3] = {0.0f, 0.0f, 0.0f}, r2 = 0.0f;
                    for (int k = 0; k < dim; ++k) {
                        r[k] = p[k] - w->x[(size_t)dim * s + (size_t)k];
                        if (g->periodic) r[k] = sph_min_image(r[k], g->period[k], g->half_period[k]);
                        r2 += r[k] * r[k];
                    }
                    if (r2 < r2max) fn(ctx, s, r, r2);
                }
            }
}

/* The colour field's gradient at p (Mueller et al. 2003, sec. 4.4: the
 * surface normal is grad c_S with c_S = sum_j m / rho_j W(p - x_j)). */
typedef struct grad_ctx {
    const sph_world *w;
    float grad[3];
} grad_ctx;

static void grad_visit(void *ctx, uint32_t s, const float *r, float r2)
{
    grad_ctx *c = (grad_ctx *)ctx;
    const sph_world *w = c->w;
    const float rho = w->rho[s] > 0.0f ? w->rho[s] : w->rho0;
    const float g = sph_kernel_grad_factor(&w->kern, sqrtf(r2)) * (w->mass / rho);
    for (int k = 0; k < w->dim; ++k) c->grad[k] += g * r[k];
}

static void color_gradient(const sph_world *w, const float *p, float grad[3])
{
    grad_ctx c = {w, {0.0f, 0.0f, 0.0f}};
    visit(w, p, 1, w->h * w->h, grad_visit, &c);
    memcpy(grad, c.grad, sizeof c.grad);
}

/* The segment from + t dir, t in [0, 1], against one particle (a sphere of
 * radius^2 r2 at x): the first t, or a negative number for a miss. */
static float ray_sphere(const float *from, const float *dir, float a, const float *x, int dim, float r2)
{
    float b = 0.0f, c = 0.0f;
    for (int k = 0; k < dim; ++k) {
        const float f = from[k] - x[k];
        b += f * dir[k];
        c += f * f;
    }
    c -= r2;
    if (c <= 0.0f) return 0.0f;                 /* from lies inside this particle */
    if (!(a > 0.0f) || b >= 0.0f) return -1.0f; /* a point, or moving away */
    const float disc = b * b - a * c;
    if (disc < 0.0f) return -1.0f;
    const float t = (-b - sqrtf(disc)) / a;
    return t <= 1.0f ? t : -1.0f;
}

typedef struct ray_ctx {
    const sph_world *w;
    const float *from, *dir;
    float a, r2, best_t;
    uint32_t best_s;
} ray_ctx;

static void ray_consider(ray_ctx *c, uint32_t s)
{
    const sph_world *w = c->w;
    const float t = ray_sphere(c->from, c->dir, c->a, w->x + (size_t)w->dim * s, w->dim, c->r2);
    if (t < 0.0f) return;
    if (t < c->best_t || (t == c->best_t && w->id[s] < w->id[c->best_s])) {
        c->best_t = t;
        c->best_s = s;
    }
}

static void ray_visit(void *ctx, uint32_t s, const float *r, float r2)
{
    (void)r;
    (void)r2;
    ray_consider((ray_ctx *)ctx, s);
}

sph_status sph_world_raycast(const sph_world *w, const float from[3], const float to[3], float radius,
                             sph_raycast_hit *out)
{
    static const char *fn = "sph_world_raycast";
    if (!w) return SPH_ERR_MISUSE;
    if (!from || !to || !out)
        return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "from, to and out are required");
    memset(out, 0, sizeof *out);
    const size_t d = (size_t)w->dim;
    if (!sph_all_finite(from, d) || !sph_all_finite(to, d) || !isfinite(radius))
        return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "NaN or Inf in from, to or radius");
    if (!(radius > 0.0f) || !(radius <= 1e3f))
        return sph_fail(&w->log, SPH_ERR_INVALID_PARAMETER, fn, "radius %g must be in (0, 1e3] m",
                        (double)radius);
    sph_backend_sync_to_host(w, SPH_FIELD_X | SPH_FIELD_RHO);
    float dir[3] = {0, 0, 0}, a = 0.0f;
    for (size_t k = 0; k < d; ++k) {
        dir[k] = to[k] - from[k];
        a += dir[k] * dir[k];
    }
    ray_ctx rc = {w, from, dir, a, radius * radius, INFINITY, UINT32_MAX};
    /* chunks of one support radius h: a particle that the chunk around t
     * can hit lies within radius + h/2 of the chunk's middle, so within 2
     * cells of its cell when radius <= h */
    const double len = sqrt((double)a);
    const double chunks = len > 0.0 ? ceil(len / (double)w->h) : 1.0;
    const double cells = chunks * (w->dim == 3 ? 125.0 : 25.0);
    if (radius > w->h || w->grid.periodic || cells > (double)w->n) {
        for (uint32_t s = 0; s < w->n; ++s) ray_consider(&rc, s); /* short of cells: every particle */
    } else {
        sph_query_grid(w);
        const uint32_t nc = (uint32_t)chunks;
        for (uint32_t k = 0; k < nc; ++k) {
            const float tm = ((float)k + 0.5f) / (float)nc, t_end = (float)(k + 1) / (float)nc;
            float mid[3] = {0, 0, 0};
            for (size_t q = 0; q < d; ++q) mid[q] = from[q] + tm * dir[q];
            visit(w, mid, 2, INFINITY, ray_visit, &rc);
            if (rc.best_t <= t_end) break; /* nothing in a later chunk comes first */
        }
    }
    const float best_t = rc.best_t;
    const uint32_t best_s = rc.best_s;
    if (best_s == UINT32_MAX) return SPH_OK;
    out->hit = 1;
    out->id = w->id[best_s];
    out->fraction = best_t;
    for (size_t k = 0; k < d; ++k) out->point[k] = from[k] + best_t * dir[k];
    float grad[3];
    color_gradient(w, out->point, grad);
    float gl = 0.0f, sl = 0.0f, sn[3] = {0, 0, 0};
    for (size_t k = 0; k < d; ++k) {
        gl += grad[k] * grad[k];
        sn[k] = out->point[k] - w->x[d * best_s + k];
        sl += sn[k] * sn[k];
    }
    gl = sqrtf(gl);
    sl = sqrtf(sl);
    /* a vanishing gradient (the middle of a uniform fluid): the sphere's normal */
    const float tiny = 1e-6f / w->h;
    for (size_t k = 0; k < d; ++k)
        out->normal[k] = gl > tiny ? -grad[k] / gl : sl > 0.0f ? sn[k] / sl : (k == 1 ? 1.0f : 0.0f);
    return SPH_OK;
}

typedef struct sample_ctx {
    const sph_world *w;
    float rho, c, pc, vc[3];
    uint32_t neighbors;
} sample_ctx;

static void sample_visit(void *ctx, uint32_t s, const float *r, float r2)
{
    (void)r;
    sample_ctx *c = (sample_ctx *)ctx;
    const sph_world *w = c->w;
    const float wk = sph_kernel_w(&w->kern, r2);
    c->rho += w->mass * wk;
    const float vol = w->mass / (w->rho[s] > 0.0f ? w->rho[s] : w->rho0) * wk;
    c->c += vol;
    c->pc += vol * (w->p[s] +
                    sph_pbf_coarse_pressure(w, w->x + (size_t)w->dim * s)); /* PBF: the coarse move's too */
    for (int k = 0; k < w->dim; ++k) c->vc[k] += vol * w->v[(size_t)w->dim * s + (size_t)k];
    c->neighbors++;
}

sph_status sph_world_sample_field(const sph_world *w, uint32_t count, const float *points,
                                  sph_field_sample *out)
{
    static const char *fn = "sph_world_sample_field";
    if (!w) return SPH_ERR_MISUSE;
    if (count == 0) return SPH_OK;
    if (!points || !out) return sph_fail(&w->log, SPH_ERR_NULL_ARGUMENT, fn, "points and out are required");
    const size_t d = (size_t)w->dim;
    for (uint32_t i = 0; i < count; ++i)
        if (!sph_all_finite(points + d * i, d))
            return sph_fail(&w->log, SPH_ERR_NONFINITE_INPUT, fn, "point %u: NaN or Inf; nothing written",
                            (unsigned)i);
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    sph_query_grid(w);
    const float h2 = w->h * w->h;
    for (uint32_t i = 0; i < count; ++i) {
        const float *p = points + d * i;
        sph_field_sample o;
        memset(&o, 0, sizeof o);
        sample_ctx c;
        memset(&c, 0, sizeof c);
        c.w = w;
        visit(w, p, 1, h2, sample_visit, &c);
        float rho = c.rho;
        const float cf = c.c, pc = c.pc, *vc = c.vc;
        o.neighbors = c.neighbors;
        SPH_FOR_NEIGHBORS(&w->bgrid, w->bx, p, h2, { rho += w->bpsi[j] * sph_kernel_w(&w->kern, r2); });
        o.density = rho;
        o.color_field = cf;
        o.inside = cf >= 0.5f;
        if (cf > 0.0f) {
            o.pressure = pc / cf;
            for (size_t k = 0; k < d; ++k) o.velocity[k] = vc[k] / cf;
        }
        out[i] = o;
    }
    return SPH_OK;
}
