/* The command's scene path: cls render SCENE (CPU) to EXR and PNG, cls compare of two
 * renders, and the errors: a broken scene names file:line, images of different sizes are
 * refused, outputs are never left half-written; receiver-plane images of different widths,
 * planes or kinds are refused, and --resample compares them on the common region. */
#include "cliutil.h"

int main(void) {
    const char *tmp = t_tmpdir();
    char scene[1024];
    snprintf(scene, sizeof scene, "%s", CLS_EXAMPLES "/floor-wall-near.scene");
    t_run_result r = t_cls("synth rays parabolic -n 200000 -o %s/r.tm25ray", tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("resample %s/r.tm25ray -o %s/r.cls.exr", tmp, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("render %s --light %s/r.cls.exr --pixels 48x36 -o %s/a.exr --json", scene, tmp, tmp);
    CHECK(r.status == 0);
    json_object *o = t_json(r.out);
    CHECK(t_jnum(o, "width_px") == 48 && t_jnum(o, "height_px") == 36 && t_jnum(o, "luminance_max_cd_per_m2") > 0);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("render %s --light lamp:parabolic --pixels 48x36 --sub 1 -o %s/b.exr", scene, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("render %s --light %s/r.cls.exr --pixels 48x36 --false-colour -o %s/a.png", scene, tmp, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("compare %s/a.exr %s/b.exr --json", tmp, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    double rel = t_jnum(o, "rel_l2");
    printf("canned (2e5 rays) vs exact at 48x36: rel_l2 %.4f over %g pixels\n", rel, t_jnum(o, "pixels"));
    CHECK(rel > 0 && rel < 0.15);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("compare %s/a.exr %s/a.exr --json", tmp, tmp);
    o = t_json(r.out);
    CHECK(t_jnum(o, "rel_l2") == 0);
    json_object_put(o);
    t_run_free(&r);

    /* errors */
    char bad[1024];
    snprintf(bad, sizeof bad, "%s/bad.scene", tmp);
    FILE *f = fopen(bad, "w");
    fputs("camera eye 0 -1 1 look 0 0 0 up 0 0 1 fov 45 res 32 24\nquad origin 0 0 0 edge1 1 0 0 edge2 0 x 0 reflectance 0.5\nlight lamp:disk\n", f);
    fclose(f);
    r = t_cls("render %s -o %s/bad.exr", bad, tmp);
    CHECK(r.status == 1 && strstr(r.err, "bad.scene:2"));
    char badout[1024];
    snprintf(badout, sizeof badout, "%s/bad.exr", tmp);
    CHECK(!t_exists(badout));
    t_run_free(&r);
    r = t_cls("render %s --light %s/r.cls.exr --pixels 20x10 -o %s/c.exr", scene, tmp, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("compare %s/a.exr %s/c.exr", tmp, tmp);
    CHECK(r.status == 1 && strstr(r.err, "c.exr"));
    t_run_free(&r);
    r = t_cls("compare %s/a.exr %s/missing.exr", tmp, tmp);
    CHECK(r.status == 1 && strstr(r.err, "missing.exr"));
    t_run_free(&r);
    r = t_cls("render %s --light %s/r.cls.exr -o %s/x.jpg", scene, tmp, tmp);
    CHECK(r.status == 2);
    t_run_free(&r);

    /* receiver planes: their headers state plane, width and unit; the default widths of a
       canned source and an exact lamp differ, and comparing them pixel by pixel compared
       different places */
    r = t_cls("render %s/r.cls.exr --plane z=0.3 --res 64 -o %s/pc.exr", tmp, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("render lamp:parabolic --plane z=0.3 --res 64 -o %s/pl.exr", tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("compare %s/pc.exr %s/pl.exr", tmp, tmp);
    CHECK_MSG(r.status == 1 && strstr(r.err, "m wide") && strstr(r.err, "--resample"), "%s", r.err);
    printf("mismatched widths: %s", r.err);
    t_run_free(&r);
    r = t_cls("compare %s/pc.exr %s/pl.exr --resample --json", tmp, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    double rel_resampled = t_jnum(o, "rel_l2"), ext = t_jnum(o, "extent_m");
    CHECK(json_object_get_boolean(json_object_object_get(o, "resampled")));
    json_object_put(o);
    t_run_free(&r);
    /* the same width from the start: close to the resampled figure */
    r = t_cls("render lamp:parabolic --plane z=0.3 --res 64 --size %.17g -o %s/pl2.exr", ext, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("render %s/r.cls.exr --plane z=0.3 --res 64 --size %.17g -o %s/pc2.exr", tmp, ext, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("compare %s/pc2.exr %s/pl2.exr --json", tmp, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    double rel_same = t_jnum(o, "rel_l2");
    CHECK(!json_object_get_boolean(json_object_object_get(o, "resampled")));
    json_object_put(o);
    t_run_free(&r);
    printf("plane z = 0.3 m, common width %.4g m: rel_l2 %.4f resampled, %.4f rendered at one width\n", ext, rel_resampled, rel_same);
    /* resampling interpolates between the wider image's pixel centres: on 64 cells of a
       reflector's beam that adds about as much again as the two sources differ */
    CHECK(rel_same > 0 && rel_same < 0.1 && rel_resampled >= 0.5 * rel_same && rel_resampled < 3 * rel_same + 0.02);
    /* another plane, or a plane against a scene render: refused even with --resample */
    r = t_cls("render lamp:parabolic --plane z=0.4 --res 64 -o %s/pz.exr", tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("compare %s/pc.exr %s/pz.exr --resample", tmp, tmp);
    CHECK_MSG(r.status == 1 && strstr(r.err, "z = 0.4"), "%s", r.err);
    t_run_free(&r);
    r = t_cls("compare %s/pc.exr %s/a.exr --resample", tmp, tmp);
    CHECK_MSG(r.status == 1 && strstr(r.err, "no receiver plane"), "%s", r.err);
    t_run_free(&r);
    return t_report("test_cli_render");
}
