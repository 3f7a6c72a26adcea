/* SPDX-License-Identifier: MIT */
/* Running a pass's work items on several threads: through the host's job
 * system (def.enqueue_task / finish_task, Box2D v3's parallel-for form), or a
 * small built-in pthread pool of def.worker_count - 1 threads, or inline on
 * the calling thread. The library starts threads only in the second case.
 *
 * Items are fixed-size chunks chosen by the caller, never by the thread
 * count; each chunk writes its own partial results, which the caller
 * combines in chunk order. That is what keeps a step bitwise the same on 1,
 * 2 or 64 threads.
 *
 * The pool gives each worker the same home share of every job (worker k of
 * W: items [k count / W, (k + 1) count / W)), so a chunk's particles are
 * touched by the same core pass after pass and stay in its cache; a worker
 * that finishes its share early takes ranges from the back of the largest
 * share left, which balances a core slowed by other work. Handing ranges out
 * first come, first served had moved most chunks to the other core between
 * passes: on a 2-core AMD EPYC (Zen 2) VM, the 2D dam break at 64k ran 1.32x
 * faster on 2 threads than on 1; with home shares 1.89x (the write-back of
 * the sort 0.46 -> 0.08 ms, the density pass 3.5 -> 2.8 ms). */
#define _POSIX_C_SOURCE 200112L
#include "sph_internal.h"

#include <pthread.h>
#include <string.h>

struct sph_tasks {
    sph_enqueue_task_fn *enqueue;
    sph_finish_task_fn *finish;
    void *user;
    uint32_t workers;

    /* the built-in pool (thread_count > 0 only) */
    uint32_t thread_count;
    pthread_t threads[SPH_MAX_WORKERS];
    pthread_mutex_t mu;
    pthread_cond_t wake, done;
    uint64_t generation; /* bumped for each job */
    int quit;
    sph_task_fn *fn;
    void *ctx;
    uint32_t count, grain, finished;
    uint32_t lo[SPH_MAX_WORKERS], hi[SPH_MAX_WORKERS]; /* the items of each worker's share not yet taken */
    uint32_t worker_ids;                               /* hands out worker_index 1.. to pool threads */
};

/* A pass takes tens of microseconds to a few milliseconds and the next one
 * follows at once, so a waiting thread first spins a while on the counter it
 * waits for, outside the lock, before it sleeps on the condition variable:
 * a futex wake-up costs about as much as the smaller passes (reorder and
 * write-back) take, and a step has ten passes. The spin is bounded (about
 * 2000 pauses, 10-100 us), so an idle world's pool threads still sleep.
 * Compilers without GNU atomics only sleep. */
#if defined(__GNUC__)
#define SPH_SPIN_ITERS 2000
#define SPH_LOAD(p) __atomic_load_n((p), __ATOMIC_ACQUIRE)
#define SPH_STORE(p, v) __atomic_store_n((p), (v), __ATOMIC_RELEASE)
#if defined(__x86_64__) || defined(__i386__)
#define SPH_CPU_RELAX() __builtin_ia32_pause()
#elif defined(__aarch64__)
#define SPH_CPU_RELAX() __asm__ __volatile__("yield")
#else
#define SPH_CPU_RELAX() ((void)0)
#endif
#else
#define SPH_SPIN_ITERS 0
#define SPH_LOAD(p) (*(p))
#define SPH_STORE(p, v) (*(p) = (v))
#define SPH_CPU_RELAX() ((void)0)
#endif

/* Spins (mu not held) while *word == value, at most SPH_SPIN_ITERS times. */
static void spin_while_equal_u64(const uint64_t *word, uint64_t value)
{
    for (int k = 0; k < SPH_SPIN_ITERS && SPH_LOAD(word) == value; ++k) SPH_CPU_RELAX();
}

static void spin_while_below(const uint32_t *word, uint32_t target)
{
    for (int k = 0; k < SPH_SPIN_ITERS && SPH_LOAD(word) < target; ++k) SPH_CPU_RELAX();
}

/* The next range for worker: from the front of its own share, else from
 * the back of the largest share left (whose owner works from its front);
 * 0 when nothing is left. Call with mu held. */
static int take_range(sph_tasks *t, uint32_t worker, uint32_t *start, uint32_t *end)
{
    if (t->lo[worker] < t->hi[worker]) {
        *start = t->lo[worker];
        *end = t->hi[worker] - *start > t->grain ? *start + t->grain : t->hi[worker];
        t->lo[worker] = *end;
        return 1;
    }
    uint32_t victim = worker, most = 0;
    for (uint32_t k = 0; k <= t->thread_count; ++k)
        if (t->hi[k] - t->lo[k] > most) {
            most = t->hi[k] - t->lo[k];
            victim = k;
        }
    if (most == 0) return 0;
    *end = t->hi[victim];
    *start = most > t->grain ? *end - t->grain : t->lo[victim];
    t->hi[victim] = *start;
    return 1;
}

/* Takes ranges of the current job until none is left; call with mu held. */
static void run_ranges(sph_tasks *t, uint32_t worker)
{
    uint32_t start, end;
    while (take_range(t, worker, &start, &end)) {
        sph_task_fn *fn = t->fn;
        void *ctx = t->ctx;
        pthread_mutex_unlock(&t->mu);
        fn(start, end, worker, ctx);
        pthread_mutex_lock(&t->mu);
        SPH_STORE(&t->finished, t->finished + (end - start));
        if (t->finished == t->count) pthread_cond_broadcast(&t->done);
    }
}

static void *pool_main(void *arg)
{
    sph_tasks *t = (sph_tasks *)arg;
    pthread_mutex_lock(&t->mu);
    const uint32_t worker = ++t->worker_ids;
    /* 0, not the current generation: a thread that starts after the first
     * job was posted still takes its part of it (a finished job has no
     * ranges left, so a later start finds nothing to do) */
    uint64_t seen = 0;
    for (;;) {
        if (!t->quit && t->generation == seen) {
            pthread_mutex_unlock(&t->mu);
            spin_while_equal_u64(&t->generation, seen);
            pthread_mutex_lock(&t->mu);
        }
        while (!t->quit && t->generation == seen) pthread_cond_wait(&t->wake, &t->mu);
        if (t->quit) break;
        seen = t->generation;
        run_ranges(t, worker);
    }
    pthread_mutex_unlock(&t->mu);
    return NULL;
}

static void pool_stop(sph_tasks *t)
{
    pthread_mutex_lock(&t->mu);
    t->quit = 1;
    pthread_cond_broadcast(&t->wake);
    pthread_mutex_unlock(&t->mu);
    for (uint32_t k = 0; k < t->thread_count; ++k) pthread_join(t->threads[k], NULL);
    pthread_cond_destroy(&t->wake);
    pthread_cond_destroy(&t->done);
    pthread_mutex_destroy(&t->mu);
    t->thread_count = 0;
}

sph_status sph_tasks_create(const sph_world_def *def, const sph_allocator *a, const sph_logger *lg,
                            sph_tasks **out)
{
    *out = NULL;
    sph_tasks *t = (sph_tasks *)sph_mem_alloc(a, sizeof *t);
    if (!t) return SPH_ERR_OUT_OF_MEMORY;
    memset(t, 0, sizeof *t);
    t->enqueue = def->enqueue_task;
    t->finish = def->finish_task;
    t->user = def->user_task_context;
    t->workers = def->worker_count;
    if (!t->enqueue && t->workers > 1) {
        if (pthread_mutex_init(&t->mu, NULL) != 0) goto fail_mutex;
        if (pthread_cond_init(&t->wake, NULL) != 0) goto fail_wake;
        if (pthread_cond_init(&t->done, NULL) != 0) goto fail_done;
        for (uint32_t k = 0; k + 1 < t->workers; ++k) {
            if (pthread_create(&t->threads[k], NULL, pool_main, t) != 0) {
                sph_log(lg, SPH_LOG_ERROR, "sph_world_create: could only start %u of %u pool threads",
                        (unsigned)k, (unsigned)(t->workers - 1));
                pool_stop(t);
                sph_mem_free(a, t);
                return SPH_ERR_OUT_OF_MEMORY;
            }
            t->thread_count = k + 1;
        }
        sph_log(lg, SPH_LOG_INFO, "started a pool of %u threads (worker_count %u)", (unsigned)t->thread_count,
                (unsigned)t->workers);
    }
    *out = t;
    return SPH_OK;
fail_done:
    pthread_cond_destroy(&t->wake);
fail_wake:
    pthread_mutex_destroy(&t->mu);
fail_mutex:
    sph_log(lg, SPH_LOG_ERROR, "sph_world_create: pthread mutex/condition init failed");
    sph_mem_free(a, t);
    return SPH_ERR_OUT_OF_MEMORY;
}

void sph_tasks_destroy(sph_tasks *t, const sph_allocator *a)
{
    if (!t) return;
    if (t->thread_count) pool_stop(t);
    sph_mem_free(a, t);
}

void sph_tasks_run(sph_tasks *t, sph_task_fn *fn, uint32_t count, void *ctx)
{
    if (count == 0) return;
    if (t->enqueue) {
        void *h = t->enqueue(fn, count, 1, ctx, t->user);
        if (h) t->finish(h, t->user);
        return;
    }
    if (t->thread_count == 0 || count == 1) {
        fn(0, count, 0, ctx);
        return;
    }
    pthread_mutex_lock(&t->mu);
    t->fn = fn;
    t->ctx = ctx;
    t->count = count;
    t->finished = 0;
    const uint32_t shares = t->thread_count + 1;
    for (uint32_t k = 0; k < shares; ++k) {
        t->lo[k] = (uint32_t)((uint64_t)count * k / shares);
        t->hi[k] = (uint32_t)((uint64_t)count * (k + 1) / shares);
    }
    /* ranges of a sixteenth of a share: what a worker steals at a time, fine
     * enough that a core slowed by other work is not waited for long (with
     * quarters one thread sat idle for up to an eighth of a pass); the split
     * never changes results */
    t->grain = count / (16 * t->workers);
    if (t->grain < 1) t->grain = 1;
    SPH_STORE(&t->generation, t->generation + 1);
    pthread_cond_broadcast(&t->wake);
    run_ranges(t, 0);
    if (t->finished < t->count) {
        pthread_mutex_unlock(&t->mu);
        spin_while_below(&t->finished, t->count);
        pthread_mutex_lock(&t->mu);
    }
    while (t->finished < t->count) pthread_cond_wait(&t->done, &t->mu);
    t->fn = NULL;
    pthread_mutex_unlock(&t->mu);
}
