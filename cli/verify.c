/* Verification (docs/ARCHITECTURE.md §8): a canned light source against an exact lamp or against the
 * rays of a TM-25 file, with the point-source baseline; `cls verify`. */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

void cli_verify_plane_geometry(const cls_lightfield *lf, double boxes, cli_plane *pl, int res) {
    double bs = cls_box_size(lf->box);
    double d = boxes * bs;
    double ex = lf->box.max.x - lf->box.min.x, ey = lf->box.max.y - lf->box.min.y;
    pl->z_m = lf->box.max.z + d;
    pl->size_m = (ex > ey ? ex : ey) + 2 * d * tan(60 * CLS_PI / 180);
    pl->n = res;
    pl->sub = cli_plane_default_sub(res);
}

/* Point source at the lamp-frame origin with the reference's far-field intensity; cell
 * means from pl->sub x pl->sub points per cell (the centre when sub is 0). */
typedef struct { cli_source *ref; const double *ff; } ps_src;

static double pointsource_E(const void *user, cls_vec3 p, int m) {
    const ps_src *q = user;
    (void)m;
    double d = cls_v3_len(p);
    cls_vec3 w = cls_v3_scale(p, 1 / d);
    double I = q->ref->kind == SRC_LAMP       ? cls_lamp_intensity(q->ref->lamp, w)
               : q->ref->kind == SRC_FARFIELD ? cls_farfield_intensity(q->ref->ff, w)
                                              : cli_farfield_lookup(q->ff, w);
    return I * (p.z / d) / (d * d);
}

static void pointsource_plane(cli_source *ref, const double *ff, const cli_plane *pl, double *E) {
    size_t cells = (size_t)pl->n * pl->n;
    ps_src q = {ref, ff};
#pragma omp parallel for schedule(dynamic, 16)
    for (long c = 0; c < (long)cells; c++) {
        int i = (int)(c % pl->n), j = (int)(c / pl->n);
        E[c] = pl->sub < 1 ? pointsource_E(&q, cli_plane_point(pl, i, j), 0) : cli_cell_mean(pl, i, j, pl->sub, pointsource_E, &q);
    }
}

void cli_verify_opts_default(cli_verify_opts *o) {
    memset(o, 0, sizeof *o);
    o->res = CLI_VERIFY_RES;
    o->sub = -1;
    o->nplanes = 4;
    double b[4] = {1, 2, 5, 10};
    for (int i = 0; i < 4; i++) o->boxes[i] = b[i];
    o->flux_in = NAN;
}

static double true_error(double rel, double noise) {
    return isfinite(noise) ? sqrt(rel * rel > noise * noise ? rel * rel - noise * noise : 0) : NAN;
}

cls_status cli_verify_run(cls_ctx *ctx, cls_lightfield *lf, cli_source *ref, const cli_verify_opts *o,
                          cli_verify_result *out) {
    memset(out, 0, sizeof *out);
    int nplanes = o->nplanes > CLI_VERIFY_MAX_PLANES ? CLI_VERIFY_MAX_PLANES : o->nplanes;
    int res = o->res;
    out->sub = o->sub < 0 ? cli_plane_default_sub(res) : o->sub;
    if (lf->quantity != ref->quantity)
        return cls_error(ctx, CLS_ERR_INPUT, ref->spec, 0,
                         "the reference carries %s but the canned light source %s — compare like with like",
                         cls_quantity_name(ref->quantity), cls_quantity_name(lf->quantity));
    cls_status st = cls_lf_prepare(lf, ctx);
    if (st) return st;
    out->flux = cls_lf_flux(lf);
    out->ref_error = NAN;
    if (isfinite(o->flux_in)) {
        out->flux_ref = o->flux_in;
    } else if (ref->kind == SRC_LAMP) {
        out->flux_ref = cls_lamp_flux(ref->lamp);
        out->ref_error = cls_lamp_illuminance_rel_error(ref->lamp);
    } else if (ref->kind == SRC_TM25) {
        cls_tm25_summary s;
        st = cls_tm25_rewind(ref->tm25);
        if (!st) st = cls_tm25_scan(ref->tm25, &s);
        if (st) return st;
        out->flux_ref = ref->quantity == CLS_LUMINANCE ? s.flux_lm : s.flux_W;
    } else if (ref->kind == SRC_FARFIELD) {
        out->flux_ref = cls_farfield_flux(ref->ff);
    } else {
        st = cls_lf_prepare(ref->lf, ctx);
        if (st) return st;
        out->flux_ref = cls_lf_flux(ref->lf);
    }
    out->flux_rel_err = (out->flux - out->flux_ref) / out->flux_ref;

    size_t ffn = CLI_FF_NC * CLI_FF_NG;
    double *ff_ref = malloc(ffn * sizeof(double)), *ff_lf = malloc(ffn * sizeof(double)), *ff_ps = NULL;
    size_t cells = (size_t)res * res;
    double *E = malloc(cells * sizeof(double)), *Er = malloc(cells * sizeof(double));
    double *Ep = malloc(cells * sizeof(double)), *N2 = malloc(cells * sizeof(double));
    if (o->raw && !(ff_ps = malloc(ffn * sizeof(double)))) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    if (!ff_ref || !ff_lf || !E || !Er || !Ep || !N2) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    int avg = ref->kind == SRC_TM25;
    st = cli_source_farfield(ref, ctx, avg, ff_ref);
    /* split half: the point source from the building half's far field, independent of the
     * judging half's noise */
    if (!st && o->raw) st = cli_source_farfield(o->raw, ctx, 1, ff_ps);
    if (st) goto done;
    cli_source self = {.kind = SRC_CLS, .lf = lf, .quantity = lf->quantity, .box = lf->box, .spec = "light field"};
    st = cli_source_farfield(&self, ctx, avg, ff_lf);
    if (st) goto done;
    out->farfield_rel_l2 = cli_rel_l2(ff_lf, ff_ref, ffn);
    for (int i = 0; i < nplanes; i++) {
        cli_plane pl;
        cli_verify_plane_geometry(lf, o->boxes[i], &pl, res);
        if (o->z[i] > 0) {
            pl.z_m = o->z[i];
            pl.size_m = o->size[i] > 0 ? o->size[i] : cli_plane_default_size(lf->box, o->z[i]);
            if (o->z[i] <= lf->box.max.z) cls_warn(ctx, NULL, 0, "the plane z = %g m cuts the canned source's box (top at z = %g m)", o->z[i], lf->box.max.z);
        }
        pl.sub = out->sub;
        cli_verify_plane *vp = &out->planes[out->nplanes++];
        vp->boxes = o->z[i] > 0 ? NAN : o->boxes[i];
        vp->z_m = pl.z_m;
        vp->size_m = pl.size_m;
        st = cli_source_plane(&self, ctx, &pl, E, NULL, &vp->quad_rel);
        if (!st) st = cli_source_plane(ref, ctx, &pl, Er, N2, NULL);
        if (st) goto done;
        pointsource_plane(ref, ff_ps ? ff_ps : ff_ref, &pl, Ep);
        vp->E_rel_l2 = cli_rel_l2(E, Er, cells);
        vp->E_rel_l2_ps = cli_rel_l2(Ep, Er, cells);
        vp->noise_rel_l2 = vp->raw_rel_l2 = NAN;
        vp->E_true_hi = NAN;
        if (ref->kind == SRC_TM25) {
            /* D = sum (E - Er)^2 - sum N2 estimates sum (E - T)^2 for the rays' true mean T;
             * with Gaussian cell noise var D = 4 sum (E - T)^2 N2 + 2 sum N2^2 */
            double n2 = 0, r2 = 0, d2 = 0, var = 0;
            for (size_t c = 0; c < cells; c++) {
                double e = (E[c] - Er[c]) * (E[c] - Er[c]);
                n2 += N2[c];
                r2 += Er[c] * Er[c];
                d2 += e;
                var += 4 * (e > N2[c] ? e - N2[c] : 0) * N2[c] + 2 * N2[c] * N2[c];
            }
            vp->noise_rel_l2 = r2 > 0 ? sqrt(n2 / r2) : NAN;
            double hi = d2 - n2 + 1.6449 * sqrt(var);
            vp->E_true_hi = r2 > 0 ? sqrt(hi > 0 ? hi / r2 : 0) : NAN;
        }
        if (o->raw) {
            st = cli_source_plane(o->raw, ctx, &pl, E, NULL, NULL);
            if (st) goto done;
            vp->raw_rel_l2 = cli_rel_l2(E, Er, cells);
        }
        vp->E_true = true_error(vp->E_rel_l2, vp->noise_rel_l2);
        vp->E_true_ps = true_error(vp->E_rel_l2_ps, vp->noise_rel_l2);
        vp->raw_true = true_error(vp->raw_rel_l2, vp->noise_rel_l2);
    }
done:
    free(ff_ref); free(ff_lf); free(ff_ps); free(E); free(Er); free(Ep); free(N2);
    return st;
}

json_object *cli_verify_json(const cli_verify_result *r) {
    json_object *o = json_object_new_object();
    json_object_object_add(o, "flux", cli_json_num(r->flux));
    json_object_object_add(o, "flux_ref", cli_json_num(r->flux_ref));
    json_object_object_add(o, "flux_rel_err", cli_json_num(r->flux_rel_err));
    json_object_object_add(o, "farfield_rel_l2", cli_json_num(r->farfield_rel_l2));
    json_object_object_add(o, "reference_rel_error", cli_json_num(r->ref_error));
    json_object_object_add(o, "values", json_object_new_string(r->sub >= 1 ? "cell means" : "point values"));
    json_object_object_add(o, "points_per_cell", json_object_new_int(r->sub >= 1 ? r->sub * r->sub : 1));
    json_object *a = json_object_new_array();
    for (int i = 0; i < r->nplanes; i++) {
        const cli_verify_plane *p = &r->planes[i];
        json_object *q = json_object_new_object();
        if (isfinite(p->boxes)) json_object_object_add(q, "box_sizes", cli_json_num(p->boxes));
        json_object_object_add(q, "z_m", cli_json_num(p->z_m));
        json_object_object_add(q, "size_m", cli_json_num(p->size_m));
        json_object_object_add(q, "E_rel_l2", cli_json_num(p->E_rel_l2));
        json_object_object_add(q, "E_rel_l2_pointsource", cli_json_num(p->E_rel_l2_ps));
        if (isfinite(p->quad_rel)) json_object_object_add(q, "quadrature_rel_l2", cli_json_num(p->quad_rel));
        if (isfinite(p->noise_rel_l2)) {
            json_object_object_add(q, "noise_rel_l2", cli_json_num(p->noise_rel_l2));
            json_object_object_add(q, "E_true_rel_l2", cli_json_num(p->E_true));
            json_object_object_add(q, "E_true_rel_l2_upper95", cli_json_num(p->E_true_hi));
            json_object_object_add(q, "E_true_rel_l2_pointsource", cli_json_num(p->E_true_ps));
        }
        if (isfinite(p->raw_rel_l2)) {
            json_object_object_add(q, "E_rel_l2_raw", cli_json_num(p->raw_rel_l2));
            json_object_object_add(q, "E_true_rel_l2_raw", cli_json_num(p->raw_true));
        }
        json_object_array_add(a, q);
    }
    json_object_object_add(o, "planes", a);
    return o;
}

static void verify_help(FILE *f) {
    fprintf(f,
            "usage: cls verify F.cls.exr --against REF [--res N] [--plane z=D[:S]]... [--point | --cell-points K]\n"
            "                  [--split-half] [--json]\n"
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
            "  --json           one JSON object: flux_rel_err, farfield_rel_l2, values, planes[{z_m,\n"
            "                   E_rel_l2, E_rel_l2_pointsource, quadrature_rel_l2, and against rays\n"
            "                   noise_rel_l2, E_true_rel_l2, E_true_rel_l2_upper95,\n"
            "                   E_true_rel_l2_pointsource, with\n"
            "                   --split-half E_rel_l2_raw, E_true_rel_l2_raw}]\n",
            CLI_VERIFY_RES);
}

static void pct(double v) {
    if (isfinite(v)) printf(" %11.3f%%", 100 * v);
    else printf(" %12s", "-");
}

/* One --plane z=D[:S] into vo (the nz-th); 0, or the exit status of the usage error printed. */
static int add_plane(cli_verify_opts *vo, int *nz, const char *v) {
    char zb[64];
    const char *colon = strchr(v, ':');
    double z = NAN, S = 0;
    if (strncmp(v, "z=", 2) || (colon && colon - v - 2 >= (long)sizeof zb))
        return cli_usage_error("verify", "--plane wants z=D or z=D:S (e.g. z=13mm:60mm), not '%s'", v);
    snprintf(zb, sizeof zb, "%.*s", colon ? (int)(colon - v - 2) : (int)strlen(v + 2), v + 2);
    if (!cli_parse_length(zb, &z) || !(z > 0) || (colon && (!cli_parse_length(colon + 1, &S) || !(S > 0))))
        return cli_usage_error("verify", "--plane wants z=D or z=D:S with positive lengths, not '%s'", v);
    if (*nz == CLI_VERIFY_MAX_PLANES) return cli_usage_error("verify", "at most %d planes", CLI_VERIFY_MAX_PLANES);
    vo->z[*nz] = z;
    vo->size[*nz] = S;
    (*nz)++;
    return 0;
}

int cmd_verify(int argc, char **argv) {
    const char *in = NULL, *against = NULL;
    int json = 0, split = 0;
    cli_verify_opts vo;
    cli_verify_opts_default(&vo);
    int nz = 0;
    enum { O_HELP, O_JSON, O_SPLIT, O_POINT, O_AGAINST, O_RES, O_CELLPTS, O_PLANE };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0},      [O_JSON] = {"json", 0, 0},
                                   [O_SPLIT] = {"split-half", 0, 0}, [O_POINT] = {"point", 0, 0},
                                   [O_AGAINST] = {"against", 0, 1},  [O_RES] = {"res", 0, 1},
                                   [O_CELLPTS] = {"cell-points", 0, 1}, [O_PLANE] = {"plane", 0, 1},
                                   {NULL, 0, 0}};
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
    }
    if (!rc && a.npos > 1) rc = cli_usage_error("verify", "one input only ('%s' is extra)", a.pos[1]);
    if (!rc && a.npos == 1) in = a.pos[0];
    cli_args_free(&a);
    if (rc) return rc;
    if (!in || !against) return cli_usage_error("verify", "needs F.cls.exr and --against REF");
    if (nz) vo.nplanes = nz;
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) { cli_err("out of memory"); return 3; }
    cli_source src, ref, raw;
    memset(&ref, 0, sizeof ref);
    memset(&raw, 0, sizeof raw);
    cls_status st = cli_source_open(&src, ctx, in);
    if (!st && src.kind != SRC_CLS) st = cls_error(ctx, CLS_ERR_INPUT, in, 0, "not a canned light source — verify takes a .cls.exr");
    if (!st) st = cli_source_open(&ref, ctx, against);
    if (!st && ref.kind == SRC_CLS) st = cls_error(ctx, CLS_ERR_USAGE, against, 0, "the reference must be lamp:NAME, a TM-25 file or an IES / EULUMDAT file");
    if (!st && split && ref.kind != SRC_TM25)
        st = cls_error(ctx, CLS_ERR_USAGE, against, 0, "--split-half needs the TM-25 ray file the canned source was built from");
    double flux_odd = NAN;
    if (!st && split) {
        st = cli_source_open(&raw, ctx, against);
        if (!st) st = cli_source_half(&raw, ctx, 0, &vo.flux_in);
        if (!st) st = cli_source_half(&ref, ctx, 1, &flux_odd);
        if (!st) {
            vo.raw = &raw;
            cls_lf_prepare(src.lf, ctx);
            double f = cls_lf_flux(src.lf), whole = vo.flux_in + flux_odd;
            if (fabs(f - whole) < fabs(f - vo.flux_in))
                cls_warn(ctx, in, 0, "its flux %.6g is nearer all the rays' %.6g than the even half's %.6g: was it built "
                         "with `cls resample --half even`? Built from all rays, the odd half is no held-out judge", f, whole, vo.flux_in);
        }
    }
    cli_verify_result r;
    if (!st) st = cli_verify_run(ctx, src.lf, &ref, &vo, &r);
    rc = 0;
    if (st) rc = cli_fail(ctx, st);
    else {
        cli_print_warnings(ctx);
        if (json) {
            json_object *j = cli_verify_json(&r);
            if (split) {
                json_object_object_add(j, "split_half", json_object_new_boolean(1));
                json_object_object_add(j, "flux_odd", cli_json_num(flux_odd));
            }
            cli_print_json(j);
        } else {
            const char *unit = cls_quantity_flux_unit(src.quantity);
            if (split)
                printf("flux %.6g %s; the even rays it was built from %.6g %s: relative error %+.4f %% (odd rays %.6g %s)\n",
                       r.flux, unit, r.flux_ref, unit, 100 * r.flux_rel_err, flux_odd, unit);
            else
                printf("flux %.6g %s, reference %.6g %s: relative error %+.4f %%\n", r.flux, unit, r.flux_ref, unit, 100 * r.flux_rel_err);
            printf("far field I(C,gamma) 5x5 deg: relative L2 %.4f %%\n", 100 * r.farfield_rel_l2);
            if (r.sub >= 1)
                printf("planes: %d x %d cell means (rays binned; the canned source%s %d x %d points per cell)\n", vo.res, vo.res,
                       ref.kind == SRC_TM25 ? "" : " and the reference", r.sub, r.sub);
            else
                printf("planes: %d x %d point values at cell centres (rays binned: cell means)\n", vo.res, vo.res);
            int rays = ref.kind == SRC_TM25;
            printf("%8s %10s %10s %12s %12s", "boxes", "z [m]", "size [m]", "E_rel_l2", "pointsource");
            if (rays) printf(" %12s %12s %12s %12s", "ray noise", "true", "true<=(95%)", "true_ps");
            if (split) printf(" %12s", "raw_true");
            if (r.sub > 1) printf(" %12s", "quadrature");
            printf("\n");
            for (int i = 0; i < r.nplanes; i++) {
                const cli_verify_plane *p = &r.planes[i];
                if (isfinite(p->boxes)) printf("%8g", p->boxes);
                else printf("%8s", "-");
                printf(" %10.4g %10.4g", p->z_m, p->size_m);
                pct(p->E_rel_l2);
                pct(p->E_rel_l2_ps);
                if (rays) { pct(p->noise_rel_l2); pct(p->E_true); pct(p->E_true_hi); pct(p->E_true_ps); }
                if (split) pct(p->raw_true);
                if (r.sub > 1) pct(p->quad_rel);
                printf("\n");
            }
            if (rays)
                printf("true = sqrt(E_rel_l2^2 - noise^2): the error left when the reference rays' Poisson noise is taken out,\n"
                       "with its one-sided 95 %% upper bound (the noise's own scatter)%s\n",
                       split ? "; raw: the even rays binned, their own noise kept" : "");
            if (isfinite(r.ref_error)) printf("stated relative error of the reference illuminance: %.3g %%\n", 100 * r.ref_error);
        }
    }
    cli_source_close(&src);
    cli_source_close(&ref);
    cli_source_close(&raw);
    cls_ctx_free(ctx);
    return rc;
}
