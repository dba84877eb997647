/* test_lf_sampler.c — rays drawn from a canned light source (export/rays.c): the stratified
 * node choice (every slab, a contiguous stretch of the flux CDF, receives its share of the
 * rays rounded up or down, which independent draws miss by about the square root of the
 * share), prefixes spread the same way, rays independent of the blocking, the flux carried,
 * and every ray leaving its slab's face inside the st window. */
#include "testutil.h"
#include "cls_export.h"

#include <stdint.h>

/* The slab a ray starts on: on the face plane, heading outward. */
static int slab_of(const cls_lightfield *lf, const cls_ray *r) {
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &lf->slab[k];
        double p = cls_v3_get(r->p, sl->axis), d = cls_v3_get(r->d, sl->axis);
        if (fabs(p - sl->w) <= 1e-12 && d * sl->sign > 0) return k;
    }
    return -1;
}

/* Counts per slab of rays [0, n) against floor/ceil of n * share; returns the largest
 * deviation |count - n * share|. */
static double slab_deviation(const cls_lightfield *lf, const cls_ray *r, size_t n, const double *share, int *bad) {
    size_t cnt[CLS_SLABS] = {0};
    for (size_t i = 0; i < n; i++) {
        int k = slab_of(lf, &r[i]);
        if (k < 0) { (*bad)++; continue; }
        cnt[k]++;
    }
    double worst = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        double dev = fabs((double)cnt[k] - (double)n * share[k]);
        if (dev > worst) worst = dev;
    }
    return worst;
}

int main(void) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_lf_params p;
    memset(&p, 0, sizeof p);
    p.nu = p.nv = 4; p.ns = p.nt = 8;
    p.box.min = cls_v3(-0.05, -0.04, -0.03);
    p.box.max = cls_v3(0.05, 0.04, 0.03);
    p.quantity = CLS_LUMINANCE;
    cls_lightfield *lf = NULL;
    CHECK(cls_lf_create(&lf, ctx, &p) == CLS_OK);
    if (!lf) return t_report("test_lf_sampler");
    /* a lumpy positive field: random node values, slabs of unequal weight, some nodes dark */
    cls_rng rng;
    cls_rng_stream(&rng, 5, 0);
    size_t cells = cls_lf_slab_cells(lf);
    for (int k = 0; k < CLS_SLABS; k++)
        for (size_t i = 0; i < cells; i++) {
            double u = cls_rng_uniform(&rng);
            lf->L[k][i] = u < 0.2 ? 0.0f : (float)((k + 1) * 100.0 * u * u);
        }
    cls_etendue *et = NULL;
    CHECK(cls_lf_etendue_table(&et, ctx, lf) == CLS_OK);
    if (!et) return t_report("test_lf_sampler");
    double flux = cls_lf_flux(lf, et), share[CLS_SLABS];
    for (int k = 0; k < CLS_SLABS; k++) share[k] = cls_lf_slab_flux(lf, et, k) / flux;
    cls_etendue_free(et);

    cls_lf_sampler *s = NULL;
    CHECK(cls_lf_sampler_create(&s, ctx, lf) == CLS_OK);
    if (!s) { cls_lf_free(lf); cls_ctx_free(ctx); return t_report("test_lf_sampler"); }
    CHECK_REL(cls_lf_sampler_flux(s), flux, 1e-6);

    const size_t n = 100003;
    cls_ray *a = malloc(n * sizeof *a), *b = malloc(n * sizeof *b);
    CHECK(a && b);
    if (!a || !b) return t_report("test_lf_sampler");
    cls_lf_sampler_draw(s, 42, 0, n, n, a);
    /* the same rays drawn in uneven blocks, last block first */
    size_t cuts[] = {0, 777, 5000, 64000, 99999, n};
    for (int j = 4; j >= 0; j--) cls_lf_sampler_draw(s, 42, cuts[j], cuts[j + 1] - cuts[j], n, b + cuts[j]);
    size_t differ = 0;
    double sum = 0;
    for (size_t i = 0; i < n; i++) {
        differ += memcmp(&a[i], &b[i], sizeof a[i]) != 0;
        sum += a[i].flux;
    }
    printf("blocking: %zu of %zu rays differ between one call and six blocks\n", differ, n);
    CHECK(differ == 0);
    CHECK_REL(sum, flux, 1e-9);

    int bad = 0;
    double dev = slab_deviation(lf, a, n, share, &bad);
    printf("all %zu rays: largest slab count deviation from n x share %.3f (independent draws: about %.0f)\n", n, dev,
           sqrt(n * share[CLS_SLABS - 1] * (1 - share[CLS_SLABS - 1])));
    CHECK_MSG(bad == 0, "%d rays do not start on a face heading out", bad);
    CHECK_MSG(dev < 1.0 + 1e-9, "slab counts off by %.3f: the node choice is not stratified", dev);
    /* prefixes: a golden-ratio sequence stays within a few rays of the share at every length */
    double worst = 0;
    for (size_t m = 1000; m <= n; m += 9973) {
        double d = slab_deviation(lf, a, m, share, &bad);
        if (d > worst) worst = d;
    }
    printf("prefixes of 1000 .. %zu rays: largest slab count deviation %.2f\n", n, worst);
    CHECK_MSG(worst <= 8, "prefix deviation %.2f: prefixes are not spread over the CDF", worst);
    /* another seed moves the rays but keeps the counts */
    cls_lf_sampler_draw(s, 43, 0, n, n, b);
    size_t same = 0;
    for (size_t i = 0; i < n; i++) same += memcmp(&a[i], &b[i], sizeof a[i]) == 0;
    CHECK(same < n / 100);
    CHECK(slab_deviation(lf, b, n, share, &bad) < 1.0 + 1e-9);

    /* every ray crosses its slab's st plane inside the window */
    size_t outside = 0;
    for (size_t i = 0; i < n; i++) {
        int k = slab_of(lf, &a[i]);
        if (k < 0) continue;
        const cls_slab *sl = &lf->slab[k];
        int a1 = (sl->axis + 1) % 3, a2 = (sl->axis + 2) % 3;
        double t = sl->h / fabs(cls_v3_get(a[i].d, sl->axis));
        double ss = cls_v3_get(a[i].p, a1) + t * cls_v3_get(a[i].d, a1);
        double tt = cls_v3_get(a[i].p, a2) + t * cls_v3_get(a[i].d, a2);
        double eps = 1e-9 * (sl->s1 - sl->s0);
        if (ss < sl->s0 - eps || ss > sl->s1 + eps || tt < sl->t0 - eps || tt > sl->t1 + eps) outside++;
    }
    CHECK_MSG(outside == 0, "%zu rays cross the st plane outside the window", outside);

    free(a);
    free(b);
    cls_lf_sampler_free(s);
    cls_lf_free(lf);
    cls_ctx_free(ctx);
    return t_report("test_lf_sampler");
}
