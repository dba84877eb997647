/* internal_export.h — what plane.c and picture.c share inside the export module. Not
 * installed, not part of the public API (the public header is cls_export.h); tests may
 * include it to check the picture layout. */
#ifndef CLS_INTERNAL_EXPORT_H
#define CLS_INTERNAL_EXPORT_H

#include "cls_export.h"

#include <cairo.h>

/* Every export output is a core cls_out opened with CLS_OUT_SYNC (whole or not at all),
 * written with cls_write_all, its errors worded by cls_output_error (core). */

/* Checks one grid before anything is written: a grid and values present, n >= 1, n*n
 * within the context's max_image_pixels, a finite positive size and finite z, and every
 * value finite (the first offending cell is named). `label` prefixes the message (e.g.
 * "panel 2 (\"blurred\"): "), "" for none. */
cls_status cls_export_check_grid(cls_ctx *ctx, const char *path, const cls_plane_grid *g,
                                 const char *label);

/* The picture's geometry, fixed by the number of panels, the grid size and the caption, so
 * that tests know where the pixels are. Pixel coordinates, origin top left. */
#define CLS_PICTURE_MAX_PANELS 32
typedef struct cls_picture_layout {
    int width, height;  /* of the whole PNG */
    int side;           /* panel edge (px): cells map onto side x side pixels */
    int panel_x[CLS_PICTURE_MAX_PANELS]; /* left edge of panel k's image area */
    int panel_y;        /* top edge of every panel's image area */
    int bar_x, bar_w;   /* the colour scale bar, spanning panel_y .. panel_y + side */
    int caption_lines;  /* lines the caption wraps to */
} cls_picture_layout;

/* Lays out `npanels` panels of n x n grids, a header line above them when `header` is
 * non-zero, and `caption` (may be NULL) below. Returns 0 when the layout is impossible
 * (no or too many panels, n < 1, out of memory). */
int cls_picture_layout_for(cls_picture_layout *lay, int npanels, int n, int header,
                           const char *caption);

/* Renders panels (already checked, 1 <= npanels <= CLS_PICTURE_MAX_PANELS, one unit, one
 * size) on one scale [0, vmax] (vmax <= 0: the largest value) to a PNG at path. `header`:
 * a line above the panels, or NULL. */
cls_status cls_export_render_png(cls_ctx *ctx, const char *path, const cls_panel *panels,
                                 int npanels, double vmax, const char *header,
                                 const char *caption);

/* v with `sig` significant digits as %g would print it, but "1.5 × 10⁵" for "1.5e+05"
 * (UTF-8), for captions. Formats in the current locale: callers set the C locale. */
void cls_export_format_number(char *out, size_t cap, double v, int sig);

/* The viridis colour of t in [0, 1] (clamped) as an opaque cairo ARGB32 pixel; the map
 * of every false-colour picture (picture.c), shared with the isolux plot (plot.c). */
uint32_t cls_export_viridis(double t);

/* A single-part scanline float EXR of w x h pixels, row 0 first, with channels names[c]
 * taken from planes[c]; plane_attrs (may be NULL) adds clsPlaneZ, clsSize, clsUnit. Through
 * the temporary file and rename. */
cls_status cls_export_exr_image(cls_ctx *ctx, const char *path, int w, int h, int nch, const char *const *names,
                                const float *const *planes, const cls_plane_grid *plane_attrs);

/* Drawing helpers shared by the pictures and the plots (export/draw.c). */
void cls_draw_font(cairo_t *cr, double size, int bold);          /* DejaVu Sans, size px */
double cls_draw_text_width(cairo_t *cr, const char *s);          /* advance width */
/* Draws s with its baseline at y; align 0 left, 0.5 centre, 1 right of x. */
void cls_draw_text_at(cairo_t *cr, double x, double y, const char *s, double align);
void cls_draw_line(cairo_t *cr, double x0, double y0, double x1, double y1);
/* Cuts s (UTF-8, cap bytes, at most 512 used) in place so it fits maxw, with an ellipsis. */
void cls_draw_ellipsize(cairo_t *cr, char *s, size_t cap, double maxw);
/* cairo's output stream onto a file descriptor (the temporary): the first errno is kept. */
typedef struct cls_draw_sink { int fd; int err; } cls_draw_sink;
cairo_status_t cls_draw_sink_write(void *closure, const unsigned char *data, unsigned int len);
/* A cairo failure as a status with a message. */
cls_status cls_draw_cairo_fail(cls_ctx *ctx, const char *path, cairo_status_t cs);
/* A 1-2-5 step giving about `target` intervals over range (1 when range is not positive). */
double cls_draw_nice_step(double range, int target);
/* Decimals needed to print multiples of step. */
int cls_draw_step_decimals(double step);

/* Unit shown for a grid: its unit, or "lx" when none is given. */
const char *cls_export_unit(const cls_plane_grid *g);

#endif
