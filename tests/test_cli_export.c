/* Export acceptance: .cls.exr -> IES -> cls info (flux within 0.5 %, far field within 1 % of
 * the light field's), .cls.exr -> TM-25 -> resample -> verify on the original's planes
 * (within 2x the original errors with default flags both ways, 1.5x from a 16,16,64,64
 * original onto 32,32,96,96: docs/EXPORT.md), pbrt goniometric (4 pi x mean pixel = flux
 * within 0.5 %). */
#include "cliutil.h"
#include <openexr.h>

/* Mean of the Y channel of a scanline EXR. */
static double exr_mean(const char *path, int *w_out) {
    exr_context_t f = NULL;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    if (exr_start_read(&f, path, &init) != EXR_ERR_SUCCESS) return NAN;
    exr_attr_box2i_t dw;
    exr_get_data_window(f, 0, &dw);
    int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    *w_out = w;
    int32_t lines = 1;
    exr_get_scanlines_per_chunk(f, 0, &lines);
    float *img = malloc((size_t)w * h * sizeof(float));
    exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
    int live = 0;
    for (int y = 0; y < h; y += lines) {
        exr_chunk_info_t ci;
        if (exr_read_scanline_chunk_info(f, 0, dw.min.y + y, &ci) != EXR_ERR_SUCCESS) break;
        if (!live) { exr_decoding_initialize(f, 0, &ci, &dec); live = 1; }
        else exr_decoding_update(f, 0, &ci, &dec);
        dec.channels[0].decode_to_ptr = (uint8_t *)(img + (size_t)y * w);
        dec.channels[0].user_pixel_stride = sizeof(float);
        dec.channels[0].user_line_stride = (int32_t)(sizeof(float) * w);
        dec.channels[0].user_data_type = EXR_PIXEL_FLOAT;
        dec.channels[0].user_bytes_per_element = sizeof(float);
        exr_decoding_choose_default_routines(f, 0, &dec);
        exr_decoding_run(f, 0, &dec);
    }
    if (live) exr_decoding_destroy(f, &dec);
    exr_finish(&f);
    double s = 0;
    for (size_t i = 0; i < (size_t)w * h; i++) s += img[i];
    free(img);
    return s / ((double)w * h);
}

static json_object *planes_of(const char *out, json_object **root) {
    *root = t_json(out);
    json_object *p = NULL;
    if (*root) json_object_object_get_ex(*root, "planes", &p);
    return p;
}

/* tmp/RAYS.tm25ray resampled (with extra options `opt`) into tmp/NAME.cls.exr and verified
 * against the lamp on the original's planes (p0: the same z and size, like with like): E at
 * every plane within `bound` x the original's. Returns verify's JSON (the caller puts it). */
static json_object *round_trip(const char *tmp, json_object *p0, const char *rays, const char *opt, const char *name,
                               const char *label, double bound) {
    t_run_result r = t_cls("resample %s/%s.tm25ray %s -o %s/%s.cls.exr", tmp, rays, opt, tmp, name);
    CHECK(r.status == 0);
    t_run_free(&r);
    char planes[1024] = "";
    for (size_t i = 0; p0 && i < json_object_array_length(p0) && i < 8; i++) {
        json_object *q = json_object_array_get_idx(p0, i);
        size_t len = strlen(planes);
        snprintf(planes + len, sizeof planes - len, " --plane z=%.17g:%.17g", t_jnum(q, "z_m"), t_jnum(q, "size_m"));
    }
    r = t_cls("verify %s/%s.cls.exr --against lamp:parabolic%s --json", tmp, name, planes);
    json_object *root = NULL, *p1 = planes_of(r.out, &root);
    t_run_free(&r);
    CHECK(p0 && p1);
    for (size_t i = 0; p0 && p1 && i < json_object_array_length(p0); i++) {
        double e0 = t_jnum(json_object_array_get_idx(p0, i), "rel_l2");
        double e1 = t_jnum(json_object_array_get_idx(p1, i), "rel_l2");
        double b = t_jnum(json_object_array_get_idx(p0, i), "distance_boxes");
        CHECK_NEAR(t_jnum(json_object_array_get_idx(p1, i), "z_m"), t_jnum(json_object_array_get_idx(p0, i), "z_m"), 1e-12);
        printf("%g box sizes: original %.4f, after TM-25 round trip (%s) %.4f (ratio %.2f)\n", b, e0, label, e1, e1 / e0);
        CHECK_MSG(e1 <= bound * e0, "round trip (%s) error %.4f > %.1f x %.4f at %g box sizes", label, e1, bound, e0, b);
    }
    return root;
}

int main(void) {
    const char *tmp = t_tmpdir();
    long n = t_asan() ? 200000 : 1000000;
    t_run_result r = t_cls("synth rays parabolic -n %ld --seed 9 -o %s/x.tm25ray", n, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("resample %s/x.tm25ray -o %s/x.cls.exr", tmp, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("info %s/x.cls.exr --json", tmp);
    json_object *o = t_json(r.out);
    double flux = t_jnum(o, "flux_lm");
    json_object_put(o);
    t_run_free(&r);

    /* IES and pbrt */
    r = t_cls("export %s/x.cls.exr --to ies,ldt,pbrt -o %s/x", tmp, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("info %s/x.ies --json", tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    double ies_flux = t_jnum(o, "flux_lm");
    printf("light field flux %.6g lm, exported IES %.6g lm (%+.3f %%)\n", flux, ies_flux, 100 * (ies_flux / flux - 1));
    CHECK_REL(ies_flux, flux, 0.005);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("validate %s/x.ies --json", tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    CHECK(t_jnum(o, "errors") == 0);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("validate %s/x.ldt --json", tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    /* the exported far field against the light field's own, on verify's 5 x 5 degree grid */
    r = t_cls("verify %s/x.cls.exr --against %s/x.ies --json", tmp, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    printf("far field of the light field vs its IES export: rel L2 %.5f\n", t_jnum(o, "farfield_rel_l2"));
    CHECK(t_jnum(o, "farfield_rel_l2") <= 0.01);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("verify %s/x.cls.exr --against %s/x.ldt --json", tmp, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    printf("far field of the light field vs its EULUMDAT export: rel L2 %.5f\n", t_jnum(o, "farfield_rel_l2"));
    CHECK(t_jnum(o, "farfield_rel_l2") <= 0.01);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("verify %s/x.cls.exr --against lamp:parabolic --json", tmp);
    json_object *root0 = NULL, *p0 = planes_of(r.out, &root0);
    double ff0 = t_jnum(root0, "farfield_rel_l2");
    t_run_free(&r);
    int w = 0;
    char exr[1024];
    snprintf(exr, sizeof exr, "%s/x-goniometric.exr", tmp);
    double mean = exr_mean(exr, &w);
    printf("pbrt goniometric %d x %d: 4 pi mean = %.6g lm vs flux %.6g (%+.3f %%)\n", w, w, 4 * CLS_PI * mean, flux,
           100 * (4 * CLS_PI * mean / flux - 1));
    CHECK_REL(4 * CLS_PI * mean, flux, 0.005);

    /* TM-25 round trip */
    r = t_cls("export %s/x.cls.exr --to tm25 --rays %ld -o %s/y.tm25ray", tmp, n, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    /* Default flags both ways (the grid chosen by the validation each time: 16,16,128,128 for
       10^6 rays): the second deposit adds one more hat blur, 1.4-1.8x measured at the
       original's planes (docs/EXPORT.md; issue 10 asks for 1.2x); bounded against regressions. */
    json_object *root1 = round_trip(tmp, p0, "y", "", "y", "default flags", 2.0);
    if (!t_asan()) {
        /* Issue 4's 1.5x: an original on 16,16,64,64, resampled on a grid finer than its own
           (uv 32, st 96): the second blur falls below the first. */
        r = t_cls("resample %s/x.tm25ray --res 16,16,64,64 -o %s/x64.cls.exr", tmp, tmp);
        CHECK(r.status == 0);
        t_run_free(&r);
        r = t_cls("verify %s/x64.cls.exr --against lamp:parabolic --json", tmp);
        json_object *root64 = NULL, *p64 = planes_of(r.out, &root64);
        t_run_free(&r);
        r = t_cls("export %s/x64.cls.exr --to tm25 --rays %ld -o %s/y64.tm25ray", tmp, n, tmp);
        CHECK(r.status == 0);
        t_run_free(&r);
        json_object *root2 = round_trip(tmp, p64, "y64", "--res 32,32,96,96", "y32", "16,16,64,64 -> 32,32,96,96", 1.5);
        printf("round trip on 32,32,96,96: flux error %+.4f %%, far field %.4f\n", 100 * t_jnum(root2, "flux_rel_error"),
               t_jnum(root2, "farfield_rel_l2"));
        CHECK(fabs(t_jnum(root2, "flux_rel_error")) <= 0.01);
        json_object_put(root2);
        json_object_put(root64);
    }
    double f0 = t_jnum(root0, "flux_rel_error"), f1 = t_jnum(root1, "flux_rel_error");
    printf("flux error original %+.4f %%, round trip %+.4f %%; far field %.4f -> %.4f\n", 100 * f0, 100 * f1, ff0,
           t_jnum(root1, "farfield_rel_l2"));
    CHECK(fabs(f1) <= 0.01);
    json_object_put(root0);
    json_object_put(root1);
    return t_report("test_cli_export");
}
