/* SPDX-License-Identifier: MIT */
/* A NaN planted in a world from inside, for the tests of the step's
 * rollback: the public API refuses every input that could make one (sph.h,
 * the input limits), so these tests reach into the internal arrays (src/ is
 * on the tests' include path). */
#ifndef SPH_TEST_POISON_H
#define SPH_TEST_POISON_H

#include <math.h>

#include "sph_internal.h"

/* The velocity of the particle in the last slot (right after
 * sph_world_add_particles: the last one added) becomes NaN, on the host and,
 * for a device backend, on the device. The next step fails and rolls back. */
static inline void test_poison_last_particle(sph_world *w)
{
    sph_backend_sync_to_host(w, SPH_FIELD_ALL);
    w->v[(size_t)w->dim * (w->n - 1)] = NAN;
    sph_backend_host_changed(w);
}

#endif
