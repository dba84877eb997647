/* Accuracy on a real ray file, judged as issue 10 judges it: the OSRAM LERTDUW S2WP green file
 * (../shared/corpus, read in place; skipped when absent) split into even and odd rays, the
 * canned source built from the even rays with the default options, and judged against the
 * odd rays binned on 32 x 32 cells of side 4z + 8 mm at z = 6.6, 13 and 33 mm — both sides
 * as cell means (the canned source's illuminance averaged over S x S points per cell), the
 * odd rays' noise subtracted: true = sqrt(rel^2 - noise^2). This judge shares nothing with the
 * resampler's own validation (resample/validate.c), whose self-report on the whole file (the
 * figures a user is shown) it also checks against the judged errors.
 * CLS_TEST_SCALE=asan: S = 2 instead of 4. */
#include "cls_acquire.h"
#include "cls_core.h"
#include "cls_resample.h"
#include "testutil.h"

#define N 32

/* The rays of the file with index parity `parity` (-1: all). */
typedef struct { cls_tm25_reader *r; int parity; uint64_t index; cls_ray tmp[65536]; } half_src;

static cls_status half_read(void *u, cls_ray *b, size_t max, size_t *n) {
    half_src *h = u;
    *n = 0;
    if (max > 65536) max = 65536;
    for (;;) {
        size_t m = 0;
        cls_status st = cls_tm25_read(h->r, h->tmp, max, &m);
        if (st || m == 0) return st;
        for (size_t i = 0; i < m; i++)
            if (h->parity < 0 || (int)((h->index + i) & 1u) == h->parity) b[(*n)++] = h->tmp[i];
        h->index += m;
        if (*n) return CLS_OK;
    }
}
static cls_status half_rewind(void *u) {
    half_src *h = u;
    h->index = 0;
    return cls_tm25_rewind(h->r);
}

/* Flux per cell (and flux^2) of one half of the rays on the plane z, square of side S. */
static void bin_half(cls_tm25_reader *r, int parity, double z, double side, double *E, double *E2) {
    memset(E, 0, N * N * sizeof *E);
    memset(E2, 0, N * N * sizeof *E2);
    cls_tm25_rewind(r);
    static cls_ray buf[65536];
    size_t n;
    uint64_t index = 0;
    while (cls_tm25_read(r, buf, 65536, &n) == CLS_OK && n > 0) {
        for (size_t i = 0; i < n; i++, index++) {
            if ((int)(index & 1u) != parity) continue;
            const cls_ray *ray = &buf[i];
            if (!(ray->d.z > 1e-9)) continue;
            double t = (z - ray->p.z) / ray->d.z;
            if (!(t > 0)) continue;
            double x = ray->p.x + t * ray->d.x + 0.5 * side, y = ray->p.y + t * ray->d.y + 0.5 * side;
            if (!(x >= 0 && x < side && y >= 0 && y < side)) continue;
            int ix = (int)(x / side * N), iy = (int)(y / side * N);
            if (ix >= N) ix = N - 1;
            if (iy >= N) iy = N - 1;
            E[iy * N + ix] += ray->flux;
            E2[iy * N + ix] += ray->flux * ray->flux;
        }
    }
}

/* sqrt(max(rel^2 - noise^2, 0)) of P against O (cell fluxes), and the noise. */
static double true_error(const double *P, const double *O, const double *O2, double *noise) {
    double d2 = 0, o2 = 0, n2 = 0;
    for (int c = 0; c < N * N; c++) {
        d2 += (P[c] - O[c]) * (P[c] - O[c]);
        o2 += O[c] * O[c];
        n2 += O2[c];
    }
    *noise = sqrt(n2 / o2);
    double r2 = d2 / o2 - n2 / o2;
    return r2 > 0 ? sqrt(r2) : 0.0;
}

int main(void) {
    const char *corpus = t_corpus();
    if (!corpus) { printf("test_resample_validation: skipped (no ../shared/corpus)\n"); return 77; }
    char path[4096];
    snprintf(path, sizeof path, "%s/tm25/TM25RaySetTools/rayfile_LERTDUW_S2WP_green_100k_20161013_IES_TM25.TM25RAY",
             corpus);
    struct stat sb;
    if (stat(path, &sb) != 0) { printf("test_resample_validation: skipped (%s absent)\n", path); return 77; }
    const char *scale = getenv("CLS_TEST_SCALE");
    int S = scale && !strcmp(scale, "asan") ? 2 : 4;
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 3;
    cls_tm25_reader *r = NULL;
    CHECK_MSG(cls_tm25_open(&r, ctx, path) == CLS_OK, "%s", cls_ctx_message(ctx));
    if (!r) return t_report("test_resample_validation");
    static half_src hs;
    hs.r = r;
    hs.parity = 0;
    cls_ray_source src = {half_read, half_rewind, &hs, CLS_LUMINANCE, "green, even rays", 0};

    /* the defaults, and the cube that was the default before validation chose the box */
    cls_lightfield *lf[2] = {NULL, NULL};
    cls_resample_report rep[2];
    for (int c = 0; c < 2; c++) {
        cls_resample_opts o;
        cls_resample_opts_default(&o);
        if (c == 1) { o.min_thickness = 1.0; o.validation = CLS_VALIDATE_OFF; }
        CHECK_MSG(cls_resample_rays(&lf[c], ctx, &src, &o, &rep[c]) == CLS_OK, "%s", cls_ctx_message(ctx));
        if (!lf[c]) return t_report("test_resample_validation");
    }
    printf("defaults: box thickness %g chosen (held-out RMS: extent %.2f %%, cube %.2f %%), %.2f s of %.2f s validating\n",
           rep[0].min_thickness, 100 * rep[0].candidate_score[0], 100 * rep[0].candidate_score[1],
           rep[0].seconds_validation, rep[0].seconds_total);
    /* the two box shapes, then the chosen one on the refined st grid, which 5 10^4 rays do
     * not show to be better (it is not chosen) */
    CHECK(rep[0].n_candidates == 3 && lf[0]->n_checks == 3 && lf[1]->n_checks == 0);
    CHECK(rep[0].chosen < 2 && rep[0].candidate_res[2][2] == 128 && lf[0]->ns == 64);
    CHECK(isfinite(rep[0].candidate_gain[2]) && rep[0].candidate_gain_sd[2] > 0);
    printf("refined st grid: gain %.3g +- %.2g in squared error, not chosen\n", rep[0].candidate_gain[2], rep[0].candidate_gain_sd[2]);
    /* the self-report a user gets: the whole file resampled with the defaults */
    static half_src all;
    all.r = r;
    all.parity = -1;
    cls_ray_source whole = {half_read, half_rewind, &all, CLS_LUMINANCE, "green", 0};
    cls_lightfield *full = NULL;
    cls_resample_report frep;
    cls_resample_opts fo;
    cls_resample_opts_default(&fo);
    CHECK_MSG(cls_resample_rays(&full, ctx, &whole, &fo, &frep) == CLS_OK, "%s", cls_ctx_message(ctx));
    if (!full) return t_report("test_resample_validation");
    CHECK(full->n_checks == 3);

    const double zs[3] = {0.0066, 0.013, 0.033};
    double O[N * N], O2[N * N], R[N * N], R2[N * N], P[N * N];
    printf("z [m]    canned   cube (old default)   raw even rays   self-reported\n");
    for (int q = 0; q < 3; q++) {
        double z = zs[q], side = 4 * z + 0.008, cell = side / N;
        bin_half(r, 1, z, side, O, O2);
        bin_half(r, 0, z, side, R, R2);
        double err[2], noise = 0;
        for (int c = 0; c < 2; c++) {
            for (int j = 0; j < N; j++)
                for (int i = 0; i < N; i++) {
                    double e = 0;
                    for (int b = 0; b < S; b++)
                        for (int a = 0; a < S; a++) {
                            cls_vec3 p = cls_v3(-0.5 * side + (i + (a + 0.5) / S) * cell,
                                                -0.5 * side + (j + (b + 0.5) / S) * cell, z);
                            e += cls_lf_illuminance(lf[c], p, cls_v3(0, 0, -1), 2);
                        }
                    P[j * N + i] = e / (S * S) * cell * cell; /* the cell's flux */
                }
            err[c] = true_error(P, O, O2, &noise);
        }
        double raw = true_error(R, O, O2, &noise);
        double self = full->checks[q].error;
        printf("%.4f   %5.2f %%  %5.2f %%              %5.2f %%          %5.2f %% (noise %.2f %%)\n", z, 100 * err[0],
               100 * err[1], 100 * raw, 100 * self, 100 * noise);
        /* issue 10: <= 4 %, and clearly below the raw even rays; the cube stays worse here */
        CHECK(err[0] <= 0.04);
        CHECK(err[0] < 0.6 * raw);
        CHECK(err[0] < err[1]);
        /* the self-report within +-30 % of the independent figure, where that is resolved
         * above the noise (at 33 mm both are near zero: no relative comparison) */
        if (err[0] > 0.01) CHECK_MSG(fabs(self - err[0]) <= 0.3 * err[0] + 0.003, "self %.4f vs judged %.4f", self, err[0]);
        else CHECK(self < 0.03);
    }
    cls_lf_free(lf[0]);
    cls_lf_free(lf[1]);
    cls_lf_free(full);
    cls_tm25_close(r);
    cls_ctx_free(ctx);
    return t_report("test_resample_validation");
}
