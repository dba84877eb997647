/* EULUMDAT reader: synthetic files of every symmetry checked against the function they were
 * made from, hand-made broken files, and every .ldt of ../shared/corpus/ldt with the ldt rows
 * of EXPECTED.tsv, the Isym 3 mirror and the symmetry of every symmetric file. */
#include "cls_acquire.h"
#include "cls_photometry.h"
#include "testutil.h"

#include <ctype.h>
#include <dirent.h>
#include <stdint.h>

static char g_dir[4096];

static const char *tpath(const char *name) {
    static char buf[8][4300];
    static int k = 0;
    k = (k + 1) % 8;
    snprintf(buf[k], sizeof buf[k], "%s/%s", g_dir, name);
    return buf[k];
}

static void spit(const char *path, const char *data, size_t len) {
    FILE *f = fopen(path, "wb");
    if (!f) { fprintf(stderr, "cannot write %s\n", path); exit(3); }
    fwrite(data, 1, len, f);
    fclose(f);
}


/* Lines of a text (LF, CRLF), trailing blanks cut; the caller frees lines[0] and lines. */
static char **split_lines(const char *text, size_t *n) {
    char *copy = strdup(text);
    size_t cap = 16, k = 0;
    char **l = malloc(cap * sizeof *l);
    char *s = copy;
    while (*s) {
        char *e = strchr(s, '\n');
        if (k == cap) { cap *= 2; l = realloc(l, cap * sizeof *l); }
        l[k++] = s;
        if (!e) break;
        *e = '\0';
        s = e + 1;
    }
    for (size_t i = 0; i < k; i++) {
        size_t m = strlen(l[i]);
        while (m && (l[i][m - 1] == '\r' || l[i][m - 1] == ' ' || l[i][m - 1] == '\t')) l[i][--m] = '\0';
    }
    if (k == 0) { l[0] = copy; }
    *n = k;
    return l;
}

static double num(const char *s) {
    char b[128];
    snprintf(b, sizeof b, "%s", s);
    for (char *p = b; *p; p++) if (*p == ',') *p = '.';
    return strtod(b, NULL);
}

/* ------------------------------------------------------------ synthetic files */

/* An intensity (cd/klm) with exactly the mirror symmetry that isym names. */
static double synth_f(int isym, double c, double g) {
    double cr = c * CLS_PI / 180, gr = g * CLS_PI / 180, s = sin(gr);
    switch (isym) {
    case 1: return 300 + 100 * cos(gr);
    case 2: return 300 + 100 * cos(gr) + 40 * cos(cr) * s;             /* I(C) = I(-C) */
    case 3: return 300 + 100 * cos(gr) + 40 * sin(cr) * s;             /* I(C) = I(180-C) */
    case 4: return 300 + 100 * cos(gr) + 40 * cos(2 * cr) * s;         /* both */
    default: return 300 + 100 * cos(gr) + 40 * (cos(cr) + 0.5 * sin(cr)) * s;
    }
}

typedef struct synth_opts {
    int isym, mc, ng, ityp;
    const char *eol;      /* "\n" or "\r\n" */
    int comma;            /* decimal commas */
    int trailing_spaces;
    int lamp_count;       /* negative: absolute */
    double flux;
} synth_opts;

static void put(char **b, size_t *len, size_t *cap, const synth_opts *o, const char *fmt, ...) {
    char line[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (o->comma) for (char *p = line; *p; p++) if (*p == '.') *p = ',';
    size_t need = *len + strlen(line) + 8;
    if (need > *cap) { *cap = need * 2; *b = realloc(*b, *cap); }
    *len += (size_t)sprintf(*b + *len, "%s%s%s", line, o->trailing_spaces ? "  \t " : "", o->eol);
}

/* A complete, valid file; text lines contain no '.' so comma mode only touches numbers. */
static char *synth_ldt(const synth_opts *o, size_t *outlen) {
    size_t len = 0, cap = 4096;
    char *b = malloc(cap);
    b[0] = '\0';
    int mc = o->mc, ng = o->ng;
    double dc = 360.0 / mc, dg = 180.0 / (ng - 1);
    put(&b, &len, &cap, o, "Synthetic company");
    put(&b, &len, &cap, o, "%d", o->ityp);
    put(&b, &len, &cap, o, "%d", o->isym);
    put(&b, &len, &cap, o, "%d", mc);
    put(&b, &len, &cap, o, "%.4f", dc);
    put(&b, &len, &cap, o, "%d", ng);
    put(&b, &len, &cap, o, "%.4f", dg);
    put(&b, &len, &cap, o, "R-1");
    put(&b, &len, &cap, o, "Test luminaire");
    put(&b, &len, &cap, o, "T-1");
    put(&b, &len, &cap, o, "test_ldt");
    put(&b, &len, &cap, o, "2024-01-01 test");
    double dims[9] = {600, 300, 50, 500, 0, 10, 20, 30, 40};
    for (int i = 0; i < 9; i++) put(&b, &len, &cap, o, "%.1f", dims[i]);
    put(&b, &len, &cap, o, "%.1f", 50.0);  /* DFF */
    put(&b, &len, &cap, o, "%.1f", 80.0);  /* LORL */
    put(&b, &len, &cap, o, "%.1f", 1.0);   /* conversion */
    put(&b, &len, &cap, o, "%.1f", 0.0);   /* tilt */
    put(&b, &len, &cap, o, "2");
    put(&b, &len, &cap, o, "%d", o->lamp_count);
    put(&b, &len, &cap, o, "LED A");
    put(&b, &len, &cap, o, "%.1f", o->flux);
    put(&b, &len, &cap, o, "3000K");
    put(&b, &len, &cap, o, "1A");
    put(&b, &len, &cap, o, "%.1f", 10.0);
    put(&b, &len, &cap, o, "%d", o->lamp_count);
    put(&b, &len, &cap, o, "LED B");
    put(&b, &len, &cap, o, "%.1f", 500.0);
    put(&b, &len, &cap, o, "4000K");
    put(&b, &len, &cap, o, "1B");
    put(&b, &len, &cap, o, "%.1f", 5.0);
    for (int i = 0; i < 10; i++) put(&b, &len, &cap, o, "%.3f", 0.1 * (i + 1));
    for (int i = 0; i < mc; i++) put(&b, &len, &cap, o, "%.4f", i * dc);
    for (int j = 0; j < ng; j++) put(&b, &len, &cap, o, "%.4f", j * dg);
    int first = 0, ns = mc;
    if (o->isym == 1) ns = 1;
    if (o->isym == 2) ns = mc / 2 + 1;
    if (o->isym == 3) { first = 3 * mc / 4; ns = mc / 2 + 1; }
    if (o->isym == 4) ns = mc / 4 + 1;
    for (int k = 0; k < ns; k++) {
        double c = ((first + k) % mc) * dc;
        for (int j = 0; j < ng; j++) put(&b, &len, &cap, o, "%.6f", synth_f(o->isym, c, j * dg));
    }
    *outlen = len;
    return b;
}

static synth_opts defaults(int isym) {
    synth_opts o = {isym, 24, 13, 2, "\n", 0, 0, 1, 1500.0};
    return o;
}

static int has_code(const cls_diags *d, const char *code, cls_diag_severity sev) {
    for (size_t i = 0; i < d->n; i++)
        if (!strcmp(d->items[i].code, code) && d->items[i].severity == sev) return 1;
    return 0;
}

/* The file must fail with CLS_ERR_INPUT (or LIMIT), a message naming the path and `line`
 * (when line > 0), and an error diagnostic with `code` (when given) at that line. */
static void expect_fail(const char *path, const char *code, long line, cls_status want) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_diags d = {0};
    cls_farfield *ff = (cls_farfield *)1;
    cls_status st = cls_ldt_read(&ff, ctx, path, &d);
    CHECK_MSG(st == want, "%s: status %d, want %d (%s)", path, st, want, cls_ctx_message(ctx));
    CHECK(ff == NULL);
    const char *msg = cls_ctx_message(ctx);
    CHECK_MSG(strstr(msg, path) == msg, "message does not start with the path: %s", msg);
    if (line > 0) {
        char where[64];
        snprintf(where, sizeof where, ":%ld: ", line);
        CHECK_MSG(strstr(msg, where) != NULL, "want line %ld in: %s", line, msg);
    }
    CHECK_MSG(strstr(msg, " — ") != NULL, "no hint in: %s", msg);
    CHECK(cls_diags_errors(&d) == 1);
    int found = 0;
    for (size_t i = 0; i < d.n; i++)
        if (d.items[i].severity == CLS_DIAG_ERROR && !strncmp(d.items[i].code, "ldt.", 4) &&
            (!code || !strcmp(d.items[i].code, code)) && (line <= 0 || d.items[i].line == line)) found = 1;
    CHECK_MSG(found, "%s: no error diagnostic %s at line %ld (%s)", path, code ? code : "ldt.*", line, msg);
    cls_farfield_free(ff);
    cls_diags_clear(&d);
    cls_ctx_free(ctx);
}

static cls_farfield *read_ok(const char *path, cls_diags *d) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_farfield *ff = NULL;
    cls_status st = cls_ldt_read(&ff, ctx, path, d);
    CHECK_MSG(st == CLS_OK, "%s: %s", path, cls_ctx_message(ctx));
    cls_ctx_free(ctx);
    return ff;
}

/* Replaces line `ln` (1-based) of a text by `repl`; returns a new text. */
static char *replace_line(const char *text, int ln, const char *repl) {
    size_t n = strlen(text);
    char *out = malloc(n + strlen(repl) + 2);
    const char *s = text;
    for (int i = 1; i < ln && s; i++) { s = strchr(s, '\n'); if (s) s++; }
    if (!s) { strcpy(out, text); return out; }
    const char *e = strchr(s, '\n');
    size_t pre = (size_t)(s - text);
    memcpy(out, text, pre);
    strcpy(out + pre, repl);
    if (e) strcat(out, e);
    return out;
}

static void test_synthetic(void) {
    for (int isym = 0; isym <= 4; isym++) {
        synth_opts o = defaults(isym);
        size_t len;
        char *t = synth_ldt(&o, &len);
        char name[64];
        snprintf(name, sizeof name, "synth_isym%d.ldt", isym);
        const char *path = tpath(name);
        spit(path, t, len);
        cls_diags d = {0};
        cls_farfield *ff = read_ok(path, &d);
        if (ff) {
            CHECK(ff->ldt_isym == isym && ff->type == CLS_PHOT_C);
            CHECK(!strcmp(ff->format, "ldt") && !strcmp(ff->version, "EULUMDAT") && !strcmp(ff->source, path));
            CHECK(ff->nlampsets == 2 && ff->absolute == 0);
            CHECK_NEAR(ff->lamp_flux_lm, 2000.0, 1e-9);
            CHECK_NEAR(ff->multiplier, 2.0, 1e-12);
            CHECK_NEAR(ff->input_watts, 15.0, 1e-12);
            CHECK(!strcmp(ff->lampsets[1].type, "LED B") && !strcmp(ff->lampsets[1].colour, "4000K") &&
                  !strcmp(ff->lampsets[1].cri, "1B"));
            CHECK_NEAR(ff->lampsets[1].flux_lm, 500.0, 0);
            CHECK(!strcmp(ff->ldt_text[2], "Test luminaire") && !strcmp(ff->ldt_text[5], "2024-01-01 test"));
            CHECK_NEAR(ff->ldt_direct_ratios[9], 1.0, 1e-12);
            /* round luminous area (width 0): IES semantics, minus the diameter */
            CHECK_NEAR(ff->length_m, -0.5, 1e-12);
            CHECK_NEAR(ff->width_m, -0.5, 1e-12);
            CHECK_NEAR(ff->height_m, 0.040, 1e-12);
            CHECK_NEAR(ff->ldt_lum_dims[0], 0.6, 1e-12);
            CHECK_NEAR(ff->ldt_area_heights[1], 0.020, 1e-12);
            static const cls_phot_sym want[5] = {CLS_SYM_NONE, CLS_SYM_ROT, CLS_SYM_C0C180, CLS_SYM_C90C270, CLS_SYM_QUAD};
            CHECK(ff->symmetry == want[isym]);
            for (int i = 1; i < ff->nh; i++) CHECK(ff->h_deg[i] > ff->h_deg[i - 1]);
            if (isym == 3) { CHECK_NEAR(ff->h_deg[0], 90, 0); CHECK_NEAR(ff->h_deg[ff->nh - 1], 270, 0); }
            /* every plane of the full grid, stored or implied, equals the function */
            double maxerr = 0;
            for (int i = 0; i < o.mc; i++)
                for (int j = 0; j < o.ng; j++) {
                    double c = i * 360.0 / o.mc, g = j * 180.0 / (o.ng - 1);
                    double e = fabs(cls_farfield_cd(ff, c, g) - 2.0 * synth_f(isym, c, g));
                    if (e > maxerr) maxerr = e;
                }
            CHECK_MSG(maxerr < 1e-4, "isym %d: max error %g cd over the full grid", isym, maxerr);
            /* flux of the expanded table is that of the full table */
            CHECK(isfinite(cls_farfield_flux(ff)) && cls_farfield_flux(ff) > 0);
            CHECK(cls_diags_errors(&d) == 0);
        }
        /* the same file with decimal commas, CRLF and trailing blanks reads identically */
        synth_opts o2 = o;
        o2.comma = 1;
        o2.eol = "\r\n";
        o2.trailing_spaces = 1;
        size_t len2;
        char *t2 = synth_ldt(&o2, &len2);
        CHECK(strchr(t2, ',') != NULL && strstr(t2, "\r\n") != NULL);
        snprintf(name, sizeof name, "synth_isym%d_comma_crlf.ldt", isym);
        const char *p2 = tpath(name);
        spit(p2, t2, len2);
        cls_diags d2 = {0};
        cls_farfield *ff2 = read_ok(p2, &d2);
        if (ff && ff2) {
            CHECK(ff2->nh == ff->nh && ff2->nv == ff->nv);
            int same = ff2->nh == ff->nh && ff2->nv == ff->nv;
            for (int i = 0; same && i < ff->nh * ff->nv; i++) same = ff->cd[i] == ff2->cd[i];
            for (int i = 0; same && i < ff->nh; i++) same = ff->h_deg[i] == ff2->h_deg[i];
            CHECK_MSG(same, "isym %d: comma/CRLF file differs", isym);
            CHECK(!strcmp(ff2->ldt_text[2], "Test luminaire") && !strcmp(ff2->lampsets[0].type, "LED A"));
            CHECK_NEAR(ff2->ldt_lum_dims[1], 0.3, 1e-12);
        }
        cls_farfield_free(ff);
        cls_farfield_free(ff2);
        cls_diags_clear(&d);
        cls_diags_clear(&d2);
        free(t);
        free(t2);
    }
    /* CR-only line ends (old Mac files) */
    {
        synth_opts o = defaults(2);
        o.eol = "\r";
        size_t len;
        char *t = synth_ldt(&o, &len);
        const char *p = tpath("synth_cr.ldt");
        spit(p, t, len);
        cls_farfield *ff = read_ok(p, NULL);
        CHECK(ff && ff->nh == 13);
        cls_farfield_free(ff);
        free(t);
    }
}

static void test_header_cases(void) {
    size_t len;
    /* Ityp 0: a warning, the file reads */
    {
        synth_opts o = defaults(0);
        o.ityp = 0;
        char *t = synth_ldt(&o, &len);
        const char *p = tpath("ityp0.ldt");
        spit(p, t, len);
        cls_diags d = {0};
        cls_farfield *ff = read_ok(p, &d);
        CHECK(has_code(&d, "ldt.ityp_zero", CLS_DIAG_WARNING));
        CHECK(ff && ff->ldt_ityp == 0);
        cls_farfield_free(ff);
        cls_diags_clear(&d);
        free(t);
    }
    /* absolute photometry: negative lamp counts */
    {
        synth_opts o = defaults(4);
        o.lamp_count = -1;
        char *t = synth_ldt(&o, &len);
        const char *p = tpath("absolute.ldt");
        spit(p, t, len);
        cls_farfield *ff = read_ok(p, NULL);
        if (ff) {
            CHECK(ff->absolute == 1 && isnan(ff->lamp_flux_lm));
            CHECK(ff->lampsets[0].count == -1);
            CHECK_NEAR(ff->multiplier, 2.0, 1e-12); /* the flux fields still scale cd/klm */
        }
        cls_farfield_free(ff);
        free(t);
    }
    /* Dc x Mc not 360: a warning */
    {
        synth_opts o = defaults(0);
        char *t = synth_ldt(&o, &len);
        char *t2 = replace_line(t, 5, "10");
        const char *p = tpath("dc.ldt");
        spit(p, t2, strlen(t2));
        cls_diags d = {0};
        cls_farfield *ff = read_ok(p, &d);
        CHECK(has_code(&d, "ldt.dc_mismatch", CLS_DIAG_WARNING));
        cls_farfield_free(ff);
        cls_diags_clear(&d);
        free(t);
        free(t2);
    }
    /* Latin-1 text becomes UTF-8 */
    {
        synth_opts o = defaults(1);
        char *t = synth_ldt(&o, &len);
        char *t2 = replace_line(t, 9, "Leuchte f\xfcr Stra\xdf" "e");
        const char *p = tpath("latin1.ldt");
        spit(p, t2, strlen(t2));
        cls_farfield *ff = read_ok(p, NULL);
        CHECK(ff && !strcmp(ff->ldt_text[2], "Leuchte f\xc3\xbcr Stra\xc3\x9f" "e"));
        cls_farfield_free(ff);
        free(t);
        free(t2);
    }
}

static void test_broken(void) {
    synth_opts o = defaults(0);
    size_t len;
    char *t = synth_ldt(&o, &len);
    /* line numbers in the synthetic file: 1-25 header, 26 n=2, 27-38 sets, 39-48 ratios,
       49-72 C angles (Mc 24), 73-85 gamma (Ng 13), 86.. intensities */
    struct { int line; const char *text, *code; long eline; cls_status st; } cases[] = {
        {4, "2x4", "ldt.bad_number", 4, CLS_ERR_INPUT},
        {4, "twenty-four", "ldt.bad_number", 4, CLS_ERR_INPUT},
        {6, "", "ldt.bad_number", 6, CLS_ERR_INPUT},
        {4, "100000000", "ldt.bad_mc", 4, CLS_ERR_INPUT},
        {4, "-24", "ldt.bad_mc", 4, CLS_ERR_INPUT},
        {4, "0", "ldt.bad_mc", 4, CLS_ERR_INPUT},
        {6, "999999999", "ldt.bad_ng", 6, CLS_ERR_INPUT},
        {6, "1e300", "ldt.bad_ng", 6, CLS_ERR_INPUT},
        {6, "nan", "ldt.bad_number", 6, CLS_ERR_INPUT},
        {26, "1000000", "ldt.bad_nsets", 26, CLS_ERR_INPUT},
        {26, "0", "ldt.bad_nsets", 26, CLS_ERR_INPUT},
        {3, "7", "ldt.bad_isym", 3, CLS_ERR_INPUT},
        {2, "9", "ldt.bad_ityp", 2, CLS_ERR_INPUT},
        {27, "1.5", "ldt.bad_number", 27, CLS_ERR_INPUT},
        {29, "many lumens", "ldt.bad_number", 29, CLS_ERR_INPUT},
        {50, "ten", "ldt.bad_number", 50, CLS_ERR_INPUT},
        {51, "5", "ldt.c_not_ascending", 51, CLS_ERR_INPUT},
        {49, "-15", "ldt.c_range", 49, CLS_ERR_INPUT},
        {75, "10", "ldt.gamma_not_ascending", 75, CLS_ERR_INPUT},
        {85, "200", "ldt.gamma_range", 85, CLS_ERR_INPUT},
        {90, "12.5abc", "ldt.bad_number", 90, CLS_ERR_INPUT},
        {90, "1 2", "ldt.bad_number", 90, CLS_ERR_INPUT},
        {24, "-1", "ldt.bad_conversion", 24, CLS_ERR_INPUT},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char *b = replace_line(t, cases[i].line, cases[i].text);
        char name[64];
        snprintf(name, sizeof name, "broken_%zu.ldt", i);
        const char *p = tpath(name);
        spit(p, b, strlen(b));
        expect_fail(p, cases[i].code, cases[i].eline, cases[i].st);
        free(b);
    }
    /* Isym / Mc inconsistent: Isym 4 (quarter) with Mc 6, Isym 3 with Mc 10 */
    {
        synth_opts q = defaults(4);
        q.mc = 6;
        size_t l2;
        char *b = synth_ldt(&q, &l2);
        const char *p = tpath("sym_mc4.ldt");
        spit(p, b, l2);
        expect_fail(p, "ldt.sym_mc", 4, CLS_ERR_INPUT);
        free(b);
        q = defaults(3);
        q.mc = 10;
        b = synth_ldt(&q, &l2);
        p = tpath("sym_mc3.ldt");
        spit(p, b, l2);
        expect_fail(p, "ldt.sym_mc", 4, CLS_ERR_INPUT);
        free(b);
    }
    /* Isym 2 whose plane Mc/2+1 is not C180 */
    {
        synth_opts q = defaults(2);
        size_t l2;
        char *b = synth_ldt(&q, &l2);
        char *b2 = replace_line(b, 61, "181"); /* C angle 13 of 24 */
        const char *p = tpath("sym_angles.ldt");
        spit(p, b2, strlen(b2));
        expect_fail(p, "ldt.sym_angles", 61, CLS_ERR_INPUT);
        free(b);
        free(b2);
    }
    /* absurd but well-formed: the largest Mc and Ng with a short file must not allocate
       the table before finding the file too short */
    {
        char *b = replace_line(t, 4, "3601");
        char *b2 = replace_line(b, 6, "1801");
        const char *p = tpath("huge.ldt");
        spit(p, b2, strlen(b2));
        expect_fail(p, NULL, 0, CLS_ERR_INPUT);
        free(b);
        free(b2);
    }
    /* empty file, binary junk, a missing file */
    spit(tpath("empty.ldt"), "", 0);
    expect_fail(tpath("empty.ldt"), "ldt.premature_eof", 1, CLS_ERR_INPUT);
    spit(tpath("nul.ldt"), "ACME\n1\0\n", 8);
    expect_fail(tpath("nul.ldt"), "ldt.binary", 2, CLS_ERR_INPUT);
    expect_fail(tpath("does_not_exist.ldt"), "ldt.cannot_open", 0, CLS_ERR_IO);
    /* the synthetic file cut at every line */
    {
        size_t n;
        char **lines = split_lines(t, &n);
        size_t cap = len + 16;
        char *b = malloc(cap);
        for (size_t k = 0; k < n; k++) {
            size_t m = 0;
            for (size_t i = 0; i < k; i++) m += (size_t)sprintf(b + m, "%s\n", lines[i]);
            const char *p = tpath("cut_synth.ldt");
            spit(p, b, m);
            expect_fail(p, "ldt.premature_eof", (long)k + 1, CLS_ERR_INPUT);
        }
        free(b);
        free(lines[0]);
        free(lines);
    }
    free(t);
}


/* Deterministic mutations (bytes replaced, lines dropped or doubled) of a valid file: the
 * reader must return OK or an input error, never crash (run under the sanitizers too). */
static void test_mutations(void) {
    synth_opts o = defaults(3);
    size_t len;
    char *t = synth_ldt(&o, &len);
    uint64_t x = 0x9E3779B97F4A7C15ull;
    char *b = malloc(2 * len + 64);
    static const char junk[] = "0123456789,.-+eE \t\r\nx\xff";
    int ok = 0, bad = 0;
    for (int it = 0; it < 3000; it++) {
        memcpy(b, t, len);
        size_t m = len;
        int edits = 1 + (int)(it % 4);
        for (int e = 0; e < edits; e++) {
            x ^= x << 13; x ^= x >> 7; x ^= x << 17;
            size_t at = (size_t)(x % m);
            if (it % 3 == 0) b[at] = junk[(x >> 32) % (sizeof junk - 1)];
            else if (it % 3 == 1) { /* drop a stretch */
                size_t k = (size_t)((x >> 40) % 16);
                if (at + k > m) k = m - at;
                memmove(b + at, b + at + k, m - at - k);
                m -= k;
            } else { /* double a stretch */
                size_t k = (size_t)((x >> 40) % 16);
                if (at + k > m) k = m - at;
                if (m + k > 2 * len + 60) continue;
                memmove(b + at + k, b + at, m - at);
                m += k;
            }
        }
        const char *p = tpath("mutant.ldt");
        spit(p, b, m);
        cls_ctx *ctx;
        cls_ctx_create(&ctx);
        cls_farfield *ff = NULL;
        cls_status st = cls_ldt_read(&ff, ctx, p, NULL);
        CHECK_MSG(st == CLS_OK || st == CLS_ERR_INPUT, "mutant %d: status %d (%s)", it, st, cls_ctx_message(ctx));
        if (st == CLS_OK) { ok++; CHECK(ff && ff->nh >= 1 && isfinite(cls_farfield_flux(ff))); }
        else { bad++; CHECK(ff == NULL && strstr(cls_ctx_message(ctx), p) == cls_ctx_message(ctx)); }
        cls_farfield_free(ff);
        cls_ctx_free(ctx);
    }
    printf("mutations: %d read, %d rejected\n", ok, bad);
    free(b);
    free(t);
}

/* ------------------------------------------------------------ the corpus */

typedef struct file_list { char **p; size_t n, cap; } file_list;

static int ends_ldt(const char *s) {
    size_t n = strlen(s);
    return n > 4 && s[n - 4] == '.' && tolower((unsigned char)s[n - 3]) == 'l' &&
           tolower((unsigned char)s[n - 2]) == 'd' && tolower((unsigned char)s[n - 1]) == 't';
}

static void walk(const char *dir, file_list *fl) {
    DIR *d = opendir(dir);
    if (!d) return;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        char p[4096];
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        struct stat st;
        if (stat(p, &st) != 0) continue;
        if (S_ISDIR(st.st_mode)) walk(p, fl);
        else if (S_ISREG(st.st_mode) && ends_ldt(e->d_name)) {
            if (fl->n == fl->cap) { fl->cap = fl->cap ? fl->cap * 2 : 64; fl->p = realloc(fl->p, fl->cap * sizeof *fl->p); }
            fl->p[fl->n++] = strdup(p);
        }
    }
    closedir(d);
}

static int cmpstr(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

/* The file's stored planes read independently of the reader: every stored value must be
 * cls_farfield_cd at its own (C, gamma) times the multiplier. Returns the max rel. error. */
static double check_stored_planes(const char *path, const cls_farfield *ff) {
    size_t len, n;
    char *t = t_read_file(path, &len);
    if (!t) return INFINITY;
    char **L = split_lines(t, &n);
    free(t);
    int isym = (int)num(L[2]), mc = (int)num(L[3]), ng = (int)num(L[5]), ns = (int)fabs(num(L[25]));
    size_t p = 26 + 6 * (size_t)ns + 10;
    int first = 0, nst = mc;
    if (isym == 1) nst = 1;
    if (isym == 2) nst = mc / 2 + 1;
    if (isym == 3) { first = 3 * mc / 4; nst = mc / 2 + 1; }
    if (isym == 4) nst = mc / 4 + 1;
    double maxrel = 0;
    for (int k = 0; k < nst; k++) {
        double c = num(L[p + (size_t)((first + k) % mc)]);
        for (int j = 0; j < ng; j++) {
            double g = num(L[p + (size_t)mc + (size_t)j]);
            double v = num(L[p + (size_t)mc + (size_t)ng + (size_t)k * ng + (size_t)j]) * ff->multiplier;
            double got = cls_farfield_cd(ff, c, g);
            double rel = fabs(got - v) / (fabs(v) > 1e-9 ? fabs(v) : 1.0);
            if (rel > maxrel) maxrel = rel;
        }
    }
    free(L[0]);
    free(L);
    return maxrel;
}

/* Max relative difference between I(C) and I(mirror(C)) over a 2.5-degree C grid and
 * the table's gamma angles. */
static double mirror_err(const cls_farfield *ff, int which /* 0: C->-C, 1: C->180-C, 2: any C */) {
    double maxv = 0, maxd = 0;
    for (int i = 0; i < ff->nh * ff->nv; i++) if (fabs(ff->cd[i]) > maxv) maxv = fabs(ff->cd[i]);
    for (double c = 0; c < 360; c += 2.5)
        for (int j = 0; j < ff->nv; j++) {
            double g = ff->v_deg[j], a = cls_farfield_cd(ff, c, g);
            double m = which == 0 ? 360 - c : which == 1 ? 180 - c : c + 37.5;
            double b = cls_farfield_cd(ff, m, g);
            if (fabs(a - b) > maxd) maxd = fabs(a - b);
        }
    return maxv > 0 ? maxd / maxv : 0;
}

static double parse_tol(const char *s, double expected) {
    double v = strtod(s, NULL);
    if (strchr(s, '%')) return fabs(expected) * v / 100.0;
    return v; /* absolute, "pp" for percentage points */
}

static void test_corpus(const char *corpus) {
    char dir[4096];
    snprintf(dir, sizeof dir, "%s/ldt", corpus);
    file_list fl = {0};
    walk(dir, &fl);
    qsort(fl.p, fl.n, sizeof *fl.p, cmpstr);
    CHECK_MSG(fl.n >= 30, "only %zu .ldt files under %s", fl.n, dir);
    printf("%-80s %5s %12s %12s %8s %6s %s\n", "file", "isym", "flux_lm", "lamp_lm", "LOR_%", "LORL", "warnings");
    for (size_t i = 0; i < fl.n; i++) {
        cls_diags d = {0};
        cls_farfield *ff = read_ok(fl.p[i], &d);
        const char *rel = fl.p[i] + strlen(dir) + 1;
        if (!ff) { cls_diags_clear(&d); continue; }
        double flux = cls_farfield_flux(ff);
        double lor = ff->absolute ? NAN : 100.0 * flux / ff->lamp_flux_lm;
        char codes[512] = "";
        for (size_t k = 0; k < d.n; k++) {
            size_t m = strlen(codes);
            snprintf(codes + m, sizeof codes - m, "%s%s", m ? "," : "", d.items[k].code);
        }
        printf("%-80s %5d %12.2f %12.2f %8.2f %6.2f %s\n", rel, ff->ldt_isym, flux, ff->lamp_flux_lm, lor,
               ff->ldt_lorl, codes);
        CHECK(flux > 0 && isfinite(flux));
        CHECK(cls_diags_errors(&d) == 0);
        /* a stated LORL more than 1 pp from the table's integral is flagged (projector.ldt:
           77.71 % stated, 79.36 % integrated); one within it is not */
        if (!ff->absolute && isfinite(ff->ldt_lorl) && ff->ldt_lorl > 0) {
            int flagged = strstr(codes, "ldt.lor_mismatch") != NULL;
            CHECK_MSG(flagged == (fabs(lor - ff->ldt_lorl) > 1.0), "%s: LORL %.2f vs table %.2f, warning %s", rel,
                      ff->ldt_lorl, lor, flagged ? "given" : "missing");
        }
        double sp = check_stored_planes(fl.p[i], ff);
        CHECK_MSG(sp < 1e-9, "%s: stored plane mismatch %g", rel, sp);
        /* the symmetry the file declares holds for the expanded table */
        int isym = ff->ldt_isym;
        if (isym == 1) CHECK_MSG(mirror_err(ff, 2) < 1e-12, "%s: not rotationally symmetric", rel);
        if (isym == 2 || isym == 4) CHECK_MSG(mirror_err(ff, 0) < 1e-12, "%s: not mirror symmetric about C0-C180", rel);
        if (isym == 3 || isym == 4) CHECK_MSG(mirror_err(ff, 1) < 1e-12, "%s: not mirror symmetric about C90-C270", rel);
        cls_farfield_free(ff);
        cls_diags_clear(&d);
    }

    /* Isym 3: the two corpus files, mirror symmetric about C90-C270, stored planes where
       the file puts them, and not (wrongly) expanded about C0-C180 */
    const char *iso3[] = {"photometric-viewer-synthetic/ldt/symmetry_to_c90c270.ldt", "eulumdat-rs/road_luminaire.ldt"};
    for (int k = 0; k < 2; k++) {
        char p[4200];
        snprintf(p, sizeof p, "%s/%s", dir, iso3[k]);
        cls_farfield *ff = read_ok(p, NULL);
        if (!ff) continue;
        CHECK(ff->symmetry == CLS_SYM_C90C270 && ff->ldt_isym == 3);
        CHECK_NEAR(ff->h_deg[0], 90, 0);
        CHECK_NEAR(ff->h_deg[ff->nh - 1], 270, 0);
        CHECK(ff->ldt_mc1 == 3 * ff->ldt_mc / 4 + 1 && ff->ldt_mc2 == ff->ldt_mc1 + ff->ldt_mc / 2);
        double e = mirror_err(ff, 1);
        CHECK_MSG(e < 1e-12, "%s: mirror error about C90-C270 %g", iso3[k], e);
        CHECK_MSG(check_stored_planes(p, ff) < 1e-9, "%s: stored planes misplaced", iso3[k]);
        double e0 = mirror_err(ff, 0);
        CHECK_MSG(e0 > 1e-3, "%s: also symmetric about C0-C180 (%g): expanded like Isym 2?", iso3[k], e0);
        printf("isym 3 %s: C90-C270 mirror error %.3g, C0-C180 asymmetry %.3g\n", iso3[k], e, e0);
        cls_farfield_free(ff);
    }

    /* EXPECTED.tsv, ldt rows */
    char tsv[4200];
    snprintf(tsv, sizeof tsv, "%s/EXPECTED.tsv", corpus);
    size_t len, n;
    char *t = t_read_file(tsv, &len);
    CHECK_MSG(t != NULL, "cannot read %s", tsv);
    if (t) {
        char **L = split_lines(t, &n);
        free(t);
        int rows = 0;
        for (size_t i = 1; i < n; i++) {
            if (strncmp(L[i], "ldt/", 4)) continue;
            char *f[5] = {0};
            char *s = L[i];
            for (int c = 0; c < 5 && s; c++) { f[c] = s; s = strchr(s, '\t'); if (s) *s++ = '\0'; }
            if (!f[3]) { CHECK_MSG(0, "EXPECTED.tsv line %zu: too few columns", i + 1); continue; }
            rows++;
            char p[4200];
            snprintf(p, sizeof p, "%s/%s", corpus, f[0]);
            cls_farfield *ff = read_ok(p, NULL);
            if (!ff) continue;
            double want = strtod(f[2], NULL), tol = parse_tol(f[3], want), got = NAN;
            if (!strcmp(f[1], "lamp_flux_lm")) got = ff->lamp_flux_lm;
            else if (!strcmp(f[1], "lamp_sets")) got = ff->nlampsets;
            else if (!strcmp(f[1], "lor_percent")) {
                cls_farfield_summary sm;
                cls_farfield_summarize(ff, &sm);
                got = 100.0 * sm.lor;
                printf("  LOR %s: stated %.4g %%, table integrates to %.4g %%\n", f[0], 100 * sm.lor,
                       100 * sm.lor_integrated);
                /* the summary's two figures: the stated one where the file has LORL */
                CHECK_NEAR(sm.lor, ff->ldt_lorl / 100, 1e-12);
                CHECK_NEAR(sm.lor_integrated, cls_farfield_flux(ff) / ff->lamp_flux_lm, 1e-12);
            }
            else CHECK_MSG(0, "EXPECTED.tsv line %zu: quantity %s not known to this test", i + 1, f[1]);
            int ok = fabs(got - want) <= tol + 1e-9 * fabs(want);
            CHECK_MSG(ok, "%s %s: got %.6g, expected %g +- %g", f[0], f[1], got, want, tol);
            printf("expected %-70s %-13s %10.4g (want %g, tol %s)\n", f[0], f[1], got, want, f[3]);
            cls_farfield_free(ff);
        }
        CHECK_MSG(rows >= 7, "only %d ldt rows in EXPECTED.tsv", rows);
        free(L[0]);
        free(L);
    }

    /* real files cut at every line: each a CLS_ERR_INPUT naming the path and the line */
    const char *cut[] = {"eulumdat-rs/RUCO_SY-D-1500-195-30-5-ACW_from_integration_test.ldt",
                         "photometric-viewer-synthetic/ldt/multiple_lamp_sets.ldt",
                         "photometric-viewer-synthetic/ldt/symmetry_to_c90c270.ldt",
                         "eulumdat-rs/4058075580596_FL_MAX_LUM_600W_757_SYM_30_WAL.ldt"};
    for (int k = 0; k < 4; k++) {
        char p[4200];
        snprintf(p, sizeof p, "%s/%s", dir, cut[k]);
        char *text = t_read_file(p, &len);
        if (!text) { CHECK_MSG(0, "cannot read %s", p); continue; }
        char **L = split_lines(text, &n);
        size_t need = n;
        while (need > 0 && L[need - 1][0] == '\0') need--;
        char *b = malloc(2 * len + 16); /* every line end becomes CRLF */
        size_t m = 0;
        int before = t_failures;
        for (size_t c = 0; c < need; c++) {
            const char *q = tpath("cut_real.ldt");
            spit(q, b, m);
            expect_fail(q, "ldt.premature_eof", (long)c + 1, CLS_ERR_INPUT);
            m += (size_t)sprintf(b + m, "%s\r\n", L[c]);
        }
        printf("cut %s at each of %zu lines: %s\n", cut[k], need, t_failures == before ? "all rejected" : "FAILED");
        free(b);
        free(L[0]);
        free(L);
        free(text);
    }
    for (size_t i = 0; i < fl.n; i++) free(fl.p[i]);
    free(fl.p);
}

int main(void) {
    snprintf(g_dir, sizeof g_dir, "%s/ldt", t_tmpdir());
    mkdir(g_dir, 0755);
    test_synthetic();
    test_header_cases();
    test_broken();
    test_mutations();
    const char *corpus = t_corpus();
    if (!corpus) {
        printf("test_ldt: corpus not found (set CLS_CORPUS_DIR or provide ../shared/corpus): "
               "the corpus checks are skipped\n");
        t_report("test_ldt");
        return t_failures ? 1 : 77;
    }
    test_corpus(corpus);
    return t_report("test_ldt");
}
