/* The `parabolic` lamp (Heidrich et al. 1998): a small spherical Lambertian emitter at the
 * focus of a paraboloid mirror that opens toward +z. docs/LAMPS.md derives what follows.
 *
 * Frame: focus at the origin, mirror z = rho^2/(4f) - f for z <= z_rim, aperture the disk
 * z = z_rim, rho <= R. Emitter: sphere of radius a, uniform luminance Ls, black for
 * incoming light. Mirror: specular reflectance `rho` inside, black outside.
 *
 * Two facts make the exact quantities cheap:
 *  1. A line that leaves the emitter and hits the mirror at m arrives within the cone of
 *     half-angle beta(m) = asin(a/|m|) about the focal ray; the mirror maps the focal ray
 *     to +z, so the reflected line lies within beta(m) of +z, with |m| = z_m + 2f (focus to
 *     directrix). For the default geometry such a line never meets the mirror again
 *     (checked at creation), so every emitted line has 0 or 1 reflection.
 *  2. Hence the line (y, w) through the aperture carries Ls if it meets the emitter, else
 *     rho Ls if its first mirror hit below the aperture lies below the height
 *     Z(gamma) = a / sin(gamma) - 2f, else 0. Seen along w, "meets the emitter" is a disk,
 *     "crosses the aperture" an ellipse and "mirror hit below Z" the ellipse of the
 *     paraboloid's cross-section at Z (no silhouette on the wall for gamma < atan(2f/R)),
 *     so the intensity is an area of intersections of axis-aligned ellipses: between
 *     breakpoints (ends and pairwise crossings) one closed-form primitive, exact to
 *     rounding. */
#include "lamp_internal.h"

#include <stdlib.h>

#define MAXGL 48

typedef struct parab {
    double f, R, a, Ls, rho, zr, zv;
    double k4;              /* 1/(4f) */
    double gmax;            /* asin(a/f): no reflected light beyond this angle from +z */
    double tan_gmax;
    double g1;              /* asin(a/(z_rim+2f)): below it every aperture line reflects */
    double emitter_flux;    /* pi Ls 4 pi a^2 */
    int max_bounces;
    int ngc[2];             /* chord intervals of the illuminance, level 0 / 1 */
    double gcx[2][MAXGL], gcw[2][MAXGL];
} parab;

/* ---------------------------------------------------------------- ray geometry */

#define T_EPS 1e-10 /* m: self-intersection guard after a surface hit */

/* Nearest t > tmin where o + t d (d unit) meets the emitter sphere; INFINITY if none. */
static double sphere_hit(double a, cls_vec3 o, cls_vec3 d, double tmin) {
    double b = cls_v3_dot(o, d);
    cls_vec3 perp = cls_v3_sub(o, cls_v3_scale(d, b));
    double h2 = a * a - cls_v3_dot(perp, perp);
    if (h2 < 0) return INFINITY;
    double s = sqrt(h2);
    double t0 = -b - s, t1 = -b + s;
    if (t0 > tmin) return t0;
    if (t1 > tmin) return t1;
    return INFINITY;
}

/* Nearest t > tmin where o + t d meets the mirror (paraboloid, z <= z_rim). The quadratic
 * A t^2 + B t + C is solved in the cancellation-free form; A -> 0 (lines parallel to the
 * axis) degrades gracefully to the linear root C/q. */
static double mirror_hit(const parab *P, cls_vec3 o, cls_vec3 d, double tmin) {
    double A = P->k4 * (d.x * d.x + d.y * d.y);
    double B = 2.0 * P->k4 * (o.x * d.x + o.y * d.y) - d.z;
    double C = P->k4 * (o.x * o.x + o.y * o.y) - P->f - o.z;
    double disc = B * B - 4.0 * A * C;
    if (disc < 0) return INFINITY;
    double q = -0.5 * (B + copysign(sqrt(disc), B));
    double t[2] = {INFINITY, INFINITY};
    if (A != 0.0) t[0] = q / A;
    if (q != 0.0) t[1] = C / q;
    double best = INFINITY;
    double ztol = 1e-12 * (P->zr - P->zv);
    for (int i = 0; i < 2; i++) {
        if (!(t[i] > tmin) || !(t[i] < best)) continue;
        double z = o.z + t[i] * d.z;
        if (z <= P->zr + ztol) best = t[i];
    }
    return best;
}

/* Unit normal of the mirror at m, on the inner side (pointing into the paraboloid). */
static cls_vec3 mirror_normal_in(const parab *P, cls_vec3 m) {
    return cls_v3_norm(cls_v3(-m.x * 2.0 * P->k4, -m.y * 2.0 * P->k4, 1.0));
}

static cls_vec3 reflect(cls_vec3 d, cls_vec3 n) {
    return cls_v3_sub(d, cls_v3_scale(n, 2.0 * cls_v3_dot(d, n)));
}

/* ---------------------------------------------------------------- radiance */

static double parab_radiance(const cls_lamp *lamp, cls_vec3 x, cls_vec3 w) {
    const parab *P = lamp->impl;
    w = cls_v3_norm(w);
    double t0, t1;
    if (!cls_box_line(lamp->box, x, w, &t0, &t1)) return 0.0;
    cls_vec3 o = cls_v3_add(x, cls_v3_scale(w, t1)); /* where the line leaves the box */
    cls_vec3 d = cls_v3_scale(w, -1.0);              /* trace it backward */
    double weight = 1.0, tmin = -1e-12;
    for (int k = 0; k <= P->max_bounces; k++) {
        double ts = sphere_hit(P->a, o, d, tmin);
        double tm = mirror_hit(P, o, d, tmin);
        if (ts < tm) return P->Ls * weight;
        if (tm == INFINITY) return 0.0;
        cls_vec3 m = cls_v3_add(o, cls_v3_scale(d, tm));
        cls_vec3 nin = mirror_normal_in(P, m);
        if (cls_v3_dot(d, nin) >= 0.0) return 0.0; /* arrives on the black outer side */
        d = cls_v3_norm(reflect(d, nin));
        weight *= P->rho;
        o = m;
        tmin = T_EPS;
    }
    return 0.0;
}

/* ---------------------------------------------------------------- intensity */

/* An ellipse (or disk) in the plane perpendicular to w, symmetric about v = 0: centre c
 * on the u axis, semi-axis A along u, B along v; hh = its half-height at u. */
typedef struct shape { double c, A, B; } shape;

static double hh(const shape *s, double u) {
    double t = (u - s->c) / s->A, q = 1.0 - t * t;
    return q > 0 ? s->B * sqrt(q) : 0.0;
}

/* Real roots of a u^2 + b u + c = 0 (cancellation-free), appended to r[]. */
static int quad_roots(double a, double b, double c, double *r) {
    int n = 0;
    double disc = b * b - 4.0 * a * c;
    if (disc < 0) return 0;
    double q = -0.5 * (b + copysign(sqrt(disc), b));
    if (a != 0.0) r[n++] = q / a;
    if (q != 0.0) r[n++] = c / q;
    return n;
}

/* Where the half-heights of two such ellipses are equal. */
static int crossings(const shape *s1, const shape *s2, double *r) {
    double k1 = s1->B * s1->B / (s1->A * s1->A), k2 = s2->B * s2->B / (s2->A * s2->A);
    return quad_roots(k2 - k1, 2.0 * (k1 * s1->c - k2 * s2->c),
                      s1->B * s1->B - s2->B * s2->B - k1 * s1->c * s1->c + k2 * s2->c * s2->c, r);
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Integral of hh from -infinity to u: (A B / 2) (t sqrt(1 - t^2) + asin t), t = (u - c)/A
 * clamped to [-1, 1]; flat at the ends, so rounding of t there costs nothing. */
static double hh_prim(const shape *s, double u) {
    double t = (u - s->c) / s->A;
    if (t <= -1.0) t = -1.0;
    if (t >= 1.0) t = 1.0;
    return 0.5 * s->A * s->B * (t * sqrt((1.0 - t) * (1.0 + t)) + asin(t) + 0.5 * M_PI);
}

/* mode 0: area of S & D (direct); mode 1: area of (D & Z) \ S (reflected). Between
 * consecutive breakpoints (ends and pairwise crossings) the integrand is one fixed
 * combination of half-heights, picked at the midpoint and integrated in closed form. */
static double area_integral(int mode, const shape *S, const shape *D,
                            const shape *Z) {
    const shape *in1 = mode == 0 ? S : D, *in2 = mode == 0 ? D : Z;
    double lo = fmax(in1->c - in1->A, in2->c - in2->A);
    double hi = fmin(in1->c + in1->A, in2->c + in2->A);
    if (!(hi > lo)) return 0.0;
    double bp[24];
    int nb = 0;
    bp[nb++] = lo;
    bp[nb++] = hi;
    const shape *all[3] = {S, D, Z};
    int ns = mode == 0 ? 2 : 3;
    for (int i = 0; i < ns; i++) {
        bp[nb++] = all[i]->c - all[i]->A;
        bp[nb++] = all[i]->c + all[i]->A;
    }
    for (int i = 0; i < ns; i++)
        for (int j = i + 1; j < ns; j++) nb += crossings(all[i], all[j], bp + nb);
    int m = 0;
    for (int i = 0; i < nb; i++)
        if (bp[i] >= lo && bp[i] <= hi && isfinite(bp[i])) bp[m++] = bp[i];
    qsort(bp, (size_t)m, sizeof bp[0], cmp_double);
    double sum = 0.0;
    for (int k = 0; k + 1 < m; k++) {
        double a = bp[k], b = bp[k + 1];
        if (!(b > a)) continue;
        double u = 0.5 * (a + b);
        if (mode == 0) {
            const shape *s = hh(S, u) <= hh(D, u) ? S : D;
            sum += hh_prim(s, b) - hh_prim(s, a);
        } else {
            const shape *s = hh(D, u) <= hh(Z, u) ? D : Z;
            if (hh(s, u) - hh(S, u) > 0)
                sum += (hh_prim(s, b) - hh_prim(s, a)) - (hh_prim(S, b) - hh_prim(S, a));
        }
    }
    return 2.0 * sum;
}

/* Intensity at angle gamma from +z (the lamp is rotationally symmetric). In the plane
 * perpendicular to w = (sin g, 0, cos g) with axes e1 = (cos g, 0, -sin g), e2 = y, a disk
 * of radius r at height z on the axis projects to the ellipse centred at u = -z sin g with
 * semi-axes r cos g (u) and r (v); the emitter to the disk of radius a at the origin. */
static double intensity_gamma(const parab *P, double gam) {
    if (!(gam < 0.5 * M_PI) || gam < 0) return 0.0;
    double s = sin(gam), c = cos(gam);
    shape S = {0.0, P->a, P->a};
    shape D = {-P->zr * s, P->R * c, P->R};
    double adir = area_integral(0, &S, &D, NULL);
    double aref = 0.0;
    if (gam <= P->g1) {
        aref = M_PI * P->R * P->R * c - adir;
    } else if (gam < P->gmax) {
        double Zh = P->a / s - 2.0 * P->f;
        double RZ = sqrt(fmax(0.0, 4.0 * P->f * (Zh + P->f)));
        if (RZ > 0) {
            shape Z = {-Zh * s, RZ * c, RZ};
            aref = area_integral(1, &S, &D, &Z);
        }
    }
    if (aref < 0) aref = 0;
    return P->Ls * (adir + P->rho * aref);
}

static double parab_intensity(const cls_lamp *lamp, cls_vec3 w) {
    const parab *P = lamp->impl;
    double len = cls_v3_len(w);
    if (!(len > 0) || !(w.z > 0)) return 0.0;
    double cz = w.z / len;
    double gam = atan2(hypot(w.x, w.y) / len, cz);
    return intensity_gamma(P, gam);
}

double cls__parabolic_intensity_integrand(const cls_lamp *lamp, cls_vec3 y, cls_vec3 w) {
    const parab *P = lamp->impl;
    w = cls_v3_norm(w);
    if (!(w.z > 0)) return 0.0;
    double t = (P->zr - y.z) / w.z;
    double ax = y.x + t * w.x, ay = y.y + t * w.y;
    if (ax * ax + ay * ay > P->R * P->R) return 0.0; /* not through the aperture ellipse */
    cls_vec3 cr = cls_v3_cross(y, w);
    if (cls_v3_dot(cr, cr) <= P->a * P->a) return P->Ls; /* inside the emitter's disk */
    double sg = hypot(w.x, w.y), gam = atan2(sg, w.z);
    if (gam <= P->g1) return P->rho * P->Ls;
    if (!(gam < P->gmax)) return 0.0;
    double Zh = P->a / sg - 2.0 * P->f;
    double RZ2 = 4.0 * P->f * (Zh + P->f);
    double tz = (Zh - y.z) / w.z;
    double zx = y.x + tz * w.x, zy = y.y + tz * w.y;
    return zx * zx + zy * zy <= RZ2 ? P->rho * P->Ls : 0.0;
}

/* ---------------------------------------------------------------- flux */

typedef struct fluxarg { const parab *P; } fluxarg;

static double flux_integrand(double g, void *ud) {
    const fluxarg *F = ud;
    return 2.0 * M_PI * intensity_gamma(F->P, g) * sin(g);
}

/* Flux = integral of I over the sphere = 2 pi int I(g) sin g dg, adaptive in g with the
 * known kinks (g1, gmax) as breakpoints; the remaining kinks (where two of the ellipses
 * start to touch) are found by the bisection. */
static double flux_at(const parab *P, int level) {
    fluxarg F = {P};
    double bp[4] = {0.0, P->g1, P->gmax, 0.5 * M_PI};
    double tol = level ? 1e-14 : 1e-10;
    int maxint = level ? 1000 : 200;
    double est = 0.0, sum = 0.0;
    for (int i = 0; i < 3; i++) est += cls__integrate(flux_integrand, &F, bp[i], bp[i + 1], INFINITY, 0, NULL);
    for (int i = 0; i < 3; i++)
        sum += cls__integrate(flux_integrand, &F, bp[i], bp[i + 1], tol * est, maxint, NULL);
    return sum;
}

static double flux_direct_integrand(double g, void *ud) {
    const parab *P = ((const fluxarg *)ud)->P;
    double s = sin(g), c = cos(g);
    shape S = {0.0, P->a, P->a}, D = {-P->zr * s, P->R * c, P->R};
    return 2.0 * M_PI * P->Ls * area_integral(0, &S, &D, NULL) * s;
}

void cls__parabolic_flux_direct(const cls_lamp *lamp, double *direct) {
    fluxarg F = {lamp->impl};
    double est = cls__integrate(flux_direct_integrand, &F, 0.0, 0.5 * M_PI, INFINITY, 0, NULL);
    *direct = cls__integrate(flux_direct_integrand, &F, 0.0, 0.5 * M_PI, 1e-14 * est, 1000, NULL);
}

void cls__parabolic_flux_two(const cls_lamp *lamp, double *coarse, double *fine) {
    const parab *P = lamp->impl;
    if (coarse) *coarse = flux_at(P, 0);
    if (fine) *fine = flux_at(P, 1);
}

/* ---------------------------------------------------------------- illuminance */

/* The receiver is rotated about the axis onto p = (px, 0, H), px >= 0; everything is then
 * symmetric about v = 0 and each chord v >= 0 is integrated together with its mirror -v.
 * Aperture points y = (u, v, z_rim). */
typedef struct equad {
    const parab *P;
    double px, H, dz; /* dz = H - z_rim > 0 */
    cls_vec3 n;
    double u0, su, sv; /* the emitter's shadow on the aperture plane: an ellipse */
    double rg;         /* reflected light only within rg of the receiver's foot */
    int ns, ngc;
    const double *gcx, *gcw;
} equad;

/* cos at the aperture * cos at the receiver / d^2, for the line from y to p */
static double eweight(const equad *Q, double u, double v) {
    double dx = Q->px - u, dy = -v, dz = Q->dz;
    double d2 = dx * dx + dy * dy + dz * dz, d = sqrt(d2);
    double cr = -(Q->n.x * dx + Q->n.y * dy + Q->n.z * dz) / d;
    if (!(cr > 0)) return 0.0;
    return dz * cr / (d2 * d);
}

static double chord_weight(const equad *Q, double v, double a, double b) {
    double mid = 0.5 * (a + b), h = 0.5 * (b - a), s = 0.0;
    for (int i = 0; i < Q->ngc; i++) {
        double u = mid + h * Q->gcx[i];
        s += Q->gcw[i] * (eweight(Q, u, v) + eweight(Q, u, -v));
    }
    return s * h;
}

/* g < 0 exactly when the line from y toward p, traced back, reflects off the mirror into
 * the emitter: |m| sin(gamma) < a (fact 1 above). Smooth in y; the emitter is ignored here
 * (its shadow is cut out exactly). */
static double gfun(const parab *P, double px, double H, double u, double v) {
    double dx = px - u, dy = -v, dz = H - P->zr;
    double d = sqrt(dx * dx + dy * dy + dz * dz);
    double bx = -dx / d, by = -dy / d, bz = -dz / d; /* backward direction */
    double A = P->k4 * (bx * bx + by * by);
    double B = 2.0 * P->k4 * (u * bx + v * by) - bz;
    double C = P->k4 * (u * u + v * v) - P->f - P->zr;
    double disc = B * B - 4.0 * A * C;
    double sq = sqrt(disc > 0 ? disc : 0.0);
    double s = B < 0 ? (-B + sq) / (2.0 * A) : 2.0 * C / (-B - sq); /* the larger root */
    double zm = P->zr + s * bz;
    return (zm + 2.0 * P->f) * hypot(bx, by) - P->a;
}

static double illinois(const equad *Q, double v, double a, double b, double ga, double gb) {
    double tol = 1e-13 * Q->P->R;
    for (int it = 0; it < 60 && b - a > tol; it++) {
        double c = (a * gb - b * ga) / (gb - ga);
        if (!(c > a && c < b)) c = 0.5 * (a + b);
        double gc = gfun(Q->P, Q->px, Q->H, c, v);
        if (gc == 0.0) return c;
        if ((gc < 0) == (ga < 0)) {
            a = c;
            ga = gc;
            gb *= 0.5;
        } else {
            b = c;
            gb = gc;
            ga *= 0.5;
        }
    }
    return 0.5 * (a + b);
}

/* The smallest g on the chord v within [a, b] (golden section: g is smooth). */
static double golden_min(const equad *Q, double v, double a, double b, double *umin) {
    const double r = 0.61803398874989484820;
    double c = b - r * (b - a), d = a + r * (b - a);
    double gc = gfun(Q->P, Q->px, Q->H, c, v), gd = gfun(Q->P, Q->px, Q->H, d, v);
    for (int it = 0; it < 40 && b - a > 1e-12 * Q->P->R; it++) {
        if (gc < gd) {
            b = d; d = c; gd = gc;
            c = b - r * (b - a);
            gc = gfun(Q->P, Q->px, Q->H, c, v);
        } else {
            a = c; c = d; gc = gd;
            d = a + r * (b - a);
            gd = gfun(Q->P, Q->px, Q->H, d, v);
        }
    }
    *umin = gc < gd ? c : d;
    return gc < gd ? gc : gd;
}

/* The u range of chord v where reflected light can arrive: aperture and gamma disk. */
static int chord_range(const equad *Q, double v, double *lo, double *hi) {
    const parab *P = Q->P;
    if (v >= P->R || v >= Q->rg) return 0;
    double uR = sqrt(P->R * P->R - v * v), ug = sqrt(Q->rg * Q->rg - v * v);
    *lo = fmax(-uR, Q->px - ug);
    *hi = fmin(uR, Q->px + ug);
    return *hi > *lo;
}

enum { MAXI = 64 };

/* The intervals of chord v where g < 0: sampled, sign changes refined; when no sample is
 * negative the lowest one is refined by golden section, so a dip of g below zero that
 * falls between two samples (a chord grazing the region) is still found. Returns the
 * count; *gmin gets the smallest g seen (refined when all samples are >= 0). */
static int scan_chord(const equad *Q, double v, double lo, double hi, double *il, double *ir,
                      double *gmin, int refine_always) {
    const parab *P = Q->P;
    int ns = Q->ns, ni = 0, kmin = 0;
    double ua = lo, ga = gfun(P, Q->px, Q->H, lo, v), start = ga < 0 ? lo : NAN, gm = ga;
    for (int i = 1; i <= ns; i++) {
        double ub = lo + (hi - lo) * i / ns;
        double gb = gfun(P, Q->px, Q->H, ub, v);
        if (gb < gm) { gm = gb; kmin = i; }
        if ((ga < 0) != (gb < 0)) {
            double root = illinois(Q, v, ua, ub, ga, gb);
            if (ga < 0) {
                if (ni < MAXI) { il[ni] = start; ir[ni] = root; ni++; }
            } else {
                start = root;
            }
        }
        ua = ub;
        ga = gb;
    }
    if (ga < 0 && ni < MAXI) { il[ni] = start; ir[ni] = hi; ni++; }
    if (ni == 0 || refine_always) {
        double a = lo + (hi - lo) * (kmin > 0 ? kmin - 1 : 0) / ns;
        double b = lo + (hi - lo) * (kmin < ns ? kmin + 1 : ns) / ns;
        double um, g = golden_min(Q, v, a, b, &um);
        if (g < gm) gm = g;
        if (ni == 0 && g < 0) {
            double ga2 = gfun(P, Q->px, Q->H, a, v), gb2 = gfun(P, Q->px, Q->H, b, v);
            il[0] = ga2 < 0 ? a : illinois(Q, v, a, um, ga2, g);
            ir[0] = gb2 < 0 ? b : illinois(Q, v, um, b, g, gb2);
            ni = 1;
        }
    }
    *gmin = gm;
    return ni;
}

/* Integral over the chord v (and -v) of the reflected part: the g < 0 intervals minus the
 * shadow interval. */
static double refl_chord(const equad *Q, double v) {
    double lo, hi;
    if (!chord_range(Q, v, &lo, &hi)) return 0.0;
    double il[MAXI], ir[MAXI], gm;
    int ni = scan_chord(Q, v, lo, hi, il, ir, &gm, 0);
    if (!ni) return 0.0;
    double sl = INFINITY, sr = -INFINITY; /* shadow interval */
    if (v < Q->sv) {
        double e = Q->su * sqrt(1.0 - (v / Q->sv) * (v / Q->sv));
        sl = Q->u0 - e;
        sr = Q->u0 + e;
    }
    double sum = 0.0;
    for (int k = 0; k < ni; k++) {
        double a = il[k], b = ir[k];
        if (sr > sl && sr > a && sl < b) { /* cut the shadow out */
            if (sl > a) sum += chord_weight(Q, v, a, sl);
            if (sr < b) sum += chord_weight(Q, v, sr, b);
        } else {
            sum += chord_weight(Q, v, a, b);
        }
    }
    return sum;
}

/* The smallest g on chord v (+1 when the chord is empty): negative iff the chord meets
 * the reflecting region. */
static double chord_gmin(const equad *Q, double v) {
    double lo, hi, il[MAXI], ir[MAXI], gm;
    if (!chord_range(Q, v, &lo, &hi)) return 1.0;
    scan_chord(Q, v, lo, hi, il, ir, &gm, 1);
    return gm;
}

/* Direct light where the rim clips the emitter: the shadow ellipse within the aperture. */
static double dir_chord(const equad *Q, double v) {
    const parab *P = Q->P;
    if (v >= Q->sv || v >= P->R) return 0.0;
    double e = Q->su * sqrt(1.0 - (v / Q->sv) * (v / Q->sv));
    double uR = sqrt(P->R * P->R - v * v);
    double lo = fmax(Q->u0 - e, -uR), hi = fmin(Q->u0 + e, uR);
    if (!(hi > lo)) return 0.0;
    return chord_weight(Q, v, lo, hi);
}

/* The outer integral over v in [va, vb] with v = m + h sin(theta): the chord integrals
 * go to zero like a square root at the ends of the region (breakpoints), which this
 * makes smooth; kinks inside are left to the adaptive bisection. */
typedef struct outer { equad *Q; double (*chord)(const equad *, double); double m, h; } outer;

static double outer_fn(double th, void *ud) {
    const outer *O = ud;
    return O->chord(O->Q, O->m + O->h * sin(th)) * O->h * cos(th);
}

static double outer_integral(double (*chord)(const equad *, double), equad *Q, const double *bp,
                             int nbp, double reltol, double scale, int maxint) {
    outer O[8];
    double est = 0.0;
    int n = 0;
    for (int i = 0; i + 1 < nbp && n < 8; i++) {
        if (!(bp[i + 1] > bp[i])) continue;
        O[n].Q = Q;
        O[n].chord = chord;
        O[n].m = 0.5 * (bp[i] + bp[i + 1]);
        O[n].h = 0.5 * (bp[i + 1] - bp[i]);
        est += cls__integrate(outer_fn, &O[n], -0.5 * M_PI, 0.5 * M_PI, INFINITY, 0, NULL);
        n++;
    }
    if (!n) return 0.0;
    double tol = reltol * (fabs(est) + scale) + 1e-300;
    double sum = 0.0;
    for (int i = 0; i < n; i++)
        sum += cls__integrate(outer_fn, &O[i], -0.5 * M_PI, 0.5 * M_PI, tol / n, maxint, NULL);
    return sum;
}

/* The v extent of the reflecting region: G(v) = min over the chord of g, sampled on a
 * few chords, the last sign change refined. Returns 0 when no chord meets the region. */
static double refl_extent(const equad *Q, double vmax) {
    enum { NV = 8 };
    double G[NV + 1];
    int last = -1;
    for (int j = 0; j <= NV; j++) {
        G[j] = chord_gmin(Q, vmax * j / NV);
        if (G[j] < 0) last = j;
    }
    if (last < 0) return 0.0;
    if (last == NV) return vmax;
    double a = vmax * last / NV, b = vmax * (last + 1) / NV, ga = G[last], gb = G[last + 1];
    for (int it = 0; it < 60 && b - a > 1e-12 * Q->P->R; it++) {
        double c = (a * gb - b * ga) / (gb - ga);
        if (!(c > a && c < b)) c = 0.5 * (a + b);
        double gc = chord_gmin(Q, c);
        if (gc < 0) { a = c; ga = gc; gb *= 0.5; }
        else { b = c; gb = gc; ga *= 0.5; }
    }
    return b;
}

double cls__parabolic_illuminance_level(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n, int level) {
    const parab *P = lamp->impl;
    level = level ? 1 : 0;
    if (!(p.z > P->zr)) return 0.0; /* all light leaves upward through the aperture plane */
    equad Q;
    Q.P = P;
    Q.px = hypot(p.x, p.y);
    Q.H = p.z;
    Q.dz = p.z - P->zr;
    double cph = 1.0, sph = 0.0;
    if (Q.px > 0) { cph = p.x / Q.px; sph = p.y / Q.px; }
    n = cls_v3_norm(n);
    Q.n = cls_v3(n.x * cph + n.y * sph, -n.x * sph + n.y * cph, n.z);
    Q.ns = level ? 64 : 16;
    Q.ngc = P->ngc[level];
    Q.gcx = P->gcx[level];
    Q.gcw = P->gcw[level];

    /* The shadow: y whose line toward p meets the sphere, |p x (y-p)|^2 <= a^2 |y-p|^2,
     * is qa (u-u0)^2 + C v^2 <= M on the aperture plane. */
    double a = P->a, Pp = Q.px, H = Q.H, zr = P->zr;
    double C = Pp * Pp + H * H - a * a;
    double k = -Pp * Pp + H * (zr - H);
    double qa = H * H - a * a;
    double qb = -2.0 * Pp * (C + k);
    double c0 = C * (Pp * Pp + (zr - H) * (zr - H)) - k * k;
    Q.u0 = -qb / (2.0 * qa);
    double M = qa * Q.u0 * Q.u0 - c0;
    if (M < 0) M = 0;
    Q.su = sqrt(M / qa);
    Q.sv = sqrt(M / C);

    /* direct light */
    double Edir = 0.0;
    double dist = sqrt(Pp * Pp + H * H);
    double costh = -(Q.n.x * Pp + Q.n.z * H) / dist, sina = a / dist;
    double cq2 = Q.su * Q.su - Q.sv * Q.sv, cq1 = 2.0 * Q.u0 * Q.su, cq0 = Q.u0 * Q.u0 + Q.sv * Q.sv;
    double r2max = fmax(cq2 + cq1 + cq0, cq2 - cq1 + cq0); /* farthest shadow point, squared */
    if (cq2 < 0) {
        double cs = -cq1 / (2.0 * cq2);
        if (cs > -1 && cs < 1) r2max = fmax(r2max, (cq2 * cs + cq1) * cs + cq0);
    }
    Q.rg = INFINITY;
    if (r2max <= P->R * P->R && costh >= sina) {
        Edir = M_PI * P->Ls * a * a * costh / (dist * dist);
    } else if (Q.u0 - Q.su < P->R) {
        double bp[2] = {0.0, fmin(Q.sv, P->R)};
        Edir = P->Ls * outer_integral(dir_chord, &Q, bp, 2, level ? 1e-11 : 1e-8, 0.0, level ? 200 : 40);
    }

    /* reflected light: only within gmax of +z, i.e. within rg of the receiver's foot */
    double Eref = 0.0;
    Q.rg = Q.dz * P->tan_gmax;
    if (Q.px - Q.rg < P->R) {
        double vb = refl_extent(&Q, fmin(P->R, Q.rg));
        if (vb > 0) {
            double bp[3] = {0.0, vb, vb};
            int nbp = 2;
            if (Q.sv < vb) { bp[1] = Q.sv; nbp = 3; }
            double scale = Edir / (P->rho * P->Ls);
            Eref = P->rho * P->Ls *
                   outer_integral(refl_chord, &Q, bp, nbp, level ? 1e-9 : 2e-5, scale, level ? 300 : 16);
        }
    }
    return Edir + Eref;
}

static double parab_illuminance(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n) {
    return cls__parabolic_illuminance_level(lamp, p, n, 0);
}

double cls__parabolic_illuminance_integrand(const cls_lamp *lamp, cls_vec3 p, cls_vec3 y) {
    const parab *P = lamp->impl;
    if (!(p.z > P->zr)) return 0.0;
    y.z = P->zr;
    if (y.x * y.x + y.y * y.y > P->R * P->R) return 0.0;
    cls_vec3 w = cls_v3_norm(cls_v3_sub(p, y));
    cls_vec3 cr = cls_v3_cross(y, w);
    if (cls_v3_dot(cr, cr) <= P->a * P->a) return P->Ls;
    if (hypot(w.x, w.y) >= sin(P->gmax)) return 0.0;
    /* gfun in the rotated frame equals gfun in any frame: it depends on distances only */
    double px = hypot(p.x, p.y), cph = px > 0 ? p.x / px : 1.0, sph = px > 0 ? p.y / px : 0.0;
    double u = y.x * cph + y.y * sph, v = -y.x * sph + y.y * cph;
    return gfun(P, px, p.z, u, v) < 0 ? P->rho * P->Ls : 0.0;
}

/* ---------------------------------------------------------------- sampler */

void cls__parabolic_sample_counted(const cls_lamp *lamp, cls_rng *rng, size_t n, cls_ray *out,
                                   uint64_t *started) {
    const parab *P = lamp->impl;
    double flux = lamp->flux / (double)n;
    uint64_t tries = 0;
    size_t got = 0;
    while (got < n) {
        tries++;
        double z = 1.0 - 2.0 * cls_rng_uniform(rng), ph = 2.0 * M_PI * cls_rng_uniform(rng);
        double sr = sqrt(fmax(0.0, 1.0 - z * z));
        cls_vec3 nrm = cls_v3(sr * cos(ph), sr * sin(ph), z);
        cls_vec3 o = cls_v3_scale(nrm, P->a);
        double u1 = cls_rng_uniform(rng), u2 = cls_rng_uniform(rng);
        cls_vec3 d = cls__cosine_dir(nrm, u1, u2);
        cls_vec3 last = o;
        for (int k = 0; k <= P->max_bounces; k++) {
            /* leaving the convex emitter it cannot meet it again before another surface */
            double ts = k ? sphere_hit(P->a, o, d, T_EPS) : INFINITY;
            double tm = mirror_hit(P, o, d, T_EPS);
            double ta = INFINITY;
            if (d.z > 0) {
                double t = (P->zr - o.z) / d.z;
                double x = o.x + t * d.x, y = o.y + t * d.y;
                if (t > 0 && x * x + y * y <= P->R * P->R) ta = t;
            }
            if (ta < tm && ta < ts) {
                out[got].p = last;
                out[got].d = d;
                out[got].flux = flux;
                got++;
                break;
            }
            if (!(tm < ts)) break; /* absorbed by the emitter, or lost */
            cls_vec3 m = cls_v3_add(o, cls_v3_scale(d, tm));
            cls_vec3 nin = mirror_normal_in(P, m);
            if (cls_v3_dot(d, nin) >= 0.0) break;          /* black outer side */
            if (cls_rng_uniform(rng) >= P->rho) break;     /* absorbed by the mirror */
            d = cls_v3_norm(reflect(d, nin));
            o = m;
            last = m;
        }
    }
    if (started) *started = tries;
}

static void parab_sample(const cls_lamp *lamp, cls_rng *rng, size_t n, cls_ray *out) {
    cls__parabolic_sample_counted(lamp, rng, n, out, NULL);
}

double cls__parabolic_emitter_flux(const cls_lamp *lamp) {
    return ((const parab *)lamp->impl)->emitter_flux;
}
double cls__parabolic_gamma_max(const cls_lamp *lamp) { return ((const parab *)lamp->impl)->gmax; }

/* ---------------------------------------------------------------- creation */

static const cls_lamp_ops parab_ops = {parab_radiance, parab_intensity, parab_illuminance,
                                       parab_sample, NULL};

/* The reductions above hold for this geometry; refuse any other rather than be wrong. */
static int geometry_ok(const parab *P) {
    if (!(P->a > 0 && P->a < P->f && P->a < P->zr && P->zr > P->zv)) return 0;
    if (!(P->gmax < atan(2.0 * P->f / P->R))) return 0; /* no silhouette on the wall */
    /* single reflection: from a mirror point at radius r1 the reflected line (within
     * beta(r1) of +z, outward at worst) reaches the aperture plane inside the rim:
     * R - r1 - (z_rim - z1) tan(beta) = (R - r1) (1 - (R + r1) tan(beta) / (4f)) > 0, and
     * the wall's radius is concave in z, so it stays inside all the way. */
    for (int i = 0; i <= 4000; i++) {
        double r1 = P->R * i / 4000.0, z1 = r1 * r1 * P->k4 - P->f;
        double sb = P->a / (z1 + 2.0 * P->f), tb = sb / sqrt(1.0 - sb * sb);
        if (!(1.0 - (P->R + r1) * tb * P->k4 > 0.05)) return 0;
    }
    return 1;
}

cls_status cls__lamp_parabolic_init(cls_lamp *lamp, cls_ctx *ctx) {
    parab *P = calloc(1, sizeof *P);
    if (!P) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory creating lamp 'parabolic'");
    lamp->impl = P;
    lamp->ops = &parab_ops;
    lamp->name = "parabolic";
    lamp->description = "spherical Lambertian emitter (r 3 mm, 1000 lm) at the focus of a "
                        "paraboloid mirror (f 15 mm, aperture r 40 mm, reflectance 0.9)";
    lamp->quantity = CLS_LUMINANCE;
    P->f = 0.015;
    P->R = 0.040;
    P->a = 0.003;
    P->rho = 0.9;
    P->k4 = 1.0 / (4.0 * P->f);
    P->zv = -P->f;
    P->zr = P->R * P->R * P->k4 - P->f;
    P->emitter_flux = 1000.0;
    P->Ls = P->emitter_flux / (4.0 * M_PI * M_PI * P->a * P->a);
    P->gmax = asin(P->a / P->f);
    P->tan_gmax = tan(P->gmax);
    P->g1 = asin(P->a / (P->zr + 2.0 * P->f));
    P->max_bounces = 16;
    P->ngc[0] = 10;
    P->ngc[1] = 24;
    for (int l = 0; l < 2; l++) {
        cls__gauss_legendre(P->ngc[l], P->gcx[l], P->gcw[l]);
    }
    if (!geometry_ok(P))
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0,
                         "parabolic lamp geometry outside the range its exact formulas assume");
    cls_box b = {cls_v3(-P->R, -P->R, P->zv), cls_v3(P->R, P->R, P->zr)};
    lamp->box = cls__lamp_pad_box(b);

    double fc = flux_at(P, 0), ff = flux_at(P, 1);
    lamp->flux = ff;
    lamp->flux_rel_error = fmax(fabs(fc - ff) / ff, 1e-12);
    /* measured (test_lamps --measure): rel L2 against the fine quadrature <= 2.6e-5 on the
     * four receiver planes, the fine one against brute-force traced radiance ~1e-5 */
    lamp->illuminance_rel_error = 1e-4;

    cls__lamp_add_param(lamp, "focal_length_m", P->f);
    cls__lamp_add_param(lamp, "aperture_radius_m", P->R);
    cls__lamp_add_param(lamp, "emitter_radius_m", P->a);
    cls__lamp_add_param(lamp, "emitter_luminance_cd_per_m2", P->Ls);
    cls__lamp_add_param(lamp, "reflectance", P->rho);
    cls__lamp_add_param(lamp, "rim_z_m", P->zr);
    cls__lamp_add_param(lamp, "vertex_z_m", P->zv);
    return CLS_OK;
}
