/* lamp_internal.h — private to generators/lamps.c and lamp_<name>.c (and tests/test_lamps.c,
 * which checks the internals the public numbers rest on). Not installed, not part of the API.
 *
 * A lamp is a table of operations plus the numbers every lamp has (box, flux, stated
 * errors, parameters); `impl` holds the lamp-specific geometry. All operations are const
 * and touch no shared mutable state, so callers may run them from many threads. */
#ifndef CLS_LAMP_INTERNAL_H
#define CLS_LAMP_INTERNAL_H

#include "cls_generators.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define CLS_LAMP_MAX_PARAMS 16

typedef struct cls_lamp_ops {
    double (*radiance)(const cls_lamp *lamp, cls_vec3 x, cls_vec3 w);
    double (*intensity)(const cls_lamp *lamp, cls_vec3 w);
    double (*illuminance)(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n);
    /* Draws n rays from an already seeded generator. */
    void (*sample)(const cls_lamp *lamp, cls_rng *rng, size_t n, cls_ray *out);
    void (*destroy)(cls_lamp *lamp); /* frees impl; may be NULL */
} cls_lamp_ops;

struct cls_lamp {
    const cls_lamp_ops *ops;
    const char *name;
    const char *description;
    cls_quantity quantity;
    cls_box box;
    double flux;
    double flux_rel_error;
    double illuminance_rel_error;
    size_t nparams;
    const char *param_name[CLS_LAMP_MAX_PARAMS];
    double param_value[CLS_LAMP_MAX_PARAMS];
    void *impl;
};

/* Constructors of the built-in lamps: fill a zeroed lamp (name and ops set by them). */
cls_status cls__lamp_disk_init(cls_lamp *lamp, cls_ctx *ctx);
cls_status cls__lamp_parabolic_init(cls_lamp *lamp, cls_ctx *ctx);
cls_status cls__lamp_projector_init(cls_lamp *lamp, cls_ctx *ctx);

/* ---- common numerics (lamps.c) */
void cls__lamp_add_param(cls_lamp *lamp, const char *name, double value);
/* Tight box of the surfaces -> the lamp box: a zero-thickness dimension is padded
 * symmetrically to 2 % of the largest edge. */
cls_box cls__lamp_pad_box(cls_box tight);
/* n-point Gauss-Legendre nodes and weights on [-1, 1] (n <= 256). */
void cls__gauss_legendre(int n, double *x, double *w);
/* Globally adaptive Gauss-Kronrod (7/15) integral of f over [a, b] to absolute tolerance
 * `tol`, with at most `maxint` (<= 1024) subintervals; *err (may be NULL) gets the summed
 * error estimate. */
typedef double (*cls__fn1)(double x, void *ud);
double cls__integrate(cls__fn1 f, void *ud, double a, double b, double tol, int maxint,
                      double *err);
/* An orthonormal basis (t, b) completing the unit vector n. */
void cls__onb(cls_vec3 n, cls_vec3 *t, cls_vec3 *b);
/* Cosine-weighted unit direction about the unit normal n from two uniforms. */
cls_vec3 cls__cosine_dir(cls_vec3 n, double u1, double u2);

/* ---- test hooks (the internals behind the public numbers) */
/* Disk: illuminance by the general-normal quadrature (used for every n != (0,0,-1)). */
double cls__disk_illuminance_quadrature(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n);
/* Parabolic: the radiance that the intensity formula assigns to the line (y, w), from
 * the line's projection (emitter disk, aperture ellipse, reflection cap ellipse). */
double cls__parabolic_intensity_integrand(const cls_lamp *lamp, cls_vec3 y, cls_vec3 w);
/* Parabolic: the radiance that the illuminance quadrature assigns to the line from the
 * aperture point y toward the receiver point p (shadow conic, cone test g(y) < 0). */
double cls__parabolic_illuminance_integrand(const cls_lamp *lamp, cls_vec3 p, cls_vec3 y);
/* Parabolic: illuminance at quadrature level 0 (the public one) or 1 (much finer: the
 * reference used to measure the stated error). */
double cls__parabolic_illuminance_level(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n, int level);
/* Parabolic: the flux by the two resolutions compared at creation. */
void cls__parabolic_flux_two(const cls_lamp *lamp, double *coarse, double *fine);
/* Parabolic: the flux that leaves through the aperture without reflection (lm). */
void cls__parabolic_flux_direct(const cls_lamp *lamp, double *direct);
/* Parabolic: the sampler, also returning how many emitter rays were started. */
void cls__parabolic_sample_counted(const cls_lamp *lamp, cls_rng *rng, size_t n, cls_ray *out,
                                   uint64_t *started);
/* Parabolic: flux the emitter itself emits (lm) and the largest angle from +z (rad) of
 * any reflected ray that reaches the aperture. */
double cls__parabolic_emitter_flux(const cls_lamp *lamp);
double cls__parabolic_gamma_max(const cls_lamp *lamp);
/* Projector: the slide's transmittance at (x, y) on the slide plane (0 outside: the mask). */
double cls__projector_slide_transmittance(const cls_lamp *lamp, double x, double y);
/* Projector: illuminance at quadrature level 0 (the public one: 16-point Gauss-Legendre) or
 * 1 (32 points: the reference used to measure the stated error). */
double cls__projector_illuminance_level(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n, int level);
/* Projector: the flux by the two Gauss-Legendre orders compared at creation. */
void cls__projector_flux_two(const cls_lamp *lamp, double *coarse, double *fine);

#endif
