/* Camera pixels to the two-plane grid (docs/RESAMPLING.md §Camera pixels).
 *
 *   1. One parallel pass over the frames (OpenMP, dynamic): every usable pixel's line in
 *      the lamp frame (the line cls_rig_pixel_line gives: the camera centre and the
 *      undistorted pixel direction, turned into the lamp frame once per frame) becomes a
 *      radiance sample L = rate / (S V), var_L = var / (S V)^2 on the slab it leaves the box
 *      through. Samples are kept compactly (16 bytes: u, v and the two st tangents as
 *      16-bit fixed point, L and var_L as floats) in per-thread blocks; radiance-weighted
 *      histograms of the st tangents are filled on the way.
 *   2. st windows per slab from those histograms (window_quantile of the slab's weight
 *      outside each side, at most max_tan, grown by one st cell).
 *   3. Cell means: each sample goes to the node whose Voronoi cell (nearest node on every
 *      axis) holds it; L = mean, weight = count, statistical sigma = sqrt(sum var_L) / n.
 *   4. Nodes without samples whose direction the frames cover are regressed from their k
 *      nearest sampled nodes (FLANN k-d tree over grid-index coordinates, uv scaled by
 *      PX_UV_SCALE so that the neighbours come from the node's own uv cell: interpolation
 *      in direction at a fixed position) with inverse-distance weights; nodes whose
 *      direction no frame saw stay 0 with weight 0 and sigma NaN.
 *   5. sigma of every node: statistical term, photometric scale L sigma_S / S, and the
 *      geometry's lateral position uncertainty times the radiance gradient along a rigid
 *      shift of the line, in quadrature. */
#include "cls_resample.h"
#include "internal_resample.h"

#include <flann/flann.h>
#include <limits.h>
#include <omp.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define PX_DEF_NU 16
#define PX_DEF_NS 96
#define PX_DEF_K 8
#define PX_DEF_QUANTILE 2.5e-4
#define PX_DEF_MAXTAN 8.0
#define PX_BLOCK_BYTES ((size_t)4 << 20) /* a storage block: two huge pages (px_block_new) */
#define PX_BLOCK ((PX_BLOCK_BYTES - 16) / 16) /* samples a block holds (its header first) */
#define PX_QCHUNK ((size_t)1 << 18) /* kNN queries per FLANN call */
#define PX_MAX_K 1024            /* the largest --k */
#define PX_UV_SCALE 100.0        /* k-d tree distance of one uv cell, in st cells: neighbours
                                    come from the node's own uv cell (see fill_slab) */
#define PX_CUBE 64               /* coverage cube map: PX_CUBE^2 cells per cube face */

/* ---------------------------------------------------------------- compact samples */

typedef struct px_sample {
    uint16_t q[4]; /* (u - u0)/(u1 - u0), (v - v0)/(v1 - v0), and the tangents
                      (s - u)/h, (t - v)/h over [-T, T], in units of 1/65536 */
    float L, var;
} px_sample;

typedef struct px_block {
    struct px_block *next;
    size_t n;
    px_sample s[PX_BLOCK];
} px_block;

/* The fixed-point ranges of a slab: a tangent beyond +-T cannot fall inside any st window
 * (windows end at +-max_tan, and s - u0 differs from s - u by at most the face's width). */
typedef struct px_quant {
    double Ts[CLS_SLABS], Tt[CLS_SLABS];
    /* reciprocals for the frame pass (a multiplication instead of a division per pixel and
     * use): 1/h, 1/(u1 - u0), 1/(v1 - v0), 1/(2 Ts), 1/(2 Tt), and the histograms' bins
     * per unit of tangent */
    double inv_h[CLS_SLABS], inv_du[CLS_SLABS], inv_dv[CLS_SLABS], inv_2Ts[CLS_SLABS], inv_2Tt[CLS_SLABS];
    double hist_scale;
} px_quant;

static inline uint16_t q16(double f) {
    double x = floor(f * 65536.0);
    return x < 0 ? 0 : x > 65535 ? 65535 : (uint16_t)x;
}
static inline double dq16(uint16_t q) { return (q + 0.5) / 65536.0; }

/* ---------------------------------------------------------------- per-thread state */

typedef struct px_thread {
    px_block *blocks[CLS_SLABS]; /* head = the block being filled */
    double hist[CLS_SLABS][4][RS_HIST + 2];
    double weight[CLS_SLABS];    /* sum of max(L, 0) per slab */
    uint64_t n_box;              /* samples whose line meets the box */
    uint64_t n_far;              /* of which beyond +-T (outside every window) */
    uint64_t n_stored;
} px_thread;

/* A fresh storage block. After a thread's first block of a slab (huge: 0), aligned to 2 MiB
 * and hinted to huge pages: the samples are written once, in order, and 26 M of them (the
 * demo's set, 418 MB) otherwise fault in 100 000 small pages. The first block of each keeps
 * small pages, so that a small set does not hold a huge page per thread and slab. NULL when
 * out of memory. */
static px_block *px_block_new(int huge) {
    void *p = NULL;
    _Static_assert(sizeof(px_block) <= PX_BLOCK_BYTES, "a storage block is two huge pages");
    if (!huge) return malloc(sizeof(px_block));
    if (posix_memalign(&p, (size_t)2 << 20, PX_BLOCK_BYTES) != 0) return NULL;
    cls_mem_hint_huge(p, PX_BLOCK_BYTES);
    return p;
}

static void free_blocks(px_block *b) {
    while (b) {
        px_block *n = b->next;
        free(b);
        b = n;
    }
}

/* ---------------------------------------------------------------- the pass over frames */

typedef struct px_pass {
    const cls_rig *rig;
    const cls_lightfield *geo; /* box, faces and h only */
    cls_frame_source *src;
    px_quant qt;
    double max_tan;
    uint64_t max_samples;
    size_t max_pixels;
    double *angles;            /* 2 per frame, filled as frames arrive */
    unsigned char *seen;       /* frame fetched */
    uint64_t stored_total;     /* shared, atomic */
    double *lens;              /* per sensor pixel (row-major): the camera-frame direction d
                                  and S V (photometric scale x vignetting), d.x NaN where
                                  the lens model has no direction; NULL: computed per sample */
} px_pass;

/* The part of cls_rig_pixel_line that depends on the pixel only: the unit camera-frame
 * direction through pixel (px, py) and S V, the photometric scale times the vignetting on
 * the undistorted normalised coordinates (cls_cam_vignetting); 0 where undistortion fails. */
static inline int px_lens(const double *p, double px, double py, cls_vec3 *d, double *SV) {
    if (!cls_cam_unproject(p, px, py, d)) return 0;
    double xn = d->x / d->z, yn = d->y / d->z, r2 = xn * xn + yn * yn;
    double V = 1.0 + r2 * (p[CLS_RIG_VIG1] + p[CLS_RIG_VIG2] * r2);
    *SV = p[CLS_RIG_PHOT_SCALE] * V;
    return 1;
}

/* The lens table: every frame of a set sees through the same lens, so the undistortion (an
 * iteration per pixel, a quarter of the frame pass) is done once per sensor pixel instead of
 * once per sample — about 85 times fewer on the demo's set. Held when it takes at most
 * PX_LENS_MAX bytes (8 M pixels); the same numbers either way. */
#define PX_LENS_MAX ((size_t)256 << 20)
static double *px_lens_table(const cls_rig *rig) {
    size_t npx = (size_t)rig->width * (size_t)rig->height;
    if (rig->width <= 0 || rig->height <= 0 || npx > PX_LENS_MAX / (4 * sizeof(double))) return NULL;
    double *t = malloc(npx * 4 * sizeof(double));
    if (!t) return NULL; /* a speed-up only: without it each sample is undistorted itself */
    const double *p = rig->p;
#pragma omp parallel for schedule(static)
    for (int y = 0; y < rig->height; y++)
        for (int x = 0; x < rig->width; x++) {
            double *q = t + 4 * ((size_t)y * (size_t)rig->width + (size_t)x);
            cls_vec3 d;
            double SV;
            if (px_lens(p, x, y, &d, &SV)) { q[0] = d.x; q[1] = d.y; q[2] = d.z; q[3] = SV; }
            else q[0] = q[1] = q[2] = q[3] = NAN;
        }
    return t;
}

/* Pushes one sample; 0 when out of memory. */
static inline int push_sample(px_thread *th, int k, const px_sample *s) {
    px_block *b = th->blocks[k];
    if (!b || b->n == PX_BLOCK) {
        px_block *nb = px_block_new(b != NULL);
        if (!nb) return 0;
        nb->next = b;
        nb->n = 0;
        th->blocks[k] = b = nb;
    }
    b->s[b->n++] = *s;
    th->n_stored++;
    return 1;
}

/* Samples of one frame. Returns CLS_OK or an error recorded in tctx. */
static cls_status frame_samples(px_pass *ps, px_thread *th, cls_ctx *tctx, size_t fi,
                                const cls_pixel_frame *f) {
    const cls_rig *rig = ps->rig;
    const double *p = rig->p;
    const char *name = ps->src->name;
    const int *roi = f->roi;
    if (!(roi[2] > 0 && roi[3] > 0 && roi[0] >= 0 && roi[1] >= 0 &&
          (int64_t)roi[0] + roi[2] <= rig->width && (int64_t)roi[1] + roi[3] <= rig->height))
        return cls_error(tctx, CLS_ERR_INPUT, name, 0,
                         "frame %zu: window (x0 %d, y0 %d, w %d, h %d) is empty or outside the %dx%d sensor",
                         fi, roi[0], roi[1], roi[2], roi[3], rig->width, rig->height);
    if (!f->rate)
        return cls_error(tctx, CLS_ERR_INPUT, name, 0, "frame %zu: no rate image", fi);
    if (!(isfinite(f->outer_deg) && isfinite(f->inner_deg)))
        return cls_error(tctx, CLS_ERR_INPUT, name, 0, "frame %zu: goniometer angles are not finite", fi);
    size_t npx = (size_t)roi[2] * (size_t)roi[3];
    if (npx > ps->max_pixels)
        return cls_error(tctx, CLS_ERR_LIMIT, name, 0, "frame %zu: window of %zu pixels exceeds the limit of %zu",
                         fi, npx, ps->max_pixels);
    ps->angles[2 * fi] = f->outer_deg;
    ps->angles[2 * fi + 1] = f->inner_deg;
    ps->seen[fi] = 1;

    const cls_lightfield *geo = ps->geo;
    /* cls_rig_pixel_line, split: the rig transform once per frame, the lens per pixel */
    double R[9], t[3];
    cls_rig_lamp_to_camera(p, f->outer_deg, f->inner_deg, R, t);
    cls_vec3 origin = cls_v3(-(R[0] * t[0] + R[3] * t[1] + R[6] * t[2]), -(R[1] * t[0] + R[4] * t[1] + R[7] * t[2]),
                             -(R[2] * t[0] + R[5] * t[1] + R[8] * t[2]));
    uint64_t stored0 = th->n_stored;
    for (int y = 0; y < roi[3]; y++) {
        for (int x = 0; x < roi[2]; x++) {
            size_t i = (size_t)y * (size_t)roi[2] + (size_t)x;
            double rate = f->rate[i];
            if (!isfinite(rate)) continue;
            double var = f->var ? f->var[i] : 0.0;
            if (!(var >= 0 && isfinite(var))) continue;
            cls_vec3 d;
            double SV;
            if (ps->lens) {
                const double *q = ps->lens + 4 * ((size_t)(roi[1] + y) * (size_t)rig->width + (size_t)(roi[0] + x));
                if (isnan(q[0])) continue;
                d = cls_v3(q[0], q[1], q[2]);
                SV = q[3];
            } else if (!px_lens(p, roi[0] + x, roi[1] + y, &d, &SV)) {
                continue;
            }
            if (!(SV > 0)) continue;
            cls_vec3 w = cls_v3(-(R[0] * d.x + R[3] * d.y + R[6] * d.z), -(R[1] * d.x + R[4] * d.y + R[7] * d.z),
                                -(R[2] * d.x + R[5] * d.y + R[8] * d.z));
            double c[4];
            int k = cls_lf_line_coords(geo, origin, w, c, NULL);
            if (k < 0) continue;
            const cls_slab *sl = &geo->slab[k];
            double L = rate / SV, varL = var / (SV * SV);
            double wgt = L > 0 ? L : 0.0;
            th->n_box++;
            th->weight[k] += wgt;
            const px_quant *qt = &ps->qt;
            double ih = qt->inv_h[k], mt = ps->max_tan, hs = qt->hist_scale;
            th->hist[k][0][rs_hist_bin_scaled((c[2] - sl->u0) * ih, mt, hs)] += wgt;
            th->hist[k][1][rs_hist_bin_scaled((c[2] - sl->u1) * ih, mt, hs)] += wgt;
            th->hist[k][2][rs_hist_bin_scaled((c[3] - sl->v0) * ih, mt, hs)] += wgt;
            th->hist[k][3][rs_hist_bin_scaled((c[3] - sl->v1) * ih, mt, hs)] += wgt;
            double ts = (c[2] - c[0]) * ih, tt = (c[3] - c[1]) * ih;
            double Ts = qt->Ts[k], Tt = qt->Tt[k];
            if (!(fabs(ts) <= Ts && fabs(tt) <= Tt)) { th->n_far++; continue; }
            px_sample s;
            s.q[0] = q16((c[0] - sl->u0) * qt->inv_du[k]);
            s.q[1] = q16((c[1] - sl->v0) * qt->inv_dv[k]);
            s.q[2] = q16((ts + Ts) * qt->inv_2Ts[k]);
            s.q[3] = q16((tt + Tt) * qt->inv_2Tt[k]);
            s.L = (float)L;
            s.var = (float)varL;
            if (!push_sample(th, k, &s))
                return cls_error(tctx, CLS_ERR_NOMEM, name, 0,
                                 "out of memory holding the radiance samples (frame %zu)", fi);
        }
    }
    uint64_t add = th->n_stored - stored0, total;
#pragma omp atomic capture
    total = ps->stored_total += add;
    if (total > ps->max_samples)
        return cls_error(tctx, CLS_ERR_LIMIT, name, 0,
                         "more than %llu radiance samples (frame %zu) — the context's max_rays limit; "
                         "use fewer frames or smaller windows",
                         (unsigned long long)ps->max_samples, fi);
    return CLS_OK;
}

/* ---------------------------------------------------------------- coverage of directions */

/* Cube-map cell of a unit direction. */
static inline size_t cube_cell(cls_vec3 d) {
    double ax = fabs(d.x), ay = fabs(d.y), az = fabs(d.z);
    int face;
    double a, b, m;
    if (ax >= ay && ax >= az) { face = d.x > 0 ? 0 : 1; m = ax; a = d.y; b = d.z; }
    else if (ay >= az) { face = d.y > 0 ? 2 : 3; m = ay; a = d.z; b = d.x; }
    else { face = d.z > 0 ? 4 : 5; m = az; a = d.x; b = d.y; }
    int i = (int)floor((a / m + 1) * 0.5 * PX_CUBE), j = (int)floor((b / m + 1) * 0.5 * PX_CUBE);
    i = i < 0 ? 0 : i >= PX_CUBE ? PX_CUBE - 1 : i;
    j = j < 0 ? 0 : j >= PX_CUBE ? PX_CUBE - 1 : j;
    return ((size_t)face * PX_CUBE + (size_t)j) * PX_CUBE + (size_t)i;
}

static inline cls_vec3 cube_dir(size_t cell) {
    int i = (int)(cell % PX_CUBE), j = (int)(cell / PX_CUBE % PX_CUBE), face = (int)(cell / (PX_CUBE * PX_CUBE));
    double a = (i + 0.5) / PX_CUBE * 2 - 1, b = (j + 0.5) / PX_CUBE * 2 - 1, m = face % 2 ? -1.0 : 1.0;
    cls_vec3 d;
    if (face < 2) d = cls_v3(m, a, b);
    else if (face < 4) d = cls_v3(b, m, a);
    else d = cls_v3(a, b, m);
    return cls_v3_norm(d);
}

static inline double chord_to_angle(double d2) {
    double c = 0.5 * sqrt(d2 > 0 ? d2 : 0);
    return 2 * asin(c > 1 ? 1 : c);
}

/* Which directions the frames observe: a cube map of flags. A direction is covered when
 * the nearest frame's camera direction (seen from the box centre) is at most that frame's
 * spacing to its own nearest frame away, plus the box's angular radius seen from the camera
 * (the parallax between the box centre and any point of a face) and one cube cell. */
static cls_status coverage_map(cls_ctx *ctx, const cls_rig *rig, const cls_lightfield *lf, const double *angles,
                               size_t nframes, unsigned char *covered, double *parallax_out,
                               double *t_index, double *t_query) {
    cls_vec3 c = cls_v3_scale(cls_v3_add(lf->box.min, lf->box.max), 0.5);
    double rb = 0.5 * cls_v3_len(cls_v3_sub(lf->box.max, lf->box.min));
    float *dirs = malloc(nframes * 3 * sizeof(float));
    int knn = nframes > 1 ? 2 : 1;
    int *nn = malloc(nframes * 2 * sizeof(int));
    float *dist = malloc(nframes * 2 * sizeof(float));
    double *spacing = malloc(nframes * sizeof(double));
    size_t ncube = (size_t)6 * PX_CUBE * PX_CUBE;
    float *q = malloc(ncube * 3 * sizeof(float));
    int *nq = malloc(ncube * sizeof(int));
    float *dq = malloc(ncube * sizeof(float));
    cls_status st = CLS_OK;
    if (!dirs || !nn || !dist || !spacing || !q || !nq || !dq) {
        st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the coverage map");
        goto done;
    }
    if (nframes > (size_t)INT32_MAX) {
        st = cls_error(ctx, CLS_ERR_LIMIT, NULL, 0, "too many frames for the coverage index");
        goto done;
    }
    double parallax = 0;
    for (size_t i = 0; i < nframes; i++) {
        cls_vec3 cam = cls_rig_camera_in_lamp(rig->p, angles[2 * i], angles[2 * i + 1]);
        cls_vec3 v = cls_v3_sub(cam, c);
        double dlen = cls_v3_len(v);
        double par = dlen > rb ? asin(rb / dlen) : 0.5 * CLS_PI;
        if (par > parallax) parallax = par;
        v = cls_v3_norm(v);
        dirs[3 * i] = (float)v.x; dirs[3 * i + 1] = (float)v.y; dirs[3 * i + 2] = (float)v.z;
    }
    for (size_t m = 0; m < ncube; m++) {
        cls_vec3 d = cube_dir(m);
        q[3 * m] = (float)d.x; q[3 * m + 1] = (float)d.y; q[3 * m + 2] = (float)d.z;
    }
    double t0 = omp_get_wtime();
    struct FLANNParameters fp = DEFAULT_FLANN_PARAMETERS;
    fp.algorithm = FLANN_INDEX_KDTREE_SINGLE;
    fp.checks = FLANN_CHECKS_UNLIMITED;
    fp.log_level = FLANN_LOG_NONE;
    fp.cores = 0;
    float speedup;
    flann_index_t index = flann_build_index_float(dirs, (int)nframes, 3, &speedup, &fp);
    double t1 = omp_get_wtime();
    *t_index += t1 - t0;
    int rc = index ? flann_find_nearest_neighbors_index_float(index, dirs, (int)nframes, nn, dist, knn, &fp) : -1;
    if (rc >= 0) rc = flann_find_nearest_neighbors_index_float(index, q, (int)ncube, nq, dq, 1, &fp);
    *t_query += omp_get_wtime() - t1;
    if (index) flann_free_index(index, &fp);
    if (rc < 0) { st = cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "FLANN search over the frames failed"); goto done; }
    for (size_t i = 0; i < nframes; i++) spacing[i] = knn > 1 ? chord_to_angle(dist[2 * i + 1]) : 0.0;
    double cell = 2.0 / PX_CUBE; /* a cube cell's largest angular size (rad, at a face centre) */
    for (size_t m = 0; m < ncube; m++) {
        int f = nq[m];
        covered[m] = f >= 0 && chord_to_angle(dq[m]) <= spacing[f] + parallax + cell;
    }
    *parallax_out = parallax;
done:
    free(dirs); free(nn); free(dist); free(spacing); free(q); free(nq); free(dq);
    return st;
}

/* Outgoing unit direction of node (iu, iv, is, it) of slab k, and its world (u,v,s,t). */
static inline cls_vec3 node_dir(const cls_lightfield *lf, int k, const int q[4]) {
    const cls_slab *sl = &lf->slab[k];
    double u = sl->u0 + (q[0] + 0.5) * (sl->u1 - sl->u0) / lf->nu;
    double v = sl->v0 + (q[1] + 0.5) * (sl->v1 - sl->v0) / lf->nv;
    double s = sl->s0 + (q[2] + 0.5) * (sl->s1 - sl->s0) / lf->ns;
    double t = sl->t0 + (q[3] + 0.5) * (sl->t1 - sl->t0) / lf->nt;
    cls_vec3 p, d;
    cls_slab_line(sl, u, v, s, t, &p, &d);
    return cls_v3_norm(d);
}

/* ---------------------------------------------------------------- regression of empty nodes */

/* The regression's estimate at empty node dst from its knn neighbours (occupied node
 * indices nb, squared distances d2, nearest first): inverse-distance weights (distances
 * below half a cell count as half a cell), the neighbours' variances propagated through
 * the weights plus their weighted spread about the estimate. */
static inline double idw_weight(float d2) { return 1.0 / sqrt(d2 > 0.25f ? d2 : 0.25f); }

/* The same from the neighbours' weights w (idw_weight of their squared distances). */
static void regress_node_w(float *L, float *var, size_t dst, int knn, const size_t *nb, const double *w) {
    double sw = 0, swl = 0, sw2v = 0;
    for (int m = 0; m < knn; m++) {
        sw += w[m];
        swl += w[m] * L[nb[m]];
        sw2v += w[m] * w[m] * var[nb[m]];
    }
    if (!(sw > 0)) return;
    double Lh = swl / sw, spread = 0;
    for (int m = 0; m < knn; m++) {
        double e = L[nb[m]] - Lh;
        spread += w[m] * e * e;
    }
    L[dst] = (float)Lh;
    var[dst] = (float)(sw2v / (sw * sw) + spread / sw);
}

static void regress_node(float *L, float *var, size_t dst, int knn, const size_t *nb, const float *d2) {
    double w[PX_MAX_K];
    for (int m = 0; m < knn; m++) w[m] = idw_weight(d2[m]);
    regress_node_w(L, var, dst, knn, nb, w);
}

/* The queries the lattice search leaves (their uv cell holds fewer than knn sampled nodes,
 * or the knn-th lies farther than a uv cell): FLANN over all the slab's sampled nodes in the
 * regression's metric (one uv cell = PX_UV_SCALE st cells). */
static cls_status fill_rest_flann(cls_ctx *ctx, cls_lightfield *lf, int k, int knn, float *var, const size_t *rest,
                                  size_t nrest, double *t_index, double *t_query) {
    size_t cells = cls_lf_slab_cells(lf);
    float *L = lf->L[k], *W = lf->weight[k];
    size_t nocc = 0;
    for (size_t i = 0; i < cells; i++) nocc += W[i] > 0;
    if (nocc > (size_t)INT32_MAX) return cls_error(ctx, CLS_ERR_LIMIT, NULL, 0, "too many sampled nodes for the index");
    size_t chunk = nrest < PX_QCHUNK ? nrest : PX_QCHUNK;
    float *pts = malloc(nocc * 4 * sizeof(float));
    size_t *occ = malloc(nocc * sizeof(size_t));
    float *qpts = malloc(chunk * 4 * sizeof(float));
    int *nn = malloc(chunk * (size_t)knn * sizeof(int));
    float *dist = malloc(chunk * (size_t)knn * sizeof(float));
    cls_status st = CLS_OK;
    flann_index_t index = NULL;
    struct FLANNParameters fp = DEFAULT_FLANN_PARAMETERS;
    fp.algorithm = FLANN_INDEX_KDTREE_SINGLE;
    fp.checks = 128;
    fp.log_level = FLANN_LOG_NONE;
    fp.random_seed = 0; /* searches run from several threads: no global reseeding */
    fp.cores = 1;
    if (!pts || !occ || !qpts || !nn || !dist) {
        st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the regression of empty nodes");
        goto done;
    }
    size_t a = 0;
    for (size_t i = 0; i < cells; i++) {
        if (!(W[i] > 0)) continue;
        int q[4];
        rs_unindex(lf, i, q);
        pts[4 * a] = (float)(PX_UV_SCALE * q[0]);
        pts[4 * a + 1] = (float)(PX_UV_SCALE * q[1]);
        pts[4 * a + 2] = (float)q[2];
        pts[4 * a + 3] = (float)q[3];
        occ[a++] = i;
    }
    double t0 = omp_get_wtime();
    float speedup;
    index = flann_build_index_float(pts, (int)nocc, 4, &speedup, &fp);
    *t_index += omp_get_wtime() - t0;
    if (!index) { st = cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "FLANN index build failed"); goto done; }
    for (size_t c0 = 0; c0 < nrest; c0 += chunk) {
        size_t nq = nrest - c0 < chunk ? nrest - c0 : chunk;
        for (size_t j = 0; j < nq; j++) {
            int q[4];
            rs_unindex(lf, rest[c0 + j], q);
            qpts[4 * j] = (float)(PX_UV_SCALE * q[0]);
            qpts[4 * j + 1] = (float)(PX_UV_SCALE * q[1]);
            qpts[4 * j + 2] = (float)q[2];
            qpts[4 * j + 3] = (float)q[3];
        }
        double t1 = omp_get_wtime();
        int rc = 0;
#pragma omp parallel reduction(min : rc)
        {
            int nthr = omp_get_num_threads(), tid = omp_get_thread_num();
            size_t a0 = nq * (size_t)tid / (size_t)nthr, a1 = nq * (size_t)(tid + 1) / (size_t)nthr;
            if (a1 > a0)
                rc = flann_find_nearest_neighbors_index_float(index, qpts + 4 * a0, (int)(a1 - a0), nn + a0 * (size_t)knn,
                                                              dist + a0 * (size_t)knn, knn, &fp);
        }
        *t_query += omp_get_wtime() - t1;
        if (rc < 0) { st = cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "FLANN kNN search failed"); goto done; }
#pragma omp parallel for schedule(static)
        for (size_t j = 0; j < nq; j++) {
            size_t nb[PX_MAX_K];
            float d2[PX_MAX_K];
            int m = 0;
            for (int r = 0; r < knn; r++)
                if (nn[j * (size_t)knn + r] >= 0) {
                    nb[m] = occ[nn[j * (size_t)knn + r]];
                    d2[m++] = dist[j * (size_t)knn + r];
                }
            regress_node(L, var, rest[c0 + j], m, nb, d2);
        }
    }
done:
    if (index) flann_free_index(index, &fp);
    free(pts); free(occ); free(qpts); free(nn); free(dist);
    return st;
}

/* One uv cell's lattice search: its sampled st nodes sorted into buckets of PX_BUCKET x
 * PX_BUCKET st cells, searched ring by ring of buckets around the query's. */
typedef struct {
    int *start;  /* nbs * nbt + 1 */
    int *fill;
    int *node;   /* st offsets (it * ns + is) of the sampled nodes, bucket by bucket */
    int *ns_, *nt_; /* their is and it */
    size_t nb[PX_MAX_K];
    int id2[PX_MAX_K];  /* squared distances in st cells, nearest first */
    double w[PX_MAX_K]; /* their weights, for regress_node_w */
    const double *idw;  /* idw_weight of every whole squared distance below PX_UV_SCALE^2 */
} lattice;

#define PX_BUCKET 8

/* The squared distance from st node (qs, qt) to the nearest node of bucket (cx, cy). */
static inline int bucket_gap2(int cx, int cy, int qs, int qt) {
    int x0 = cx * PX_BUCKET, y0 = cy * PX_BUCKET;
    int dx = qs < x0 ? x0 - qs : qs > x0 + PX_BUCKET - 1 ? qs - (x0 + PX_BUCKET - 1) : 0;
    int dy = qt < y0 ? y0 - qt : qt > y0 + PX_BUCKET - 1 ? qt - (y0 + PX_BUCKET - 1) : 0;
    return dx * dx + dy * dy;
}

/* The knn sampled nodes of the uv cell nearest to st node (qs, qt), nearest first (ties:
 * the first found, buckets ring by ring, each in raster order); 1 when they are certain to
 * be the regression's neighbours — knn found, the farthest nearer than a uv cell (any node
 * of another uv cell is at least PX_UV_SCALE away) — else 0. lim: a squared distance the
 * knn-th neighbour is known not to exceed (INT_MAX: none); nodes beyond it are not looked
 * at, which changes nothing found: they could not be among the knn. Nor is a bucket whose
 * nearest node lies beyond the distance still taken (bucket_gap2): none of its nodes would
 * be. */
static int lattice_knn(lattice *lt, int nbs, int nbt, size_t base, int qs, int qt, int knn, int lim) {
    int found = 0, bs = qs / PX_BUCKET, bt = qt / PX_BUCKET;
    int rmax = nbs > nbt ? nbs : nbt;
    int thr = lim; /* the largest squared distance still taken */
    for (int r = 0; r <= rmax; r++) {
        if (r > 0) {
            int lb = (r - 1) * PX_BUCKET + 1;
            if ((long long)lb * lb > (found == knn ? lt->id2[knn - 1] : lim)) break;
        }
        for (int cy = bt - r; cy <= bt + r; cy++) {
            if (cy < 0 || cy >= nbt) continue;
            int edge = cy == bt - r || cy == bt + r;
            for (int cx = bs - r; cx <= bs + r; cx += edge ? 1 : 2 * r) {
                if (cx >= 0 && cx < nbs && bucket_gap2(cx, cy, qs, qt) <= thr) {
                    int b = cy * nbs + cx;
                    for (int m = lt->start[b]; m < lt->start[b + 1]; m++) {
                        int ds = lt->ns_[m] - qs, dt = lt->nt_[m] - qt, d2 = ds * ds + dt * dt;
                        if (d2 > thr) continue;
                        int pos = found < knn ? found++ : knn - 1;
                        while (pos > 0 && lt->id2[pos - 1] > d2) {
                            lt->id2[pos] = lt->id2[pos - 1];
                            lt->nb[pos] = lt->nb[pos - 1];
                            pos--;
                        }
                        lt->id2[pos] = d2;
                        lt->nb[pos] = base + (size_t)lt->node[m];
                        if (found == knn) thr = lt->id2[knn - 1] - 1;
                    }
                }
                if (r == 0) break;
            }
        }
    }
    if (found < knn && lim != INT_MAX) return lattice_knn(lt, nbs, nbt, base, qs, qt, knn, INT_MAX);
    if (!(found == knn && lt->id2[knn - 1] < (int)(PX_UV_SCALE * PX_UV_SCALE))) return 0;
    for (int m = 0; m < knn; m++) lt->w[m] = lt->idw[lt->id2[m]];
    return 1;
}

/* A bound for lattice_knn at (qs, qt) from a query settled at (ps, pt) whose knn-th
 * neighbour lay at squared distance k2: by the triangle inequality the same knn nodes lie
 * within sqrt(k2) + |q - p|; rounded up. */
static inline int lattice_lim(int k2, int ps, int pt, int qs, int qt) {
    double d = sqrt((double)k2) + sqrt((double)(qs - ps) * (qs - ps) + (double)(qt - pt) * (qt - pt));
    double b = d * d * (1 + 1e-12) + 1;
    return b < (double)INT_MAX ? (int)b : INT_MAX;
}

/* Fills the covered nodes of slab k that hold no sample from their k nearest sampled nodes
 * (inverse-distance weights, regress_node; the metric counts one uv cell as PX_UV_SCALE st
 * cells, so the neighbours are those of the node's own uv cell unless it has fewer than k).
 * Exact nearest neighbours on the lattice: each uv cell's st image searched by buckets
 * (lattice_knn); the few queries it cannot settle go to FLANN over the whole slab
 * (fill_rest_flann). `var` holds the statistical variance of each node's value (sampled
 * nodes on entry; filled nodes on exit). Nodes left without a value get var = NaN. */
static cls_status fill_slab(cls_ctx *ctx, cls_lightfield *lf, int k, int kk, const unsigned char *covered,
                            float *var, size_t *n_filled, size_t *n_empty, double *t_index, double *t_query) {
    size_t cells = cls_lf_slab_cells(lf);
    float *L = lf->L[k], *W = lf->weight[k];
    size_t nocc = 0;
    for (size_t i = 0; i < cells; i++) {
        if (W[i] > 0) nocc++;
        else var[i] = NAN;
    }
    *n_filled = 0;
    *n_empty = 0;
    if (nocc == cells) return CLS_OK;
    if (nocc == 0) { *n_empty = cells; return CLS_OK; }
    int knn = kk;
    if ((size_t)knn > nocc) knn = (int)nocc;
    const int ns = lf->ns, nt = lf->nt, nuv = lf->nu * lf->nv;
    const int nbs = (ns + PX_BUCKET - 1) / PX_BUCKET, nbt = (nt + PX_BUCKET - 1) / PX_BUCKET;
    const size_t st_cells = (size_t)ns * (size_t)nt;
    /* per uv cell: the queries it could not settle are marked in `left` (1 byte a node) */
    unsigned char *left = calloc(cells, 1);
    if (!left) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the regression of empty nodes");
    /* the lattice's squared distances are whole numbers below PX_UV_SCALE^2: their weights
     * once, as regress_node computes them */
    enum { NIDW = (int)(PX_UV_SCALE * PX_UV_SCALE) };
    double *idw = malloc(NIDW * sizeof(double));
    if (!idw) {
        free(left);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the regression of empty nodes");
    }
    for (int d = 0; d < NIDW; d++) idw[d] = idw_weight((float)d);
    /* every direction covered (a full survey): no node's needs looking up */
    int all_covered = 1;
    for (size_t m = 0; m < (size_t)6 * PX_CUBE * PX_CUBE && all_covered; m++) all_covered = covered[m] != 0;
    int fail = 0;
    size_t filled = 0, empty = 0, nleft = 0;
    double t0 = omp_get_wtime();
#pragma omp parallel reduction(+ : filled, empty, nleft) reduction(| : fail)
    {
        lattice lt;
        lt.idw = idw;
        lt.start = malloc(((size_t)nbs * nbt + 1) * sizeof(int));
        lt.fill = malloc(((size_t)nbs * nbt + 1) * sizeof(int));
        lt.node = malloc(st_cells * sizeof(int));
        lt.ns_ = malloc(st_cells * sizeof(int));
        lt.nt_ = malloc(st_cells * sizeof(int));
        if (!lt.start || !lt.fill || !lt.node || !lt.ns_ || !lt.nt_) fail = 1;
#pragma omp for schedule(dynamic, 4)
        for (int c = 0; c < nuv; c++) {
            if (fail) continue;
            size_t base = (size_t)c * st_cells;
            int iu = c % lf->nu, iv = c / lf->nu;
            /* the sampled nodes, counted into buckets, then listed bucket by bucket */
            memset(lt.start, 0, ((size_t)nbs * nbt + 1) * sizeof(int));
            int nsamp = 0;
            for (int it = 0; it < nt; it++)
                for (int is = 0; is < ns; is++)
                    if (W[base + (size_t)it * ns + is] > 0) {
                        lt.start[(it / PX_BUCKET) * nbs + is / PX_BUCKET + 1]++;
                        nsamp++;
                    }
            for (int b = 0; b < nbs * nbt; b++) lt.start[b + 1] += lt.start[b];
            memcpy(lt.fill, lt.start, ((size_t)nbs * nbt + 1) * sizeof(int));
            for (int it = 0; it < nt; it++)
                for (int is = 0; is < ns; is++)
                    if (W[base + (size_t)it * ns + is] > 0) {
                        int m = lt.fill[(it / PX_BUCKET) * nbs + is / PX_BUCKET]++;
                        lt.node[m] = it * ns + is;
                        lt.ns_[m] = is;
                        lt.nt_[m] = it;
                    }
            int have_prev = 0, prev_k2 = 0, prev_s = 0, prev_t = 0; /* the last query settled */
            for (int it = 0; it < nt; it++)
                for (int is = 0; is < ns; is++) {
                    size_t i = base + (size_t)it * ns + is;
                    if (W[i] > 0) continue;
                    int q[4] = {iu, iv, is, it};
                    if (!all_covered && !covered[cube_cell(node_dir(lf, k, q))]) { empty++; continue; }
                    filled++;
                    int lim = have_prev ? lattice_lim(prev_k2, prev_s, prev_t, is, it) : INT_MAX;
                    if (nsamp >= knn && lattice_knn(&lt, nbs, nbt, base, is, it, knn, lim)) {
                        regress_node_w(L, var, i, knn, lt.nb, lt.w);
                        have_prev = 1;
                        prev_k2 = lt.id2[knn - 1];
                        prev_s = is;
                        prev_t = it;
                    } else {
                        left[i] = 1;
                        nleft++;
                    }
                }
        }
        free(lt.start);
        free(lt.fill);
        free(lt.node);
        free(lt.ns_);
        free(lt.nt_);
    }
    *t_query += omp_get_wtime() - t0;
    free(idw);
    cls_status st = CLS_OK;
    if (fail) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the regression of empty nodes");
    if (!st && nleft) {
        size_t *rest = malloc(nleft * sizeof(size_t));
        if (!rest) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the regression of empty nodes");
        else {
            size_t a = 0;
            for (size_t i = 0; i < cells; i++)
                if (left[i]) rest[a++] = i;
            st = fill_rest_flann(ctx, lf, k, knn, var, rest, nleft, t_index, t_query);
            free(rest);
        }
    }
    free(left);
    *n_filled = filled;
    *n_empty = empty;
    return st;
}

/* ---------------------------------------------------------------- geometric uncertainty */

/* 1-sigma lateral position uncertainty (m) of the lamp frame relative to the camera: the
 * covariance of the 20 geometric parameters propagated (central differences, steps of one
 * sigma) to the point of the line seen by the box centre's pixel that is closest to the box
 * centre; sqrt of the trace of the resulting 3x3 covariance. Angles: the first frame's. */
static double lateral_sigma(const cls_rig *rig, cls_vec3 c, double a_deg, double b_deg) {
    int any = 0;
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++) any |= rig->cov[i * CLS_RIG_GEOM_COUNT + i] > 0;
    if (!any) return 0.0;
    double px, py;
    if (!cls_rig_project(rig->p, a_deg, b_deg, c, &px, &py)) return 0.0;
    double J[3][CLS_RIG_GEOM_COUNT];
    memset(J, 0, sizeof J);
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++) {
        double vii = rig->cov[i * CLS_RIG_GEOM_COUNT + i];
        if (!(vii > 0 && isfinite(vii))) continue;
        double hstep = sqrt(vii), f[2][3];
        int ok = 1;
        for (int sgn = 0; sgn < 2; sgn++) {
            double p[CLS_RIG_COUNT];
            memcpy(p, rig->p, sizeof p);
            p[i] += sgn ? -hstep : hstep;
            cls_vec3 o, w;
            if (!cls_rig_pixel_line(p, a_deg, b_deg, px, py, &o, &w)) { ok = 0; break; }
            cls_vec3 x = cls_v3_add(o, cls_v3_scale(w, cls_v3_dot(cls_v3_sub(c, o), w)));
            f[sgn][0] = x.x; f[sgn][1] = x.y; f[sgn][2] = x.z;
        }
        if (!ok) continue;
        for (int r = 0; r < 3; r++) J[r][i] = (f[0][r] - f[1][r]) / (2 * hstep);
    }
    double tr = 0;
    for (int r = 0; r < 3; r++)
        for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++)
            for (int j = 0; j < CLS_RIG_GEOM_COUNT; j++) tr += J[r][i] * rig->cov[i * CLS_RIG_GEOM_COUNT + j] * J[r][j];
    return tr > 0 && isfinite(tr) ? sqrt(tr) : 0.0;
}

/* Central (one-sided at the ends) difference of L along one grid axis, per metre. */
static inline double grid_diff(const float *L, size_t idx, size_t stride, int i, int n, double step) {
    if (n < 2) return 0.0;
    if (i == 0) return (L[idx + stride] - L[idx]) / step;
    if (i == n - 1) return (L[idx] - L[idx - stride]) / step;
    return (L[idx + stride] - L[idx - stride]) / (2 * step);
}

/* ---------------------------------------------------------------- driver */

/* The node of sample s's cell in slab sl, or SIZE_MAX when it lies outside the st windows. */
static inline size_t px_sample_node(const cls_lightfield *lf, const cls_slab *sl, double Ts, double Tt,
                                    const px_sample *s) {
    double u = sl->u0 + dq16(s->q[0]) * (sl->u1 - sl->u0);
    double v = sl->v0 + dq16(s->q[1]) * (sl->v1 - sl->v0);
    double ss = u + sl->h * (-Ts + dq16(s->q[2]) * 2 * Ts);
    double tt = v + sl->h * (-Tt + dq16(s->q[3]) * 2 * Tt);
    if (!(ss >= sl->s0 && ss <= sl->s1 && tt >= sl->t0 && tt <= sl->t1)) return SIZE_MAX;
    return cls_lf_index(lf, rs_cell_of(u, sl->u0, sl->u1, lf->nu), rs_cell_of(v, sl->v0, sl->v1, lf->nv),
                        rs_cell_of(ss, sl->s0, sl->s1, lf->ns), rs_cell_of(tt, sl->t0, sl->t1, lf->nt));
}

/* The samples of block b (slab k) added to their cells' nodes (L, weight, sigma); atomic:
 * other threads add to the same slab. Adds the samples inside the windows to *n_in and their
 * radiance to *w_in. The nodes are found PX_AHEAD samples ahead and their three values
 * prefetched: they lie all over the slab's arrays. */
#define PX_AHEAD 16
static inline void px_block_sums(cls_lightfield *lf, const px_pass *ps, const px_block *b, int k, int atomic,
                                 uint64_t *n_in, double *w_in) {
    const cls_slab *sl = &lf->slab[k];
    double Ts = ps->qt.Ts[k], Tt = ps->qt.Tt[k];
    float *Lk = lf->L[k], *Wk = lf->weight[k], *Vk = lf->sigma[k];
    uint64_t n = 0;
    double w = 0;
    size_t ahead[PX_AHEAD]; /* ahead[j % PX_AHEAD]: sample j's node, found PX_AHEAD samples early */
    for (size_t j = 0; j < PX_AHEAD && j < b->n; j++) {
        size_t idx = ahead[j] = px_sample_node(lf, sl, Ts, Tt, &b->s[j]);
        if (idx != SIZE_MAX) {
            __builtin_prefetch(Lk + idx, 1);
            __builtin_prefetch(Wk + idx, 1);
            __builtin_prefetch(Vk + idx, 1);
        }
    }
    for (size_t j = 0; j < b->n; j++) {
        const px_sample *s = &b->s[j];
        size_t idx = ahead[j % PX_AHEAD];
        if (j + PX_AHEAD < b->n) {
            size_t nx = ahead[j % PX_AHEAD] = px_sample_node(lf, sl, Ts, Tt, &b->s[j + PX_AHEAD]);
            if (nx != SIZE_MAX) {
                __builtin_prefetch(Lk + nx, 1);
                __builtin_prefetch(Wk + nx, 1);
                __builtin_prefetch(Vk + nx, 1);
            }
        }
        if (idx == SIZE_MAX) continue;
        if (atomic) {
#pragma omp atomic
            Lk[idx] += s->L;
#pragma omp atomic
            Wk[idx] += 1.0f;
#pragma omp atomic
            Vk[idx] += s->var;
        } else {
            Lk[idx] += s->L;
            Wk[idx] += 1.0f;
            Vk[idx] += s->var;
        }
        n++;
        if (s->L > 0) w += s->L;
    }
    *n_in += n;
    *w_in += w;
}

/* Step 3, the sums: every sample's radiance, count and variance added to its cell's node
 * (L, weight, sigma); *n_in and *w_in, the samples inside the windows and their radiance.
 * Where no slab holds much more than its share of the samples (1/threads), each slab is
 * summed by one thread, without atomics, largest first; else the blocks are shared out and
 * the sums are atomic. Summed by its owner, a node's samples are added in the order one
 * thread adds them, block after block (docs/RESAMPLING.md, "Speed"). */
static cls_status px_cell_sums(cls_ctx *ctx, cls_lightfield *lf, const px_pass *ps, px_thread *ths, int nth,
                               size_t nblocks, uint64_t *n_in_out, double *w_in_out) {
    px_block **blist = malloc((nblocks ? nblocks : 1) * sizeof *blist);
    int *bslab = malloc((nblocks ? nblocks : 1) * sizeof *bslab);
    if (!blist || !bslab) {
        free(blist);
        free(bslab);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    }
    /* the blocks slab by slab, each slab's in the threads' order */
    size_t first[CLS_SLABS + 1];
    uint64_t per[CLS_SLABS] = {0}, total = 0, most = 0;
    nblocks = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        first[k] = nblocks;
        for (int t = 0; t < nth; t++)
            for (px_block *b = ths[t].blocks[k]; b; b = b->next) {
                blist[nblocks] = b;
                bslab[nblocks++] = k;
                per[k] += b->n;
            }
        total += per[k];
        if (per[k] > most) most = per[k];
    }
    first[CLS_SLABS] = nblocks;
    uint64_t n_in[CLS_SLABS] = {0};
    double w_in[CLS_SLABS] = {0};
    if (nth == 1 || (double)most * nth <= 1.25 * (double)total) {
        int order[CLS_SLABS];
        for (int k = 0; k < CLS_SLABS; k++) order[k] = k;
        for (int i = 1; i < CLS_SLABS; i++)
            for (int j = i; j > 0 && per[order[j]] > per[order[j - 1]]; j--) {
                int x = order[j]; order[j] = order[j - 1]; order[j - 1] = x;
            }
#pragma omp parallel for schedule(dynamic, 1)
        for (int i = 0; i < CLS_SLABS; i++) {
            int k = order[i];
            for (size_t bi = first[k]; bi < first[k + 1]; bi++) px_block_sums(lf, ps, blist[bi], k, 0, &n_in[k], &w_in[k]);
        }
    } else {
#pragma omp parallel
        {
            uint64_t n_t[CLS_SLABS] = {0};
            double w_t[CLS_SLABS] = {0};
#pragma omp for schedule(dynamic)
            for (size_t bi = 0; bi < nblocks; bi++) px_block_sums(lf, ps, blist[bi], bslab[bi], 1, &n_t[bslab[bi]], &w_t[bslab[bi]]);
#pragma omp critical(px_cell_sums)
            for (int k = 0; k < CLS_SLABS; k++) {
                n_in[k] += n_t[k];
                w_in[k] += w_t[k];
            }
        }
    }
    uint64_t n_sum = 0;
    double w_sum = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        n_sum += n_in[k];
        w_sum += w_in[k];
    }
    free(blist);
    free(bslab);
    *n_in_out = n_sum;
    *w_in_out = w_sum;
    return CLS_OK;
}

/* Step 5: each node's sigma from its statistical variance var[k] (in place: var aliases
 * lf->sigma), the photometric scale's uncertainty and the geometry's (the lateral sigma at
 * the box centre times the radiance gradient), in quadrature. */
static void px_sigma(cls_lightfield *lf, const cls_rig *rig, cls_box box, const double *angles, float *const var[CLS_SLABS]) {
    size_t cells = cls_lf_slab_cells(lf);
    double S = rig->p[CLS_RIG_PHOT_SCALE];
    double relS = rig->sigma[CLS_RIG_PHOT_SCALE] > 0 && isfinite(rig->sigma[CLS_RIG_PHOT_SCALE]) ? rig->sigma[CLS_RIG_PHOT_SCALE] / S : 0.0;
    cls_vec3 centre = cls_v3_scale(cls_v3_add(box.min, box.max), 0.5);
    double sx = lateral_sigma(rig, centre, angles[0], angles[1]);
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &lf->slab[k];
        const float *Lk = lf->L[k];
        float *Vk = var[k];
        int nu = lf->nu, nv = lf->nv, ns = lf->ns, nt = lf->nt;
        double du = (sl->u1 - sl->u0) / nu, dv = (sl->v1 - sl->v0) / nv;
        double ds = (sl->s1 - sl->s0) / ns, dt = (sl->t1 - sl->t0) / nt;
        size_t su = (size_t)nt * ns, sv = su * nu, sst = 1, stt = (size_t)ns;
#pragma omp parallel for schedule(static)
        for (size_t i = 0; i < cells; i++) {
            double v = Vk[i];
            if (isnan(v)) continue; /* no information: sigma stays NaN */
            int q[4];
            rs_unindex(lf, i, q);
            double g1 = grid_diff(Lk, i, su, q[0], nu, du) + grid_diff(Lk, i, sst, q[2], ns, ds);
            double g2 = grid_diff(Lk, i, sv, q[1], nv, dv) + grid_diff(Lk, i, stt, q[3], nt, dt);
            double Lr = Lk[i] * relS, geo2 = sx * sx * (g1 * g1 + g2 * g2);
            Vk[i] = (float)sqrt(v + Lr * Lr + geo2); /* now sigma, in place */
        }
    }
}

/* Step 4: the empty nodes that the frames' directions cover, regressed from their sampled
 * neighbours (coverage_map, fill_slab); *n_empty: the nodes no frame observed. ps->angles is
 * compacted to the frames seen. */
/* Which process regresses which slab when several share the work (cls_reduce.h): the slabs
 * by their work (the nodes to index and to fill), largest first, each to the least loaded
 * process; the same on every process, as it reads only the combined counts. */
static void px_owners(const cls_lightfield *lf, int nproc, int owner[CLS_SLABS]) {
    size_t cells = cls_lf_slab_cells(lf), cost[CLS_SLABS];
    int order[CLS_SLABS];
    for (int k = 0; k < CLS_SLABS; k++) {
        size_t occ = 0;
        for (size_t i = 0; i < cells; i++) occ += lf->weight[k][i] > 0;
        cost[k] = occ == 0 || occ == cells ? 0 : cells; /* an index of occ, cells - occ queries */
        order[k] = k;
    }
    for (int i = 1; i < CLS_SLABS; i++)
        for (int j = i; j > 0 && cost[order[j]] > cost[order[j - 1]]; j--) { int t = order[j]; order[j] = order[j - 1]; order[j - 1] = t; }
    double load[64] = {0};
    if (nproc > 64) nproc = 64;
    for (int i = 0; i < CLS_SLABS; i++) {
        int best = 0;
        for (int r = 1; r < nproc; r++)
            if (load[r] < load[best]) best = r;
        owner[order[i]] = best;
        load[best] += (double)cost[order[i]] + 1.0;
    }
}

static cls_status px_regress(cls_ctx *ctx, const cls_rig *rig, cls_lightfield *lf, px_pass *ps, size_t nframes, int kk,
                             float *const var[CLS_SLABS], const cls_reduce *R, size_t *n_empty, cls_resample_report *rep) {
    unsigned char *covered = malloc((size_t)6 * PX_CUBE * PX_CUBE);
    if (!covered) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    size_t nseen = 0;
    for (size_t i = 0; i < nframes; i++)
        if (ps->seen[i]) { ps->angles[2 * nseen] = ps->angles[2 * i]; ps->angles[2 * nseen + 1] = ps->angles[2 * i + 1]; nseen++; }
    double parallax = 0;
    cls_status st = coverage_map(ctx, rig, lf, ps->angles, nseen, covered, &parallax, &rep->seconds_index, &rep->seconds_query);
    *n_empty = 0;
    /* several processes: each regresses its slabs, zeroes the others, and the sums put the
     * slabs together (x + 0 is x: every slab as its one owner computed it) */
    int owner[CLS_SLABS] = {0}, spread = cls_reduce_spread(R);
    if (spread) px_owners(lf, R->size, owner);
    uint64_t counts[2] = {0, 0}; /* filled, empty */
    size_t cells = cls_lf_slab_cells(lf);
    for (int k = 0; k < CLS_SLABS && !st; k++) {
        size_t filled = 0, empty = 0;
        if (spread && owner[k] != R->rank) {
            memset(lf->L[k], 0, cells * sizeof(float));
            memset(lf->weight[k], 0, cells * sizeof(float));
            memset(var[k], 0, cells * sizeof(float));
            continue;
        }
        st = fill_slab(ctx, lf, k, kk, covered, var[k], &filled, &empty, &rep->seconds_index, &rep->seconds_query);
        counts[0] += filled;
        counts[1] += empty;
    }
    free(covered);
    if (spread) {
        for (int k = 0; k < CLS_SLABS && !st; k++) {
            st = cls_reduce_all(R, ctx, st, lf->L[k], cells, CLS_REDUCE_F32, CLS_REDUCE_SUM);
            if (!st) st = cls_reduce_all(R, ctx, st, lf->weight[k], cells, CLS_REDUCE_F32, CLS_REDUCE_SUM);
            if (!st) st = cls_reduce_all(R, ctx, st, var[k], cells, CLS_REDUCE_F32, CLS_REDUCE_SUM);
        }
        if (!st) st = cls_reduce_all(R, ctx, st, counts, 2, CLS_REDUCE_U64, CLS_REDUCE_SUM);
    }
    rep->nodes_smoothed += (size_t)counts[0];
    *n_empty = (size_t)counts[1];
    return st;
}

/* The threads' histograms and weights summed into ths[0]; the samples that met the box and
 * the sample blocks, counted. */
static void px_merge(px_thread *ths, int nth, uint64_t *n_box, size_t *nblocks) {
    for (int t = 1; t < nth; t++)
        for (int k = 0; k < CLS_SLABS; k++) {
            ths[0].weight[k] += ths[t].weight[k];
            for (int side = 0; side < 4; side++)
                for (int b = 0; b < RS_HIST + 2; b++) ths[0].hist[k][side][b] += ths[t].hist[k][side][b];
        }
    for (int t = 0; t < nth; t++) {
        *n_box += ths[t].n_box;
        for (int k = 0; k < CLS_SLABS; k++)
            for (px_block *b = ths[t].blocks[k]; b; b = b->next) (*nblocks)++;
    }
}

/* The cell sums into means: L = sum / n, and the variance of each node's mean into lf->sigma
 * (var[k] aliases it from here on). */
static void px_means(cls_lightfield *lf, float **var) {
    size_t cells = cls_lf_slab_cells(lf);
    for (int k = 0; k < CLS_SLABS; k++) {
        var[k] = lf->sigma[k]; /* statistical variance of each node's mean, for now */
        float *Lk = lf->L[k], *Wk = lf->weight[k];
#pragma omp parallel for schedule(static)
        for (size_t i = 0; i < cells; i++) {
            double n = Wk[i];
            /* Radiance is never negative: a mean below zero is read noise about a dark node,
             * and becomes 0 (its sigma keeps the noise). Exports and far fields rely on it. */
            if (n > 0) { Lk[i] = (float)fmax(0.0, Lk[i] / n); var[k][i] = (float)(var[k][i] / (n * n)); }
        }
    }
}

/* The report's counts and coverage, the light field's quantity, coverage and flux, and the
 * warning for nodes no frame observed; fails only when out of memory for the etendue. */
static cls_status px_finish(cls_ctx *ctx, cls_lightfield *lf, const char *name, cls_quantity quantity, const px_thread *th0,
                            uint64_t n_in, double w_in, uint64_t n_box, size_t n_empty, cls_resample_report *rep) {
    size_t cells = cls_lf_slab_cells(lf);
    rep->rays = n_in;
    /* coverage: the radiance-weighted fraction of the in-box samples inside the windows
       (the pixel analogue of the ray path's flux fraction); by count when all are dark */
    double w_box = 0;
    for (int k = 0; k < CLS_SLABS; k++) w_box += th0->weight[k];
    rep->coverage = w_box > 0 ? w_in / w_box : (double)n_in / (double)n_box;
    if (rep->coverage > 1) rep->coverage = 1;
    rep->nodes_total = cells * CLS_SLABS;
    for (int k = 0; k < CLS_SLABS; k++)
        for (size_t i = 0; i < cells; i++) rep->nodes_nonzero += lf->L[k][i] != 0;
    if (n_empty > 0)
        cls_warn(ctx, name, 0,
                 "%zu of %zu nodes (%.2f %%) look in directions no frame observed: they hold 0 with weight 0 "
                 "and sigma NaN — add frames there for a complete light field",
                 n_empty, rep->nodes_total, 100.0 * (double)n_empty / (double)rep->nodes_total);
    lf->quantity = quantity;
    lf->coverage = rep->coverage;
    cls_status st = cls_lf_total_flux(&lf->flux, ctx, lf);
    rep->flux_out = lf->flux;
    return st;
}

/* The cube about the envelope's centre, edge 1.01 x its longest edge. */
static cls_status px_cube(cls_ctx *ctx, const char *name, cls_box envelope, cls_box *box) {
    double big = 0;
    for (int a = 0; a < 3; a++) {
        double mn = cls_v3_get(envelope.min, a), mx = cls_v3_get(envelope.max, a);
        if (!(isfinite(mn) && isfinite(mx) && mx >= mn))
            return cls_error(ctx, CLS_ERR_INPUT, name, 0, "the lamp envelope is empty or not finite along %c — give a box",
                             "xyz"[a]);
        if (mx - mn > big) big = mx - mn;
    }
    if (!(big > 0)) return cls_error(ctx, CLS_ERR_INPUT, name, 0, "the lamp envelope is a point — give a box");
    double half = 0.5 * 1.01 * big;
    for (int a = 0; a < 3; a++) {
        double m = 0.5 * (cls_v3_get(envelope.min, a) + cls_v3_get(envelope.max, a));
        cls_v3_set(&box->min, a, m - half);
        cls_v3_set(&box->max, a, m + half);
    }
    return CLS_OK;
}

/* Step 1: the pixels of frames [f0, f1) to samples, by all threads (each into its own
 * px_thread); returns 1 when a frame failed (the message in ctx), else 0. */
static int px_frames_pass(cls_ctx *ctx, px_pass *ps, px_thread *ths, int nth, const char *name, size_t f0, size_t f1,
                          void (*progress)(void *, double), void *puser) {
    size_t nframes = f1 - f0;
    int stop = 0;
    size_t done_frames = 0;
#pragma omp parallel num_threads(nth)
    {
        int tid = omp_get_thread_num();
        px_thread *th = &ths[tid];
        cls_ctx *tctx = NULL;
        if (cls_ctx_create(&tctx) != CLS_OK) {
#pragma omp critical(px_err)
            {
                if (!stop) cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for a thread context");
#pragma omp atomic write
                stop = 1;
            }
        } else {
            *cls_ctx_limits(tctx) = *cls_ctx_limits(ctx);
        }
#pragma omp for schedule(dynamic)
        for (size_t i = f0; i < f1; i++) {
            int halt;
#pragma omp atomic read
            halt = stop;
            if (halt || !tctx) continue;
            cls_pixel_frame f;
            memset(&f, 0, sizeof f);
            cls_status fs = ps->src->get(ps->src->user, tctx, i, &f);
            int from_source = fs != CLS_OK;
            if (fs == CLS_OK) {
                fs = frame_samples(ps, th, tctx, i, &f);
                if (ps->src->release) ps->src->release(ps->src->user, &f);
            } else if (cls_ctx_status(tctx) == CLS_OK) {
                cls_error(tctx, fs, name, 0, "frame %zu could not be read", i);
                from_source = 0; /* the message names the frame */
            }
            if (fs != CLS_OK) {
#pragma omp critical(px_err)
                {
                    cls_status es = cls_ctx_status(tctx) ? cls_ctx_status(tctx) : fs;
                    if (!stop && from_source)
                        cls_error(ctx, es, NULL, 0, "frame %zu: %s", i, cls_ctx_message(tctx));
                    else if (!stop)
                        cls_error(ctx, es, NULL, 0, "%s", cls_ctx_message(tctx));
#pragma omp atomic write
                    stop = 1;
                }
            }
            size_t nd;
#pragma omp atomic capture
            nd = ++done_frames;
            if (progress && tid == 0) progress(puser, 0.6 * (double)nd / (double)nframes);
        }
        if (tctx) {
#pragma omp critical(px_err)
            {
                for (size_t w = 0; w < cls_ctx_warning_count(tctx); w++) cls_warn(ctx, NULL, 0, "%s", cls_ctx_warning(tctx, w));
            }
            cls_ctx_free(tctx);
        }
    }
    return stop;
}

/* Step 2: the grid and its st windows in *p (box, h and quantity left to the caller):
 * radiance-weighted quantiles of th's histograms, grown by one st cell. */
static void px_windows(cls_lf_params *p, const cls_lightfield *geo, const px_thread *th, int nu, int nv, int ns, int nt,
                       double quantile, double max_tan) {
    memset(p, 0, sizeof *p);
    p->nu = nu; p->nv = nv; p->ns = ns; p->nt = nt;
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &geo->slab[k];
        double allow = quantile * th->weight[k];
        double t[4];
        for (int side = 0; side < 4; side++) {
            int upper = side & 1;
            t[side] = th->weight[k] > 0 ? rs_window_edge(th->hist[k][side], upper, allow, max_tan) : (upper ? 1.0 : -1.0);
        }
        for (int ax = 0; ax < 2; ax++) {
            double lo = t[2 * ax], hi = t[2 * ax + 1];
            if (hi - lo < 2 * RS_MIN_TAN) {
                double m = 0.5 * (lo + hi);
                lo = m - RS_MIN_TAN;
                hi = m + RS_MIN_TAN;
            }
            int n = ax ? nt : ns;
            double face = ax ? (sl->v1 - sl->v0) / sl->h : (sl->u1 - sl->u0) / sl->h;
            double cellw = (face + hi - lo) / (n > 2 ? n - 2 : n);
            lo -= cellw;
            hi += cellw;
            if (lo < -max_tan) lo = -max_tan;
            if (hi > max_tan) hi = max_tan;
            p->st_tan[k][2 * ax] = lo;
            p->st_tan[k][2 * ax + 1] = hi;
        }
    }
}

/* The options in force: `opts` as given (NULL: cls_resample_pixels_opts_default's),
 * checked; a field outside its range is the caller's error. The pixel path reads the grid,
 * box, h, k, the window settings and the progress callback; the ray path's method, deposit,
 * smoothing, thickness and validation do not apply to it. */
static cls_status px_resolve(cls_ctx *ctx, cls_resample_opts *c, const cls_resample_opts *opts) {
    if (opts) *c = *opts;
    else cls_resample_pixels_opts_default(c);
    const char *bad = NULL;
    if (!(c->nu >= 1 && c->nv >= 1 && c->ns >= 2 && c->nt >= 2)) bad = "the grid needs NU, NV >= 1 and NS, NT >= 2";
    else if (!(c->k >= 1 && c->k <= 1024)) bad = "k must be 1..1024";
    else if (!(c->window_quantile > 0 && c->window_quantile < 0.5)) bad = "window_quantile must lie in (0, 0.5)";
    else if (!(c->max_tan > 0 && isfinite(c->max_tan))) bad = "max_tan must be positive";
    else if (!(c->h <= 0 || isfinite(c->h))) bad = "h must be finite (<= 0: 4 box sizes)";
    if (bad)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0,
                         "cls_resample_pixels: %s (grid %d,%d,%d,%d, k %d) — start from cls_resample_pixels_opts_default",
                         bad, c->nu, c->nv, c->ns, c->nt, c->k);
    return CLS_OK;
}

void cls_resample_pixels_opts_default(cls_resample_opts *o) {
    memset(o, 0, sizeof *o);
    o->nu = o->nv = PX_DEF_NU;
    o->ns = o->nt = PX_DEF_NS;
    o->k = PX_DEF_K;
    o->window_quantile = PX_DEF_QUANTILE;
    o->max_tan = PX_DEF_MAXTAN;
    o->min_thickness = 1.0; /* the cube about the envelope */
}

/* What the pixel path needs before it starts: frames, a calibrated photometric scale, and a
 * box (the cube about the envelope unless one is given). */
static cls_status px_check(cls_ctx *ctx, const char *name, const cls_frame_source *src, const cls_rig *rig,
                           cls_box envelope, int have_box, cls_box *box) {
    if (src->n == 0) return cls_error(ctx, CLS_ERR_INPUT, name, 0, "no frames to resample");
    if (!(rig->p[CLS_RIG_PHOT_SCALE] > 0 && isfinite(rig->p[CLS_RIG_PHOT_SCALE])))
        return cls_error(ctx, CLS_ERR_INPUT, name, 0, "the rig's photometric scale %g is not positive — calibrate it first",
                         rig->p[CLS_RIG_PHOT_SCALE]);
    return have_box ? CLS_OK : px_cube(ctx, name, envelope, box);
}

/* The frames pass's shared state: the slab geometry (*geo, the caller frees it), the
 * samples' quantisation range, the limits, and room for every frame's angles. */
static cls_status px_pass_init(cls_ctx *ctx, px_pass *ps, const cls_rig *rig, cls_frame_source *src, cls_box box,
                               double h, double max_tan, cls_lightfield **geo) {
    cls_lf_params gp;
    memset(&gp, 0, sizeof gp);
    gp.nu = gp.nv = 1; gp.ns = gp.nt = 2;
    gp.box = box; gp.h = h; gp.quantity = src->quantity; gp.geometry_only = 1; /* slabs and h only */
    cls_status st = cls_lf_create(geo, ctx, &gp);
    if (st) return st;
    ps->rig = rig;
    ps->geo = *geo;
    ps->src = src;
    ps->max_tan = max_tan;
    ps->max_samples = cls_ctx_limits(ctx)->max_rays;
    ps->max_pixels = cls_ctx_limits(ctx)->max_image_pixels;
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &(*geo)->slab[k];
        ps->qt.Ts[k] = max_tan + (sl->u1 - sl->u0) / sl->h;
        ps->qt.Tt[k] = max_tan + (sl->v1 - sl->v0) / sl->h;
        ps->qt.inv_h[k] = 1.0 / sl->h;
        ps->qt.inv_du[k] = 1.0 / (sl->u1 - sl->u0);
        ps->qt.inv_dv[k] = 1.0 / (sl->v1 - sl->v0);
        ps->qt.inv_2Ts[k] = 1.0 / (2 * ps->qt.Ts[k]);
        ps->qt.inv_2Tt[k] = 1.0 / (2 * ps->qt.Tt[k]);
    }
    ps->qt.hist_scale = RS_HIST / (2 * max_tan);
    ps->angles = calloc(src->n * 2, sizeof(double)); /* 0 for the frames another process reads */
    ps->seen = calloc(src->n, 1);
    if (!ps->angles || !ps->seen) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    ps->lens = px_lens_table(rig);
    return CLS_OK;
}

cls_status cls_resample_pixels(cls_lightfield **out, cls_ctx *ctx, const cls_rig *rig, cls_box envelope,
                               cls_frame_source *src, const cls_resample_opts *opts,
                               cls_resample_report *rep_out) {
    if (!out || !rig || !src || !src->get)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_resample_pixels: missing argument");
    *out = NULL;
    const char *name = src->name ? src->name : "frames";
    cls_resample_opts c;
    cls_status cst = px_resolve(ctx, &c, opts);
    if (cst) return cst;
    int nu = c.nu, nv = c.nv, ns = c.ns, nt = c.nt, kk = c.k, have_box = c.have_box;
    double quantile = c.window_quantile, max_tan = c.max_tan, hopt = c.h;
    cls_box box = have_box ? c.box : envelope;
    void (*progress)(void *, double) = c.progress_fn;
    void *puser = c.progress_user;
    cls_resample_report rep;
    memset(&rep, 0, sizeof rep);
    rep.nu = nu; rep.nv = nv; rep.ns = ns; rep.nt = nt; rep.k = kk;
    rep.flux_in = NAN;
    rep.flux_missed_box = NAN;
    rep.flux_missed_window = NAN;
    double t_start = omp_get_wtime();
    cls_status bs = px_check(ctx, name, src, rig, envelope, have_box, &box);
    if (bs) {
        if (rep_out) *rep_out = rep;
        return bs;
    }

    cls_status st = CLS_OK;
    cls_lightfield *geo = NULL, *lf = NULL;
    px_thread *ths = NULL;
    int nth = omp_get_max_threads();
    px_pass ps;
    memset(&ps, 0, sizeof ps);
    float *var[CLS_SLABS] = {0};

    size_t nframes = src->n;
    st = px_pass_init(ctx, &ps, rig, src, box, hopt, max_tan, &geo);
    if (st) goto done;
    ths = calloc((size_t)nth, sizeof *ths);
    if (!ths) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }

    /* 1. the pass over the frames (this process's share of them, with c.reduce) */
    const cls_reduce *R = c.reduce;
    uint64_t f0 = 0, f1 = nframes;
    if (cls_reduce_spread(R)) cls_reduce_share(nframes, R->rank, R->size, &f0, &f1);
    rep.read_local = f1 - f0;
    int stop = px_frames_pass(ctx, &ps, ths, nth, name, (size_t)f0, (size_t)f1, progress, puser);
    if (stop) st = cls_ctx_status(ctx) ? cls_ctx_status(ctx) : CLS_ERR_INTERNAL;
    rep.seconds_pass1 = omp_get_wtime() - t_start;

    /* merge the per-thread histograms and counts (and the processes') */
    uint64_t n_box = 0;
    size_t nblocks = 0;
    if (!st) px_merge(ths, nth, &n_box, &nblocks);
    st = cls_reduce_all(R, ctx, st, &ths[0].hist[0][0][0], sizeof ths[0].hist / sizeof(double), CLS_REDUCE_F64, CLS_REDUCE_SUM);
    if (!st) st = cls_reduce_all(R, ctx, st, ths[0].weight, CLS_SLABS, CLS_REDUCE_F64, CLS_REDUCE_SUM);
    if (!st) st = cls_reduce_all(R, ctx, st, &n_box, 1, CLS_REDUCE_U64, CLS_REDUCE_SUM);
    if (!st) st = cls_reduce_all(R, ctx, st, ps.angles, 2 * nframes, CLS_REDUCE_F64, CLS_REDUCE_SUM);
    if (!st) st = cls_reduce_all(R, ctx, st, ps.seen, nframes, CLS_REDUCE_U8, CLS_REDUCE_MAX);
    if (st) goto done;
    if (n_box == 0) {
        st = cls_error(ctx, CLS_ERR_INPUT, name, 0,
                       "no usable pixel: none of the %zu frames has a finite pixel whose line meets the box", nframes);
        goto done;
    }

    /* 2. st windows: radiance-weighted quantiles, grown by one st cell */
    cls_lf_params p;
    px_windows(&p, geo, &ths[0], nu, nv, ns, nt, quantile, max_tan);
    p.box = box; p.h = hopt; p.quantity = src->quantity; p.with_stats = 1;
    st = cls_lf_create(&lf, ctx, &p);
    if (st) goto done;
    if (progress) progress(puser, 0.65);

    /* 3. cell means (sums into L, weight and sigma, then divided) */
    double t_bin0 = omp_get_wtime();
    uint64_t n_in = 0;
    double w_in = 0;
    st = px_cell_sums(ctx, lf, &ps, ths, nth, nblocks, &n_in, &w_in);
    for (int k = 0; k < CLS_SLABS && !st; k++) {
        size_t cells = cls_lf_slab_cells(lf);
        st = cls_reduce_all(R, ctx, st, lf->L[k], cells, CLS_REDUCE_F32, CLS_REDUCE_SUM);
        if (!st) st = cls_reduce_all(R, ctx, st, lf->weight[k], cells, CLS_REDUCE_F32, CLS_REDUCE_SUM);
        if (!st) st = cls_reduce_all(R, ctx, st, lf->sigma[k], cells, CLS_REDUCE_F32, CLS_REDUCE_SUM);
    }
    if (!st) st = cls_reduce_all(R, ctx, st, &n_in, 1, CLS_REDUCE_U64, CLS_REDUCE_SUM);
    if (!st) st = cls_reduce_all(R, ctx, st, &w_in, 1, CLS_REDUCE_F64, CLS_REDUCE_SUM);
    if (st) goto done;
    /* the samples are no longer needed */
    for (int t = 0; t < nth; t++)
        for (int k = 0; k < CLS_SLABS; k++) { free_blocks(ths[t].blocks[k]); ths[t].blocks[k] = NULL; }
    if (n_in == 0) {
        st = cls_error(ctx, CLS_ERR_INPUT, name, 0, "no usable pixel: no sample falls inside the st windows");
        goto done;
    }
    px_means(lf, var);
    rep.seconds_bin = omp_get_wtime() - t_bin0;
    if (progress) progress(puser, 0.75);

    /* 4. regression of the empty nodes the frames cover */
    size_t n_empty = 0;
    st = px_regress(ctx, rig, lf, &ps, nframes, kk, (float *const *)var, R, &n_empty, &rep);
    if (st) goto done;
    if (progress) progress(puser, 0.9);

    /* 5. sigma: statistics, photometric scale, geometry (in quadrature) */
    px_sigma(lf, rig, box, ps.angles, (float *const *)var);
    /* var[] aliases lf->sigma: it now holds sigma */
    st = px_finish(ctx, lf, name, src->quantity, &ths[0], n_in, w_in, n_box, n_empty, &rep);
    if (st) goto done;
    rep.seconds_total = omp_get_wtime() - t_start;
    if (progress) progress(puser, 1.0);
    *out = lf;
    lf = NULL;
done:
    if (ths) {
        for (int t = 0; t < nth; t++)
            for (int k = 0; k < CLS_SLABS; k++) free_blocks(ths[t].blocks[k]);
        free(ths);
    }
    free(ps.angles);
    free(ps.lens);
    free(ps.seen);
    cls_lf_free(geo);
    cls_lf_free(lf);
    if (rep_out) *rep_out = rep;
    return st;
}
