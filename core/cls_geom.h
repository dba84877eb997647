/* cls_geom.h — vectors, boxes, rays and ray streams, frames, the photometric quantity, emitters
 * known by their radiance function and the random streams.
 * Part of the core module; include "cls_core.h" for all of it (docs/ARCHITECTURE.md §2). */
#ifndef CLS_GEOM_H
#define CLS_GEOM_H

#include "cls_ctx.h"

#include <math.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define CLS_PI 3.14159265358979323846

typedef struct cls_vec3 { double x, y, z; } cls_vec3;
typedef struct cls_box { cls_vec3 min, max; } cls_box;

static inline cls_vec3 cls_v3(double x, double y, double z) { cls_vec3 r = {x, y, z}; return r; }
static inline cls_vec3 cls_v3_add(cls_vec3 a, cls_vec3 b) { return cls_v3(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline cls_vec3 cls_v3_sub(cls_vec3 a, cls_vec3 b) { return cls_v3(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline cls_vec3 cls_v3_scale(cls_vec3 a, double s) { return cls_v3(a.x * s, a.y * s, a.z * s); }
static inline double cls_v3_dot(cls_vec3 a, cls_vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline cls_vec3 cls_v3_cross(cls_vec3 a, cls_vec3 b) {
    return cls_v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline double cls_v3_len(cls_vec3 a) { return sqrt(cls_v3_dot(a, a)); }
static inline cls_vec3 cls_v3_norm(cls_vec3 a) {
    double l = cls_v3_len(a);
    return l > 0 ? cls_v3_scale(a, 1.0 / l) : a;
}
static inline double cls_v3_get(cls_vec3 a, int axis) { return axis == 0 ? a.x : axis == 1 ? a.y : a.z; }
static inline void cls_v3_set(cls_vec3 *a, int axis, double v) {
    if (axis == 0) a->x = v; else if (axis == 1) a->y = v; else a->z = v;
}

/* Type-C photometric direction (degrees): gamma from +z, C from +x counter-clockwise seen
 * from the -z side, i.e. C90 along -y: d = (sin g cos C, -sin g sin C, cos g). */
cls_vec3 cls_dir_from_cgamma(double c_deg, double gamma_deg);
void cls_dir_to_cgamma(cls_vec3 d, double *c_deg, double *gamma_deg);

/* Size of a box used for "box sizes" in verification: its largest edge (m). */
double cls_box_size(cls_box b);
/* Slab intersection of the line p + t d with the box: returns 1 and the entry/exit
 * parameters when the line meets the box (t0 <= t1), 0 otherwise. */
int cls_box_line(cls_box b, cls_vec3 p, cls_vec3 d, double *t0, double *t1);

/* A ray: start point (m), unit direction, flux (lm or W as the source says). */
typedef struct cls_ray { cls_vec3 p, d; double flux; } cls_ray;

/* Photometric or radiometric quantity of a light field or source. */
typedef enum cls_quantity { CLS_LUMINANCE = 0, CLS_RADIANCE = 1 } cls_quantity;
const char *cls_quantity_name(cls_quantity q);      /* "luminance" / "radiance" */
const char *cls_quantity_flux_unit(cls_quantity q); /* "lm" / "W" */

/* A stream of rays: read() fills up to max rays and sets *n (0 at the end); rewind()
 * starts over (the resampler makes two passes). */
typedef struct cls_ray_source {
    cls_status (*read)(void *user, cls_ray *buf, size_t max, size_t *n);
    cls_status (*rewind)(void *user);
    void *user;
    cls_quantity quantity;
    const char *name; /* for messages */
    uint64_t first_index; /* the index of its first ray in the whole set: 0, or where this
                             process's share starts when one set is read by several
                             (cls_reduce.h); index-based splits (below, and the
                             resampler's validation) count from it */
} cls_ray_source;

/* Every other ray of `in`: those whose index (in->first_index, +1, +2, ... in the stream's
 * order) has the given parity (0: even, 1: odd) — the halves of a split-half measurement (the validation
 * builds from the even rays and scores on the odd ones). *out borrows `in`, which must
 * outlive it; cls_ray_source_half_free releases what the call allocated. */
cls_status cls_ray_source_half(cls_ray_source *out, cls_ctx *ctx, cls_ray_source *in, int parity);
/* The same for every period-th ray, those whose index is `phase` modulo `period` (half: 2,
 * parity); released with cls_ray_source_half_free too. out->first_index is the number of such
 * rays before in->first_index (its first ray's index among them). */
cls_status cls_ray_source_every(cls_ray_source *out, cls_ctx *ctx, cls_ray_source *in, uint64_t period, uint64_t phase);
void cls_ray_source_half_free(cls_ray_source *out);

/* A light known by its radiance function, not by a table: an exact synthetic lamp (the
 * generators module makes one of a lamp, cls_lamp_emitter) or any other model a caller
 * supplies. radiance() is the outgoing radiance along the line through x (lamp frame, m)
 * with unit direction w; box encloses everything that emits. The renderer and the
 * verification evaluate it without knowing what it is; free() (NULL: nothing to free)
 * releases self. */
typedef struct cls_emitter {
    double (*radiance)(const void *self, cls_vec3 x, cls_vec3 w);
    void (*free)(void *self);
    void *self;
    cls_box box;
    cls_quantity quantity;
    const char *name; /* for messages */
} cls_emitter;

/* Small, fast, seeded random numbers (xoshiro256**); deterministic across platforms. */
typedef struct cls_rng { uint64_t s[4]; } cls_rng;
void cls_rng_seed(cls_rng *r, uint64_t seed);
uint64_t cls_rng_next(cls_rng *r);
double cls_rng_uniform(cls_rng *r); /* [0, 1) */
/* Independent stream number `k` of a seed (for parallel sampling). */
void cls_rng_stream(cls_rng *r, uint64_t seed, uint64_t k);

#ifdef __cplusplus
}
#endif
#endif
