/* cls_verify.h — the verify module: how close a canned light source is to the truth
 * (docs/VERIFY.md, docs/ARCHITECTURE.md §8). The sources it compares — a canned source, an
 * exact synthetic lamp, the rays of a TM-25 file (or one half of them), a far-field file —
 * evaluated on receiver planes as cell means or point values and in the far field; the
 * verification itself with the point-source baseline and, against rays, the rays' own
 * noise subtracted. `cls verify`, `cls render`, `cls compare` and the demo use it.
 * Depends on core, acquire (TM-25), photometry (IES, EULUMDAT) and generators (lamps). */
#ifndef CLS_VERIFY_H
#define CLS_VERIFY_H

#include "cls_core.h"
#include "cls_acquire.h"
#include "cls_photometry.h"
#include "cls_generators.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum { CLS_SRC_CANNED, CLS_SRC_TM25, CLS_SRC_LAMP, CLS_SRC_FARFIELD } cls_source_kind;

/* A source opened by cls_source_open owns what it holds (closed by cls_source_close); one
 * made by hand (kind CLS_SRC_CANNED with lf set, as cls_verify_run does for the light field
 * it judges) borrows it and is not closed. */
typedef struct cls_source {
    cls_source_kind kind;
    const char *spec;       /* as given on the command line */
    cls_lightfield *lf;     /* CLS_SRC_CANNED */
    cls_lamp *lamp;         /* CLS_SRC_LAMP */
    cls_tm25_reader *tm25;  /* CLS_SRC_TM25 */
    cls_farfield *ff;       /* CLS_SRC_FARFIELD (IES or EULUMDAT file) */
    cls_quantity quantity;
    cls_box box;            /* the source's box (for TM-25 the rays' extent) */
    cls_ray_source rays;    /* CLS_SRC_TM25: the rays binned on planes and in the far field: the
                               file's, or one half of them (cls_source_half) */
    cls_ray_source whole;   /* CLS_SRC_TM25: the file's rays (rays borrows it: do not copy a
                               cls_source after cls_source_half) */
    int half;               /* 0: all rays; 1 + parity after cls_source_half */
} cls_source;

/* Opens `spec`: "lamp:NAME", a .cls.exr file, a TM-25 file (by content), or an IES / EULUMDAT
 * file (.ies / .ldt, or IES by its first line); far-field diagnostics go to diags if given. */
cls_status cls_source_open(cls_source *s, cls_ctx *ctx, const char *spec);
cls_status cls_source_open_diags(cls_source *s, cls_ctx *ctx, const char *spec, cls_diags *diags);
/* As cls_source_open, but a TM-25 file's rays are not read (s->box stays empty): for a caller
 * that makes its own pass over them (cls info), so a large file is read once. */
cls_status cls_source_open_unscanned(cls_source *s, cls_ctx *ctx, const char *spec);
/* Whether a path names a far-field file by its extension or first line. */
int cls_is_farfield_file(const char *path, int *is_ldt);
cls_farfield *cls_source_farfield_table(cls_source *s); /* the source's table, or NULL */
void cls_source_close(cls_source *s);
/* For bindings (python/cls, docs/PYTHON.md), which cannot hold the struct: a source on the heap
 * with its spec copied, or NULL (the context says why); cls_source_delete closes and frees it
 * (NULL accepted). The accessors return what it holds (NULL when it holds no such thing). */
cls_source *cls_source_new(cls_ctx *ctx, const char *spec);
void cls_source_delete(cls_source *s);
cls_source_kind cls_source_kind_of(const cls_source *s);
cls_quantity cls_source_quantity_of(const cls_source *s); /* photometric or radiometric */
cls_lightfield *cls_source_lightfield(cls_source *s);
cls_tm25_reader *cls_source_tm25(cls_source *s);
cls_lamp *cls_source_lamp(cls_source *s);
/* The source's box (for TM-25 the rays' start-point extent; for a far-field file its opening). */
cls_box cls_source_box(const cls_source *s);
/* The default receiver side at z for this source (cls_receiver_default_size of its box). */
double cls_source_default_size(const cls_source *s, double z);
/* Restricts a TM-25 source to every other ray, those whose index has the parity (0 even,
 * 1 odd), for a split-half measurement; *flux (if not NULL: it costs a pass) receives the half's flux. */
cls_status cls_source_half(cls_source *s, cls_ctx *ctx, int parity, double *flux);

/* A receiver plane z = z_m, square of side size_m, n x n cells (row j = y index). sub says
 * what a cell's value is for the sources evaluated at points (canned sources, exact lamps,
 * far fields): 0 = the value at the cell centre (a point value), K >= 1 = the cell mean from
 * K x K points per cell (for canned sources with their uv quadrature points spread over the
 * K x K, so receiver area and emitter are integrated together). Rays are binned: cell means. */
typedef struct cls_receiver { double z_m, size_m; int n, sub; } cls_receiver;
/* The points per cell edge for cell means on an n-cell grid: at least 2, so that n K >= 256,
 * at most 8 (so 32 cells take 8 x 8 points, as the split-half measurement of docs/RESAMPLING.md). */
int cls_receiver_default_sub(int n);
/* The default side of a receiver plane at z for a source box: its larger xy edge plus
 * 2 (z - box top) tan 60 deg, or plus 2 z tan 60 deg when the plane cuts the box. */
double cls_receiver_default_size(cls_box box, double z);
/* The mean of f over cell (i, j) from k x k points on the cell's midpoint grid; f gets the
 * point and its index m = b k + a (for spreading per-point offsets). */
double cls_receiver_cell_mean(const cls_receiver *pl, int i, int j, int k, double (*f)(const void *user, cls_vec3 p, int m),
                     const void *user);
static inline cls_vec3 cls_receiver_point(const cls_receiver *p, int i, int j) {
    return cls_v3(-0.5 * p->size_m + (i + 0.5) * p->size_m / p->n,
                  -0.5 * p->size_m + (j + 0.5) * p->size_m / p->n, p->z_m);
}
/* Illuminance on the plane (normal -z) into E[n*n], point values or cell means as pl->sub
 * says; for TM-25 the rays are propagated and binned, and noise2[n*n] (if not NULL) receives
 * the variance of each binned cell. quad (if not NULL) receives the estimated relative L2
 * error of the cell means' quadrature ((centre values - means) / (K^2 - 1), the midpoint
 * rule's h^2 law), 0 for binned rays, NaN for point values. */
cls_status cls_source_receiver(cls_source *s, cls_ctx *ctx, const cls_receiver *pl, double *E, double *noise2, double *quad);
/* A phrase for what the cells hold: "cell means (binned rays)", "cell means (K x K points)"
 * or "point values at cell centres". */
const char *cls_receiver_values(const cls_source *s, const cls_receiver *pl, char *buf, size_t size);

/* Far-field intensity on the 5 deg x 5 deg verification grid (C 0..355, gamma 0..180):
 * NC x NG values, index g*NC + c. For TM-25: rays binned by direction into cells centred
 * on the grid points; for a light field: averaged over the same cells (cell_avg = 1) or at
 * the grid points. var (NULL, or NC x NG values): for TM-25 the variance of each binned cell
 * (the sum of its rays' flux squared, over the cell's solid angle squared), NaN for the
 * other sources. */
#define CLS_VERIFY_FF_NC 72
#define CLS_VERIFY_FF_NG 37
cls_status cls_source_farfield(cls_source *s, cls_ctx *ctx, int cell_avg, double *I, double *var);
/* Intensity in direction w interpolated from a far-field grid (for point-source baselines). */
double cls_verify_ff_lookup(const double *I, cls_vec3 w);

double cls_rel_l2(const double *a, const double *ref, size_t n);

/* The verification of docs/VALIDATE.md (used by `verify` and `demo`). Every plane's values
 * are cell means on both sides (rays binned; canned sources, exact lamps and point sources
 * integrated over the cell, quad_rel estimating that quadrature's error) unless sub is 0. */
typedef struct cls_verify_plane {
    double boxes, z_m, size_m; /* boxes: NaN for a plane given by z */
    double E_rel_l2, E_rel_l2_ps, noise_rel_l2; /* noise: NaN unless the reference is rays */
    double E_true, E_true_ps;  /* sqrt(rel_l2^2 - noise^2) (rays only), NaN otherwise */
    double E_true_hi;          /* one-sided 95 % upper bound of E_true (rays only) */
    double raw_rel_l2, raw_true; /* split half: the building half's rays binned; NaN otherwise */
    double quad_rel;           /* estimated quadrature error of the canned source's cell means */
} cls_verify_plane;
typedef struct cls_verify_result {
    double flux, flux_ref, flux_rel_err, farfield_rel_l2;
    double farfield_noise_rel_l2, farfield_true; /* rays: the binned far field's noise, and the error
                                                    with it taken out; NaN for the other references */
    double ref_error; /* stated relative error of the reference (lamps) or NaN */
    int nplanes, sub;
    cls_verify_plane planes[8];
} cls_verify_result;
#define CLS_VERIFY_MAX_PLANES 8
typedef struct cls_verify_opts {
    int res;    /* cells per plane edge */
    int sub;    /* points per cell edge for cell means, 0 = point values, -1 = cls_receiver_default_sub */
    int nplanes;
    double boxes[CLS_VERIFY_MAX_PLANES]; /* planes at box top + boxes[i] box sizes, unless z[i] > 0 */
    double z[CLS_VERIFY_MAX_PLANES], size[CLS_VERIFY_MAX_PLANES]; /* size <= 0: the rule */
    cls_source *raw; /* split half: the rays the canned source was built from, or NULL */
    double flux_in;  /* split half: their flux (the flux error is against it) */
    /* optional: called with the fraction done (after each far field and each plane's
     * sources); the library never prints */
    void (*progress_fn)(void *user, double fraction);
    void *progress_user;
} cls_verify_opts;
/* The default: planes at 1, 2, 5, 10 box sizes, CLS_VERIFY_RES cells, default cell means. */
void cls_verify_opts_default(cls_verify_opts *o);
#define CLS_VERIFY_RES 64
cls_status cls_verify_run(cls_ctx *ctx, const cls_lightfield *lf, cls_source *ref, const cls_verify_opts *o,
                          cls_verify_result *out);

#ifdef __cplusplus
}
#endif
#endif
