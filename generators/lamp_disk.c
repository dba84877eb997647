/* The `disk` lamp: a one-sided Lambertian disk of radius r and luminance L in the plane
 * z = 0, centred at the origin, emitting into z > 0. Everything about it is closed form
 * except the illuminance on tilted receivers, which is a 1D adaptive quadrature of an
 * integrand that is itself integrated analytically in the second variable (docs/LAMPS.md). */
#include "lamp_internal.h"

#include <stdlib.h>

typedef struct disk {
    double r; /* radius (m) */
    double L; /* luminance (cd/m^2) */
} disk;

static double disk_radiance(const cls_lamp *lamp, cls_vec3 x, cls_vec3 w) {
    const disk *D = lamp->impl;
    if (!(w.z > 0)) return 0.0;
    double t = -x.z / w.z;
    double px = x.x + t * w.x, py = x.y + t * w.y;
    return px * px + py * py <= D->r * D->r ? D->L : 0.0;
}

static double disk_intensity(const cls_lamp *lamp, cls_vec3 w) {
    const disk *D = lamp->impl;
    double len = cls_v3_len(w);
    if (!(len > 0) || !(w.z > 0)) return 0.0;
    return D->L * M_PI * D->r * D->r * (w.z / len);
}

/* Receiver parallel to the disk, facing it (n = -z), at height z > 0 and distance rho
 * from the axis: the disk-to-point configuration factor. Written so that neither the far
 * field (1 - B/S -> 0) nor the near field cancels: 1 - B/S = 4 r^2 z^2 / (S (S + B)). */
static double disk_parallel(const disk *D, double z, double rho) {
    double r = D->r, z2 = z * z;
    double S = sqrt((z2 + (rho - r) * (rho - r)) * (z2 + (rho + r) * (rho + r)));
    double B = z2 + rho * rho - r * r;
    if (B > 0) return 2.0 * M_PI * D->L * r * r * z2 / (S * (S + B));
    return 0.5 * M_PI * D->L * (1.0 - B / S);
}

/* General receiver normal: E = L * integral over the solid angle the disk fills, seen from
 * p, of max(0, n . omega). Directions from p are (sin a cos f, sin a sin f, -cos a) about
 * the foot q of p on the disk plane. For each azimuth f the disk is an interval of the
 * polar angle a, and so is the receiver's upper hemisphere (A sin a + B cos a >= 0 changes
 * sign at most once on [0, pi/2]); the integrand (A sin a + B cos a) sin a has the
 * primitive G below, so only the azimuth is integrated numerically. */
typedef struct dquad {
    double pz, qx, qy, rho, r;
    cls_vec3 n;
    double phi0, k; /* outside the disk: direction to the centre, r/rho */
} dquad;

static double alpha_part(const dquad *Q, double cf, double sf, double smin, double smax) {
    double alo = atan2(smin, Q->pz), ahi = atan2(smax, Q->pz);
    /* the width directly, not as a difference of two angles near pi/2 (grazing receivers) */
    double da = atan2((smax - smin) * Q->pz, Q->pz * Q->pz + smin * smax);
    double A = Q->n.x * cf + Q->n.y * sf, B = -Q->n.z;
    if (B >= 0 && A >= 0) {
        /* all of [0, pi/2] is above the receiver's horizon */
    } else if (B <= 0 && A <= 0) {
        return 0.0;
    } else {
        double ah = atan(-B / A);
        if (B > 0) { if (ahi > ah) ahi = ah; } /* visible below ah */
        else { if (alo < ah) alo = ah; }        /* visible above ah */
        if (!(ahi > alo)) return 0.0;
        da = ahi - alo;
    }
    /* G(ahi) - G(alo) with sin^2 x - sin^2 y = sin(x+y) sin(x-y) and the like, free of the
     * cancellation between two nearly equal primitives */
    double sum = ahi + alo, sd = sin(da);
    double G = 0.5 * A * (da - cos(sum) * sd) + 0.5 * B * sin(sum) * sd;
    return G > 0 ? G : 0.0;
}

static double phi_inside(double phi, void *ud) {
    const dquad *Q = ud;
    double cf = cos(phi), sf = sin(phi);
    double qe = Q->qx * cf + Q->qy * sf;
    double disc = qe * qe + (Q->r - Q->rho) * (Q->r + Q->rho);
    double smax = -qe + sqrt(disc > 0 ? disc : 0);
    return alpha_part(Q, cf, sf, 0.0, smax);
}

/* Outside the disk: sin(phi - phi0) = k sin u keeps the chord ends smooth at the tangents. */
static double phi_outside(double u, void *ud) {
    const dquad *Q = ud;
    double su = sin(u), cu = cos(u);
    double s = Q->k * su, c = sqrt(fmax(0.0, 1.0 - s * s));
    double dphi = c > 0 ? Q->k * cu / c : 1.0;
    double phi = Q->phi0 + asin(s);
    double smin = Q->rho * c - Q->r * cu, smax = Q->rho * c + Q->r * cu;
    if (smin < 0) smin = 0;
    return alpha_part(Q, cos(phi), sin(phi), smin, smax) * dphi;
}

double cls__disk_illuminance_quadrature(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n) {
    const disk *D = lamp->impl;
    if (!(p.z > 0)) return 0.0;
    dquad Q;
    Q.pz = p.z;
    Q.qx = p.x;
    Q.qy = p.y;
    Q.rho = hypot(p.x, p.y);
    Q.r = D->r;
    Q.n = cls_v3_norm(n);
    cls__fn1 f;
    double a, b;
    if (Q.rho < D->r) {
        f = phi_inside;
        a = 0.0;
        b = 2.0 * M_PI;
        Q.phi0 = 0.0;
        Q.k = 0.0;
    } else {
        f = phi_outside;
        a = -0.5 * M_PI;
        b = 0.5 * M_PI;
        Q.phi0 = atan2(-p.y, -p.x);
        Q.k = D->r / Q.rho;
    }
    /* a coarse pass sets the scale of the tolerance; the kinks where the receiver's
     * horizon crosses the disk rim are resolved by the bisection */
    double est = cls__integrate(f, &Q, a, b, INFINITY, 0, NULL);
    double sum = 0.0;
    for (int i = 0; i < 4; i++) {
        double lo = a + (b - a) * i / 4.0, hi = a + (b - a) * (i + 1) / 4.0;
        sum += cls__integrate(f, &Q, lo, hi, 1e-14 * fabs(est) + 1e-300, 200, NULL);
    }
    return D->L * sum;
}

static double disk_illuminance(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n) {
    const disk *D = lamp->impl;
    if (!(p.z > 0)) return 0.0; /* one-sided: nothing reaches z <= 0 */
    if (n.x == 0.0 && n.y == 0.0 && n.z < 0.0) return disk_parallel(D, p.z, hypot(p.x, p.y));
    return cls__disk_illuminance_quadrature(lamp, p, n);
}

static void disk_sample(const cls_lamp *lamp, cls_rng *rng, size_t n, cls_ray *out) {
    const disk *D = lamp->impl;
    double flux = lamp->flux / (double)n;
    cls_vec3 up = cls_v3(0, 0, 1);
    for (size_t i = 0; i < n; i++) {
        double u1 = cls_rng_uniform(rng), u2 = cls_rng_uniform(rng);
        double rr = D->r * sqrt(u1), ph = 2.0 * M_PI * u2;
        out[i].p = cls_v3(rr * cos(ph), rr * sin(ph), 0.0);
        double u3 = cls_rng_uniform(rng), u4 = cls_rng_uniform(rng);
        out[i].d = cls__cosine_dir(up, u3, u4);
        out[i].flux = flux;
    }
}

static const cls_lamp_ops disk_ops = {disk_radiance, disk_intensity, disk_illuminance,
                                      disk_sample, NULL};

cls_status cls__lamp_disk_init(cls_lamp *lamp, cls_ctx *ctx) {
    disk *D = calloc(1, sizeof *D);
    if (!D) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory creating lamp 'disk'");
    D->r = 0.05;
    D->L = 10000.0;
    lamp->impl = D;
    lamp->ops = &disk_ops;
    lamp->name = "disk";
    lamp->description = "one-sided Lambertian disk facing +z, radius 50 mm, 10000 cd/m^2";
    lamp->quantity = CLS_LUMINANCE;
    cls_box tight = {cls_v3(-D->r, -D->r, 0.0), cls_v3(D->r, D->r, 0.0)};
    lamp->box = cls__lamp_pad_box(tight);
    lamp->flux = M_PI * D->L * M_PI * D->r * D->r;
    lamp->flux_rel_error = 0.0;
    /* closed form on parallel receivers (rounding only); the tilted-receiver quadrature
     * agrees with it and with an independent Gauss-Legendre quadrature to < 1e-13
     * (tests/test_lamps.c) */
    lamp->illuminance_rel_error = 1e-12;
    cls__lamp_add_param(lamp, "radius_m", D->r);
    cls__lamp_add_param(lamp, "luminance_cd_per_m2", D->L);
    return CLS_OK;
}
