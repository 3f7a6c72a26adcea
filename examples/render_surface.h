/* SPDX-License-Identifier: MIT */
/* The examples' "surface" style for 2D fluid: particles splatted into an
 * offscreen field, smoothed, and thresholded in a fragment shader into one
 * continuous water surface (screen-space metaballs, Blinn 1982), tinted by a
 * thickness estimate and refracting the backdrop, with a bright rim at the
 * surface and spray for isolated particles. Walls are drawn as stone and
 * bodies as crates. Shared by render_osmesa.c (OSMesa, offscreen) and
 * sdl_fluid.c (an SDL2 window); needs OpenGL 3.0 with GLSL 1.30 (Mesa's
 * llvmpipe has 4.5). Not part of the library: it only reads positions and
 * velocities. */
#ifndef RENDER_SURFACE_H
#define RENDER_SURFACE_H

#include <stddef.h>
#include <stdint.h>

/* An oriented box in world metres: centre, half extents, angle (rad, CCW). */
typedef struct rs_box {
    float cx, cy, hx, hy, angle;
} rs_box;

/* What one frame shows. The world maps to window pixels (GL, y up) by
 * pixel = origin + scale * position; only the view rectangle is drawn. */
typedef struct rs_frame {
    const float *pos, *vel; /* 2 floats per particle */
    uint32_t n;
    float spacing;          /* particle spacing, m: sets the splat size */
    float origin[2], scale; /* world -> pixels */
    int view[4];            /* x, y, w, h in window pixels */
    const rs_box *walls;    /* static level geometry, drawn as stone */
    int n_walls;
    const rs_box *bodies; /* rigid bodies, drawn as crates over the water */
    int n_bodies;
} rs_frame;

typedef struct render_surface render_surface;

/* Compiles the shaders and makes the offscreen targets for a window of
 * width x height pixels, in the current GL context. NULL on failure, with
 * the reason in err. */
render_surface *render_surface_create(int width, int height, char *err, size_t err_len);
void render_surface_destroy(render_surface *rs);

/* Draws the frame into framebuffer 0 (backdrop, water, walls, bodies);
 * returns 0 if GL reported an error. Leaves blending off, the viewport at the
 * whole window and an orthographic pixel projection. */
int render_surface_draw(render_surface *rs, const rs_frame *f);

/* Text in window pixels, top-left corner at (x, y_top) counted from the top,
 * each font pixel `scale` wide (examples/font5x7.h). */
void render_surface_text(const render_surface *rs, int x, int y_top, int scale, const char *s, float r,
                         float g, float b);

#endif
