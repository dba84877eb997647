/* cls_core.h — the core module of libcls: status and context, geometry, rays, the
 * two-plane light field (canned light source), its .cls.exr file format, and the
 * synthetic lamps whose light field is known exactly.
 *
 * Conventions (docs/ARCHITECTURE.md §9): every fallible function returns cls_status and keeps the
 * message in a cls_ctx; out-parameters come first; whatever a caller receives through
 * `**out` it owns and frees with the matching _free, which accepts NULL. The library never
 * prints and never exits. Lengths are metres; the lamp frame has +z on the main emission
 * axis; photometric angles are type C: gamma from +z, C from +x counter-clockwise seen
 * from above the luminaire (the -z side), so C90 is along -y (LM-63, EULUMDAT). */
#ifndef CLS_CORE_H
#define CLS_CORE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdarg.h>
#include <math.h>

#ifdef __cplusplus
extern "C" {
#endif

#define CLS_VERSION_STRING "0.1.0"
#define CLS_FORMAT_VERSION 1
#define CLS_PI 3.14159265358979323846

/* ---------------------------------------------------------------- status and context */

typedef enum cls_status {
    CLS_OK = 0,
    CLS_ERR_INPUT = 1,    /* malformed or inconsistent input data (exit status 1) */
    CLS_ERR_IO = 2,       /* a file could not be opened, read or written (exit status 1) */
    CLS_ERR_LIMIT = 3,    /* input exceeds a limit kept in the context (exit status 1) */
    CLS_ERR_USAGE = 4,    /* a caller passed an invalid argument (exit status 2) */
    CLS_ERR_NOMEM = 5,    /* out of memory (exit status 3) */
    CLS_ERR_INTERNAL = 6  /* a bug or a failing dependency (exit status 3) */
} cls_status;

/* Limits against hostile input, checked before memory is taken. */
typedef struct cls_limits {
    uint64_t max_rays;        /* rays in one TM-25 file (default 2e9) */
    size_t max_grid_cells;    /* nu*nv*ns*nt of one slab (default 2^26) */
    size_t max_image_pixels;  /* pixels of one image or receiver grid (default 2^28) */
    size_t max_string;        /* bytes of one text field (default 1 MiB) */
    int allow_outside;        /* 0 (default): a file named inside another (a manifest's images, a
                                 scene's light, an IES file's TILT=) must lie in that file's folder
                                 (cls_path_inside); 1: anywhere (`--allow-outside`) */
} cls_limits;

typedef struct cls_ctx cls_ctx;

/* Creates a context with default limits. */
cls_status cls_ctx_create(cls_ctx **out);
void cls_ctx_free(cls_ctx *ctx);
/* The limits in force; callers may change them before use. */
cls_limits *cls_ctx_limits(cls_ctx *ctx);
/* The last error: status and "file[:line]: what — hint" ("" when none). */
cls_status cls_ctx_status(const cls_ctx *ctx);
const char *cls_ctx_message(const cls_ctx *ctx);
/* Records an error and returns `st`. `file` may be NULL, `line` 0 when there is none. */
cls_status cls_error(cls_ctx *ctx, cls_status st, const char *file, long line,
                     const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;
/* Records a warning (kept in order; the caller prints them). */
void cls_warn(cls_ctx *ctx, const char *file, long line, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
size_t cls_ctx_warning_count(const cls_ctx *ctx);
const char *cls_ctx_warning(const cls_ctx *ctx, size_t i);
void cls_ctx_clear(cls_ctx *ctx); /* forgets the error and the warnings */
/* Exit status for a status code (docs/ARCHITECTURE.md §7): 0 ok, 1 bad input, 2 usage, 3 internal. */
int cls_status_exit_code(cls_status st);

/* Overflow-checked size arithmetic: return 0 on overflow. */
int cls_size_mul(size_t *out, size_t a, size_t b);
int cls_size_add(size_t *out, size_t a, size_t b);
/* Output files appear whole or not at all (core/outfile.c). cls_out_open checks the
 * destination (cls_check_output) and creates the file's data in its folder with no name
 * (O_TMPFILE: a killed process leaves nothing), or where that is not possible as the named
 * temporary `<path>.<6 hex>.tmp` (umask-filtered 0666 either way). Write to o->fd (for a
 * stdio stream: fdopen(dup(o->fd)), fclose it and check its errors before committing).
 * cls_out_commit (fsync first with CLS_OUT_SYNC) names it and renames it over the destination;
 * cls_out_abort drops it. Both close the descriptor and free what open took; on failure
 * commit has already aborted. The struct is the caller's; nothing is global. */
typedef struct cls_out {
    int fd;     /* the new file's descriptor */
    char *path; /* the destination (a copy) */
    char *tmp;  /* its temporary name, once it has one */
    int flags;
} cls_out;
enum { CLS_OUT_SYNC = 1 };
cls_status cls_out_open(cls_out *o, cls_ctx *ctx, const char *path, int flags);
cls_status cls_out_commit(cls_out *o, cls_ctx *ctx);
void cls_out_abort(cls_out *o);
/* A stdio stream on a duplicate of o->fd (o->fd stays open for the commit): fclose it, and
 * check its errors, before cls_out_commit. NULL with errno on failure. */
FILE *cls_out_stream(cls_out *o);
/* A hint for an errno met while writing an output ("check that the directory exists", "free
 * some disk space ...") for messages of the form "what: strerror — hint". */
const char *cls_output_hint(int err);
/* A new name `<path>.<6 hex>.tmp` for which create(name, user) returned 0 (it returns -1 with
 * errno; EEXIST makes it try another name): for temporary folders (mkdir). Malloc'ed; NULL
 * with errno on failure. */
char *cls_temp_path(const char *path, int (*create)(const char *name, void *user), void *user);
/* Several outputs that appear together or not at all (an export of 23 files). open makes the
 * folder `<prefix>.<6 hex>.tmp` beside `prefix`; the writers write into g->prefix (that folder
 * + "/" + prefix's last component, so names and relative references stay as they will be).
 * commit moves every entry of the folder beside `prefix` — replacing a regular file by a file
 * and a folder by a folder, nothing else — and, if a move fails, puts everything back as it
 * was; abort removes the folder and all in it. Both free what open took. */
typedef struct cls_out_group {
    char *prefix;   /* write here: <tmp>/<last component of the prefix> */
    char *tmp;      /* the temporary folder */
    char *dest_dir; /* where the entries go */
} cls_out_group;
cls_status cls_out_group_open(cls_out_group *g, cls_ctx *ctx, const char *prefix);
cls_status cls_out_group_commit(cls_out_group *g, cls_ctx *ctx);
void cls_out_group_abort(cls_out_group *g);
/* An output may replace a regular file, nothing else: CLS_OK when `path` does not exist or is
 * a regular file; CLS_ERR_USAGE, with the message, for a directory, a symlink, a device, a
 * FIFO or a socket (a rename would replace the link or the node itself). cls_out_open calls it. */
cls_status cls_check_output(cls_ctx *ctx, const char *path);
/* Input files are opened without waiting: read-only and non-blocking (a FIFO with no writer
 * would block open(2) otherwise), and refused unless regular. Returns the descriptor, or -1
 * with errno: open(2)'s, EISDIR for a directory, EINVAL for a FIFO, device or socket. */
int cls_open_input(const char *path);
/* For messages: what an errno from cls_open_input or cls_read_file means ("not a regular file
 * (a FIFO, device or socket)", "a directory", ..., else strerror). */
const char *cls_input_error(int err);
/* Input files read whole: the regular file `path`, at most `max` bytes, into *buf (malloc'd,
 * NUL-terminated after *len bytes; the caller frees it). Returns 0, or an errno value for the
 * caller's message: open(2)'s, EISDIR or EINVAL (not a regular file: a FIFO or device is
 * refused rather than waited on), EFBIG (more than max bytes), ENOMEM, EIO. */
int cls_read_file(const char *path, size_t max, char **buf, size_t *len);
/* Where a name found inside a file leads (docs/ARCHITECTURE.md §7): `name` resolved against
 * `dir`, the naming file's folder (an absolute name as it is), into *resolved (malloc'd).
 * Returns 0 when it lies inside `dir` — after `..` and symbolic links are resolved, for the
 * parts of the path that exist; a name that does not exist is judged by its existing folder,
 * or, failing that, by its text (no absolute name, no `..` climbing above `dir`) — 1 when it
 * leads outside, -1 out of memory. The caller refuses 1 unless cls_limits.allow_outside. */
int cls_path_inside(const char *dir, const char *name, char **resolved);
/* JSON texts whose objects repeat a key (json-c keeps the last one silently): 1, with the
 * byte offset of the repeated key's opening quote in *at and its length (between the quotes)
 * in *key_len; 0 when no object repeats a key — also for text that is not JSON, which the
 * parser then reports. Keys compare as written, byte for byte. core/json_keys.c. */
int cls_json_find_duplicate_key(const char *buf, size_t len, size_t *at, size_t *key_len);

/* ---------------------------------------------------------------- geometry */

typedef struct cls_vec3 { double x, y, z; } cls_vec3;
typedef struct cls_box { cls_vec3 min, max; } cls_box;

static inline cls_vec3 cls_v3(double x, double y, double z) { cls_vec3 r = {x, y, z}; return r; }
static inline cls_vec3 cls_v3_add(cls_vec3 a, cls_vec3 b) { return cls_v3(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline cls_vec3 cls_v3_sub(cls_vec3 a, cls_vec3 b) { return cls_v3(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline cls_vec3 cls_v3_scale(cls_vec3 a, double s) { return cls_v3(a.x * s, a.y * s, a.z * s); }
static inline double cls_v3_dot(cls_vec3 a, cls_vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline cls_vec3 cls_v3_cross(cls_vec3 a, cls_vec3 b) {
    return cls_v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline double cls_v3_len(cls_vec3 a) { return sqrt(cls_v3_dot(a, a)); }
static inline cls_vec3 cls_v3_norm(cls_vec3 a) {
    double l = cls_v3_len(a);
    return l > 0 ? cls_v3_scale(a, 1.0 / l) : a;
}
static inline double cls_v3_get(cls_vec3 a, int axis) { return axis == 0 ? a.x : axis == 1 ? a.y : a.z; }
static inline void cls_v3_set(cls_vec3 *a, int axis, double v) {
    if (axis == 0) a->x = v; else if (axis == 1) a->y = v; else a->z = v;
}

/* Type-C photometric direction (degrees): gamma from +z, C from +x counter-clockwise seen
 * from the -z side, i.e. C90 along -y: d = (sin g cos C, -sin g sin C, cos g). */
cls_vec3 cls_dir_from_cgamma(double c_deg, double gamma_deg);
void cls_dir_to_cgamma(cls_vec3 d, double *c_deg, double *gamma_deg);

/* Size of a box used for "box sizes" in verification: its largest edge (m). */
double cls_box_size(cls_box b);
/* Slab intersection of the line p + t d with the box: returns 1 and the entry/exit
 * parameters when the line meets the box (t0 <= t1), 0 otherwise. */
int cls_box_line(cls_box b, cls_vec3 p, cls_vec3 d, double *t0, double *t1);

/* A ray: start point (m), unit direction, flux (lm or W as the source says). */
typedef struct cls_ray { cls_vec3 p, d; double flux; } cls_ray;

/* Photometric or radiometric quantity of a light field or source. */
typedef enum cls_quantity { CLS_LUMINANCE = 0, CLS_RADIANCE = 1 } cls_quantity;
const char *cls_quantity_name(cls_quantity q);      /* "luminance" / "radiance" */
const char *cls_quantity_flux_unit(cls_quantity q); /* "lm" / "W" */

/* Small, fast, seeded random numbers (xoshiro256**); deterministic across platforms. */
typedef struct cls_rng { uint64_t s[4]; } cls_rng;
void cls_rng_seed(cls_rng *r, uint64_t seed);
uint64_t cls_rng_next(cls_rng *r);
double cls_rng_uniform(cls_rng *r); /* [0, 1) */
/* Independent stream number `k` of a seed (for parallel sampling). */
void cls_rng_stream(cls_rng *r, uint64_t seed, uint64_t k);

/* ---------------------------------------------------------------- the light field */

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
    float *etendue_cache[CLS_SLABS]; /* lazily computed node etendues (internal) */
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
} cls_lf_params;

/* Asks the kernel to back [p, p + bytes) with huge pages where it can (transparent huge
 * pages in "madvise" mode; a no-op elsewhere). For the resampler's large grids, written
 * sparsely but in clusters: one fault per 2 MiB instead of per 4 KiB page. Pages already
 * touched are unaffected; the hint never fails. */
void cls_mem_hint_huge(void *p, size_t bytes);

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

/* The slab a line leaves the box through, and its (u,v,s,t): the line through p with
 * direction d (any length), traversed along +d. Returns the slab index, or -1 when the line
 * misses the box; `in_window` tells whether (s,t) falls inside the st window. */
int cls_lf_line_coords(const cls_lightfield *lf, cls_vec3 p, cls_vec3 d,
                       double uvst[4], int *in_window);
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
/* Etendue (m^2 sr) of node (iu,iv,is,it) of slab k: the integral of its quadrilinear hat
 * times cos^4/h^2 over the slab, so that flux = sum over nodes of L * etendue. The table of
 * a slab is computed once and cached (not thread-safe on first call per slab: call
 * cls_lf_prepare first from one thread). */
const float *cls_lf_etendue(cls_lightfield *lf, int k);
/* The etendues of the nodes of slab k whose need[i] is nonzero into out[i] (the same numbers
 * as cls_lf_etendue's table; other entries untouched, nothing cached): for callers that need
 * a small part of a large grid (the resampler: the nodes that hold flux). With `coarse` set,
 * one quadrature point per hat piece (7x faster; nodes within 1.3 % of the fine table, 0.03 %
 * RMS on the default grid) — for light fields that are only scored, never stored (the
 * resampler's validation candidates, whose prediction uses L G, the deposited flux, where G
 * cancels). Falls back to the direct sum when out of memory. Thread-safe. */
void cls_lf_etendue_nodes(const cls_lightfield *lf, int k, int coarse, const unsigned char *need, float *out);
cls_status cls_lf_prepare(cls_lightfield *lf, cls_ctx *ctx);
/* The same table with `m` parts per hat piece (the cached one uses 2), for checking the
 * quadrature; the caller frees it. NULL when out of memory. */
float *cls_lf_etendue_reference(const cls_lightfield *lf, int k, int m);
/* Total flux of the light field as reconstructed (sum of L * etendue). */
double cls_lf_flux(cls_lightfield *lf);

/* .cls.exr: one multi-part tiled OpenEXR file, one part per slab (docs/FORMAT.md). The
 * writer goes to a temporary file and renames it; the reader checks every attribute. */
cls_status cls_lf_write_exr(cls_ctx *ctx, const cls_lightfield *lf, const char *path);
cls_status cls_lf_read_exr(cls_lightfield **out, cls_ctx *ctx, const char *path);

/* ---------------------------------------------------------------- far-field photometry */

/* A far-field intensity table as IES LM-63 and EULUMDAT files hold it, read into one model
 * (acquire/ fills it, export/ writes it, core evaluates it). Angles in degrees; candela
 * absolute (every factor of the file applied: IES candela multiplier, ballast factor and,
 * before LM-63-2019, the ballast-lamp factor; EULUMDAT cd/klm times the lamp sets' total
 * flux / 1000). Type C: h = C angle, counter-clockwise from C0 (+x) seen from above the
 * luminaire — the -z side of the lamp frame, whose +z is the main emission direction (nadir
 * of a downlight) — so C90 is along -y; v = gamma from +z. Type B: h = horizontal angle H (about the luminaire's transverse axis),
 * v = vertical angle V; type A likewise about the other axis (docs/PHOTOMETRY.md). */
typedef enum cls_phot_type { CLS_PHOT_C = 1, CLS_PHOT_B = 2, CLS_PHOT_A = 3 } cls_phot_type;

/* Horizontal symmetry of the stored planes (type C); the rest follows by mirroring. */
typedef enum cls_phot_sym {
    CLS_SYM_NONE = 0,     /* 0..360 stored */
    CLS_SYM_ROT = 1,      /* one plane: rotationally symmetric */
    CLS_SYM_C0C180 = 2,   /* 0..180 stored, mirror about the C0-C180 plane */
    CLS_SYM_C90C270 = 3,  /* 90..270 stored (EULUMDAT C270..C90 planes mirrored on reading), mirror about C90-C270 */
    CLS_SYM_QUAD = 4      /* 0..90 stored, mirror about both planes */
} cls_phot_sym;

typedef struct cls_lampset {
    int count;            /* number of lamps (negative in EULUMDAT: absolute photometry) */
    char *type;           /* lamp type text (owned) */
    double flux_lm;       /* total flux of the set (lm) */
    char *colour;         /* colour temperature / appearance text (owned) */
    char *cri;            /* colour rendering group text (owned) */
    double watts;         /* wattage incl. ballast */
} cls_lampset;

typedef struct cls_keyword { char *key, *value; long line; } cls_keyword; /* owned */

typedef struct cls_farfield {
    char *format;             /* "ies" or "ldt" (owned) */
    char *version;            /* "LM-63-1986", "LM-63-1991", "LM-63-1995", "LM-63-2002",
                                 "LM-63-2019", "EULUMDAT" (owned) */
    cls_phot_type type;
    cls_phot_sym symmetry;
    int nh, nv;               /* stored horizontal and vertical angle counts */
    double *h_deg, *v_deg;    /* stored angles, ascending (owned) */
    double *cd;               /* nh*nv absolute candela, index ih*nv + iv (owned) */
    double *raw;              /* the table exactly as in the file (IES candela before the
                                 multiplier; EULUMDAT cd/klm), same layout (owned) */
    double multiplier;        /* cd = raw * multiplier (* tilt factor 1 at the reference) */
    int absolute;             /* absolute photometry: no rated lamp flux (IES lumens -1,
                                 EULUMDAT negative lamp count) */
    double lamp_flux_lm;      /* rated lamp flux, all lamps (NaN when absolute) */
    double ballast_factor;    /* IES; 1 for EULUMDAT */
    double input_watts;
    int file_generation;      /* LM-63-2019 file-generation type code * 1e5 (e.g. 110000),
                                 0 when not a 2019 file */
    double width_m, length_m, height_m; /* luminous opening (IES semantics: negative =
                                 round; EULUMDAT: length/diameter, width (0 = round)) */
    int nlampsets;
    cls_lampset *lampsets;    /* owned */
    int nkeywords;
    cls_keyword *keywords;    /* IES keywords in file order, [MORE] joined (owned) */
    /* tilt (IES): 0 NONE, 1 INCLUDE, 2 file; angles and factors when present */
    int tilt_kind, tilt_geometry, ntilt;
    double *tilt_angle, *tilt_factor; /* owned */
    char *tilt_file;          /* owned */
    /* EULUMDAT header numbers kept for round trips (NaN/0 for IES) */
    int ldt_ityp, ldt_isym, ldt_mc, ldt_ng;
    double ldt_dc, ldt_dg, ldt_dff, ldt_lorl, ldt_conversion, ldt_tilt;
    double ldt_direct_ratios[10];
    char *ldt_text[6];        /* company, report, luminaire name, number, file name, date */
    double ldt_lum_dims[3];   /* luminaire length/diameter, width, height (m) */
    double ldt_area_heights[4]; /* luminous area height at C0, C90, C180, C270 (m) */
    int ldt_mc1, ldt_mc2;     /* stored planes (1-based, of the full Mc set) */
    char *source;             /* file it came from (owned) */
} cls_farfield;

/* Frees every owned member and the struct. Accepts NULL. */
void cls_farfield_free(cls_farfield *ff);
/* Intensity (cd) at photometric angles (h, v) of the table's own type, expanding the
 * symmetry and interpolating bilinearly between stored angles; 0 outside the vertical range. */
double cls_farfield_cd(const cls_farfield *ff, double h_deg, double v_deg);
/* Intensity (cd) in a lamp-frame unit direction (converts to the table's angles). */
double cls_farfield_intensity(const cls_farfield *ff, cls_vec3 w);
/* Luminous flux (lm) integrated from the table: over each cell of the (expanded) angle grid
 * the mean of its four corner values times the cell's exact solid angle (docs/PHOTOMETRY.md). */
double cls_farfield_flux(const cls_farfield *ff);

/* Photometric summary of a table (docs/PHOTOMETRY.md gives every definition). */
typedef struct cls_farfield_summary {
    double flux_lm;             /* luminaire lumens, cls_farfield_flux */
    double lamp_flux_lm;        /* rated lamp lumens; NaN for absolute photometry */
    double lor;                 /* light output ratio (0..1): the file's own where it states one
                                   (EULUMDAT LORL, line 23), else lor_integrated */
    double lor_integrated;      /* flux_lm / lamp flux (0..1); NaN for absolute photometry or
                                   without a positive lamp flux */
    double max_cd;
    double beam_angle_ies_deg;  /* full angle where I falls to 50 % of the maximum */
    double field_angle_ies_deg; /* full angle where I falls to 10 % of the maximum */
    double beam_angle_cie_deg;  /* full angle where I falls to 50 % of the centre beam */
    double zonal_lm[18];        /* lumens in the zones 0-10, 10-20, ..., 170-180 deg (type C
                                   gamma; types A/B: vertical angle -90..90 in 10 deg zones) */
    double downward_fraction;   /* flux below the horizontal (gamma < 90) / flux (type C) */
} cls_farfield_summary;
void cls_farfield_summarize(const cls_farfield *ff, cls_farfield_summary *out);
/* A type-C table (C 0..360-dc, gamma 0..180, steps dc, dg) of a light field's far-field
 * intensity (far field, so about any origin), for export; absolute photometry. */
cls_status cls_farfield_from_lightfield(cls_farfield **out, cls_ctx *ctx, cls_lightfield *lf,
                                        double dc_deg, double dg_deg);

/* Rays from a far-field table treated as a uniformly emitting luminous opening of the
 * stated dimensions (docs/PHOTOMETRY.md): directions drawn by intensity (1 deg x 0.5 deg
 * cells), start points uniform over the opening's projected area in that direction; an
 * opening of zero size becomes a 1 mm square. A documented approximation for comparing
 * near-field data with far-field files. */
typedef struct cls_ff_sampler cls_ff_sampler;
cls_status cls_ff_sampler_create(cls_ff_sampler **out, cls_ctx *ctx, const cls_farfield *ff);
void cls_ff_sampler_free(cls_ff_sampler *s);
double cls_ff_sampler_flux(const cls_ff_sampler *s);
void cls_ff_sampler_draw(const cls_ff_sampler *s, uint64_t seed, uint64_t stream, size_t n,
                         uint64_t n_total, cls_ray *out);

/* ---------------------------------------------------------------- camera and goniometer rig */

/* The camera-goniophotometer model (docs/MEASUREMENT_SET.md §Geometry). It lives here, once,
 * and serves the simulator (acquire/), the calibrator (calibrate/, through its Ceres adapter)
 * and the resampler (resample/).
 *
 * Goniometer ("lamp-rotating, two axes"): the world frame W is the goniometer's. Its z axis
 * is the outer (vertical) axis; the origin is the point of that axis closest to the inner
 * axis; x is the inner axis's direction at outer angle 0, projected on the plane z = 0. The
 * outer stage turns by A (degrees, right-handed about +z). The inner axis rides on it, through
 * q = (0, delta, 0) with direction a = (cos tau, 0, sin tau) (tau: tilt from the horizontal,
 * delta: offset between the axes, both 0 nominally); the inner stage turns by B + b0 about it
 * (b0: the inner encoder's zero error). The lamp frame L sits in the inner stage with its
 * origin at o (the lamp offset) and its axes parallel to the stage's:
 *     X_W = Rz(A) [ q + Ra(B + b0) (X_L + o - q) ].
 * Camera: X_C = R(r) X_W + t (r a Rodrigues vector), pinhole looking along +z_C, image x
 * right, y down, pixel centres at integer coordinates (OpenCV's convention). Lens:
 * Brown-Conrady with k1, k2 (radial) and p1, p2 (tangential) on normalised coordinates.
 * Vignetting: V = 1 + v1 r^2 + v2 r^4, r^2 = x^2 + y^2 of the undistorted normalised
 * coordinates. A pixel's dark-subtracted rate (DN/s at gain 1) is S * V * L, S the
 * photometric scale and L the luminance along the pixel's ray.
 *
 * All parameters are one flat vector of doubles, indexed below; names carry units and are
 * the names of `truth.json` and `cls calibrate --json`. */
enum {
    CLS_RIG_FX = 0, CLS_RIG_FY, CLS_RIG_CX, CLS_RIG_CY,        /* px */
    CLS_RIG_K1, CLS_RIG_K2, CLS_RIG_P1, CLS_RIG_P2,            /* lens distortion */
    CLS_RIG_CAM_RX, CLS_RIG_CAM_RY, CLS_RIG_CAM_RZ,            /* world->camera rotation (rad) */
    CLS_RIG_CAM_TX, CLS_RIG_CAM_TY, CLS_RIG_CAM_TZ,            /* world->camera translation (m) */
    CLS_RIG_INNER_TILT, CLS_RIG_INNER_OFFSET, CLS_RIG_INNER_ZERO, /* tau (rad), delta (m), b0 (rad) */
    CLS_RIG_LAMP_X, CLS_RIG_LAMP_Y, CLS_RIG_LAMP_Z,            /* lamp offset o (m) */
    CLS_RIG_GEOM_COUNT,                                        /* 20: what the Ceres problem solves */
    CLS_RIG_PHOT_SCALE = CLS_RIG_GEOM_COUNT,                   /* S: DN/s per cd/m^2 at gain 1 */
    CLS_RIG_VIG1, CLS_RIG_VIG2,
    CLS_RIG_COUNT                                              /* 23 */
};

/* A rig: parameter values, their 1-sigma uncertainties (0 = exact/unknown) and the sensor. */
typedef struct cls_rig {
    double p[CLS_RIG_COUNT];
    double sigma[CLS_RIG_COUNT];
    double cov[CLS_RIG_GEOM_COUNT * CLS_RIG_GEOM_COUNT]; /* covariance of the geometry (row
                                                            major); all 0 when unknown */
    int width, height;                                   /* sensor (px) */
} cls_rig;

const char *cls_rig_param_name(int i);        /* "fx_px", ..., NULL out of range */
int cls_rig_param_index(const char *name);    /* -1 if unknown */

/* The nominal rig: focal f_px on both axes, principal point at the sensor centre, no
 * distortion or vignetting; camera on the world -y axis at distance d looking at the origin
 * (image x = world +x, image y = world -z); goniometer and lamp offsets zero; scale 1. */
void cls_rig_nominal(cls_rig *rig, int width, int height, double f_px, double distance_m);

/* Rodrigues vector -> row-major rotation matrix. */
void cls_rotation_from_vector(const double r[3], double R[9]);
/* Lens distortion of normalised coordinates, and its inverse (Newton; returns 0 when it
 * does not converge to 1e-12, e.g. outside the lens's monotonic range). */
void cls_cam_distort(const double *p, double x, double y, double *xd, double *yd);
int cls_cam_undistort(const double *p, double xd, double yd, double *x, double *y);
/* Camera-frame point -> pixel; 0 when behind the camera. */
int cls_cam_project(const double *p, cls_vec3 xc, double *px, double *py);
/* Pixel -> unit ray direction in the camera frame; 0 when undistortion fails. */
int cls_cam_unproject(const double *p, double px, double py, cls_vec3 *dir);
/* Vignetting factor V at a pixel (1 where undistortion fails). */
double cls_cam_vignetting(const double *p, double px, double py);
/* Lamp frame -> camera frame for goniometer angles (A, B) in degrees: X_C = R X_L + t. */
void cls_rig_lamp_to_camera(const double *p, double a_deg, double b_deg, double R[9], double t[3]);
/* A lamp-frame point to its pixel; 0 when behind the camera. */
int cls_rig_project(const double *p, double a_deg, double b_deg, cls_vec3 xl, double *px, double *py);
/* The line a pixel sees, in the lamp frame: through the camera centre `origin`, with unit
 * direction `w` pointing from the lamp toward the camera (the outgoing direction of the
 * light the pixel records). 0 when undistortion fails. */
int cls_rig_pixel_line(const double *p, double a_deg, double b_deg, double px, double py,
                       cls_vec3 *origin, cls_vec3 *w);
/* Camera centre in the lamp frame (for coverage and distance). */
cls_vec3 cls_rig_camera_in_lamp(const double *p, double a_deg, double b_deg);
/* Goniometer angles (degrees, A in [-90, 90], B in (-180, 180]) that put the nominal camera
 * (on world -y) in lamp-frame direction v (unit), ignoring offsets and tilts. */
void cls_gonio_angles_for_direction(cls_vec3 v, double *a_deg, double *b_deg);

/* A single-channel float image, row major (owned). */
typedef struct cls_image { int w, h; float *data; } cls_image;
void cls_image_free(cls_image *im); /* frees data, zeroes the struct */
/* Writes a single-channel float OpenEXR image (channel "Y", ZIP) through a temporary file
 * and rename; errors name the file. Thread-safe. */
cls_status cls_image_write_exr(cls_ctx *ctx, const char *path, const cls_image *im);

/* Every cls writer that runs an OpenEXR encode pipeline calls this right after
 * exr_encoding_choose_default_routines(). It works around OpenEXR 3.1.5 (Debian 12), whose
 * ZIP encoder writes deflated bytes that are exactly as long as the raw chunk, which every
 * reader then takes for raw pixels (OpenEXR issue 2306): the pipeline's compress step is
 * wrapped so that such a chunk is stored raw, as a fixed encoder does. The guard uses the
 * pipeline's encoding_user_data; `guard` (zeroed by the caller) must outlive the pipeline
 * and counts the chunks it stored raw. Calling it again on the same pipeline is harmless; a
 * pipeline without compression is left alone. */
struct _exr_encode_pipeline;
typedef struct cls_exr_guard {
    int32_t (*inner)(struct _exr_encode_pipeline *enc); /* the library's compress step */
    uint64_t stored_raw; /* chunks the guard stored raw */
} cls_exr_guard;
void cls_exr_guard_compress(struct _exr_encode_pipeline *enc, cls_exr_guard *guard);

/* ---------------------------------------------------------------- synthetic lamps */

typedef struct cls_lamp cls_lamp;

size_t cls_lamp_count(void);
const char *cls_lamp_name_at(size_t i);
/* A built-in lamp with its default parameters; CLS_ERR_USAGE for an unknown name. */
cls_status cls_lamp_create(cls_lamp **out, cls_ctx *ctx, const char *name);
void cls_lamp_free(cls_lamp *lamp);
const char *cls_lamp_name(const cls_lamp *lamp);
const char *cls_lamp_description(const cls_lamp *lamp);
cls_quantity cls_lamp_quantity(const cls_lamp *lamp);
/* Box enclosing every emitting or reflecting surface (the default canned-source box). */
cls_box cls_lamp_box(const cls_lamp *lamp);
/* Exact total flux (lm) and the stated relative error of that number (0 if closed form). */
double cls_lamp_flux(const cls_lamp *lamp);
double cls_lamp_flux_rel_error(const cls_lamp *lamp);
/* Parameters as (name, value) pairs, names carry their unit ("radius_m", "luminance"). */
size_t cls_lamp_param_count(const cls_lamp *lamp);
const char *cls_lamp_param_name(const cls_lamp *lamp, size_t i);
double cls_lamp_param_value(const cls_lamp *lamp, size_t i);
/* Exact radiance (cd/m^2) along the line through x with unit direction w, outgoing. */
double cls_lamp_radiance(const cls_lamp *lamp, cls_vec3 x, cls_vec3 w);
/* Exact far-field intensity (cd) in unit direction w, about the lamp-frame origin. */
double cls_lamp_intensity(const cls_lamp *lamp, cls_vec3 w);
/* Ground-truth illuminance (lx) at p on a surface with unit normal n, outside the box,
 * and the stated bound on its relative error (for the L2 norm over a receiver plane). */
double cls_lamp_illuminance(const cls_lamp *lamp, cls_vec3 p, cls_vec3 n);
double cls_lamp_illuminance_rel_error(const cls_lamp *lamp);
/* Draws n rays with equal flux (sum = exact flux) from the lamp's emitting surfaces;
 * stream `k` of `seed`, so blocks drawn in parallel are reproducible. Thread-safe. */
void cls_lamp_sample_rays(const cls_lamp *lamp, uint64_t seed, uint64_t stream,
                          size_t n, cls_ray *out);

#ifdef __cplusplus
}
#endif
#endif
