/* Far-field files as light sources: `cls render F.ies` is the point source (E = I cos / d^2
 * checked at the centre), and `cls resample F.ies` builds the documented luminous-opening
 * approximation, whose flux and far field match the file's and whose illuminance tends to
 * the point source's far away. */
#include "cliutil.h"

int main(void) {
    const char *corpus = t_corpus();
    if (!corpus) { printf("corpus not found (set CLS_CORPUS_DIR): skipped\n"); return 77; }
    char f[4096];
    snprintf(f, sizeof f, "%s/ies/babylonjs-assets/BEGA_11719.ies", corpus);
    if (!t_exists(f)) { printf("%s absent: skipped\n", f); return 77; }
    const char *tmp = t_tmpdir();
    /* point source: the centre cell of an odd grid lies on the axis */
    t_run_result r = t_cls("render '%s' --plane z=3 --size 1 --res 3 --point -o %s/bega.csv --json", f, tmp);
    CHECK(r.status == 0);
    t_run_free(&r);
    char csv[1024];
    snprintf(csv, sizeof csv, "%s/bega.csv", tmp);
    char *text = t_slurp(csv);
    CHECK(strncmp(text, "x_m,y_m,E\n", 10) == 0);
    /* row 5 of 9 (index 4) is the centre cell */
    char *line = text;
    for (int i = 0; i < 5 && line; i++) { line = strchr(line, '\n'); if (line) line++; }
    double x = NAN, y = NAN, E = NAN;
    CHECK(line && sscanf(line, "%lf,%lf,%lf", &x, &y, &E) == 3);
    /* BEGA_11719: I(gamma 0) = 1985.8 cd (the file's first value, multiplier 1) */
    r = t_cls("info '%s' --json", f);
    json_object *o = t_json(r.out);
    double flux = t_jnum(o, "flux_lm"), maxcd = t_jnum(o, "max_cd");
    json_object_put(o);
    t_run_free(&r);
    printf("point source: E(0,0,3 m) = %.6g lx; I max %.6g cd; table flux %.6g lm\n", E, maxcd, flux);
    CHECK_NEAR(x, 0, 1e-12);
    CHECK_NEAR(y, 0, 1e-12);
    CHECK_REL(E, 1985.8 / 9.0, 1e-6);
    free(text);
    /* the default: cell means (8 x 8 points a cell at 3 cells); the centre cell's mean is below
     * the peak at its centre (I falls off gamma 0, and so does cos^3) */
    r = t_cls("render '%s' --plane z=3 --size 1 --res 3 -o %s/bega_mean.csv --json", f, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    const char *vals = o ? json_object_get_string(json_object_object_get(o, "values")) : NULL;
    CHECK(vals && !strcmp(vals, "cell means") && t_jnum(o, "points_per_cell") == 64);
    json_object_put(o);
    t_run_free(&r);
    snprintf(csv, sizeof csv, "%s/bega_mean.csv", tmp);
    text = t_slurp(csv);
    line = text;
    for (int i = 0; i < 5 && line; i++) { line = strchr(line, '\n'); if (line) line++; }
    double Em = NAN;
    CHECK(line && sscanf(line, "%lf,%lf,%lf", &x, &y, &Em) == 3);
    printf("centre cell: mean %.6g lx, centre value %.6g lx\n", Em, E);
    CHECK_NEAR(x, 0, 1e-12);
    CHECK(Em < E && Em > 0.9 * E);
    free(text);

    long n = t_asan() ? 100000 : 400000;
    r = t_cls("resample '%s' --rays %ld -o %s/bega.cls.exr --json", f, n, tmp);
    CHECK(r.status == 0);
    o = t_json(r.out);
    json_object *bmin = NULL, *bmax = NULL;
    CHECK(json_object_object_get_ex(o, "box_min_m", &bmin) && json_object_object_get_ex(o, "box_max_m", &bmax));
    if (bmin && bmax) {
        /* a round opening of 80 mm: the default box is the cube about it, plus 1 % */
        double wx = json_object_get_double(json_object_array_get_idx(bmax, 0)) - json_object_get_double(json_object_array_get_idx(bmin, 0));
        printf("box edge %.5f m\n", wx);
        CHECK(wx > 0.079 && wx < 0.083);
    }
    json_object_put(o);
    t_run_free(&r);
    r = t_cls("verify %s/bega.cls.exr --against '%s' --json", tmp, f);
    CHECK(r.status == 0);
    printf("verify: %s", r.out);
    o = t_json(r.out);
    CHECK(fabs(t_jnum(o, "flux_rel_error")) <= 0.01);
    /* noise-limited: 4e5 rays give 6.4 %, the sanitizer build's 1e5 about 10.5 % */
    CHECK(t_jnum(o, "farfield_rel_l2") <= (t_asan() ? 0.15 : 0.10));
    json_object *planes = NULL;
    if (o && json_object_object_get_ex(o, "planes", &planes)) {
        double e10 = t_jnum(json_object_array_get_idx(planes, 3), "rel_l2");
        double e1 = t_jnum(json_object_array_get_idx(planes, 0), "rel_l2");
        printf("opening vs point source: %.4f at 1 box size, %.4f at 10\n", e1, e10);
        CHECK(e10 < e1);   /* the near field differs from a point, the far field approaches it */
        CHECK(e10 <= (t_asan() ? 0.10 : 0.08));
    }
    json_object_put(o);
    t_run_free(&r);
    return t_report("test_cli_farfield");
}
