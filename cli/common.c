/* Shared helpers of the cls command: messages, number and length parsing, JSON output, the
 * progress bar. (The SHA-256 of inputs is in sha256.c, so the light command does not link
 * libcrypto.) */
#include "cli.h"

#include <errno.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

const char *cli_command_line = "";
int cli_allow_outside = 0;
int cli_quiet = 0;
FILE *cli_json_stream = NULL;
int cli_rank = 0, cli_ranks = 1;

int cli_ctx_create(cls_ctx **ctx) {
    cls_status st = cls_ctx_create(ctx);
    if (st == CLS_OK && cli_allow_outside) cls_ctx_limits(*ctx)->allow_outside = 1;
    return (int)st;
}

void cli_err(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fputs("cls: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

int cli_usage_error(const char *cmd, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "cls %s: ", cmd);
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, " — see 'cls %s --help'\n", cmd);
    va_end(ap);
    return 2;
}

void cli_print_warnings(cls_ctx *ctx) {
    if (cli_rank > 0) return; /* rank 0 prints the run's warnings */
    for (size_t i = 0; i < cls_ctx_warning_count(ctx); i++)
        fprintf(stderr, "cls: warning: %s\n", cls_ctx_warning(ctx, i));
}

int cli_same_file(const char *a, const char *b) {
    struct stat sa, sb;
    if (stat(a, &sa) != 0 || stat(b, &sb) != 0) return 0;
    return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

int cli_fail(cls_ctx *ctx, cls_status st) {
    cli_print_warnings(ctx);
    const char *m = cls_ctx_message(ctx);
    if (cli_ranks > 1) fprintf(stderr, "cls: process %d of %d: %s\n", cli_rank, cli_ranks, m && *m ? m : "failed");
    else fprintf(stderr, "cls: %s\n", m && *m ? m : "failed");
    return cls_status_exit_code(st);
}

int cli_parse_double(const char *s, double *out) {
    if (!s || !*s) return 0;
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || *end || !isfinite(v)) return 0;
    *out = v;
    return 1;
}

int cli_parse_int(const char *s, long lo, long hi, long *out) {
    if (!s || !*s) return 0;
    char *end;
    errno = 0;
    double v = strtod(s, &end); /* accepts 1e6 */
    if (errno || *end || !isfinite(v) || v != floor(v) || v < lo || v > hi) return 0;
    *out = (long)v;
    return 1;
}

int cli_parse_length(const char *s, double *out) {
    if (!s || !*s) return 0;
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || !isfinite(v)) return 0;
    double f;
    if (*end == 0 || strcmp(end, "m") == 0) f = 1;
    else if (strcmp(end, "mm") == 0) f = 1e-3;
    else if (strcmp(end, "cm") == 0) f = 1e-2;
    else if (strcmp(end, "um") == 0) f = 1e-6;
    else if (strcmp(end, "km") == 0) f = 1e3;
    else return 0;
    *out = v * f;
    return 1;
}

/* docs/CLI.md "Numbers": at most 10 significant digits, which is more than any measured or
 * computed figure of cls carries (a float32 node value carries 7), and the shortest form of a
 * number given in decimal (0.1, not 0.10000000000000001, json-c's default %.17g). */
void cli_print_json(json_object *o) {
    json_c_set_serialization_double_format("%.10g", JSON_C_OPTION_GLOBAL);
    FILE *f = cli_json_stream ? cli_json_stream : stdout;
    fputs(json_object_to_json_string_ext(o, JSON_C_TO_STRING_PLAIN | JSON_C_TO_STRING_NOSLASHESCAPE), f);
    fputc('\n', f);
    fflush(f);
    json_c_set_serialization_double_format(NULL, JSON_C_OPTION_GLOBAL);
    json_object_put(o);
}

const char *cli_unit_key(const char *unit) {
    static const char *const map[][2] = {{"lm", "lm"},         {"W", "W"},           {"lx", "lx"},
                                         {"W/m^2", "W_per_m2"}, {"cd", "cd"},          {"W/sr", "W_per_sr"},
                                         {"cd/m^2", "cd_per_m2"}, {"W/(sr m^2)", "W_per_sr_m2"}, {"m", "m"},
                                         {"deg", "deg"},        {"s", "s"}};
    for (size_t i = 0; i < sizeof map / sizeof *map; i++)
        if (unit && !strcmp(unit, map[i][0])) return map[i][1];
    return NULL;
}

void cli_json_add_unit(json_object *o, const char *stem, const char *unit, double v) {
    const char *u = cli_unit_key(unit);
    char key[128];
    if (u) snprintf(key, sizeof key, "%s_%s", stem, u);
    else snprintf(key, sizeof key, "%s", stem); /* a unit cls does not know: never, but no bad key */
    json_object_object_add(o, key, cli_json_num(v));
}

json_object *cli_json_num(double x) { return isfinite(x) ? json_object_new_double(x) : NULL; }

json_object *cli_json_vec3(cls_vec3 v) {
    json_object *a = json_object_new_array();
    json_object_array_add(a, cli_json_num(v.x));
    json_object_array_add(a, cli_json_num(v.y));
    json_object_array_add(a, cli_json_num(v.z));
    return a;
}

int cli_has_suffix(const char *s, const char *suffix) {
    size_t a = strlen(s), b = strlen(suffix);
    if (b > a) return 0;
    for (size_t i = 0; i < b; i++) {
        char c = s[a - b + i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (c != suffix[i]) return 0;
    }
    return 1;
}

/* Seconds on a monotonic clock. */
static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* docs/CLI.md "Progress": on a terminal a bar redrawn in place; elsewhere (a log, a pipe) plain
 * lines "cls: LABEL NN %", once a step has run 2 s, at each 10 % it passes and at its end, so a
 * step that ends sooner prints nothing. A step is a run of calls with one label and a fraction
 * that does not fall. --quiet: nothing. */
void cli_progress(void *label, double fraction) {
    static int tty = -1;
    static const char *cur;
    static double t0, last = -1;
    static int printed, decade;
    if (cli_quiet || cli_rank > 0) return; /* rank 0 shows the run's progress */
    if (tty < 0) tty = isatty(2);
    const char *lab = label ? (const char *)label : "";
    if (!(fraction >= 0)) fraction = 0;
    if (fraction > 1) fraction = 1;
    if (cur != lab || fraction < last) { cur = lab; t0 = now_s(); printed = 0; decade = -1; }
    last = fraction;
    int pct = (int)(fraction * 100 + 0.5);
    if (tty) {
        if (pct == decade && fraction < 1) return; /* redraw when the percentage changes */
        decade = pct;
        int w = 30, k = (int)(fraction * w + 0.5);
        fprintf(stderr, "\r%-12s [", lab);
        for (int i = 0; i < w; i++) fputc(i < k ? '#' : '.', stderr);
        fprintf(stderr, "] %3d%%", pct);
        if (fraction >= 1) { fputc('\n', stderr); cur = NULL; }
        fflush(stderr);
        return;
    }
    int d = (int)(fraction * 10 + 1e-9);
    if (fraction >= 1) {
        if (printed) fprintf(stderr, "cls: %s 100 %%\n", lab);
        cur = NULL; /* the next call starts a new step */
        return;
    }
    if (d == decade || now_s() - t0 < 2.0) return;
    decade = d;
    printed = 1;
    fprintf(stderr, "cls: %s %d %%\n", lab, pct);
    fflush(stderr);
}

json_object *cli_checks_json(const cls_lf_check *c, int n) {
    json_object *a = json_object_new_array();
    for (int i = 0; i < n; i++) {
        json_object *po = json_object_new_object();
        json_object_object_add(po, "direction", json_object_new_string(cls_face_name(c[i].face)));
        json_object_object_add(po, "distance_m", cli_json_num(c[i].distance_m));
        json_object_object_add(po, "side_m", cli_json_num(c[i].side_m));
        json_object_object_add(po, "error", cli_json_num(c[i].error));
        json_object_object_add(po, "noise", cli_json_num(c[i].noise));
        json_object_array_add(a, po);
    }
    return a;
}

void cli_print_checks(const cls_lf_check *c, int n) {
    if (n <= 0) return;
    printf("  accuracy  held-out near-field error (split-half, noise subtracted; 32 x 32 cells):\n");
    for (int i = 0; i < n; i++)
        printf("            %s, %7.4g m beyond the rays' start points, %.4g m square: %5.2f %% (held-out noise %.2f %%)\n", cls_face_name(c[i].face),
               c[i].distance_m, c[i].side_m, 100 * c[i].error, 100 * c[i].noise);
}

/* File kinds cls reads or writes, longest first where one ends another. */
static const char *const known_exts[] = {".cls.exr", ".tm25ray", ".exr", ".png", ".svg", ".csv", ".pfm", ".json", ".ies",
                                         ".ldt", ".pbrt", ".tif", ".tiff", ".txt", ".scene", NULL};

const char *cli_known_ext(const char *path) {
    const char *slash = strrchr(path, '/');
    const char *name = slash ? slash + 1 : path;
    for (int i = 0; known_exts[i]; i++)
        if (strlen(name) > strlen(known_exts[i]) && cli_has_suffix(name, known_exts[i])) return known_exts[i];
    return NULL;
}

int cli_is_folder_arg(const char *out) {
    size_t n = strlen(out);
    if (n && out[n - 1] == '/') return 1;
    struct stat sb;
    return stat(out, &sb) == 0 && S_ISDIR(sb.st_mode);
}

void cli_stem(const char *in, char *buf, size_t cap) {
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s", in);
    size_t n = strlen(tmp);
    while (n > 1 && tmp[n - 1] == '/') tmp[--n] = 0; /* a set's folder "set/" */
    const char *slash = strrchr(tmp, '/');
    snprintf(buf, cap, "%s", slash ? slash + 1 : tmp);
    const char *e = cli_known_ext(buf);
    if (e) buf[strlen(buf) - strlen(e)] = 0;
}

int cli_output_file(const char *cmd, const char *out, const char *input, const char *ext, const char *const *ok, char *buf,
                    size_t cap) {
    if (cli_is_folder_arg(out)) {
        struct stat sb;
        if (stat(out, &sb) != 0 && mkdir(out, 0777) != 0 && errno != EEXIST)
            return cli_usage_error(cmd, "-o %s: cannot create the folder: %s", out, strerror(errno));
        char stem[1024];
        cli_stem(input, stem, sizeof stem);
        size_t n = strlen(out);
        if ((size_t)snprintf(buf, cap, "%s%s%s%s", out, out[n - 1] == '/' ? "" : "/", stem, ext) >= cap)
            return cli_usage_error(cmd, "-o %s: the output's name is too long", out);
        return 0;
    }
    const char *e = cli_known_ext(out);
    if (e) {
        int good = 0;
        for (int i = 0; ok[i]; i++) good |= cli_has_suffix(out, ok[i]);
        if (!good) return cli_usage_error(cmd, "-o %s: this command writes %s files, and the name ends in %s", out, ext, e);
    }
    if ((size_t)snprintf(buf, cap, "%s", out) >= cap) return cli_usage_error(cmd, "-o %s: the name is too long", out);
    return 0;
}
