/* SPDX-License-Identifier: MIT */
/* Helpers shared by the cmocka tests: a logger that records the last message,
 * a capture of stderr (for the messages that have no logger to go to) and a
 * counting allocator. */
#ifndef SPH_TEST_UTIL_H
#define SPH_TEST_UTIL_H

/* include this first in every test: it asks for posix_memalign */
#ifndef _POSIX_C_SOURCE
#define _POSIX_C_SOURCE 200112L
#endif

#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>
#ifdef _WIN32
#include <io.h> /* dup, dup2, close; malloc.h: _aligned_malloc */
#include <malloc.h>
#else
#include <unistd.h>
#endif

#include "sph.h"

typedef struct test_log {
    int count;
    sph_log_level last_level;
    char last[512];
} test_log;

static inline void test_log_fn(sph_log_level level, const char *message, void *user)
{
    test_log *t = (test_log *)user;
    t->count++;
    t->last_level = level;
    strncpy(t->last, message, sizeof t->last - 1);
    t->last[sizeof t->last - 1] = '\0';
}

/* Captures what is written to stderr between begin and end (the messages of
 * calls that have no def, hence no logger), so expected errors are checked
 * instead of printed. end returns the text, cut to sizeof c->text - 1. */
typedef struct test_stderr {
    int saved;
    FILE *tmp;
    char text[1024];
} test_stderr;

static inline void test_stderr_begin(test_stderr *c)
{
    fflush(stderr);
    c->tmp = tmpfile();
    c->saved = dup(fileno(stderr));
    assert_non_null(c->tmp);
    assert_true(c->saved >= 0);
    assert_true(dup2(fileno(c->tmp), fileno(stderr)) >= 0);
}

static inline const char *test_stderr_end(test_stderr *c)
{
    fflush(stderr);
    dup2(c->saved, fileno(stderr));
    close(c->saved);
    rewind(c->tmp);
    size_t n = fread(c->text, 1, sizeof c->text - 1, c->tmp);
    c->text[n] = '\0';
    fclose(c->tmp);
    return c->text;
}

/* Counts live allocations and bytes; fail_after >= 0 makes the N-th
 * allocation from now return NULL. */
typedef struct test_alloc {
    long allocs, frees, live;
    long fail_after;
} test_alloc;

static inline void *test_alloc_fn(size_t size, size_t align, void *user)
{
    test_alloc *t = (test_alloc *)user;
    if (t->fail_after == 0) return NULL;
    if (t->fail_after > 0) t->fail_after--;
    void *p = NULL;
    if (align < sizeof(void *)) align = sizeof(void *);
#ifdef _WIN32 /* no posix_memalign there; its own aligned pair */
    p = _aligned_malloc(size, align);
#else
    if (posix_memalign(&p, align, size) != 0) p = NULL;
#endif
    if (p) {
        t->allocs++;
        t->live++;
    }
    return p;
}

static inline void test_free_fn(void *ptr, void *user)
{
    test_alloc *t = (test_alloc *)user;
    if (!ptr) return;
    t->frees++;
    t->live--;
#ifdef _WIN32
    _aligned_free(ptr);
#else
    free(ptr);
#endif
}

/* The def most tests were written against: sph_world_def_default() before
 * the frame solver became the default (issue 21), the seed's WCSPH on the
 * scalar reference path. A test of another solver or backend says so. */
static inline sph_world_def test_def_wcsph(void)
{
    sph_world_def d = sph_world_def_default();
    d.solver = SPH_SOLVER_WCSPH;
    d.backend = SPH_BACKEND_SCALAR;
    return d;
}

/* A def with a recording logger (so bad-input tests stay quiet and can check
 * that a message was logged). */
static inline sph_world_def test_def(int dim, test_log *log)
{
    sph_world_def d = test_def_wcsph();
    d.dim = dim;
    d.particle_capacity = 4096;
    d.boundary_capacity = 8192;
    /* SPH_TEST_BACKEND=opencl (or simd) runs a test program's worlds on OpenCL (SIMD) */
    const char *backend = getenv("SPH_TEST_BACKEND");
    if (backend && !strcmp(backend, "opencl")) d.backend = SPH_BACKEND_OPENCL;
    if (backend && !strcmp(backend, "simd")) d.backend = SPH_BACKEND_SIMD;
    if (log) {
        memset(log, 0, sizeof *log);
        d.logger.fn = test_log_fn;
        d.logger.user = log;
    }
    return d;
}

#endif
