/* The focus-aware kernel estimate of the ray resampler (CLS_RESAMPLE_KDE, resample/kde.c):
 * its focus depth is the rays' own start depth, every ray gives the grid its own flux,
 * and on the Lambertian disk its near field matches the exact lamp (figures printed).
 * CLS_TEST_SCALE=asan uses a quarter of the rays. */
#include "cls_core.h"
#include "cls_resample.h"
#include "cls_generators.h"
#include "testutil.h"
#include "lamprays.h"

/* Relative L2 of the light field's illuminance against the lamp's on an n x n grid of points
 * of the plane z = zp over [-a, a]^2. */
static double near_field_error(const cls_lightfield *lf, const cls_lamp *lamp, double zp, double a, int n) {
    double num = 0, den = 0;
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            cls_vec3 p = cls_v3(-a + (i + 0.5) * 2 * a / n, -a + (j + 0.5) * 2 * a / n, zp);
            double e = cls_lf_illuminance(lf, p, cls_v3(0, 0, -1), 2);
            double t = cls_lamp_illuminance(lamp, p, cls_v3(0, 0, -1));
            num += (e - t) * (e - t);
            den += t * t;
        }
    return sqrt(num / den);
}

int main(void) {
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 3;
    const char *scale = getenv("CLS_TEST_SCALE");
    size_t nrays = scale && !strcmp(scale, "asan") ? 100000 : 400000;
    cls_lamp *lamp = NULL;
    CHECK(cls_lamp_create(&lamp, ctx, "disk") == CLS_OK);
    if (!lamp) return t_report("test_resample_kde");
    lamp_rays lr = {lamp, nrays, 0, 0, 77};
    cls_ray_source src = {lamp_rays_read, lamp_rays_rewind, &lr, cls_lamp_quantity(lamp), "disk rays", 0};

    cls_resample_opts o;
    cls_resample_opts_default(&o);
    o.method = CLS_RESAMPLE_KDE;
    cls_lightfield *lf = NULL;
    cls_resample_report rep;
    cls_status st = cls_resample_rays(&lf, ctx, &src, &o, &rep);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    if (lf) {
        /* Every ray's flux lands on the grid: out = in x coverage. */
        double cons = rep.flux_out / (rep.flux_in * rep.coverage);
        printf("disk, %zu rays, kde %g,%g cells: flux conservation %.9f, coverage %.5f, %.2f s\n", nrays,
               rep.smooth_uv, rep.smooth_st, cons, rep.coverage, rep.seconds_total);
        CHECK_NEAR(cons, 1.0, 1e-6);
        CHECK(rep.smooth_uv == 1.0 && rep.smooth_st == 1.0);
        /* The disk emits from z = 0: the +z slab's focus lies that far below its face. */
        double face = lf->box.max.z, big = cls_box_size(lf->box);
        printf("+z focus depth %.5f m, face at z = %.5f m (box %.4f m)\n", rep.focus_depth[CLS_FACE_PZ], face, big);
        CHECK_NEAR(rep.focus_depth[CLS_FACE_PZ], face, 0.01 * big);
        for (int k = 0; k < CLS_SLABS; k++) CHECK(rep.focus_depth[k] >= 0 && rep.focus_depth[k] <= big);
        /* Near field at 1 and 2 box sizes against the exact lamp. */
        double e1 = near_field_error(lf, lamp, face + big, 1.5 * big, 16);
        double e2 = near_field_error(lf, lamp, face + 2 * big, 2.5 * big, 16);
        printf("E_rel_l2 against the exact disk: %.2f %% at 1 box size, %.2f %% at 2\n", 100 * e1, 100 * e2);
        CHECK(e1 < 0.05);
        CHECK(e2 < 0.05);
    }
    cls_lf_free(lf);

    /* A bandwidth below the grid spacing still deposits every ray (on its own cell's node). */
    o.smooth_uv = o.smooth_st = 0.05;
    st = cls_resample_rays(&lf, ctx, &src, &o, &rep);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    if (lf) CHECK_NEAR(rep.flux_out / (rep.flux_in * rep.coverage), 1.0, 1e-6);
    cls_lf_free(lf);
    /* Options are taken as given (cls_resample_opts_default is the only default): a zeroed
     * struct, a half-given grid and a bandwidth out of range are refused before any ray is
     * read, with the field named. */
    cls_resample_opts bad;
    memset(&bad, 0, sizeof bad);
    lf = NULL;
    lr.done = 12345; /* a rewind (the first thing a build does) would set it to 0 */
    CHECK(cls_resample_rays(&lf, ctx, &src, &bad, &rep) == CLS_ERR_USAGE && !lf);
    CHECK_MSG(strstr(cls_ctx_message(ctx), "cls_resample_opts_default") != NULL, "%s", cls_ctx_message(ctx));
    printf("zeroed options: %s\n", cls_ctx_message(ctx));
    cls_resample_opts_default(&bad);
    bad.nu = 8;
    CHECK(cls_resample_rays(&lf, ctx, &src, &bad, &rep) == CLS_ERR_USAGE && !lf);
    CHECK(strstr(cls_ctx_message(ctx), "grid 8,0,0,0") != NULL);
    cls_resample_opts_default(&bad);
    bad.smooth_st = 0;
    CHECK(cls_resample_rays(&lf, ctx, &src, &bad, &rep) == CLS_ERR_USAGE && !lf);
    CHECK(strstr(cls_ctx_message(ctx), "smooth_st") != NULL);
    CHECK(lr.done == 12345); /* refused before reading */
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return t_report("test_resample_kde");
}
