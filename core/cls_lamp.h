/* cls_lamp.h — the synthetic lamps whose light field is known exactly.
 * Part of the core module; include "cls_core.h" for all of it (docs/ARCHITECTURE.md §2). */
#ifndef CLS_LAMP_H
#define CLS_LAMP_H

#include "cls_ctx.h"
#include "cls_geom.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct cls_lamp cls_lamp;

size_t cls_lamp_count(void);
const char *cls_lamp_name_at(size_t i);
/* A built-in lamp with its default parameters; CLS_ERR_USAGE for an unknown name. */
cls_status cls_lamp_create(cls_lamp **out, cls_ctx *ctx, const char *name);
void cls_lamp_free(cls_lamp *lamp);
const char *cls_lamp_name(const cls_lamp *lamp);
const char *cls_lamp_description(const cls_lamp *lamp);
cls_quantity cls_lamp_quantity(const cls_lamp *lamp);
/* Box enclosing every emitting or reflecting surface (the default canned-source box). */
cls_box cls_lamp_box(const cls_lamp *lamp);
/* Exact total flux (lm) and the stated relative error of that number (0 if closed form). */
double cls_lamp_flux(const cls_lamp *lamp);
double cls_lamp_flux_rel_error(const cls_lamp *lamp);
/* Parameters as (name, value) pairs, names carry their unit ("radius_m", "luminance"). */
size_t cls_lamp_param_count(const cls_lamp *lamp);
const char *cls_lamp_param_name(const cls_lamp *lamp, size_t i);
double cls_lamp_param_value(const cls_lamp *lamp, size_t i);
/* Exact radiance (cd/m^2) along the line through x with unit direction w, outgoing. */
double cls_lamp_radiance(const cls_lamp *lamp, cls_vec3 x, cls_vec3 w);
/* Exact far-field intensity (cd) in unit direction w, about the lamp-frame origin. */
double cls_lamp_intensity(const cls_lamp *lamp, cls_vec3 w);
/* Ground-truth illuminance (lx) at p on a surface with unit normal n, outside the box,
 * and the stated bound on its relative error (for the L2 norm over a receiver plane). */
double cls_lamp_illuminance(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n);
double cls_lamp_illuminance_rel_error(const cls_lamp *lamp);
/* Draws n rays with equal flux (sum = exact flux) from the lamp's emitting surfaces;
 * stream `k` of `seed`, so blocks drawn in parallel are reproducible. Thread-safe. */
void cls_lamp_sample_rays(const cls_lamp *lamp, uint64_t seed, uint64_t stream,
                          size_t n, cls_ray *out);

#ifdef __cplusplus
}
#endif
#endif
