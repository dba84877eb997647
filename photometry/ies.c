/* IES LM-63 photometric file reader, every dialect seen in the wild (docs/PHOTOMETRY.md).
 *
 * The file is read whole (bounded), split into a header part (version line, keywords, free
 * text, up to the TILT= line) and a token part: everything after TILT= is numbers separated
 * by white space or commas, with line breaks anywhere. A first pass counts those tokens (and
 * notes the last one's line); the reader then walks them one at a time, each with its line for
 * messages, so memory is the file and its tables, nothing per token (issue 13: a token array
 * took 14 bytes of memory per byte of input). Counts are checked against fixed sanity bounds
 * and the context's limits, and against the tokens actually present, before any table is
 * allocated. */
#include "cls_photometry.h"

#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Hostile-input bounds without a field in cls_limits, far above real files (1° grids over
 * 360° have 361 angles). */
#define IES_MAX_ANGLES 10000
#define IES_MAX_TILT 10000
#define IES_MAX_LAMPS 100000
#define IES_MAX_FILE ((size_t)256 << 20)
#define IES_FEET_M 0.3048
#define HINT_TRUNC "the file is truncated, or a count earlier in the file (lamps, nv, nh, tilt pairs) is wrong"

typedef struct tok { const char *s; size_t len; long line; } tok;

/* A cursor over the tokens of [p, end): `cur` is token number `pos` of `n` (when pos < n). */
typedef struct toks {
    const char *p, *end; /* the text after cur */
    long line;           /* line number at p */
    tok cur;
    size_t n, pos;
    long last_tok_line;  /* line of the last token */
    long last_line;      /* line number of the file's last line */
    const char *file;    /* file these tokens come from (messages) */
} toks;

typedef struct reader {
    cls_ctx *ctx;
    const char *path;
    cls_diags *diags;
    cls_farfield *ff;
    int year;         /* 1986, 1991, 1995, 2002, 2019 */
    long tilt_line;
} reader;

/* ------------------------------------------------------------------ reporting */

static cls_status rfail(reader *r, cls_status st, const char *code, const char *file, long line,
                        const char *hint, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 7, 8)))
#endif
    ;
static cls_status rfail(reader *r, cls_status st, const char *code, const char *file, long line,
                        const char *hint, const char *fmt, ...) {
    char msg[1200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (r->diags) {
        /* a diagnostic's line refers to the IES file: errors in a tilt file name it instead */
        if (file != r->path)
            cls_diags_add(r->diags, CLS_DIAG_ERROR, code, r->tilt_line, hint, "%s:%ld: %s", file, line, msg);
        else
            cls_diags_add(r->diags, CLS_DIAG_ERROR, code, line, hint, "%s", msg);
    }
    if (hint) return cls_error(r->ctx, st, file, line, "%s — %s", msg, hint);
    return cls_error(r->ctx, st, file, line, "%s", msg);
}

static void rwarn(reader *r, const char *code, long line, const char *hint, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;
static void rwarn(reader *r, const char *code, long line, const char *hint, const char *fmt, ...) {
    char msg[1200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    /* warnings go to diags when the caller gives them, else to the context: never both,
       so a caller that prints both does not print them twice */
    if (r->diags) cls_diags_add(r->diags, CLS_DIAG_WARNING, code, line, hint, "%s", msg);
    else if (hint) cls_warn(r->ctx, r->path, line, "%s — %s", msg, hint);
    else cls_warn(r->ctx, r->path, line, "%s", msg);
}

static cls_status nomem(reader *r) {
    return cls_error(r->ctx, CLS_ERR_NOMEM, r->path, 0, "out of memory");
}

/* ------------------------------------------------------------------ file and tokens */

/* Reads a whole file (cls_read_file), NUL-terminated, with NUL bytes turned into spaces so
 * that string functions see all of it. Returns NULL with errno set on failure, and *too_big
 * when the file holds more than IES_MAX_FILE bytes. */
static char *slurp(const char *path, size_t *len, int *too_big) {
    char *buf = NULL;
    int e = cls_read_file(path, IES_MAX_FILE, &buf, len);
    *too_big = e == EFBIG;
    if (e) { errno = e; return NULL; }
    for (size_t i = 0; i < *len; i++) if (buf[i] == 0) buf[i] = ' ';
    return buf;
}

static int is_sep(char c) {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v' || c == ',';
}

/* The next token at or after *pp (NULL at the end); *line follows the line breaks passed. */
static const char *scan_token(const char **pp, const char *end, long *line, size_t *len) {
    const char *p = *pp;
    while (p < end) {
        if (*p == '\n' || (*p == '\r' && (p + 1 >= end || p[1] != '\n'))) { (*line)++; p++; continue; }
        if (is_sep(*p)) { p++; continue; }
        const char *s = p;
        while (p < end && !is_sep(*p)) p++;
        *len = (size_t)(p - s);
        *pp = p;
        return s;
    }
    *pp = p;
    return NULL;
}

/* Moves to the next token. */
static void tk_advance(toks *tk) {
    tk->pos++;
    size_t len = 0;
    long line = tk->line;
    const char *s = scan_token(&tk->p, tk->end, &line, &len);
    tk->line = line;
    tk->cur = (tok){s, len, line};
}

/* Counts the tokens of [p, end) (`line` is the line number at p) and stands on the first. */
static void tk_init(toks *tk, const char *p, const char *end, long line, const char *file) {
    memset(tk, 0, sizeof *tk);
    tk->file = file;
    const char *q = p;
    long l = line;
    size_t len;
    while (scan_token(&q, end, &l, &len)) {
        tk->n++;
        tk->last_tok_line = l;
    }
    tk->last_line = l;
    tk->p = p;
    tk->end = end;
    tk->line = line;
    tk->pos = (size_t)-1;
    tk_advance(tk); /* pos 0 */
}

/* The line of the token after cur (cur must exist and not be the last). */
static long tk_next_line(const toks *tk) {
    const char *q = tk->p;
    long l = tk->line;
    size_t len;
    return scan_token(&q, tk->end, &l, &len) ? l : tk->last_line;
}

/* A decimal number exactly (no hex, no inf/nan, nothing after it). */
static int tok_number(const tok *t, double *v) {
    char buf[80];
    if (t->len == 0 || t->len >= sizeof buf) return 0;
    for (size_t i = 0; i < t->len; i++) {
        char c = t->s[i];
        if (!(isdigit((unsigned char)c) || c == '.' || c == '+' || c == '-' || c == 'e' || c == 'E')) return 0;
    }
    memcpy(buf, t->s, t->len);
    buf[t->len] = 0;
    char *e;
    errno = 0;
    double x = strtod(buf, &e);
    if (e != buf + t->len || !isfinite(x)) return 0; /* underflow (ERANGE, tiny x) reads as ~0 */
    *v = x;
    return 1;
}

/* The next number; `what` names what was expected (used in the error). */
static cls_status next_num(reader *r, toks *tk, double *v, long *line, const char *what) {
    if (tk->pos >= tk->n)
        return rfail(r, CLS_ERR_INPUT, "ies.premature_eof", tk->file,
                     tk->n ? tk->last_tok_line : (tk->last_line > 0 ? tk->last_line : 1),
                     HINT_TRUNC, "premature end of file: expected %s", what);
    const tok *t = &tk->cur;
    if (!tok_number(t, v))
        return rfail(r, CLS_ERR_INPUT, "ies.bad_number", tk->file, t->line,
                     "values after TILT= are decimal numbers separated by spaces, line breaks or commas",
                     "'%.*s' is not a number (expected %s)", (int)(t->len > 40 ? 40 : t->len), t->s, what);
    if (line) *line = t->line;
    tk_advance(tk);
    return CLS_OK;
}

static cls_status next_int(reader *r, toks *tk, int *out, long min, long max, const char *code,
                           const char *what, const char *hint) {
    double v;
    long line;
    cls_status st = next_num(r, tk, &v, &line, what);
    if (st) return st;
    if (v != floor(v) || v < (double)min || v > (double)max)
        return rfail(r, CLS_ERR_INPUT, code, tk->file, line, hint, "%s is %g; expected a whole number in %ld..%ld",
                     what, v, min, max);
    *out = (int)v;
    return CLS_OK;
}

/* ------------------------------------------------------------------ header */

static char *trim(char *s) {
    while (*s && isspace((unsigned char)*s)) s++;
    size_t n = strlen(s);
    while (n && isspace((unsigned char)s[n - 1])) s[--n] = 0;
    return s;
}

/* The LM-63 year of a version line, 0 when the line is not one. */
static int version_year(const char *line, int *unknown) {
    char u[64];
    size_t k = 0;
    *unknown = 0;
    for (const char *p = line; *p && k + 1 < sizeof u; p++)
        if (!isspace((unsigned char)*p)) u[k++] = (char)toupper((unsigned char)*p);
    u[k] = 0;
    if (strncmp(u, "IESNA", 5) != 0 && strncmp(u, "IES:", 4) != 0) return 0;
    if (!strcmp(u, "IESNA91")) return 1991;
    if (!strcmp(u, "IESNA95")) return 1995;
    const char *lm = strstr(u, "LM-63-");
    if (lm) {
        int y = atoi(lm + 6);
        if (y == 1986 || y == 1991 || y == 1995 || y == 2002 || y == 2019) return y;
        if (y > 0 && y < 100) y += y < 50 ? 2000 : 1900;
        *unknown = 1;
        if (y >= 2019) return 2019;
        if (y >= 2002) return 2002;
        if (y >= 1995) return 1995;
        return 1991;
    }
    if (strncmp(u, "IESNA", 5) == 0 && isdigit((unsigned char)u[5])) {
        int y = atoi(u + 5);
        *unknown = 1;
        if (y < 100) y += y < 50 ? 2000 : 1900;
        if (y >= 2019) return 2019;
        if (y >= 2002) return 2002;
        if (y >= 1995) return 1995;
        return 1991;
    }
    *unknown = 1;
    return 2002;
}

static const char *version_name(int year) {
    switch (year) {
    case 1986: return "LM-63-1986";
    case 1991: return "LM-63-1991";
    case 1995: return "LM-63-1995";
    case 2019: return "LM-63-2019";
    default: return "LM-63-2002";
    }
}

static cls_status add_keyword(reader *r, const char *key, const char *value, long line) {
    cls_farfield *ff = r->ff;
    if (ff->nkeywords >= 1000000) return CLS_OK;
    cls_keyword *k = realloc(ff->keywords, (size_t)(ff->nkeywords + 1) * sizeof *k);
    if (!k) return nomem(r);
    ff->keywords = k;
    k[ff->nkeywords].key = strdup(key);
    k[ff->nkeywords].value = strdup(value);
    k[ff->nkeywords].line = line;
    if (!k[ff->nkeywords].key || !k[ff->nkeywords].value) {
        free(k[ff->nkeywords].key);
        free(k[ff->nkeywords].value);
        return nomem(r);
    }
    ff->nkeywords++;
    return CLS_OK;
}

/* [MORE] continues the previous keyword: joined with a line feed. */
static cls_status more_keyword(reader *r, const char *value, size_t max_string) {
    cls_keyword *k = &r->ff->keywords[r->ff->nkeywords - 1];
    size_t a = strlen(k->value), b = strlen(value);
    if (a + b + 1 > max_string) return CLS_OK; /* bounded: the rest is dropped */
    char *v = realloc(k->value, a + b + 2);
    if (!v) return nomem(r);
    v[a] = '\n';
    memcpy(v + a + 1, value, b + 1);
    k->value = v;
    return CLS_OK;
}

/* Parses "TILT = value" (case-insensitive); returns the value or NULL. */
static char *tilt_value(char *s) {
    if (strncasecmp(s, "TILT", 4) != 0) return NULL;
    s += 4;
    while (*s == ' ' || *s == '\t') s++;
    if (*s != '=') return NULL;
    return trim(s + 1);
}

/* ------------------------------------------------------------------ tilt */

static cls_status read_tilt_block(reader *r, toks *tk) {
    cls_farfield *ff = r->ff;
    cls_status st;
    long line;
    double g;
    if ((st = next_num(r, tk, &g, &line, "the tilt lamp-to-luminaire geometry (1, 2 or 3)"))) return st;
    if (g != floor(g) || g < 1 || g > 3)
        rwarn(r, "ies.bad_tilt_geometry", line, "LM-63: 1 vertical base-up or base-down, 2 horizontal, 3 horizontal tilted",
              "tilt lamp-to-luminaire geometry is %g, expected 1, 2 or 3", g);
    ff->tilt_geometry = (g >= -1e9 && g <= 1e9) ? (int)g : 0;
    if ((st = next_int(r, tk, &ff->ntilt, 0, IES_MAX_TILT, "ies.bad_count", "the number of tilt angle/factor pairs",
                       "the count of tilt pairs follows the geometry line"))) return st;
    if (ff->ntilt == 0) return CLS_OK;
    ff->tilt_angle = malloc((size_t)ff->ntilt * sizeof(double));
    ff->tilt_factor = malloc((size_t)ff->ntilt * sizeof(double));
    if (!ff->tilt_angle || !ff->tilt_factor) return nomem(r);
    char what[96];
    for (int i = 0; i < ff->ntilt; i++) {
        snprintf(what, sizeof what, "tilt angles: %d of %d read", i, ff->ntilt);
        if ((st = next_num(r, tk, &ff->tilt_angle[i], &line, what))) return st;
        if (i > 0 && !(ff->tilt_angle[i] > ff->tilt_angle[i - 1]))
            return rfail(r, CLS_ERR_INPUT, "ies.angles_not_ascending", tk->file, line,
                         "tilt angles must be strictly ascending",
                         "tilt angle %g (number %d) is not greater than the previous %g", ff->tilt_angle[i], i + 1,
                         ff->tilt_angle[i - 1]);
    }
    for (int i = 0; i < ff->ntilt; i++) {
        snprintf(what, sizeof what, "tilt multiplying factors: %d of %d read", i, ff->ntilt);
        if ((st = next_num(r, tk, &ff->tilt_factor[i], &line, what))) return st;
        if (ff->tilt_factor[i] < 0)
            rwarn(r, "ies.tilt_factor_negative", line, NULL, "tilt factor %g is negative", ff->tilt_factor[i]);
    }
    return CLS_OK;
}

static cls_status read_tilt_file(reader *r, const char *name) {
    char full[4096], dir[4096];
    const char *slash = strrchr(r->path, '/');
    if (!slash) snprintf(dir, sizeof dir, ".");
    else snprintf(dir, sizeof dir, "%.*s", slash == r->path ? 1 : (int)(slash - r->path), r->path);
    /* the tilt file lies in the IES file's folder unless cls_limits.allow_outside */
    char *res = NULL;
    int where = cls_path_inside(dir, name, &res);
    if (where < 0) { free(res); return nomem(r); }
    snprintf(full, sizeof full, "%s", res);
    free(res);
    if (where == 1 && !cls_ctx_limits(r->ctx)->allow_outside)
        return rfail(r, CLS_ERR_INPUT, "ies.tilt_file_outside", r->path, r->tilt_line,
                     "put the tilt file next to the IES file, or pass --allow-outside",
                     "TILT=%s leads outside the IES file's folder %s", name, dir);
    size_t len = 0;
    int too_big;
    char *buf = slurp(full, &len, &too_big);
    if (!buf)
        return rfail(r, CLS_ERR_INPUT, "ies.tilt_file_missing", r->path, r->tilt_line,
                     "put the tilt file next to the IES file, or replace the line by TILT=NONE or TILT=INCLUDE with the data",
                     "TILT=%s: tilt file %s cannot be read (%s)", name, full,
                     cls_input_error(errno));
    toks tk;
    tk_init(&tk, buf, buf + len, 1, full);
    cls_status st = CLS_OK;
    /* A tilt file may start with a line naming itself; skip leading non-numbers. */
    double dummy;
    while (tk.pos < tk.n && !tok_number(&tk.cur, &dummy)) {
        long l = tk.cur.line;
        while (tk.pos < tk.n && tk.cur.line == l) tk_advance(&tk);
    }
    st = read_tilt_block(r, &tk);
    free(buf);
    return st;
}

/* ------------------------------------------------------------------ the reader */

static int near(double a, double b) { return fabs(a - b) < 1e-6; }

static cls_status read_angles(reader *r, toks *tk, double *a, int n, const char *kind, double lo, double hi) {
    char what[128];
    long line;
    cls_status st;
    for (int i = 0; i < n; i++) {
        snprintf(what, sizeof what, "%s angles: %d of %d read", kind, i, n);
        if ((st = next_num(r, tk, &a[i], &line, what))) return st;
        if (a[i] < lo - 1e-9 || a[i] > hi + 1e-9)
            return rfail(r, CLS_ERR_INPUT, "ies.angle_out_of_range", tk->file, line,
                         "check the photometric type: the ranges differ for types A, B and C",
                         "%s angle %g (number %d) is outside %g..%g for this photometric type", kind, a[i], i + 1, lo, hi);
        if (i > 0 && !(a[i] > a[i - 1]))
            return rfail(r, CLS_ERR_INPUT, "ies.angles_not_ascending", tk->file, line,
                         "LM-63 lists angles in strictly ascending order; a count (nv, nh) may be wrong",
                         "%s angle %g (number %d) is not greater than the previous %g", kind, a[i], i + 1, a[i - 1]);
    }
    return CLS_OK;
}

static cls_status set_symmetry(reader *r, long hline) {
    cls_farfield *ff = r->ff;
    double f = ff->h_deg[0], l = ff->h_deg[ff->nh - 1];
    if (ff->nh == 1) {
        ff->symmetry = CLS_SYM_ROT;
        if (!near(f, 0))
            rwarn(r, "ies.single_plane_not_zero", hline, NULL,
                  "one horizontal angle, %g; read as rotationally symmetric", f);
        return CLS_OK;
    }
    if (ff->type == CLS_PHOT_C) {
        if (near(f, 0) && near(l, 90)) ff->symmetry = CLS_SYM_QUAD;
        else if (near(f, 0) && near(l, 180)) ff->symmetry = CLS_SYM_C0C180;
        else if (near(f, 90) && near(l, 270)) ff->symmetry = CLS_SYM_C90C270;
        else if (near(f, 0) && l > 180) {
            ff->symmetry = CLS_SYM_NONE;
            if (l < 360 - 1e-6 && 360 - l > 3 * (ff->h_deg[1] - ff->h_deg[0]))
                rwarn(r, "ies.incomplete_angle_set", hline, "the gap to C360 is interpolated",
                      "horizontal angles end at %g; the gap to 360 is wider than the spacing", l);
        } else
            return rfail(r, CLS_ERR_INPUT, "ies.incomplete_angle_set", r->path, hline,
                         "type C horizontal angles are 0 (one plane), 0..90, 0..180, 90..270 or 0..360",
                         "horizontal angles %g..%g match no LM-63 symmetry", f, l);
        return CLS_OK;
    }
    if (near(f, -90) && near(l, 90)) ff->symmetry = CLS_SYM_NONE;
    else if (near(f, 0) && near(l, 90)) ff->symmetry = CLS_SYM_C0C180; /* mirror about H = 0 */
    else
        return rfail(r, CLS_ERR_INPUT, "ies.incomplete_angle_set", r->path, hline,
                     "type A and B horizontal angles are -90..90, or 0..90 for a symmetric luminaire",
                     "horizontal angles %g..%g match no LM-63 type %c layout", f, l, ff->type == CLS_PHOT_B ? 'B' : 'A');
    return CLS_OK;
}

static int is_gen_type(int code) {
    static const int known[] = {100000, 100001, 100010, 100100, 101000, 101100,
                                110000, 110100, 111000, 111100};
    for (size_t i = 0; i < sizeof known / sizeof known[0]; i++) if (known[i] == code) return 1;
    return 0;
}

/* The header lines up to TILT=: the version line, keywords ([MORE] joined), free text;
 * *pos moves past the TILT= line, *tilt_value_out points at its value (inside buf). */
static cls_status parse_header(reader *r, char **pos, char *end, long *line_out, char **tilt_value_out) {
    cls_farfield *ff = r->ff;
    cls_limits *lim = cls_ctx_limits(r->ctx);
    /* header lines up to TILT= */
    long line = 0;
    int have_tilt = 0;
    char *tv = NULL, *p = *pos;
    cls_status st;
    while (p < end) {
        char *s = p;
        while (p < end && *p != '\n' && *p != '\r') p++;
        char *e = p;
        if (p < end && *p == '\r') p++;
        if (p < end && *p == '\n') p++;
        *e = 0;
        line++;
        if ((size_t)(e - s) > lim->max_string)
            return rfail(r, CLS_ERR_LIMIT, "ies.line_too_long", r->path, line, "raise cls_limits.max_string",
                         "header line of %zu bytes exceeds the limit of %zu", (size_t)(e - s), lim->max_string);
        char *t = trim(s);
        if (line == 1) {
            int unknown;
            int y = version_year(t, &unknown);
            if (y) {
                r->year = y;
                if (unknown)
                    rwarn(r, "ies.unknown_version", 1, NULL, "version line '%.60s' is not one of LM-63's; read as %s",
                          t, version_name(y));
                continue;
            }
            r->year = 1986;
            if (!tilt_value(t))
                rwarn(r, "ies.no_version_line", 1, "LM-63-1991 and later start with IESNA91, IESNA:LM-63-1995, "
                      "IESNA:LM-63-2002 or IES:LM-63-2019", "first line is not an IESNA version line; read as LM-63-1986 free text");
        }
        if ((tv = tilt_value(t)) != NULL) { have_tilt = 1; r->tilt_line = line; break; }
        if (!*t) continue;
        if (t[0] == '[') {
            char *close = strchr(t, ']');
            if (close) {
                *close = 0;
                char *key = trim(t + 1), *val = trim(close + 1);
                if (!strcasecmp(key, "MORE")) {
                    if (ff->nkeywords > 0) { if ((st = more_keyword(r, val, lim->max_string))) return st; }
                    else rwarn(r, "ies.more_without_keyword", line, NULL, "[MORE] with no keyword before it; ignored");
                    continue;
                }
                if ((st = add_keyword(r, key, val, line))) return st;
                continue;
            }
        }
        if (r->year != 1986)
            rwarn(r, "ies.not_a_keyword", line, "keyword lines look like [KEYWORD] text",
                  "header line is not a keyword line; kept as free text");
        if ((st = add_keyword(r, "_FREETEXT", t, line))) return st;
    }
    ff->version = strdup(version_name(r->year));
    if (!ff->version) return nomem(r);
    if (!have_tilt)
        return rfail(r, CLS_ERR_INPUT, "ies.missing_tilt", r->path, line > 0 ? line : 1,
                     "the keyword lines end with TILT=NONE, TILT=INCLUDE or TILT=<file>; the file may be truncated",
                     "premature end of file: no TILT= line in %ld header lines", line);

    if (r->year == 2019) {
        static const char *req[] = {"TEST", "TESTLAB", "ISSUEDATE", "MANUFAC"};
        for (int i = 0; i < 4; i++) {
            int found = 0;
            for (int k = 0; k < ff->nkeywords && !found; k++) found = !strcasecmp(ff->keywords[k].key, req[i]);
            if (!found)
                rwarn(r, "ies.missing_keyword", 1, "LM-63-2019 requires [TEST] [TESTLAB] [ISSUEDATE] [MANUFAC]",
                      "required keyword [%s] is missing", req[i]);
        }
    }
    *pos = p;
    *line_out = line;
    *tilt_value_out = tv;
    return CLS_OK;
}

/* TILT=NONE, TILT=INCLUDE (the block read from the token stream) or TILT=<file>. */
static cls_status parse_tilt(reader *r, toks *tk, const char *tv) {
    cls_farfield *ff = r->ff;
    cls_status st = CLS_OK;
    if (!strcasecmp(tv, "NONE")) ff->tilt_kind = 0;
    else if (!strcasecmp(tv, "INCLUDE")) { ff->tilt_kind = 1; st = read_tilt_block(r, tk); }
    else if (!*tv)
        st = rfail(r, CLS_ERR_INPUT, "ies.bad_tilt", r->path, r->tilt_line, "TILT=NONE, TILT=INCLUDE or TILT=<file>",
                   "TILT= has no value");
    else {
        ff->tilt_kind = 2;
        ff->tilt_file = strdup(tv);
        if (!ff->tilt_file) st = nomem(r);
        else st = read_tilt_file(r, tv);
    }
    return st;
}

/* The ten numbers after TILT: lamps, lumens per lamp, multiplier, the angle counts, types,
 * the opening, and the factors and watts; each number's line kept for later messages. */
typedef struct ies_line {
    int lamps, nv, nh, type, units;
    double lumens, cm, dims[3], bf, f2, watts;
    long l_lumens, l_cm, l_type, l_bf, l_f2;
} ies_line;

static cls_status parse_line10(reader *r, toks *tk, ies_line *q) {
    cls_status st;
    long ln;
    double x;
    if ((st = next_num(r, tk, &x, &ln, "the number of lamps"))) return st;
    if (x != floor(x) || x < 0 || x > IES_MAX_LAMPS) {
        return rfail(r, CLS_ERR_INPUT, "ies.bad_count", r->path, ln, "the first value after TILT (and its data) is the number of lamps",
                     "number of lamps is %g; expected a whole number in 0..%d", x, IES_MAX_LAMPS);
    }
    q->lamps = (int)x;
    if (q->lamps == 0) rwarn(r, "ies.bad_count", ln, NULL, "number of lamps is 0");
    if ((st = next_num(r, tk, &q->lumens, &q->l_lumens, "lumens per lamp"))) return st;
    if ((st = next_num(r, tk, &q->cm, &q->l_cm, "the candela multiplier"))) return st;
    if ((st = next_int(r, tk, &q->nv, 1, IES_MAX_ANGLES, "ies.bad_count", "the number of vertical angles",
                       "nv and nh are the 4th and 5th values of the line after TILT"))) return st;
    if ((st = next_int(r, tk, &q->nh, 1, IES_MAX_ANGLES, "ies.bad_count", "the number of horizontal angles",
                       "nv and nh are the 4th and 5th values of the line after TILT"))) return st;
    if ((st = next_num(r, tk, &x, &q->l_type, "the photometric type (1 = C, 2 = B, 3 = A)"))) return st;
    if (!(x == 1 || x == 2 || x == 3)) {
        return rfail(r, CLS_ERR_INPUT, "ies.bad_photometric_type", r->path, q->l_type, "1 = type C, 2 = type B, 3 = type A",
                     "photometric type is %g", x);
    }
    q->type = (int)x;
    if ((st = next_num(r, tk, &x, &ln, "the units type (1 = feet, 2 = metres)"))) return st;
    if (!(x == 1 || x == 2)) {
        return rfail(r, CLS_ERR_INPUT, "ies.bad_units", r->path, ln, "1 = feet, 2 = metres", "units type is %g", x);
    }
    q->units = (int)x;
    static const char *dimname[3] = {"the luminous opening width", "the luminous opening length",
                                     "the luminous opening height"};
    for (int i = 0; i < 3; i++)
        if ((st = next_num(r, tk, &q->dims[i], &ln, dimname[i]))) return st;
    if ((st = next_num(r, tk, &q->bf, &q->l_bf, "the ballast factor"))) return st;
    if ((st = next_num(r, tk, &q->f2, &q->l_f2, r->year == 2019 ? "the file generation type" : "the ballast-lamp photometric factor")))
        return st;
    if ((st = next_num(r, tk, &q->watts, &ln, "input watts"))) return st;
    return CLS_OK;
}

/* The angles (checked, the symmetry set from them) and the candela table into ff->raw; a
 * table shorter than nv x nh is still read through, so that a bad value is reported before
 * the end of the file. */
static cls_status parse_table(reader *r, toks *tk, const ies_line *q) {
    cls_farfield *ff = r->ff;
    cls_limits *lim = cls_ctx_limits(r->ctx);
    cls_status st;
    long ln;
    int nv = q->nv, nh = q->nh, type = q->type;
    size_t cells;
    if (!cls_size_mul(&cells, (size_t)nv, (size_t)nh) || cells > lim->max_grid_cells) {
        return rfail(r, CLS_ERR_LIMIT, "ies.too_large", r->path, q->l_type, "raise cls_limits.max_grid_cells",
                     "%d x %d candela values exceed the limit of %zu", nv, nh, lim->max_grid_cells);
    }
    ff->type = (cls_phot_type)type;
    ff->nv = nv;
    ff->nh = nh;
    ff->v_deg = malloc((size_t)nv * sizeof(double));
    ff->h_deg = malloc((size_t)nh * sizeof(double));
    if (!ff->v_deg || !ff->h_deg) return nomem(r);
    double vlo = -90, vhi = type == CLS_PHOT_C ? 180 : 90;
    double hlo = type == CLS_PHOT_C ? 0 : -180, hhi = type == CLS_PHOT_C ? 360 : 180;
    if ((st = read_angles(r, tk, ff->v_deg, nv, "vertical", vlo, vhi))) return st;
    long hline = tk->pos < tk->n ? tk->cur.line : tk->last_line;
    if ((st = read_angles(r, tk, ff->h_deg, nh, "horizontal", hlo, hhi))) return st;
    if ((st = set_symmetry(r, hline))) return st;

    /* enough values for the table? if not, still check them (a letter is a better message
       than an end of file), then name the plane that is short */
    size_t left = tk->n - tk->pos;
    int short_table = left < cells;
    if (!short_table) {
        ff->raw = malloc(cells * sizeof(double));
        ff->cd = malloc(cells * sizeof(double));
        if (!ff->raw || !ff->cd) return nomem(r);
    }
    int negatives = 0;
    long neg_line = 0;
    for (size_t i = 0; i < cells; i++) {
        char what[160];
        int ih = (int)(i / (size_t)nv), iv = (int)(i % (size_t)nv);
        snprintf(what, sizeof what, "candela values for horizontal angle %g: %d of %d read", ff->h_deg[ih], iv, nv);
        double v;
        if ((st = next_num(r, tk, &v, &ln, what))) return st;
        if (v < 0 && !negatives++) neg_line = ln;
        if (!short_table) ff->raw[i] = v;
    }
    if (negatives)
        rwarn(r, "ies.negative_candela", neg_line, NULL, "%d negative candela values (first on this line)", negatives);
    if (tk->pos < tk->n) {
        const tok *t = &tk->cur;
        if (!(t->len == 3 && !strncasecmp(t->s, "END", 3)))
            rwarn(r, "ies.trailing_data", t->line, "nv or nh may be too small",
                  "%zu values after the candela table, starting with '%.*s'", tk->n - tk->pos,
                  (int)(t->len > 20 ? 20 : t->len), t->s);
        else if (tk->pos + 1 < tk->n)
            rwarn(r, "ies.trailing_data", tk_next_line(tk), NULL, "%zu tokens after END ignored", tk->n - tk->pos - 1);
    }
    return CLS_OK;
}

/* The factors (absolute or relative photometry, multiplier, ballast and ballast-lamp factors,
 * LM-63-2019's file generation type), the candela values scaled, the opening in metres and
 * one lamp set. */
static cls_status apply_factors(reader *r, const ies_line *q) {
    cls_farfield *ff = r->ff;
    /* factors and warnings that let reading continue */
    if (q->lumens == -1) {
        ff->absolute = 1;
        ff->lamp_flux_lm = NAN;
    } else if (q->lumens <= 0) {
        rwarn(r, "ies.lumens_nonpositive", q->l_lumens, "-1 means absolute photometry; read as absolute",
              "lumens per lamp is %g", q->lumens);
        ff->absolute = 1;
        ff->lamp_flux_lm = NAN;
    } else {
        ff->absolute = 0;
        ff->lamp_flux_lm = q->lamps * q->lumens;
    }
    if (q->cm <= 0)
        rwarn(r, "ies.multiplier_nonpositive", q->l_cm, "applied as it is: every candela value becomes zero or negative",
              "candela multiplier is %g", q->cm);
    if (q->bf <= 0)
        rwarn(r, "ies.ballast_factor_nonpositive", q->l_bf, "applied as it is", "ballast factor is %g", q->bf);
    double blf = 1.0;
    if (r->year == 2019) {
        ff->file_generation = (int)lround(q->f2 * 1e5);
        if (!is_gen_type(ff->file_generation))
            rwarn(r, "ies.unknown_file_generation", q->l_f2, "LM-63-2019 codes: 1.00001 undefined, 1.00010 simulation, "
                  "1.0xxxx unaccredited laboratory, 1.1xxxx accredited laboratory",
                  "file generation type %.5f is not one of LM-63-2019's (not applied as a factor)", q->f2);
    } else {
        blf = q->f2;
        if (blf <= 0)
            rwarn(r, "ies.ballast_lamp_factor_nonpositive", q->l_f2, "applied as it is", "ballast-lamp photometric factor is %g", blf);
    }
    ff->ballast_factor = q->bf;
    ff->input_watts = q->watts;
    ff->multiplier = q->cm * q->bf * blf;
    size_t cells = (size_t)q->nv * (size_t)q->nh;
    for (size_t i = 0; i < cells; i++) ff->cd[i] = ff->raw[i] * ff->multiplier;
    double scale = q->units == 1 ? IES_FEET_M : 1.0;
    ff->width_m = q->dims[0] * scale;
    ff->length_m = q->dims[1] * scale;
    ff->height_m = q->dims[2] * scale;

    /* one lamp set, so that EULUMDAT-minded consumers find the lamp data where they look */
    ff->lampsets = calloc(1, sizeof *ff->lampsets);
    if (!ff->lampsets) return nomem(r);
    ff->nlampsets = 1;
    ff->lampsets[0].count = q->lamps;
    ff->lampsets[0].flux_lm = ff->lamp_flux_lm;
    ff->lampsets[0].watts = q->watts;
    for (int k = 0; k < ff->nkeywords; k++)
        if (!strcasecmp(ff->keywords[k].key, "LAMP") && ff->keywords[k].value[0]) {
            ff->lampsets[0].type = strdup(ff->keywords[k].value);
            if (!ff->lampsets[0].type) return nomem(r);
            break;
        }
    return CLS_OK;
}

static cls_status parse(reader *r, char *buf, size_t len) {
    char *p = buf, *end = buf + len;
    if (len >= 3 && (unsigned char)p[0] == 0xEF && (unsigned char)p[1] == 0xBB && (unsigned char)p[2] == 0xBF) p += 3;
    long line = 0;
    char *tv = NULL;
    cls_status st = parse_header(r, &p, end, &line, &tv);
    if (st) return st;
    toks tk;
    tk_init(&tk, p, end, line + 1, r->path);
    tk.last_line = line; /* premature ends name the last line with a value, else the TILT line */
    ies_line q;
    if ((st = parse_tilt(r, &tk, tv)) || (st = parse_line10(r, &tk, &q)) || (st = parse_table(r, &tk, &q))) return st;
    return apply_factors(r, &q);
}

cls_status cls_ies_read(cls_farfield **out, cls_ctx *ctx, const char *path, cls_diags *diags) {
    if (!out || !ctx || !path) return ctx ? cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_ies_read: NULL argument") : CLS_ERR_USAGE;
    *out = NULL;
    reader r = {ctx, path, diags, NULL, 0, 0};
    size_t len = 0;
    int too_big;
    char *buf = slurp(path, &len, &too_big);
    if (!buf) {
        if (too_big)
            return rfail(&r, CLS_ERR_LIMIT, "ies.too_large", path, 0, "IES files are text of at most a few MB",
                         "file is larger than %zu MiB", IES_MAX_FILE >> 20);
        int e = errno;
        return rfail(&r, CLS_ERR_IO, "ies.cannot_open", path, 0, "check the path and permissions",
                     "cannot read the file (%s)", cls_input_error(e));
    }
    cls_farfield *ff = calloc(1, sizeof *ff);
    if (!ff) { free(buf); return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory"); }
    r.ff = ff;
    ff->lamp_flux_lm = NAN;
    ff->ballast_factor = 1;
    ff->multiplier = 1;
    ff->ldt_dc = ff->ldt_dg = ff->ldt_dff = ff->ldt_lorl = ff->ldt_conversion = ff->ldt_tilt = NAN;
    for (int i = 0; i < 10; i++) ff->ldt_direct_ratios[i] = NAN;
    for (int i = 0; i < 3; i++) ff->ldt_lum_dims[i] = NAN;
    for (int i = 0; i < 4; i++) ff->ldt_area_heights[i] = NAN;
    ff->format = strdup("ies");
    ff->source = strdup(path);
    cls_status st = (!ff->format || !ff->source) ? nomem(&r) : parse(&r, buf, len);
    free(buf);
    if (st) { cls_farfield_free(ff); return st; }
    *out = ff;
    return CLS_OK;
}
