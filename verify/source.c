/* source.c — the sources that verification, `cls render` and `cls info` evaluate
 * (cls_verify.h): a canned light source (.cls.exr), a TM-25 ray file (rays propagated to the
 * plane and binned), an exact synthetic lamp, or a far-field file. */
#include "cls_verify.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

/* Up to n first bytes of a regular file (never waits on a FIFO): how many were read, or 0
 * with *err the errno (cls_input_error says it) when the file cannot be opened. */
static size_t file_head(const char *path, void *buf, size_t n, int *err) {
    *err = 0;
    int fd = cls_open_input(path);
    if (fd < 0) { *err = errno; return 0; }
    size_t got = 0;
    while (got < n) {
        ssize_t r = read(fd, (char *)buf + got, n - got);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) break;
        got += (size_t)r;
    }
    close(fd);
    return got;
}



/* Whether s ends in suffix, ignoring case (".IES" is an IES file). */
static int has_suffix(const char *s, const char *suffix) {
    size_t n = strlen(s), m = strlen(suffix);
    return n >= m && !strcasecmp(s + n - m, suffix);
}

int cls_is_farfield_file(const char *path, int *is_ldt) {
    *is_ldt = has_suffix(path, ".ldt");
    if (*is_ldt || has_suffix(path, ".ies")) return 1;
    char line[64] = {0};
    int err;
    size_t n = file_head(path, line, sizeof line - 1, &err);
    line[n] = 0;
    return strncmp(line, "IESNA", 5) == 0 || strncmp(line, "IES:", 4) == 0;
}

static cls_status source_open(cls_source *s, cls_ctx *ctx, const char *spec, cls_diags *diags, int scan);

cls_status cls_source_open(cls_source *s, cls_ctx *ctx, const char *spec) { return source_open(s, ctx, spec, NULL, 1); }
cls_status cls_source_open_diags(cls_source *s, cls_ctx *ctx, const char *spec, cls_diags *diags) {
    return source_open(s, ctx, spec, diags, 1);
}
cls_status cls_source_open_unscanned(cls_source *s, cls_ctx *ctx, const char *spec) {
    return source_open(s, ctx, spec, NULL, 0);
}

cls_farfield *cls_source_farfield_table(cls_source *s) { return s->kind == CLS_SRC_FARFIELD ? s->ff : NULL; }

static cls_status source_open(cls_source *s, cls_ctx *ctx, const char *spec, cls_diags *diags, int scan) {
    memset(s, 0, sizeof *s);
    s->spec = spec;
    if (strncmp(spec, "lamp:", 5) == 0) {
        s->kind = CLS_SRC_LAMP;
        cls_status st = cls_lamp_create(&s->lamp, ctx, spec + 5);
        if (st) return st;
        s->quantity = cls_lamp_quantity(s->lamp);
        s->box = cls_lamp_box(s->lamp);
        return CLS_OK;
    }
    unsigned char m[4];
    int is_ldt = 0;
    if (cls_is_farfield_file(spec, &is_ldt)) {
        s->kind = CLS_SRC_FARFIELD;
        cls_status st = is_ldt ? cls_ldt_read(&s->ff, ctx, spec, diags) : cls_ies_read(&s->ff, ctx, spec, diags);
        if (st) return st;
        s->quantity = CLS_LUMINANCE;
        double w = fabs(s->ff->width_m), l = fabs(s->ff->length_m), h = fabs(s->ff->height_m);
        s->box.min = cls_v3(-0.5 * w, -0.5 * l, -0.5 * h);
        s->box.max = cls_v3(0.5 * w, 0.5 * l, 0.5 * h);
        return CLS_OK;
    }
    int err;
    size_t got = file_head(spec, m, 4, &err);
    if (err)
        return cls_error(ctx, CLS_ERR_IO, spec, 0, "cannot read the file: %s — check the path (or use lamp:NAME)",
                         cls_input_error(err));
    if (got < 4)
        return cls_error(ctx, CLS_ERR_INPUT, spec, 0,
                         "%zu bytes: too short for a canned source (.cls.exr) or a TM-25 ray file", got);
    if (m[0] == 0x76 && m[1] == 0x2f && m[2] == 0x31 && m[3] == 0x01) {
        s->kind = CLS_SRC_CANNED;
        cls_status st = cls_lf_read_exr(&s->lf, ctx, spec);
        if (st) return st;
        s->quantity = s->lf->quantity;
        s->box = s->lf->box;
        return CLS_OK;
    }
    if (memcmp(m, "TM25", 4) == 0) {
        s->kind = CLS_SRC_TM25;
        cls_status st = cls_tm25_open(&s->tm25, ctx, spec);
        if (st) return st;
        s->quantity = cls_tm25_quantity(s->tm25);
        if (scan) {
            cls_tm25_summary sum;
            st = cls_tm25_scan(s->tm25, &sum);
            if (st) return st;
            s->box = sum.bbox;
        }
        cls_tm25_ray_source(&s->whole, s->tm25, spec);
        s->rays = s->whole;
        return CLS_OK;
    }
    return cls_error(ctx, CLS_ERR_INPUT, spec, 0,
                     "not a canned light source (.cls.exr) or a TM-25 ray file — expected OpenEXR or 'TM25' magic bytes");
}

cls_source *cls_source_new(cls_ctx *ctx, const char *spec) {
    cls_source *s = calloc(1, sizeof *s);
    char *copy = spec ? strdup(spec) : NULL;
    if (!s || !copy) {
        free(s);
        free(copy);
        cls_error(ctx, CLS_ERR_NOMEM, spec, 0, "out of memory");
        return NULL;
    }
    if (cls_source_open(s, ctx, copy) != CLS_OK) {
        cls_source_close(s); /* what a failed open left (a TM-25 file whose scan failed) */
        free(s);
        free(copy);
        return NULL;
    }
    return s;
}

void cls_source_delete(cls_source *s) {
    if (!s) return;
    char *copy = (char *)s->spec; /* cls_source_new's own copy */
    cls_source_close(s);
    free(copy);
    free(s);
}

cls_source_kind cls_source_kind_of(const cls_source *s) { return s->kind; }
cls_quantity cls_source_quantity_of(const cls_source *s) { return s->quantity; }
cls_lightfield *cls_source_lightfield(cls_source *s) { return s->kind == CLS_SRC_CANNED ? s->lf : NULL; }
cls_tm25_reader *cls_source_tm25(cls_source *s) { return s->kind == CLS_SRC_TM25 ? s->tm25 : NULL; }
cls_lamp *cls_source_lamp(cls_source *s) { return s->kind == CLS_SRC_LAMP ? s->lamp : NULL; }
cls_box cls_source_box(const cls_source *s) { return s->box; }
double cls_source_default_size(const cls_source *s, double z) { return cls_receiver_default_size(s->box, z); }

void cls_source_close(cls_source *s) {
    if (s->half) cls_ray_source_half_free(&s->rays);
    cls_lf_free(s->lf);
    cls_lamp_free(s->lamp);
    cls_tm25_close(s->tm25);
    cls_farfield_free(s->ff);
    memset(s, 0, sizeof *s);
}

#define SRC_BLOCK 65536

cls_status cls_source_half(cls_source *s, cls_ctx *ctx, int parity, double *flux) {
    if (s->kind != CLS_SRC_TM25) return cls_error(ctx, CLS_ERR_USAGE, s->spec, 0, "a split half needs a TM-25 ray file");
    if (s->half) cls_ray_source_half_free(&s->rays);
    s->half = 0;
    cls_status st = cls_ray_source_half(&s->rays, ctx, &s->whole, parity);
    if (st) { s->rays = s->whole; return st; }
    s->half = 1 + (parity & 1);
    if (!flux) return CLS_OK; /* the half's flux only when asked for: it costs a pass */
    cls_ray *buf = malloc(SRC_BLOCK * sizeof(cls_ray));
    if (!buf) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    double sum = 0;
    st = s->rays.rewind(s->rays.user);
    while (!st) {
        size_t got = 0;
        st = s->rays.read(s->rays.user, buf, SRC_BLOCK, &got);
        if (st || got == 0) break;
        for (size_t i = 0; i < got; i++) sum += buf[i].flux;
    }
    free(buf);
    *flux = sum;
    return st;
}

int cls_receiver_default_sub(int n) {
    int k = n > 0 ? (256 + n - 1) / n : 8;
    return k < 2 ? 2 : k > 8 ? 8 : k;
}

const char *cls_receiver_values(const cls_source *s, const cls_receiver *pl, char *buf, size_t size) {
    if (s->kind == CLS_SRC_TM25) snprintf(buf, size, "cell means (binned rays)");
    else if (pl->sub >= 1) snprintf(buf, size, "cell means (%d x %d points per cell)", pl->sub, pl->sub);
    else snprintf(buf, size, "point values at cell centres");
    return buf;
}

/* The source's illuminance at p (normal -z); ou, ov place a canned source's uv quadrature
 * points in their cells (0.5: the centres, with 2 x 2 points a cell for a single point). */
static double point_value(const cls_source *s, cls_vec3 p, int spread, double ou, double ov) {
    cls_vec3 normal = cls_v3(0, 0, -1);
    if (s->kind == CLS_SRC_CANNED) return spread ? cls_lf_illuminance_offset(s->lf, p, normal, 1, ou, ov) : cls_lf_illuminance(s->lf, p, normal, 2);
    if (s->kind == CLS_SRC_LAMP) return cls_lamp_illuminance(s->lamp, p, normal);
    /* the far field as a point source at the origin: E = I cos / d^2 */
    double d = cls_v3_len(p);
    return d > 0 ? cls_farfield_intensity(s->ff, cls_v3_scale(p, 1 / d)) * (p.z / d) / (d * d) : 0;
}

double cls_receiver_default_size(cls_box box, double z) {
    double ex = box.max.x - box.min.x, ey = box.max.y - box.min.y, d = z - box.max.z;
    return (ex > ey ? ex : ey) + 2 * (d > 0 ? d : z) * tan(60 * CLS_PI / 180);
}

double cls_receiver_cell_mean(const cls_receiver *pl, int i, int j, int k, double (*f)(const void *user, cls_vec3 p, int m),
                     const void *user) {
    double cell = pl->size_m / pl->n, x0 = -0.5 * pl->size_m + i * cell, y0 = -0.5 * pl->size_m + j * cell;
    double sum = 0;
    for (int b = 0; b < k; b++)
        for (int a = 0; a < k; a++) sum += f(user, cls_v3(x0 + (a + 0.5) * cell / k, y0 + (b + 0.5) * cell / k, pl->z_m), b * k + a);
    return sum / (k * k);
}

/* Point m of a cell mean, its uv offsets from the R2 sequence (Roberts 2018), which spreads
 * the k^2 offset pairs evenly over the unit square. */
static double spread_value(const void *user, cls_vec3 p, int m) {
    double ou = fmod(0.5 + m * 0.7548776662466927, 1.0), ov = fmod(0.5 + m * 0.5698402909980532, 1.0);
    return point_value(user, p, 1, ou, ov);
}
static double centre_value(const void *user, cls_vec3 p, int m) {
    (void)m;
    return point_value(user, p, 0, 0.5, 0.5);
}

/* Cell (i, j): its centre value (k = 0) or the mean of k x k points. */
static double cell_value(const cls_source *s, const cls_receiver *pl, int i, int j, int k) {
    if (k < 1) return point_value(s, cls_receiver_point(pl, i, j), 0, 0.5, 0.5);
    return cls_receiver_cell_mean(pl, i, j, k, k > 1 ? spread_value : centre_value, s);
}

cls_status cls_source_receiver(cls_source *s, cls_ctx *ctx, const cls_receiver *pl, double *E, double *noise2, double *quad) {
    int n = pl->n;
    size_t cells = (size_t)n * (size_t)n;
    if (noise2) memset(noise2, 0, cells * sizeof(double));
    if (quad) *quad = s->kind == CLS_SRC_TM25 ? 0 : NAN;
    if (s->kind != CLS_SRC_TM25) {
        int k = pl->sub;
#pragma omp parallel for schedule(dynamic, 4)
        for (long c = 0; c < (long)cells; c++) E[c] = cell_value(s, pl, (int)(c % n), (int)(c / n), k);
        if (quad && k > 1) {
            double d2 = 0, r2 = 0;
#pragma omp parallel for schedule(dynamic, 4) reduction(+ : d2, r2)
            for (long c = 0; c < (long)cells; c++) {
                double e = cell_value(s, pl, (int)(c % n), (int)(c / n), 0) - E[c];
                d2 += e * e;
                r2 += E[c] * E[c];
            }
            *quad = r2 > 0 ? sqrt(d2 / r2) / (k * k - 1) : 0;
        } else if (quad && k == 1)
            *quad = NAN;
        return CLS_OK;
    }
    /* TM-25: propagate each ray to the plane and bin its flux */
    memset(E, 0, cells * sizeof(double));
    cls_ray *buf = malloc(SRC_BLOCK * sizeof(cls_ray));
    if (!buf) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    cls_status st = s->rays.rewind(s->rays.user);
    double cell = pl->size_m / n, area = cell * cell, half = 0.5 * pl->size_m;
    while (!st) {
        size_t got = 0;
        st = s->rays.read(s->rays.user, buf, SRC_BLOCK, &got);
        if (st || got == 0) break;
        for (size_t i = 0; i < got; i++) {
            const cls_ray *r = &buf[i];
            if (!(r->d.z > 0) || r->p.z >= pl->z_m) continue;
            double t = (pl->z_m - r->p.z) / r->d.z;
            double x = r->p.x + t * r->d.x + half, y = r->p.y + t * r->d.y + half;
            if (!(x >= 0 && y >= 0)) continue;
            long ix = (long)(x / cell), iy = (long)(y / cell);
            if (ix >= n || iy >= n) continue;
            size_t c = (size_t)iy * n + (size_t)ix;
            E[c] += r->flux / area;
            if (noise2) noise2[c] += r->flux * r->flux / (area * area);
        }
    }
    free(buf);
    return st;
}

static double lf_ff_cell(cls_lightfield *lf, double c0, double c1, double g0, double g1) {
    /* 3 x 3 points per cell, weighted by solid angle (sin gamma) */
    double sum = 0, wsum = 0;
    for (int a = 0; a < 3; a++) {
        double g = g0 + (g1 - g0) * (a + 0.5) / 3;
        double w = sin(g * CLS_PI / 180);
        for (int b = 0; b < 3; b++) {
            double c = c0 + (c1 - c0) * (b + 0.5) / 3;
            sum += w * cls_lf_intensity(lf, cls_dir_from_cgamma(c, g), 2);
            wsum += w;
        }
    }
    return wsum > 0 ? sum / wsum : 0;
}

static void ff_cell_bounds(int c, int g, double *c0, double *c1, double *g0, double *g1) {
    *c0 = c * 5.0 - 2.5; *c1 = c * 5.0 + 2.5;
    *g0 = g * 5.0 - 2.5; *g1 = g * 5.0 + 2.5;
    if (*g0 < 0) *g0 = 0;
    if (*g1 > 180) *g1 = 180;
}

cls_status cls_source_farfield(cls_source *s, cls_ctx *ctx, int cell_avg, double *I, double *var) {
    size_t cells = CLS_VERIFY_FF_NC * CLS_VERIFY_FF_NG;
    if (var)
        for (size_t k = 0; k < cells; k++) var[k] = NAN;
    if (s->kind == CLS_SRC_FARFIELD) {
        for (size_t k = 0; k < cells; k++)
            I[k] = cls_farfield_intensity(s->ff, cls_dir_from_cgamma((double)(k % CLS_VERIFY_FF_NC) * 5.0, (double)(k / CLS_VERIFY_FF_NC) * 5.0));
        return CLS_OK;
    }
    if (s->kind == CLS_SRC_CANNED || s->kind == CLS_SRC_LAMP) {
#pragma omp parallel for schedule(dynamic, 4)
        for (long k = 0; k < (long)cells; k++) {
            int c = (int)(k % CLS_VERIFY_FF_NC), g = (int)(k / CLS_VERIFY_FF_NC);
            if (s->kind == CLS_SRC_LAMP) {
                I[k] = cls_lamp_intensity(s->lamp, cls_dir_from_cgamma(c * 5.0, g * 5.0));
            } else if (cell_avg) {
                double c0, c1, g0, g1;
                ff_cell_bounds(c, g, &c0, &c1, &g0, &g1);
                I[k] = lf_ff_cell(s->lf, c0, c1, g0, g1);
            } else {
                I[k] = cls_lf_intensity(s->lf, cls_dir_from_cgamma(c * 5.0, g * 5.0), 2);
            }
        }
        return CLS_OK;
    }
    memset(I, 0, cells * sizeof(double));
    if (var) memset(var, 0, cells * sizeof(double));
    cls_ray *buf = malloc(SRC_BLOCK * sizeof(cls_ray));
    if (!buf) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    cls_status st = s->rays.rewind(s->rays.user);
    while (!st) {
        size_t got = 0;
        st = s->rays.read(s->rays.user, buf, SRC_BLOCK, &got);
        if (st || got == 0) break;
        for (size_t i = 0; i < got; i++) {
            double C, G;
            cls_dir_to_cgamma(buf[i].d, &C, &G);
            int g = (int)floor(G / 5.0 + 0.5), c = (int)floor(C / 5.0 + 0.5) % CLS_VERIFY_FF_NC;
            if (g >= CLS_VERIFY_FF_NG) g = CLS_VERIFY_FF_NG - 1;
            I[(size_t)g * CLS_VERIFY_FF_NC + c] += buf[i].flux;
            if (var) var[(size_t)g * CLS_VERIFY_FF_NC + c] += buf[i].flux * buf[i].flux;
        }
    }
    free(buf);
    for (int g = 0; g < CLS_VERIFY_FF_NG; g++) {
        double c0, c1, g0, g1;
        ff_cell_bounds(0, g, &c0, &c1, &g0, &g1);
        double omega = (5.0 * CLS_PI / 180) * (cos(g0 * CLS_PI / 180) - cos(g1 * CLS_PI / 180));
        for (int c = 0; c < CLS_VERIFY_FF_NC; c++) {
            I[(size_t)g * CLS_VERIFY_FF_NC + c] /= omega;
            if (var) var[(size_t)g * CLS_VERIFY_FF_NC + c] /= omega * omega;
        }
    }
    return st;
}

double cls_verify_ff_lookup(const double *I, cls_vec3 w) {
    double C, G;
    cls_dir_to_cgamma(w, &C, &G);
    double gc = G / 5.0, cc = C / 5.0;
    int g0 = (int)floor(gc), c0 = (int)floor(cc);
    double fg = gc - g0, fc = cc - c0;
    if (g0 >= CLS_VERIFY_FF_NG - 1) { g0 = CLS_VERIFY_FF_NG - 2; fg = 1; }
    int c1 = (c0 + 1) % CLS_VERIFY_FF_NC;
    c0 %= CLS_VERIFY_FF_NC;
    const double *r0 = I + (size_t)g0 * CLS_VERIFY_FF_NC, *r1 = r0 + CLS_VERIFY_FF_NC;
    return (1 - fg) * ((1 - fc) * r0[c0] + fc * r0[c1]) + fg * ((1 - fc) * r1[c0] + fc * r1[c1]);
}

double cls_rel_l2(const double *a, const double *ref, size_t n) {
    double num = 0, den = 0;
    for (size_t i = 0; i < n; i++) {
        double d = a[i] - ref[i];
        num += d * d;
        den += ref[i] * ref[i];
    }
    return den > 0 ? sqrt(num / den) : NAN;
}
