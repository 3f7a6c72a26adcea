/* SPDX-License-Identifier: MIT */
/* A small stand-in for the part of cmocka's API the core tests use, for the
 * Windows cross build (make test-windows): Debian has no mingw-w64 cmocka,
 * and only that build puts this directory on the include path. One test
 * program is one translation unit, so everything is static here.
 *
 * Same contract as cmocka where the tests can tell: a failed assertion ends
 * the test (longjmp back to the runner) and counts it failed, skip() ends it
 * skipped, integers compare as the widest unsigned type, the filters are
 * globs with * and ?, and a group returns its number of failed tests. What
 * cmocka also does and the tests here do not need (mocks, leak checks,
 * signal catching, XML output) is left out. */
#ifndef SPH_MINGW_CMOCKA_H
#define SPH_MINGW_CMOCKA_H

#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void (*CMUnitTestFunction)(void **state);
typedef int (*CMFixtureFunction)(void **state);

struct CMUnitTest {
    const char *name;
    CMUnitTestFunction test_func;
    CMFixtureFunction setup_func;
    CMFixtureFunction teardown_func;
    void *initial_state;
};

#define cmocka_unit_test(f)                                                                                  \
    {                                                                                                        \
#f, f, NULL, NULL, NULL                                                                              \
    }
#define cmocka_unit_test_setup_teardown(f, setup, teardown)                                                  \
    {                                                                                                        \
#f, f, setup, teardown, NULL                                                                         \
    }

static jmp_buf sph_cm_jump;
static int sph_cm_in_test;
static const char *sph_cm_filter, *sph_cm_skip_filter;

enum { SPH_CM_FAILED = 1, SPH_CM_SKIPPED = 2 };

static inline void print_message(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vprintf(fmt, ap);
    va_end(ap);
    fflush(stdout);
}

static inline void print_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fflush(stderr);
}

/* Ends the running test; outside one (a group fixture) there is nowhere to
 * go back to, so the program stops. */
static inline void sph_cm_end(int how)
{
    if (sph_cm_in_test) longjmp(sph_cm_jump, how);
    print_error("cmocka stand-in: an assertion failed outside a test\n");
    exit(1);
}

static inline void sph_cm_fail(const char *file, int line, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "[   ERROR  ] --- ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n[   LINE   ] --- %s:%d: error: Failure!\n", file, line);
    va_end(ap);
    fflush(stderr);
    sph_cm_end(SPH_CM_FAILED);
}

static inline void sph_cm_int(unsigned long long a, unsigned long long b, int want_equal, const char *file,
                              int line)
{
    if ((a == b) != want_equal)
        sph_cm_fail(file, line, "%llu (%#llx) %s %llu (%#llx)", a, a, want_equal ? "!=" : "==", b, b);
}

static inline void sph_cm_float(float a, float b, float eps, const char *file, int line)
{
    if (!(fabsf(a - b) <= eps))
        sph_cm_fail(file, line, "%f != %f (epsilon %f)", (double)a, (double)b, (double)eps);
}

static inline void sph_cm_string(const char *a, const char *b, int want_equal, const char *file, int line)
{
    const int equal = a && b ? strcmp(a, b) == 0 : a == b;
    if (equal != want_equal)
        sph_cm_fail(file, line, "\"%s\" %s \"%s\"", a ? a : "(null)",
                    want_equal ? "!=" : "==", b ? b : "(null)");
}

static inline void sph_cm_memory(const void *a, const void *b, size_t n, const char *file, int line)
{
    if (!a || !b || memcmp(a, b, n) != 0) sph_cm_fail(file, line, "%zu bytes differ", n);
}

#define assert_true(c) ((c) ? (void)0 : sph_cm_fail(__FILE__, __LINE__, "%s", #c))
#define assert_false(c) (!(c) ? (void)0 : sph_cm_fail(__FILE__, __LINE__, "%s", #c))
#define assert_non_null(p) assert_true((p) != NULL)
#define assert_null(p) assert_true((p) == NULL)
#define assert_ptr_equal(a, b) assert_true((const void *)(a) == (const void *)(b))
#define assert_int_equal(a, b)                                                                               \
    sph_cm_int((unsigned long long)(a), (unsigned long long)(b), 1, __FILE__, __LINE__)
#define assert_int_not_equal(a, b)                                                                           \
    sph_cm_int((unsigned long long)(a), (unsigned long long)(b), 0, __FILE__, __LINE__)
#define assert_float_equal(a, b, eps) sph_cm_float((float)(a), (float)(b), (float)(eps), __FILE__, __LINE__)
#define assert_string_equal(a, b) sph_cm_string((a), (b), 1, __FILE__, __LINE__)
#define assert_string_not_equal(a, b) sph_cm_string((a), (b), 0, __FILE__, __LINE__)
#define assert_memory_equal(a, b, n) sph_cm_memory((a), (b), (size_t)(n), __FILE__, __LINE__)
#define fail() sph_cm_fail(__FILE__, __LINE__, "fail()")
#define fail_msg(...) sph_cm_fail(__FILE__, __LINE__, __VA_ARGS__)
#define skip() sph_cm_end(SPH_CM_SKIPPED)

static inline void cmocka_set_test_filter(const char *pattern) { sph_cm_filter = pattern; }
static inline void cmocka_set_skip_filter(const char *pattern) { sph_cm_skip_filter = pattern; }

/* Glob match, * (any run) and ? (any one character). */
static inline int sph_cm_glob(const char *p, const char *s)
{
    if (*p == '\0') return *s == '\0';
    if (*p == '*') return sph_cm_glob(p + 1, s) || (*s && sph_cm_glob(p, s + 1));
    if (*s && (*p == '?' || *p == *s)) return sph_cm_glob(p + 1, s + 1);
    return 0;
}

/* One test with its fixtures: 0 passed, else SPH_CM_FAILED or SPH_CM_SKIPPED. */
static inline int sph_cm_run_one(const struct CMUnitTest *t, void *group_state)
{
    void *volatile state = t->initial_state ? t->initial_state : group_state;
    volatile int how = 0;
    sph_cm_in_test = 1;
    int jumped = setjmp(sph_cm_jump);
    if (jumped == 0) {
        if (t->setup_func && t->setup_func((void **)&state) != 0) how = SPH_CM_FAILED;
        if (how == 0) t->test_func((void **)&state);
    } else {
        how = jumped;
    }
    if (t->teardown_func && t->teardown_func((void **)&state) != 0 && how == 0) how = SPH_CM_FAILED;
    sph_cm_in_test = 0;
    return how;
}

static inline int sph_cm_run_group(const char *name, const struct CMUnitTest *tests, size_t count,
                                   CMFixtureFunction setup, CMFixtureFunction teardown)
{
    void *state = NULL;
    size_t run = 0, failed = 0, skipped = 0;
    if (setup && setup(&state) != 0) {
        print_error("[  ERROR   ] %s: group setup failed\n", name);
        return (int)count;
    }
    for (size_t i = 0; i < count; ++i) {
        const char *n = tests[i].name;
        if (sph_cm_filter && !sph_cm_glob(sph_cm_filter, n)) continue;
        if (sph_cm_skip_filter && sph_cm_glob(sph_cm_skip_filter, n)) continue;
        print_message("[ RUN      ] %s\n", n);
        const int how = sph_cm_run_one(&tests[i], state);
        ++run;
        if (how == SPH_CM_FAILED) ++failed;
        if (how == SPH_CM_SKIPPED) ++skipped;
        print_message("%s %s\n",
                      how == SPH_CM_FAILED ? "[  FAILED  ]"
                      : how                ? "[  SKIPPED ]"
                                           : "[       OK ]",
                      n);
    }
    if (teardown) teardown(&state);
    print_message("[==========] %s: %zu test(s) run.\n", name, run);
    print_message("[  PASSED  ] %zu test(s).\n", run - failed - skipped);
    if (skipped) print_message("[  SKIPPED ] %zu test(s).\n", skipped);
    if (failed) print_message("[  FAILED  ] %zu test(s).\n", failed);
    return (int)failed;
}

#define cmocka_run_group_tests(group, setup, teardown)                                                       \
    sph_cm_run_group(#group, group, sizeof group / sizeof group[0], setup, teardown)
#define cmocka_run_group_tests_name(name, group, setup, teardown)                                            \
    sph_cm_run_group(name, group, sizeof group / sizeof group[0], setup, teardown)

#endif
