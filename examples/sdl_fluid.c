/* SPDX-License-Identifier: MIT */
/* A real-time windowed sample: a tank of water and three crates in an SDL2
 * window, drawn with the examples' surface style (render_surface.c, OpenGL
 * 3.0 / GLSL 1.30), on the frame solver (SPH_SOLVER_PBF at its defaults,
 * SPH_QUALITY_REALTIME) and the SIMD backend. One sph_world_step of 1/60 s a
 * displayed frame.
 *
 *   Left / Right arrows  tilt the tank (gravity turns in the tank's frame:
 *                        sph_world_set_gravity); Up levels it
 *   left mouse button    pours water where the pointer is
 *   Esc, Q               quit
 *
 *   sdl_fluid [--n N] [--width W] [--height H] [--backend simd|scalar|auto] [--threads T]
 *             [--frames F] [--script] [--screenshot FILE.png]
 *
 * --frames F stops after F frames; --script replaces the user by a fixed
 * input (pour for the first third, tilt left for the second, hold), so that
 * CI can run it under Xvfb (xvfb-run) and check --screenshot, the last
 * frame as a PNG. The caption: frames per second, the fluid's wall time a
 * frame and its substeps, particles, solver, backend, tilt.
 * Exit status: 0 success, 1 run-time failure (no window or GL context, a
 * step failed, the screenshot could not be written), 2 bad arguments.
 */
#define _POSIX_C_SOURCE 200809L

#include "cli_args.h"
#include "crate2d.h"
#include "render_surface.h"
#include "sph.h"

#include <SDL.h>
#include <SDL_opengl.h>
#include <png.h>

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* Leaks inside the GL driver, X11 and SDL themselves (Mesa keeps per-screen
 * state to exit) would fail a `make SANITIZE=1` run; only those are ignored. */
#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SDL_FLUID_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(SDL_FLUID_ASAN)
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libGLX\nleak:libGL\nleak:libX11\nleak:libxcb\nleak:libSDL2\nleak:_dri.so\nleak:libLLVM\n"
           "leak:libglapi\nleak:libdbus\n";
}
#endif

#define N_CRATES 3

static const float TANK_W = 2.4f, TANK_H = 1.35f, FILL = 0.38f; /* m; the share of the height filled */
static const float MAX_TILT = 0.61f;                            /* rad, 35 degrees */
static const double GAME_DT = 1.0 / 60.0;

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e3 * (double)ts.tv_sec + 1e-6 * (double)ts.tv_nsec;
}

/* The view: the tank, rotated by tilt about its centre, fitted (at the
 * largest tilt) in the window under the caption band. */
typedef struct view {
    float tilt, c, s;   /* angle, its cosine and sine */
    float centre[2];    /* tank centre, m */
    float px_centre[2]; /* where it is drawn, window pixels (y up) */
    float scale;        /* px per m */
    int band;           /* caption band at the top, px */
    int w, h;
} view;

static void view_fit(view *v, float wall)
{
    const float ow = TANK_W + 2 * wall, oh = TANK_H + 2 * wall;
    const float cm = cosf(MAX_TILT), sm = sinf(MAX_TILT);
    const float bw = ow * cm + oh * sm, bh = ow * sm + oh * cm; /* bounding box at the largest tilt */
    const float aw = (float)v->w * 0.96f, ah = (float)(v->h - v->band) * 0.96f;
    v->scale = aw / bw < ah / bh ? aw / bw : ah / bh;
    v->centre[0] = 0.5f * TANK_W;
    v->centre[1] = 0.5f * TANK_H;
    v->px_centre[0] = 0.5f * (float)v->w;
    v->px_centre[1] = 0.5f * (float)(v->h - v->band);
}

/* tank metres -> the rotated frame that render_surface maps with origin + scale */
static void to_screen_m(const view *v, const float *p, float *out)
{
    const float x = p[0] - v->centre[0], y = p[1] - v->centre[1];
    out[0] = v->centre[0] + v->c * x - v->s * y;
    out[1] = v->centre[1] + v->s * x + v->c * y;
}

/* window pixel (y down, as SDL gives it) -> tank metres */
static void from_window(const view *v, int mx, int my, float *out)
{
    const float sx = ((float)mx - v->px_centre[0]) / v->scale,
                sy = ((float)(v->h - my) - v->px_centre[1]) / v->scale;
    out[0] = v->centre[0] + v->c * sx + v->s * sy; /* the inverse rotation */
    out[1] = v->centre[1] - v->s * sx + v->c * sy;
}

static int write_screenshot(const char *path, int w, int h)
{
    unsigned char *px = (unsigned char *)malloc((size_t)w * (size_t)h * 3);
    if (!px) return 0;
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, px);
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    img.width = (png_uint_32)w;
    img.height = (png_uint_32)h;
    img.format = PNG_FORMAT_RGB;
    /* a negative row stride: GL's rows go bottom up (libpng starts from the buffer's end) */
    int ok = png_image_write_to_file(&img, path, 0, px, -w * 3, NULL);
    free(px);
    return ok;
}

static const char *backend_name(sph_backend b)
{
    switch (b) {
    case SPH_BACKEND_SCALAR: return "SCALAR";
    case SPH_BACKEND_SIMD: return "SIMD";
    case SPH_BACKEND_OPENCL: return "OPENCL";
    default: return "AUTO";
    }
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: sdl_fluid [--n N] [--width W] [--height H] [--backend simd|scalar|auto] [--threads T]\n"
            "                 [--frames F] [--script] [--screenshot FILE.png]\n"
            "  defaults: --n 8000 --width 960 --height 540 --backend simd --threads <cores>\n"
            "            (run until closed)\n"
            "  arrows tilt, the left mouse button pours, Esc quits\n"
            "  --help, -h  this text\n");
}

int main(int argc, char **argv)
{
    int n_target = 8000, W = 960, H = 540, frames = 0, script = 0;
    const long cores = sysconf(_SC_NPROCESSORS_ONLN);
    int threads = cores < 1 ? 1 : cores > 64 ? 64 : (int)cores;
    const char *shot = NULL, *backend_arg = "simd";
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(a, "--script")) {
            script = 1;
            continue;
        }
        int ok = i + 1 < argc;
        if (ok && !strcmp(a, "--n"))
            ok = parse_int(argv[++i], &n_target);
        else if (ok && !strcmp(a, "--width"))
            ok = parse_int(argv[++i], &W);
        else if (ok && !strcmp(a, "--height"))
            ok = parse_int(argv[++i], &H);
        else if (ok && !strcmp(a, "--threads"))
            ok = parse_int(argv[++i], &threads);
        else if (ok && !strcmp(a, "--frames"))
            ok = parse_int(argv[++i], &frames);
        else if (ok && !strcmp(a, "--screenshot"))
            shot = argv[++i];
        else if (ok && !strcmp(a, "--backend"))
            backend_arg = argv[++i];
        else
            ok = 0;
        if (!ok) {
            fprintf(stderr, "sdl_fluid: bad argument '%s'\n", a);
            usage(stderr);
            return 2;
        }
    }
    sph_backend backend;
    if (!strcmp(backend_arg, "simd"))
        backend = SPH_BACKEND_SIMD;
    else if (!strcmp(backend_arg, "scalar"))
        backend = SPH_BACKEND_SCALAR;
    else if (!strcmp(backend_arg, "auto"))
        backend = SPH_BACKEND_AUTO;
    else {
        fprintf(stderr, "sdl_fluid: unknown backend '%s' (simd, scalar or auto)\n", backend_arg);
        return 2;
    }
    if (n_target < 200 || n_target > 500000 || threads < 1 || threads > 64 || W < 160 || W > 4096 ||
        H < 120 || H > 4096 || frames < 0 || (script && frames == 0)) {
        fprintf(stderr, "sdl_fluid: --n in [200, 500000], --threads in [1, 64], --width in [160, 4096], "
                        "--height in [120, 4096], "
                        "--frames >= 0 (and > 0 with --script)\n");
        return 2;
    }

    /* the world: a closed tank filled to FILL of its height, three crates */
    const float dx = sqrtf(TANK_W * FILL * TANK_H / (float)n_target);
    sph_world_def def = sph_world_def_quality(SPH_QUALITY_REALTIME);
    def.dim = 2;
    def.particle_spacing = dx;
    def.particle_capacity = (uint32_t)((double)n_target * 1.8) + 256; /* room to pour */
    def.boundary_capacity = (uint32_t)(6.0 * (TANK_W + TANK_H + 8 * dx) / dx) + 4096;
    def.body_capacity = N_CRATES;
    def.backend = backend;
    def.worker_count = (uint32_t)threads; /* the SIMD backend's; results do not depend on it */
    def.logger.min_level = SPH_LOG_ERROR;
    sph_world *w = NULL;
    sph_status st = sph_world_create(&def, &w);
    if (st != SPH_OK) {
        fprintf(stderr, "sdl_fluid: sph_world_create: %s\n", sph_status_string(st));
        return 1;
    }
    const float tmin[3] = {0, 0, 0}, tmax[3] = {TANK_W, TANK_H, 0}, wall = 2.0f * dx;
    const float fill_max[3] = {TANK_W, FILL * TANK_H, 0};
    st = sph_world_add_boundary_box(w, tmin, tmax, wall, SPH_BOX_CLOSED, NULL);
    if (st == SPH_OK) st = sph_world_add_box(w, tmin, fill_max, NULL, NULL);
    crate crates[N_CRATES];
    const float ratio[N_CRATES] = {0.5f, 0.8f, 2.0f}, cx[N_CRATES] = {0.5f, 1.3f, 1.9f},
                cy[N_CRATES] = {FILL * TANK_H + 0.02f, FILL * TANK_H + 0.25f, TANK_H * 0.8f},
                hx[N_CRATES] = {0.14f, 0.09f, 0.07f}, hy[N_CRATES] = {0.05f, 0.09f, 0.07f};
    for (int b = 0; b < N_CRATES && st == SPH_OK; ++b)
        if (!crate_add(w, dx, &crates[b], ratio[b], cx[b], cy[b], hx[b], hy[b]))
            st = SPH_ERR_INVALID_PARAMETER;
    if (st != SPH_OK) {
        fprintf(stderr, "sdl_fluid: building the scene: %s\n", sph_status_string(st));
        sph_world_destroy(w);
        return 1;
    }
    const uint32_t cap = def.particle_capacity;
    float *pos = (float *)malloc(sizeof(float) * 2 * cap), *vel = (float *)malloc(sizeof(float) * 2 * cap);
    float *spos = (float *)malloc(sizeof(float) * 2 * cap);

    int rc = 1;
    SDL_Window *win = NULL;
    SDL_GLContext gl = NULL;
    render_surface *rs = NULL;
    if (!pos || !vel || !spos) {
        fprintf(stderr, "sdl_fluid: out of memory\n");
        goto done;
    }
    if (SDL_Init(SDL_INIT_VIDEO) != 0) {
        fprintf(stderr, "sdl_fluid: SDL_Init: %s\n", SDL_GetError());
        goto done;
    }
    SDL_GL_SetAttribute(SDL_GL_CONTEXT_MAJOR_VERSION, 3);
    SDL_GL_SetAttribute(SDL_GL_CONTEXT_MINOR_VERSION, 0);
    SDL_GL_SetAttribute(SDL_GL_DOUBLEBUFFER, 1);
    win = SDL_CreateWindow("libsph: tilt with the arrows, pour with the mouse", SDL_WINDOWPOS_CENTERED,
                           SDL_WINDOWPOS_CENTERED, W, H, SDL_WINDOW_OPENGL | SDL_WINDOW_SHOWN);
    gl = win ? SDL_GL_CreateContext(win) : NULL;
    if (!gl) {
        fprintf(stderr, "sdl_fluid: no OpenGL 3.0 window: %s\n", SDL_GetError());
        goto done;
    }
    SDL_GL_SetSwapInterval(script ? 0 : 1); /* vsync when a person watches */
    SDL_GL_GetDrawableSize(win, &W, &H);
    char err[1200];
    rs = render_surface_create(W, H, err, sizeof err);
    if (!rs) {
        fprintf(stderr, "sdl_fluid: %s\n", err);
        goto done;
    }
    printf("sdl_fluid: %u particles, spacing %.4f m, PBF, backend %s (%d threads), %dx%d, GL %s\n",
           (unsigned)sph_world_particle_count(w), (double)dx, backend_name(sph_world_backend(w)), threads, W,
           H, (const char *)glGetString(GL_VERSION));
    fflush(stdout);

    view v;
    memset(&v, 0, sizeof v);
    v.w = W;
    v.h = H;
    v.band = W >= 900 ? 34 : 22; /* two caption lines */
    view_fit(&v, 2.0f * wall);
    double fps = 0.0, fluid_ms_avg = 0.0, frame_t0 = now_ms(), fluid_sum = 0.0;
    uint64_t substeps_sum = 0;
    int running = 1;
    for (int frame = 0; running && (frames == 0 || frame < frames); ++frame) {
        /* input: the user's, or the script's */
        int tilt_dir = 0, pour = 0, mx = 0, my = 0, level = 0;
        SDL_Event e;
        while (SDL_PollEvent(&e))
            if (e.type == SDL_QUIT ||
                (e.type == SDL_KEYDOWN && (e.key.keysym.sym == SDLK_ESCAPE || e.key.keysym.sym == SDLK_q)))
                running = 0;
        if (script) {
            pour = frame < frames / 3;
            tilt_dir = frame >= frames / 3 && frame < 2 * frames / 3 ? 1 : 0;
            mx = -1; /* a point in the tank instead: over the left half, high up */
        } else {
            const Uint8 *keys = SDL_GetKeyboardState(NULL);
            tilt_dir = (keys[SDL_SCANCODE_LEFT] ? 1 : 0) - (keys[SDL_SCANCODE_RIGHT] ? 1 : 0);
            level = keys[SDL_SCANCODE_UP];
            pour = (SDL_GetMouseState(&mx, &my) & SDL_BUTTON(SDL_BUTTON_LEFT)) != 0;
        }
        /* tilt: Left lowers the left side (counter-clockwise on screen) */
        float tilt = v.tilt + (float)tilt_dir * 0.9f * (float)GAME_DT;
        if (level) tilt *= 0.9f;
        if (tilt > MAX_TILT) tilt = MAX_TILT;
        if (tilt < -MAX_TILT) tilt = -MAX_TILT;
        v.tilt = tilt;
        v.c = cosf(tilt);
        v.s = sinf(tilt);
        /* gravity in the tank's frame: the screen's down turned back by the tilt */
        const float g[3] = {-9.81f * v.s, -9.81f * v.c, 0.0f};
        if (sph_world_set_gravity(w, g) != SPH_OK) {
            fprintf(stderr, "sdl_fluid: sph_world_set_gravity refused (the OpenCL backend cannot tilt)\n");
            goto done;
        }
        if (pour && sph_world_particle_count(w) + 8 <= cap) {
            float at[2] = {0.3f * TANK_W, 0.85f * TANK_H}, xy[16], uv[16];
            if (mx >= 0) from_window(&v, mx, my, at);
            const float down[2] = {-1.5f * v.s, -1.5f * v.c}; /* 1.5 m/s toward the screen's bottom */
            int k = 0;
            for (int j = 0; j < 8; ++j) {
                /* a short row across the stream, one spacing apart, staggered by frame */
                const float off = ((float)j - 3.5f + 0.5f * (float)(frame & 1)) * 1.05f * dx;
                const float px = at[0] + off * v.c, py = at[1] - off * v.s;
                if (px < 2 * dx || px > TANK_W - 2 * dx || py < 2 * dx || py > TANK_H - 2 * dx) continue;
                xy[2 * k] = px;
                xy[2 * k + 1] = py;
                uv[2 * k] = down[0];
                uv[2 * k + 1] = down[1];
                ++k;
            }
            /* refused whole at capacity or over a wall: then this frame pours nothing */
            if (k > 0) (void)sph_world_add_particles(w, (uint32_t)k, xy, uv, NULL);
        }

        const double t0 = now_ms();
        st = sph_world_step(w, (float)GAME_DT);
        const double fluid_ms = now_ms() - t0;
        if (st != SPH_OK) {
            fprintf(stderr, "sdl_fluid: step failed at frame %d: %s\n", frame, sph_status_string(st));
            goto done;
        }
        for (int b = 0; b < N_CRATES; ++b) crate_step(w, &crates[b], g, tmin, tmax, (float)GAME_DT);
        sph_stats s;
        sph_world_get_stats(w, &s);
        fluid_sum += fluid_ms;
        substeps_sum += s.substeps;
        fluid_ms_avg = fluid_ms_avg == 0.0 ? fluid_ms : 0.9 * fluid_ms_avg + 0.1 * fluid_ms;

        /* draw */
        sph_query q = {0};
        q.positions = pos;
        q.velocities = vel;
        q.capacity = cap;
        uint32_t n = 0;
        if (sph_world_query(w, &q, &n) != SPH_OK) {
            fprintf(stderr, "sdl_fluid: query failed\n");
            goto done;
        }
        for (uint32_t i = 0; i < n; ++i) to_screen_m(&v, pos + 2 * i, spos + 2 * i);
        rs_box walls[4], bodies[N_CRATES];
        const float t = 2.0f * wall, mid[4][2] = {{-0.5f * t, 0.5f * TANK_H},
                                                  {TANK_W + 0.5f * t, 0.5f * TANK_H},
                                                  {0.5f * TANK_W, -0.5f * t},
                                                  {0.5f * TANK_W, TANK_H + 0.5f * t}};
        const float half[4][2] = {{0.5f * t, 0.5f * TANK_H + t},
                                  {0.5f * t, 0.5f * TANK_H + t},
                                  {0.5f * TANK_W + t, 0.5f * t},
                                  {0.5f * TANK_W + t, 0.5f * t}};
        for (int k = 0; k < 4; ++k) {
            float c[2];
            to_screen_m(&v, mid[k], c);
            rs_box bx = {c[0], c[1], half[k][0], half[k][1], tilt};
            walls[k] = bx;
        }
        for (int b = 0; b < N_CRATES; ++b) {
            float c[2];
            to_screen_m(&v, crates[b].x, c);
            rs_box bx = {c[0], c[1], crates[b].hx, crates[b].hy, crates[b].angle + tilt};
            bodies[b] = bx;
        }
        rs_frame fr;
        memset(&fr, 0, sizeof fr);
        fr.pos = spos;
        fr.vel = vel;
        fr.n = n;
        fr.spacing = dx;
        fr.scale = v.scale;
        fr.origin[0] = v.px_centre[0] - v.scale * v.centre[0];
        fr.origin[1] = v.px_centre[1] - v.scale * v.centre[1];
        fr.view[0] = 0;
        fr.view[1] = 0;
        fr.view[2] = W;
        fr.view[3] = H - v.band;
        fr.walls = walls;
        fr.n_walls = 4;
        fr.bodies = bodies;
        fr.n_bodies = N_CRATES;
        glViewport(0, 0, W, H);
        glClearColor(0.06f, 0.07f, 0.10f, 1.0f);
        glClear(GL_COLOR_BUFFER_BIT);
        if (!render_surface_draw(rs, &fr)) {
            fprintf(stderr, "sdl_fluid: drawing failed (GL error) at frame %d\n", frame);
            goto done;
        }
        char line1[160], line2[160];
        snprintf(line1, sizeof line1, "%.0f FPS  FLUID %.1f MS A FRAME  %u SUBSTEPS  %u PARTICLES  PBF  %s",
                 fps, fluid_ms_avg, (unsigned)s.substeps, (unsigned)n, backend_name(sph_world_backend(w)));
        snprintf(line2, sizeof line2, "TILT %+.0f DEG   ARROWS TILT  MOUSE POURS  ESC QUITS",
                 (double)(tilt * 57.29578f));
        const int ts = W >= 900 ? 2 : 1; /* 6 px a character at scale 1 */
        render_surface_text(rs, 6, 4 * ts, ts, line1, 0.92f, 0.92f, 0.92f);
        render_surface_text(rs, 6, 14 * ts, ts, line2, 0.65f, 0.70f, 0.78f);
        if (shot && frames > 0 && frame == frames - 1) {
            glFinish();
            if (!write_screenshot(shot, W, H)) {
                fprintf(stderr, "sdl_fluid: cannot write the screenshot %s\n", shot);
                goto done;
            }
        }
        SDL_GL_SwapWindow(win);
        const double t1 = now_ms(), frame_ms = t1 - frame_t0;
        frame_t0 = t1;
        const double inst = frame_ms > 0.0 ? 1000.0 / frame_ms : 0.0;
        fps = fps == 0.0 ? inst : 0.9 * fps + 0.1 * inst;
        if (frames > 0 && (frame % 30 == 29 || frame == frames - 1)) {
            printf("frame %4d  %.1f fps  fluid %.2f ms a frame (mean %.2f), %.1f substeps a frame, %u "
                   "particles, "
                   "tilt %+.1f deg\n",
                   frame + 1, fps, fluid_ms_avg, fluid_sum / (frame + 1), (double)substeps_sum / (frame + 1),
                   (unsigned)n, (double)(tilt * 57.29578f));
            fflush(stdout);
        }
    }
    if (shot) printf("sdl_fluid: screenshot %s\n", shot);
    rc = 0;
done:
    render_surface_destroy(rs);
    if (gl) SDL_GL_DeleteContext(gl);
    if (win) SDL_DestroyWindow(win);
    SDL_Quit();
    free(spos);
    free(vel);
    free(pos);
    sph_world_destroy(w);
    return rc;
}
