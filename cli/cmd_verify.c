/* cls verify: a canned source against a reference, as docs/VERIFY.md describes. */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

json_object *cli_verify_json(const cls_verify_result *r, cls_quantity q) {
    json_object *o = json_object_new_object();
    const char *fu = cls_quantity_flux_unit(q);
    cli_json_add_unit(o, "flux", fu, r->flux);
    cli_json_add_unit(o, "flux_ref", fu, r->flux_ref);
    json_object_object_add(o, "flux_rel_error", cli_json_num(r->flux_rel_err));
    json_object_object_add(o, "farfield_rel_l2", cli_json_num(r->farfield_rel_l2));
    if (isfinite(r->farfield_noise_rel_l2)) {
        json_object_object_add(o, "farfield_noise_rel_l2", cli_json_num(r->farfield_noise_rel_l2));
        json_object_object_add(o, "farfield_true_rel_l2", cli_json_num(r->farfield_true));
    }
    json_object_object_add(o, "reference_rel_error", cli_json_num(r->ref_error));
    json_object_object_add(o, "values", json_object_new_string(r->sub >= 1 ? "cell means" : "point values"));
    json_object_object_add(o, "points_per_cell", json_object_new_int(r->sub >= 1 ? r->sub * r->sub : 1));
    json_object *a = json_object_new_array();
    for (int i = 0; i < r->nplanes; i++) {
        const cls_verify_plane *p = &r->planes[i];
        json_object *q = json_object_new_object();
        /* the plane's illuminance (irradiance) errors: relative L2 norms, fractions */
        if (isfinite(p->boxes)) json_object_object_add(q, "distance_boxes", cli_json_num(p->boxes));
        json_object_object_add(q, "z_m", cli_json_num(p->z_m));
        json_object_object_add(q, "size_m", cli_json_num(p->size_m));
        json_object_object_add(q, "rel_l2", cli_json_num(p->E_rel_l2));
        json_object_object_add(q, "rel_l2_pointsource", cli_json_num(p->E_rel_l2_ps));
        if (isfinite(p->quad_rel)) json_object_object_add(q, "quadrature_rel_l2", cli_json_num(p->quad_rel));
        if (isfinite(p->noise_rel_l2)) {
            json_object_object_add(q, "noise_rel_l2", cli_json_num(p->noise_rel_l2));
            json_object_object_add(q, "true_rel_l2", cli_json_num(p->E_true));
            json_object_object_add(q, "true_rel_l2_upper95", cli_json_num(p->E_true_hi));
            json_object_object_add(q, "true_rel_l2_pointsource", cli_json_num(p->E_true_ps));
        }
        if (isfinite(p->raw_rel_l2)) {
            json_object_object_add(q, "rel_l2_raw", cli_json_num(p->raw_rel_l2));
            json_object_object_add(q, "true_rel_l2_raw", cli_json_num(p->raw_true));
        }
        json_object_array_add(a, q);
    }
    json_object_object_add(o, "planes", a);
    return o;
}

/* The verdict: every judged figure against its tolerance (fractions). A far-field file is the
 * reference of the far field only: on the planes its point source stands in, and the planes
 * are shown, not judged. Against rays the noise-free (true) errors are judged. */
typedef struct verdict_t {
    double tol_flux, tol_ff, tol_plane;
    int pass, judged_planes;
    double ff, worst_plane;
    int worst_i;
    char failed[256];
} verdict_t;

static void verdict_of(const cls_verify_result *r, cls_source_kind ref, verdict_t *v) {
    v->pass = 1;
    v->failed[0] = 0;
    size_t n = 0;
    if (!(fabs(r->flux_rel_err) <= v->tol_flux)) { v->pass = 0; n += (size_t)snprintf(v->failed + n, sizeof v->failed - n, "flux "); }
    v->ff = isfinite(r->farfield_true) ? r->farfield_true : r->farfield_rel_l2;
    if (!(v->ff <= v->tol_ff)) { v->pass = 0; n += (size_t)snprintf(v->failed + n, sizeof v->failed - n, "far-field "); }
    v->judged_planes = ref != CLS_SRC_FARFIELD;
    v->worst_plane = -1;
    v->worst_i = -1;
    if (v->judged_planes)
        for (int i = 0; i < r->nplanes; i++) {
            double e = ref == CLS_SRC_TM25 ? r->planes[i].E_true : r->planes[i].E_rel_l2;
            if (!(e <= v->worst_plane)) { v->worst_plane = e; v->worst_i = i; }
        }
    if (v->judged_planes && v->worst_i >= 0 && !(v->worst_plane <= v->tol_plane)) {
        v->pass = 0;
        snprintf(v->failed + n, sizeof v->failed - n, "planes ");
    }
    size_t l = strlen(v->failed);
    if (l) v->failed[l - 1] = 0;
}

static void print_verdict(const cls_verify_result *r, cls_source_kind ref, const verdict_t *v) {
    printf("verdict: %s — flux %.3f %% %s %.3g %%, far field %.3f %%%s %s %.3g %%", v->pass ? "PASS" : "FAIL",
           100 * fabs(r->flux_rel_err), fabs(r->flux_rel_err) <= v->tol_flux ? "<=" : ">", 100 * v->tol_flux, 100 * v->ff,
           isfinite(r->farfield_true) ? " (true)" : "", v->ff <= v->tol_ff ? "<=" : ">", 100 * v->tol_ff);
    if (v->judged_planes && v->worst_i >= 0)
        printf(", planes at most %.3f %%%s (z = %.4g m) %s %.3g %%", 100 * v->worst_plane, ref == CLS_SRC_TM25 ? " (true)" : "",
               r->planes[v->worst_i].z_m, v->worst_plane <= v->tol_plane ? "<=" : ">", 100 * v->tol_plane);
    else if (!v->judged_planes)
        printf(", planes not judged (a far-field file is no near-field reference)");
    printf("\n");
}

static json_object *verdict_json(const verdict_t *v) {
    json_object *o = json_object_new_object();
    json_object_object_add(o, "pass", json_object_new_boolean(v->pass));
    json_object_object_add(o, "failed", json_object_new_string(v->failed));
    json_object_object_add(o, "tol_flux_rel", cli_json_num(v->tol_flux));
    json_object_object_add(o, "tol_farfield_rel", cli_json_num(v->tol_ff));
    json_object_object_add(o, "tol_planes_rel", cli_json_num(v->tol_plane));
    json_object_object_add(o, "planes_judged", json_object_new_boolean(v->judged_planes));
    return o;
}

static void verify_help(FILE *f) {
    fprintf(f,
            "usage: cls verify F.cls.exr --against REF [--res N] [--plane z=D[:S]]... [--point | --cell-points K]\n"
            "                  [--split-half] [--tol FLUX,FARFIELD,PLANES] [--json]\n"
            "\n"
            "Compares a canned light source with a reference: REF is lamp:NAME (exact synthetic\n"
            "lamp), a TM-25 ray file (its rays binned on each plane; Poisson noise reported), or\n"
            "an IES / EULUMDAT file (its far field, and on the planes a point source).\n"
            "Receiver planes z = box top + 1, 2, 5, 10 box sizes (largest box edge), squares of\n"
            "side box + 2 D tan 60 deg, N x N cells (default %d). Also flux and the far field\n"
            "I(C, gamma) on a 5 x 5 degree grid. Errors are relative L2 norms; the point-source\n"
            "baseline puts the reference's far-field intensity at the origin.\n"
            "Both sides are cell means: rays binned, everything else integrated over each cell\n"
            "with K x K points (default: K = 256 / N within 2..8; the estimated quadrature error\n"
            "is printed). Against rays the true error sqrt(E_rel_l2^2 - noise^2) is printed too.\n"
            "  --plane z=D[:S]  a receiver plane at z = D, square of side S (default: the rule\n"
            "                   above with D - box top); up to 8, replacing the default planes\n"
            "  --point          values at the cell centres instead of cell means\n"
            "  --cell-points K  K x K points per cell (1..16)\n"
            "  --split-half     REF is the ray file F was built from with `cls resample --half\n"
            "                   even`: F is judged against its odd rays, and so are the even rays\n"
            "                   binned (raw) and the point source; true errors subtract the odd\n"
            "                   rays' noise (docs/VERIFY.md)\n"
            "  --tol F,G,P      tolerances in %% for the verdict line: flux, far field, planes\n"
            "                   (default 0.5,2,3); against rays the noise-free (true) errors are\n"
            "                   judged; against a far-field file the planes are not (it is the\n"
            "                   reference of the far field only: on the planes its point source\n"
            "                   stands in, which is wrong near the lamp). The exit status is 0\n"
            "                   either way: read the verdict (or JSON's verdict.pass)\n"
            "  --json           one JSON object (docs/CLI.md): flux_lm, flux_ref_lm, flux_rel_error,\n"
            "                   farfield_rel_l2 (against rays also farfield_noise_rel_l2,\n"
            "                   farfield_true_rel_l2), verdict, values, planes[{z_m, size_m,\n"
            "                   rel_l2, rel_l2_pointsource, quadrature_rel_l2, and against rays\n"
            "                   noise_rel_l2, true_rel_l2, true_rel_l2_upper95,\n"
            "                   true_rel_l2_pointsource, with --split-half rel_l2_raw,\n"
            "                   true_rel_l2_raw}]; errors are fractions\n",
            CLS_VERIFY_RES);
}

static void pct(double v) {
    if (isfinite(v)) printf(" %11.3f%%", 100 * v);
    else printf(" %12s", "-");
}

/* One --plane z=D[:S] into vo (the nz-th); 0, or the exit status of the usage error printed. */
static int add_plane(cls_verify_opts *vo, int *nz, const char *v) {
    char zb[64];
    const char *colon = strchr(v, ':');
    double z = NAN, S = 0;
    if (strncmp(v, "z=", 2) || (colon && colon - v - 2 >= (long)sizeof zb))
        return cli_usage_error("verify", "--plane wants z=D or z=D:S (e.g. z=13mm:60mm), not '%s'", v);
    snprintf(zb, sizeof zb, "%.*s", colon ? (int)(colon - v - 2) : (int)strlen(v + 2), v + 2);
    if (!cli_parse_length(zb, &z) || !(z > 0) || (colon && (!cli_parse_length(colon + 1, &S) || !(S > 0))))
        return cli_usage_error("verify", "--plane wants z=D or z=D:S with positive lengths, not '%s'", v);
    if (*nz == CLS_VERIFY_MAX_PLANES) return cli_usage_error("verify", "at most %d planes", CLS_VERIFY_MAX_PLANES);
    vo->z[*nz] = z;
    vo->size[*nz] = S;
    (*nz)++;
    return 0;
}

/* The verification as text: flux, far field, then a row per plane. */
static void print_report(const cls_verify_result *r, const cls_verify_opts *vo, cls_quantity q, cls_source_kind ref, int split,
                         double flux_odd) {
    int rays = ref == CLS_SRC_TM25;
    const char *unit = cls_quantity_flux_unit(q);
    if (split)
        printf("flux %.6g %s; the even rays it was built from %.6g %s: relative error %+.4f %% (odd rays %.6g %s)\n",
               r->flux, unit, r->flux_ref, unit, 100 * r->flux_rel_err, flux_odd, unit);
    else
        printf("flux %.6g %s, reference %.6g %s: relative error %+.4f %%\n", r->flux, unit, r->flux_ref, unit, 100 * r->flux_rel_err);
    printf("far field I(C,gamma) 5x5 deg: relative L2 %.4f %%", 100 * r->farfield_rel_l2);
    if (isfinite(r->farfield_noise_rel_l2))
        printf(" (ray noise %.4f %%, true %.4f %%)", 100 * r->farfield_noise_rel_l2, 100 * r->farfield_true);
    printf("\n");
    if (ref == CLS_SRC_FARFIELD)
        printf("the reference is a far-field file: the reference of the far field only. On the planes its point\n"
               "source stands in (the pointsource column is it against itself, 0 by construction), which is\n"
               "wrong near the lamp: the plane errors are shown, not judged\n");
    if (r->sub >= 1)
        printf("planes: %d x %d cell means (rays binned; the canned source%s %d x %d points per cell)\n", vo->res, vo->res,
               rays ? "" : " and the reference", r->sub, r->sub);
    else
        printf("planes: %d x %d point values at cell centres (rays binned: cell means)\n", vo->res, vo->res);
    printf("%8s %10s %10s %12s %12s", "boxes", "z [m]", "size [m]", "E_rel_l2", "pointsource");
    if (rays) printf(" %12s %12s %12s %12s", "ray noise", "true", "true<=(95%)", "true_ps");
    if (split) printf(" %12s", "raw_true");
    if (r->sub > 1) printf(" %12s", "quadrature");
    printf("\n");
    for (int i = 0; i < r->nplanes; i++) {
        const cls_verify_plane *p = &r->planes[i];
        if (isfinite(p->boxes)) printf("%8g", p->boxes);
        else printf("%8s", "-");
        printf(" %10.4g %10.4g", p->z_m, p->size_m);
        pct(p->E_rel_l2);
        pct(p->E_rel_l2_ps);
        if (rays) { pct(p->noise_rel_l2); pct(p->E_true); pct(p->E_true_hi); pct(p->E_true_ps); }
        if (split) pct(p->raw_true);
        if (r->sub > 1) pct(p->quad_rel);
        printf("\n");
    }
    if (rays)
        printf("true = sqrt(E_rel_l2^2 - noise^2): the error left when the reference rays' Poisson noise is taken out,\n"
               "with its one-sided 95 %% upper bound (the noise's own scatter)%s\n",
               split ? "; raw: the even rays binned, their own noise kept" : "");
    if (isfinite(r->ref_error)) printf("stated relative error of the reference illuminance: %.3g %%\n", 100 * r->ref_error);
}

int cmd_verify(int argc, char **argv) {
    const char *in = NULL, *against = NULL;
    int json = 0, split = 0;
    verdict_t vd = {0.005, 0.02, 0.03, 0, 0, 0, 0, 0, ""};
    cls_verify_opts vo;
    cls_verify_opts_default(&vo);
    int nz = 0;
    enum { O_HELP, O_JSON, O_SPLIT, O_POINT, O_AGAINST, O_RES, O_CELLPTS, O_PLANE, O_TOL };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0},      [O_JSON] = {"json", 0, 0},
                                   [O_SPLIT] = {"split-half", 0, 0}, [O_POINT] = {"point", 0, 0},
                                   [O_AGAINST] = {"against", 0, 1},  [O_RES] = {"res", 0, 1},
                                   [O_CELLPTS] = {"cell-points", 0, 1}, [O_PLANE] = {"plane", 0, 1},
                                   [O_TOL] = {"tol", 0, 1},          {NULL, 0, 0}};
    cli_args a;
    int rc = cli_args_init(&a, "verify", opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&a)) != CLI_ARGS_END;) {
        const char *v = a.value;
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_HELP) { verify_help(stdout); cli_args_free(&a); return 0; }
        else if (o == O_JSON) json = 1;
        else if (o == O_SPLIT) split = 1;
        else if (o == O_POINT) vo.sub = 0;
        else if (o == O_AGAINST) against = v;
        else if (o == O_RES) {
            long res;
            if (!cli_parse_int(v, 4, 1024, &res)) rc = cli_usage_error("verify", "--res wants an integer in 4..1024, not '%s'", v);
            else vo.res = (int)res;
        } else if (o == O_CELLPTS) {
            long k;
            if (!cli_parse_int(v, 1, 16, &k)) rc = cli_usage_error("verify", "--cell-points wants an integer in 1..16, not '%s'", v);
            else vo.sub = (int)k;
        } else if (o == O_PLANE)
            rc = add_plane(&vo, &nz, v);
        else if (o == O_TOL) {
            double t[3];
            char extra;
            if (sscanf(v, "%lf,%lf,%lf%c", &t[0], &t[1], &t[2], &extra) != 3 || !(t[0] > 0 && t[1] > 0 && t[2] > 0) ||
                !isfinite(t[0] + t[1] + t[2]))
                rc = cli_usage_error("verify", "--tol wants three positive percentages FLUX,FARFIELD,PLANES (e.g. 0.5,2,3), not '%s'", v);
            else { vd.tol_flux = t[0] / 100; vd.tol_ff = t[1] / 100; vd.tol_plane = t[2] / 100; }
        }
    }
    if (!rc && a.npos > 1) rc = cli_usage_error("verify", "one input only ('%s' is extra)", a.pos[1]);
    if (!rc && a.npos == 1) in = a.pos[0];
    cli_args_free(&a);
    if (rc) return rc;
    if (!in || !against) return cli_usage_error("verify", "needs F.cls.exr and --against REF");
    if (nz) vo.nplanes = nz;
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) { cli_err("out of memory"); return 3; }
    cls_source src, ref, raw;
    memset(&ref, 0, sizeof ref);
    memset(&raw, 0, sizeof raw);
    cls_status st = cls_source_open(&src, ctx, in);
    if (!st && src.kind != CLS_SRC_CANNED) st = cls_error(ctx, CLS_ERR_INPUT, in, 0, "not a canned light source — verify takes a .cls.exr");
    if (!st) st = cls_source_open(&ref, ctx, against);
    if (!st && ref.kind == CLS_SRC_CANNED) st = cls_error(ctx, CLS_ERR_USAGE, against, 0, "the reference must be lamp:NAME, a TM-25 file or an IES / EULUMDAT file");
    if (!st && split && ref.kind != CLS_SRC_TM25)
        st = cls_error(ctx, CLS_ERR_USAGE, against, 0, "--split-half needs the TM-25 ray file the canned source was built from");
    double flux_odd = NAN;
    if (!st && split) {
        st = cls_source_open(&raw, ctx, against);
        if (!st) st = cls_source_half(&raw, ctx, 0, &vo.flux_in);
        if (!st) st = cls_source_half(&ref, ctx, 1, &flux_odd);
        if (!st) {
            vo.raw = &raw;
            double f, whole = vo.flux_in + flux_odd;
            st = cls_lf_total_flux(&f, ctx, src.lf);
            if (!st && fabs(f - whole) < fabs(f - vo.flux_in))
                cls_warn(ctx, in, 0, "its flux %.6g is nearer all the rays' %.6g than the even half's %.6g: was it built "
                         "with `cls resample --half even`? Built from all rays, the odd half is no held-out judge", f, whole, vo.flux_in);
        }
    }
    cls_verify_result r;
    vo.progress_fn = cli_progress;
    vo.progress_user = "verify";
    if (!st) st = cls_verify_run(ctx, src.lf, &ref, &vo, &r);
    rc = 0;
    if (st) rc = cli_fail(ctx, st);
    else {
        cli_print_warnings(ctx);
        verdict_of(&r, ref.kind, &vd);
        if (json) {
            json_object *j = cli_verify_json(&r, src.quantity);
            json_object_object_add(j, "verdict", verdict_json(&vd));
            json_object_object_add(j, "reference_scope", json_object_new_string(ref.kind == CLS_SRC_FARFIELD ? "far field only" : "near and far field"));
            if (split) {
                json_object_object_add(j, "split_half", json_object_new_boolean(1));
                cli_json_add_unit(j, "flux_odd", cls_quantity_flux_unit(src.quantity), flux_odd);
            }
            cli_print_json(j);
        } else {
            print_report(&r, &vo, src.quantity, ref.kind, split, flux_odd);
            print_verdict(&r, ref.kind, &vd);
        }
    }
    cls_source_close(&src);
    cls_source_close(&ref);
    cls_source_close(&raw);
    cls_ctx_free(ctx);
    return rc;
}
