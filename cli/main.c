/* The cls command: a table of subcommands (one file each in cli/). */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

static const cli_command commands[] = {
    {"demo", "the main job on the embedded default lamp, end to end", cmd_demo},
    {"lamps", "list the built-in synthetic lamps", cmd_lamps},
    {"synth", "synthesise measurements (synth rays | synth camera)", cmd_synth},
    {"calibrate", "camera, goniometer and photometric calibration of a measurement set", cmd_calibrate},
    {"resample", "rays or a calibrated measurement set -> canned light source (.cls.exr)", cmd_resample},
    {"info", "header, counts, flux and extents of any supported file", cmd_info},
    {"render", "illuminance on a receiver plane, or an image of a scene (CPU or --gl)", cmd_render},
    {"verify", "errors of a canned light source against a lamp or rays", cmd_verify},
    {"validate", "check an IES or EULUMDAT file: errors and warnings with codes and lines", cmd_validate},
    {"export", "canned light source -> IES, EULUMDAT, TM-25, pbrt-v4; IES <-> EULUMDAT", cmd_export},
    {"plot", "polar and Cartesian candela diagrams, isolux pictures (PNG, SVG)", cmd_plot},
    {"compare", "relative L2 difference of two images over their lit pixels", cmd_compare},
};

static void usage(FILE *f) {
    fprintf(f, "usage: cls <command> [options]   (cls <command> --help for each)\n\n"
               "cls %s turns lamps into canned light sources: the 4D two-plane light field of\n"
               "Heidrich et al., \"Canned Lightsources\" (1998), stored as a multi-part OpenEXR file.\n\n"
               "commands:\n", CLS_VERSION_STRING);
    for (size_t i = 0; i < sizeof commands / sizeof *commands; i++)
        fprintf(f, "  %-10s %s\n", commands[i].name, commands[i].summary);
    fprintf(f, "\nExit status: 0 ok, 1 bad input, 2 usage, 3 internal error.\n"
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

int main(int argc, char **argv) {
    if (argc < 2) { usage(stderr); return 2; }
    if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h") || !strcmp(argv[1], "help")) { usage(stdout); return 0; }
    if (!strcmp(argv[1], "--version")) { printf("cls %s\n", CLS_VERSION_STRING); return 0; }
    char *line = join_args(argc, argv);
    if (line) cli_command_line = line;
    int rc = -1;
    for (size_t i = 0; i < sizeof commands / sizeof *commands; i++)
        if (!strcmp(argv[1], commands[i].name)) { rc = commands[i].run(argc - 1, argv + 1); break; }
    if (rc < 0) {
        fprintf(stderr, "cls: unknown command '%s' — see 'cls --help'\n", argv[1]);
        rc = 2;
    }
    free(line);
    return rc;
}
