/* internal_resample.h — helpers shared by the ray resampler (resample.c) and the pixel
 * resampler (pixels.c). Private to resample/: not installed, not seen by other modules. */
#ifndef CLS_INTERNAL_RESAMPLE_H
#define CLS_INTERNAL_RESAMPLE_H

#include "cls_core.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>

/* st-window histograms: RS_HIST bins in tan(theta) over [-max_tan, max_tan] per side, plus
 * an underflow bin [0] and an overflow bin [RS_HIST + 1]. */
#define RS_HIST 4096
/* st windows are never thinner than +-RS_MIN_TAN (ray path) */
#define RS_MIN_TAN 0.02

static inline int rs_hist_bin(double q, double max_tan) {
    if (q < -max_tan) return 0;
    if (q >= max_tan) return RS_HIST + 1;
    int b = 1 + (int)((q + max_tan) / (2 * max_tan) * RS_HIST);
    return b > RS_HIST ? RS_HIST : b;
}
/* The same with the bins per unit of q given (scale = RS_HIST / (2 max_tan)): a multiplication
 * instead of a division, for the camera path's per-pixel histograms. A q within a rounding
 * error of a bin's edge may fall in the bin beside. */
static inline int rs_hist_bin_scaled(double q, double max_tan, double scale) {
    if (q < -max_tan) return 0;
    if (q >= max_tan) return RS_HIST + 1;
    int b = 1 + (int)((q + max_tan) * scale);
    return b > RS_HIST ? RS_HIST : b;
}

/* Lower (upper = 0) or upper (upper = 1) tangent of a histogram `h` (RS_HIST + 2 bins)
 * leaving at most `allow` weight outside. */
static inline double rs_window_edge(const double *h, int upper, double allow, double max_tan) {
    double bw = 2 * max_tan / RS_HIST, acc = 0;
    if (!upper) {
        if (h[0] > allow) return -max_tan;
        acc = h[0];
        for (int b = 1; b <= RS_HIST; b++) {
            if (acc + h[b] > allow) return -max_tan + (b - 1) * bw;
            acc += h[b];
        }
        return max_tan;
    }
    if (h[RS_HIST + 1] > allow) return max_tan;
    acc = h[RS_HIST + 1];
    for (int b = RS_HIST; b >= 1; b--) {
        if (acc + h[b] > allow) return -max_tan + b * bw;
        acc += h[b];
    }
    return -max_tan;
}

/* The grid cell (of n over [x0, x1]) that x falls in, clamped: the node whose Voronoi cell
 * holds x, nodes sitting at cell centres. */
static inline int rs_cell_of(double x, double x0, double x1, int n) {
    int i = (int)floor((x - x0) / (x1 - x0) * n);
    return i < 0 ? 0 : i >= n ? n - 1 : i;
}

/* Node (iu,iv,is,it) of a slab index (the inverse of cls_lf_index). */
static inline void rs_unindex(const cls_lightfield *lf, size_t idx, int q[4]) {
    q[2] = (int)(idx % (size_t)lf->ns); idx /= (size_t)lf->ns;
    q[3] = (int)(idx % (size_t)lf->nt); idx /= (size_t)lf->nt;
    q[0] = (int)(idx % (size_t)lf->nu); idx /= (size_t)lf->nu;
    q[1] = (int)idx;
}

/* ---------------------------------------------------------------- focus-aware kernel (kde.c) */

/* Per-slab kernel: bandwidths sigma_x (m, in the focus plane) and sigma_tau (tangent), and
 * the focus depth below the face (m). */
typedef struct rs_kde_params {
    double sigma_x[CLS_SLABS], sigma_tau[CLS_SLABS], depth[CLS_SLABS];
} rs_kde_params;

/* Per-thread lists of one ray's kernel factors and their products. */
typedef struct kde_scratch { struct kde_node *a, *b; double *w; } kde_scratch;
kde_scratch *rs_kde_scratch_new(void);
void rs_kde_scratch_free(kde_scratch *s);

/* Scatters one ray (slab k, coordinates c, flux) onto phi / phi2 / cnt of that slab (phi2
 * NULL: the squares are not kept). */
void rs_kde_scatter(const cls_lightfield *lf, int k, const rs_kde_params *kp, const double c[4], double flux,
                    double *phi, double *phi2, float *cnt, kde_scratch *scr);

/* Flux-weighted depth of the rays' start points below a face, for the focus depth. */
typedef struct rs_focus_moments { double w, depth; } rs_focus_moments;
void rs_focus_add(rs_focus_moments *m, const cls_slab *sl, cls_vec3 start, double f);
double rs_focus_depth(const rs_focus_moments *m, double dmax);

/* ---------------------------------------------------------------- held-out validation (validate.c) */

#define RS_VAL_N 32                         /* cells per side of a receiver plane */
#define RS_VAL_CELLS (RS_VAL_N * RS_VAL_N)
#define RS_VAL_MAX CLS_LF_MAX_CHECKS        /* planes: 3 per direction, 6 directions */
#define RS_VAL_MIN_RAYS 1000                /* held-out rays a plane needs to be scored */
#define RS_VAL_MAX_SHARE 10000000           /* rays in each share of the split, at most */
#define RS_HUGE_MAX_RAYS 20000000           /* rays up to which the deposit grids and the light
                                               field get huge pages: their page faults are then
                                               a large part of the run (0.1-0.3 s a build);
                                               beyond, the resident memory matters more
                                               (docs/RESAMPLING.md, "Large files") */

typedef struct rs_val_plane {
    int face, axis, sign;     /* the direction (a face index), its axis and sign */
    double dist, coord, side; /* distance in front of the extent, plane coordinate, square side */
    double c1, c2;            /* the square's centre on the other two axes */
    double held[RS_VAL_CELLS], held2[RS_VAL_CELLS]; /* held-out flux and flux^2 per cell */
    uint64_t held_n;
} rs_val_plane;

typedef struct rs_val { int n; rs_val_plane p[RS_VAL_MAX]; } rs_val;

/* The planes for the rays' start-point extent and their flux per direction (+x -x +y -y +z -z
 * by each ray's largest direction component); returns their number. */
int rs_val_planes(rs_val *v, cls_box extent, const double dir_flux[6]);
void rs_val_add_ray(rs_val *v, const cls_ray *r);
/* The flux per cell of every plane (n x RS_VAL_CELLS) from `lines` lines of equal flux drawn
 * from a light field, and the lines' sum of squared flux per cell; 0 when out of memory.
 * lf: the geometry (its arrays are not read). The radiance of node i of slab k is
 * L = (float)(phi[k][i] / G[k][i]) (0 where G is 0), as the build stores it: phi the spread
 * deposit, G the node etendues, both needed only at the listed nodes (G[k] NULL: the slab
 * holds no flux). list[k]: slab k's nlist[k] nodes in a fixed order, every node with L > 0
 * among them (the build's touched nodes): only those are visited. R (NULL: one process): the
 * processes share the nodes and add their counts, the same numbers as one process's.
 * CLS_ERR_NOMEM (in ctx) when out of memory. */
cls_status rs_val_predict(cls_ctx *ctx, const cls_reduce *R, rs_val *v, const cls_lightfield *lf,
                          const double *const phi[CLS_SLABS], const float *const G[CLS_SLABS],
                          const size_t *const list[CLS_SLABS], const size_t nlist[CLS_SLABS], uint64_t lines,
                          double *pred, double *pred2);
/* Per-plane error and noise (NaN where a plane has too few held-out rays); returns the RMS
 * error over the scored planes (NaN when none). */
double rs_val_score(rs_val *v, const double *pred, const double *pred2, double *err, double *noise);
/* How much better B predicts the held-out rays than A: *gain = the mean over the scored
 * planes of (err_A^2 - err_B^2) (unclamped), *sd its standard deviation from the held-out
 * rays' and both line sets' noise. 0 if no plane is scored. */
int rs_val_compare(rs_val *v, const double *pa, const double *pa2, const double *pb, const double *pb2, double *gain, double *sd);

#endif
