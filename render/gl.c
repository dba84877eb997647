/* gl.c — the paper's hardware reconstruction of canned light sources (Heidrich et al. 1998,
 * §4), headless with EGL (surfaceless; Mesa's llvmpipe without a GPU) and OpenGL 4.5 core.
 *
 * Deferred: one G-buffer pass of the scene's quads from the camera (world position with the
 * quad id, camera-facing normal with the reflectance); then for every light, every slab and
 * every uv node whose st tile is not all zero: a shadow map rendered from the uv point with
 * the off-axis frustum that exactly spans the slab's st window (so a shadow-map texel and an
 * st texel are addressed by the same projective coordinates), the tile uploaded as an R32F
 * texture (bilinear, clamp to edge: the clamp is the format's "constant between the outermost
 * node and the window edge"; outside the window the shader returns 0), and a full-screen pass
 * adding rho/pi * L * cos_face * cos_recv / r^2 * du*dv * visibility with additive float
 * blending. Constant in uv, bilinear in st (docs/RENDER.md). Both projections use reversed,
 * infinite-far float depth (glClipControl zero-to-one) so that depth precision is uniform.
 * The EGL display is opened once per process and never terminated (see below); each render
 * makes a context of its own on it and destroys it when done. */
#define EGL_NO_X11 1
#define MESA_EGL_NO_X11_HEADERS 1
#define GL_GLEXT_PROTOTYPES 1
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/glcorearb.h>

#include "internal_render.h"

#include <float.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#define GL_SHADOW_RES 1024 /* shadow map texels per side (square; the st window's frustum) */

/* ---------------------------------------------------------------- EGL */

typedef struct gl_env {
    EGLDisplay dpy;
    EGLContext ctx;
    int current;
} gl_env;

/* Whole-token match in a space-separated extension string. */
static int has_ext(const char *list, const char *name) {
    if (!list) return 0;
    size_t n = strlen(name);
    for (const char *p = list; (p = strstr(p, name)) != NULL; p += n)
        if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return 1;
    return 0;
}

static void env_close(gl_env *e) {
    if (e->current) eglMakeCurrent(e->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (e->ctx != EGL_NO_CONTEXT) eglDestroyContext(e->dpy, e->ctx);
    eglReleaseThread();
    e->dpy = EGL_NO_DISPLAY; /* the display itself stays open for the process (below) */
    e->ctx = EGL_NO_CONTEXT;
    e->current = 0;
}

/* The EGL display is opened once per process and never terminated, as GL libraries do:
 * eglTerminate lets Mesa unload its driver and LLVM, whose JIT registers and deregisters EH
 * frames under the unwinder's lock, and reloading them for every render is slow. Each
 * render makes a context of its own on it. */
static struct {
    pthread_once_t once;
    EGLDisplay dpy;
    EGLint major, minor, err;
} g_display = {PTHREAD_ONCE_INIT, EGL_NO_DISPLAY, 0, 0, 0};

static void display_open_once(void) {
    EGLint major = 0, minor = 0;
    EGLDisplay dpy = EGL_NO_DISPLAY;
    const char *cext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
    if (has_ext(cext, "EGL_MESA_platform_surfaceless") &&
        (has_ext(cext, "EGL_EXT_platform_base") || has_ext(cext, "EGL_EXT_platform_device"))) {
        PFNEGLGETPLATFORMDISPLAYEXTPROC gpd =
            (PFNEGLGETPLATFORMDISPLAYEXTPROC)eglGetProcAddress("eglGetPlatformDisplayEXT");
        if (gpd) {
            dpy = gpd(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
            if (dpy != EGL_NO_DISPLAY && !eglInitialize(dpy, &major, &minor)) dpy = EGL_NO_DISPLAY;
        }
    }
    if (dpy == EGL_NO_DISPLAY) {
        dpy = eglGetDisplay(EGL_DEFAULT_DISPLAY);
        if (dpy != EGL_NO_DISPLAY && !eglInitialize(dpy, &major, &minor)) dpy = EGL_NO_DISPLAY;
    }
    g_display.err = dpy == EGL_NO_DISPLAY ? eglGetError() : EGL_SUCCESS;
    g_display.dpy = dpy;
    g_display.major = major;
    g_display.minor = minor;
}

static cls_status env_open(gl_env *e, cls_ctx *ctx) {
    e->dpy = EGL_NO_DISPLAY;
    e->ctx = EGL_NO_CONTEXT;
    e->current = 0;
    pthread_once(&g_display.once, display_open_once);
    EGLint major = g_display.major, minor = g_display.minor;
    if (g_display.dpy == EGL_NO_DISPLAY)
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: no EGL display could be initialised (EGL error 0x%x) — install Mesa's EGL "
                      "(libegl-mesa0, libgl1-mesa-dri) for headless llvmpipe rendering, or use the CPU renderer",
                      (unsigned)g_display.err);
    e->dpy = g_display.dpy;
    const char *dext = eglQueryString(e->dpy, EGL_EXTENSIONS);
    if (!eglBindAPI(EGL_OPENGL_API)) {
        EGLint err = eglGetError();
        env_close(e);
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: EGL %d.%d cannot bind the desktop OpenGL API (EGL error 0x%x) — use a "
                      "Mesa EGL driver with OpenGL support, or the CPU renderer", major, minor, (unsigned)err);
    }
    EGLConfig cfg = (EGLConfig)0;
    EGLint ncfg = 0;
    const EGLint cattr[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    if (!eglChooseConfig(e->dpy, cattr, &cfg, 1, &ncfg) || ncfg < 1) {
        if (!has_ext(dext, "EGL_KHR_no_config_context")) {
            env_close(e);
            return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: the EGL display offers no OpenGL configuration — use Mesa's llvmpipe "
                          "(libgl1-mesa-dri) or the CPU renderer");
        }
        cfg = EGL_NO_CONFIG_KHR;
    }
    const EGLint xattr[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5,
                            EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    e->ctx = eglCreateContext(e->dpy, cfg, EGL_NO_CONTEXT, xattr);
    if (e->ctx == EGL_NO_CONTEXT) {
        EGLint err = eglGetError();
        env_close(e);
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: no OpenGL 4.5 core context (EGL error 0x%x) — the driver is too old; Mesa's "
                      "llvmpipe provides 4.5, or use the CPU renderer", (unsigned)err);
    }
    if (!eglMakeCurrent(e->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, e->ctx)) {
        EGLint err = eglGetError();
        env_close(e);
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: cannot make the context current without a surface (EGL error 0x%x) — the "
                      "driver lacks EGL_KHR_surfaceless_context; use Mesa or the CPU renderer", (unsigned)err);
    }
    e->current = 1;
    return CLS_OK;
}

/* ---------------------------------------------------------------- shaders */

static const char *VS_GBUF =
    "#version 450 core\n"
    "layout(location=0) in vec3 pos;\n"
    "layout(location=1) in vec3 nrm;\n"
    "layout(location=2) in vec2 rid;\n" /* reflectance, quad id + 1 */
    "uniform vec3 eye, cright, cup, cfwd;\n"
    "uniform vec2 ctan;\n"
    "uniform float znear;\n"
    "out vec3 vpos;\n"
    "flat out vec3 vnrm;\n"
    "flat out vec2 vrid;\n"
    "void main() {\n"
    "  vec3 r = pos - eye;\n"
    "  gl_Position = vec4(dot(r, cright) / ctan.x, dot(r, cup) / ctan.y, znear, dot(r, cfwd));\n"
    "  vpos = pos; vnrm = nrm; vrid = rid;\n"
    "}\n";

static const char *FS_GBUF =
    "#version 450 core\n"
    "uniform vec3 eye;\n"
    "in vec3 vpos;\n"
    "flat in vec3 vnrm;\n"
    "flat in vec2 vrid;\n"
    "layout(location=0) out vec4 gpos;\n"
    "layout(location=1) out vec4 gnrm;\n"
    "void main() {\n"
    "  vec3 n = vnrm;\n"
    "  if (dot(n, eye - vpos) < 0.0) n = -n;\n" /* shaded on the side the camera sees */
    "  gpos = vec4(vpos, vrid.y);\n"
    "  gnrm = vec4(n, vrid.x);\n"
    "}\n";

/* Slab frame of the uv point: abc = M (p - xw), a along a1, b along a2, c the distance in
 * front of the face; projected onto the st plane and mapped to the window's [-1, 1]^2. */
static const char *VS_SHADOW =
    "#version 450 core\n"
    "layout(location=0) in vec3 pos;\n"
    "layout(location=2) in vec2 rid;\n"
    "uniform mat3 M;\n"
    "uniform vec3 xw;\n"
    "uniform vec4 proj;\n" /* (2(u-s0)/S - 1, 2h/S, 2(v-t0)/T - 1, 2h/T) */
    "uniform float znear;\n"
    "out float vc;\n"
    "flat out float vid;\n"
    "void main() {\n"
    "  vec3 abc = M * (pos - xw);\n"
    "  gl_Position = vec4(proj.x * abc.z + proj.y * abc.x, proj.z * abc.z + proj.w * abc.y, znear, abc.z);\n"
    "  vc = abc.z; vid = rid.y;\n"
    "}\n";

static const char *FS_SHADOW =
    "#version 450 core\n"
    "in float vc;\n"
    "flat in float vid;\n"
    "layout(location=0) out vec2 depth_id;\n"
    "void main() { depth_id = vec2(vc, vid); }\n";

static const char *VS_FULL =
    "#version 450 core\n"
    "void main() {\n"
    "  vec2 p = vec2(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0);\n"
    "  gl_Position = vec4(p, 0.0, 1.0);\n"
    "}\n";

static const char *FS_LIGHT =
    "#version 450 core\n"
    "uniform sampler2D gpos, gnrm, stimg, smap;\n"
    "uniform mat3 M;\n"
    "uniform vec3 xw;\n"
    "uniform vec3 uvh;\n"   /* u, v, h */
    "uniform vec4 win;\n"   /* s0, s1, t0, t1 */
    "uniform float kfac;\n" /* scale * du * dv / pi */
    "uniform float texlat;\n" /* st-window width / (h * shadow texels): lateral texel size per unit c */
    "uniform int use_shadow;\n"
    "out float outc;\n"
    "void main() {\n"
    "  ivec2 p = ivec2(gl_FragCoord.xy);\n"
    "  vec4 P = texelFetch(gpos, p, 0);\n"
    "  if (P.w == 0.0) discard;\n"
    "  vec4 N = texelFetch(gnrm, p, 0);\n"
    "  vec3 d = P.xyz - xw;\n"
    "  vec3 abc = M * d;\n"
    "  float c = abc.z;\n"
    "  if (!(c > 0.0)) discard;\n"
    "  float r2 = dot(d, d), r = sqrt(r2);\n"
    "  float cr = -dot(N.xyz, d) / r;\n"
    "  if (!(cr > 0.0)) discard;\n"
    "  float s = uvh.x + uvh.z * abc.x / c, t = uvh.y + uvh.z * abc.y / c;\n"
    "  if (!(s >= win.x && s <= win.y && t >= win.z && t <= win.w)) discard;\n"
    "  vec2 tc = vec2((s - win.x) / (win.y - win.x), (t - win.z) / (win.w - win.z));\n"
    "  float L = texture(stimg, tc).r;\n"
    "  if (L == 0.0) discard;\n"
    "  if (use_shadow != 0) {\n"
    "    ivec2 sz = textureSize(smap, 0);\n"
    "    ivec2 q = clamp(ivec2(tc * vec2(sz)), ivec2(0), sz - 1);\n"
    "    vec2 o = texelFetch(smap, q, 0).rg;\n"
    /* The receiver's own quad is never its occluder (planar); otherwise a depth test whose
     * bias grows with the texel footprint and the receiver's obliquity to the ray. */
    "    if (o.g != P.w) {\n"
    "      float slope = min(sqrt(max(1.0 - cr * cr, 0.0)) / cr, 50.0);\n"
    "      float bias = c * (1e-4 + 2.0 * texlat * slope);\n"
    "      if (c > o.r + bias) discard;\n"
    "    }\n"
    "  }\n"
    "  outc = kfac * N.w * L * (c / r) * cr / r2;\n"
    "}\n";

static GLuint compile(cls_ctx *ctx, cls_status *st, GLenum type, const char *src, const char *what) {
    GLuint sh = glCreateShader(type);
    glShaderSource(sh, 1, &src, NULL);
    glCompileShader(sh);
    GLint ok = 0;
    glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[1024] = "";
        glGetShaderInfoLog(sh, sizeof log, NULL, log);
        glDeleteShader(sh);
        *st = cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: the %s shader does not compile: %s — a driver bug or a GLSL 4.50 feature "
                     "it lacks", what, log);
        return 0;
    }
    return sh;
}

static GLuint program(cls_ctx *ctx, cls_status *st, const char *vs, const char *fs, const char *what) {
    GLuint v = compile(ctx, st, GL_VERTEX_SHADER, vs, what);
    if (!v) return 0;
    GLuint f = compile(ctx, st, GL_FRAGMENT_SHADER, fs, what);
    if (!f) { glDeleteShader(v); return 0; }
    GLuint p = glCreateProgram();
    glAttachShader(p, v);
    glAttachShader(p, f);
    glLinkProgram(p);
    glDetachShader(p, v);
    glDetachShader(p, f);
    glDeleteShader(v);
    glDeleteShader(f);
    GLint ok = 0;
    glGetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[1024] = "";
        glGetProgramInfoLog(p, sizeof log, NULL, log);
        glDeleteProgram(p);
        *st = cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: the %s program does not link: %s — a driver bug", what, log);
        return 0;
    }
    return p;
}

/* ---------------------------------------------------------------- render */

typedef struct gl_res {
    GLuint prog_gbuf, prog_shadow, prog_light;
    GLuint vao_quads, vao_empty, vbo;
    GLuint tex_gpos, tex_gnrm, tex_accum, tex_st, tex_smap;
    GLuint rb_depth, rb_sdepth;
    GLuint fbo_gbuf, fbo_accum, fbo_shadow;
} gl_res;

static void res_free(gl_res *r) {
    if (r->prog_gbuf) glDeleteProgram(r->prog_gbuf);
    if (r->prog_shadow) glDeleteProgram(r->prog_shadow);
    if (r->prog_light) glDeleteProgram(r->prog_light);
    GLuint fb[3] = {r->fbo_gbuf, r->fbo_accum, r->fbo_shadow};
    glDeleteFramebuffers(3, fb);
    GLuint rb[2] = {r->rb_depth, r->rb_sdepth};
    glDeleteRenderbuffers(2, rb);
    GLuint tx[5] = {r->tex_gpos, r->tex_gnrm, r->tex_accum, r->tex_st, r->tex_smap};
    glDeleteTextures(5, tx);
    GLuint va[2] = {r->vao_quads, r->vao_empty};
    glDeleteVertexArrays(2, va);
    if (r->vbo) glDeleteBuffers(1, &r->vbo);
    memset(r, 0, sizeof *r);
}

static GLuint make_tex(GLenum ifmt, int w, int h, GLint filter) {
    GLuint t;
    glCreateTextures(GL_TEXTURE_2D, 1, &t);
    glTextureStorage2D(t, 1, ifmt, w, h);
    glTextureParameteri(t, GL_TEXTURE_MIN_FILTER, filter);
    glTextureParameteri(t, GL_TEXTURE_MAG_FILTER, filter);
    glTextureParameteri(t, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTextureParameteri(t, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    return t;
}

static cls_status check_fbo(cls_ctx *ctx, GLuint fbo, const char *what) {
    GLenum s = glCheckNamedFramebufferStatus(fbo, GL_FRAMEBUFFER);
    if (s != GL_FRAMEBUFFER_COMPLETE)
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: the %s framebuffer is incomplete (status 0x%x) — the driver cannot render "
                      "to 32-bit float targets; use Mesa's llvmpipe or the CPU renderer", what, (unsigned)s);
    return CLS_OK;
}

static cls_status check_gl(cls_ctx *ctx, const char *what) {
    GLenum e = glGetError();
    if (e != GL_NO_ERROR)
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: error 0x%x while %s — a driver limit or bug; try a smaller image or the "
                      "CPU renderer", (unsigned)e, what);
    return CLS_OK;
}

static void set3(GLuint p, const char *n, cls_vec3 v) {
    glProgramUniform3f(p, glGetUniformLocation(p, n), (float)v.x, (float)v.y, (float)v.z);
}

/* The pinhole camera of cls_scene_camera_ray, recovered from the rays themselves so the two
 * renderers cannot disagree: centre ray, and rays to the middle of the right and top edges. */
typedef struct gl_cam { cls_vec3 eye, right, up, fwd; double tanx, tany; } gl_cam;

static int camera_from_rays(gl_cam *c, const cls_scene *s, int w, int h) {
    cls_vec3 o, dc, dr, dt;
    cls_scene_camera_ray(s, w, h, 0.5 * (w - 1), 0.5 * (h - 1), &o, &dc);
    cls_scene_camera_ray(s, w, h, w - 0.5, 0.5 * (h - 1), &o, &dr);
    cls_scene_camera_ray(s, w, h, 0.5 * (w - 1), -0.5, &c->eye, &dt);
    c->fwd = cls_v3_norm(dc);
    dr = cls_v3_norm(dr);
    dt = cls_v3_norm(dt);
    double fr = cls_v3_dot(dr, c->fwd), ft = cls_v3_dot(dt, c->fwd);
    cls_vec3 xr = cls_v3_sub(dr, cls_v3_scale(c->fwd, fr)), xt = cls_v3_sub(dt, cls_v3_scale(c->fwd, ft));
    if (!(fr > 0 && ft > 0 && cls_v3_len(xr) > 0 && cls_v3_len(xt) > 0)) return 0;
    c->tanx = cls_v3_len(xr) / fr;
    c->tany = cls_v3_len(xt) / ft;
    c->right = cls_v3_norm(xr);
    c->up = cls_v3_norm(xt);
    return isfinite(c->tanx) && isfinite(c->tany);
}

static cls_vec3 col(const double R[3][3], int j) { return cls_v3(R[0][j], R[1][j], R[2][j]); }

/* The scene's quads as two triangles each (position, normal, (reflectance, id + 1)) in a
 * vertex buffer; *nv the vertex count. */
static cls_status upload_quads(cls_ctx *ctx, const cls_scene *s, gl_res *r, size_t *nv_out) {
    size_t nv = (size_t)s->nquads * 6, fl = 0;
    float *vb = NULL;
    if (nv) {
        vb = malloc(nv * 8 * sizeof(float));
        if (!vb) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "OpenGL: out of memory for %d quads", s->nquads);
        for (int i = 0; i < s->nquads; i++) {
            const cls_quad *q = &s->quads[i];
            cls_vec3 c4[4] = {q->origin, cls_v3_add(q->origin, q->e1), cls_v3_add(cls_v3_add(q->origin, q->e1), q->e2),
                              cls_v3_add(q->origin, q->e2)};
            static const int tri[6] = {0, 1, 2, 0, 2, 3};
            for (int k = 0; k < 6; k++) {
                cls_vec3 p = c4[tri[k]];
                float v[8] = {(float)p.x, (float)p.y, (float)p.z, (float)q->normal.x, (float)q->normal.y,
                              (float)q->normal.z, (float)q->reflectance, (float)(i + 1)};
                memcpy(vb + fl, v, sizeof v);
                fl += 8;
            }
        }
    }
    glCreateBuffers(1, &r->vbo);
    glNamedBufferData(r->vbo, (GLsizeiptr)(fl ? fl * sizeof(float) : 4), vb, GL_STATIC_DRAW);
    free(vb);
    glCreateVertexArrays(1, &r->vao_quads);
    glVertexArrayVertexBuffer(r->vao_quads, 0, r->vbo, 0, 8 * sizeof(float));
    const GLint asize[3] = {3, 3, 2};
    const GLuint aoff[3] = {0, 3, 6};
    for (GLuint a = 0; a < 3; a++) {
        glEnableVertexArrayAttrib(r->vao_quads, a);
        glVertexArrayAttribFormat(r->vao_quads, a, asize[a], GL_FLOAT, GL_FALSE, aoff[a] * sizeof(float));
        glVertexArrayAttribBinding(r->vao_quads, a, 0);
    }
    glCreateVertexArrays(1, &r->vao_empty);
    *nv_out = nv;
    return CLS_OK;
}

/* The G-buffer, accumulation and shadow-map targets, checked complete. */
static cls_status make_targets(cls_ctx *ctx, gl_res *r, int w, int h) {
    cls_status st;
    r->tex_gpos = make_tex(GL_RGBA32F, w, h, GL_NEAREST);
    r->tex_gnrm = make_tex(GL_RGBA32F, w, h, GL_NEAREST);
    r->tex_accum = make_tex(GL_R32F, w, h, GL_NEAREST);
    r->tex_smap = make_tex(GL_RG32F, GL_SHADOW_RES, GL_SHADOW_RES, GL_NEAREST);
    glCreateRenderbuffers(1, &r->rb_depth);
    glNamedRenderbufferStorage(r->rb_depth, GL_DEPTH_COMPONENT32F, w, h);
    glCreateRenderbuffers(1, &r->rb_sdepth);
    glNamedRenderbufferStorage(r->rb_sdepth, GL_DEPTH_COMPONENT32F, GL_SHADOW_RES, GL_SHADOW_RES);
    glCreateFramebuffers(1, &r->fbo_gbuf);
    glNamedFramebufferTexture(r->fbo_gbuf, GL_COLOR_ATTACHMENT0, r->tex_gpos, 0);
    glNamedFramebufferTexture(r->fbo_gbuf, GL_COLOR_ATTACHMENT1, r->tex_gnrm, 0);
    glNamedFramebufferRenderbuffer(r->fbo_gbuf, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, r->rb_depth);
    const GLenum bufs[2] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glNamedFramebufferDrawBuffers(r->fbo_gbuf, 2, bufs);
    glCreateFramebuffers(1, &r->fbo_accum);
    glNamedFramebufferTexture(r->fbo_accum, GL_COLOR_ATTACHMENT0, r->tex_accum, 0);
    glCreateFramebuffers(1, &r->fbo_shadow);
    glNamedFramebufferTexture(r->fbo_shadow, GL_COLOR_ATTACHMENT0, r->tex_smap, 0);
    glNamedFramebufferRenderbuffer(r->fbo_shadow, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, r->rb_sdepth);
    if ((st = check_gl(ctx, "creating the render targets"))) return st;
    if ((st = check_fbo(ctx, r->fbo_gbuf, "G-buffer")) || (st = check_fbo(ctx, r->fbo_accum, "accumulation")) ||
        (st = check_fbo(ctx, r->fbo_shadow, "shadow-map")))
        return st;
    return CLS_OK;
}

/* Reversed infinite depth (clip z = near, w = distance; depth = near / distance) and the
 * G-buffer: every pixel's surface point and normal. */
static cls_status draw_gbuffer(cls_ctx *ctx, gl_res *r, const gl_cam *cam, float znear, size_t nv, int w, int h) {
    cls_status st;
    const float zero4[4] = {0, 0, 0, 0};
    glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
    glDisable(GL_CULL_FACE); /* quads are two-sided for occlusion */
    glDepthFunc(GL_GREATER);
    glClearDepth(0.0);

    /* G-buffer. */
    glBindFramebuffer(GL_FRAMEBUFFER, r->fbo_gbuf);
    glViewport(0, 0, w, h);
    glClearBufferfv(GL_COLOR, 0, zero4);
    glClearBufferfv(GL_COLOR, 1, zero4);
    glClear(GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    GLuint pg = r->prog_gbuf;
    set3(pg, "eye", cam->eye);
    set3(pg, "cright", cam->right);
    set3(pg, "cup", cam->up);
    set3(pg, "cfwd", cam->fwd);
    glProgramUniform2f(pg, glGetUniformLocation(pg, "ctan"), (float)cam->tanx, (float)cam->tany);
    glProgramUniform1f(pg, glGetUniformLocation(pg, "znear"), znear);
    glUseProgram(pg);
    glBindVertexArray(r->vao_quads);
    if (nv) glDrawArrays(GL_TRIANGLES, 0, (GLsizei)nv);
    if ((st = check_gl(ctx, "rendering the G-buffer"))) return st;
    return CLS_OK;
}

/* The paper's projective-texture passes: for every light, slab and uv node that carries
 * light, its st image projected from the node's point (with a shadow map of the quads seen
 * from it), added into the accumulation target. */
static cls_status project_lights(cls_ctx *ctx, const cls_scene *s, gl_res *r, float znear, size_t nv, int w, int h,
                                 const cls_render_opts *o) {
    /* progress: by uv rows of all lights' slabs, each reported once the GPU has finished it */
    void (*progress)(void *, double) = o ? o->progress_fn : NULL;
    size_t rows_total = 0, rows_done = 0;
    for (int li = 0; li < s->nlights; li++) rows_total += (size_t)CLS_SLABS * (size_t)s->lights[li].lf->nv;
    if (progress) progress(o->progress_user, 0.0);
    cls_status st;
    GLuint ps = r->prog_shadow, pl = r->prog_light;
    glProgramUniform1f(ps, glGetUniformLocation(ps, "znear"), znear);
    glProgramUniform1i(pl, glGetUniformLocation(pl, "gpos"), 0);
    glProgramUniform1i(pl, glGetUniformLocation(pl, "gnrm"), 1);
    glProgramUniform1i(pl, glGetUniformLocation(pl, "stimg"), 2);
    glProgramUniform1i(pl, glGetUniformLocation(pl, "smap"), 3);
    glProgramUniform1i(pl, glGetUniformLocation(pl, "use_shadow"), s->nquads > 0);
    GLint ls_M = glGetUniformLocation(ps, "M"), ls_xw = glGetUniformLocation(ps, "xw"), ls_proj = glGetUniformLocation(ps, "proj");
    GLint ll_M = glGetUniformLocation(pl, "M"), ll_xw = glGetUniformLocation(pl, "xw"), ll_uvh = glGetUniformLocation(pl, "uvh"),
          ll_win = glGetUniformLocation(pl, "win"), ll_k = glGetUniformLocation(pl, "kfac"),
          ll_tl = glGetUniformLocation(pl, "texlat");
    glBindTextureUnit(0, r->tex_gpos);
    glBindTextureUnit(1, r->tex_gnrm);
    glBindTextureUnit(3, r->tex_smap);
    glBlendFunc(GL_ONE, GL_ONE);
    glBlendEquation(GL_FUNC_ADD);
    const float far4[4] = {FLT_MAX, 0, 0, 0};
    int cur_ns = 0, cur_nt = 0;

    for (int li = 0; li < s->nlights; li++) {
        const cls_scene_light *L = &s->lights[li];
        const cls_lightfield *lf = L->lf;
        for (int k = 0; k < CLS_SLABS; k++) {
            const cls_slab *sl = &lf->slab[k];
            int a1 = (sl->axis + 1) % 3, a2 = (sl->axis + 2) % 3;
            cls_vec3 e1 = col(L->R, a1), e2 = col(L->R, a2), en = cls_v3_scale(col(L->R, sl->axis), sl->sign);
            float M[9] = {(float)e1.x, (float)e1.y, (float)e1.z, (float)e2.x, (float)e2.y, (float)e2.z,
                          (float)en.x, (float)en.y, (float)en.z}; /* rows */
            double S = sl->s1 - sl->s0, T = sl->t1 - sl->t0;
            double du = (sl->u1 - sl->u0) / lf->nu, dv = (sl->v1 - sl->v0) / lf->nv;
            glProgramUniformMatrix3fv(ps, ls_M, 1, GL_TRUE, M);
            glProgramUniformMatrix3fv(pl, ll_M, 1, GL_TRUE, M);
            glProgramUniform4f(pl, ll_win, (float)sl->s0, (float)sl->s1, (float)sl->t0, (float)sl->t1);
            glProgramUniform1f(pl, ll_k, (float)(L->scale * du * dv / CLS_PI));
            glProgramUniform1f(pl, ll_tl, (float)((S > T ? S : T) / (sl->h * GL_SHADOW_RES)));
            if (lf->ns != cur_ns || lf->nt != cur_nt) {
                if (r->tex_st) glDeleteTextures(1, &r->tex_st);
                r->tex_st = make_tex(GL_R32F, lf->ns, lf->nt, GL_LINEAR);
                cur_ns = lf->ns;
                cur_nt = lf->nt;
                glBindTextureUnit(2, r->tex_st);
            }
            for (int iv = 0; iv < lf->nv; iv++, rows_done++) {
                if (progress && rows_done) {
                    glFinish();
                    progress(o->progress_user, (double)rows_done / (double)rows_total);
                }
                for (int iu = 0; iu < lf->nu; iu++) {
                    const float *tile = lf->L[k] + cls_lf_index(lf, iu, iv, 0, 0);
                    size_t ncell = (size_t)lf->ns * (size_t)lf->nt, c;
                    for (c = 0; c < ncell && tile[c] == 0.0f; c++) {}
                    if (c == ncell) continue; /* an all-zero st image adds nothing */
                    double u = sl->u0 + (iu + 0.5) * du, v = sl->v0 + (iv + 0.5) * dv;
                    cls_vec3 xl = cls_v3(0, 0, 0);
                    cls_v3_set(&xl, sl->axis, sl->w);
                    cls_v3_set(&xl, a1, u);
                    cls_v3_set(&xl, a2, v);
                    cls_vec3 xw = cls_v3_add(cls_v3(L->R[0][0] * xl.x + L->R[0][1] * xl.y + L->R[0][2] * xl.z,
                                                    L->R[1][0] * xl.x + L->R[1][1] * xl.y + L->R[1][2] * xl.z,
                                                    L->R[2][0] * xl.x + L->R[2][1] * xl.y + L->R[2][2] * xl.z),
                                             L->t);
                    glTextureSubImage2D(r->tex_st, 0, 0, 0, lf->ns, lf->nt, GL_RED, GL_FLOAT, tile);

                    if (s->nquads > 0) {
                        glBindFramebuffer(GL_FRAMEBUFFER, r->fbo_shadow);
                        glViewport(0, 0, GL_SHADOW_RES, GL_SHADOW_RES);
                        glDisable(GL_BLEND);
                        glEnable(GL_DEPTH_TEST);
                        glClearBufferfv(GL_COLOR, 0, far4);
                        glClear(GL_DEPTH_BUFFER_BIT);
                        glProgramUniform3f(ps, ls_xw, (float)xw.x, (float)xw.y, (float)xw.z);
                        glProgramUniform4f(ps, ls_proj, (float)(2 * (u - sl->s0) / S - 1), (float)(2 * sl->h / S),
                                           (float)(2 * (v - sl->t0) / T - 1), (float)(2 * sl->h / T));
                        glUseProgram(ps);
                        glBindVertexArray(r->vao_quads);
                        glDrawArrays(GL_TRIANGLES, 0, (GLsizei)nv);
                    }

                    glBindFramebuffer(GL_FRAMEBUFFER, r->fbo_accum);
                    glViewport(0, 0, w, h);
                    glDisable(GL_DEPTH_TEST);
                    glEnable(GL_BLEND);
                    glProgramUniform3f(pl, ll_xw, (float)xw.x, (float)xw.y, (float)xw.z);
                    glProgramUniform3f(pl, ll_uvh, (float)u, (float)v, (float)sl->h);
                    glUseProgram(pl);
                    glBindVertexArray(r->vao_empty);
                    glDrawArrays(GL_TRIANGLES, 0, 3);
                }
            }
            if ((st = check_gl(ctx, "projecting the st images"))) return st;
        }
    }
    return CLS_OK;
}

/* The accumulated image (and the mask of pixels that see a surface) read back, rows flipped:
 * GL's row 0 is the bottom, the image's the top. */
static cls_status read_back(float *img, unsigned char *mask, cls_ctx *ctx, gl_res *r, int w, int h) {
    cls_status st;
    size_t npx = (size_t)w * (size_t)h;
    float *tmp = malloc(npx * 4 * sizeof(float));
    if (!tmp) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "OpenGL: out of memory reading back %d x %d", w, h);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glNamedFramebufferReadBuffer(r->fbo_accum, GL_COLOR_ATTACHMENT0);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, r->fbo_accum);
    glReadPixels(0, 0, w, h, GL_RED, GL_FLOAT, tmp);
    for (int y = 0; y < h; y++) memcpy(img + (size_t)y * w, tmp + (size_t)(h - 1 - y) * w, (size_t)w * sizeof(float));
    if (mask) {
        glNamedFramebufferReadBuffer(r->fbo_gbuf, GL_COLOR_ATTACHMENT0);
        glBindFramebuffer(GL_READ_FRAMEBUFFER, r->fbo_gbuf);
        glReadPixels(0, 0, w, h, GL_RGBA, GL_FLOAT, tmp);
        for (int y = 0; y < h; y++)
            for (int x = 0; x < w; x++) mask[(size_t)y * w + x] = tmp[((size_t)(h - 1 - y) * w + x) * 4 + 3] != 0.0f;
    }
    free(tmp);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glUseProgram(0);
    glBindVertexArray(0);
    if ((st = check_gl(ctx, "reading the image back"))) return st;
    for (size_t i = 0; i < npx; i++)
        if (!isfinite(img[i]) || img[i] < 0) img[i] = 0; /* cannot happen with finite L; never pass NaN on */
    return CLS_OK;
}

static cls_status render(float *img, unsigned char *mask, cls_ctx *ctx, const cls_scene *s, int w, int h, gl_res *r,
                         const cls_render_opts *o) {
    cls_status st = CLS_OK;
    GLint maxtex = 0, maxrb = 0;
    glGetIntegerv(GL_MAX_TEXTURE_SIZE, &maxtex);
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &maxrb);
    if (w > maxtex || h > maxtex || w > maxrb || h > maxrb)
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "OpenGL: image %d x %d exceeds the driver's limit of %d texels per side — render "
                      "a smaller image or use the CPU renderer", w, h, maxtex < maxrb ? maxtex : maxrb);

    gl_cam cam;
    if (!camera_from_rays(&cam, s, w, h))
        return cls_error(ctx, CLS_ERR_INPUT, s->path, 0, "OpenGL: the scene's camera is degenerate (field of view) — "
                         "give the camera a field of view between 0 and 180 degrees");

    /* Scene extent, for the near planes (reversed float depth makes far irrelevant). */
    double ext = 0;
    for (int i = 0; i < s->nquads; i++) {
        const cls_quad *q = &s->quads[i];
        double l = cls_v3_len(q->e1) + cls_v3_len(q->e2) + cls_v3_len(cls_v3_sub(q->origin, cam.eye));
        if (l > ext) ext = l;
    }
    if (!(ext > 0)) ext = 1;
    float znear = (float)(1e-6 * ext);

    r->prog_gbuf = program(ctx, &st, VS_GBUF, FS_GBUF, "G-buffer");
    if (!r->prog_gbuf) return st;
    r->prog_shadow = program(ctx, &st, VS_SHADOW, FS_SHADOW, "shadow-map");
    if (!r->prog_shadow) return st;
    r->prog_light = program(ctx, &st, VS_FULL, FS_LIGHT, "lighting");
    if (!r->prog_light) return st;

    size_t nv = 0;
    if ((st = upload_quads(ctx, s, r, &nv)) || (st = make_targets(ctx, r, w, h)) ||
        (st = draw_gbuffer(ctx, r, &cam, znear, nv, w, h)))
        return st;
    glBindFramebuffer(GL_FRAMEBUFFER, r->fbo_accum);
    const float zero4[4] = {0, 0, 0, 0};
    glClearBufferfv(GL_COLOR, 0, zero4);
    if ((st = project_lights(ctx, s, r, znear, nv, w, h, o))) return st;
    st = read_back(img, mask, ctx, r, w, h);
    if (!st && o && o->progress_fn) o->progress_fn(o->progress_user, 1.0);
    return st;
}

cls_status cls_render_gl(float **out, int *w, int *h, unsigned char *mask, cls_ctx *ctx, const cls_scene *s,
                         const cls_render_opts *o) {
    if (!out || !ctx || !s) return ctx ? cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_render_gl: missing argument") : CLS_ERR_USAGE;
    *out = NULL;
    int W = o && o->width > 0 ? o->width : s->cam.width, H = o && o->height > 0 ? o->height : s->cam.height;
    if (W <= 0 || H <= 0)
        return cls_error(ctx, CLS_ERR_USAGE, s->path, 0, "OpenGL: image size %d x %d — give a positive width and height", W, H);
    size_t npx;
    if (!cls_size_mul(&npx, (size_t)W, (size_t)H) || npx > cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, s->path, 0, "OpenGL: image %d x %d exceeds the pixel limit — render a smaller image", W, H);
    for (int i = 0; i < s->nlights; i++) {
        const cls_scene_light *L = &s->lights[i];
        if (!L->lf)
            return cls_error(ctx, CLS_ERR_USAGE, s->path, 0,
                             "OpenGL: light %d (%s) is an exact lamp, which the OpenGL path cannot render — it "
                             "reconstructs canned light sources only: resample the lamp into a .cls.exr or render "
                             "without --gl", i + 1, L->spec ? L->spec : "?");
        if (L->lf->ns > 1 << 14 || L->lf->nt > 1 << 14)
            return cls_error(ctx, CLS_ERR_LIMIT, s->path, 0, "OpenGL: light %d's st grid %d x %d is too large for a texture", i + 1, L->lf->ns, L->lf->nt);
    }
    float *img = calloc(npx, sizeof(float));
    if (!img) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "OpenGL: out of memory for a %d x %d image", W, H);
    gl_env env;
    cls_status st = env_open(&env, ctx);
    if (st) { free(img); return st; }
    gl_res res;
    memset(&res, 0, sizeof res);
    st = render(img, mask, ctx, s, W, H, &res, o);
    res_free(&res);
    glFinish();
    env_close(&env);
    if (st) { free(img); return st; }
    *out = img;
    if (w) *w = W;
    if (h) *h = H;
    return CLS_OK;
}
