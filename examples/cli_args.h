/* SPDX-License-Identifier: MIT */
/* Command-line values for the examples (render_osmesa.c, sdl_fluid.c). */
#ifndef CLI_ARGS_H
#define CLI_ARGS_H

#include <errno.h>
#include <stdlib.h>

/* *out = s as a whole decimal int within +-1e9; 0 (and *out untouched) if s
 * is not one. */
static inline int parse_int(const char *s, int *out)
{
    char *end = NULL;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end != '\0' || v < -1000000000L || v > 1000000000L) return 0;
    *out = (int)v;
    return 1;
}

#endif
