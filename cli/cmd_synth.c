/* cls synth rays: a TM-25 ray file sampled from a synthetic lamp. */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

static void synth_help(FILE *f) {
    fprintf(f, "usage: cls synth rays LAMP -n N [--seed S] -o F.tm25ray [--json]\n"
               "       cls synth camera LAMP -o SETDIR [...]   (cls synth camera --help)\n\n"
               "Samples N rays of equal flux from the synthetic lamp LAMP (see 'cls lamps') and\n"
               "writes them as an IES TM-25-13 ray file (positions in mm, luminous flux per ray).\n"
               "The same N and seed give the same file. Default seed 1. -o a folder (or a name\n"
               "ending in '/'): FOLDER/LAMP.tm25ray.\n");
}

int cmd_synth(int argc, char **argv) {
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) { synth_help(argc < 2 ? stderr : stdout); return argc < 2 ? 2 : 0; }
    if (strcmp(argv[1], "rays") != 0) {
        if (!strcmp(argv[1], "camera")) return cli_synth_camera(argc - 1, argv + 1);
        return cli_usage_error("synth", "unknown kind '%s' (known: rays, camera)", argv[1]);
    }
    const char *lamp_name = NULL, *out = NULL;
    long n = -1, seed = 1;
    int json = 0;
    enum { O_HELP, O_N, O_SEED, O_OUT, O_JSON };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0}, [O_N] = {NULL, 'n', 1}, [O_SEED] = {"seed", 0, 1},
                                   [O_OUT] = {NULL, 'o', 1},    [O_JSON] = {"json", 0, 0}, {NULL, 0, 0}};
    cli_args a;
    int rc = cli_args_init(&a, "synth", opts, argc - 1, argv + 1);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&a)) != CLI_ARGS_END;) {
        const char *v = a.value;
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_HELP) { synth_help(stdout); cli_args_free(&a); return 0; }
        else if (o == O_N) {
            if (!cli_parse_int(v, 1, 2000000000L, &n)) rc = cli_usage_error("synth", "-n wants a ray count 1..2e9, not '%s'", v);
        } else if (o == O_SEED) {
            if (!cli_parse_int(v, 0, 0x7fffffffL, &seed)) rc = cli_usage_error("synth", "--seed wants a non-negative integer, not '%s'", v);
        } else if (o == O_OUT) out = v;
        else if (o == O_JSON) json = 1;
    }
    if (!rc && a.npos > 1) rc = cli_usage_error("synth", "one lamp only ('%s' is extra)", a.pos[1]);
    if (!rc && a.npos == 1) lamp_name = a.pos[0];
    cli_args_free(&a);
    if (rc) return rc;
    if (!lamp_name || n < 0 || !out) return cli_usage_error("synth", "needs LAMP, -n N and -o F.tm25ray");
    if (!strncmp(lamp_name, "lamp:", 5)) lamp_name += 5;
    char outbuf[4096];
    if ((rc = cli_output_file("synth", out, lamp_name, ".tm25ray", (const char *const[]){".tm25ray", NULL}, outbuf,
                              sizeof outbuf)))
        return rc;
    out = outbuf;
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_lamp *lamp = NULL;
    cls_status st = cls_lamp_create(&lamp, ctx, lamp_name);
    if (!st) st = cls_lamp_write_rays(ctx, out, lamp, (uint64_t)n, (uint64_t)seed, cli_progress, "rays");
    if (st) rc = cli_fail(ctx, st);
    else if (json) {
        json_object *o = json_object_new_object();
        json_object_object_add(o, "lamp", json_object_new_string(lamp_name));
        json_object_object_add(o, "rays", json_object_new_int64(n));
        json_object_object_add(o, "seed", json_object_new_int64(seed));
        cli_json_add_unit(o, "flux", cls_quantity_flux_unit(cls_lamp_quantity(lamp)), cls_lamp_flux(lamp));
        json_object_object_add(o, "output", json_object_new_string(out));
        cli_print_json(o);
    } else printf("wrote %ld rays of %s (%.6g %s) to %s\n", n, lamp_name, cls_lamp_flux(lamp),
                  cls_quantity_flux_unit(cls_lamp_quantity(lamp)), out);
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return rc;
}
