/* TM-25 reader and writer: a round trip, hostile and malformed files built from a valid
 * one, and known answers from the corpus (../shared/corpus/tm25, EXPECTED.tsv). */
#include "cls_acquire.h"
#include "testutil.h"

#include <dirent.h>
#include <inttypes.h>
#include <stdint.h>
#include <unistd.h>

#define HDR_END 36288u /* where our writer's rays start: no spectra, columns or text */
#define REC 28u

static char g_dir[4096];

static const char *tpath(const char *name) {
    static char buf[8][4200];
    static int k = 0;
    k = (k + 1) % 8;
    snprintf(buf[k], sizeof buf[k], "%s/%s", g_dir, name);
    return buf[k];
}


static void spit(const char *path, const unsigned char *data, size_t len) {
    FILE *f = fopen(path, "wb");
    if (!f) { fprintf(stderr, "cannot write %s\n", path); exit(3); }
    fwrite(data, 1, len, f);
    fclose(f);
}

static void put32(unsigned char *p, uint32_t v) {
    p[0] = (unsigned char)v; p[1] = (unsigned char)(v >> 8); p[2] = (unsigned char)(v >> 16); p[3] = (unsigned char)(v >> 24);
}
static void putf(unsigned char *p, float f) { uint32_t u; memcpy(&u, &f, 4); put32(p, u); }

static void random_rays(cls_ray *r, size_t n, uint64_t seed) {
    cls_rng g;
    cls_rng_seed(&g, seed);
    for (size_t i = 0; i < n; i++) {
        r[i].p = cls_v3((cls_rng_uniform(&g) - 0.5) * 0.1, (cls_rng_uniform(&g) - 0.5) * 0.1,
                        (cls_rng_uniform(&g) - 0.5) * 0.02);
        cls_vec3 d;
        do d = cls_v3(2 * cls_rng_uniform(&g) - 1, 2 * cls_rng_uniform(&g) - 1, 2 * cls_rng_uniform(&g) - 1);
        while (cls_v3_dot(d, d) > 1 || cls_v3_dot(d, d) < 1e-6);
        r[i].d = cls_v3_norm(d);
        r[i].flux = 0.001 + cls_rng_uniform(&g);
    }
}

static int write_rays(cls_ctx *ctx, const char *path, const cls_ray *rays, size_t n, cls_quantity q) {
    cls_tm25_write_info info = {q, 0, "test source \xe2\x98\x80 \xc3\xbc", "cls tests", NULL, "round trip"};
    cls_tm25_writer *w = NULL;
    cls_status s = cls_tm25_writer_open(&w, ctx, path, &info);
    if (!s) s = cls_tm25_writer_write(w, rays, n);
    if (!s) s = cls_tm25_writer_finish(w);
    else cls_tm25_writer_abort(w);
    CHECK_MSG(s == CLS_OK, "writing %s: %s", path, cls_ctx_message(ctx));
    return s == CLS_OK;
}

/* Opens and scans; expects a bad-input failure whose message names the file and `word`. */
static void expect_bad(cls_ctx *ctx, const char *label, const char *path, const char *word) {
    cls_ctx_clear(ctx);
    cls_tm25_reader *r = NULL;
    cls_status s = cls_tm25_open(&r, ctx, path);
    if (!s) {
        cls_tm25_summary sum;
        s = cls_tm25_scan(r, &sum);
        if (!s) { /* and reading must fail the same way */
            cls_ray buf[64];
            size_t n;
            cls_tm25_rewind(r);
            do s = cls_tm25_read(r, buf, 64, &n); while (!s && n);
        }
    }
    cls_tm25_close(r);
    const char *msg = cls_ctx_message(ctx);
    const char *base = strrchr(path, '/') ? strrchr(path, '/') + 1 : path;
    CHECK_MSG(s == CLS_ERR_INPUT && cls_status_exit_code(s) == 1, "%s: status %d (%s)", label, (int)s, msg);
    CHECK_MSG(strstr(msg, base) != NULL, "%s: message lacks the file name: %s", label, msg);
    CHECK_MSG(strstr(msg, word) != NULL, "%s: message lacks \"%s\": %s", label, word, msg);
    printf("  %-34s -> %s\n", label, msg);
}

/* A corrupted copy of `good`: `edit` changes it in memory. */
typedef void (*edit_fn)(unsigned char *d, size_t *len);
static void bad_case(cls_ctx *ctx, const unsigned char *good, size_t len, const char *name, edit_fn edit,
                     const char *word) {
    unsigned char *d = malloc(len);
    memcpy(d, good, len);
    size_t n = len;
    edit(d, &n);
    const char *p = tpath(name);
    spit(p, d, n);
    free(d);
    expect_bad(ctx, name, p, word);
}

static void e_cut_header(unsigned char *d, size_t *n) { (void)d; *n = 100; }
static void e_cut_text(unsigned char *d, size_t *n) { (void)d; *n = 20000; }
static void e_cut_rays(unsigned char *d, size_t *n) { (void)d; *n -= 10; }
static void e_magic(unsigned char *d, size_t *n) { (void)n; d[3] = '6'; }
static void e_count(unsigned char *d, size_t *n) { (void)n; put32(d + 20, 11); }
static void e_huge_count(unsigned char *d, size_t *n) { (void)n; put32(d + 20, 0xffffff00u); put32(d + 24, 0x7fu); }
static void e_nan_pos(unsigned char *d, size_t *n) { (void)n; put32(d + HDR_END + 3 * REC + 4, 0x7fc00000u); }
static void e_inf_dir(unsigned char *d, size_t *n) { (void)n; put32(d + HDR_END + 5 * REC + 20, 0x7f800000u); }
static void e_neg_flux(unsigned char *d, size_t *n) { (void)n; putf(d + HDR_END + 7 * REC + 24, -1.0f); }
static void e_zero_dir(unsigned char *d, size_t *n) {
    (void)n;
    for (int c = 3; c < 6; c++) putf(d + HDR_END + 2 * REC + 4 * c, c == 4 ? -0.0f : 0.0f);
}
static void e_zero_rays(unsigned char *d, size_t *n) { (void)n; put32(d + 20, 0); }
static void e_tristim_type2(unsigned char *d, size_t *n) { (void)n; put32(d + 256 + 24, 1); put32(d + 60, 2); }
static void e_tristim_type1(unsigned char *d, size_t *n) { (void)n; put32(d + 256 + 24, 1); put32(d + 60, 1); }
static void e_no_flux(unsigned char *d, size_t *n) { (void)n; put32(d + 256 + 16, 0); }
static void e_stokes(unsigned char *d, size_t *n) { (void)n; put32(d + 256 + 20, 1); }
static void e_spidx(unsigned char *d, size_t *n) { (void)n; put32(d + 256 + 28, 1); }
static void e_type4_lum(unsigned char *d, size_t *n) { (void)n; put32(d + 60, 4); put32(d + 256 + 28, 1); }
static void e_type2_nowl(unsigned char *d, size_t *n) {
    (void)n; put32(d + 60, 2); put32(d + 256 + 16, 0); put32(d + 256 + 8, 1);
}
static void e_no_position(unsigned char *d, size_t *n) { (void)n; put32(d + 256, 0); }
static void e_flag2(unsigned char *d, size_t *n) { (void)n; put32(d + 256 + 12, 2); }
static void e_spectype(unsigned char *d, size_t *n) { (void)n; put32(d + 60, 9); }
static void e_spectra_huge(unsigned char *d, size_t *n) { (void)n; put32(d + 76, 3); put32(d + 60, 3); put32(d + HDR_END, 0x10000000u); }
static void e_extra_beyond(unsigned char *d, size_t *n) { (void)n; put32(d + 80, 2000); }
static void e_text_neg(unsigned char *d, size_t *n) { (void)n; put32(d + 84, 0xffffffe0u); }
static void e_bigendian(unsigned char *d, size_t *n) { (void)n; d[4] = 0; d[5] = 0; d[6] = 0x07; d[7] = 0xdd; }

static int count_tmp_files(void) { return t_count_temporaries(g_dir, ""); }

static void test_round_trip(cls_ctx *ctx) {
    printf("round trip\n");
    enum { N = 1000 };
    static cls_ray in[N], back[N];
    random_rays(in, N, 42);
    const char *p = tpath("roundtrip.tm25ray");
    remove(p);
    cls_ctx_clear(ctx);
    if (!write_rays(ctx, p, in, N, CLS_LUMINANCE)) return;
    CHECK(count_tmp_files() == 0);
    double want = 0;
    for (int i = 0; i < N; i++) want += (float)in[i].flux;

    cls_tm25_reader *r = NULL;
    cls_status s = cls_tm25_open(&r, ctx, p);
    CHECK_MSG(s == CLS_OK, "%s", cls_ctx_message(ctx));
    if (s) return;
    const cls_tm25_header *h = cls_tm25_get_header(r);
    CHECK(h->rays == N);
    CHECK(h->version == 2013);
    CHECK(h->ray_offset == HDR_END && h->header_end == HDR_END);
    CHECK(h->record_floats == 7);
    CHECK(h->file_size == HDR_END + (uint64_t)N * REC);
    CHECK(h->flags[CLS_TM25_FLAG_LUMINOUS] == 1 && h->flags[CLS_TM25_FLAG_RADIANT] == 0);
    CHECK(cls_tm25_quantity(r) == CLS_LUMINANCE);
    CHECK_REL(h->header_flux_lm, want, 1e-6);
    CHECK(isnan(h->header_flux_W));
    CHECK(strcmp(h->text[0], "test source \xe2\x98\x80 \xc3\xbc") == 0);
    CHECK(strcmp(h->text[1], "cls tests") == 0);
    CHECK(strcmp(h->text[7], "round trip") == 0);
    CHECK(strncmp(h->text[3], "cls ", 4) == 0);
    CHECK(strlen(h->date) == 20 && h->date[10] == 'T' && h->date[19] == 'Z');
    CHECK(strcmp(cls_tm25_additional_text(r), "") == 0);
    printf("  date %s, creator \"%s\"\n", h->date, h->text[3]);

    /* Small, uneven reads must give the same rays as one big one. */
    size_t got = 0, n = 0;
    do {
        s = cls_tm25_read(r, back + got, got + 7 <= N ? 7 : N - got, &n);
        got += n;
    } while (!s && n);
    CHECK_MSG(s == CLS_OK && got == N, "read %zu: %s", got, cls_ctx_message(ctx));
    double sum = 0, maxdp = 0, maxdl = 0, maxdd = 0;
    for (size_t i = 0; i < got; i++) {
        cls_vec3 dp = cls_v3_sub(back[i].p, in[i].p);
        double tol = 1e-6 * 1e-3 + 6e-8 * cls_v3_len(in[i].p); /* float32 millimetres */
        if (cls_v3_len(dp) > tol) maxdp = fmax(maxdp, cls_v3_len(dp) / tol);
        maxdl = fmax(maxdl, fabs(cls_v3_len(back[i].d) - 1));
        maxdd = fmax(maxdd, cls_v3_len(cls_v3_sub(back[i].d, in[i].d)));
        sum += back[i].flux;
    }
    CHECK_MSG(maxdp == 0, "position error %g x tolerance", maxdp);
    CHECK(maxdl < 1e-14);
    CHECK(maxdd < 2e-7);
    CHECK_REL(sum, want, 1e-12);
    s = cls_tm25_read(r, back, N, &n);
    CHECK(s == CLS_OK && n == 0);

    CHECK(cls_tm25_rewind(r) == CLS_OK);
    s = cls_tm25_read(r, back, N, &n);
    CHECK(s == CLS_OK && n == N && back[N - 1].flux == (float)in[N - 1].flux);

    CHECK(cls_tm25_rewind(r) == CLS_OK);
    cls_tm25_summary sm;
    s = cls_tm25_scan(r, &sm);
    CHECK(s == CLS_OK && sm.rays == N);
    CHECK_REL(sm.flux_lm, want, 1e-12);
    CHECK(isnan(sm.flux_W));
    double lo[3] = {1, 1, 1}, hi[3] = {-1, -1, -1};
    for (int i = 0; i < N; i++)
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], cls_v3_get(back[i].p, a));
            hi[a] = fmax(hi[a], cls_v3_get(back[i].p, a));
        }
    for (int a = 0; a < 3; a++) {
        CHECK_NEAR(cls_v3_get(sm.bbox.min, a), lo[a], 1e-15);
        CHECK_NEAR(cls_v3_get(sm.bbox.max, a), hi[a], 1e-15);
    }
    CHECK_MSG(cls_ctx_warning_count(ctx) == 0, "unexpected warning: %s", cls_ctx_warning(ctx, 0));
    cls_tm25_close(r);

    /* Radiometric. */
    p = tpath("roundtrip_W.tm25ray");
    cls_ctx_clear(ctx);
    if (!write_rays(ctx, p, in, 100, CLS_RADIANCE)) return;
    if (cls_tm25_open(&r, ctx, p) == CLS_OK) {
        CHECK(cls_tm25_quantity(r) == CLS_RADIANCE);
        CHECK(isnan(cls_tm25_get_header(r)->header_flux_lm));
        CHECK(cls_tm25_scan(r, &sm) == CLS_OK && sm.rays == 100 && isnan(sm.flux_lm) && sm.flux_W > 0);
        CHECK_REL(sm.flux_W, cls_tm25_get_header(r)->header_flux_W, 1e-6);
        cls_tm25_close(r);
    } else CHECK_MSG(0, "%s", cls_ctx_message(ctx));

    /* Abort leaves nothing behind; a bad ray fails the writer with its index. */
    cls_tm25_write_info info = {CLS_LUMINANCE, 0, NULL, NULL, NULL, NULL};
    cls_tm25_writer *w = NULL;
    const char *pa = tpath("aborted.tm25ray");
    remove(pa);
    CHECK(cls_tm25_writer_open(&w, ctx, pa, &info) == CLS_OK);
    CHECK(cls_tm25_writer_write(w, in, 10) == CLS_OK);
    /* while it is written the file has no name (O_TMPFILE), or the one temporary name */
    int unnamed = t_unnamed_outputs(g_dir);
    printf("a ray file in the making: %d temporary names in its folder (%s)\n", count_tmp_files(),
           unnamed ? "unnamed, O_TMPFILE" : "named temporary");
    CHECK(count_tmp_files() == (unnamed ? 0 : 1));
    cls_tm25_writer_abort(w);
    CHECK(count_tmp_files() == 0);
    struct stat st;
    CHECK(stat(pa, &st) != 0);
    cls_ray badr[3] = {in[0], in[1], in[2]};
    badr[2].flux = NAN;
    CHECK(cls_tm25_writer_open(&w, ctx, pa, &info) == CLS_OK);
    s = cls_tm25_writer_write(w, badr, 3);
    CHECK_MSG(s == CLS_ERR_INPUT && strstr(cls_ctx_message(ctx), "ray 2"), "%s", cls_ctx_message(ctx));
    CHECK(cls_tm25_writer_finish(w) != CLS_OK);
    CHECK(stat(pa, &st) != 0 && count_tmp_files() == 0);
    CHECK(cls_tm25_writer_open(&w, ctx, pa, &info) == CLS_OK);
    CHECK(cls_tm25_writer_finish(w) == CLS_ERR_USAGE); /* zero rays */
    CHECK(stat(pa, &st) != 0 && count_tmp_files() == 0);
    cls_tm25_writer_abort(NULL);
    cls_tm25_close(NULL);
}

static void test_bad_inputs(cls_ctx *ctx) {
    printf("bad input\n");
    enum { N = 10 };
    cls_ray rays[N];
    random_rays(rays, N, 7);
    char p[4200]; /* tpath's buffers are reused */
    snprintf(p, sizeof p, "%s", tpath("good10.tm25ray"));
    cls_ctx_clear(ctx);
    if (!write_rays(ctx, p, rays, N, CLS_LUMINANCE)) return;
    unsigned char *good = NULL;
    size_t len = 0;
    good = (unsigned char *)t_read_file(p, &len);
    int ok = good && len == HDR_END + N * REC;
    CHECK(ok);
    if (!ok) { free(good); return; }

    bad_case(ctx, good, len, "cut_in_header.tm25ray", e_cut_header, "truncated");
    bad_case(ctx, good, len, "cut_in_text.tm25ray", e_cut_text, "truncated");
    bad_case(ctx, good, len, "cut_in_rays.tm25ray", e_cut_rays, "beyond the file");
    bad_case(ctx, good, len, "bad_magic.tm25ray", e_magic, "magic");
    bad_case(ctx, good, len, "count_beyond.tm25ray", e_count, "ray count beyond the file");
    bad_case(ctx, good, len, "nan_position.tm25ray", e_nan_pos, "ray 3");
    bad_case(ctx, good, len, "nan_position2.tm25ray", e_nan_pos, "column y is NaN");
    bad_case(ctx, good, len, "inf_direction.tm25ray", e_inf_dir, "column kz is +infinite");
    bad_case(ctx, good, len, "negative_flux.tm25ray", e_neg_flux, "negative");
    bad_case(ctx, good, len, "zero_direction.tm25ray", e_zero_dir, "zero-length direction");
    bad_case(ctx, good, len, "zero_rays.tm25ray", e_zero_rays, "zero");
    bad_case(ctx, good, len, "tristimulus_type2.tm25ray", e_tristim_type2, "spectrum type");
    bad_case(ctx, good, len, "tristimulus_type1.tm25ray", e_tristim_type1, "tristimulus flag");
    bad_case(ctx, good, len, "no_flux_flag.tm25ray", e_no_flux, "flux flag");
    bad_case(ctx, good, len, "stokes_no_radiant.tm25ray", e_stokes, "Stokes");
    bad_case(ctx, good, len, "spectrum_index_type0.tm25ray", e_spidx, "spectrum index flag");
    bad_case(ctx, good, len, "type4_luminous.tm25ray", e_type4_lum, "luminous flux flag");
    bad_case(ctx, good, len, "type2_no_wavelength.tm25ray", e_type2_nowl, "wavelength flag");
    bad_case(ctx, good, len, "no_position.tm25ray", e_no_position, "position flag");
    bad_case(ctx, good, len, "flag_is_2.tm25ray", e_flag2, "must be 0 or 1");
    bad_case(ctx, good, len, "spectrum_type_9.tm25ray", e_spectype, "spectrum type");
    bad_case(ctx, good, len, "spectra_huge.tm25ray", e_spectra_huge, "truncated");
    bad_case(ctx, good, len, "extra_beyond.tm25ray", e_extra_beyond, "truncated");
    bad_case(ctx, good, len, "text_negative.tm25ray", e_text_neg, "additional text");
    bad_case(ctx, good, len, "big_endian.tm25ray", e_bigendian, "big-endian");

    /* A lying ray count far above the limit is a limit error, not an allocation. */
    {
        unsigned char *d = malloc(len);
        memcpy(d, good, len);
        size_t n = len;
        e_huge_count(d, &n);
        const char *q = tpath("huge_count.tm25ray");
        spit(q, d, n);
        free(d);
        cls_ctx_clear(ctx);
        cls_tm25_reader *r = NULL;
        cls_status s = cls_tm25_open(&r, ctx, q);
        CHECK_MSG(s == CLS_ERR_LIMIT && strstr(cls_ctx_message(ctx), "limit"), "%s", cls_ctx_message(ctx));
        cls_tm25_close(r);
        /* and a context limit below the file's count */
        cls_ctx_clear(ctx);
        uint64_t keep = cls_ctx_limits(ctx)->max_rays;
        cls_ctx_limits(ctx)->max_rays = 5;
        s = cls_tm25_open(&r, ctx, p);
        CHECK_MSG(s == CLS_ERR_LIMIT && cls_status_exit_code(s) == 1, "%s", cls_ctx_message(ctx));
        cls_tm25_close(r);
        cls_ctx_limits(ctx)->max_rays = keep;
    }
    /* Missing file: an I/O error naming it. */
    cls_ctx_clear(ctx);
    cls_tm25_reader *r = NULL;
    CHECK(cls_tm25_open(&r, ctx, tpath("does_not_exist.tm25ray")) == CLS_ERR_IO && r == NULL);
    CHECK(strstr(cls_ctx_message(ctx), "does_not_exist") != NULL);

    /* Not errors, but warnings: version, byte-swapped NaN flux, header/rays disagreement,
     * bytes between header and rays (fewer rays than the file holds). */
    {
        unsigned char *d = malloc(len);
        memcpy(d, good, len);
        put32(d + 4, 2014);
        d[12] = 0x7f; d[13] = 0x80; d[14] = 0x00; d[15] = 0x01; /* 0x7f800001 byte-swapped */
        put32(d + 20, N - 2);
        const char *q = tpath("warnings.tm25ray");
        spit(q, d, len);
        cls_ctx_clear(ctx);
        CHECK(cls_tm25_open(&r, ctx, q) == CLS_OK);
        if (r) {
            const cls_tm25_header *h = cls_tm25_get_header(r);
            CHECK(isnan(h->header_flux_lm));
            CHECK(h->version == 2014);
            CHECK(h->rays == N - 2 && h->ray_offset == HDR_END + 2 * REC);
            cls_tm25_summary sm;
            CHECK(cls_tm25_scan(r, &sm) == CLS_OK && sm.rays == N - 2);
            size_t nw = cls_ctx_warning_count(ctx);
            int vers = 0, swap = 0, gap = 0;
            for (size_t i = 0; i < nw; i++) {
                const char *m = cls_ctx_warning(ctx, i);
                printf("  warning: %s\n", m);
                vers |= strstr(m, "version") != NULL;
                swap |= strstr(m, "byte-swapped NaN") != NULL;
                gap |= strstr(m, "bytes between") != NULL;
            }
            CHECK(vers && swap && gap);
            cls_tm25_close(r);
        }
        /* header flux twice the rays: warn, do not fail */
        memcpy(d, good, len);
        float hf;
        uint32_t u = (uint32_t)d[12] | (uint32_t)d[13] << 8 | (uint32_t)d[14] << 16 | (uint32_t)d[15] << 24;
        memcpy(&hf, &u, 4);
        putf(d + 12, 2 * hf);
        q = tpath("flux_mismatch.tm25ray");
        spit(q, d, len);
        cls_ctx_clear(ctx);
        CHECK(cls_tm25_open(&r, ctx, q) == CLS_OK);
        if (r) {
            cls_tm25_summary sm;
            CHECK(cls_tm25_scan(r, &sm) == CLS_OK);
            CHECK(cls_ctx_warning_count(ctx) == 1 && strstr(cls_ctx_warning(ctx, 0), "rays sum to"));
            printf("  warning: %s\n", cls_ctx_warning(ctx, 0));
            cls_tm25_close(r);
        }
        free(d);
    }

    /* Random corruption of the header region and the first rays: never a crash, and a
     * failure is always a status with a message. */
    {
        cls_rng g;
        cls_rng_seed(&g, 99);
        unsigned char *d = malloc(len);
        const char *q = tpath("fuzz.tm25ray");
        int fails = 0, oks = 0;
        for (int it = 0; it < 400; it++) {
            memcpy(d, good, len);
            int k = 1 + (int)(cls_rng_next(&g) % 8);
            for (int j = 0; j < k; j++) {
                size_t at = (cls_rng_next(&g) & 1) ? cls_rng_next(&g) % 300 : cls_rng_next(&g) % len;
                d[at] = (unsigned char)cls_rng_next(&g);
            }
            size_t n = (cls_rng_next(&g) % 8 == 0) ? cls_rng_next(&g) % len : len;
            spit(q, d, n);
            cls_ctx_clear(ctx);
            cls_status s = cls_tm25_open(&r, ctx, q);
            if (!s) {
                cls_tm25_summary sm;
                s = cls_tm25_scan(r, &sm);
                cls_tm25_close(r);
            }
            if (s) {
                fails++;
                CHECK(s != CLS_ERR_INTERNAL && *cls_ctx_message(ctx));
            } else oks++;
        }
        free(d);
        printf("  fuzz: 400 corrupted files, %d rejected, %d accepted, no crash\n", fails, oks);
    }
    free(good);
}

/* The optional header parts our writer never produces: two spectral tables (padded per
 * table, which the reader must tolerate), an extra column with its name, additional text,
 * and both flux columns; record x y z kx ky kz W lm extra = 9 floats. */
static void test_full_layout(cls_ctx *ctx) {
    printf("full layout\n");
    enum { N = 5, NF = 9 };
    size_t hdr = HDR_END + 64 + 512 + 32, len = hdr + N * NF * 4;
    unsigned char *d = calloc(1, len);
    memcpy(d, "TM25", 4);
    put32(d + 4, 2013);
    putf(d + 12, 5 * 2.0f);
    putf(d + 16, 5 * 0.5f);
    put32(d + 20, N);
    put32(d + 60, 3);
    put32(d + 76, 2);
    put32(d + 80, 1);
    put32(d + 84, 32);
    put32(d + 256, 1); put32(d + 260, 1); put32(d + 264, 1); put32(d + 272, 1);
    const char *name = "Lamp \xc3\x9c";
    put32(d + 288, 'L'); put32(d + 292, 'a'); put32(d + 296, 'm'); put32(d + 300, 'p'); put32(d + 304, ' ');
    put32(d + 308, 0xdc);
    put32(d + 288 + 4000, 0x110000); /* not a code point: becomes U+FFFD */
    unsigned char *t = d + HDR_END;
    put32(t, 2); putf(t + 4, 500); putf(t + 8, 1); putf(t + 12, 600); putf(t + 16, 0.5f);
    put32(t + 32, 1); putf(t + 36, 550); putf(t + 40, 1);
    unsigned char *c = d + HDR_END + 64;
    const char *cn = "weight";
    for (int i = 0; cn[i]; i++) put32(c + 4 * i, (uint32_t)cn[i]);
    unsigned char *x = c + 512;
    const char *tx = "hello";
    for (int i = 0; tx[i]; i++) put32(x + 4 * i, (uint32_t)tx[i]);
    for (int i = 0; i < N; i++) {
        float v[NF] = {(float)i, 1, 2, 0, 0, 3, 0.5f, 2.0f, 42};
        for (int k = 0; k < NF; k++) putf(d + hdr + (size_t)(i * NF + k) * 4, v[k]);
    }
    const char *p = tpath("full_layout.tm25ray");
    spit(p, d, len);
    free(d);
    cls_ctx_clear(ctx);
    cls_tm25_reader *r = NULL;
    cls_status s = cls_tm25_open(&r, ctx, p);
    CHECK_MSG(s == CLS_OK, "%s", cls_ctx_message(ctx));
    if (s) return;
    const cls_tm25_header *h = cls_tm25_get_header(r);
    CHECK(h->record_floats == NF);
    CHECK(h->header_end == hdr && h->ray_offset == hdr);
    CHECK(h->n_extra == 1 && strcmp(h->extra_names[0], "weight") == 0);
    CHECK(strcmp(h->text[0], name) == 0);
    CHECK(strcmp(h->text[1], "\xef\xbf\xbd") == 0);
    CHECK(strcmp(cls_tm25_additional_text(r), "hello") == 0);
    CHECK(cls_tm25_quantity(r) == CLS_LUMINANCE);
    cls_ray rays[N];
    size_t n;
    CHECK(cls_tm25_read(r, rays, N, &n) == CLS_OK && n == N);
    CHECK(rays[4].flux == 2.0 && rays[4].p.x == 4e-3 && rays[4].d.z == 1.0);
    cls_tm25_rewind(r);
    cls_tm25_summary sm;
    CHECK(cls_tm25_scan(r, &sm) == CLS_OK);
    CHECK_NEAR(sm.flux_lm, 10, 1e-12);
    CHECK_NEAR(sm.flux_W, 2.5, 1e-12);
    for (size_t i = 0; i < cls_ctx_warning_count(ctx); i++) printf("  warning: %s\n", cls_ctx_warning(ctx, i));
    CHECK(cls_ctx_warning_count(ctx) == 1); /* the replaced code unit */
    cls_tm25_close(r);
}

static void open_corpus(cls_ctx *ctx, const char *dir, const char *rel, cls_tm25_reader **r, cls_tm25_summary *sm,
                        cls_status *st) {
    char p[4200];
    snprintf(p, sizeof p, "%s/%s", dir, rel);
    cls_ctx_clear(ctx);
    *r = NULL;
    *st = cls_tm25_open(r, ctx, p);
    if (!*st) *st = cls_tm25_scan(*r, sm);
    CHECK_MSG(*st == CLS_OK, "%s: %s", rel, cls_ctx_message(ctx));
    if (*st) return;
    const cls_tm25_header *h = cls_tm25_get_header(*r);
    printf("  %s\n    rays %" PRIu64 ", record %d floats, header_end %" PRIu64 ", ray_offset %" PRIu64
           ", file %" PRIu64 " bytes\n    header %g lm / %g W, rays %.6g lm / %.6g W, spectrum type %d, %d tables,"
           " date \"%s\"\n    bbox [%.4f %.4f %.4f] .. [%.4f %.4f %.4f] mm\n",
           rel, h->rays, h->record_floats, h->header_end, h->ray_offset, h->file_size, h->header_flux_lm,
           h->header_flux_W, sm->flux_lm, sm->flux_W, h->spectrum_type, h->n_spectral_tables, h->date,
           sm->bbox.min.x * 1e3, sm->bbox.min.y * 1e3, sm->bbox.min.z * 1e3, sm->bbox.max.x * 1e3,
           sm->bbox.max.y * 1e3, sm->bbox.max.z * 1e3);
    for (int i = 0; i < CLS_TM25_NTEXT; i++)
        if (*h->text[i]) printf("    text[%d] \"%s\"\n", i, h->text[i]);
    for (size_t i = 0; i < cls_ctx_warning_count(ctx); i++) printf("    warning: %s\n", cls_ctx_warning(ctx, i));
}

static void test_corpus(cls_ctx *ctx, const char *dir) {
    printf("corpus %s\n", dir);
    cls_tm25_reader *r;
    cls_tm25_summary sm;
    cls_status st;

    open_corpus(ctx, dir, "tm25/TM25RaySetTools/rayfile_LERTDUW_S2WP_green_100k_20161013_IES_TM25.TM25RAY", &r, &sm, &st);
    if (!st) {
        const cls_tm25_header *h = cls_tm25_get_header(r);
        CHECK(h->rays == 100000 && sm.rays == 100000);
        CHECK(h->ray_offset == 36992);
        CHECK(h->header_end == 36992); /* 12 bytes of padding after the 86-pair spectral table */
        CHECK(h->record_floats == 7);
        CHECK(cls_tm25_quantity(r) == CLS_LUMINANCE);
        CHECK_REL(sm.flux_lm, 337, 0.001);
        CHECK_REL(h->header_flux_lm, 337, 0.001);
        CHECK(isnan(sm.flux_W));
        const double tol = 0.01e-3;
        CHECK_NEAR(sm.bbox.min.x, -2.93e-3, tol); CHECK_NEAR(sm.bbox.max.x, 2.93e-3, tol);
        CHECK_NEAR(sm.bbox.min.y, -3.22e-3, tol); CHECK_NEAR(sm.bbox.max.y, 3.27e-3, tol);
        CHECK_NEAR(sm.bbox.min.z, -1.18e-3, tol); CHECK_NEAR(sm.bbox.max.z, 0.02e-3, tol);
        /* reading gives the same flux and unit directions */
        static cls_ray buf[4096];
        size_t n, total = 0;
        double sum = 0, maxdl = 0;
        cls_tm25_rewind(r);
        while (cls_tm25_read(r, buf, 4096, &n) == CLS_OK && n) {
            for (size_t i = 0; i < n; i++) {
                sum += buf[i].flux;
                maxdl = fmax(maxdl, fabs(cls_v3_len(buf[i].d) - 1));
            }
            total += n;
        }
        CHECK(total == 100000);
        CHECK_REL(sum, sm.flux_lm, 1e-12);
        CHECK(maxdl < 1e-14);
    }
    cls_tm25_close(r);

    open_corpus(ctx, dir, "tm25/TM25RaySetTools/Cyl10k.1.tm25ray", &r, &sm, &st);
    if (!st) {
        const cls_tm25_header *h = cls_tm25_get_header(r);
        CHECK(h->rays == 10000 && sm.rays == 10000);
        CHECK(h->ray_offset == 36288);
        CHECK_NEAR(h->header_flux_lm, 1, 1e-6);
        CHECK_REL(sm.flux_lm, 10000, 1e-6);
        int warned = 0;
        for (size_t i = 0; i < cls_ctx_warning_count(ctx); i++)
            warned |= strstr(cls_ctx_warning(ctx, i), "rays sum to") != NULL;
        CHECK_MSG(warned, "no warning on the header flux of Cyl10k.1");
    }
    cls_tm25_close(r);

    open_corpus(ctx, dir, "tm25/TM25RaySetTools/Cyl100k_intpl.TM25RAY", &r, &sm, &st);
    if (!st) CHECK(sm.rays == cls_tm25_get_header(r)->rays && sm.rays > 0);
    cls_tm25_close(r);
}

/* Streams longer than the reader's buffers (two of 4 MiB, one read ahead on a thread while
 * the other is converted): every ray in order across the buffer edges, in chunks that do
 * not divide them; a rewind in the middle (the read ahead dropped); the scan's sums (its
 * blocks on several threads), from the start and from inside a buffer; invalid rays in two
 * blocks, the first reported; and a file cut short after opening, reported at the ray where
 * it ends by the reads and by the scan. */
static void test_stream_blocks(cls_ctx *ctx) {
    enum { N = 400003, CUT = 200000 };
    char path[4200];
    snprintf(path, sizeof path, "%s/stream_blocks.tm25ray", g_dir);
    cls_tm25_write_info info = {CLS_LUMINANCE, 0, "stream", NULL, NULL, NULL};
    cls_tm25_writer *w = NULL;
    CHECK(cls_tm25_writer_open(&w, ctx, path, &info) == CLS_OK);
    static cls_ray rays[4096];
    double want_flux = 0;
    for (size_t i0 = 0; w && i0 < N; i0 += 4096) {
        size_t k = N - i0 < 4096 ? N - i0 : 4096;
        for (size_t j = 0; j < k; j++) {
            size_t i = i0 + j;
            rays[j].p = cls_v3((double)i * 1e-3, -(double)(i % 977) * 1e-3, 0); /* whole millimetres */
            rays[j].d = cls_v3(0, 0, 1);
            rays[j].flux = (double)(i % 1000 + 1);
            want_flux += rays[j].flux;
        }
        CHECK(cls_tm25_writer_write(w, rays, k) == CLS_OK);
    }
    if (w) CHECK(cls_tm25_writer_finish(w) == CLS_OK);
    cls_tm25_reader *r = NULL;
    CHECK(cls_tm25_open(&r, ctx, path) == CLS_OK);
    if (!r) return;
    cls_tm25_summary sm;
    CHECK(cls_tm25_scan(r, &sm) == CLS_OK);
    printf("stream of %d rays: scan %llu rays, %.17g lm (written %.17g), x %g..%g mm\n", N, (unsigned long long)sm.rays,
           sm.flux_lm, want_flux, sm.bbox.min.x * 1e3, sm.bbox.max.x * 1e3);
    CHECK(sm.rays == N && sm.flux_lm == want_flux); /* integers: exact in any order */
    CHECK(fabs(sm.bbox.max.x * 1e3 - (N - 1)) < 1e-6 && fabs(sm.bbox.min.y * 1e3 + 976) < 1e-6);
    for (int pass = 0; pass < 2; pass++) {
        CHECK(cls_tm25_rewind(r) == CLS_OK);
        size_t got = 0, bad = 0, n = 0;
        size_t stop = pass == 0 ? 180001 : N; /* pass 0 stops inside the second buffer */
        cls_status st;
        while (got < stop && (st = cls_tm25_read(r, rays, stop - got < 3001 ? stop - got : 3001, &n)) == CLS_OK && n) {
            for (size_t j = 0; j < n; j++) {
                size_t i = got + j;
                if (lround(rays[j].p.x * 1e3) != (long)i || lround(-rays[j].p.y * 1e3) != (long)(i % 977) ||
                    rays[j].flux != (double)(i % 1000 + 1))
                    bad++;
            }
            got += n;
        }
        printf("pass %d: %zu rays read in chunks of 3001, %zu not as written\n", pass, got, bad);
        CHECK(got == stop && bad == 0);
    }
    /* the scan from inside a buffer: what it still holds, then the blocks after it */
    CHECK(cls_tm25_rewind(r) == CLS_OK);
    size_t n0 = 0;
    CHECK(cls_tm25_read(r, rays, 1000, &n0) == CLS_OK && n0 == 1000);
    double head = 0;
    for (size_t i = 0; i < 1000; i++) head += (double)(i % 1000 + 1);
    CHECK(cls_tm25_scan(r, &sm) == CLS_OK && sm.rays == N - 1000 && sm.flux_lm == want_flux - head);
    CHECK(fabs(sm.bbox.min.x * 1e3 - 1000) < 1e-6);
    size_t n1 = 1;
    CHECK(cls_tm25_read(r, rays, 10, &n1) == CLS_OK && n1 == 0); /* the scan reached the end */
    const cls_tm25_header *h = cls_tm25_get_header(r);
    /* invalid rays in two blocks (the scan's threads take blocks in any order): the first named */
    FILE *pf = fopen(path, "r+b");
    CHECK(pf != NULL);
    static const unsigned char qnan[4] = {0x00, 0x00, 0xc0, 0x7f};
    const long bad_at[2] = {350000, 200000};
    for (int b = 0; pf && b < 2; b++) {
        CHECK(fseeko(pf, (off_t)(h->ray_offset + (uint64_t)bad_at[b] * 28 + 4), SEEK_SET) == 0);
        CHECK(fwrite(qnan, 1, 4, pf) == 4);
    }
    if (pf) fclose(pf);
    CHECK(cls_tm25_rewind(r) == CLS_OK);
    CHECK(cls_tm25_scan(r, &sm) == CLS_ERR_INPUT);
    printf("NaN y at rays 200000 and 350000: %s\n", cls_ctx_message(ctx));
    CHECK(strstr(cls_ctx_message(ctx), "ray 200000 (0-based") && strstr(cls_ctx_message(ctx), "column y is NaN"));
    /* cut the file after it was opened: the rays stop where the file does */
    CHECK(cls_tm25_rewind(r) == CLS_OK);
    CHECK(truncate(path, (off_t)(h->ray_offset + (uint64_t)CUT * 28)) == 0);
    size_t got = 0, n = 0;
    cls_status st;
    while ((st = cls_tm25_read(r, rays, 4096, &n)) == CLS_OK && n) got += n;
    printf("cut at ray %d after opening: %zu rays read, then: %s\n", CUT, got, cls_ctx_message(ctx));
    CHECK(st == CLS_ERR_INPUT && got <= CUT);
    CHECK(strstr(cls_ctx_message(ctx), "truncated: the file ended at ray 200000 of 400003") != NULL);
    CHECK(cls_tm25_rewind(r) == CLS_OK); /* the scan: the block the file ends in is reported */
    CHECK(cls_tm25_scan(r, &sm) == CLS_ERR_INPUT);
    printf("the scan of the cut file: %s\n", cls_ctx_message(ctx));
    CHECK(strstr(cls_ctx_message(ctx), "truncated: the file ended at ray 200000 of 400003") != NULL);
    cls_tm25_close(r);
    unlink(path);
}

int main(void) {
    snprintf(g_dir, sizeof g_dir, "%s/tm25", t_tmpdir());
    mkdir(g_dir, 0755);
    cls_ctx *ctx;
    if (cls_ctx_create(&ctx)) return 3;
    test_round_trip(ctx);
    test_bad_inputs(ctx);
    test_full_layout(ctx);
    test_stream_blocks(ctx);
    const char *corpus = t_corpus();
    int skip = 0;
    if (corpus) test_corpus(ctx, corpus);
    else {
        printf("corpus not found (set CLS_CORPUS_DIR): skipping the corpus checks\n");
        skip = 1;
    }
    cls_ctx_free(ctx);
    int rc = t_report("test_tm25");
    return rc ? rc : skip ? 77 : 0;
}
