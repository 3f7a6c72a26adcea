/* SPDX-License-Identifier: MIT */
/* OpenCL programs: sources (embedded at build time, or read from a directory
 * for kernel development), the build with its log going to the logger, and an
 * in-process cache keyed by context, device and options, so the second world
 * with the same dimension, kernel, EOS and effects skips the build (PoCL's
 * first build takes ~0.7 s). Contexts are shared per device for the same
 * reason: a program belongs to one context.
 *
 * The cache is process-wide state, the library's only: it is not locked, so
 * OpenCL worlds must be created from one thread at a time (documented in
 * sph_opencl.h). sph_opencl_release_cache() empties it. */
#include "sph_opencl_internal.h"

#include <stdio.h>
#include <string.h>

static long live_objects;

void sph_cl_track(long delta) { live_objects += delta; }
long sph_cl_live_objects(void) { return live_objects; }

const char *sph_cl_error_name(cl_int err)
{
    switch (err) {
#define SPH_CL_ERR_(e)                                                                                       \
    case e: return #e;
        SPH_CL_ERR_(CL_SUCCESS)
        SPH_CL_ERR_(CL_DEVICE_NOT_FOUND)
        SPH_CL_ERR_(CL_DEVICE_NOT_AVAILABLE)
        SPH_CL_ERR_(CL_COMPILER_NOT_AVAILABLE)
        SPH_CL_ERR_(CL_MEM_OBJECT_ALLOCATION_FAILURE)
        SPH_CL_ERR_(CL_OUT_OF_RESOURCES)
        SPH_CL_ERR_(CL_OUT_OF_HOST_MEMORY)
        SPH_CL_ERR_(CL_BUILD_PROGRAM_FAILURE)
        SPH_CL_ERR_(CL_INVALID_VALUE)
        SPH_CL_ERR_(CL_INVALID_PLATFORM)
        SPH_CL_ERR_(CL_INVALID_DEVICE)
        SPH_CL_ERR_(CL_INVALID_CONTEXT)
        SPH_CL_ERR_(CL_INVALID_COMMAND_QUEUE)
        SPH_CL_ERR_(CL_INVALID_MEM_OBJECT)
        SPH_CL_ERR_(CL_INVALID_BUILD_OPTIONS)
        SPH_CL_ERR_(CL_INVALID_PROGRAM)
        SPH_CL_ERR_(CL_INVALID_KERNEL_NAME)
        SPH_CL_ERR_(CL_INVALID_KERNEL)
        SPH_CL_ERR_(CL_INVALID_ARG_INDEX)
        SPH_CL_ERR_(CL_INVALID_ARG_VALUE)
        SPH_CL_ERR_(CL_INVALID_ARG_SIZE)
        SPH_CL_ERR_(CL_INVALID_KERNEL_ARGS)
        SPH_CL_ERR_(CL_INVALID_WORK_GROUP_SIZE)
        SPH_CL_ERR_(CL_INVALID_GLOBAL_WORK_SIZE)
        SPH_CL_ERR_(CL_INVALID_BUFFER_SIZE)
        SPH_CL_ERR_(CL_INVALID_OPERATION)
#undef SPH_CL_ERR_
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR";
    default: return "an unlisted OpenCL error";
    }
}

#define SPH_CL_CACHE_MAX 32
#define SPH_CL_KEY_MAX 1024

typedef struct program_entry {
    cl_context ctx;
    cl_device_id dev;
    char key[SPH_CL_KEY_MAX];
    cl_program program;
} program_entry;

typedef struct context_entry {
    cl_device_id dev;
    cl_context ctx;
} context_entry;

static program_entry programs[SPH_CL_CACHE_MAX];
static int program_count;
static context_entry contexts[SPH_CL_CACHE_MAX];
static int context_count;

void sph_opencl_release_cache(void)
{
    /* CL reference counts keep whatever a live world retained */
    for (int i = 0; i < program_count; ++i) {
        clReleaseProgram(programs[i].program);
        clReleaseContext(programs[i].ctx);
        sph_cl_track(-2);
    }
    program_count = 0;
    for (int i = 0; i < context_count; ++i) {
        clReleaseContext(contexts[i].ctx);
        sph_cl_track(-1);
    }
    context_count = 0;
}

sph_status sph_cl_context_for(cl_device_id dev, const sph_logger *lg, cl_context *out)
{
    for (int i = 0; i < context_count; ++i)
        if (contexts[i].dev == dev) {
            clRetainContext(contexts[i].ctx);
            sph_cl_track(1);
            *out = contexts[i].ctx;
            return SPH_OK;
        }
    cl_int err = CL_SUCCESS;
    cl_context ctx = clCreateContext(NULL, 1, &dev, NULL, NULL, &err);
    if (!ctx || err != CL_SUCCESS)
        return sph_fail(lg, SPH_ERR_BACKEND_UNAVAILABLE, "sph_world_create", "clCreateContext: %s",
                        sph_cl_error_name(err));
    sph_cl_track(1);
    if (context_count < SPH_CL_CACHE_MAX) { /* the cache keeps the creation reference */
        contexts[context_count].dev = dev;
        contexts[context_count++].ctx = ctx;
        clRetainContext(ctx);
        sph_cl_track(1);
    }
    *out = ctx;
    return SPH_OK;
}

/* Reads a whole file into memory from the allocator (NULL on failure). */
static char *read_file(const char *path, const sph_allocator *a)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    char *buf = NULL;
    long len = -1;
    if (fseek(f, 0, SEEK_END) == 0) len = ftell(f);
    if (len >= 0 && fseek(f, 0, SEEK_SET) == 0 && (buf = (char *)sph_mem_alloc(a, (size_t)len + 1)) != NULL) {
        if (fread(buf, 1, (size_t)len, f) != (size_t)len) {
            sph_mem_free(a, buf);
            buf = NULL;
        } else {
            buf[len] = '\0';
        }
    }
    fclose(f);
    return buf;
}

static const char *base_name(const char *path)
{
    const char *s = strrchr(path, '/');
    return s ? s + 1 : path;
}

/* Creates the program from the embedded lines, or from src_dir's .cl files
 * after the embedded src/sph_formulas.h (file 0). */
static sph_status create_program(cl_context ctx, const char *src_dir, const sph_allocator *a,
                                 const sph_logger *lg, cl_program *out)
{
    cl_int err = CL_SUCCESS;
    cl_program prog = NULL;
    if (!src_dir) {
        prog = clCreateProgramWithSource(ctx, (cl_uint)sph_cl_embedded_count,
                                         (const char **)sph_cl_embedded_lines, NULL, &err);
    } else {
        const size_t files = sph_cl_embedded_file_count, formula_lines = sph_cl_embedded_first_line[1];
        const size_t count = formula_lines + 2 * (files - 1);
        const char **strs = (const char **)sph_mem_alloc(a, count * sizeof *strs);
        char **owned = (char **)sph_mem_alloc(a, 2 * files * sizeof *owned);
        if (!strs || !owned) {
            sph_mem_free(a, strs);
            sph_mem_free(a, owned);
            return sph_fail(lg, SPH_ERR_OUT_OF_MEMORY, "sph_world_create", "OpenCL source list");
        }
        memset(owned, 0, 2 * files * sizeof *owned);
        for (size_t i = 0; i < formula_lines; ++i) strs[i] = sph_cl_embedded_lines[i];
        sph_status st = SPH_OK;
        for (size_t f = 1; f < files && st == SPH_OK; ++f) {
            char path[1024];
            snprintf(path, sizeof path, "%s/%s", src_dir, base_name(sph_cl_embedded_files[f]));
            char *line = (char *)sph_mem_alloc(a, strlen(path) + 16);
            char *text = read_file(path, a);
            owned[2 * f] = line;
            owned[2 * f + 1] = text;
            if (!line || !text) {
                st = sph_fail(lg, SPH_ERR_KERNEL_BUILD, "sph_world_create",
                              "cannot read %s (opencl_source_dir or SPH_CL_DIR)", path);
                break;
            }
            sprintf(line, "#line 1 \"%s\"\n", path);
            strs[formula_lines + 2 * (f - 1)] = line;
            strs[formula_lines + 2 * (f - 1) + 1] = text;
        }
        if (st == SPH_OK) prog = clCreateProgramWithSource(ctx, (cl_uint)count, strs, NULL, &err);
        for (size_t i = 0; i < 2 * files; ++i) sph_mem_free(a, owned[i]);
        sph_mem_free(a, owned);
        sph_mem_free(a, strs);
        if (st != SPH_OK) return st;
    }
    if (!prog || err != CL_SUCCESS)
        return sph_fail(lg, SPH_ERR_KERNEL_BUILD, "sph_world_create", "clCreateProgramWithSource: %s",
                        sph_cl_error_name(err));
    sph_cl_track(1);
    *out = prog;
    return SPH_OK;
}

/* Passes the build log to the logger a line at a time (the logger's messages
 * are short), at most 80 lines. */
static void log_build_log(cl_program prog, cl_device_id dev, const sph_allocator *a, const sph_logger *lg,
                          sph_log_level level)
{
    size_t len = 0;
    if (!lg || level < lg->min_level) return;
    if (clGetProgramBuildInfo(prog, dev, CL_PROGRAM_BUILD_LOG, 0, NULL, &len) != CL_SUCCESS || len == 0)
        return;
    char *text = (char *)sph_mem_alloc(a, len + 1);
    if (!text) return;
    if (clGetProgramBuildInfo(prog, dev, CL_PROGRAM_BUILD_LOG, len, text, NULL) == CL_SUCCESS) {
        text[len] = '\0';
        int lines = 0;
        for (char *s = text; *s && lines < 80;) {
            char *e = strchr(s, '\n');
            if (e) *e = '\0';
            if (*s) {
                sph_log(lg, level, "OpenCL build log: %s", s);
                ++lines;
            }
            if (!e) break;
            s = e + 1;
        }
    }
    sph_mem_free(a, text);
}

sph_status sph_cl_program_get(cl_context ctx, cl_device_id dev, const char *options, const char *src_dir,
                              const sph_allocator *a, const sph_logger *lg, cl_program *out, int *out_cached)
{
    char key[SPH_CL_KEY_MAX];
    int klen = snprintf(key, sizeof key, "%s|%s", options, src_dir ? src_dir : "(embedded)");
    const int cacheable = klen > 0 && klen < (int)sizeof key;
    *out_cached = 0;
    if (cacheable)
        for (int i = 0; i < program_count; ++i)
            if (programs[i].ctx == ctx && programs[i].dev == dev && !strcmp(programs[i].key, key)) {
                clRetainProgram(programs[i].program);
                sph_cl_track(1);
                *out = programs[i].program;
                *out_cached = 1;
                return SPH_OK;
            }
    cl_program prog = NULL;
    sph_status st = create_program(ctx, src_dir, a, lg, &prog);
    if (st != SPH_OK) return st;
    cl_int err = clBuildProgram(prog, 1, &dev, options, NULL, NULL);
    if (err != CL_SUCCESS) {
        log_build_log(prog, dev, a, lg, SPH_LOG_ERROR);
        clReleaseProgram(prog);
        sph_cl_track(-1);
        return sph_fail(lg, SPH_ERR_KERNEL_BUILD, "sph_world_create",
                        "clBuildProgram: %s with options \"%s\"", sph_cl_error_name(err), options);
    }
    log_build_log(prog, dev, a, lg, SPH_LOG_DEBUG); /* warnings, if any */
    if (cacheable && program_count < SPH_CL_CACHE_MAX) {
        program_entry *e = &programs[program_count++];
        e->ctx = ctx;
        e->dev = dev;
        memcpy(e->key, key, (size_t)klen + 1);
        e->program = prog;
        clRetainProgram(prog); /* one reference for the cache, one for the caller */
        sph_cl_track(1);
        /* the cache must keep the context alive as long as the program */
        clRetainContext(ctx);
        sph_cl_track(1);
    }
    *out = prog;
    return SPH_OK;
}
