/* SPDX-License-Identifier: MIT */
/* Body shapes to boundary samples in body space.
 *
 * Akinci et al. 2012 sample a rigid body's surface and give each sample a
 * volume from its neighbours; we sample a shell at least one support radius
 * thick (the same rule as the static walls, sph_boundary.c), because the
 * capped volumes assume the kernel never sees past the solid. The outer layer
 * lies half a spacing inside the surface, so fluid resting against it (one
 * spacing away) is centred half a spacing outside: the fluid's volume ends at
 * the surface, which is what buoyancy needs. */
#include "sph_internal.h"

#include <math.h>

#define SPH_MAX_POLYGON 64

/* Samples go to out while they fit; past `stop` the generators give up (the
 * caller only needs to know the shape does not fit), so a huge shape costs
 * no more than its first `stop` samples. */
typedef struct sample_sink {
    float *out;
    uint32_t cap, count, stop;
    int dim;
} sample_sink;

static int full(const sample_sink *s) { return s->count > s->stop; }

static void put(sample_sink *s, float x, float y, float z)
{
    if (s->out && s->count < s->cap) {
        float *p = s->out + (size_t)s->dim * s->count;
        p[0] = x;
        p[1] = y;
        if (s->dim == 3) p[2] = z;
    }
    s->count++;
}

/* Layers of samples one support radius needs. */
static int shell_layers(const sph_world *w) { return (int)ceilf(w->h / w->dx - 1e-3f); }

/* A box: the lattice that splits each side evenly at no more than one
 * spacing, keeping the points within `layers` of a face. */
static void box_samples(const sph_world *w, const float he[3], sample_sink *s)
{
    const int dim = w->dim, layers = shell_layers(w);
    int n[3] = {1, 1, 1};
    float step[3] = {0.0f, 0.0f, 0.0f};
    for (int d = 0; d < dim; ++d) {
        n[d] = (int)ceilf(2.0f * he[d] / w->dx - 1e-4f);
        if (n[d] < 1) n[d] = 1;
        step[d] = 2.0f * he[d] / (float)n[d];
    }
    for (int k = 0; k < n[2] && !full(s); ++k)
        for (int j = 0; j < n[1] && !full(s); ++j)
            for (int i = 0; i < n[0]; ++i) {
                const int idx[3] = {i, j, k};
                int depth = 1 << 30;
                for (int d = 0; d < dim; ++d) {
                    const int from_face = idx[d] < n[d] - 1 - idx[d] ? idx[d] : n[d] - 1 - idx[d];
                    if (from_face < depth) depth = from_face;
                }
                if (depth >= layers) { /* jump over the interior run along x */
                    i = n[0] - 1 - layers;
                    continue;
                }
                float p[3] = {0.0f, 0.0f, 0.0f};
                for (int d = 0; d < dim; ++d) p[d] = -he[d] + step[d] * (0.5f + (float)idx[d]);
                put(s, p[0], p[1], p[2]);
            }
}

/* A disc (rings) or a ball (shells with Fibonacci points, evenly spread at
 * about one sample per dx^2). */
static void round_samples(const sph_world *w, float radius, sample_sink *s)
{
    const int layers = shell_layers(w);
    for (int k = 0; k < layers && !full(s); ++k) {
        const float r = radius - w->dx * (0.5f + (float)k);
        if (r <= 0.5f * w->dx) { /* the centre is all that is left */
            put(s, 0.0f, 0.0f, 0.0f);
            return;
        }
        if (w->dim == 2) {
            int m = (int)floorf(2.0f * SPH_PI_F * r / w->dx + 0.5f);
            if (m < 3) m = 3;
            for (int q = 0; q < m && !full(s); ++q) {
                const float a = 2.0f * SPH_PI_F * (float)q / (float)m;
                put(s, r * cosf(a), r * sinf(a), 0.0f);
            }
        } else {
            /* up to 1e6 spacings of radius: 1e13 points, far past any
             * capacity (the sink stops at full), so the count is capped
             * before it becomes an int (the fuzzer found the overflow) */
            const float mf = floorf(4.0f * SPH_PI_F * r * r / (w->dx * w->dx) + 0.5f);
            int m = mf < 1e9f ? (int)mf : 1000000000;
            if (m < 4) m = 4;
            const float golden = SPH_PI_F * (3.0f - sqrtf(5.0f)); /* golden angle */
            for (int q = 0; q < m && !full(s); ++q) {
                const float z = 1.0f - 2.0f * ((float)q + 0.5f) / (float)m;
                const float rho = sqrtf(1.0f - z * z), a = golden * (float)q;
                put(s, r * rho * cosf(a), r * rho * sinf(a), r * z);
            }
        }
    }
}

static float cross2(float ax, float ay, float bx, float by) { return ax * by - ay * bx; }

/* Points along a segment at no more than one spacing, start included. */
static void segment_samples(const sph_world *w, const float *a, const float *b, float ox, float oy,
                            int with_end, sample_sink *s)
{
    const float ex = b[0] - a[0], ey = b[1] - a[1];
    int m = (int)ceilf(sqrtf(ex * ex + ey * ey) / w->dx - 1e-4f);
    if (m < 1) m = 1;
    for (int j = 0; j < m + with_end && !full(s); ++j) {
        const float t = (float)j / (float)m;
        put(s, a[0] + t * ex + ox, a[1] + t * ey + oy, 0.0f);
    }
}

/* A convex polygon: its perimeter offset inwards by (k + 1/2) spacings for
 * each layer k, until the offset polygon turns inside out. */
static sph_status polygon_samples(const sph_world *w, const float *v, uint32_t n, sample_sink *s)
{
    float area2 = 0.0f;
    for (uint32_t i = 0; i < n; ++i) {
        const float *a = v + 2 * i, *b = v + 2 * ((i + 1) % n);
        area2 += cross2(a[0], a[1], b[0], b[1]);
    }
    const float orient = area2 > 0.0f ? 1.0f : -1.0f; /* counter-clockwise: +1 */
    for (uint32_t i = 0; i < n; ++i) {
        const float *a = v + 2 * i, *b = v + 2 * ((i + 1) % n), *c = v + 2 * ((i + 2) % n);
        const float turn = orient * cross2(b[0] - a[0], b[1] - a[1], c[0] - b[0], c[1] - b[1]);
        const float len2 = (b[0] - a[0]) * (b[0] - a[0]) + (b[1] - a[1]) * (b[1] - a[1]);
        if (!(len2 > 1e-12f) || !(turn > 0.0f)) return SPH_ERR_INVALID_PARAMETER;
    }
    if (!(fabsf(area2) > 1e-4f * w->dx * w->dx)) return SPH_ERR_INVALID_PARAMETER;
    /* inward unit normals of the edges */
    float nrm[2 * SPH_MAX_POLYGON];
    for (uint32_t i = 0; i < n; ++i) {
        const float *a = v + 2 * i, *b = v + 2 * ((i + 1) % n);
        const float ex = b[0] - a[0], ey = b[1] - a[1], len = sqrtf(ex * ex + ey * ey);
        nrm[2 * i] = -orient * ey / len;
        nrm[2 * i + 1] = orient * ex / len;
    }
    const int layers = shell_layers(w);
    const uint32_t before = s->count;
    for (int k = 0; k < layers && !full(s); ++k) {
        const float off = w->dx * (0.5f + (float)k);
        float q[2 * SPH_MAX_POLYGON];
        int valid = 1;
        for (uint32_t i = 0; i < n; ++i) { /* vertex i joins edges i-1 and i */
            const float *na = nrm + 2 * ((i + n - 1) % n), *nb = nrm + 2 * i;
            const float c = 1.0f + na[0] * nb[0] + na[1] * nb[1]; /* > 0 for a convex turn */
            q[2 * i] = v[2 * i] + off * (na[0] + nb[0]) / c;
            q[2 * i + 1] = v[2 * i + 1] + off * (na[1] + nb[1]) / c;
        }
        for (uint32_t i = 0; i < n && valid; ++i) { /* each edge must keep its direction */
            const float *a = v + 2 * i, *b = v + 2 * ((i + 1) % n);
            const float *qa = q + 2 * i, *qb = q + 2 * ((i + 1) % n);
            valid = (qb[0] - qa[0]) * (b[0] - a[0]) + (qb[1] - qa[1]) * (b[1] - a[1]) > 0.0f;
        }
        if (!valid) break;
        for (uint32_t i = 0; i < n; ++i)
            segment_samples(w, q + 2 * i, q + 2 * ((i + 1) % n), 0.0f, 0.0f, 0, s);
    }
    if (s->count == before) { /* thinner than a spacing: one sample at the centroid */
        float cx = 0.0f, cy = 0.0f;
        for (uint32_t i = 0; i < n; ++i) {
            cx += v[2 * i] / (float)n;
            cy += v[2 * i + 1] / (float)n;
        }
        put(s, cx, cy, 0.0f);
    }
    return SPH_OK;
}

/* Segments through the vertices, each a wall of `layers` rows one spacing
 * apart centred on it, so an edge is as hard to pass as a container wall. */
static sph_status chain_samples(const sph_world *w, const float *v, uint32_t n, int loop, sample_sink *s)
{
    const int layers = shell_layers(w);
    const uint32_t segs = loop ? n : n - 1;
    for (uint32_t i = 0; i < segs; ++i) {
        const float *a = v + 2 * i, *b = v + 2 * ((i + 1) % n);
        const float ex = b[0] - a[0], ey = b[1] - a[1], len = sqrtf(ex * ex + ey * ey);
        if (!(len > 1e-6f * w->dx)) return SPH_ERR_INVALID_PARAMETER;
    }
    for (uint32_t i = 0; i < segs && !full(s); ++i) {
        const float *a = v + 2 * i, *b = v + 2 * ((i + 1) % n);
        const float ex = b[0] - a[0], ey = b[1] - a[1], len = sqrtf(ex * ex + ey * ey);
        const float nx = -ey / len, ny = ex / len;
        for (int r = 0; r < layers; ++r) {
            const float o = w->dx * ((float)r - 0.5f * (float)(layers - 1));
            segment_samples(w, a, b, o * nx, o * ny, !loop && i + 1 == segs, s);
        }
    }
    return SPH_OK;
}

/* Every length of the shape within 1e6 spacings of the origin, so the
 * sample counts below fit an int. */
static int shape_in_range(const sph_world *w, const sph_body_def *def)
{
    const float lim = 1e6f * w->dx;
    for (int d = 0; d < 3; ++d)
        if (fabsf(def->half_extents[d]) > lim) return 0;
    if (fabsf(def->radius) > lim) return 0;
    const uint32_t per = def->shape == SPH_SHAPE_SAMPLES ? (uint32_t)w->dim : 2u;
    if (def->points && def->shape != SPH_SHAPE_BOX && def->shape != SPH_SHAPE_CIRCLE)
        for (uint32_t i = 0; i < def->point_count * per; ++i)
            if (fabsf(def->points[i]) > lim) return 0;
    return 1;
}

sph_status sph_body_shape_samples(const sph_world *w, const sph_body_def *def, float *out, uint32_t cap,
                                  uint32_t *count, uint32_t stop)
{
    sample_sink s = {out, cap, 0u, stop, w->dim};
    const int dim = w->dim;
    sph_status st = SPH_OK;
    if (!shape_in_range(w, def)) return SPH_ERR_INVALID_PARAMETER;
    switch (def->shape) {
    case SPH_SHAPE_SAMPLES:
        if (!def->points || def->point_count == 0) return SPH_ERR_INVALID_PARAMETER;
        for (uint32_t i = 0; i < def->point_count && !full(&s); ++i) {
            const float *p = def->points + (size_t)dim * i;
            put(&s, p[0], p[1], dim == 3 ? p[2] : 0.0f);
        }
        break;
    case SPH_SHAPE_BOX:
        for (int d = 0; d < dim; ++d)
            if (!(def->half_extents[d] > 0.0f)) return SPH_ERR_INVALID_PARAMETER;
        box_samples(w, def->half_extents, &s);
        break;
    case SPH_SHAPE_CIRCLE:
        if (!(def->radius > 0.0f)) return SPH_ERR_INVALID_PARAMETER;
        round_samples(w, def->radius, &s);
        break;
    case SPH_SHAPE_POLYGON:
        if (dim != 2 || !def->points || def->point_count < 3 || def->point_count > SPH_MAX_POLYGON)
            return SPH_ERR_INVALID_PARAMETER;
        st = polygon_samples(w, def->points, def->point_count, &s);
        break;
    case SPH_SHAPE_CHAIN:
        if (dim != 2 || !def->points || def->point_count < 2 || (def->chain_loop && def->point_count < 3))
            return SPH_ERR_INVALID_PARAMETER;
        st = chain_samples(w, def->points, def->point_count, def->chain_loop, &s);
        break;
    default: return SPH_ERR_INVALID_PARAMETER;
    }
    *count = s.count;
    return st;
}
