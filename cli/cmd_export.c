/* cls export: a canned light source (or a far-field file) to IES, EULUMDAT, TM-25, pbrt-v4. */
#include "cli.h"

#include <errno.h>
#include <libgen.h>
#include <sys/stat.h>
#include <stdlib.h>
#include <string.h>

static void export_help(FILE *f) {
    fprintf(f, "usage: cls export INPUT... --to ies,ldt,tm25,pbrt -o OUT [--rays N] [--seed S]\n"
               "                  [--step DC,DG] [--ies-version 2019|2002] [--pbrt-res R] [--pbrt-near-res Q]\n"
               "                  [--json]\n\n"
               "INPUT: a canned light source (.cls.exr) or an IES / EULUMDAT file; or several, or a\n"
               "folder (its .cls.exr, .ies and .ldt files, to any depth, in path order).\n"
               "  ies   IES LM-63-2019 of the far-field intensity (from a .cls.exr: type C, C 0..360,\n"
               "        gamma 0..180 in steps DC, DG, default 2.5,0.5 deg; absolute photometry);\n"
               "        --ies-version 2002 writes LM-63-2002 for readers that know no 2019 files\n"
               "  ldt   EULUMDAT of the same table\n"
               "  tm25  a TM-25 ray file of N rays (default 1e6) sampled from the light field by\n"
               "        importance sampling of its reconstruction (each ray flux/N); from a far-field\n"
               "        file, rays of its luminous opening\n"
               "  pbrt  OUT.pbrt + OUT-goniometric.exr: a pbrt-v4 goniometric light (equal-area image,\n"
               "        R x R, default 256) whose 4 pi x mean(image) is the flux; from a .cls.exr also\n"
               "        OUT-nearfield.pbrt + OUT-nearfield/: one projection light per uv sample, Q x Q\n"
               "        RGB images (default 384: pbrt looks them up nearest-pixel, and from 384 on the\n"
               "        lights' summed far field is within 2 %% of the canned source's)\n"
               "One input: with one format and OUT ending in its extension, OUT is the file; with\n"
               "several, OUT ending in one of theirs stands for its name without it; otherwise OUT is\n"
               "a prefix and each format appends .ies, .ldt, .tm25ray, .pbrt. OUT ending in '/' or\n"
               "naming a folder: FOLDER/NAME.EXT (created if absent). OUT ending in the extension of\n"
               "a format not asked for (x.ldt with --to ies) is refused.\n"
               "Several inputs or a folder: OUT is a folder (created if absent), and each input's\n"
               "outputs are OUT/NAME.EXT, NAME its file name without .cls.exr, .ies or .ldt. Every\n"
               "input is exported even after one fails; the exit status is the worst.\n"
               "Prints each input's flux and the files it wrote (every one: OUT-goniometric.exr and\n"
               "OUT-nearfield/ too). --json: one JSON line an input, {input, written: [...],\n"
               "farfield_flux_lm, flux_lm}, or for a failed one of several {input, error, exit_status}.\n");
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

typedef struct export_opts {
    int want[4], nwant;
    long rays, seed, pres, nres;
    double dc, dg;
    long ies_version; /* 2019 or 2002 */
    int json;         /* --json: one JSON line an input, else text */
} export_opts;

static const char *const exts[4] = {".ies", ".ldt", ".tm25ray", ".pbrt"};

/* Commits the group when st is CLS_OK, else aborts it; an error the writer worded with the
 * temporary folder's name is reworded with the destination's. Returns the status. */
static cls_status group_finish(cls_out_group *grp, cls_ctx *ctx, cls_status st) {
    if (!st) return cls_out_group_commit(grp, ctx);
    const char *m = cls_ctx_message(ctx);
    size_t tl = strlen(grp->tmp);
    if (strncmp(m, grp->tmp, tl) == 0 && m[tl] == '/') {
        char *msg = malloc(strlen(m) + strlen(grp->dest_dir) + 2);
        if (msg) {
            sprintf(msg, "%s/%s", grp->dest_dir, m + tl + 1);
            cls_error(ctx, st, NULL, 0, "%s", msg);
            free(msg);
        }
    }
    cls_out_group_abort(grp);
    return st;
}

/* The context's warnings on stderr, a file in the temporary folder tmp named where it went. */
static void print_warnings_moved(cls_ctx *ctx, const char *tmp, const char *dest) {
    size_t tl = strlen(tmp);
    for (size_t i = 0; i < cls_ctx_warning_count(ctx); i++) {
        const char *w = cls_ctx_warning(ctx, i);
        if (tl && strncmp(w, tmp, tl) == 0 && w[tl] == '/') fprintf(stderr, "cls: warning: %s/%s\n", dest, w + tl + 1);
        else fprintf(stderr, "cls: warning: %s\n", w);
    }
}

/* Exports one input: `out` is the file (one format, named with its extension) or the prefix.
 * Prints the input's JSON line {input, written, ...} — or, when it fails and is one of many,
 * {input, error, exit_status}; returns the exit status. */
static int export_one(const char *in, const char *out, const export_opts *eo, int many) {
    const int *want = eo->want;
    const int nwant = eo->nwant;
    const long rays = eo->rays, seed = eo->seed, pres = eo->pres, nres = eo->nres;
    const double dc = eo->dc, dg = eo->dg;
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_source src;
    cls_status st = cls_source_open(&src, ctx, in);
    if (!st && src.kind != CLS_SRC_CANNED && src.kind != CLS_SRC_FARFIELD)
        st = cls_error(ctx, CLS_ERR_INPUT, in, 0, "export takes a .cls.exr or an IES / EULUMDAT file");
    cls_farfield *ff = NULL;
    int own_ff = 0;
    if (!st && (want[0] || want[1] || want[3])) {
        if (src.kind == CLS_SRC_FARFIELD) ff = src.ff;
        else if (!(st = cls_farfield_from_lightfield(&ff, ctx, src.lf, dc, dg))) own_ff = 1;
    }
    char *copy = strdup(in);
    const char *base = copy ? basename(copy) : in;
    char path[4096], final[4096];
    json_object *written = json_object_new_array();
    /* Every file of the export is made in a temporary folder beside OUT and moved into place
     * together at the end (a pbrt export is 20-odd files): all of them, or none. */
    cls_out_group grp = {0};
    for (int k = 0; k < 4 && !st; k++) {
        if (!want[k]) continue;
        out_name(final, sizeof final, out, exts[k], nwant == 1);
        if (cli_same_file(in, final)) { st = cls_error(ctx, CLS_ERR_USAGE, final, 0, "the output is the input — choose another name"); break; }
        if ((st = cls_check_output(ctx, final))) break;
    }
    if (!st) st = cls_out_group_open(&grp, ctx, out);
    for (int k = 0; k < 4 && !st; k++) {
        if (!want[k]) continue;
        out_name(final, sizeof final, out, exts[k], nwant == 1);
        out_name(path, sizeof path, grp.prefix, exts[k], nwant == 1);
        if (k == 0) st = cls_export_ies_version(ctx, path, ff, (int)eo->ies_version);
        else if (k == 1) st = cls_export_ldt(ctx, path, ff);
        else if (k == 2) {
            cls_tm25_write_info info = {.quantity = src.quantity, .creation_method = 0, .name = base,
                                        .manufacturer = "cls export", .creator = "cls " CLS_VERSION_STRING,
                                        .additional_info = src.kind == CLS_SRC_CANNED ? "importance-sampled from a canned light source"
                                                                               : "uniform luminous opening of a far-field file"};
            if (src.kind == CLS_SRC_CANNED) {
                cls_lf_sampler *smp = NULL;
                st = cls_lf_sampler_create(&smp, ctx, src.lf);
                if (!st) st = cls_rays_write(ctx, path, &info, (uint64_t)rays, (uint64_t)seed, draw_lf, smp, cli_progress, "rays");
                cls_lf_sampler_free(smp);
            } else {
                cls_ff_sampler *smp = NULL;
                st = cls_ff_sampler_create(&smp, ctx, src.ff);
                if (!st) st = cls_rays_write(ctx, path, &info, (uint64_t)rays, (uint64_t)seed, draw_ff, smp, cli_progress, "rays");
                cls_ff_sampler_free(smp);
            }
        } else {
            char prefix[4096];
            snprintf(prefix, sizeof prefix, "%s", path);
            prefix[strlen(prefix) - strlen(".pbrt")] = 0;
            st = cls_export_pbrt_goniometric(ctx, prefix, ff, (int)pres, base);
            if (!st && src.kind == CLS_SRC_CANNED) {
                st = cls_export_pbrt_nearfield(ctx, prefix, src.lf, (int)nres, base);
                if (!st) {
                    char nf[4200];
                    snprintf(nf, sizeof nf, "%.*s-nearfield.pbrt", (int)(strlen(final) - strlen(".pbrt")), final);
                    json_object_array_add(written, json_object_new_string(nf));
                }
            }
        }
        if (!st) json_object_array_add(written, json_object_new_string(final));
        if (!st && k == 3) { /* the pbrt scene's own files */
            size_t stem = strlen(final) - strlen(".pbrt");
            char more[4200];
            snprintf(more, sizeof more, "%.*s-goniometric.exr", (int)stem, final);
            json_object_array_add(written, json_object_new_string(more));
            if (src.kind == CLS_SRC_CANNED) {
                snprintf(more, sizeof more, "%.*s-nearfield/", (int)stem, final);
                json_object_array_add(written, json_object_new_string(more));
            }
        }
    }
    char tmp_dir[4096] = "", dest_dir[4096] = "";
    if (grp.tmp) {
        snprintf(tmp_dir, sizeof tmp_dir, "%s", grp.tmp);
        snprintf(dest_dir, sizeof dest_dir, "%s", grp.dest_dir);
        st = group_finish(&grp, ctx, st);
    }
    free(copy);
    int rc = st ? cli_fail(ctx, st) : 0;
    if (st) {
        json_object_put(written);
        if (many && eo->json) {
            json_object *o = json_object_new_object();
            json_object_object_add(o, "input", json_object_new_string(in));
            json_object_object_add(o, "error", json_object_new_string(cls_ctx_message(ctx)));
            json_object_object_add(o, "exit_status", json_object_new_int(rc));
            cli_print_json(o);
        }
    } else {
        print_warnings_moved(ctx, tmp_dir, dest_dir);
        double flux = NAN;
        if (src.kind == CLS_SRC_CANNED && cls_lf_total_flux(&flux, ctx, src.lf) != CLS_OK) flux = NAN;
        if (eo->json) {
            json_object *o = json_object_new_object();
            json_object_object_add(o, "input", json_object_new_string(in));
            json_object_object_add(o, "written", written);
            if (ff) json_object_object_add(o, "farfield_flux_lm", cli_json_num(cls_farfield_flux(ff)));
            if (src.kind == CLS_SRC_CANNED) cli_json_add_unit(o, "flux", cls_quantity_flux_unit(src.quantity), flux);
            cli_print_json(o);
        } else {
            printf("%s:", in);
            if (src.kind == CLS_SRC_CANNED) printf(" flux %.6g %s", flux, cls_quantity_flux_unit(src.quantity));
            if (ff) printf("%s far-field flux %.6g lm", src.kind == CLS_SRC_CANNED ? "," : "", cls_farfield_flux(ff));
            printf("\n");
            for (size_t i = 0; i < json_object_array_length(written); i++)
                printf("  wrote %s\n", json_object_get_string(json_object_array_get_idx(written, i)));
            json_object_put(written);
        }
    }
    if (own_ff) cls_farfield_free(ff);
    cls_source_close(&src);
    cls_ctx_free(ctx);
    return rc;
}

/* Several inputs: OUT is a folder (created if absent); each input's outputs are OUT/STEM.EXT.
 * Two inputs with the same stem would write the same files: the second is refused. */
static int export_many(const cli_inputs *in, const char *out, const export_opts *eo) {
    struct stat sb;
    if (stat(out, &sb) != 0 && mkdir(out, 0777) != 0 && errno != EEXIST)
        return cli_usage_error("export", "%s: cannot create the output folder: %s", out, strerror(errno));
    if (stat(out, &sb) != 0 || !S_ISDIR(sb.st_mode))
        return cli_usage_error("export", "with several inputs or a folder, -o names a folder, and %s is not one", out);
    int rc = 0;
    char **stems = calloc(in->n, sizeof *stems);
    if (!stems) return 3;
    for (size_t i = 0; i < in->n; i++) {
        char stem[1024], prefix[4096];
        cli_stem(in->path[i], stem, sizeof stem);
        size_t j = 0;
        while (j < i && !(stems[j] && strcmp(stems[j], stem) == 0)) j++;
        fflush(stdout);
        if (j < i) {
            cli_err("%s: has the same name as %s, so its outputs would replace that one's — export it on its own",
                    in->path[i], in->path[j]);
            if (eo->json) {
                json_object *o = json_object_new_object();
                json_object_object_add(o, "input", json_object_new_string(in->path[i]));
                json_object_object_add(o, "error", json_object_new_string("same name as an earlier input"));
                json_object_object_add(o, "exit_status", json_object_new_int(2));
                cli_print_json(o);
            }
            if (rc < 2) rc = 2;
            continue;
        }
        stems[i] = strdup(stem);
        size_t ol = strlen(out);
        snprintf(prefix, sizeof prefix, "%s%s%s", out, ol && out[ol - 1] == '/' ? "" : "/", stem);
        /* the prefix form: with one format it is given its extension, as for a single input */
        char file[4200];
        if (eo->nwant == 1)
            for (int k = 0; k < 4; k++)
                if (eo->want[k]) snprintf(file, sizeof file, "%s%s", prefix, exts[k]);
        int r = export_one(in->path[i], eo->nwant == 1 ? file : prefix, eo, 1);
        if (r > rc) rc = r;
    }
    for (size_t i = 0; i < in->n; i++) free(stems[i]);
    free(stems);
    fflush(stdout);
    return rc;
}

/* One input's OUT: a folder (FOLDER/STEM), a name ending in a requested format's extension
 * (with one format the file itself; with several that name without it: `--to ies,ldt -o
 * x.ies` writes x.ies and x.ldt), or a prefix. A name ending in another format's extension is
 * refused. 0, or the exit status of the usage error printed. */
static int export_target(const char *in, const char *out, const char *to, const export_opts *eo, char *buf, size_t cap) {
    if (cli_is_folder_arg(out)) {
        struct stat sb;
        if (stat(out, &sb) != 0 && mkdir(out, 0777) != 0 && errno != EEXIST)
            return cli_usage_error("export", "%s: cannot create the output folder: %s", out, strerror(errno));
        char stem[1024];
        cli_stem(in, stem, sizeof stem);
        size_t n = strlen(out);
        snprintf(buf, cap, "%s%s%s", out, out[n - 1] == '/' ? "" : "/", stem);
        return 0;
    }
    const char *e = cli_known_ext(out);
    snprintf(buf, cap, "%s", out);
    if (!e) return 0;
    for (int k = 0; k < 4; k++)
        if (eo->want[k] && cli_has_suffix(out, exts[k])) {
            if (eo->nwant > 1) buf[strlen(buf) - strlen(exts[k])] = 0;
            return 0;
        }
    return cli_usage_error("export", "-o %s ends in %s, which is none of the formats asked for (--to %s)", out, e, to);
}

int cmd_export(int argc, char **argv) {
    static const char *const in_exts[] = {".cls.exr", ".ies", ".ldt", NULL};
    const char *to = NULL, *out = NULL;
    export_opts eo = {{0, 0, 0, 0}, 0, 1000000, 1, CLS_PBRT_RES, CLS_PBRT_NEAR_RES, 2.5, 0.5, 2019, 0};
    cli_inputs in = {0};
    int folder = 0;
    enum { O_HELP, O_TO, O_OUT, O_RAYS, O_SEED, O_PRES, O_NRES, O_STEP, O_IESV, O_JSON };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0},        [O_TO] = {"to", 0, 1},
                                   [O_OUT] = {NULL, 'o', 1},           [O_RAYS] = {"rays", 0, 1},
                                   [O_SEED] = {"seed", 0, 1},          [O_PRES] = {"pbrt-res", 0, 1},
                                   [O_NRES] = {"pbrt-near-res", 0, 1}, [O_STEP] = {"step", 0, 1},
                                   [O_IESV] = {"ies-version", 0, 1},   [O_JSON] = {"json", 0, 0},
                                   {NULL, 0, 0}};
    cli_args a;
    int rc = cli_args_init(&a, "export", opts, argc, argv);
    if (rc) return rc;
    for (int o; !rc && (o = cli_args_next(&a)) != CLI_ARGS_END;) {
        const char *v = a.value;
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_HELP) { export_help(stdout); cli_args_free(&a); return 0; }
        else if (o == O_JSON) eo.json = 1;
        else if (o == O_TO) to = v;
        else if (o == O_OUT) out = v;
        else if (o == O_RAYS) {
            if (!cli_parse_int(v, 1, 2000000000L, &eo.rays)) rc = cli_usage_error("export", "--rays wants 1..2e9, not '%s'", v);
        } else if (o == O_SEED) {
            if (!cli_parse_int(v, 0, 0x7fffffffL, &eo.seed)) rc = cli_usage_error("export", "--seed wants a non-negative integer");
        } else if (o == O_PRES) {
            if (!cli_parse_int(v, 2, 8192, &eo.pres)) rc = cli_usage_error("export", "--pbrt-res wants 2..8192");
        } else if (o == O_NRES) {
            if (!cli_parse_int(v, 2, 4096, &eo.nres)) rc = cli_usage_error("export", "--pbrt-near-res wants 2..4096");
        } else if (o == O_IESV) {
            if (strcmp(v, "2019") && strcmp(v, "2002")) rc = cli_usage_error("export", "--ies-version wants 2019 or 2002, not '%s'", v);
            else eo.ies_version = atol(v);
        } else if (o == O_STEP) {
            const char *comma = strchr(v, ',');
            char c1[64];
            if (!comma) rc = cli_usage_error("export", "--step wants DC,DG in degrees");
            else {
                snprintf(c1, sizeof c1, "%.*s", (int)(comma - v), v);
                if (!cli_parse_double(c1, &eo.dc) || !cli_parse_double(comma + 1, &eo.dg))
                    rc = cli_usage_error("export", "--step wants DC,DG in degrees, not '%s'", v);
            }
        }
    }
    for (int i = 0; !rc && i < a.npos; i++) {
        struct stat sb;
        if (stat(a.pos[i], &sb) == 0 && S_ISDIR(sb.st_mode)) folder = 1;
        if (cli_inputs_add(&in, "export", a.pos[i], in_exts)) rc = 2;
    }
    cli_args_free(&a);
    if (!rc && (in.n == 0 || !to || !out)) rc = cli_usage_error("export", "needs INPUT, --to FORMATS and -o OUT");
    char list[256];
    snprintf(list, sizeof list, "%s", to ? to : "");
    for (char *save = NULL, *tok = strtok_r(list, ",", &save); tok && !rc; tok = strtok_r(NULL, ",", &save)) {
        static const char *const names[4] = {"ies", "ldt", "tm25", "pbrt"};
        int k = -1;
        for (int j = 0; j < 4; j++) if (!strcmp(tok, names[j])) k = j;
        if (k < 0) rc = cli_usage_error("export", "unknown format '%s' (known: ies, ldt, tm25, pbrt)", tok);
        else {
            if (!eo.want[k]) eo.nwant++;
            eo.want[k] = 1;
        }
    }
    char target[4096];
    if (!rc && in.n == 1 && !folder) {
        rc = export_target(in.path[0], out, to, &eo, target, sizeof target);
        if (!rc) rc = export_one(in.path[0], target, &eo, 0);
    } else if (!rc) rc = export_many(&in, out, &eo);
    cli_inputs_free(&in);
    return rc;
}
