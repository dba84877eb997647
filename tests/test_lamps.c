/* test_lamps: the synthetic lamps are the project's ground truth, so this test checks
 * their numbers against independent computations and prints the measured errors:
 *  - disk: closed forms (on-axis illuminance, flux), closed form vs the tilted-receiver
 *    quadrature, far field;
 *  - parabolic: the intensity against a brute-force aperture integral of the traced
 *    radiance, the integrand of the intensity and of the illuminance line by line against
 *    the traced radiance, integral of I = flux, far field, illuminance against a finer
 *    quadrature and a brute-force aperture integral, the sampler's escape fraction;
 *  - both: rays binned on a receiver plane against the illuminance, within 3x the
 *    Poisson noise.
 * `test_lamps --measure` (or CLS_LAMPS_MEASURE=1) also runs the full measurement behind
 * the stated illuminance error: 64x64 points on the planes 1, 2, 5, 10 box sizes away. */
#include "testutil.h"
#include "cls_core.h"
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

static cls_lamp *make(cls_ctx *ctx, const char *name) {
    cls_lamp *l = NULL;
    cls_status st = cls_lamp_create(&l, ctx, name);
    CHECK_MSG(st == CLS_OK && l, "creating %s: %s", name, cls_ctx_message(ctx));
    return l;
}

static double param(const cls_lamp *l, const char *name) {
    for (size_t i = 0; i < cls_lamp_param_count(l); i++)
        if (strcmp(cls_lamp_param_name(l, i), name) == 0) return cls_lamp_param_value(l, i);
    CHECK_MSG(0, "lamp %s has no parameter %s", cls_lamp_name(l), name);
    return NAN;
}

/* 2 pi int_0^{pi/2} I(gamma) sin(gamma) dgamma by the midpoint rule on `n` steps, at
 * azimuth c_deg (the test's own quadrature, independent of the library's). */
static double flux_from_intensity(const cls_lamp *l, int n, double c_deg) {
    double h = 0.5 * M_PI / n, s = 0.0;
#pragma omp parallel for reduction(+ : s)
    for (int i = 0; i < n; i++) {
        double g = (i + 0.5) * h;
        s += cls_lamp_intensity(l, cls_dir_from_cgamma(c_deg, g * 180.0 / M_PI)) * sin(g);
    }
    return 2.0 * M_PI * s * h;
}

/* ------------------------------------------------------------------ registry */

static void test_registry(cls_ctx *ctx) {
    /* more lamps (projector) may follow; these two come first */
    CHECK(cls_lamp_count() >= 2);
    CHECK(strcmp(cls_lamp_name_at(0), "disk") == 0);
    CHECK(strcmp(cls_lamp_name_at(1), "parabolic") == 0);
    CHECK(cls_lamp_name_at(cls_lamp_count()) == NULL);
    cls_lamp *l = (cls_lamp *)1;
    cls_status st = cls_lamp_create(&l, ctx, "no-such-lamp");
    CHECK(st == CLS_ERR_USAGE);
    CHECK(l == NULL);
    CHECK(cls_ctx_status(ctx) == CLS_ERR_USAGE);
    CHECK(strstr(cls_ctx_message(ctx), "no-such-lamp") != NULL);
    CHECK(strstr(cls_ctx_message(ctx), "disk") != NULL);
    CHECK(strstr(cls_ctx_message(ctx), "parabolic") != NULL);
    printf("unknown lamp: %s\n", cls_ctx_message(ctx));
    cls_ctx_clear(ctx);
    cls_lamp_free(NULL);
    for (size_t i = 0; i < cls_lamp_count(); i++) {
        cls_lamp *m = make(ctx, cls_lamp_name_at(i));
        if (!m) continue;
        CHECK(strcmp(cls_lamp_name(m), cls_lamp_name_at(i)) == 0);
        CHECK(cls_lamp_description(m) && *cls_lamp_description(m));
        CHECK(cls_lamp_quantity(m) == CLS_LUMINANCE);
        CHECK(cls_lamp_flux(m) > 0);
        CHECK(cls_lamp_flux_rel_error(m) <= 1e-3);
        CHECK(cls_lamp_illuminance_rel_error(m) > 0 && cls_lamp_illuminance_rel_error(m) <= 5e-3);
        cls_box b = cls_lamp_box(m);
        CHECK(b.max.x > b.min.x && b.max.y > b.min.y && b.max.z > b.min.z);
        CHECK(cls_lamp_param_name(m, cls_lamp_param_count(m)) == NULL);
        printf("%-10s flux %.9g lm (rel err %.1e), box [%g %g %g]..[%g %g %g], E rel err %.1e\n",
               cls_lamp_name(m), cls_lamp_flux(m), cls_lamp_flux_rel_error(m), b.min.x, b.min.y,
               b.min.z, b.max.x, b.max.y, b.max.z, cls_lamp_illuminance_rel_error(m));
        for (size_t k = 0; k < cls_lamp_param_count(m); k++)
            printf("    %-20s %.9g\n", cls_lamp_param_name(m, k), cls_lamp_param_value(m, k));
        cls_lamp_free(m);
    }
}

/* ------------------------------------------------------------------ shared: binning */

/* Rays of `l` binned on the plane z = top + D (D = `boxes` box sizes) over the square of
 * side 2 D tan 60 + box size, against the cell averages of cls_lamp_illuminance (3x3
 * Gauss points per cell). Checks the relative L2 difference against 3x the Poisson
 * (multinomial) noise expected for that many rays. */
static void binning_check(const cls_lamp *l, size_t nrays, int ncell, double boxes) {
    cls_box b = cls_lamp_box(l);
    double bs = cls_box_size(b), D = boxes * bs, z = b.max.z + D;
    double side = 2.0 * D * tan(M_PI / 3.0) + bs, h = side / ncell, area = h * h;
    size_t nc = (size_t)ncell * (size_t)ncell;
    double *bin = calloc(nc, sizeof *bin), *ref = calloc(nc, sizeof *ref);
    cls_ray *rays = malloc(nrays * sizeof *rays);
    if (!bin || !ref || !rays) { CHECK(0); free(bin); free(ref); free(rays); return; }
    double t0 = now();
    enum { BLOCK = 10000 };
    size_t nblk = (nrays + BLOCK - 1) / BLOCK;
#pragma omp parallel for schedule(dynamic)
    for (size_t k = 0; k < nblk; k++) {
        size_t a = k * BLOCK, m = nrays - a < BLOCK ? nrays - a : BLOCK;
        cls_lamp_sample_rays(l, 12345, k, m, rays + a);
        /* each call's rays carry the whole flux: scale the block to its share */
        for (size_t i = a; i < a + m; i++) rays[i].flux *= (double)m / (double)nrays;
    }
    double tsample = now() - t0, fsum = 0.0;
    for (size_t i = 0; i < nrays; i++) {
        fsum += rays[i].flux;
        cls_ray r = rays[i];
        if (!(r.d.z > 0)) continue;
        double t = (z - r.p.z) / r.d.z;
        double x = r.p.x + t * r.d.x, y = r.p.y + t * r.d.y;
        int ix = (int)floor((x + 0.5 * side) / h), iy = (int)floor((y + 0.5 * side) / h);
        if (ix < 0 || iy < 0 || ix >= ncell || iy >= ncell) continue;
        bin[(size_t)iy * ncell + ix] += r.flux;
    }
    CHECK_REL(fsum, cls_lamp_flux(l), 1e-9);
    const double gx[3] = {-0.7745966692414834, 0.0, 0.7745966692414834};
    const double gw[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
    t0 = now();
#pragma omp parallel for schedule(dynamic, 4)
    for (int c = 0; c < ncell * ncell; c++) {
        int ix = c % ncell, iy = c / ncell;
        double cx = -0.5 * side + (ix + 0.5) * h, cy = -0.5 * side + (iy + 0.5) * h, s = 0.0;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                s += gw[i] * gw[j] *
                     cls_lamp_illuminance(l, cls_v3(cx + 0.5 * h * gx[i], cy + 0.5 * h * gx[j], z),
                                          cls_v3(0, 0, -1));
        ref[c] = s / 4.0;
    }
    double tref = now() - t0;
    double num = 0.0, den = 0.0, var = 0.0, per = cls_lamp_flux(l) / (double)nrays;
    for (size_t c = 0; c < nc; c++) {
        double e = bin[c] / area, d = e - ref[c];
        double p = ref[c] * area / cls_lamp_flux(l);
        num += d * d;
        den += ref[c] * ref[c];
        var += per * ref[c] / area * (1.0 - p);
    }
    double rel = sqrt(num / den), noise = sqrt(var / den);
    printf("%-10s %zu rays on z = top + %g box (%dx%d cells): rel L2 %.4f, Poisson noise %.4f "
           "(ratio %.2f)  [sampling %.2f s, reference %.2f s]\n",
           cls_lamp_name(l), nrays, boxes, ncell, ncell, rel, noise, rel / noise, tsample, tref);
    CHECK_MSG(rel <= 3.0 * noise, "%s: binned rays vs illuminance rel L2 %.4g > 3 x noise %.4g",
              cls_lamp_name(l), rel, noise);
    free(bin);
    free(ref);
    free(rays);
}

/* ------------------------------------------------------------------ disk */

static void test_disk(cls_ctx *ctx) {
    cls_lamp *l = make(ctx, "disk");
    if (!l) return;
    double r = param(l, "radius_m"), L = param(l, "luminance_cd_per_m2");
    CHECK(r == 0.05 && L == 10000.0);
    cls_box b = cls_lamp_box(l);
    CHECK_NEAR(b.min.x, -r, 1e-15);
    CHECK_NEAR(b.max.y, r, 1e-15);
    CHECK_NEAR(b.min.z, -0.001, 1e-15);
    CHECK_NEAR(b.max.z, 0.001, 1e-15);
    CHECK_REL(cls_lamp_flux(l), M_PI * L * M_PI * r * r, 1e-15);
    CHECK(cls_lamp_flux_rel_error(l) == 0.0);
    cls_vec3 down = cls_v3(0, 0, -1);

    /* on-axis closed form */
    double worst = 0.0;
    const double ds[] = {0.0015, 0.01, 0.05, 0.1, 0.5, 5.0, 100.0, 1e4};
    for (size_t i = 0; i < sizeof ds / sizeof ds[0]; i++) {
        double E = cls_lamp_illuminance(l, cls_v3(0, 0, ds[i]), down);
        double ref = M_PI * L * r * r / (r * r + ds[i] * ds[i]);
        worst = fmax(worst, fabs(E - ref) / ref);
        CHECK_REL(E, ref, 1e-13);
    }
    printf("disk: on-axis E vs pi L r^2/(r^2+d^2): max rel err %.2e\n", worst);

    /* off-axis closed form vs the general-normal quadrature */
    worst = 0.0;
    const double rhos[] = {0.0, 0.02, 0.049, 0.05, 0.051, 0.1, 0.3, 2.0};
    const double zs[] = {0.0015, 0.01, 0.05, 0.2, 1.0, 20.0};
    double tq = now();
    int nq = 0;
    for (size_t i = 0; i < sizeof rhos / sizeof rhos[0]; i++)
        for (size_t j = 0; j < sizeof zs / sizeof zs[0]; j++) {
            double c = cos(0.3 + i), s = sin(0.3 + i);
            cls_vec3 p = cls_v3(rhos[i] * c, rhos[i] * s, zs[j]);
            double E = cls_lamp_illuminance(l, p, down);
            double Eq = cls__disk_illuminance_quadrature(l, p, down);
            nq++;
            worst = fmax(worst, fabs(E - Eq) / E);
            CHECK_MSG(fabs(E - Eq) <= 1e-6 * E, "rho %g z %g: closed %.12g quadrature %.12g", rhos[i],
                      zs[j], E, Eq);
        }
    tq = now() - tq;
    printf("disk: off-axis closed form vs quadrature: max rel diff %.2e (%.3f ms per quadrature)\n",
           worst, 1e3 * tq / nq);
    CHECK(worst <= cls_lamp_illuminance_rel_error(l));

    /* tilted receivers. Where the horizon misses the disk, E is linear in the (unnormalised)
     * normal; where it cuts the disk, an independent quadrature: Gauss-Legendre on chords
     * of the visible circular segment, parallel to the horizon line. */
    {
        cls_vec3 p = cls_v3(0.08, 0.03, 0.3);
        cls_vec3 n1 = cls_v3_norm(cls_v3(0.2, 0.1, -1)), n2 = cls_v3_norm(cls_v3(-0.1, 0.3, -1));
        cls_vec3 n12 = cls_v3_add(n1, n2);
        double E1 = cls_lamp_illuminance(l, p, n1), E2 = cls_lamp_illuminance(l, p, n2);
        double E12 = cls_lamp_illuminance(l, p, cls_v3_norm(n12)) * cls_v3_len(n12);
        printf("disk: tilted receivers, linearity in n: rel %.1e\n", (E12 - E1 - E2) / (E1 + E2));
        CHECK_REL(E12, E1 + E2, 1e-12);

        const double cases[][6] = {{0.03, -0.01, 0.02, 0.8, 0.3, -0.4}, {0.0, 0.0, 0.01, 1.0, 0.0, -0.2},
                                   {0.2, 0.1, 0.05, -0.7, -0.2, -0.3}, {-0.04, 0.02, 0.003, 0.1, -1.0, -0.05}};
        double worst = 0.0;
        for (int c = 0; c < 4; c++) {
            cls_vec3 pc = cls_v3(cases[c][0], cases[c][1], cases[c][2]);
            cls_vec3 n = cls_v3_norm(cls_v3(cases[c][3], cases[c][4], cases[c][5]));
            double Eq = cls_lamp_illuminance(l, pc, n);
            double nh = hypot(n.x, n.y), ex = n.x / nh, ey = n.y / nh, cc = cls_v3_dot(n, pc) / nh;
            /* visible: ex x + ey y > cc; chords t = const, t in [max(cc, -r), r], t = r sin th */
            double th0 = asin(fmax(-1.0, fmin(1.0, cc / r))), s = 0.0;
            enum { NG = 200 };
            double gx[NG], gw[NG];
            cls__gauss_legendre(NG, gx, gw);
            for (int i = 0; i < NG; i++) {
                double th = th0 + (0.5 * M_PI - th0) * 0.5 * (gx[i] + 1), jt = (0.5 * M_PI - th0) * 0.5 * gw[i];
                double t = r * sin(th), dt = r * cos(th) * jt, hs = sqrt(fmax(0, r * r - t * t)), row = 0.0;
                for (int j = 0; j < NG; j++) {
                    double sv = hs * gx[j];
                    cls_vec3 y = cls_v3(t * ex - sv * ey, t * ey + sv * ex, 0);
                    cls_vec3 d = cls_v3_sub(y, pc);
                    double dd = cls_v3_len(d), cr = cls_v3_dot(n, d) / dd;
                    if (cr > 0) row += gw[j] * hs * L * cr * (pc.z / dd) / (dd * dd);
                }
                s += row * dt;
            }
            worst = fmax(worst, fabs(Eq - s) / s);
            printf("disk: horizon-clipped receiver %d: quadrature %.12g, chord Gauss-Legendre %.12g "
                   "(rel %+.1e)\n", c, Eq, s, (Eq - s) / s);
        }
        CHECK(worst <= cls_lamp_illuminance_rel_error(l));
        /* nothing behind the disk, nothing on a receiver facing away */
        CHECK(cls_lamp_illuminance(l, cls_v3(0, 0, -0.5), cls_v3(0, 0, 1)) == 0.0);
        CHECK(cls_lamp_illuminance(l, cls_v3(0, 0, 0.5), cls_v3(0, 0, 1)) == 0.0);
    }

    /* integral of I = flux, far field */
    double Fi = flux_from_intensity(l, 20000, 0.0);
    printf("disk: integral of I over the sphere %.9g vs flux %.9g (rel %.1e)\n", Fi, cls_lamp_flux(l),
           (Fi - cls_lamp_flux(l)) / cls_lamp_flux(l));
    CHECK_REL(Fi, cls_lamp_flux(l), 1e-6);
    CHECK(cls_lamp_intensity(l, cls_v3(0.3, 0, -0.5)) == 0.0);
    double dfar = 100.0 * cls_box_size(b);
    for (int k = 0; k < 2; k++) {
        double g = k ? 20.0 : 0.0;
        cls_vec3 w = cls_dir_from_cgamma(40.0, g), p = cls_v3_scale(w, dfar);
        double I = cls_lamp_intensity(l, w);
        double Eplane = cls_lamp_illuminance(l, p, down), Efacing = cls_lamp_illuminance(l, p, cls_v3_scale(w, -1));
        double Epl = I * w.z / (dfar * dfar), Efa = I / (dfar * dfar);
        printf("disk: far field at %g m, gamma %g: E plane %.6g vs I cos/d^2 %.6g (rel %.1e); "
               "E facing %.6g vs I/d^2 %.6g (rel %.1e)\n", dfar, g, Eplane, Epl, (Eplane - Epl) / Epl,
               Efacing, Efa, (Efacing - Efa) / Efa);
        CHECK_REL(Eplane, Epl, 0.01);
        CHECK_REL(Efacing, Efa, 0.01);
    }

    /* radiance */
    CHECK(cls_lamp_radiance(l, cls_v3(0.01, 0.02, 0.3), cls_v3_norm(cls_v3(0.1, 0, 1))) == L);
    CHECK(cls_lamp_radiance(l, cls_v3(0.01, 0.02, 0.0), cls_v3_norm(cls_v3(0.1, 0, -1))) == 0.0);
    CHECK(cls_lamp_radiance(l, cls_v3(0.2, 0.0, 0.1), cls_v3(0, 0, 1)) == 0.0);
    {   /* I(w) = cos * integral over the disk plane of L(y, w) */
        cls_vec3 w = cls_dir_from_cgamma(70, 35);
        int N = 1000;
        double h = 2.2 * r / N, s = 0.0;
#pragma omp parallel for reduction(+ : s)
        for (int i = 0; i < N; i++)
            for (int j = 0; j < N; j++)
                s += cls_lamp_radiance(l, cls_v3(-1.1 * r + (i + 0.5) * h, -1.1 * r + (j + 0.5) * h, 0.0), w);
        double Ib = s * h * h * w.z, I = cls_lamp_intensity(l, w);
        printf("disk: I(gamma 35) %.6g vs aperture integral of the radiance %.6g (rel %.1e)\n", I, Ib,
               (Ib - I) / I);
        CHECK_REL(Ib, I, 1e-3);
    }

    /* sampler */
    {
        enum { NS = 1000 };
        cls_ray rays[NS], again[NS];
        cls_lamp_sample_rays(l, 7, 3, NS, rays);
        cls_lamp_sample_rays(l, 7, 3, NS, again);
        CHECK(memcmp(rays, again, sizeof rays) == 0);
        cls_lamp_sample_rays(l, 7, 4, NS, again);
        CHECK(memcmp(rays, again, sizeof rays) != 0);
        double fs = 0.0, mz = 0.0;
        int bad = 0;
        for (int i = 0; i < NS; i++) {
            fs += rays[i].flux;
            mz += rays[i].d.z;
            if (rays[i].p.z != 0.0 || hypot(rays[i].p.x, rays[i].p.y) > r || !(rays[i].d.z > 0) ||
                fabs(cls_v3_len(rays[i].d) - 1.0) > 1e-12)
                bad++;
        }
        CHECK(bad == 0);
        CHECK_REL(fs, cls_lamp_flux(l), 1e-12);
        CHECK_NEAR(mz / NS, 2.0 / 3.0, 0.03); /* cosine-weighted: E[cos] = 2/3 */
    }
    binning_check(l, 200000, 32, 2.0);
    cls_lamp_free(l);
}

/* ------------------------------------------------------------------ parabolic */

/* brute-force illuminance: midpoint grid over the aperture of the traced radiance */
static double brute_E(const cls_lamp *l, cls_vec3 p, cls_vec3 n, int N) {
    double R = param(l, "aperture_radius_m"), zr = param(l, "rim_z_m"), h = 2 * R / N, s = 0.0;
#pragma omp parallel for reduction(+ : s)
    for (int i = 0; i < N; i++)
        for (int j = 0; j < N; j++) {
            double x = -R + (i + 0.5) * h, y = -R + (j + 0.5) * h;
            if (x * x + y * y > R * R) continue;
            cls_vec3 yv = cls_v3(x, y, zr), d = cls_v3_sub(p, yv);
            double dd = cls_v3_len(d);
            cls_vec3 w = cls_v3_scale(d, 1.0 / dd);
            double cr = -cls_v3_dot(n, w);
            if (cr > 0) s += cls_lamp_radiance(l, yv, w) * w.z * cr / (dd * dd);
        }
    return s * h * h;
}

/* The four receiver planes of docs/ARCHITECTURE.md §8: relative L2 of the public illuminance
 * against the fine quadrature (level 1) on n x n points, and the time per call. */
static double plane_errors(const cls_lamp *l, int n, int print) {
    cls_box b = cls_lamp_box(l);
    double bs = cls_box_size(b), worst = 0.0;
    const double Ds[4] = {1, 2, 5, 10};
    double *E0 = malloc(sizeof(double) * n * n), *E1 = malloc(sizeof(double) * n * n);
    if (!E0 || !E1) { free(E0); free(E1); CHECK(0); return 1; }
    for (int k = 0; k < 4; k++) {
        double D = Ds[k] * bs, side = 2 * D * tan(M_PI / 3) + bs, z = b.max.z + D;
        double t0 = now();
        for (int i = 0; i < n * n; i++) {
            cls_vec3 p = cls_v3(-side / 2 + (i % n + 0.5) * side / n, -side / 2 + (i / n + 0.5) * side / n, z);
            E0[i] = cls_lamp_illuminance(l, p, cls_v3(0, 0, -1));
        }
        double t1 = now();
#pragma omp parallel for schedule(dynamic, 8)
        for (int i = 0; i < n * n; i++) {
            cls_vec3 p = cls_v3(-side / 2 + (i % n + 0.5) * side / n, -side / 2 + (i / n + 0.5) * side / n, z);
            E1[i] = cls__parabolic_illuminance_level(l, p, cls_v3(0, 0, -1), 1);
        }
        double num = 0, den = 0, mx = 0;
        for (int i = 0; i < n * n; i++) {
            double d = E0[i] - E1[i];
            num += d * d;
            den += E1[i] * E1[i];
            if (E1[i] > 0) mx = fmax(mx, fabs(d) / E1[i]);
        }
        double rel = sqrt(num / den);
        worst = fmax(worst, rel);
        if (print)
            printf("parabolic: plane z = z_rim + %2g box (%dx%d, side %.3f m): E rel L2 vs fine %.2e, "
                   "max pointwise %.2e, %.4f ms per call (single thread)\n",
                   Ds[k], n, n, side, rel, mx, 1e3 * (t1 - t0) / (n * n));
    }
    free(E0);
    free(E1);
    return worst;
}

static void test_parabolic(cls_ctx *ctx, int measure) {
    double tc = now();
    cls_lamp *l = make(ctx, "parabolic");
    tc = now() - tc;
    if (!l) return;
    double f = param(l, "focal_length_m"), R = param(l, "aperture_radius_m");
    double a = param(l, "emitter_radius_m"), Ls = param(l, "emitter_luminance_cd_per_m2");
    double rho = param(l, "reflectance"), zr = param(l, "rim_z_m"), zv = param(l, "vertex_z_m");
    CHECK(f == 0.015 && R == 0.040 && a == 0.003 && rho == 0.9);
    CHECK_NEAR(zr, R * R / (4 * f) - f, 1e-15);
    CHECK_NEAR(zr, 0.011666666666666667, 1e-12);
    CHECK(zv == -f);
    CHECK_REL(Ls, 1000.0 / (4 * M_PI * M_PI * a * a), 1e-14);
    CHECK_REL(cls__parabolic_emitter_flux(l), M_PI * Ls * 4 * M_PI * a * a, 1e-14);
    cls_box b = cls_lamp_box(l);
    CHECK(b.min.x == -R && b.max.x == R && b.min.y == -R && b.max.y == R);
    CHECK(b.min.z == zv && b.max.z == zr);

    /* flux */
    double Fc, Ff, F = cls_lamp_flux(l);
    cls__parabolic_flux_two(l, &Fc, &Ff);
    printf("parabolic: created in %.1f ms; flux %.12g lm (coarse %.12g, rel diff %.1e; stated %.1e); "
           "%.4f of the emitter's %g lm\n", 1e3 * tc, F, Fc, fabs(Fc - Ff) / Ff,
           cls_lamp_flux_rel_error(l), F / cls__parabolic_emitter_flux(l), cls__parabolic_emitter_flux(l));
    CHECK(tc < 0.5);
    CHECK(F == Ff);
    CHECK(fabs(Fc - Ff) / Ff <= cls_lamp_flux_rel_error(l));
    CHECK(cls_lamp_flux_rel_error(l) <= 1e-3);
    /* the direct part alone has a closed form: the view factor from a sphere to a coaxial
     * disk of radius R at height z_rim, F = (1 - 1/sqrt(1 + (R/z_rim)^2)) / 2 */
    {
        double Fd, vf = 0.5 * (1.0 - 1.0 / sqrt(1.0 + (R / zr) * (R / zr)));
        cls__parabolic_flux_direct(l, &Fd);
        double want = vf * cls__parabolic_emitter_flux(l);
        printf("parabolic: direct flux %.12g lm vs sphere-to-disk view factor %.12g lm (rel %.1e); "
               "reflected %.6f lm, re-absorbed by the emitter %.6f lm\n", Fd, want, (Fd - want) / want,
               F - Fd, rho * (cls__parabolic_emitter_flux(l) - Fd) - (F - Fd));
        CHECK_REL(Fd, want, 1e-10);
    }

    /* integral of I over the sphere, at two azimuths; I is rotationally symmetric */
    double Fi = flux_from_intensity(l, 18000, 0.0), Fi2 = flux_from_intensity(l, 18000, 123.0);
    printf("parabolic: integral of I over the sphere %.9g (C 0) %.9g (C 123) vs flux %.9g (rel %.1e)\n",
           Fi, Fi2, F, (Fi - F) / F);
    CHECK_REL(Fi, F, 3e-3);
    CHECK_REL(Fi, F, 1e-5);
    CHECK_REL(Fi2, Fi, 1e-12);
    double Imax = cls_lamp_intensity(l, cls_v3(0, 0, 1));
    CHECK_REL(Imax, Ls * M_PI * (a * a + rho * (R * R - a * a)), 1e-12);
    CHECK(cls_lamp_intensity(l, cls_v3(0.2, 0.1, -1)) == 0.0);
    /* beyond gamma_max only the emitter seen through the aperture: pi a^2 Ls unclipped */
    CHECK_REL(cls_lamp_intensity(l, cls_dir_from_cgamma(10, 30)), M_PI * a * a * Ls, 1e-12);

    /* cost over the 5 x 5 degree grid */
    {
        double t0 = now(), s = 0.0;
        int nc = 0;
        for (int c = 0; c < 360; c += 5)
            for (int g = 0; g <= 180; g += 5) {
                s += cls_lamp_intensity(l, cls_dir_from_cgamma(c, g));
                nc++;
            }
        double ms = 1e3 * (now() - t0) / nc;
        printf("parabolic: intensity %.4f ms per call over the 5x5 degree grid (%d calls, sum %.6g)\n",
               ms, nc, s);
        CHECK(ms < 2.0);
    }

    /* intensity vs a brute-force aperture integral of the traced radiance; the intensity's
     * integrand line by line vs the traced radiance */
    {
        const double gs[] = {0, 2, 4, 4.5, 6, 8, 10, 11, 11.3, 30, 60, 72, 76};
        double worst = 0.0;
        long mism = 0, lines = 0;
        for (size_t k = 0; k < sizeof gs / sizeof gs[0]; k++) {
            cls_vec3 w = cls_dir_from_cgamma(17.0 + 11 * k, gs[k]);
            int N = 1200;
            double h = 2 * R / N, s = 0.0;
            long mm = 0, nl = 0;
#pragma omp parallel for reduction(+ : s, mm, nl)
            for (int i = 0; i < N; i++)
                for (int j = 0; j < N; j++) {
                    double x = -R + (i + 0.5) * h, y = -R + (j + 0.5) * h;
                    if (x * x + y * y > R * R) continue;
                    cls_vec3 yv = cls_v3(x, y, zr);
                    double Lr = cls_lamp_radiance(l, yv, w);
                    if (Lr != cls__parabolic_intensity_integrand(l, yv, w)) mm++;
                    nl++;
                    s += Lr;
                }
            double Ib = s * h * h * w.z, I = cls_lamp_intensity(l, w);
            double rel = (Ib - I) / I;
            printf("parabolic: I(gamma %4.1f) = %10.4f cd, aperture integral of the radiance %10.4f "
                   "(rel %+.1e)\n", gs[k], I, Ib, rel);
            if (I > 0.01 * Imax) {
                worst = fmax(worst, fabs(rel));
                CHECK_MSG(fabs(rel) <= 3e-3, "gamma %g: I %g vs brute %g", gs[k], I, Ib);
            } else {
                CHECK_MSG(fabs(rel) <= 1e-2, "gamma %g: I %g vs brute %g", gs[k], I, Ib);
            }
            mism += mm;
            lines += nl;
        }
        printf("parabolic: intensity vs brute force: max rel %.1e where I > 1%% of max; the intensity "
               "integrand differs from the traced radiance on %ld of %ld lines\n", worst, mism, lines);
        CHECK(mism <= lines / 100000);
    }
    /* random lines, any direction, through the box: integrand == radiance */
    {
        cls_rng rng;
        cls_rng_seed(&rng, 99);
        long mism = 0, nonzero = 0, refl = 0;
        const int NL = 200000;
        for (int i = 0; i < NL; i++) {
            double gmax = cls__parabolic_gamma_max(l);
            double g = (i % 2) ? acos(1 - (1 - cos(1.3 * gmax)) * cls_rng_uniform(&rng))
                               : acos(cls_rng_uniform(&rng));
            cls_vec3 w = cls_dir_from_cgamma(360 * cls_rng_uniform(&rng), g * 180 / M_PI);
            double rr = R * sqrt(cls_rng_uniform(&rng)), ph = 2 * M_PI * cls_rng_uniform(&rng);
            cls_vec3 y = cls_v3(rr * cos(ph), rr * sin(ph), zr);
            cls_vec3 x = cls_v3_add(y, cls_v3_scale(w, 0.3 * (cls_rng_uniform(&rng) - 0.5)));
            double Lr = cls_lamp_radiance(l, x, w), Li = cls__parabolic_intensity_integrand(l, x, w);
            if (Lr != Li) mism++;
            if (Lr > 0) nonzero++;
            if (Lr > 0 && Lr < Ls) refl++;
        }
        printf("parabolic: %d random lines: %ld lit (%ld reflected), %ld where the intensity "
               "integrand differs from the traced radiance\n", NL, nonzero, refl, mism);
        CHECK(mism <= 2);
        CHECK(refl > NL / 10);
        /* lines that miss the box or arrive on the black outside */
        CHECK(cls_lamp_radiance(l, cls_v3(1, 1, 1), cls_v3(0, 0, 1)) == 0.0);
        CHECK(cls_lamp_radiance(l, cls_v3(0, 0, -0.1), cls_v3(0, 0, -1)) == 0.0);
        CHECK(cls_lamp_radiance(l, cls_v3(0.035, 0, 0.0), cls_v3_norm(cls_v3(1, 0, 0.2))) == 0.0);
        CHECK(cls_lamp_radiance(l, cls_v3(0, 0, 0.1), cls_v3(0, 0, 1)) == Ls);
        CHECK_REL(cls_lamp_radiance(l, cls_v3(0.02, 0.01, 0.1), cls_v3(0, 0, 1)), rho * Ls, 1e-15);
    }

    /* illuminance: brute force at a few points, integrand == radiance, far field */
    cls_vec3 down = cls_v3(0, 0, -1);
    {
        /* x, y, z - z_rim, receiver normal; the last ones: the rim clips the emitter (direct
         * light by quadrature), and tilted receivers (the frame rotation of n) */
        const double pts[][6] = {{0, 0, 0.08, 0, 0, -1},          {0.01, 0.005, 0.08, 0, 0, -1},
                                 {0.03, 0, 0.08, 0, 0, -1},       {0.06, 0.02, 0.08, 0, 0, -1},
                                 {0.0, 0.1, 0.16, 0, 0, -1},      {0.1, 0.05, 0.8, 0, 0, -1},
                                 {0.27, 0.12, 0.08, 0, 0, -1},    {-0.05, 0.32, 0.08, 0, 0, -1},
                                 {0.01, 0.02, 0.1, -0.3, 0.5, -1}, {-0.02, 0.01, 0.05, 0.6, 0.4, -0.3},
                                 {0.2, -0.1, 0.1, -0.8, 0.3, -0.5}};
        double worst = 0.0;
        for (size_t k = 0; k < sizeof pts / sizeof pts[0]; k++) {
            cls_vec3 p = cls_v3(pts[k][0], pts[k][1], zr + pts[k][2]);
            cls_vec3 nn = cls_v3_norm(cls_v3(pts[k][3], pts[k][4], pts[k][5]));
            double E = cls_lamp_illuminance(l, p, nn), Eb = brute_E(l, p, nn, 2400);
            printf("parabolic: E(%.3f, %.3f, z_rim + %.2f; n %.2f %.2f %.2f) = %.7g lx, aperture "
                   "integral of the radiance %.7g (rel %+.1e)\n", p.x, p.y, pts[k][2], nn.x, nn.y, nn.z,
                   E, Eb, (Eb - E) / E);
            worst = fmax(worst, fabs(Eb - E) / E);
            CHECK_REL(Eb, E, 1e-3);
        }
        cls_rng rng;
        cls_rng_seed(&rng, 5);
        long mism = 0, lit = 0;
        const int NL = 100000;
        for (int i = 0; i < NL; i++) {
            cls_vec3 p = cls_v3(0.3 * (cls_rng_uniform(&rng) - 0.5), 0.3 * (cls_rng_uniform(&rng) - 0.5),
                                zr + 0.02 + 0.8 * cls_rng_uniform(&rng));
            double rr = R * sqrt(cls_rng_uniform(&rng)), ph = 2 * M_PI * cls_rng_uniform(&rng);
            cls_vec3 y = cls_v3(rr * cos(ph), rr * sin(ph), zr);
            double Li = cls__parabolic_illuminance_integrand(l, p, y);
            double Lr = cls_lamp_radiance(l, y, cls_v3_norm(cls_v3_sub(p, y)));
            if (Li != Lr) mism++;
            if (Lr > 0) lit++;
        }
        printf("parabolic: %d lines aperture -> receiver: %ld lit, %ld where the illuminance "
               "integrand differs from the traced radiance\n", NL, lit, mism);
        CHECK(mism <= 2);
        CHECK(cls_lamp_illuminance(l, cls_v3(0, 0, zr - 0.001), down) == 0.0);

        double dfar = 100.0 * cls_box_size(b);
        for (int k = 0; k < 2; k++) {
            double g = k ? 20.0 : 0.0;
            cls_vec3 w = cls_dir_from_cgamma(40.0, g), p = cls_v3_scale(w, dfar);
            double I = cls_lamp_intensity(l, w);
            double Ep = cls_lamp_illuminance(l, p, down), Ef = cls_lamp_illuminance(l, p, cls_v3_scale(w, -1));
            double Epl = I * w.z / (dfar * dfar), Efa = I / (dfar * dfar);
            printf("parabolic: far field at %g m, gamma %g: E plane %.6g vs I cos/d^2 %.6g (rel %+.1e); "
                   "E facing %.6g vs I/d^2 %.6g (rel %+.1e)\n", dfar, g, Ep, Epl, (Ep - Epl) / Epl, Ef, Efa,
                   (Ef - Efa) / Efa);
            CHECK_REL(Ep, Epl, 0.01);
            CHECK_REL(Ef, Efa, 0.01);
        }
    }
    /* illuminance against the fine quadrature on the receiver planes */
    {
        int n = measure ? 64 : 16;
        double worst = plane_errors(l, n, 1);
        printf("parabolic: worst plane rel L2 (%dx%d) %.2e, stated bound %.1e\n", n, n, worst,
               cls_lamp_illuminance_rel_error(l));
        CHECK(worst <= cls_lamp_illuminance_rel_error(l));
        /* cost of the worst points: on the axis, near field */
        double t0 = now(), s = 0.0;
        for (int i = 0; i < 200; i++)
            s += cls_lamp_illuminance(l, cls_v3(0.0005 * (i % 20), 0.0003 * (i / 20), zr + 0.08), down);
        printf("parabolic: %.3f ms per call at the brightest points (on the axis, 1 box away)\n",
               1e3 * (now() - t0) / 200);
        CHECK(s > 0);
    }

    /* sampler: reproducible, flux, where rays start, escape fraction */
    {
        enum { NS = 2000 };
        static cls_ray rays[NS], again[NS];
        cls_lamp_sample_rays(l, 11, 2, NS, rays);
        cls_lamp_sample_rays(l, 11, 2, NS, again);
        CHECK(memcmp(rays, again, sizeof rays) == 0);
        double fs = 0.0;
        int bad = 0, on_emitter = 0;
        for (int i = 0; i < NS; i++) {
            cls_ray r = rays[i];
            fs += r.flux;
            double rp = cls_v3_len(r.p);
            double onpar = r.p.z - ((r.p.x * r.p.x + r.p.y * r.p.y) / (4 * f) - f);
            if (fabs(rp - a) < 1e-12) on_emitter++;
            else if (fabs(onpar) > 1e-12) bad++;
            double t = (zr - r.p.z) / r.d.z;
            if (!(r.d.z > 0) || hypot(r.p.x + t * r.d.x, r.p.y + t * r.d.y) > R * (1 + 1e-12) ||
                fabs(cls_v3_len(r.d) - 1) > 1e-12)
                bad++;
        }
        CHECK(bad == 0);
        CHECK(on_emitter > NS / 5 && on_emitter < NS / 2);
        CHECK_REL(fs, F, 1e-12);

        size_t n = 2000000;
        cls_ray *buf = malloc(n * sizeof *buf);
        uint64_t started = 0;
        if (buf) {
            enum { NB = 8 };
            uint64_t st[NB];
#pragma omp parallel for
            for (int k = 0; k < NB; k++) {
                cls_rng rng;
                cls_rng_stream(&rng, 2024, (uint64_t)k);
                cls__parabolic_sample_counted(l, &rng, n / NB, buf + k * (n / NB), &st[k]);
            }
            for (int k = 0; k < NB; k++) started += st[k];
            double frac = (double)n / (double)started, want = F / cls__parabolic_emitter_flux(l);
            double sig = sqrt(want * (1 - want) / (double)started);
            printf("parabolic: sampler escape fraction %.5f vs flux / emitter flux %.5f "
                   "(%.2f sigma, sigma %.1e)\n", frac, want, (frac - want) / sig, sig);
            CHECK(fabs(frac - want) <= 4 * sig);
            free(buf);
        }
    }
    binning_check(l, 200000, 32, 2.0);
    cls_lamp_free(l);
}

int main(int argc, char **argv) {
    int measure = (argc > 1 && strcmp(argv[1], "--measure") == 0) ||
                  (getenv("CLS_LAMPS_MEASURE") && *getenv("CLS_LAMPS_MEASURE") == '1');
    double t0 = now();
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 1;
#ifdef _OPENMP
    printf("test_lamps: %d OpenMP threads%s\n", omp_get_max_threads(), measure ? ", --measure" : "");
#endif
    test_registry(ctx);
    test_disk(ctx);
    test_parabolic(ctx, measure);
    cls_ctx_free(ctx);
    printf("test_lamps: %.1f s\n", now() - t0);
    return t_report("test_lamps");
}
