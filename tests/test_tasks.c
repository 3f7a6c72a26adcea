/* SPDX-License-Identifier: MIT */
/* The task runner (src/sph_tasks.c): every item of a job runs exactly once,
 * on a worker index the def allows, inline and on the built-in pool; and a
 * worker that finishes its home share takes items of a share whose owner is
 * held up (the stealing that keeps a busy core from stalling a pass). */
#include "test_util.h"

#include "sph_internal.h"

static const sph_allocator heap = {NULL, NULL, NULL};

#define MAX_ITEMS 1000

typedef struct job {
    int runs[MAX_ITEMS];        /* times each item ran */
    uint32_t worker[MAX_ITEMS]; /* the worker that ran it */
    uint32_t workers;
    int bad_range;
    /* stealing test: items of the caller's share wait on the caller until
     * another worker has run one of them */
    uint32_t held_share_end;
    int stolen;
} job;

static void count_items(uint32_t start, uint32_t end, uint32_t worker, void *ctx)
{
    job *j = (job *)ctx;
    if (start >= end || end > MAX_ITEMS || worker >= j->workers) {
        j->bad_range = 1;
        return;
    }
    for (uint32_t k = start; k < end; ++k) {
        j->runs[k]++;
        j->worker[k] = worker;
    }
}

static sph_tasks *make_pool(uint32_t workers)
{
    sph_world_def def = test_def_wcsph();
    def.worker_count = workers;
    sph_tasks *t = NULL;
    assert_int_equal(sph_tasks_create(&def, &heap, NULL, &t), SPH_OK);
    assert_non_null(t);
    return t;
}

static void check_once(const job *j, uint32_t count)
{
    assert_false(j->bad_range);
    for (uint32_t k = 0; k < count; ++k) assert_int_equal(j->runs[k], 1);
}

static void test_every_item_once(void **state)
{
    (void)state;
    static const uint32_t counts[] = {1, 2, 3, 7, 64, 256, 257, MAX_ITEMS};
    for (uint32_t workers = 0; workers <= 4; ++workers) {
        sph_tasks *t = make_pool(workers);
        for (size_t c = 0; c < sizeof counts / sizeof counts[0]; ++c)
            for (int rep = 0; rep < 20; ++rep) { /* pool threads wake, spin or sleep between jobs */
                static job j;
                memset(&j, 0, sizeof j);
                j.workers = workers > 1 ? workers : 1;
                sph_tasks_run(t, count_items, counts[c], &j);
                check_once(&j, counts[c]);
            }
        sph_tasks_destroy(t, &heap);
    }
}

static void held_items(uint32_t start, uint32_t end, uint32_t worker, void *ctx)
{
    job *j = (job *)ctx;
    count_items(start, end, worker, ctx);
    if (start >= j->held_share_end) return;
    if (worker != 0) {
        __atomic_store_n(&j->stolen, 1, __ATOMIC_RELEASE);
        return;
    }
    /* the caller holds on to its first range until another worker has taken
     * one of its share (at most 10 s, so a broken runner fails, not hangs) */
    const double t0 = sph_seconds_now();
    while (!__atomic_load_n(&j->stolen, __ATOMIC_ACQUIRE) && sph_seconds_now() - t0 < 10.0) {
    }
}

static void test_idle_worker_steals(void **state)
{
    (void)state;
    sph_tasks *t = make_pool(2);
    static job j;
    memset(&j, 0, sizeof j);
    j.workers = 2;
    j.held_share_end = 128; /* the caller's home share of 256 items on 2 workers */
    sph_tasks_run(t, held_items, 256, &j);
    check_once(&j, 256);
    assert_true(j.stolen);
    uint32_t by_pool = 0;
    for (uint32_t k = 0; k < 128; ++k) by_pool += j.worker[k] != 0;
    assert_true(by_pool > 0);
    sph_tasks_destroy(t, &heap);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_item_once),
        cmocka_unit_test(test_idle_worker_steals),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
