/* cls_generators.h — the generators module: data whose truth is known, for verification
 * and for users without a measurement (docs/ARCHITECTURE.md §2):
 *   - the synthetic lamps, whose light field, intensity and illuminance are known exactly
 *     (lamps.c, lamp_<name>.c; docs/LAMPS.md);
 *   - ray synthesis: TM-25 ray files drawn from a lamp or from any sampler (rays.c), and
 *     rays drawn from a far-field table's luminous opening;
 *   - the camera simulator: a goniophotometer measurement set of a lamp, with the truth
 *     it was made from (synth_camera.c; docs/MEASUREMENT_SET.md §Simulator).
 * Depends on core, and on acquire for the files it writes (TM-25, measurement sets). */
#ifndef CLS_GENERATORS_H
#define CLS_GENERATORS_H

#include "cls_core.h"
#include "cls_acquire.h"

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
/* Parameters as (name, value) pairs, names carry their unit ("radius_m", "luminance_cd_per_m2"; docs/CLI.md). */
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
/* The lamp as an emitter (cls_geom.h) for the renderer and the verification: radiance,
 * box, quantity and name are the lamp's; *out borrows the lamp (its free is NULL). */
void cls_lamp_emitter(cls_emitter *out, const cls_lamp *lamp);
/* Opens "NAME" (without "lamp:") as an emitter that owns its lamp (free releases it): the
 * opener a scene's lamp:NAME lights need (cls_scene_load). CLS_ERR_USAGE for an unknown
 * name, with the list of lamps. `user` is unused. */
cls_status cls_lamp_open_emitter(cls_emitter *out, cls_ctx *ctx, const char *name, void *user);

/* ---------------------------------------------------------------- ray synthesis (rays.c) */

/* Draws cnt rays of block `stream`, whose first ray is ray `first` of the n_total drawn
 * (flux n_total-th of the total each). Called from several threads at once. */
typedef void (*cls_draw_fn)(const void *user, uint64_t seed, uint64_t stream, uint64_t first, size_t cnt,
                            uint64_t n_total, cls_ray *out);
/* Writes n rays drawn by `draw` to the TM-25 file `out`: blocks of 65536 drawn two at a
 * time in parallel and written in block order, so the file depends on n and seed only.
 * progress_fn (optional) is called with the fraction written. The file appears whole or
 * not at all (acquire's TM-25 writer). */
cls_status cls_rays_write(cls_ctx *ctx, const char *out, const cls_tm25_write_info *info, uint64_t n, uint64_t seed,
                          cls_draw_fn draw, const void *user, void (*progress_fn)(void *user, double fraction),
                          void *progress_user);
/* n rays of equal flux (sum = the lamp's flux) of a synthetic lamp into a TM-25 file,
 * named and described after the lamp. */
cls_status cls_lamp_write_rays(cls_ctx *ctx, const char *out, const cls_lamp *lamp, uint64_t n, uint64_t seed,
                               void (*progress_fn)(void *user, double fraction), void *progress_user);
/* A ray stream that draws blocks from a far-field table's luminous opening (deterministic:
 * block k is stream k of the seed), n rays in all; the table must outlive it. Free with
 * cls_ff_ray_source_free. */
cls_status cls_ff_ray_source(cls_ray_source *rs, cls_ctx *ctx, const cls_farfield *ff, uint64_t n, uint64_t seed);
void cls_ff_ray_source_free(cls_ray_source *rs);

/* ---------------------------------------------------------------- camera simulator (synth_camera.c) */

/* Simulator: `cls synth camera` (docs/MEASUREMENT_SET.md §Simulator). Renders a measurement
 * of a synthetic lamp into `dir` (created; must not exist or be empty): manifest, images,
 * and truth.json holding every true parameter. */
typedef struct cls_synth_camera_opts {
    uint64_t seed;          /* >= 1 */
    double cap_step_deg;    /* angular step in the dense cap around +z, 0.25 .. 15 deg */
    double sphere_step_deg; /* angular step where the survey saw light, 0.5 .. 90 deg */
    double survey_step_deg; /* angular step of the survey of the whole sphere, from the
                               sphere step to 90 deg; <= 0: 10 deg or the sphere step */
    int n_target;           /* target poses, 0 .. 1000 */
    int n_exposures;        /* per position, 3 .. 6 */
    double distance_m;      /* nominal camera distance: 3 lamp radii .. 100 m */
    void (*progress_fn)(void *user, double fraction);
    void *progress_user;
    cls_rig *truth_out;     /* optional: receives the true rig (what truth.json holds) */
} cls_synth_camera_opts;
/* The defaults (the only ones: the options are taken as given, a field out of range is a
 * CLS_ERR_USAGE; NULL opts means these): seed 1, cap 1.25 deg, sphere 2.5 deg, 40 target
 * poses, 3 exposures, 0.8 m. */
void cls_synth_camera_opts_default(cls_synth_camera_opts *o);
cls_status cls_synth_camera(cls_ctx *ctx, const char *dir, const cls_lamp *lamp, const cls_synth_camera_opts *o);


#ifdef __cplusplus
}
#endif
#endif
