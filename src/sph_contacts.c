/* SPDX-License-Identifier: MIT */
/* Particle-body contact events and the bodies' entered/left-water events
 * (issue 22), made at the end of a step from the bodies' samples and the
 * particles where the step left them.
 *
 * A contact is a fluid particle within the support radius h of one of the
 * body's samples: the particles the coupling forces of Akinci et al. 2012
 * act between. Its impulse is the body's fluid impulse over the step
 * (sph_body.impulse, the force x dt every solver books, which is what moved
 * the body) shared in proportion to the particle's kernel weight
 * sum_b W(|x - x_b|) over the body's samples: the fluid-side pressure and
 * drag terms of Akinci et al. 2012 (eq. 10 and 11) are each a kernel term
 * per sample-particle pair, so the weight follows where the force came
 * from without recomputing the solver's pair forces (which differ per
 * solver and per substep). It is an attribution: the contacts of a body sum
 * to what it received, each one is not a measured pair force. Buffers are
 * made at create; the step allocates nothing. */
#include "sph_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

sph_status sph_contacts_alloc(sph_world *w)
{
    const uint32_t cap = w->def.contact_event_capacity;
    if (!cap) return SPH_OK;
    const size_t bodies = w->body_cap ? w->body_cap : 1u;
    w->contacts = (sph_contact_event *)sph_mem_alloc(&w->alloc, (size_t)cap * sizeof(sph_contact_event));
    w->contact_weight = (float *)sph_mem_alloc(&w->alloc, (size_t)cap * sizeof(float));
    w->water_events = (sph_body_water_event *)sph_mem_alloc(&w->alloc, bodies * sizeof(sph_body_water_event));
    w->body_wet = (uint32_t *)sph_mem_alloc(&w->alloc, bodies * sizeof(uint32_t));
    if (!w->contacts || !w->contact_weight || !w->water_events || !w->body_wet) return SPH_ERR_OUT_OF_MEMORY;
    memset(w->body_wet, 0, bodies * sizeof(uint32_t));
    return SPH_OK;
}

void sph_contacts_free(sph_world *w)
{
    sph_mem_free(&w->alloc, w->contacts);
    sph_mem_free(&w->alloc, w->contact_weight);
    sph_mem_free(&w->alloc, w->water_events);
    sph_mem_free(&w->alloc, w->body_wet);
    w->contacts = NULL;
    w->contact_weight = NULL;
    w->water_events = NULL;
    w->body_wet = NULL;
}

sph_status sph_world_contact_events(const sph_world *w, const sph_contact_event **out_events,
                                    uint32_t *out_count, uint64_t *out_dropped)
{
    if (!w) return SPH_ERR_MISUSE;
    if (out_events) *out_events = w->contacts;
    if (out_count) *out_count = w->contact_count;
    if (out_dropped) *out_dropped = w->contacts_step_dropped;
    return SPH_OK;
}

sph_status sph_world_body_water_events(const sph_world *w, const sph_body_water_event **out_events,
                                       uint32_t *out_count)
{
    if (!w) return SPH_ERR_MISUSE;
    if (out_events) *out_events = w->water_events;
    if (out_count) *out_count = w->water_count;
    return SPH_OK;
}

static int by_particle(const void *a, const void *b)
{
    const sph_particle_id x = ((const sph_contact_event *)a)->particle,
                          y = ((const sph_contact_event *)b)->particle;
    return x < y ? -1 : x > y;
}

/* The weights ride in the events' impulse[0] while they are sorted. */
#define MARK_NONE UINT32_MAX
#define MARK_DROPPED (UINT32_MAX - 1u)

void sph_contacts_end_step(sph_world *w)
{
    w->contact_count = 0;
    w->contacts_step_dropped = 0;
    w->water_count = 0;
    w->stats.contacts = 0;
    if (!w->body_live) {
        memset(w->body_wet, 0, (w->body_cap ? w->body_cap : 1u) * sizeof(uint32_t));
        return;
    }
    sph_backend_sync_to_host(w, SPH_FIELD_X);
    sph_query_grid(w);
    const int dim = w->dim;
    const size_t d = (size_t)dim;
    const float h2 = w->h * w->h;
    const uint32_t cap = w->def.contact_event_capacity;
    uint32_t *mark = w->slot_map; /* scratch between steps: slot -> event (or a mark) */
    for (uint32_t s = 0; s < w->n; ++s) mark[s] = MARK_NONE;
    float *near2 = w->contact_weight; /* per event: the squared distance to its nearest sample */
    for (uint32_t body = 0; body < w->body_cap; ++body) {
        const sph_body *bd = &w->bodies[body];
        if (!bd->live) {
            w->body_wet[body] = 0;
            continue;
        }
        const sph_body_id id = sph_body_public_id(w, body);
        const uint32_t first = w->contact_count;
        uint32_t found = 0;
        double total = 0.0;
        for (uint32_t b = 0; b < w->nb; ++b) { /* sorted samples: a fixed order */
            if (w->bbody[b] != (int32_t)body) continue;
            const float *xb = w->bx + d * b;
            sph_i32 c[3];
            sph_grid_cell_of(&w->grid, xb, c);
            const int zr = dim == 3 ? 1 : 0;
            for (int oz = -zr; oz <= zr; ++oz)
                for (int oy = -1; oy <= 1; ++oy)
                    for (int ox = -1; ox <= 1; ++ox) {
                        const sph_i32 nx = c[0] + ox, ny = c[1] + oy, nz = c[2] + oz;
                        const uint32_t bk =
                            sph_cell_hash_sh(nx, ny, nz, w->grid.table_mask, w->grid.hash_shift);
                        for (uint32_t j = w->grid.cell_start[bk]; j < w->grid.cell_start[bk + 1]; ++j) {
                            const sph_i32 *cj = w->grid.cell + 3 * j;
                            if (cj[0] != nx || cj[1] != ny || cj[2] != nz) continue;
                            const uint32_t s = w->grid.perm[j];
                            const float *x = w->x + d * s;
                            float r2 = 0.0f;
                            for (size_t k = 0; k < d; ++k) r2 += (x[k] - xb[k]) * (x[k] - xb[k]);
                            if (r2 >= h2) continue;
                            const float wk = sph_kernel_w(&w->kern, r2);
                            total += (double)wk;
                            if (mark[s] == MARK_NONE) {
                                ++found;
                                if (w->contact_count >= cap) {
                                    mark[s] = MARK_DROPPED;
                                    continue;
                                }
                                const uint32_t e = w->contact_count++;
                                mark[s] = e;
                                sph_contact_event *ev = &w->contacts[e];
                                memset(ev, 0, sizeof *ev);
                                ev->body = id;
                                ev->particle = w->id[s];
                                near2[e] = INFINITY;
                            }
                            if (mark[s] == MARK_DROPPED) continue;
                            sph_contact_event *ev = &w->contacts[mark[s]];
                            ev->impulse[0] += wk; /* the weight, for now */
                            if (r2 < near2[mark[s]]) {
                                near2[mark[s]] = r2;
                                const float r = sqrtf(r2);
                                for (size_t k = 0; k < d; ++k) {
                                    ev->position[k] = 0.5f * (x[k] + xb[k]);
                                    ev->normal[k] = r > 0.0f ? (x[k] - xb[k]) / r : (k == 1 ? 1.0f : 0.0f);
                                }
                            }
                        }
                    }
        }
        /* the marks of this body's particles go back for the next body */
        for (uint32_t e = first; e < w->contact_count; ++e) {
            const sph_particle_id id = w->contacts[e].particle;
            const uint32_t r = sph_particles_rank_of_id(w, id);
            if (r != UINT32_MAX) mark[w->rank_slot[r]] = MARK_NONE;
        }
        if (found > w->contact_count - first) { /* some were dropped: clear their marks too */
            for (uint32_t s = 0; s < w->n; ++s) mark[s] = MARK_NONE;
            w->contacts_step_dropped += found - (w->contact_count - first);
            w->stats.contacts_dropped += found - (w->contact_count - first);
        }
        qsort(w->contacts + first, w->contact_count - first, sizeof(sph_contact_event), by_particle);
        for (uint32_t e = first; e < w->contact_count; ++e) {
            sph_contact_event *ev = &w->contacts[e];
            const double share = total > 0.0 ? (double)ev->impulse[0] / total : 0.0;
            for (size_t k = 0; k < 3; ++k) ev->impulse[k] = k < d ? (float)(bd->impulse[k] * share) : 0.0f;
        }
        w->stats.contacts += found;
        /* wet: the id of the body that touched fluid (a new body in the slot starts dry) */
        const int wet = found > 0, was = w->body_wet[body] == id;
        if (wet != was) {
            sph_body_water_event *we = &w->water_events[w->water_count++];
            we->body = id;
            we->entered = wet;
            we->contacts = found;
        }
        w->body_wet[body] = wet ? id : 0u;
    }
}
