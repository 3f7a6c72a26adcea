/* SPDX-License-Identifier: MIT */
/* examples/render_osmesa runs headless (OSMesa) at 128x128 for 10 frames; its
 * PNGs are read back with libpng and checked: right size, the fluid colour
 * covers a plausible part of the image, and the fluid's centroid moves right
 * and down between the first and last frame (the dam collapses), in both
 * styles (surface, the default in 2D, and points). The surface style on a
 * settled tank: the water is one connected region covering about the
 * particles' own area, its outline is smooth (perimeter / sqrt(area) close to
 * a flat pool's), water fills the bottom rows and nothing
 * of it is in the upper half of the tank; the frames change over time. Bad
 * input (unknown scene, style, solver or flag, --frames 0, an output
 * directory that cannot be made or written) must fail with a message and
 * leave no files behind. dam3d in the 3D surface style (screen-space fluid):
 * water-coloured pixels, most of them in one region, moving right as the
 * column collapses. */
#define _POSIX_C_SOURCE 200809L
#include "test_util.h"

#include <dirent.h>
#include <math.h>
#include <png.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef RENDER_BIN
#define RENDER_BIN "build/examples/render_osmesa"
#endif

#define SIZE 128
#define FRAMES 10

static char tmp[256];

/* runs the renderer with `args`; stdout is dropped, stderr goes to tmp/err.txt.
 * Returns the exit status (-1 if it did not exit normally). */
static int run(const char *args)
{
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "%s %s > /dev/null 2> %s/err.txt", RENDER_BIN, args, tmp);
    int st = system(cmd);
    if (st == -1 || !WIFEXITED(st)) return -1;
    return WEXITSTATUS(st);
}

static long file_size(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

static int exists(const char *path)
{
    struct stat st;
    return lstat(path, &st) == 0;
}

static void rm_tree(const char *path)
{
    struct stat st;
    if (lstat(path, &st) != 0) return;
    if (S_ISDIR(st.st_mode)) {
        DIR *d = opendir(path);
        if (d) {
            struct dirent *e;
            while ((e = readdir(d)) != NULL) {
                if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
                char sub[1024];
                snprintf(sub, sizeof sub, "%s/%s", path, e->d_name);
                rm_tree(sub);
            }
            closedir(d);
        }
        rmdir(path);
    } else {
        unlink(path);
    }
}

static int setup(void **state)
{
    (void)state;
    const char *base = getenv("TMPDIR");
    snprintf(tmp, sizeof tmp, "%s/sph_render_XXXXXX", base && *base ? base : "/tmp");
    return mkdtemp(tmp) ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    rm_tree(tmp);
    return 0;
}

typedef struct frame_stats {
    int w, h;
    int wall_x0, wall_x1, wall_y0, wall_y1; /* bounding box of the grey tank */
    long fluid;                             /* fluid-coloured pixels inside it */
    double cx, cy;                          /* their centroid, image coordinates (y down) */
} frame_stats;

static int is_wall(const unsigned char *p)
{
    return abs(p[0] - p[1]) < 8 && abs(p[1] - p[2]) < 8 && p[0] >= 100 && p[0] <= 160;
}

/* the renderer's speed ramp keeps blue well above red; background, walls and
 * text are grey-ish */
static int is_fluid(const unsigned char *p) { return p[2] >= 140 && p[2] >= p[0] + 40; }

static int analyse(const char *path, frame_stats *fs)
{
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, path)) return 0;
    img.format = PNG_FORMAT_RGB;
    unsigned char *px = (unsigned char *)malloc(PNG_IMAGE_SIZE(img));
    if (!px || !png_image_finish_read(&img, NULL, px, 0, NULL)) {
        free(px);
        png_image_free(&img);
        return 0;
    }
    memset(fs, 0, sizeof *fs);
    fs->w = (int)img.width;
    fs->h = (int)img.height;
    fs->wall_x0 = fs->w;
    fs->wall_y0 = fs->h;
    fs->wall_x1 = fs->wall_y1 = -1;
    for (int y = 0; y < fs->h; ++y)
        for (int x = 0; x < fs->w; ++x)
            if (is_wall(px + 3 * ((size_t)y * fs->w + x))) {
                if (x < fs->wall_x0) fs->wall_x0 = x;
                if (x > fs->wall_x1) fs->wall_x1 = x;
                if (y < fs->wall_y0) fs->wall_y0 = y;
                if (y > fs->wall_y1) fs->wall_y1 = y;
            }
    double sx = 0, sy = 0;
    for (int y = fs->wall_y0 + 1; y < fs->wall_y1; ++y)
        for (int x = fs->wall_x0 + 1; x < fs->wall_x1; ++x)
            if (is_fluid(px + 3 * ((size_t)y * fs->w + x))) {
                fs->fluid++;
                sx += x;
                sy += y;
            }
    if (fs->fluid) {
        fs->cx = sx / fs->fluid;
        fs->cy = sy / fs->fluid;
    }
    free(px);
    png_image_free(&img);
    return 1;
}

static void render_dam2d(const char *style)
{
    char args[512], path[512];
    snprintf(args, sizeof args, "--style %s --width %d --height %d --frames %d --n 1000 --out %s/frames",
             style, SIZE, SIZE, FRAMES, tmp);
    assert_int_equal(run(args), 0);

    frame_stats first = {0}, last = {0};
    for (int f = 1; f <= FRAMES; ++f) {
        snprintf(path, sizeof path, "%s/frames/frame_%04d.png", tmp, f);
        frame_stats fs = {0};
        assert_true(file_size(path) > 0);
        assert_true(analyse(path, &fs));
        assert_int_equal(fs.w, SIZE);
        assert_int_equal(fs.h, SIZE);
        /* the tank is drawn: grey walls spanning most of the width */
        assert_true(fs.wall_x1 - fs.wall_x0 > SIZE / 2);
        assert_true(fs.wall_y1 - fs.wall_y0 > SIZE / 3);
        double frac = (double)fs.fluid / (SIZE * SIZE);
        printf("  frame %2d: fluid %.1f %% of the image, centroid (%.1f, %.1f) px\n", f, 100.0 * frac, fs.cx,
               fs.cy);
        assert_true(frac >= 0.03 && frac <= 0.60);
        if (f == 1) first = fs;
        if (f == FRAMES) last = fs;
    }
    /* the column collapses: its centroid moves right and down (y grows down) */
    assert_true(last.cx > first.cx + 3.0);
    assert_true(last.cy > first.cy + 1.5);

    /* exactly the frames, no temporary files left over */
    snprintf(path, sizeof path, "%s/frames", tmp);
    DIR *d = opendir(path);
    assert_non_null(d);
    int entries = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
        entries++;
        assert_int_equal(strncmp(e->d_name, "frame_", 6), 0);
        assert_non_null(strstr(e->d_name, ".png"));
        assert_null(strstr(e->d_name, ".tmp"));
    }
    closedir(d);
    assert_int_equal(entries, FRAMES);
}

static void test_render_dam2d(void **state)
{
    (void)state;
    render_dam2d("surface");
}

static void test_render_dam2d_points(void **state)
{
    (void)state;
    render_dam2d("points");
}

/* ---- the surface style's shape ------------------------------------------ */

typedef struct shape {
    int w, h;
    unsigned char *px;              /* RGB, top row first */
    int in_x0, in_x1, in_y0, in_y1; /* the tank's inside (image rows, y down) */
    long fluid;                     /* fluid pixels inside the tank */
    long largest;                   /* of them, in the largest 4-connected region */
    long perimeter;                 /* its pixels with a 4-neighbour outside it */
    int components;                 /* regions of at least one pixel */
    long upper_half;                /* fluid pixels in the upper half of the tank */
    double bottom_cover;            /* share of the row 2 px over the floor that is fluid */
} shape;

static int load_rgb(const char *path, shape *sh)
{
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, path)) return 0;
    img.format = PNG_FORMAT_RGB;
    sh->px = (unsigned char *)malloc(PNG_IMAGE_SIZE(img));
    if (!sh->px || !png_image_finish_read(&img, NULL, sh->px, 0, NULL)) {
        free(sh->px);
        sh->px = NULL;
        png_image_free(&img);
        return 0;
    }
    sh->w = (int)img.width;
    sh->h = (int)img.height;
    return 1;
}

#define PX(sh, x, y) ((sh)->px + 3 * ((size_t)(y) * (size_t)(sh)->w + (size_t)(x)))

/* inside the tank: water, or the backdrop (dark, bluish; stone and its
 * mortar are neutral grey) */
static int is_open(const unsigned char *p) { return is_fluid(p) || (p[2] < 100 && p[2] >= p[0] + 10); }

/* Reads the frame and measures the water inside the tank. */
static int measure(const char *path, shape *sh)
{
    memset(sh, 0, sizeof *sh);
    if (!load_rgb(path, sh)) return 0;
    frame_stats fs;
    if (!analyse(path, &fs) || fs.wall_x1 <= fs.wall_x0 + 8 || fs.wall_y1 <= fs.wall_y0 + 8) return 0;
    /* the inside: walk in from the wall's bounding box along a row in the
     * upper third (backdrop there) and up the middle column from below the
     * floor, through stone and its dark mortar, to the first backdrop or
     * water pixel */
    const int row = fs.wall_y0 + (fs.wall_y1 - fs.wall_y0) / 3, col = (fs.wall_x0 + fs.wall_x1) / 2;
    sh->in_x0 = fs.wall_x0;
    while (sh->in_x0 < col && !is_open(PX(sh, sh->in_x0, row))) sh->in_x0++;
    sh->in_x1 = fs.wall_x1;
    while (sh->in_x1 > col && !is_open(PX(sh, sh->in_x1, row))) sh->in_x1--;
    sh->in_y0 = fs.wall_y0;
    while (sh->in_y0 < row && !is_open(PX(sh, col, sh->in_y0))) sh->in_y0++;
    sh->in_y1 = fs.wall_y1;
    while (sh->in_y1 > row && !is_open(PX(sh, col, sh->in_y1))) sh->in_y1--;
    const int W = sh->in_x1 - sh->in_x0 + 1, H = sh->in_y1 - sh->in_y0 + 1;
    if (W < 8 || H < 8) return 0;
    /* 4-connected regions of fluid pixels (flood fill with an explicit stack) */
    int *label = (int *)calloc((size_t)W * (size_t)H, sizeof(int));
    int *stack = (int *)malloc(sizeof(int) * (size_t)W * (size_t)H);
    if (!label || !stack) {
        free(label);
        free(stack);
        return 0;
    }
    long best = 0;
    int best_label = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            if (label[y * W + x] || !is_fluid(PX(sh, sh->in_x0 + x, sh->in_y0 + y))) continue;
            const int lab = ++sh->components;
            long size = 0;
            int top = 0;
            stack[top++] = y * W + x;
            label[y * W + x] = lab;
            while (top > 0) {
                const int k = stack[--top], kx = k % W, ky = k / W;
                ++size;
                const int nx[4] = {kx - 1, kx + 1, kx, kx}, ny[4] = {ky, ky, ky - 1, ky + 1};
                for (int j = 0; j < 4; ++j) {
                    if (nx[j] < 0 || nx[j] >= W || ny[j] < 0 || ny[j] >= H) continue;
                    const int m = ny[j] * W + nx[j];
                    if (label[m] || !is_fluid(PX(sh, sh->in_x0 + nx[j], sh->in_y0 + ny[j]))) continue;
                    label[m] = lab;
                    stack[top++] = m;
                }
            }
            sh->fluid += size;
            if (size > best) best = size, best_label = lab;
        }
    sh->largest = best;
    long bottom = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const int lab = label[y * W + x];
            if (lab && y < H / 2) sh->upper_half++;
            if (lab && y == H - 3) bottom++;
            if (lab != best_label) continue;
            const int nx[4] = {x - 1, x + 1, x, x}, ny[4] = {y, y, y - 1, y + 1};
            for (int j = 0; j < 4; ++j)
                if (nx[j] < 0 || nx[j] >= W || ny[j] < 0 || ny[j] >= H ||
                    label[ny[j] * W + nx[j]] != best_label) {
                    sh->perimeter++;
                    break;
                }
        }
    sh->bottom_cover = (double)bottom / W;
    free(label);
    free(stack);
    return 1;
}

/* the dam run to rest (4 s, 240 frames of a 1000-particle PBF tank; at 2 s the
 * frame-size substeps still splash: 94 % of the water in one region) */
static void test_render_surface_settled(void **state)
{
    (void)state;
    char args[512], path[512];
    const int frames = 240;
    snprintf(args, sizeof args, "--width %d --height %d --frames %d --n 1000 --out %s/settled", SIZE, SIZE,
             frames, tmp);
    assert_int_equal(run(args), 0);
    shape sh, sp;
    snprintf(path, sizeof path, "%s/settled/frame_%04d.png", tmp, frames);
    assert_true(measure(path, &sh));
    const double ratio = (double)sh.perimeter / sqrt((double)sh.largest);
    /* the particles' own area: the column's 2 L^2 in the tank's 4L x 3L
     * inside, as a share of the inside in pixels */
    const double inside = (double)(sh.in_x1 - sh.in_x0 + 1) * (sh.in_y1 - sh.in_y0 + 1);
    const double particle_area = inside * (2.0 / 12.0);
    printf(
        "  settled: inside %dx%d px, fluid %ld px (%.0f px expected from the particles), largest region "
        "%ld in %d regions, perimeter %ld, perimeter/sqrt(area) %.2f, upper half %ld px, bottom row %.0f %% "
        "water\n",
        sh.in_x1 - sh.in_x0 + 1, sh.in_y1 - sh.in_y0 + 1, sh.fluid, particle_area, sh.largest, sh.components,
        sh.perimeter, ratio, sh.upper_half, 100.0 * sh.bottom_cover);
    /* one body of water, not a dust of dots, at least as large as the particles */
    assert_true(sh.largest >= 0.97 * sh.fluid);
    assert_true(sh.largest >= 0.85 * particle_area);
    assert_true(sh.largest <= 1.3 * particle_area);
    /* a smooth outline: a flat pool w x d has 2 (w + d) / sqrt(w d), 6.5 for
     * this one (116 x 14 px); measured 6.3 (a surface with a ragged edge of
     * one pixel's amplitude every other pixel would be over 9) */
    assert_true(ratio < 8.0);
    /* water along the floor, none in the upper half of the tank (its depth
     * at rest is a sixth of the height) */
    assert_true(sh.bottom_cover > 0.9);
    assert_true(sh.upper_half <= sh.fluid / 200);

    /* the frames change: the first (the column) and the last differ a lot */
    snprintf(path, sizeof path, "%s/settled/frame_%04d.png", tmp, 1);
    assert_true(load_rgb(path, &sp));
    assert_int_equal(sp.w, sh.w);
    long changed = 0;
    for (long i = 0; i < (long)sh.w * sh.h; ++i)
        if (is_fluid(sh.px + 3 * i) != is_fluid(sp.px + 3 * i)) changed++;
    printf("  first vs last frame: %ld px changed between water and not\n", changed);
    assert_true(changed > sh.fluid / 2);
    free(sp.px);
    free(sh.px);
}

/* the 3D style's water: refracted and absorbed, so darker than in 2D, but
 * blue well over red (walls, tiles and the backdrop are grey) */
static int is_water3d(const unsigned char *p) { return p[2] >= 90 && p[2] >= p[0] + 40; }

/* water pixels, the share of them in the largest 4-connected region, their
 * centroid's column */
static long water3d(const char *path, double *largest_share, double *cx)
{
    shape sh;
    memset(&sh, 0, sizeof sh);
    if (!load_rgb(path, &sh)) return -1;
    const int W = sh.w, H = sh.h;
    int *label = (int *)calloc((size_t)W * (size_t)H, sizeof(int));
    int *stack = (int *)malloc(sizeof(int) * (size_t)W * (size_t)H);
    long total = 0, best = 0;
    double sx = 0.0;
    for (int y = 0; label && stack && y < H; ++y)
        for (int x = 0; x < W; ++x) {
            if (label[y * W + x] || !is_water3d(PX(&sh, x, y))) continue;
            long size = 0;
            int top = 0;
            stack[top++] = y * W + x;
            label[y * W + x] = 1;
            while (top > 0) {
                const int k = stack[--top], kx = k % W, ky = k / W;
                ++size;
                sx += kx;
                const int nx[4] = {kx - 1, kx + 1, kx, kx}, ny[4] = {ky, ky, ky - 1, ky + 1};
                for (int j = 0; j < 4; ++j) {
                    if (nx[j] < 0 || nx[j] >= W || ny[j] < 0 || ny[j] >= H) continue;
                    const int m = ny[j] * W + nx[j];
                    if (label[m] || !is_water3d(PX(&sh, nx[j], ny[j]))) continue;
                    label[m] = 1;
                    stack[top++] = m;
                }
            }
            total += size;
            if (size > best) best = size;
        }
    free(label);
    free(stack);
    free(sh.px);
    *largest_share = total ? (double)best / total : 0.0;
    *cx = total ? sx / total : 0.0;
    return total;
}

static void test_render_dam3d_surface(void **state)
{
    (void)state;
    char args[512], path[512];
    snprintf(args, sizeof args, "--scene dam3d --width %d --height %d --frames 8 --n 1500 --out %s/d3", SIZE,
             SIZE, tmp);
    assert_int_equal(run(args), 0);
    double share0 = 0, share1 = 0, cx0 = 0, cx1 = 0;
    snprintf(path, sizeof path, "%s/d3/frame_0001.png", tmp);
    const long n0 = water3d(path, &share0, &cx0);
    snprintf(path, sizeof path, "%s/d3/frame_0008.png", tmp);
    const long n1 = water3d(path, &share1, &cx1);
    printf("  dam3d surface: water %ld -> %ld px, largest region %.0f %% -> %.0f %%, centroid x %.1f -> %.1f "
           "px\n",
           n0, n1, 100.0 * share0, 100.0 * share1, cx0, cx1);
    assert_true(n0 > SIZE * SIZE / 50 && n1 > SIZE * SIZE / 50);
    assert_true(share0 > 0.9 && share1 > 0.8); /* one body of water, not a dust */
    assert_true(cx1 > cx0 + 3.0);              /* the column collapses to the right */
}

/* runs with bad arguments: non-zero exit, a message on stderr, and `out`
 * never created */
static void expect_failure(const char *extra, const char *out)
{
    char args[1024], err[512];
    snprintf(args, sizeof args, "--width 64 --height 64 --frames 2 --n 200 %s --out %s", extra, out);
    int rc = run(args);
    printf("  %-40s -> exit %d\n", extra[0] ? extra : out, rc);
    assert_true(rc > 0);
    snprintf(err, sizeof err, "%s/err.txt", tmp);
    assert_true(file_size(err) > 0);
    assert_false(exists(out));
}

static void test_render_bad_input(void **state)
{
    (void)state;
    char out[512], file[512];
    snprintf(out, sizeof out, "%s/bad", tmp);
    expect_failure("--scene nope", out);
    expect_failure("--frames 0", out);
    expect_failure("--frames -3", out);
    expect_failure("--width 0", out);
    expect_failure("--backend warp", out);
    expect_failure("--style fancy", out);
    expect_failure("--solver sph", out);
    expect_failure("--bogus", out);
    expect_failure("--frames", out); /* flag without value: "--out" is taken as its value */

    /* an output directory that cannot be created */
    expect_failure("", "/proc/x/frames");
    /* one whose parent is a regular file */
    snprintf(file, sizeof file, "%s/plainfile", tmp);
    FILE *f = fopen(file, "w");
    assert_non_null(f);
    fputs("not a directory\n", f);
    fclose(f);
    snprintf(out, sizeof out, "%s/plainfile/frames", tmp);
    expect_failure("", out);
    assert_int_equal(file_size(file), 16);
}

/* drop2d (surface tension): a drop above a pool; the fluid colour sits in
 * two places at first (the drop high up, the pool low), so its centroid is
 * above the pool's and then falls as the drop does. */
static void test_render_drop2d(void **state)
{
    (void)state;
    char args[1024], path[1024];
    snprintf(args, sizeof args, "--scene drop2d --width %d --height %d --frames 6 --n 600 --out %s/drop",
             SIZE, SIZE, tmp);
    assert_int_equal(run(args), 0);
    frame_stats first = {0}, last = {0};
    snprintf(path, sizeof path, "%s/drop/frame_%04d.png", tmp, 1);
    assert_true(analyse(path, &first));
    snprintf(path, sizeof path, "%s/drop/frame_%04d.png", tmp, 6);
    assert_true(analyse(path, &last));
    assert_int_equal(last.w, SIZE);
    assert_true(first.fluid > 0 && last.fluid > 0);
    printf("  drop2d: centroid y %.1f -> %.1f px\n", first.cy, last.cy);
    assert_true(last.cy > first.cy + 1.0); /* the drop falls (y grows down) */
}

/* body-coloured pixels (light brown: red over green over blue) and their
 * centroid's image row */
static long body_pixels(const char *path, double *cy)
{
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, path)) return -1;
    img.format = PNG_FORMAT_RGB;
    unsigned char *px = (unsigned char *)malloc(PNG_IMAGE_SIZE(img));
    if (!px || !png_image_finish_read(&img, NULL, px, 0, NULL)) {
        free(px);
        png_image_free(&img);
        return -1;
    }
    long count = 0;
    double sy = 0.0;
    for (unsigned y = 0; y < img.height; ++y)
        for (unsigned x = 0; x < img.width; ++x) {
            const unsigned char *p = px + 3 * ((size_t)y * img.width + x);
            if (p[0] > 170 && p[0] > p[1] + 25 && p[1] > p[2] + 40) {
                ++count;
                sy += y;
            }
        }
    free(px);
    *cy = count ? sy / count : 0.0;
    return count;
}

/* splash2d (rigid bodies): both boxes are drawn, and the heavy one, dropped
 * from above the pool, pulls the bodies' centroid down. */
static void test_render_splash2d(void **state)
{
    (void)state;
    char args[1024], path[1024];
    snprintf(args, sizeof args, "--scene splash2d --width %d --height %d --frames 8 --n 600 --out %s/splash",
             SIZE, SIZE, tmp);
    assert_int_equal(run(args), 0);
    double cy0 = 0.0, cy1 = 0.0;
    snprintf(path, sizeof path, "%s/splash/frame_%04d.png", tmp, 1);
    const long n0 = body_pixels(path, &cy0);
    snprintf(path, sizeof path, "%s/splash/frame_%04d.png", tmp, 8);
    const long n1 = body_pixels(path, &cy1);
    printf("  splash2d: %ld -> %ld body pixels, centroid y %.1f -> %.1f px\n", n0, n1, cy0, cy1);
    assert_true(n0 > 20 && n1 > 20);
    assert_true(cy1 > cy0 + 2.0); /* the heavy box fell (y grows down) */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_render_dam2d, setup, teardown),
        cmocka_unit_test_setup_teardown(test_render_dam2d_points, setup, teardown),
        cmocka_unit_test_setup_teardown(test_render_surface_settled, setup, teardown),
        cmocka_unit_test_setup_teardown(test_render_drop2d, setup, teardown),
        cmocka_unit_test_setup_teardown(test_render_dam3d_surface, setup, teardown),
        cmocka_unit_test_setup_teardown(test_render_splash2d, setup, teardown),
        cmocka_unit_test_setup_teardown(test_render_bad_input, setup, teardown),
    };
    return cmocka_run_group_tests_name("render", tests, NULL, NULL);
}
