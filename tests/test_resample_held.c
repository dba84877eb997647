/* A large ray set (more than 2e7 rays, so the validation splits it with a period above 2 and
 * builds its candidates from a share) gives the same canned source bit for bit whether that
 * share is held in memory or streamed from the source again on every pass
 * (cls_resample_opts.source_bytes: 0, an unknown size, holds it; a size well below half of
 * the memory streams it; docs/RESAMPLING.md, "Large files"). Disk lamp, 20 000 002 rays
 * (period 4), default options otherwise; about 25 s per build here. CLS_TEST_SCALE=asan or
 * small: skipped (exit 77), since no smaller set reaches the split that is tested — the
 * normal build runs it. */
#include "cls_core.h"
#include "cls_resample.h"
#include "cls_generators.h"
#include "testutil.h"
#include "lamprays.h"

static cls_lightfield *build(cls_ctx *ctx, const cls_lamp *lamp, size_t nrays, uint64_t source_bytes,
                             cls_resample_report *rep) {
    lamp_rays lr = {lamp, nrays, 0, 0, 777};
    cls_ray_source src = {lamp_rays_read, lamp_rays_rewind, &lr, cls_lamp_quantity(lamp), "disk rays", 0};
    cls_resample_opts o;
    cls_resample_opts_default(&o);
    o.source_bytes = source_bytes;
    cls_lightfield *lf = NULL;
    cls_status st = cls_resample_rays(&lf, ctx, &src, &o, rep);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    return lf;
}

int main(void) {
    const char *scale = getenv("CLS_TEST_SCALE");
    if (scale && (!strcmp(scale, "asan") || !strcmp(scale, "small"))) {
        printf("test_resample_held: skipped under CLS_TEST_SCALE=%s (2e7 rays is the smallest set it tests; the "
               "normal build runs it)\n", scale);
        return 77;
    }
    if (cls_mem_physical() < ((uint64_t)4 << 30)) {
        printf("test_resample_held: skipped: this machine has less than 4 GiB (the held share is 280 MB)\n");
        return 77;
    }
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 3;
    cls_lamp *lamp = NULL;
    CHECK(cls_lamp_create(&lamp, ctx, "disk") == CLS_OK);
    if (!lamp) return t_report("test_resample_held");
    const size_t nrays = 20000002;

    cls_resample_report rh, rs;
    cls_lightfield *held = build(ctx, lamp, nrays, 0, &rh);           /* size unknown: held */
    cls_lightfield *streamed = build(ctx, lamp, nrays, 1 << 20, &rs); /* 1 MiB: streamed */
    CHECK(held && streamed);
    if (held && streamed) {
        printf("grid %d,%d,%d,%d, %llu rays; held %.2f s (validation %.2f s), streamed %.2f s (%.2f s)\n", held->nu,
               held->nv, held->ns, held->nt, (unsigned long long)rh.rays, rh.seconds_total, rh.seconds_validation,
               rs.seconds_total, rs.seconds_validation);
        CHECK(rh.rays == nrays && rs.rays == nrays);
        CHECK(rh.n_candidates >= 2 && rh.n_candidates == rs.n_candidates && rh.chosen == rs.chosen);
        CHECK(held->nu == streamed->nu && held->nv == streamed->nv && held->ns == streamed->ns &&
              held->nt == streamed->nt);
        size_t cells = cls_lf_slab_cells(held), differ = 0;
        for (int k = 0; k < CLS_SLABS && held->ns == streamed->ns && held->nu == streamed->nu; k++) {
            differ += memcmp(held->L[k], streamed->L[k], cells * sizeof(float)) != 0;
            differ += memcmp(held->weight[k], streamed->weight[k], cells * sizeof(float)) != 0;
            differ += memcmp(held->sigma[k], streamed->sigma[k], cells * sizeof(float)) != 0;
        }
        printf("slab arrays that differ, held against streamed: %zu; flux %.17g and %.17g\n", differ, held->flux,
               streamed->flux);
        CHECK(differ == 0);
        CHECK(held->flux == streamed->flux);
        CHECK(rh.n_checks == rs.n_checks && rh.n_checks > 0);
        for (int c = 0; c < rh.n_checks && c < rs.n_checks; c++) {
            printf("  check %d: %.4f %% held, %.4f %% streamed\n", c, 100 * rh.checks[c].error, 100 * rs.checks[c].error);
            CHECK(rh.checks[c].error == rs.checks[c].error);
        }
    }
    cls_lf_free(held);
    cls_lf_free(streamed);
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return t_report("test_resample_held");
}
