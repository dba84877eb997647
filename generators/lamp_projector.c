/* The `projector` lamp (the slide projector of Heidrich et al. 1998): a one-sided
 * Lambertian disk source, a slide just in front of it in an opaque mask, and an ideal thin
 * lens that images the slide onto a wall at the focus distance. docs/LAMPS.md derives what
 * follows.
 *
 * Frame: lens plane z = 0 (aperture disk of radius R, opaque housing around it), slide
 * square |x|, |y| <= hs at z = -ds, source disk of radius a at z = -ds - gap, facing +z.
 * The slide carries an embedded 32x32 image (transmittance 0.9 white, 0.05 black; 0
 * outside it, the mask). The lens is the ideal thin lens of ray tracers, written in ray
 * tangents t = (w_x, w_y) / w_z: a ray through lens point q leaves with
 * t_out = t_in - q / f, 1/f = 1/ds + 1/dw, so every ray from slide point y meets the plane
 * z = dw at -(dw/ds) y: the image is magnified by dw/ds and rotated 180 degrees about the
 * axis (a real lens inverts; it does not mirror). Radiance is conserved along the ray.
 *
 * Three facts make the exact quantities cheap:
 *  1. Tracing back the line (q, t_out): the slide point is y = -(ds/dw) q - ds t_out, an
 *     affine map of q with scalar factor, so in q the slide's pixels stay axis-aligned
 *     squares.
 *  2. The source is large enough that every line through the slide and the lens meets it
 *     (checked at creation), so L = Ls T(y) on the lens and 0 elsewhere.
 *  3. In (q, y) coordinates the etendue is cos^4(theta_out) d^2q d^2y / ds^2, and the lens
 *     integral of cos^4 for fixed y is the disk-to-point configuration factor, closed
 *     form. */
#include "lamp_internal.h"

#include <stdlib.h>
#include <string.h>

#define PJ_N 32     /* slide pixels per side */
#define PJ_BLOCK 4  /* pixels per pattern block */
#define PJ_GL_MAX 32

/* The slide pattern: 8 x 8 blocks of 4 x 4 pixels. Row 0 is the top (+y) of the slide,
 * column 0 its -x side, as drawn with +x right and +y up. A bold "F" with a square mark:
 * neither a mirror nor a rotation maps it onto itself, so orientation is testable. */
static const char *const pj_pattern[PJ_N / PJ_BLOCK] = {
    "########",
    "########",
    "##......",
    "##......",
    "#####...",
    "#####...",
    "##....##",
    "##....##",
};

typedef struct projector {
    double R;     /* lens aperture radius (m) */
    double ds;    /* lens to slide (m) */
    double dw;    /* lens to wall, the focus distance (m) */
    double f;     /* focal length (m) */
    double hs;    /* slide half-size (m) */
    double gap;   /* slide to source (m) */
    double a;     /* source radius (m) */
    double Ls;    /* source luminance (cd/m^2) */
    double tw, tb; /* transmittance of white and black pixels */
    double pw;    /* pixel width (m) */
    double T[PJ_N * PJ_N]; /* transmittance of pixel (i, j): i along +x, j along +y, T[j*N+i] */
    double tmax;
    int nxe, nye;             /* slide x and y coordinates where T changes (mask included) */
    double xe[PJ_N + 1], ye[PJ_N + 1];
    int ngl[2];               /* Gauss-Legendre order of the illuminance, level 0 / 1 */
    double glx[2][PJ_GL_MAX], glw[2][PJ_GL_MAX];
} projector;

/* Transmittance at slide point (x, y); 0 outside the slide (the mask). */
static inline double slide_T(const projector *P, double x, double y) {
    if (!(fabs(x) <= P->hs && fabs(y) <= P->hs)) return 0.0;
    int i = (int)floor((x + P->hs) / P->pw), j = (int)floor((y + P->hs) / P->pw);
    if (i < 0) i = 0;
    if (i >= PJ_N) i = PJ_N - 1;
    if (j < 0) j = 0;
    if (j >= PJ_N) j = PJ_N - 1;
    return P->T[j * PJ_N + i];
}

double cls__projector_slide_transmittance(const cls_lamp *lamp, double x, double y) {
    return slide_T(lamp->impl, x, y);
}

/* ---------------------------------------------------------------- radiance */

static double pj_radiance(const cls_lamp *lamp, cls_vec3 x, cls_vec3 w) {
    const projector *P = lamp->impl;
    if (!(w.z > 0)) return 0.0;
    /* lens plane */
    double tx = w.x / w.z, ty = w.y / w.z;
    double qx = x.x - x.z * tx, qy = x.y - x.z * ty;
    if (!(qx * qx + qy * qy <= P->R * P->R)) return 0.0; /* housing */
    /* thin lens: the slide-side tangent; then the slide plane */
    double ix = tx + qx / P->f, iy = ty + qy / P->f;
    double yx = qx - P->ds * ix, yy = qy - P->ds * iy;
    double T = slide_T(P, yx, yy);
    if (T == 0.0) return 0.0; /* mask */
    /* on to the source plane */
    double sx = yx - P->gap * ix, sy = yy - P->gap * iy;
    if (!(sx * sx + sy * sy <= P->a * P->a)) return 0.0;
    return P->Ls * T;
}

/* ---------------------------------------------------------------- intensity */

/* int sqrt(r^2 - u^2) du, u in [-r, r] */
static double hprim(double u, double r) {
    double s = u / r;
    if (s > 1) s = 1;
    if (s < -1) s = -1;
    return 0.5 * (u * sqrt(fmax(0.0, r * r - u * u)) + r * r * asin(s));
}

/* Area of the disk (centre (cx, cy), radius r) inside [x0, x1] x [y0, y1]: a 1D integral
 * of min/max chord ends, one closed-form primitive between breakpoints where a chord end
 * crosses y0 or y1. Exact to rounding. */
static double disk_rect_area(double cx, double cy, double r, double x0, double x1, double y0,
                             double y1) {
    double a = fmax(x0, cx - r), b = fmin(x1, cx + r);
    if (!(b > a) || y1 <= cy - r || y0 >= cy + r) return 0.0;
    double br[6];
    int nb = 0;
    br[nb++] = a;
    double d[2] = {fabs(y0 - cy), fabs(y1 - cy)};
    for (int k = 0; k < 2; k++) {
        if (!(d[k] < r)) continue;
        double e = sqrt((r - d[k]) * (r + d[k]));
        if (cx - e > a && cx - e < b) br[nb++] = cx - e;
        if (cx + e > a && cx + e < b) br[nb++] = cx + e;
    }
    br[nb++] = b;
    for (int i = 1; i < nb; i++) /* insertion sort of <= 6 */
        for (int j = i; j > 0 && br[j] < br[j - 1]; j--) {
            double t = br[j]; br[j] = br[j - 1]; br[j - 1] = t;
        }
    double area = 0.0;
    for (int i = 0; i + 1 < nb; i++) {
        double xl = br[i], xr = br[i + 1];
        if (!(xr > xl)) continue;
        double xm = 0.5 * (xl + xr), um = xm - cx;
        double h = sqrt(fmax(0.0, (r - um) * (r + um)));
        double up = fmin(y1, cy + h), lo = fmax(y0, cy - h);
        if (!(up > lo)) continue;
        double dx = xr - xl, dH = hprim(xr - cx, r) - hprim(xl - cx, r);
        double iu = y1 < cy + h ? y1 * dx : cy * dx + dH;
        double il = y0 > cy - h ? y0 * dx : cy * dx - dH;
        if (iu - il > 0) area += iu - il;
    }
    return area;
}

/* I(w) = int over the lens of L(q, w) cos(theta) dq. By fact 1 the lens maps onto the disk
 * of radius R ds/dw about -ds t in the slide plane, d^2q = (dw/ds)^2 d^2y, so
 * I = Ls cos(theta) (dw/ds)^2 sum over pixels T * area(pixel and that disk). */
static double pj_intensity(const cls_lamp *lamp, cls_vec3 w) {
    const projector *P = lamp->impl;
    double len = cls_v3_len(w);
    if (!(len > 0) || !(w.z > 0)) return 0.0;
    double tx = w.x / w.z, ty = w.y / w.z;
    double cx = -P->ds * tx, cy = -P->ds * ty, r = P->R * P->ds / P->dw;
    if (cx - r >= P->hs || cx + r <= -P->hs || cy - r >= P->hs || cy + r <= -P->hs) return 0.0;
    int i0 = (int)floor((cx - r + P->hs) / P->pw), i1 = (int)floor((cx + r + P->hs) / P->pw);
    int j0 = (int)floor((cy - r + P->hs) / P->pw), j1 = (int)floor((cy + r + P->hs) / P->pw);
    if (i0 < 0) i0 = 0;
    if (j0 < 0) j0 = 0;
    if (i1 > PJ_N - 1) i1 = PJ_N - 1;
    if (j1 > PJ_N - 1) j1 = PJ_N - 1;
    double sum = 0.0, r2 = r * r;
    for (int j = j0; j <= j1; j++) {
        double y0 = -P->hs + j * P->pw, y1 = y0 + P->pw;
        double dy = fmax(fabs(y0 - cy), fabs(y1 - cy));
        for (int i = i0; i <= i1; i++) {
            double x0 = -P->hs + i * P->pw, x1 = x0 + P->pw;
            double dx = fmax(fabs(x0 - cx), fabs(x1 - cx));
            double A = dx * dx + dy * dy <= r2 ? P->pw * P->pw /* wholly inside */
                                               : disk_rect_area(cx, cy, r, x0, x1, y0, y1);
            sum += P->T[j * PJ_N + i] * A;
        }
    }
    double k = P->dw / P->ds;
    return P->Ls * (w.z / len) * k * k * sum;
}

/* ---------------------------------------------------------------- illuminance */

static void sort_d(double *v, int n) {
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && v[j] < v[j - 1]; j--) {
            double t = v[j]; v[j] = v[j - 1]; v[j - 1] = t;
        }
}

/* E(p, n) = Ls int over the lens of T(y(q)) g(q) dq, g = p_z (-n . (p - q)) / |p - q|^4,
 * y(q) = k q + c with k = ds (1/p_z - 1/dw), c = -ds p_xy / p_z (fact 1). The slide's edges
 * (where T changes) map to axis-aligned lines in q, so the lens splits into pieces where T
 * is constant: x = R sin(phi) (smooth chord ends), phi broken where x crosses a mapped
 * x-edge or the rim crosses a mapped y-edge; each chord broken at the mapped y-edges;
 * Gauss-Legendre of order m in phi and on each chord piece. The integrand is smooth on
 * every piece except for the receiver's horizon (tilted receivers whose horizon crosses
 * the lens), which is not a breakpoint. */
static double pj_illum(const projector *P, cls_vec3 p, cls_vec3 n, int level) {
    if (!(p.z > 0)) return 0.0; /* everything leaves the lens plane z = 0 upward */
    const double R = P->R;
    double k = P->ds * (1.0 / p.z - 1.0 / P->dw);
    double cx = -P->ds * p.x / p.z, cy = -P->ds * p.y / p.z;
    double qy[PJ_N + 1], xb[3 * (PJ_N + 1) + 2];
    int nqy = 0, nb = 0;
    xb[nb++] = -R;
    xb[nb++] = R;
    if (k != 0.0) {
        for (int e = 0; e < P->nxe; e++) {
            double v = (P->xe[e] - cx) / k;
            if (fabs(v) < R) xb[nb++] = v;
        }
        for (int e = 0; e < P->nye; e++) {
            double v = (P->ye[e] - cy) / k;
            if (fabs(v) < R) {
                qy[nqy++] = v;
                double s = sqrt((R - v) * (R + v));
                xb[nb++] = -s;
                xb[nb++] = s;
            }
        }
    }
    sort_d(qy, nqy);
    sort_d(xb, nb);
    const int m = P->ngl[level];
    const double *gx = P->glx[level], *gw = P->glw[level];
    double sum = 0.0;
    double hz = -n.z * p.z; /* -n . (p - q) = -n.p_xy + n.q_xy - n_z p_z */
    for (int b = 0; b + 1 < nb; b++) {
        double pa = asin(fmax(-1.0, fmin(1.0, xb[b] / R)));
        double pb = asin(fmax(-1.0, fmin(1.0, xb[b + 1] / R)));
        if (!(pb > pa)) continue;
        double pm = 0.5 * (pa + pb), ph = 0.5 * (pb - pa);
        for (int i = 0; i < m; i++) {
            double phi = pm + ph * gx[i];
            double x = R * sin(phi), H = R * cos(phi);
            double wx = gw[i] * ph * H; /* dx = R cos(phi) dphi */
            double ddx = p.x - x;
            double ends[PJ_N + 3];
            int ne = 0;
            ends[ne++] = -H;
            for (int e = 0; e < nqy; e++)
                if (qy[e] > -H && qy[e] < H) ends[ne++] = qy[e];
            ends[ne++] = H;
            double sx = k * x + cx, chord = 0.0;
            for (int s = 0; s + 1 < ne; s++) {
                double ya = ends[s], yb = ends[s + 1];
                if (!(yb > ya)) continue;
                double ym = 0.5 * (ya + yb), yh = 0.5 * (yb - ya);
                double T = slide_T(P, sx, k * ym + cy);
                if (T == 0.0) continue;
                double seg = 0.0;
                for (int j = 0; j < m; j++) {
                    double y = ym + yh * gx[j], ddy = p.y - y;
                    double r2 = ddx * ddx + ddy * ddy + p.z * p.z;
                    double c = hz - n.x * ddx - n.y * ddy;
                    if (c > 0) seg += gw[j] * c / (r2 * r2);
                }
                chord += T * seg * yh;
            }
            sum += wx * chord;
        }
    }
    return P->Ls * p.z * sum;
}

double cls__projector_illuminance_level(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n, int level) {
    return pj_illum(lamp->impl, p, cls_v3_norm(n), level ? 1 : 0);
}

static double pj_illuminance(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n) {
    return pj_illum(lamp->impl, p, cls_v3_norm(n), 0);
}

/* ---------------------------------------------------------------- flux */

/* int over the disk |p - c| <= r of (1 + |p|^2)^-2 d^2p, |c| = rho: the disk-to-point
 * configuration factor at unit height times pi, in the cancellation-free form. */
static double unit_disk_factor(double r, double rho) {
    double S = sqrt((1.0 + (rho - r) * (rho - r)) * (1.0 + (rho + r) * (rho + r)));
    double B = 1.0 + rho * rho - r * r;
    if (B > 0) return 2.0 * M_PI * r * r / (S * (S + B));
    return 0.5 * M_PI * (1.0 - B / S);
}

/* Flux = Ls (dw/ds)^2 sum over pixels T int over the pixel of F(|y|/ds) d^2y, F the lens
 * integral of cos^4 (fact 3), by an m x m Gauss-Legendre rule per pixel (F is smooth). */
static double pj_flux_gl(const projector *P, int m) {
    double x[64], w[64];
    cls__gauss_legendre(m, x, w);
    double r = P->R / P->dw, sum = 0.0, h = 0.5 * P->pw;
    for (int j = 0; j < PJ_N; j++)
        for (int i = 0; i < PJ_N; i++) {
            double xc = -P->hs + (i + 0.5) * P->pw, yc = -P->hs + (j + 0.5) * P->pw, s = 0.0;
            for (int a = 0; a < m; a++)
                for (int b = 0; b < m; b++) {
                    double yx = xc + h * x[a], yy = yc + h * x[b];
                    s += w[a] * w[b] * unit_disk_factor(r, hypot(yx, yy) / P->ds);
                }
            sum += P->T[j * PJ_N + i] * s * h * h;
        }
    double k = P->dw / P->ds;
    return P->Ls * k * k * sum;
}

void cls__projector_flux_two(const cls_lamp *lamp, double *coarse, double *fine) {
    *coarse = pj_flux_gl(lamp->impl, 6);
    *fine = pj_flux_gl(lamp->impl, 16);
}

/* ---------------------------------------------------------------- sampler */

/* Uniform y on the slide and q on the lens, accepted with probability
 * T(y) cos^4(theta_out) / max T (fact 3): the rays are distributed exactly as the emitted
 * flux. Each starts on the lens. */
static void pj_sample(const cls_lamp *lamp, cls_rng *rng, size_t n, cls_ray *out) {
    const projector *P = lamp->impl;
    double flux = lamp->flux / (double)n;
    for (size_t i = 0; i < n; i++) {
        for (;;) {
            double yx = P->hs * (2.0 * cls_rng_uniform(rng) - 1.0);
            double yy = P->hs * (2.0 * cls_rng_uniform(rng) - 1.0);
            double rr = P->R * sqrt(cls_rng_uniform(rng)), ph = 2.0 * M_PI * cls_rng_uniform(rng);
            double qx = rr * cos(ph), qy = rr * sin(ph);
            double tx = -qx / P->dw - yx / P->ds, ty = -qy / P->dw - yy / P->ds;
            double c2 = 1.0 / (1.0 + tx * tx + ty * ty); /* cos^2 theta_out */
            double acc = slide_T(P, yx, yy) * c2 * c2 / P->tmax;
            if (cls_rng_uniform(rng) >= acc) continue;
            out[i].p = cls_v3(qx, qy, 0.0);
            out[i].d = cls_v3_norm(cls_v3(tx, ty, 1.0));
            out[i].flux = flux;
            break;
        }
    }
}

static const cls_lamp_ops projector_ops = {pj_radiance, pj_intensity, pj_illuminance, pj_sample,
                                           NULL};

cls_status cls__lamp_projector_init(cls_lamp *lamp, cls_ctx *ctx) {
    projector *P = calloc(1, sizeof *P);
    if (!P) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory creating lamp 'projector'");
    P->R = 0.010;
    P->ds = 0.020;
    P->dw = 0.060;
    P->f = 1.0 / (1.0 / P->ds + 1.0 / P->dw);
    P->hs = 0.005;
    P->gap = 0.0005;
    P->a = 0.008;
    P->Ls = 1.0e7;
    P->tw = 0.9;
    P->tb = 0.05;
    P->pw = 2.0 * P->hs / PJ_N;
    P->tmax = 0.0;
    for (int j = 0; j < PJ_N; j++)
        for (int i = 0; i < PJ_N; i++) {
            int row = PJ_N / PJ_BLOCK - 1 - j / PJ_BLOCK, col = i / PJ_BLOCK;
            double t = pj_pattern[row][col] == '#' ? P->tw : P->tb;
            P->T[j * PJ_N + i] = t;
            if (t > P->tmax) P->tmax = t;
        }
    /* edges where T changes, and the mask's border */
    P->nxe = P->nye = 0;
    for (int e = 0; e <= PJ_N; e++) {
        int cx = e == 0 || e == PJ_N, cy = cx;
        for (int j = 0; j < PJ_N && !cx; j++) cx = P->T[j * PJ_N + e - 1] != P->T[j * PJ_N + e];
        for (int i = 0; i < PJ_N && !cy; i++) cy = P->T[(e - 1) * PJ_N + i] != P->T[e * PJ_N + i];
        if (cx) P->xe[P->nxe++] = -P->hs + e * P->pw;
        if (cy) P->ye[P->nye++] = -P->hs + e * P->pw;
    }
    P->ngl[0] = 16;
    P->ngl[1] = 32;
    for (int l = 0; l < 2; l++) cls__gauss_legendre(P->ngl[l], P->glx[l], P->glw[l]);
    lamp->impl = P;
    lamp->ops = &projector_ops;
    /* fact 2: every line through the slide and the lens meets the source: the farthest
     * such line reaches the source plane at |y| (1 + gap/ds) + R gap/ds */
    double reach = sqrt(2.0) * P->hs * (1.0 + P->gap / P->ds) + P->R * P->gap / P->ds;
    if (!(reach < P->a))
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0,
                         "projector: the source (radius %g m) does not cover the slide seen through "
                         "the lens (needs %g m)", P->a, reach);
    lamp->name = "projector";
    lamp->description = "slide projector: Lambertian disk source, 10 mm slide with an embedded "
                        "32x32 test image, thin lens f = 15 mm imaging it onto z = 60 mm (x3, inverted)";
    lamp->quantity = CLS_LUMINANCE;
    double e = fmax(P->R, fmax(P->a, P->hs));
    cls_box tight = {cls_v3(-e, -e, -P->ds - P->gap), cls_v3(e, e, 0.0)};
    lamp->box = cls__lamp_pad_box(tight);
    double fc, ff;
    cls__projector_flux_two(lamp, &fc, &ff);
    lamp->flux = ff;
    lamp->flux_rel_error = fmax(fabs(fc - ff) / ff, 1e-13);
    /* measured against level 1 in tests/test_lamp_projector.c (docs/LAMPS.md) */
    lamp->illuminance_rel_error = 1e-9;
    cls__lamp_add_param(lamp, "focal_length_m", P->f);
    cls__lamp_add_param(lamp, "lens_radius_m", P->R);
    cls__lamp_add_param(lamp, "slide_distance_m", P->ds);
    cls__lamp_add_param(lamp, "focus_distance_m", P->dw);
    cls__lamp_add_param(lamp, "magnification", P->dw / P->ds);
    cls__lamp_add_param(lamp, "slide_size_m", 2.0 * P->hs);
    cls__lamp_add_param(lamp, "slide_pixels", PJ_N);
    cls__lamp_add_param(lamp, "slide_transmittance_white", P->tw);
    cls__lamp_add_param(lamp, "slide_transmittance_black", P->tb);
    cls__lamp_add_param(lamp, "source_gap_m", P->gap);
    cls__lamp_add_param(lamp, "source_radius_m", P->a);
    cls__lamp_add_param(lamp, "source_luminance_cd_per_m2", P->Ls);
    return CLS_OK;
}
