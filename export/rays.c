/* Rays drawn from a canned light source by importance sampling of its reconstruction. */
#include "cls_export.h"

#include <stdlib.h>
#include <string.h>

struct cls_lf_sampler {
    const cls_lightfield *lf;
    double *cdf;   /* cumulative L*G over all nodes of all slabs */
    size_t n;      /* nodes in total */
    double flux;
};

cls_status cls_lf_sampler_create(cls_lf_sampler **out, cls_ctx *ctx, const cls_lightfield *lf) {
    *out = NULL;
    cls_etendue *et;
    cls_status st = cls_lf_etendue_table(&et, ctx, lf);
    if (st) return st;
    size_t cells = cls_lf_slab_cells(lf), n;
    if (!cls_size_mul(&n, cells, CLS_SLABS)) {
        cls_etendue_free(et);
        return cls_error(ctx, CLS_ERR_LIMIT, NULL, 0, "light field too large to sample");
    }
    cls_lf_sampler *s = calloc(1, sizeof *s);
    double *cdf = malloc(n * sizeof(double));
    if (!s || !cdf) {
        free(s); free(cdf); cls_etendue_free(et);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the ray sampler");
    }
    double acc = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        const float *G = et->G[k];
        const float *L = lf->L[k];
        for (size_t i = 0; i < cells; i++) {
            double f = (double)L[i] * G[i];
            acc += f > 0 ? f : 0;
            cdf[(size_t)k * cells + i] = acc;
        }
    }
    cls_etendue_free(et);
    if (!(acc > 0)) { free(s); free(cdf); return cls_error(ctx, CLS_ERR_INPUT, NULL, 0, "the light field carries no flux — nothing to sample"); }
    s->lf = lf;
    s->cdf = cdf;
    s->n = n;
    s->flux = acc;
    *out = s;
    return CLS_OK;
}

void cls_lf_sampler_free(cls_lf_sampler *s) {
    if (!s) return;
    free(s->cdf);
    free(s);
}

double cls_lf_sampler_flux(const cls_lf_sampler *s) { return s->flux; }

/* A coordinate from node i's hat on an n-cell window [x0, x0 + n d]: triangular inside,
 * flat to the edge for the outermost nodes. */
static double hat_sample(int i, int n, double x0, double d, cls_rng *r) {
    double c = x0 + (i + 0.5) * d;
    if (n == 1) return x0 + cls_rng_uniform(r) * d;
    double a = cls_rng_uniform(r), b = cls_rng_uniform(r);
    if (i == 0 || i == n - 1) {
        int flat_left = i == 0;
        if (a < 0.5) return flat_left ? x0 + b * 0.5 * d : c + b * 0.5 * d;
        double off = d * (1 - sqrt(1 - b)); /* density falling linearly to 0 over d */
        return flat_left ? c + off : c - off;
    }
    return c + d * (a + b - 1);
}

static uint64_t gcd_u64(uint64_t a, uint64_t b) {
    while (b) { uint64_t t = a % b; a = b; b = t; }
    return a;
}

/* The lattice's generator: the integer nearest n (sqrt 5 - 1) / 2 that is coprime with n, so
 * that g -> g P mod n is a permutation of 0 .. n-1 whose prefixes are a golden-ratio (Weyl)
 * sequence (by the three-gap theorem, evenly spread at every length). */
static uint64_t lattice_generator(uint64_t n) {
    if (n <= 2) return 1;
    uint64_t p = (uint64_t)llround(0.6180339887498949 * (double)n);
    for (uint64_t d = 0; d < n; d++) {
        uint64_t c = d % 2 ? p - (d + 1) / 2 : p + d / 2; /* outward: p, p - 1, p + 1, ... */
        if (c >= 1 && c < n && gcd_u64(c, n) == 1) return c;
    }
    return 1;
}

void cls_lf_sampler_draw(const cls_lf_sampler *s, uint64_t seed, uint64_t first, size_t n, uint64_t n_total,
                         cls_ray *out) {
    const cls_lightfield *lf = s->lf;
    size_t cells = cls_lf_slab_cells(lf);
    if (n_total == 0) return;
    double flux = s->flux / (double)n_total;
    uint64_t P = lattice_generator(n_total);
    cls_rng r;
    cls_rng_stream(&r, seed, UINT64_MAX); /* one offset for the whole set */
    double offset = cls_rng_uniform(&r);
    double total = s->cdf[s->n - 1];
    for (size_t m = 0; m < n; m++) {
        uint64_t g = first + m;
        cls_rng_stream(&r, seed, g); /* within the node: this ray's own stream */
        uint64_t slot = (uint64_t)(((unsigned __int128)g * P) % n_total);
        double x = ((double)slot + offset) / (double)n_total * total;
        size_t lo = 0, hi = s->n - 1;
        while (lo < hi) {
            size_t mid = lo + (hi - lo) / 2;
            if (s->cdf[mid] > x) hi = mid; else lo = mid + 1;
        }
        int k = (int)(lo / cells);
        size_t idx = lo % cells;
        int is = (int)(idx % (size_t)lf->ns), it = (int)(idx / lf->ns % (size_t)lf->nt);
        int iu = (int)(idx / ((size_t)lf->ns * lf->nt) % (size_t)lf->nu), iv = (int)(idx / ((size_t)lf->ns * lf->nt * lf->nu));
        const cls_slab *sl = &lf->slab[k];
        double du = (sl->u1 - sl->u0) / lf->nu, dv = (sl->v1 - sl->v0) / lf->nv;
        double ds = (sl->s1 - sl->s0) / lf->ns, dt = (sl->t1 - sl->t0) / lf->nt;
        double u = 0, v = 0, ss = 0, t = 0;
        for (int tries = 0; tries < 10000; tries++) {
            u = hat_sample(iu, lf->nu, sl->u0, du, &r);
            v = hat_sample(iv, lf->nv, sl->v0, dv, &r);
            ss = hat_sample(is, lf->ns, sl->s0, ds, &r);
            t = hat_sample(it, lf->nt, sl->t0, dt, &r);
            double a = ss - u, b = t - v, q = sl->h * sl->h / (sl->h * sl->h + a * a + b * b);
            if (cls_rng_uniform(&r) < q * q) break; /* accept with cos^4 = g / g_max */
        }
        cls_vec3 p, d;
        cls_slab_line(sl, u, v, ss, t, &p, &d);
        out[m].p = p;
        out[m].d = cls_v3_norm(d);
        out[m].flux = flux;
    }
}
