/* Synthetic lamps: the registry, the public cls_lamp_* entry points, and the numerics the
 * lamps share (Gauss-Legendre nodes, adaptive Gauss-Kronrod, direction sampling). The
 * lamps themselves live in lamp_<name>.c; docs/LAMPS.md states their physics and errors. */
#include "lamp_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Adding a lamp: write lamp_<name>.c with its init function and add a row here. */
static const struct {
    const char *name;
    cls_status (*init)(cls_lamp *lamp, cls_ctx *ctx);
} registry[] = {
    {"disk", cls__lamp_disk_init},
    {"parabolic", cls__lamp_parabolic_init},
    {"projector", cls__lamp_projector_init},
};
#define NREG (sizeof registry / sizeof registry[0])

size_t cls_lamp_count(void) { return NREG; }
const char *cls_lamp_name_at(size_t i) { return i < NREG ? registry[i].name : NULL; }

cls_status cls_lamp_create(cls_lamp **out, cls_ctx *ctx, const char *name) {
    if (!out) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_lamp_create: out is NULL");
    *out = NULL;
    size_t k = NREG;
    for (size_t i = 0; i < NREG && name; i++)
        if (strcmp(name, registry[i].name) == 0) k = i;
    if (k == NREG) {
        char list[256];
        size_t n = 0;
        list[0] = 0;
        for (size_t i = 0; i < NREG; i++) {
            int m = snprintf(list + n, sizeof list - n, "%s%s", i ? ", " : "", registry[i].name);
            if (m < 0 || (size_t)m >= sizeof list - n) break;
            n += (size_t)m;
        }
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "unknown lamp '%s' — known lamps: %s",
                         name ? name : "(null)", list);
    }
    cls_lamp *l = calloc(1, sizeof *l);
    if (!l) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory creating lamp '%s'", name);
    l->quantity = CLS_LUMINANCE;
    cls_status st = registry[k].init(l, ctx);
    if (st != CLS_OK) {
        cls_lamp_free(l);
        return st;
    }
    *out = l;
    return CLS_OK;
}

void cls_lamp_free(cls_lamp *lamp) {
    if (!lamp) return;
    if (lamp->ops && lamp->ops->destroy) lamp->ops->destroy(lamp);
    else free(lamp->impl);
    free(lamp);
}

const char *cls_lamp_name(const cls_lamp *lamp) { return lamp->name; }
const char *cls_lamp_description(const cls_lamp *lamp) { return lamp->description; }
cls_quantity cls_lamp_quantity(const cls_lamp *lamp) { return lamp->quantity; }
cls_box cls_lamp_box(const cls_lamp *lamp) { return lamp->box; }
double cls_lamp_flux(const cls_lamp *lamp) { return lamp->flux; }
double cls_lamp_flux_rel_error(const cls_lamp *lamp) { return lamp->flux_rel_error; }
size_t cls_lamp_param_count(const cls_lamp *lamp) { return lamp->nparams; }
const char *cls_lamp_param_name(const cls_lamp *lamp, size_t i) {
    return i < lamp->nparams ? lamp->param_name[i] : NULL;
}
double cls_lamp_param_value(const cls_lamp *lamp, size_t i) {
    return i < lamp->nparams ? lamp->param_value[i] : NAN;
}
double cls_lamp_radiance(const cls_lamp *lamp, cls_vec3 x, cls_vec3 w) {
    return lamp->ops->radiance(lamp, x, w);
}
double cls_lamp_intensity(const cls_lamp *lamp, cls_vec3 w) { return lamp->ops->intensity(lamp, w); }
double cls_lamp_illuminance(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n) {
    return lamp->ops->illuminance(lamp, p, n);
}
double cls_lamp_illuminance_rel_error(const cls_lamp *lamp) { return lamp->illuminance_rel_error; }

void cls_lamp_sample_rays(const cls_lamp *lamp, uint64_t seed, uint64_t stream, size_t n,
                          cls_ray *out) {
    if (!n || !out) return;
    cls_rng rng;
    cls_rng_stream(&rng, seed, stream);
    lamp->ops->sample(lamp, &rng, n, out);
}

/* ---------------------------------------------------------------- the lamp as an emitter */

static double emitter_radiance(const void *self, cls_vec3 x, cls_vec3 w) {
    const cls_lamp *lamp = self;
    return lamp->ops->radiance(lamp, x, w);
}

static void emitter_free(void *self) { cls_lamp_free(self); }

void cls_lamp_emitter(cls_emitter *out, const cls_lamp *lamp) {
    *out = (cls_emitter){.radiance = emitter_radiance, .free = NULL, .self = (void *)lamp, .box = lamp->box,
                         .quantity = lamp->quantity, .name = lamp->name};
}

cls_status cls_lamp_open_emitter(cls_emitter *out, cls_ctx *ctx, const char *name, void *user) {
    (void)user;
    cls_lamp *lamp;
    cls_status st = cls_lamp_create(&lamp, ctx, name);
    if (st) return st;
    cls_lamp_emitter(out, lamp);
    out->free = emitter_free;
    return CLS_OK;
}

/* ---------------------------------------------------------------- common numerics */

void cls__lamp_add_param(cls_lamp *lamp, const char *name, double value) {
    if (lamp->nparams >= CLS_LAMP_MAX_PARAMS) return; /* a programming error, caught by tests */
    lamp->param_name[lamp->nparams] = name;
    lamp->param_value[lamp->nparams] = value;
    lamp->nparams++;
}

cls_box cls__lamp_pad_box(cls_box b) {
    double big = cls_box_size(b);
    for (int a = 0; a < 3; a++) {
        double lo = cls_v3_get(b.min, a), hi = cls_v3_get(b.max, a);
        if (hi - lo <= 0.0) {
            double c = 0.5 * (lo + hi), h = 0.01 * big;
            cls_v3_set(&b.min, a, c - h);
            cls_v3_set(&b.max, a, c + h);
        }
    }
    return b;
}

void cls__gauss_legendre(int n, double *x, double *w) {
    /* Newton on P_n from the Tricomi initial guess; converges to full precision in a few
     * steps for every n we use (<= 256). Nodes ascending. */
    for (int i = 0; i < (n + 1) / 2; i++) {
        double z = cos(M_PI * (i + 0.75) / (n + 0.5)), pp = 1.0;
        for (int it = 0; it < 100; it++) {
            double p1 = 1.0, p2 = 0.0;
            for (int j = 1; j <= n; j++) {
                double p3 = p2;
                p2 = p1;
                p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
            }
            pp = n * (z * p1 - p2) / (z * z - 1.0);
            double dz = p1 / pp;
            z -= dz;
            if (fabs(dz) < 1e-16) break;
        }
        double wi = 2.0 / ((1.0 - z * z) * pp * pp);
        x[i] = -z;
        x[n - 1 - i] = z;
        w[i] = w[n - 1 - i] = wi;
    }
    if (n % 2) x[n / 2] = 0.0;
}

/* QUADPACK's 15-point Kronrod extension of the 7-point Gauss rule. */
static const double xgk[8] = {
    0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
    0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
    0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
    0.207784955007898467600689403773245, 0.000000000000000000000000000000000};
static const double wgk[8] = {
    0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
    0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
    0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
    0.204432940075298892414161999234649, 0.209482141084727828012999174891714};
static const double wg[4] = {
    0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
    0.381830050505118944950369775488975, 0.417959183673469387755102040816327};

static double gk15(cls__fn1 f, void *ud, double a, double b, double *err) {
    double c = 0.5 * (a + b), h = 0.5 * (b - a);
    double fc = f(c, ud);
    double rk = fc * wgk[7], rg = fc * wg[3];
    for (int j = 0; j < 7; j++) {
        double d = h * xgk[j];
        double s = f(c - d, ud) + f(c + d, ud);
        rk += wgk[j] * s;
        if (j % 2 == 1) rg += wg[j / 2] * s;
    }
    *err = fabs((rk - rg) * h);
    return rk * h;
}

/* Globally adaptive (QUADPACK QAG style): bisect the interval with the largest error
 * estimate until the sum of the estimates is below tol or `maxint` intervals exist, so
 * an unreachable tolerance costs a bounded number of evaluations. */
#define GK_MAXINT 1024
double cls__integrate(cls__fn1 f, void *ud, double a, double b, double tol, int maxint, double *err) {
    struct { double a, b, v, e; } iv[GK_MAXINT];
    if (err) *err = 0.0;
    if (!(b > a)) return 0.0;
    if (maxint < 1) maxint = 1;
    if (maxint > GK_MAXINT) maxint = GK_MAXINT;
    int n = 1;
    iv[0].a = a;
    iv[0].b = b;
    iv[0].v = gk15(f, ud, a, b, &iv[0].e);
    double tot = iv[0].e;
    while (tot > tol && n < maxint) {
        int k = 0;
        for (int i = 1; i < n; i++)
            if (iv[i].e > iv[k].e) k = i;
        double lo = iv[k].a, hi = iv[k].b, m = 0.5 * (lo + hi);
        if (!(m > lo && m < hi)) break; /* at the resolution of doubles */
        double e1, e2;
        double v1 = gk15(f, ud, lo, m, &e1), v2 = gk15(f, ud, m, hi, &e2);
        tot += e1 + e2 - iv[k].e;
        iv[k].b = m;
        iv[k].v = v1;
        iv[k].e = e1;
        iv[n].a = m;
        iv[n].b = hi;
        iv[n].v = v2;
        iv[n].e = e2;
        n++;
    }
    double sum = 0.0, es = 0.0;
    for (int i = 0; i < n; i++) {
        sum += iv[i].v;
        es += iv[i].e;
    }
    if (err) *err = es;
    return sum;
}

void cls__onb(cls_vec3 n, cls_vec3 *t, cls_vec3 *b) {
    /* Duff et al. 2017, "Building an orthonormal basis, revisited" */
    double s = n.z >= 0 ? 1.0 : -1.0;
    double a = -1.0 / (s + n.z), c = n.x * n.y * a;
    *t = cls_v3(1.0 + s * n.x * n.x * a, s * c, -s * n.x);
    *b = cls_v3(c, s + n.y * n.y * a, -n.y);
}

cls_vec3 cls__cosine_dir(cls_vec3 n, double u1, double u2) {
    cls_vec3 t, b;
    cls__onb(n, &t, &b);
    double r = sqrt(u1), ph = 2.0 * M_PI * u2;
    double z = sqrt(1.0 - u1); /* > 0 for u1 in [0, 1) */
    cls_vec3 d = cls_v3_add(cls_v3_add(cls_v3_scale(t, r * cos(ph)), cls_v3_scale(b, r * sin(ph))),
                            cls_v3_scale(n, z));
    return cls_v3_norm(d);
}
