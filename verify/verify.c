/* verify.c — verification (cls_verify.h, docs/ARCHITECTURE.md §8): a canned light source
 * against an exact lamp or against the rays of a TM-25 file, with the point-source baseline. */
#include "cls_verify.h"

#include <stdlib.h>
#include <string.h>

void cls_verify_plane_geometry(const cls_lightfield *lf, double boxes, cls_receiver *pl, int res) {
    double bs = cls_box_size(lf->box);
    double d = boxes * bs;
    double ex = lf->box.max.x - lf->box.min.x, ey = lf->box.max.y - lf->box.min.y;
    pl->z_m = lf->box.max.z + d;
    pl->size_m = (ex > ey ? ex : ey) + 2 * d * tan(60 * CLS_PI / 180);
    pl->n = res;
    pl->sub = cls_receiver_default_sub(res);
}

/* Point source at the lamp-frame origin with the reference's far-field intensity; cell
 * means from pl->sub x pl->sub points per cell (the centre when sub is 0). */
typedef struct { cls_source *ref; const double *ff; } ps_src;

static double pointsource_E(const void *user, cls_vec3 p, int m) {
    const ps_src *q = user;
    (void)m;
    double d = cls_v3_len(p);
    cls_vec3 w = cls_v3_scale(p, 1 / d);
    double I = q->ref->kind == CLS_SRC_LAMP       ? cls_lamp_intensity(q->ref->lamp, w)
               : q->ref->kind == CLS_SRC_FARFIELD ? cls_farfield_intensity(q->ref->ff, w)
                                              : cls_verify_ff_lookup(q->ff, w);
    return I * (p.z / d) / (d * d);
}

static void pointsource_plane(cls_source *ref, const double *ff, const cls_receiver *pl, double *E) {
    size_t cells = (size_t)pl->n * pl->n;
    ps_src q = {ref, ff};
#pragma omp parallel for schedule(dynamic, 16)
    for (long c = 0; c < (long)cells; c++) {
        int i = (int)(c % pl->n), j = (int)(c / pl->n);
        E[c] = pl->sub < 1 ? pointsource_E(&q, cls_receiver_point(pl, i, j), 0) : cls_receiver_cell_mean(pl, i, j, pl->sub, pointsource_E, &q);
    }
}

void cls_verify_opts_default(cls_verify_opts *o) {
    memset(o, 0, sizeof *o);
    o->res = CLS_VERIFY_RES;
    o->sub = -1;
    o->nplanes = 4;
    double b[4] = {1, 2, 5, 10};
    for (int i = 0; i < 4; i++) o->boxes[i] = b[i];
    o->flux_in = NAN;
}

static double true_error(double rel, double noise) {
    return isfinite(noise) ? sqrt(rel * rel > noise * noise ? rel * rel - noise * noise : 0) : NAN;
}

cls_status cls_verify_run(cls_ctx *ctx, const cls_lightfield *lf, cls_source *ref, const cls_verify_opts *o,
                          cls_verify_result *out) {
    memset(out, 0, sizeof *out);
    int nplanes = o->nplanes > CLS_VERIFY_MAX_PLANES ? CLS_VERIFY_MAX_PLANES : o->nplanes;
    int res = o->res;
    out->sub = o->sub < 0 ? cls_receiver_default_sub(res) : o->sub;
    if (lf->quantity != ref->quantity)
        return cls_error(ctx, CLS_ERR_INPUT, ref->spec, 0,
                         "the reference carries %s but the canned light source %s — compare like with like",
                         cls_quantity_name(ref->quantity), cls_quantity_name(lf->quantity));
    cls_status st = cls_lf_total_flux(&out->flux, ctx, lf);
    if (st) return st;
    out->ref_error = NAN;
    if (isfinite(o->flux_in)) {
        out->flux_ref = o->flux_in;
    } else if (ref->kind == CLS_SRC_LAMP) {
        out->flux_ref = cls_lamp_flux(ref->lamp);
        out->ref_error = cls_lamp_illuminance_rel_error(ref->lamp);
    } else if (ref->kind == CLS_SRC_TM25) {
        cls_tm25_summary s;
        st = cls_tm25_rewind(ref->tm25);
        if (!st) st = cls_tm25_scan(ref->tm25, &s);
        if (st) return st;
        out->flux_ref = ref->quantity == CLS_LUMINANCE ? s.flux_lm : s.flux_W;
    } else if (ref->kind == CLS_SRC_FARFIELD) {
        out->flux_ref = cls_farfield_flux(ref->ff);
    } else {
        st = cls_lf_total_flux(&out->flux_ref, ctx, ref->lf);
        if (st) return st;
    }
    out->flux_rel_err = (out->flux - out->flux_ref) / out->flux_ref;

    size_t ffn = CLS_VERIFY_FF_NC * CLS_VERIFY_FF_NG;
    double *ff_ref = malloc(ffn * sizeof(double)), *ff_lf = malloc(ffn * sizeof(double)), *ff_ps = NULL;
    double *ff_var = malloc(ffn * sizeof(double));
    size_t cells = (size_t)res * res;
    double *E = malloc(cells * sizeof(double)), *Er = malloc(cells * sizeof(double));
    double *Ep = malloc(cells * sizeof(double)), *N2 = malloc(cells * sizeof(double));
    if (o->raw && !(ff_ps = malloc(ffn * sizeof(double)))) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    if (!ff_ref || !ff_lf || !ff_var || !E || !Er || !Ep || !N2) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    int avg = ref->kind == CLS_SRC_TM25;
    /* progress steps: the far fields (reference, the raw half, the light field), then per
     * plane the light field, the reference and the raw half */
    int steps = 2 + (o->raw != NULL) + nplanes * (2 + (o->raw != NULL)), step = 0;
#define VERIFY_STEP() do { if (o->progress_fn) o->progress_fn(o->progress_user, (double)++step / steps); } while (0)
    if (o->progress_fn) o->progress_fn(o->progress_user, 0.0);
    st = cls_source_farfield(ref, ctx, avg, ff_ref, ff_var);
    if (!st) VERIFY_STEP();
    /* split half: the point source from the building half's far field, independent of the
     * judging half's noise */
    if (!st && o->raw && !(st = cls_source_farfield(o->raw, ctx, 1, ff_ps, NULL))) VERIFY_STEP();
    if (st) goto done;
    /* the light field as a source, borrowed and only read (cls_source's lf is not const
     * because an opened source owns its own) */
    cls_source self = {.kind = CLS_SRC_CANNED, .lf = (cls_lightfield *)lf, .quantity = lf->quantity, .box = lf->box, .spec = "light field"};
    st = cls_source_farfield(&self, ctx, avg, ff_lf, NULL);
    if (st) goto done;
    VERIFY_STEP();
    out->farfield_rel_l2 = cls_rel_l2(ff_lf, ff_ref, ffn);
    /* the binned far field's Poisson noise, as on the planes: sum of the cells' variances over
     * the sum of their squares */
    out->farfield_noise_rel_l2 = out->farfield_true = NAN;
    if (ref->kind == CLS_SRC_TM25) {
        double n2 = 0, r2 = 0;
        for (size_t k = 0; k < ffn; k++) { n2 += ff_var[k]; r2 += ff_ref[k] * ff_ref[k]; }
        out->farfield_noise_rel_l2 = r2 > 0 ? sqrt(n2 / r2) : NAN;
        out->farfield_true = true_error(out->farfield_rel_l2, out->farfield_noise_rel_l2);
    }
    for (int i = 0; i < nplanes; i++) {
        cls_receiver pl;
        cls_verify_plane_geometry(lf, o->boxes[i], &pl, res);
        if (o->z[i] > 0) {
            pl.z_m = o->z[i];
            pl.size_m = o->size[i] > 0 ? o->size[i] : cls_receiver_default_size(lf->box, o->z[i]);
            if (o->z[i] <= lf->box.max.z) cls_warn(ctx, NULL, 0, "the plane z = %g m cuts the canned source's box (top at z = %g m)", o->z[i], lf->box.max.z);
        }
        pl.sub = out->sub;
        cls_verify_plane *vp = &out->planes[out->nplanes++];
        vp->boxes = o->z[i] > 0 ? NAN : o->boxes[i];
        vp->z_m = pl.z_m;
        vp->size_m = pl.size_m;
        st = cls_source_receiver(&self, ctx, &pl, E, NULL, &vp->quad_rel);
        if (!st) VERIFY_STEP();
        if (!st) st = cls_source_receiver(ref, ctx, &pl, Er, N2, NULL);
        if (st) goto done;
        VERIFY_STEP();
        pointsource_plane(ref, ff_ps ? ff_ps : ff_ref, &pl, Ep);
        vp->E_rel_l2 = cls_rel_l2(E, Er, cells);
        vp->E_rel_l2_ps = cls_rel_l2(Ep, Er, cells);
        vp->noise_rel_l2 = vp->raw_rel_l2 = NAN;
        vp->E_true_hi = NAN;
        if (ref->kind == CLS_SRC_TM25) {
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
            st = cls_source_receiver(o->raw, ctx, &pl, E, NULL, NULL);
            if (st) goto done;
            VERIFY_STEP();
            vp->raw_rel_l2 = cls_rel_l2(E, Er, cells);
        }
        vp->E_true = true_error(vp->E_rel_l2, vp->noise_rel_l2);
        vp->E_true_ps = true_error(vp->E_rel_l2_ps, vp->noise_rel_l2);
        vp->raw_true = true_error(vp->raw_rel_l2, vp->noise_rel_l2);
    }
#undef VERIFY_STEP
done:
    free(ff_ref); free(ff_lf); free(ff_ps); free(ff_var); free(E); free(Er); free(Ep); free(N2);
    return st;
}
