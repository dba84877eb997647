/* cpu.c — ray tracing of a scene lit by canned light sources (docs/RENDER.md, "CPU ray
 * tracing"): per pixel the nearest surface point P, and its illuminance as the quadrature of
 * cls_lf_illuminance over the light's box faces with a shadow ray toward every quadrature
 * point. An exact lamp (lamp:NAME) is integrated the same way with its exact radiance on a
 * finer grid: it is the reference the canned sources are judged by. */
#include "internal_render.h"

#include <stdlib.h>
#include <string.h>
#ifdef _OPENMP
#include <omp.h>
#endif

/* Quadrature grid of an exact lamp's faces: CLS_REF_CELLS cells per face axis (the
 * resampler's default uv grid) times CLS_REF_SUB_FACTOR * sub points per cell and axis, i.e.
 * 128 x 128 points per face at the default sub = 2: an exact lamp's radiance is
 * discontinuous (emitter silhouettes, the mirror's beam edges), so the reference needs a
 * finer grid than the smooth quadrilinear field. docs/RENDER.md gives its measured error. */
#define CLS_REF_CELLS 16
#define CLS_REF_SUB_FACTOR 4
/* Shadow rays ignore hits this close (m) to either end: the receiving surface itself, and
 * geometry touching the light's box. */
#define CLS_SHADOW_EPS 1e-6
#define RENDER_BAND 8 /* rows a process renders at a time when spread (cls_render_opts.reduce) */

typedef struct face_grid {
    int k, axis, sign, a1, a2;
    double w, u0, v0, du, dv, h;
    int mu, mv;
} face_grid;

/* The faces of a light with their quadrature grids. */
static void light_faces(const cls_scene_light *l, int sub, face_grid f[CLS_SLABS]) {
    for (int k = 0; k < CLS_SLABS; k++) {
        face_grid *g = &f[k];
        g->k = k;
        if (l->lf) {
            const cls_slab *sl = &l->lf->slab[k];
            g->axis = sl->axis; g->sign = sl->sign; g->w = sl->w; g->h = sl->h;
            g->mu = l->lf->nu * sub; g->mv = l->lf->nv * sub;
            g->u0 = sl->u0; g->v0 = sl->v0;
            g->du = (sl->u1 - sl->u0) / g->mu; g->dv = (sl->v1 - sl->v0) / g->mv;
        } else {
            g->axis = k / 2; g->sign = k % 2 ? -1 : 1;
            g->w = cls_v3_get(g->sign > 0 ? l->box.max : l->box.min, g->axis);
            g->h = 0;
            g->mu = g->mv = CLS_REF_CELLS * CLS_REF_SUB_FACTOR * sub;
            int a1 = (g->axis + 1) % 3, a2 = (g->axis + 2) % 3;
            g->u0 = cls_v3_get(l->box.min, a1); g->v0 = cls_v3_get(l->box.min, a2);
            g->du = (cls_v3_get(l->box.max, a1) - g->u0) / g->mu;
            g->dv = (cls_v3_get(l->box.max, a2) - g->v0) / g->mv;
        }
        g->a1 = (g->axis + 1) % 3;
        g->a2 = (g->axis + 2) % 3;
    }
}

/* Is the segment P -> X (world) blocked by a quad? `last` remembers the last blocker, which
 * usually blocks the next point too. */
static int blocked(const cls_scene *s, cls_vec3 P, cls_vec3 X, int *last) {
    cls_vec3 d = cls_v3_sub(X, P);
    double len = cls_v3_len(d);
    if (!(len > 2 * CLS_SHADOW_EPS)) return 0;
    double tmin = CLS_SHADOW_EPS / len, tmax = 1.0 - CLS_SHADOW_EPS / len;
    if (*last >= 0) {
        cls_scene tmp = *s;
        tmp.quads = s->quads + *last;
        tmp.nquads = 1;
        double t;
        if (cls_scene_hit(&tmp, P, d, tmin, tmax, &t) >= 0) return 1;
    }
    double t;
    int q = cls_scene_hit(s, P, d, tmin, tmax, &t);
    if (q >= 0) { *last = q; return 1; }
    return 0;
}

double cls_render_light_illuminance(const cls_scene *s, const cls_scene_light *l, cls_vec3 P, cls_vec3 n, int sub,
                                    int shadows) {
    if (sub < 1) sub = 2;
    face_grid F[CLS_SLABS];
    light_faces(l, sub, F);
    cls_vec3 p = cls_world_to_light_point(l, P), nl = cls_world_to_light_dir(l, n);
    int last = -1;
    double E = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        const face_grid *g = &F[k];
        double pa = cls_v3_get(p, g->axis);
        double dn = g->sign * (pa - g->w);
        if (!(dn > 0)) continue;
        double p1 = cls_v3_get(p, g->a1), p2 = cls_v3_get(p, g->a2);
        double n0 = cls_v3_get(nl, g->axis), n1 = cls_v3_get(nl, g->a1), n2 = cls_v3_get(nl, g->a2);
        double sum = 0;
        for (int j = 0; j < g->mv; j++) {
            double v = g->v0 + (j + 0.5) * g->dv;
            double r2c = p2 - v;
            for (int i = 0; i < g->mu; i++) {
                double u = g->u0 + (i + 0.5) * g->du;
                double r1c = p1 - u;
                double d2 = dn * dn + r1c * r1c + r2c * r2c;
                double dist = sqrt(d2);
                double cos_recv = -(n0 * g->sign * dn + n1 * r1c + n2 * r2c) / dist;
                if (cos_recv <= 0) continue;
                cls_vec3 x;
                cls_v3_set(&x, g->axis, g->w);
                cls_v3_set(&x, g->a1, u);
                cls_v3_set(&x, g->a2, v);
                double L;
                if (l->lf) {
                    double ss = u + g->h * r1c / dn, tt = v + g->h * r2c / dn;
                    L = cls_lf_slab_lookup(l->lf, k, u, v, ss, tt);
                } else {
                    cls_vec3 w = cls_v3_scale(cls_v3_sub(p, x), 1.0 / dist);
                    L = l->em.radiance(l->em.self, x, w);
                }
                if (L == 0) continue;
                if (shadows && blocked(s, P, cls_light_to_world_point(l, x), &last)) continue;
                sum += L * (dn / dist) * cos_recv / d2;
            }
        }
        E += sum * g->du * g->dv;
    }
    return E * l->scale;
}

cls_status cls_render_cpu(float **out, int *w, int *h, unsigned char *mask, cls_ctx *ctx, const cls_scene *s,
                          const cls_render_opts *o) {
    if (!out || !s) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_render_cpu: NULL argument");
    *out = NULL;
    int W = s->cam.width, H = s->cam.height, sub = 2, threads = 0;
    if (o) {
        if (o->width > 0 && o->height > 0) { W = o->width; H = o->height; }
        if (o->sub > 0) sub = o->sub;
        if (o->threads > 0) threads = o->threads;
    }
    if (sub > 64) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "render: sub %d is more than 64", sub);
    size_t npx;
    if (W < 1 || H < 1 || !cls_size_mul(&npx, (size_t)W, (size_t)H) || npx > cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, s->path, 0, "image %d x %d exceeds the limit of %zu pixels", W, H,
                         cls_ctx_limits(ctx)->max_image_pixels);
    float *img = malloc(npx * sizeof *img);
    if (!img) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for a %d x %d image", W, H);
    void (*progress)(void *, double) = o ? o->progress_fn : NULL;
    void *puser = o ? o->progress_user : NULL;
    int rows_done = 0;
    if (progress) progress(puser, 0.0);
    /* several processes: bands of RENDER_BAND rows dealt out in turn (the light is rarely even
     * over the image); the others' rows stay 0 here and the sum puts every row together */
    const cls_reduce *R = o ? o->reduce : NULL;
    int spread = cls_reduce_spread(R), nranks = spread ? R->size : 1, rank = spread ? R->rank : 0;
    int my_rows = 0;
    for (int y = 0; y < H; y++) my_rows += (y / RENDER_BAND) % nranks == rank;
#ifdef _OPENMP
    int nth = threads > 0 ? threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(nth)
#endif
    for (int y = 0; y < H; y++) {
        if ((y / RENDER_BAND) % nranks != rank) {
            for (int x = 0; x < W; x++) {
                img[(size_t)y * W + x] = 0;
                if (mask) mask[(size_t)y * W + x] = 0;
            }
            continue;
        }
        for (int x = 0; x < W; x++) {
            size_t idx = (size_t)y * W + x;
            cls_vec3 org, dir;
            cls_scene_camera_ray(s, W, H, x, y, &org, &dir);
            double t;
            int q = cls_scene_hit(s, org, dir, 0.0, INFINITY, &t);
            if (mask) mask[idx] = q >= 0;
            if (q < 0) { img[idx] = 0; continue; }
            const cls_quad *Q = &s->quads[q];
            cls_vec3 P = cls_v3_add(org, cls_v3_scale(dir, t));
            cls_vec3 n = Q->normal;
            if (cls_v3_dot(n, dir) > 0) n = cls_v3_scale(n, -1);
            double E = 0;
            for (int li = 0; li < s->nlights; li++) E += cls_render_light_illuminance(s, &s->lights[li], P, n, sub, 1);
            img[idx] = (float)(Q->reflectance / CLS_PI * E);
        }
        if (progress) {
            int done;
#ifdef _OPENMP
#pragma omp atomic capture
#endif
            done = ++rows_done;
            /* the calling thread reports (the callback need not be thread-safe) */
#ifdef _OPENMP
            if (omp_get_thread_num() == 0)
#endif
                if (done < my_rows) progress(puser, (double)done / my_rows);
        }
    }
    /* x + 0 + ... + 0 is x: the image is the one process's, bit for bit */
    cls_status st = cls_reduce_all(R, ctx, CLS_OK, img, npx, CLS_REDUCE_F32, CLS_REDUCE_SUM);
    if (!st && mask) st = cls_reduce_all(R, ctx, st, mask, npx, CLS_REDUCE_U8, CLS_REDUCE_MAX);
    if (st) { free(img); return st; }
    if (progress) progress(puser, 1.0);
    (void)threads;
    *out = img;
    if (w) *w = W;
    if (h) *h = H;
    return CLS_OK;
}
