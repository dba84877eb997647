/* cls_resample.h — the resample module: scattered samples to the two-plane grid, with
 * FLANN. Depends on core only; rays arrive through core's cls_ray_source callback so that any
 * reader (TM-25, a synthetic sampler) can stream them without this module knowing it. */
#ifndef CLS_RESAMPLE_H
#define CLS_RESAMPLE_H

#include "cls_core.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum cls_resample_method {
    CLS_RESAMPLE_BINNED = 0,   /* default: tent-deposit histogram, FLANN kNN over occupied
                                  cells for adaptive smoothing of sparse nodes */
    CLS_RESAMPLE_NODE_KNN = 1, /* textbook baseline: one FLANN kNN query per grid node over
                                  all rays (kept for comparison, see bench/) */
    CLS_RESAMPLE_KDE = 2       /* focus-aware kernel estimate: each ray scattered with a
                                  Gaussian in (focus-plane point, tangent), bandwidths
                                  smooth_uv and smooth_st (docs/RESAMPLING.md) */
} cls_resample_method;

typedef enum cls_resample_deposit {
    CLS_DEPOSIT_HAT = 0,      /* default: each ray split over its 16 nodes by the hat weights */
    CLS_DEPOSIT_NEAREST = 1   /* each ray to the node of its grid cell: sharper, noisier */
} cls_resample_deposit;

/* Held-out validation (docs/RESAMPLING.md, "Held-out validation"): candidates are built from
 * the even rays and scored on receiver planes against the odd rays, the best is built from
 * all rays, and the light field carries the chosen candidate's per-plane errors. */
typedef enum cls_resample_validation {
    CLS_VALIDATE_ON = 0,  /* default */
    CLS_VALIDATE_OFF = 1  /* one build, no checks (half the passes) */
} cls_resample_validation;

typedef struct cls_resample_opts {
    int nu, nv, ns, nt;        /* the grid; the ray path takes all four 0 for its default
                                  (docs/RESAMPLING.md): 16,16,64,64, or 16,16,128,128 where the
                                  held-out validation shows that the finer st grid predicts
                                  better */
    int have_box;
    cls_box box;               /* used when have_box */
    double h;                  /* st-plane distance; <= 0: 4 box sizes */
    cls_resample_method method;
    cls_resample_deposit deposit; /* binned method only */
    int k;                     /* neighbours, 1..1024 (knn: at least 2) */
    double smooth_uv, smooth_st; /* KDE bandwidths in grid cells, (0, 16]: sigma_x in uv cells
                                  of the face, sigma_tau in st cells' tangent width */
    double window_quantile;    /* fraction of the total flux allowed outside the st window
                                  on each side of each slab, (0, 0.5) */
    double max_tan;            /* st windows never reach beyond this tangent (> 0) */
    double min_thickness;      /* a box from the rays' extent is grown so that every edge
                                  is at least this fraction of the longest (1: the cube);
                                  < 0 (the default): chosen by held-out validation between
                                  the extent (0) and the cube (1), the cube without it */
    cls_resample_validation validation;
    void (*progress_fn)(void *user, double fraction); /* optional; the library never prints */
    void *progress_user;
    /* Several processes, one result (cls_reduce.h, docs/SCALE.md); NULL: one process. Rays:
     * each process passes its own share of the set as src (its first_index where the share
     * starts); every pass's sums are combined, and every process returns the same light field
     * (to the order of the additions). Pixels: each process reads frames
     * [n rank / size, n (rank + 1) / size) of src. Not with the knn method. Borrowed. */
    const cls_reduce *reduce;
    /* Bytes one pass over src reads from its file (the file's size, or this process's byte
     * range of it); 0: unknown. Beyond 2 x 10^7 rays the validation builds its candidates
     * from a share of 10^7 rays: it is held in memory (560 MB) when the file is larger than
     * half of cls_mem_physical() (or its size is unknown), since then every pass would read
     * the disk; a smaller file stays in the page cache and its share is streamed from it
     * (docs/RESAMPLING.md, "Large files"). The same numbers either way. */
    uint64_t source_bytes;
} cls_resample_opts;

#define CLS_RESAMPLE_MAX_CAND 3
typedef struct cls_resample_report {
    uint64_t rays;
    uint64_t read_local;       /* rays (pixel path: frames) this process read: all of them with
                                  one process, its share with opts.reduce */
    double flux_in;            /* sum over input rays */
    double flux_out;           /* flux of the resulting light field */
    double coverage;           /* fraction of flux_in inside the slabs' windows */
    double flux_missed_box;    /* rays whose line misses the box */
    double flux_missed_window; /* rays outside their slab's st window */
    size_t nodes_total, nodes_nonzero, nodes_smoothed;
    /* binned: index = listing the sparse nodes, query = finding their balls' radii;
       knn and pixels: FLANN's index build and queries */
    double seconds_pass1, seconds_bin, seconds_index, seconds_query, seconds_total;
    int nu, nv, ns, nt;
    int k;
    double smooth_uv, smooth_st;   /* KDE bandwidths used (cells) */
    double min_thickness;          /* the box shape used (see the options) */
    int n_candidates;              /* validation: candidates tried (0: not validated): the
                                      box shapes at the default grid, then the chosen shape
                                      with the st grid refined (unless the grid was given) */
    int chosen;                    /* the index of the one built */
    double candidate_thickness[CLS_RESAMPLE_MAX_CAND], candidate_score[CLS_RESAMPLE_MAX_CAND];
                                   /* their min_thickness and held-out RMS error */
    int candidate_res[CLS_RESAMPLE_MAX_CAND][4]; /* their grid */
    double candidate_coverage[CLS_RESAMPLE_MAX_CAND]; /* the flux fraction their windows kept */
    double candidate_gain[CLS_RESAMPLE_MAX_CAND], candidate_gain_sd[CLS_RESAMPLE_MAX_CAND];
                                   /* refined grid: mean squared error gained over the default
                                      grid and its standard deviation (NaN for the others) */
    int n_checks;                  /* the chosen candidate's checks, as in the light field */
    cls_lf_check checks[CLS_LF_MAX_CHECKS];
    double seconds_validation;     /* the validation's share of seconds_total */
    double focus_depth[CLS_SLABS]; /* KDE focus depth below each face (m) */
} cls_resample_report;

/* The options are taken as given: these two functions are the only defaults (a field out of
 * its range is a CLS_ERR_USAGE, never replaced), so a caller starts from the path's own and
 * changes what it needs; a NULL opts means the path's defaults.
 * The ray path's (cls_resample_rays): the grid 0 (16,16,64,64, its st refined where the
 * validation shows it pays), k 8, box and thickness chosen by validation. */
void cls_resample_opts_default(cls_resample_opts *o);
/* The pixel path's (cls_resample_pixels): 16,16,96,96, k 8, the cube about the lamp's
 * envelope. */
void cls_resample_pixels_opts_default(cls_resample_opts *o);
/* Builds a light field from a ray stream (two streaming passes: extent and windows, then
 * deposit). Rays are never held in memory all at once by the default method. */
cls_status cls_resample_rays(cls_lightfield **out, cls_ctx *ctx, cls_ray_source *src,
                             const cls_resample_opts *opts, cls_resample_report *report);

/* ---------------------------------------------------------------- radiance samples (camera pixels) */

/* One lamp frame's merged pixels (docs/RESAMPLING.md §Camera pixels): goniometer angles, the
 * window `roi` (x0, y0, w, h in sensor pixels) and the rate image over it (DN/s at gain 1,
 * NaN = unusable) with its variance. Borrowed from the source until release(). */
typedef struct cls_pixel_frame {
    double outer_deg, inner_deg;
    int roi[4];
    const float *rate, *var;
    void *opaque; /* the source's own */
} cls_pixel_frame;

/* Frames on demand: get() may be called from several threads at once, each with its own
 * context `tctx` (its error is copied into the caller's context). */
typedef struct cls_frame_source {
    size_t n;
    cls_status (*get)(void *user, cls_ctx *tctx, size_t i, cls_pixel_frame *f);
    void (*release)(void *user, cls_pixel_frame *f);
    void *user;
    cls_quantity quantity;
    const char *name;
} cls_frame_source;

/* Resamples calibrated camera pixels into a light field. Every usable pixel becomes a
 * radiance sample L = rate / (S V) on its line in the lamp frame (cls_rig_pixel_line); the
 * box is opts->box when given, else the cube around `envelope` grown by 1 %; st windows
 * come from where the radiance falls; each node's value is the mean of the samples in its
 * cell, and nodes without samples are regressed from their k nearest sampled neighbours
 * (FLANN). weight = samples per node; sigma = standard error from pixel variance, the
 * photometric scale's sigma and the geometry's covariance. Grid defaults for pixels:
 * 16,16,96,96. */
cls_status cls_resample_pixels(cls_lightfield **out, cls_ctx *ctx, const cls_rig *rig, cls_box envelope,
                               cls_frame_source *src, const cls_resample_opts *opts,
                               cls_resample_report *report);

#ifdef __cplusplus
}
#endif
#endif
