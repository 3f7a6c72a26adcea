/* SPDX-License-Identifier: MIT */
/* The 2D "surface" style of the examples (render_surface.h). Per frame:
 *
 *  1. splat: every particle is a point sprite added into a half- or
 *     full-resolution float target, RGBA16F: R = sum of w (the field),
 *     G = sum of w * speed, B = sum of w (to be blurred wide: thickness).
 *     w is the poly6 shape (1 - r^2/R^2)^3 of Mueller, Charypar & Gross 2003,
 *     scaled so that a particle lattice at rest sums to about 1.
 *  2. smooth: a separable Gaussian blur, two passes; R and G narrow (half a
 *     spacing: it rounds the lattice's ripples off the surface), B wide
 *     (five spacings: a depth-below-the-surface estimate).
 *  3. composite: a full-screen fragment shader thresholds the field (the
 *     iso-contour of a sum of radial blobs: Blinn 1982, "A generalization of
 *     algebraic surface drawing"), antialiased over one pixel (fwidth). Inside,
 *     the backdrop is sampled displaced along the field's gradient
 *     (refraction-like) and absorbed by Beer-Lambert attenuation exp(-k t)
 *     with t the wide field (the thickness shading of van der Laan, Green &
 *     Sainz 2009, "Screen space fluid rendering with curvature flow", used
 *     here in 2D); a bright rim where the field is just over the threshold,
 *     a Blinn-Phong highlight from a normal built from the gradient.
 *  4. spray and foam: the particles again, as soft points whose vertex shader
 *     reads the smoothed field where they are: isolated ones (field below
 *     the threshold, so not inside the surface) are drawn as droplets, fast
 *     ones near the surface as white foam.
 *  5. walls as stone blocks and bodies as wooden crates (procedural
 *     patterns, no texture files).
 *
 * OpenGL 3.0 / GLSL 1.30 in a compatibility context (fixed-function
 * matrices are used only to leave an orthographic pixel projection behind).
 */
#define GL_GLEXT_PROTOTYPES 1
#include "render_surface.h"

#include "font5x7.h"

#include <GL/gl.h>
#include <GL/glext.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { PROG_SPLAT, PROG_BLUR, PROG_COMPOSITE, PROG_SPRAY, PROG_BOX, PROG_COUNT };

struct render_surface {
    int w, h;   /* window */
    int ds;     /* field downsampling: 1 or 2 */
    int fw, fh; /* field target size */
    GLuint prog[PROG_COUNT];
    GLuint tex[2], fbo[2];
    GLuint vbo;
    float *verts; /* x, y, speed per particle */
    size_t verts_cap;
};

/* ---- shaders ------------------------------------------------------------ */

/* world metres -> window pixels -> clip space */
#define GLSL_MAP                                                                                             \
    "uniform vec2 u_origin; uniform float u_scale; uniform vec2 u_win;\n"                                    \
    "vec4 to_clip(vec2 px) { return vec4(px / u_win * 2.0 - 1.0, 0.0, 1.0); }\n"

static const char *SPLAT_VS =
    "#version 130\n" GLSL_MAP "in vec3 a_p; uniform float u_size; out float v_speed;\n"
    "void main() {\n"
    "  gl_Position = to_clip(u_origin + u_scale * a_p.xy);\n"
    "  gl_PointSize = u_size; v_speed = a_p.z;\n"
    "}\n";
static const char *SPLAT_FS = "#version 130\n"
                              "in float v_speed; uniform float u_norm;\n"
                              "void main() {\n"
                              "  vec2 d = gl_PointCoord * 2.0 - 1.0; float r2 = dot(d, d);\n"
                              "  if (r2 >= 1.0) discard;\n"
                              "  float q = 1.0 - r2; float w = u_norm * q * q * q; /* poly6 shape */\n"
                              "  gl_FragColor = vec4(w, w * v_speed, w, 0.0);\n"
                              "}\n";

static const char *QUAD_VS = "#version 130\n"
                             "in vec2 a_px; uniform vec2 u_win;\n"
                             "void main() { gl_Position = vec4(a_px / u_win * 2.0 - 1.0, 0.0, 1.0); }\n";

/* 9 taps, Gaussian weights exp(-i^2 / 8) (sigma = 2 taps); R, G step
 * u_step_n, B step u_step_w (texels, along u_dir) */
static const char *BLUR_FS = "#version 130\n"
                             "uniform sampler2D u_tex; uniform vec2 u_texel; uniform vec2 u_dir;\n"
                             "uniform float u_step_n, u_step_w;\n"
                             "void main() {\n"
                             "  vec2 uv = gl_FragCoord.xy * u_texel;\n"
                             "  vec3 acc = vec3(0.0); float wsum = 0.0;\n"
                             "  for (int i = -4; i <= 4; ++i) {\n"
                             "    float g = exp(-float(i * i) / 8.0);\n"
                             "    vec2 n = uv + u_dir * u_texel * (float(i) * u_step_n);\n"
                             "    vec2 o = uv + u_dir * u_texel * (float(i) * u_step_w);\n"
                             "    acc.rg += g * texture(u_tex, n).rg;\n"
                             "    acc.b += g * texture(u_tex, o).b;\n"
                             "    wsum += g;\n"
                             "  }\n"
                             "  gl_FragColor = vec4(acc / wsum, 0.0);\n"
                             "}\n";

/* the backdrop: a dusk gradient and faint tiles (they show the refraction) */
#define GLSL_BACKDROP                                                                                        \
    "vec3 backdrop(vec2 px) {\n"                                                                             \
    "  float t = clamp(px.y / u_win.y, 0.0, 1.0);\n"                                                         \
    "  vec3 c = mix(vec3(0.13, 0.15, 0.20), vec3(0.05, 0.06, 0.11), t);\n"                                   \
    "  vec2 g = abs(fract(px / u_tile) - 0.5);\n"                                                            \
    "  float line = 1.0 - smoothstep(0.46, 0.5, max(g.x, g.y));\n"                                           \
    "  return c * (0.82 + 0.18 * line);\n"                                                                   \
    "}\n"

static const char *COMPOSITE_FS =
    "#version 130\n"
    "uniform sampler2D u_field; uniform vec2 u_win; uniform vec2 u_ftexel; uniform float u_thr;\n"
    "uniform float u_tile; uniform float u_refract;\n" GLSL_BACKDROP "void main() {\n"
    "  vec2 px = gl_FragCoord.xy; vec2 uv = px / u_win;\n"
    "  vec4 f = texture(u_field, uv);\n"
    "  vec3 bg = backdrop(px);\n"
    "  float aa = max(fwidth(f.r), 1e-4);\n"
    "  float inside = smoothstep(u_thr - aa, u_thr + aa, f.r);\n"
    "  if (inside <= 0.0) { gl_FragColor = vec4(bg, 1.0); return; }\n"
    "  float fx = texture(u_field, uv + vec2(u_ftexel.x, 0.0)).r - texture(u_field, uv - vec2(u_ftexel.x, "
    "0.0)).r;\n"
    "  float fy = texture(u_field, uv + vec2(0.0, u_ftexel.y)).r - texture(u_field, uv - vec2(0.0, "
    "u_ftexel.y)).r;\n"
    "  vec2 grad = vec2(fx, fy);\n"
    "  /* refraction-like: the backdrop seen displaced toward the inside */\n"
    "  vec3 seen = backdrop(px + u_refract * grad / (length(grad) + 0.05) * clamp(length(grad) * 4.0, 0.0, "
    "1.0));\n"
    "  float t = max(f.b, 0.0);                    /* thickness: the wide field */\n"
    "  float absorb = exp(-1.8 * t);               /* Beer-Lambert */\n"
    "  vec3 deep = vec3(0.02, 0.22, 0.58), shallow = vec3(0.16, 0.58, 0.92);\n"
    "  vec3 col = mix(deep, shallow + 0.35 * seen, absorb);\n"
    "  /* fast water is aerated: a little lighter */\n"
    "  float speed = f.g / max(f.r, 1e-4);\n"
    "  col = mix(col, vec3(0.55, 0.80, 1.0), 0.30 * smoothstep(2.0, 4.5, speed));\n"
    "  /* rim: where the field is just over the threshold */\n"
    "  float rim = 1.0 - smoothstep(u_thr, u_thr + 0.22, f.r);\n"
    "  col = mix(col, vec3(0.62, 0.90, 1.0), 0.85 * rim);\n"
    "  /* Blinn-Phong highlight, normal from the gradient, light from the upper left */\n"
    "  vec3 n = normalize(vec3(-grad * 6.0, 1.0));\n"
    "  vec3 hv = normalize(vec3(-0.45, 0.55, 1.0) + vec3(0.0, 0.0, 1.0));\n"
    "  col += vec3(0.30, 0.35, 0.38) * pow(max(dot(n, hv), 0.0), 60.0) * (1.0 - 0.7 * inside * (1.0 - "
    "rim));\n"
    "  col = min(col, vec3(0.80, 0.96, 1.0));\n"
    "  gl_FragColor = vec4(mix(bg, col, inside), 1.0);\n"
    "}\n";

static const char *SPRAY_VS =
    "#version 130\n" GLSL_MAP "in vec3 a_p; uniform sampler2D u_field; uniform float u_size, u_thr;\n"
    "out vec4 v_col;\n"
    "void main() {\n"
    "  vec2 px = u_origin + u_scale * a_p.xy;\n"
    "  vec4 f = textureLod(u_field, px / u_win, 0.0);\n"
    "  float isolated = 1.0 - smoothstep(0.7 * u_thr, 1.05 * u_thr, f.r);\n"
    "  float fast = smoothstep(2.2, 4.0, a_p.z) * (1.0 - smoothstep(0.55, 0.95, f.b));\n"
    "  vec3 drop = vec3(0.30, 0.66, 0.98), foam = vec3(0.86, 0.95, 1.0);\n"
    "  /* droplets small and opaque; foam wide and faint, so that it adds up to a haze */\n"
    "  bool is_foam = fast > 0.3 && isolated < 0.5; /* over the backdrop a haze reads as smoke */\n"
    "  float a = is_foam ? 0.30 * fast : 0.95 * isolated;\n"
    "  v_col = vec4(is_foam ? foam : drop, a);\n"
    "  gl_Position = a > 0.02 ? to_clip(px) : vec4(2.0, 2.0, 2.0, 1.0);\n"
    "  gl_PointSize = is_foam ? 2.0 * u_size : u_size;\n"
    "}\n";
static const char *SPRAY_FS = "#version 130\n"
                              "in vec4 v_col;\n"
                              "void main() {\n"
                              "  vec2 d = gl_PointCoord * 2.0 - 1.0; float r2 = dot(d, d);\n"
                              "  if (r2 >= 1.0) discard;\n"
                              "  gl_FragColor = vec4(v_col.rgb, v_col.a * (1.0 - r2 * r2));\n"
                              "}\n";

/* boxes: a_q = (x, y) window pixels, (u, v) the box's own coordinates in
 * metres from its centre; u_half the half extents (m). Stone: blocks in
 * staggered courses; crate: planks, a frame and a diagonal brace. */
static const char *BOX_VS = "#version 130\n"
                            "in vec4 a_q; uniform vec2 u_win; out vec2 v_uv; out vec2 v_px;\n"
                            "void main() { v_uv = a_q.zw; v_px = a_q.xy;\n"
                            "  gl_Position = vec4(a_q.xy / u_win * 2.0 - 1.0, 0.0, 1.0); }\n";
static const char *BOX_FS =
    "#version 130\n"
    "in vec2 v_uv; in vec2 v_px; uniform int u_mode; uniform vec2 u_half; uniform float u_block, u_pxm;\n"
    "uniform sampler2D u_field; uniform vec2 u_win;\n"
    "float hash(vec2 p) { return fract(sin(dot(p, vec2(127.1, 311.7))) * 43758.5453); }\n"
    "void main() {\n"
    "  if (u_mode == 0) {\n"
    "    vec2 b = vec2(2.0 * u_block, u_block);\n"
    "    vec2 sp = (v_uv + u_half) * u_pxm; /* the block's own pixels: courses follow a tilt */\n"
    "    float row = floor(sp.y / b.y);\n"
    "    vec2 q = vec2(sp.x / b.x + 0.5 * mod(row, 2.0), sp.y / b.y);\n"
    "    vec2 cell = floor(q), fq = fract(q);\n"
    "    float grey = 0.44 + 0.14 * hash(cell) + 0.03 * hash(floor(sp / 2.0));\n"
    "    vec2 e = min(fq, 1.0 - fq) * b;\n"
    "    float mortar = 1.0 - smoothstep(0.6, 1.6, min(e.x, e.y));\n"
    "    float bevel = smoothstep(0.0, 3.0, (1.0 - fq.y) * b.y) * 0.06;\n"
    "    grey += bevel - 0.03;\n"
    "    vec3 c = mix(vec3(grey, grey, grey * 1.02), vec3(0.17, 0.17, 0.18), mortar);\n"
    "    gl_FragColor = vec4(c, 1.0);\n"
    "  } else {\n"
    "    vec2 a = abs(v_uv) / u_half;             /* 0 centre .. 1 edge */\n"
    "    float border = 1.0 - 0.22 * min(1.0, 0.05 / min(u_half.x, u_half.y));\n"
    "    float plank = fract(v_uv.y / (0.5 * u_half.y) + 0.5);\n"
    "    float grain = 0.04 * sin(v_uv.x * 160.0 + 7.0 * hash(vec2(floor(v_uv.y / (0.5 * u_half.y)), "
    "0.0)));\n"
    "    vec3 wood = vec3(0.82, 0.62, 0.33) * (0.94 + grain);\n"
    "    vec3 c = wood * (1.0 - 0.25 * (1.0 - smoothstep(0.0, 0.08, min(plank, 1.0 - plank))));\n"
    "    vec2 nuv = v_uv / u_half;\n"
    "    float brace = abs(nuv.x * u_half.x - nuv.y * u_half.y) / length(u_half);\n"
    "    if (brace < 0.10 * min(u_half.x, u_half.y) / length(u_half) * 2.0) c = vec3(0.74, 0.54, 0.27);\n"
    "    if (max(a.x, a.y) > border) c = vec3(0.55, 0.37, 0.18);\n"
    "    /* under water: seen through it. The fluid leaves the crate's own area\n"
    "     * empty, so the wide field (B) is what says it is surrounded */\n"
    "    float f = texture(u_field, v_px / u_win).b;\n"
    "    float wet = smoothstep(0.30, 0.60, f);\n"
    "    c = mix(c, c * vec3(0.35, 0.60, 0.90) + vec3(0.0, 0.05, 0.16), 0.75 * wet);\n"
    "    gl_FragColor = vec4(c, 1.0);\n"
    "  }\n"
    "}\n";

static GLuint compile(GLenum type, const char *src, const char *what, char *err, size_t err_len)
{
    GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &src, NULL);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[1024] = "";
        glGetShaderInfoLog(s, sizeof log, NULL, log);
        snprintf(err, err_len, "%s shader: %s", what, log);
        glDeleteShader(s);
        return 0;
    }
    return s;
}

static GLuint link(const char *vs_src, const char *fs_src, const char *attr, const char *what, char *err,
                   size_t err_len)
{
    GLuint vs = compile(GL_VERTEX_SHADER, vs_src, what, err, err_len);
    if (!vs) return 0;
    GLuint fs = compile(GL_FRAGMENT_SHADER, fs_src, what, err, err_len);
    if (!fs) {
        glDeleteShader(vs);
        return 0;
    }
    GLuint p = glCreateProgram();
    glAttachShader(p, vs);
    glAttachShader(p, fs);
    glBindAttribLocation(p, 0, attr);
    glLinkProgram(p);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint ok = 0;
    glGetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[1024] = "";
        glGetProgramInfoLog(p, sizeof log, NULL, log);
        snprintf(err, err_len, "%s program: %s", what, log);
        glDeleteProgram(p);
        return 0;
    }
    return p;
}

static GLint loc(GLuint p, const char *name) { return glGetUniformLocation(p, name); }

/* ---- create / destroy --------------------------------------------------- */

/* Whether the context runs GLSL 1.30 (both styles' shaders need it); if not,
 * says so in err. */
static int glsl_130(char *err, size_t err_len)
{
    const char *ver = (const char *)glGetString(GL_SHADING_LANGUAGE_VERSION);
    if (ver && atof(ver) >= 1.295) return 1;
    snprintf(err, err_len, "GLSL 1.30 needed, the context has %s", ver ? ver : "none");
    return 0;
}

render_surface *render_surface_create(int width, int height, char *err, size_t err_len)
{
    if (width < 1 || height < 1) {
        snprintf(err, err_len, "bad window size %dx%d", width, height);
        return NULL;
    }
    if (!glsl_130(err, err_len)) return NULL;
    render_surface *rs = (render_surface *)calloc(1, sizeof *rs);
    if (!rs) {
        snprintf(err, err_len, "out of memory");
        return NULL;
    }
    rs->w = width;
    rs->h = height;
    rs->ds = (width >= 320 && height >= 240) ? 2 : 1;
    rs->fw = (width + rs->ds - 1) / rs->ds;
    rs->fh = (height + rs->ds - 1) / rs->ds;
    rs->prog[PROG_SPLAT] = link(SPLAT_VS, SPLAT_FS, "a_p", "splat", err, err_len);
    rs->prog[PROG_BLUR] = rs->prog[0] ? link(QUAD_VS, BLUR_FS, "a_px", "blur", err, err_len) : 0;
    rs->prog[PROG_COMPOSITE] =
        rs->prog[1] ? link(QUAD_VS, COMPOSITE_FS, "a_px", "composite", err, err_len) : 0;
    rs->prog[PROG_SPRAY] = rs->prog[2] ? link(SPRAY_VS, SPRAY_FS, "a_p", "spray", err, err_len) : 0;
    rs->prog[PROG_BOX] = rs->prog[3] ? link(BOX_VS, BOX_FS, "a_q", "box", err, err_len) : 0;
    if (!rs->prog[PROG_BOX]) {
        render_surface_destroy(rs);
        return NULL;
    }
    glGenTextures(2, rs->tex);
    glGenFramebuffers(2, rs->fbo);
    for (int i = 0; i < 2; ++i) {
        glBindTexture(GL_TEXTURE_2D, rs->tex[i]);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA16F, rs->fw, rs->fh, 0, GL_RGBA, GL_FLOAT, NULL);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
        glBindFramebuffer(GL_FRAMEBUFFER, rs->fbo[i]);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, rs->tex[i], 0);
        if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
            snprintf(err, err_len, "float render target (RGBA16F) not supported");
            glBindFramebuffer(GL_FRAMEBUFFER, 0);
            render_surface_destroy(rs);
            return NULL;
        }
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glBindTexture(GL_TEXTURE_2D, 0);
    glGenBuffers(1, &rs->vbo);
    if (glGetError() != GL_NO_ERROR) {
        snprintf(err, err_len, "GL error while making the render targets");
        render_surface_destroy(rs);
        return NULL;
    }
    return rs;
}

void render_surface_destroy(render_surface *rs)
{
    if (!rs) return;
    for (int i = 0; i < PROG_COUNT; ++i)
        if (rs->prog[i]) glDeleteProgram(rs->prog[i]);
    if (rs->fbo[0]) glDeleteFramebuffers(2, rs->fbo);
    if (rs->tex[0]) glDeleteTextures(2, rs->tex);
    if (rs->vbo) glDeleteBuffers(1, &rs->vbo);
    free(rs->verts);
    free(rs);
}

/* ---- drawing ------------------------------------------------------------ */

static void set_map(GLuint p, const render_surface *rs, const rs_frame *f)
{
    glUniform2f(loc(p, "u_origin"), f->origin[0], f->origin[1]);
    glUniform1f(loc(p, "u_scale"), f->scale);
    glUniform2f(loc(p, "u_win"), (float)rs->w, (float)rs->h);
}

/* a rectangle in window pixels through attribute 0 (client array) */
static void draw_rect(float x0, float y0, float x1, float y1)
{
    const float q[8] = {x0, y0, x1, y0, x0, y1, x1, y1};
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 0, q);
    glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
    glDisableVertexAttribArray(0);
}

static void draw_boxes(const render_surface *rs, const rs_frame *f, const rs_box *b, int n, int mode)
{
    GLuint p = rs->prog[PROG_BOX];
    glUseProgram(p);
    glUniform2f(loc(p, "u_win"), (float)rs->w, (float)rs->h);
    glUniform1i(loc(p, "u_field"), 0);
    glUniform1i(loc(p, "u_mode"), mode);
    glUniform1f(loc(p, "u_pxm"), f->scale);
    /* stone courses: a third of the thinnest wall, at least 6 px */
    float block = 1e30f;
    for (int i = 0; i < n; ++i) {
        float t = 2.0f * (b[i].hx < b[i].hy ? b[i].hx : b[i].hy) * f->scale / 2.0f;
        if (t < block) block = t;
    }
    glUniform1f(loc(p, "u_block"), block < 6.0f ? 6.0f : block);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    glEnableVertexAttribArray(0);
    for (int i = 0; i < n; ++i) {
        const float c = cosf(b[i].angle), s = sinf(b[i].angle);
        const float lu[4] = {-b[i].hx, b[i].hx, -b[i].hx, b[i].hx},
                    lv[4] = {-b[i].hy, -b[i].hy, b[i].hy, b[i].hy};
        float q[16];
        for (int k = 0; k < 4; ++k) {
            float wx = b[i].cx + c * lu[k] - s * lv[k], wy = b[i].cy + s * lu[k] + c * lv[k];
            q[4 * k + 0] = f->origin[0] + f->scale * wx;
            q[4 * k + 1] = f->origin[1] + f->scale * wy;
            q[4 * k + 2] = lu[k];
            q[4 * k + 3] = lv[k];
        }
        glUniform2f(loc(p, "u_half"), b[i].hx, b[i].hy);
        glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, 0, q);
        glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
    }
    glDisableVertexAttribArray(0);
}

int render_surface_draw(render_surface *rs, const rs_frame *f)
{
    if (!rs || !f || (f->n && (!f->pos || !f->vel)) || !(f->scale > 0.0f) || !(f->spacing > 0.0f)) return 0;
    /* the particles as (x, y, speed) */
    if (f->n > rs->verts_cap) {
        float *v = (float *)realloc(rs->verts, sizeof(float) * 3 * (size_t)f->n);
        if (!v) return 0;
        rs->verts = v;
        rs->verts_cap = f->n;
    }
    for (uint32_t i = 0; i < f->n; ++i) {
        float vx = f->vel[2 * i], vy = f->vel[2 * i + 1];
        rs->verts[3 * i] = f->pos[2 * i];
        rs->verts[3 * i + 1] = f->pos[2 * i + 1];
        rs->verts[3 * i + 2] = sqrtf(vx * vx + vy * vy);
    }
    glBindBuffer(GL_ARRAY_BUFFER, rs->vbo);
    glBufferData(GL_ARRAY_BUFFER, (GLsizeiptr)(sizeof(float) * 3 * (size_t)f->n), rs->verts, GL_STREAM_DRAW);

    const float dx_px = f->spacing * f->scale; /* one spacing in window pixels */
    const float dx_t = dx_px / (float)rs->ds;  /* ... in field texels */
    float radius_t = 2.0f * dx_t;              /* splat radius, texels */
    if (radius_t < 1.5f) radius_t = 1.5f;
    /* sum over a lattice of spacing dx of (1 - r^2/R^2)^3 = pi R^2 / (4 dx^2) */
    const float norm = 4.0f * dx_t * dx_t / (3.14159265f * radius_t * radius_t);
    const float thr = 0.42f;

    glDisable(GL_DEPTH_TEST);
    glEnable(GL_PROGRAM_POINT_SIZE);
    glEnable(GL_POINT_SPRITE);

    /* 1. splat */
    glBindFramebuffer(GL_FRAMEBUFFER, rs->fbo[0]);
    glViewport(0, 0, rs->fw, rs->fh);
    glClearColor(0, 0, 0, 0);
    glClear(GL_COLOR_BUFFER_BIT);
    glEnable(GL_BLEND);
    glBlendFunc(GL_ONE, GL_ONE);
    GLuint p = rs->prog[PROG_SPLAT];
    glUseProgram(p);
    set_map(p, rs, f);
    glUniform1f(loc(p, "u_size"), 2.0f * radius_t);
    glUniform1f(loc(p, "u_norm"), norm);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, (const void *)0);
    glDrawArrays(GL_POINTS, 0, (GLsizei)f->n);
    glDisableVertexAttribArray(0);
    glDisable(GL_BLEND);

    /* 2. smooth: horizontal 0 -> 1, vertical 1 -> 0 */
    p = rs->prog[PROG_BLUR];
    glUseProgram(p);
    glUniform2f(loc(p, "u_win"), (float)rs->fw, (float)rs->fh);
    glUniform2f(loc(p, "u_texel"), 1.0f / (float)rs->fw, 1.0f / (float)rs->fh);
    glUniform1i(loc(p, "u_tex"), 0);
    /* sigma = 2 taps: narrow 0.5 dx, wide 5 dx */
    glUniform1f(loc(p, "u_step_n"), 0.25f * dx_t > 0.5f ? 0.25f * dx_t : 0.5f);
    glUniform1f(loc(p, "u_step_w"), 2.5f * dx_t > 1.0f ? 2.5f * dx_t : 1.0f);
    glActiveTexture(GL_TEXTURE0);
    for (int pass = 0; pass < 2; ++pass) {
        glBindFramebuffer(GL_FRAMEBUFFER, rs->fbo[1 - pass]);
        glBindTexture(GL_TEXTURE_2D, rs->tex[pass]);
        glUniform2f(loc(p, "u_dir"), pass == 0 ? 1.0f : 0.0f, pass == 0 ? 0.0f : 1.0f);
        draw_rect(0, 0, (float)rs->fw, (float)rs->fh);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, rs->w, rs->h);
    glBindTexture(GL_TEXTURE_2D, rs->tex[0]);

    /* 3. composite, in the view only */
    glEnable(GL_SCISSOR_TEST);
    glScissor(f->view[0], f->view[1], f->view[2], f->view[3]);
    p = rs->prog[PROG_COMPOSITE];
    glUseProgram(p);
    glUniform2f(loc(p, "u_win"), (float)rs->w, (float)rs->h);
    glUniform2f(loc(p, "u_ftexel"), 1.0f / (float)rs->fw, 1.0f / (float)rs->fh);
    glUniform1i(loc(p, "u_field"), 0);
    glUniform1f(loc(p, "u_thr"), thr);
    float tile = 10.0f * dx_px;
    glUniform1f(loc(p, "u_tile"), tile < 24.0f ? 24.0f : tile);
    glUniform1f(loc(p, "u_refract"), 0.8f * dx_px + 1.0f);
    draw_rect((float)f->view[0], (float)f->view[1], (float)(f->view[0] + f->view[2]),
              (float)(f->view[1] + f->view[3]));

    /* 4. spray and foam */
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    p = rs->prog[PROG_SPRAY];
    glUseProgram(p);
    set_map(p, rs, f);
    glUniform1i(loc(p, "u_field"), 0);
    glUniform1f(loc(p, "u_thr"), thr);
    float dot = 1.5f * dx_px;
    glUniform1f(loc(p, "u_size"), dot < 2.5f ? 2.5f : dot);
    glBindBuffer(GL_ARRAY_BUFFER, rs->vbo);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, (const void *)0);
    glDrawArrays(GL_POINTS, 0, (GLsizei)f->n);
    glDisableVertexAttribArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    glDisable(GL_BLEND);

    /* 5. level and crates */
    draw_boxes(rs, f, f->walls, f->n_walls, 0);
    draw_boxes(rs, f, f->bodies, f->n_bodies, 1);
    glDisable(GL_SCISSOR_TEST);

    glUseProgram(0);
    glBindTexture(GL_TEXTURE_2D, 0);
    glDisable(GL_PROGRAM_POINT_SIZE);
    glDisable(GL_POINT_SPRITE);
    glMatrixMode(GL_PROJECTION);
    glLoadIdentity();
    glOrtho(0.0, (double)rs->w, 0.0, (double)rs->h, -1.0, 1.0);
    glMatrixMode(GL_MODELVIEW);
    glLoadIdentity();
    return glGetError() == GL_NO_ERROR;
}

void render_surface_text(const render_surface *rs, int x, int y_top, int scale, const char *s, float r,
                         float g, float b)
{
    if (!rs || !s) return;
    glUseProgram(0);
    glColor3f(r, g, b);
    glBegin(GL_QUADS);
    for (; *s; ++s, x += 6 * scale) {
        const unsigned char *rows = glyph_rows(*s);
        if (!rows) continue;
        for (int row = 0; row < 7; ++row)
            for (int col = 0; col < 5; ++col)
                if (rows[row] & (0x10 >> col)) {
                    float x0 = (float)(x + col * scale), y1 = (float)(rs->h - (y_top + row * scale));
                    float x1 = x0 + (float)scale, y0 = y1 - (float)scale;
                    glVertex2f(x0, y0);
                    glVertex2f(x1, y0);
                    glVertex2f(x1, y1);
                    glVertex2f(x0, y1);
                }
    }
    glEnd();
}

/* ---- 3D: screen-space fluid --------------------------------------------- */
/* Van der Laan, Green & Sainz 2009, "Screen space fluid rendering with
 * curvature flow" (I3D), with the separable bilateral depth filter of
 * Green 2010, "Screen space fluid rendering for games" (GDC) in place of
 * curvature flow:
 *  1. the level (floor tiles, stone walls) into a scene target: colour and
 *     eye distance;
 *  2. each particle as a sphere impostor (a point sprite writing the
 *     sphere's depth), the nearest distance kept;
 *  3. the same sprites added up as chords through each sphere: thickness;
 *  4. the distance smoothed by a bilateral filter, along x then y, twice;
 *  5. a full-view pass: eye positions rebuilt from the smoothed distance,
 *     normals from their differences (the smaller one-sided difference, as
 *     the paper does, so edges do not bend), Schlick's Fresnel term mixing a
 *     sky reflection with the scene behind, displaced along the normal and
 *     absorbed by exp(-k t) per colour channel (Beer-Lambert), and a
 *     Blinn-Phong highlight;
 *  6. spray: particles whose thickness is about one sphere's (alone in
 *     their line of sight) and not behind the smoothed surface, drawn again
 *     as light, soft droplets (a lone sphere through the composite is a dark
 *     speck of absorbed backdrop). */

enum { P3_SCENE, P3_DEPTH, P3_THICK, P3_SMOOTH, P3_COMPOSITE, P3_SPRAY, P3_COUNT };

struct render_surface3d {
    int w, h, vw, vh;
    GLuint prog[P3_COUNT];
    GLuint tex_scene, tex_d[2], tex_thick;
    GLuint fbo_scene, fbo_d[2], fbo_thick;
    GLuint rb_scene, rb_d;
    GLuint vbo;
};

#define GLSL_PROJ                                                                                            \
    "uniform vec4 u_proj; /* 1 / tan_x, 1 / tan_y, A, B */\n"                                                \
    "vec4 project(vec3 e) { return vec4(e.x * u_proj.x, e.y * u_proj.y, u_proj.z * e.z + u_proj.w, -e.z); "  \
    "}\n"

static const char *SCENE3_VS =
    "#version 130\n" GLSL_PROJ "in vec3 a_e; in vec2 a_uv; out vec3 v_e; out vec2 v_uv;\n"
    "void main() { v_e = a_e; v_uv = a_uv; gl_Position = project(a_e); }\n";
static const char *SCENE3_FS =
    "#version 130\n"
    "in vec3 v_e; in vec2 v_uv; uniform int u_kind;\n"
    "float hash(vec2 p) { return fract(sin(dot(p, vec2(127.1, 311.7))) * 43758.5453); }\n"
    "void main() {\n"
    "  vec3 n = normalize(cross(dFdx(v_e), dFdy(v_e)));\n"
    "  if (dot(n, v_e) > 0.0) n = -n;\n"
    "  float lit = 0.45 + 0.55 * max(dot(n, normalize(vec3(0.35, 0.85, 0.4))), 0.0);\n"
    "  vec3 c;\n"
    "  if (u_kind == 0) { /* floor tiles, 0.1 m */\n"
    "    vec2 q = v_uv / 0.1; vec2 f = fract(q);\n"
    "    float chk = mod(floor(q.x) + floor(q.y), 2.0);\n"
    "    float grout = 1.0 - smoothstep(0.0, 0.06, min(min(f.x, 1.0 - f.x), min(f.y, 1.0 - f.y)));\n"
    "    c = mix(vec3(0.62, 0.60, 0.55), vec3(0.70, 0.68, 0.62), chk) * (1.0 - 0.45 * grout);\n"
    "  } else { /* stone: 0.1 x 0.05 m blocks in staggered courses */\n"
    "    float row = floor(v_uv.y / 0.05);\n"
    "    vec2 q = vec2(v_uv.x / 0.1 + 0.5 * mod(row, 2.0), v_uv.y / 0.05); vec2 f = fract(q);\n"
    "    float mortar = 1.0 - smoothstep(0.0, 0.08, min(min(f.x, 1.0 - f.x) * 2.0, min(f.y, 1.0 - f.y)));\n"
    "    float g = 0.46 + 0.12 * hash(floor(q));\n"
    "    c = mix(vec3(g, g, g * 1.02), vec3(0.18), mortar);\n"
    "  }\n"
    "  gl_FragColor = vec4(c * lit, -v_e.z);\n"
    "}\n";

static const char *SPHERE3_VS =
    "#version 130\n" GLSL_PROJ "in vec3 a_e; uniform float u_r, u_ppx; out vec3 v_c;\n"
    "void main() { v_c = a_e; gl_Position = project(a_e);\n"
    "  gl_PointSize = 2.0 * u_r * u_ppx / max(-a_e.z, 1e-3); }\n";
/* depth: the sphere's front surface; thickness: its chord */
static const char *SPHERE3_DEPTH_FS = "#version 130\n" GLSL_PROJ "in vec3 v_c; uniform float u_r;\n"
                                      "void main() {\n"
                                      "  vec2 d = gl_PointCoord * 2.0 - 1.0; d.y = -d.y;\n"
                                      "  float r2 = dot(d, d); if (r2 >= 1.0) discard;\n"
                                      "  vec3 p = v_c + vec3(d, sqrt(1.0 - r2)) * u_r;\n"
                                      "  vec4 c = project(p);\n"
                                      "  gl_FragDepth = 0.5 * c.z / c.w + 0.5;\n"
                                      "  gl_FragColor = vec4(-p.z, 0.0, 0.0, 0.0);\n"
                                      "}\n";
static const char *SPHERE3_THICK_FS = "#version 130\n"
                                      "in vec3 v_c; uniform float u_r;\n"
                                      "void main() {\n"
                                      "  vec2 d = gl_PointCoord * 2.0 - 1.0;\n"
                                      "  float r2 = dot(d, d); if (r2 >= 1.0) discard;\n"
                                      "  gl_FragColor = vec4(2.0 * sqrt(1.0 - r2) * u_r, 0.0, 0.0, 0.0);\n"
                                      "}\n";

/* separable bilateral filter on the distance; 0 = no fluid, left alone */
static const char *SMOOTH3_FS =
    "#version 130\n"
    "uniform sampler2D u_tex; uniform vec2 u_texel, u_dir; uniform float u_step, u_sigma_d;\n"
    "void main() {\n"
    "  vec2 uv = gl_FragCoord.xy * u_texel;\n"
    "  float d0 = texture(u_tex, uv).r;\n"
    "  if (d0 <= 0.0) { gl_FragColor = vec4(0.0); return; }\n"
    "  float acc = 0.0, ws = 0.0;\n"
    "  for (int i = -8; i <= 8; ++i) {\n"
    "    float d = texture(u_tex, uv + u_dir * u_texel * (float(i) * u_step)).r;\n"
    "    if (d <= 0.0) continue;\n"
    "    float dd = (d - d0) / u_sigma_d;\n"
    "    float w = exp(-float(i * i) / 24.0 - dd * dd);\n"
    "    acc += d * w; ws += w;\n"
    "  }\n"
    "  gl_FragColor = vec4(acc / ws, 0.0, 0.0, 0.0);\n"
    "}\n";

static const char *COMPOSITE3_FS =
    "#version 130\n"
    "uniform sampler2D u_depth, u_thick, u_scene; uniform vec4 u_view; uniform vec2 u_texel, u_tan;\n"
    "vec3 eye_at(vec2 uv, float d) { return vec3((uv * 2.0 - 1.0) * u_tan * d, -d); }\n"
    "vec3 sky(vec3 r) {\n"
    "  float t = r.y;\n"
    "  return t > 0.0 ? mix(vec3(0.62, 0.72, 0.82), vec3(0.16, 0.32, 0.62), sqrt(t)) : vec3(0.16, 0.16, "
    "0.18);\n"
    "}\n"
    "void main() {\n"
    "  vec2 uv = (gl_FragCoord.xy - u_view.xy) / u_view.zw;\n"
    "  vec4 sc = texture(u_scene, uv);\n"
    "  float d = texture(u_depth, uv).r;\n"
    "  if (d <= 0.0 || sc.a < d - 0.01) { gl_FragColor = vec4(sc.rgb, 1.0); return; }\n"
    "  vec3 p = eye_at(uv, d);\n"
    "  /* one-sided differences, the smaller in depth (no fluid: the other side) */\n"
    "  float dxp = texture(u_depth, uv + vec2(u_texel.x, 0.0)).r, dxm = texture(u_depth, uv - "
    "vec2(u_texel.x, "
    "0.0)).r;\n"
    "  float dyp = texture(u_depth, uv + vec2(0.0, u_texel.y)).r, dym = texture(u_depth, uv - vec2(0.0, "
    "u_texel.y)).r;\n"
    "  vec3 ex1 = dxp > 0.0 ? eye_at(uv + vec2(u_texel.x, 0.0), dxp) - p : vec3(1e9);\n"
    "  vec3 ex2 = dxm > 0.0 ? p - eye_at(uv - vec2(u_texel.x, 0.0), dxm) : vec3(1e9);\n"
    "  vec3 ey1 = dyp > 0.0 ? eye_at(uv + vec2(0.0, u_texel.y), dyp) - p : vec3(1e9);\n"
    "  vec3 ey2 = dym > 0.0 ? p - eye_at(uv - vec2(0.0, u_texel.y), dym) : vec3(1e9);\n"
    "  vec3 ex = abs(ex1.z) < abs(ex2.z) ? ex1 : ex2, ey = abs(ey1.z) < abs(ey2.z) ? ey1 : ey2;\n"
    "  vec3 n = (ex.x > 1e8 || ey.x > 1e8) ? vec3(0.0, 0.0, 1.0) : normalize(cross(ex, ey));\n"
    "  vec3 v = normalize(-p);\n"
    "  if (dot(n, v) < 0.0) n = -n;\n"
    "  float t = texture(u_thick, uv).r;\n"
    "  float fres = 0.02 + 0.98 * pow(1.0 - max(dot(n, v), 0.0), 5.0); /* Schlick, water's F0 */\n"
    "  vec3 behind = texture(u_scene, clamp(uv + n.xy * 0.025, 0.0, 1.0)).rgb;\n"
    "  vec3 trans = exp(-vec3(14.0, 5.0, 2.0) * t); /* Beer-Lambert per channel, 1/m */\n"
    "  vec3 refr = behind * trans + vec3(0.03, 0.22, 0.52) * (1.0 - trans);\n"
    "  vec3 refl = sky(reflect(-v, n));\n"
    "  vec3 h = normalize(normalize(vec3(0.35, 0.85, 0.4)) + v);\n"
    "  vec3 col = mix(refr, refl, fres) + vec3(0.9) * pow(max(dot(n, h), 0.0), 90.0);\n"
    "  gl_FragColor = vec4(col, 1.0);\n"
    "}\n";

static const char *SPRAY3_VS =
    "#version 130\n" GLSL_PROJ
    "in vec3 a_e; uniform sampler2D u_depth, u_thick; uniform float u_r, u_ppx; out float v_a;\n"
    "void main() {\n"
    "  vec4 c = project(a_e); vec2 uv = c.xy / c.w * 0.5 + 0.5;\n"
    "  float t = textureLod(u_thick, uv, 0.0).r, d = textureLod(u_depth, uv, 0.0).r;\n"
    "  float alone = 1.0 - smoothstep(2.05 * u_r, 2.6 * u_r, t);\n"
    "  float front = d <= 0.0 || -a_e.z < d + 2.0 * u_r ? 1.0 : 0.0;\n"
    "  v_a = alone * front;\n"
    "  gl_Position = v_a > 0.02 ? c : vec4(2.0, 2.0, 2.0, 1.0);\n"
    "  gl_PointSize = 1.5 * u_r * u_ppx / max(-a_e.z, 1e-3); /* a droplet, smaller than its sphere */\n"
    "}\n";
static const char *SPRAY3_FS = "#version 130\n"
                               "in float v_a;\n"
                               "void main() {\n"
                               "  vec2 d = gl_PointCoord * 2.0 - 1.0; float r2 = dot(d, d);\n"
                               "  if (r2 >= 1.0) discard;\n"
                               "  gl_FragColor = vec4(0.72, 0.86, 1.0, 0.7 * v_a * (1.0 - r2 * r2));\n"
                               "}\n";

static GLuint link2(const char *vs_src, const char *fs_src, const char *a0, const char *a1, const char *what,
                    char *err, size_t err_len)
{
    GLuint vs = compile(GL_VERTEX_SHADER, vs_src, what, err, err_len);
    if (!vs) return 0;
    GLuint fs = compile(GL_FRAGMENT_SHADER, fs_src, what, err, err_len);
    if (!fs) {
        glDeleteShader(vs);
        return 0;
    }
    GLuint p = glCreateProgram();
    glAttachShader(p, vs);
    glAttachShader(p, fs);
    glBindAttribLocation(p, 0, a0);
    if (a1) glBindAttribLocation(p, 1, a1);
    glLinkProgram(p);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint ok = 0;
    glGetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[1024] = "";
        glGetProgramInfoLog(p, sizeof log, NULL, log);
        snprintf(err, err_len, "%s program: %s", what, log);
        glDeleteProgram(p);
        return 0;
    }
    return p;
}

static GLuint make_target(GLint internal, GLenum format, int w, int h, GLuint *fbo, GLuint depth_rb)
{
    GLuint t = 0;
    glGenTextures(1, &t);
    glBindTexture(GL_TEXTURE_2D, t);
    glTexImage2D(GL_TEXTURE_2D, 0, internal, w, h, 0, format, GL_FLOAT, NULL);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glGenFramebuffers(1, fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, *fbo);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, t, 0);
    if (depth_rb) glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_rb);
    GLenum st = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    return st == GL_FRAMEBUFFER_COMPLETE ? t : 0;
}

static GLuint make_depth_rb(int w, int h)
{
    GLuint rb = 0;
    glGenRenderbuffers(1, &rb);
    glBindRenderbuffer(GL_RENDERBUFFER, rb);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, w, h);
    glBindRenderbuffer(GL_RENDERBUFFER, 0);
    return rb;
}

render_surface3d *render_surface3d_create(int width, int height, int view_w, int view_h, char *err,
                                          size_t err_len)
{
    if (width < 1 || height < 1 || view_w < 1 || view_h < 1 || view_w > width || view_h > height) {
        snprintf(err, err_len, "bad sizes: window %dx%d, view %dx%d", width, height, view_w, view_h);
        return NULL;
    }
    if (!glsl_130(err, err_len)) return NULL;
    render_surface3d *rs = (render_surface3d *)calloc(1, sizeof *rs);
    if (!rs) {
        snprintf(err, err_len, "out of memory");
        return NULL;
    }
    rs->w = width;
    rs->h = height;
    rs->vw = view_w;
    rs->vh = view_h;
    rs->prog[P3_SCENE] = link2(SCENE3_VS, SCENE3_FS, "a_e", "a_uv", "scene", err, err_len);
    if (rs->prog[P3_SCENE])
        rs->prog[P3_DEPTH] = link2(SPHERE3_VS, SPHERE3_DEPTH_FS, "a_e", NULL, "sphere depth", err, err_len);
    if (rs->prog[P3_DEPTH])
        rs->prog[P3_THICK] = link2(SPHERE3_VS, SPHERE3_THICK_FS, "a_e", NULL, "thickness", err, err_len);
    if (rs->prog[P3_THICK])
        rs->prog[P3_SMOOTH] = link2(QUAD_VS, SMOOTH3_FS, "a_px", NULL, "smooth", err, err_len);
    if (rs->prog[P3_SMOOTH])
        rs->prog[P3_COMPOSITE] = link2(QUAD_VS, COMPOSITE3_FS, "a_px", NULL, "composite 3D", err, err_len);
    if (rs->prog[P3_COMPOSITE])
        rs->prog[P3_SPRAY] = link2(SPRAY3_VS, SPRAY3_FS, "a_e", NULL, "spray 3D", err, err_len);
    if (!rs->prog[P3_SPRAY]) {
        render_surface3d_destroy(rs);
        return NULL;
    }
    rs->rb_scene = make_depth_rb(view_w, view_h);
    rs->rb_d = make_depth_rb(view_w, view_h);
    rs->tex_scene = make_target(GL_RGBA16F, GL_RGBA, view_w, view_h, &rs->fbo_scene, rs->rb_scene);
    rs->tex_d[0] = make_target(GL_R32F, GL_RED, view_w, view_h, &rs->fbo_d[0], rs->rb_d);
    rs->tex_d[1] = make_target(GL_R32F, GL_RED, view_w, view_h, &rs->fbo_d[1], 0);
    rs->tex_thick = make_target(GL_R16F, GL_RED, view_w, view_h, &rs->fbo_thick, 0);
    glBindTexture(GL_TEXTURE_2D, 0);
    glGenBuffers(1, &rs->vbo);
    if (!rs->tex_scene || !rs->tex_d[0] || !rs->tex_d[1] || !rs->tex_thick || glGetError() != GL_NO_ERROR) {
        snprintf(err, err_len, "float render targets (RGBA16F, R32F, R16F) not supported");
        render_surface3d_destroy(rs);
        return NULL;
    }
    return rs;
}

void render_surface3d_destroy(render_surface3d *rs)
{
    if (!rs) return;
    for (int i = 0; i < P3_COUNT; ++i)
        if (rs->prog[i]) glDeleteProgram(rs->prog[i]);
    GLuint fbos[4] = {rs->fbo_scene, rs->fbo_d[0], rs->fbo_d[1], rs->fbo_thick};
    GLuint texs[4] = {rs->tex_scene, rs->tex_d[0], rs->tex_d[1], rs->tex_thick};
    for (int i = 0; i < 4; ++i) {
        if (fbos[i]) glDeleteFramebuffers(1, &fbos[i]);
        if (texs[i]) glDeleteTextures(1, &texs[i]);
    }
    if (rs->rb_scene) glDeleteRenderbuffers(1, &rs->rb_scene);
    if (rs->rb_d) glDeleteRenderbuffers(1, &rs->rb_d);
    if (rs->vbo) glDeleteBuffers(1, &rs->vbo);
    free(rs);
}

int render_surface3d_draw(render_surface3d *rs, const rs_frame3d *f)
{
    if (!rs || !f || (f->n && !f->eye) || !(f->radius > 0.0f) || !(f->tan_x > 0.0f) || !(f->tan_y > 0.0f) ||
        !(f->zfar > f->znear) || !(f->znear > 0.0f) || f->view[2] != rs->vw || f->view[3] != rs->vh)
        return 0;
    const float A = -(f->zfar + f->znear) / (f->zfar - f->znear),
                B = -2.0f * f->zfar * f->znear / (f->zfar - f->znear);
    const float ppx = 0.5f * (float)rs->vh / f->tan_y; /* pixels per unit of x / -z */
    glViewport(0, 0, rs->vw, rs->vh);
    glDisable(GL_BLEND);
    glDisable(GL_SCISSOR_TEST);

    /* 1. the level */
    glBindFramebuffer(GL_FRAMEBUFFER, rs->fbo_scene);
    glClearColor(0.063f, 0.071f, 0.102f, 1e4f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    GLuint p = rs->prog[P3_SCENE];
    glUseProgram(p);
    glUniform4f(loc(p, "u_proj"), 1.0f / f->tan_x, 1.0f / f->tan_y, A, B);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    glEnableVertexAttribArray(0);
    glEnableVertexAttribArray(1);
    for (int q = 0; q < f->n_quads; ++q) {
        const rs_quad3d *qd = &f->quads[q];
        const int order[4] = {0, 1, 3, 2}; /* around -> strip */
        float e[12], uv[8];
        for (int k = 0; k < 4; ++k) {
            memcpy(e + 3 * k, qd->eye[order[k]], sizeof(float) * 3);
            memcpy(uv + 2 * k, qd->uv[order[k]], sizeof(float) * 2);
        }
        glUniform1i(loc(p, "u_kind"), qd->kind);
        glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, e);
        glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, 0, uv);
        glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
    }
    glDisableVertexAttribArray(1);

    /* 2. sphere depth, 3. thickness */
    glBindBuffer(GL_ARRAY_BUFFER, rs->vbo);
    glBufferData(GL_ARRAY_BUFFER, (GLsizeiptr)(sizeof(float) * 3 * (size_t)f->n), f->eye, GL_STREAM_DRAW);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, (const void *)0);
    glEnable(GL_PROGRAM_POINT_SIZE);
    glEnable(GL_POINT_SPRITE);
    glBindFramebuffer(GL_FRAMEBUFFER, rs->fbo_d[0]);
    glClearColor(0, 0, 0, 0);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    for (int pass = 0; pass < 2; ++pass) {
        p = rs->prog[pass == 0 ? P3_DEPTH : P3_THICK];
        glUseProgram(p);
        glUniform4f(loc(p, "u_proj"), 1.0f / f->tan_x, 1.0f / f->tan_y, A, B);
        glUniform1f(loc(p, "u_r"), f->radius);
        glUniform1f(loc(p, "u_ppx"), ppx);
        if (pass == 1) {
            glBindFramebuffer(GL_FRAMEBUFFER, rs->fbo_thick);
            glClear(GL_COLOR_BUFFER_BIT);
            glDisable(GL_DEPTH_TEST);
            glEnable(GL_BLEND);
            glBlendFunc(GL_ONE, GL_ONE);
        }
        glDrawArrays(GL_POINTS, 0, (GLsizei)f->n);
    }
    glDisable(GL_BLEND);
    glDisableVertexAttribArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    glDisable(GL_PROGRAM_POINT_SIZE);
    glDisable(GL_POINT_SPRITE);

    /* 4. smooth: x then y, twice; ends in tex_d[0] */
    p = rs->prog[P3_SMOOTH];
    glUseProgram(p);
    glUniform2f(loc(p, "u_win"), (float)rs->vw, (float)rs->vh);
    glUniform2f(loc(p, "u_texel"), 1.0f / (float)rs->vw, 1.0f / (float)rs->vh);
    glUniform1i(loc(p, "u_tex"), 0);
    /* a filter as wide as about two particles on screen at the tank's distance */
    float zmid = 0.0f;
    for (int q = 0; q < f->n_quads; ++q) zmid += -f->quads[q].eye[0][2] / (float)f->n_quads;
    if (!(zmid > 0.0f)) zmid = 1.0f;
    float step = 2.0f * f->radius * ppx / zmid / 8.0f;
    glUniform1f(loc(p, "u_step"), step < 0.5f ? 0.5f : step);
    glUniform1f(loc(p, "u_sigma_d"), 2.0f * f->radius);
    glActiveTexture(GL_TEXTURE0);
    for (int it = 0; it < 4; ++it) {
        glBindFramebuffer(GL_FRAMEBUFFER, rs->fbo_d[(it + 1) & 1]);
        glBindTexture(GL_TEXTURE_2D, rs->tex_d[it & 1]);
        glUniform2f(loc(p, "u_dir"), (it & 1) ? 0.0f : 1.0f, (it & 1) ? 1.0f : 0.0f);
        draw_rect(0, 0, (float)rs->vw, (float)rs->vh);
    }

    /* 5. composite into the window's view */
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, rs->w, rs->h);
    p = rs->prog[P3_COMPOSITE];
    glUseProgram(p);
    glUniform2f(loc(p, "u_win"), (float)rs->w, (float)rs->h);
    glUniform4f(loc(p, "u_view"), (float)f->view[0], (float)f->view[1], (float)f->view[2], (float)f->view[3]);
    glUniform2f(loc(p, "u_texel"), 1.0f / (float)rs->vw, 1.0f / (float)rs->vh);
    glUniform2f(loc(p, "u_tan"), f->tan_x, f->tan_y);
    glUniform1i(loc(p, "u_depth"), 0);
    glUniform1i(loc(p, "u_thick"), 1);
    glUniform1i(loc(p, "u_scene"), 2);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, rs->tex_d[0]);
    glActiveTexture(GL_TEXTURE1);
    glBindTexture(GL_TEXTURE_2D, rs->tex_thick);
    glActiveTexture(GL_TEXTURE2);
    glBindTexture(GL_TEXTURE_2D, rs->tex_scene);
    glEnable(GL_SCISSOR_TEST);
    glScissor(f->view[0], f->view[1], f->view[2], f->view[3]);
    draw_rect((float)f->view[0], (float)f->view[1], (float)(f->view[0] + f->view[2]),
              (float)(f->view[1] + f->view[3]));

    /* 6. spray, in the view's viewport (the textures are the view's) */
    glViewport(f->view[0], f->view[1], f->view[2], f->view[3]);
    p = rs->prog[P3_SPRAY];
    glUseProgram(p);
    glUniform4f(loc(p, "u_proj"), 1.0f / f->tan_x, 1.0f / f->tan_y, A, B);
    glUniform1f(loc(p, "u_r"), f->radius);
    glUniform1f(loc(p, "u_ppx"), ppx);
    glUniform1i(loc(p, "u_depth"), 0);
    glUniform1i(loc(p, "u_thick"), 1);
    glEnable(GL_BLEND);
    glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
    glEnable(GL_PROGRAM_POINT_SIZE);
    glEnable(GL_POINT_SPRITE);
    glBindBuffer(GL_ARRAY_BUFFER, rs->vbo);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, (const void *)0);
    glDrawArrays(GL_POINTS, 0, (GLsizei)f->n);
    glDisableVertexAttribArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    glDisable(GL_PROGRAM_POINT_SIZE);
    glDisable(GL_POINT_SPRITE);
    glDisable(GL_BLEND);
    glViewport(0, 0, rs->w, rs->h);
    glDisable(GL_SCISSOR_TEST);
    for (int u = 2; u >= 0; --u) {
        glActiveTexture(GL_TEXTURE0 + (GLenum)u);
        glBindTexture(GL_TEXTURE_2D, 0);
    }
    glDisable(GL_DEPTH_TEST);
    glUseProgram(0);
    glMatrixMode(GL_PROJECTION);
    glLoadIdentity();
    glOrtho(0.0, (double)rs->w, 0.0, (double)rs->h, -1.0, 1.0);
    glMatrixMode(GL_MODELVIEW);
    glLoadIdentity();
    return glGetError() == GL_NO_ERROR;
}
