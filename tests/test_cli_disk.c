/* Acceptance on the Lambertian disk: synth rays -> resample -> verify against the exact
 * lamp; cls lamps --json lists the disk with its parameters. */
#include "cliutil.h"

int main(void) {
    const char *tmp = t_tmpdir();
    long n = t_asan() ? 200000 : 1000000;
    t_run_result r = t_cls("lamps --json");
    CHECK(r.status == 0);
    json_object *o = t_json(r.out), *lamps = NULL;
    CHECK(o && json_object_object_get_ex(o, "lamps", &lamps));
    int found = 0;
    for (size_t i = 0; lamps && i < json_object_array_length(lamps); i++) {
        json_object *l = json_object_array_get_idx(lamps, i), *name, *params, *bmin, *bmax;
        json_object_object_get_ex(l, "name", &name);
        if (strcmp(json_object_get_string(name), "disk") != 0) continue;
        found = 1;
        CHECK(json_object_object_get_ex(l, "params", &params));
        double rad = t_jnum(params, "radius_m"), lum = t_jnum(params, "luminance_cd_per_m2");
        CHECK(rad > 0 && lum > 0);
        CHECK_REL(t_jnum(l, "flux_lm"), CLS_PI * CLS_PI * rad * rad * lum, 1e-9);
        CHECK(json_object_object_get_ex(l, "box_min_m", &bmin) && json_object_object_get_ex(l, "box_max_m", &bmax));
        CHECK(json_object_array_length(bmin) == 3 && json_object_array_length(bmax) == 3);
    }
    CHECK(found);
    json_object_put(o);
    t_run_free(&r);

    r = t_cls("synth rays disk -n %ld --seed 3 -o %s/d.tm25ray", n, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("resample %s/d.tm25ray -o %s/d.cls.exr --json", tmp, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    printf("resample: %s", r.out);
    CHECK_NEAR(t_jnum(o, "flux_conservation_ratio"), 1.0, 1e-4);
    CHECK(t_jnum(o, "coverage") >= 0.99 && t_jnum(o, "coverage") <= 1.0);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("verify %s/d.cls.exr --against lamp:disk --json", tmp, tmp);
    CHECK(r.status == 0);
    printf("verify: %s", r.out);
    o = t_json(r.out);
    CHECK(fabs(t_jnum(o, "flux_rel_error")) <= 0.01);
    json_object *planes = NULL;
    CHECK(o && json_object_object_get_ex(o, "planes", &planes) && json_object_array_length(planes) == 4);
    for (size_t i = 0; planes && i < json_object_array_length(planes); i++) {
        json_object *p = json_object_array_get_idx(planes, i);
        double boxes = t_jnum(p, "distance_boxes"), e = t_jnum(p, "rel_l2"), eps = t_jnum(p, "rel_l2_pointsource");
        printf("disk: %g box sizes: E_rel_l2 %.4f, point source %.4f\n", boxes, e, eps);
        if (boxes >= 2) CHECK_MSG(e <= (t_asan() ? 0.06 : 0.03), "E_rel_l2 %.4f at %g box sizes", e, boxes);
    }
    json_object_put(o);
    t_run_free(&r);
    return t_report("test_cli_disk");
}
