/* Acceptance on the real OSRAM ray file (../shared/corpus): cls info, and its canned light
 * source verified against its own rays beats the point source at 1 and 2 box sizes. Then the
 * split half of issue 10 through the command line: `resample --half even`, `verify
 * --split-half` on the planes of docs/RESAMPLING.md (z = 6.6, 13, 33 mm, side 4 z + 8 mm,
 * 32 x 32 cell means): the true error <= 4 %, clearly below the raw even rays' and the point
 * source's, and the full file's self-reported error (its validation) inside the split half's
 * 95 % interval. The cube box of the old default scored 5.8 / 6.5 / 6.1 % here. */
#include "cliutil.h"

int main(void) {
    const char *corpus = t_corpus();
    if (!corpus) { printf("corpus not found (set CLS_CORPUS_DIR): skipped\n"); return 77; }
    char f[4096];
    snprintf(f, sizeof f, "%s/tm25/TM25RaySetTools/rayfile_LERTDUW_S2WP_green_100k_20161013_IES_TM25.TM25RAY", corpus);
    if (!t_exists(f)) { printf("%s absent: skipped\n", f); return 77; }
    const char *tmp = t_tmpdir();
    t_run_result r = t_cls("info '%s' --json", f);
    CHECK(r.status == 0);
    json_object *o = t_json(r.out), *bmin = NULL, *bmax = NULL;
    CHECK(t_jnum(o, "rays") == 100000);
    CHECK_REL(t_jnum(o, "flux_lm"), 337, 0.001);
    CHECK(json_object_object_get_ex(o, "bbox_min_m", &bmin) && json_object_object_get_ex(o, "bbox_max_m", &bmax));
    if (bmin && bmax) {
        /* EXPECTED.tsv: x -2.93..2.93, y -3.22..3.27, z -1.18..0.02 mm (0.01 mm) */
        double ex[6] = {-2.93e-3, -3.22e-3, -1.18e-3, 2.93e-3, 3.27e-3, 0.02e-3};
        for (int i = 0; i < 3; i++) {
            CHECK_NEAR(json_object_get_double(json_object_array_get_idx(bmin, i)), ex[i], 0.01e-3);
            CHECK_NEAR(json_object_get_double(json_object_array_get_idx(bmax, i)), ex[3 + i], 0.01e-3);
        }
    }
    json_object_put(o);
    t_run_free(&r);

    r = t_cls("resample '%s' -o %s/osram.cls.exr --json", f, tmp);
    CHECK(r.status == 0);
    printf("resample: %s", r.out);
    t_run_free(&r);
    r = t_cls("verify %s/osram.cls.exr --against '%s' --json", tmp, f);
    CHECK(r.status == 0);
    printf("verify: %s", r.out);
    o = t_json(r.out);
    json_object *planes = NULL;
    CHECK(fabs(t_jnum(o, "flux_rel_error")) <= 0.01);
    CHECK(o && json_object_object_get_ex(o, "planes", &planes));
    for (size_t i = 0; planes && i < json_object_array_length(planes); i++) {
        json_object *p = json_object_array_get_idx(planes, i);
        double boxes = t_jnum(p, "distance_boxes"), e = t_jnum(p, "rel_l2"), eps = t_jnum(p, "rel_l2_pointsource");
        double noise = t_jnum(p, "noise_rel_l2");
        printf("osram: %g box sizes: E_rel_l2 %.4f, point source %.4f, ray noise %.4f\n", boxes, e, eps, noise);
        CHECK(isfinite(noise) && noise > 0);
        if (boxes <= 2) CHECK_MSG(e < eps, "canned source not better than the point source at %g box sizes", boxes);
    }
    json_object_put(o);
    t_run_free(&r);

    /* the self-reported errors of the full file's canned source */
    double self[3] = {NAN, NAN, NAN};
    r = t_cls("info %s/osram.cls.exr --json", tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    json_object *va = NULL, *vp = NULL;
    if (o && json_object_object_get_ex(o, "validation", &va) && json_object_object_get_ex(va, "planes", &vp))
        for (size_t i = 0; i < 3 && i < json_object_array_length(vp); i++) self[i] = t_jnum(json_object_array_get_idx(vp, i), "error");
    CHECK_MSG(isfinite(self[0]) && isfinite(self[1]) && isfinite(self[2]), "no self-reported errors in cls info --json");
    json_object_put(o);
    t_run_free(&r);

    r = t_cls("resample '%s' --half even -o %s/even.cls.exr --json", f, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    CHECK(t_jnum(o, "rays") == 50000);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("verify %s/even.cls.exr --against '%s' --split-half --res 32 --plane z=6.6mm:34.4mm --plane z=13mm:60mm "
              "--plane z=33mm:140mm --json", tmp, f);
    CHECK(r.status == 0);
    printf("split half: %s", r.out);
    o = t_json(r.out);
    planes = NULL;
    CHECK(o && json_object_object_get_ex(o, "planes", &planes) && json_object_array_length(planes) == 3);
    CHECK(fabs(t_jnum(o, "flux_rel_error")) <= 0.01);
    const char *vals = o ? json_object_get_string(json_object_object_get(o, "values")) : NULL;
    CHECK(vals && !strcmp(vals, "cell means") && t_jnum(o, "points_per_cell") == 64);
    for (size_t i = 0; planes && i < json_object_array_length(planes) && i < 3; i++) {
        json_object *p = json_object_array_get_idx(planes, i);
        double z = t_jnum(p, "z_m"), t = t_jnum(p, "true_rel_l2"), hi = t_jnum(p, "true_rel_l2_upper95");
        double raw = t_jnum(p, "true_rel_l2_raw"), ps = t_jnum(p, "true_rel_l2_pointsource"), q = t_jnum(p, "quadrature_rel_l2");
        printf("split half z = %.4f m: true %.4f (<= %.4f at 95 %%), raw even %.4f, point source %.4f, quadrature %.5f; "
               "self-reported %.4f\n", z, t, hi, raw, ps, q, self[i]);
        /* measured 2.72 / 2.95 / 0.00 %, raw 7.50 / 9.02 / 9.66 %, point source 20.7 / 12.1 / 6.9 % */
        CHECK_MSG(t <= 0.04, "split-half true error %.4f > 4 %% at z = %.4f m", t, z);
        CHECK_MSG(t + 0.03 <= raw, "canned %.4f not clearly below the raw even rays %.4f at z = %.4f m", t, raw, z);
        CHECK_MSG(t + 0.03 <= ps, "canned %.4f not clearly below the point source %.4f at z = %.4f m", t, ps, z);
        CHECK(hi >= t && hi <= t + 0.04); /* 1.8 % above t, 3.3 % when t is 0 */
        CHECK(q >= 0 && q < 0.002);
        CHECK_MSG(self[i] <= hi && self[i] >= 0.7 * t - 0.005, "self-reported %.4f outside the split half's [0.7 x %.4f, %.4f]",
                  self[i], t, hi);
    }
    json_object_put(o);
    t_run_free(&r);
    return t_report("test_cli_osram");
}
