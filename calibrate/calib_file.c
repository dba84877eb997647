/* calib_file.c — the calibration file (JSON, docs/CALIBRATION.md "The calibration file"):
 * every rig parameter with value and sigma, the geometry's covariance, residual figures.
 * The writer goes through a temporary file next to the destination and a rename; the reader
 * checks the format and version, every parameter's presence and finiteness, and names the
 * key it rejects. */
#include "cls_calibrate.h"

#include <json-c/json.h>

#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define CALIB_FORMAT "cls-calibration"
#define CALIB_VERSION 1
#define CALIB_MAX_FILE ((size_t)16 << 20)
#define NG CLS_RIG_GEOM_COUNT

double cls_calib_camera_distance(const cls_rig *rig) {
    if (!rig) return NAN;
    double R[9];
    cls_rotation_from_vector(&rig->p[CLS_RIG_CAM_RX], R);
    const double *t = &rig->p[CLS_RIG_CAM_TX];
    /* centre = -R^T t */
    double c0 = R[0] * t[0] + R[3] * t[1] + R[6] * t[2];
    double c1 = R[1] * t[0] + R[4] * t[1] + R[7] * t[2];
    double c2 = R[2] * t[0] + R[5] * t[1] + R[8] * t[2];
    return sqrt(c0 * c0 + c1 * c1 + c2 * c2);
}

/* ================================================================ writing */

/* json-c takes ownership of `val`; a NULL from an allocation failure is caught at the end
 * by the serialiser returning NULL or by the add failing. */
static int put(json_object *obj, const char *key, json_object *val) {
    if (!val) return 0;
    if (json_object_object_add(obj, key, val) != 0) { json_object_put(val); return 0; }
    return 1;
}

static json_object *num_or_null(double v) { return isfinite(v) ? json_object_new_double(v) : NULL; }

static json_object *build(cls_ctx *ctx, const char *path, const cls_rig *rig, const cls_calib_file_info *info,
                          cls_status *st) {
    *st = CLS_OK;
    for (int i = 0; i < CLS_RIG_COUNT; i++)
        if (!isfinite(rig->p[i]) || !(isfinite(rig->sigma[i]) && rig->sigma[i] >= 0)) {
            *st = cls_error(ctx, CLS_ERR_USAGE, path, 0,
                            "cls_calib_write: parameter %s has value %g and sigma %g; a value must be finite and a sigma finite and >= 0",
                            cls_rig_param_name(i), rig->p[i], rig->sigma[i]);
            return NULL;
        }
    for (int i = 0; i < NG * NG; i++)
        if (!isfinite(rig->cov[i])) {
            *st = cls_error(ctx, CLS_ERR_USAGE, path, 0, "cls_calib_write: covariance entry (%s, %s) is not finite",
                            cls_rig_param_name(i / NG), cls_rig_param_name(i % NG));
            return NULL;
        }
    if (rig->width <= 0 || rig->height <= 0) {
        *st = cls_error(ctx, CLS_ERR_USAGE, path, 0, "cls_calib_write: the sensor size %d x %d is not positive", rig->width, rig->height);
        return NULL;
    }
    const cls_calib_solve_report *sv = info ? info->solve : NULL;
    const cls_calib_phot_report *ph = info ? info->phot : NULL;
    double dist = info && isfinite(info->camera_distance_m) && info->camera_distance_m > 0 ? info->camera_distance_m
                                                                                          : cls_calib_camera_distance(rig);
    json_object *root = json_object_new_object();
    if (!root) { *st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory"); return NULL; }
    int ok = 1;
    ok &= put(root, "format", json_object_new_string(CALIB_FORMAT));
    ok &= put(root, "version", json_object_new_int(CALIB_VERSION));
    ok &= put(root, "set", json_object_new_string(info && info->set_name ? info->set_name : ""));
    ok &= put(root, "width_px", json_object_new_int(rig->width));
    ok &= put(root, "height_px", json_object_new_int(rig->height));
    json_object *params = json_object_new_object();
    ok &= put(root, "parameters", params);
    for (int i = 0; ok && i < CLS_RIG_COUNT; i++) {
        json_object *e = json_object_new_object();
        ok &= put(params, cls_rig_param_name(i), e);
        if (!ok) break;
        ok &= put(e, "value", json_object_new_double(rig->p[i]));
        ok &= put(e, "sigma", json_object_new_double(rig->sigma[i]));
    }
    json_object *cov = json_object_new_array();
    ok &= put(root, "covariance_geometry", cov);
    for (int i = 0; ok && i < NG; i++) {
        json_object *row = json_object_new_array();
        if (!row || json_object_array_add(cov, row) != 0) { json_object_put(row); ok = 0; break; }
        for (int j = 0; ok && j < NG; j++) {
            json_object *v = json_object_new_double(rig->cov[i * NG + j]);
            if (!v || json_object_array_add(row, v) != 0) { json_object_put(v); ok = 0; }
        }
    }
    /* Figures: null where the caller has none. put() of NULL adds nothing, so add nulls
     * explicitly to keep every key present. */
    const char *fig_keys[6] = {"reprojection_rms_px", "reprojection_max_px", "views_used", "views_skipped", "points",
                               "photometric_fit_rms_rel"};
    json_object *figs[6] = {
        sv ? num_or_null(sv->rms_px) : NULL,
        sv ? num_or_null(sv->max_px) : NULL,
        sv ? json_object_new_int64((int64_t)sv->n_views) : NULL,
        info ? json_object_new_int64((int64_t)info->n_views_skipped) : NULL,
        sv ? json_object_new_int64((int64_t)sv->n_points) : NULL,
        ph ? num_or_null(ph->rms_rel) : NULL,
    };
    for (int k = 0; ok && k < 6; k++) {
        if (figs[k]) ok &= put(root, fig_keys[k], figs[k]);
        else ok &= json_object_object_add(root, fig_keys[k], NULL) == 0;
    }
    if (ok) ok &= put(root, "camera_distance_m", isfinite(dist) ? json_object_new_double(dist) : json_object_new_null());
    json_object *solver = json_object_new_object();
    if (ok) ok &= put(root, "solver", solver);
    else json_object_put(solver);
    if (ok) {
        if (sv) {
            ok &= put(solver, "iterations", json_object_new_int(sv->iterations));
            char term[sizeof sv->termination + 1];
            memcpy(term, sv->termination, sizeof sv->termination);
            term[sizeof sv->termination] = 0;
            ok &= put(solver, "termination", json_object_new_string(term));
            ok &= put(solver, "seconds", json_object_new_double(isfinite(sv->seconds) ? sv->seconds : 0));
            ok &= put(solver, "initial_cost", json_object_new_double(isfinite(sv->initial_cost) ? sv->initial_cost : 0));
            ok &= put(solver, "final_cost", json_object_new_double(isfinite(sv->final_cost) ? sv->final_cost : 0));
        }
    }
    if (!ok) {
        json_object_put(root);
        *st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory while building the calibration file");
        return NULL;
    }
    return root;
}

cls_status cls_calib_write(cls_ctx *ctx, const char *path, const cls_rig *rig, const cls_calib_file_info *info) {
    if (!path || !*path || !rig)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_calib_write: NULL path or rig");
    cls_status st = cls_check_output(ctx, path);
    if (st != CLS_OK) return st;
    json_object *root = build(ctx, path, rig, info, &st);
    if (!root) return st;
    const char *text = json_object_to_json_string_ext(root, JSON_C_TO_STRING_PRETTY | JSON_C_TO_STRING_SPACED |
                                                               JSON_C_TO_STRING_NOSLASHESCAPE);
    if (!text) {
        json_object_put(root);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory while writing the calibration file");
    }
    cls_out out;
    if ((st = cls_out_open(&out, ctx, path, CLS_OUT_SYNC)) != CLS_OK) {
        json_object_put(root);
        return st;
    }
    int fd = out.fd;
    size_t len = strlen(text), done = 0;
    while (done < len) {
        ssize_t k = write(fd, text + done, len - done);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) {
            st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot write: %s — check free space", strerror(errno));
            break;
        }
        done += (size_t)k;
    }
    if (st == CLS_OK && write(fd, "\n", 1) != 1)
        st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot write: %s — check free space", strerror(errno));
    if (st == CLS_OK) st = cls_out_commit(&out, ctx);
    else cls_out_abort(&out);
    json_object_put(root);
    return st;
}

/* ================================================================ reading */

static int get_number(json_object *o, double *v) {
    if (!o) return 0;
    enum json_type t = json_object_get_type(o);
    if (t != json_type_double && t != json_type_int) return 0;
    *v = json_object_get_double(o);
    return isfinite(*v);
}

static cls_status read_text(cls_ctx *ctx, const char *path, char **out, size_t *len_out) {
    int e = cls_read_file(path, CALIB_MAX_FILE, out, len_out);
    if (e == EFBIG)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "larger than %zu MiB — not a calibration file", CALIB_MAX_FILE >> 20);
    if (e == ENOMEM) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    if (e == EIO) return cls_error(ctx, CLS_ERR_IO, path, 0, "read error — check the file");
    if (e) return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot open: %s — check the path", cls_input_error(e));
    return CLS_OK;
}

static long line_of(const char *buf, size_t off) {
    long line = 1;
    for (size_t i = 0; i < off && buf[i]; i++)
        if (buf[i] == '\n') line++;
    return line;
}

static cls_status parse_into(cls_rig *r, cls_ctx *ctx, const char *path, json_object *root) {
    json_object *o;
    if (!json_object_is_type(root, json_type_object))
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "the top level is not a JSON object — not a calibration file");
    if (!json_object_object_get_ex(root, "format", &o) || !json_object_is_type(o, json_type_string) ||
        strcmp(json_object_get_string(o), CALIB_FORMAT) != 0)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "key \"format\" is missing or not \"" CALIB_FORMAT "\" — not a calibration file");
    if (!json_object_object_get_ex(root, "version", &o) || !json_object_is_type(o, json_type_int))
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "key \"version\" is missing or not an integer");
    int64_t ver = json_object_get_int64(o);
    if (ver != CALIB_VERSION)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "calibration format version %lld is not supported (this cls reads version %d)%s",
                         (long long)ver, CALIB_VERSION, ver > CALIB_VERSION ? " — written by a newer cls" : "");
    const char *dims[2] = {"width_px", "height_px"};
    int *dst[2] = {&r->width, &r->height};
    for (int k = 0; k < 2; k++) {
        if (!json_object_object_get_ex(root, dims[k], &o) || !json_object_is_type(o, json_type_int))
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "key \"%s\" is missing or not an integer", dims[k]);
        int64_t v = json_object_get_int64(o);
        if (v <= 0 || v > 1000000)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "key \"%s\" = %lld is not a plausible sensor size", dims[k], (long long)v);
        *dst[k] = (int)v;
    }
    json_object *params;
    if (!json_object_object_get_ex(root, "parameters", &params) || !json_object_is_type(params, json_type_object))
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "key \"parameters\" is missing or not an object");
    for (int i = 0; i < CLS_RIG_COUNT; i++) {
        const char *name = cls_rig_param_name(i);
        json_object *e, *v, *s;
        if (!json_object_object_get_ex(params, name, &e) || !json_object_is_type(e, json_type_object))
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "parameter \"%s\" is missing or not an object", name);
        if (!json_object_object_get_ex(e, "value", &v) || !get_number(v, &r->p[i]))
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "parameters.%s.value is missing or not a finite number", name);
        if (!json_object_object_get_ex(e, "sigma", &s) || !get_number(s, &r->sigma[i]) || r->sigma[i] < 0)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "parameters.%s.sigma is missing or not a finite number >= 0", name);
    }
    json_object_object_foreach(params, key, val) {
        (void)val;
        if (cls_rig_param_index(key) < 0) cls_warn(ctx, path, 0, "unknown parameter \"%s\" ignored", key);
    }
    json_object *cov;
    if (!json_object_object_get_ex(root, "covariance_geometry", &cov) || !json_object_is_type(cov, json_type_array) ||
        json_object_array_length(cov) != NG)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "key \"covariance_geometry\" is missing or not an array of %d rows", NG);
    for (int i = 0; i < NG; i++) {
        json_object *row = json_object_array_get_idx(cov, (size_t)i);
        if (!json_object_is_type(row, json_type_array) || json_object_array_length(row) != NG)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "covariance_geometry[%d] is not an array of %d numbers", i, NG);
        for (int j = 0; j < NG; j++)
            if (!get_number(json_object_array_get_idx(row, (size_t)j), &r->cov[i * NG + j]))
                return cls_error(ctx, CLS_ERR_INPUT, path, 0, "covariance_geometry[%d][%d] is not a finite number", i, j);
        if (r->cov[i * NG + i] < 0)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "covariance_geometry[%d][%d] (the variance of %s) is negative", i, i,
                             cls_rig_param_name(i));
    }
    return CLS_OK;
}

cls_status cls_calib_read(cls_rig *rig, cls_ctx *ctx, const char *path) {
    if (!rig || !path || !*path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_calib_read: NULL rig or path");
    char *buf = NULL;
    size_t len = 0;
    cls_status st = read_text(ctx, path, &buf, &len);
    if (st != CLS_OK) return st;
    json_tokener *tok = json_tokener_new();
    if (!tok) { free(buf); return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory"); }
    json_object *root = json_tokener_parse_ex(tok, buf, (int)len);
    enum json_tokener_error jerr = json_tokener_get_error(tok);
    size_t end = json_tokener_get_parse_end(tok);
    if (!root && jerr == json_tokener_success && end < len) {
        /* json-c 0.16 has no error code for a failed allocation: it stops early with "success" */
        st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory while parsing the calibration file");
    } else if (!root || jerr != json_tokener_success) {
        long line = line_of(buf, end);
        st = cls_error(ctx, CLS_ERR_INPUT, path, line, "not valid JSON: %s — the file is damaged or not a calibration file",
                       jerr == json_tokener_continue ? "unexpected end of file" : json_tokener_error_desc(jerr));
    } else {
        for (size_t i = end; i < len && st == CLS_OK; i++)
            if (buf[i] != ' ' && buf[i] != '\n' && buf[i] != '\r' && buf[i] != '\t')
                st = cls_error(ctx, CLS_ERR_INPUT, path, line_of(buf, i), "text after the JSON object — the file is damaged");
        size_t at = 0, kl = 0;
        if (st == CLS_OK && cls_json_find_duplicate_key(buf, len, &at, &kl)) {
            size_t col = 1;
            for (size_t i = at; i > 0 && buf[i - 1] != '\n'; i--) col++;
            st = cls_error(ctx, CLS_ERR_INPUT, path, line_of(buf, at),
                           "column %zu: key \"%.*s\" appears twice in the same object — keys must be unique (the "
                           "earlier value would be ignored without a word)",
                           col, (int)(kl > 60 ? 60 : kl), buf + at + 1);
        }
    }
    json_tokener_free(tok);
    if (st == CLS_OK) {
        cls_rig r;
        memset(&r, 0, sizeof r);
        st = parse_into(&r, ctx, path, root);
        if (st == CLS_OK) *rig = r;
    }
    json_object_put(root);
    free(buf);
    return st;
}
