/* Linear HDR merge of exposure brackets and the coverage of a measurement set
 * (docs/MEASUREMENT_SET.md, "HDR merge" and "Coverage"). */
#include "cls_acquire.h"
#include "internal_mset.h"

#include <pthread.h>

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

void cls_hdr_free(cls_hdr *h) {
    if (!h) return;
    free(h->rate);
    free(h->var);
    memset(h, 0, sizeof *h);
}

/* ---------------------------------------------------------------- merge */

cls_status cls_hdr_merge(cls_hdr *out, cls_ctx *ctx, const cls_hdr_params *hp, size_t n,
                         const cls_image *raw, const cls_image *dark, const double *exposure_s,
                         const double *gain) {
    if (!out) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_hdr_merge: NULL output");
    memset(out, 0, sizeof *out);
    if (!hp || !raw || !exposure_s || n == 0)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_hdr_merge: no exposures or no parameters");
    if (!(hp->saturation_dn > 0) || !(hp->conversion_gain_e_per_dn > 0) || !isfinite(hp->conversion_gain_e_per_dn) ||
        !(hp->read_noise_dn >= 0) || !isfinite(hp->read_noise_dn) || hp->dark_frames_averaged < 1)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0,
                         "cls_hdr_merge: invalid camera parameters (saturation %g DN, conversion gain %g e/DN, read noise %g DN, %d dark frames)",
                         hp->saturation_dn, hp->conversion_gain_e_per_dn, hp->read_noise_dn, hp->dark_frames_averaged);
    int w = raw[0].w, h = raw[0].h;
    size_t npix = 0;
    if (w < 1 || h < 1 || !cls_size_mul(&npix, (size_t)w, (size_t)h) || npix > cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, NULL, 0, "cls_hdr_merge: image of %d x %d pixels is empty or beyond the limit", w, h);
    for (size_t i = 0; i < n; i++) {
        if (!raw[i].data || raw[i].w != w || raw[i].h != h)
            return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_hdr_merge: exposure %zu is %d x %d, exposure 0 is %d x %d", i,
                             raw[i].w, raw[i].h, w, h);
        if (dark && (!dark[i].data || dark[i].w != w || dark[i].h != h))
            return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_hdr_merge: dark %zu is %d x %d, the images are %d x %d", i,
                             dark[i].w, dark[i].h, w, h);
        double g = gain ? gain[i] : 1.0;
        if (!(exposure_s[i] > 0) || !isfinite(exposure_s[i]) || !(g > 0) || !isfinite(g))
            return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_hdr_merge: exposure %zu has time %g s and gain %g (both must be > 0)",
                             i, exposure_s[i], g);
    }
    out->rate = malloc(npix * sizeof(float));
    out->var = malloc(npix * sizeof(float));
    if (!out->rate || !out->var) {
        cls_hdr_free(out);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for a %d x %d merge", w, h);
    }
    out->w = w;
    out->h = h;

    /* Per exposure: tg = t g, and the variance's constant part. Without darks (dark == NULL)
     * nothing is subtracted and the dark's own noise term drops out. */
    double *tg = malloc(n * sizeof(double));
    if (!tg) {
        cls_hdr_free(out);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    }
    for (size_t i = 0; i < n; i++) tg[i] = exposure_s[i] * (gain ? gain[i] : 1.0);
    const double sat = hp->saturation_dn;
    const double sr = hp->read_noise_dn;
    const double near_dark = 3.0 * sr; /* DN; read noise taken independent of gain */
    const double read_var = sr * sr * (dark ? 1.0 + 1.0 / hp->dark_frames_averaged : 1.0);
    const double inv_ke = 1.0 / hp->conversion_gain_e_per_dn;
    size_t n_valid = 0, n_saturated = 0;

#pragma omp parallel for schedule(static) reduction(+ : n_valid, n_saturated)
    for (int y = 0; y < h; y++) {
        for (int x = 0; x < w; x++) {
            size_t k = (size_t)y * (size_t)w + (size_t)x;
            double sw = 0, swr = 0; /* sums of weights and weighted rates */
            int usable = 0, saturated = 0;
            size_t longest = n; /* the non-saturated exposure with the largest t g */
            for (size_t i = 0; i < n; i++) {
                double r = raw[i].data[k];
                if (!isfinite(r)) continue; /* a broken value is no measurement */
                if (r >= sat) { saturated++; continue; }
                if (longest == n || tg[i] > tg[longest]) longest = i;
            }
            /* When even the longest usable exposure is near dark, it alone is kept (below):
             * a shorter one that noise lifted above the threshold would be far less precise. */
            int dark_pixel = longest < n && raw[longest].data[k] - (dark ? dark[longest].data[k] : 0.0) < near_dark;
            for (size_t i = 0; i < n && !dark_pixel; i++) {
                double r = raw[i].data[k];
                if (!isfinite(r) || r >= sat) continue;
                double g = gain ? gain[i] : 1.0;
                double s = r - (dark ? dark[i].data[k] : 0.0);
                if (s < near_dark) continue;
                double v = (s * g * inv_ke + read_var) / (tg[i] * tg[i]);
                double wgt = v > 0 ? 1.0 / v : 1e300;
                sw += wgt;
                swr += wgt * (s / tg[i]);
                usable++;
            }
            if (usable == 0 && longest < n) {
                /* The longest non-saturated exposure is near dark: keep it alone. */
                double g = gain ? gain[longest] : 1.0;
                double s = raw[longest].data[k] - (dark ? dark[longest].data[k] : 0.0);
                double v = ((s > 0 ? s : 0.0) * g * inv_ke + read_var) / (tg[longest] * tg[longest]);
                out->rate[k] = (float)(s / tg[longest]);
                out->var[k] = (float)v;
                n_valid++;
            } else if (usable > 0) {
                out->rate[k] = (float)(swr / sw);
                out->var[k] = (float)(1.0 / sw);
                n_valid++;
            } else {
                out->rate[k] = NAN;
                out->var[k] = NAN;
                if ((size_t)saturated == n) n_saturated++;
            }
        }
    }
    free(tg);
    out->n_valid = n_valid;
    out->n_saturated = n_saturated;
    return CLS_OK;
}

/* Crops a sensor-sized image to the window in place (rows move forward, so no overlap). */
static void crop_in_place(cls_image *im, const int roi[4]) {
    if (roi[0] == 0 && roi[1] == 0 && roi[2] == im->w && roi[3] == im->h) return;
    for (int y = 0; y < roi[3]; y++)
        memmove(im->data + (size_t)y * (size_t)roi[2], im->data + (size_t)(y + roi[1]) * (size_t)im->w + (size_t)roi[0],
                (size_t)roi[2] * sizeof(float));
    im->w = roi[2];
    im->h = roi[3];
}

/* Re-records the context's error with `what` in front ("frame 12: path: ..."). */
static cls_status prefix_error(cls_ctx *ctx, cls_status st, const char *what) {
    char msg[2048];
    snprintf(msg, sizeof msg, "%s", cls_ctx_message(ctx));
    return cls_error(ctx, st, NULL, 0, "%s: %s", what, msg);
}

/* ---------------------------------------------------------------- dark-frame cache */

#define DARK_CACHE_MAX 64 /* distinct dark files kept decoded; beyond, they are re-read */

typedef struct dark_entry { char *path; cls_image im; } dark_entry;
struct cls_dark_cache {
    pthread_mutex_t mu;
    size_t n;
    dark_entry e[DARK_CACHE_MAX];
};

struct cls_dark_cache *cls_dark_cache_new(void) {
    struct cls_dark_cache *c = calloc(1, sizeof *c);
    if (c && pthread_mutex_init(&c->mu, NULL) != 0) { free(c); c = NULL; }
    return c;
}

void cls_dark_cache_free(struct cls_dark_cache *c) {
    if (!c) return;
    for (size_t i = 0; i < c->n; i++) { free(c->e[i].path); cls_image_free(&c->e[i].im); }
    pthread_mutex_destroy(&c->mu);
    free(c);
}

/* The window `roi` of a sensor-sized dark into *out (owned by the caller): decoded once per
 * file under the cache's lock, copied out per bracket. */
static cls_status cached_dark(struct cls_dark_cache *c, cls_image *out, cls_ctx *ctx, const char *path, int w, int h,
                              const int roi[4]) {
    cls_status st = CLS_OK;
    pthread_mutex_lock(&c->mu);
    const cls_image *im = NULL;
    for (size_t i = 0; i < c->n && !im; i++)
        if (strcmp(c->e[i].path, path) == 0) im = &c->e[i].im;
    cls_image tmp = {0, 0, NULL};
    if (!im) {
        st = cls_raw_read(&tmp, ctx, path, w, h);
        if (!st && c->n < DARK_CACHE_MAX) {
            char *p = malloc(strlen(path) + 1);
            if (p) {
                strcpy(p, path);
                c->e[c->n].path = p;
                c->e[c->n].im = tmp;
                im = &c->e[c->n++].im;
                tmp.data = NULL;
            }
        }
        if (!st && !im) im = &tmp; /* cache full: use this copy once */
    }
    if (!st) {
        size_t bytes = (size_t)roi[2] * (size_t)roi[3] * sizeof(float);
        out->data = malloc(bytes);
        if (!out->data) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
        else {
            out->w = roi[2];
            out->h = roi[3];
            for (int y = 0; y < roi[3]; y++)
                memcpy(out->data + (size_t)y * (size_t)roi[2], im->data + (size_t)(y + roi[1]) * (size_t)im->w + (size_t)roi[0],
                       (size_t)roi[2] * sizeof(float));
        }
    }
    pthread_mutex_unlock(&c->mu);
    cls_image_free(&tmp);
    return st;
}

cls_status cls_mset_merge(cls_hdr *out, cls_ctx *ctx, const cls_mset *set,
                          const cls_mset_exposure *exps, size_t n, const int roi_in[4], const char *what) {
    if (!out) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_mset_merge: NULL output");
    memset(out, 0, sizeof *out);
    if (!what) what = "bracket";
    if (!set || (!exps && n)) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_mset_merge: NULL set or exposures");
    if (n == 0) return cls_error(ctx, CLS_ERR_INPUT, set->manifest_path, 0, "%s: no exposures", what);
    int roi[4] = {0, 0, set->width, set->height};
    if (roi_in) memcpy(roi, roi_in, sizeof roi);
    if (roi[0] < 0 || roi[1] < 0 || roi[2] < 1 || roi[3] < 1 || roi[0] > set->width - roi[2] || roi[1] > set->height - roi[3])
        return cls_error(ctx, CLS_ERR_USAGE, set->manifest_path, 0, "%s: window [%d, %d, %d, %d] is not inside the %d x %d sensor",
                         what, roi[0], roi[1], roi[2], roi[3], set->width, set->height);
    /* Every dark must be named and exist before any image is decoded. */
    for (size_t i = 0; i < n; i++) {
        struct stat sb;
        if (!exps[i].file || !*exps[i].file)
            return cls_error(ctx, CLS_ERR_INPUT, set->manifest_path, 0, "%s: exposure %zu has no image file", what, i);
        if (!exps[i].dark || !*exps[i].dark)
            return cls_error(ctx, CLS_ERR_INPUT, set->manifest_path, 0,
                             "%s: exposure %zu (%s) has no dark frame — every exposure needs one", what, i, exps[i].file);
        int rs = stat(exps[i].dark, &sb);
        if (rs != 0 || !S_ISREG(sb.st_mode))
            return cls_error(ctx, CLS_ERR_IO, NULL, 0, "%s: %s: dark frame of exposure %zu not found (%s)", what, exps[i].dark,
                             i, rs != 0 ? strerror(errno) : "not a regular file");
    }

    cls_image *raw = calloc(n, sizeof *raw), *dark = calloc(n, sizeof *dark);
    double *t = malloc(n * sizeof(double)), *g = malloc(n * sizeof(double));
    struct cls_dark_cache *cache = set->dark_cache;
    cls_status st = CLS_OK;
    if (!raw || !dark || !t || !g) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    for (size_t i = 0; i < n && st == CLS_OK; i++) {
        t[i] = exps[i].exposure_s;
        g[i] = exps[i].gain;
        st = cls_raw_read(&raw[i], ctx, exps[i].file, roi[2], roi[3]);
        if (st) { st = prefix_error(ctx, st, what); break; }
        /* darks are often shared between exposures: decode each file once */
        size_t same = i;
        for (size_t j = 0; j < i; j++)
            if (strcmp(exps[j].dark, exps[i].dark) == 0) { same = j; break; }
        if (same < i) {
            size_t bytes = (size_t)roi[2] * (size_t)roi[3] * sizeof(float);
            dark[i].data = malloc(bytes);
            if (!dark[i].data) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); break; }
            memcpy(dark[i].data, dark[same].data, bytes);
            dark[i].w = roi[2];
            dark[i].h = roi[3];
            continue;
        }
        if (cache) {
            st = cached_dark(cache, &dark[i], ctx, exps[i].dark, set->width, set->height, roi);
            if (st) { st = prefix_error(ctx, st, what); break; }
            continue;
        }
        st = cls_raw_read(&dark[i], ctx, exps[i].dark, set->width, set->height);
        if (st) { st = prefix_error(ctx, st, what); break; }
        crop_in_place(&dark[i], roi);
    }
    if (st == CLS_OK) {
        cls_hdr_params hp = {set->saturation_dn, set->conversion_gain_e_per_dn, set->read_noise_dn, set->dark_frames_averaged};
        st = cls_hdr_merge(out, ctx, &hp, n, raw, dark, t, g);
        if (st) st = prefix_error(ctx, st, what);
    }
    if (st == CLS_OK && out->n_saturated == (size_t)out->w * (size_t)out->h) {
        cls_hdr_free(out);
        st = cls_error(ctx, CLS_ERR_INPUT, set->manifest_path, 0, "%s: saturated everywhere (all %zu exposures); shorten the exposure",
                       what, n);
    }
    for (size_t i = 0; i < n; i++) {
        if (raw) cls_image_free(&raw[i]);
        if (dark) cls_image_free(&dark[i]);
    }
    free(raw);
    free(dark);
    free(t);
    free(g);
    if (st) cls_hdr_free(out);
    return st;
}

/* ---------------------------------------------------------------- coverage */

#define COVERAGE_PROBES 20000
#define CAP_DEG 20.0

/* Angle (deg) from unit u to the nearest of the n unit directions d. */
static double nearest_deg(const cls_vec3 *d, size_t n, cls_vec3 u, size_t skip) {
    double best = -2.0;
    for (size_t j = 0; j < n; j++) {
        if (j == skip) continue;
        double c = cls_v3_dot(u, d[j]);
        if (c > best) best = c;
    }
    if (best > 1.0) best = 1.0;
    return best < -1.5 ? 180.0 : acos(best) * 180.0 / CLS_PI;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

void cls_mset_coverage_of(const cls_mset *set, const cls_rig *rig, cls_mset_coverage *out) {
    if (!out) return;
    out->max_gap_deg = 180.0;
    out->worst_direction = cls_v3(0, 0, -1);
    out->cap_spacing_deg = 0.0;
    if (!set || set->n_frames == 0) return;
    cls_rig nominal;
    if (!rig) {
        /* no rig given: the set's own nominal geometry */
        double f_px = set->pixel_pitch_m > 0 ? set->focal_length_m / set->pixel_pitch_m : 1.0;
        cls_rig_nominal(&nominal, set->width, set->height, f_px, set->nominal_distance_m);
        rig = &nominal;
    }
    size_t n = set->n_frames;
    cls_vec3 *d = malloc(n * sizeof *d);
    if (!d) return; /* no memory: the "nothing covered" answer stands */
    for (size_t i = 0; i < n; i++)
        d[i] = cls_v3_norm(cls_rig_camera_in_lamp(rig->p, set->frames[i].outer_deg, set->frames[i].inner_deg));

    /* Largest gap: brute force over a Fibonacci sphere (probe spacing about 1.4 deg), then a
     * local pattern search from the worst probe, since the true maximum lies between probes. */
    const double golden = CLS_PI * (3.0 - sqrt(5.0));
    double best_gap = -1.0;
    int best_k = 0;
#pragma omp parallel
    {
        double my_gap = -1.0;
        int my_k = 0;
#pragma omp for schedule(static) nowait
        for (int k = 0; k < COVERAGE_PROBES; k++) {
            double z = 1.0 - (2.0 * k + 1.0) / COVERAGE_PROBES, r = sqrt(1.0 - z * z), phi = golden * k;
            double gap = nearest_deg(d, n, cls_v3(r * cos(phi), r * sin(phi), z), n);
            if (gap > my_gap) { my_gap = gap; my_k = k; }
        }
#pragma omp critical(cls_coverage)
        if (my_gap > best_gap || (my_gap == best_gap && my_k < best_k)) { best_gap = my_gap; best_k = my_k; }
    }
    double z = 1.0 - (2.0 * best_k + 1.0) / COVERAGE_PROBES, r = sqrt(1.0 - z * z), phi = golden * best_k;
    cls_vec3 u = cls_v3(r * cos(phi), r * sin(phi), z);
    double step = 1.0 * CLS_PI / 180.0;
    while (step > 1e-6) {
        /* two tangent directions at u */
        cls_vec3 a = fabs(u.z) < 0.9 ? cls_v3(0, 0, 1) : cls_v3(1, 0, 0);
        cls_vec3 e1 = cls_v3_norm(cls_v3_cross(u, a)), e2 = cls_v3_cross(u, e1);
        int moved = 0;
        for (int m = 0; m < 8; m++) {
            double ang = m * CLS_PI / 4.0;
            cls_vec3 t = cls_v3_add(cls_v3_scale(e1, cos(ang)), cls_v3_scale(e2, sin(ang)));
            cls_vec3 v = cls_v3_norm(cls_v3_add(cls_v3_scale(u, cos(step)), cls_v3_scale(t, sin(step))));
            double gap = nearest_deg(d, n, v, n);
            if (gap > best_gap) { best_gap = gap; u = v; moved = 1; }
        }
        if (!moved) step *= 0.5;
    }
    out->max_gap_deg = best_gap;
    out->worst_direction = u;

    /* Spacing in the cap: median nearest-other-frame angle over the frames within 20 deg of +z. */
    double cos_cap = cos(CAP_DEG * CLS_PI / 180.0);
    size_t m = 0;
    double *sp = malloc(n * sizeof *sp);
    if (sp && n >= 2) {
        for (size_t i = 0; i < n; i++)
            if (d[i].z >= cos_cap) sp[m++] = nearest_deg(d, n, d[i], i);
        if (m >= 2) {
            qsort(sp, m, sizeof *sp, cmp_double);
            out->cap_spacing_deg = m % 2 ? sp[m / 2] : 0.5 * (sp[m / 2 - 1] + sp[m / 2]);
        }
    }
    free(sp);
    free(d);
}
