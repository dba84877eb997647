/* Acceptance on the parabolic-mirror lamp: the canned light source beats the point source
 * by at least 5x at 1 and 2 box sizes; flux within 1 %. */
#include "cliutil.h"

int main(void) {
    const char *tmp = t_tmpdir();
    long n = t_asan() ? 200000 : 1000000;
    t_run_result r = t_cls("synth rays parabolic -n %ld --seed 5 -o %s/p.tm25ray", n, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("resample %s/p.tm25ray -o %s/p.cls.exr --json", tmp, tmp);
    CHECK(r.status == 0);
    printf("resample: %s", r.out);
    t_run_free(&r);
    r = t_cls("verify %s/p.cls.exr --against lamp:parabolic --json", tmp);
    CHECK(r.status == 0);
    printf("verify: %s", r.out);
    json_object *o = t_json(r.out), *planes = NULL;
    CHECK(fabs(t_jnum(o, "flux_rel_error")) <= 0.01);
    CHECK(o && json_object_object_get_ex(o, "planes", &planes));
    for (size_t i = 0; planes && i < json_object_array_length(planes); i++) {
        json_object *p = json_object_array_get_idx(planes, i);
        double boxes = t_jnum(p, "distance_boxes"), e = t_jnum(p, "rel_l2"), eps = t_jnum(p, "rel_l2_pointsource");
        printf("parabolic: %g box sizes: E_rel_l2 %.4f, point source %.4f, ratio %.1f\n", boxes, e, eps, eps / e);
        if (boxes <= 2) CHECK_MSG(5 * e <= eps, "not 5x better at %g box sizes: %.4f vs %.4f", boxes, e, eps);
    }
    json_object_put(o);
    t_run_free(&r);

    /* the nearest-node deposit: flux still exactly conserved, still 5x better */
    r = t_cls("resample %s/p.tm25ray --deposit nearest -o %s/pn.cls.exr --json", tmp, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    CHECK_NEAR(t_jnum(o, "flux_conservation_ratio"), 1.0, 1e-4);
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("verify %s/pn.cls.exr --against lamp:parabolic --json", tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    planes = NULL;
    CHECK(o && json_object_object_get_ex(o, "planes", &planes));
    for (size_t i = 0; planes && i < json_object_array_length(planes); i++) {
        json_object *p = json_object_array_get_idx(planes, i);
        double boxes = t_jnum(p, "distance_boxes"), e = t_jnum(p, "rel_l2"), eps = t_jnum(p, "rel_l2_pointsource");
        printf("parabolic, nearest deposit: %g box sizes: E_rel_l2 %.4f, point source %.4f\n", boxes, e, eps);
        if (boxes <= 2) CHECK_MSG(5 * e <= eps, "nearest deposit: not 5x better at %g box sizes", boxes);
    }
    json_object_put(o);
    t_run_free(&r);
    return t_report("test_cli_parabolic");
}
