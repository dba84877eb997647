/* cls_export.h — the export module: writers. Receiver-plane illuminance grids (CSV, EXR,
 * PNG) and false-colour comparison pictures;
 * rays drawn from a canned source (for TM-25); pbrt-v4 lights (goniometric, and the near
 * field as projectors); images and plots (polar, Cartesian, isolux). Depends on core only.
 * Every writer goes through a temporary file and a rename. */
#ifndef CLS_EXPORT_H
#define CLS_EXPORT_H

#include "cls_core.h"

#ifdef __cplusplus
extern "C" {
#endif

/* An n x n grid of values on the receiver square x, y in [-size/2, size/2] at z = z_m:
 * value[j*n + i] belongs to the cell centre x = -size/2 + (i+0.5)*size/n,
 * y = -size/2 + (j+0.5)*size/n. */
typedef struct cls_plane_grid {
    int n;
    double size_m, z_m;
    const double *value;
    const char *unit;          /* "lx" or "W/m^2" */
} cls_plane_grid;

/* Writes the grid by the extension of path: .csv (header x_m,y_m,E, one row per cell),
 * .exr (one float channel Y, attributes with the geometry), .png (false colour with a
 * labelled scale bar). Anything else: CLS_ERR_USAGE. A NULL unit is taken as "lx".
 * CSV: rows in value order (x fastest), numbers as %.9g.
 * EXR: single-part scanline, ZIP, data window (0,0)-(n-1,n-1); image row 0 holds the
 * largest y (row r is j = n-1-r, column i is i), so viewers show +x right and +y up.
 * Attributes clsPlaneZ (double, m), clsSize (double, m), clsUnit (string).
 * PNG: viridis on [0, max value], +y up, axes in mm (size < 2 m) or m, title with z.
 * Errors: NaN/Inf values CLS_ERR_INPUT naming the cell; n < 1 or n*n beyond
 * max_image_pixels CLS_ERR_LIMIT; CLS_ERR_IO when the file cannot be written, and then
 * neither a partial file nor a temporary is left and an existing file is untouched. */
cls_status cls_export_plane(cls_ctx *ctx, const char *path, const cls_plane_grid *g);

/* Side-by-side false-colour panels of equally sized grids on one shared scale [0, vmax]
 * (vmax <= 0: the largest value over all panels), each titled, with a labelled scale bar
 * and a caption line; PNG through cairo. Values outside [0, vmax] take the end colours.
 * The grids must share n, size and unit (else CLS_ERR_USAGE), 1..32 panels; the caption
 * (may be NULL) wraps, '\n' starts a new line. */
typedef struct cls_panel {
    const char *title;
    cls_plane_grid grid;
} cls_panel;
cls_status cls_export_panels_png(cls_ctx *ctx, const char *path, const cls_panel *panels,
                                 int npanels, double vmax, const char *caption);

/* ---------------------------------------------------------------- rays and renderers */

/* Importance sampling of a canned light source: rays distributed exactly as the
 * quadrilinear reconstruction's flux (node by L*G, then within the node's hat support by
 * rejection against the etendue density), each carrying flux/n, so the rays' sum equals the
 * light field's flux. The nodes are chosen by a stratified (rank-1 lattice) sequence over
 * the flux CDF: of n_total rays, a node whose share is n_total * L*G / flux rays receives
 * that many rounded up or down (never the Poisson scatter of independent draws), and every
 * prefix of the sequence is spread over the whole CDF too. Draw any range of the n_total
 * rays, in any order or in parallel: ray `first + m` is the same whatever the blocking. */
typedef struct cls_lf_sampler cls_lf_sampler;
cls_status cls_lf_sampler_create(cls_lf_sampler **out, cls_ctx *ctx, const cls_lightfield *lf);
void cls_lf_sampler_free(cls_lf_sampler *s);
double cls_lf_sampler_flux(const cls_lf_sampler *s);
/* Rays first .. first + n - 1 of n_total (first + n <= n_total), of flux (total flux)/n_total
 * each. */
void cls_lf_sampler_draw(const cls_lf_sampler *s, uint64_t seed, uint64_t first, size_t n,
                         uint64_t n_total, cls_ray *out);

/* The default image sizes of the pbrt-v4 export (cls export --pbrt-res, --pbrt-near-res):
 * pbrt looks its images up nearest-pixel, and through its own lookups the goniometric image
 * is 3.1 % (RMS over gamma <= 60 deg) from the canned source's far field at 256, the near
 * field's summed projection lights 2.4 % at 256 and under 2 % from 384 on
 * (tests/test_pbrt_nearfield.c, docs/EXPORT.md). */
#define CLS_PBRT_RES 256
#define CLS_PBRT_NEAR_RES 384

/* pbrt-v4 goniometric light: OUT.pbrt (a scene snippet) and OUT-goniometric.exr, a res x res
 * single-channel (Y) image of the intensity in candela in pbrt's equal-area octahedral
 * sphere-to-square mapping (the map's +z is the light's +y; each pixel the mean of 4 x 4
 * samples), so that 4 pi x mean(pixel) = flux. */
cls_status cls_export_pbrt_goniometric(cls_ctx *ctx, const char *out_prefix, const cls_farfield *ff,
                                       int res, const char *comment);

/* pbrt-v4 near field: the paper's reconstruction as one "projection" light per uv sample.
 * Light j sits at uv node (iu, iv) of a slab, looks along the face's outward normal and
 * projects the node's st image, resampled onto a square frustum centred on the normal
 * (pbrt's projection frustum is symmetric): pixel intensity = L(u_j, direction) * du dv *
 * cos(theta), in candela, so the lights' summed far field is the light field's. Tiles whose
 * flux is below min_fraction of the total are left out (the snippet says how much). */
typedef struct cls_pbrt_projector {
    int slab, iu, iv;
    cls_vec3 pos, x, y, z; /* the light's frame in the lamp frame (right-handed, z = normal) */
    double tan_half;       /* half-width of the frustum: pbrt fov = 2 atan(tan_half) */
    int res;
    float *image;          /* res x res candela; row r is the light frame's y/z = (1 - (2r + 1)/res) tan_half,
                              row 0 at +y: pbrt-v4 flips y (Scale(1, -1, 1)) */
    double flux;           /* the tile's flux (lm) */
} cls_pbrt_projector;
cls_status cls_pbrt_projectors(cls_pbrt_projector **out, size_t *count, double *dropped_flux, cls_ctx *ctx,
                               const cls_lightfield *lf, int res, double min_fraction);
void cls_pbrt_projectors_free(cls_pbrt_projector *p, size_t count);
/* Intensity of one light in lamp-frame direction w, looked up as pbrt does (nearest pixel). */
double cls_pbrt_projector_intensity(const cls_pbrt_projector *p, cls_vec3 w);
/* Writes OUT-nearfield.pbrt and the images OUT-nearfield/<face>-<iu>-<iv>.exr (RGB). */
cls_status cls_export_pbrt_nearfield(cls_ctx *ctx, const char *out_prefix, const cls_lightfield *lf, int res,
                                     const char *comment);

/* ---------------------------------------------------------------- rendered images */

/* A w x h luminance image (row 0 at the top) by the path's extension: .exr linear (one Y
 * channel), .png tone-mapped (the 99th percentile of the non-zero pixels to white, sRGB
 * encoding), or with false_colour a .png in viridis on [0, max] with a labelled scale bar
 * (`unit`, e.g. "cd/m^2"). */
cls_status cls_export_image(cls_ctx *ctx, const char *path, int w, int h, const float *Y, int false_colour,
                            const char *unit);

/* ---------------------------------------------------------------- plots (cairo) */

/* The intensity unit of the candela diagrams: absolute candela, or candela per 1000 lm as
 * datasheets print it. cd/klm divides by the rated lamp flux of a relative table (all lamps,
 * cls_farfield.lamp_flux_lm) and, for absolute photometry (LED luminaires, far fields of
 * canned sources), by the luminaire's own flux (cls_farfield_flux); the plot states which. */
typedef enum cls_plot_units { CLS_PLOT_CD = 0, CLS_PLOT_CD_PER_KLM = 1 } cls_plot_units;

/* Polar candela diagram (C0-C180 and C90-C270 half-planes, or the type's planes), Cartesian
 * diagram (intensity against vertical angle for the main planes), and an isolux picture of a
 * receiver grid with contour lines and a colour bar, drawn in plan view: seen from above the
 * luminaire, looking along the light (+z), so C0 (+x) points right and C90 (-y) up, as
 * DIALux and Relux draw it (docs/PLOTS.md). PNG or SVG by the path's extension. title may be
 * NULL (a default title). */
cls_status cls_plot_polar(cls_ctx *ctx, const char *path, const cls_farfield *ff, const char *title,
                          cls_plot_units units);
cls_status cls_plot_cartesian(cls_ctx *ctx, const char *path, const cls_farfield *ff, const char *title,
                              cls_plot_units units);
cls_status cls_plot_isolux(cls_ctx *ctx, const char *path, const cls_plane_grid *g, const char *title);

#ifdef __cplusplus
}
#endif
#endif
