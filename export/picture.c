/* picture.c — false-colour pictures of receiver grids through cairo: the viridis colour
 * map, panels with axes in mm or m, a shared colour scale bar with 1-2-5 ticks, titles and
 * a wrapped caption. Used for single planes (cls_export_plane with .png) and side-by-side
 * comparisons (cls_export_panels_png). */
#include "internal_export.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include <cairo.h>

/* ---------------------------------------------------------------- colour map */

/* viridis (van der Walt, Smith, Firing; matplotlib, CC0): 33 points at t = k/32 taken by
 * linear interpolation from the published 256-entry table; linear interpolation between
 * them reproduces that table to within 1.7/255 per channel. */
static const float viridis[33][3] = {
    {0.267004f, 0.004874f, 0.329415f}, {0.276987f, 0.050151f, 0.375542f}, {0.282302f, 0.094624f, 0.417024f},
    {0.282902f, 0.135449f, 0.453035f}, {0.278919f, 0.174879f, 0.482972f}, {0.270788f, 0.213324f, 0.506643f},
    {0.259266f, 0.250672f, 0.524378f}, {0.245374f, 0.286704f, 0.536971f}, {0.230223f, 0.321297f, 0.545488f},
    {0.214836f, 0.354470f, 0.551027f}, {0.199995f, 0.386377f, 0.554533f}, {0.186132f, 0.417256f, 0.556682f},
    {0.173302f, 0.447386f, 0.557850f}, {0.161265f, 0.477036f, 0.558125f}, {0.149668f, 0.506440f, 0.557329f},
    {0.138415f, 0.535767f, 0.555090f}, {0.128148f, 0.565107f, 0.550893f}, {0.120875f, 0.594465f, 0.544158f},
    {0.120325f, 0.623765f, 0.534308f}, {0.130961f, 0.652859f, 0.520817f}, {0.155378f, 0.681539f, 0.503240f},
    {0.192974f, 0.709556f, 0.481231f}, {0.241467f, 0.736626f, 0.454543f}, {0.298636f, 0.762445f, 0.423019f},
    {0.362859f, 0.786695f, 0.386589f}, {0.432985f, 0.809056f, 0.345271f}, {0.508094f, 0.829231f, 0.299221f},
    {0.587266f, 0.846982f, 0.248871f}, {0.669358f, 0.862217f, 0.195444f}, {0.752867f, 0.875089f, 0.142650f},
    {0.835913f, 0.886110f, 0.102462f}, {0.916550f, 0.896130f, 0.100822f}, {0.993248f, 0.906157f, 0.143936f},
};

/* Opaque ARGB32 pixel for t in [0, 1] (clamped; NaN never reaches here). */
static uint32_t colormap(double t) {
    if (!(t > 0)) t = 0;
    if (t > 1) t = 1;
    double x = t * 32.0;
    int k = (int)x;
    if (k > 31) k = 31;
    double f = x - k;
    uint32_t px = 0xff000000u;
    for (int c = 0; c < 3; c++) {
        double v = viridis[k][c] * (1 - f) + viridis[k + 1][c] * f;
        px |= (uint32_t)lround(v * 255.0) << (16 - 8 * c);
    }
    return px;
}

uint32_t cls_export_viridis(double t) { return colormap(t); }

/* ---------------------------------------------------------------- layout constants */

#define FS_HEADER 18.0
#define FS_TITLE 15.0
#define FS_AXIS 14.0
#define FS_TICK 13.0
#define FS_CAPTION 14.0
#define FS_MIN 12.0

enum {
    MARGIN = 16,
    HEADER_H = 30,    /* the header line, when there is one */
    TITLE_H = 28,     /* the row of panel titles (and the scale bar's unit) */
    LEFT = 88,        /* y axis title and tick labels */
    GAP = 52,         /* between panels: room for the x tick labels of both */
    BAR_GAP = 30,     /* last panel to the scale bar */
    BAR_W = 22,
    BAR_LABELS = 72,  /* tick marks and labels right of the bar */
    BOTTOM = 58,      /* x tick labels and axis title */
    CAPTION_LINE = 20,
    CAPTION_MAX_LINES = 8,
    TICK = 5
};

static int panel_side(int npanels, int n) {
    int base = npanels == 1 ? 420 : 320;
    if (n >= base) return n <= 2 * base ? n : 2 * base;
    /* An integer magnification draws every cell the same size; give it up only when it
     * would blow the panel up too far (then cells differ by at most one pixel). */
    int m = (base + n - 1) / n;
    return n * m <= base * 8 / 5 ? n * m : base;
}

/* ---------------------------------------------------------------- text */

/* Sets the largest font size in [FS_MIN, size] at which s fits maxw and writes the text to
 * draw (ellipsized if even FS_MIN is too large) to out[512]. */
static void fit_text(cairo_t *cr, const char *s, double maxw, double size, int bold, char out[512]) {
    snprintf(out, 512, "%s", s);
    for (double fs = size; fs >= FS_MIN; fs -= 1.0) {
        cls_draw_font(cr, fs, bold);
        if (cls_draw_text_width(cr, out) <= maxw) return;
    }
    cls_draw_ellipsize(cr, out, 512, maxw);
}

/* Greedy word wrap of the caption (paragraphs split at '\n') to lines of at most maxw.
 * Returns the number of lines, at most CAPTION_MAX_LINES (the last one then ends in an
 * ellipsis); lines[] get malloc'd strings when `lines` is not NULL. -1: out of memory. */
static int wrap_caption(cairo_t *cr, const char *caption, double maxw, char **lines) {
    if (!caption || !*caption) return 0;
    cls_draw_font(cr, FS_CAPTION, 0);
    size_t cap = strlen(caption) + 8;
    char *cur = malloc(cap), *trial = malloc(cap);
    int count = 0, truncated = 0, oom = 0;
    if (!cur || !trial) { oom = 1; goto out; }
    for (const char *p = caption; *p && !truncated;) {
        const char *eol = strchr(p, '\n');
        const char *end = eol ? eol : p + strlen(p);
        cur[0] = 0;
        for (const char *w = p; w < end && !truncated;) {
            while (w < end && *w == ' ') w++;
            if (w >= end) break;
            const char *we = w;
            while (we < end && *we != ' ') we++;
            snprintf(trial, cap, "%s%s%.*s", cur, cur[0] ? " " : "", (int)(we - w), w);
            if (cur[0] && cls_draw_text_width(cr, trial) > maxw) {
                if (count == CAPTION_MAX_LINES) { truncated = 1; break; }
                if (lines && !(lines[count] = strdup(cur))) { oom = 1; goto out; }
                count++;
                snprintf(cur, cap, "%.*s", (int)(we - w), w);
            } else {
                memcpy(cur, trial, strlen(trial) + 1);
            }
            w = we;
        }
        if (!truncated) {
            if (count == CAPTION_MAX_LINES) truncated = 1;
            else {
                if (lines && !(lines[count] = strdup(cur))) { oom = 1; goto out; }
                count++;
            }
        }
        p = eol ? eol + 1 : end;
    }
    if (truncated && lines && count > 0) {
        /* Mark the cut: drop words from the last line until "line …" fits. */
        char *last = lines[count - 1];
        for (;;) {
            snprintf(trial, cap, "%s …", last);
            char *sp = strrchr(last, ' ');
            if (cls_draw_text_width(cr, trial) <= maxw || !sp) break;
            *sp = 0;
        }
        char *l2 = strdup(trial);
        if (!l2) { oom = 1; goto out; }
        free(last);
        lines[count - 1] = l2;
    }
out:
    if (oom && lines) for (int i = 0; i < count; i++) { free(lines[i]); lines[i] = NULL; }
    free(cur);
    free(trial);
    return oom ? -1 : count;
}

int cls_picture_layout_for(cls_picture_layout *lay, int npanels, int n, int header,
                           const char *caption) {
    if (npanels < 1 || npanels > CLS_PICTURE_MAX_PANELS || n < 1) return 0;
    memset(lay, 0, sizeof *lay);
    lay->side = panel_side(npanels, n);
    lay->width = LEFT + npanels * lay->side + (npanels - 1) * GAP + BAR_GAP + BAR_W + BAR_LABELS + MARGIN;
    for (int k = 0; k < npanels; k++) lay->panel_x[k] = LEFT + k * (lay->side + GAP);
    lay->bar_x = lay->panel_x[npanels - 1] + lay->side + BAR_GAP;
    lay->bar_w = BAR_W;
    lay->panel_y = MARGIN + (header ? HEADER_H : 0) + TITLE_H;
    if (caption && *caption) {
        cairo_surface_t *s = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, 1, 1);
        cairo_t *cr = cairo_create(s);
        int lines = wrap_caption(cr, caption, lay->width - LEFT - MARGIN, NULL);
        int bad = cairo_status(cr) != CAIRO_STATUS_SUCCESS;
        cairo_destroy(cr);
        cairo_surface_destroy(s);
        if (lines < 0 || bad) return 0;
        lay->caption_lines = lines;
    }
    lay->height = lay->panel_y + lay->side + BOTTOM + lay->caption_lines * CAPTION_LINE + MARGIN;
    return 1;
}

/* ---------------------------------------------------------------- ticks and labels */

/* The 1-2-5 step that cuts `range` into about `target` intervals. */
/* A tick label with a true minus sign (U+2212) and no "-0". */
static void tick_label(char *out, size_t cap, double v, int decimals) {
    char num[48];
    snprintf(num, sizeof num, "%.*f", decimals, fabs(v));
    int zero = 1;
    for (const char *c = num; *c; c++) if (*c >= '1' && *c <= '9') zero = 0;
    snprintf(out, cap, "%s%s", v < 0 && !zero ? "−" : "", num);
}

static const char *superscript(char c) {
    static const char *sup[] = {"⁰", "¹", "²", "³", "⁴", "⁵", "⁶", "⁷", "⁸", "⁹"};
    return c == '-' ? "⁻" : (c >= '0' && c <= '9') ? sup[c - '0'] : "";
}

void cls_export_format_number(char *out, size_t cap, double v, int sig) {
    char num[64];
    snprintf(num, sizeof num, "%.*g", sig, v);
    char *e = strchr(num, 'e');
    if (!e) { snprintf(out, cap, "%s", num); return; }
    *e = 0;
    int ex = atoi(e + 1);
    char ebuf[16], sup[64] = "";
    snprintf(ebuf, sizeof ebuf, "%d", ex);
    for (const char *c = ebuf; *c; c++) strcat(sup, superscript(*c));
    snprintf(out, cap, "%s × 10%s", num, sup);
}

/* "W/m^2" -> "W/m²" for display. */
static void pretty_unit(char *out, size_t cap, const char *u) {
    size_t o = 0;
    out[0] = 0;
    for (const char *c = u; *c && o + 4 < cap; c++) {
        if (c[0] == '^' && c[1] >= '0' && c[1] <= '9') {
            const char *s = superscript(c[1]);
            memcpy(out + o, s, strlen(s));
            o += strlen(s);
            c++;
        } else {
            out[o++] = *c;
        }
    }
    out[o] = 0;
}

/* ---------------------------------------------------------------- drawing */

static void panel_raster(cairo_surface_t *img, const cls_plane_grid *g, int side, double vmax) {
    int n = g->n;
    int stride = cairo_image_surface_get_stride(img);
    unsigned char *data = cairo_image_surface_get_data(img);
    cairo_surface_flush(img);
    for (int py = 0; py < side; py++) {
        /* Pixel rows run from the top, i.e. from the largest y. Each pixel shows the mean of
         * the cells whose index range it covers (nearest cell when magnifying). */
        int r0 = (int)((long long)py * n / side), r1 = (int)((long long)(py + 1) * n / side);
        if (r1 <= r0) r1 = r0 + 1;
        uint32_t *row = (uint32_t *)(data + (size_t)py * (size_t)stride);
        for (int px = 0; px < side; px++) {
            int c0 = (int)((long long)px * n / side), c1 = (int)((long long)(px + 1) * n / side);
            if (c1 <= c0) c1 = c0 + 1;
            double sum = 0;
            for (int rr = r0; rr < r1; rr++) {
                const double *v = g->value + (size_t)(n - 1 - rr) * (size_t)n;
                for (int c = c0; c < c1; c++) sum += v[c];
            }
            row[px] = colormap(sum / ((double)(r1 - r0) * (c1 - c0)) / vmax);
        }
    }
    cairo_surface_mark_dirty(img);
}

typedef struct axis_units {
    double scale;     /* metres -> displayed unit */
    const char *name; /* "mm" or "m" */
} axis_units;

static axis_units pick_units(double size_m) {
    axis_units u = {1.0, "m"};
    if (size_m < 2.0) { u.scale = 1000.0; u.name = "mm"; }
    return u;
}

/* Ticks and labels of one panel axis. horizontal: x ticks below, else y ticks left. */
static void draw_axis(cairo_t *cr, int x0, int y0, int side, double size_m, int horizontal, int labels) {
    axis_units u = pick_units(size_m);
    double half = 0.5 * size_m * u.scale;
    double step = cls_draw_nice_step(2 * half, 5);
    int dec = cls_draw_step_decimals(step);
    double digit_h;
    {
        cairo_text_extents_t e;
        cairo_text_extents(cr, "0", &e);
        digit_h = e.height;
    }
    for (long k = (long)ceil(-half / step - 1e-9); k * step <= half * (1 + 1e-9); k++) {
        double v = k * step;
        double f = (v + half) / (2 * half); /* 0 .. 1 along the axis */
        char lab[64];
        tick_label(lab, sizeof lab, v, dec);
        if (horizontal) {
            double x = floor(x0 + f * side) + 0.5;
            if (x > x0 + side) x -= 1.0;
            cls_draw_line(cr, x, y0 + side, x, y0 + side + TICK);
            if (labels) cls_draw_text_at(cr, x, y0 + side + TICK + 4 + digit_h, lab, 0.5);
        } else {
            double y = floor(y0 + side - f * side) + 0.5;
            if (y > y0 + side) y -= 1.0;
            cls_draw_line(cr, x0 - TICK, y, x0, y);
            if (labels) cls_draw_text_at(cr, x0 - TICK - 4, y + digit_h / 2, lab, 1.0);
        }
    }
}

static void draw_picture(cairo_t *cr, const cls_picture_layout *lay, const cls_panel *panels,
                         int npanels, double vmax, const char *header, char **caption_lines,
                         cairo_surface_t *raster) {
    const cls_plane_grid *g0 = &panels[0].grid;
    const double ink = 0.13, frame = 0.25;
    char buf[512];

    cairo_set_source_rgb(cr, 1, 1, 1);
    cairo_paint(cr);
    cairo_set_line_width(cr, 1.0);
    cairo_set_line_cap(cr, CAIRO_LINE_CAP_SQUARE);

    int top = MARGIN;
    if (header && *header) {
        cairo_set_source_rgb(cr, ink, ink, ink);
        double span_l = lay->panel_x[0], span_r = lay->panel_x[npanels - 1] + lay->side;
        fit_text(cr, header, lay->width - 2 * MARGIN, FS_HEADER, 1, buf);
        double w = cls_draw_text_width(cr, buf), cx = 0.5 * (span_l + span_r);
        if (cx - w / 2 < MARGIN) cx = MARGIN + w / 2;
        if (cx + w / 2 > lay->width - MARGIN) cx = lay->width - MARGIN - w / 2;
        cls_draw_text_at(cr, cx, top + 20, buf, 0.5);
    }

    axis_units u = pick_units(g0->size_m);
    for (int k = 0; k < npanels; k++) {
        int x0 = lay->panel_x[k], y0 = lay->panel_y;
        panel_raster(raster, &panels[k].grid, lay->side, vmax);
        cairo_set_source_surface(cr, raster, x0, y0);
        cairo_paint(cr);

        cairo_set_source_rgb(cr, frame, frame, frame);
        cairo_rectangle(cr, x0 - 0.5, y0 - 0.5, lay->side + 1, lay->side + 1);
        cairo_stroke(cr);
        cls_draw_font(cr, FS_TICK, 0);
        cairo_set_source_rgb(cr, ink, ink, ink);
        draw_axis(cr, x0, y0, lay->side, g0->size_m, 1, 1);
        draw_axis(cr, x0, y0, lay->side, g0->size_m, 0, k == 0);

        cls_draw_font(cr, FS_AXIS, 0);
        snprintf(buf, sizeof buf, "x [%s]", u.name);
        cls_draw_text_at(cr, x0 + lay->side / 2.0, y0 + lay->side + BOTTOM - 14, buf, 0.5);

        if (panels[k].title && *panels[k].title) {
            fit_text(cr, panels[k].title, lay->side + GAP - 8, FS_TITLE, 1, buf);
            cls_draw_text_at(cr, x0 + lay->side / 2.0, y0 - 10, buf, 0.5);
        }
    }
    /* y axis title, rotated, left of the first panel's tick labels */
    cls_draw_font(cr, FS_AXIS, 0);
    snprintf(buf, sizeof buf, "y [%s]", u.name);
    cairo_save(cr);
    cairo_translate(cr, MARGIN + 12, lay->panel_y + lay->side / 2.0);
    cairo_rotate(cr, -0.5 * 3.14159265358979323846);
    cls_draw_text_at(cr, 0, 0, buf, 0.5);
    cairo_restore(cr);

    /* the colour scale bar */
    int bx = lay->bar_x, by = lay->panel_y, bh = lay->side;
    for (int r = 0; r < bh; r++) {
        uint32_t px = colormap(1.0 - (r + 0.5) / bh);
        cairo_set_source_rgb(cr, ((px >> 16) & 255) / 255.0, ((px >> 8) & 255) / 255.0, (px & 255) / 255.0);
        cairo_rectangle(cr, bx, by + r, lay->bar_w, 1);
        cairo_fill(cr);
    }
    cairo_set_source_rgb(cr, frame, frame, frame);
    cairo_rectangle(cr, bx - 0.5, by - 0.5, lay->bar_w + 1, bh + 1);
    cairo_stroke(cr);

    int e3 = 0; /* engineering exponent shown in the unit, for very large or small scales */
    if (vmax >= 1e4 || vmax < 1e-2) e3 = 3 * (int)floor(log10(vmax) / 3.0);
    double shown = vmax / pow(10.0, e3);
    double step = cls_draw_nice_step(shown, 5);
    int dec = cls_draw_step_decimals(step);
    cls_draw_font(cr, FS_TICK, 0);
    cairo_set_source_rgb(cr, ink, ink, ink);
    cairo_text_extents_t ex;
    cairo_text_extents(cr, "0", &ex);
    for (long k = 0; k * step <= shown * (1 + 1e-9); k++) {
        double y = floor(by + bh - (k * step / shown) * bh) + 0.5;
        if (y > by + bh) y -= 1.0;
        cls_draw_line(cr, bx + lay->bar_w, y, bx + lay->bar_w + TICK, y);
        char lab[64];
        tick_label(lab, sizeof lab, k * step, dec);
        cls_draw_text_at(cr, bx + lay->bar_w + TICK + 4, y + ex.height / 2, lab, 0.0);
    }
    char unit[64], title[128];
    pretty_unit(unit, sizeof unit, cls_export_unit(g0));
    if (e3) {
        char ebuf[16], sup[64] = "";
        snprintf(ebuf, sizeof ebuf, "%d", e3);
        for (const char *c = ebuf; *c; c++) strcat(sup, superscript(*c));
        snprintf(title, sizeof title, "E [10%s %s]", sup, unit);
    } else {
        snprintf(title, sizeof title, "E [%s]", unit);
    }
    fit_text(cr, title, lay->width - bx - 4, FS_AXIS, 0, buf);
    cls_draw_text_at(cr, bx - 2, by - 10, buf, 0.0);

    if (caption_lines) {
        cls_draw_font(cr, FS_CAPTION, 0);
        cairo_set_source_rgb(cr, 0.2, 0.2, 0.2);
        double y = lay->panel_y + lay->side + BOTTOM + 14;
        for (int i = 0; i < lay->caption_lines; i++, y += CAPTION_LINE)
            cls_draw_text_at(cr, LEFT, y, caption_lines[i], 0.0);
    }
}

cls_status cls_export_render_png(cls_ctx *ctx, const char *path, const cls_panel *panels,
                                 int npanels, double vmax, const char *header,
                                 const char *caption) {
    cls_picture_layout lay;
    if (!cls_picture_layout_for(&lay, npanels, panels[0].grid.n, header && *header, caption))
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "cannot lay out the picture — free some memory");
    size_t pixels;
    if (!cls_size_mul(&pixels, (size_t)lay.width, (size_t)lay.height) || pixels > cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "a picture of %d x %d pixels exceeds the limit of %zu pixels — use fewer panels or raise max_image_pixels",
                         lay.width, lay.height, cls_ctx_limits(ctx)->max_image_pixels);
    if (!(vmax > 0)) {
        vmax = 0;
        for (int k = 0; k < npanels; k++) {
            const cls_plane_grid *g = &panels[k].grid;
            size_t cells = (size_t)g->n * (size_t)g->n;
            for (size_t c = 0; c < cells; c++) if (g->value[c] > vmax) vmax = g->value[c];
        }
        if (!(vmax > 0)) vmax = 1.0; /* an all-dark plane still gets a readable scale */
    }

    cls_status st = CLS_OK;
    char *lines[CAPTION_MAX_LINES] = {0};
    cairo_surface_t *surf = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, lay.width, lay.height);
    cairo_surface_t *raster = cairo_image_surface_create(CAIRO_FORMAT_ARGB32, lay.side, lay.side);
    cairo_t *cr = cairo_create(surf);
    cairo_status_t cs = cairo_status(cr);
    if (cs == CAIRO_STATUS_SUCCESS) cs = cairo_surface_status(raster);
    if (cs != CAIRO_STATUS_SUCCESS) { st = cls_draw_cairo_fail(ctx, path, cs); goto done; }

    /* Tick labels go through snprintf; a decimal comma from the caller's locale would
     * look wrong next to the CSV and the captions we are given. */
    locale_t cloc = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0);
    locale_t old = cloc ? uselocale(cloc) : (locale_t)0;
    if (caption && *caption) {
        int nl = wrap_caption(cr, caption, lay.width - LEFT - MARGIN, lines);
        if (nl < 0) {
            if (cloc) { uselocale(old); freelocale(cloc); }
            st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for the caption — free some memory");
            goto done;
        }
        lay.caption_lines = nl;
    }
    draw_picture(cr, &lay, panels, npanels, vmax, header, caption && *caption ? lines : NULL, raster);
    if (cloc) { uselocale(old); freelocale(cloc); }
    cs = cairo_status(cr);
    if (cs != CAIRO_STATUS_SUCCESS) { st = cls_draw_cairo_fail(ctx, path, cs); goto done; }
    cairo_surface_flush(surf);

    cls_out t;
    st = cls_out_open(&t, ctx, path, CLS_OUT_SYNC);
    if (st) goto done;
    cls_draw_sink sink = {t.fd, 0};
    errno = 0;
    cs = cairo_surface_write_to_png_stream(surf, cls_draw_sink_write, &sink);
    if (cs != CAIRO_STATUS_SUCCESS || sink.err) {
        cls_out_abort(&t);
        st = sink.err ? cls_output_error(ctx, path, sink.err, "cannot write") : cls_draw_cairo_fail(ctx, path, cs);
        goto done;
    }
    st = cls_out_commit(&t, ctx);

done:
    for (int i = 0; i < CAPTION_MAX_LINES; i++) free(lines[i]);
    cairo_destroy(cr);
    cairo_surface_destroy(raster);
    cairo_surface_destroy(surf);
    return st;
}

cls_status cls_export_panels_png(cls_ctx *ctx, const char *path, const cls_panel *panels,
                                 int npanels, double vmax, const char *caption) {
    if (!path || !*path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "no output path — give a file name ending in .png");
    const char *slash = strrchr(path, '/');
    const char *dot = strrchr(slash ? slash + 1 : path, '.');
    if (!dot || strcasecmp(dot, ".png") != 0)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "panels are written as PNG only — use a file name ending in .png");
    if (!panels || npanels < 1 || npanels > CLS_PICTURE_MAX_PANELS)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "%d panels — give between 1 and %d panels", npanels, CLS_PICTURE_MAX_PANELS);
    if (isnan(vmax) || isinf(vmax))
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "scale maximum %g — give a finite vmax (or <= 0 for the largest value)", vmax);
    if (caption && strlen(caption) > cls_ctx_limits(ctx)->max_string)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "caption longer than %zu bytes — shorten it", cls_ctx_limits(ctx)->max_string);
    const cls_plane_grid *g0 = &panels[0].grid;
    int same_z = 1;
    for (int k = 0; k < npanels; k++) {
        char label[160];
        const cls_plane_grid *g = &panels[k].grid;
        snprintf(label, sizeof label, "panel %d (\"%.100s\"): ", k + 1, panels[k].title ? panels[k].title : "");
        cls_status st = cls_export_check_grid(ctx, path, g, label);
        if (st) return st;
        if (g->n != g0->n || fabs(g->size_m - g0->size_m) > 1e-9 * g0->size_m)
            return cls_error(ctx, CLS_ERR_USAGE, path, 0,
                             "%s%d x %d cells over %g m differ from panel 1's %d x %d over %g m — panels must share one grid",
                             label, g->n, g->n, g->size_m, g0->n, g0->n, g0->size_m);
        if (strcmp(cls_export_unit(g), cls_export_unit(g0)) != 0)
            return cls_error(ctx, CLS_ERR_USAGE, path, 0, "%sunit \"%s\" differs from panel 1's \"%s\" — one scale needs one unit",
                             label, cls_export_unit(g), cls_export_unit(g0));
        if (g->z_m != g0->z_m) same_z = 0;
    }
    char header[160];
    const char *u = cls_export_unit(g0);
    const char *what = !strcmp(u, "lx") ? "Illuminance" : !strcmp(u, "W/m^2") ? "Irradiance" : "E";
    if (same_z) snprintf(header, sizeof header, "%s on the plane z = %.6g m", what, g0->z_m);
    return cls_export_render_png(ctx, path, panels, npanels, vmax, same_z ? header : NULL, caption);
}
