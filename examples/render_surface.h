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

/* ---- 3D: screen-space fluid (the second half of render_surface.c) -------
 * Van der Laan, Green & Sainz 2009: particles as sphere depth splats, the
 * depth smoothed by a bilateral filter, normals from the smoothed depth,
 * thickness by additive splats, Fresnel-weighted reflection of a sky and
 * refraction of the scene behind, absorbed by the thickness. Everything is
 * given in eye space (camera at the origin looking down -z, y up). */

/* A quad of the level (the tank's floor and walls): 4 eye-space corners in
 * order around it, and each corner's own coordinates in metres (for the
 * pattern). kind 0: floor tiles, 1: stone. */
typedef struct rs_quad3d {
    float eye[4][3];
    float uv[4][2];
    int kind;
} rs_quad3d;

typedef struct rs_frame3d {
    const float *eye; /* 3 floats per particle, eye space */
    const float *vel; /* 3 floats per particle */
    uint32_t n;
    float radius;           /* sphere radius drawn, m */
    float tan_x, tan_y;     /* half-angle tangents of the symmetric frustum */
    float znear, zfar;      /* m */
    int view[4];            /* x, y, w, h in window pixels (GL, y up) */
    const rs_quad3d *quads; /* the level */
    int n_quads;
} rs_frame3d;

typedef struct render_surface3d render_surface3d;

/* Targets for a view of view_w x view_h pixels in a window of width x
 * height; NULL with the reason in err on failure. */
render_surface3d *render_surface3d_create(int width, int height, int view_w, int view_h, char *err,
                                          size_t err_len);
void render_surface3d_destroy(render_surface3d *rs);
/* Draws into framebuffer 0, inside f->view; 0 if GL reported an error. */
int render_surface3d_draw(render_surface3d *rs, const rs_frame3d *f);

#endif
