/* SPDX-License-Identifier: MIT */
/* Memory through the def's allocator hook; the default aligns malloc'ed
 * blocks to 64 bytes (cache lines, widest SIMD loads) by over-allocating. */
#include "sph_internal.h"

#include <stdlib.h>

#define SPH_ALIGN 64

void *sph_mem_alloc(const sph_allocator *a, size_t size)
{
    if (size == 0) size = 1;
    if (a->alloc) return a->alloc(size, SPH_ALIGN, a->user);
    const size_t header = sizeof(void *); /* room to remember the raw block */
    if (size > SIZE_MAX - SPH_ALIGN - header) return NULL;
    unsigned char *raw = (unsigned char *)malloc(size + SPH_ALIGN + header);
    if (!raw) return NULL;
    uintptr_t start = (uintptr_t)(raw + header);
    uintptr_t aligned = (start + (SPH_ALIGN - 1)) & ~(uintptr_t)(SPH_ALIGN - 1);
    ((void **)aligned)[-1] = raw; /* remember the block for free */
    return (void *)aligned;
}

void sph_mem_free(const sph_allocator *a, void *ptr)
{
    if (!ptr) return;
    if (a->free) {
        a->free(ptr, a->user);
        return;
    }
    free(((void **)ptr)[-1]);
}
