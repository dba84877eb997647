/* The cls command: a table of subcommands (one file each in cli/).
 *
 * Built twice (CMakeLists.txt). `cls-all` runs every subcommand. `cls` (CLS_LIGHT) runs the
 * light ones itself — --help, --version, lamps, info, validate — and hands every other to
 * cls-all with the same arguments (execv), so that a command that only reads a file does not
 * load what the others need: OpenCV and Ceres (calibrate), FLANN (resample), cairo (pictures,
 * plots), EGL (render --gl). The light binary links only what its commands use (--as-needed),
 * and starts in about the time of `exrheader` (bench/bench_startup.c); a heavy command pays one
 * more exec, a few milliseconds. */
#include "cli.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifdef CLS_LIGHT
/* in cls: no entry of its own; main hands the command to cls-all */
#define HEAVY(fn) NULL
struct cls_cluster *cli_cluster = NULL;
#else
#define HEAVY(fn) fn
#include "cls_cluster.h"
struct cls_cluster *cli_cluster = NULL;
#endif

static const cli_command commands[] = {
    {"demo", "the main job on the embedded default lamp, end to end", HEAVY(cmd_demo)},
    {"lamps", "list the built-in synthetic lamps", cmd_lamps},
    {"synth", "synthesise measurements (synth rays | synth camera)", HEAVY(cmd_synth)},
    {"calibrate", "camera, goniometer and photometric calibration of a measurement set", HEAVY(cmd_calibrate)},
    {"resample", "rays or a calibrated measurement set -> canned light source (.cls.exr)", HEAVY(cmd_resample)},
    {"info", "header, counts, flux and extents of any supported file", cmd_info},
    {"render", "illuminance on a receiver plane, or an image of a scene (CPU or --gl)", HEAVY(cmd_render)},
    {"verify", "errors of a canned light source against a lamp or rays", HEAVY(cmd_verify)},
    {"validate", "check an IES or EULUMDAT file: errors and warnings with codes and lines", cmd_validate},
    {"export", "canned light source -> IES, EULUMDAT, TM-25, pbrt-v4; IES <-> EULUMDAT", HEAVY(cmd_export)},
    {"plot", "polar and Cartesian candela diagrams, isolux pictures (PNG, SVG)", HEAVY(cmd_plot)},
    {"compare", "relative L2 difference of two images over their lit pixels", HEAVY(cmd_compare)},
    {"view", "a self-contained HTML page showing a source in the browser (WebGL2)", HEAVY(cmd_view)},
};

static void usage(FILE *f) {
    fprintf(f, "usage: cls <command> [options]   (cls help <command>, or cls <command> --help, for each)\n\n"
               "cls %s turns lamps into canned light sources: the 4D two-plane light field of\n"
               "Heidrich et al., \"Canned Lightsources\" (1998), stored as a multi-part OpenEXR file.\n\n"
               "commands:\n", CLS_VERSION_STRING);
    for (size_t i = 0; i < sizeof commands / sizeof *commands; i++)
        fprintf(f, "  %-10s %s\n", commands[i].name, commands[i].summary);
    fprintf(f, "\nEvery command also takes:\n"
               "  --json           the result as one JSON object a line on stdout (keys: docs/CLI.md)\n"
               "  --quiet          no progress and no text report; warnings and errors still on stderr\n"
               "  --allow-outside  files named inside other files (a manifest's images, a scene's light,\n"
               "                   an IES file's TILT=) may lie outside that file's folder (default: inside)\n"
               "Results go to stdout; progress, warnings and errors to stderr (docs/CLI.md).\n"
               "Exit status: 0 ok, 1 bad input, 2 usage, 3 internal error.\n"
               "Lengths accept units (5mm, 0.3m); bare numbers are metres.\n");
}

static char *join_args(int argc, char **argv) {
    size_t n = 1;
    for (int i = 0; i < argc; i++) n += strlen(argv[i]) + 1;
    char *s = malloc(n);
    if (!s) return NULL;
    s[0] = 0;
    for (int i = 0; i < argc; i++) {
        if (i) strcat(s, " ");
        strcat(s, argv[i]);
    }
    return s;
}

#ifdef CLS_LIGHT
/* Runs cls-all in place of this process: beside this binary (the build tree), else in
 * ../libexec/cls/ (an installed tree). Returns only on failure, with the exit status. */
static int hand_over(char **argv) {
    char self[PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0) {
        fprintf(stderr, "cls: cannot run '%s': cannot find this program's own path (/proc/self/exe: %s)\n", argv[1],
                strerror(errno));
        return 3;
    }
    self[n] = 0;
    char *slash = strrchr(self, '/');
    if (slash) *slash = 0;
    static const char *const where[] = {"%s/cls-all", "%s/../libexec/cls/cls-all"};
    char path[2][PATH_MAX + 32];
    for (int i = 0; i < 2; i++) {
        snprintf(path[i], sizeof path[i], where[i], self);
        if (access(path[i], X_OK) == 0) {
            execv(path[i], argv); /* argv[0] stays what the user typed */
            fprintf(stderr, "cls: cannot run '%s': %s: %s\n", argv[1], path[i], strerror(errno));
            return 3;
        }
    }
    fprintf(stderr, "cls: cannot run '%s': the program that runs it, cls-all, is in neither %s nor %s — "
                    "build or install cls again\n", argv[1], path[0], path[1]);
    return 3;
}
#endif

#ifndef CLS_LIGHT
/* Under mpirun (docs/SCALE.md): joins the other processes. Only resample and render share
 * their work; any other command is refused on several processes (each would do the whole job).
 * Processes other than rank 0 send stdout (text and JSON) to /dev/null. -1 to go on, else the
 * exit status. */
static int join_cluster(int *argc, char ***argv, const char *name, int help) {
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 3;
    cls_cluster *cl = NULL;
    cls_status st = cls_cluster_join(&cl, ctx, argc, argv);
    if (st) {
        fprintf(stderr, "cls: %s\n", cls_ctx_message(ctx));
        cls_ctx_free(ctx);
        return cls_status_exit_code(st);
    }
    cls_ctx_free(ctx);
    cli_cluster = cl;
    cli_rank = cls_cluster_rank(cl);
    cli_ranks = cls_cluster_size(cl);
    if (cli_ranks > 1 && !help && strcmp(name, "resample") != 0 && strcmp(name, "render") != 0) {
        if (cli_rank == 0)
            fprintf(stderr, "cls %s: runs as one process; under mpirun only resample and render share their work "
                    "(docs/SCALE.md) — run it without mpirun\n", name);
        cls_cluster_leave(cl, 2);
        cli_cluster = NULL;
        return 2;
    }
    if (cli_rank > 0) {
        int null = open("/dev/null", O_WRONLY);
        if (null < 0 || dup2(null, 1) < 0) {
            fprintf(stderr, "cls: process %d: cannot set stdout aside (%s)\n", cli_rank, strerror(errno));
            cls_cluster_leave(cl, 3);
            cli_cluster = NULL;
            return 3;
        }
        close(null);
        cli_json_stream = NULL; /* the --json line goes to the /dev/null stdout too */
    }
    return -1;
}
#endif

/* The command named `name`, or NULL. */
static const cli_command *find_command(const char *name) {
    for (size_t i = 0; i < sizeof commands / sizeof *commands; i++)
        if (!strcmp(name, commands[i].name)) return &commands[i];
    return NULL;
}

int main(int argc, char **argv) {
    if (argc < 2) { usage(stderr); return 2; }
    /* `cls help CMD` is `cls CMD --help` */
    char *help_argv[4];
    if (!strcmp(argv[1], "help") && argc >= 3) {
        if (argc > 3) { fprintf(stderr, "cls: help takes one command — see 'cls --help'\n"); return 2; }
        help_argv[0] = argv[0];
        help_argv[1] = argv[2];
        help_argv[2] = "--help";
        help_argv[3] = NULL;
        argv = help_argv;
        argc = 3;
    }
    if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h") || !strcmp(argv[1], "help")) { usage(stdout); return 0; }
    if (!strcmp(argv[1], "--version")) {
#ifdef CLS_WITH_MPI
        printf("cls %s (with MPI: mpirun -np N cls resample | render SCENE, docs/SCALE.md)\n", CLS_VERSION_STRING);
#else
        printf("cls %s\n", CLS_VERSION_STRING);
#endif
        return 0;
    }
    char *line = join_args(argc, argv);
    if (line) cli_command_line = line;
    const cli_command *cmd = find_command(argv[1]);
    if (!cmd) {
        const char *names[sizeof commands / sizeof *commands];
        for (size_t i = 0; i < sizeof commands / sizeof *commands; i++) names[i] = commands[i].name;
        const char *near = cli_nearest(argv[1], names, sizeof commands / sizeof *commands);
        if (near) fprintf(stderr, "cls: unknown command '%s' — did you mean '%s'? See 'cls --help'\n", argv[1], near);
        else fprintf(stderr, "cls: unknown command '%s' — see 'cls --help'\n", argv[1]);
        free(line);
        return 2;
    }
#ifdef CLS_LIGHT
    if (!cmd->run) {
        free(line);
        return hand_over(argv); /* with every argument, --allow-outside too */
    }
#endif
    /* the global options, wherever they stand after the subcommand (not after "--") */
    int kept = 2, rest = 0, help = 0;
    for (int i = 2; i < argc; i++) {
        if (!rest && !strcmp(argv[i], "--")) rest = 1;
        if (!rest && (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h"))) help = 1;
        if (!rest && !strcmp(argv[i], "--allow-outside")) cli_allow_outside = 1;
        else if (!rest && !strcmp(argv[i], "--quiet")) cli_quiet = 1;
        else argv[kept++] = argv[i];
    }
    argc = kept;
    argv[argc] = NULL;
    /* --quiet (docs/CLI.md): the text report goes nowhere, the --json line still to stdout */
    if (cli_quiet && !help) {
        int keep = dup(1), null = open("/dev/null", O_WRONLY);
        FILE *js = keep >= 0 ? fdopen(keep, "w") : NULL;
        if (!js || null < 0 || dup2(null, 1) < 0) {
            fprintf(stderr, "cls: --quiet: cannot set stdout aside (%s)\n", strerror(errno));
            free(line);
            return 3;
        }
        close(null);
        cli_json_stream = js;
    }
#ifdef CLS_LIGHT
    /* under mpirun with several processes (docs/SCALE.md): the light commands run as one */
    const char *nproc = getenv("OMPI_COMM_WORLD_SIZE") ? getenv("OMPI_COMM_WORLD_SIZE") : getenv("PMI_SIZE");
    if (nproc && atoi(nproc) > 1 && !help) {
        const char *rank = getenv("OMPI_COMM_WORLD_RANK") ? getenv("OMPI_COMM_WORLD_RANK") : getenv("PMI_RANK");
        if (!rank || atoi(rank) == 0)
            fprintf(stderr, "cls %s: runs as one process; under mpirun only resample and render share their work "
                    "(docs/SCALE.md) — run it without mpirun\n", cmd->name);
        free(line);
        return 2;
    }
#else
    int jrc = join_cluster(&argc, &argv, cmd->name, help);
    if (jrc >= 0) {
        free(line);
        return jrc;
    }
#endif
    int rc = cmd->run(argc - 1, argv + 1);
    free(line);
#ifndef CLS_LIGHT
    cls_cluster_leave(cli_cluster, rc);
    cli_cluster = NULL;
#endif
    return rc;
}
