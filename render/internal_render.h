/* internal_render.h — the scene as render/ sees it; shared by scene.c (parser), cpu.c and
 * gl.c. Not part of the public API. */
#ifndef CLS_INTERNAL_RENDER_H
#define CLS_INTERNAL_RENDER_H

#include "cls_render.h"

/* A parallelogram: origin + a*e1 + b*e2, a, b in [0,1]; diffuse (Lambertian) reflectance.
 * Boxes are stored as their six faces. Normal = normalize(e1 x e2) (the lit side; quads are
 * two-sided for occlusion, one-sided for shading: the side facing the camera is shaded with
 * the normal flipped toward it). */
typedef struct cls_quad {
    cls_vec3 origin, e1, e2, normal;
    double reflectance;
    long line;            /* where the scene file defined it */
} cls_quad;

/* A light: a canned light source or an emitter known by its radiance (an exact lamp), placed
 * by a pose: world = R * lamp + t (R a rotation, columns the lamp frame's axes in world
 * coordinates). */
typedef struct cls_scene_light {
    char *spec;           /* as written (or the override) */
    cls_lightfield *lf;   /* .cls.exr, or NULL */
    cls_emitter em;       /* lamp:NAME (em.radiance set), owned; else all zero */
    double R[3][3];
    cls_vec3 t;
    double scale;         /* multiplies the radiance */
    cls_box box;          /* the light's box in its lamp frame (the lf's or the emitter's) */
} cls_scene_light;

typedef struct cls_camera {
    cls_vec3 eye, look, up;
    double fov_deg;       /* vertical field of view */
    int width, height;
} cls_camera;

struct cls_scene {
    char *path;
    cls_camera cam;
    cls_quad *quads;
    int nquads;
    cls_scene_light *lights;
    int nlights;
};

/* Nearest hit of the ray o + t d (t in (tmin, tmax)) with the scene's quads; -1 if none. */
int cls_scene_hit(const cls_scene *s, cls_vec3 o, cls_vec3 d, double tmin, double tmax, double *t);
/* The camera ray through pixel (x + 0.5, y + 0.5), row 0 at the top. */
void cls_scene_camera_ray(const cls_scene *s, int w, int h, double px, double py, cls_vec3 *o, cls_vec3 *d);
/* World <-> lamp frame of light l. */
cls_vec3 cls_light_to_world_point(const cls_scene_light *l, cls_vec3 p);
cls_vec3 cls_light_to_world_dir(const cls_scene_light *l, cls_vec3 d);
cls_vec3 cls_world_to_light_point(const cls_scene_light *l, cls_vec3 p);
cls_vec3 cls_world_to_light_dir(const cls_scene_light *l, cls_vec3 d);

/* Illuminance (lx, times the light's scale) at world point P on a surface with unit normal n
 * (facing the side to be lit) from light l: cls_lf_illuminance's face quadrature (`sub`
 * points per uv cell and axis; an exact lamp uses 64*sub x 64*sub points per face, its
 * finer reference grid) with, when `shadows`, a shadow ray toward every quadrature point. cpu.c. */
double cls_render_light_illuminance(const cls_scene *s, const cls_scene_light *l, cls_vec3 P, cls_vec3 n, int sub,
                                    int shadows);

#endif
