/* The canned source does not depend on the number of threads: the ray resampler with its
 * default options (held-out validation, adaptive smoothing of sparse nodes, node etendues,
 * all partly parallel) gives the same light field bit for bit with 1 and with 3 threads, and
 * the .cls.exr writer (tiles encoded in parallel, written in order) the same file, byte for
 * byte. Parabolic lamp, 2e5 rays (CLS_TEST_SCALE=asan: 5e4). */
#include "cls_core.h"
#include "cls_resample.h"
#include "cls_generators.h"
#include "testutil.h"
#include "lamprays.h"

#include <omp.h>

static cls_lightfield *build(cls_ctx *ctx, const cls_lamp *lamp, size_t nrays, int threads, cls_resample_report *rep) {
    omp_set_num_threads(threads);
    lamp_rays lr = {lamp, nrays, 0, 0, 4242};
    cls_ray_source src = {lamp_rays_read, lamp_rays_rewind, &lr, cls_lamp_quantity(lamp), "parabolic rays", 0};
    cls_resample_opts o;
    cls_resample_opts_default(&o);
    cls_lightfield *lf = NULL;
    cls_status st = cls_resample_rays(&lf, ctx, &src, &o, rep);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    return lf;
}

/* The whole file, or NULL. */

int main(void) {
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 3;
    const char *scale = getenv("CLS_TEST_SCALE");
    size_t nrays = scale && !strcmp(scale, "asan") ? 50000 : 200000;
    cls_lamp *lamp = NULL;
    CHECK(cls_lamp_create(&lamp, ctx, "parabolic") == CLS_OK);
    if (!lamp) return t_report("test_resample_threads");

    cls_resample_report r1, r3;
    cls_lightfield *a = build(ctx, lamp, nrays, 1, &r1);
    cls_lightfield *b = build(ctx, lamp, nrays, 3, &r3);
    CHECK(a && b);
    if (a && b) {
        CHECK(a->nu == b->nu && a->nv == b->nv && a->ns == b->ns && a->nt == b->nt);
        printf("grid %d,%d,%d,%d (%d candidates, chosen %d), %.2f s with 1 thread, %.2f s with 3\n", a->nu, a->nv,
               a->ns, a->nt, r1.n_candidates, r1.chosen, r1.seconds_total, r3.seconds_total);
        size_t cells = cls_lf_slab_cells(a), differ = 0;
        for (int k = 0; k < CLS_SLABS && a->nu == b->nu && a->ns == b->ns; k++) {
            differ += memcmp(a->L[k], b->L[k], cells * sizeof(float)) != 0;
            differ += (a->weight[k] && b->weight[k]) ? memcmp(a->weight[k], b->weight[k], cells * sizeof(float)) != 0 : 1;
            differ += (a->sigma[k] && b->sigma[k]) ? memcmp(a->sigma[k], b->sigma[k], cells * sizeof(float)) != 0 : 1;
        }
        printf("slab arrays that differ between 1 and 3 threads: %zu; flux %.17g and %.17g\n", differ, a->flux, b->flux);
        CHECK(differ == 0);
        CHECK(a->flux == b->flux);
        CHECK(r1.chosen == r3.chosen && r1.n_checks == r3.n_checks);
        for (int c = 0; c < r1.n_checks && c < r3.n_checks; c++) CHECK(r1.checks[c].error == r3.checks[c].error);

        /* the files, written with 1 and 3 threads */
        char pa[512], pb[512];
        const char *tmp = t_tmpdir();
        snprintf(pa, sizeof pa, "%s/threads-1.cls.exr", tmp);
        snprintf(pb, sizeof pb, "%s/threads-3.cls.exr", tmp);
        omp_set_num_threads(1);
        CHECK_MSG(cls_lf_write_exr(ctx, pa, a) == CLS_OK, "%s", cls_ctx_message(ctx));
        omp_set_num_threads(3);
        CHECK_MSG(cls_lf_write_exr(ctx, pb, a) == CLS_OK, "%s", cls_ctx_message(ctx));
        size_t na = 0, nb = 0;
        unsigned char *fa = (unsigned char *)t_read_file(pa, &na), *fb = (unsigned char *)t_read_file(pb, &nb);
        printf("files: %zu and %zu bytes\n", na, nb);
        CHECK(fa && fb && na == nb && na > 0 && memcmp(fa, fb, na) == 0);
        free(fa);
        free(fb);
        /* and it reads back as written */
        cls_lightfield *c = NULL;
        CHECK_MSG(cls_lf_read_exr(&c, ctx, pb) == CLS_OK, "%s", cls_ctx_message(ctx));
        if (c) {
            size_t bad = 0;
            for (int k = 0; k < CLS_SLABS; k++) bad += memcmp(a->L[k], c->L[k], cells * sizeof(float)) != 0;
            CHECK(bad == 0);
            cls_lf_free(c);
        }
        remove(pa);
        remove(pb);
    }
    cls_lf_free(a);
    cls_lf_free(b);
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return t_report("test_resample_threads");
}
