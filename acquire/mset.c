/* Camera measurement sets: reading and writing manifest.json (docs/MEASUREMENT_SET.md).
 *
 * The reader parses with json-c's tokener so that a syntax error can name its line and
 * column, then walks the document with one checking getter per kind of value. Every error
 * names the manifest, the field as a key path (`frames[12].exposures[0].exposure_s`) and what
 * was expected; unknown keys are warnings naming their path. Image files are only stat()ed
 * here (decoding them is cls_raw_read's job, when a bracket is merged). */
#define _XOPEN_SOURCE 700 /* realpath */
#include "cls_acquire.h"
#include "internal_mset.h"

#include <errno.h>
#include <json-c/json.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define MSET_FORMAT "cls-measurement-set"
#define MSET_VERSION 1
#define MSET_GONIO_TYPE "lamp-rotating-two-axis"
#define MSET_MAX_MANIFEST ((size_t)256 << 20) /* 1e6 frames of 5 exposures: about 200 MiB */
#define MSET_MAX_FRAMES 1000000
#define MSET_MAX_IMAGES 5000000               /* exposures of all lamp frames together */
#define MSET_MAX_MEMBERS 64                   /* members of the top-level object */
#define MSET_MAX_VALUE ((size_t)4 << 20)      /* bytes of one top-level member other than the
                                                 frame lists, or of one frame */
#define MSET_MAX_EXPOSURES 64                 /* per bracket */
#define MSET_MAX_SENSOR 65536                 /* pixels along one side */
#define MSET_ANGLE_TOL 1e-9                   /* degrees, for the range checks */
#define KP 256                                /* key path buffer */

/* ---------------------------------------------------------------- reading */

/* The manifest's text and its top-level members, found by a scan (cls_json_value_end):
 * json-c (about 40 bytes of memory per byte of JSON) parses one member or one frame at a time,
 * never the whole text, so the memory is the text plus the set (docs/MEASUREMENT_SET.md). */
typedef struct mmember {
    char *key;            /* decoded */
    size_t key_at;        /* offset of the key's opening quote */
    size_t at, end;       /* the value: buf[at .. end) */
} mmember;

typedef struct mparse {
    cls_ctx *ctx;
    const char *mpath; /* the manifest, for messages */
    const char *dir;   /* the set directory, to resolve file names */
    cls_path_cache paths; /* its real path and the last image folder's (owned) */
    const char *buf;   /* the text */
    size_t len;
    json_tokener *tok;
    size_t n;          /* members, in the order of the text */
    mmember m[MSET_MAX_MEMBERS];
} mparse;

/* An error about the field at key path `kp`: "manifest.json: kp: what". */
static cls_status bad(mparse *p, cls_status st, const char *kp, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
static cls_status bad(mparse *p, cls_status st, const char *kp, const char *fmt, ...) {
    char msg[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return cls_error(p->ctx, st, p->mpath, 0, "%s: %s", kp, msg);
}

/* "parent.key" (or "key" at the top). */
static void join_key(char *kp, const char *parent, const char *key) {
    size_t i = 0;
    for (; parent && *parent && i < KP - 1; parent++) kp[i++] = *parent;
    if (i && i < KP - 1) kp[i++] = '.';
    for (; *key && i < KP - 1; key++) kp[i++] = *key;
    kp[i] = 0;
}

/* A short description of a JSON value for "found ..." in messages. */
static const char *describe(json_object *v, char *buf, size_t cap) {
    switch (json_object_get_type(v)) {
    case json_type_null: return "null";
    case json_type_boolean: return json_object_get_boolean(v) ? "true" : "false";
    case json_type_int:
    case json_type_double: snprintf(buf, cap, "%.10g", json_object_get_double(v)); return buf;
    case json_type_string: snprintf(buf, cap, "the string \"%.40s%s\"", json_object_get_string(v),
                                    json_object_get_string_len(v) > 40 ? "..." : ""); return buf;
    case json_type_array: return "an array";
    case json_type_object: return "an object";
    }
    return "an unknown value";
}

/* Warns about every key of object `o` (at path `path`) that is not in `known` (NULL-ended). */
static void check_keys(mparse *p, json_object *o, const char *path, const char *const *known) {
    json_object_object_foreach(o, key, val) {
        (void)val;
        int ok = 0;
        for (const char *const *k = known; *k && !ok; k++) ok = strcmp(*k, key) == 0;
        if (!ok) {
            char kp[KP];
            join_key(kp, path, key);
            cls_warn(p->ctx, p->mpath, 0, "unknown key %s (ignored; misspelt?)", kp);
        }
    }
}

/* The member `key` of `o`: *v = NULL when absent (an error when required). */
static cls_status member(mparse *p, json_object *o, const char *parent, const char *key, int required,
                         const char *expected, json_object **v) {
    *v = NULL;
    int present = json_object_object_get_ex(o, key, v);
    if (present && *v) return CLS_OK;
    *v = NULL;
    if (!present && !required) return CLS_OK;
    char kp[KP];
    join_key(kp, parent, key);
    return present ? bad(p, CLS_ERR_INPUT, kp, "expected %s, found null", expected)
                   : bad(p, CLS_ERR_INPUT, kp, "missing (expected %s)", expected);
}

static int is_number(json_object *v) {
    json_type t = json_object_get_type(v);
    return t == json_type_int || t == json_type_double;
}

/* A finite number with lo < x (lo_open) or lo <= x, and x <= hi. */
static cls_status check_number(mparse *p, json_object *v, const char *kp, int lo_open, double lo, double hi,
                               double *out) {
    char exp[128], buf[96];
    if (lo_open) snprintf(exp, sizeof exp, "a number > %g", lo);
    else if (isinf(lo)) snprintf(exp, sizeof exp, "a finite number");
    else snprintf(exp, sizeof exp, "a number >= %g", lo);
    if (!isinf(hi)) snprintf(exp + strlen(exp), sizeof exp - strlen(exp), " and <= %g", hi);
    if (!is_number(v)) return bad(p, CLS_ERR_INPUT, kp, "expected %s, found %s", exp, describe(v, buf, sizeof buf));
    double x = json_object_get_double(v);
    if (!isfinite(x) || (lo_open ? !(x > lo) : !(x >= lo)) || !(x <= hi))
        return bad(p, CLS_ERR_INPUT, kp, "expected %s, found %s", exp, describe(v, buf, sizeof buf));
    *out = x;
    return CLS_OK;
}

static cls_status num_field(mparse *p, json_object *o, const char *parent, const char *key, int lo_open, double lo,
                            double hi, double *out) {
    json_object *v;
    char kp[KP];
    join_key(kp, parent, key);
    cls_status st = member(p, o, parent, key, 1, "a number", &v);
    return st ? st : check_number(p, v, kp, lo_open, lo, hi, out);
}

/* An integer in [lo, hi] (a JSON number with no fractional part). */
static cls_status check_int(mparse *p, json_object *v, const char *kp, long lo, long hi, int *out) {
    char buf[96];
    double x = is_number(v) ? json_object_get_double(v) : NAN;
    if (!is_number(v) || !isfinite(x) || x != floor(x) || x < (double)lo || x > (double)hi)
        return bad(p, CLS_ERR_INPUT, kp, "expected an integer from %ld to %ld, found %s", lo, hi, describe(v, buf, sizeof buf));
    *out = (int)x;
    return CLS_OK;
}

static cls_status int_field(mparse *p, json_object *o, const char *parent, const char *key, long lo, long hi, int *out) {
    json_object *v;
    char kp[KP];
    join_key(kp, parent, key);
    cls_status st = member(p, o, parent, key, 1, "an integer", &v);
    return st ? st : check_int(p, v, kp, lo, hi, out);
}

/* A string (copied); `nonempty`: "" is an error. */
static cls_status str_field(mparse *p, json_object *o, const char *parent, const char *key, int nonempty, char **out) {
    json_object *v;
    char kp[KP], buf[96];
    join_key(kp, parent, key);
    cls_status st = member(p, o, parent, key, 1, "a string", &v);
    if (st) return st;
    if (!json_object_is_type(v, json_type_string))
        return bad(p, CLS_ERR_INPUT, kp, "expected a string, found %s", describe(v, buf, sizeof buf));
    const char *s = json_object_get_string(v);
    size_t len = (size_t)json_object_get_string_len(v);
    if (len > cls_ctx_limits(p->ctx)->max_string)
        return bad(p, CLS_ERR_LIMIT, kp, "string of %zu bytes is longer than the limit of %zu", len,
                   cls_ctx_limits(p->ctx)->max_string);
    if (strlen(s) != len) return bad(p, CLS_ERR_INPUT, kp, "the string holds a NUL character");
    if (nonempty && len == 0) return bad(p, CLS_ERR_INPUT, kp, "expected a non-empty string");
    if (!(*out = strdup(s))) return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
    return CLS_OK;
}

/* A string that must equal one of `choices` (NULL-ended); *which = its index. */
static cls_status enum_field(mparse *p, json_object *o, const char *parent, const char *key,
                             const char *const *choices, int *which) {
    char *s = NULL, kp[KP], list[256] = "";
    cls_status st = str_field(p, o, parent, key, 0, &s);
    if (st) return st;
    for (int i = 0; choices[i]; i++) {
        if (strcmp(s, choices[i]) == 0) {
            *which = i;
            free(s);
            return CLS_OK;
        }
        snprintf(list + strlen(list), sizeof list - strlen(list), "%s\"%s\"", i ? " or " : "", choices[i]);
    }
    join_key(kp, parent, key);
    st = bad(p, CLS_ERR_INPUT, kp, "expected %s, found \"%.60s\"", list, s);
    free(s);
    return st;
}

/* An object member. */
static cls_status obj_field(mparse *p, json_object *o, const char *parent, const char *key, int required,
                            json_object **out) {
    char kp[KP], buf[96];
    cls_status st = member(p, o, parent, key, required, "an object", out);
    if (st || !*out) return st;
    if (!json_object_is_type(*out, json_type_object)) {
        join_key(kp, parent, key);
        return bad(p, CLS_ERR_INPUT, kp, "expected an object, found %s", describe(*out, buf, sizeof buf));
    }
    return CLS_OK;
}

/* An array member of min..max entries (more than max is a limit error). */
static cls_status arr_field(mparse *p, json_object *o, const char *parent, const char *key, int required, size_t min,
                            size_t max, json_object **out, size_t *n) {
    char kp[KP], buf[96];
    *n = 0;
    cls_status st = member(p, o, parent, key, required, "an array", out);
    if (st || !*out) return st;
    join_key(kp, parent, key);
    if (!json_object_is_type(*out, json_type_array))
        return bad(p, CLS_ERR_INPUT, kp, "expected an array, found %s", describe(*out, buf, sizeof buf));
    *n = json_object_array_length(*out);
    if (*n > max)
        return bad(p, CLS_ERR_LIMIT, kp, "%zu entries is more than the limit of %zu", *n, max);
    if (*n < min) return bad(p, CLS_ERR_INPUT, kp, "expected at least %zu entr%s, found %zu", min, min == 1 ? "y" : "ies", *n);
    return CLS_OK;
}

/* An array of exactly n finite numbers. */
static cls_status numarr_field(mparse *p, json_object *o, const char *parent, const char *key, size_t n, double *out) {
    json_object *a;
    size_t len;
    char kp[KP], ekp[KP + 16];
    cls_status st = arr_field(p, o, parent, key, 1, 0, SIZE_MAX, &a, &len);
    if (st) return st;
    join_key(kp, parent, key);
    if (len != n) return bad(p, CLS_ERR_INPUT, kp, "expected an array of %zu numbers, found %zu entries", n, len);
    for (size_t i = 0; i < n; i++) {
        snprintf(ekp, sizeof ekp, "%s[%zu]", kp, i);
        if ((st = check_number(p, json_object_array_get_idx(a, i), ekp, 0, -INFINITY, INFINITY, &out[i]))) return st;
    }
    return CLS_OK;
}

/* An array of exactly n integers in [lo, hi]. */
static cls_status intarr_field(mparse *p, json_object *o, const char *parent, const char *key, size_t n, long lo,
                               long hi, int *out) {
    json_object *a;
    size_t len;
    char kp[KP], ekp[KP + 16];
    cls_status st = arr_field(p, o, parent, key, 1, 0, SIZE_MAX, &a, &len);
    if (st) return st;
    join_key(kp, parent, key);
    if (len != n) return bad(p, CLS_ERR_INPUT, kp, "expected an array of %zu integers, found %zu entries", n, len);
    for (size_t i = 0; i < n; i++) {
        snprintf(ekp, sizeof ekp, "%s[%zu]", kp, i);
        if ((st = check_int(p, json_object_array_get_idx(a, i), ekp, lo, hi, &out[i]))) return st;
    }
    return CLS_OK;
}

/* `rel` resolved against the set directory (absolute names stay as they are). */
static char *resolve(const char *dir, const char *rel) {
    if (rel[0] == '/' || !dir || !*dir) return strdup(rel);
    size_t n = strlen(dir) + strlen(rel) + 2;
    char *s = malloc(n);
    if (s) snprintf(s, n, "%s/%s", dir, rel);
    return s;
}

/* An image-file member: a non-empty name of an existing regular file inside the set's folder
 * (relative to it; absolute, `..` or a link out only with cls_limits.allow_outside); *out is
 * the resolved path. */
static cls_status file_field(mparse *p, json_object *o, const char *parent, const char *key, char **out) {
    char *rel = NULL, kp[KP];
    cls_status st = str_field(p, o, parent, key, 1, &rel);
    if (st) return st;
    join_key(kp, parent, key);
    int where = cls_path_inside_cached(&p->paths, p->dir, rel, out);
    if (where < 0) {
        free(rel);
        return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
    }
    if (where == 1 && !cls_ctx_limits(p->ctx)->allow_outside) {
        st = bad(p, CLS_ERR_INPUT, kp,
                 "'%s' leads outside the set's folder %s — keep the images inside it, or pass --allow-outside to read "
                 "files wherever the manifest names them", rel, p->dir ? p->dir : ".");
        free(rel);
        return st;
    }
    free(rel);
    struct stat sb;
    if (stat(*out, &sb) != 0)
        return bad(p, CLS_ERR_IO, kp, "image not found: %s (%s)", *out, strerror(errno));
    if (!S_ISREG(sb.st_mode)) return bad(p, CLS_ERR_IO, kp, "not a regular file: %s", *out);
    return CLS_OK;
}

/* The members of one exposure (its keys are checked by the caller). */
static cls_status exposure_fields(mparse *p, json_object *o, const char *path, cls_mset_exposure *e) {
    cls_status st = file_field(p, o, path, "file", &e->file);
    if (!st) st = num_field(p, o, path, "exposure_s", 1, 0.0, 1e5, &e->exposure_s);
    e->gain = 1.0; /* optional */
    json_object *g;
    if (!st) st = member(p, o, path, "gain", 0, "a number", &g);
    if (!st && g) {
        char kp[KP];
        join_key(kp, path, "gain");
        st = check_number(p, g, kp, 1, 0.0, 1e4, &e->gain);
    }
    if (!st) st = file_field(p, o, path, "dark", &e->dark);
    return st;
}

static cls_status parse_exposure(mparse *p, json_object *o, const char *path, cls_mset_exposure *e) {
    static const char *const known[] = {"file", "exposure_s", "gain", "dark", NULL};
    char buf[96];
    if (!json_object_is_type(o, json_type_object))
        return bad(p, CLS_ERR_INPUT, path, "expected an object {file, exposure_s, gain, dark}, found %s",
                   describe(o, buf, sizeof buf));
    check_keys(p, o, path, known);
    return exposure_fields(p, o, path, e);
}

/* Goniometer angles of a frame, checked against the declared ranges. */
static cls_status parse_angles(mparse *p, const cls_mset *set, json_object *o, const char *path, double *outer,
                               double *inner) {
    cls_status st = num_field(p, o, path, "outer_deg", 0, -INFINITY, INFINITY, outer);
    if (!st) st = num_field(p, o, path, "inner_deg", 0, -INFINITY, INFINITY, inner);
    if (st) return st;
    char kp[KP];
    if (*outer < set->outer_range_deg[0] - MSET_ANGLE_TOL || *outer > set->outer_range_deg[1] + MSET_ANGLE_TOL) {
        join_key(kp, path, "outer_deg");
        return bad(p, CLS_ERR_INPUT, kp, "%g is outside goniometer.outer_range_deg [%g, %g]", *outer,
                   set->outer_range_deg[0], set->outer_range_deg[1]);
    }
    if (*inner < set->inner_range_deg[0] - MSET_ANGLE_TOL || *inner > set->inner_range_deg[1] + MSET_ANGLE_TOL) {
        join_key(kp, path, "inner_deg");
        return bad(p, CLS_ERR_INPUT, kp, "%g is outside goniometer.inner_range_deg [%g, %g]", *inner,
                   set->inner_range_deg[0], set->inner_range_deg[1]);
    }
    return CLS_OK;
}

/* An exposure list member (min..max entries); allocates *out. */
static cls_status parse_exposures(mparse *p, json_object *o, const char *parent, const char *key, size_t min,
                                  size_t max, cls_mset_exposure **out, size_t *n) {
    json_object *a;
    size_t len;
    cls_status st = arr_field(p, o, parent, key, 1, min, max, &a, &len);
    if (st) return st;
    if (len == 0) return CLS_OK;
    if (!(*out = calloc(len, sizeof **out))) return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
    *n = len;
    char kp[KP], ekp[KP + 24];
    join_key(kp, parent, key);
    for (size_t i = 0; i < len && !st; i++) {
        snprintf(ekp, sizeof ekp, "%s[%zu]", kp, i);
        st = parse_exposure(p, json_object_array_get_idx(a, i), ekp, &(*out)[i]);
    }
    return st;
}

static cls_status parse_range(mparse *p, json_object *o, const char *parent, const char *key, double r[2]) {
    cls_status st = numarr_field(p, o, parent, key, 2, r);
    if (st) return st;
    char kp[KP];
    join_key(kp, parent, key);
    if (!(r[0] < r[1]) || r[0] < -360.0 || r[1] > 360.0)
        return bad(p, CLS_ERR_INPUT, kp, "expected [lo, hi] with -360 <= lo < hi <= 360 degrees, found [%g, %g]", r[0], r[1]);
    return CLS_OK;
}

static cls_status parse_goniometer(mparse *p, json_object *root, cls_mset *set) {
    static const char *const known[] = {"type", "outer_range_deg", "inner_range_deg", "nominal_distance_m", NULL};
    static const char *const types[] = {MSET_GONIO_TYPE, NULL};
    json_object *g;
    int which;
    cls_status st = obj_field(p, root, "", "goniometer", 1, &g);
    if (st) return st;
    check_keys(p, g, "goniometer", known);
    if ((st = enum_field(p, g, "goniometer", "type", types, &which))) return st;
    if (!(set->gonio_type = strdup(MSET_GONIO_TYPE))) return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
    if (!st) st = parse_range(p, g, "goniometer", "outer_range_deg", set->outer_range_deg);
    if (!st) st = parse_range(p, g, "goniometer", "inner_range_deg", set->inner_range_deg);
    if (!st) st = num_field(p, g, "goniometer", "nominal_distance_m", 1, 0.0, 1000.0, &set->nominal_distance_m);
    return st;
}

static cls_status parse_camera(mparse *p, json_object *root, cls_mset *set) {
    static const char *const known[] = {"model", "width_px", "height_px", "pixel_pitch_m", "focal_length_m", "bit_depth",
                                        "saturation_dn", "conversion_gain_e_per_dn", "read_noise_dn",
                                        "dark_frames_averaged", NULL};
    json_object *c;
    const char *C = "camera";
    cls_status st = obj_field(p, root, "", C, 1, &c);
    if (st) return st;
    check_keys(p, c, C, known);
    if (!st) st = str_field(p, c, C, "model", 0, &set->camera_model);
    if (!st) st = int_field(p, c, C, "width_px", 1, MSET_MAX_SENSOR, &set->width);
    if (!st) st = int_field(p, c, C, "height_px", 1, MSET_MAX_SENSOR, &set->height);
    if (!st && (double)set->width * (double)set->height > (double)cls_ctx_limits(p->ctx)->max_image_pixels)
        st = bad(p, CLS_ERR_LIMIT, "camera", "a %d x %d sensor is beyond the image limit of %zu pixels", set->width,
                 set->height, cls_ctx_limits(p->ctx)->max_image_pixels);
    /* upper bounds catch lengths written in the wrong unit (3.45 for a 3.45 um pitch) */
    if (!st) st = num_field(p, c, C, "pixel_pitch_m", 1, 0.0, 1e-3, &set->pixel_pitch_m);
    if (!st) st = num_field(p, c, C, "focal_length_m", 1, 0.0, 10.0, &set->focal_length_m);
    if (!st) st = int_field(p, c, C, "bit_depth", 1, 32, &set->bit_depth);
    if (!st) st = num_field(p, c, C, "saturation_dn", 1, 0.0, ldexp(1.0, set->bit_depth), &set->saturation_dn);
    if (!st) st = num_field(p, c, C, "conversion_gain_e_per_dn", 1, 0.0, 1e6, &set->conversion_gain_e_per_dn);
    if (!st) st = num_field(p, c, C, "read_noise_dn", 0, 0.0, 1e6, &set->read_noise_dn);
    if (!st) st = int_field(p, c, C, "dark_frames_averaged", 1, 1000000, &set->dark_frames_averaged);
    return st;
}

static cls_status parse_lamp(mparse *p, json_object *root, cls_mset *set) {
    static const char *const known[] = {"description", "quantity", "envelope_min_m", "envelope_max_m", NULL};
    static const char *const quantities[] = {"luminance", "radiance", NULL};
    json_object *l;
    int q = 0;
    double lo[3], hi[3];
    cls_status st = obj_field(p, root, "", "lamp", 1, &l);
    if (st) return st;
    check_keys(p, l, "lamp", known);
    if (!st) st = str_field(p, l, "lamp", "description", 0, &set->lamp_description);
    if (!st) st = enum_field(p, l, "lamp", "quantity", quantities, &q);
    if (!st) st = numarr_field(p, l, "lamp", "envelope_min_m", 3, lo);
    if (!st) st = numarr_field(p, l, "lamp", "envelope_max_m", 3, hi);
    if (st) return st;
    if (!(lo[0] < hi[0] && lo[1] < hi[1] && lo[2] < hi[2]))
        return bad(p, CLS_ERR_INPUT, "lamp.envelope_max_m",
                   "expected every coordinate above envelope_min_m: min [%g, %g, %g], max [%g, %g, %g]", lo[0], lo[1], lo[2],
                   hi[0], hi[1], hi[2]);
    set->quantity = q == 0 ? CLS_LUMINANCE : CLS_RADIANCE;
    set->lamp_envelope.min = cls_v3(lo[0], lo[1], lo[2]);
    set->lamp_envelope.max = cls_v3(hi[0], hi[1], hi[2]);
    return CLS_OK;
}

static cls_status parse_target(mparse *p, json_object *t, cls_mset *set) {
    static const char *const known[] = {"type", "inner_corners", "square_m", "pose_in_lamp", NULL};
    static const char *const known_pose[] = {"R", "t_m", NULL};
    static const char *const types[] = {"chessboard", NULL};
    int which, corners[2];
    json_object *pose;
    cls_status st;
    check_keys(p, t, "target", known);
    if ((st = enum_field(p, t, "target", "type", types, &which))) return st;
    if ((st = intarr_field(p, t, "target", "inner_corners", 2, 2, 1000, corners))) return st;
    set->target_cols = corners[0];
    set->target_rows = corners[1];
    if ((st = num_field(p, t, "target", "square_m", 1, 0.0, 10.0, &set->target_square_m))) return st;
    if ((st = obj_field(p, t, "target", "pose_in_lamp", 1, &pose))) return st;
    check_keys(p, pose, "target.pose_in_lamp", known_pose);
    if ((st = numarr_field(p, pose, "target.pose_in_lamp", "R", 9, set->target_R))) return st;
    if ((st = numarr_field(p, pose, "target.pose_in_lamp", "t_m", 3, set->target_t))) return st;
    /* R must be a rotation: R R^T = I, det R = +1 (to the precision of hand-written numbers) */
    const double *R = set->target_R;
    double err = 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double d = R[3 * i] * R[3 * j] + R[3 * i + 1] * R[3 * j + 1] + R[3 * i + 2] * R[3 * j + 2] - (i == j);
            if (fabs(d) > err) err = fabs(d);
        }
    double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) + R[2] * (R[3] * R[7] - R[4] * R[6]);
    if (err > 1e-4 || det < 0)
        return bad(p, CLS_ERR_INPUT, "target.pose_in_lamp.R",
                   "expected a rotation matrix (9 numbers, row major; orthonormal with determinant +1), found |R R^T - I| = %.3g, det %.6g",
                   err, det);
    return CLS_OK;
}

/* Line and column (1-based) of byte offset `off` of buf. */
static void line_col(const char *buf, size_t off, long *line, long *col) {
    long l = 1;
    size_t start = 0;
    for (size_t i = 0; i < off; i++)
        if (buf[i] == '\n') { l++; start = i + 1; }
    *line = l;
    *col = (long)(off - start) + 1;
}

/* Reads the whole manifest into memory (NUL-terminated). */
static cls_status load_manifest(cls_ctx *ctx, const char *path, char **out, size_t *len_out) {
    int e = cls_read_file(path, MSET_MAX_MANIFEST, out, len_out);
    if (e == EFBIG) return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "manifest is larger than %zu MiB", MSET_MAX_MANIFEST >> 20);
    if (e == ENOMEM) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    if (e == EIO) return cls_error(ctx, CLS_ERR_IO, path, 0, "read error");
    if (e) return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot open: %s — is this a measurement set directory?", cls_input_error(e));
    return CLS_OK;
}

/* "manifest:LINE:COL: JSON syntax error: unexpected X (why)" for the byte at offset `off`. */
static cls_status syntax(mparse *p, size_t off, const char *why) {
    long line, col;
    if (off > p->len) off = p->len;
    line_col(p->buf, off, &line, &col);
    char what[64];
    if (off >= p->len) snprintf(what, sizeof what, "unexpected end of file");
    else if (p->buf[off] >= 0x20 && p->buf[off] < 0x7f) snprintf(what, sizeof what, "unexpected '%c'", p->buf[off]);
    else snprintf(what, sizeof what, "unexpected byte 0x%02x", (unsigned char)p->buf[off]);
    return cls_error(p->ctx, CLS_ERR_INPUT, NULL, 0, "%s:%ld:%ld: JSON syntax error: %s (%s)", p->mpath, line, col, what,
                     why);
}

/* "manifest:LINE:COL: key "K" appears twice ..." for the repeated key whose quote is at `off`
 * (key: its text, len bytes). */
static cls_status repeated_key(mparse *p, size_t off, const char *key, size_t len) {
    long line, col;
    line_col(p->buf, off, &line, &col);
    return cls_error(p->ctx, CLS_ERR_INPUT, NULL, 0,
                     "%s:%ld:%ld: key \"%.*s\" appears twice in the same object — keys must be unique (the earlier "
                     "value would be ignored without a word)",
                     p->mpath, line, col, (int)(len > 60 ? 60 : len), key);
}

/* Whether buf[at .. end) is the JSON value null: the one text that json-c parses to NULL with
 * success. */
static int is_json_null(const char *buf, size_t at, size_t end) {
    return end - at == 4 && memcmp(buf + at, "null", 4) == 0;
}

/* Parses one value, buf[at .. end) as cls_json_value_end found it, with json-c (strict); *out
 * NULL for null. Errors give the line and column in the whole text; a key repeated within an
 * object is refused. */
static cls_status parse_span(mparse *p, size_t at, size_t end, json_object **out) {
    *out = NULL;
    json_tokener_reset(p->tok);
    const char *text = p->buf + at;
    int n = (int)(end - at);
    char scalar[512];
    if (n > 0 && text[0] != '{' && text[0] != '[' && text[0] != '"') {
        /* a number or literal: json-c waits for more unless its text ends in a NUL */
        if ((size_t)n >= sizeof scalar) return syntax(p, at, "a number or literal of more than 500 bytes");
        memcpy(scalar, text, (size_t)n);
        scalar[n++] = 0;
        text = scalar;
    }
    json_object *v = json_tokener_parse_ex(p->tok, text, n);
    enum json_tokener_error e = json_tokener_get_error(p->tok);
    size_t stop = at + json_tokener_get_parse_end(p->tok);
    if (e == json_tokener_success && stop == end) {
        size_t k = 0, kl = 0;
        if (cls_json_find_duplicate_key(p->buf + at, end - at, &k, &kl)) {
            json_object_put(v);
            return repeated_key(p, at + k, p->buf + at + k + 1, kl);
        }
        if (!v && !is_json_null(p->buf, at, end))
            /* json-c 0.16 has no error code for a failed allocation: it stops with "success" */
            return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0,
                             "out of memory while parsing the manifest (a value of %zu bytes at byte %zu)", end - at, at);
        *out = v;
        return CLS_OK;
    }
    json_object_put(v);
    if (e == json_tokener_success) return syntax(p, stop, "nothing may follow a value here");
    if (e == json_tokener_continue) return syntax(p, end, "the value is incomplete");
    return syntax(p, stop < end ? stop : end, json_tokener_error_desc(e));
}

/* The extent of the value at `at`; a scan error is a syntax error or, nested too deep, a limit. */
static cls_status value_end(mparse *p, size_t at, size_t *end) {
    int r = cls_json_value_end(p->buf, p->len, at, end);
    if (r == -2)
        return cls_error(p->ctx, CLS_ERR_LIMIT, p->mpath, 0, "brackets nested more than %d deep (byte %zu)",
                         CLS_JSON_MAX_DEPTH, *end);
    return r ? syntax(p, *end, *end >= p->len ? "the document is incomplete" : "expected a value") : CLS_OK;
}

/* The top-level value that is not an object: "expected a JSON object at the top, found ...". */
static cls_status not_an_object(mparse *p, size_t at) {
    size_t end;
    cls_status st = value_end(p, at, &end);
    if (st) return st;
    size_t rest = cls_json_skip_ws(p->buf, p->len, end);
    if (rest < p->len) return syntax(p, rest, "nothing may follow the top-level value");
    char buf[96];
    json_object *v = NULL;
    if (end - at <= MSET_MAX_VALUE && (st = parse_span(p, at, end, &v))) return st;
    st = cls_error(p->ctx, CLS_ERR_INPUT, p->mpath, 0, "expected a JSON object at the top, found %s",
                   end - at <= MSET_MAX_VALUE ? describe(v, buf, sizeof buf) : "a value of many bytes");
    json_object_put(v);
    return st;
}

/* One member "key": value of the top-level object at `i` (the key's quote); *next: after it. */
static cls_status top_member(mparse *p, size_t i, size_t *next) {
    size_t kend, vat, vend;
    cls_status st = value_end(p, i, &kend);
    json_object *k = NULL;
    if (!st) st = parse_span(p, i, kend, &k);
    if (st) return st;
    if (p->n == MSET_MAX_MEMBERS) {
        json_object_put(k);
        return cls_error(p->ctx, CLS_ERR_LIMIT, p->mpath, 0, "more than %d members in the top-level object",
                         MSET_MAX_MEMBERS);
    }
    mmember *m = &p->m[p->n];
    m->key = strdup(json_object_get_string(k));
    json_object_put(k);
    if (!m->key) return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
    m->key_at = i;
    p->n++;
    for (size_t j = 0; j + 1 < p->n; j++)
        if (!strcmp(p->m[j].key, m->key)) return repeated_key(p, i, m->key, strlen(m->key));
    i = cls_json_skip_ws(p->buf, p->len, kend);
    if (i >= p->len || p->buf[i] != ':') return syntax(p, i, "expected ':' after the key");
    vat = cls_json_skip_ws(p->buf, p->len, i + 1);
    if ((st = value_end(p, vat, &vend))) return st;
    m->at = vat;
    m->end = vend;
    *next = vend;
    return CLS_OK;
}

/* The top-level object's members (p->m) by a scan, each checked as JSON when it is parsed. */
static cls_status scan_document(mparse *p) {
    size_t i = cls_json_skip_ws(p->buf, p->len, 0);
    if (i >= p->len) return syntax(p, i, "the document is empty");
    if (p->buf[i] != '{') return not_an_object(p, i);
    for (int first = 1;; first = 0) {
        i = cls_json_skip_ws(p->buf, p->len, i + 1);
        if (first && i < p->len && p->buf[i] == '}') break;
        if (i >= p->len || p->buf[i] != '"') return syntax(p, i, first ? "expected a key or '}'" : "expected a key after ','");
        cls_status st = top_member(p, i, &i);
        if (st) return st;
        i = cls_json_skip_ws(p->buf, p->len, i);
        if (i < p->len && p->buf[i] == '}') break;
        if (i >= p->len || p->buf[i] != ',') return syntax(p, i, "object value separator ',' expected");
    }
    i = cls_json_skip_ws(p->buf, p->len, i + 1);
    return i < p->len ? syntax(p, i, "nothing may follow the top-level object") : CLS_OK;
}

static const mmember *find_member(const mparse *p, const char *key) {
    for (size_t i = 0; i < p->n; i++)
        if (!strcmp(p->m[i].key, key)) return &p->m[i];
    return NULL;
}

/* The small members (all but the frame lists, each at most MSET_MAX_VALUE bytes) parsed into
 * one object, as the field readers expect them. */
static cls_status small_members(mparse *p, json_object **root) {
    if (!(*root = json_object_new_object())) return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
    for (size_t i = 0; i < p->n; i++) {
        const mmember *m = &p->m[i];
        if (!strcmp(m->key, "frames") || !strcmp(m->key, "target_frames")) continue;
        if (m->end - m->at > MSET_MAX_VALUE)
            return bad(p, CLS_ERR_LIMIT, m->key, "%zu bytes is more than the limit of %zu MiB for one member", m->end - m->at,
                       MSET_MAX_VALUE >> 20);
        json_object *v;
        cls_status st = parse_span(p, m->at, m->end, &v);
        if (st) return st;
        if (json_object_object_add(*root, m->key, v)) {
            json_object_put(v);
            return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
        }
    }
    return CLS_OK;
}

/* A frame list read one entry at a time: its count comes from a scan, nothing parsed. */
typedef struct marray {
    size_t n;   /* entries */
    size_t pos; /* the next entry */
} marray;

/* The array member `key` (min..max entries; more than max is a limit error); a->n = 0 when
 * absent and not required. */
static cls_status array_member(mparse *p, const char *key, int required, size_t min, size_t max, marray *a) {
    const mmember *m = find_member(p, key);
    a->n = 0;
    if (!m) return required ? bad(p, CLS_ERR_INPUT, key, "missing (expected an array)") : CLS_OK;
    if (p->buf[m->at] != '[') {
        char buf[96];
        json_object *v = NULL;
        cls_status st = m->end - m->at <= MSET_MAX_VALUE ? parse_span(p, m->at, m->end, &v) : CLS_OK;
        if (st) return st;
        st = bad(p, CLS_ERR_INPUT, key, "expected an array, found %s",
                 m->end - m->at <= MSET_MAX_VALUE ? describe(v, buf, sizeof buf) : "a value of many bytes");
        json_object_put(v);
        return st;
    }
    size_t i = cls_json_skip_ws(p->buf, p->len, m->at + 1), n = 0;
    a->pos = i;
    if (p->buf[i] != ']')
        for (;; n++) {
            size_t e;
            cls_status st = value_end(p, i, &e);
            if (st) return st;
            i = cls_json_skip_ws(p->buf, p->len, e);
            if (p->buf[i] == ']') {
                n++;
                break;
            }
            if (p->buf[i] != ',') return syntax(p, i, "array value separator ',' expected");
            i = cls_json_skip_ws(p->buf, p->len, i + 1);
        }
    if (n > max) return bad(p, CLS_ERR_LIMIT, key, "%zu entries is more than the limit of %zu", n, max);
    if (n < min) return bad(p, CLS_ERR_INPUT, key, "expected at least %zu entr%s, found %zu", min, min == 1 ? "y" : "ies", n);
    a->n = n;
    return CLS_OK;
}

/* The next entry of a frame list, parsed (the caller puts it). */
static cls_status array_next(mparse *p, marray *a, const char *kp, json_object **out) {
    size_t e;
    cls_status st = value_end(p, a->pos, &e);
    if (st) return st;
    if (e - a->pos > MSET_MAX_VALUE)
        return bad(p, CLS_ERR_LIMIT, kp, "%zu bytes is more than the limit of %zu MiB for one entry", e - a->pos,
                   MSET_MAX_VALUE >> 20);
    st = parse_span(p, a->pos, e, out);
    a->pos = cls_json_skip_ws(p->buf, p->len, e);
    if (p->buf[a->pos] == ',') a->pos = cls_json_skip_ws(p->buf, p->len, a->pos + 1);
    return st;
}

static cls_status parse_target_frames(mparse *p, cls_mset *set) {
    static const char *const known[] = {"outer_deg", "inner_deg", "file", "exposure_s", "gain", "dark", NULL};
    marray a;
    cls_status st = array_member(p, "target_frames", 0, 0, MSET_MAX_FRAMES, &a);
    size_t n = a.n;
    if (st || n == 0) return st;
    if (set->target_cols == 0)
        return bad(p, CLS_ERR_INPUT, "target", "missing (target_frames need the target's description)");
    if (!(set->target_frames = calloc(n, sizeof *set->target_frames)))
        return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
    set->n_target_frames = n;
    char kp[KP];
    for (size_t i = 0; i < n && !st; i++) {
        json_object *f;
        cls_mset_target_frame *tf = &set->target_frames[i];
        snprintf(kp, sizeof kp, "target_frames[%zu]", i);
        char buf[96];
        if ((st = array_next(p, &a, kp, &f))) break;
        if (!json_object_is_type(f, json_type_object))
            st = bad(p, CLS_ERR_INPUT, kp, "expected an object, found %s", describe(f, buf, sizeof buf));
        else {
            /* one object holds both the angles and the exposure */
            check_keys(p, f, kp, known);
            st = parse_angles(p, set, f, kp, &tf->outer_deg, &tf->inner_deg);
            if (!st) st = exposure_fields(p, f, kp, &tf->image);
        }
        json_object_put(f);
    }
    return st;
}

/* One lamp frame, parsed from its object f. */
static cls_status parse_frame(mparse *p, cls_mset *set, json_object *f, const char *kp, cls_mset_frame *fr) {
    static const char *const known[] = {"outer_deg", "inner_deg", "roi", "exposures", NULL};
    json_object *roi;
    char buf[96];
    if (!json_object_is_type(f, json_type_object))
        return bad(p, CLS_ERR_INPUT, kp, "expected an object {outer_deg, inner_deg, roi, exposures}, found %s",
                   describe(f, buf, sizeof buf));
    check_keys(p, f, kp, known);
    cls_status st = parse_angles(p, set, f, kp, &fr->outer_deg, &fr->inner_deg);
    if (st) return st;
    fr->roi[0] = fr->roi[1] = 0;
    fr->roi[2] = set->width;
    fr->roi[3] = set->height;
    if ((st = member(p, f, kp, "roi", 0, "[x0, y0, w, h]", &roi))) return st;
    if (roi) {
        char rkp[KP];
        join_key(rkp, kp, "roi");
        if ((st = intarr_field(p, f, kp, "roi", 4, 0, MSET_MAX_SENSOR, fr->roi))) return st;
        if (fr->roi[2] < 1 || fr->roi[3] < 1 || fr->roi[0] + fr->roi[2] > set->width ||
            fr->roi[1] + fr->roi[3] > set->height)
            return bad(p, CLS_ERR_INPUT, rkp, "window [%d, %d, %d, %d] (x0, y0, w, h) is not inside the %d x %d sensor",
                       fr->roi[0], fr->roi[1], fr->roi[2], fr->roi[3], set->width, set->height);
    }
    return parse_exposures(p, f, kp, "exposures", 1, MSET_MAX_EXPOSURES, &fr->exposures, &fr->n_exposures);
}

/* The lamp frames, one entry of the list parsed at a time. */
static cls_status parse_frames(mparse *p, cls_mset *set) {
    marray a;
    cls_status st = array_member(p, "frames", 1, 1, MSET_MAX_FRAMES, &a);
    size_t n = a.n, images = 0;
    if (st) return st;
    if (!(set->frames = calloc(n, sizeof *set->frames))) return cls_error(p->ctx, CLS_ERR_NOMEM, p->mpath, 0, "out of memory");
    set->n_frames = n;
    char kp[KP];
    for (size_t i = 0; i < n && !st; i++) {
        json_object *f;
        snprintf(kp, sizeof kp, "frames[%zu]", i);
        if ((st = array_next(p, &a, kp, &f))) break;
        st = parse_frame(p, set, f, kp, &set->frames[i]);
        json_object_put(f);
        if (!st && (images += set->frames[i].n_exposures) > MSET_MAX_IMAGES)
            st = bad(p, CLS_ERR_LIMIT, kp, "more than %d exposures in the frames together (the limit)", MSET_MAX_IMAGES);
    }
    return st;
}

static cls_status parse_reference(mparse *p, json_object *root, cls_mset *set) {
    static const char *const known[] = {"type", "luminance_cd_m2", "relative_uncertainty", "frames", NULL};
    static const char *const types[] = {"luminance_standard", NULL};
    const char *R = "photometric_reference";
    json_object *r;
    int which;
    cls_status st = obj_field(p, root, "", R, 0, &r);
    if (st || !r) return st;
    check_keys(p, r, R, known);
    if (!st) st = enum_field(p, r, R, "type", types, &which);
    if (!st) st = num_field(p, r, R, "luminance_cd_m2", 1, 0.0, 1e12, &set->reference_luminance);
    if (!st) st = num_field(p, r, R, "relative_uncertainty", 0, 0.0, 1.0, &set->reference_rel_uncertainty);
    if (!st) st = parse_exposures(p, r, R, "frames", 1, MSET_MAX_FRAMES, &set->flat, &set->n_flat);
    return st;
}

static cls_status parse_set(mparse *p, json_object *root, cls_mset *set) {
    static const char *const known_keys[] = {"format", "version", "name", "goniometer", "camera", "lamp", "target",
                                        "target_frames", "frames", "photometric_reference", NULL};
    char buf[96];
    if (!json_object_is_type(root, json_type_object))
        return cls_error(p->ctx, CLS_ERR_INPUT, p->mpath, 0, "expected a JSON object at the top, found %s",
                         describe(root, buf, sizeof buf));
    json_object *v;
    cls_status st = member(p, root, "", "format", 1, "\"" MSET_FORMAT "\"", &v);
    if (st) return st;
    if (!json_object_is_type(v, json_type_string) || strcmp(json_object_get_string(v), MSET_FORMAT) != 0)
        return bad(p, CLS_ERR_INPUT, "format", "expected \"%s\", found %s — not a cls measurement set", MSET_FORMAT,
                   describe(v, buf, sizeof buf));
    int version;
    if ((st = int_field(p, root, "", "version", 1, INT_MAX, &version))) return st;
    if (version > MSET_VERSION)
        return bad(p, CLS_ERR_INPUT, "version", "version %d is newer than this reader (%d) — update cls", version, MSET_VERSION);
    for (size_t i = 0; i < p->n; i++) {
        int ok = 0;
        for (const char *const *k = known_keys; *k && !ok; k++) ok = !strcmp(*k, p->m[i].key);
        if (!ok) cls_warn(p->ctx, p->mpath, 0, "unknown key %s (ignored; misspelt?)", p->m[i].key);
    }
    if ((st = str_field(p, root, "", "name", 0, &set->name))) return st;
    if ((st = parse_goniometer(p, root, set))) return st;
    if ((st = parse_camera(p, root, set))) return st;
    if ((st = parse_lamp(p, root, set))) return st;
    json_object *t;
    if ((st = obj_field(p, root, "", "target", 0, &t))) return st;
    if (t && (st = parse_target(p, t, set))) return st;
    if ((st = parse_target_frames(p, set))) return st;
    if ((st = parse_frames(p, set))) return st;
    return parse_reference(p, root, set);
}

/* dir without trailing slashes ("/" stays). */
static char *clean_dir(const char *dir) {
    char *d = strdup(dir);
    if (!d) return NULL;
    size_t n = strlen(d);
    while (n > 1 && d[n - 1] == '/') d[--n] = 0;
    return d;
}

cls_status cls_mset_read(cls_mset **out, cls_ctx *ctx, const char *dir) {
    if (!out) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_mset_read: NULL output");
    *out = NULL;
    if (!dir || !*dir) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_mset_read: no directory");
    struct stat sb;
    if (stat(dir, &sb) != 0) return cls_error(ctx, CLS_ERR_IO, dir, 0, "cannot open the measurement set: %s", strerror(errno));
    if (!S_ISDIR(sb.st_mode))
        return cls_error(ctx, CLS_ERR_USAGE, dir, 0, "not a directory — pass the measurement set's directory (holding manifest.json)");
    cls_mset *set = calloc(1, sizeof *set);
    if (!set) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    set->dir = clean_dir(dir);
    set->manifest_path = set->dir ? resolve(set->dir, "manifest.json") : NULL;
    if (!set->dir || !set->manifest_path) {
        cls_mset_free(set);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    }
    char *buf = NULL;
    size_t len = 0;
    json_object *root = NULL;
    cls_status st = load_manifest(ctx, set->manifest_path, &buf, &len);
    mparse *p = st ? NULL : calloc(1, sizeof *p);
    if (!st && !p) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    if (!st) {
        *p = (mparse){.ctx = ctx, .mpath = set->manifest_path, .dir = set->dir, .buf = buf, .len = len};
        if (len > MSET_MAX_MANIFEST) st = cls_error(ctx, CLS_ERR_LIMIT, set->manifest_path, 0, "manifest too large");
        else if (!(p->tok = json_tokener_new())) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
        else json_tokener_set_flags(p->tok, JSON_TOKENER_STRICT); /* no trailing commas, no comments */
    }
    if (!st) st = scan_document(p);
    if (!st) st = small_members(p, &root);
    if (!st) st = parse_set(p, root, set);
    json_object_put(root);
    if (p) {
        for (size_t i = 0; i < p->n; i++) free(p->m[i].key);
        if (p->tok) json_tokener_free(p->tok);
        cls_path_cache_free(&p->paths);
        free(p);
    }
    free(buf);
    if (st) {
        cls_mset_free(set);
        return st;
    }
    set->dark_cache = cls_dark_cache_new(); /* NULL: darks are re-read, nothing else changes */
    *out = set;
    return CLS_OK;
}

static void free_exposure(cls_mset_exposure *e) {
    free(e->file);
    free(e->dark);
}

void cls_mset_free(cls_mset *set) {
    if (!set) return;
    free(set->dir);
    free(set->manifest_path);
    free(set->name);
    free(set->gonio_type);
    free(set->camera_model);
    free(set->lamp_description);
    for (size_t i = 0; set->target_frames && i < set->n_target_frames; i++) free_exposure(&set->target_frames[i].image);
    free(set->target_frames);
    for (size_t i = 0; set->frames && i < set->n_frames; i++) {
        for (size_t j = 0; set->frames[i].exposures && j < set->frames[i].n_exposures; j++)
            free_exposure(&set->frames[i].exposures[j]);
        free(set->frames[i].exposures);
    }
    free(set->frames);
    for (size_t i = 0; set->flat && i < set->n_flat; i++) free_exposure(&set->flat[i]);
    free(set->flat);
    cls_dark_cache_free(set->dark_cache);
    free(set);
}

/* ---------------------------------------------------------------- writing */

typedef struct mwrite {
    cls_ctx *ctx;
    const char *dir;      /* target directory, cleaned */
    char *dir_real;       /* its realpath, NULL when unavailable */
    const char *mpath;
    cls_status st;        /* first error */
} mwrite;

/* A double written in the shortest form that reads back to the same value. Non-finite
 * numbers are refused (the reader would reject them). */
static json_object *num(mwrite *w, const char *what, double v) {
    if (!isfinite(v)) {
        if (!w->st) w->st = cls_error(w->ctx, CLS_ERR_USAGE, w->mpath, 0, "cannot write %s = %g: not a finite number", what, v);
        return json_object_new_double(0);
    }
    char buf[40];
    for (int prec = 6; prec <= 17; prec++) {
        snprintf(buf, sizeof buf, "%.*g", prec, v);
        if (strtod(buf, NULL) == v) break;
    }
    return json_object_new_double_s(v, buf);
}

static json_object *str(const char *s) { return json_object_new_string(s ? s : ""); }

static void add(json_object *o, const char *key, json_object *v) { json_object_object_add(o, key, v); }

static json_object *num_array(mwrite *w, const char *what, const double *v, size_t n) {
    json_object *a = json_object_new_array();
    for (size_t i = 0; i < n; i++) json_object_array_add(a, num(w, what, v[i]));
    return a;
}

/* The name to write for an image path: relative to the target directory when the file lies
 * inside it (by name, or by real path), else its absolute real path. A relative name that
 * is neither (and does not exist) cannot be expressed: error. */
static json_object *file_name(mwrite *w, const char *what, const char *path) {
    if (!path || !*path) {
        if (!w->st) w->st = cls_error(w->ctx, CLS_ERR_USAGE, w->mpath, 0, "cannot write %s: no file name", what);
        return str("");
    }
    size_t dl = strlen(w->dir);
    if (strcmp(w->dir, "/") != 0 && strncmp(path, w->dir, dl) == 0 && path[dl] == '/' && path[dl + 1])
        return str(path + dl + 1);
    char *real = realpath(path, NULL);
    if (real) {
        size_t rl = w->dir_real ? strlen(w->dir_real) : 0;
        json_object *r = (w->dir_real && strncmp(real, w->dir_real, rl) == 0 && real[rl] == '/') ? str(real + rl + 1) : str(real);
        free(real);
        return r;
    }
    if (path[0] == '/') return str(path);
    if (!w->st)
        w->st = cls_error(w->ctx, CLS_ERR_USAGE, w->mpath, 0,
                          "cannot write %s: '%s' is neither inside %s nor an existing file — give paths under the set directory",
                          what, path, w->dir);
    return str(path);
}

static json_object *exposure_json(mwrite *w, const char *what, const cls_mset_exposure *e, json_object *into) {
    json_object *o = into ? into : json_object_new_object();
    add(o, "file", file_name(w, what, e->file));
    add(o, "exposure_s", num(w, what, e->exposure_s));
    add(o, "gain", num(w, what, e->gain));
    add(o, "dark", file_name(w, what, e->dark));
    return o;
}

static json_object *exposures_json(mwrite *w, const char *what, const cls_mset_exposure *e, size_t n) {
    json_object *a = json_object_new_array();
    for (size_t i = 0; i < n; i++) json_object_array_add(a, exposure_json(w, what, &e[i], NULL));
    return a;
}

static json_object *set_json(mwrite *w, const cls_mset *s) {
    json_object *root = json_object_new_object();
    add(root, "format", str(MSET_FORMAT));
    add(root, "version", json_object_new_int(MSET_VERSION));
    add(root, "name", str(s->name));

    json_object *g = json_object_new_object();
    add(g, "type", str(s->gonio_type ? s->gonio_type : MSET_GONIO_TYPE));
    add(g, "outer_range_deg", num_array(w, "goniometer.outer_range_deg", s->outer_range_deg, 2));
    add(g, "inner_range_deg", num_array(w, "goniometer.inner_range_deg", s->inner_range_deg, 2));
    add(g, "nominal_distance_m", num(w, "goniometer.nominal_distance_m", s->nominal_distance_m));
    add(root, "goniometer", g);

    json_object *c = json_object_new_object();
    add(c, "model", str(s->camera_model));
    add(c, "width_px", json_object_new_int(s->width));
    add(c, "height_px", json_object_new_int(s->height));
    add(c, "pixel_pitch_m", num(w, "camera.pixel_pitch_m", s->pixel_pitch_m));
    add(c, "focal_length_m", num(w, "camera.focal_length_m", s->focal_length_m));
    add(c, "bit_depth", json_object_new_int(s->bit_depth));
    add(c, "saturation_dn", num(w, "camera.saturation_dn", s->saturation_dn));
    add(c, "conversion_gain_e_per_dn", num(w, "camera.conversion_gain_e_per_dn", s->conversion_gain_e_per_dn));
    add(c, "read_noise_dn", num(w, "camera.read_noise_dn", s->read_noise_dn));
    add(c, "dark_frames_averaged", json_object_new_int(s->dark_frames_averaged));
    add(root, "camera", c);

    json_object *l = json_object_new_object();
    double lo[3] = {s->lamp_envelope.min.x, s->lamp_envelope.min.y, s->lamp_envelope.min.z};
    double hi[3] = {s->lamp_envelope.max.x, s->lamp_envelope.max.y, s->lamp_envelope.max.z};
    add(l, "description", str(s->lamp_description));
    add(l, "quantity", str(cls_quantity_name(s->quantity)));
    add(l, "envelope_min_m", num_array(w, "lamp.envelope_min_m", lo, 3));
    add(l, "envelope_max_m", num_array(w, "lamp.envelope_max_m", hi, 3));
    add(root, "lamp", l);

    if (s->target_cols > 0 || s->n_target_frames > 0) {
        json_object *t = json_object_new_object(), *ic = json_object_new_array(), *pose = json_object_new_object();
        add(t, "type", str("chessboard"));
        json_object_array_add(ic, json_object_new_int(s->target_cols));
        json_object_array_add(ic, json_object_new_int(s->target_rows));
        add(t, "inner_corners", ic);
        add(t, "square_m", num(w, "target.square_m", s->target_square_m));
        add(pose, "R", num_array(w, "target.pose_in_lamp.R", s->target_R, 9));
        add(pose, "t_m", num_array(w, "target.pose_in_lamp.t_m", s->target_t, 3));
        add(t, "pose_in_lamp", pose);
        add(root, "target", t);
        json_object *tf = json_object_new_array();
        for (size_t i = 0; i < s->n_target_frames; i++) {
            json_object *o = json_object_new_object();
            add(o, "outer_deg", num(w, "target_frames[].outer_deg", s->target_frames[i].outer_deg));
            add(o, "inner_deg", num(w, "target_frames[].inner_deg", s->target_frames[i].inner_deg));
            exposure_json(w, "target_frames[]", &s->target_frames[i].image, o);
            json_object_array_add(tf, o);
        }
        add(root, "target_frames", tf);
    }

    json_object *fa = json_object_new_array();
    for (size_t i = 0; i < s->n_frames; i++) {
        const cls_mset_frame *f = &s->frames[i];
        json_object *o = json_object_new_object();
        add(o, "outer_deg", num(w, "frames[].outer_deg", f->outer_deg));
        add(o, "inner_deg", num(w, "frames[].inner_deg", f->inner_deg));
        int full = f->roi[0] == 0 && f->roi[1] == 0 && f->roi[2] == s->width && f->roi[3] == s->height;
        int unset = f->roi[0] == 0 && f->roi[1] == 0 && f->roi[2] == 0 && f->roi[3] == 0; /* a zeroed frame */
        if (!full && !unset) {
            json_object *r = json_object_new_array();
            for (int k = 0; k < 4; k++) json_object_array_add(r, json_object_new_int(f->roi[k]));
            add(o, "roi", r);
        }
        add(o, "exposures", exposures_json(w, "frames[].exposures[]", f->exposures, f->n_exposures));
        json_object_array_add(fa, o);
    }
    add(root, "frames", fa);

    if (s->n_flat > 0) {
        json_object *r = json_object_new_object();
        add(r, "type", str("luminance_standard"));
        add(r, "luminance_cd_m2", num(w, "photometric_reference.luminance_cd_m2", s->reference_luminance));
        add(r, "relative_uncertainty", num(w, "photometric_reference.relative_uncertainty", s->reference_rel_uncertainty));
        add(r, "frames", exposures_json(w, "photometric_reference.frames[]", s->flat, s->n_flat));
        add(root, "photometric_reference", r);
    }
    return root;
}

cls_status cls_mset_write(cls_ctx *ctx, const char *dir, const cls_mset *set) {
    if (!set || !dir || !*dir) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_mset_write: NULL set or directory");
    /* never write what the reader refuses: a set needs frames, a frame exposures */
    if (set->n_frames == 0 || !set->frames)
        return cls_error(ctx, CLS_ERR_USAGE, dir, 0, "cls_mset_write: the set has no frames");
    for (size_t i = 0; i < set->n_frames; i++)
        if (set->frames[i].n_exposures == 0 || !set->frames[i].exposures)
            return cls_error(ctx, CLS_ERR_USAGE, dir, 0, "cls_mset_write: frame %zu has no exposures", i);
    char *d = clean_dir(dir);
    char *mpath = d ? resolve(d, "manifest.json") : NULL;
    if (!d || !mpath) {
        free(d);
        free(mpath);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    }
    cls_status st = cls_check_output(ctx, mpath);
    if (st != CLS_OK) {
        free(d);
        free(mpath);
        return st;
    }
    mwrite w = {ctx, d, realpath(d, NULL), mpath, CLS_OK};
    json_object *root = set_json(&w, set);
    st = w.st;
    if (!st && !root) st = cls_error(ctx, CLS_ERR_NOMEM, mpath, 0, "out of memory");
    cls_out out = {-1, NULL, NULL, 0, 0};
    if (!st) st = cls_out_open(&out, ctx, mpath, CLS_OUT_SYNC);
    if (!st && (json_object_to_fd(out.fd, root, JSON_C_TO_STRING_PRETTY | JSON_C_TO_STRING_SPACED |
                                                     JSON_C_TO_STRING_NOSLASHESCAPE) != 0 ||
                write(out.fd, "\n", 1) != 1))
        st = cls_error(ctx, CLS_ERR_IO, mpath, 0, "cannot write: %s — check free space", strerror(errno));
    if (!st) st = cls_out_commit(&out, ctx);
    else cls_out_abort(&out);
    json_object_put(root);
    free(w.dir_real);
    free(mpath);
    free(d);
    return st;
}
