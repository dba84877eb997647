/* kde.c — the focus-aware kernel estimator of the ray resampler (docs/RESAMPLING.md,
 * "Focus-aware kernel estimate").
 *
 * A line of slab k is described by its tangent tau = (s - u) / h and by the point x0 where it
 * crosses the slab's focus plane, a depth d inside the box below the face: x0 = u - d tau.
 * Etendue in these coordinates is cos^4(theta) dx0 dy0 dtau_u dtau_v whatever d is, so a
 * kernel density estimate of the flux over (x0, tau), divided by cos^4, is the radiance. With
 * d at the depth where the slab's rays start (the emitter's surface), a point of the emitter
 * keeps its x0 over all its directions: the kernel smooths each emitter point's angular
 * distribution (bandwidth sigma_tau) and the emitter's image (bandwidth sigma_x) separately,
 * rather than across the shear of the light field as an axis-aligned kernel in (u, v, s, t)
 * does.
 *
 * Each ray is scattered onto the grid nodes within 2.5 sigma of it with Gaussian weights times
 * the nodes' approximate etendue (cos^4), normalised per ray, so every ray gives the grid
 * exactly its own flux and the window edges lose none; with L = phi / G (the exact etendue)
 * the light field's flux is the flux deposited. The kernel factorises into a (u, s) part and a
 * (v, t) part; each ray's two lists are built once and combined. A ray whose kernel reaches no
 * node centre (a bandwidth below the grid spacing) goes to its own cell's node. */
#include "internal_resample.h"

#include <omp.h>
#include <stdlib.h>
#include <string.h>

#define KDE_CUT 2.5 /* kernel support, in sigmas */
#define KDE_MAX_1D 1024 /* nodes of one factor's list per ray */

/* One factor's nodes for a ray: index along the uv axis, along the st axis, weight, tangent. */
typedef struct kde_node { int iu, is; float w, tau; } kde_node;

/* The (u, s) (or (v, t)) factor of the kernel around a ray at (u, s) for n_uv x n_st nodes
 * over [a0, a1] x [b0, b1]. Returns the number of nodes written. */
static int kde_factor(double u, double s, double a0, double a1, int nuv, double b0, double b1, int nst, double h,
                      double d, double sx, double st, kde_node *out) {
    double du = (a1 - a0) / nuv, ds = (b1 - b0) / nst;
    double tau = (s - u) / h, x0 = u - d * tau;
    double rx = KDE_CUT * sx, rt = KDE_CUT * st;
    /* u of a node in the support: u = x0' + d tau' with |x0' - x0| <= rx, |tau' - tau| <= rt */
    double ulo = x0 - rx + (d >= 0 ? d * (tau - rt) : d * (tau + rt));
    double uhi = x0 + rx + (d >= 0 ? d * (tau + rt) : d * (tau - rt));
    int iu0 = (int)floor((ulo - a0) / du - 0.5), iu1 = (int)ceil((uhi - a0) / du - 0.5);
    if (iu0 < 0) iu0 = 0;
    if (iu1 > nuv - 1) iu1 = nuv - 1;
    int n = 0;
    double ix2 = 0.5 / (sx * sx), it2 = 0.5 / (st * st);
    for (int iu = iu0; iu <= iu1; iu++) {
        double uj = a0 + (iu + 0.5) * du;
        double tlo = tau - rt, thi = tau + rt;
        if (fabs(d) > 1e-12) {
            double p = (uj - x0 - rx) / d, q = (uj - x0 + rx) / d;
            if (p > q) { double w = p; p = q; q = w; }
            if (p > tlo) tlo = p;
            if (q < thi) thi = q;
        } else if (fabs(uj - x0) > rx) {
            continue;
        }
        if (tlo > thi) continue;
        int is0 = (int)floor((uj + h * tlo - b0) / ds - 0.5), is1 = (int)ceil((uj + h * thi - b0) / ds - 0.5);
        if (is0 < 0) is0 = 0;
        if (is1 > nst - 1) is1 = nst - 1;
        for (int is = is0; is <= is1; is++) {
            double sj = b0 + (is + 0.5) * ds;
            double tj = (sj - uj) / h, xj = uj - d * tj;
            double e = (xj - x0) * (xj - x0) * ix2 + (tj - tau) * (tj - tau) * it2;
            if (e > 0.5 * KDE_CUT * KDE_CUT) continue;
            if (n == KDE_MAX_1D) return n;
            out[n].iu = iu;
            out[n].is = is;
            out[n].w = (float)exp(-e);
            out[n].tau = (float)tj;
            n++;
        }
    }
    return n;
}

void rs_kde_scatter(const cls_lightfield *lf, int k, const rs_kde_params *kp, const double c[4], double flux,
                    double *phi, double *phi2, float *cnt, kde_scratch *scr) {
    const cls_slab *sl = &lf->slab[k];
    double sx = kp->sigma_x[k], st = kp->sigma_tau[k], d = kp->depth[k];
    int na = kde_factor(c[0], c[2], sl->u0, sl->u1, lf->nu, sl->s0, sl->s1, lf->ns, sl->h, d, sx, st, scr->a);
    int nb = kde_factor(c[1], c[3], sl->v0, sl->v1, lf->nv, sl->t0, sl->t1, lf->nt, sl->h, d, sx, st, scr->b);
    if (na == 0 || nb == 0) {
        /* narrower than the grid here: the node of the ray's own cell */
        int iu = rs_cell_of(c[0], sl->u0, sl->u1, lf->nu), iv = rs_cell_of(c[1], sl->v0, sl->v1, lf->nv);
        int is = rs_cell_of(c[2], sl->s0, sl->s1, lf->ns), it = rs_cell_of(c[3], sl->t0, sl->t1, lf->nt);
        size_t idx = cls_lf_index(lf, iu, iv, is, it);
        phi[idx] += flux;
        if (phi2) phi2[idx] += flux * flux;
        cnt[idx] += 1.0f;
        return;
    }
    /* Each node's share of the ray's flux is its kernel weight times its etendue (G ~ cos^4;
     * the cell volume and 1/h^2 are common factors and L = phi / G_exact later), normalised
     * over the ray's nodes: every ray gives the grid exactly its own flux. */
    double *wgt = scr->w;
    double norm = 0;
    size_t m = 0;
    for (int i = 0; i < na; i++) {
        double ta2 = (double)scr->a[i].tau * scr->a[i].tau;
        for (int j = 0; j < nb; j++, m++) {
            double q = 1.0 + ta2 + (double)scr->b[j].tau * scr->b[j].tau;
            wgt[m] = (double)scr->a[i].w * scr->b[j].w / (q * q);
            norm += wgt[m];
        }
    }
    m = 0;
    for (int i = 0; i < na; i++) {
        for (int j = 0; j < nb; j++, m++) {
            double share = wgt[m] / norm;
            size_t idx = cls_lf_index(lf, scr->a[i].iu, scr->b[j].iu, scr->a[i].is, scr->b[j].is);
            double f = share * flux;
            phi[idx] += f;
            if (phi2) phi2[idx] += f * f;
            cnt[idx] += (float)share;
        }
    }
}

kde_scratch *rs_kde_scratch_new(void) {
    kde_scratch *s = malloc(sizeof *s);
    if (!s) return NULL;
    s->a = malloc(KDE_MAX_1D * sizeof(kde_node));
    s->b = malloc(KDE_MAX_1D * sizeof(kde_node));
    s->w = malloc((size_t)KDE_MAX_1D * KDE_MAX_1D * sizeof(double));
    if (!s->a || !s->b || !s->w) { free(s->a); free(s->b); free(s->w); free(s); return NULL; }
    return s;
}

void rs_kde_scratch_free(kde_scratch *s) {
    if (!s) return;
    free(s->a);
    free(s->b);
    free(s->w);
    free(s);
}

/* ---------------------------------------------------------------- the focus depth */

void rs_focus_add(rs_focus_moments *m, const cls_slab *sl, cls_vec3 start, double f) {
    m->w += f;
    m->depth += f * sl->sign * (sl->w - cls_v3_get(start, sl->axis));
}

/* The flux-weighted mean depth below the face of the start points of the rays that leave
 * through it, clamped to [0, dmax]. (The depth that minimises the spread of x0, cov(u, tau) /
 * var(tau), is biased low: a slab keeps the steep rays of the emitter's near side only, which
 * correlates start point and tangent — on the disk it gave 0.60 of the true depth.) */
double rs_focus_depth(const rs_focus_moments *m, double dmax) {
    if (!(m->w > 0)) return 0.0;
    double d = m->depth / m->w;
    if (!(d > 0)) return 0.0;
    return d > dmax ? dmax : d;
}
