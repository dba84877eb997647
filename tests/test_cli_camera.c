/* The camera-goniophotometer path end to end through the cls command (issue 3's acceptance):
 * cls synth camera LAMP -> cls calibrate --json (against truth.json, which only tests read)
 * -> cls resample SETDIR -> cls verify --against lamp:LAMP; for parabolic and disk. Then the
 * set-level bad inputs: no calibration, a view without the target, too few views, a gap in
 * the sphere's coverage, a missing image. The sanitizer build runs a coarse set and checks
 * the pipeline and the error paths, with bounds loosened to what that set can reach. */
#define _XOPEN_SOURCE 700 /* nftw */
#include "cliutil.h"

#include <ftw.h>

static int rm_entry(const char *p, const struct stat *sb, int flag, struct FTW *ftw) {
    (void)sb; (void)flag; (void)ftw;
    return remove(p);
}
static void rm_rf(const char *dir) { nftw(dir, rm_entry, 16, FTW_DEPTH | FTW_PHYS); }

static json_object *param(json_object *params, const char *name, const char *field) {
    json_object *e = NULL, *v = NULL;
    if (!params || !json_object_object_get_ex(params, name, &e)) return NULL;
    if (!field) return e;
    if (!json_object_object_get_ex(e, field, &v)) return NULL;
    return v;
}

/* Calibration of `set` against its truth.json: the acceptance lines of issue 3. */
static void check_calibration(const char *set) {
    t_run_result r = t_cls("calibrate %s --json", set);
    CHECK(r.status == 0);
    printf("calibrate: %s", r.out);
    json_object *o = t_json(r.out), *params = NULL, *truth = NULL, *tparams = NULL;
    char tpath[4096];
    snprintf(tpath, sizeof tpath, "%s/truth.json", set);
    truth = json_object_from_file(tpath);
    CHECK(truth && json_object_object_get_ex(truth, "parameters", &tparams));
    CHECK(o && json_object_object_get_ex(o, "parameters", &params));
    double rms = t_jnum(o, "reprojection_rms_px"), dist = t_jnum(o, "camera_distance_m");
    printf("reprojection rms %.4f px, camera distance %.4f m\n", rms, dist);
    CHECK(rms <= 0.1);
    CHECK(dist > 0.1 && dist < 10);
    int n = 0;
    for (int i = 0; i < CLS_RIG_COUNT; i++) {
        const char *name = cls_rig_param_name(i);
        json_object *tv = param(tparams, name, NULL);
        json_object *v = param(params, name, "value"), *s = param(params, name, "sigma");
        CHECK_MSG(tv && v && s, "parameter %s missing from calibrate --json or truth.json", name);
        if (!tv || !v || !s) continue;
        double t = json_object_get_double(tv), x = json_object_get_double(v), sg = json_object_get_double(s);
        double z = fabs(x - t) / sg;
        printf("  %-34s truth %14.8g  got %14.8g  sigma %10.3g  |err|/sigma %.2f\n", name, t, x, sg, z);
        CHECK_MSG(sg > 0 && z <= 3, "%s: %.9g vs truth %.9g is %.2f sigma (sigma %.3g)", name, x, t, z, sg);
        n++;
        if (i == CLS_RIG_FX || i == CLS_RIG_FY) CHECK_MSG(fabs(x / t - 1) <= 0.001, "%s off by %.4f %%", name, 100 * (x / t - 1));
        if (i == CLS_RIG_CX || i == CLS_RIG_CY) CHECK_MSG(fabs(x - t) <= 0.5, "%s off by %.3f px", name, x - t);
        if (i == CLS_RIG_K1) CHECK_MSG(fabs(x / t - 1) <= 0.02, "k1 off by %.3f %%", 100 * (x / t - 1));
        if (i == CLS_RIG_INNER_OFFSET || (i >= CLS_RIG_LAMP_X && i <= CLS_RIG_LAMP_Z))
            CHECK_MSG(fabs(x - t) <= 0.001 * dist, "%s off by %.3f mm (limit %.3f mm)", name, 1e3 * (x - t), dist);
    }
    CHECK(n == CLS_RIG_COUNT);
    json_object_put(truth);
    json_object_put(o);
    t_run_free(&r);
}

/* Resample + verify: flux, E at the box sizes, the 5x margin over the point source. */
static void check_lightfield(const char *set, const char *lamp, const char *exr, double flux_tol,
                             double e2_max, double e5_max, double e10_max, int need5x) {
    t_run_result r = t_cls("resample %s -o %s --json", set, exr);
    CHECK(r.status == 0);
    printf("resample: %s", r.out);
    t_run_free(&r);
    r = t_cls("verify %s --against lamp:%s --json", exr, lamp);
    CHECK(r.status == 0);
    printf("verify: %s", r.out);
    json_object *o = t_json(r.out), *planes = NULL;
    double fe = t_jnum(o, "flux_rel_error");
    printf("%s: flux_rel_err %+.4f %%\n", lamp, 100 * fe);
    CHECK_MSG(fabs(fe) <= flux_tol, "%s: flux error %.3f %% > %.1f %%", lamp, 100 * fe, 100 * flux_tol);
    CHECK(o && json_object_object_get_ex(o, "planes", &planes));
    for (size_t i = 0; planes && i < json_object_array_length(planes); i++) {
        json_object *p = json_object_array_get_idx(planes, i);
        double b = t_jnum(p, "distance_boxes"), e = t_jnum(p, "rel_l2"), eps = t_jnum(p, "rel_l2_pointsource");
        printf("%s: %g box sizes: E_rel_l2 %.4f, point source %.4f (%.1fx)\n", lamp, b, e, eps, eps / e);
        if (b == 2) CHECK_MSG(e <= e2_max, "%s: E at 2 box sizes %.4f > %.3f", lamp, e, e2_max);
        if (b == 5 && e5_max > 0) CHECK_MSG(e <= e5_max, "%s: E at 5 box sizes %.4f > %.3f", lamp, e, e5_max);
        if (b == 10 && e10_max > 0) CHECK_MSG(e <= e10_max, "%s: E at 10 box sizes %.4f > %.3f", lamp, e, e10_max);
        if (need5x && b <= 2) CHECK_MSG(5 * e <= eps, "%s: not 5x better than the point source at %g box sizes", lamp, b);
    }
    json_object_put(o);
    t_run_free(&r);
}

/* Issue 5: examples/floor-wall.scene (the lamp five box sizes over a floor, a tray casting a
 * soft shadow into the beam) lit by the camera path's canned source against the same scene
 * lit by the exact lamp, at the scene's own 160 x 120, over the pixels lit above 1 % of the
 * maximum: within 3 %. */
static void check_floor_wall(const char *exr, const char *tmp) {
    t_run_result r = t_cls("render %s/floor-wall.scene --light lamp:parabolic -o %s/fw-exact.exr", CLS_EXAMPLES, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("render %s/floor-wall.scene --light %s -o %s/fw-canned.exr", CLS_EXAMPLES, exr, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("compare %s/fw-canned.exr %s/fw-exact.exr --lit 0.01 --json", tmp, tmp);
    CHECK(r.status == 0);
    json_object *o = t_json(r.out);
    double rel = t_jnum(o, "rel_l2");
    printf("floor-wall.scene, canned (camera path) vs exact lamp: rel L2 %.4f over %g lit pixels\n", rel,
           t_jnum(o, "pixels"));
    CHECK_MSG(rel <= 0.03, "floor-wall: canned vs exact %.2f %% > 3 %%", 100 * rel);
    json_object_put(o);
    t_run_free(&r);
}

static void copy_file(const char *from, const char *to) {
    char cmd[8192];
    snprintf(cmd, sizeof cmd, "cp -r '%s' '%s'", from, to);
    CHECK(system(cmd) == 0);
}

int main(void) {
    const char *tmp = t_tmpdir();
    char set[4096], exr[4096], bad[4096], path[8192];
    int full = !t_asan();
    const char *coarse = "--cap-step 4 --sphere-step 12 --target-poses 12";

    /* parabolic: the demo's lamp */
    snprintf(set, sizeof set, "%s/cam-parabolic", tmp);
    rm_rf(set);
    t_run_result r = t_cls("synth camera parabolic -o %s --json %s", set, full ? "" : coarse);
    CHECK(r.status == 0);
    printf("synth: %s", r.out);
    t_run_free(&r);
    snprintf(path, sizeof path, "%s/manifest.json", set);
    char *manifest_before = t_slurp(path);
    check_calibration(set);
    snprintf(exr, sizeof exr, "%s/cam-parabolic.cls.exr", tmp);
    if (full) check_lightfield(set, "parabolic", exr, 0.02, 0.05, 0, 0, 1);
    else check_lightfield(set, "parabolic", exr, 0.05, 0.25, 0, 0, 0);
    if (full) check_floor_wall(exr, tmp);
    /* the set's inputs are never touched (calibrate only adds calibration.json) */
    char *manifest_after = t_slurp(path);
    CHECK(*manifest_before && strcmp(manifest_before, manifest_after) == 0);
    free(manifest_before);
    free(manifest_after);

    /* bad inputs on a copy of the set (the original is never touched) */
    snprintf(bad, sizeof bad, "%s/cam-bad", tmp);
    rm_rf(bad);
    copy_file(set, bad);
    snprintf(path, sizeof path, "%s/calibration.json", bad);
    remove(path);
    r = t_cls("resample %s -o %s/bad.cls.exr", bad, tmp);
    CHECK(r.status == 1 && strstr(r.err, "cls calibrate"));
    snprintf(path, sizeof path, "%s/bad.cls.exr", tmp);
    CHECK(!t_exists(path));
    t_run_free(&r);
    /* a target view without the target: skipped with a warning */
    snprintf(path, sizeof path, "%s/target/t001.png", bad);
    char flat[8192];
    snprintf(flat, sizeof flat, "%s/flat/flat01.png", bad);
    copy_file(flat, path);
    r = t_cls("calibrate %s -o %s/bad-cal.json", bad, tmp);
    CHECK(r.status == 0 && strstr(r.err, "t001.png") && strstr(r.err, "skipped"));
    t_run_free(&r);
    /* a missing lamp image: a clear error naming it, no output */
    snprintf(path, sizeof path, "%s/lamp/f0002_e1.png", bad);
    CHECK(remove(path) == 0);
    r = t_cls("resample %s --calibration %s/bad-cal.json -o %s/bad.cls.exr", bad, tmp, tmp);
    CHECK(r.status == 1 && strstr(r.err, "f0002_e1.png"));
    snprintf(path, sizeof path, "%s/bad.cls.exr", tmp);
    CHECK(!t_exists(path));
    t_run_free(&r);
    rm_rf(bad);

    /* too few views of the target, and a sphere with a gap: a set with 4 target poses and
     * 45-degree sphere steps */
    snprintf(bad, sizeof bad, "%s/cam-sparse", tmp);
    rm_rf(bad);
    r = t_cls("synth camera disk -o %s --cap-step 10 --sphere-step 45 --target-poses 4", bad);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("calibrate %s", bad);
    CHECK(r.status == 1 && strstr(r.err, "need at least 6"));
    snprintf(path, sizeof path, "%s/calibration.json", bad);
    CHECK(!t_exists(path));
    t_run_free(&r);
    snprintf(path, sizeof path, "%s/calibration.json", set);
    r = t_cls("resample %s --calibration %s -o %s/sparse.cls.exr", bad, path, tmp);
    CHECK(r.status == 1 && strstr(r.err, "gap of") && strstr(r.err, "deg"));
    t_run_free(&r);
    rm_rf(bad);

    /* disk: E at 2, 5 and 10 box sizes within 3 % */
    snprintf(set, sizeof set, "%s/cam-disk", tmp);
    rm_rf(set);
    r = t_cls("synth camera disk -o %s --seed 7 %s", set, full ? "" : coarse);
    CHECK(r.status == 0);
    t_run_free(&r);
    check_calibration(set);
    snprintf(exr, sizeof exr, "%s/cam-disk.cls.exr", tmp);
    if (full) check_lightfield(set, "disk", exr, 0.02, 0.03, 0.03, 0.03, 0);
    else check_lightfield(set, "disk", exr, 0.05, 0.15, 0, 0, 0);
    return t_report("test_cli_camera");
}
