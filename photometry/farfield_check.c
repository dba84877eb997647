/* Checks of a far-field table that was read, shared by the IES and EULUMDAT readers: they
 * look only at cls_farfield, so codes carry the table's format as prefix ("ies.", "ldt.").
 * Every finding is a warning: the table was read, these are reasons to doubt it. */
#include "cls_photometry.h"

#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Stated and integrated luminaire flux agree within this (relative): vendors integrate
 * with their own quadrature, which differs from ours by well under 1 % on real grids. */
#define FLUX_TOL 0.02
/* Relative photometry integrating to more than the lamps' flux (LOR > 1 + this). */
#define LOR_TOL 0.02

static void code_of(char *out, size_t cap, const cls_farfield *ff, const char *what) {
    snprintf(out, cap, "%s.%s", ff->format && *ff->format ? ff->format : "farfield", what);
}

static const cls_keyword *keyword(const cls_farfield *ff, const char *key) {
    for (int i = 0; i < ff->nkeywords; i++)
        if (ff->keywords[i].key && !strcasecmp(ff->keywords[i].key, key)) return &ff->keywords[i];
    return NULL;
}

/* First "<number> lm" / "<number>LM" / "<number> lumens" / "<number> LMS" in a text. */
static int lumens_in_text(const char *s, double *out) {
    for (const char *p = s; *p; p++) {
        if (!isdigit((unsigned char)*p) || (p > s && (isdigit((unsigned char)p[-1]) || p[-1] == '.'))) continue;
        char *e;
        double v = strtod(p, &e);
        const char *q = e;
        while (*q == ' ') q++;
        if (strncasecmp(q, "lumen", 5) == 0 ||
            (strncasecmp(q, "lm", 2) == 0 && !isalpha((unsigned char)q[2])) ||
            (strncasecmp(q, "lms", 3) == 0 && !isalpha((unsigned char)q[3]))) {
            if (v > 0) { *out = v; return 1; }
        }
        p = e > p ? e - 1 : p;
    }
    return 0;
}

/* "light output ratio: 0.5912" (free text of 1986-style files) as a fraction. */
static int lor_in_text(const char *s, double *out) {
    const char *needle = "light output ratio";
    size_t n = strlen(needle);
    for (const char *p = s; *p; p++) {
        if (strncasecmp(p, needle, n) != 0) continue;
        const char *q = p + n;
        while (*q && !isdigit((unsigned char)*q) && *q != '.' && (*q == ' ' || *q == ':' || *q == '=')) q++;
        char *e;
        double v = strtod(q, &e);
        if (e == q || !(v > 0)) return 0;
        *out = v > 1.5 ? v / 100 : v;
        return 1;
    }
    return 0;
}

void cls_farfield_check(const cls_farfield *ff, cls_diags *diags) {
    if (!ff || !diags) return;
    char code[40];
    if (ff->nh < 1 || ff->nv < 1 || !ff->cd || !ff->v_deg || !ff->h_deg) {
        code_of(code, sizeof code, ff, "empty_table");
        cls_diags_add(diags, CLS_DIAG_WARNING, code, 0, NULL, "the table has no values");
        return;
    }
    double flux = cls_farfield_flux(ff);
    double v0 = ff->v_deg[0], v1 = ff->v_deg[ff->nv - 1];
    const double e = 1e-6;

    /* vertical coverage */
    if (ff->type == CLS_PHOT_C) {
        if (v0 < -e) {
            code_of(code, sizeof code, ff, "type_c_suggests_b");
            cls_diags_add(diags, CLS_DIAG_WARNING, code, 0, "check the photometric type",
                          "type C table with vertical angles from %g: negative gamma is the layout of type B, "
                          "and its flux is not meaningful", v0);
        }
        int ok = (v0 <= e && v1 >= 90 - e) || (v0 <= 90 + e && v1 >= 180 - e);
        if (!ok) {
            code_of(code, sizeof code, ff, "incomplete_angle_set");
            cls_diags_add(diags, CLS_DIAG_WARNING, code, 0,
                          "type C vertical angles cover 0..90, 90..180 or 0..180; the rest counts as dark",
                          "vertical angles %g..%g do not cover a hemisphere", v0, v1);
        }
    } else {
        int ok = (v0 <= -90 + e || v0 <= e) && v1 >= 90 - e;
        if (!ok) {
            code_of(code, sizeof code, ff, "incomplete_angle_set");
            cls_diags_add(diags, CLS_DIAG_WARNING, code, 0,
                          "type A/B vertical angles cover -90..90, or 0..90 for a symmetric luminaire",
                          "vertical angles %g..%g", v0, v1);
        }
    }

    /* intensity sanity */
    size_t cells = (size_t)ff->nh * (size_t)ff->nv;
    double maxcd = 0;
    for (size_t i = 0; i < cells; i++) if (ff->cd[i] > maxcd) maxcd = ff->cd[i];
    if (!(maxcd > 0)) {
        code_of(code, sizeof code, ff, "all_zero");
        cls_diags_add(diags, CLS_DIAG_WARNING, code, 0, NULL, "no candela value is positive");
    }

    if (ff->width_m == 0 && ff->length_m == 0 && ff->height_m == 0) {
        code_of(code, sizeof code, ff, "zero_dimensions");
        cls_diags_add(diags, CLS_DIAG_WARNING, code, 0, "near-field use needs the luminous opening",
                      "luminous dimensions are all zero (a point source)");
    }

    /* stated versus integrated flux */
    double stated = NAN;
    long sline = 0;
    const char *from = NULL;
    const cls_keyword *k = keyword(ff, "_TOTALLUMINAIRELUMENS");
    if (k) {
        char *end;
        double v = strtod(k->value, &end);
        if (end != k->value && v > 0) { stated = v; sline = k->line; from = "[_TOTALLUMINAIRELUMENS]"; }
    }
    if (!isfinite(stated) && ff->absolute) {
        /* absolute photometry: lumens written in [LUMINAIRE] or [LAMP] are the luminaire's */
        static const char *keys[] = {"LUMINAIRE", "LAMP"};
        for (int i = 0; i < 2 && !isfinite(stated); i++) {
            k = keyword(ff, keys[i]);
            double v;
            if (k && lumens_in_text(k->value, &v)) {
                stated = v;
                sline = k->line;
                from = i == 0 ? "[LUMINAIRE]" : "[LAMP]";
            }
        }
    }
    double lor = NAN;
    if (isfinite(stated)) { /* a stated luminaire flux wins over lamp flux x LOR */ }
    else if (isfinite(ff->ldt_lorl) && ff->ldt_lorl > 0) { lor = ff->ldt_lorl / 100; from = "lamp flux x LORL"; }
    else
        for (int i = 0; i < ff->nkeywords; i++)
            if (ff->keywords[i].value && lor_in_text(ff->keywords[i].value, &lor)) {
                sline = ff->keywords[i].line;
                from = "lamp flux x stated light output ratio";
                break;
            }
    if (!isfinite(stated) && isfinite(lor) && !ff->absolute && isfinite(ff->lamp_flux_lm) && ff->lamp_flux_lm > 0)
        stated = ff->lamp_flux_lm * lor;
    if (isfinite(stated) && stated > 0 && fabs(flux - stated) > FLUX_TOL * stated) {
        code_of(code, sizeof code, ff, "flux_mismatch");
        cls_diags_add(diags, CLS_DIAG_WARNING, code, sline,
                      "the table or the stated value is wrong (or the multipliers were applied differently)",
                      "stated flux %.6g lm (%s) but the table integrates to %.6g lm (%+.1f %%)", stated, from, flux,
                      100 * (flux - stated) / stated);
    }
    if (!ff->absolute && isfinite(ff->lamp_flux_lm) && ff->lamp_flux_lm > 0 && flux > (1 + LOR_TOL) * ff->lamp_flux_lm) {
        code_of(code, sizeof code, ff, "lor_above_one");
        cls_diags_add(diags, CLS_DIAG_WARNING, code, 0, "relative photometry: the luminaire cannot emit more than its lamps",
                      "the table integrates to %.6g lm, more than the rated lamp flux %.6g lm (LOR %.3f)", flux,
                      ff->lamp_flux_lm, flux / ff->lamp_flux_lm);
    }
    /* relative photometry: lumens in [LAMP] are the lamps' rating */
    if (!ff->absolute && isfinite(ff->lamp_flux_lm) && ff->lamp_flux_lm > 0 && (k = keyword(ff, "LAMP"))) {
        double v;
        if (lumens_in_text(k->value, &v) && fabs(v - ff->lamp_flux_lm) > FLUX_TOL * ff->lamp_flux_lm) {
            int lamps = ff->nlampsets > 0 ? ff->lampsets[0].count : 1;
            if (!(lamps > 1 && fabs(v * lamps - ff->lamp_flux_lm) <= FLUX_TOL * ff->lamp_flux_lm)) {
                code_of(code, sizeof code, ff, "lamp_flux_mismatch");
                cls_diags_add(diags, CLS_DIAG_WARNING, code, k->line, NULL,
                              "[LAMP] states %.6g lm but lamps x lumens per lamp is %.6g lm", v, ff->lamp_flux_lm);
            }
        }
    }
}
