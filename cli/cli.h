/* Internal header of the `cls` command: the subcommand table, argument helpers, and the
 * "sources" that render and verify evaluate (a canned light source, a TM-25 file, an exact
 * lamp). Only cli/ strings the modules together (docs/ARCHITECTURE.md §2). */
#ifndef CLS_CLI_H
#define CLS_CLI_H

#include "cls_core.h"
#include "cls_acquire.h"
#include "cls_resample.h"
#include "cls_export.h"
#include "cls_photometry.h"

#include <json-c/json.h>
#include <stdio.h>

typedef struct cli_command {
    const char *name;
    const char *summary;
    int (*run)(int argc, char **argv); /* argv[0] is the subcommand name */
} cli_command;

int cmd_demo(int argc, char **argv);
int cmd_lamps(int argc, char **argv);
int cmd_synth(int argc, char **argv);
int cmd_resample(int argc, char **argv);
int cmd_info(int argc, char **argv);
int cmd_render(int argc, char **argv);
int cmd_verify(int argc, char **argv);
int cmd_validate(int argc, char **argv);
int cmd_export(int argc, char **argv);
int cmd_plot(int argc, char **argv);
int cmd_compare(int argc, char **argv);
int cmd_calibrate(int argc, char **argv);
int cli_synth_camera(int argc, char **argv); /* `synth camera ...`, argv[0] = "camera" */

/* Full command line (for provenance), set by main. */
extern const char *cli_command_line;
/* --allow-outside, taken by main from anywhere after the subcommand. */
extern int cli_allow_outside;
/* A context with the command line's settings (limits.allow_outside). 0, or CLS_ERR_NOMEM. */
int cli_ctx_create(cls_ctx **ctx);

/* Messages: "cls: <what>" on stderr. cli_fail prints the context's message and warnings and
 * returns the exit status of its status code. */
void cli_err(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
int cli_usage_error(const char *cmd, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
int cli_fail(cls_ctx *ctx, cls_status st);
void cli_print_warnings(cls_ctx *ctx);
/* Parses a length with an optional unit (m, cm, mm, um; bare numbers are metres). */
int cli_parse_length(const char *s, double *out);
int cli_parse_int(const char *s, long lo, long hi, long *out);
int cli_parse_double(const char *s, double *out);
/* Prints a JSON object as the one line on stdout and frees it. */
void cli_print_json(json_object *o);
json_object *cli_json_vec3(cls_vec3 v);
json_object *cli_json_num(double x); /* null for NaN/Inf */
/* A light field's held-out checks: as a JSON array of planes, and as text lines (stdout). */
json_object *cli_checks_json(const cls_lf_check *c, int n);
void cli_print_checks(const cls_lf_check *c, int n);
/* SHA-256 of a file as 64 hex characters into hex[65]; 0 on failure. */
int cli_sha256_file(const char *path, char hex[65]);
/* Resamples a TM-25 file (or a far-field file's luminous opening, ff_rays rays) into *lf;
 * half 0 / 1 takes only the TM-25 file's even / odd rays, -1 all. */
cls_status cli_resample_file(cls_ctx *ctx, const char *in, const cls_resample_opts *o, uint64_t ff_rays, int half,
                             cls_lightfield **lf, cls_resample_report *rep);
int cli_has_suffix(const char *s, const char *suffix);
/* Whether two paths name the same existing file (outputs must never replace inputs). */
int cli_same_file(const char *a, const char *b);
/* The inputs of a command that takes several (cli/inputs.c). cli_inputs_add adds `arg`: a
 * file as given (a missing one too: the command reports it and goes on), or a folder's files
 * below it whose names end in one of `exts` (NULL-terminated, case-insensitive), in path
 * order. Returns -1, with "cls: CMD: ..." printed, for a folder that cannot be read or holds
 * none. The list owns its strings; cli_inputs_free frees them. */
typedef struct cli_inputs { char **path; size_t n, cap; } cli_inputs;
int cli_inputs_add(cli_inputs *in, const char *cmd, const char *arg, const char *const *exts);
void cli_inputs_free(cli_inputs *in);
/* Output names (cli/common.c). cli_known_ext: the extension of a file kind cls knows that
 * the file name part of `path` ends in (".cls.exr" before ".exr"), or NULL. cli_is_folder_arg:
 * `out` ends in '/' or names a directory. cli_stem: the file name of `in` (a set's folder
 * too) without its known extension. cli_output_file: the file a command that writes one
 * `ext` file writes for "-o out": out as given, or FOLDER/STEM`ext` when out is a folder
 * (created if absent), STEM from `input`; a name ending in a known extension that is none of
 * `ok` (NULL-terminated) is refused. 0, or the exit status of the usage error printed. */
const char *cli_known_ext(const char *path);
int cli_is_folder_arg(const char *out);
void cli_stem(const char *in, char *buf, size_t cap);
int cli_output_file(const char *cmd, const char *out, const char *input, const char *ext, const char *const *ok, char *buf,
                    size_t cap);

/* Options of a subcommand (cli/args.c, getopt_long underneath): a table ended by an entry
 * with neither name nor letter. `name` is the long name without "--" (NULL: short only),
 * `letter` the short form (0: long only), `value` 1 when it takes one ("--res V",
 * "--res=V", "-o V", "-oV"). The loop:
 *     cli_args a;  int rc = cli_args_init(&a, "resample", opts, argc, argv);  if (rc) return rc;
 *     for (int o; (o = cli_args_next(&a)) != CLI_ARGS_END; ) {
 *         if (o == CLI_ARGS_ERROR) { rc = 2; break; }   // printed, with "did you mean"
 *         switch (o) { case O_RES: ... a.value ... }
 *     }
 *     ... a.pos[0 .. a.npos - 1]: the positional arguments, in order ("--" ends options) ...
 *     cli_args_free(&a);
 * cli_args_init returns 0, 2 (a usage error, printed: "-res" for "--res") or 3 (no memory);
 * cli_args_next returns the option's index in the table. argv is permuted in place. */
typedef struct cli_opt { const char *name; char letter; int value; } cli_opt;
typedef struct cli_args {
    const char *cmd;
    const cli_opt *opts;
    int nopts, argc;
    char **argv;
    struct option *lo;
    char *so;
    const char *value;     /* the value of the option just returned, or NULL */
    char **pos;            /* the positional arguments (npos of them, NULL-terminated) */
    int npos;
} cli_args;
enum { CLI_ARGS_END = -1, CLI_ARGS_ERROR = -2 };
int cli_args_init(cli_args *a, const char *cmd, const cli_opt *opts, int argc, char **argv);
int cli_args_next(cli_args *a);
void cli_args_free(cli_args *a);
/* The name of `names` nearest to `word` if it is close enough to be a typo, else NULL. */
const char *cli_nearest(const char *word, const char *const *names, size_t n);

/* Progress bar on stderr when it is a terminal (fraction in [0,1]); `user` is the label. */
void cli_progress(void *label, double fraction);

/* Draws cnt rays of block `stream`, whose first ray is ray `first` of the n_total drawn
 * (flux n_total-th of the total each). Thread-safe. */
typedef void (*cli_draw_fn)(const void *user, uint64_t seed, uint64_t stream, uint64_t first, size_t cnt,
                            uint64_t n_total, cls_ray *out);
cls_status cli_write_rays(cls_ctx *ctx, const char *out, const cls_tm25_write_info *info, uint64_t n,
                          uint64_t seed, cli_draw_fn draw, const void *user);
/* n rays of a synthetic lamp into a TM-25 file. */
cls_status cli_synth_rays(cls_ctx *ctx, cls_lamp *lamp, uint64_t n, uint64_t seed, const char *out);

/* ---------------------------------------------------------------- camera measurement sets (camera.c) */
/* Whether path is a directory holding manifest.json. */
int cli_is_measurement_set(const char *path);
/* Resamples a calibrated set (calibration file: calib_path, or DIR/calibration.json). */
cls_status cli_resample_set(cls_ctx *ctx, const char *dir, const char *calib_path, const cls_resample_opts *o,
                            cls_lightfield **lf, cls_resample_report *rep);
/* Calibrates a set and writes the calibration file `out` (for the demo). */
cls_status cli_calibrate_set_file(cls_ctx *ctx, const char *dir, const char *out, cls_rig *rig, double *rms_px,
                                  double *seconds);

/* ---------------------------------------------------------------- sources */
typedef enum { SRC_CLS, SRC_TM25, SRC_LAMP, SRC_FARFIELD } cli_source_kind;

typedef struct cli_source {
    cli_source_kind kind;
    const char *spec;       /* as given on the command line */
    cls_lightfield *lf;     /* SRC_CLS */
    cls_lamp *lamp;         /* SRC_LAMP */
    cls_tm25_reader *tm25;  /* SRC_TM25 */
    cls_farfield *ff;       /* SRC_FARFIELD (IES or EULUMDAT file) */
    cls_quantity quantity;
    cls_box box;            /* the source's box (for TM-25 the rays' extent) */
    cls_ray_source rays;    /* SRC_TM25: the rays binned on planes and in the far field: the
                               file's, or one half of them (cli_source_half) */
    cls_ray_source whole;   /* SRC_TM25: the file's rays (rays borrows it: do not copy a
                               cli_source after cli_source_half) */
    int half;               /* 0: all rays; 1 + parity after cli_source_half */
} cli_source;

/* Opens `spec`: "lamp:NAME", a .cls.exr file, a TM-25 file (by content), or an IES / EULUMDAT
 * file (.ies / .ldt, or IES by its first line); far-field diagnostics go to diags if given. */
cls_status cli_source_open(cli_source *s, cls_ctx *ctx, const char *spec);
cls_status cli_source_open_diags(cli_source *s, cls_ctx *ctx, const char *spec, cls_diags *diags);
/* As cli_source_open, but a TM-25 file's rays are not read (s->box stays empty): for a caller
 * that makes its own pass over them (cls info), so a large file is read once. */
cls_status cli_source_open_unscanned(cli_source *s, cls_ctx *ctx, const char *spec);
/* Whether a path names a far-field file by its extension or first line. */
int cli_is_farfield_file(const char *path, int *is_ldt);
/* A ray stream that draws blocks from a far-field table's luminous opening (deterministic:
 * block k is stream k of the seed), n rays in all. Free with cli_ff_ray_source_free. */
cls_status cli_ff_ray_source(cls_ray_source *rs, cls_ctx *ctx, const cls_farfield *ff, uint64_t n, uint64_t seed);
void cli_ff_ray_source_free(cls_ray_source *rs);
cls_farfield *cli_source_farfield_table(cli_source *s); /* the source's table, or NULL */
void cli_source_close(cli_source *s);
/* Restricts a TM-25 source to every other ray, those whose index has the parity (0 even,
 * 1 odd), for a split-half measurement; *flux receives the half's flux. */
cls_status cli_source_half(cli_source *s, cls_ctx *ctx, int parity, double *flux);
/* A ray stream over an open TM-25 reader. */
void cli_tm25_ray_source(cls_ray_source *rs, cls_tm25_reader *r, const char *name);

/* A receiver plane z = z_m, square of side size_m, n x n cells (row j = y index). sub says
 * what a cell's value is for the sources evaluated at points (canned sources, exact lamps,
 * far fields): 0 = the value at the cell centre (a point value), K >= 1 = the cell mean from
 * K x K points per cell (for canned sources with their uv quadrature points spread over the
 * K x K, so receiver area and emitter are integrated together). Rays are binned: cell means. */
typedef struct cli_plane { double z_m, size_m; int n, sub; } cli_plane;
/* The points per cell edge for cell means on an n-cell grid: at least 2, so that n K >= 256,
 * at most 8 (so 32 cells take 8 x 8 points, as the split-half measurement of docs/RESAMPLING.md). */
int cli_plane_default_sub(int n);
/* The default side of a receiver plane at z for a source box: its larger xy edge plus
 * 2 (z - box top) tan 60 deg (2 z tan 60 deg when the plane cuts the box). */
double cli_plane_default_size(cls_box box, double z);
/* The mean of f over cell (i, j) from k x k points on the cell's midpoint grid; f gets the
 * point and its index m = b k + a (for spreading per-point offsets). */
double cli_cell_mean(const cli_plane *pl, int i, int j, int k, double (*f)(const void *user, cls_vec3 p, int m),
                     const void *user);
static inline cls_vec3 cli_plane_point(const cli_plane *p, int i, int j) {
    return cls_v3(-0.5 * p->size_m + (i + 0.5) * p->size_m / p->n,
                  -0.5 * p->size_m + (j + 0.5) * p->size_m / p->n, p->z_m);
}
/* Illuminance on the plane (normal -z) into E[n*n], point values or cell means as pl->sub
 * says; for TM-25 the rays are propagated and binned, and noise2[n*n] (if not NULL) receives
 * the variance of each binned cell. quad (if not NULL) receives the estimated relative L2
 * error of the cell means' quadrature ((centre values - means) / (K^2 - 1), the midpoint
 * rule's h^2 law), 0 for binned rays, NaN for point values. */
cls_status cli_source_plane(cli_source *s, cls_ctx *ctx, const cli_plane *pl, double *E, double *noise2, double *quad);
/* A phrase for what the cells hold: "cell means (binned rays)", "cell means (K x K points)"
 * or "point values at cell centres". */
const char *cli_plane_values(const cli_source *s, const cli_plane *pl, char *buf, size_t size);

/* Far-field intensity on the 5 deg x 5 deg verification grid (C 0..355, gamma 0..180):
 * NC x NG values, index g*NC + c. For TM-25: rays binned by direction into cells centred
 * on the grid points; for a light field: averaged over the same cells (cell_avg = 1) or at
 * the grid points. */
#define CLI_FF_NC 72
#define CLI_FF_NG 37
cls_status cli_source_farfield(cli_source *s, cls_ctx *ctx, int cell_avg, double *I);
/* Intensity in direction w interpolated from a far-field grid (for point-source baselines). */
double cli_farfield_lookup(const double *I, cls_vec3 w);

double cli_rel_l2(const double *a, const double *ref, size_t n);

/* The verification of docs/VALIDATE.md (used by `verify` and `demo`). Every plane's values
 * are cell means on both sides (rays binned; canned sources, exact lamps and point sources
 * integrated over the cell, quad_rel estimating that quadrature's error) unless sub is 0. */
typedef struct cli_verify_plane {
    double boxes, z_m, size_m; /* boxes: NaN for a plane given by z */
    double E_rel_l2, E_rel_l2_ps, noise_rel_l2; /* noise: NaN unless the reference is rays */
    double E_true, E_true_ps;  /* sqrt(rel_l2^2 - noise^2) (rays only), NaN otherwise */
    double E_true_hi;          /* one-sided 95 % upper bound of E_true (rays only) */
    double raw_rel_l2, raw_true; /* split half: the building half's rays binned; NaN otherwise */
    double quad_rel;           /* estimated quadrature error of the canned source's cell means */
} cli_verify_plane;
typedef struct cli_verify_result {
    double flux, flux_ref, flux_rel_err, farfield_rel_l2;
    double ref_error; /* stated relative error of the reference (lamps) or NaN */
    int nplanes, sub;
    cli_verify_plane planes[8];
} cli_verify_result;
#define CLI_VERIFY_MAX_PLANES 8
typedef struct cli_verify_opts {
    int res;    /* cells per plane edge */
    int sub;    /* points per cell edge for cell means, 0 = point values, -1 = cli_plane_default_sub */
    int nplanes;
    double boxes[CLI_VERIFY_MAX_PLANES]; /* planes at box top + boxes[i] box sizes, unless z[i] > 0 */
    double z[CLI_VERIFY_MAX_PLANES], size[CLI_VERIFY_MAX_PLANES]; /* size <= 0: the rule */
    cli_source *raw; /* split half: the rays the canned source was built from, or NULL */
    double flux_in;  /* split half: their flux (the flux error is against it) */
} cli_verify_opts;
/* The default: planes at 1, 2, 5, 10 box sizes, CLI_VERIFY_RES cells, default cell means. */
void cli_verify_opts_default(cli_verify_opts *o);
#define CLI_VERIFY_RES 64
cls_status cli_verify_run(cls_ctx *ctx, cls_lightfield *lf, cli_source *ref, const cli_verify_opts *o,
                          cli_verify_result *out);
json_object *cli_verify_json(const cli_verify_result *r);
void cli_verify_plane_geometry(const cls_lightfield *lf, double boxes, cli_plane *pl, int res);

#endif
