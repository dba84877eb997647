/* Queries on the light field: which slab a line belongs to, quadrilinear lookup, radiance,
 * illuminance, far-field intensity, node etendues and total flux. */
#include "cls_core.h"

#include <stdlib.h>
#include <string.h>

double cls_lf_slab_lookup(const cls_lightfield *lf, int k, double u, double v, double s, double t) {
    const cls_slab *sl = &lf->slab[k];
    if (!(s >= sl->s0 && s <= sl->s1 && t >= sl->t0 && t <= sl->t1)) return 0.0;
    int iu, iv, is, it;
    double fu, fv, fs, ft;
    cls_lf_hat(u, sl->u0, sl->u1, lf->nu, &iu, &fu);
    cls_lf_hat(v, sl->v0, sl->v1, lf->nv, &iv, &fv);
    cls_lf_hat(s, sl->s0, sl->s1, lf->ns, &is, &fs);
    cls_lf_hat(t, sl->t0, sl->t1, lf->nt, &it, &ft);
    const float *L = lf->L[k];
    int du = lf->nu > 1, dv = lf->nv > 1;
    double sum = 0;
    for (int a = 0; a <= du; a++) {
        double wu = a ? fu : 1 - fu;
        if (wu == 0) continue;
        for (int b = 0; b <= dv; b++) {
            double wuv = wu * (b ? fv : 1 - fv);
            if (wuv == 0) continue;
            const float *tile = L + cls_lf_index(lf, iu + a, iv + b, 0, 0);
            const float *r0 = tile + (size_t)it * lf->ns + is;
            const float *r1 = r0 + lf->ns;
            double top = (1 - fs) * r0[0] + fs * r0[1];
            double bot = (1 - fs) * r1[0] + fs * r1[1];
            sum += wuv * ((1 - ft) * top + ft * bot);
        }
    }
    return sum;
}

double cls_lf_radiance(const cls_lightfield *lf, cls_vec3 x, cls_vec3 w) {
    double c[4];
    int inwin;
    int k = cls_lf_line_coords(lf, x, w, c, &inwin);
    if (k < 0 || !inwin) return 0.0;
    return cls_lf_slab_lookup(lf, k, c[0], c[1], c[2], c[3]);
}

double cls_lf_illuminance(const cls_lightfield *lf, cls_vec3 p, cls_vec3 n, int sub) {
    return cls_lf_illuminance_offset(lf, p, n, sub, 0.5, 0.5);
}

double cls_lf_illuminance_offset(const cls_lightfield *lf, cls_vec3 p, cls_vec3 n, int sub, double ou, double ov) {
    if (sub < 1) sub = 1;
    if (!(ou >= 0 && ou < 1)) ou = 0.5;
    if (!(ov >= 0 && ov < 1)) ov = 0.5;
    double E = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &lf->slab[k];
        double pa = cls_v3_get(p, sl->axis);
        double dn = sl->sign * (pa - sl->w); /* distance of p in front of the face */
        if (!(dn > 0)) continue;
        int a1 = (sl->axis + 1) % 3, a2 = (sl->axis + 2) % 3;
        double p1 = cls_v3_get(p, a1), p2 = cls_v3_get(p, a2);
        double n0 = cls_v3_get(n, sl->axis), n1 = cls_v3_get(n, a1), n2 = cls_v3_get(n, a2);
        int mu = lf->nu * sub, mv = lf->nv * sub;
        double du = (sl->u1 - sl->u0) / mu, dv = (sl->v1 - sl->v0) / mv;
        double sum = 0;
        for (int j = 0; j < mv; j++) {
            double v = sl->v0 + (j + ov) * dv;
            double r2c = p2 - v;
            for (int i = 0; i < mu; i++) {
                double u = sl->u0 + (i + ou) * du;
                double r1c = p1 - u;
                double d2 = dn * dn + r1c * r1c + r2c * r2c;
                double dist = sqrt(d2);
                /* r = p - x in slab axes: (sign*dn along axis, r1c, r2c) */
                double cos_recv = -(n0 * sl->sign * dn + n1 * r1c + n2 * r2c) / dist;
                if (cos_recv <= 0) continue;
                double cos_face = dn / dist;
                double s = u + sl->h * r1c / dn, t = v + sl->h * r2c / dn;
                double L = cls_lf_slab_lookup(lf, k, u, v, s, t);
                if (L != 0) sum += L * cos_face * cos_recv / d2;
            }
        }
        E += sum * du * dv;
    }
    return E;
}

double cls_lf_intensity(const cls_lightfield *lf, cls_vec3 w, int sub) {
    if (sub < 1) sub = 1;
    w = cls_v3_norm(w);
    double I = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &lf->slab[k];
        double wn = sl->sign * cls_v3_get(w, sl->axis);
        if (!(wn > 0)) continue;
        int a1 = (sl->axis + 1) % 3, a2 = (sl->axis + 2) % 3;
        double ds = sl->h * cls_v3_get(w, a1) / wn, dt = sl->h * cls_v3_get(w, a2) / wn;
        int mu = lf->nu * sub, mv = lf->nv * sub;
        double du = (sl->u1 - sl->u0) / mu, dv = (sl->v1 - sl->v0) / mv;
        double sum = 0;
        for (int j = 0; j < mv; j++) {
            double v = sl->v0 + (j + 0.5) * dv;
            for (int i = 0; i < mu; i++) {
                double u = sl->u0 + (i + 0.5) * du;
                sum += cls_lf_slab_lookup(lf, k, u, v, u + ds, v + dt);
            }
        }
        I += sum * du * dv * wn;
    }
    return I;
}

/* The quadrature of a node's hat function. The hat of node i of an n-cell window
 * [x0, x0 + n*d] is piecewise linear on at most two pieces (flat to the window edge for the
 * outermost nodes).
 *
 * m = 0 (CLS_ETENDUE_GAUSS, what every table uses): the two-point Gauss rule of the hat as a
 * weight — the nodes and weights that integrate every cubic against it exactly (from its
 * moments 0..3; for an inner hat, c +- d / sqrt(6) with equal weights). The étendue density
 * is smooth across the hat's kink, so this is fourth order: on the OSRAM green file's default
 * grid the flux is within 1e-6 of an 8-part reference, where m = 2 was 3.5e-5 off, at the
 * cost of m = 1 (a quarter of m = 2's points in each of the four dimensions).
 *
 * m >= 1 (the references of cls_lf_etendue_reference): each piece split into m parts, each
 * replaced by its mass at its centroid: exact for integrands linear across a part, second
 * order otherwise.
 *
 * Writes up to max(2, 2m) (position, weight) pairs; returns how many. */
#define CLS_ETENDUE_GAUSS 0

static int hat_gauss2(int i, int n, double x0, double d, double *pos, double *wt) {
    double c = x0 + (i + 0.5) * d, mu[4] = {0, 0, 0, 0};
    for (int piece = 0; piece < 2; piece++) {
        /* piece [ta, tb] about the centre, hat values ya, yb: weight al + be t */
        double ta, tb, ya, yb;
        if (piece == 0) {
            ta = i == 0 ? -0.5 * d : -d; tb = 0;
            ya = i == 0 ? 1.0 : 0.0; yb = 1.0;
        } else {
            ta = 0; tb = i == n - 1 ? 0.5 * d : d;
            ya = 1.0; yb = i == n - 1 ? 1.0 : 0.0;
        }
        double be = (yb - ya) / (tb - ta), al = ya - be * ta;
        double pa = ta, pb = tb; /* ta^(j+1), tb^(j+1) */
        for (int j = 0; j < 4; j++) {
            double qa = pa * ta, qb = pb * tb;
            mu[j] += al * (pb - pa) / (j + 1) + be * (qb - qa) / (j + 2);
            pa = qa;
            pb = qb;
        }
    }
    /* the nodes: roots of t^2 + A t + B, orthogonal to 1 and t under the weight */
    double det = mu[1] * mu[1] - mu[0] * mu[2];
    double A = (mu[0] * mu[3] - mu[2] * mu[1]) / det, B = (mu[2] * mu[2] - mu[1] * mu[3]) / det;
    double disc = sqrt(A * A - 4 * B), t1 = 0.5 * (-A - disc), t2 = 0.5 * (-A + disc);
    double w1 = (mu[1] - mu[0] * t2) / (t1 - t2);
    pos[0] = c + t1;
    wt[0] = w1;
    pos[1] = c + t2;
    wt[1] = mu[0] - w1;
    return 2;
}

static int hat_points(int i, int n, double x0, double d, int m, double *pos, double *wt) {
    if (m == CLS_ETENDUE_GAUSS) return hat_gauss2(i, n, x0, d, pos, wt);
    double c = x0 + (i + 0.5) * d;
    int np = 0;
    for (int piece = 0; piece < 2; piece++) {
        double a, b, ya, yb; /* piece [a, b] with hat values ya, yb */
        if (piece == 0) {
            a = i == 0 ? x0 : c - d; b = c;
            ya = i == 0 ? 1.0 : 0.0; yb = 1.0;
        } else {
            a = c; b = i == n - 1 ? x0 + n * d : c + d;
            ya = 1.0; yb = i == n - 1 ? 1.0 : 0.0;
        }
        for (int q = 0; q < m; q++) {
            double qa = a + (b - a) * q / m, qb = a + (b - a) * (q + 1) / m;
            double fa = ya + (yb - ya) * (qa - a) / (b - a), fb = ya + (yb - ya) * (qb - a) / (b - a);
            double mass = 0.5 * (fa + fb) * (qb - qa);
            if (mass <= 0) continue;
            /* centroid of a trapezoid under a linear function */
            double cen = qa + (qb - qa) * (fa + 2 * fb) / (3 * (fa + fb));
            pos[np] = cen;
            wt[np] = mass;
            np++;
        }
    }
    return np;
}

/* Etendue of node (iu, iv, is, it) of slab k with quadrature m (hat_points), by the direct sum. */
static double node_etendue(const cls_lightfield *lf, int k, int m, int iu, int iv, int is, int it) {
    const cls_slab *sl = &lf->slab[k];
    double pu[64], wu[64], pv[64], wv[64], ps[64], ws[64], pt[64], wt[64];
    int nup = hat_points(iu, lf->nu, sl->u0, (sl->u1 - sl->u0) / lf->nu, m, pu, wu);
    int nvp = hat_points(iv, lf->nv, sl->v0, (sl->v1 - sl->v0) / lf->nv, m, pv, wv);
    int nsp = hat_points(is, lf->ns, sl->s0, (sl->s1 - sl->s0) / lf->ns, m, ps, ws);
    int ntp = hat_points(it, lf->nt, sl->t0, (sl->t1 - sl->t0) / lf->nt, m, pt, wt);
    double h2 = sl->h * sl->h, G = 0;
    for (int a = 0; a < nup; a++)
        for (int b = 0; b < nsp; b++) {
            double x = ps[b] - pu[a], xa = h2 + x * x, acc = 0;
            for (int c = 0; c < nvp; c++)
                for (int d = 0; d < ntp; d++) {
                    double y = pt[d] - pv[c], den = xa + y * y;
                    acc += wv[c] * wt[d] / (den * den);
                }
            G += wu[a] * ws[b] * acc;
        }
    return G * h2;
}

/* Etendue of every node of slab k with quadrature m (hat_points) into out (nu*nv*ns*nt) by
 * the direct sum: the reference (cls_lf_etendue_reference) for the tabulated table below. */
static void slab_etendue(const cls_lightfield *lf, int k, int m, const unsigned char *need, float *out) {
    size_t cells = cls_lf_slab_cells(lf);
#pragma omp parallel for schedule(dynamic, 256)
    for (long i = 0; i < (long)cells; i++) {
        if (need && !need[i]) continue;
        size_t idx = (size_t)i;
        int is = (int)(idx % (size_t)lf->ns); idx /= (size_t)lf->ns;
        int it = (int)(idx % (size_t)lf->nt); idx /= (size_t)lf->nt;
        int iu = (int)(idx % (size_t)lf->nu);
        int iv = (int)(idx / (size_t)lf->nu);
        out[i] = (float)node_etendue(lf, k, m, iu, iv, is, it);
    }
}

/* The same table, fast: for a fixed (v, t) node pair the integrand summed over its v and t
 * hat points is a function of x = s - u alone, f(x) = sum_q w_q / (h^2 + x^2 + y_q^2)^2.
 * It is tabulated on ETAB_N + 1 points over the slab's whole range of s - u and read by
 * cubic (Catmull-Rom) interpolation at each (u, s) hat-point pair, instead of summing the
 * (v, t) pairs anew for every (u, s) node. f varies on the scale of h and the range is at
 * most 2 (8 + 1) h wide, so 1024 intervals (a table that stays in the first-level cache)
 * leave the table within 2.4e-7 of the direct sum (cls_lf_etendue_reference): float
 * rounding (test_lightfield checks it). With the two-point rule (2 points a hat and
 * dimension): the demo's 16,16,96,96 in 0.20 s for the six slabs on 2 cores (0.66 s with
 * the 4-point centroid rule before it). */
#define ETAB_N 1024

/* Catmull-Rom interpolation of table f (spacing step from x0) at x, clamped inside. */
static inline double tab_at(const double *f, double x0, double step, double x) {
    double r = (x - x0) / step;
    int j = (int)r;
    if (j < 1) j = 1;
    if (j > ETAB_N - 2) j = ETAB_N - 2;
    double t = r - j, f0 = f[j - 1], f1 = f[j], f2 = f[j + 1], f3 = f[j + 2];
    return f1 + 0.5 * t * (f2 - f0 + t * (2 * f0 - 5 * f1 + 4 * f2 - f3 + t * (3 * (f1 - f2) + f3 - f0)));
}

/* need: when not NULL, only the nodes with need[i] != 0 are computed (the same numbers), and
 * a (v, t) pair none of whose nodes is needed costs nothing. */
static int slab_etendue_tab(const cls_lightfield *lf, int k, int m, const unsigned char *need, float *out) {
    const cls_slab *sl = &lf->slab[k];
    int nu = lf->nu, nv = lf->nv, ns = lf->ns, nt = lf->nt;
    double du = (sl->u1 - sl->u0) / nu, dv = (sl->v1 - sl->v0) / nv;
    double ds = (sl->s1 - sl->s0) / ns, dt = (sl->t1 - sl->t0) / nt;
    double h = sl->h, h2 = h * h;
    int mp = m == CLS_ETENDUE_GAUSS ? 2 : 2 * m;
    double *pu = malloc((size_t)nu * mp * sizeof(double)), *wu = malloc((size_t)nu * mp * sizeof(double));
    double *ps = malloc((size_t)ns * mp * sizeof(double)), *ws = malloc((size_t)ns * mp * sizeof(double));
    int *cu = malloc((size_t)nu * sizeof(int)), *cs = malloc((size_t)ns * sizeof(int));
    int ok = pu && wu && ps && ws && cu && cs;
    if (ok) {
        for (int iu = 0; iu < nu; iu++) cu[iu] = hat_points(iu, nu, sl->u0, du, m, pu + (size_t)iu * mp, wu + (size_t)iu * mp);
        for (int is = 0; is < ns; is++) cs[is] = hat_points(is, ns, sl->s0, ds, m, ps + (size_t)is * mp, ws + (size_t)is * mp);
    }
    /* every s - u lies in [s0 - u1, s1 - u0] */
    double xlo = sl->s0 - sl->u1, xhi = sl->s1 - sl->u0;
    double step = (xhi - xlo) / (ETAB_N - 4);
    xlo -= 2 * step;
#pragma omp parallel if (ok)
    {
        double *f = malloc((ETAB_N + 1) * sizeof(double));
        if (!f) {
#pragma omp atomic write
            ok = 0;
        }
#pragma omp for collapse(2) schedule(dynamic, 1)
        for (int iv = 0; iv < nv; iv++)
            for (int it = 0; it < nt; it++) {
                if (!f || !ok) continue;
                if (need) {
                    int any = 0;
                    for (int iu = 0; iu < nu && !any; iu++)
                        for (int is = 0; is < ns && !any; is++) any = need[cls_lf_index(lf, iu, iv, is, it)];
                    if (!any) continue;
                }
                double pv[64], wv[64], pt[64], wt[64], yy[256], yw[256];
                int nvp = hat_points(iv, nv, sl->v0, dv, m, pv, wv);
                int ntp = hat_points(it, nt, sl->t0, dt, m, pt, wt);
                int nb = 0;
                for (int a = 0; a < nvp; a++)
                    for (int b = 0; b < ntp; b++) { double y = pt[b] - pv[a]; yy[nb] = h2 + y * y; yw[nb] = wv[a] * wt[b]; nb++; }
                for (int j = 0; j <= ETAB_N; j++) {
                    double x = xlo + j * step, x2 = x * x, acc = 0;
                    for (int q = 0; q < nb; q++) {
                        double den = yy[q] + x2;
                        acc += yw[q] / (den * den);
                    }
                    f[j] = acc;
                }
                for (int iu = 0; iu < nu; iu++) {
                    const double *pa = pu + (size_t)iu * mp, *wa = wu + (size_t)iu * mp;
                    for (int is = 0; is < ns; is++) {
                        if (need && !need[cls_lf_index(lf, iu, iv, is, it)]) continue;
                        const double *pb = ps + (size_t)is * mp, *wb = ws + (size_t)is * mp;
                        double G = 0;
                        for (int a = 0; a < cu[iu]; a++)
                            for (int b = 0; b < cs[is]; b++) G += wa[a] * wb[b] * tab_at(f, xlo, step, pb[b] - pa[a]);
                        out[cls_lf_index(lf, iu, iv, is, it)] = (float)(G * h2);
                    }
                }
            }
        free(f);
    }
    free(pu); free(wu); free(ps); free(ws); free(cu); free(cs);
    return ok;
}

cls_status cls_lf_etendue_table(cls_etendue **out, cls_ctx *ctx, const cls_lightfield *lf) {
    *out = NULL;
    cls_etendue *t = calloc(1, sizeof *t);
    if (!t) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the etendue table");
    t->cells = cls_lf_slab_cells(lf);
    int ok = 1;
    for (int k = 0; k < CLS_SLABS && ok; k++) ok = (t->G[k] = malloc(t->cells * sizeof(float))) != NULL;
    if (!ok) {
        size_t nodes = t->cells * CLS_SLABS;
        cls_etendue_free(t);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the etendue table (%zu nodes)", nodes);
    }
    /* slab_etendue_tab spreads its own work over the threads; the direct sum (its fallback
     * when out of memory) too */
    for (int k = 0; k < CLS_SLABS; k++)
        if (!slab_etendue_tab(lf, k, CLS_ETENDUE_GAUSS, NULL, t->G[k]))
            slab_etendue(lf, k, CLS_ETENDUE_GAUSS, NULL, t->G[k]);
    *out = t;
    return CLS_OK;
}

void cls_etendue_free(cls_etendue *t) {
    if (!t) return;
    for (int k = 0; k < CLS_SLABS; k++) free(t->G[k]);
    free(t);
}

void cls_lf_etendue_nodes(const cls_lightfield *lf, int k, const unsigned char *need, float *out) {
    if (!slab_etendue_tab(lf, k, CLS_ETENDUE_GAUSS, need, out)) slab_etendue(lf, k, CLS_ETENDUE_GAUSS, need, out);
}

float *cls_lf_etendue_reference(const cls_lightfield *lf, int k, int m) {
    if (m < 0) m = 0;
    if (m > 16) m = 16;
    float *g = malloc(cls_lf_slab_cells(lf) * sizeof(float));
    if (g) slab_etendue(lf, k, m, NULL, g);
    return g;
}

double cls_lf_slab_flux(const cls_lightfield *lf, const cls_etendue *t, int k) {
    const float *L = lf->L[k], *g = t->G[k];
    double sum = 0;
    for (size_t i = 0; i < t->cells; i++) sum += (double)L[i] * g[i];
    return sum;
}

double cls_lf_flux(const cls_lightfield *lf, const cls_etendue *t) {
    double total = 0;
    for (int k = 0; k < CLS_SLABS; k++) total += cls_lf_slab_flux(lf, t, k);
    return total;
}

cls_status cls_lf_total_flux(double *out, cls_ctx *ctx, const cls_lightfield *lf) {
    /* cls_lf_flux's sum, with the etendue of the nodes that hold light only: the others add
     * exactly 0 (the same total, bit for bit), and a dark part of the grid costs nothing */
    *out = NAN;
    size_t cells = cls_lf_slab_cells(lf);
    unsigned char *need = malloc(cells ? cells : 1);
    float *g = malloc((cells ? cells : 1) * sizeof(float));
    if (!need || !g) {
        free(need);
        free(g);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the etendue table (%zu nodes)", cells * CLS_SLABS);
    }
    double total = 0;
    for (int k = 0; k < CLS_SLABS; k++) {
        const float *L = lf->L[k];
        size_t lit = 0;
        for (size_t i = 0; i < cells; i++) lit += need[i] = L[i] != 0;
        double sum = 0;
        if (lit) {
            cls_lf_etendue_nodes(lf, k, need, g);
            for (size_t i = 0; i < cells; i++)
                if (need[i]) sum += (double)L[i] * g[i];
        }
        total += sum;
    }
    free(need);
    free(g);
    *out = total;
    return CLS_OK;
}
