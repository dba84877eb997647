/* cls export: a canned light source (or a far-field file) to IES, EULUMDAT, TM-25, pbrt-v4. */
#include "cli.h"

#include <libgen.h>
#include <stdlib.h>
#include <string.h>

static void export_help(FILE *f) {
    fprintf(f, "usage: cls export INPUT --to ies,ldt,tm25,pbrt -o OUT [--rays N] [--seed S]\n"
               "                  [--step DC,DG] [--pbrt-res R] [--pbrt-near-res Q]\n\n"
               "INPUT: a canned light source (.cls.exr) or an IES / EULUMDAT file.\n"
               "  ies   IES LM-63-2019 of the far-field intensity (from a .cls.exr: type C, C 0..360,\n"
               "        gamma 0..180 in steps DC, DG, default 2.5,0.5 deg; absolute photometry)\n"
               "  ldt   EULUMDAT of the same table\n"
               "  tm25  a TM-25 ray file of N rays (default 1e6) sampled from the light field by\n"
               "        importance sampling of its reconstruction (each ray flux/N); from a far-field\n"
               "        file, rays of its luminous opening\n"
               "  pbrt  OUT.pbrt + OUT-goniometric.exr: a pbrt-v4 goniometric light (equal-area image,\n"
               "        R x R, default 256) whose 4 pi x mean(image) is the flux; from a .cls.exr also\n"
               "        OUT-nearfield.pbrt + OUT-nearfield/: one projection light per uv sample, Q x Q\n"
               "        RGB images (default 256; pbrt looks them up nearest-pixel)\n"
               "With one format and OUT ending in its extension, OUT is the file; otherwise OUT is a\n"
               "prefix and each format appends .ies, .ldt, .tm25ray, .pbrt.\n");
}

static void draw_lf(const void *user, uint64_t seed, uint64_t stream, uint64_t first, size_t cnt, uint64_t n_total,
                    cls_ray *out) {
    (void)stream; /* the sampler keys its streams by ray index */
    cls_lf_sampler_draw((const cls_lf_sampler *)user, seed, first, cnt, n_total, out);
}
static void draw_ff(const void *user, uint64_t seed, uint64_t stream, uint64_t first, size_t cnt, uint64_t n_total,
                    cls_ray *out) {
    (void)first;
    cls_ff_sampler_draw((const cls_ff_sampler *)user, seed, stream, cnt, n_total, out);
}

static void out_name(char *buf, size_t cap, const char *out, const char *ext, int single) {
    if (single && cli_has_suffix(out, ext)) snprintf(buf, cap, "%s", out);
    else snprintf(buf, cap, "%s%s", out, ext);
}

int cmd_export(int argc, char **argv) {
    const char *in = NULL, *to = NULL, *out = NULL;
    long rays = 1000000, seed = 1, pres = 256, nres = 256;
    double dc = 2.5, dg = 0.5;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) { export_help(stdout); return 0; }
        else if (!strcmp(a, "--to") && i + 1 < argc) to = argv[++i];
        else if (!strcmp(a, "-o") && i + 1 < argc) out = argv[++i];
        else if (!strcmp(a, "--rays") && i + 1 < argc) {
            if (!cli_parse_int(argv[++i], 1, 2000000000L, &rays)) return cli_usage_error("export", "--rays wants 1..2e9, not '%s'", argv[i]);
        } else if (!strcmp(a, "--seed") && i + 1 < argc) {
            if (!cli_parse_int(argv[++i], 0, 0x7fffffffL, &seed)) return cli_usage_error("export", "--seed wants a non-negative integer");
        } else if (!strcmp(a, "--pbrt-res") && i + 1 < argc) {
            if (!cli_parse_int(argv[++i], 2, 8192, &pres)) return cli_usage_error("export", "--pbrt-res wants 2..8192");
        } else if (!strcmp(a, "--pbrt-near-res") && i + 1 < argc) {
            if (!cli_parse_int(argv[++i], 2, 4096, &nres)) return cli_usage_error("export", "--pbrt-near-res wants 2..4096");
        } else if (!strcmp(a, "--step") && i + 1 < argc) {
            const char *v = argv[++i];
            char *comma = strchr(v, ',');
            if (!comma) return cli_usage_error("export", "--step wants DC,DG in degrees");
            char c1[64];
            snprintf(c1, sizeof c1, "%.*s", (int)(comma - v), v);
            if (!cli_parse_double(c1, &dc) || !cli_parse_double(comma + 1, &dg))
                return cli_usage_error("export", "--step wants DC,DG in degrees, not '%s'", v);
        } else if (a[0] == '-') return cli_usage_error("export", "unknown option '%s'", a);
        else if (!in) in = a;
        else return cli_usage_error("export", "one input only ('%s' is extra)", a);
    }
    if (!in || !to || !out) return cli_usage_error("export", "needs INPUT, --to FORMATS and -o OUT");
    int want[4] = {0, 0, 0, 0}, nwant = 0;
    static const char *const names[4] = {"ies", "ldt", "tm25", "pbrt"};
    static const char *const exts[4] = {".ies", ".ldt", ".tm25ray", ".pbrt"};
    char list[256];
    snprintf(list, sizeof list, "%s", to);
    for (char *save = NULL, *tok = strtok_r(list, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
        int k = -1;
        for (int j = 0; j < 4; j++) if (!strcmp(tok, names[j])) k = j;
        if (k < 0) return cli_usage_error("export", "unknown format '%s' (known: ies, ldt, tm25, pbrt)", tok);
        if (!want[k]) nwant++;
        want[k] = 1;
    }
    cls_ctx *ctx;
    if (cls_ctx_create(&ctx)) return 3;
    cli_source src;
    cls_status st = cli_source_open(&src, ctx, in);
    if (!st && src.kind != SRC_CLS && src.kind != SRC_FARFIELD)
        st = cls_error(ctx, CLS_ERR_INPUT, in, 0, "export takes a .cls.exr or an IES / EULUMDAT file");
    cls_farfield *ff = NULL;
    int own_ff = 0;
    if (!st && (want[0] || want[1] || want[3])) {
        if (src.kind == SRC_FARFIELD) ff = src.ff;
        else if (!(st = cls_farfield_from_lightfield(&ff, ctx, src.lf, dc, dg))) own_ff = 1;
    }
    char *copy = strdup(in);
    const char *base = copy ? basename(copy) : in;
    char path[4096];
    json_object *written = json_object_new_array();
    for (int k = 0; k < 4 && !st; k++) {
        if (!want[k]) continue;
        out_name(path, sizeof path, out, exts[k], nwant == 1);
        if (cli_same_file(in, path)) { st = cls_error(ctx, CLS_ERR_USAGE, path, 0, "the output is the input — choose another name"); break; }
        if (k == 0) st = cls_export_ies(ctx, path, ff);
        else if (k == 1) st = cls_export_ldt(ctx, path, ff);
        else if (k == 2) {
            cls_tm25_write_info info = {.quantity = src.quantity, .creation_method = 0, .name = base,
                                        .manufacturer = "cls export", .creator = "cls " CLS_VERSION_STRING,
                                        .additional_info = src.kind == SRC_CLS ? "importance-sampled from a canned light source"
                                                                               : "uniform luminous opening of a far-field file"};
            if (src.kind == SRC_CLS) {
                cls_lf_sampler *smp = NULL;
                st = cls_lf_sampler_create(&smp, ctx, src.lf);
                if (!st) st = cli_write_rays(ctx, path, &info, (uint64_t)rays, (uint64_t)seed, draw_lf, smp);
                cls_lf_sampler_free(smp);
            } else {
                cls_ff_sampler *smp = NULL;
                st = cls_ff_sampler_create(&smp, ctx, src.ff);
                if (!st) st = cli_write_rays(ctx, path, &info, (uint64_t)rays, (uint64_t)seed, draw_ff, smp);
                cls_ff_sampler_free(smp);
            }
        } else {
            char prefix[4096];
            snprintf(prefix, sizeof prefix, "%s", path);
            prefix[strlen(prefix) - strlen(".pbrt")] = 0;
            st = cls_export_pbrt_goniometric(ctx, prefix, ff, (int)pres, base);
            if (!st && src.kind == SRC_CLS) {
                st = cls_export_pbrt_nearfield(ctx, prefix, src.lf, (int)nres, base);
                if (!st) {
                    char nf[4200];
                    snprintf(nf, sizeof nf, "%s-nearfield.pbrt", prefix);
                    json_object_array_add(written, json_object_new_string(nf));
                }
            }
        }
        if (!st) {
            json_object_array_add(written, json_object_new_string(path));
            fprintf(stderr, "cls: wrote %s\n", path);
        }
    }
    free(copy);
    int rc = st ? cli_fail(ctx, st) : 0;
    if (!st) {
        cli_print_warnings(ctx);
        json_object *o = json_object_new_object();
        json_object_object_add(o, "written", written);
        if (ff) json_object_object_add(o, "farfield_flux_lm", cli_json_num(cls_farfield_flux(ff)));
        if (src.kind == SRC_CLS) {
            cls_lf_prepare(src.lf, ctx);
            json_object_object_add(o, "flux", cli_json_num(cls_lf_flux(src.lf)));
        }
        cli_print_json(o);
    } else json_object_put(written);
    if (own_ff) cls_farfield_free(ff);
    cli_source_close(&src);
    cls_ctx_free(ctx);
    return rc;
}
