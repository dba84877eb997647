/* Camera measurement sets (acquire/mset.c, hdr.c, image_raw.c): the HDR merge on simulated
 * brackets with Poisson and read noise, a manifest and images written and read back, broken
 * inputs with the messages they must give, and the coverage of the sphere of directions. */
#define _DEFAULT_SOURCE /* realpath, symlink */
#include "cls_acquire.h"
#include "testutil.h"

#include <dirent.h>
#include <json-c/json.h>
#include <stdint.h>
#include <unistd.h>

/* ---------------------------------------------------------------- helpers */

static double gauss(cls_rng *r) {
    double u = 1.0 - cls_rng_uniform(r), v = cls_rng_uniform(r);
    return sqrt(-2.0 * log(u)) * cos(2.0 * CLS_PI * v);
}

/* Poisson deviate: multiplication for small means, PTRS (Hoermann 1993) otherwise. */
static double poisson(cls_rng *r, double lam) {
    if (lam <= 0) return 0;
    if (lam < 10) {
        double L = exp(-lam), p = 1.0;
        int k = 0;
        do { k++; p *= cls_rng_uniform(r); } while (p > L);
        return k - 1;
    }
    double slam = sqrt(lam), loglam = log(lam);
    double b = 0.931 + 2.53 * slam, a = -0.059 + 0.02483 * b;
    double invalpha = 1.1239 + 1.1328 / (b - 3.4), vr = 0.9277 - 3.6224 / (b - 2);
    for (;;) {
        double U = cls_rng_uniform(r) - 0.5, V = cls_rng_uniform(r);
        double us = 0.5 - fabs(U);
        double k = floor((2 * a / us + b) * U + lam + 0.43);
        if (us >= 0.07 && V <= vr) return k;
        if (k < 0 || (us < 0.013 && V > us)) continue;
        if (log(V) + log(invalpha) - log(a / (us * us) + b) <= -lam + k * loglam - lgamma(k + 1)) return k;
    }
}

/* Files in dir whose names look like our temporaries ("name.ext.XXXXXX"). */
static int count_temporaries(const char *dir) {
    DIR *d = opendir(dir);
    int n = 0;
    struct dirent *e;
    while (d && (e = readdir(d)) != NULL)
        if (strstr(e->d_name, ".png.") || strstr(e->d_name, ".exr.") || strstr(e->d_name, ".json.")) n++;
    if (d) closedir(d);
    return n;
}

static const char *msg_of(cls_ctx *ctx) { return cls_ctx_message(ctx); }

static int has_warning(cls_ctx *ctx, const char *needle) {
    for (size_t i = 0; i < cls_ctx_warning_count(ctx); i++)
        if (strstr(cls_ctx_warning(ctx, i), needle)) return 1;
    return 0;
}

static char *join(const char *dir, const char *name) {
    size_t n = strlen(dir) + strlen(name) + 2;
    char *s = malloc(n);
    snprintf(s, n, "%s/%s", dir, name);
    return s;
}

static void spit(const char *path, const void *data, size_t len) {
    FILE *f = fopen(path, "wb");
    if (!f) { fprintf(stderr, "cannot write %s\n", path); exit(3); }
    fwrite(data, 1, len, f);
    fclose(f);
}


static void fill_image(cls_image *im, int w, int h, float v) {
    im->w = w;
    im->h = h;
    im->data = malloc((size_t)w * h * sizeof(float));
    for (size_t i = 0; i < (size_t)w * h; i++) im->data[i] = v;
}

/* An 8-bit RGB PNG written by hand (stored deflate blocks): a colour image for the reader. */
static uint32_t crc32_of(const unsigned char *p, size_t n, uint32_t c) {
    c = ~c;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
    }
    return ~c;
}
static void put32(unsigned char *p, uint32_t v) { p[0] = v >> 24; p[1] = v >> 16; p[2] = v >> 8; p[3] = v; }
static size_t png_chunk(unsigned char *out, const char *type, const unsigned char *data, uint32_t len) {
    put32(out, len);
    memcpy(out + 4, type, 4);
    if (len) memcpy(out + 8, data, len);
    put32(out + 8 + len, crc32_of(out + 4, 4 + (size_t)len, 0));
    return 12 + (size_t)len;
}
static void write_rgb_png(const char *path, int w, int h) {
    size_t row = 1 + 3 * (size_t)w, raw_n = row * h;
    unsigned char *raw = calloc(raw_n, 1);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < 3 * w; x++) raw[y * row + 1 + x] = (unsigned char)(x * 7 + y);
    size_t nblocks = (raw_n + 65534) / 65535;
    unsigned char *z = malloc(2 + raw_n + 5 * nblocks + 4);
    size_t zn = 0;
    z[zn++] = 0x78; z[zn++] = 0x01;
    uint32_t a = 1, b = 0;
    for (size_t off = 0; off < raw_n;) {
        size_t len = raw_n - off > 65535 ? 65535 : raw_n - off;
        z[zn++] = off + len == raw_n;
        z[zn++] = len & 0xff; z[zn++] = len >> 8; z[zn++] = ~len & 0xff; z[zn++] = (~len >> 8) & 0xff;
        memcpy(z + zn, raw + off, len);
        for (size_t i = 0; i < len; i++) { a = (a + raw[off + i]) % 65521; b = (b + a) % 65521; }
        zn += len;
        off += len;
    }
    put32(z + zn, (b << 16) | a);
    zn += 4;
    unsigned char *png = malloc(8 + 25 + 12 + zn + 12), ihdr[13];
    size_t n = 0;
    memcpy(png, "\x89PNG\r\n\x1a\n", 8);
    n = 8;
    put32(ihdr, (uint32_t)w); put32(ihdr + 4, (uint32_t)h);
    ihdr[8] = 8; ihdr[9] = 2; ihdr[10] = ihdr[11] = ihdr[12] = 0;
    n += png_chunk(png + n, "IHDR", ihdr, 13);
    n += png_chunk(png + n, "IDAT", z, (uint32_t)zn);
    n += png_chunk(png + n, "IEND", NULL, 0);
    spit(path, png, n);
    free(raw); free(z); free(png);
}

/* ---------------------------------------------------------------- (a) HDR merge */

static void test_hdr_merge(void) {
    enum { W = 256, H = 256, N = 3, NZERO = 1024, NSAT = 256 };
    const size_t npix = (size_t)W * H;
    const double t0 = 3e-4, ke = 2.0, sr = 2.0, sat = 4095;
    const int ndark = 16;
    const double t[N] = {t0, 16 * t0, 256 * t0}, g[N] = {1.0, 1.0, 2.0};
    cls_rng rng;
    cls_rng_seed(&rng, 20240611);
    double *truth = malloc(npix * sizeof(double)), *dark_true = malloc(npix * sizeof(double));
    cls_image raw[N], dark[N];
    for (int i = 0; i < N; i++) { fill_image(&raw[i], W, H, 0); fill_image(&dark[i], W, H, 0); }
    unsigned char *sat_mask = calloc(npix, 1); /* bit i: exposure i saturated */
    for (size_t k = 0; k < npix; k++) {
        if (k < NZERO) truth[k] = 0;
        else if (k < NZERO + NSAT) truth[k] = 1e9; /* saturated in every exposure */
        else truth[k] = pow(10.0, -1.0 + 8.0 * cls_rng_uniform(&rng)); /* 1e-1 .. 1e7 DN/s */
        dark_true[k] = 50 + 20 * cls_rng_uniform(&rng);
    }
    for (int i = 0; i < N; i++)
        for (size_t k = 0; k < npix; k++) {
            double mean_dn = truth[k] * t[i] * g[i];
            double v;
            if (mean_dn > 4 * sat) v = sat; /* far beyond the ADC: no need to sample */
            else {
                double e = poisson(&rng, truth[k] * t[i] * ke); /* electrons */
                v = floor(dark_true[k] + e * g[i] / ke + sr * gauss(&rng) + 0.5);
                if (v > sat) v = sat;
                if (v < 0) v = 0;
            }
            raw[i].data[k] = (float)v;
            if (v >= sat) sat_mask[k] |= (unsigned char)(1u << i);
            /* the dark file: mean of ndark quantised dark exposures */
            double acc = 0;
            for (int j = 0; j < ndark; j++) acc += floor(dark_true[k] + sr * gauss(&rng) + 0.5);
            dark[i].data[k] = (float)(acc / ndark);
        }
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_hdr_params hp = {sat, ke, sr, ndark};
    cls_hdr m;
    cls_status st = cls_hdr_merge(&m, ctx, &hp, N, raw, dark, t, g);
    CHECK_MSG(st == CLS_OK, "%s", msg_of(ctx));
    if (st) goto done;
    CHECK(m.w == W && m.h == H);
    CHECK_MSG(m.n_saturated == NSAT, "n_saturated %zu", m.n_saturated);
    CHECK_MSG(m.n_valid == npix - NSAT, "n_valid %zu", m.n_valid);
    int nan_ok = 1;
    for (size_t k = NZERO; k < NZERO + NSAT; k++) nan_ok &= isnan(m.rate[k]) != 0;
    CHECK(nan_ok);

    /* within 4 sigma; normalised scatter overall and per decade; the long-saturated pixels */
    size_t n_all = 0, n_in = 0, n_ls = 0, dec_n[8] = {0};
    double z2 = 0, dec_z2[8] = {0}, ls_z = 0, ls_z2 = 0;
    for (size_t k = NZERO + NSAT; k < npix; k++) {
        double sd = sqrt(m.var[k]), z = (m.rate[k] - truth[k]) / sd;
        if (!isfinite(z)) { n_all++; continue; }
        n_all++;
        n_in += fabs(z) <= 4;
        z2 += z * z;
        int d = (int)floor(log10(truth[k]) + 1.0);
        if (d >= 0 && d < 8) { dec_n[d]++; dec_z2[d] += z * z; }
        if ((sat_mask[k] & 4) && !(sat_mask[k] & 2)) { n_ls++; ls_z += z; ls_z2 += z * z; }
    }
    double frac = (double)n_in / n_all;
    printf("hdr merge: %zu pixels, %.3f %% within 4 sigma, mean z^2 %.4f; %zu pixels saturated in the long exposure only: "
           "mean z %+.4f, mean z^2 %.4f\n", n_all, 100 * frac, z2 / n_all, n_ls, ls_z / n_ls, ls_z2 / n_ls);
    CHECK_MSG(frac >= 0.995, "fraction within 4 sigma %.5f", frac);
    CHECK_MSG(fabs(z2 / n_all - 1) <= 0.10, "mean z^2 %.4f", z2 / n_all);
    for (int d = 0; d < 8; d++) {
        printf("  rate 1e%d..1e%d DN/s: %5zu pixels, mean z^2 %.4f\n", d - 1, d, dec_n[d], dec_n[d] ? dec_z2[d] / dec_n[d] : 0);
        /* The documented variance takes the shot term from each exposure's own measured
         * signal. Where the chosen exposure holds only a few DN (rates below 1e2 DN/s here:
         * under 15 DN in the longest) that estimate is itself noisy and the normalised scatter
         * departs from 1 by up to 20 % (docs/MEASUREMENT_SET.md); above, it must be within 10 %. */
        if (d >= 3) CHECK_MSG(dec_n[d] > 1000 && fabs(dec_z2[d] / dec_n[d] - 1) <= 0.10, "decade %d: mean z^2 %.4f", d, dec_z2[d] / dec_n[d]);
        else CHECK_MSG(fabs(dec_z2[d] / dec_n[d] - 1) <= 0.25, "decade %d: mean z^2 %.4f", d, dec_z2[d] / dec_n[d]);
    }
    CHECK(n_ls > 1000);
    /* saturated long exposures excluded: no bias (mean z over thousands of pixels ~ 0) */
    CHECK_MSG(fabs(ls_z / n_ls) < 0.1, "mean z of long-saturated pixels %.4f", ls_z / n_ls);
    CHECK_MSG(fabs(ls_z2 / n_ls - 1) < 0.15, "mean z^2 of long-saturated pixels %.4f", ls_z2 / n_ls);

    /* zero-rate pixels: every exposure near dark, the longest kept: rate ~ 0 with the read
     * noise of that exposure. A few take a short exposure instead, where its read noise
     * happened to exceed the 3 sigma threshold (the documented rule: only when every exposure
     * is near dark is the longest kept); they are counted, and must be consistent too. */
    double expect_var = sr * sr * (1 + 1.0 / ndark) / (t[2] * g[2] * t[2] * g[2]);
    size_t n_long = 0, n_z4 = 0;
    int zero_ok = 1;
    double zs = 0;
    float *zr = malloc(NZERO * sizeof(float));
    for (size_t k = 0; k < NZERO; k++) {
        zero_ok &= isfinite(m.rate[k]) && isfinite(m.var[k]) && m.var[k] > 0;
        double z = m.rate[k] / sqrt(m.var[k]);
        n_z4 += fabs(z) <= 4;
        if (m.var[k] < 10 * expect_var) { /* from the longest exposure (others: >= 256 x) */
            zr[n_long++] = m.rate[k];
            zs += m.rate[k];
        }
    }
    double zmean = n_long ? zs / n_long : NAN, zsd = 0;
    for (size_t k = 0; k < n_long; k++) zsd += (zr[k] - zmean) * (zr[k] - zmean);
    zsd = n_long > 1 ? sqrt(zsd / (n_long - 1)) : NAN;
    printf("near-dark: %zu of %d zero-rate pixels from the longest exposure: mean rate %.3g DN/s, scatter %.4g DN/s "
           "(expected %.4g); %zu within 4 sigma\n", n_long, NZERO, zmean, zsd, sqrt(expect_var), n_z4);
    CHECK(zero_ok);
    CHECK(n_long >= (size_t)(0.99 * NZERO));
    CHECK(n_z4 == NZERO);
    CHECK_MSG(fabs(zmean) < 4 * sqrt(expect_var / n_long), "zero-rate mean %.4g", zmean);
    /* scatter: read noise plus ADC quantisation (1/12 DN^2), which the model leaves out */
    CHECK_REL(zsd, sqrt(expect_var), 0.06);
    free(zr);

    /* bad arguments are usage errors, not crashes */
    cls_hdr m2;
    double tbad[N] = {t0, -1, t0};
    CHECK(cls_hdr_merge(&m2, ctx, &hp, N, raw, dark, tbad, g) == CLS_ERR_USAGE);
    CHECK(m2.rate == NULL);
    CHECK(cls_hdr_merge(&m2, ctx, &hp, 0, raw, dark, t, g) == CLS_ERR_USAGE);
    cls_hdr_free(&m);
done:
    for (int i = 0; i < N; i++) { cls_image_free(&raw[i]); cls_image_free(&dark[i]); }
    free(truth); free(dark_true); free(sat_mask);
    cls_ctx_free(ctx);
}

/* ---------------------------------------------------------------- (b) a set written and read back */

enum { SW = 32, SH = 24 };

static void set_exposure(cls_mset_exposure *e, const char *dir, const char *file, double t, double g, const char *dark) {
    e->file = join(dir, file);
    e->exposure_s = t;
    e->gain = g;
    e->dark = join(dir, dark);
}

/* Images: raw PNGs of constant counts (value), EXR darks of 10.25 DN. */
static cls_mset *make_set(cls_ctx *ctx, const char *dir) {
    mkdir(dir, 0755);
    char *sub = join(dir, "darks");
    mkdir(sub, 0755);
    free(sub);
    cls_mset *s = calloc(1, sizeof *s);
    s->name = strdup("round trip");
    s->gonio_type = strdup("lamp-rotating-two-axis");
    s->outer_range_deg[0] = -90; s->outer_range_deg[1] = 90;
    s->inner_range_deg[0] = -180; s->inner_range_deg[1] = 180;
    s->nominal_distance_m = 0.8;
    s->camera_model = strdup("test camera");
    s->width = SW; s->height = SH;
    s->pixel_pitch_m = 3.45e-6;
    s->focal_length_m = 0.016;
    s->bit_depth = 12;
    s->saturation_dn = 4095;
    s->conversion_gain_e_per_dn = 2.1;
    s->read_noise_dn = 1.7;
    s->dark_frames_averaged = 8;
    s->lamp_description = strdup("a test lamp");
    s->quantity = CLS_LUMINANCE;
    s->lamp_envelope.min = cls_v3(-0.05, -0.05, -0.01);
    s->lamp_envelope.max = cls_v3(0.05, 0.05, 0.1);
    s->target_cols = 5; s->target_rows = 4; s->target_square_m = 0.01;
    double R[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1}, T[3] = {0.001, -0.002, 0.03};
    memcpy(s->target_R, R, sizeof R);
    memcpy(s->target_t, T, sizeof T);
    s->n_target_frames = 2;
    s->target_frames = calloc(2, sizeof *s->target_frames);
    s->target_frames[0].outer_deg = 10; s->target_frames[0].inner_deg = 20;
    set_exposure(&s->target_frames[0].image, dir, "t0.png", 0.01, 1, "darks/d_short.exr");
    s->target_frames[1].outer_deg = -30.5; s->target_frames[1].inner_deg = 170.25;
    set_exposure(&s->target_frames[1].image, dir, "t1.png", 0.01, 1, "darks/d_short.exr");
    s->n_frames = 3;
    s->frames = calloc(3, sizeof *s->frames);
    for (int i = 0; i < 3; i++) {
        cls_mset_frame *f = &s->frames[i];
        f->outer_deg = -45 + 45 * i;
        f->inner_deg = 0.1 * i - 90;
        f->roi[2] = SW; f->roi[3] = SH;
        f->n_exposures = 2;
        f->exposures = calloc(2, sizeof *f->exposures);
        char a[32], b[32];
        snprintf(a, sizeof a, "f%d_e0.png", i);
        snprintf(b, sizeof b, "f%d_e1.png", i);
        set_exposure(&f->exposures[0], dir, a, 0.001, 1, "darks/d_short.exr");
        set_exposure(&f->exposures[1], dir, b, 0.016, 2, "darks/d_long.exr");
    }
    int roi[4] = {4, 2, 16, 12};
    memcpy(s->frames[1].roi, roi, sizeof roi);
    s->reference_luminance = 1234.5;
    s->reference_rel_uncertainty = 0.015;
    s->n_flat = 1;
    s->flat = calloc(1, sizeof *s->flat);
    set_exposure(&s->flat[0], dir, "flat.png", 0.002, 1, "darks/d_short.exr");

    /* the images */
    cls_image im;
    fill_image(&im, SW, SH, 10.25f);
    char *p = join(dir, "darks/d_short.exr");
    CHECK_MSG(cls_raw_write(ctx, p, &im) == CLS_OK, "%s", msg_of(ctx));
    free(p);
    for (size_t k = 0; k < (size_t)SW * SH; k++) im.data[k] = 12.0f + (float)(k % 7) * 0.125f; /* a pattern */
    p = join(dir, "darks/d_long.exr");
    CHECK_MSG(cls_raw_write(ctx, p, &im) == CLS_OK, "%s", msg_of(ctx));
    free(p);
    cls_image_free(&im);
    const char *png[] = {"t0.png", "t1.png", "f0_e0.png", "f0_e1.png", "f1_e0.png", "f1_e1.png", "f2_e0.png", "f2_e1.png", "flat.png"};
    for (size_t i = 0; i < sizeof png / sizeof *png; i++) {
        int small = strncmp(png[i], "f1_", 3) == 0; /* frame 1 holds the 16 x 12 window */
        fill_image(&im, small ? 16 : SW, small ? 12 : SH, 0);
        for (size_t k = 0; k < (size_t)im.w * im.h; k++) im.data[k] = (float)(100 + 10 * i + k % 3);
        p = join(dir, png[i]);
        CHECK_MSG(cls_raw_write(ctx, p, &im) == CLS_OK, "%s", msg_of(ctx));
        free(p);
        cls_image_free(&im);
    }
    return s;
}

static int same_str(const char *a, const char *b) { return (!a && !b) || (a && b && strcmp(a, b) == 0); }

static int same_exposure(const cls_mset_exposure *a, const cls_mset_exposure *b) {
    return same_str(a->file, b->file) && same_str(a->dark, b->dark) && a->exposure_s == b->exposure_s && a->gain == b->gain;
}

static void compare_sets(const cls_mset *a, const cls_mset *b) {
    CHECK(same_str(a->name, b->name));
    CHECK(same_str(a->gonio_type, b->gonio_type));
    CHECK(memcmp(a->outer_range_deg, b->outer_range_deg, sizeof a->outer_range_deg) == 0);
    CHECK(memcmp(a->inner_range_deg, b->inner_range_deg, sizeof a->inner_range_deg) == 0);
    CHECK(a->nominal_distance_m == b->nominal_distance_m);
    CHECK(same_str(a->camera_model, b->camera_model));
    CHECK(a->width == b->width && a->height == b->height);
    CHECK(a->pixel_pitch_m == b->pixel_pitch_m && a->focal_length_m == b->focal_length_m);
    CHECK(a->bit_depth == b->bit_depth && a->saturation_dn == b->saturation_dn);
    CHECK(a->conversion_gain_e_per_dn == b->conversion_gain_e_per_dn && a->read_noise_dn == b->read_noise_dn);
    CHECK(a->dark_frames_averaged == b->dark_frames_averaged);
    CHECK(same_str(a->lamp_description, b->lamp_description));
    CHECK(a->quantity == b->quantity);
    CHECK(memcmp(&a->lamp_envelope, &b->lamp_envelope, sizeof a->lamp_envelope) == 0);
    CHECK(a->target_cols == b->target_cols && a->target_rows == b->target_rows && a->target_square_m == b->target_square_m);
    CHECK(memcmp(a->target_R, b->target_R, sizeof a->target_R) == 0);
    CHECK(memcmp(a->target_t, b->target_t, sizeof a->target_t) == 0);
    CHECK(a->n_target_frames == b->n_target_frames);
    for (size_t i = 0; i < a->n_target_frames && i < b->n_target_frames; i++) {
        CHECK(a->target_frames[i].outer_deg == b->target_frames[i].outer_deg);
        CHECK(a->target_frames[i].inner_deg == b->target_frames[i].inner_deg);
        CHECK_MSG(same_exposure(&a->target_frames[i].image, &b->target_frames[i].image), "target frame %zu: %s vs %s", i,
                  a->target_frames[i].image.file, b->target_frames[i].image.file);
    }
    CHECK(a->n_frames == b->n_frames);
    for (size_t i = 0; i < a->n_frames && i < b->n_frames; i++) {
        const cls_mset_frame *x = &a->frames[i], *y = &b->frames[i];
        CHECK(x->outer_deg == y->outer_deg && x->inner_deg == y->inner_deg);
        CHECK_MSG(memcmp(x->roi, y->roi, sizeof x->roi) == 0, "frame %zu roi %d %d %d %d", i, y->roi[0], y->roi[1], y->roi[2], y->roi[3]);
        CHECK(x->n_exposures == y->n_exposures);
        for (size_t j = 0; j < x->n_exposures && j < y->n_exposures; j++)
            CHECK_MSG(same_exposure(&x->exposures[j], &y->exposures[j]), "frame %zu exposure %zu: %s / %s vs %s / %s", i, j,
                      x->exposures[j].file, x->exposures[j].dark, y->exposures[j].file, y->exposures[j].dark);
    }
    CHECK(a->reference_luminance == b->reference_luminance);
    CHECK(a->reference_rel_uncertainty == b->reference_rel_uncertainty);
    CHECK(a->n_flat == b->n_flat);
    for (size_t i = 0; i < a->n_flat && i < b->n_flat; i++) CHECK(same_exposure(&a->flat[i], &b->flat[i]));
}

static void test_roundtrip(const char *tmp) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    char *dir = join(tmp, "mset_rt");
    cls_mset *s = make_set(ctx, dir);
    cls_status st = cls_mset_write(ctx, dir, s);
    CHECK_MSG(st == CLS_OK, "%s", msg_of(ctx));
    char *mp = join(dir, "manifest.json");
    size_t len;
    unsigned char *text = (unsigned char *)t_read_file(mp, &len);
    CHECK(text != NULL);
    /* names are written relative to the set directory */
    CHECK(text && strstr((char *)text, "\"file\": \"f0_e0.png\"") != NULL);
    CHECK(text && strstr((char *)text, "\"dark\": \"darks/d_long.exr\"") != NULL);
    CHECK(text && strstr((char *)text, tmp) == NULL);
    CHECK(text && strstr((char *)text, "\"roi\"") != NULL); /* only frame 1 has a window */
    free(text);

    cls_mset *b = NULL;
    st = cls_mset_read(&b, ctx, dir);
    CHECK_MSG(st == CLS_OK, "%s", msg_of(ctx));
    CHECK_MSG(cls_ctx_warning_count(ctx) == 0, "%zu warnings, first: %s", cls_ctx_warning_count(ctx), cls_ctx_warning(ctx, 0));
    if (b) {
        compare_sets(s, b);
        CHECK(same_str(b->dir, dir));
        CHECK(same_str(b->manifest_path, mp));
    }
    /* a trailing slash on the directory changes nothing */
    char *dir_slash = join(dir, "");
    cls_mset *c = NULL;
    CHECK(cls_mset_read(&c, ctx, dir_slash) == CLS_OK);
    if (c && b) CHECK(same_str(c->frames[0].exposures[0].file, b->frames[0].exposures[0].file));
    cls_mset_free(c);
    free(dir_slash);

    /* raw images: PNG rounds half up and clamps; EXR keeps floats */
    cls_image im, back;
    const float vals[8] = {-3.0f, 0.4f, 0.5f, 1.5f, 4095.0f, 70000.0f, 123.49f, 65535.4f};
    const float want[8] = {0, 0, 1, 2, 4095, 65535, 123, 65535};
    fill_image(&im, 4, 2, 0);
    memcpy(im.data, vals, sizeof vals);
    char *pp = join(dir, "values.png"), *pe = join(dir, "values.exr");
    CHECK_MSG(cls_raw_write(ctx, pp, &im) == CLS_OK, "%s", msg_of(ctx));
    CHECK_MSG(cls_raw_read(&back, ctx, pp, 4, 2) == CLS_OK, "%s", msg_of(ctx));
    if (back.data) CHECK(memcmp(back.data, want, sizeof want) == 0);
    cls_image_free(&back);
    CHECK_MSG(cls_raw_write(ctx, pe, &im) == CLS_OK, "%s", msg_of(ctx));
    CHECK_MSG(cls_raw_read(&back, ctx, pe, 0, 0) == CLS_OK, "%s", msg_of(ctx));
    CHECK(back.w == 4 && back.h == 2);
    if (back.data) CHECK(memcmp(back.data, vals, sizeof vals) == 0);
    cls_image_free(&back);
    CHECK(count_temporaries(dir) == 0);
    cls_image_free(&im);
    free(pp); free(pe);

    /* images are read and written from several threads at once (no shared state) */
    if (b) {
        int par_ok = 1;
#pragma omp parallel for schedule(dynamic) reduction(&& : par_ok)
        for (int i = 0; i < 48; i++) {
            cls_ctx *c;
            cls_ctx_create(&c);
            const cls_mset_exposure *e = &b->frames[i % 3].exposures[(i / 3) % 2];
            cls_image a = {0, 0, NULL}, d = {0, 0, NULL};
            int ok = cls_raw_read(&a, c, e->file, 0, 0) == CLS_OK && cls_raw_read(&d, c, e->dark, SW, SH) == CLS_OK;
            char name[32];
            snprintf(name, sizeof name, "par_%d.%s", i % 8, i % 2 ? "png" : "exr");
            char *pth = join(dir, name);
            ok = ok && cls_raw_write(c, pth, &a) == CLS_OK && cls_raw_write(c, pth, &d) == CLS_OK;
            free(pth);
            cls_image_free(&a);
            cls_image_free(&d);
            cls_ctx_free(c);
            par_ok = par_ok && ok;
        }
        CHECK(par_ok);
        CHECK(count_temporaries(dir) == 0);
    }

    /* merging frame 1 (a 16 x 12 window): rate = (raw - dark) / (t g) */
    if (b) {
        cls_hdr h;
        st = cls_mset_merge(&h, ctx, b, b->frames[1].exposures, 2, b->frames[1].roi, "frame 1");
        CHECK_MSG(st == CLS_OK, "%s", msg_of(ctx));
        if (st == CLS_OK) {
            CHECK(h.w == 16 && h.h == 12);
            CHECK(h.n_valid == 16 * 12 && h.n_saturated == 0);
            /* pixel (0,0) of the window is sensor pixel (4,2): the long dark's pattern index 2*32+4;
             * the images hold 140 and 150 counts there (make_set) */
            size_t sk = 2 * SW + 4;
            double d_long = 12.0 + (double)(sk % 7) * 0.125;
            double r0 = (140 - 10.25) / 0.001, r1 = (150 - d_long) / (0.016 * 2);
            double sig0 = 140 - 10.25, sig1 = 150 - d_long, rv = 1.7 * 1.7 * (1 + 1.0 / 8);
            double v0 = (sig0 / 2.1 + rv) / (0.001 * 0.001), v1 = (sig1 * 2 / 2.1 + rv) / (0.032 * 0.032);
            double expect = (r0 / v0 + r1 / v1) / (1 / v0 + 1 / v1);
            CHECK_REL(h.rate[0], expect, 1e-5);
            CHECK_REL(h.var[0], 1 / (1 / v0 + 1 / v1), 1e-5);
        }
        cls_hdr_free(&h);
    }

    /* a path that is neither under the set nor an existing file cannot be written, and the
     * manifest already there is left as it was */
    text = (unsigned char *)t_read_file(mp, &len);
    char *keep = s->frames[0].exposures[0].file;
    s->frames[0].exposures[0].file = strdup("no/such/relative.png");
    st = cls_mset_write(ctx, dir, s);
    CHECK(st == CLS_ERR_USAGE);
    CHECK(strstr(msg_of(ctx), "no/such/relative.png") != NULL);
    size_t len2;
    unsigned char *text2 = (unsigned char *)t_read_file(mp, &len2);
    CHECK(text && text2 && len == len2 && memcmp(text, text2, len) == 0);
    free(s->frames[0].exposures[0].file);
    s->frames[0].exposures[0].file = keep;
    /* nor a non-finite number */
    s->frames[2].outer_deg = NAN;
    CHECK(cls_mset_write(ctx, dir, s) == CLS_ERR_USAGE);
    s->frames[2].outer_deg = 45;
    free(text); free(text2);

    cls_mset_free(b);
    cls_mset_free(s);
    free(mp);
    free(dir);
    cls_ctx_free(ctx);
}

/* ---------------------------------------------------------------- (c) broken input */

/* Writes the JSON document as dir/manifest.json and reads the set. */
static cls_status read_with(cls_ctx *ctx, const char *dir, json_object *doc, cls_mset **out) {
    char *mp = join(dir, "manifest.json");
    json_object_to_file_ext(mp, doc, JSON_C_TO_STRING_PRETTY | JSON_C_TO_STRING_SPACED | JSON_C_TO_STRING_NOSLASHESCAPE);
    free(mp);
    cls_ctx_clear(ctx);
    return cls_mset_read(out, ctx, dir);
}

static cls_status read_text(cls_ctx *ctx, const char *dir, const char *text) {
    char *mp = join(dir, "manifest.json");
    spit(mp, text, strlen(text));
    free(mp);
    cls_ctx_clear(ctx);
    cls_mset *s = NULL;
    cls_status st = cls_mset_read(&s, ctx, dir);
    cls_mset_free(s);
    return st;
}

static json_object *dup_doc(json_object *b) {
    json_object *d = NULL;
    json_object_deep_copy(b, &d, NULL);
    return d;
}

static json_object *path_get(json_object *root, const char *a, int i, const char *b, int j) {
    json_object *o = json_object_object_get(root, a);
    if (i >= 0) o = json_object_array_get_idx(o, (size_t)i);
    if (b) o = json_object_object_get(o, b);
    if (j >= 0) o = json_object_array_get_idx(o, (size_t)j);
    return o;
}

#define EXPECT_ERR(st_expr, needle) do { cls_status _s = (st_expr); \
    CHECK_MSG(_s != CLS_OK && strstr(msg_of(ctx), needle) != NULL, "status %d, message '%s', wanted '%s'", (int)_s, msg_of(ctx), needle); \
    } while (0)

static void test_bad_input(const char *tmp) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    char *dir = join(tmp, "mset_bad");
    cls_mset *s = make_set(ctx, dir);
    CHECK(cls_mset_write(ctx, dir, s) == CLS_OK);
    cls_mset_free(s);
    char *mp = join(dir, "manifest.json");
    json_object *base = json_object_from_file(mp);
    CHECK(base != NULL);
    if (!base) { free(mp); free(dir); cls_ctx_free(ctx); return; }
    json_object *doc;
    cls_mset *set = NULL;

    /* syntax errors give line and column */
    EXPECT_ERR(read_text(ctx, dir, "{\n  \"format\": \"cls-measurement-set\",\n  \"version\": 1,\n  \"name\": \"x\"\n  \"camera\": {}\n}\n"),
               "manifest.json:5:3: JSON syntax error: unexpected '\"'");
    CHECK(strstr(msg_of(ctx), "(object value separator ',' expected)") != NULL);
    printf("syntax error: %s\n", msg_of(ctx));
    EXPECT_ERR(read_text(ctx, dir, "{\n  \"format\": \"cls-measurement-set\",\n"), ":3:1: JSON syntax error: unexpected end of file");
    EXPECT_ERR(read_text(ctx, dir, "{\"format\": \"cls-measurement-set\", \"version\": 1,}"), ":1:48: JSON syntax error: unexpected '}'");
    EXPECT_ERR(read_text(ctx, dir, "{} x"), ":1:4: JSON syntax error: unexpected 'x'");
    EXPECT_ERR(read_text(ctx, dir, "[1, 2]"), "expected a JSON object at the top");
    /* a repeated key is refused where it repeats (json-c would keep the last one silently) */
    EXPECT_ERR(read_text(ctx, dir, "{\"format\": \"nope\",\n \"format\": \"cls-measurement-set\", \"version\": 1}"),
               "manifest.json:2:2: key \"format\" appears twice in the same object");
    printf("repeated key: %s\n", msg_of(ctx));
    EXPECT_ERR(read_text(ctx, dir, "{\"format\": \"cls-measurement-set\", \"camera\": {\"a\": 1, \"b\": {\"c\": 2, \"c\": 3}}}"),
               "key \"c\" appears twice");
    {
        /* in a frame, which is parsed on its own when the list is read: the line and column
         * are still those of the whole text */
        const char *t = json_object_to_json_string_ext(base, JSON_C_TO_STRING_PRETTY);
        const char *f = strstr(t, "\"frames\""), *k = f ? strstr(f, "\"outer_deg\"") : NULL;
        CHECK(k != NULL);
        if (k) {
            size_t n = strlen(t), at = (size_t)(k - t);
            char *bad_text = malloc(n + 32);
            memcpy(bad_text, t, at);
            strcpy(bad_text + at, "\"outer_deg\": 0, ");
            strcat(bad_text, t + at);
            long line = 1, col = 1;
            for (size_t i = 0; i < at; i++) {
                if (t[i] == '\n') { line++; col = 1; } else col++;
            }
            char want[120];
            snprintf(want, sizeof want, "manifest.json:%ld:%ld: key \"outer_deg\" appears twice", line, col + 16);
            EXPECT_ERR(read_text(ctx, dir, bad_text), want);
            free(bad_text);
        }
    }
    EXPECT_ERR(read_text(ctx, dir, "{\"format\": \"something-else\"}"), "not a cls measurement set");

    /* unknown key: a warning naming it; the set still reads */
    doc = dup_doc(base);
    json_object_object_add(json_object_object_get(doc, "camera"), "colour_filter", json_object_new_string("none"));
    json_object_object_add(path_get(doc, "frames", 1, "exposures", 0), "iso", json_object_new_int(100));
    CHECK(read_with(ctx, dir, doc, &set) == CLS_OK);
    CHECK(has_warning(ctx, "camera.colour_filter"));
    CHECK(has_warning(ctx, "frames[1].exposures[0].iso"));
    if (cls_ctx_warning_count(ctx)) printf("unknown key: %s\n", cls_ctx_warning(ctx, 0));
    cls_mset_free(set); set = NULL;
    json_object_put(doc);

    /* missing image */
    doc = dup_doc(base);
    json_object_object_add(path_get(doc, "frames", 1, "exposures", 1), "file", json_object_new_string("nope.png"));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "frames[1].exposures[1].file: image not found");
    CHECK(strstr(msg_of(ctx), "mset_bad/nope.png") != NULL);
    printf("missing image: %s\n", msg_of(ctx));
    json_object_put(doc);
    /* names that lead outside the set's folder (issue 13, finding 7): `..`, an absolute name,
     * a symbolic link inside that points out — refused unless allow_outside */
    {
        const char *img = json_object_get_string(json_object_object_get(path_get(base, "frames", 0, "exposures", 0), "file"));
        char *src = join(dir, img), *outside = join(dir, "../mset_outside.png"), *link = join(dir, "link_out.png");
        size_t n = 0;
        unsigned char *bytes = (unsigned char *)t_read_file(src, &n);
        spit(outside, bytes, n);
        free(bytes);
        unlink(link);
        CHECK(symlink("../mset_outside.png", link) == 0);
        char *abs_out = realpath(outside, NULL);
        const char *names[] = {"../mset_outside.png", abs_out ? abs_out : "/", "link_out.png", "darks/../../mset_outside.png"};
        for (int k = 0; k < 4; k++) {
            doc = dup_doc(base);
            json_object_object_add(path_get(doc, "frames", 0, "exposures", 0), "file", json_object_new_string(names[k]));
            EXPECT_ERR(read_with(ctx, dir, doc, &set), "frames[0].exposures[0].file: ");
            CHECK(strstr(msg_of(ctx), "leads outside the set's folder") != NULL);
            if (k == 0) printf("outside: %s\n", msg_of(ctx));
            cls_ctx_limits(ctx)->allow_outside = 1;
            cls_status st = read_with(ctx, dir, doc, &set);
            CHECK_MSG(st == CLS_OK, "allow_outside, %s: %s", names[k], msg_of(ctx));
            cls_mset_free(set); set = NULL;
            cls_ctx_limits(ctx)->allow_outside = 0;
            json_object_put(doc);
        }
        /* a link that stays inside is fine */
        unlink(link);
        CHECK(symlink(img, link) == 0);
        doc = dup_doc(base);
        json_object_object_add(path_get(doc, "frames", 0, "exposures", 0), "file", json_object_new_string("link_out.png"));
        CHECK_MSG(read_with(ctx, dir, doc, &set) == CLS_OK, "%s", msg_of(ctx));
        cls_mset_free(set); set = NULL;
        json_object_put(doc);
        unlink(link);
        unlink(outside);
        free(abs_out);
        free(src); free(outside); free(link);
    }
    /* missing dark */
    doc = dup_doc(base);
    json_object_object_add(path_get(doc, "photometric_reference", -1, "frames", 0), "dark", json_object_new_string("darks/none.exr"));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "photometric_reference.frames[0].dark: image not found");
    json_object_put(doc);

    /* angle out of range */
    doc = dup_doc(base);
    json_object_object_add(path_get(doc, "frames", 2, NULL, -1), "outer_deg", json_object_new_double(120));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "frames[2].outer_deg: 120 is outside goniometer.outer_range_deg [-90, 90]");
    json_object_put(doc);
    doc = dup_doc(base);
    json_object_object_add(path_get(doc, "target_frames", 1, NULL, -1), "inner_deg", json_object_new_double(-181));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "target_frames[1].inner_deg: -181 is outside");
    json_object_put(doc);

    /* types and ranges */
    doc = dup_doc(base);
    json_object_object_add(path_get(doc, "frames", 0, "exposures", 0), "exposure_s", json_object_new_double(-0.001));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "frames[0].exposures[0].exposure_s: expected a number > 0");
    json_object_put(doc);
    doc = dup_doc(base);
    json_object_object_add(json_object_object_get(doc, "camera"), "width_px", json_object_new_string("640"));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "camera.width_px: expected an integer from 1 to 65536, found the string \"640\"");
    json_object_put(doc);
    doc = dup_doc(base);
    json_object_object_add(json_object_object_get(doc, "camera"), "height_px", json_object_new_int(100000));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "camera.height_px");
    json_object_put(doc);
    doc = dup_doc(base);
    json_object_object_add(json_object_object_get(doc, "camera"), "pixel_pitch_m", json_object_new_double(3.45));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "camera.pixel_pitch_m");
    json_object_put(doc);
    doc = dup_doc(base);
    json_object_object_del(json_object_object_get(doc, "camera"), "focal_length_m");
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "camera.focal_length_m: missing");
    json_object_put(doc);
    doc = dup_doc(base);
    {
        json_object *roi = json_object_new_array();
        int r[4] = {20, 0, 16, 12};
        for (int k = 0; k < 4; k++) json_object_array_add(roi, json_object_new_int(r[k]));
        json_object_object_add(path_get(doc, "frames", 1, NULL, -1), "roi", roi);
    }
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "frames[1].roi: window [20, 0, 16, 12]");
    json_object_put(doc);
    doc = dup_doc(base);
    json_object_object_add(path_get(doc, "frames", 0, NULL, -1), "exposures", json_object_new_array());
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "frames[0].exposures: expected at least 1 entry");
    json_object_put(doc);
    doc = dup_doc(base);
    json_object_object_add(doc, "version", json_object_new_int(2));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "version 2 is newer");
    json_object_put(doc);
    doc = dup_doc(base);
    json_object_object_add(json_object_object_get(doc, "lamp"), "quantity", json_object_new_string("flux"));
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "lamp.quantity: expected \"luminance\" or \"radiance\"");
    json_object_put(doc);
    doc = dup_doc(base);
    {
        json_object *R = path_get(doc, "target", -1, "pose_in_lamp", -1);
        json_object *a = json_object_new_array();
        for (int k = 0; k < 9; k++) json_object_array_add(a, json_object_new_double(k == 0 ? 2 : (k % 4 == 0)));
        json_object_object_add(R, "R", a);
    }
    EXPECT_ERR(read_with(ctx, dir, doc, &set), "target.pose_in_lamp.R: expected a rotation matrix");
    json_object_put(doc);
    /* NaN (which json-c accepts) names the field */
    {
        size_t len;
        char *text = (char *)(unsigned char *)t_read_file(mp, &len), *at = text ? strstr(text, "\"nominal_distance_m\": 0.8") : NULL;
        CHECK(at != NULL);
        if (at) {
            memcpy(at + strlen("\"nominal_distance_m\": "), "NaN", 3);
            EXPECT_ERR(read_text(ctx, dir, text), "goniometer.nominal_distance_m: expected a number > 0 and <= 1000, found nan");
        }
        free(text);
    }

    /* absurd sizes are refused clearly, before anything is allocated for them */
    {
        json_object *fr = json_object_new_array_ext(1000001);
        for (int k = 0; k < 1000001; k++) json_object_array_add(fr, json_object_new_int(0));
        doc = dup_doc(base);
        json_object_object_add(doc, "frames", fr);
        cls_status st = read_with(ctx, dir, doc, &set);
        CHECK_MSG(st == CLS_ERR_LIMIT && strstr(msg_of(ctx), "frames: 1000001 entries is more than the limit of 1000000"),
                  "%d %s", (int)st, msg_of(ctx));
        json_object_put(doc);
    }

    /* the original manifest again: reads; then the image problems, found when merging */
    CHECK(read_with(ctx, dir, base, &set) == CLS_OK);
    if (set) {
        cls_hdr h;
        char *p;
        cls_image im;
        /* wrong image size */
        fill_image(&im, 10, 10, 100);
        p = join(dir, "small.png");
        CHECK(cls_raw_write(ctx, p, &im) == CLS_OK);
        cls_image_free(&im);
        free(set->frames[0].exposures[0].file);
        set->frames[0].exposures[0].file = p;
        EXPECT_ERR(cls_mset_merge(&h, ctx, set, set->frames[0].exposures, 2, set->frames[0].roi, "frame 0"),
                   "small.png: image is 10 x 10 pixels, expected 32 x 24");
        CHECK(strncmp(msg_of(ctx), "frame 0: ", 9) == 0);
        CHECK(h.rate == NULL);
        printf("wrong size: %s\n", msg_of(ctx));
        /* three channels */
        p = join(dir, "rgb.png");
        write_rgb_png(p, SW, SH);
        free(set->frames[0].exposures[0].file);
        set->frames[0].exposures[0].file = p;
        EXPECT_ERR(cls_mset_merge(&h, ctx, set, set->frames[0].exposures, 2, NULL, "frame 0"),
                   "rgb.png: expected one channel (raw counts), found 3");
        /* saturated everywhere */
        fill_image(&im, SW, SH, 4095);
        p = join(dir, "sat.png");
        CHECK(cls_raw_write(ctx, p, &im) == CLS_OK);
        cls_image_free(&im);
        for (int e = 0; e < 2; e++) {
            free(set->frames[0].exposures[e].file);
            set->frames[0].exposures[e].file = strdup(p);
        }
        EXPECT_ERR(cls_mset_merge(&h, ctx, set, set->frames[0].exposures, 2, NULL, "frame 12"),
                   "frame 12: saturated everywhere (all 2 exposures); shorten the exposure");
        CHECK(h.rate == NULL);
        /* a dark that vanished after reading */
        free(set->frames[2].exposures[1].dark);
        set->frames[2].exposures[1].dark = join(dir, "darks/gone.exr");
        EXPECT_ERR(cls_mset_merge(&h, ctx, set, set->frames[2].exposures, 2, NULL, "frame 2"), "frame 2: ");
        CHECK(strstr(msg_of(ctx), "darks/gone.exr: dark frame of exposure 1 not found (No such file or directory)") != NULL);
        free(p);
        /* truncated PNG */
        size_t len;
        char *good = join(dir, "f0_e1.png");
        unsigned char *data = (unsigned char *)t_read_file(good, &len);
        p = join(dir, "truncated.png");
        spit(p, data, len / 2);
        EXPECT_ERR(cls_raw_read(&im, ctx, p, 0, 0), "truncated.png: truncated PNG file");
        printf("truncated: %s\n", msg_of(ctx));
        CHECK(im.data == NULL);
        spit(p, data, 30);
        EXPECT_ERR(cls_raw_read(&im, ctx, p, 0, 0), "truncated PNG file");
        /* a damaged image body that is complete in length: libpng's decoder refuses it */
        memset(data + len / 2, 0x55, len / 4);
        spit(p, data, len);
        cls_status st = cls_raw_read(&im, ctx, p, 0, 0);
        CHECK(st != CLS_OK && im.data == NULL);
        printf("damaged: %s\n", msg_of(ctx));
        free(data);
        free(good);
        free(p);
        /* not an image; no file; colour straight through cls_raw_read */
        p = join(dir, "text.png");
        spit(p, "hello, world\n", 13);
        EXPECT_ERR(cls_raw_read(&im, ctx, p, 0, 0), "text.png: cannot read image: not a PNG, TIFF or OpenEXR file");
        CHECK(strstr(msg_of(ctx), "68 65 6c") == NULL && strstr(msg_of(ctx), "starting") == NULL); /* no content echoed */
        free(p);
        p = join(dir, "absent.png");
        EXPECT_ERR(cls_raw_read(&im, ctx, p, 0, 0), "absent.png: cannot read image: No such file or directory");
        free(p);
        p = join(dir, "rgb.png");
        EXPECT_ERR(cls_raw_read(&im, ctx, p, 0, 0), "expected one channel (raw counts), found 3");
        free(p);
        EXPECT_ERR(cls_raw_write(ctx, dir, NULL), "empty image");
        fill_image(&im, 2, 2, 1);
        p = join(dir, "x.jpg");
        EXPECT_ERR(cls_raw_write(ctx, p, &im), "use .png, .tif or .exr");
        free(p);
        p = join(dir, "no_such_dir/x.png");
        EXPECT_ERR(cls_raw_write(ctx, p, &im), "cannot create a temporary file");
        free(p);
        im.data[1] = NAN;
        p = join(dir, "nan.exr");
        EXPECT_ERR(cls_raw_write(ctx, p, &im), "pixel (1, 0) is not finite");
        CHECK(access(p, F_OK) != 0);
        free(p);
        cls_image_free(&im);
        cls_mset_free(set);
    }
    /* not a directory; no manifest */
    EXPECT_ERR(cls_mset_read(&set, ctx, mp), "not a directory");
    char *empty = join(tmp, "mset_empty");
    mkdir(empty, 0755);
    EXPECT_ERR(cls_mset_read(&set, ctx, empty), "manifest.json: cannot open");
    CHECK(set == NULL);
    free(empty);
    /* leave the good manifest behind */
    read_with(ctx, dir, base, &set);
    cls_mset_free(set);
    json_object_put(base);
    free(mp);
    free(dir);
    cls_ctx_free(ctx);
}

/* ---------------------------------------------------------------- (d) coverage */

static cls_mset *angles_set(size_t n, const cls_vec3 *dirs) {
    cls_mset *s = calloc(1, sizeof *s);
    s->width = 640; s->height = 480;
    s->pixel_pitch_m = 5e-6; s->focal_length_m = 0.012; s->nominal_distance_m = 1.0;
    s->n_frames = n;
    s->frames = calloc(n, sizeof *s->frames);
    for (size_t i = 0; i < n; i++) cls_gonio_angles_for_direction(dirs[i], &s->frames[i].outer_deg, &s->frames[i].inner_deg);
    return s;
}

static void test_coverage(void) {
    cls_rig rig;
    cls_rig_nominal(&rig, 640, 480, 0.012 / 5e-6, 1.0);
    /* the angles for a direction put the nominal camera there */
    cls_vec3 v = cls_v3_norm(cls_v3(0.3, -0.5, 0.7));
    double a, b;
    cls_gonio_angles_for_direction(v, &a, &b);
    cls_vec3 c = cls_v3_norm(cls_rig_camera_in_lamp(rig.p, a, b));
    CHECK_NEAR(cls_v3_dot(c, v), 1.0, 1e-12);

    /* upper hemisphere only: 10 deg rings from the pole to the horizon */
    cls_vec3 dirs[2000];
    size_t n = 0;
    dirs[n++] = cls_v3(0, 0, 1);
    for (int ring = 1; ring <= 9; ring++) {
        double th = ring * 10.0 * CLS_PI / 180;
        int m = (int)ceil(36 * sin(th));
        for (int k = 0; k < m; k++) {
            double ph = 2 * CLS_PI * k / m;
            dirs[n++] = cls_v3(sin(th) * cos(ph), sin(th) * sin(ph), cos(th));
        }
    }
    cls_mset *s = angles_set(n, dirs);
    cls_mset_coverage cov;
    cls_mset_coverage_of(s, &rig, &cov);
    printf("coverage, upper hemisphere (%zu frames): max gap %.3f deg toward (%.3f, %.3f, %.3f), cap spacing %.3f deg\n", n,
           cov.max_gap_deg, cov.worst_direction.x, cov.worst_direction.y, cov.worst_direction.z, cov.cap_spacing_deg);
    CHECK(cov.max_gap_deg >= 89.9 && cov.max_gap_deg <= 91);
    CHECK(cov.worst_direction.z < -0.999);
    CHECK_NEAR(cov.cap_spacing_deg, 10.0, 1.0);
    /* NULL rig: the set's nominal geometry, same answer */
    cls_mset_coverage cov2;
    cls_mset_coverage_of(s, NULL, &cov2);
    CHECK_NEAR(cov2.max_gap_deg, cov.max_gap_deg, 1e-9);
    cls_mset_free(s);

    /* the whole sphere, 2000 Fibonacci directions (spacing about 4.5 deg) */
    double golden = CLS_PI * (3 - sqrt(5.0));
    for (size_t k = 0; k < 2000; k++) {
        double z = 1 - (2.0 * k + 1) / 2000, r = sqrt(1 - z * z);
        dirs[k] = cls_v3(r * cos(golden * k), r * sin(golden * k), z);
    }
    s = angles_set(2000, dirs);
    cls_mset_coverage_of(s, &rig, &cov);
    printf("coverage, whole sphere (2000 frames): max gap %.3f deg, cap spacing %.3f deg\n", cov.max_gap_deg, cov.cap_spacing_deg);
    CHECK(cov.max_gap_deg > 2 && cov.max_gap_deg < 5);
    CHECK(cov.cap_spacing_deg > 3.5 && cov.cap_spacing_deg < 5.5);
    cls_mset_free(s);

    /* one frame: the antipode is 180 deg away; no cap spacing */
    dirs[0] = cls_v3(0, 0, 1);
    s = angles_set(1, dirs);
    cls_mset_coverage_of(s, &rig, &cov);
    CHECK_NEAR(cov.max_gap_deg, 180.0, 0.01);
    CHECK(cov.cap_spacing_deg == 0);
    cls_mset_free(s);
}

int main(void) {
    const char *tmp = t_tmpdir();
    test_hdr_merge();
    test_roundtrip(tmp);
    test_bad_input(tmp);
    test_coverage();
    return t_report("test_mset");
}
