/* cls_render.h — the render module: reconstruction of canned light sources in scenes, by
 * ray tracing on the CPU (quadrilinear, shadows toward the uv sample points) and by the
 * paper's OpenGL projective-texture method (headless EGL). Depends on core only: a light
 * written lamp:NAME is an emitter (cls_geom.h) that the caller's opener makes.
 * Scene files are documented in docs/SCENE.md. */
#ifndef CLS_RENDER_H
#define CLS_RENDER_H

#include "cls_core.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct cls_scene cls_scene;

/* How a scene file's lights are found. */
typedef struct cls_scene_opts {
    /* Replaces every light named "@light" in the file (a .cls.exr path or lamp:NAME, taken
     * as given, not relative to the scene); NULL: such a light is an error. */
    const char *light_override;
    /* Opens a light written lamp:NAME (NAME without "lamp:") as an emitter that the scene
     * then owns (its free is called with the scene's). NULL: such lights are refused. The
     * generators module's cls_lamp_open_emitter opens the synthetic lamps. */
    cls_status (*open_emitter)(cls_emitter *out, cls_ctx *ctx, const char *name, void *user);
    void *open_user;
} cls_scene_opts;
/* No override, no opener. */
void cls_scene_opts_default(cls_scene_opts *o);
/* Loads a scene file (docs/SCENE.md); o NULL: cls_scene_opts_default's. Errors name the
 * file and line. */
cls_status cls_scene_load(cls_scene **out, cls_ctx *ctx, const char *path, const cls_scene_opts *o);
void cls_scene_free(cls_scene *s);
/* Image size the scene's camera asks for. */
void cls_scene_resolution(const cls_scene *s, int *w, int *h);

typedef struct cls_render_opts {
    int width, height;   /* 0: the scene's camera resolution */
    int sub;             /* quadrature points per uv cell and axis (CPU; <= 0: 2) */
    int threads;         /* 0: OpenMP's default */
    /* optional: called with the fraction done (CPU: rows; OpenGL: uv rows of the projected
     * st images), from the calling thread only; the library never prints */
    void (*progress_fn)(void *user, double fraction);
    void *progress_user;
    /* CPU: several processes, one image (cls_reduce.h, docs/SCALE.md): each renders its bands
     * of rows and every process returns the whole image, the same as one process's bit for
     * bit (each pixel is computed by one process). NULL: one process. Borrowed. */
    const cls_reduce *reduce;
} cls_render_opts;

/* A rendered image: w x h luminance (cd/m^2 of the diffuse surfaces), row 0 at the top.
 * Free with free(). Pixels that see no surface are 0; `mask` (may be NULL, owned by the
 * caller, w*h bytes) gets 1 where a surface is seen. */
cls_status cls_render_cpu(float **out, int *w, int *h, unsigned char *mask, cls_ctx *ctx, const cls_scene *s,
                          const cls_render_opts *o);
/* The same with OpenGL (EGL, surfaceless; Mesa's llvmpipe without a GPU): per uv sample its
 * st image projected from the uv point, cos/r^2 attenuation, additive float blending, a
 * shadow map per projector. Constant in uv, bilinear in st (docs/RENDER.md).
 * CLS_ERR_INTERNAL with a message when no EGL/OpenGL 4.5 context can be made. */
cls_status cls_render_gl(float **out, int *w, int *h, unsigned char *mask, cls_ctx *ctx, const cls_scene *s,
                         const cls_render_opts *o);

#ifdef __cplusplus
}
#endif
#endif
