/* SPDX-License-Identifier: MIT */
/* Offscreen renderer: runs a scene with libsph and renders every output frame
 * with OSMesa (software GL, no display, no GPU) into a buffer, then writes it
 * as a PNG with libpng.
 *
 *   render_osmesa [--scene dam2d|dam3d|splash2d|drop2d] [--style surface|points]
 *                 [--solver pbf|wcsph|dfsph] [--width W] [--height H] [--n N]
 *                 [--frames F] [--backend auto|simd|scalar] [--threads T] [--out DIR]
 *
 * --style surface (the default): in 2D the fluid as one continuous water
 * surface (examples/render_surface.c: splatted field, smoothed, thresholded
 * in a fragment shader, tinted by thickness, rim, spray and foam), walls as
 * stone, bodies as crates; in 3D screen-space fluid (sphere depth splats,
 * bilateral smoothing, normals from depth, Fresnel, thickness absorption) in
 * a tiled and stone tank. --style points: particles as discs coloured by
 * speed (legend on the right), walls as grey squares; for debugging. The caption gives what a game would ask: fluid wall time per
 * 1/60 s frame (one sph_world_step of 1/60 s; each output frame is two),
 * substeps a frame, particles, solver and backend.
 *
 * dam2d (default): a water column L x 2L collapses in a tank 4L wide
 * (L = 0.5 m, as examples/dam_break.c), drawn orthographically.
 * dam3d: the same in 3D (a slab 0.5 L deep), seen through a perspective camera,
 * points shaded by depth. drop2d: a round drop with surface tension falls
 * into a shallow pool. splash2d: a heavy box (2x water) is dropped into a
 * pool where a light one (0.5x) floats; the bodies are moved by a few lines
 * of rigid-body integration standing in for a game's engine.
 * --solver pbf (default) is the frame solver at its defaults
 * (SPH_QUALITY_REALTIME); wcsph and dfsph are sph_world_def_default() with
 * that solver. Frames go to DIR/frame_NNNN.png (default out/frames), each
 * written to a temporary name first and renamed, so a failed run leaves no
 * partial file. Exit status: 0 success, 1 run-time failure, 2 bad arguments
 * or output directory.
 *
 * Uses only the public sph.h API; points are legacy fixed-function GL 1.x,
 * the surface style GLSL 1.30 (Mesa's llvmpipe).
 */
#define _POSIX_C_SOURCE 200809L

#include "cli_args.h"
#include "crate2d.h"
#include "font5x7.h"
#include "render_surface.h"
#include "sph.h"

#include <GL/gl.h>
#include <GL/osmesa.h>
#include <png.h>

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#define MAX_FRAMES 9999 /* frame_NNNN */
#define MAX_CREATED_DIRS 64

static const double FRAME_DT = 1.0 / 30.0;
/* each output frame is two game frames: sph_world_step calls of 1/60 s */
static const double GAME_DT = 1.0 / 60.0;
static const float SPEED_MAX = 4.0f; /* m/s at the top of the colour legend */
static const float G_DOWN[2] = {0.0f, -9.81f};

/* Mesa's OSMesa keeps a few hundred bytes per framebuffer after
 * OSMesaDestroyContext (Mesa 22); under `make SANITIZE=1` LeakSanitizer would
 * fail the run for that, so leaks from inside libOSMesa alone are ignored. */
#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define RENDER_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(RENDER_ASAN)
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void) { return "leak:libOSMesa.so\n"; }
#endif

/* ---- small utilities ---------------------------------------------------- */

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- colours ------------------------------------------------------------ */

typedef struct rgb {
    float r, g, b;
} rgb;

static const rgb BACKGROUND = {0.063f, 0.071f, 0.102f};
static const rgb WALL = {0.50f, 0.50f, 0.50f};
static const rgb TEXT = {0.90f, 0.90f, 0.90f};
static const rgb BODY = {0.80f, 0.60f, 0.32f};

/* speed ramp: deep blue -> cyan -> pale cyan. Every colour on it has blue well
 * above red (tests/test_render.c finds the fluid that way). */
static rgb speed_colour(float speed)
{
    static const rgb stop[3] = {{0.10f, 0.27f, 0.75f}, {0.16f, 0.67f, 0.92f}, {0.67f, 0.92f, 1.00f}};
    float t = speed / SPEED_MAX;
    if (!(t > 0.0f)) t = 0.0f;
    if (t > 1.0f) t = 1.0f;
    int i = t < 0.5f ? 0 : 1;
    float u = (t - 0.5f * (float)i) * 2.0f;
    rgb c = {stop[i].r + (stop[i + 1].r - stop[i].r) * u, stop[i].g + (stop[i + 1].g - stop[i].g) * u,
             stop[i].b + (stop[i + 1].b - stop[i].b) * u};
    return c;
}

/* ---- captions: the 5x7 font, drawn straight into the RGBA buffer -------- */

typedef struct image {
    int w, h;
    unsigned char *rgba; /* OSMesa's buffer: row 0 is the bottom row */
} image;

static void put_pixel(const image *im, int x, int y_top, rgb c)
{
    if (x < 0 || x >= im->w || y_top < 0 || y_top >= im->h) return;
    unsigned char *p = im->rgba + 4 * ((size_t)(im->h - 1 - y_top) * (size_t)im->w + (size_t)x);
    p[0] = (unsigned char)(255.0f * c.r + 0.5f);
    p[1] = (unsigned char)(255.0f * c.g + 0.5f);
    p[2] = (unsigned char)(255.0f * c.b + 0.5f);
    p[3] = 255;
}

/* Text with its top-left corner at (x, y_top), image coordinates (y down),
 * each font pixel `scale` pixels wide. Returns the width drawn. */
static int draw_text(const image *im, int x, int y_top, int scale, const char *s, rgb c)
{
    int x0 = x;
    for (; *s; ++s, x += 6 * scale) {
        const unsigned char *rows = glyph_rows(*s);
        if (!rows) continue;
        for (int r = 0; r < 7; ++r)
            for (int col = 0; col < 5; ++col)
                if (rows[r] & (0x10 >> col))
                    for (int dy = 0; dy < scale; ++dy)
                        for (int dx = 0; dx < scale; ++dx)
                            put_pixel(im, x + col * scale + dx, y_top + r * scale + dy, c);
    }
    return x - x0;
}

/* ---- PNG output (libpng) ------------------------------------------------ */

/* Writes the image (flipped to top-down, alpha dropped) to `path`. */
static int write_png(const image *im, const char *path)
{
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    unsigned char *row = (unsigned char *)malloc((size_t)im->w * 3);
    if (!png || !info || !row) {
        png_destroy_write_struct(&png, info ? &info : NULL);
        free(row);
        fclose(f);
        return 0;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        free(row);
        fclose(f);
        return 0;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, (png_uint_32)im->w, (png_uint_32)im->h, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < im->h; ++y) {
        const unsigned char *src = im->rgba + 4 * (size_t)(im->h - 1 - y) * (size_t)im->w;
        for (int x = 0; x < im->w; ++x) {
            row[3 * x + 0] = src[4 * x + 0];
            row[3 * x + 1] = src[4 * x + 1];
            row[3 * x + 2] = src[4 * x + 2];
        }
        png_write_row(png, row);
    }
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    free(row);
    return fclose(f) == 0;
}

/* ---- output directory --------------------------------------------------- */

typedef struct outdir {
    char created[MAX_CREATED_DIRS][1024]; /* directories this run made, outermost first */
    int ncreated;
} outdir;

/* mkdir -p, remembering what it made so a failed run can take it away again. */
static int make_dirs(const char *path, outdir *od)
{
    char buf[1024];
    size_t len = strlen(path);
    if (len == 0 || len >= sizeof buf) {
        errno = ENAMETOOLONG;
        return 0;
    }
    memcpy(buf, path, len + 1);
    for (size_t i = 1; i <= len; ++i) {
        if (buf[i] != '/' && buf[i] != '\0') continue;
        char saved = buf[i];
        buf[i] = '\0';
        struct stat st;
        if (stat(buf, &st) == 0) {
            if (!S_ISDIR(st.st_mode)) {
                errno = ENOTDIR;
                return 0;
            }
        } else if (mkdir(buf, 0755) == 0) {
            if (od->ncreated < MAX_CREATED_DIRS) memcpy(od->created[od->ncreated++], buf, i + 1);
        } else if (errno != EEXIST) {
            return 0;
        }
        buf[i] = saved;
    }
    return 1;
}

static void remove_created_dirs(outdir *od)
{
    while (od->ncreated > 0) rmdir(od->created[--od->ncreated]);
}

/* Creates DIR if needed and proves it writable by creating and removing a file. */
static int prepare_outdir(const char *dir, outdir *od)
{
    if (!make_dirs(dir, od)) {
        fprintf(stderr, "render_osmesa: cannot create output directory '%s': %s\n", dir, strerror(errno));
        remove_created_dirs(od);
        return 0;
    }
    char probe[1100];
    snprintf(probe, sizeof probe, "%s/.render_osmesa_probe_%ld", dir, (long)getpid());
    int fd = open(probe, O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd < 0 || write(fd, "x", 1) != 1) {
        int e = errno;
        if (fd >= 0) {
            close(fd);
            unlink(probe);
        }
        fprintf(stderr, "render_osmesa: output directory '%s' is not writable: %s\n", dir, strerror(e));
        remove_created_dirs(od);
        return 0;
    }
    close(fd);
    unlink(probe);
    return 1;
}

/* ---- scenes ------------------------------------------------------------- */

typedef struct scene {
    int dim;
    float L;
    float tank_min[3], tank_max[3]; /* inner walls */
    float wall;                     /* wall thickness */
    float wall_drawn;               /* as drawn: the surface style draws a thicker level */
    float dx;
} scene;

static sph_world *make_dam(int dim, int drop, int splash, int n_target, sph_backend backend,
                           sph_solver solver, int threads, scene *sc, uint32_t *out_count,
                           uint32_t *out_boundary_capacity)
{
    const float L = 0.5f;
    /* drop2d: a pool 4L x 0.3L plus a drop of radius 0.35L; splash2d: a pool 4L x 0.6L */
    const double vol = splash ? 4.0 * L * 0.6 * L
                       : drop ? 4.0 * L * 0.3 * L + 3.14159265 * 0.1225 * L * L
                              : (dim == 2 ? 2.0 * L * L : 2.0 * L * L * 0.5 * L);
    const float dx = (float)pow(vol / n_target, 1.0 / dim);
    memset(sc, 0, sizeof *sc);
    sc->dim = dim;
    sc->L = L;
    sc->dx = dx;
    sc->wall = 2.0f * dx;
    sc->wall_drawn = sc->wall;
    float tmax[3] = {4 * L, 3 * L, dim == 3 ? 0.5f * L : 0.0f};
    memcpy(sc->tank_max, tmax, sizeof tmax);

    /* wall samples: about (wall area / dx^(dim-1)) per layer, two layers */
    double outer_w = 4 * L + 2 * sc->wall, outer_h = 3 * L + 2 * sc->wall, outer_d = 0.5 * L + 2 * sc->wall;
    double shell =
        dim == 2 ? 2.0 * (outer_w + outer_h) / dx
                 : 2.0 * (outer_w * outer_h + outer_w * outer_d + outer_h * outer_d) / ((double)dx * dx);
    /* PBF: the frame solver at its defaults; the others at the library's */
    sph_world_def def =
        solver == SPH_SOLVER_PBF ? sph_world_def_quality(SPH_QUALITY_REALTIME) : sph_world_def_default();
    def.solver = solver;
    def.dim = dim;
    def.particle_spacing = dx;
    def.particle_capacity = (uint32_t)(n_target * 1.2) + 64;
    def.boundary_capacity = (uint32_t)(shell * 3.0) + 1024;
    def.backend = backend;
    def.worker_count = (uint32_t)threads; /* the SIMD backend's; results do not depend on it */
    if (drop) def.effects |= SPH_EFFECT_SURFACE_TENSION | SPH_EFFECT_ADHESION;
    *out_boundary_capacity = def.boundary_capacity;
    sph_world *w = NULL;
    sph_status st = sph_world_create(&def, &w);
    if (st != SPH_OK) {
        fprintf(stderr, "render_osmesa: sph_world_create: %s\n", sph_status_string(st));
        return NULL;
    }
    /* in 3D the top is open: the camera looks in from above the front */
    st = sph_world_add_boundary_box(w, sc->tank_min, sc->tank_max, sc->wall,
                                    dim == 3 ? SPH_BOX_OPEN_TOP : SPH_BOX_CLOSED, NULL);
    if (st == SPH_OK && splash) {
        float pmin[3] = {0, 0, 0}, pmax[3] = {4 * L, 0.6f * L, 0};
        st = sph_world_add_box(w, pmin, pmax, NULL, out_count);
    } else if (st == SPH_OK && !drop) {
        float cmin[3] = {0, 0, 0}, cmax[3] = {L, 2 * L, 0.5f * L};
        st = sph_world_add_box(w, cmin, cmax, NULL, out_count);
    } else if (st == SPH_OK) {
        float pmin[3] = {0, 0, 0}, pmax[3] = {4 * L, 0.3f * L, 0};
        uint32_t pool = 0;
        st = sph_world_add_box(w, pmin, pmax, NULL, &pool);
        const float R = 0.35f * L, cx = 2.0f * L, cy = 2.0f * L;
        const int reach = (int)(R / dx) + 1;
        float *xy = (float *)malloc(sizeof(float) * 2 * (size_t)(2 * reach + 1) * (size_t)(2 * reach + 1));
        uint32_t k = 0;
        for (int j = -reach; j <= reach && xy; ++j)
            for (int i = -reach; i <= reach; ++i)
                if ((float)(i * i + j * j) * dx * dx <= R * R) {
                    xy[2 * k] = cx + (float)i * dx;
                    xy[2 * k + 1] = cy + (float)j * dx;
                    ++k;
                }
        if (!xy) st = SPH_ERR_OUT_OF_MEMORY;
        if (st == SPH_OK) st = sph_world_add_particles(w, k, xy, NULL, NULL);
        free(xy);
        *out_count = pool + k;
    }
    if (st != SPH_OK) {
        fprintf(stderr, "render_osmesa: building the scene: %s\n", sph_status_string(st));
        sph_world_destroy(w);
        return NULL;
    }
    return w;
}

/* ---- drawing ------------------------------------------------------------ */

typedef struct layout {
    int text_scale;
    int band;                           /* caption band height at the top, px */
    int legend_x, legend_w;             /* legend column on the right */
    int view_x, view_y, view_w, view_h; /* scene area, GL pixel coordinates (y up) */
} layout;

static layout make_layout(int W, int H, int legend)
{
    layout lo;
    lo.text_scale = (W >= 560 && H >= 300) ? 2 : 1;
    int s = lo.text_scale;
    lo.band = 2 * (7 * s + 3 * s) + 2 * s;
    lo.legend_w = legend ? 6 * s + 3 * 6 * s + 6 * s : 0; /* bar, gap, three characters, margin */
    lo.legend_x = W - lo.legend_w;
    lo.view_x = 0;
    lo.view_y = 3 * s;
    lo.view_w = W - lo.legend_w;
    lo.view_h = H - lo.band - lo.view_y;
    if (lo.view_w < 8) lo.view_w = 8;
    if (lo.view_h < 8) lo.view_h = 8;
    return lo;
}

static void gl_colour(rgb c, float k) { glColor3f(c.r * k, c.g * k, c.b * k); }

static void draw_legend(const image *im, const layout *lo)
{
    int s = lo->text_scale;
    int bar_x = lo->legend_x + 2 * s, bar_w = 5 * s;
    int top = lo->band + 10 * s, bottom = im->h - 10 * s; /* image rows */
    if (bottom - top < 10) return;
    /* GL: y up */
    float y0 = (float)(im->h - bottom), y1 = (float)(im->h - top);
    glBegin(GL_QUAD_STRIP);
    for (int i = 0; i <= 16; ++i) {
        float t = (float)i / 16.0f;
        gl_colour(speed_colour(t * SPEED_MAX), 1.0f);
        float y = y0 + (y1 - y0) * t;
        glVertex2f((float)bar_x, y);
        glVertex2f((float)(bar_x + bar_w), y);
    }
    glEnd();
}

static void legend_labels(const image *im, const layout *lo)
{
    int s = lo->text_scale;
    int x = lo->legend_x + 2 * s + 5 * s + 2 * s;
    int top = lo->band + 10 * s, bottom = im->h - 10 * s;
    if (bottom - top < 10) return;
    char buf[16];
    snprintf(buf, sizeof buf, "%d", (int)SPEED_MAX);
    draw_text(im, x, top, s, buf, TEXT);
    draw_text(im, x, top + 9 * s, s, "M/S", TEXT);
    draw_text(im, x, bottom - 7 * s, s, "0", TEXT);
}

/* A square of half-width hw pixels at each 2D point p (metres), mapped by
 * pixel = o + k p. */
static void draw_squares(const float *p, uint32_t n, float ox, float oy, float k, float hw, rgb c)
{
    gl_colour(c, 1.0f);
    glBegin(GL_QUADS);
    for (uint32_t i = 0; i < n; ++i) {
        float x = ox + k * p[2 * i], y = oy + k * p[2 * i + 1];
        glVertex2f(x - hw, y - hw);
        glVertex2f(x + hw, y - hw);
        glVertex2f(x + hw, y + hw);
        glVertex2f(x - hw, y + hw);
    }
    glEnd();
}

/* 2D: orthographic, equal scale on both axes, tank centred in the view:
 * pixel = (ox, oy) + k * position. */
static void map_2d(const scene *sc, const layout *lo, float *ox_, float *oy_, float *k_)
{
    float pad = sc->wall_drawn + 2.0f * sc->dx;
    float wx0 = sc->tank_min[0] - pad, wx1 = sc->tank_max[0] + pad;
    float wy0 = sc->tank_min[1] - pad, wy1 = sc->tank_max[1] + pad;
    float sx = (float)lo->view_w / (wx1 - wx0), sy = (float)lo->view_h / (wy1 - wy0);
    float k = sx < sy ? sx : sy;
    *ox_ = (float)lo->view_x + 0.5f * ((float)lo->view_w - k * (wx1 - wx0)) - k * wx0;
    *oy_ = (float)lo->view_y + 0.5f * ((float)lo->view_h - k * (wy1 - wy0)) - k * wy0;
    *k_ = k;
}

static void draw_2d(const scene *sc, const layout *lo, const float *pos, const float *vel, uint32_t n,
                    const float *bpos, uint32_t nb, const float *body_pos, uint32_t n_body)
{
    float ox, oy, k;
    map_2d(sc, lo, &ox, &oy, &k);

    /* walls: a grey square of one spacing around every boundary sample;
     * rigid bodies the same in their colour */
    float hw = 0.5f * sc->dx * k;
    if (hw < 0.5f) hw = 0.5f;
    draw_squares(bpos, nb, ox, oy, k, hw, WALL);
    draw_squares(body_pos, n_body, ox, oy, k, hw, BODY);

    /* fluid: discs a little wider than the spacing so the body reads as one */
    float r = 0.8f * sc->dx * k;
    if (r < 0.9f) r = 0.9f;
    int seg = (int)(r * 3.0f);
    if (seg < 6) seg = 6;
    if (seg > 20) seg = 20;
    float cs[21], sn[21];
    for (int j = 0; j <= seg; ++j) {
        cs[j] = r * (float)cos(2.0 * 3.14159265358979 * j / seg);
        sn[j] = r * (float)sin(2.0 * 3.14159265358979 * j / seg);
    }
    glBegin(GL_TRIANGLES);
    for (uint32_t i = 0; i < n; ++i) {
        float vx = vel[2 * i], vy = vel[2 * i + 1];
        gl_colour(speed_colour(sqrtf(vx * vx + vy * vy)), 1.0f);
        float x = ox + k * pos[2 * i], y = oy + k * pos[2 * i + 1];
        for (int j = 0; j < seg; ++j) {
            glVertex2f(x, y);
            glVertex2f(x + cs[j], y + sn[j]);
            glVertex2f(x + cs[j + 1], y + sn[j + 1]);
        }
    }
    glEnd();
}

/* 3D camera: rotate the tank about its centre, then push it back. */
typedef struct camera {
    float c[3], yaw_c, yaw_s, pitch_c, pitch_s, dist;
} camera;

static void to_eye(const camera *cam, const float *p, float e[3])
{
    float x = p[0] - cam->c[0], y = p[1] - cam->c[1], z = p[2] - cam->c[2];
    float x1 = cam->yaw_c * x + cam->yaw_s * z, z1 = -cam->yaw_s * x + cam->yaw_c * z;          /* about y */
    float y2 = cam->pitch_c * y - cam->pitch_s * z1, z2 = cam->pitch_s * y + cam->pitch_c * z1; /* about x */
    e[0] = x1;
    e[1] = y2;
    e[2] = z2 - cam->dist;
}

/* The 3D camera: looking at the tank from above its front right corner,
 * far enough back that it fills the view. */
static camera make_camera(const scene *sc, const layout *lo, float *tan_x_, float *tan_y_, float *half_w_)
{
    const float yaw = 0.42f, pitch = 0.38f, fovy = 0.62f; /* radians */
    camera cam;
    for (int a = 0; a < 3; ++a) cam.c[a] = 0.5f * (sc->tank_min[a] + sc->tank_max[a]);
    cam.c[1] *= 0.85f;
    cam.yaw_c = cosf(yaw);
    cam.yaw_s = sinf(yaw);
    cam.pitch_c = cosf(pitch);
    cam.pitch_s = sinf(pitch);
    float aspect = (float)lo->view_w / (float)lo->view_h;
    float half_w = 0.5f * (sc->tank_max[0] - sc->tank_min[0]) + sc->wall;
    float tan_y = tanf(0.5f * fovy), tan_x = tan_y * aspect;
    float need_x = 1.15f * half_w / tan_x, need_y = 1.25f * 0.5f * (sc->tank_max[1] + sc->wall) / tan_y;
    cam.dist = need_x > need_y ? need_x : need_y;
    *tan_x_ = tan_x;
    *tan_y_ = tan_y;
    *half_w_ = half_w;
    return cam;
}

static void draw_3d(const scene *sc, const layout *lo, const float *pos, const float *vel, uint32_t n,
                    const float *bpos, uint32_t nb)
{
    float tan_x, tan_y, half_w;
    const camera cam = make_camera(sc, lo, &tan_x, &tan_y, &half_w);
    float znear = 0.1f, zfar = cam.dist * 3.0f;

    glViewport(lo->view_x, lo->view_y, lo->view_w, lo->view_h);
    glMatrixMode(GL_PROJECTION);
    glPushMatrix();
    glLoadIdentity();
    glFrustum(-znear * tan_x, znear * tan_x, -znear * tan_y, znear * tan_y, znear, zfar);
    glMatrixMode(GL_MODELVIEW);
    glPushMatrix();
    glLoadIdentity();
    glEnable(GL_DEPTH_TEST);
    glClear(GL_DEPTH_BUFFER_BIT);

    /* depth shading: near points full colour, far ones at 45 % */
    float dnear = cam.dist - 1.3f * half_w, dfar = cam.dist + 1.3f * half_w;
    float f_px = 0.5f * (float)lo->view_h / tan_y;
    float e[3];

    /* walls: skip the front wall (between camera and fluid) */
    float psize = 1.2f * sc->dx * f_px / cam.dist;
    glPointSize(psize < 1.0f ? 1.0f : psize);
    glBegin(GL_POINTS);
    for (uint32_t i = 0; i < nb; ++i) {
        const float *p = bpos + 3 * i;
        if (p[2] > sc->tank_max[2]) continue;
        to_eye(&cam, p, e);
        float d = (-e[2] - dnear) / (dfar - dnear);
        gl_colour(WALL, 1.0f - 0.5f * (d < 0 ? 0 : d > 1 ? 1 : d));
        glVertex3fv(e);
    }
    glEnd();

    glEnable(GL_POINT_SMOOTH);
    psize = 1.5f * sc->dx * f_px / cam.dist;
    glPointSize(psize < 1.5f ? 1.5f : psize);
    glBegin(GL_POINTS);
    for (uint32_t i = 0; i < n; ++i) {
        const float *p = pos + 3 * i, *v = vel + 3 * i;
        to_eye(&cam, p, e);
        float d = (-e[2] - dnear) / (dfar - dnear);
        gl_colour(speed_colour(sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])), 1.0f - 0.55f * (d < 0   ? 0
                                                                                                : d > 1 ? 1
                                                                                                        : d));
        glVertex3fv(e);
    }
    glEnd();
    glDisable(GL_POINT_SMOOTH);
    glDisable(GL_DEPTH_TEST);
    glPopMatrix();
    glMatrixMode(GL_PROJECTION);
    glPopMatrix();
    glMatrixMode(GL_MODELVIEW);
}

/* The surface style (render_surface.c): the tank's walls as stone, the
 * crates as boxes. */
static int draw_surface_2d(render_surface *rs, const scene *sc, const layout *lo, const float *pos,
                           const float *vel, uint32_t n, const crate *crates, int n_crates)
{
    rs_frame fr;
    memset(&fr, 0, sizeof fr);
    fr.pos = pos;
    fr.vel = vel;
    fr.n = n;
    fr.spacing = sc->dx;
    map_2d(sc, lo, &fr.origin[0], &fr.origin[1], &fr.scale);
    fr.view[0] = lo->view_x;
    fr.view[1] = lo->view_y;
    fr.view[2] = lo->view_w;
    fr.view[3] = lo->view_h;
    const float t = sc->wall_drawn, x0 = sc->tank_min[0], x1 = sc->tank_max[0], y0 = sc->tank_min[1],
                y1 = sc->tank_max[1];
    const float cx = 0.5f * (x0 + x1), cy = 0.5f * (y0 + y1), hx = 0.5f * (x1 - x0) + t,
                hy = 0.5f * (y1 - y0) + t;
    const rs_box walls[4] = {
        {x0 - 0.5f * t, cy, 0.5f * t, hy, 0.0f}, /* left */
        {x1 + 0.5f * t, cy, 0.5f * t, hy, 0.0f}, /* right */
        {cx, y0 - 0.5f * t, hx, 0.5f * t, 0.0f}, /* floor */
        {cx, y1 + 0.5f * t, hx, 0.5f * t, 0.0f}, /* lid: the 2D tank is closed */
    };
    rs_box bodies[2];
    for (int b = 0; b < n_crates && b < 2; ++b) {
        rs_box box = {crates[b].x[0], crates[b].x[1], crates[b].hx, crates[b].hy, crates[b].angle};
        bodies[b] = box;
    }
    fr.walls = walls;
    fr.n_walls = 4;
    fr.bodies = bodies;
    fr.n_bodies = n_crates < 2 ? n_crates : 2;
    return render_surface_draw(rs, &fr);
}

/* The 3D surface style (render_surface.c, screen-space fluid): the
 * particles and the tank's floor, back and side walls in eye space. */
static int draw_surface_3d(render_surface3d *rs, const scene *sc, const layout *lo, const float *pos,
                           const float *vel, uint32_t n, float *eye)
{
    float tan_x, tan_y, half_w;
    const camera cam = make_camera(sc, lo, &tan_x, &tan_y, &half_w);
    for (uint32_t i = 0; i < n; ++i) to_eye(&cam, pos + 3 * i, eye + 3 * i);
    const float x0 = sc->tank_min[0], x1 = sc->tank_max[0], y1 = sc->tank_max[1], z0 = sc->tank_min[2],
                z1 = sc->tank_max[2];
    /* corners (world) and pattern coordinates of floor, back, left, right */
    const float wc[4][4][3] = {{{x0, 0, z0}, {x1, 0, z0}, {x1, 0, z1}, {x0, 0, z1}},
                               {{x0, 0, z0}, {x1, 0, z0}, {x1, y1, z0}, {x0, y1, z0}},
                               {{x0, 0, z0}, {x0, 0, z1}, {x0, y1, z1}, {x0, y1, z0}},
                               {{x1, 0, z0}, {x1, 0, z1}, {x1, y1, z1}, {x1, y1, z0}}};
    rs_quad3d quads[4];
    for (int q = 0; q < 4; ++q) {
        quads[q].kind = q == 0 ? 0 : 1;
        for (int k = 0; k < 4; ++k) {
            to_eye(&cam, wc[q][k], quads[q].eye[k]);
            const float *c = wc[q][k];
            quads[q].uv[k][0] = q == 0 ? c[0] : q == 1 ? c[0] : c[2];
            quads[q].uv[k][1] = q == 0 ? c[2] : c[1];
        }
    }
    rs_frame3d fr;
    memset(&fr, 0, sizeof fr);
    fr.eye = eye;
    fr.vel = vel;
    fr.n = n;
    fr.radius = 0.8f * sc->dx;
    fr.tan_x = tan_x;
    fr.tan_y = tan_y;
    fr.znear = 0.1f;
    fr.zfar = cam.dist * 3.0f;
    fr.view[0] = lo->view_x;
    fr.view[1] = lo->view_y;
    fr.view[2] = lo->view_w;
    fr.view[3] = lo->view_h;
    fr.quads = quads;
    fr.n_quads = 4;
    return render_surface3d_draw(rs, &fr);
}

/* ---- main --------------------------------------------------------------- */

static void usage(FILE *f)
{
    fprintf(f, "usage: render_osmesa [--scene dam2d|dam3d|drop2d|splash2d] [--style surface|points]\n"
               "                     [--solver pbf|wcsph|dfsph] [--width W] [--height H] [--n N]\n"
               "                     [--frames F] [--backend auto|simd|scalar] [--threads T] [--out DIR]\n"
               "  defaults: --scene dam2d --style surface --solver pbf\n"
               "            --width 640 --height 360 --n 3000 (4000 in 3D)\n"
               "            --frames 90 (1/30 s each) --backend auto --threads <cores> --out out/frames\n"
               "  --help, -h  this text\n");
}

static const char *backend_name(sph_backend b)
{
    switch (b) {
    case SPH_BACKEND_SCALAR: return "scalar";
    case SPH_BACKEND_SIMD: return "simd";
    case SPH_BACKEND_OPENCL: return "opencl";
    default: return "auto";
    }
}

static const char *solver_name(sph_solver s)
{
    switch (s) {
    case SPH_SOLVER_PBF: return "pbf";
    case SPH_SOLVER_DFSPH: return "dfsph";
    default: return "wcsph";
    }
}

int main(int argc, char **argv)
{
    const char *scene_name = "dam2d", *out = "out/frames", *backend_arg = "auto", *style_arg = NULL,
               *solver_arg = "pbf";
    int W = 640, H = 360, n_target = 0, frames = 90;
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    int threads = cores < 1 ? 1 : cores > 64 ? 64 : (int)cores;
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        int is_value_flag = !strcmp(a, "--scene") || !strcmp(a, "--width") || !strcmp(a, "--height") ||
                            !strcmp(a, "--n") || !strcmp(a, "--frames") || !strcmp(a, "--backend") ||
                            !strcmp(a, "--out") || !strcmp(a, "--style") || !strcmp(a, "--solver") ||
                            !strcmp(a, "--threads");
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            usage(stdout);
            return 0;
        }
        if (!is_value_flag) {
            fprintf(stderr, "render_osmesa: unknown argument '%s'\n", a);
            usage(stderr);
            return 2;
        }
        if (i + 1 >= argc) {
            fprintf(stderr, "render_osmesa: %s needs a value\n", a);
            return 2;
        }
        const char *v = argv[++i];
        int ok = 1;
        if (!strcmp(a, "--scene"))
            scene_name = v;
        else if (!strcmp(a, "--out"))
            out = v;
        else if (!strcmp(a, "--backend"))
            backend_arg = v;
        else if (!strcmp(a, "--style"))
            style_arg = v;
        else if (!strcmp(a, "--solver"))
            solver_arg = v;
        else if (!strcmp(a, "--width"))
            ok = parse_int(v, &W);
        else if (!strcmp(a, "--height"))
            ok = parse_int(v, &H);
        else if (!strcmp(a, "--n"))
            ok = parse_int(v, &n_target);
        else if (!strcmp(a, "--threads"))
            ok = parse_int(v, &threads);
        else
            ok = parse_int(v, &frames);
        if (!ok) {
            fprintf(stderr, "render_osmesa: %s wants an integer, got '%s'\n", a, v);
            return 2;
        }
    }

    int dim, drop = 0, splash = 0;
    if (!strcmp(scene_name, "dam2d"))
        dim = 2;
    else if (!strcmp(scene_name, "dam3d"))
        dim = 3;
    else if (!strcmp(scene_name, "drop2d"))
        dim = 2, drop = 1;
    else if (!strcmp(scene_name, "splash2d"))
        dim = 2, splash = 1;
    else {
        fprintf(stderr, "render_osmesa: unknown scene '%s' (known: dam2d, dam3d, drop2d, splash2d)\n",
                scene_name);
        return 2;
    }
    int surface;
    if (!style_arg)
        surface = 1;
    else if (!strcmp(style_arg, "surface"))
        surface = 1;
    else if (!strcmp(style_arg, "points"))
        surface = 0;
    else {
        fprintf(stderr, "render_osmesa: unknown style '%s' (surface or points)\n", style_arg);
        return 2;
    }
    sph_solver solver;
    if (!strcmp(solver_arg, "pbf"))
        solver = SPH_SOLVER_PBF;
    else if (!strcmp(solver_arg, "wcsph"))
        solver = SPH_SOLVER_WCSPH;
    else if (!strcmp(solver_arg, "dfsph"))
        solver = SPH_SOLVER_DFSPH;
    else {
        fprintf(stderr, "render_osmesa: unknown solver '%s' (pbf, wcsph or dfsph)\n", solver_arg);
        return 2;
    }
    if (n_target == 0) n_target = dim == 2 ? 3000 : 4000;
    sph_backend backend;
    if (!strcmp(backend_arg, "scalar"))
        backend = SPH_BACKEND_SCALAR;
    else if (!strcmp(backend_arg, "simd"))
        backend = SPH_BACKEND_SIMD;
    else if (!strcmp(backend_arg, "auto"))
        backend = SPH_BACKEND_AUTO;
    else {
        fprintf(stderr, "render_osmesa: unknown backend '%s' (auto, simd or scalar)\n", backend_arg);
        return 2;
    }
    if (W < 32 || W > 4096 || H < 32 || H > 4096) {
        fprintf(stderr, "render_osmesa: --width and --height must be in [32, 4096], got %dx%d\n", W, H);
        return 2;
    }
    if (frames < 1 || frames > MAX_FRAMES) {
        fprintf(stderr, "render_osmesa: --frames must be in [1, %d], got %d\n", MAX_FRAMES, frames);
        return 2;
    }
    if (threads < 1 || threads > 64) {
        fprintf(stderr, "render_osmesa: --threads must be in [1, 64], got %d\n", threads);
        return 2;
    }
    if (n_target < 100 || n_target > 2000000) {
        fprintf(stderr, "render_osmesa: --n must be in [100, 2000000], got %d\n", n_target);
        return 2;
    }
    if (strlen(out) > 900) {
        fprintf(stderr, "render_osmesa: --out path is too long\n");
        return 2;
    }

    /* world, GL context and buffers first: nothing is written before all of
     * them exist and the output directory has proved writable */
    scene sc;
    uint32_t count = 0;
    uint32_t nb = 0;
    sph_world *w = make_dam(dim, drop, splash, n_target, backend, solver, threads, &sc, &count, &nb);
    if (!w) return 1;
    enum { MAX_BODY_SAMPLES = 8192 };
    crate crates[2];
    int n_crates = 0;
    float *body_pos = NULL;
    uint32_t n_body = 0;
    float *pos = (float *)malloc(sizeof(float) * (size_t)dim * (count + 1));
    float *vel = (float *)malloc(sizeof(float) * (size_t)dim * (count + 1));
    float *bpos = (float *)malloc(sizeof(float) * (size_t)dim * (nb + 1));
    image im = {W, H, (unsigned char *)calloc((size_t)W * (size_t)H, 4)};
    OSMesaContext ctx = OSMesaCreateContextExt(OSMESA_RGBA, 16, 0, 0, NULL);
    render_surface *rs = NULL;
    render_surface3d *rs3 = NULL;
    float *eye = dim == 3 ? (float *)malloc(sizeof(float) * 3 * (count + 1)) : NULL;
    int rc = 1;
    outdir od;
    od.ncreated = 0;
    if (!pos || !vel || !bpos || !im.rgba || (dim == 3 && !eye)) {
        fprintf(stderr, "render_osmesa: out of memory\n");
        goto done;
    }
    if (sph_world_query_boundary(w, bpos, nb, &nb) != SPH_OK) { /* the static walls */
        fprintf(stderr, "render_osmesa: sph_world_query_boundary failed\n");
        goto done;
    }
    if (splash) { /* bodies after the walls were queried: they are drawn on their own */
        const float L = sc.L;
        body_pos = (float *)malloc(sizeof(float) * 2 * MAX_BODY_SAMPLES);
        if (!body_pos ||
            !crate_add(w, sc.dx, &crates[0], 0.5f, 2.8f * L, 0.6f * L + 0.06f - 0.12f * 0.5f, 0.15f, 0.06f) ||
            !crate_add(w, sc.dx, &crates[1], 2.0f, 1.2f * L, 2.2f * L, 0.08f, 0.08f))
            goto done;
        n_crates = 2;
        count = sph_world_particle_count(w);
    }
    if (!ctx || !OSMesaMakeCurrent(ctx, im.rgba, GL_UNSIGNED_BYTE, W, H)) {
        fprintf(stderr, "render_osmesa: cannot create an OSMesa context (is libosmesa6 installed?)\n");
        goto done;
    }
    layout lo = make_layout(W, H, !surface);
    if (surface) {
        char err[1200];
        if (dim == 2)
            rs = render_surface_create(W, H, err, sizeof err);
        else
            rs3 = render_surface3d_create(W, H, lo.view_w, lo.view_h, err, sizeof err);
        if (!rs && !rs3) {
            fprintf(stderr, "render_osmesa: the surface style needs GLSL 1.30: %s\n", err);
            goto done;
        }
    }
    if (!prepare_outdir(out, &od)) {
        rc = 2;
        goto done;
    }

    if (surface && dim == 2 && sc.wall_drawn < 0.04f * (sc.tank_max[0] - sc.tank_min[0]))
        sc.wall_drawn = 0.04f * (sc.tank_max[0] - sc.tank_min[0]);
    const char *bname = backend_name(sph_world_backend(w)), *sname = solver_name(solver);
    printf("render_osmesa: scene %s, style %s, %u particles, %u wall samples, spacing %.4f m, solver %s, "
           "backend %s (%d threads), %dx%d, %d frames of %.4f s -> %s/frame_NNNN.png\n",
           scene_name, surface ? "surface" : "points", (unsigned)count, (unsigned)nb, (double)sc.dx, sname,
           bname, threads, W, H, frames, FRAME_DT, out);
    fflush(stdout);

    double t_start = now_s(), sim_wall = 0.0, render_wall = 0.0, draw_wall = 0.0;
    uint64_t substeps_total = 0, game_frames_total = 0;
    const int calls = (int)floor(FRAME_DT / GAME_DT + 0.5);
    for (int f = 0; f < frames; ++f) {
        /* frame 0 shows the initial state; frame f is at t = f / 30 s */
        uint32_t frame_substeps = 0;
        double step_wall = 0.0;
        if (f > 0) {
            for (int c = 0; c < calls; ++c) {
                double t0 = now_s();
                sph_status st = sph_world_step(w, (float)GAME_DT);
                step_wall += now_s() - t0;
                for (int b = 0; b < n_crates && st == SPH_OK; ++b)
                    crate_step(w, &crates[b], G_DOWN, sc.tank_min, sc.tank_max, (float)GAME_DT);
                if (st != SPH_OK) {
                    fprintf(stderr, "render_osmesa: step failed at frame %d: %s\n", f, sph_status_string(st));
                    goto done;
                }
                sph_stats s;
                sph_world_get_stats(w, &s);
                frame_substeps += s.substeps;
            }
            game_frames_total += (uint64_t)calls;
        }
        sim_wall += step_wall;
        substeps_total += frame_substeps;
        double tr0 = now_s();
        sph_stats s;
        sph_world_get_stats(w, &s);
        sph_query q = {0};
        q.positions = pos;
        q.velocities = vel;
        q.capacity = count;
        uint32_t n = 0;
        if (sph_world_query(w, &q, &n) != SPH_OK) {
            fprintf(stderr, "render_osmesa: query failed at frame %d\n", f);
            goto done;
        }

        glViewport(0, 0, W, H);
        glMatrixMode(GL_PROJECTION);
        glLoadIdentity();
        glOrtho(0.0, (double)W, 0.0, (double)H, -1.0, 1.0);
        glMatrixMode(GL_MODELVIEW);
        glLoadIdentity();
        glClearColor(BACKGROUND.r, BACKGROUND.g, BACKGROUND.b, 1.0f);
        glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
        if (surface) {
            if (dim == 2 ? !draw_surface_2d(rs, &sc, &lo, pos, vel, n, crates, n_crates)
                         : !draw_surface_3d(rs3, &sc, &lo, pos, vel, n, eye)) {
                fprintf(stderr, "render_osmesa: the surface draw failed (GL error) at frame %d\n", f);
                goto done;
            }
        } else {
            n_body = 0;
            for (int b = 0; b < n_crates; ++b) {
                uint32_t got = 0;
                if (sph_body_get_samples(w, crates[b].id, body_pos + 2 * n_body, MAX_BODY_SAMPLES - n_body,
                                         &got) != SPH_OK) {
                    fprintf(stderr, "render_osmesa: sph_body_get_samples failed\n");
                    goto done;
                }
                n_body += got;
            }
            if (dim == 2)
                draw_2d(&sc, &lo, pos, vel, n, bpos, nb, body_pos, n_body);
            else
                draw_3d(&sc, &lo, pos, vel, n, bpos, nb);
            glViewport(0, 0, W, H);
            draw_legend(&im, &lo);
        }
        glFinish();
        draw_wall += now_s() - tr0;

        /* game terms: the fluid's wall time per 1/60 s frame and its substeps */
        const double ms_frame = f > 0 ? 1000.0 * step_wall / calls : 0.0;
        const double sub_frame = f > 0 ? (double)frame_substeps / calls : 0.0;
        char line1[160], line2[160];
        snprintf(line1, sizeof line1, "FRAME %d/%d  T %.2f S  %u PARTICLES  %s  %s", f + 1, frames,
                 s.simulated_time, (unsigned)n, sname, bname);
        snprintf(line2, sizeof line2, "FLUID %.1f MS PER 1/60 S FRAME  %.0f SUBSTEPS A FRAME", ms_frame,
                 sub_frame);
        int ts = lo.text_scale;
        draw_text(&im, 4 * ts, 2 * ts, ts, line1, TEXT);
        draw_text(&im, 4 * ts, 2 * ts + 10 * ts, ts, line2, TEXT);
        if (!surface) legend_labels(&im, &lo);

        char tmp[1100], final[1100];
        snprintf(final, sizeof final, "%s/frame_%04d.png", out, f + 1);
        snprintf(tmp, sizeof tmp, "%s/.frame_%04d.png.tmp", out, f + 1);
        if (!write_png(&im, tmp) || rename(tmp, final) != 0) {
            fprintf(stderr, "render_osmesa: cannot write %s: %s\n", final, strerror(errno));
            unlink(tmp);
            goto done;
        }
        render_wall += now_s() - tr0;

        double elapsed = now_s() - t_start;
        double eta = elapsed / (f + 1) * (frames - f - 1);
        printf("frame %4d/%d  t %.3f s  fluid %.2f ms per 1/60 s frame, %.1f substeps  elapsed %.1f s  ETA "
               "%.1f s\n",
               f + 1, frames, s.simulated_time, ms_frame, sub_frame, elapsed, eta);
        fflush(stdout);
    }
    {
        double total = now_s() - t_start;
        sph_stats s;
        sph_world_get_stats(w, &s);
        printf("summary: %d frames in %.1f s (simulation %.1f s, drawing %.1f s = %.1f ms a frame, "
               "drawing + PNG %.1f s)\n",
               frames, total, sim_wall, draw_wall, 1000.0 * draw_wall / frames, render_wall);
        printf(
            "         %u particles, %.3f s simulated, solver %s, backend %s: fluid %.2f ms per 1/60 s frame, "
            "%.1f substeps a frame, max speed %.2f m/s\n",
            (unsigned)s.particle_count, s.simulated_time, sname, bname,
            game_frames_total ? 1000.0 * sim_wall / (double)game_frames_total : 0.0,
            game_frames_total ? (double)substeps_total / (double)game_frames_total : 0.0,
            (double)s.max_speed);
        printf("         frames in %s/frame_0001.png .. frame_%04d.png\n", out, frames);
    }
    rc = 0;
done:
    render_surface_destroy(rs);
    render_surface3d_destroy(rs3);
    if (ctx) OSMesaDestroyContext(ctx);
    free(im.rgba);
    free(bpos);
    free(body_pos);
    free(vel);
    free(pos);
    free(eye);
    sph_world_destroy(w);
    return rc;
}
