/* Rendered images: linear EXR, tone-mapped PNG, false-colour PNG with a scale bar. */
#include "internal_export.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int cmp_float(const void *a, const void *b) {
    float x = *(const float *)a, y = *(const float *)b;
    return x < y ? -1 : x > y;
}

static double srgb(double v) {
    if (v <= 0) return 0;
    if (v >= 1) return 1;
    return v <= 0.0031308 ? 12.92 * v : 1.055 * pow(v, 1 / 2.4) - 0.055;
}

cls_status cls_export_image(cls_ctx *ctx, const char *path, int w, int h, const float *Y, int false_colour,
                            const char *unit) {
    size_t n = 0;
    if (!Y || w < 1 || h < 1 || !cls_size_mul(&n, (size_t)w, (size_t)h) || n > cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "image of %d x %d pixels is empty or beyond the limit", w, h);
    for (size_t i = 0; i < n; i++)
        if (!isfinite(Y[i])) return cls_error(ctx, CLS_ERR_INPUT, path, 0, "pixel (%zu, %zu) is not finite", i % (size_t)w, i / (size_t)w);
    size_t len = strlen(path);
    int is_exr = len >= 4 && !strcmp(path + len - 4, ".exr"), is_png = len >= 4 && !strcmp(path + len - 4, ".png");
    if (is_exr) {
        if (false_colour) return cls_error(ctx, CLS_ERR_USAGE, path, 0, "false colour is for .png pictures — an .exr keeps linear values");
        const char *names[1] = {"Y"};
        const float *planes[1] = {Y};
        return cls_export_exr_image(ctx, path, w, h, 1, names, planes, NULL);
    }
    if (!is_png) return cls_error(ctx, CLS_ERR_USAGE, path, 0, "unknown image type — use .exr (linear) or .png");
    /* the scale: the 99th percentile of lit pixels (tone mapping) or the maximum (false colour) */
    float *lit = malloc(n * sizeof(float));
    if (!lit) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    size_t m = 0;
    for (size_t i = 0; i < n; i++) if (Y[i] > 0) lit[m++] = Y[i];
    double top = 1;
    if (m) {
        qsort(lit, m, sizeof(float), cmp_float);
        top = false_colour ? lit[m - 1] : lit[(size_t)(0.99 * (double)(m - 1))];
    }
    free(lit);
    if (!(top > 0)) top = 1;
    int bar = false_colour ? 110 : 0, H = h < 220 && false_colour ? 220 : h;
    cairo_surface_t *surf = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, w + bar, H);
    if (cairo_surface_status(surf) != CAIRO_STATUS_SUCCESS) {
        cairo_surface_destroy(surf);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "cairo could not make a %d x %d picture", w + bar, H);
    }
    cairo_surface_flush(surf);
    unsigned char *data = cairo_image_surface_get_data(surf);
    int stride = cairo_image_surface_get_stride(surf);
    for (int y = 0; y < H; y++) {
        uint32_t *row = (uint32_t *)(data + (size_t)y * stride);
        for (int x = 0; x < w + bar; x++) row[x] = 0xffffffffu;
    }
    for (int y = 0; y < h; y++) {
        uint32_t *row = (uint32_t *)(data + (size_t)y * stride);
        for (int x = 0; x < w; x++) {
            double v = Y[(size_t)y * w + x] / top;
            if (false_colour) row[x] = cls_export_viridis(v);
            else {
                uint32_t g = (uint32_t)lround(255 * srgb(v));
                row[x] = 0xff000000u | g << 16 | g << 8 | g;
            }
        }
    }
    cairo_surface_mark_dirty(surf);
    if (false_colour) {
        cairo_t *cr = cairo_create(surf);
        int bx = w + 20, by0 = 30, by1 = H - 30, bw = 18;
        for (int y = by0; y < by1; y++) {
            uint32_t c = cls_export_viridis((double)(by1 - 1 - y) / (by1 - by0 - 1));
            cairo_set_source_rgb(cr, ((c >> 16) & 255) / 255.0, ((c >> 8) & 255) / 255.0, (c & 255) / 255.0);
            cairo_rectangle(cr, bx, y, bw, 1);
            cairo_fill(cr);
        }
        cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
        cairo_set_line_width(cr, 1);
        cairo_rectangle(cr, bx + 0.5, by0 + 0.5, bw, by1 - by0 - 1);
        cairo_stroke(cr);
        cls_draw_font(cr, 12, 0);
        double step = cls_draw_nice_step(top, 5);
        int dec = cls_draw_step_decimals(step);
        for (double v = 0; v <= top * (1 + 1e-9); v += step) {
            double y = by1 - 1 - v / top * (by1 - by0 - 1);
            cls_draw_line(cr, bx + bw, y, bx + bw + 5, y);
            char lab[64];
            snprintf(lab, sizeof lab, "%.*f", dec, v);
            cls_draw_text_at(cr, bx + bw + 8, y + 4, lab, 0);
        }
        char u[64];
        snprintf(u, sizeof u, "[%s]", unit ? unit : "cd/m^2");
        cls_draw_text_at(cr, bx, by0 - 10, u, 0);
        cairo_destroy(cr);
    }
    cls_out t;
    cls_status st = cls_out_open(&t, ctx, path, CLS_OUT_SYNC);
    if (!st) {
        cls_draw_sink s = {t.fd, 0};
        cairo_status_t cs = cairo_surface_write_to_png_stream(surf, cls_draw_sink_write, &s);
        if (cs != CAIRO_STATUS_SUCCESS || s.err) {
            cls_out_abort(&t);
            st = s.err ? cls_output_error(ctx, path, s.err, "cannot write")
                       : cls_draw_cairo_fail(ctx, path, cs);
        } else st = cls_out_commit(&t, ctx);
    }
    cairo_surface_destroy(surf);
    return st;
}
