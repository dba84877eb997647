/* cls_lightfield.h — the two-plane light field (canned light source): slabs, grid, lookup, illuminance, étendue, flux, and its .cls.exr file.
 * Part of the core module; include "cls_core.h" for all of it (docs/ARCHITECTURE.md §2). */
#ifndef CLS_LIGHTFIELD_H
#define CLS_LIGHTFIELD_H

#include "cls_ctx.h"
#include "cls_geom.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Faces of the box, in file order. */
enum { CLS_FACE_PX = 0, CLS_FACE_NX, CLS_FACE_PY, CLS_FACE_NY, CLS_FACE_PZ, CLS_FACE_NZ, CLS_SLABS };
const char *cls_face_name(int face); /* "+x", "-x", "+y", "-y", "+z", "-z" */
int cls_face_from_name(const char *name); /* -1 if unknown */

/* One slab. The face with outward normal along `axis` (sign `sign`) carries the uv plane;
 * its in-plane axes are a1 = (axis+1)%3 and a2 = (axis+2)%3. u spans [u0,u1] along a1 and v
 * spans [v0,v1] along a2 (world coordinates; the face itself). The st plane lies at
 * distance h outside the face; s spans [s0,s1] along a1, t spans [t0,t1] along a2.
 * Nodes sit at cell centres of the regular nu x nv (uv) and ns x nt (st) grids. */
typedef struct cls_slab {
    int axis, sign;        /* normal = sign * e_axis */
    double w;              /* coordinate of the face plane along axis */
    double h;              /* distance of the st plane from the face (m, > 0) */
    double u0, u1, v0, v1; /* uv window = the face */
    double s0, s1, t0, t1; /* st window */
} cls_slab;

/* A held-out check of a light field made from rays (docs/RESAMPLING.md, "Held-out
 * validation"): the near-field error on one receiver plane perpendicular to direction `face`
 * at `distance_m` in front of the rays' extent, a square of `side_m`, 32 x 32 cells of flux
 * compared with held-out rays, their noise subtracted. */
#define CLS_LF_MAX_CHECKS 18
typedef struct cls_lf_check {
    int face;                 /* CLS_FACE_*: the plane's normal direction */
    double distance_m, side_m;
    double error, noise;      /* relative L2: error with the noise subtracted, the noise */
} cls_lf_check;

/* Layout of the radiance arrays: slab k holds nu*nv tiles of ns*nt values, tile (iu,iv)
 * is the st image of uv sample (iu,iv); index = ((iv*nu + iu)*nt + it)*ns + is, which is
 * the EXR part's pixel (x = iu*ns + is, y = iv*nt + it) in tile order. */
typedef struct cls_lightfield {
    int nu, nv, ns, nt;
    cls_box box;
    cls_slab slab[CLS_SLABS];
    cls_quantity quantity;
    float *L[CLS_SLABS];      /* radiance or luminance at the nodes (owned) */
    float *weight[CLS_SLABS]; /* per-node sample weight (rays or samples), NULL if absent */
    float *sigma[CLS_SLABS];  /* per-node standard error of L, NULL if absent */
    double flux;              /* total flux as stored in the file (lm or W) */
    double coverage;          /* fraction of input flux the slabs hold (1 for exact input) */
    char *source_name;        /* provenance (owned, may be NULL) */
    char *source_sha256;
    char *tool_version;
    char *command_line;
    int n_checks;                    /* held-out checks (0: none) */
    cls_lf_check checks[CLS_LF_MAX_CHECKS];
    char *validation;                /* how the checks were made (owned; NULL with none) */
} cls_lightfield;

/* Default st-plane distance, in box sizes (the box's longest edge). Quadrilinear
 * interpolation between uv nodes at fixed st is exact for light focused on the st plane, so
 * the distant planes a far field needs want h large; 4 box sizes cut the parabolic lamp's
 * error at 5-10 box sizes threefold at the cost of a little at 1 box size
 * (docs/RESAMPLING.md, "The st-plane distance h"). */
#define CLS_LF_H_BOXES 4.0

/* Geometry of a new light field. */
typedef struct cls_lf_params {
    int nu, nv, ns, nt;
    cls_box box;
    double h;                        /* st-plane distance; <= 0: CLS_LF_H_BOXES x the box's largest edge */
    double st_tan[CLS_SLABS][4];     /* st window per slab as tangents of the ray angle
                                        measured from the face: s0 = u0 + h*tan[0],
                                        s1 = u1 + h*tan[1], t0 = v0 + h*tan[2],
                                        t1 = v1 + h*tan[3]; all zero: +-2.5 */
    cls_quantity quantity;
    int with_stats;                  /* allocate weight and sigma arrays */
    int geometry_only;               /* no arrays at all: slabs, box and h (L[k] etc. NULL).
                                        A caller that points L[k] at arrays it owns sets
                                        them back to NULL before cls_lf_free. */
    int small_pages;                 /* no huge-page hint for the arrays (cls_mem_hint_huge):
                                        a large light field written at few of its nodes then
                                        holds only the pages it writes, at the cost of more
                                        page faults */
} cls_lf_params;

/* Allocates a zeroed light field (checks the grid against the context's limits). */
cls_status cls_lf_create(cls_lightfield **out, cls_ctx *ctx, const cls_lf_params *p);
void cls_lf_free(cls_lightfield *lf);
size_t cls_lf_slab_cells(const cls_lightfield *lf);
static inline size_t cls_lf_index(const cls_lightfield *lf, int iu, int iv, int is, int it) {
    return (((size_t)iv * (size_t)lf->nu + (size_t)iu) * (size_t)lf->nt + (size_t)it) * (size_t)lf->ns + (size_t)is;
}
/* The hat basis along one axis of an n-cell window [x0, x1] (nodes at the cell centres,
 * flat beyond the outermost ones): the lower node *i of x and the weight *f of node *i + 1
 * (node *i has 1 - *f). The lookup reconstructs and the resampler deposits with these same
 * weights, which is what makes the deposit conserve flux exactly. */
static inline void cls_lf_hat(double x, double x0, double x1, int n, int *i, double *f) {
    double c = (x - x0) / (x1 - x0) * n - 0.5;
    if (!(c > 0)) { *i = 0; *f = 0; return; }
    if (c >= n - 1) { *i = n > 1 ? n - 2 : 0; *f = n > 1 ? 1.0 : 0.0; return; }
    int k = (int)c;
    *i = k;
    *f = c - k;
}
/* Sets a provenance string (copied). which: "source_name", "source_sha256",
 * "tool_version", "command_line", "validation". */
cls_status cls_lf_set_text(cls_lightfield *lf, cls_ctx *ctx, const char *which, const char *value);

/* The line of slab coordinates (u,v,s,t): it starts at *p, on the face, and runs along *d
 * (from (u,v) on the face to (s,t) on the st plane; not normalised). The inverse of
 * cls_lf_line_coords. */
static inline void cls_slab_line(const cls_slab *sl, double u, double v, double s, double t, cls_vec3 *p, cls_vec3 *d) {
    int a1 = (sl->axis + 1) % 3, a2 = (sl->axis + 2) % 3;
    *p = cls_v3(0, 0, 0);
    *d = cls_v3(0, 0, 0);
    cls_v3_set(p, sl->axis, sl->w);
    cls_v3_set(p, a1, u);
    cls_v3_set(p, a2, v);
    cls_v3_set(d, sl->axis, sl->sign * sl->h);
    cls_v3_set(d, a1, s - u);
    cls_v3_set(d, a2, t - v);
}

/* The slab a line leaves the box through, and its (u,v,s,t): the line through p with
 * direction d (any length), traversed along +d. Returns the slab index, or -1 when the line
 * misses the box; `in_window` tells whether (s,t) falls inside the st window. */
/* (inline: the camera path calls it once per pixel) */
static inline int cls_lf_line_coords(const cls_lightfield *lf, cls_vec3 p, cls_vec3 d, double uvst[4],
                                     int *in_window) {
    if (in_window) *in_window = 0;
    /* cls_box_line's slab test, which also finds the exit face: the one whose far bound gives
     * the smallest exit parameter (the first such axis), the far bound's parameter being the
     * larger of the axis's two */
    double lo = -HUGE_VAL, best = HUGE_VAL;
    int axis = -1;
    for (int a = 0; a < 3; a++) {
        double pa = cls_v3_get(p, a), da = cls_v3_get(d, a);
        double mn = cls_v3_get(lf->box.min, a), mx = cls_v3_get(lf->box.max, a);
        if (da == 0.0) {
            if (pa < mn || pa > mx) return -1;
            continue;
        }
        double ta = (mn - pa) / da, tb = (mx - pa) / da;
        if (ta > tb) { double x = ta; ta = tb; tb = x; }
        if (ta > lo) lo = ta;
        if (tb < best) { best = tb; axis = a; }
        if (lo > best) return -1;
    }
    if (axis < 0) return -1;
    double dax = cls_v3_get(d, axis);
    int k = axis * 2 + (dax > 0 ? 0 : 1);
    const cls_slab *sl = &lf->slab[k];
    int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    double u = cls_v3_get(p, a1) + best * cls_v3_get(d, a1);
    double v = cls_v3_get(p, a2) + best * cls_v3_get(d, a2);
    if (u < sl->u0) u = sl->u0; else if (u > sl->u1) u = sl->u1;
    if (v < sl->v0) v = sl->v0; else if (v > sl->v1) v = sl->v1;
    double inv = sl->h / fabs(dax);
    double s = u + inv * cls_v3_get(d, a1);
    double t = v + inv * cls_v3_get(d, a2);
    uvst[0] = u; uvst[1] = v; uvst[2] = s; uvst[3] = t;
    if (in_window) *in_window = s >= sl->s0 && s <= sl->s1 && t >= sl->t0 && t <= sl->t1;
    return k;
}
/* Quadrilinear reconstruction in slab k at world coordinates (u,v,s,t); 0 outside the st
 * window, clamped to the outermost nodes inside it. */
double cls_lf_slab_lookup(const cls_lightfield *lf, int k, double u, double v, double s, double t);
/* Radiance along the line through x with direction w (outgoing from the lamp). */
double cls_lf_radiance(const cls_lightfield *lf, cls_vec3 x, cls_vec3 w);
/* Illuminance at point p on a surface with unit normal n (facing the lamp), by quadrature
 * over every box face p sees; `sub` = quadrature points per uv cell and axis (>= 1). */
double cls_lf_illuminance(const cls_lightfield *lf, cls_vec3 p, cls_vec3 n, int sub);
/* The same with the quadrature points at (i + ou, j + ov) / sub of each uv cell, ou, ov in
 * [0, 1) (cls_lf_illuminance uses 0.5, 0.5): averaging over several receiver points with
 * offsets spread over the square integrates over uv and receiver area together (cell means). */
double cls_lf_illuminance_offset(const cls_lightfield *lf, cls_vec3 p, cls_vec3 n, int sub, double ou, double ov);
/* Far-field intensity (cd or W/sr) in unit direction w: the integral of L over the
 * projected area of the faces that w leaves through. `sub` as above. */
double cls_lf_intensity(const cls_lightfield *lf, cls_vec3 w, int sub);
/* The etendue (m^2 sr) of every node: G[k][i] for node i = cls_lf_index(..) of slab k, the
 * integral of the node's quadrilinear hat times cos^4/h^2 over the slab, so that flux =
 * sum over nodes of L * G. A result of its own, computed when asked for (every slab side by
 * side) and owned by the caller (cls_etendue_free): it depends on the light field's geometry
 * (grid, box, windows, h) only, so it stays valid while the radiance changes, and the light
 * field itself caches nothing — every query on it is const and thread-safe. */
typedef struct cls_etendue {
    size_t cells;         /* nodes per slab */
    float *G[CLS_SLABS];  /* owned */
} cls_etendue;
cls_status cls_lf_etendue_table(cls_etendue **out, cls_ctx *ctx, const cls_lightfield *lf);
void cls_etendue_free(cls_etendue *t);
/* The etendues of the nodes of slab k whose need[i] is nonzero into out[i] (the same numbers
 * as cls_lf_etendue_table's; other entries untouched, nothing cached): for callers that need
 * a small part of a large grid (the resampler: the nodes that hold flux). Falls back to the
 * direct sum when out of memory. Thread-safe. */
void cls_lf_etendue_nodes(const cls_lightfield *lf, int k, const unsigned char *need, float *out);
/* One slab's table by the direct sum, for checking the quadrature; the caller frees it; NULL
 * when out of memory. m = 0: the tables' own rule (each hat's two-point Gauss rule, so this
 * is the table without its interpolation); m = 1..16: each linear hat piece split into m
 * parts, mass at the centroid (second order: the reference the rule is checked against). */
float *cls_lf_etendue_reference(const cls_lightfield *lf, int k, int m);
/* Flux of the light field as reconstructed, sum of L * G over every node (slab k only:
 * cls_lf_slab_flux), with a table made for this light field's geometry. */
double cls_lf_flux(const cls_lightfield *lf, const cls_etendue *t);
double cls_lf_slab_flux(const cls_lightfield *lf, const cls_etendue *t, int k);
/* The same for a caller that has no table: the étendue of the nodes with L != 0 is computed
 * and freed (a dark part of the grid costs nothing; the same sum bit for bit). */
cls_status cls_lf_total_flux(double *out, cls_ctx *ctx, const cls_lightfield *lf);

/* .cls.exr: one multi-part tiled OpenEXR file, one part per slab (docs/FORMAT.md). The
 * writer goes to a temporary file and renames it; the reader checks every attribute. */
cls_status cls_lf_write_exr(cls_ctx *ctx, const char *path, const cls_lightfield *lf);
cls_status cls_lf_read_exr(cls_lightfield **out, cls_ctx *ctx, const char *path);

#ifdef __cplusplus
}
#endif
#endif
