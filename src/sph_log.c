/* SPDX-License-Identifier: MIT */
/* Logging through the def's logger hook (stderr for warnings and errors when
 * none is given). Messages are formatted into a stack buffer: no allocation. */
#include "sph_internal.h"

#include <stdarg.h>
#include <stdio.h>

static const char *level_name(sph_log_level level)
{
    switch (level) {
    case SPH_LOG_DEBUG: return "debug";
    case SPH_LOG_INFO: return "info";
    case SPH_LOG_WARN: return "warning";
    default: return "error";
    }
}

static void log_v(const sph_logger *lg, sph_log_level level, const char *fmt, va_list ap)
{
    if (!lg || level < lg->min_level) return;
    char msg[512];
    vsnprintf(msg, sizeof msg, fmt, ap);
    if (lg->fn)
        lg->fn(level, msg, lg->user);
    else
        fprintf(stderr, "libsph %s: %s\n", level_name(level), msg);
}

void sph_log(const sph_logger *lg, sph_log_level level, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    log_v(lg, level, fmt, ap);
    va_end(ap);
}

sph_status sph_fail(const sph_logger *lg, sph_status status, const char *func, const char *fmt, ...)
{
    if (!lg || SPH_LOG_ERROR < lg->min_level) return status;
    char msg[448];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    sph_log(lg, SPH_LOG_ERROR, "%s: %s (%s)", func, msg, sph_status_name(status));
    return status;
}
