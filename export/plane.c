/* plane.c — receiver-plane grids to CSV, EXR and PNG, and the export writers' shared I/O
 * helpers (messages, whole writes). Every file goes through core's cls_out (whole or not at all,
 * docs/ARCHITECTURE.md §7). */
#include "internal_export.h"

#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <locale.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openexr.h>

/* ---------------------------------------------------------------- I/O helpers */


/* ---------------------------------------------------------------- checks */

const char *cls_export_unit(const cls_plane_grid *g) {
    return g->unit && *g->unit ? g->unit : "lx";
}

cls_status cls_export_check_grid(cls_ctx *ctx, const char *path, const cls_plane_grid *g,
                                 const char *label) {
    if (!label) label = "";
    if (!g) return cls_error(ctx, CLS_ERR_USAGE, path, 0, "%sno grid given — pass a cls_plane_grid", label);
    if (g->n < 1)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "%sgrid of %d x %d cells — the grid needs at least 1 x 1 cells", label, g->n, g->n);
    size_t cells;
    size_t max = cls_ctx_limits(ctx)->max_image_pixels;
    if (!cls_size_mul(&cells, (size_t)g->n, (size_t)g->n) || cells > max)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0,
                         "%sgrid of %d x %d cells exceeds the limit of %zu pixels — use a coarser grid or raise max_image_pixels",
                         label, g->n, g->n, max);
    if (!g->value) return cls_error(ctx, CLS_ERR_USAGE, path, 0, "%sgrid without values — pass n*n values", label);
    if (!isfinite(g->size_m) || g->size_m <= 0)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "%sreceiver size %g m — the size must be a positive number", label, g->size_m);
    if (!isfinite(g->z_m))
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "%splane distance z = %g — z must be finite", label, g->z_m);
    for (size_t k = 0; k < cells; k++) {
        double v = g->value[k];
        if (!isfinite(v)) {
            int i = (int)(k % (size_t)g->n), j = (int)(k / (size_t)g->n);
            double x = -0.5 * g->size_m + (i + 0.5) * g->size_m / g->n;
            double y = -0.5 * g->size_m + (j + 0.5) * g->size_m / g->n;
            return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                             "%scell (i=%d, j=%d) at x = %.6g m, y = %.6g m is %s — the grid must hold finite values only",
                             label, i, j, x, y, isnan(v) ? "NaN" : "infinite");
        }
    }
    return CLS_OK;
}

/* ---------------------------------------------------------------- CSV */

static cls_status write_csv(cls_ctx *ctx, const char *path, const cls_plane_grid *g) {
    cls_out t;
    cls_status st = cls_out_open(&t, ctx, path, CLS_OUT_SYNC);
    if (st) return st;
    FILE *f = cls_out_stream(&t);
    if (!f) {
        int err = errno;
        cls_out_abort(&t);
        return cls_output_error(ctx, path, err, "cannot write");
    }
    setvbuf(f, NULL, _IOFBF, 1 << 16);
    /* The caller may have set a locale with a decimal comma; CSV needs '.'. */
    locale_t cloc = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
    locale_t old = cloc ? uselocale(cloc) : (locale_t)0;

    int n = g->n;
    double h = g->size_m / n, x0 = -0.5 * g->size_m;
    int bad = fputs("x_m,y_m,E\n", f) < 0;
    for (int j = 0; j < n && !bad; j++) {
        double y = x0 + (j + 0.5) * h;
        const double *row = g->value + (size_t)j * (size_t)n;
        for (int i = 0; i < n; i++) {
            if (fprintf(f, "%.9g,%.9g,%.9g\n", x0 + (i + 0.5) * h, y, row[i]) < 0) { bad = 1; break; }
        }
    }
    if (cloc) { uselocale(old); freelocale(cloc); }
    int err = errno;
    if (!bad && fflush(f) != 0) { bad = 1; err = errno; }
    if (fclose(f) != 0 && !bad) { bad = 1; err = errno; } /* the commit flushes t.fd to disk */
    if (bad) {
        cls_out_abort(&t);
        return cls_output_error(ctx, path, err ? err : EIO, "cannot write");
    }
    return cls_out_commit(&t, ctx);
}

/* ---------------------------------------------------------------- EXR */

typedef struct exr_sink {
    int fd;
    int err;        /* errno of the first failed write */
    char msg[256];  /* the first message OpenEXR reported */
} exr_sink;

static int64_t exr_sink_write(exr_const_context_t ectx, void *user, const void *buf, uint64_t sz,
                              uint64_t offset, exr_stream_error_func_ptr_t error_cb) {
    exr_sink *s = user;
    if (sz > (uint64_t)SIZE_MAX / 2 || cls_pwrite_all(s->fd, buf, (size_t)sz, offset) != 0) {
        if (!s->err) s->err = sz > (uint64_t)SIZE_MAX / 2 ? EOVERFLOW : errno;
        if (error_cb) error_cb(ectx, EXR_ERR_WRITE_IO, "write failed: %s", strerror(s->err));
        return -1;
    }
    return (int64_t)sz;
}

/* The library never prints: OpenEXR's messages are kept and folded into ours. */
/* The sink of the image this thread is writing: OpenEXR 3.1.5 calls the handler with the write
 * context's lock held, which exr_get_user_data would take again (a deadlock on the first
 * failed write; core/lf_exr.c says more). */
static _Thread_local exr_sink *writing;

static void exr_sink_error(exr_const_context_t ectx, exr_result_t code, const char *msg) {
    (void)ectx;
    (void)code;
    exr_sink *s = writing;
    if (s && !s->msg[0]) snprintf(s->msg, sizeof s->msg, "%s", msg ? msg : "");
}

static cls_status exr_fail(cls_ctx *ctx, const char *path, exr_sink *s, exr_result_t rv, const char *what) {
    if (s->err) return cls_output_error(ctx, path, s->err, "cannot write");
    return cls_error(ctx, rv == EXR_ERR_OUT_OF_MEMORY ? CLS_ERR_NOMEM : CLS_ERR_INTERNAL, path, 0,
                     "OpenEXR failed to %s: %s — this is a bug or a broken OpenEXR installation",
                     what, s->msg[0] ? s->msg : exr_get_default_error_message(rv));
}

cls_status cls_export_exr_image(cls_ctx *ctx, const char *path, int w, int h, int nch, const char *const *names,
                                const float *const *planes, const cls_plane_grid *plane_attrs) {
    cls_out t;
    cls_status st = cls_out_open(&t, ctx, path, CLS_OUT_SYNC);
    if (st) return st;

    exr_sink sink = {t.fd, 0, {0}};
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.user_data = &sink;
    init.write_fn = exr_sink_write;
    init.error_handler_fn = exr_sink_error;
    exr_context_t ex = NULL;
    int part = 0;
    exr_result_t rv;
    const char *stage = "start the file";
    writing = &sink;
    rv = exr_start_write(&ex, path, EXR_WRITE_FILE_DIRECTLY, &init);
    if (rv == EXR_ERR_SUCCESS) { stage = "add the part"; rv = exr_add_part(ex, NULL, EXR_STORAGE_SCANLINE, &part); }
    if (rv == EXR_ERR_SUCCESS) { stage = "set the header"; rv = exr_initialize_required_attr_simple(ex, part, w, h, EXR_COMPRESSION_ZIP); }
    for (int c = 0; c < nch && rv == EXR_ERR_SUCCESS; c++)
        rv = exr_add_channel(ex, part, names[c], EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LINEAR, 1, 1);
    if (plane_attrs) {
        if (rv == EXR_ERR_SUCCESS) rv = exr_attr_set_double(ex, part, "clsPlaneZ", plane_attrs->z_m);
        if (rv == EXR_ERR_SUCCESS) rv = exr_attr_set_double(ex, part, "clsSize", plane_attrs->size_m);
        if (rv == EXR_ERR_SUCCESS) rv = exr_attr_set_string(ex, part, "clsUnit", cls_export_unit(plane_attrs));
    }
    if (rv == EXR_ERR_SUCCESS) { stage = "write the header"; rv = exr_write_header(ex); }

    int32_t lines = 1;
    if (rv == EXR_ERR_SUCCESS) rv = exr_get_scanlines_per_chunk(ex, part, &lines);
    if (rv == EXR_ERR_SUCCESS && lines < 1) lines = 1;
    exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
    cls_exr_guard guard = {0}; /* outlives enc: the wrapped compress step reads it */
    int enc_live = 0;
    stage = "encode the pixels";
    for (int y = 0; rv == EXR_ERR_SUCCESS && y < h; y += lines) {
        exr_chunk_info_t ci;
        rv = exr_write_scanline_chunk_info(ex, part, y, &ci);
        if (rv != EXR_ERR_SUCCESS) break;
        if (!enc_live) {
            rv = exr_encoding_initialize(ex, part, &ci, &enc);
            if (rv != EXR_ERR_SUCCESS) break;
            enc_live = 1;
        } else {
            rv = exr_encoding_update(ex, part, &ci, &enc);
            if (rv != EXR_ERR_SUCCESS) break;
        }
        /* the encoder lists channels sorted by name; match each to ours */
        for (int e = 0; e < enc.channel_count; e++) {
            int c = 0;
            while (c < nch && strcmp(enc.channels[e].channel_name, names[c]) != 0) c++;
            if (c == nch) c = 0;
            enc.channels[e].encode_from_ptr = (const uint8_t *)(planes[c] + (size_t)y * (size_t)w);
            enc.channels[e].user_pixel_stride = (int32_t)sizeof(float);
            enc.channels[e].user_line_stride = (int32_t)(sizeof(float) * (size_t)w);
            enc.channels[e].user_data_type = EXR_PIXEL_FLOAT;
            enc.channels[e].user_bytes_per_element = (int16_t)sizeof(float);
        }
        rv = exr_encoding_choose_default_routines(ex, part, &enc);
        cls_exr_guard_compress(&enc, &guard);
        if (rv == EXR_ERR_SUCCESS) rv = exr_encoding_run(ex, part, &enc);
    }
    if (enc_live) {
        exr_result_t r2 = exr_encoding_destroy(ex, &enc);
        if (rv == EXR_ERR_SUCCESS) rv = r2;
    }
    if (ex) {
        /* exr_finish writes the chunk offset table, so its result matters. */
        exr_result_t r2 = exr_finish(&ex);
        if (rv == EXR_ERR_SUCCESS) { rv = r2; stage = "finish the file"; }
    }
    writing = NULL;
    if (rv != EXR_ERR_SUCCESS || sink.err) {
        cls_out_abort(&t);
        return exr_fail(ctx, path, &sink, rv, stage);
    }
    return cls_out_commit(&t, ctx);
}

static cls_status write_exr(cls_ctx *ctx, const char *path, const cls_plane_grid *g) {
    int n = g->n;
    for (size_t k = 0; k < (size_t)n * (size_t)n; k++) {
        if (fabs(g->value[k]) > FLT_MAX) {
            int i = (int)(k % (size_t)n), j = (int)(k / (size_t)n);
            return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                             "cell (i=%d, j=%d) holds %g, beyond the range of a float — write CSV instead", i, j, g->value[k]);
        }
    }
    /* Row r of the image is j = n-1-r so that viewers show +y up. */
    float *img = malloc((size_t)n * (size_t)n * sizeof *img);
    if (!img) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for a %d x %d image — use a coarser grid", n, n);
    for (int r = 0; r < n; r++) {
        const double *src = g->value + (size_t)(n - 1 - r) * (size_t)n;
        float *dst = img + (size_t)r * (size_t)n;
        for (int i = 0; i < n; i++) dst[i] = (float)src[i];
    }
    const char *names[1] = {"Y"};
    const float *planes[1] = {img};
    cls_status st = cls_export_exr_image(ctx, path, n, n, 1, names, planes, g);
    free(img);
    return st;
}

/* ---------------------------------------------------------------- dispatch */

static const char *extension(const char *path) {
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    const char *dot = strrchr(base, '.');
    return dot && dot != base ? dot : "";
}

cls_status cls_export_plane(cls_ctx *ctx, const char *path, const cls_plane_grid *g) {
    if (!path || !*path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "no output path — give a file name ending in .csv, .exr or .png");
    const char *ext = extension(path);
    enum { CSV, EXR, PNG } kind;
    if (!strcasecmp(ext, ".csv")) kind = CSV;
    else if (!strcasecmp(ext, ".exr")) kind = EXR;
    else if (!strcasecmp(ext, ".png")) kind = PNG;
    else
        return cls_error(ctx, CLS_ERR_USAGE, path, 0,
                         "unknown output format \"%s\" — use a file name ending in .csv, .exr or .png", ext);
    cls_status st = cls_export_check_grid(ctx, path, g, "");
    if (st) return st;
    switch (kind) {
    case CSV: return write_csv(ctx, path, g);
    case EXR: return write_exr(ctx, path, g);
    case PNG: {
        char header[160];
        const char *u = cls_export_unit(g);
        const char *what = !strcmp(u, "lx") ? "Illuminance" : !strcmp(u, "W/m^2") ? "Irradiance" : "E";
        snprintf(header, sizeof header, "%s on the plane z = %.6g m", what, g->z_m);
        double vmax = -INFINITY, sum = 0;
        size_t cells = (size_t)g->n * (size_t)g->n;
        for (size_t k = 0; k < cells; k++) {
            sum += g->value[k];
            if (g->value[k] > vmax) vmax = g->value[k];
        }
        int in_mm = g->size_m / g->n < 1.0;
        double cell = (in_mm ? 1000.0 : 1.0) * g->size_m / g->n;
        char caption[256], ustr[32];
        snprintf(ustr, sizeof ustr, "%s", !strcmp(u, "W/m^2") ? "W/m²" : u);
        locale_t cloc = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
        locale_t old = cloc ? uselocale(cloc) : (locale_t)0;
        char smax[48], smean[48], scell[48];
        cls_export_format_number(smax, sizeof smax, vmax, 4);
        cls_export_format_number(smean, sizeof smean, sum / (double)cells, 4);
        cls_export_format_number(scell, sizeof scell, cell, 3);
        snprintf(caption, sizeof caption, "%d × %d cells of %s %s · max %s %s · mean %s %s",
                 g->n, g->n, scell, in_mm ? "mm" : "m", smax, ustr, smean, ustr);
        if (cloc) { uselocale(old); freelocale(cloc); }
        cls_panel p;
        p.title = header;
        p.grid = *g;
        return cls_export_render_png(ctx, path, &p, 1, 0.0, NULL, caption);
    }
    }
    return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "unreachable — report a bug");
}
