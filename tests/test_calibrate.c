/* test_calibrate.c — the calibrate module: the joint Ceres solve recovers seeded random rigs
 * from noisy corner observations, with honest uncertainties; the OpenCV corner detector on a
 * rendered chessboard; the photometric fit; the calibration file; the error paths.
 * CLS_TEST_SCALE=asan shrinks the sizes (fewer seeds, a smaller rendering). */
#include "cls_calibrate.h"
#include "testutil.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define W 640
#define H 480
#define F_NOM 800.0
#define D_NOM 0.8
#define DEG (CLS_PI / 180.0)

static int g_small = 0;

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double gauss(cls_rng *r) {
    double u1 = cls_rng_uniform(r), u2 = cls_rng_uniform(r);
    if (u1 < 1e-300) u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * CLS_PI * u2);
}
static double sym(cls_rng *r) { return 2.0 * cls_rng_uniform(r) - 1.0; } /* uniform [-1, 1) */

static cls_calib_target target(void) {
    cls_calib_target tg;
    memset(&tg, 0, sizeof tg);
    tg.cols = 11;
    tg.rows = 8;
    tg.square_m = 0.03;
    tg.R[0] = tg.R[4] = tg.R[8] = 1.0;
    tg.t[0] = -5 * 0.03;
    tg.t[1] = -3.5 * 0.03;
    return tg;
}

static cls_vec3 corner_lamp(const cls_calib_target *tg, int i, int j) {
    return cls_v3(i * tg->square_m + tg->t[0], j * tg->square_m + tg->t[1], tg->t[2]);
}

/* A random truth around the nominal rig, as the simulated rig perturbs it. */
static void draw_truth(cls_rig *t, uint64_t seed) {
    cls_rng r;
    cls_rng_seed(&r, seed);
    cls_rig_nominal(t, W, H, F_NOM, D_NOM);
    t->p[CLS_RIG_FX] = F_NOM * (1.0 + 0.015 * sym(&r));
    t->p[CLS_RIG_FY] = t->p[CLS_RIG_FX] * (1.0 + 0.002 * sym(&r));
    t->p[CLS_RIG_CX] += 5.0 * sym(&r);
    t->p[CLS_RIG_CY] += 5.0 * sym(&r);
    t->p[CLS_RIG_K1] = -0.15 + 0.02 * sym(&r);
    t->p[CLS_RIG_K2] = 0.08 + 0.02 * sym(&r);
    t->p[CLS_RIG_P1] = 5e-4 * sym(&r);
    t->p[CLS_RIG_P2] = 5e-4 * sym(&r);
    cls_vec3 ax = cls_v3_norm(cls_v3(gauss(&r), gauss(&r), gauss(&r)));
    t->p[CLS_RIG_CAM_RX] += 0.5 * DEG * ax.x;
    t->p[CLS_RIG_CAM_RY] += 0.5 * DEG * ax.y;
    t->p[CLS_RIG_CAM_RZ] += 0.5 * DEG * ax.z;
    for (int k = 0; k < 3; k++) t->p[CLS_RIG_CAM_TX + k] += 0.003 * sym(&r);
    t->p[CLS_RIG_INNER_TILT] = 0.3 * DEG * sym(&r);
    t->p[CLS_RIG_INNER_OFFSET] = 0.0015 * sym(&r);
    t->p[CLS_RIG_INNER_ZERO] = 0.3 * DEG * sym(&r);
    for (int k = 0; k < 3; k++) t->p[CLS_RIG_LAMP_X + k] = 0.002 * sym(&r);
}

/* n views whose lamp-frame camera direction lies within 45 deg of +z (a Fibonacci spiral
 * over the cap). */
static void views(int n, double *A, double *B) {
    double c45 = cos(45.0 * DEG), golden = CLS_PI * (3.0 - sqrt(5.0));
    for (int k = 0; k < n; k++) {
        double ct = 1.0 - (1.0 - c45) * (k + 0.5) / n, st = sqrt(1.0 - ct * ct), ph = k * golden;
        cls_gonio_angles_for_direction(cls_v3(st * cos(ph), st * sin(ph), ct), &A[k], &B[k]);
    }
}

/* Corner observations of view (a, b) under `truth` with Gaussian noise; 0 if a corner falls
 * outside the sensor. */
static int observe(const cls_rig *truth, const cls_calib_target *tg, double a, double b, double noise,
                   cls_rng *r, double *c) {
    for (int j = 0; j < tg->rows; j++)
        for (int i = 0; i < tg->cols; i++) {
            double px, py;
            if (!cls_rig_project(truth->p, a, b, corner_lamp(tg, i, j), &px, &py)) return 0;
            if (px < 10 || py < 10 || px > W - 11 || py > H - 11) return 0;
            c[2 * (j * tg->cols + i)] = px + noise * gauss(r);
            c[2 * (j * tg->cols + i) + 1] = py + noise * gauss(r);
        }
    return 1;
}

/* ---------------------------------------------------------------- (a) recovery */

static void test_recovery(void) {
    cls_calib_target tg = target();
    const int nv = 40, nc = tg.cols * tg.rows, nseeds = g_small ? 2 : 5;
    double A[40], B[40];
    views(nv, A, B);
    double *corners = malloc(sizeof(double) * 2 * (size_t)nc * (size_t)nv);
    cls_calib_obs obs[40];
    double worst_pred = 0, worst_z = 0, worst_f = 0, worst_c = 0, worst_k1 = 0, worst_off = 0, worst_fsig = 0;
    for (int s = 0; s < nseeds; s++) {
        cls_rig truth, rig;
        draw_truth(&truth, 1000 + (uint64_t)s);
        cls_rng r;
        cls_rng_seed(&r, 77 + (uint64_t)s);
        int inside = 1;
        for (int v = 0; v < nv; v++) {
            inside &= observe(&truth, &tg, A[v], B[v], 0.05, &r, corners + 2 * (size_t)nc * (size_t)v);
            obs[v].outer_deg = A[v];
            obs[v].inner_deg = B[v];
            obs[v].corners = corners + 2 * (size_t)nc * (size_t)v;
        }
        CHECK_MSG(inside, "seed %d: every corner of every view falls on the sensor", s);
        cls_rig_nominal(&rig, W, H, F_NOM, D_NOM);
        cls_ctx *ctx;
        cls_ctx_create(&ctx);
        cls_calib_solve_report rep;
        cls_status st = cls_calib_solve(&rig, ctx, &tg, (size_t)nv, obs, &rep);
        CHECK_MSG(st == CLS_OK, "seed %d: %s", s, cls_ctx_message(ctx));
        cls_ctx_free(ctx);
        if (st != CLS_OK) continue;
        CHECK(rep.n_views == 40 && rep.n_points == 40u * (size_t)nc);
        CHECK_NEAR(rep.rms_px, 0.05, 0.2 * 0.05);
        CHECK(rep.max_px < 0.5);
        double ef = fabs(rig.p[CLS_RIG_FX] / truth.p[CLS_RIG_FX] - 1.0);
        double ef2 = fabs(rig.p[CLS_RIG_FY] / truth.p[CLS_RIG_FY] - 1.0);
        if (ef2 > ef) ef = ef2;
        double ec = fmax(fabs(rig.p[CLS_RIG_CX] - truth.p[CLS_RIG_CX]), fabs(rig.p[CLS_RIG_CY] - truth.p[CLS_RIG_CY]));
        double ek = fabs(rig.p[CLS_RIG_K1] / truth.p[CLS_RIG_K1] - 1.0);
        const int offs[4] = {CLS_RIG_INNER_OFFSET, CLS_RIG_LAMP_X, CLS_RIG_LAMP_Y, CLS_RIG_LAMP_Z};
        double eo = 0;
        for (int k = 0; k < 4; k++) eo = fmax(eo, fabs(rig.p[offs[k]] - truth.p[offs[k]]));
        double fsig = rig.sigma[CLS_RIG_FX] / rig.p[CLS_RIG_FX];
        CHECK_MSG(ef < 1e-3, "seed %d: focal error %.3g %%", s, 100 * ef);
        CHECK_MSG(ec < 0.5, "seed %d: principal point error %.3g px", s, ec);
        /* k1 is known to sigma ~1.6 % only: the board covers the central third of the image,
         * where k1 and k2 trade off; the distortion field there is what the data fix, and
         * the noise-free true corners below check that. */
        CHECK_MSG(ek < 0.05, "seed %d: k1 error %.3g %%", s, 100 * ek);
        CHECK_MSG(eo < 0.0008, "seed %d: offset error %.3g mm", s, 1e3 * eo);
        CHECK_MSG(fsig < 5e-4, "seed %d: focal sigma %.3g %%", s, 100 * fsig);
        /* the solved rig reproduces the noise-free true projections */
        double pr2 = 0, prmax = 0;
        for (int v = 0; v < nv; v++)
            for (int j = 0; j < tg.rows; j++)
                for (int i = 0; i < tg.cols; i++) {
                    double ax, ay, bx, by;
                    cls_rig_project(truth.p, A[v], B[v], corner_lamp(&tg, i, j), &ax, &ay);
                    cls_rig_project(rig.p, A[v], B[v], corner_lamp(&tg, i, j), &bx, &by);
                    double e2 = (ax - bx) * (ax - bx) + (ay - by) * (ay - by);
                    pr2 += e2;
                    prmax = fmax(prmax, sqrt(e2));
                }
        double prms = sqrt(pr2 / (nv * nc));
        CHECK_MSG(prms < 0.01 && prmax < 0.03, "seed %d: prediction of the true corners rms %.4f px, max %.4f px", s, prms, prmax);
        double zmax = 0;
        int zarg = 0;
        for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++) {
            CHECK_MSG(rig.sigma[i] > 0, "seed %d: sigma of %s is %g", s, cls_rig_param_name(i), rig.sigma[i]);
            double z = fabs(rig.p[i] - truth.p[i]) / rig.sigma[i];
            if (z > zmax) { zmax = z; zarg = i; }
            CHECK_MSG(z < 4.0, "seed %d: %s = %.9g, truth %.9g, sigma %.3g (%.1f sigma)", s, cls_rig_param_name(i),
                      rig.p[i], truth.p[i], rig.sigma[i], z);
        }
        for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++)
            CHECK_NEAR(rig.cov[i * CLS_RIG_GEOM_COUNT + i], rig.sigma[i] * rig.sigma[i], 1e-12 * rig.sigma[i] * rig.sigma[i] + 1e-300);
        printf("seed %d: rms %.4f px, max %.3f px, %d iterations, %.2f s (%s); |df/f| %.2e, pp %.3f px, |dk1/k1| %.2e "
               "(%.1f sigma), offsets %.4f mm, sigma f %.2e, true corners predicted to %.4f px rms, worst %.2f sigma (%s)\n",
               s, rep.rms_px, rep.max_px, rep.iterations, rep.seconds, rep.termination, ef, ec, ek,
               fabs(rig.p[CLS_RIG_K1] - truth.p[CLS_RIG_K1]) / rig.sigma[CLS_RIG_K1], 1e3 * eo, fsig, prms, zmax,
               cls_rig_param_name(zarg));
        worst_pred = fmax(worst_pred, prms);
        worst_z = fmax(worst_z, zmax);
        worst_f = fmax(worst_f, ef);
        worst_c = fmax(worst_c, ec);
        worst_k1 = fmax(worst_k1, ek);
        worst_off = fmax(worst_off, eo);
        worst_fsig = fmax(worst_fsig, fsig);
        if (s == 0) {
            printf("seed 0 sigmas:");
            for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++) printf(" %s %.3g", cls_rig_param_name(i), rig.sigma[i]);
            printf("\n");
        }
    }
    printf("recovery over %d seeds: worst |df/f| %.2e, pp %.3f px, |dk1/k1| %.2e, offset %.4f mm, sigma_f/f %.2e, "
           "prediction %.4f px rms, %.2f sigma\n", nseeds, worst_f, worst_c, worst_k1, 1e3 * worst_off, worst_fsig,
           worst_pred, worst_z);
    free(corners);
}

/* ---------------------------------------------------------------- (b) corner detection */

/* Renders the target through `truth` with ss x ss samples per pixel, on a regular grid (as
 * the simulator does) or jittered in their cells: the lamp-frame line of each sample meets
 * the board plane; the simulator's luminances (white 300, black 15, a white border of one
 * square, background 60; square (-1, -1) black), as a rate; Gaussian noise. */
static void render(cls_image *im, const cls_rig *truth, const cls_calib_target *tg, double a, double b, int ss,
                   int jitter, double noise, uint64_t seed) {
    im->w = W;
    im->h = H;
    im->data = malloc(sizeof(float) * W * H);
    cls_rng r;
    cls_rng_seed(&r, seed);
    const double white = 300, black = 15, grey = 60;
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double acc = 0;
            for (int sy = 0; sy < ss; sy++)
                for (int sx = 0; sx < ss; sx++) {
                    double jx = jitter ? cls_rng_uniform(&r) : 0.5, jy = jitter ? cls_rng_uniform(&r) : 0.5;
                    double px = x - 0.5 + (sx + jx) / ss, py = y - 0.5 + (sy + jy) / ss;
                    cls_vec3 o, w;
                    double v = grey;
                    if (cls_rig_pixel_line(truth->p, a, b, px, py, &o, &w) && fabs(w.z) > 1e-12) {
                        double s = o.z / w.z;
                        if (s > 0) {
                            double xb = o.x - s * w.x - tg->t[0], yb = o.y - s * w.y - tg->t[1];
                            int i = (int)floor(xb / tg->square_m), j = (int)floor(yb / tg->square_m);
                            if (i >= -1 && i <= tg->cols - 1 && j >= -1 && j <= tg->rows - 1)
                                v = ((i + j) & 1) ? white : black;
                            else if (i >= -2 && i <= tg->cols && j >= -2 && j <= tg->rows)
                                v = white;
                        }
                    }
                    acc += v;
                }
            im->data[(size_t)y * W + x] = (float)(acc / (ss * ss) + noise * gauss(&r));
        }
}

static void test_corners(void) {
    cls_calib_target tg = target();
    const int nc = tg.cols * tg.rows;
    cls_rig truth, nominal;
    draw_truth(&truth, 1001);
    cls_rig_nominal(&nominal, W, H, F_NOM, D_NOM);
    /* tilted and turned by the outer axis, samples on a regular grid as the simulator
     * renders; frontal, jittered samples (a regular grid quantises edges that run along the
     * pixel grid to 1/4 px: about 0.1 px mean error there, docs/CALIBRATION.md); tilted the
     * other way by the inner axis, jittered */
    const double va[3] = {35.0, 0.0, -20.0}, vb[3] = {110.0, 90.0, 60.0};
    const int jit[3] = {0, 1, 1};
    const int nviews = g_small ? 1 : 3, ss = 4;
    double *c = malloc(sizeof(double) * 2 * (size_t)nc);
    for (int v = 0; v < nviews; v++) {
        cls_image im;
        double t0 = now_s();
        render(&im, &truth, &tg, va[v], vb[v], ss, jit[v], 3.0, 5 + (uint64_t)v);
        double t1 = now_s();
        int found = cls_calib_find_corners(&im, &tg, &nominal, va[v], vb[v], c);
        double t2 = now_s();
        CHECK_MSG(found, "view %d (A %g, B %g): target not found", v, va[v], vb[v]);
        if (found) {
            double sum = 0, mx = 0;
            for (int j = 0; j < tg.rows; j++)
                for (int i = 0; i < tg.cols; i++) {
                    double px, py;
                    cls_rig_project(truth.p, va[v], vb[v], corner_lamp(&tg, i, j), &px, &py);
                    int k = j * tg.cols + i;
                    double e = hypot(c[2 * k] - px, c[2 * k + 1] - py);
                    sum += e;
                    if (e > mx) mx = e;
                }
            CHECK_MSG(sum / nc < 0.1, "view %d: mean corner error %.3f px", v, sum / nc);
            CHECK_MSG(mx < 0.5, "view %d: largest corner error %.3f px (ordering?)", v, mx);
            printf("corners view %d (A %g, B %g, %s samples): mean error %.4f px, max %.4f px (render %.2f s, detect %.3f s)\n", v,
                   va[v], vb[v], jit[v] ? "jittered" : "regular", sum / nc, mx, t1 - t0, t2 - t1);
        }
        cls_image_free(&im);
    }
    /* a blank (grey, noisy) image: not found */
    cls_image blank = {W, H, malloc(sizeof(float) * W * H)};
    cls_rng r;
    cls_rng_seed(&r, 9);
    for (size_t k = 0; k < (size_t)W * H; k++) blank.data[k] = (float)(60 + 3 * gauss(&r));
    double tb = now_s();
    CHECK(cls_calib_find_corners(&blank, &tg, &nominal, 0, 90, c) == 0);
    printf("blank image: not found in %.3f s\n", now_s() - tb);
    for (size_t k = 0; k < (size_t)W * H; k++) blank.data[k] = NAN;
    CHECK(cls_calib_find_corners(&blank, &tg, &nominal, 0, 90, c) == 0);
    cls_image_free(&blank);
    CHECK(cls_calib_find_corners(NULL, &tg, &nominal, 0, 90, c) == 0);
    free(c);
}

/* ---------------------------------------------------------------- (c) photometric fit */

static void test_photometric(void) {
    cls_rig truth;
    draw_truth(&truth, 1002);
    truth.p[CLS_RIG_PHOT_SCALE] = 2.5;
    truth.p[CLS_RIG_VIG1] = -0.3;
    truth.p[CLS_RIG_VIG2] = 0.05;
    const double L = 120.0, rel = 0.01;
    float *rate = malloc(sizeof(float) * W * H), *var = malloc(sizeof(float) * W * H);
    cls_rng r;
    cls_rng_seed(&r, 31);
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            double m = truth.p[CLS_RIG_PHOT_SCALE] * cls_cam_vignetting(truth.p, x, y) * L;
            double vv = (0.005 * m) * (0.005 * m) + 0.01; /* a merged image: 0.5 % per pixel */
            rate[(size_t)y * W + x] = (float)(m + sqrt(vv) * gauss(&r));
            var[(size_t)y * W + x] = (float)vv;
        }
    for (int x = 0; x < 50; x++) rate[(size_t)100 * W + x] = NAN; /* a few unusable pixels */
    cls_rig rig = truth;
    rig.p[CLS_RIG_PHOT_SCALE] = 1.0;
    rig.p[CLS_RIG_VIG1] = rig.p[CLS_RIG_VIG2] = 0.0;
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_calib_phot_report rep;
    cls_status st = cls_calib_photometric(&rig, ctx, W, H, rate, var, L, rel, &rep);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    double S = rig.p[CLS_RIG_PHOT_SCALE], sS = rig.sigma[CLS_RIG_PHOT_SCALE];
    CHECK_REL(S, 2.5, 1e-3);
    CHECK_NEAR(rig.p[CLS_RIG_VIG1], -0.3, 4 * rig.sigma[CLS_RIG_VIG1]);
    CHECK_NEAR(rig.p[CLS_RIG_VIG2], 0.05, 4 * rig.sigma[CLS_RIG_VIG2]);
    CHECK_NEAR(rig.p[CLS_RIG_VIG1], -0.3, 5e-3);
    CHECK_NEAR(rig.p[CLS_RIG_VIG2], 0.05, 2e-2);
    CHECK(sS >= S * rel && sS < 1.01 * S * rel);  /* dominated by the standard's 1 % */
    CHECK(rig.sigma[CLS_RIG_VIG1] > 0 && rig.sigma[CLS_RIG_VIG1] < 2e-3);
    CHECK(rep.n_pixels > 70000 && rep.n_pixels < 320 * 240);
    CHECK_NEAR(rep.rms_rel, 0.005, 0.0005);
    /* the statistical part of S's sigma, without the standard */
    cls_rig rig2 = rig;
    CHECK(cls_calib_photometric(&rig2, ctx, W, H, rate, var, L, 0.0, NULL) == CLS_OK);
    double s_stat = rig2.sigma[CLS_RIG_PHOT_SCALE];
    CHECK_NEAR(sS * sS, s_stat * s_stat + (S * rel) * (S * rel), 1e-9 * sS * sS);
    CHECK_NEAR(S, 2.5, 4 * s_stat);
    printf("photometric: S %.5f (truth 2.5, statistical sigma %.2e, with the standard %.2e), v1 %.5f +- %.1e (-0.3), "
           "v2 %.5f +- %.1e (0.05), rms %.4f, %zu px\n", S, s_stat, sS, rig.p[CLS_RIG_VIG1], rig.sigma[CLS_RIG_VIG1],
           rig.p[CLS_RIG_VIG2], rig.sigma[CLS_RIG_VIG2], rep.rms_rel, rep.n_pixels);
    /* errors: reference not finite; too few usable pixels; a sensor size mismatch */
    cls_ctx_clear(ctx);
    CHECK(cls_calib_photometric(&rig2, ctx, W, H, rate, var, NAN, rel, NULL) == CLS_ERR_INPUT);
    CHECK(strstr(cls_ctx_message(ctx), "reference luminance") != NULL);
    for (size_t k = 0; k < (size_t)W * H; k++) rate[k] = NAN;
    cls_ctx_clear(ctx);
    CHECK(cls_calib_photometric(&rig2, ctx, W, H, rate, var, L, rel, NULL) == CLS_ERR_INPUT);
    CHECK(strstr(cls_ctx_message(ctx), "usable pixels") != NULL);
    cls_ctx_clear(ctx);
    CHECK(cls_calib_photometric(&rig2, ctx, W / 2, H, rate, var, L, rel, NULL) == CLS_ERR_INPUT);
    printf("photometric errors: %s\n", cls_ctx_message(ctx));
    cls_ctx_free(ctx);
    free(rate);
    free(var);
}

/* ---------------------------------------------------------------- (d) the file */

static void spit(const char *path, const char *text, size_t n) {
    FILE *f = fopen(path, "wb");
    fwrite(text, 1, n, f);
    fclose(f);
}
/* text with the first occurrence of `from` replaced by `to` (caller frees) */
static char *replace(const char *text, const char *from, const char *to) {
    const char *p = strstr(text, from);
    if (!p) return NULL;
    size_t a = (size_t)(p - text), lf = strlen(from), lt = strlen(to), n = strlen(text);
    char *o = malloc(n - lf + lt + 1);
    memcpy(o, text, a);
    memcpy(o + a, to, lt);
    memcpy(o + a + lt, p + lf, n - a - lf + 1);
    return o;
}

static void test_file(void) {
    char path[512], bad[512];
    snprintf(path, sizeof path, "%s/calibrate_roundtrip.json", t_tmpdir());
    snprintf(bad, sizeof bad, "%s/calibrate_bad.json", t_tmpdir());
    cls_rig rig;
    draw_truth(&rig, 1003);
    for (int i = 0; i < CLS_RIG_COUNT; i++) rig.sigma[i] = 1e-3 * (i + 1) / 3.0;
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++)
        for (int j = 0; j < CLS_RIG_GEOM_COUNT; j++)
            rig.cov[i * CLS_RIG_GEOM_COUNT + j] = (i == j ? 1.0 : 0.1) * rig.sigma[i] * rig.sigma[j] / 7.0;
    rig.p[CLS_RIG_PHOT_SCALE] = 1234.5678901234567;
    cls_calib_solve_report sv;
    memset(&sv, 0, sizeof sv);
    sv.rms_px = 0.051;
    sv.max_px = 0.2;
    sv.n_views = 38;
    sv.n_points = 38 * 88;
    sv.iterations = 9;
    snprintf(sv.termination, sizeof sv.termination, "CONVERGENCE: Function tolerance reached");
    cls_calib_phot_report ph = {0.004, 76800};
    cls_calib_file_info info = {"set \"A\"/1", &sv, &ph, 2, 0};
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_status st = cls_calib_write(ctx, path, &rig, &info);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    cls_rig back;
    memset(&back, 0xff, sizeof back);
    st = cls_calib_read(&back, ctx, path);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(memcmp(back.p, rig.p, sizeof rig.p) == 0);
    CHECK(memcmp(back.sigma, rig.sigma, sizeof rig.sigma) == 0);
    CHECK(memcmp(back.cov, rig.cov, sizeof rig.cov) == 0);
    CHECK(back.width == W && back.height == H);
    char *text = t_read_file(path, NULL);
    CHECK(text && strstr(text, "\"format\": \"cls-calibration\"") && strstr(text, "\"views_skipped\": 2"));
    CHECK(text && strstr(text, "\"camera_distance_m\""));
    CHECK_NEAR(cls_calib_camera_distance(&rig), D_NOM, 0.006);
    cls_rig nom;
    cls_rig_nominal(&nom, W, H, F_NOM, D_NOM);
    CHECK_NEAR(cls_calib_camera_distance(&nom), D_NOM, 1e-12);
    /* corruptions: a missing parameter, bad JSON, a newer version, a negative sigma, a
     * short covariance row, a missing file */
    struct { const char *from, *to, *expect; } cases[] = {
        {"\"k2\":", "\"k2_renamed\":", "parameter \"k2\" is missing"},
        {"\"parameters\": {", "\"parameters\": {{", "not valid JSON"},
        {"\"version\": 1", "\"version\": 2", "newer cls"},
        {"\"format\": \"cls-calibration\"", "\"format\": \"other\"", "\"format\""},
        {"\"sigma\": 0.00033", "\"sigma\": -0.00033", "parameters.fx_px.sigma"},
        /* a repeated key: json-c would keep the second value without a word (issue 13, finding 8) */
        {"\"format\": \"cls-calibration\"", "\"format\": \"other\", \"format\": \"cls-calibration\"",
         "key \"format\" appears twice in the same object"},
    };
    for (size_t k = 0; text && k < sizeof cases / sizeof cases[0]; k++) {
        char *t2 = replace(text, cases[k].from, cases[k].to);
        CHECK_MSG(t2 != NULL, "case %zu: pattern %s", k, cases[k].from);
        if (!t2) continue;
        spit(bad, t2, strlen(t2));
        free(t2);
        cls_ctx_clear(ctx);
        cls_rig keep = rig;
        CHECK(cls_calib_read(&keep, ctx, bad) == CLS_ERR_INPUT);
        CHECK(memcmp(&keep, &rig, sizeof rig) == 0); /* untouched on failure */
        CHECK_MSG(strstr(cls_ctx_message(ctx), cases[k].expect) != NULL, "case %zu: %s", k, cls_ctx_message(ctx));
        printf("bad file %zu: %s\n", k, cls_ctx_message(ctx));
    }
    if (text) {
        spit(bad, text, strlen(text) / 2); /* truncated */
        cls_ctx_clear(ctx);
        CHECK(cls_calib_read(&back, ctx, bad) == CLS_ERR_INPUT);
        CHECK(strstr(cls_ctx_message(ctx), "not valid JSON") != NULL);
        printf("truncated file: %s\n", cls_ctx_message(ctx));
    }
    cls_ctx_clear(ctx);
    snprintf(bad, sizeof bad, "%s/no/such/dir/x.json", t_tmpdir());
    CHECK(cls_calib_read(&back, ctx, bad) == CLS_ERR_IO);
    CHECK(cls_calib_write(ctx, bad, &rig, &info) == CLS_ERR_IO);
    rig.sigma[3] = NAN;
    CHECK(cls_calib_write(ctx, path, &rig, &info) == CLS_ERR_USAGE);
    free(text);
    cls_ctx_free(ctx);
}

/* ---------------------------------------------------------------- (e) error paths */

static void test_errors(void) {
    cls_calib_target tg = target();
    const int nc = tg.cols * tg.rows, nv = 12;
    double A[40], B[40];
    views(nv, A, B);
    cls_rig truth, rig;
    draw_truth(&truth, 1004);
    cls_rng r;
    cls_rng_seed(&r, 3);
    double *c = malloc(sizeof(double) * 2 * (size_t)nc * (size_t)nv);
    cls_calib_obs obs[40];
    for (int v = 0; v < nv; v++) {
        observe(&truth, &tg, A[v], B[v], 0.05, &r, c + 2 * (size_t)nc * (size_t)v);
        obs[v].outer_deg = A[v];
        obs[v].inner_deg = B[v];
        obs[v].corners = c + 2 * (size_t)nc * (size_t)v;
    }
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    /* too few views: 5 good ones, and one whose corners are all NaN */
    cls_rig_nominal(&rig, W, H, F_NOM, D_NOM);
    cls_rig before = rig;
    double nan_corners[2 * 88];
    for (int k = 0; k < 2 * 88; k++) nan_corners[k] = NAN;
    obs[5].corners = nan_corners;
    cls_calib_solve_report rep;
    cls_status st = cls_calib_solve(&rig, ctx, &tg, 6, obs, &rep);
    CHECK(st == CLS_ERR_INPUT);
    CHECK(strstr(cls_ctx_message(ctx), "only 5 target views usable; need at least 6") != NULL);
    CHECK(memcmp(&rig, &before, sizeof rig) == 0);
    printf("too few views: %s\n", cls_ctx_message(ctx));
    obs[5].corners = c + 2 * (size_t)nc * 5;
    /* the outer axis never turns: its geometry is not resolved */
    for (int v = 0; v < nv; v++) {
        double b = 60.0 + 60.0 * v / (nv - 1);
        observe(&truth, &tg, 0.0, b, 0.05, &r, c + 2 * (size_t)nc * (size_t)v);
        obs[v].outer_deg = 0.0;
        obs[v].inner_deg = b;
    }
    cls_ctx_clear(ctx);
    st = cls_calib_solve(&rig, ctx, &tg, (size_t)nv, obs, &rep);
    CHECK(st == CLS_ERR_INPUT);
    CHECK(strstr(cls_ctx_message(ctx), "rank-deficient") != NULL);
    CHECK(memcmp(&rig, &before, sizeof rig) == 0);
    printf("outer axis fixed: %s\n", cls_ctx_message(ctx));
    cls_ctx_clear(ctx);
    CHECK(cls_calib_solve(&rig, ctx, NULL, (size_t)nv, obs, &rep) == CLS_ERR_USAGE);
    cls_ctx_free(ctx);
    free(c);
}

int main(void) {
    const char *sc = getenv("CLS_TEST_SCALE");
    g_small = sc && strcmp(sc, "asan") == 0;
    double t0 = now_s();
    test_recovery();
    double t1 = now_s();
    test_corners();
    double t2 = now_s();
    test_photometric();
    test_file();
    test_errors();
    printf("times: recovery %.1f s, corners %.1f s, rest %.1f s\n", t1 - t0, t2 - t1, now_s() - t2);
    return t_report("test_calibrate");
}
