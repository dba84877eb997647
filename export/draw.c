/* Drawing helpers shared by export/picture.c and export/plot.c: text, lines, tick steps. */
#include <cairo.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "internal_export.h"

void cls_draw_font(cairo_t *cr, double size, int bold) {
    cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
    cairo_set_font_size(cr, size);
}

double cls_draw_text_width(cairo_t *cr, const char *s) {
    cairo_text_extents_t e;
    cairo_text_extents(cr, s, &e);
    return e.x_advance;
}

void cls_draw_text_at(cairo_t *cr, double x, double y, const char *s, double align) {
    cairo_move_to(cr, x - align * cls_draw_text_width(cr, s), y);
    cairo_show_text(cr, s);
}

void cls_draw_line(cairo_t *cr, double x0, double y0, double x1, double y1) {
    cairo_move_to(cr, x0, y0);
    cairo_line_to(cr, x1, y1);
    cairo_stroke(cr);
}

double cls_draw_nice_step(double range, int target) {
    double raw = range / target;
    if (!(raw > 0)) return 1;
    double p = pow(10.0, floor(log10(raw)));
    double f = raw / p;
    return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
}

int cls_draw_step_decimals(double step) {
    int d = (int)ceil(-log10(step) - 1e-9);
    return d > 0 ? d : 0;
}

cairo_status_t cls_draw_sink_write(void *closure, const unsigned char *data, unsigned int len) {
    cls_draw_sink *s = closure;
    if (cls_write_all(s->fd, data, len) != 0) {
        if (!s->err) s->err = errno ? errno : EIO;
        return CAIRO_STATUS_WRITE_ERROR;
    }
    return CAIRO_STATUS_SUCCESS;
}

cls_status cls_draw_cairo_fail(cls_ctx *ctx, const char *path, cairo_status_t cs) {
    return cls_error(ctx, cs == CAIRO_STATUS_NO_MEMORY ? CLS_ERR_NOMEM : CLS_ERR_INTERNAL, path, 0,
                     "cairo failed to draw the picture: %s — %s", cairo_status_to_string(cs),
                     cs == CAIRO_STATUS_NO_MEMORY ? "free some memory or draw a smaller picture"
                                                  : "this is a bug or a broken cairo installation");
}

void cls_draw_ellipsize(cairo_t *cr, char *s, size_t cap, double maxw) {
    if (cls_draw_text_width(cr, s) <= maxw) return;
    size_t len = strlen(s);
    char tmp[512];
    while (len > 0) {
        do len--; while (len > 0 && ((unsigned char)s[len] & 0xc0) == 0x80);
        snprintf(tmp, sizeof tmp, "%.*s…", (int)len, s);
        if (cls_draw_text_width(cr, tmp) <= maxw) break;
    }
    snprintf(s, cap, "%s", len > 0 ? tmp : "…");
}
