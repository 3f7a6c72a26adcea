/* SPDX-License-Identifier: MIT */
/* examples/sdl_fluid (SDL2 + OpenGL) under a virtual X server (xvfb-run):
 * 120 frames of its scripted input (pour over the left half, then tilt the
 * tank 34 degrees down to the left) at 320x180 with 2000 particles; it must
 * exit 0 and its screenshot must not be blank, must show water, and the
 * water must lie in the lower left of the picture, where the tilt sent it.
 * Bad arguments exit 2 without opening a window. Skipped (said) where
 * xvfb-run is missing. */
#define _POSIX_C_SOURCE 200809L
#include "test_util.h"

#include <png.h>
#include <sys/stat.h>
#include <sys/wait.h>

#ifndef SDL_FLUID_BIN
#define SDL_FLUID_BIN "build/examples/sdl_fluid"
#endif

static char tmp[256];

static int run(const char *prefix, const char *args)
{
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "%s %s %s > %s/out.txt 2>&1", prefix, SDL_FLUID_BIN, args, tmp);
    int st = system(cmd);
    if (st == -1 || !WIFEXITED(st)) return -1;
    return WEXITSTATUS(st);
}

static void show_output(void)
{
    char path[512], line[512];
    snprintf(path, sizeof path, "%s/out.txt", tmp);
    FILE *f = fopen(path, "r");
    if (!f) return;
    while (fgets(line, sizeof line, f)) printf("    | %s", line);
    fclose(f);
}

static int setup(void **state)
{
    (void)state;
    const char *base = getenv("TMPDIR");
    snprintf(tmp, sizeof tmp, "%s/sph_sdl_XXXXXX", base && *base ? base : "/tmp");
    return mkdtemp(tmp) ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    char path[512];
    snprintf(path, sizeof path, "%s/out.txt", tmp);
    unlink(path);
    snprintf(path, sizeof path, "%s/shot.png", tmp);
    unlink(path);
    rmdir(tmp);
    return 0;
}

/* the surface style's water: blue well above red (as in test_render.c) */
static int is_fluid(const unsigned char *p) { return p[2] >= 140 && p[2] >= p[0] + 40; }

static void test_sdl_fluid_scripted(void **state)
{
    (void)state;
    if (system("command -v xvfb-run > /dev/null 2>&1") != 0) {
        printf("  xvfb-run not found (Debian: apt-get install xvfb): skipped\n");
        skip();
    }
    char args[1024], path[512];
    snprintf(path, sizeof path, "%s/shot.png", tmp);
    snprintf(args, sizeof args, "--n 2000 --width 320 --height 180 --frames 120 --script --screenshot %s",
             path);
    /* leak checking off for this child under `make SANITIZE=1`: Mesa's DRI
     * driver is unloaded at exit, so its leftovers show as leaks from an
     * unknown module that no suppression can name (the example's own memory
     * is checked by ASan all the same) */
    const int rc = run("ASAN_OPTIONS=detect_leaks=0 xvfb-run -a -s '-screen 0 640x480x24'", args);
    show_output();
    assert_int_equal(rc, 0);

    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    assert_true(png_image_begin_read_from_file(&img, path));
    img.format = PNG_FORMAT_RGB;
    unsigned char *px = (unsigned char *)malloc(PNG_IMAGE_SIZE(img));
    assert_non_null(px);
    assert_true(png_image_finish_read(&img, NULL, px, 0, NULL));
    const int w = (int)img.width, h = (int)img.height;
    assert_int_equal(w, 320);
    assert_int_equal(h, 180);
    long fluid = 0, lower_left = 0, bright = 0, dark = 0;
    double sx = 0, sy = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const unsigned char *p = px + 3 * ((size_t)y * w + x);
            const int lum = p[0] + p[1] + p[2];
            bright += lum > 300;
            dark += lum < 150;
            if (!is_fluid(p)) continue;
            fluid++;
            sx += x;
            sy += y;
            lower_left += x < w / 2 && y > h / 2;
        }
    free(px);
    png_image_free(&img);
    const double n = (double)w * h;
    printf("  screenshot: water %.1f %% of it, %.0f %% of that in the lower left quarter, centroid (%.0f, "
           "%.0f) px; "
           "%.1f %% bright, %.1f %% dark\n",
           100.0 * fluid / n, fluid ? 100.0 * lower_left / fluid : 0.0, fluid ? sx / fluid : 0.0,
           fluid ? sy / fluid : 0.0, 100.0 * bright / n, 100.0 * dark / n);
    /* not blank: a dark backdrop, bright walls and text, and water */
    assert_true(dark > n / 10);
    assert_true(bright > n / 100);
    assert_true(fluid > n / 20);
    /* tilted 34 degrees down to the left: the water lies low on the left */
    assert_true(sx / fluid < 0.5 * w);
    assert_true(sy / fluid > 0.5 * h);
    assert_true(lower_left > fluid / 2);
}

static void test_sdl_fluid_bad_arguments(void **state)
{
    (void)state;
    assert_int_equal(run("", "--frames -1"), 2);
    assert_int_equal(run("", "--script"), 2); /* a script needs --frames */
    assert_int_equal(run("", "--n 10 --frames 1"), 2);
    assert_int_equal(run("", "--backend warp --frames 1"), 2);
    assert_int_equal(run("", "--bogus"), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_sdl_fluid_bad_arguments, setup, teardown),
        cmocka_unit_test_setup_teardown(test_sdl_fluid_scripted, setup, teardown),
    };
    return cmocka_run_group_tests_name("render_sdl", tests, NULL, NULL);
}
