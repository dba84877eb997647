/* test_lamp_projector: the `projector` lamp (slide projector) against independent
 * computations, and the slide it projects:
 *  - intensity against a brute-force lens integral of the traced radiance; the integral of
 *    I over the sphere against the flux; the flux by two quadrature orders;
 *  - illuminance against a brute-force lens integral of the traced radiance, and the public
 *    quadrature against the finer level on the planes 1, 2, 5, 10 box sizes away (the
 *    stated error) with its cost;
 *  - the image on the wall at the focus distance from the exact lamp: normalised
 *    cross-correlation with the slide image mapped through the lens (x3, rotated 180
 *    degrees) >= 0.95, and far lower with the orientation wrong;
 *  - a canned light source resampled (default options) from the lamp's rays: the same NCC
 *    >= 0.9; the rays' flux; the sampler binned on the focus plane against the illuminance
 *    within 3x the Poisson noise.
 * With CLS_DOC_IMAGES=DIR set it writes DIR/projector.png (exact and canned side by side). */
#include "testutil.h"
#include "cls_core.h"
#include "cls_resample.h"
#include "cls_export.h"
#include "lamp_internal.h"

#include <stdint.h>
#include <time.h>
#ifdef _OPENMP
#include <omp.h>
#endif

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double param(const cls_lamp *l, const char *name) {
    for (size_t i = 0; i < cls_lamp_param_count(l); i++)
        if (strcmp(cls_lamp_param_name(l, i), name) == 0) return cls_lamp_param_value(l, i);
    CHECK_MSG(0, "lamp %s has no parameter %s", cls_lamp_name(l), name);
    return NAN;
}

typedef struct geo {
    double R, ds, dw, hs, f, a, Ls;
} geo;

static geo get_geo(const cls_lamp *l) {
    geo g;
    g.R = param(l, "lens_radius_m");
    g.ds = param(l, "slide_distance_m");
    g.dw = param(l, "focus_distance_m");
    g.hs = 0.5 * param(l, "slide_size_m");
    g.f = param(l, "focal_length_m");
    g.a = param(l, "source_radius_m");
    g.Ls = param(l, "source_luminance_cd_per_m2");
    return g;
}

static int nthreads(void) {
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
}

/* Normalised cross-correlation of two fields of n values. */
static double ncc(const double *a, const double *b, size_t n) {
    double ma = 0, mb = 0;
    for (size_t i = 0; i < n; i++) { ma += a[i]; mb += b[i]; }
    ma /= n; mb /= n;
    double sab = 0, saa = 0, sbb = 0;
    for (size_t i = 0; i < n; i++) {
        sab += (a[i] - ma) * (b[i] - mb);
        saa += (a[i] - ma) * (a[i] - ma);
        sbb += (b[i] - mb) * (b[i] - mb);
    }
    return sab / sqrt(saa * sbb);
}

/* ------------------------------------------------------------------ basics */

static void test_basics(const cls_lamp *l) {
    geo g = get_geo(l);
    CHECK_REL(1.0 / g.f, 1.0 / g.ds + 1.0 / g.dw, 1e-14);
    CHECK_REL(param(l, "magnification"), g.dw / g.ds, 1e-14);
    cls_box b = cls_lamp_box(l);
    double bs = cls_box_size(b);
    printf("projector: flux %.9g lm (rel err %.1e), box [%g %g %g]..[%g %g %g] (size %g m), "
           "focus at %.3g box sizes\n",
           cls_lamp_flux(l), cls_lamp_flux_rel_error(l), b.min.x, b.min.y, b.min.z, b.max.x,
           b.max.y, b.max.z, bs, g.dw / bs);
    CHECK(b.max.z == 0.0 && b.min.z < -g.ds);
    CHECK(cls_lamp_flux_rel_error(l) <= 1e-10);
    double fc, ff;
    cls__projector_flux_two(l, &fc, &ff);
    printf("  flux by 6x6 / 16x16 Gauss points per pixel: %.12g / %.12g (rel diff %.1e)\n", fc, ff,
           fabs(fc - ff) / ff);
    /* slide orientation, as drawn in generators/lamp_projector.c (row 0 = +y, column 0 = -x):
     * rows 0-1 "########", row 3 "##......", row 5 "#####...", row 7 "##....##" */
    double q = 0.5 * g.hs / 4.0; /* block (col c, row r) centre: (-hs + (2c+1) q, hs - (2r+1) q) */
#define BLK(c, r) cls__projector_slide_transmittance(l, -g.hs + (2 * (c) + 1) * q, g.hs - (2 * (r) + 1) * q)
    CHECK(BLK(0, 0) == 0.9 && BLK(7, 0) == 0.9);  /* top bar */
    CHECK(BLK(4, 3) == 0.05 && BLK(0, 3) == 0.9); /* gap, stem */
    CHECK(BLK(4, 5) == 0.9 && BLK(5, 5) == 0.05); /* middle bar */
    CHECK(BLK(7, 7) == 0.9 && BLK(4, 7) == 0.05); /* the mark at the bottom right */
#undef BLK
    CHECK(cls__projector_slide_transmittance(l, g.hs * 1.01, 0) == 0.0);        /* mask */
    /* radiance: the line through lens centre toward the wall image of a slide point carries
     * Ls T there (the chief ray), lines outside the lens and backward lines none */
    cls_vec3 P = cls_v3(-(g.dw / g.ds) * (-g.hs + q), -(g.dw / g.ds) * (g.hs - q), g.dw);
    CHECK_REL(cls_lamp_radiance(l, cls_v3(0, 0, 0), cls_v3_norm(P)), 0.9 * g.Ls, 1e-12);
    CHECK(cls_lamp_radiance(l, cls_v3(1.01 * g.R, 0, 0), cls_v3(0, 0, 1)) == 0.0);
    CHECK(cls_lamp_radiance(l, cls_v3(0, 0, 0), cls_v3(0, 0, -1)) == 0.0);
    /* every lens point sends toward P the radiance of the same slide point (focus) */
    int bad = 0;
    for (int i = 0; i < 200; i++) {
        double r = g.R * sqrt((i + 0.5) / 200.0), ph = 2.4 * i;
        cls_vec3 qp = cls_v3(r * cos(ph), r * sin(ph), 0);
        if (fabs(cls_lamp_radiance(l, qp, cls_v3_norm(cls_v3_sub(P, qp))) - 0.9 * g.Ls) > 1e-6 * g.Ls) bad++;
    }
    CHECK_MSG(bad == 0, "%d lens points do not focus", bad);
}

/* ------------------------------------------------------------------ intensity, flux */

/* Node (i, j) of an n x n midpoint grid over the lens's bounding square, rotated by 0.3 rad
 * about the axis: a grid parallel to the slide's pixel edges would make its error
 * systematic along every edge. */
static void lens_point(const geo *g, int n, int i, int j, double *x, double *y) {
    double h = 2.0 * g->R / n, u = -g->R + (i + 0.5) * h, v = -g->R + (j + 0.5) * h;
    double c = cos(0.3), s = sin(0.3);
    *x = c * u - s * v;
    *y = s * u + c * v;
}

/* Brute-force lens integral of the traced radiance: n x n midpoint grid on the lens. */
static double brute_intensity(const cls_lamp *l, const geo *g, cls_vec3 w, int n) {
    double h = 2.0 * g->R / n, s = 0;
#pragma omp parallel for reduction(+ : s)
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            double x, y;
            lens_point(g, n, i, j, &x, &y);
            if (x * x + y * y > g->R * g->R) continue;
            s += cls_lamp_radiance(l, cls_v3(x, y, 0), w);
        }
    return s * h * h * w.z;
}

static void test_intensity(const cls_lamp *l) {
    geo g = get_geo(l);
    double worst = 0, peak = 0;
    const double tt[][2] = {{0, 0}, {0.05, 0.02}, {-0.13, 0.2}, {0.3, -0.1}, {0.41, 0.3}, {-0.2, -0.35}};
    double t0 = now();
    for (size_t k = 0; k < sizeof tt / sizeof tt[0]; k++) {
        cls_vec3 w = cls_v3_norm(cls_v3(tt[k][0], tt[k][1], 1));
        double I = cls_lamp_intensity(l, w), B = brute_intensity(l, &g, w, 3000);
        if (I > peak) peak = I;
        double d = fabs(I - B) / fmax(I, 1e-300);
        if (I > 0 && d > worst) worst = d;
        printf("  I(t = %5.2f, %5.2f) = %12.6f cd, brute force 3000^2 %12.6f (rel %.1e)\n", tt[k][0],
               tt[k][1], I, B, d);
        CHECK_NEAR(I, B, 2e-4 * fmax(I, 1.0));
    }
    (void)t0;
    CHECK(cls_lamp_intensity(l, cls_v3_norm(cls_v3(0.9, 0, 1))) == 0.0);
    CHECK(cls_lamp_intensity(l, cls_v3(0, 0, -1)) == 0.0);
    /* the integral of I over the sphere: in ray tangents, dw = cos^3 d^2t; I = 0 beyond
     * |t| = R/dw + sqrt(2) hs/ds */
    double tm = g.R / g.dw + sqrt(2.0) * g.hs / g.ds + 0.01;
    int n = 500;
    double h = 2 * tm / n, s = 0;
    t0 = now();
#pragma omp parallel for reduction(+ : s) schedule(dynamic)
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            double tx = -tm + (i + 0.5) * h, ty = -tm + (j + 0.5) * h;
            double c = 1.0 / sqrt(1 + tx * tx + ty * ty);
            s += cls_lamp_intensity(l, cls_v3(tx * c, ty * c, c)) * c * c * c;
        }
    double dt = now() - t0;
    s *= h * h;
    printf("  integral of I over the sphere (%dx%d tangent grid): %.9g lm, flux %.9g lm (rel %.1e); "
           "%.2f us per intensity call\n",
           n, n, s, cls_lamp_flux(l), fabs(s - cls_lamp_flux(l)) / cls_lamp_flux(l),
           1e6 * dt / ((double)n * n) * nthreads());
    CHECK_REL(s, cls_lamp_flux(l), 1e-4);
}

/* ------------------------------------------------------------------ illuminance */

static double brute_illuminance(const cls_lamp *l, const geo *g, cls_vec3 p, cls_vec3 nrm, int n) {
    double h = 2.0 * g->R / n, s = 0;
#pragma omp parallel for reduction(+ : s)
    for (int j = 0; j < n; j++)
        for (int i = 0; i < n; i++) {
            double x, y;
            lens_point(g, n, i, j, &x, &y);
            if (x * x + y * y > g->R * g->R) continue;
            cls_vec3 q = cls_v3(x, y, 0), d = cls_v3_sub(p, q);
            double r2 = cls_v3_dot(d, d), r = sqrt(r2);
            cls_vec3 w = cls_v3_scale(d, 1 / r);
            double c = -cls_v3_dot(nrm, w);
            if (c > 0) s += cls_lamp_radiance(l, q, w) * w.z * c / r2;
        }
    return s * h * h;
}

static void test_illuminance(const cls_lamp *l) {
    geo g = get_geo(l);
    cls_vec3 down = cls_v3(0, 0, -1);
    const double pts[][3] = {{0, 0, 0.021}, {0.004, -0.003, 0.03}, {0.01, 0.012, 0.06},
                             {-0.02, 0.01, 0.09}, {0.03, 0.05, 0.21}, {0.0031, 0.0017, 0.0599}};
    for (size_t k = 0; k < sizeof pts / sizeof pts[0]; k++) {
        cls_vec3 p = cls_v3(pts[k][0], pts[k][1], pts[k][2]);
        double E = cls_lamp_illuminance(l, p, down), B = brute_illuminance(l, &g, p, down, 2000);
        double E1 = cls__projector_illuminance_level(l, p, down, 1);
        printf("  E(%g, %g, %g) = %.9g lx, level 1 %.9g (rel %.1e), brute force 2000^2 %.9g (rel %.1e)\n",
               p.x, p.y, p.z, E, E1, fabs(E - E1) / E1, B, fabs(E - B) / E);
        CHECK_REL(E, E1, 1e-9);
        CHECK_REL(E, B, 2e-4);
    }
    /* a tilted receiver whose horizon misses the lens: E linear in n */
    cls_vec3 p = cls_v3(0.01, 0, 0.05);
    cls_vec3 n1 = cls_v3_norm(cls_v3(0.3, 0.1, -1));
    double Et = cls_lamp_illuminance(l, p, n1), Bt = brute_illuminance(l, &g, p, n1, 2000);
    printf("  tilted receiver: E %.9g lx, brute force %.9g (rel %.1e)\n", Et, Bt, fabs(Et - Bt) / Et);
    CHECK_REL(Et, Bt, 2e-4);
    /* a receiver whose horizon cuts the lens (not a breakpoint of the quadrature) */
    cls_vec3 pc = cls_v3(0, 0, 0.03), nc = cls_v3_norm(cls_v3(1, 0, -0.2));
    double Ec0 = cls_lamp_illuminance(l, pc, nc), Ec1 = cls__projector_illuminance_level(l, pc, nc, 1);
    double Bc = brute_illuminance(l, &g, pc, nc, 2000);
    printf("  receiver whose horizon cuts the lens: E %.9g lx, level 1 %.9g (rel %.1e), brute force %.9g (rel %.1e)\n",
           Ec0, Ec1, fabs(Ec0 - Ec1) / Ec1, Bc, fabs(Ec0 - Bc) / Bc);
    CHECK_REL(Ec0, Bc, 1e-2);
    CHECK(cls_lamp_illuminance(l, cls_v3(0, 0, -0.1), down) == 0.0);

    /* the stated error: level 0 against level 1 on 64x64 points of the planes 1, 2, 5, 10
     * box sizes above the box, over a square covering the lit area */
    double bs = cls_box_size(cls_lamp_box(l)), worst = 0;
    const double boxes[4] = {1, 2, 5, 10};
    enum { NP = 64 };
    printf("  plane (box sizes)  square (m)  E rel L2 vs level 1  max pointwise  ms per call\n");
    for (int b = 0; b < 4; b++) {
        double D = boxes[b] * bs, z = D;
        double tm = g.R / g.dw + sqrt(2.0) * g.hs / g.ds, side = 2 * (g.R + z * tm) * 1.1;
        double num = 0, den = 0, mx = 0, t = 0;
#pragma omp parallel for reduction(+ : num, den, t) reduction(max : mx) schedule(dynamic)
        for (int j = 0; j < NP; j++)
            for (int i = 0; i < NP; i++) {
                cls_vec3 q = cls_v3(-side / 2 + (i + 0.5) * side / NP, -side / 2 + (j + 0.5) * side / NP, z);
                double t0 = now();
                double e0 = cls_lamp_illuminance(l, q, down);
                t += now() - t0;
                double e1 = cls__projector_illuminance_level(l, q, down, 1);
                num += (e0 - e1) * (e0 - e1);
                den += e1 * e1;
                double d = fabs(e0 - e1) / fmax(e1, 1e-300);
                if (e1 > 0 && d > mx) mx = d;
            }
        double rl2 = sqrt(num / den);
        if (rl2 > worst) worst = rl2;
        printf("  %4.0f               %.4f      %.1e              %.1e        %.4f\n", boxes[b], side,
               rl2, mx, 1e3 * t / (NP * NP));
    }
    CHECK(worst <= cls_lamp_illuminance_rel_error(l));
}

/* ------------------------------------------------------------------ rays as a stream */

enum { BLOCK = 16384 };
typedef struct stream {
    const cls_lamp *l;
    uint64_t n, blk; /* total rays, next block */
} stream;

static cls_status st_read(void *user, cls_ray *buf, size_t max, size_t *n) {
    stream *s = user;
    size_t nb = max / BLOCK;
    if (nb == 0) nb = 1;
    uint64_t first = s->blk, nblk = (s->n + BLOCK - 1) / BLOCK;
    if (first >= nblk) { *n = 0; return CLS_OK; }
    if (first + nb > nblk) nb = (size_t)(nblk - first);
    size_t got = 0;
#pragma omp parallel for schedule(dynamic) reduction(+ : got)
    for (size_t k = 0; k < nb; k++) {
        uint64_t a = (first + k) * BLOCK;
        size_t m = s->n - a < BLOCK ? (size_t)(s->n - a) : BLOCK;
        cls_ray *out = buf + k * BLOCK;
        cls_lamp_sample_rays(s->l, 777, first + k, m, out);
        /* each call's rays carry the whole flux: scale the block to its share */
        for (size_t i = 0; i < m; i++) out[i].flux *= (double)m / (double)s->n;
        got += m;
    }
    s->blk += nb;
    *n = got;
    return CLS_OK;
}
static cls_status st_rewind(void *user) {
    ((stream *)user)->blk = 0;
    return CLS_OK;
}

/* ------------------------------------------------------------------ the projected slide */

static void test_projection(cls_ctx *ctx, const cls_lamp *l, uint64_t nrays) {
    geo g = get_geo(l);
    cls_vec3 down = cls_v3(0, 0, -1);
    double mag = g.dw / g.ds, img = 2 * g.hs * mag, side = 1.25 * img;
    enum { N = 64 };
    double *Ex = malloc(N * N * sizeof(double)), *Ec = malloc(N * N * sizeof(double));
    double *ref = malloc(N * N * sizeof(double)), *wrong = malloc(N * N * sizeof(double));
    double *mirror = malloc(N * N * sizeof(double)), *mirror2 = malloc(N * N * sizeof(double));
    if (!Ex || !Ec || !ref || !wrong || !mirror || !mirror2) { CHECK(0); goto out; }
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            double X = -side / 2 + (i + 0.5) * side / N, Y = -side / 2 + (j + 0.5) * side / N;
            /* the real lens inverts: the wall point (X, Y) shows the slide point -(X, Y)/m */
            ref[j * N + i] = cls__projector_slide_transmittance(l, -X / mag, -Y / mag);
            wrong[j * N + i] = cls__projector_slide_transmittance(l, X / mag, Y / mag);
            mirror[j * N + i] = cls__projector_slide_transmittance(l, X / mag, -Y / mag);
            mirror2[j * N + i] = cls__projector_slide_transmittance(l, -X / mag, Y / mag);
        }
    double t0 = now();
#pragma omp parallel for schedule(dynamic)
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            cls_vec3 p = cls_v3(-side / 2 + (i + 0.5) * side / N, -side / 2 + (j + 0.5) * side / N, g.dw);
            Ex[j * N + i] = cls_lamp_illuminance(l, p, down);
        }
    double t_exact = now() - t0;
    double n_exact = ncc(Ex, ref, N * N), n_wrong = ncc(Ex, wrong, N * N), n_mirror = ncc(Ex, mirror, N * N);
    double n_mirror2 = ncc(Ex, mirror2, N * N);
    printf("focus plane z = %g m, %dx%d points over %g m: exact lamp NCC with the inverted slide %.4f "
           "(not inverted %.4f, mirrored in x %.4f, in y %.4f); %.3f s\n",
           g.dw, N, N, side, n_exact, n_wrong, n_mirror, n_mirror2, t_exact);
    CHECK(n_exact >= 0.95);
    /* the other orientations share the big white areas, so they correlate somewhat */
    CHECK(n_wrong < n_exact - 0.3 && n_mirror < n_exact - 0.3 && n_mirror2 < n_exact - 0.3);

    /* the canned light source */
    stream s = {l, nrays, 0};
    cls_ray_source src = {st_read, st_rewind, &s, CLS_LUMINANCE, "lamp:projector", 0};
    cls_resample_opts o;
    cls_resample_opts_default(&o);
    cls_resample_report rep;
    cls_lightfield *lf = NULL;
    t0 = now();
    cls_status st = cls_resample_rays(&lf, ctx, &src, &o, &rep);
    double t_res = now() - t0;
    CHECK_MSG(st == CLS_OK && lf, "resample: %s", cls_ctx_message(ctx));
    if (!lf) goto out;
    printf("canned: %llu rays, res %d,%d,%d,%d, box [%g %g %g]..[%g %g %g], +z st window s [%g, %g] "
           "(tan %.3f .. %.3f), coverage %.5f, flux in %.9g out %.9g lm; %.2f s\n",
           (unsigned long long)rep.rays, rep.nu, rep.nv, rep.ns, rep.nt, lf->box.min.x, lf->box.min.y,
           lf->box.min.z, lf->box.max.x, lf->box.max.y, lf->box.max.z, lf->slab[CLS_FACE_PZ].s0,
           lf->slab[CLS_FACE_PZ].s1, (lf->slab[CLS_FACE_PZ].s0 - lf->slab[CLS_FACE_PZ].u0) / lf->slab[CLS_FACE_PZ].h,
           (lf->slab[CLS_FACE_PZ].s1 - lf->slab[CLS_FACE_PZ].u1) / lf->slab[CLS_FACE_PZ].h, rep.coverage,
           rep.flux_in, rep.flux_out, t_res);
    CHECK_REL(rep.flux_in, cls_lamp_flux(l), 1e-9); /* the rays sum to the flux */
    CHECK_REL(rep.flux_out, cls_lamp_flux(l) * rep.coverage, 1e-6);
    CHECK(rep.coverage > 0.99);
    t0 = now();
#pragma omp parallel for schedule(dynamic)
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            cls_vec3 p = cls_v3(-side / 2 + (i + 0.5) * side / N, -side / 2 + (j + 0.5) * side / N, g.dw);
            Ec[j * N + i] = cls_lf_illuminance(lf, p, down, 2);
        }
    double t_lf = now() - t0;
    double n_canned = ncc(Ec, ref, N * N), n_cwrong = ncc(Ec, wrong, N * N);
    double num = 0, den = 0;
    for (int i = 0; i < N * N; i++) { num += (Ec[i] - Ex[i]) * (Ec[i] - Ex[i]); den += Ex[i] * Ex[i]; }
    printf("canned light source NCC with the inverted slide %.4f (not inverted %.4f), E rel L2 against "
           "the exact lamp %.3f; %.3f s\n",
           n_canned, n_cwrong, sqrt(num / den), t_lf);
    CHECK(n_canned >= 0.9);
    CHECK(n_cwrong < n_canned - 0.3);

    const char *dir = getenv("CLS_DOC_IMAGES");
    if (dir && *dir) {
        char path[4096];
        snprintf(path, sizeof path, "%s/projector.png", dir);
        char cap[512];
        snprintf(cap, sizeof cap,
                 "Illuminance on the wall z = %g mm (the focus distance), seen with +x right and +y up. "
                 "The slide (an F with a square mark) appears magnified x%g and rotated 180 degrees. "
                 "NCC with the slide: exact %.3f, canned %.3f (%.0e rays, --res 16,16,64,64).",
                 1e3 * g.dw, mag, n_exact, n_canned, (double)nrays);
        cls_panel pn[2] = {{"exact lamp", {N, side, g.dw, Ex, "lx"}},
                           {"canned light source", {N, side, g.dw, Ec, "lx"}}};
        st = cls_export_panels_png(ctx, path, pn, 2, 0, cap);
        CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
        printf("wrote %s\n", path);
    }
    cls_lf_free(lf);

    /* sampler against illuminance on the focus plane: bins aligned with the slide pixels'
     * images (E is smooth inside each), cell averages by 3x3 Gauss points */
    {
        enum { NB = 32 };
        double cw = img / NB, area = cw * cw;
        double *bin = calloc(NB * NB, sizeof(double)), *eref = calloc(NB * NB, sizeof(double));
        cls_ray *buf = malloc(65536 * sizeof(cls_ray));
        if (!bin || !eref || !buf) { CHECK(0); free(bin); free(eref); free(buf); goto out; }
        st_rewind(&s);
        double fsum = 0, fout = 0;
        for (;;) {
            size_t n = 0;
            st_read(&s, buf, 65536, &n);
            if (!n) break;
            for (size_t k = 0; k < n; k++) {
                fsum += buf[k].flux;
                double t = (g.dw - buf[k].p.z) / buf[k].d.z;
                double X = buf[k].p.x + t * buf[k].d.x, Y = buf[k].p.y + t * buf[k].d.y;
                int i = (int)floor((X + img / 2) / cw), j = (int)floor((Y + img / 2) / cw);
                if (i < 0 || j < 0 || i >= NB || j >= NB) { fout += buf[k].flux; continue; }
                bin[j * NB + i] += buf[k].flux / area;
            }
        }
        const double gx[3] = {-0.7745966692414834, 0, 0.7745966692414834}, gw[3] = {5.0 / 9, 8.0 / 9, 5.0 / 9};
#pragma omp parallel for schedule(dynamic)
        for (int j = 0; j < NB; j++)
            for (int i = 0; i < NB; i++) {
                double xc = -img / 2 + (i + 0.5) * cw, yc = -img / 2 + (j + 0.5) * cw, e = 0;
                for (int a = 0; a < 3; a++)
                    for (int b = 0; b < 3; b++)
                        e += gw[a] * gw[b] * cls_lamp_illuminance(l, cls_v3(xc + 0.5 * cw * gx[a], yc + 0.5 * cw * gx[b], g.dw), down);
                eref[j * NB + i] = e / 4;
            }
        double num2 = 0, den2 = 0, var = 0, F = cls_lamp_flux(l), Ein = 0;
        for (int i = 0; i < NB * NB; i++) {
            num2 += (bin[i] - eref[i]) * (bin[i] - eref[i]);
            den2 += eref[i] * eref[i];
            double pi_ = eref[i] * area / F;
            var += (F / nrays) * eref[i] / area * (1 - pi_);
            Ein += eref[i] * area;
        }
        double rl2 = sqrt(num2 / den2), noise = sqrt(var / den2);
        printf("sampler on the focus plane (%dx%d cells of the image): rays sum %.9g lm (flux %.9g), "
               "outside the image %.2e lm; E integral over the image %.9g lm; rel L2 %.4f, expected noise "
               "%.4f, ratio %.2f\n",
               NB, NB, fsum, F, fout, Ein, rl2, noise, rl2 / noise);
        CHECK_REL(fsum, F, 1e-9);
        CHECK(fout == 0.0);
        CHECK_REL(Ein, F, 1e-6); /* all the flux lands in the image at the focus plane */
        CHECK(rl2 / noise <= 3.0);
        free(bin);
        free(eref);
        free(buf);
    }
out:
    free(Ex); free(Ec); free(ref); free(wrong); free(mirror); free(mirror2);
}

int main(void) {
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 1;
    cls_lamp *l = NULL;
    cls_status st = cls_lamp_create(&l, ctx, "projector");
    CHECK_MSG(st == CLS_OK && l, "creating projector: %s", cls_ctx_message(ctx));
    if (l) {
        const char *nr = getenv("CLS_PROJECTOR_RAYS");
        uint64_t nrays = nr && *nr ? (uint64_t)strtod(nr, NULL) : 2000000;
        test_basics(l);
        test_intensity(l);
        test_illuminance(l);
        test_projection(ctx, l, nrays);
    }
    cls_lamp_free(l);
    cls_ctx_free(ctx);
    return t_report("test_lamp_projector");
}
