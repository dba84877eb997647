/* validate.c — held-out validation of a ray-built light field (docs/RESAMPLING.md,
 * "Held-out validation").
 *
 * The receiver planes: for every axis direction that at least 15 % of the flux travels along
 * (the direction's largest component), planes perpendicular to it at 1, 2 and 5 box sizes in
 * front of the rays' start-point extent (B = its longest edge), squares of side 4 D + 1.2 B
 * about the extent's centre, 32 x 32 cells. The same planes serve every candidate, since they
 * come from the rays, not from a candidate's box.
 *
 * The held-out rays are binned on them (flux and flux squared per cell). A light field's
 * cell fluxes come from its own reconstruction: lines of equal flux are drawn from the nodes,
 * as many from a node as its share of the flux L G (rounded at random), each from the node's
 * quadrilinear hat (a triangular distribution per axis about the node, folded into the
 * window). The comparison is the one of the split-half test of issue 10:
 * rel = |P - O| / |O| over the cells, noise = sqrt(sum O2) / |O| (compound Poisson), and the
 * lines' own sampling noise likewise; error = sqrt(max(rel^2 - noise^2 - lines^2, 0)). */
#include "internal_resample.h"

#include <omp.h>
#include <stdlib.h>
#include <string.h>

#define RS_VAL_MIN_FRAC 0.15
static const double RS_VAL_DIST[3] = {1.0, 2.0, 5.0};

int rs_val_planes(rs_val *v, cls_box extent, const double dir_flux[6]) {
    memset(v, 0, sizeof *v);
    double tot = 0;
    for (int e = 0; e < 6; e++) tot += dir_flux[e];
    if (!(tot > 0)) return 0;
    double big = cls_box_size(extent);
    if (!(big > 0)) return 0;
    cls_vec3 c = cls_v3(0.5 * (extent.min.x + extent.max.x), 0.5 * (extent.min.y + extent.max.y),
                        0.5 * (extent.min.z + extent.max.z));
    for (int e = 0; e < 6; e++) {
        if (dir_flux[e] < RS_VAL_MIN_FRAC * tot) continue;
        int axis = e / 2, sign = (e % 2) ? -1 : 1;
        double face = sign > 0 ? cls_v3_get(extent.max, axis) : cls_v3_get(extent.min, axis);
        for (int m = 0; m < 3 && v->n < RS_VAL_MAX; m++) {
            rs_val_plane *p = &v->p[v->n++];
            p->face = e;
            p->axis = axis;
            p->sign = sign;
            p->dist = RS_VAL_DIST[m] * big;
            p->coord = face + sign * p->dist;
            p->side = 4 * p->dist + 1.2 * big;
            p->c1 = cls_v3_get(c, (axis + 1) % 3);
            p->c2 = cls_v3_get(c, (axis + 2) % 3);
        }
    }
    return v->n;
}

/* The cell of plane p that the line x + t d (t > 0) crosses, or -1. */
static inline int plane_cell(const rs_val_plane *p, cls_vec3 x, cls_vec3 d) {
    double da = cls_v3_get(d, p->axis);
    if (!(p->sign * da > 0)) return -1;
    double t = (p->coord - cls_v3_get(x, p->axis)) / da;
    if (!(t > 0)) return -1;
    int a1 = (p->axis + 1) % 3, a2 = (p->axis + 2) % 3;
    double y1 = cls_v3_get(x, a1) + t * cls_v3_get(d, a1) - p->c1, y2 = cls_v3_get(x, a2) + t * cls_v3_get(d, a2) - p->c2;
    double h = 0.5 * p->side;
    if (!(y1 >= -h && y1 < h && y2 >= -h && y2 < h)) return -1;
    int i = (int)((y1 + h) / p->side * RS_VAL_N), j = (int)((y2 + h) / p->side * RS_VAL_N);
    if (i >= RS_VAL_N) i = RS_VAL_N - 1;
    if (j >= RS_VAL_N) j = RS_VAL_N - 1;
    return j * RS_VAL_N + i;
}

void rs_val_add_ray(rs_val *v, const cls_ray *r) {
    for (int q = 0; q < v->n; q++) {
        int c = plane_cell(&v->p[q], r->p, r->d);
        if (c < 0) continue;
        v->p[q].held[c] += r->flux;
        v->p[q].held2[c] += r->flux * r->flux;
        v->p[q].held_n++;
    }
}

/* Symmetric triangular on [-1, 1]. */
static inline double tri(cls_rng *g) { return cls_rng_uniform(g) + cls_rng_uniform(g) - 1.0; }

/* x + dx folded back into [lo, hi]. */
static inline double fold(double x, double lo, double hi) {
    if (x < lo) x = 2 * lo - x;
    if (x > hi) x = 2 * hi - x;
    return x < lo ? lo : x > hi ? hi : x;
}

/* The node's radiance as the build stores it (resample.c, finish_slab). */
static inline float node_L(const double *phi, const float *G, size_t i) {
    return G[i] > 0 ? (float)(phi[i] / G[i]) : 0.0f;
}

cls_status rs_val_predict(cls_ctx *ctx, const cls_reduce *R, rs_val *v, const cls_lightfield *lf,
                          const double *const phi[CLS_SLABS], const float *const Gk[CLS_SLABS],
                          const size_t *const list[CLS_SLABS], const size_t nlist[CLS_SLABS], uint64_t lines,
                          double *pred, double *pred2) {
    memset(pred, 0, (size_t)v->n * RS_VAL_CELLS * sizeof(double));
    memset(pred2, 0, (size_t)v->n * RS_VAL_CELLS * sizeof(double));
    if (v->n == 0) return CLS_OK;
    double total = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        if (!Gk[k]) continue;
        const float *G = Gk[k];
        for (size_t j = 0; j < nlist[k]; j++) {
            size_t i = list[k][j];
            float L = node_L(phi[k], G, i);
            if (L > 0) total += (double)L * G[i];
        }
    }
    if (!(total > 0) || lines == 0) return CLS_OK;
    /* several processes: each draws the lines of its blocks of 256 listed nodes (every node's
     * lines come from its own random stream), and the counts, whole numbers, add up exactly */
    int spread = cls_reduce_spread(R), part = spread ? R->rank : 0, nparts = spread ? R->size : 1;
    /* lines of equal flux, as many per node as its flux share (rounded at random, so the
     * expected flux of every node is kept) */
    double per_line = total / (double)lines;
    int nthreads = omp_get_max_threads();
    size_t nv = (size_t)v->n * RS_VAL_CELLS;
    double *acc = calloc((size_t)nthreads * nv, sizeof(double));
    if (!acc) {
        cls_status st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the validation");
        return cls_reduce_all(R, ctx, st, NULL, 0, CLS_REDUCE_F64, CLS_REDUCE_SUM);
    }
#pragma omp parallel
    {
        double *mine = acc + (size_t)omp_get_thread_num() * nv;
        for (int k = 0; k < CLS_SLABS; k++) {
            if (!Gk[k]) continue;
            const cls_slab *sl = &lf->slab[k];
            const float *G = Gk[k];
            const double *ph = phi[k];
            double du = (sl->u1 - sl->u0) / lf->nu, dv = (sl->v1 - sl->v0) / lf->nv;
            double ds = (sl->s1 - sl->s0) / lf->ns, dt = (sl->t1 - sl->t0) / lf->nt;
            const size_t *lk = list[k];
#pragma omp for schedule(dynamic, 256)
            for (size_t j = 0; j < nlist[k]; j++) {
                if ((int)((j / 256) % (size_t)nparts) != part) continue;
                size_t idx = lk[j];
                float L = node_L(ph, G, idx);
                if (!(L > 0)) continue;
                cls_rng g;
                cls_rng_stream(&g, 0x5EEDull + (uint64_t)k, idx);
                double e = (double)L * G[idx] / per_line;
                uint64_t m = (uint64_t)e;
                if (cls_rng_uniform(&g) < e - (double)m) m++;
                if (m == 0) continue;
                int q[4];
                rs_unindex(lf, idx, q);
                for (uint64_t l = 0; l < m; l++) {
                    double u = fold(sl->u0 + (q[0] + 0.5 + tri(&g)) * du, sl->u0, sl->u1);
                    double vv = fold(sl->v0 + (q[1] + 0.5 + tri(&g)) * dv, sl->v0, sl->v1);
                    double s = fold(sl->s0 + (q[2] + 0.5 + tri(&g)) * ds, sl->s0, sl->s1);
                    double t = fold(sl->t0 + (q[3] + 0.5 + tri(&g)) * dt, sl->t0, sl->t1);
                    cls_vec3 x, d;
                    cls_slab_line(sl, u, vv, s, t, &x, &d);
                    for (int p = 0; p < v->n; p++) {
                        int c = plane_cell(&v->p[p], x, d);
                        if (c >= 0) mine[(size_t)p * RS_VAL_CELLS + c] += 1.0;
                    }
                }
            }
        }
    }
    for (int t = 0; t < nthreads; t++)
        for (size_t i = 0; i < nv; i++) pred[i] += acc[(size_t)t * nv + i];
    free(acc);
    cls_status st = cls_reduce_all(R, ctx, CLS_OK, pred, nv, CLS_REDUCE_F64, CLS_REDUCE_SUM);
    if (st) return st;
    for (size_t i = 0; i < nv; i++) {
        pred2[i] = pred[i] * per_line * per_line; /* equal weights: sum of squares */
        pred[i] *= per_line;
    }
    return CLS_OK;
}

double rs_val_score(rs_val *v, const double *pred, const double *pred2, double *err, double *noise) {
    double sum = 0;
    int used = 0;
    for (int p = 0; p < v->n; p++) {
        const rs_val_plane *pl = &v->p[p];
        const double *P = pred + (size_t)p * RS_VAL_CELLS, *P2 = pred2 + (size_t)p * RS_VAL_CELLS;
        double d2 = 0, o2 = 0, n2 = 0, m2 = 0;
        for (int c = 0; c < RS_VAL_CELLS; c++) {
            d2 += (P[c] - pl->held[c]) * (P[c] - pl->held[c]);
            o2 += pl->held[c] * pl->held[c];
            n2 += pl->held2[c];
            m2 += P2[c];
        }
        if (!(o2 > 0) || pl->held_n < RS_VAL_MIN_RAYS) { err[p] = noise[p] = NAN; continue; }
        /* both noises are independent of the light field's error: the held-out rays' and the
         * sampled lines' */
        double rel2 = d2 / o2, nz2 = n2 / o2, mc2 = m2 / o2;
        err[p] = sqrt(rel2 > nz2 + mc2 ? rel2 - nz2 - mc2 : 0.0);
        noise[p] = sqrt(nz2);
        sum += err[p] * err[p];
        used++;
    }
    return used ? sqrt(sum / used) : NAN;
}

int rs_val_compare(rs_val *v, const double *pa, const double *pa2, const double *pb, const double *pb2, double *gain, double *sd) {
    /* Per plane, D = sum (P - O)^2 - sum P2 estimates sum (P - T)^2 (T the held-out rays'
     * noise-free mean; the held-out noise is the same for both and cancels in the
     * difference). Linearised in the three independent noises (held-out O, lines of A, lines
     * of B): var(D_A - D_B) = 4 sum [(A - B)^2 var O + (A - O)^2 var A + (B - O)^2 var B]. */
    double g = 0, var = 0;
    int used = 0;
    for (int p = 0; p < v->n; p++) {
        const rs_val_plane *pl = &v->p[p];
        const double *A = pa + (size_t)p * RS_VAL_CELLS, *A2 = pa2 + (size_t)p * RS_VAL_CELLS;
        const double *B = pb + (size_t)p * RS_VAL_CELLS, *B2 = pb2 + (size_t)p * RS_VAL_CELLS;
        double o2 = 0, dd = 0, vv = 0;
        for (int c = 0; c < RS_VAL_CELLS; c++) {
            double O = pl->held[c], ea = A[c] - O, eb = B[c] - O, ab = A[c] - B[c];
            o2 += O * O;
            dd += ea * ea - A2[c] - (eb * eb - B2[c]);
            vv += 4 * (ab * ab * pl->held2[c] + ea * ea * A2[c] + eb * eb * B2[c]);
        }
        if (!(o2 > 0) || pl->held_n < RS_VAL_MIN_RAYS) continue;
        g += dd / o2;
        var += vv / (o2 * o2);
        used++;
    }
    if (!used) return 0;
    *gain = g / used;
    *sd = sqrt(var) / used;
    return 1;
}
