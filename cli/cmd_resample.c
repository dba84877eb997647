/* cls resample: rays (a TM-25 file) -> canned light source (.cls.exr). */
#include "cli.h"
#include "cls_cluster.h"

#include <libgen.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static void resample_help(FILE *f) {
    fprintf(f, "usage: cls resample INPUT -o F.cls.exr [--res NU,NV,NS,NT] [--box X0,Y0,Z0,X1,Y1,Z1]\n"
               "                    [--h H] [--k K] [--method binned|kde|knn] [--smooth UV,ST]\n"
               "                    [--deposit hat|nearest] [--thickness F] [--no-validate] [--half even|odd]\n"
               "                    [--rays N] [--calibration FILE] [--json]\n\n"
               "INPUT is a TM-25 ray file, an IES / EULUMDAT file (see below) or a calibrated\n"
               "camera measurement set (a directory with manifest.json; 'cls calibrate SETDIR'\n"
               "first). For a set, every calibrated, unsaturated pixel becomes a radiance sample on\n"
               "its ray in the lamp frame; each node is the mean of the samples in its cell, empty\n"
               "nodes are regressed from their nearest sampled neighbours (FLANN), and each node\n"
               "carries its sample count and standard error. Box: the cube about the lamp's\n"
               "envelope (manifest) plus 1 %%; default grid 16,16,96,96 (docs/RESAMPLING.md).\n"
               "  --calibration FILE  the set's calibration (default SETDIR/calibration.json)\n\n"
               "For rays:\n"
               "Resamples the rays of a TM-25 file into a canned light source: six two-plane slabs\n"
               "on a box (default: the rays' start-point extent or the cube about it whose edge\n"
               "is their longest extent, plus 1 %%, whichever validates better), st windows\n"
               "holding all but 0.025 %% of the flux per side. Reports coverage (flux inside the\n"
               "windows) and flux conservation (the light field's flux over the flux it was\n"
               "given).\n"
               "Held-out validation (default): candidates are built from the even rays and scored\n"
               "against the odd rays binned on receiver planes at 1, 2 and 5 box sizes (32 x 32\n"
               "cells, the odd rays' noise subtracted); the better box shape (the rays' extent or\n"
               "the cube about it), then that shape on the st grid refined to 128 x 128, chosen\n"
               "only if it predicts the odd rays significantly better (2 standard deviations);\n"
               "the choice is then built from all rays, and its per-plane errors are printed\n"
               "and stored in the file ('cls info' shows them). A file whose error stays above\n"
               "10 %% gets a warning.\n"
               "  --res     grid resolution (default 16,16,64,64, or 16,16,128,128 where the\n"
               "            validation shows it pays; see docs/RESAMPLING.md)\n"
               "  --box     the box in metres (units accepted: 5mm); no box shape is chosen\n"
               "  --thickness F  the box's shortest edge at least F x its longest (0: the rays'\n"
               "            extent, 1: the cube; default: chosen by validation)\n"
               "  --no-validate  one build, no held-out errors (the cube unless --thickness)\n"
               "  --h       st-plane distance (default: 4 x the box's longest edge)\n"
               "  --k       rays a node must hold before it is left unsmoothed (default 8)\n"
               "  --method  binned (default: hat deposit + adaptive smoothing of sparse\n"
               "            nodes), kde (focus-aware kernel: each ray spread with a Gaussian in\n"
               "            its start depth's plane and its direction, bandwidths --smooth) or\n"
               "            knn (textbook: one FLANN kNN query per node; slow)\n"
               "  --smooth  kde bandwidths in grid cells: UV in the face's cells, ST in the\n"
               "            st cells' angular width (default 1,1)\n"
               "  --deposit hat (default) or nearest: each ray to its cell's node — sharper beams,\n"
               "            more noise (docs/RESAMPLING.md)\n"
               "  --half even|odd  only the rays of even (odd) index: `cls verify --split-half`\n"
               "            then judges the result against the other half (docs/VERIFY.md)\n"
               "  --rays    for IES / EULUMDAT input: rays drawn from the file (default 4e6)\n"
               "  -o        the canned light source (.cls.exr); a folder (or a name ending in '/'):\n"
               "            FOLDER/NAME.cls.exr, NAME the input's file name without its extension\n"
               "  --json    one JSON object with the resampling report\n"
               "\n"
               "INPUT may also be an IES or EULUMDAT file: its far field then becomes a uniformly\n"
               "emitting luminous opening of the stated dimensions (docs/PHOTOMETRY.md) — an\n"
               "approximation to compare near-field data with, not a measurement.\n"
               "\n"
               "Several processes (a cls built with -DCLS_MPI=ON, docs/SCALE.md): under\n"
               "'mpirun -np N cls resample ...' each process reads its share of a TM-25 file's rays\n"
               "(a contiguous byte range) or of a set's frames, the sums are combined, and rank 0\n"
               "writes the file; each process says what it read, and --json lists the shares\n"
               "('processes'). Not for far-field files or --method knn.\n");
}

static int parse_list(const char *s, double *v, int n, int lengths) {
    char buf[512];
    if (strlen(s) >= sizeof buf) return 0;
    strcpy(buf, s);
    char *save = NULL, *tok = strtok_r(buf, ",", &save);
    int k = 0;
    while (tok && k < n) {
        if (!(lengths ? cli_parse_length(tok, &v[k]) : cli_parse_double(tok, &v[k]))) return 0;
        k++;
        tok = strtok_r(NULL, ",", &save);
    }
    return k == n && !tok;
}

json_object *cli_resample_report_json(const cls_resample_report *r, const cls_lightfield *lf) {
    json_object *o = json_object_new_object();
    json_object_object_add(o, "rays", json_object_new_int64((int64_t)r->rays));
    json_object *res = json_object_new_array();
    json_object_array_add(res, json_object_new_int(r->nu));
    json_object_array_add(res, json_object_new_int(r->nv));
    json_object_array_add(res, json_object_new_int(r->ns));
    json_object_array_add(res, json_object_new_int(r->nt));
    json_object_object_add(o, "res", res);
    json_object_object_add(o, "box_min_m", cli_json_vec3(lf->box.min));
    json_object_object_add(o, "box_max_m", cli_json_vec3(lf->box.max));
    const char *fu = cls_quantity_flux_unit(lf->quantity);
    cli_json_add_unit(o, "flux_in", fu, r->flux_in);
    cli_json_add_unit(o, "flux_out", fu, r->flux_out);
    /* flux out over the flux inside the windows: 1 for a resampler that conserves flux */
    json_object_object_add(o, "flux_conservation_ratio", cli_json_num(r->flux_out / (r->flux_in * r->coverage)));
    json_object_object_add(o, "coverage", cli_json_num(r->coverage));
    cli_json_add_unit(o, "flux_missed_window", fu, r->flux_missed_window);
    cli_json_add_unit(o, "flux_missed_box", fu, r->flux_missed_box);
    json_object_object_add(o, "nodes", json_object_new_int64((int64_t)r->nodes_total));
    json_object_object_add(o, "nodes_nonzero", json_object_new_int64((int64_t)r->nodes_nonzero));
    json_object_object_add(o, "nodes_smoothed", json_object_new_int64((int64_t)r->nodes_smoothed));
    json_object_object_add(o, "k", json_object_new_int(r->k));
    if (r->smooth_uv > 0) {
        json_object *sm = json_object_new_array(), *fd = json_object_new_array();
        json_object_array_add(sm, cli_json_num(r->smooth_uv));
        json_object_array_add(sm, cli_json_num(r->smooth_st));
        for (int k = 0; k < CLS_SLABS; k++) json_object_array_add(fd, cli_json_num(r->focus_depth[k]));
        json_object_object_add(o, "smooth_cells", sm);
        json_object_object_add(o, "focus_depth_m", fd);
    }
    json_object_object_add(o, "box_thickness_ratio", cli_json_num(r->min_thickness)); /* shortest edge / longest */
    if (r->n_candidates > 0) {
        json_object *va = json_object_new_object(), *cands = json_object_new_array(), *planes = json_object_new_array();
        for (int c = 0; c < r->n_candidates; c++) {
            json_object *co = json_object_new_object();
            json_object_object_add(co, "box_thickness_ratio", cli_json_num(r->candidate_thickness[c]));
            json_object *gr = json_object_new_array();
            for (int a = 0; a < 4; a++) json_object_array_add(gr, json_object_new_int(r->candidate_res[c][a]));
            json_object_object_add(co, "res", gr);
            json_object_object_add(co, "chosen", json_object_new_boolean(c == r->chosen));
            if (isfinite(r->candidate_gain[c])) {
                json_object_object_add(co, "gain", cli_json_num(r->candidate_gain[c]));
                json_object_object_add(co, "gain_sd", cli_json_num(r->candidate_gain_sd[c]));
            }
            json_object_object_add(co, "rms_rel_error", cli_json_num(r->candidate_score[c]));
            json_object_object_add(co, "coverage", cli_json_num(r->candidate_coverage[c]));
            json_object_array_add(cands, co);
        }
        json_object_put(planes);
        planes = cli_checks_json(r->checks, r->n_checks);
        json_object_object_add(va, "candidates", cands);
        json_object_object_add(va, "planes", planes);
        json_object_object_add(va, "time_s", cli_json_num(r->seconds_validation));
        json_object_object_add(o, "validation", va);
    }
    json_object_object_add(o, "time_s", cli_json_num(r->seconds_total));
    json_object_object_add(o, "time_frames_s", cli_json_num(r->seconds_pass1)); /* rays: the extent pass */
    return o;
}

/* Resamples a TM-25 file (or a far-field file's luminous opening, ff_rays rays) into lf;
 * shared with the demo. */
cls_status cli_resample_file(cls_ctx *ctx, const char *in, const cls_resample_opts *o, uint64_t ff_rays, int half,
                             cls_lightfield **lf, cls_resample_report *rep) {
    cls_source src;
    /* unscanned: the resampler makes its own passes over the rays, and a scan here would be
     * one more read of the whole file (20 s at 10^9 rays) for a box nothing uses */
    cls_status st = cls_source_open_unscanned(&src, ctx, in);
    if (st) { cls_source_close(&src); return st; }
    if (src.kind != CLS_SRC_TM25 && src.kind != CLS_SRC_FARFIELD) {
        cls_source_close(&src);
        return cls_error(ctx, CLS_ERR_INPUT, in, 0, "resample takes a TM-25 ray file or an IES / EULUMDAT file");
    }
    if (half >= 0 && src.kind != CLS_SRC_TM25) {
        cls_source_close(&src);
        return cls_error(ctx, CLS_ERR_USAGE, in, 0, "--half takes a TM-25 ray file's rays, not a far-field file's");
    }
    /* under mpirun (docs/SCALE.md): this process reads its contiguous share of the rays */
    const cls_reduce *R = o->reduce;
    uint64_t all = src.kind == CLS_SRC_TM25 ? cls_tm25_get_header(src.tm25)->rays : 0, first = 0, end = all;
    if (cls_reduce_spread(R)) {
        if (src.kind != CLS_SRC_TM25) {
            cls_source_close(&src);
            return cls_error(ctx, CLS_ERR_USAGE, in, 0, "a far-field file's rays are drawn, not read: resample it as one "
                             "process (without mpirun)");
        }
        cls_reduce_share(all, R->rank, R->size, &first, &end);
        st = cls_tm25_set_range(src.tm25, first, end);
        if (st) { cls_source_close(&src); return st; }
        src.whole.first_index = src.rays.first_index = first;
    }
    cls_ray_source rs;
    if (src.kind == CLS_SRC_TM25) {
        if (half >= 0) st = cls_source_half(&src, ctx, half, NULL);
        rs = src.rays; /* borrows src */
    } else
        st = cls_ff_ray_source(&rs, ctx, src.ff, ff_rays, 1);
    if (st) { cls_source_close(&src); return st; }
    cls_resample_opts oo = *o;
    if (src.kind == CLS_SRC_TM25) { /* what one pass reads: the whole file, or this process's range */
        struct stat sb;
        if (stat(in, &sb) == 0 && sb.st_size > 0 && all > 0)
            oo.source_bytes = (uint64_t)((double)sb.st_size * (double)(end - first) / (double)all);
    }
    oo.progress_fn = cli_progress;
    oo.progress_user = (void *)"resample";
    /* A far-field file's opening keeps the cube: the validation planes (within about 63 deg,
     * 1-5 box sizes) prefer the flat opening's extent box, whose wide top window then costs
     * the far field — the one thing such a file states (test_cli_farfield: 11.4 % against
     * 10 %). Validation still reports the opening's errors. */
    if (src.kind == CLS_SRC_FARFIELD && oo.min_thickness < 0 && !oo.have_box) oo.min_thickness = 1.0;
    st = cls_resample_rays(lf, ctx, &rs, &oo, rep);
    if (src.kind == CLS_SRC_FARFIELD) cls_ff_ray_source_free(&rs);
    cls_source_close(&src);
    if (st) return st;
    char hex[65];
    char *copy = strdup(in);
    st = cls_lf_set_text(*lf, ctx, "source_name", copy ? basename(copy) : in);
    free(copy);
    if (!st && cli_sha256_file(in, hex)) st = cls_lf_set_text(*lf, ctx, "source_sha256", hex);
    if (!st) st = cls_lf_set_text(*lf, ctx, "tool_version", "cls " CLS_VERSION_STRING);
    if (!st) st = cls_lf_set_text(*lf, ctx, "command_line", cli_command_line);
    if (st) { cls_lf_free(*lf); *lf = NULL; }
    return st;
}

enum {
    O_HELP, O_JSON, O_OUT, O_RES, O_BOX, O_H, O_K, O_CALIB, O_RAYS, O_DEPOSIT, O_METHOD, O_NOVAL, O_HALF,
    O_THICK, O_SMOOTH
};
static const cli_opt resample_opts[] = {
    [O_HELP] = {"help", 'h', 0},       [O_JSON] = {"json", 0, 0},       [O_OUT] = {NULL, 'o', 1},
    [O_RES] = {"res", 0, 1},           [O_BOX] = {"box", 0, 1},         [O_H] = {"h", 0, 1},
    [O_K] = {"k", 0, 1},               [O_CALIB] = {"calibration", 0, 1}, [O_RAYS] = {"rays", 0, 1},
    [O_DEPOSIT] = {"deposit", 0, 1},   [O_METHOD] = {"method", 0, 1},   [O_NOVAL] = {"no-validate", 0, 0},
    [O_HALF] = {"half", 0, 1},         [O_THICK] = {"thickness", 0, 1}, [O_SMOOTH] = {"smooth", 0, 1},
    {NULL, 0, 0}};

/* One option of cmd_resample into o (and the other settings); 0, or the exit status of a
 * usage error (printed), or -1 for --help (printed). */
typedef struct { const char *out, *calib; int json, res_given, k_given, half; uint64_t ff_rays; } resample_cli;
static int resample_option(int opt, const char *v, cls_resample_opts *o, resample_cli *c) {
    switch (opt) {
    case O_HELP: resample_help(stdout); return -1;
    case O_JSON: c->json = 1; return 0;
    case O_OUT: c->out = v; return 0;
    case O_RES: {
        double r[4];
        if (!parse_list(v, r, 4, 0)) return cli_usage_error("resample", "--res wants NU,NV,NS,NT, not '%s'", v);
        for (int k = 0; k < 4; k++)
            if (r[k] != floor(r[k]) || r[k] < (k < 2 ? 1 : 2) || r[k] > 4096)
                return cli_usage_error("resample", "--res: each of NU,NV must be 1..4096 and NS,NT 2..4096");
        o->nu = (int)r[0]; o->nv = (int)r[1]; o->ns = (int)r[2]; o->nt = (int)r[3];
        c->res_given = 1;
        return 0;
    }
    case O_BOX: {
        double b[6];
        if (!parse_list(v, b, 6, 1)) return cli_usage_error("resample", "--box wants X0,Y0,Z0,X1,Y1,Z1, not '%s'", v);
        if (!(b[3] > b[0] && b[4] > b[1] && b[5] > b[2]))
            return cli_usage_error("resample", "--box: the max corner must exceed the min corner on every axis");
        o->have_box = 1;
        o->box.min = cls_v3(b[0], b[1], b[2]);
        o->box.max = cls_v3(b[3], b[4], b[5]);
        return 0;
    }
    case O_H:
        if (!cli_parse_length(v, &o->h) || !(o->h > 0)) return cli_usage_error("resample", "--h wants a positive length, not '%s'", v);
        return 0;
    case O_K: {
        long k;
        if (!cli_parse_int(v, 1, 64, &k)) return cli_usage_error("resample", "--k wants 1..64, not '%s'", v);
        o->k = (int)k;
        c->k_given = 1;
        return 0;
    }
    case O_CALIB: c->calib = v; return 0;
    case O_RAYS: {
        long n;
        if (!cli_parse_int(v, 1000, 2000000000L, &n)) return cli_usage_error("resample", "--rays wants 1000..2e9, not '%s'", v);
        c->ff_rays = (uint64_t)n;
        return 0;
    }
    case O_DEPOSIT:
        if (!strcmp(v, "hat")) o->deposit = CLS_DEPOSIT_HAT;
        else if (!strcmp(v, "nearest")) o->deposit = CLS_DEPOSIT_NEAREST;
        else return cli_usage_error("resample", "--deposit is hat or nearest, not '%s'", v);
        return 0;
    case O_METHOD:
        if (!strcmp(v, "binned")) o->method = CLS_RESAMPLE_BINNED;
        else if (!strcmp(v, "knn")) o->method = CLS_RESAMPLE_NODE_KNN;
        else if (!strcmp(v, "kde")) o->method = CLS_RESAMPLE_KDE;
        else return cli_usage_error("resample", "--method is binned, kde or knn, not '%s'", v);
        return 0;
    case O_NOVAL: o->validation = CLS_VALIDATE_OFF; return 0;
    case O_HALF:
        if (!strcmp(v, "even")) c->half = 0;
        else if (!strcmp(v, "odd")) c->half = 1;
        else return cli_usage_error("resample", "--half is even or odd, not '%s'", v);
        return 0;
    case O_THICK: {
        double t;
        if (!cli_parse_double(v, &t) || !(t >= 0 && t <= 1))
            return cli_usage_error("resample", "--thickness wants a fraction in [0, 1], not '%s'", v);
        o->min_thickness = t;
        return 0;
    }
    case O_SMOOTH: {
        double sm[2];
        if (!parse_list(v, sm, 2, 0)) return cli_usage_error("resample", "--smooth wants UV,ST (bandwidths in grid cells), not '%s'", v);
        if (!(sm[0] > 0 && sm[0] <= 16 && sm[1] > 0 && sm[1] <= 16))
            return cli_usage_error("resample", "--smooth wants UV,ST, each in (0, 16] grid cells, not '%s'", v);
        o->smooth_uv = sm[0];
        o->smooth_st = sm[1];
        return 0;
    }
    }
    return 0;
}

static uint64_t shares_total(const uint64_t *shares) {
    uint64_t t = 0;
    for (int i = 0; i < cli_ranks; i++) t += shares[i];
    return t;
}

int cmd_resample(int argc, char **argv) {
    cls_resample_opts o;
    cls_resample_opts_default(&o);
    resample_cli c = {NULL, NULL, 0, 0, 0, -1, 4000000};
    cli_args a;
    int rc = cli_args_init(&a, "resample", resample_opts, argc, argv);
    if (rc) return rc;
    for (int opt; !rc && (opt = cli_args_next(&a)) != CLI_ARGS_END;) rc = opt == CLI_ARGS_ERROR ? 2 : resample_option(opt, a.value, &o, &c);
    if (!rc && a.npos > 1) rc = cli_usage_error("resample", "one input only ('%s' is extra)", a.pos[1]);
    const char *in = a.npos > 0 ? a.pos[0] : NULL;
    cli_args_free(&a);
    if (rc) return rc < 0 ? 0 : rc;
    const char *out = c.out, *calib = c.calib;
    int json = c.json, res_given = c.res_given, half = c.half;
    uint64_t ff_rays = c.ff_rays;
    if (!in || !out) return cli_usage_error("resample", "needs INPUT and -o F.cls.exr");
    /* -o a folder: FOLDER/STEM.cls.exr; a name of another file kind is refused */
    char outbuf[4096];
    if ((rc = cli_output_file("resample", out, in, ".cls.exr", (const char *const[]){".cls.exr", ".exr", NULL}, outbuf,
                              sizeof outbuf)))
        return rc;
    out = outbuf;
    if (cli_same_file(in, out)) return cli_usage_error("resample", "the output '%s' is the input — choose another name", out);
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_lightfield *lf = NULL;
    cls_resample_report rep;
    o.reduce = cls_cluster_reduce(cli_cluster); /* NULL as one process */
    int is_set = cli_is_measurement_set(in);
    if (is_set) { /* the pixel path's own defaults, with what the command line gave */
        cls_resample_opts p;
        cls_resample_pixels_opts_default(&p);
        if (res_given) { p.nu = o.nu; p.nv = o.nv; p.ns = o.ns; p.nt = o.nt; }
        if (c.k_given) p.k = o.k;
        p.have_box = o.have_box;
        p.box = o.box;
        p.h = o.h;
        p.reduce = o.reduce;
        o = p;
    }
    if (half >= 0 && is_set) { cls_ctx_free(ctx); return cli_usage_error("resample", "--half is for a TM-25 ray file's rays"); }
    if (calib && !is_set) { cls_ctx_free(ctx); return cli_usage_error("resample", "--calibration is for a measurement set (a directory with manifest.json)"); }
    cls_status st = is_set ? cli_resample_set(ctx, in, calib, &o, &lf, &rep) : cli_resample_file(ctx, in, &o, ff_rays, half, &lf, &rep);
    /* every process's share, reported by each and gathered for rank 0's report */
    uint64_t *shares = NULL;
    if (!st && cli_ranks > 1) {
        shares = calloc((size_t)cli_ranks, sizeof *shares);
        if (!shares) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
        else st = cls_cluster_gather_u64(cli_cluster, ctx, rep.read_local, shares);
        if (!st && !cli_quiet)
            fprintf(stderr, "cls: process %d of %d read %llu of the %llu %s (%.2f s of %.2f s in combining the sums)\n",
                    cli_rank, cli_ranks, (unsigned long long)rep.read_local,
                    (unsigned long long)(is_set ? shares_total(shares) : rep.rays), is_set ? "frames" : "rays",
                    cls_cluster_seconds(cli_cluster), rep.seconds_total);
    }
    if (!st && cli_rank == 0) st = cls_lf_write_exr(ctx, out, lf); /* one file, from rank 0 */
    rc = 0;
    if (st) rc = cli_fail(ctx, st);
    else {
        cli_print_warnings(ctx);
        if (json) {
            json_object *j = cli_resample_report_json(&rep, lf);
            if (shares) {
                json_object *pr = json_object_new_array();
                for (int i = 0; i < cli_ranks; i++) {
                    json_object *po = json_object_new_object();
                    json_object_object_add(po, "rank", json_object_new_int(i));
                    json_object_object_add(po, is_set ? "frames" : "rays", json_object_new_int64((int64_t)shares[i]));
                    json_object_array_add(pr, po);
                }
                json_object_object_add(j, "processes", pr);
            }
            json_object_object_add(j, "output", json_object_new_string(out));
            cli_print_json(j);
        } else {
            if (is_set)
                printf("%llu radiance samples -> %s: grid %d,%d,%d,%d, %zu of %zu nodes sampled, %zu regressed, flux %.6g %s, %.2f s\n",
                       (unsigned long long)rep.rays, out, rep.nu, rep.nv, rep.ns, rep.nt, rep.nodes_total - rep.nodes_smoothed,
                       rep.nodes_total, rep.nodes_smoothed, rep.flux_out, cls_quantity_flux_unit(lf->quantity), rep.seconds_total);
            else
            {
            printf("%llu rays, %.6g %s in -> %s: grid %d,%d,%d,%d, coverage %.4f %%, flux conservation %.6f, %.2f s\n",
                   (unsigned long long)rep.rays, rep.flux_in, cls_quantity_flux_unit(lf->quantity), out, rep.nu, rep.nv,
                   rep.ns, rep.nt, 100 * rep.coverage, rep.flux_out / (rep.flux_in * rep.coverage), rep.seconds_total);
            if (rep.n_candidates > 0) {
                printf("  validation  built from the even rays, scored on the odd (held-out RMS error), %.2f s:\n", rep.seconds_validation);
                for (int c = 0; c < rep.n_candidates; c++) {
                    char g[64];
                    snprintf(g, sizeof g, "%d,%d,%d,%d", rep.candidate_res[c][0], rep.candidate_res[c][1], rep.candidate_res[c][2],
                             rep.candidate_res[c][3]);
                    printf("    %s %-16s, grid %-15s %6.2f %%", c == rep.chosen ? "*" : " ",
                           rep.candidate_thickness[c] == 0 ? "the rays' extent" : rep.candidate_thickness[c] == 1 ? "the cube" : "the box",
                           g, 100 * rep.candidate_score[c]);
                    if (isfinite(rep.candidate_gain[c]))
                        printf("  (gain %.3g +- %.2g in squared error: %s)", rep.candidate_gain[c], rep.candidate_gain_sd[c],
                               c == rep.chosen ? "significant" : "not significant");
                    printf("\n");
                }
            }
            cli_print_checks(lf->checks, lf->n_checks);
            }
        }
    }
    free(shares);
    cls_lf_free(lf);
    cls_ctx_free(ctx);
    return rc;
}
