/* SPDX-License-Identifier: MIT */
/* A monotonic clock for per-pass timings. */
#define _POSIX_C_SOURCE 199309L
#include "sph_internal.h"

#include <time.h>

double sph_seconds_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
