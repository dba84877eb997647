/* IES LM-63 reader: hand-made files (dialects, separators, factors, tilt, broken files) that
 * need no corpus, then every .ies under ../shared/corpus/ies and the ies rows of
 * EXPECTED.tsv, which the test parses itself. Prints flux and summary of every corpus file. */
#include "cls_acquire.h"
#include "cls_photometry.h"
#include "testutil.h"

#include <ctype.h>
#include <dirent.h>
#include <strings.h>

static cls_ctx *g_ctx;

static const char *tpath(const char *name) {
    static char buf[8][4200];
    static int k = 0;
    k = (k + 1) % 8;
    snprintf(buf[k], sizeof buf[k], "%s/%s", t_tmpdir(), name);
    return buf[k];
}

static const char *spit(const char *name, const char *text) {
    const char *p = tpath(name);
    FILE *f = fopen(p, "wb");
    if (!f) { fprintf(stderr, "cannot write %s\n", p); exit(3); }
    fputs(text, f);
    fclose(f);
    return p;
}

static int has_diag(const cls_diags *d, const char *code) {
    for (size_t i = 0; i < d->n; i++) if (!strcmp(d->items[i].code, code)) return 1;
    return 0;
}

static void print_diags(const cls_diags *d) {
    for (size_t i = 0; i < d->n; i++)
        printf("    %s %s line %ld: %s\n", d->items[i].severity ? "error" : "warning", d->items[i].code,
               d->items[i].line, d->items[i].message);
}

/* Message is "path:LINE: ..." with LINE a positive number. */
static int msg_has_path_line(const char *msg, const char *path) {
    size_t n = strlen(path);
    if (strncmp(msg, path, n) != 0 || msg[n] != ':') return 0;
    return isdigit((unsigned char)msg[n + 1]) && msg[n + 1] != '0';
}

/* Reads text written to a temporary file; returns the status, leaves *ff (or NULL). */
static cls_status read_text(const char *name, const char *text, cls_farfield **ff, cls_diags *d) {
    const char *p = spit(name, text);
    cls_ctx_clear(g_ctx);
    cls_diags_clear(d);
    return cls_ies_read(ff, g_ctx, p, d);
}

/* Reading must fail with CLS_ERR_INPUT (or `want`), "path:line:" and `code`. */
static void expect_fail(const char *name, const char *text, cls_status want, const char *code, const char *in_msg) {
    cls_farfield *ff = NULL;
    cls_diags d = {0};
    cls_status st = read_text(name, text, &ff, &d);
    const char *msg = cls_ctx_message(g_ctx);
    CHECK_MSG(st == want, "%s: status %d, want %d (%s)", name, st, want, msg);
    CHECK_MSG(ff == NULL, "%s: table returned on failure", name);
    CHECK_MSG(msg_has_path_line(msg, tpath(name)), "%s: message lacks path:line: %s", name, msg);
    CHECK_MSG(has_diag(&d, code), "%s: no diagnostic %s (%s)", name, code, msg);
    CHECK_MSG(cls_diags_errors(&d) == 1, "%s: %zu error diagnostics", name, cls_diags_errors(&d));
    if (in_msg) CHECK_MSG(strstr(msg, in_msg) != NULL, "%s: message '%s' lacks '%s'", name, msg, in_msg);
    printf("  %-22s -> %s\n", name, msg);
    cls_farfield_free(ff);
    cls_diags_clear(&d);
}

static char *g_garbage[256];
static int g_ngarbage;
static void gc_free(void) { while (g_ngarbage) free(g_garbage[--g_ngarbage]); }

/* s with the first `from` replaced by `to`; freed by gc_free. */
static char *replace(const char *s, const char *from, const char *to) {
    const char *at = strstr(s, from);
    if (!at) { fprintf(stderr, "replace: '%s' not found\n", from); exit(3); }
    size_t a = (size_t)(at - s), n = strlen(s) + strlen(to) + 1;
    char *r = malloc(n);
    memcpy(r, s, a);
    strcpy(r + a, to);
    strcat(r, at + strlen(from));
    if (g_ngarbage < 256) g_garbage[g_ngarbage++] = r;
    return r;
}

/* Our own small LM-63-2002 file (made up for these tests). */
static const char *BASE =
    "IESNA:LM-63-2002\n"
    "[TEST] T-1\n"
    "[MANUFAC] cls tests\n"
    "[OTHER] first line\n"
    "[MORE] second line\n"
    "TILT=NONE\n"
    "1 1000 1 5 3 1 2 0.1 0.2 0\n"
    "1 1 10\n"
    "0 22.5 45 67.5 90\n"
    "0 45 90\n"
    "100 90 70 40 10\n"
    "100 85 60 30 5\n"
    "100 80 50 20 0\n";

static void same_table(const cls_farfield *a, const cls_farfield *b, const char *what) {
    CHECK_MSG(a && b && a->nv == b->nv && a->nh == b->nh, "%s: shape differs", what);
    if (!a || !b || a->nv != b->nv || a->nh != b->nh) return;
    int same = 1;
    for (int i = 0; i < a->nv; i++) same &= a->v_deg[i] == b->v_deg[i];
    for (int i = 0; i < a->nh; i++) same &= a->h_deg[i] == b->h_deg[i];
    for (int i = 0; i < a->nv * a->nh; i++) same &= a->cd[i] == b->cd[i] && a->raw[i] == b->raw[i];
    CHECK_MSG(same, "%s: values differ", what);
}

static void test_handmade(void) {
    cls_farfield *ff = NULL, *g = NULL;
    cls_diags d = {0};
    printf("hand-made files:\n");
    cls_status st = read_text("base.ies", BASE, &ff, &d);
    CHECK_MSG(st == CLS_OK, "base: %s", cls_ctx_message(g_ctx));
    if (st) return;
    CHECK(!strcmp(ff->format, "ies") && !strcmp(ff->version, "LM-63-2002"));
    CHECK(ff->type == CLS_PHOT_C && ff->symmetry == CLS_SYM_QUAD && ff->nv == 5 && ff->nh == 3);
    CHECK(ff->raw[1 * 5 + 2] == 60 && ff->cd[1 * 5 + 2] == 60 && ff->multiplier == 1);
    CHECK(ff->lamp_flux_lm == 1000 && !ff->absolute && ff->file_generation == 0);
    CHECK_NEAR(ff->width_m, 0.1, 1e-12);
    CHECK_NEAR(ff->length_m, 0.2, 1e-12);
    CHECK(ff->nkeywords == 3 && !strcmp(ff->keywords[2].key, "OTHER") && !strcmp(ff->keywords[2].value, "first line\nsecond line"));
    CHECK(ff->keywords[2].line == 4 && ff->keywords[0].line == 2);
    CHECK(!strcmp(ff->source, tpath("base.ies")));
    CHECK(ff->tilt_kind == 0 && d.n == 0);

    /* commas as separators, and one value per line: the same table */
    char *c = strdup(BASE);
    for (char *p = strstr(c, "TILT=NONE\n") + 10; *p; p++) if (*p == ' ') *p = ',';
    st = read_text("commas.ies", c, &g, &d);
    CHECK_MSG(st == CLS_OK, "commas: %s", cls_ctx_message(g_ctx));
    same_table(ff, g, "commas");
    cls_farfield_free(g); g = NULL;
    char *o = strdup(BASE);
    for (char *p = strstr(o, "TILT=NONE\n") + 10; *p; p++) if (*p == ' ') *p = '\n';
    char *o2 = malloc(strlen(o) * 2 + 8);
    strcpy(o2, o);
    /* CRLF line ends and an END marker too */
    char *crlf = malloc(strlen(o2) * 2 + 8), *q = crlf;
    for (const char *p = o2; *p; p++) { if (*p == '\n') *q++ = '\r'; *q++ = *p; }
    strcpy(q, "END\r\n");
    st = read_text("one_per_line.ies", crlf, &g, &d);
    CHECK_MSG(st == CLS_OK, "one per line: %s", cls_ctx_message(g_ctx));
    same_table(ff, g, "one value per line");
    CHECK(d.n == 0);
    cls_farfield_free(g); g = NULL;
    free(c); free(o); free(o2); free(crlf);

    /* factors: 1995 applies ballast and ballast-lamp factors; 2019's second value is not one */
    char *f95 = replace(replace(BASE, "IESNA:LM-63-2002", "IESNA:LM-63-1995"), "1 1 10\n", "0.9 0.95 10\n");
    st = read_text("f95.ies", f95, &g, &d);
    CHECK_MSG(st == CLS_OK, "f95: %s", cls_ctx_message(g_ctx));
    if (!st) {
        CHECK(!strcmp(g->version, "LM-63-1995"));
        CHECK_NEAR(g->multiplier, 0.9 * 0.95, 1e-12);
        CHECK_NEAR(g->cd[0], 100 * 0.9 * 0.95, 1e-9);
        CHECK(g->raw[0] == 100 && g->ballast_factor == 0.9);
    }
    cls_farfield_free(g); g = NULL;
    char *f19 = replace(replace(BASE, "IESNA:LM-63-2002", "IES:LM-63-2019"), "1 1 10\n", "0.9 1.10000 10\n");
    st = read_text("f19.ies", f19, &g, &d);
    CHECK_MSG(st == CLS_OK, "f19: %s", cls_ctx_message(g_ctx));
    if (!st) {
        CHECK(!strcmp(g->version, "LM-63-2019") && g->file_generation == 110000);
        CHECK_NEAR(g->multiplier, 0.9, 1e-12);
        CHECK(has_diag(&d, "ies.missing_keyword") && !has_diag(&d, "ies.unknown_file_generation"));
        CHECK(cls_diags_errors(&d) == 0);
    }
    cls_farfield_free(g); g = NULL;

    /* dialects: 1986 free text, IESNA91, a spaced 2002 line; feet */
    char *f86 = replace(replace(BASE, "IESNA:LM-63-2002\n[TEST] T-1\n", "ACME Lighting\nModel 12 downlight\n"),
                        "1 1000 1 5 3 1 2", "1 1000 1 5 3 1 1");
    st = read_text("f86.ies", f86, &g, &d);
    CHECK_MSG(st == CLS_OK, "f86: %s", cls_ctx_message(g_ctx));
    if (!st) {
        CHECK(!strcmp(g->version, "LM-63-1986") && has_diag(&d, "ies.no_version_line"));
        CHECK(!strcmp(g->keywords[0].key, "_FREETEXT") && !strcmp(g->keywords[0].value, "ACME Lighting"));
        CHECK_NEAR(g->width_m, 0.1 * 0.3048, 1e-12);
    }
    cls_farfield_free(g); g = NULL;
    const char *heads[][2] = {{"IESNA91", "LM-63-1991"}, {"IESNA: LM-63-2002 ", "LM-63-2002"}, {"IESNA95", "LM-63-1995"}};
    for (int i = 0; i < 3; i++) {
        char *t = replace(BASE, "IESNA:LM-63-2002", heads[i][0]);
        st = read_text("head.ies", t, &g, &d);
        CHECK_MSG(st == CLS_OK && !strcmp(g->version, heads[i][1]) && d.n == 0, "head %s", heads[i][0]);
        cls_farfield_free(g); g = NULL;
    }

    /* tilt: INCLUDE, a file next to the IES file, and a missing one */
    char *ti = replace(BASE, "TILT=NONE\n", "TILT=INCLUDE\n1\n3\n0 45\n90\n1 .9 .7\n");
    st = read_text("tilt_inc.ies", ti, &g, &d);
    CHECK_MSG(st == CLS_OK, "tilt include: %s", cls_ctx_message(g_ctx));
    if (!st) CHECK(g->tilt_kind == 1 && g->tilt_geometry == 1 && g->ntilt == 3 && g->tilt_angle[2] == 90 && g->tilt_factor[1] == 0.9);
    same_table(ff, g, "tilt include");
    cls_farfield_free(g); g = NULL;
    spit("lamp.tlt", "1\n2\n0 90\n1 0.5\n");
    char *tf = replace(BASE, "TILT=NONE\n", "TILT=lamp.tlt\n");
    st = read_text("tilt_file.ies", tf, &g, &d);
    CHECK_MSG(st == CLS_OK, "tilt file: %s", cls_ctx_message(g_ctx));
    if (!st) CHECK(g->tilt_kind == 2 && !strcmp(g->tilt_file, "lamp.tlt") && g->ntilt == 2 && g->tilt_factor[1] == 0.5);
    cls_farfield_free(g); g = NULL;
    char *tm = replace(BASE, "TILT=NONE\n", "TILT=nosuch.tlt\n");
    expect_fail("tilt_missing.ies", tm, CLS_ERR_INPUT, "ies.tilt_file_missing", "nosuch.tlt");
    /* a tilt file outside the IES file's folder (issue 13, finding 7): refused, unless allowed */
    {
        char *to = replace(BASE, "TILT=NONE\n", "TILT=../ies_outside.tlt\n");
        spit("../ies_outside.tlt", "1\n2\n0 90\n1 0.5\n");
        expect_fail("tilt_outside.ies", to, CLS_ERR_INPUT, "ies.tilt_file_outside", "leads outside the IES file's folder");
        cls_ctx_limits(g_ctx)->allow_outside = 1;
        st = read_text("tilt_outside.ies", to, &g, &d);
        CHECK_MSG(st == CLS_OK && g && g->ntilt == 2, "allowed outside: %s", cls_ctx_message(g_ctx));
        cls_farfield_free(g); g = NULL;
        cls_ctx_limits(g_ctx)->allow_outside = 0;
        remove(tpath("../ies_outside.tlt"));
    }

    /* broken files */
    char *t;
    expect_fail("letters.ies", t = replace(BASE, "100 85 60", "100 85 6O"), CLS_ERR_INPUT, "ies.bad_number", "'6O'");
    expect_fail("nan.ies", t = replace(BASE, "100 85 60", "100 85 nan"), CLS_ERR_INPUT, "ies.bad_number", NULL);
    expect_fail("hex.ies", t = replace(BASE, "100 85 60", "100 85 0x3C"), CLS_ERR_INPUT, "ies.bad_number", NULL);
    expect_fail("nv_huge.ies", t = replace(BASE, "1 1000 1 5 3", "1 1000 1 100000 3"), CLS_ERR_INPUT, "ies.bad_count", NULL);
    expect_fail("nv_negative.ies", t = replace(BASE, "1 1000 1 5 3", "1 1000 1 -5 3"), CLS_ERR_INPUT, "ies.bad_count", NULL);
    expect_fail("nv_zero.ies", t = replace(BASE, "1 1000 1 5 3", "1 1000 1 0 3"), CLS_ERR_INPUT, "ies.bad_count", NULL);
    expect_fail("nv_fraction.ies", t = replace(BASE, "1 1000 1 5 3", "1 1000 1 5.5 3"), CLS_ERR_INPUT, "ies.bad_count", NULL);
    /* big but allowed counts (9e6 cells) with a short body: no table allocation, and the
       end of file names the plane that is short */
    {
        size_t cap = 200000;
        char *big = malloc(cap), *q = big;
        q += sprintf(q, "IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3000 3000 1 2 0 0 0\n1 1 1\n");
        for (int i = 0; i < 3000; i++) q += sprintf(q, "%.3f\n", i * 0.06);
        for (int i = 0; i < 3000; i++) q += sprintf(q, "%.3f\n", i * 0.12);
        q += sprintf(q, "1 2 3\n");
        if (g_ngarbage < 256) g_garbage[g_ngarbage++] = big;
        expect_fail("nvnh_big.ies", big, CLS_ERR_INPUT, "ies.premature_eof", "candela values for horizontal angle 0: 3 of 3000 read");
    }
    expect_fail("cells_limit.ies", t = replace(BASE, "1 1000 1 5 3", "1 1000 1 9000 9000"), CLS_ERR_LIMIT, "ies.too_large", NULL);
    expect_fail("v_descending.ies", t = replace(BASE, "0 22.5 45 67.5 90", "0 22.5 45 40 90"), CLS_ERR_INPUT,
                "ies.angles_not_ascending", "40");
    expect_fail("h_repeated.ies", t = replace(BASE, "0 45 90\n", "0 45 45\n"), CLS_ERR_INPUT, "ies.angles_not_ascending", NULL);
    expect_fail("h_nosym.ies", t = replace(BASE, "0 45 90\n", "0 45 60\n"), CLS_ERR_INPUT, "ies.incomplete_angle_set", NULL);
    expect_fail("type4.ies", t = replace(BASE, "5 3 1 2", "5 3 4 2"), CLS_ERR_INPUT, "ies.bad_photometric_type", NULL);
    expect_fail("units3.ies", t = replace(BASE, "5 3 1 2", "5 3 1 3"), CLS_ERR_INPUT, "ies.bad_units", NULL);
    expect_fail("no_tilt.ies", t = replace(BASE, "TILT=NONE\n", ""), CLS_ERR_INPUT, "ies.missing_tilt", NULL);
    expect_fail("short_plane.ies", t = replace(BASE, "100 80 50 20 0\n", "100 80\n"), CLS_ERR_INPUT, "ies.premature_eof",
                "candela values for horizontal angle 90: 2 of 5 read");
    expect_fail("empty.ies", "", CLS_ERR_INPUT, "ies.missing_tilt", NULL);
    expect_fail("binary.ies", "\x01\x02\xff\xfe TILT=NONE\n\x80\x81", CLS_ERR_INPUT, "ies.missing_tilt", NULL);

    /* warnings that let reading continue */
    st = read_text("warn.ies", t = replace(replace(BASE, "1 1000 1 5 3", "1 0 -2 5 3"), "0 22.5 45 67.5 90\n0 45 90\n100 90 70 40 10\n",
                                           "0 22.5 45 67.5 90\n0 45 90\n100 90 70 40 10 7 7\n"), &g, &d);
    CHECK_MSG(st == CLS_OK, "warn: %s", cls_ctx_message(g_ctx));
    CHECK(has_diag(&d, "ies.lumens_nonpositive") && has_diag(&d, "ies.multiplier_nonpositive"));
    if (!st) CHECK(g->absolute && isnan(g->lamp_flux_lm));
    cls_farfield_free(g); g = NULL;
    /* type C with -90 first: the check suggests type B */
    st = read_text("c_as_b.ies", t = replace(BASE, "0 22.5 45 67.5 90", "-90 -45 0 45 90"), &g, &d);
    CHECK_MSG(st == CLS_OK, "c_as_b: %s", cls_ctx_message(g_ctx));
    if (!st) { cls_farfield_check(g, &d); CHECK(has_diag(&d, "ies.type_c_suggests_b")); }
    cls_farfield_free(g); g = NULL;
    /* zero dimensions, flux mismatch against [_TOTALLUMINAIRELUMENS] */
    st = read_text("mismatch.ies", t = replace(replace(BASE, "[TEST] T-1\n", "[TEST] T-1\n[_TOTALLUMINAIRELUMENS] 5000\n"),
                                               "2 0.1 0.2 0\n", "2 0 0 0\n"), &g, &d);
    if (!st) {
        cls_farfield_check(g, &d);
        CHECK(has_diag(&d, "ies.flux_mismatch") && has_diag(&d, "ies.zero_dimensions"));
    }
    cls_farfield_free(g); g = NULL;

    /* known answers: uniform 100 cd over the sphere (type C) and the front hemisphere (type B) */
    st = read_text("uniform_c.ies", "IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3 5 1 2 0 0 0\n1 1 1\n0 90 180\n0 90 180 270 360\n"
                   "100 100 100 100 100 100 100 100 100 100 100 100 100 100 100\n", &g, &d);
    CHECK_MSG(st == CLS_OK, "uniform_c: %s", cls_ctx_message(g_ctx));
    if (!st) { CHECK(g->symmetry == CLS_SYM_NONE); CHECK_NEAR(cls_farfield_flux(g), 400 * CLS_PI, 1e-9); }
    cls_farfield_free(g); g = NULL;
    st = read_text("uniform_b.ies", "IESNA:LM-63-2002\nTILT=NONE\n1 -1 1 3 2 2 2 0 0 0\n1 1 1\n-90 0 90\n0 90\n"
                   "100 100 100 100 100 100\n", &g, &d);
    CHECK_MSG(st == CLS_OK, "uniform_b: %s", cls_ctx_message(g_ctx));
    if (!st) { CHECK(g->type == CLS_PHOT_B); CHECK_NEAR(cls_farfield_flux(g), 200 * CLS_PI, 1e-9); }
    cls_farfield_free(g); g = NULL;

    /* summary known answers: a rotationally symmetric beam, 100 cd to 20 deg, 50 at 30, 0 at 40 */
    st = read_text("beam.ies", "IESNA:LM-63-2002\nTILT=NONE\n1 1000 1 10 1 1 2 0 0 0\n1 1 1\n"
                   "0 10 20 30 40 50 60 70 80 90\n0\n100 100 100 50 0 0 0 0 0 0\n", &g, &d);
    CHECK_MSG(st == CLS_OK, "beam: %s", cls_ctx_message(g_ctx));
    if (!st) {
        cls_farfield_summary s;
        cls_farfield_summarize(g, &s);
        CHECK(g->symmetry == CLS_SYM_ROT);
        CHECK_NEAR(s.beam_angle_ies_deg, 60, 1e-9);
        CHECK_NEAR(s.field_angle_ies_deg, 76, 1e-9);
        CHECK_NEAR(s.beam_angle_cie_deg, 60, 1e-9);
        CHECK_NEAR(s.max_cd, 100, 0);
        CHECK_NEAR(s.downward_fraction, 1, 1e-12);
        CHECK_NEAR(s.lor, s.flux_lm / 1000, 1e-12);
        double z = 0;
        for (int k = 0; k < 18; k++) z += s.zonal_lm[k];
        CHECK_NEAR(z, s.flux_lm, 1e-9 * s.flux_lm);
        /* zone 0-10: 100 cd times 2 pi (1 - cos 10) */
        CHECK_NEAR(s.zonal_lm[0], 100 * 2 * CLS_PI * (1 - cos(10 * CLS_PI / 180)), 1e-9);
    }
    cls_farfield_free(g); g = NULL;

    cls_farfield_free(ff);
    gc_free();
    cls_diags_clear(&d);
}

/* The corpus's 2002 worked example cut after every line and at every byte: never a crash;
 * a cut at a line end always fails with path:line. */
static void test_cuts(const char *corpus) {
    char src[4200];
    snprintf(src, sizeof src, "%s/ies/lidrs/iesna2002_example_typec.ies", corpus);
    FILE *f = fopen(src, "rb");
    CHECK_MSG(f != NULL, "cannot open %s", src);
    if (!f) return;
    char buf[1 << 14];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    cls_diags d = {0};
    int lines = 0, failed_ok = 0;
    for (size_t cut = 0; cut < n; cut++) {
        char save = buf[cut];
        buf[cut] = 0;
        int at_line_end = cut > 0 && buf[cut - 1] == '\n';
        cls_farfield *ff = NULL;
        cls_status st = read_text("cut.ies", buf, &ff, &d);
        buf[cut] = save;
        if (at_line_end) {
            lines++;
            const char *msg = cls_ctx_message(g_ctx);
            CHECK_MSG(st == CLS_ERR_INPUT, "cut after line %d: status %d", lines, st);
            CHECK_MSG(msg_has_path_line(msg, tpath("cut.ies")), "cut after line %d: %s", lines, msg);
            CHECK_MSG(cls_diags_errors(&d) == 1, "cut after line %d: no error diagnostic", lines);
            failed_ok += st == CLS_ERR_INPUT;
            if (lines <= 40) printf("  cut after line %2d -> %s\n", lines, msg);
        } else if (st) {
            CHECK_MSG(msg_has_path_line(cls_ctx_message(g_ctx), tpath("cut.ies")), "cut at byte %zu: %s", cut,
                      cls_ctx_message(g_ctx));
        }
        cls_farfield_free(ff);
    }
    printf("  %d line cuts, %d rejected; %zu byte cuts read without a crash\n", lines, failed_ok, n);
    cls_diags_clear(&d);
}

/* ------------------------------------------------------------------ corpus */

typedef struct { char path[4200]; } fentry;
static fentry *g_files;
static size_t g_nfiles, g_capfiles;

static void find_ies(const char *dir) {
    DIR *dp = opendir(dir);
    if (!dp) return;
    struct dirent *e;
    while ((e = readdir(dp))) {
        if (e->d_name[0] == '.') continue;
        char p[4200];
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        struct stat st;
        if (stat(p, &st)) continue;
        if (S_ISDIR(st.st_mode)) { find_ies(p); continue; }
        size_t l = strlen(e->d_name);
        if (l > 4 && !strcasecmp(e->d_name + l - 4, ".ies")) {
            if (g_nfiles == g_capfiles) {
                g_capfiles = g_capfiles ? 2 * g_capfiles : 64;
                g_files = realloc(g_files, g_capfiles * sizeof *g_files);
            }
            snprintf(g_files[g_nfiles++].path, sizeof g_files[0].path, "%s", p);
        }
    }
    closedir(dp);
}

static int cmp_files(const void *a, const void *b) { return strcmp(((const fentry *)a)->path, ((const fentry *)b)->path); }

static int is_reject(const char *path) { return strstr(path, "appleseed/test_iesparser_4.ies") != NULL; }

static void test_corpus_files(const char *corpus) {
    char dir[4200];
    snprintf(dir, sizeof dir, "%s/ies", corpus);
    find_ies(dir);
    qsort(g_files, g_nfiles, sizeof *g_files, cmp_files);
    CHECK_MSG(g_nfiles >= 40, "only %zu IES files found under %s", g_nfiles, dir);
    printf("corpus: %zu IES files\n", g_nfiles);
    for (size_t i = 0; i < g_nfiles; i++) {
        const char *p = g_files[i].path;
        cls_farfield *ff = NULL;
        cls_diags d = {0};
        cls_ctx_clear(g_ctx);
        cls_status st = cls_ies_read(&ff, g_ctx, p, &d);
        const char *rel = p + strlen(dir) + 1;
        if (is_reject(p)) {
            const char *msg = cls_ctx_message(g_ctx);
            CHECK_MSG(st == CLS_ERR_INPUT, "%s must be rejected", rel);
            CHECK_MSG(strstr(msg, p) == msg && msg_has_path_line(msg, p), "%s: message lacks path:line: %s", rel, msg);
            CHECK_MSG(strstr(msg, "candela values for horizontal angle") != NULL, "%s: message does not say what is missing: %s", rel, msg);
            printf("  %-60s rejected: %s\n", rel, msg);
            cls_farfield_free(ff);
            cls_diags_clear(&d);
            continue;
        }
        CHECK_MSG(st == CLS_OK, "%s: %s", rel, cls_ctx_message(g_ctx));
        if (st) { cls_diags_clear(&d); continue; }
        cls_farfield_check(ff, &d);
        cls_farfield_summary s;
        cls_farfield_summarize(ff, &s);
        double z = 0;
        for (int k = 0; k < 18; k++) z += s.zonal_lm[k];
        if (ff->v_deg[0] >= 0 || ff->type != CLS_PHOT_C)
            CHECK_MSG(fabs(z - s.flux_lm) <= 1e-9 * fabs(s.flux_lm) + 1e-9, "%s: zones %.9g vs flux %.9g", rel, z, s.flux_lm);
        CHECK_MSG(isfinite(s.flux_lm) && s.flux_lm > 0, "%s: flux %g", rel, s.flux_lm);
        CHECK_MSG(cls_diags_errors(&d) == 0, "%s: error diagnostics on success", rel);
        printf("  %-60s %s type %c sym %d %dx%d mult %.6g: flux %.2f lm, lamp %.6g lm, LOR %.4f, max %.1f cd, "
               "beam %.1f field %.1f cie %.1f deg, down %.3f\n",
               rel, ff->version, " CBA"[ff->type], ff->symmetry, ff->nv, ff->nh, ff->multiplier, s.flux_lm, s.lamp_flux_lm,
               s.lor, s.max_cd, s.beam_angle_ies_deg, s.field_angle_ies_deg, s.beam_angle_cie_deg, s.downward_fraction);
        printf("    zonal lm:");
        for (int k = 0; k < 18; k++) printf(" %.1f", s.zonal_lm[k]);
        printf("\n");
        print_diags(&d);
        cls_farfield_free(ff);
        cls_diags_clear(&d);
    }
}

/* "raw_cd[h=0][v=0..2]" or "raw_cd[h=0][v=3]" against a list of values */
static void check_raw(const cls_farfield *ff, const char *spec, const char *values, const char *file) {
    int h, v0, v1;
    if (sscanf(spec, "raw_cd[h=%d][v=%d..%d]", &h, &v0, &v1) != 3) {
        if (sscanf(spec, "raw_cd[h=%d][v=%d]", &h, &v0) != 2) { CHECK_MSG(0, "%s: cannot parse %s", file, spec); return; }
        v1 = v0;
    }
    const char *p = values;
    for (int v = v0; v <= v1; v++) {
        char *e;
        double x = strtod(p, &e);
        CHECK_MSG(e != p, "%s: too few values in '%s'", file, values);
        if (e == p) return;
        p = e;
        CHECK_MSG(h < ff->nh && v < ff->nv && ff->raw[(size_t)h * ff->nv + v] == x, "%s: raw_cd[%d][%d] = %g, want %g", file,
                  h, v, (h < ff->nh && v < ff->nv) ? ff->raw[(size_t)h * ff->nv + v] : NAN, x);
    }
    printf("  %s %s = %s ok\n", file, spec, values);
}

static void test_expected(const char *corpus) {
    char tsv[4200];
    snprintf(tsv, sizeof tsv, "%s/EXPECTED.tsv", corpus);
    FILE *f = fopen(tsv, "r");
    CHECK_MSG(f != NULL, "cannot open %s", tsv);
    if (!f) return;
    char line[4096];
    int rows = 0;
    printf("EXPECTED.tsv, ies rows:\n");
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = 0;
        if (strncmp(line, "ies/", 4) != 0) continue;
        char *col[5] = {0};
        int nc = 0;
        for (char *s = line; nc < 5;) {
            col[nc++] = s;
            char *t = strchr(s, '\t');
            if (!t) break;
            *t = 0;
            s = t + 1;
        }
        if (nc < 4) { CHECK_MSG(0, "bad row %s", line); continue; }
        rows++;
        char path[4200];
        snprintf(path, sizeof path, "%s/%s", corpus, col[0]);
        cls_farfield *ff = NULL;
        cls_ctx_clear(g_ctx);
        cls_status st = cls_ies_read(&ff, g_ctx, path, NULL);
        const char *q = col[1];
        if (!strcmp(q, "parse")) {
            CHECK_MSG(st == CLS_ERR_INPUT && !strcmp(col[2], "reject"), "%s should be rejected", col[0]);
            printf("  %s rejected ok: %s\n", col[0], cls_ctx_message(g_ctx));
            continue;
        }
        CHECK_MSG(st == CLS_OK, "%s: %s", col[0], cls_ctx_message(g_ctx));
        if (st) continue;
        if (!strcmp(q, "flux_lm")) {
            double want = atof(col[2]), tol = atof(col[3]) / (strchr(col[3], '%') ? 100.0 : 1.0);
            double got = cls_farfield_flux(ff);
            CHECK_MSG(fabs(got - want) <= tol * want, "%s: flux %.3f lm, expected %.3f within %.2g", col[0], got, want, tol);
            printf("  %s flux %.2f lm, expected %s (%+.2f %%)\n", col[0], got, col[2], 100 * (got - want) / want);
        } else if (!strcmp(q, "photometric_type")) {
            int want = !strcmp(col[2], "C") ? CLS_PHOT_C : !strcmp(col[2], "B") ? CLS_PHOT_B : CLS_PHOT_A;
            CHECK_MSG((int)ff->type == want, "%s: type %d", col[0], ff->type);
            int nv, nh;
            const char *g = nc > 4 ? strstr(col[4], "grid ") : NULL;
            if (g && sscanf(g, "grid %d vertical x %d horizontal", &nv, &nh) == 2)
                CHECK_MSG(ff->nv == nv && ff->nh == nh, "%s: grid %dx%d, expected %dx%d", col[0], ff->nv, ff->nh, nv, nh);
            printf("  %s type %s, %d x %d ok\n", col[0], col[2], ff->nv, ff->nh);
        } else if (!strncmp(q, "raw_cd[", 7)) {
            check_raw(ff, q, col[2], col[0]);
        } else if (!strcmp(q, "candela_multiplier")) {
            CHECK_MSG(ff->multiplier == atof(col[2]), "%s: multiplier %g", col[0], ff->multiplier);
            const char *r = nc > 4 ? strstr(col[4], "raw_cd[") : NULL;
            if (r) {
                char spec[64];
                const char *eq = strstr(r, " = ");
                if (eq && (size_t)(eq - r) < sizeof spec) {
                    memcpy(spec, r, (size_t)(eq - r));
                    spec[eq - r] = 0;
                    check_raw(ff, spec, eq + 3, col[0]);
                }
            }
            printf("  %s candela multiplier %g ok\n", col[0], ff->multiplier);
        } else if (!strcmp(q, "ballast_lamp_field")) {
            /* LM-63-2019: 1.10001 is the file-generation type; applied it would add 10 % */
            double direct = 0;
            for (int j = 0; j + 1 < ff->nv; j++) {
                double a = ff->v_deg[j] * CLS_PI / 180, b = ff->v_deg[j + 1] * CLS_PI / 180;
                direct += 0.5 * (ff->raw[j] + ff->raw[j + 1]) * (cos(a) - cos(b)) * 2 * CLS_PI;
            }
            double got = cls_farfield_flux(ff);
            CHECK(!strcmp(ff->version, "LM-63-2019") && ff->file_generation == 110001);
            CHECK_MSG(ff->multiplier == 1.0, "%s: multiplier %g", col[0], ff->multiplier);
            CHECK_NEAR(got, direct, 1e-9 * direct);
            CHECK_MSG(got < 1.05 * direct, "%s: flux %.3f is high against %.3f", col[0], got, direct);
            printf("  %s flux %.3f lm = unscaled table %.3f lm; file generation %d ok\n", col[0], got, direct, ff->file_generation);
        } else if (!strcmp(q, "tilt")) {
            CHECK(ff->tilt_kind == 1 && ff->tilt_geometry == 1 && ff->ntilt == 13);
            if (ff->ntilt == 13) {
                CHECK(ff->tilt_angle[0] == 0 && ff->tilt_angle[12] == 180 && ff->tilt_factor[6] == 0.98 && ff->tilt_factor[1] == 0.95);
                printf("  %s TILT=INCLUDE geometry %d, %d pairs ok\n", col[0], ff->tilt_geometry, ff->ntilt);
            }
        } else {
            CHECK_MSG(0, "%s: quantity %s not checked by this test", col[0], q);
        }
        cls_farfield_free(ff);
    }
    fclose(f);
    CHECK_MSG(rows >= 12, "only %d ies rows in EXPECTED.tsv", rows);
}

int main(void) {
    if (cls_ctx_create(&g_ctx)) return 3;
    test_handmade();
    const char *corpus = t_corpus();
    if (!corpus) {
        printf("corpus not found (CLS_CORPUS_DIR or %s): corpus tests skipped\n", CLS_CORPUS_DEFAULT);
        int r = t_report("test_ies");
        cls_ctx_free(g_ctx);
        return r ? r : 77;
    }
    test_cuts(corpus);
    test_corpus_files(corpus);
    test_expected(corpus);
    free(g_files);
    cls_ctx_free(g_ctx);
    return t_report("test_ies");
}
