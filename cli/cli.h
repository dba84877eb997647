/* Internal header of the `cls` command: the subcommand table, argument and output-name
 * helpers, JSON printing, the camera path's glue. Only cli/ strings the modules together
 * (docs/ARCHITECTURE.md §2); the sources and the verification are verify/'s. */
#ifndef CLS_CLI_H
#define CLS_CLI_H

#include "cls_core.h"
#include "cls_acquire.h"
#include "cls_resample.h"
#include "cls_export.h"
#include "cls_photometry.h"
#include "cls_generators.h"
#include "cls_verify.h"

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
int cmd_view(int argc, char **argv);
int cmd_calibrate(int argc, char **argv);
int cli_synth_camera(int argc, char **argv); /* `synth camera ...`, argv[0] = "camera" */

/* Full command line (for provenance), set by main. */
extern const char *cli_command_line;
/* --allow-outside, taken by main from anywhere after the subcommand. */
extern int cli_allow_outside;
/* --quiet, taken by main likewise (docs/CLI.md): no progress and no text report; main sends
 * stdout to /dev/null and keeps the real one as cli_json_stream for the --json lines. */
extern int cli_quiet;
extern FILE *cli_json_stream; /* NULL: stdout */
/* Under mpirun (cls-all built with -DCLS_MPI=ON, docs/SCALE.md): this process's rank and the
 * number of processes, and the cluster (cls_cluster.h; NULL in the light binary). A process
 * other than rank 0 writes nothing to stdout and prints no warnings (rank 0 does); its errors
 * say which process it is. */
extern int cli_rank, cli_ranks;
extern struct cls_cluster *cli_cluster;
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
/* Prints a JSON object as the one line on stdout (cli_json_stream) and frees it; numbers
 * with at most 10 significant digits (docs/CLI.md). */
void cli_print_json(json_object *o);
/* docs/CLI.md's key rule: the key form of a unit ("lm" "W" "lx", "W/m^2" -> "W_per_m2",
 * "cd/m^2" -> "cd_per_m2", "W/(sr m^2)" -> "W_per_sr_m2", "cd", "W/sr", "m", "deg", "s"), or
 * NULL; and o[STEM_UNIT] = v (null for NaN). */
const char *cli_unit_key(const char *unit);
void cli_json_add_unit(json_object *o, const char *stem, const char *unit, double v);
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

/* Progress on stderr (fraction in [0,1]; `user` is the label): a bar on a terminal, plain lines
 * for a step that runs more than 2 s elsewhere, nothing with --quiet (docs/CLI.md). */
void cli_progress(void *label, double fraction);


/* ---------------------------------------------------------------- camera measurement sets (camera.c) */
/* Whether path is a directory holding manifest.json. */
int cli_is_measurement_set(const char *path);
/* Resamples a calibrated set (calibration file: calib_path, or DIR/calibration.json). */
cls_status cli_resample_set(cls_ctx *ctx, const char *dir, const char *calib_path, const cls_resample_opts *o,
                            cls_lightfield **lf, cls_resample_report *rep);
/* Calibrates a set and writes the calibration file `out` (for the demo). */
cls_status cli_calibrate_set_file(cls_ctx *ctx, const char *dir, const char *out, cls_rig *rig, double *rms_px,
                                  double *seconds);

/* The resampling report as the JSON object `cls resample --json` prints (cmd_resample.c). */
json_object *cli_resample_report_json(const cls_resample_report *r, const cls_lightfield *lf);
/* The result of cls_verify_run as the JSON object `cls verify --json` prints (cmd_verify.c). */
json_object *cli_verify_json(const cls_verify_result *r, cls_quantity q);
void cls_verify_plane_geometry(const cls_lightfield *lf, double boxes, cls_receiver *pl, int res);

#endif
