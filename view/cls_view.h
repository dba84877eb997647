/* cls_view.h — the browser viewer: one self-contained HTML page that reconstructs a canned light
 * source with WebGL2 by the paper's projective textures, and a loopback server for it
 * (docs/VIEW.md; docs/ARCHITECTURE.md §2).
 *
 * The page holds everything it needs (no network): the light field's nonzero st tiles as half
 * floats, the source's far field as a point source, or a TM-25 file's rays, gzip-compressed and
 * base64-encoded in the file, decompressed by the browser (DecompressionStream). The caller
 * opens the source (cls_source_open of the verify module, or its own readers) and hands over
 * what it holds; this module depends on core only. */
#ifndef CLS_VIEW_H
#define CLS_VIEW_H

#include "cls_core.h"

#ifdef __cplusplus
extern "C" {
#endif

/* What the page shows: exactly one of lf, ff, rays is set. Everything is borrowed for the call. */
typedef struct cls_view_source {
    const cls_lightfield *lf; /* a canned light source (its own far field becomes the point source) */
    const cls_farfield *ff;   /* an IES or EULUMDAT file: a point source at the origin */
    cls_ray_source *rays;     /* a TM-25 file's rays, binned on the receiver by the page */
    uint64_t n_rays;          /* the file's ray count (rays: from its header) */
    cls_box box;              /* the source's box (rays: their start-point extent; ff: its opening) */
    cls_quantity quantity;
    const char *name;         /* shown as the page's title (the input's file name) */
} cls_view_source;

/* Limits (0: the default). */
typedef struct cls_view_opts {
    size_t max_tile_bytes; /* half-float st data a page may carry (default 64 MiB): above it the uv
                              grid is decimated by 2 per axis until it fits, each new node's st
                              image the etendue-weighted mean of the nodes it replaces, so the
                              flux stays what it was (docs/VIEW.md, "Size") */
    uint64_t max_rays;     /* TM-25 rays a page may carry (default 1000000): above it every k-th
                              ray, fluxes scaled so the total stays the file's */
    int compression;       /* zlib level 1..9 (default 6) */
} cls_view_opts;

/* What went into the page. */
typedef struct cls_view_report {
    uint64_t html_bytes;     /* the page's size */
    uint64_t data_bytes;     /* binary payload before compression */
    uint64_t packed_bytes;   /* after gzip (before base64) */
    int decimation;          /* uv decimation factor (1: the grid as stored) */
    int nu, nv, ns, nt;      /* the grid the page holds */
    uint64_t tiles, tiles_total; /* nonzero st tiles sent, of all uv nodes */
    uint64_t rays, rays_total;   /* rays sent, of the file's */
    double flux;             /* the source's flux (lm or W), as the page states it */
    double flux_sent;        /* flux of what the page holds (the decimated field's, the rays') */
} cls_view_report;

/* Writes the page to `path` (whole or not at all: core's cls_out). rep may be NULL. */
cls_status cls_view_write(cls_ctx *ctx, const char *path, const cls_view_source *src, const cls_view_opts *opts,
                          cls_view_report *rep);

/* Serves the file `path` on 127.0.0.1 only, port `port` (0: one the system picks), to GET and
 * HEAD of "/" and "/NAME" (its own file name); everything else gets 404 or 405. One request at a
 * time, each read within 10 s, no other file ever. Calls ready(port, user) once it listens, then
 * runs until max_requests requests are answered (0: until the process is stopped). */
cls_status cls_view_serve(cls_ctx *ctx, const char *path, int port, long max_requests,
                          void (*ready)(int port, void *user), void *user);

#ifdef __cplusplus
}
#endif
#endif
