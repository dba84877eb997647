/* cls plot: polar and Cartesian candela diagrams, isolux pictures. */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

static void plot_help(FILE *f) {
    fprintf(f, "usage: cls plot polar FILE [--units cd|cd/klm] -o OUT.{png,svg} [--json]\n"
               "       cls plot cartesian FILE [--units cd|cd/klm] -o OUT.{png,svg} [--json]\n"
               "       cls plot isolux SOURCE --plane z=D [--size S] [--res N] -o OUT.{png,svg} [--json]\n\n"
               "polar: the candela diagram in the C0-C180 and C90-C270 planes (0 deg at nadir);\n"
               "cartesian: intensity against the vertical angle in the main planes; FILE is an IES or\n"
               "EULUMDAT file or a .cls.exr (its far field). --units: absolute candela (default) or\n"
               "cd/klm, per 1000 lm of the rated lamp flux (of the luminaire's flux when the\n"
               "photometry is absolute). isolux: illuminance on the receiver plane z = D with\n"
               "iso-lux contours (SOURCE as for 'cls render'), in plan view: seen from above the\n"
               "luminaire looking along the light, C0 (+x) right and C90 (-y) up. See docs/PLOTS.md.\n"
               "Prints what it wrote; --json: {plot, input, output, units} (isolux: z_m, size_m, res,\n"
               "illuminance_max_lx).\n");
}

int cmd_plot(int argc, char **argv) {
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) { plot_help(argc < 2 ? stderr : stdout); return argc < 2 ? 2 : 0; }
    const char *kind = argv[1], *in = NULL, *out = NULL;
    double z = NAN, size = NAN;
    long res = 128;
    int k = !strcmp(kind, "polar") ? 0 : !strcmp(kind, "cartesian") ? 1 : !strcmp(kind, "isolux") ? 2 : -1;
    if (k < 0) {
        static const char *const kinds[] = {"polar", "cartesian", "isolux"};
        const char *near = cli_nearest(kind, kinds, 3);
        if (near) return cli_usage_error("plot", "unknown plot '%s' — did you mean '%s'?", kind, near);
        return cli_usage_error("plot", "unknown plot '%s' (polar, cartesian, isolux)", kind);
    }
    cls_plot_units units = CLS_PLOT_CD;
    int json = 0;
    enum { O_HELP, O_OUT, O_UNITS, O_JSON, O_PLANE, O_SIZE, O_RES };
    static const cli_opt all[] = {[O_HELP] = {"help", 'h', 0}, [O_OUT] = {NULL, 'o', 1}, [O_UNITS] = {"units", 0, 1},
                                  [O_JSON] = {"json", 0, 0},   [O_PLANE] = {"plane", 0, 1}, [O_SIZE] = {"size", 0, 1},
                                  [O_RES] = {"res", 0, 1},     {NULL, 0, 0}};
    static const cli_opt diagram[] = {[O_HELP] = {"help", 'h', 0}, [O_OUT] = {NULL, 'o', 1}, [O_UNITS] = {"units", 0, 1},
                                      [O_JSON] = {"json", 0, 0},   {NULL, 0, 0}};
    cli_args args;
    int rc = cli_args_init(&args, "plot", k == 2 ? all : diagram, argc - 1, argv + 1);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&args)) != CLI_ARGS_END;) {
        const char *v = args.value;
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_HELP) { plot_help(stdout); cli_args_free(&args); return 0; }
        else if (o == O_OUT) out = v;
        else if (o == O_JSON) json = 1;
        else if (o == O_UNITS) {
            if (k == 2) rc = cli_usage_error("plot", "--units is for the polar and cartesian diagrams (isolux is in lx)");
            else if (!strcmp(v, "cd")) units = CLS_PLOT_CD;
            else if (!strcmp(v, "cd/klm")) units = CLS_PLOT_CD_PER_KLM;
            else rc = cli_usage_error("plot", "--units wants cd or cd/klm, not '%s'", v);
        }
        else if (o == O_PLANE) {
            if (strncmp(v, "z=", 2) || !cli_parse_length(v + 2, &z) || !(z > 0))
                rc = cli_usage_error("plot", "--plane wants z=D with D > 0, not '%s'", v);
        } else if (o == O_SIZE) {
            if (!cli_parse_length(v, &size) || !(size > 0)) rc = cli_usage_error("plot", "--size wants a positive length");
        } else if (o == O_RES) {
            if (!cli_parse_int(v, 4, 4096, &res)) rc = cli_usage_error("plot", "--res wants 4..4096");
        }
    }
    if (!rc && args.npos > 1) rc = cli_usage_error("plot", "one input only ('%s' is extra)", args.pos[1]);
    if (!rc && args.npos == 1) in = args.pos[0];
    cli_args_free(&args);
    if (rc) return rc;
    if (!in || !out || (k == 2 && !isfinite(z))) return cli_usage_error("plot", "needs FILE and -o OUT%s", k == 2 ? " and --plane z=D" : "");
    if (!cli_has_suffix(out, ".png") && !cli_has_suffix(out, ".svg")) return cli_usage_error("plot", "OUT must end in .png or .svg");
    if (cli_same_file(in, out)) return cli_usage_error("plot", "the output '%s' is the input — choose another name", out);
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_source s;
    cls_status st = cls_source_open(&s, ctx, in);
    char title[512];
    const char *slash = strrchr(in, '/');
    snprintf(title, sizeof title, "%s", slash ? slash + 1 : in);
    if (!st && k < 2) {
        cls_farfield *ff = NULL;
        int own = 0;
        if (s.kind == CLS_SRC_FARFIELD) ff = s.ff;
        else if (s.kind == CLS_SRC_CANNED) { st = cls_farfield_from_lightfield(&ff, ctx, s.lf, 2.5, 1); own = !st; }
        else st = cls_error(ctx, CLS_ERR_INPUT, in, 0, "a candela diagram needs an IES / EULUMDAT file or a .cls.exr");
        if (!st) st = k == 0 ? cls_plot_polar(ctx, out, ff, title, units) : cls_plot_cartesian(ctx, out, ff, title, units);
        if (own) cls_farfield_free(ff);
    }
    cls_receiver pl = {z, size, (int)res, cls_receiver_default_sub((int)res)};
    double emax = NAN;
    const char *eunit = s.quantity == CLS_RADIANCE ? "W/m^2" : "lx";
    if (!st && k == 2) {
        if (!isfinite(size)) pl.size_m = cls_receiver_default_size(s.box, z);
        double *E = malloc((size_t)res * res * sizeof(double));
        if (!E) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
        if (!st) st = cls_source_receiver(&s, ctx, &pl, E, NULL, NULL);
        cls_plane_grid g = {pl.n, pl.size_m, pl.z_m, E, eunit};
        if (!st) st = cls_plot_isolux(ctx, out, &g, title);
        if (!st) {
            emax = 0;
            for (size_t c = 0; c < (size_t)res * res; c++) if (E[c] > emax) emax = E[c];
        }
        free(E);
    }
    rc = st ? cli_fail(ctx, st) : 0;
    if (!st) {
        cli_print_warnings(ctx);
        if (json) {
            json_object *o = json_object_new_object();
            json_object_object_add(o, "plot", json_object_new_string(kind));
            json_object_object_add(o, "input", json_object_new_string(in));
            json_object_object_add(o, "output", json_object_new_string(out));
            if (k < 2) json_object_object_add(o, "units", json_object_new_string(units == CLS_PLOT_CD ? "cd" : "cd/klm"));
            else {
                json_object_object_add(o, "z_m", cli_json_num(pl.z_m));
                json_object_object_add(o, "size_m", cli_json_num(pl.size_m));
                json_object_object_add(o, "res", json_object_new_int(pl.n));
                cli_json_add_unit(o, s.quantity == CLS_RADIANCE ? "irradiance_max" : "illuminance_max", eunit, emax);
            }
            cli_print_json(o);
        } else if (k < 2)
            printf("%s: %s diagram in %s -> %s\n", in, kind, units == CLS_PLOT_CD ? "cd" : "cd/klm", out);
        else
            printf("%s: isolux on z = %g m, %g m square, %d x %d cells, max %.6g %s -> %s\n", in, pl.z_m, pl.size_m, pl.n, pl.n,
                   emax, eunit, out);
    }
    cls_source_close(&s);
    cls_ctx_free(ctx);
    return rc;
}
