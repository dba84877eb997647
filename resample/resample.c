/* Rays to the two-plane grid (docs/ARCHITECTURE.md §5, docs/RESAMPLING.md).
 *
 * Default method, three streaming passes over the rays:
 *   A. extent of the start points and total flux (skipped when the box is given);
 *   B. per slab, flux histograms of where the rays cross the st plane, which give st
 *      windows holding all but `window_quantile` of the flux on each side;
 *   C. each ray's flux is deposited on the 16 surrounding nodes with the quadrilinear hat
 *      weights (the same basis the lookup reconstructs with), so L = deposit / etendue
 *      conserves flux exactly; nodes that received fewer than k rays' worth are spread
 *      over the ball of grid cells around them that holds k rays, found by walking the
 *      grid offsets in order of length (a sample-point adaptive kernel, which conserves
 *      flux too).
 * The baseline (CLS_RESAMPLE_NODE_KNN) holds every ray and asks FLANN for the k nearest
 * rays of every node: the textbook estimator, kept to measure against. */
#include "cls_resample.h"
#include "internal_resample.h"

#include <flann/flann.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RS_BLOCK 65536
#define RS_DEF_NU 16
#define RS_DEF_NS 64
#define RS_DEF_K 8
#define RS_DEF_QUANTILE 2.5e-4
#define RS_DEF_MAXTAN 8.0
#define RS_DEF_THICK 1.0
#define RS_VAL_WARN 0.10 /* held-out RMS error above which resample warns */
#define RS_VAL_MAX_LOSS 0.005 /* coverage a candidate may lose against the other */
#define RS_MAX_CAND CLS_RESAMPLE_MAX_CAND
#define RS_FINE_NS 128        /* the refined st grid the validation tries */
#define RS_VAL_SIGNIF 2.0     /* standard deviations by which the refined grid must win */
#define RS_DEF_SMOOTH_UV 1.0
#define RS_DEF_SMOOTH_ST 1.0

void cls_resample_opts_default(cls_resample_opts *o) {
    memset(o, 0, sizeof *o);
    /* nu..nt 0: the default grid, its st refined where the validation shows it pays */
    o->method = CLS_RESAMPLE_BINNED;
    o->k = RS_DEF_K;
    o->window_quantile = RS_DEF_QUANTILE;
    o->max_tan = RS_DEF_MAXTAN;
    o->min_thickness = -1.0; /* chosen by validation */
    o->smooth_uv = RS_DEF_SMOOTH_UV;
    o->smooth_st = RS_DEF_SMOOTH_ST;
}

typedef cls_status (*block_fn)(void *user, const cls_ray *r, size_t n);

/* Streams every ray of src through fn in blocks; checks each ray's numbers. */
static cls_status stream_rays(cls_ctx *ctx, cls_ray_source *src, cls_ray *buf, block_fn fn, void *user) {
    cls_status st = src->rewind(src->user);
    if (st) return st;
    uint64_t seen = 0;
    for (;;) {
        size_t n = 0;
        st = src->read(src->user, buf, RS_BLOCK, &n);
        if (st) return st;
        if (n == 0) break;
        for (size_t i = 0; i < n; i++) {
            const cls_ray *r = &buf[i];
            if (!(isfinite(r->flux) && r->flux >= 0 && isfinite(r->p.x) && isfinite(r->p.y) &&
                  isfinite(r->p.z) && isfinite(r->d.x) && isfinite(r->d.y) && isfinite(r->d.z) &&
                  cls_v3_dot(r->d, r->d) > 0))
                return cls_error(ctx, CLS_ERR_INPUT, src->name, 0,
                                 "ray %llu has a non-finite or negative value or a zero direction",
                                 (unsigned long long)(src->first_index + seen + i));
        }
        seen += n;
        st = fn(user, buf, n);
        if (st) return st;
    }
    return CLS_OK;
}

/* ---------------------------------------------------------------- spread over processes */
/* With a cls_reduce (opts.reduce, cls_reduce.h) every process streams its share of the rays and
 * each pass's sums are combined right after it, on every process, so that all of them go on
 * with the same numbers as one process would have (up to the order of the additions;
 * docs/SCALE.md). The pass's own status goes into the combination: a process whose read
 * failed stops every process at that point. */
static cls_status red_box(const cls_reduce *R, cls_ctx *ctx, cls_status st, cls_box *b) {
    double mn[3] = {b->min.x, b->min.y, b->min.z}, mx[3] = {b->max.x, b->max.y, b->max.z};
    st = cls_reduce_all(R, ctx, st, mn, 3, CLS_REDUCE_F64, CLS_REDUCE_MIN);
    if (!st) st = cls_reduce_all(R, ctx, st, mx, 3, CLS_REDUCE_F64, CLS_REDUCE_MAX);
    if (!st && cls_reduce_spread(R)) {
        b->min = cls_v3(mn[0], mn[1], mn[2]);
        b->max = cls_v3(mx[0], mx[1], mx[2]);
    }
    return st;
}

static cls_status red_sum(const cls_reduce *R, cls_ctx *ctx, cls_status st, double *v, size_t n) {
    return cls_reduce_all(R, ctx, st, v, n, CLS_REDUCE_F64, CLS_REDUCE_SUM);
}

static cls_status red_count(const cls_reduce *R, cls_ctx *ctx, cls_status st, uint64_t *v) {
    return cls_reduce_all(R, ctx, st, v, 1, CLS_REDUCE_U64, CLS_REDUCE_SUM);
}

/* ---------------------------------------------------------------- pass A: extent */
typedef struct { cls_box b; double flux; uint64_t n, n_local; } extent_state;

static inline void box_grow(cls_box *b, cls_vec3 p) {
    if (p.x < b->min.x) b->min.x = p.x;
    if (p.y < b->min.y) b->min.y = p.y;
    if (p.z < b->min.z) b->min.z = p.z;
    if (p.x > b->max.x) b->max.x = p.x;
    if (p.y > b->max.y) b->max.y = p.y;
    if (p.z > b->max.z) b->max.z = p.z;
}

static cls_status extent_fn(void *user, const cls_ray *r, size_t n) {
    extent_state *e = user;
    for (size_t i = 0; i < n; i++) {
        box_grow(&e->b, r[i].p);
        e->flux += r[i].flux;
    }
    e->n += n;
    return CLS_OK;
}

/* ---------------------------------------------------------------- pass B: windows */
typedef struct {
    const cls_lightfield *geo; /* geometry only: box, faces, h */
    double max_tan;
    double hist[CLS_SLABS][4][RS_HIST + 2]; /* [0] below -max_tan, [RS_HIST+1] above */
    double face_flux[CLS_SLABS];
    double missed_box;
    rs_focus_moments focus[CLS_SLABS];
} window_state;

static cls_status window_fn(void *user, const cls_ray *r, size_t n) {
    window_state *w = user;
    for (size_t i = 0; i < n; i++) {
        double c[4];
        int k = cls_lf_line_coords(w->geo, r[i].p, r[i].d, c, NULL);
        if (k < 0) { w->missed_box += r[i].flux; continue; }
        const cls_slab *sl = &w->geo->slab[k];
        double f = r[i].flux;
        w->face_flux[k] += f;
        rs_focus_add(&w->focus[k], sl, r[i].p, f);
        w->hist[k][0][rs_hist_bin((c[2] - sl->u0) / sl->h, w->max_tan)] += f;
        w->hist[k][1][rs_hist_bin((c[2] - sl->u1) / sl->h, w->max_tan)] += f;
        w->hist[k][2][rs_hist_bin((c[3] - sl->v0) / sl->h, w->max_tan)] += f;
        w->hist[k][3][rs_hist_bin((c[3] - sl->v1) / sl->h, w->max_tan)] += f;
    }
    return CLS_OK;
}

/* ---------------------------------------------------------------- pass C: deposit */
/* The deposit grids of a build, kept from one build to the next (the validation's candidates
 * and the final build): fresh pages cost a fault each on first touch, 0.1-0.3 s a build on
 * the refined grid. A build leaves the nodes it touched listed, and the next one clears just
 * those, whatever the grids' sizes. */
typedef struct {
    size_t cap[CLS_SLABS];     /* cells per slab the buffers hold */
    size_t reserve;            /* cells per slab to allocate at least (the largest build's):
                                  pages one build touched serve the next, however their
                                  layouts differ, instead of new ones faulted in */
    double *phi[CLS_SLABS], *phi2[CLS_SLABS];
    float *cnt[CLS_SLABS], *G[CLS_SLABS];
    unsigned char *need[CLS_SLABS];
    size_t *touched[CLS_SLABS]; /* the nodes with need set (all others are zero everywhere) */
    size_t ntouched[CLS_SLABS], touched_cap[CLS_SLABS];
    int used[CLS_SLABS];        /* the last build deposited on slab k */
    int small_pages;            /* no huge-page hint (more than RS_HUGE_MAX_RAYS rays) */
} rs_work;

static void work_free_slab(rs_work *w, int k) {
    free(w->phi[k]); free(w->phi2[k]); free(w->cnt[k]); free(w->G[k]); free(w->need[k]);
    free(w->touched[k]);
    w->phi[k] = w->phi2[k] = NULL;
    w->cnt[k] = w->G[k] = NULL;
    w->need[k] = NULL;
    w->touched[k] = NULL;
    w->cap[k] = w->ntouched[k] = w->touched_cap[k] = 0;
    w->used[k] = 0;
}

static void work_free(rs_work *w) {
    for (int k = 0; k < CLS_SLABS; k++) work_free_slab(w, k);
}

static void *work_alloc(const rs_work *w, size_t n, size_t size) {
    void *p = calloc(n, size);
    if (!w->small_pages) cls_mem_hint_huge(p, n * size);
    return p;
}

/* Slab k's zeroed buffers for `cells` nodes; 0 when out of memory. Only a final build needs
 * phi2 (for sigma): it is allocated when first needed. The buffers are touched sparsely but in clusters (the nodes
 * near the rays), so they get huge pages (docs/RESAMPLING.md, "Speed"). */
static int work_slab(rs_work *w, int k, size_t cells, int scoring) {
    if (w->cap[k] < cells) {
        work_free_slab(w, k);
        if (cells < w->reserve) cells = w->reserve;
        w->phi[k] = work_alloc(w, cells, sizeof(double));
        w->cnt[k] = work_alloc(w, cells, sizeof(float));
        w->G[k] = work_alloc(w, cells, sizeof(float));
        w->need[k] = work_alloc(w, cells, 1);
        if (!w->phi[k] || !w->cnt[k] || !w->G[k] || !w->need[k]) {
            work_free_slab(w, k);
            return 0;
        }
        w->cap[k] = cells;
    } else {
        for (size_t j = 0; j < w->ntouched[k]; j++) {
            size_t i = w->touched[k][j];
            w->phi[k][i] = 0;
            if (w->phi2[k]) w->phi2[k][i] = 0;
            w->cnt[k][i] = w->G[k][i] = 0;
            w->need[k][i] = 0;
        }
    }
    if (!scoring && !w->phi2[k] && !(w->phi2[k] = work_alloc(w, w->cap[k], sizeof(double)))) return 0;
    w->ntouched[k] = 0;
    return 1;
}

static int size_cmp(const void *pa, const void *pb) {
    size_t a = *(const size_t *)pa, b = *(const size_t *)pb;
    return a < b ? -1 : a > b;
}

/* Appends i to slab k's list of touched nodes (need[i] already set); 0 when out of memory. */
static int work_list(rs_work *w, int k, size_t i) {
    if (w->ntouched[k] == w->touched_cap[k]) {
        size_t cap = w->touched_cap[k] ? 2 * w->touched_cap[k] : 65536;
        size_t *t = realloc(w->touched[k], cap * sizeof(size_t));
        if (!t) return 0;
        w->touched[k] = t;
        w->touched_cap[k] = cap;
    }
    w->touched[k][w->ntouched[k]++] = i;
    return 1;
}

/* Puts slab k's list of touched nodes in increasing order. The list holds exactly the nodes
 * with need set, so where it is not tiny, a scan of need (8 bytes at a time) rewrites it in
 * order: 10-20x faster than sorting a million entries. */
static void work_sort(rs_work *w, int k, size_t cells) {
    size_t n = w->ntouched[k];
    if (n < 2) return;
    if (n < cells / 256) {
        qsort(w->touched[k], n, sizeof(size_t), size_cmp);
        return;
    }
    const unsigned char *need = w->need[k];
    size_t *t = w->touched[k], m = 0, i = 0;
    for (; i + 8 <= cells; i += 8) {
        uint64_t word;
        memcpy(&word, need + i, sizeof word);
        if (!word) continue;
        for (size_t j = i; j < i + 8; j++)
            if (need[j]) t[m++] = j;
    }
    for (; i < cells; i++)
        if (need[i]) t[m++] = i;
}

/* Sets need[i] and lists i; 0 when out of memory. */
static int work_need(rs_work *w, int k, size_t i) {
    if (w->need[k][i]) return 1;
    if (!work_list(w, k, i)) return 0;
    w->need[k][i] = 1;
    return 1;
}

typedef struct {
    cls_lightfield *lf;
    double *phi[CLS_SLABS], *phi2[CLS_SLABS];
    float *cnt[CLS_SLABS];
    double inside, missed_window, missed_box;
    const rs_kde_params *kde; /* CLS_RESAMPLE_KDE */
    kde_scratch *scratch;
    rs_work *w;               /* hat and nearest deposits list the nodes they touch in it */
    int oom;
    /* the parallel hat deposit: each ray's slab, cell and hat weights, then per thread the
     * nodes it touched first (slab, index) */
    struct dep_rec *rec;
    size_t *fresh;            /* nthreads x fresh_cap */
    size_t *nfresh;
    size_t fresh_cap;
    int nthreads;
} deposit_state;

typedef struct dep_rec {
    int k;                    /* slab, or -1 (missed the box), -2 (missed the window) */
    int iu, iv, is, it;
    double w[8];              /* hat weights: u0 u1 v0 v1 s0 s1 t0 t1 */
} dep_rec;

/* The reconstruction's own hat weights (cls_lf_hat) of x: node *i gets w0, *i + 1 gets w1. */
static inline void hat1(double x, double x0, double x1, int n, int *i, double *w0, double *w1) {
    cls_lf_hat(x, x0, x1, n, i, w1);
    *w0 = 1 - *w1;
}

/* The slab and (u,v,s,t) of a ray, or -1 when its line misses the box or its st window;
 * books the ray's flux as inside, missed by the box or missed by the window. */
static inline int deposit_slab(deposit_state *d, const cls_ray *r, double c[4]) {
    int inwin;
    int k = cls_lf_line_coords(d->lf, r->p, r->d, c, &inwin);
    if (k < 0) { d->missed_box += r->flux; return -1; }
    if (!inwin) { d->missed_window += r->flux; return -1; }
    d->inside += r->flux;
    return k;
}

/* Nearest-node deposit (each ray to the node of the grid cell it falls in). */
static cls_status deposit_nearest_fn(void *user, const cls_ray *r, size_t n) {
    deposit_state *d = user;
    cls_lightfield *lf = d->lf;
    for (size_t i = 0; i < n; i++) {
        double c[4], f = r[i].flux;
        int k = deposit_slab(d, &r[i], c);
        if (k < 0) continue;
        const cls_slab *sl = &lf->slab[k];
        size_t idx = cls_lf_index(lf, rs_cell_of(c[0], sl->u0, sl->u1, lf->nu), rs_cell_of(c[1], sl->v0, sl->v1, lf->nv),
                                  rs_cell_of(c[2], sl->s0, sl->s1, lf->ns), rs_cell_of(c[3], sl->t0, sl->t1, lf->nt));
        if (!d->w->need[k][idx] && !work_need(d->w, k, idx)) { d->oom = 1; return CLS_ERR_NOMEM; }
        d->phi[k][idx] += f;
        if (d->phi2[k]) d->phi2[k][idx] += f * f;
        d->cnt[k][idx] += 1.0f;
    }
    return CLS_OK;
}

/* Focus-aware kernel deposit (kde.c). */
static cls_status deposit_kde_fn(void *user, const cls_ray *r, size_t n) {
    deposit_state *d = user;
    for (size_t i = 0; i < n; i++) {
        double c[4];
        int k = deposit_slab(d, &r[i], c);
        if (k < 0) continue;
        rs_kde_scatter(d->lf, k, d->kde, c, r[i].flux, d->phi[k], d->phi2[k], d->cnt[k], d->scratch);
    }
    return CLS_OK;
}

#define RS_SUB 8192 /* rays a sub-block of the parallel deposit */

/* The nodes the threads touched first, moved to the workspace's lists; 0 when out of memory. */
static int deposit_flush(deposit_state *d) {
    size_t cells = cls_lf_slab_cells(d->lf);
    int ok = 1;
    for (int t = 0; t < d->nthreads; t++) {
        const size_t *fresh = d->fresh + (size_t)t * d->fresh_cap;
        for (size_t j = 0; j < d->nfresh[t] && ok; j++) ok = work_list(d->w, (int)(fresh[j] / cells), fresh[j] % cells);
        d->nfresh[t] = 0;
    }
    return ok;
}

/* The hat deposit, in parallel and with the serial order of additions. Each ray's slab,
 * cell and weights are computed by any thread; then every thread adds the block's rays to the
 * nodes of its own stripe of v (all slabs), in ray order, so every node sees the same sums in
 * the same order whatever the number of threads. Nodes touched for the first time are listed
 * per thread (their need flag is written by the stripe's owner only) and moved to the
 * workspace's lists afterwards (deposit_flush). */
static cls_status deposit_fn(void *user, const cls_ray *r, size_t n) {
    deposit_state *d = user;
    cls_lightfield *lf = d->lf;
    dep_rec *rec = d->rec;
#pragma omp parallel for schedule(static)
    for (long ii = 0; ii < (long)n; ii++) {
        size_t i = (size_t)ii;
        double c[4];
        int inwin;
        dep_rec *e = &rec[i];
        int k = cls_lf_line_coords(lf, r[i].p, r[i].d, c, &inwin);
        e->k = k < 0 ? -1 : !inwin ? -2 : k;
        if (e->k < 0) continue;
        const cls_slab *sl = &lf->slab[k];
        hat1(c[0], sl->u0, sl->u1, lf->nu, &e->iu, &e->w[0], &e->w[1]);
        hat1(c[1], sl->v0, sl->v1, lf->nv, &e->iv, &e->w[2], &e->w[3]);
        hat1(c[2], sl->s0, sl->s1, lf->ns, &e->is, &e->w[4], &e->w[5]);
        hat1(c[3], sl->t0, sl->t1, lf->nt, &e->it, &e->w[6], &e->w[7]);
    }
    for (size_t i = 0; i < n; i++) { /* the flux booked in ray order, as before */
        if (rec[i].k == -1) d->missed_box += r[i].flux;
        else if (rec[i].k == -2) d->missed_window += r[i].flux;
        else d->inside += r[i].flux;
    }
    for (size_t i0 = 0; i0 < n; i0 += RS_SUB) {
        size_t i1 = n - i0 < RS_SUB ? n : i0 + RS_SUB;
#pragma omp parallel num_threads(d->nthreads)
    {
        int t = omp_get_thread_num(), nth = omp_get_num_threads();
        int lo = lf->nv * t / nth, hi = lf->nv * (t + 1) / nth;
        size_t *fresh = d->fresh + (size_t)t * d->fresh_cap, *nfresh = &d->nfresh[t];
        for (size_t i = i0; i < i1 && lo < hi; i++) {
            const dep_rec *e = &rec[i];
            if (e->k < 0 || e->iv + 1 < lo || e->iv >= hi) continue;
            int k = e->k;
            double f = r[i].flux;
            double *phi = d->phi[k], *phi2 = d->phi2[k];
            float *cnt = d->cnt[k];
            unsigned char *need = d->w->need[k];
            for (int b = 0; b < 2; b++) {
                int iv = e->iv + b;
                if (iv < lo || iv >= hi || e->w[2 + b] == 0) continue;
                for (int a = 0; a < 2; a++) {
                    double wuv = e->w[a] * e->w[2 + b];
                    if (wuv == 0) continue;
                    size_t base = cls_lf_index(lf, e->iu + a, iv, e->is, e->it);
                    for (int q = 0; q < 2; q++) {
                        if (e->w[6 + q] == 0) continue;
                        for (int g = 0; g < 2; g++) {
                            double w = wuv * e->w[6 + q] * e->w[4 + g];
                            if (w == 0) continue;
                            size_t idx = base + (size_t)q * lf->ns + g;
                            if (!need[idx]) { /* at most 16 RS_SUB a sub-block: fresh_cap */
                                need[idx] = 1;
                                fresh[(*nfresh)++] = (size_t)k * cls_lf_slab_cells(lf) + idx;
                            }
                            double wf = w * f;
                            phi[idx] += wf;
                            if (phi2) phi2[idx] += wf * wf;
                            cnt[idx] += (float)w;
                        }
                    }
                }
            }
        }
    }
        if (!deposit_flush(d)) { d->oom = 1; return CLS_ERR_NOMEM; }
    }
    return CLS_OK;
}

/* Spreads the deposit of nodes holding fewer than k rays over the grid ball around them
 * that holds k rays. Returns the nodes spread.
 *
 * The ball's radius r is the distance, in grid steps, at which the occupied nodes nearest
 * the sparse one (itself included) hold k rays between them, looking at no more than
 * min(4 k, 64) occupied nodes and never beyond R_MAX. The nodes are a regular grid, so the
 * nearest ones are found by walking the integer offsets in order of length (those within
 * R_MAX: 425 of them) and reading the dense ray counts: exact, and several times faster
 * than the k-d tree over the occupied nodes that did this before (FLANN, the same radii;
 * docs/RESAMPLING.md, "Adaptive smoothing"). The deposit is then spread over the ball's
 * nodes (offsets with |o|^2 <= r^2 inside the grid: a prefix of the same list) in
 * proportion to their etendue, which is computed only on the nodes that hold flux (the
 * occupied ones and the balls: 5-15 % of a large grid). Radii are found in parallel; the
 * balls are marked and spread stripe by stripe of the t index (R_STRIPE below: the even
 * stripes side by side, then the odd ones, each in node order), so the result does not
 * depend on the number of threads. */
enum { R_MAX = 3, R_SIDE = 2 * R_MAX + 1, R_CUBE = R_SIDE * R_SIDE * R_SIDE * R_SIDE };
typedef struct { signed char o[4]; int d2; } rs_offset;

static int offset_cmp(const void *pa, const void *pb) {
    const rs_offset *a = pa, *b = pb;
    if (a->d2 != b->d2) return a->d2 < b->d2 ? -1 : 1;
    for (int d = 0; d < 4; d++)
        if (a->o[d] != b->o[d]) return a->o[d] < b->o[d] ? -1 : 1;
    return 0;
}

/* The offsets with |o|^2 <= R_MAX^2, shortest first (ties in a fixed order). */
static int ball_offsets(rs_offset *off) {
    int n = 0;
    for (int a = -R_MAX; a <= R_MAX; a++)
        for (int b = -R_MAX; b <= R_MAX; b++)
            for (int c = -R_MAX; c <= R_MAX; c++)
                for (int d = -R_MAX; d <= R_MAX; d++) {
                    int d2 = a * a + b * b + c * c + d * d;
                    if (d2 > R_MAX * R_MAX) continue;
                    off[n].o[0] = (signed char)a; off[n].o[1] = (signed char)b;
                    off[n].o[2] = (signed char)c; off[n].o[3] = (signed char)d;
                    off[n].d2 = d2;
                    n++;
                }
    qsort(off, (size_t)n, sizeof *off, offset_cmp);
    return n;
}

/* Memory order of offsets (the node index's: v, u, t, s from the slowest). */
static int offset_mem_cmp(const void *pa, const void *pb) {
    const rs_offset *a = pa, *b = pb;
    static const int order[4] = {1, 0, 3, 2};
    for (int d = 0; d < 4; d++)
        if (a->o[order[d]] != b->o[order[d]]) return a->o[order[d]] < b->o[order[d]] ? -1 : 1;
    return 0;
}

/* The node at q + o, or -1 outside the grid. */
static inline long offset_node(const cls_lightfield *lf, const int q[4], const rs_offset *o) {
    int iu = q[0] + o->o[0], iv = q[1] + o->o[1], is = q[2] + o->o[2], it = q[3] + o->o[3];
    if (iu < 0 || iu >= lf->nu || iv < 0 || iv >= lf->nv || is < 0 || is >= lf->ns || it < 0 || it >= lf->nt)
        return -1;
    return (long)cls_lf_index(lf, iu, iv, is, it);
}

/* The sparse nodes of one slab and their balls. */
typedef struct {
    size_t n;            /* sparse nodes */
    size_t *node;        /* their indices, in node order */
    int *reach;          /* the squared radius of each one's ball */
    rs_offset off[R_CUBE];
    int noff;
    /* the ball of squared radius r2 (0..R_MAX^2), its offsets in memory order: ball[start[r2]]
     * to ball[start[r2 + 1]] (cache-friendly spreading) */
    rs_offset *ball;
    int start[R_MAX * R_MAX + 2];
    /* the sparse nodes by stripe of the t index (R_STRIPE wide): stripe i holds
     * node[sorder[sstart[i]]] .. node[sorder[sstart[i + 1] - 1]], in node order */
    int nstripe;
    size_t *sorder, *sstart;
} rs_balls;

/* Stripes of the t index R_STRIPE wide: a ball reaches R_MAX either side, so the balls of
 * stripes i and i + 2 never share a node (R_STRIPE > 2 R_MAX - 1), and the even stripes can
 * be worked on concurrently, then the odd ones. The stripes are fixed by the grid, so the
 * numbers do not depend on the number of threads. */
enum { R_STRIPE = 8 };
_Static_assert(R_STRIPE > 2 * R_MAX - 1, "the balls of stripes i and i + 2 must not share a node");

static void balls_free(rs_balls *b) {
    free(b->node);
    free(b->reach);
    free(b->ball);
    free(b->sorder);
    free(b->sstart);
    b->ball = NULL;
    b->node = NULL;
    b->reach = NULL;
    b->sorder = b->sstart = NULL;
    b->n = 0;
}

/* Groups the sparse nodes by stripe (b->sorder, b->sstart); 0 when out of memory. */
static int balls_stripes(const cls_lightfield *lf, rs_balls *b) {
    b->nstripe = (lf->nt + R_STRIPE - 1) / R_STRIPE;
    b->sorder = malloc((b->n ? b->n : 1) * sizeof(size_t));
    b->sstart = calloc((size_t)b->nstripe + 1, sizeof(size_t));
    if (!b->sorder || !b->sstart) return 0;
    for (size_t j = 0; j < b->n; j++) {
        int q[4];
        rs_unindex(lf, b->node[j], q);
        b->sstart[q[3] / R_STRIPE + 1]++;
    }
    for (int i = 0; i < b->nstripe; i++) b->sstart[i + 1] += b->sstart[i];
    size_t *fill = malloc(((size_t)b->nstripe + 1) * sizeof(size_t));
    if (!fill) return 0;
    memcpy(fill, b->sstart, ((size_t)b->nstripe + 1) * sizeof(size_t));
    for (size_t j = 0; j < b->n; j++) {
        int q[4];
        rs_unindex(lf, b->node[j], q);
        b->sorder[fill[q[3] / R_STRIPE]++] = j;
    }
    free(fill);
    return 1;
}

/* Step 1: the sparse nodes (0 < cnt < k) among the listed ones (every node with cnt > 0, in
 * node order) and the radii of their balls. */
static cls_status balls_find(cls_ctx *ctx, const cls_lightfield *lf, int k, const float *cnt, const size_t *list,
                             size_t nlist, rs_balls *b, double *t_index, double *t_query) {
    double t0 = omp_get_wtime();
    size_t nocc = 0, nsparse = 0;
    for (size_t j = 0; j < nlist; j++) {
        float c = cnt[list[j]];
        if (c > 0) { nocc++; if (c < k) nsparse++; }
    }
    b->n = 0;
    if (nsparse == 0 || nocc < 2) return CLS_OK;
    size_t knn = 4 * (size_t)k < 64 ? 4 * (size_t)k : 64;
    if (knn > nocc) knn = nocc;
    b->noff = ball_offsets(b->off);
    b->node = malloc(nsparse * sizeof(size_t));
    b->reach = malloc(nsparse * sizeof(int));
    int nball = 0;
    for (int r2 = 0; r2 <= R_MAX * R_MAX; r2++)
        for (int m = 0; m < b->noff && b->off[m].d2 <= r2; m++) nball++;
    b->ball = malloc((size_t)nball * sizeof(rs_offset));
    if (!b->node || !b->reach || !b->ball) {
        balls_free(b);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for adaptive smoothing");
    }
    nball = 0;
    for (int r2 = 0; r2 <= R_MAX * R_MAX; r2++) {
        b->start[r2] = nball;
        for (int m = 0; m < b->noff && b->off[m].d2 <= r2; m++) b->ball[nball++] = b->off[m];
        qsort(b->ball + b->start[r2], (size_t)(nball - b->start[r2]), sizeof(rs_offset), offset_mem_cmp);
    }
    b->start[R_MAX * R_MAX + 1] = nball;
    for (size_t j = 0; j < nlist; j++)
        if (cnt[list[j]] > 0 && cnt[list[j]] < k) b->node[b->n++] = list[j];
    double t1 = omp_get_wtime();
    *t_index += t1 - t0;
    const rs_offset *off = b->off;
    int noff = b->noff;
#pragma omp parallel for schedule(dynamic, 1024)
    for (long j = 0; j < (long)nsparse; j++) {
        int q[4];
        rs_unindex(lf, b->node[j], q);
        /* r^2: the length at which the occupied nodes met so far hold k rays, or the
         * knn-th occupied node's; R_MAX^2 when neither happens within R_MAX */
        double acc = 0;
        size_t seen = 0;
        int r2 = R_MAX * R_MAX;
        for (int m = 0; m < noff; m++) {
            long nb = offset_node(lf, q, &off[m]);
            if (nb < 0 || !(cnt[nb] > 0)) continue;
            acc += cnt[nb];
            seen++;
            if (acc >= k || seen == knn) { r2 = off[m].d2; break; }
        }
        b->reach[j] = r2;
    }
    *t_query += omp_get_wtime() - t1;
    return CLS_OK;
}


/* Step 3: each sparse node's deposit spread over its ball in proportion to the etendue G
 * (known on every ball node); phi2 NULL where the squares are not kept. Returns the nodes
 * spread. */
static cls_status balls_spread(cls_ctx *ctx, const cls_lightfield *lf, const rs_balls *b, const float *G,
                               double *phi, double *phi2, size_t *n_spread) {
    *n_spread = 0;
    if (b->n == 0) return CLS_OK;
    double *src = malloc(3 * b->n * sizeof(double)); /* phi, phi2 and the ball's etendue */
    if (!src) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for adaptive smoothing");
#pragma omp parallel for schedule(dynamic, 1024)
    for (long j = 0; j < (long)b->n; j++) {
        int q[4];
        rs_unindex(lf, b->node[j], q);
        double g = 0;
        for (int m = b->start[b->reach[j]]; m < b->start[b->reach[j] + 1]; m++) {
            long nb = offset_node(lf, q, &b->ball[m]);
            if (nb >= 0) g += G[nb];
        }
        src[3 * j + 2] = g;
    }
#pragma omp parallel for schedule(static)
    for (long j = 0; j < (long)b->n; j++) {
        src[3 * j] = phi[b->node[j]];
        src[3 * j + 1] = phi2 ? phi2[b->node[j]] : 0;
        if (src[3 * j + 2] > 0) {
            phi[b->node[j]] = 0;
            if (phi2) phi2[b->node[j]] = 0;
        }
    }
    size_t spread = 0;
    /* the even stripes side by side, then the odd ones; each stripe in node order */
    for (int parity = 0; parity < 2; parity++) {
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : spread)
        for (int i = parity; i < b->nstripe; i += 2)
            for (size_t jj = b->sstart[i]; jj < b->sstart[i + 1]; jj++) {
                size_t j = b->sorder[jj];
                double gsum = src[3 * j + 2];
                if (!(gsum > 0)) continue; /* no etendue around it: the node keeps its deposit */
                int q[4];
                rs_unindex(lf, b->node[j], q);
                double f = src[3 * j] / gsum, f2 = src[3 * j + 1] / (gsum * gsum);
                for (int m = b->start[b->reach[j]]; m < b->start[b->reach[j] + 1]; m++) {
                    long nb = offset_node(lf, q, &b->ball[m]);
                    if (nb < 0) continue;
                    double g = G[nb];
                    phi[nb] += f * g;
                    if (phi2) phi2[nb] += f2 * g * g;
                }
                spread++;
            }
    }
    *n_spread = spread;
    free(src);
    return CLS_OK;
}

/* ---------------------------------------------------------------- baseline: kNN per node */
typedef struct {
    cls_lightfield *lf;
    float *pts[CLS_SLABS];
    double *flux[CLS_SLABS];
    size_t n[CLS_SLABS], cap[CLS_SLABS];
    double inside, missed_window, missed_box;
    int oom;
} collect_state;

static cls_status collect_fn(void *user, const cls_ray *r, size_t n) {
    collect_state *c = user;
    cls_lightfield *lf = c->lf;
    for (size_t i = 0; i < n; i++) {
        double q[4];
        int inwin;
        int k = cls_lf_line_coords(lf, r[i].p, r[i].d, q, &inwin);
        if (k < 0) { c->missed_box += r[i].flux; continue; }
        if (!inwin) { c->missed_window += r[i].flux; continue; }
        c->inside += r[i].flux;
        const cls_slab *sl = &lf->slab[k];
        if (c->n[k] == c->cap[k]) {
            size_t cap = c->cap[k] ? c->cap[k] * 2 : 65536;
            float *p = realloc(c->pts[k], cap * 4 * sizeof(float));
            if (p) c->pts[k] = p;
            double *f = realloc(c->flux[k], cap * sizeof(double));
            if (f) c->flux[k] = f;
            if (!p || !f) { c->oom = 1; return CLS_ERR_NOMEM; }
            c->cap[k] = cap;
        }
        float *p = c->pts[k] + c->n[k] * 4;
        p[0] = (float)((q[0] - sl->u0) / (sl->u1 - sl->u0) * lf->nu - 0.5);
        p[1] = (float)((q[1] - sl->v0) / (sl->v1 - sl->v0) * lf->nv - 0.5);
        p[2] = (float)((q[2] - sl->s0) / (sl->s1 - sl->s0) * lf->ns - 0.5);
        p[3] = (float)((q[3] - sl->t0) / (sl->t1 - sl->t0) * lf->nt - 0.5);
        c->flux[k][c->n[k]] = r[i].flux;
        c->n[k]++;
    }
    return CLS_OK;
}

static cls_status node_knn(cls_ctx *ctx, cls_lightfield *lf, const cls_etendue *et, collect_state *c, int k,
                           cls_resample_report *rep) {
    size_t cells = cls_lf_slab_cells(lf);
    for (int s = 0; s < CLS_SLABS; s++) {
        if (c->n[s] < (size_t)k) continue;
        if (c->n[s] > (size_t)INT32_MAX) return cls_error(ctx, CLS_ERR_LIMIT, NULL, 0, "too many rays for the baseline index");
        const float *G = et->G[s];
        float *q = malloc(cells * 4 * sizeof(float));
        int *nn = malloc(cells * (size_t)k * sizeof(int));
        float *dist = malloc(cells * (size_t)k * sizeof(float));
        if (!G || !q || !nn || !dist) {
            free(q); free(nn); free(dist);
            return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the kNN baseline");
        }
        for (size_t i = 0; i < cells; i++) {
            int qq[4];
            rs_unindex(lf, i, qq);
            for (int j = 0; j < 4; j++) q[i * 4 + j] = (float)qq[j];
        }
        double t0 = omp_get_wtime();
        struct FLANNParameters fp = DEFAULT_FLANN_PARAMETERS;
        fp.algorithm = FLANN_INDEX_KDTREE_SINGLE;
        fp.checks = 128;
        fp.log_level = FLANN_LOG_NONE;
        fp.cores = 0;
        float speedup;
        flann_index_t index = flann_build_index_float(c->pts[s], (int)c->n[s], 4, &speedup, &fp);
        double t1 = omp_get_wtime();
        rep->seconds_index += t1 - t0;
        int rc = index ? flann_find_nearest_neighbors_index_float(index, q, (int)cells, nn, dist, k, &fp) : -1;
        rep->seconds_query += omp_get_wtime() - t1;
        if (index) flann_free_index(index, &fp);
        if (rc < 0) { free(q); free(nn); free(dist); return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "FLANN kNN search failed"); }
        /* L = flux of the k nearest rays / (etendue per unit grid volume * 4-ball volume) */
        for (size_t i = 0; i < cells; i++) {
            double r2 = dist[i * (size_t)k + k - 1], sum = 0, sum2 = 0;
            for (int m = 0; m < k; m++) {
                int o = nn[i * (size_t)k + m];
                if (o >= 0) { double f = c->flux[s][o]; sum += f; sum2 += f * f; }
            }
            double vol = 0.5 * CLS_PI * CLS_PI * r2 * r2;
            if (vol < 1e-12) vol = 1e-12;
            double g = G[i] * vol;
            lf->L[s][i] = (float)(sum / g);
            if (lf->weight[s]) lf->weight[s][i] = (float)k;
            if (lf->sigma[s]) lf->sigma[s][i] = (float)(sqrt(sum2) / g);
        }
        free(q); free(nn); free(dist);
    }
    return CLS_OK;
}

/* ---------------------------------------------------------------- driver */

/* The options in force: `in` as given (NULL: cls_resample_opts_default's), checked; a field
 * outside its range is the caller's error, never replaced by a default. The grid all 0
 * stands for the default grid (which the validation may refine: *auto_grid). */
static cls_status check_opts(cls_ctx *ctx, cls_resample_opts *o, const cls_resample_opts *in, int *auto_grid) {
    if (in) *o = *in;
    else cls_resample_opts_default(o);
    int g0 = o->nu == 0 && o->nv == 0 && o->ns == 0 && o->nt == 0;
    if (!g0 && !(o->nu >= 1 && o->nv >= 1 && o->ns >= 2 && o->nt >= 2))
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0,
                         "cls_resample_rays: grid %d,%d,%d,%d — give NU, NV >= 1 and NS, NT >= 2, or all four 0 for "
                         "the default", o->nu, o->nv, o->ns, o->nt);
    *auto_grid = g0 && o->method == CLS_RESAMPLE_BINNED;
    if (g0) {
        o->nu = o->nv = RS_DEF_NU;
        o->ns = o->nt = RS_DEF_NS;
    }
    const char *bad = NULL;
    if (o->method != CLS_RESAMPLE_BINNED && o->method != CLS_RESAMPLE_NODE_KNN && o->method != CLS_RESAMPLE_KDE)
        bad = "method is not one of binned, knn, kde";
    else if (!(o->k >= (o->method == CLS_RESAMPLE_NODE_KNN ? 2 : 1) && o->k <= 1024))
        bad = "k must be 1..1024 (2..1024 for knn)";
    else if (!(o->window_quantile > 0 && o->window_quantile < 0.5)) bad = "window_quantile must lie in (0, 0.5)";
    else if (!(o->max_tan > 0 && isfinite(o->max_tan))) bad = "max_tan must be positive";
    else if (!(o->smooth_uv > 0 && o->smooth_uv <= 16 && o->smooth_st > 0 && o->smooth_st <= 16))
        bad = "smooth_uv and smooth_st must lie in (0, 16] cells";
    else if (!(o->min_thickness <= 1)) bad = "min_thickness must be at most 1 (negative: chosen by validation)";
    else if (!(o->h <= 0 || isfinite(o->h))) bad = "h must be finite (<= 0: 4 box sizes)";
    else if (o->method == CLS_RESAMPLE_NODE_KNN && cls_reduce_spread(o->reduce))
        bad = "the knn method holds every ray in one process; it cannot be spread over several";
    if (bad)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0,
                         "cls_resample_rays: %s — start from cls_resample_opts_default and change what you need", bad);
    return CLS_OK;
}

/* Step 2: marks the nodes of every ball of slab k in need and lists them (the even stripes
 * side by side, each into its own list, then the odd ones; the lists appended in that
 * order); 0 when out of memory. */
static int balls_mark(const cls_lightfield *lf, rs_balls *b, rs_work *w, int k) {
    if (b->n == 0) return 1;
    if (!balls_stripes(lf, b)) return 0;
    typedef struct { size_t *v, n, cap; } list_t;
    list_t *lists = calloc((size_t)b->nstripe, sizeof *lists);
    if (!lists) return 0;
    unsigned char *need = w->need[k];
    int ok = 1;
    for (int parity = 0; parity < 2; parity++) {
#pragma omp parallel for schedule(dynamic, 1)
        for (int i = parity; i < b->nstripe; i += 2) {
            list_t *l = &lists[i];
            for (size_t jj = b->sstart[i]; jj < b->sstart[i + 1]; jj++) {
                size_t j = b->sorder[jj];
                int q[4];
                rs_unindex(lf, b->node[j], q);
                for (int m = b->start[b->reach[j]]; m < b->start[b->reach[j] + 1]; m++) {
                    long nb = offset_node(lf, q, &b->ball[m]);
                    if (nb < 0 || need[nb]) continue;
                    if (l->n == l->cap) {
                        size_t cap = l->cap ? 2 * l->cap : 4096;
                        size_t *v = realloc(l->v, cap * sizeof(size_t));
                        if (!v) {
#pragma omp atomic write
                            ok = 0;
                            break;
                        }
                        l->v = v;
                        l->cap = cap;
                    }
                    need[nb] = 1;
                    l->v[l->n++] = (size_t)nb;
                }
            }
        }
    }
    for (int parity = 0; parity < 2 && ok; parity++)
        for (int i = parity; i < b->nstripe && ok; i += 2)
            for (size_t j = 0; j < lists[i].n && ok; j++) ok = work_list(w, k, lists[i].v[j]);
    for (int i = 0; i < b->nstripe; i++) free(lists[i].v);
    free(lists);
    return ok;
}

/* What finishing a slab gave. */
typedef struct {
    cls_status st;
    double flux, t_index, t_query;
    size_t nonzero, spread;
} slab_done;

/* Slab k after its deposit: the nodes holding flux listed in node order, the sparse ones
 * spread over their balls (steps 1-3; not for the kernel estimate), the etendue of every
 * node that holds flux, and the light field's L (weight, sigma) there. Distinct slabs may be
 * finished by concurrent threads: nothing shared is written, and failures are returned, not
 * recorded. */
static cls_status finish_slab(cls_lightfield *lf, rs_work *w, const deposit_state *dep, int k, cls_resample_method method,
                              int kk, slab_done *r) {
    size_t cells = cls_lf_slab_cells(lf);
    rs_balls balls;
    memset(&balls, 0, sizeof balls);
    /* the nodes holding flux, listed by the deposit (the kernel estimate's: found here) */
    if (method == CLS_RESAMPLE_KDE)
        for (size_t i = 0; i < cells; i++)
            if ((dep->cnt[k][i] > 0 || dep->phi[k][i] != 0) && !work_need(w, k, i)) return CLS_ERR_NOMEM;
    work_sort(w, k, cells);
    cls_status st = CLS_OK;
    if (method != CLS_RESAMPLE_KDE) {
        st = balls_find(NULL, lf, kk, dep->cnt[k], w->touched[k], w->ntouched[k], &balls, &r->t_index, &r->t_query);
        if (st) return st;
    }
    /* the etendue where flux is or will be: the occupied nodes and the balls */
    float *G = w->G[k];
    if (!balls_mark(lf, &balls, w, k)) { balls_free(&balls); return CLS_ERR_NOMEM; }
    cls_lf_etendue_nodes(lf, k, w->need[k], G);
    st = balls_spread(NULL, lf, &balls, G, dep->phi[k], dep->phi2[k], &r->spread);
    balls_free(&balls);
    if (st) return st;
    /* the light field's arrays are zero (cls_lf_create): only the listed nodes can hold flux
     * or rays, and untouched pages stay unallocated. A scoring build's light field has no
     * arrays (its radiance is read as phi / G, rs_val_predict). */
    double sum = 0;
    size_t nonzero = 0;
    for (size_t j = 0; j < w->ntouched[k]; j++) {
        size_t i = w->touched[k][j];
        double g = G[i];
        float L = g > 0 ? (float)(dep->phi[k][i] / g) : 0.0f;
        if (lf->L[k]) lf->L[k][i] = L;
        if (lf->weight[k]) lf->weight[k][i] = dep->cnt[k][i];
        if (lf->sigma[k]) lf->sigma[k][i] = g > 0 ? (float)(sqrt(dep->phi2[k][i]) / g) : 0.0f;
        sum += (double)L * g;
        nonzero += L != 0;
    }
    r->flux = sum;
    r->nonzero = nonzero;
    return CLS_OK;
}

/* Pass A: the rays' extent and flux, and the box: o->box, or the extent grown to
 * o->min_thickness x its longest edge on every axis, plus 1 %. */
static cls_status pass_box(cls_ctx *ctx, cls_ray_source *src, cls_ray *buf, const cls_resample_opts *o, extent_state *ex,
                           cls_box *box) {
    *ex = (extent_state){{{INFINITY, INFINITY, INFINITY}, {-INFINITY, -INFINITY, -INFINITY}}, 0, 0, 0};
    cls_status st = stream_rays(ctx, src, buf, extent_fn, ex);
    ex->n_local = ex->n;
    st = red_box(o->reduce, ctx, st, &ex->b);
    if (!st) st = red_sum(o->reduce, ctx, st, &ex->flux, 1);
    if (!st) st = red_count(o->reduce, ctx, st, &ex->n);
    if (st) return st;
    if (ex->n == 0) return cls_error(ctx, CLS_ERR_INPUT, src->name, 0, "no rays to resample");
    if (!(ex->flux > 0)) return cls_error(ctx, CLS_ERR_INPUT, src->name, 0, "the rays carry no flux — nothing to resample");
    *box = o->box;
    if (o->have_box) return CLS_OK;
    *box = ex->b;
    double big = cls_box_size(*box);
    if (!(big > 0)) return cls_error(ctx, CLS_ERR_INPUT, src->name, 0, "all rays start at one point — give --box");
    for (int a = 0; a < 3; a++) {
        double mn = cls_v3_get(box->min, a), mx = cls_v3_get(box->max, a);
        double need = o->min_thickness * big, ext = mx - mn;
        if (ext < need) { mn -= 0.5 * (need - ext); mx += 0.5 * (need - ext); }
        double pad = 0.01 * big; /* keep start points strictly inside */
        cls_v3_set(&box->min, a, mn - pad);
        cls_v3_set(&box->max, a, mx + pad);
    }
    return CLS_OK;
}

/* Pass B: per slab, where the rays cross the st plane (ws, filled), and the light field's
 * parameters *p with st windows that hold all but o->window_quantile of the flux on each
 * side, widened by 2 % and never thinner than +-RS_MIN_TAN. */
static cls_status pass_windows(cls_ctx *ctx, cls_ray_source *src, cls_ray *buf, const cls_resample_opts *o, cls_box box,
                               double flux, window_state *ws, cls_lf_params *p) {
    cls_lf_params gp;
    memset(&gp, 0, sizeof gp);
    gp.nu = gp.nv = 1; gp.ns = gp.nt = 2;
    gp.box = box; gp.h = o->h; gp.quantity = src->quantity; gp.geometry_only = 1;
    cls_lightfield *geo = NULL;
    cls_status st = cls_lf_create(&geo, ctx, &gp);
    if (st) return st;
    ws->geo = geo;
    ws->max_tan = o->max_tan;
    st = stream_rays(ctx, src, buf, window_fn, ws);
    ws->geo = NULL;
    cls_lf_free(geo);
    st = red_sum(o->reduce, ctx, st, &ws->hist[0][0][0], sizeof ws->hist / sizeof(double));
    if (!st) st = red_sum(o->reduce, ctx, st, ws->face_flux, CLS_SLABS);
    if (!st) st = red_sum(o->reduce, ctx, st, &ws->missed_box, 1);
    if (!st) st = red_sum(o->reduce, ctx, st, &ws->focus[0].w, sizeof ws->focus / (sizeof(double)));
    if (st) return st;
    memset(p, 0, sizeof *p);
    p->nu = o->nu; p->nv = o->nv; p->ns = o->ns; p->nt = o->nt;
    p->box = box; p->h = o->h; p->quantity = src->quantity;
    double allow = o->window_quantile * flux;
    for (int k = 0; k < CLS_SLABS; k++) {
        double t[4];
        for (int side = 0; side < 4; side++) {
            int upper = side & 1;
            t[side] = ws->face_flux[k] > 0 ? rs_window_edge(ws->hist[k][side], upper, allow, o->max_tan) : (upper ? 1.0 : -1.0);
        }
        for (int ax = 0; ax < 2; ax++) {
            double lo = t[2 * ax], hi = t[2 * ax + 1];
            double m = 0.02 * (hi - lo);
            lo -= m; hi += m;
            if (lo > -RS_MIN_TAN) lo = -RS_MIN_TAN;
            if (hi < RS_MIN_TAN) hi = RS_MIN_TAN;
            if (lo < -o->max_tan) lo = -o->max_tan;
            if (hi > o->max_tan) hi = o->max_tan;
            p->st_tan[k][2 * ax] = lo;
            p->st_tan[k][2 * ax + 1] = hi;
        }
    }
    return CLS_OK;
}

/* The baseline build (CLS_RESAMPLE_NODE_KNN): every ray held, one FLANN query a node. */
static cls_status build_knn(cls_ctx *ctx, cls_ray_source *src, cls_ray *buf, cls_lightfield *lf, const cls_resample_opts *o,
                            double flux_in, cls_resample_report *rep) {
    collect_state col;
    memset(&col, 0, sizeof col);
    col.lf = lf;
    double t_bin0 = omp_get_wtime();
    cls_status st = stream_rays(ctx, src, buf, collect_fn, &col);
    if (st && col.oom) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory holding the rays");
    cls_etendue *et = NULL;
    if (!st) {
        rep->seconds_bin = omp_get_wtime() - t_bin0;
        st = cls_lf_etendue_table(&et, ctx, lf);
        if (!st) st = node_knn(ctx, lf, et, &col, o->k, rep);
    }
    if (!st) {
        size_t cells = cls_lf_slab_cells(lf);
        rep->flux_missed_box = col.missed_box;
        rep->flux_missed_window = col.missed_window;
        rep->coverage = col.inside / flux_in;
        lf->flux = cls_lf_flux(lf, et);
        for (int k = 0; k < CLS_SLABS; k++)
            for (size_t i = 0; i < cells; i++) rep->nodes_nonzero += lf->L[k][i] != 0;
    }
    cls_etendue_free(et);
    for (int k = 0; k < CLS_SLABS; k++) {
        free(col.pts[k]);
        free(col.flux[k]);
    }
    return st;
}

/* Steps 1-3 on every slab that holds flux, and the light field's total flux. Slabs are
 * finished one after another with all threads, or, when no slab holds half the listed
 * nodes, side by side with a thread each (the serial steps of one slab then overlap
 * another's): the same numbers either way. Largest first. */
static cls_status finish_slabs(cls_ctx *ctx, cls_lightfield *lf, rs_work *w, const deposit_state *dep,
                               const cls_resample_opts *o, cls_resample_report *rep) {
    slab_done sd[CLS_SLABS];
    memset(sd, 0, sizeof sd);
    int order[CLS_SLABS], nsl = 0;
    size_t listed = 0, most = 0;
    for (int k = 0; k < CLS_SLABS; k++)
        if (dep->phi[k]) {
            order[nsl++] = k;
            listed += w->ntouched[k];
            if (w->ntouched[k] > most) most = w->ntouched[k];
        }
    for (int i = 1; i < nsl; i++)
        for (int j = i; j > 0 && w->ntouched[order[j]] > w->ntouched[order[j - 1]]; j--) {
            int t = order[j]; order[j] = order[j - 1]; order[j - 1] = t;
        }
    int side_by_side = nsl > 1 && 2 * most <= listed && omp_get_max_threads() > 1;
#pragma omp parallel for schedule(dynamic, 1) if (side_by_side)
    for (int j = 0; j < nsl; j++)
        sd[order[j]].st = finish_slab(lf, w, dep, order[j], o->method, o->k, &sd[order[j]]);
    double slab_flux[CLS_SLABS] = {0};
    for (int j = 0; j < nsl; j++) {
        int k = order[j];
        if (sd[k].st)
            return cls_error(ctx, sd[k].st, NULL, 0, "out of memory for the adaptive smoothing of slab %s (%zu cells)",
                             cls_face_name(k), cls_lf_slab_cells(lf));
        slab_flux[k] = sd[k].flux;
        rep->nodes_nonzero += sd[k].nonzero;
        rep->nodes_smoothed += sd[k].spread;
        rep->seconds_index += sd[k].t_index;
        rep->seconds_query += sd[k].t_query;
    }
    double total = 0;
    for (int k = 0; k < CLS_SLABS; k++) total += slab_flux[k];
    lf->flux = total;
    return CLS_OK;
}

/* The processes' deposits summed on every process (phi, phi2, cnt; need as the union), the
 * touched lists made again from need (in node order, as finish_slab sorts them anyway), and
 * the flux booked inside and outside. */
static cls_status reduce_deposit(cls_ctx *ctx, const cls_reduce *R, cls_status st, const cls_lightfield *lf, rs_work *w,
                                 deposit_state *dep) {
    double booked[3] = {dep->inside, dep->missed_window, dep->missed_box};
    st = red_sum(R, ctx, st, booked, 3);
    if (st || !cls_reduce_spread(R)) return st;
    dep->inside = booked[0];
    dep->missed_window = booked[1];
    dep->missed_box = booked[2];
    size_t cells = cls_lf_slab_cells(lf);
    for (int k = 0; k < CLS_SLABS && !st; k++) {
        if (!dep->phi[k]) continue;
        st = red_sum(R, ctx, st, dep->phi[k], cells);
        if (!st && dep->phi2[k]) st = red_sum(R, ctx, st, dep->phi2[k], cells);
        if (!st) st = cls_reduce_all(R, ctx, st, dep->cnt[k], cells, CLS_REDUCE_F32, CLS_REDUCE_SUM);
        if (!st) st = cls_reduce_all(R, ctx, st, w->need[k], cells, CLS_REDUCE_U8, CLS_REDUCE_MAX);
        if (st) break;
        w->ntouched[k] = 0;
        int ok = 1;
        for (size_t i = 0; i < cells && ok; i++)
            if (w->need[k][i]) ok = work_list(w, k, i);
        if (!ok) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the list of nodes holding flux");
    }
    return st;
}

/* Pass C of the default and kernel estimates: each ray's flux deposited on the nodes (the hat,
 * the nearest node, or the focus-aware kernel), then the slabs finished. A scoring build
 * keeps no phi2 and its light field has no arrays: its radiance stays in w. */
static cls_status build_deposit(cls_ctx *ctx, cls_ray_source *src, cls_ray *buf, cls_lightfield *lf, rs_work *w,
                                const window_state *ws, const cls_resample_opts *o, double flux_in, int scoring,
                                cls_resample_report *rep) {
    size_t cells = cls_lf_slab_cells(lf);
    deposit_state dep;
    memset(&dep, 0, sizeof dep);
    dep.lf = lf;
    dep.w = w;
    cls_status st = CLS_OK;
    double t_bin0 = omp_get_wtime();
    rs_kde_params kp;
    if (o->method != CLS_RESAMPLE_KDE && o->deposit != CLS_DEPOSIT_NEAREST) {
        dep.nthreads = omp_get_max_threads();
        dep.fresh_cap = 16 * (size_t)RS_SUB;
        dep.rec = malloc(RS_BLOCK * sizeof(dep_rec));
        dep.fresh = malloc((size_t)dep.nthreads * dep.fresh_cap * sizeof(size_t));
        dep.nfresh = calloc((size_t)dep.nthreads, sizeof(size_t));
        if (!dep.rec || !dep.fresh || !dep.nfresh) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the deposit"); goto done; }
    }
    for (int k = 0; k < CLS_SLABS; k++) {
        if (ws->face_flux[k] <= 0) continue;
        if (!work_slab(w, k, cells, scoring)) {
            st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the deposit grid (%zu cells per slab)", cells);
            goto done;
        }
        w->used[k] = 1;
        dep.phi[k] = w->phi[k];
        dep.phi2[k] = scoring ? NULL : w->phi2[k];
        dep.cnt[k] = w->cnt[k];
    }
    if (o->method == CLS_RESAMPLE_KDE) {
        double big = cls_box_size(lf->box);
        for (int k = 0; k < CLS_SLABS; k++) {
            const cls_slab *sl = &lf->slab[k];
            kp.depth[k] = rs_focus_depth(&ws->focus[k], big);
            kp.sigma_x[k] = o->smooth_uv * 0.5 * ((sl->u1 - sl->u0) / lf->nu + (sl->v1 - sl->v0) / lf->nv);
            kp.sigma_tau[k] = o->smooth_st * 0.5 * ((sl->s1 - sl->s0) / lf->ns + (sl->t1 - sl->t0) / lf->nt) / sl->h;
            rep->focus_depth[k] = kp.depth[k];
        }
        rep->smooth_uv = o->smooth_uv;
        rep->smooth_st = o->smooth_st;
        dep.kde = &kp;
        dep.scratch = rs_kde_scratch_new();
        if (!dep.scratch) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    }
    /* rays of a face that saw no flux in pass B cannot appear in pass C */
    st = stream_rays(ctx, src, buf,
                     o->method == CLS_RESAMPLE_KDE ? deposit_kde_fn
                     : o->deposit == CLS_DEPOSIT_NEAREST ? deposit_nearest_fn : deposit_fn, &dep);
    if (dep.oom) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the list of nodes holding flux");
    st = reduce_deposit(ctx, o->reduce, st, lf, w, &dep);
    if (st) goto done;
    rep->seconds_bin = omp_get_wtime() - t_bin0;
    if (o->progress_fn) o->progress_fn(o->progress_user, 0.7);
    st = finish_slabs(ctx, lf, w, &dep, o, rep);
    if (st) goto done;
    rep->flux_missed_box = dep.missed_box;
    rep->flux_missed_window = dep.missed_window;
    rep->coverage = dep.inside / flux_in;
done:
    rs_kde_scratch_free(dep.scratch);
    free(dep.rec);
    free(dep.fresh);
    free(dep.nfresh);
    return st;
}

/* One build from the rays of src with resolved options (min_thickness >= 0). */
/* scoring: a validation candidate, only scored and freed (its etendue table may be coarse, it
 * has no weight and sigma). work: the deposit grids to use (NULL: the build's own); on
 * return its G and used say where the etendue is known (the nodes with L > 0). */
static cls_status resample_once(cls_lightfield **out, cls_ctx *ctx, cls_ray_source *src,
                                const cls_resample_opts *oo, cls_resample_report *rep_out, int scoring,
                                rs_work *work) {
    *out = NULL;
    cls_resample_opts o = *oo;
    cls_resample_report rep;
    memset(&rep, 0, sizeof rep);
    rep.nu = o.nu; rep.nv = o.nv; rep.ns = o.ns; rep.nt = o.nt; rep.k = o.k;
    rep.min_thickness = o.min_thickness;
    double t_start = omp_get_wtime();
    cls_ray *buf = malloc(RS_BLOCK * sizeof(cls_ray));
    if (!buf) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    cls_status st = CLS_OK;
    cls_lightfield *lf = NULL;
    window_state *ws = NULL;
    rs_work local;
    memset(&local, 0, sizeof local);
    rs_work *w = work ? work : &local;
    for (int k = 0; k < CLS_SLABS; k++) w->used[k] = 0;

    /* A: extent and flux */
    extent_state ex;
    cls_box box;
    st = pass_box(ctx, src, buf, &o, &ex, &box);
    if (st) goto done;
    rep.rays = ex.n;
    rep.read_local = ex.n_local;
    rep.flux_in = ex.flux;
    rep.seconds_pass1 = omp_get_wtime() - t_start;
    if (!work) local.small_pages = ex.n > RS_HUGE_MAX_RAYS; /* the validation sets its own */
    if (o.progress_fn) o.progress_fn(o.progress_user, 0.2);

    /* B: st windows */
    cls_lf_params p;
    ws = calloc(1, sizeof *ws);
    if (!ws) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    st = pass_windows(ctx, src, buf, &o, box, ex.flux, ws, &p);
    if (st) goto done;
    p.with_stats = !scoring;
    p.small_pages = w->small_pages;
    /* a scoring build's light field has no arrays: its radiance is phi / G in the work
     * (fresh arrays would be faulted in again by every build) */
    p.geometry_only = scoring && o.method != CLS_RESAMPLE_NODE_KNN;
    st = cls_lf_create(&lf, ctx, &p);
    if (st) goto done;
    if (o.progress_fn) o.progress_fn(o.progress_user, 0.4);

    size_t cells = cls_lf_slab_cells(lf);
    st = o.method == CLS_RESAMPLE_NODE_KNN ? build_knn(ctx, src, buf, lf, &o, ex.flux, &rep)
                                           : build_deposit(ctx, src, buf, lf, w, ws, &o, ex.flux, scoring, &rep);
    if (st) goto done;
    rep.nodes_total = cells * CLS_SLABS;
    lf->coverage = rep.coverage;
    rep.flux_out = lf->flux;
    rep.seconds_total = omp_get_wtime() - t_start;
    if (o.progress_fn) o.progress_fn(o.progress_user, 1.0);
    *out = lf;
    lf = NULL;
done:
    work_free(&local);
    free(ws);
    free(buf);
    cls_lf_free(lf);
    if (rep_out) *rep_out = rep;
    return st;
}

/* ---------------------------------------------------------------- validation driver */

/* Extent of the start points and flux per direction (largest component) of all rays. */
typedef struct { cls_box b; double dir[6]; uint64_t n; } dir_state;

static cls_status dir_fn(void *user, const cls_ray *r, size_t n) {
    dir_state *e = user;
    for (size_t i = 0; i < n; i++) {
        const cls_vec3 d = r[i].d;
        box_grow(&e->b, r[i].p);
        double ax = fabs(d.x), ay = fabs(d.y), az = fabs(d.z);
        int a = ax >= ay && ax >= az ? 0 : ay >= az ? 1 : 2;
        e->dir[2 * a + (cls_v3_get(d, a) < 0)] += r[i].flux;
    }
    e->n += n;
    return CLS_OK;
}

/* The rays the candidates are built from, held in memory when they fit: one pass over the
 * file collects them (beside the held-out binning), instead of two passes per candidate. */
typedef struct { cls_ray *r; size_t n, cap, next; } mem_rays;

static cls_status mem_read(void *user, cls_ray *buf, size_t max, size_t *n) {
    mem_rays *m = user;
    size_t k = m->n - m->next < max ? m->n - m->next : max;
    memcpy(buf, m->r + m->next, k * sizeof *buf);
    m->next += k;
    *n = k;
    return CLS_OK;
}

static cls_status mem_rewind(void *user) {
    ((mem_rays *)user)->next = 0;
    return CLS_OK;
}

/* The split's pass: index 1 modulo the period binned on the planes (n counts them), index 0
 * kept in mem (when it holds memory). */
typedef struct { rs_val *v; uint64_t index, period, n; mem_rays *mem; } held_state;

/* The final build's progress in the upper half of the caller's [0, 1]. */
typedef struct { void (*fn)(void *, double); void *user; } progress_half;
static void progress_upper(void *user, double f) {
    progress_half *p = user;
    p->fn(p->user, 0.5 + 0.5 * f);
}

static cls_status held_fn(void *user, const cls_ray *r, size_t n) {
    held_state *h = user;
    uint64_t k = h->index % h->period;
    mem_rays *m = h->mem;
    for (size_t i = 0; i < n; i++) {
        if (k == 1) { rs_val_add_ray(h->v, &r[i]); h->n++; }
        else if (k == 0 && m->r && m->n < m->cap) m->r[m->n++] = r[i];
        if (++k == h->period) k = 0;
    }
    h->index += n;
    return CLS_OK;
}

/* A validation candidate: a box shape and an st grid, built from the even rays. */
typedef struct {
    double thickness;
    int ns, nt;
    double score, coverage, gain, gain_sd; /* gain: over the default grid (fine grid only) */
    double err[RS_VAL_MAX], noise[RS_VAL_MAX];
    double *pred; /* 2 x planes x RS_VAL_CELLS: flux and line noise per cell */
} rs_cand;

/* Builds candidate c from the even rays, predicts the planes from it and scores it. */
static cls_status score_candidate(cls_ctx *ctx, cls_ray_source *half, rs_val *v, uint64_t held,
                                  const cls_resample_opts *o, rs_cand *c, rs_work *w) {
    size_t nv = (size_t)v->n * RS_VAL_CELLS;
    c->pred = malloc(2 * nv * sizeof(double));
    if (!c->pred) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the validation");
    cls_resample_opts oc = *o;
    oc.min_thickness = c->thickness;
    oc.ns = c->ns;
    oc.nt = c->nt;
    oc.progress_fn = NULL;
    cls_lightfield *lf = NULL;
    cls_resample_report rc;
    cls_status st = resample_once(&lf, ctx, half, &oc, &rc, 1, w); /* each pass rewinds the half */
    if (st) return st;
    const float *G[CLS_SLABS];
    const size_t *list[CLS_SLABS];
    size_t nlist[CLS_SLABS];
    for (int k = 0; k < CLS_SLABS; k++) {
        G[k] = w->used[k] ? w->G[k] : NULL;
        list[k] = w->touched[k];
        nlist[k] = w->used[k] ? w->ntouched[k] : 0;
    }
    /* 20 lines per held-out ray (held counts both halves), at least 10^6, at most 8 10^6:
     * their noise is subtracted */
    uint64_t lines = held * 10;
    if (lines < 1000000) lines = 1000000;
    if (lines > 8000000) lines = 8000000;
    st = rs_val_predict(ctx, o->reduce, v, lf, (const double *const *)w->phi, G, list, nlist, lines, c->pred, c->pred + nv);
    cls_lf_free(lf);
    if (st) return st;
    c->score = rs_val_score(v, c->pred, c->pred + nv, c->err, c->noise);
    c->coverage = rc.coverage;
    c->gain = c->gain_sd = NAN;
    return CLS_OK;
}

/* The validation's outcome into the report and the light field (its checks and the
 * "validation" text), with a warning when the near field is unknown or poor. */
static cls_status record_validation(cls_lightfield *lf, cls_ctx *ctx, const cls_ray_source *src, cls_resample_report *rep,
                                    const rs_cand *cand, int ncand, int best, const rs_val *v, uint64_t nrays, uint64_t period,
                                    int nu, int nv) {
    rep->n_candidates = ncand;
    for (int c = 0; c < ncand; c++) {
        rep->candidate_thickness[c] = cand[c].thickness;
        rep->candidate_res[c][0] = nu;
        rep->candidate_res[c][1] = nv;
        rep->candidate_res[c][2] = cand[c].ns;
        rep->candidate_res[c][3] = cand[c].nt;
        rep->candidate_score[c] = cand[c].score;
        rep->candidate_coverage[c] = cand[c].coverage;
        rep->candidate_gain[c] = cand[c].gain;
        rep->candidate_gain_sd[c] = cand[c].gain_sd;
    }
    rep->chosen = best;
    lf->n_checks = 0;
    for (int p = 0; p < v->n; p++) {
        if (!isfinite(cand[best].err[p])) continue;
        cls_lf_check *ck = &lf->checks[lf->n_checks++];
        ck->face = v->p[p].face;
        ck->distance_m = v->p[p].dist;
        ck->side_m = v->p[p].side;
        ck->error = cand[best].err[p];
        ck->noise = cand[best].noise[p];
    }
    rep->n_checks = lf->n_checks;
    if (!isfinite(cand[best].score))
        cls_warn(ctx, src->name, 0,
                 "too few rays to validate the near field (%llu rays; every receiver plane needs %d held-out rays): "
                 "its accuracy is unknown", (unsigned long long)nrays, RS_VAL_MIN_RAYS);
    else if (cand[best].score > RS_VAL_WARN)
        cls_warn(ctx, src->name, 0,
                 "the held-out near-field error is %.1f %% (RMS over %d planes at 1, 2 and 5 box sizes) with %llu rays: "
                 "too few rays for an accurate near field", 100 * cand[best].score, lf->n_checks, (unsigned long long)nrays);
    memcpy(rep->checks, lf->checks, sizeof rep->checks);
    char how[320];
    if (period == 2)
        snprintf(how, sizeof how,
                 "split-half: built from the even rays, odd rays binned on %dx%d cells; error = sqrt(rel_l2^2 - noise^2 - lines^2)",
                 RS_VAL_N, RS_VAL_N);
    else
        snprintf(how, sizeof how,
                 "split: built from the rays whose index is 0 modulo %llu, those that are 1 binned on %dx%d cells (at most "
                 "%d rays each); error = sqrt(rel_l2^2 - noise^2 - lines^2)",
                 (unsigned long long)period, RS_VAL_N, RS_VAL_N, RS_VAL_MAX_SHARE);
    return cls_lf_set_text(lf, ctx, "validation", how);
}

/* The validation's candidates, built from the build share and scored against the held-out
 * rays (nheld of them): the box shapes at the default grid, then (unless the grid was given)
 * the chosen shape with the st grid refined. *ncand, *best: how many were scored, the one
 * chosen. */
static cls_status choose_candidate(cls_ctx *ctx, cls_ray_source *build, rs_val *v, uint64_t nheld,
                                   const cls_resample_opts *o, int auto_box, int auto_grid, rs_cand *cand, rs_work *work,
                                   int *ncand_out, int *best_out) {
    int ncand = 0;
    cls_status st;
    for (int c = 0; c < (auto_box ? 2 : 1); c++) {
        cand[c].thickness = auto_box ? (c == 0 ? 0.0 : RS_DEF_THICK) : o->min_thickness;
        cand[c].ns = o->ns;
        cand[c].nt = o->nt;
        ncand++;
    }
    int nsteps = ncand + (auto_grid ? 1 : 0);
    for (int c = 0; c < ncand; c++) {
        if ((st = score_candidate(ctx, build, v, nheld, o, &cand[c], work))) return st;
        if (o->progress_fn) o->progress_fn(o->progress_user, 0.5 * (c + 1) / nsteps);
    }
    int best = 0;
    if (ncand == 2 && (!(cand[0].score <= cand[1].score)) && isfinite(cand[1].score)) best = 1;
    if (ncand == 2 && !isfinite(cand[0].score) && !isfinite(cand[1].score)) best = 1; /* nothing scored: the cube */
    /* The planes see the light within about 63 deg of their normals only; light beyond the
     * windows (a flat emitter's grazing flux in the extent box: 1.3 % of the disk's) is lost
     * flux no plane shows. A candidate that keeps RS_VAL_MAX_LOSS less of the flux is not
     * chosen. */
    if (ncand == 2 && cand[best].coverage < cand[1 - best].coverage - RS_VAL_MAX_LOSS) best = 1 - best;
    /* The finer st grid must beat the default by RS_VAL_SIGNIF standard deviations of the
     * difference: more nodes cost time and memory, and a file with few rays cannot tell. */
    if (auto_grid && isfinite(cand[best].score)) {
        rs_cand *f = &cand[ncand];
        f->thickness = cand[best].thickness;
        f->ns = RS_FINE_NS;
        f->nt = RS_FINE_NS;
        if ((st = score_candidate(ctx, build, v, nheld, o, f, work))) return st;
        double gain = 0, sd = 0;
        size_t nv = (size_t)v->n * RS_VAL_CELLS;
        if (isfinite(f->score) && rs_val_compare(v, cand[best].pred, cand[best].pred + nv, f->pred, f->pred + nv, &gain, &sd)) {
            f->gain = gain;
            f->gain_sd = sd;
            if (gain > RS_VAL_SIGNIF * sd && f->coverage >= cand[best].coverage - RS_VAL_MAX_LOSS) best = ncand;
        }
        ncand++;
        if (o->progress_fn) o->progress_fn(o->progress_user, 0.5);
    }
    *ncand_out = ncand;
    *best_out = best;
    return CLS_OK;
}

cls_status cls_resample_rays(cls_lightfield **out, cls_ctx *ctx, cls_ray_source *src,
                             const cls_resample_opts *opts_in, cls_resample_report *rep_out) {
    if (!out || !src || !src->read || !src->rewind)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_resample_rays: missing argument");
    *out = NULL;
    cls_resample_opts o;
    int auto_grid = 0;
    cls_status cst = check_opts(ctx, &o, opts_in, &auto_grid);
    if (cst) return cst;
    int auto_box = o.min_thickness < 0 && !o.have_box;
    if (o.min_thickness < 0) o.min_thickness = RS_DEF_THICK;
    if (o.validation == CLS_VALIDATE_OFF) return resample_once(out, ctx, src, &o, rep_out, 0, NULL);

    double t0 = omp_get_wtime();
    cls_status st = CLS_OK;
    rs_cand cand[RS_MAX_CAND];
    memset(cand, 0, sizeof cand);
    rs_work work; /* the deposit grids, shared by the candidates and the final build */
    memset(&work, 0, sizeof work);
    if (auto_grid) work.reserve = (size_t)o.nu * (size_t)o.nv * RS_FINE_NS * RS_FINE_NS;
    rs_val *v = calloc(1, sizeof *v);
    cls_ray *buf = malloc(RS_BLOCK * sizeof(cls_ray));
    cls_ray_source half = {0}; /* the rays the candidates are built from, streamed */
    mem_rays mem = {NULL, 0, 0, 0}; /* or held */
    if (!v || !buf) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the validation"); goto done; }

    /* the planes, then the held-out rays binned on them */
    dir_state ds = {{{INFINITY, INFINITY, INFINITY}, {-INFINITY, -INFINITY, -INFINITY}}, {0}, 0};
    st = stream_rays(ctx, src, buf, dir_fn, &ds);
    uint64_t n_local = ds.n; /* this process's share (all rays with one process) */
    st = red_box(o.reduce, ctx, st, &ds.b);
    if (!st) st = red_sum(o.reduce, ctx, st, ds.dir, 6);
    if (!st) st = red_count(o.reduce, ctx, st, &ds.n);
    if (st) goto done;
    if (ds.n < 2) { st = resample_once(out, ctx, src, &o, rep_out, 0, NULL); goto done; }
    cls_box ext = ds.b;
    if (o.have_box) ext = o.box;
    if (rs_val_planes(v, ext, ds.dir) == 0) { st = resample_once(out, ctx, src, &o, rep_out, 0, NULL); goto done; }
    /* The split: the rays whose index is 0 modulo the period build the candidates, those
     * that are 1 judge them. Period 2 (even and odd) up to 2 RS_VAL_MAX_SHARE rays; beyond, a
     * larger period keeps each share at most RS_VAL_MAX_SHARE rays ("Large files",
     * docs/RESAMPLING.md). */
    uint64_t period = 2;
    if (ds.n > 2 * (uint64_t)RS_VAL_MAX_SHARE) period = 2 * ((ds.n + 2 * (uint64_t)RS_VAL_MAX_SHARE - 1) / (2 * (uint64_t)RS_VAL_MAX_SHARE));
    if ((st = cls_ray_source_every(&half, ctx, src, period, 0)) != CLS_OK) goto done;
    work.small_pages = ds.n > RS_HUGE_MAX_RAYS;
    /* A large file (period > 2) that the page cache cannot keep (more than half the memory,
     * or of unknown size) is read from the disk on every pass, so its build share is held
     * (10^7 rays, 560 MB); otherwise the share is streamed: from the page cache a pass costs
     * little (10^8 rays without huge pages: 36.2 s streamed, 315 MiB, against 31.2 s held,
     * 805 MiB), and a file of up to 2 RS_VAL_MAX_SHARE rays gained nothing (10^7 rays:
     * 6.56-6.69 s against 6.58-6.65 s). Either way the same rays in the same order, so the
     * same numbers ("Large files", docs/RESAMPLING.md). */
    uint64_t phys = cls_mem_physical();
    int hold = period > 2 && (o.source_bytes == 0 || phys == 0 || o.source_bytes > phys / 2);
    /* this share's indices 0 modulo the period: first_index .. first_index + n_local - 1 */
    uint64_t i0 = src->first_index, i1 = src->first_index + n_local;
    mem.cap = (size_t)((i1 + period - 1) / period - (i0 + period - 1) / period);
    mem.r = hold && mem.cap > 0 ? malloc(mem.cap * sizeof(cls_ray)) : NULL; /* NULL: stream instead */
    held_state hs = {v, src->first_index, period, 0, &mem};
    st = stream_rays(ctx, src, buf, held_fn, &hs);
    for (int p = 0; p < v->n && !st; p++) {
        st = red_sum(o.reduce, ctx, st, v->p[p].held, RS_VAL_CELLS);
        if (!st) st = red_sum(o.reduce, ctx, st, v->p[p].held2, RS_VAL_CELLS);
        if (!st) st = red_count(o.reduce, ctx, st, &v->p[p].held_n);
    }
    if (!st) st = red_count(o.reduce, ctx, st, &hs.n);
    if (st) goto done;
    cls_ray_source mem_src = {mem_read, mem_rewind, &mem, src->quantity, src->name, 0};
    cls_ray_source *build = mem.r && mem.n == mem.cap ? &mem_src : &half;

    int ncand = 0, best = 0;
    st = choose_candidate(ctx, build, v, 2 * hs.n, &o, auto_box, auto_grid, cand, &work, &ncand, &best);
    /* Several processes: rank 0's choice for all. They scored the same grids, but the
     * predictions' sums follow each one's threads, so a tie could fall either way, and the
     * processes must go on with one build. */
    if (cls_reduce_spread(o.reduce)) {
        int pick = o.reduce->rank == 0 ? best : 0;
        st = cls_reduce_all(o.reduce, ctx, st, &pick, 1, CLS_REDUCE_I32, CLS_REDUCE_SUM);
        if (!st) best = pick;
    }
    if (st) goto done;
    double t_val = omp_get_wtime() - t0;

    /* the chosen one from all rays */
    o.min_thickness = cand[best].thickness;
    o.ns = cand[best].ns;
    o.nt = cand[best].nt;
    progress_half ph = {o.progress_fn, o.progress_user};
    if (o.progress_fn) {
        o.progress_fn = progress_upper;
        o.progress_user = &ph;
    }
    cls_resample_report rep;
    st = resample_once(out, ctx, src, &o, &rep, 0, &work);
    rep.read_local = n_local;
    if (st) { if (rep_out) *rep_out = rep; goto done; }
    st = record_validation(*out, ctx, src, &rep, cand, ncand, best, v, ds.n, period, o.nu, o.nv);
    if (st) { cls_lf_free(*out); *out = NULL; goto done; }
    rep.seconds_validation = t_val;
    rep.seconds_total = omp_get_wtime() - t0;
    if (rep_out) *rep_out = rep;
done:
    work_free(&work);
    for (int c = 0; c < RS_MAX_CAND; c++) free(cand[c].pred);
    free(v);
    free(buf);
    free(mem.r);
    cls_ray_source_half_free(&half);
    return st;
}
