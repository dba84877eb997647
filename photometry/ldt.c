/* EULUMDAT (.ldt) reader: one value per line, read into the IES-normalised cls_farfield
 * layout that core/farfield.c evaluates (docs/PHOTOMETRY.md, "EULUMDAT"; diagnostic codes
 * in docs/VALIDATE.md). */
#include "cls_photometry.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Sane limits, checked before any table is allocated. 0.1 degree steps are the finest grids
 * any goniophotometer lab publishes: 3601 C planes (0..360 inclusive), 1801 gamma angles. */
#define LDT_MAX_MC 3601
#define LDT_MAX_NG 1801
#define LDT_MAX_SETS 100
#define LDT_MAX_FILE ((size_t)256 << 20)
#define LDT_ANGLE_TOL 1e-3 /* degrees: "C180" written as 179.9995 still counts */

typedef struct ldt_parser {
    cls_ctx *ctx;
    const char *path;
    cls_diags *diags;
    char *buf;
    char **line;     /* nlines pointers into buf, line ends and trailing blanks cut */
    size_t nlines;
    size_t pos;      /* next line (0-based) */
    double *C;       /* the Mc C angles (freed by cls_ldt_read) */
} ldt_parser;

static void vfmt(char *out, size_t cap, const char *fmt, va_list ap) {
    vsnprintf(out, cap, fmt, ap);
}

/* An error: context message "path:line: what — hint" and an error diagnostic. */
static cls_status fail(ldt_parser *p, cls_status st, long line, const char *code, const char *hint,
                       const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 6, 7)))
#endif
    ;
static cls_status fail(ldt_parser *p, cls_status st, long line, const char *code, const char *hint,
                       const char *fmt, ...) {
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vfmt(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (p->diags) cls_diags_add(p->diags, CLS_DIAG_ERROR, code, line, hint, "%s", msg);
    return cls_error(p->ctx, st, p->path, line, "%s — %s", msg, hint);
}

/* A warning: both to the context (for `cls info`) and to diags (for `cls validate`). */
static void warn(ldt_parser *p, long line, const char *code, const char *hint, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;
static void warn(ldt_parser *p, long line, const char *code, const char *hint, const char *fmt, ...) {
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vfmt(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (p->diags) cls_diags_add(p->diags, CLS_DIAG_WARNING, code, line, hint, "%s", msg);
    cls_warn(p->ctx, p->path, line, "%s (%s)", msg, code);
}

/* Reads the whole file and cuts it into lines at LF, CRLF or a lone CR. */
static cls_status load(ldt_parser *p) {
    char *buf = NULL;
    size_t len = 0;
    int e = cls_read_file(p->path, LDT_MAX_FILE, &buf, &len);
    if (e == EFBIG)
        return fail(p, CLS_ERR_LIMIT, 0, "ldt.too_large", "a EULUMDAT file at the finest grid is under 100 MiB",
                    "file is larger than %zu MiB", LDT_MAX_FILE >> 20);
    if (e == ENOMEM) return cls_error(p->ctx, CLS_ERR_NOMEM, p->path, 0, "out of memory");
    if (e == EIO) {
        if (p->diags) cls_diags_add(p->diags, CLS_DIAG_ERROR, "ldt.cannot_open", 0, NULL, "read error");
        return cls_error(p->ctx, CLS_ERR_IO, p->path, 0, "read error — check the file system");
    }
    if (e) {
        if (p->diags) cls_diags_add(p->diags, CLS_DIAG_ERROR, "ldt.cannot_open", 0, NULL, "cannot open: %s", cls_input_error(e));
        return cls_error(p->ctx, CLS_ERR_IO, p->path, 0, "cannot open: %s — check the path", cls_input_error(e));
    }
    p->buf = buf;
    size_t n = 1;
    for (size_t i = 0; i < len; i++)
        if (buf[i] == '\n' || (buf[i] == '\r' && (i + 1 >= len || buf[i + 1] != '\n'))) n++;
    p->line = malloc(n * sizeof *p->line);
    if (!p->line) return cls_error(p->ctx, CLS_ERR_NOMEM, p->path, 0, "out of memory");
    size_t start = 0, nl = 0;
    for (size_t i = 0; i <= len; i++) {
        int end = i == len || buf[i] == '\n' || buf[i] == '\r';
        if (i < len && buf[i] == '\0')
            return fail(p, CLS_ERR_INPUT, (long)nl + 1, "ldt.binary", "EULUMDAT is a text file",
                        "NUL byte in the file");
        if (!end) continue;
        if (i == len && start == len) break; /* no line after a final line end */
        size_t e = i;
        while (e > start && (buf[e - 1] == ' ' || buf[e - 1] == '\t')) e--;
        int crlf = i < len && buf[i] == '\r' && i + 1 < len && buf[i + 1] == '\n';
        buf[e] = '\0';
        p->line[nl++] = buf + start;
        if (crlf) i++;
        start = i + 1;
    }
    p->nlines = nl;
    /* a UTF-8 byte-order mark on line 1 */
    if (nl && (unsigned char)p->line[0][0] == 0xEF && (unsigned char)p->line[0][1] == 0xBB &&
        (unsigned char)p->line[0][2] == 0xBF)
        p->line[0] += 3;
    return CLS_OK;
}

/* The next line or a premature-end error naming the field expected there. */
static cls_status next_line(ldt_parser *p, const char *what, const char **out) {
    if (p->pos >= p->nlines)
        return fail(p, CLS_ERR_INPUT, (long)p->pos + 1, "ldt.premature_eof",
                    "the file is cut short or a line is missing above",
                    "file ends after line %zu; expected %s here", p->nlines, what);
    *out = p->line[p->pos++];
    return CLS_OK;
}

static int valid_utf8(const unsigned char *s) {
    while (*s) {
        int k = *s < 0x80 ? 0 : (*s & 0xE0) == 0xC0 ? 1 : (*s & 0xF0) == 0xE0 ? 2 : (*s & 0xF8) == 0xF0 ? 3 : -1;
        if (k < 0) return 0;
        s++;
        for (int i = 0; i < k; i++, s++)
            if ((*s & 0xC0) != 0x80) return 0;
    }
    return 1;
}

/* A text field, trimmed; Latin-1 (the usual encoding of older files) becomes UTF-8. */
static cls_status next_text(ldt_parser *p, const char *what, char **out) {
    const char *s;
    cls_status st = next_line(p, what, &s);
    if (st) return st;
    while (*s == ' ' || *s == '\t') s++;
    size_t n = strlen(s);
    if (n > cls_ctx_limits(p->ctx)->max_string)
        return fail(p, CLS_ERR_LIMIT, (long)p->pos, "ldt.long_text", "raise the context's max_string limit",
                    "%s is %zu bytes long", what, n);
    int utf8 = valid_utf8((const unsigned char *)s);
    char *r = malloc(utf8 ? n + 1 : 2 * n + 1);
    if (!r) return cls_error(p->ctx, CLS_ERR_NOMEM, p->path, (long)p->pos, "out of memory");
    if (utf8) memcpy(r, s, n + 1);
    else {
        size_t k = 0;
        for (const unsigned char *u = (const unsigned char *)s; *u; u++) {
            if (*u < 0x80) r[k++] = (char)*u;
            else { r[k++] = (char)(0xC0 | (*u >> 6)); r[k++] = (char)(0x80 | (*u & 0x3F)); }
        }
        r[k] = '\0';
    }
    *out = r;
    return CLS_OK;
}

/* A number field: one value, a decimal comma allowed, nothing else on the line. */
static cls_status next_num(ldt_parser *p, const char *what, double *out) {
    const char *s;
    cls_status st = next_line(p, what, &s);
    if (st) return st;
    while (*s == ' ' || *s == '\t') s++;
    char tmp[128];
    size_t n = strlen(s);
    if (n == 0)
        return fail(p, CLS_ERR_INPUT, (long)p->pos, "ldt.bad_number",
                    "EULUMDAT holds one value per line; a line may be missing above",
                    "empty line where %s was expected", what);
    if (n >= sizeof tmp)
        return fail(p, CLS_ERR_INPUT, (long)p->pos, "ldt.bad_number",
                    "EULUMDAT holds one value per line; a line may be missing above",
                    "expected %s, found a %zu-character line", what, n);
    for (size_t i = 0; i <= n; i++) tmp[i] = s[i] == ',' ? '.' : s[i];
    char *end;
    errno = 0;
    double v = strtod(tmp, &end);
    if (end == tmp || *end != '\0' || !isfinite(v) || errno == ERANGE)
        return fail(p, CLS_ERR_INPUT, (long)p->pos, "ldt.bad_number",
                    "EULUMDAT holds one value per line; a line may be missing above",
                    "expected %s, found \"%.40s\"", what, s);
    *out = v;
    return CLS_OK;
}

static cls_status next_int(ldt_parser *p, const char *what, long lo, long hi, const char *code,
                           const char *hint, int *out) {
    double v;
    cls_status st = next_num(p, what, &v);
    if (st) return st;
    if (v != floor(v))
        return fail(p, CLS_ERR_INPUT, (long)p->pos, "ldt.bad_number", "this field is a whole number",
                    "%s is %g", what, v);
    if (v < (double)lo || v > (double)hi)
        return fail(p, CLS_ERR_INPUT, (long)p->pos, code, hint, "%s is %g, expected %ld..%ld", what, v, lo, hi);
    *out = (int)v;
    return CLS_OK;
}

/* Downward flux (gamma <= 90) by the same rule as cls_farfield_flux: the table is cut at
 * gamma 90 (a row interpolated there when 90 is not a grid angle) and integrated. */
static double downward_flux(const cls_farfield *ff) {
    int nv = 0;
    while (nv < ff->nv && ff->v_deg[nv] < 90.0) nv++;
    if (nv == 0) return 0.0;
    int nv2 = nv + (nv < ff->nv ? 1 : 0);
    double *v = malloc((size_t)nv2 * sizeof *v), *cd = malloc((size_t)nv2 * ff->nh * sizeof *cd);
    if (!v || !cd) { free(v); free(cd); return NAN; }
    for (int j = 0; j < nv; j++) v[j] = ff->v_deg[j];
    if (nv2 > nv) v[nv] = 90.0;
    for (int i = 0; i < ff->nh; i++) {
        const double *row = ff->cd + (size_t)i * ff->nv;
        for (int j = 0; j < nv; j++) cd[(size_t)i * nv2 + j] = row[j];
        if (nv2 > nv) {
            double a = ff->v_deg[nv - 1], b = ff->v_deg[nv], f = (90.0 - a) / (b - a);
            cd[(size_t)i * nv2 + nv] = (1 - f) * row[nv - 1] + f * row[nv];
        }
    }
    cls_farfield t = *ff;
    t.nv = nv2;
    t.v_deg = v;
    t.cd = cd;
    double r = cls_farfield_flux(&t);
    free(v);
    free(cd);
    return r;
}

static const char *isym_name(int isym) {
    static const char *n[] = {"no symmetry", "symmetry about the vertical axis", "symmetry to the C0-C180 plane",
                              "symmetry to the C90-C270 plane", "symmetry to both planes"};
    return isym >= 0 && isym <= 4 ? n[isym] : "?";
}

static int near(double a, double b) { return fabs(a - b) <= LDT_ANGLE_TOL; }

/* Lines 1-12: the identification, type, symmetry and the angle counts and steps. */
static cls_status parse_head(ldt_parser *p, cls_farfield *ff) {
    cls_status st;
    if ((st = next_text(p, "line 1 (company identification)", &ff->ldt_text[0]))) return st;
    if ((st = next_int(p, "line 2 (Ityp, type indicator)", -1000000, 1000000, "ldt.bad_ityp", "", &ff->ldt_ityp))) return st;
    if (ff->ldt_ityp < 0 || ff->ldt_ityp > 3)
        return fail(p, CLS_ERR_INPUT, 2, "ldt.bad_ityp", "Ityp is 1 (point source, rotationally symmetric), 2 (linear) or 3 (other point source)",
                    "line 2 (Ityp) is %d", ff->ldt_ityp);
    if (ff->ldt_ityp == 0)
        warn(p, 2, "ldt.ityp_zero", "seen in files from some tools; read as type C like every EULUMDAT file",
             "line 2 (Ityp) is 0, not one of the defined types 1..3");
    if ((st = next_int(p, "line 3 (Isym, symmetry indicator)", 0, 4, "ldt.bad_isym",
                       "Isym is 0 (none), 1 (vertical axis), 2 (C0-C180), 3 (C90-C270) or 4 (both planes)", &ff->ldt_isym))) return st;
    if ((st = next_int(p, "line 4 (Mc, number of C planes)", 1, LDT_MAX_MC, "ldt.bad_mc",
                       "Mc counts the C planes over 0..360 (at most 3601, a 0.1 degree grid)", &ff->ldt_mc))) return st;
    if ((st = next_num(p, "line 5 (Dc, C-plane distance)", &ff->ldt_dc))) return st;
    if ((st = next_int(p, "line 6 (Ng, number of gamma angles)", 2, LDT_MAX_NG, "ldt.bad_ng",
                       "Ng counts the gamma angles of one plane (2..1801, at most a 0.1 degree grid)", &ff->ldt_ng))) return st;
    if ((st = next_num(p, "line 7 (Dg, gamma distance)", &ff->ldt_dg))) return st;
    static const char *tw[5] = {"line 8 (measurement report number)", "line 9 (luminaire name)",
                                "line 10 (luminaire number)", "line 11 (file name)", "line 12 (date/user)"};
    for (int i = 0; i < 5; i++)
        if ((st = next_text(p, tw[i], &ff->ldt_text[i + 1]))) return st;
    return CLS_OK;
}

/* Lines 13-21: the luminaire's and the luminous area's dimensions (mm -> m), and the
 * luminous opening in the IES convention. */
static cls_status parse_dims(ldt_parser *p, cls_farfield *ff) {
    cls_status st;
    static const char *dw[9] = {"line 13 (luminaire length or diameter, mm)", "line 14 (luminaire width, mm)",
                                "line 15 (luminaire height, mm)", "line 16 (luminous area length or diameter, mm)",
                                "line 17 (luminous area width, mm)", "line 18 (luminous area height at C0, mm)",
                                "line 19 (luminous area height at C90, mm)", "line 20 (luminous area height at C180, mm)",
                                "line 21 (luminous area height at C270, mm)"};
    double dims[9];
    for (int i = 0; i < 9; i++) {
        if ((st = next_num(p, dw[i], &dims[i]))) return st;
        if (dims[i] < 0) {
            warn(p, (long)p->pos, "ldt.negative_dimension", "EULUMDAT dimensions are sizes; round shapes have width 0",
                 "%s is negative (%g); its magnitude is used", dw[i], dims[i]);
            dims[i] = -dims[i];
        }
    }
    for (int i = 0; i < 3; i++) ff->ldt_lum_dims[i] = dims[i] * 1e-3;
    for (int i = 0; i < 4; i++) ff->ldt_area_heights[i] = dims[5 + i] * 1e-3;
    /* IES semantics (LM-63): length along C0-C180, width along C90-C270, both negative
       (minus the diameter) for a round opening; the height is the tallest luminous side. */
    double al = dims[3] * 1e-3, aw = dims[4] * 1e-3, ah = 0;
    for (int i = 0; i < 4; i++) if (ff->ldt_area_heights[i] > ah) ah = ff->ldt_area_heights[i];
    if (aw == 0 && al > 0) { ff->length_m = -al; ff->width_m = -al; }
    else { ff->length_m = al; ff->width_m = aw; }
    ff->height_m = ah;
    return CLS_OK;
}

/* What lines 22-26 say that the scaling needs later. */
typedef struct ldt_sets {
    int n, nneg;               /* lamp sets, those with a negative count (absolute photometry) */
    double total_flux, watts;  /* summed over the sets */
    long flux_line, conv_line; /* where the first set's flux and the conversion factor stand */
} ldt_sets;

/* Lines 22-27: DFF, LORL, conversion factor, tilt, the lamp sets and the direct ratios. */
static cls_status parse_lampsets(ldt_parser *p, cls_farfield *ff, ldt_sets *t) {
    cls_status st;
    memset(t, 0, sizeof *t);
    if ((st = next_num(p, "line 22 (DFF, downward flux fraction, %)", &ff->ldt_dff))) return st;
    if ((st = next_num(p, "line 23 (LORL, light output ratio, %)", &ff->ldt_lorl))) return st;
    if ((st = next_num(p, "line 24 (conversion factor for intensities)", &ff->ldt_conversion))) return st;
    t->conv_line = (long)p->pos;
    if ((st = next_num(p, "line 25 (tilt of the luminaire during measurement)", &ff->ldt_tilt))) return st;
    int n;
    if ((st = next_int(p, "line 26 (n, number of lamp sets)", 1, LDT_MAX_SETS, "ldt.bad_nsets",
                       "a luminaire has 1..100 lamp sets, each described by six lines 26a-26f", &n))) return st;
    t->n = n;
    ff->lampsets = calloc((size_t)n, sizeof *ff->lampsets);
    if (!ff->lampsets) return cls_error(p->ctx, CLS_ERR_NOMEM, p->path, 26, "out of memory");
    ff->nlampsets = n;
    for (int k = 0; k < n; k++) {
        cls_lampset *s = &ff->lampsets[k];
        char w[96];
        snprintf(w, sizeof w, "line 26a (lamp set %d: number of lamps)", k + 1);
        if ((st = next_int(p, w, -100000, 100000, "ldt.bad_lamp_count", "a whole number of lamps; negative means absolute photometry", &s->count))) return st;
        if (s->count < 0) t->nneg++;
        snprintf(w, sizeof w, "line 26b (lamp set %d: lamp type)", k + 1);
        if ((st = next_text(p, w, &s->type))) return st;
        snprintf(w, sizeof w, "line 26c (lamp set %d: total luminous flux, lm)", k + 1);
        if ((st = next_num(p, w, &s->flux_lm))) return st;
        if (!t->flux_line) t->flux_line = (long)p->pos;
        snprintf(w, sizeof w, "line 26d (lamp set %d: colour)", k + 1);
        if ((st = next_text(p, w, &s->colour))) return st;
        snprintf(w, sizeof w, "line 26e (lamp set %d: colour rendering group)", k + 1);
        if ((st = next_text(p, w, &s->cri))) return st;
        snprintf(w, sizeof w, "line 26f (lamp set %d: wattage including ballast, W)", k + 1);
        if ((st = next_num(p, w, &s->watts))) return st;
        t->total_flux += s->flux_lm;
        t->watts += s->watts;
    }
    for (int i = 0; i < 10; i++) {
        char w[64];
        snprintf(w, sizeof w, "line 27 (direct ratio %d of 10)", i + 1);
        if ((st = next_num(p, w, &ff->ldt_direct_ratios[i]))) return st;
    }
    return CLS_OK;
}

/* Isym and Mc that do not fit together. */
static cls_status bad_sym(ldt_parser *p, int mc, int isym) {
    return fail(p, CLS_ERR_INPUT, 4, "ldt.sym_mc", "Isym 2 needs Mc divisible by 2, Isym 3 and 4 by 4",
                "Mc %d does not fit Isym %d (%s)", mc, isym, isym_name(isym));
}

/* Lines 28-29: which planes are stored (*first, 0-based, and *ns of them), the C angles (all
 * Mc, into p->C) and the gamma angles (into ff->v_deg), each range and order checked. */
static cls_status parse_angles(ldt_parser *p, cls_farfield *ff, int *first_out, int *ns_out) {
    cls_status st;
    int mc = ff->ldt_mc, ng = ff->ldt_ng, isym = ff->ldt_isym;
    /* which of the Mc planes are stored (FORMATS.md): first (0-based) and count */
    int first = 0, ns = mc;
    switch (isym) {
    case 0: first = 0; ns = mc; break;
    case 1: first = 0; ns = 1; break;
    case 2: if (mc % 2) return bad_sym(p, mc, isym); first = 0; ns = mc / 2 + 1; break;
    case 3: if (mc % 4) return bad_sym(p, mc, isym); first = 3 * mc / 4; ns = mc / 2 + 1; break;
    case 4: if (mc % 4) return bad_sym(p, mc, isym); first = 0; ns = mc / 4 + 1; break;
    }
    ff->ldt_mc1 = first + 1;
    ff->ldt_mc2 = first + ns;

    if (ff->ldt_dc > 0 && fabs(ff->ldt_dc * mc - 360.0) > LDT_ANGLE_TOL)
        warn(p, 5, "ldt.dc_mismatch", "Dc x Mc should be 360 (Dc 0 marks unequal spacing); the listed C angles are used",
             "Dc %g x Mc %d = %g, not 360", ff->ldt_dc, mc, ff->ldt_dc * mc);

    /* C angles: all Mc are listed, whatever is stored */
    double *C = p->C = malloc((size_t)mc * sizeof *C);
    if (!C) return cls_error(p->ctx, CLS_ERR_NOMEM, p->path, 0, "out of memory");
    long c_line0 = (long)p->pos + 1;
    for (int i = 0; i < mc; i++) {
        char w[64];
        snprintf(w, sizeof w, "line 28 (C angle %d of %d)", i + 1, mc);
        if ((st = next_num(p, w, &C[i]))) return st;
        if (C[i] < 0 || C[i] > 360) {
            return fail(p, CLS_ERR_INPUT, (long)p->pos, "ldt.c_range", "C angles lie in 0..360",
                        "C angle %d is %g", i + 1, C[i]);
        }
        if (i > 0 && !(C[i] > C[i - 1])) {
            return fail(p, CLS_ERR_INPUT, (long)p->pos, "ldt.c_not_ascending", "the Mc C angles are listed in ascending order",
                        "C angle %d (%g) does not follow C angle %d (%g)", i + 1, C[i], i, C[i - 1]);
        }
    }
    /* the stored range must be the one the symmetry names */
    {
        double want0 = isym == 3 ? 270 : 0, want1 = isym == 2 ? 180 : isym == 3 ? 90 : isym == 4 ? 90 : 0;
        double got0 = C[first], got1 = C[(first + ns - 1) % mc];
        if (isym >= 2 && (!near(got0, want0) || !near(got1, want1))) {
            int i0 = first, i1 = (first + ns - 1) % mc;
            return fail(p, CLS_ERR_INPUT, c_line0 + (near(got0, want0) ? i1 : i0), "ldt.sym_angles",
                        "with this Isym the stored planes must run over the range it names; check Isym and Mc",
                        "Isym %d (%s) stores planes %d..%d, C%g..C%g, but they should be C%g..C%g",
                        isym, isym_name(isym), first + 1, first + ns, got0, got1, want0, want1);
        }
    }
    double *G = malloc((size_t)ng * sizeof *G);
    if (!G) return cls_error(p->ctx, CLS_ERR_NOMEM, p->path, 0, "out of memory");
    ff->v_deg = G;
    ff->nv = ng;
    for (int i = 0; i < ng; i++) {
        char w[64];
        snprintf(w, sizeof w, "line 29 (gamma angle %d of %d)", i + 1, ng);
        if ((st = next_num(p, w, &G[i]))) return st;
        if (G[i] < 0 || G[i] > 180) {
            return fail(p, CLS_ERR_INPUT, (long)p->pos, "ldt.gamma_range", "gamma angles lie in 0..180",
                        "gamma angle %d is %g", i + 1, G[i]);
        }
        if (i > 0 && !(G[i] > G[i - 1])) {
            return fail(p, CLS_ERR_INPUT, (long)p->pos, "ldt.gamma_not_ascending",
                        "the Ng gamma angles are listed in ascending order",
                        "gamma angle %d (%g) does not follow gamma angle %d (%g)", i + 1, G[i], i, G[i - 1]);
        }
    }
    if (ff->ldt_dg > 0 && fabs(ff->ldt_dg * (ng - 1) - (G[ng - 1] - G[0])) > LDT_ANGLE_TOL)
        warn(p, 7, "ldt.dg_mismatch", "Dg x (Ng - 1) should span the gamma angles (Dg 0 marks unequal spacing); the listed angles are used",
             "Dg %g x (Ng %d - 1) = %g, but the gamma angles span %g..%g", ff->ldt_dg, ng,
             ff->ldt_dg * (ng - 1), G[0], G[ng - 1]);
    *first_out = first;
    *ns_out = ns;
    return CLS_OK;
}

/* Line 30 on: the stored planes' intensities (cd/klm) into ff->raw, in the IES plane order
 * (Isym 3 mirrored), after checking that the file holds them all. */
static cls_status parse_intensities(ldt_parser *p, cls_farfield *ff, int first, int ns) {
    cls_status st;
    double d;
    int mc = ff->ldt_mc, ng = ff->ldt_ng, isym = ff->ldt_isym;
    /* intensities: check that the file holds them all before taking the memory */
    size_t cells;
    if (!cls_size_mul(&cells, (size_t)ns, (size_t)ng) || cells > cls_ctx_limits(p->ctx)->max_grid_cells) {
        return fail(p, CLS_ERR_LIMIT, 4, "ldt.too_large", "raise the context's max_grid_cells limit",
                    "%d stored planes x %d gamma angles exceed the limit of %zu cells", ns, ng,
                    cls_ctx_limits(p->ctx)->max_grid_cells);
    }
    size_t have = p->nlines - p->pos;
    if (have < cells) {
        size_t k = have;
        int plane = (int)(k / (size_t)ng), g = (int)(k % (size_t)ng);
        double c = p->C[(first + plane) % mc];
        return fail(p, CLS_ERR_INPUT, (long)p->nlines + 1, "ldt.premature_eof",
                    "the file is cut short or lines are missing; Mc, Ng and Isym fix how many intensities follow",
                    "file ends after line %zu, in the intensities of plane C%g (stored plane %d of %d) at gamma %g;"
                    " expected %zu intensity lines, found %zu", p->nlines, c, plane + 1, ns, ff->v_deg[g], cells, have);
    }
    ff->nh = ns;
    ff->h_deg = malloc((size_t)ns * sizeof *ff->h_deg);
    ff->raw = malloc(cells * sizeof *ff->raw);
    ff->cd = malloc(cells * sizeof *ff->cd);
    if (!ff->h_deg || !ff->raw || !ff->cd) return cls_error(p->ctx, CLS_ERR_NOMEM, p->path, 0, "out of memory");
    size_t nneg_cd = 0;
    long neg_line = 0;
    for (int k = 0; k < ns; k++) {
        double c = p->C[(first + k) % mc];
        /* Isym 3: the stored C270..C0..C90 become 90..270 by the mirror C -> 180 - C, which
           maps each stored plane onto its mirror image holding the same data; the order
           reverses, so plane k goes to row ns-1-k. */
        int row = k;
        double h = c;
        if (isym == 3) { row = ns - 1 - k; h = c >= 180 ? 540 - c : 180 - c; }
        if (isym == 3 && k == 0) h = 270; /* exactly, whatever rounding the file's 270 had */
        if (isym == 3 && k == ns - 1) h = 90;
        if (isym == 2 && k == ns - 1) h = 180;
        if (isym == 4 && k == ns - 1) h = 90;
        if (isym >= 2 && k == 0 && isym != 3) h = 0;
        ff->h_deg[row] = h;
        for (int j = 0; j < ng; j++) {
            char w[96];
            snprintf(w, sizeof w, "line 30 (intensity, plane C%g, gamma %g, cd/klm)", c, ff->v_deg[j]);
            if ((st = next_num(p, w, &d))) return st;
            if (d < 0) { if (!nneg_cd) neg_line = (long)p->pos; nneg_cd++; }
            ff->raw[(size_t)row * ng + j] = d;
        }
    }
    if (nneg_cd)
        warn(p, neg_line, "ldt.negative_intensity", "intensities are non-negative; the values are kept as read",
             "%zu negative intensities (first at line %ld)", nneg_cd, neg_line);
    for (size_t i = p->pos; i < p->nlines; i++) {
        const char *s = p->line[i];
        while (*s == ' ' || *s == '\t') s++;
        if (*s) {
            warn(p, (long)i + 1, "ldt.trailing_data", "everything after the intensity table is ignored",
                 "%zu lines after the last intensity, the first non-empty at line %zu", p->nlines - p->pos, i + 1);
            break;
        }
    }
    return CLS_OK;
}

/* The table in candela (cd/klm x the lamp sets' flux / 1000 x the conversion factor, or
 * absolute), the symmetry in the IES convention, and the header's LORL and DFF against the
 * table. */
static cls_status scale_and_check(ldt_parser *p, cls_farfield *ff, const ldt_sets *t) {
    int isym = ff->ldt_isym;
    /* symmetry in the IES convention core/farfield.c folds by */
    static const cls_phot_sym symmap[5] = {CLS_SYM_NONE, CLS_SYM_ROT, CLS_SYM_C0C180, CLS_SYM_C90C270, CLS_SYM_QUAD};
    ff->symmetry = symmap[isym];
    ff->type = CLS_PHOT_C;

    /* absolute candela: cd/klm x (total flux of all sets) / 1000 x conversion factor */
    double conv = ff->ldt_conversion;
    if (conv == 0) {
        warn(p, t->conv_line, "ldt.conversion_zero", "read as 1, the value almost every file carries",
             "line 24 (conversion factor) is 0");
        conv = 1;
    } else if (conv < 0) {
        return fail(p, CLS_ERR_INPUT, t->conv_line, "ldt.bad_conversion", "the conversion factor scales intensities and is positive",
                    "line 24 (conversion factor) is %g", conv);
    }
    ff->absolute = t->nneg > 0;
    if (t->nneg > 0 && t->nneg < t->n)
        warn(p, 26, "ldt.mixed_photometry", "a negative lamp count marks absolute photometry for the whole file",
             "%d of %d lamp sets have a negative lamp count; read as absolute photometry", t->nneg, t->n);
    if (ff->absolute) {
        ff->lamp_flux_lm = NAN;
        if (t->total_flux > 0) ff->multiplier = t->total_flux / 1000.0 * conv;
        else {
            warn(p, t->flux_line, "ldt.absolute_no_flux", "absolute photometry with no luminaire flux: the table is read as candela",
                 "lamp flux field(s) sum to %g lm", t->total_flux);
            ff->multiplier = conv;
        }
    } else {
        if (!(t->total_flux > 0))
            return fail(p, CLS_ERR_INPUT, t->flux_line, "ldt.bad_lamp_flux",
                        "relative photometry scales cd/klm by the lamp flux, which must be positive",
                        "the lamp sets' flux sums to %g lm", t->total_flux);
        ff->lamp_flux_lm = t->total_flux;
        ff->multiplier = t->total_flux / 1000.0 * conv;
    }
    size_t cells = (size_t)ff->nh * (size_t)ff->nv;
    for (size_t i = 0; i < cells; i++) ff->cd[i] = ff->raw[i] * ff->multiplier;
    ff->input_watts = t->watts;
    ff->ballast_factor = 1.0;

    /* the header's ratios against the table */
    double flux = cls_farfield_flux(ff);
    double ref = ff->absolute ? (t->total_flux > 0 ? t->total_flux : NAN) : t->total_flux;
    if (isfinite(ref) && ref > 0) {
        double lor = 100.0 * flux / ref;
        if (fabs(lor - ff->ldt_lorl) > 1.0)
            warn(p, 23, "ldt.lor_mismatch",
                 ff->absolute ? "absolute photometry: the flux field holds the luminaire flux, so the table should integrate to it"
                              : "LORL should equal the integrated flux over the lamp flux within 1 percentage point",
                 "LORL (line 23) is %g %% but the table integrates to %.6g lm, %.2f %% of %s %g lm",
                 ff->ldt_lorl, flux, lor, ff->absolute ? "the stated luminaire flux" : "the lamp flux", ref);
    }
    if (flux > 0) {
        double dff = 100.0 * downward_flux(ff) / flux;
        if (isfinite(dff) && fabs(dff - ff->ldt_dff) > 1.0)
            warn(p, 22, "ldt.dff_mismatch", "DFF should equal the flux below the horizontal over the total within 1 percentage point",
                 "DFF (line 22) is %g %% but the table gives %.2f %%", ff->ldt_dff, dff);
    }
    return CLS_OK;
}

static cls_status parse(ldt_parser *p, cls_farfield *ff) {
    cls_status st;
    ldt_sets sets;
    int first = 0, ns = 0;
    if ((st = parse_head(p, ff)) || (st = parse_dims(p, ff)) || (st = parse_lampsets(p, ff, &sets)) ||
        (st = parse_angles(p, ff, &first, &ns)) || (st = parse_intensities(p, ff, first, ns)))
        return st;
    return scale_and_check(p, ff, &sets);
}

cls_status cls_ldt_read(cls_farfield **out, cls_ctx *ctx, const char *path, cls_diags *diags) {
    if (!out) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_ldt_read: out is NULL");
    *out = NULL;
    if (!ctx || !path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_ldt_read: NULL argument");
    ldt_parser p = {ctx, path, diags, NULL, NULL, 0, 0, NULL};
    cls_status st = load(&p);
    cls_farfield *ff = NULL;
    if (st == CLS_OK) {
        ff = calloc(1, sizeof *ff);
        if (!ff) st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    }
    if (st == CLS_OK) {
        ff->format = strdup("ldt");
        ff->version = strdup("EULUMDAT");
        ff->source = strdup(path);
        if (!ff->format || !ff->version || !ff->source) st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    }
    if (st == CLS_OK) st = parse(&p, ff);
    free(p.line);
    free(p.buf);
    free(p.C);
    if (st != CLS_OK) { cls_farfield_free(ff); return st; }
    *out = ff;
    return CLS_OK;
}
