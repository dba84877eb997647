/* cls view: the browser viewer — one self-contained HTML page (view/), optionally served on
 * 127.0.0.1 (docs/VIEW.md). */
#include "cli.h"
#include "cls_view.h"

#include <stdlib.h>
#include <string.h>
#include <time.h>

static void view_help(FILE *f) {
    fprintf(f, "usage: cls view FILE [-o OUT.html] [--serve [--port P] [--requests N]]\n"
               "                [--max-tile-mib M] [--max-rays N] [--json]\n\n"
               "Writes one self-contained HTML page (no network, nothing fetched) that shows FILE in any\n"
               "browser with WebGL2: a receiver plane you move, tilt and resize, its illuminance in false\n"
               "colour with a labelled scale (auto or fixed), the point source of the same far field and\n"
               "the difference, E under the cursor, the lamp's box and the frame (C0 +x, C90 -y, +z).\n"
               "FILE: a .cls.exr (the paper's projective textures, one per uv node, accumulated in a\n"
               "float target: the basis of 'cls render --gl'), an IES or EULUMDAT file (a point source)\n"
               "or a TM-25 ray file (its raw rays binned on the plane by the page).\n"
               "  -o OUT.html       the page (default: FILE's name with .html, in the current folder;\n"
               "                    a folder: the page in it)\n"
               "  --max-tile-mib M  st data the page may carry, in MiB of half floats (default 64): a\n"
               "                    larger light field's uv grid is decimated by 2 per axis until it\n"
               "                    fits, flux kept (the page says so)\n"
               "  --max-rays N      TM-25 rays the page may carry (default 1000000): every k-th above\n"
               "  --serve           then serve the page on 127.0.0.1 only (never another interface)\n"
               "  --port P          the port (default 8765; 0: one the system picks); the URL is printed\n"
               "  --requests N      stop after N requests (default: run until stopped, Ctrl-C)\n"
               "Prints what it wrote (size, grid, decimation); --json: {input, output, kind,\n"
               "html_size_bytes, data_bytes, packed_bytes, decimation, grid, tiles, tiles_total,\n"
               "rays, rays_total, flux_lm, flux_sent_lm, time_s[, url, port]}. See docs/VIEW.md.\n");
}

typedef struct serve_note { int json; const char *out; } serve_note;

static void on_ready(int port, void *user) {
    const serve_note *n = user;
    if (n->json) {
        json_object *o = json_object_new_object();
        char url[64];
        snprintf(url, sizeof url, "http://127.0.0.1:%d/", port);
        json_object_object_add(o, "serving", json_object_new_string(n->out));
        json_object_object_add(o, "url", json_object_new_string(url));
        json_object_object_add(o, "port", json_object_new_int(port));
        cli_print_json(o);
    } else {
        printf("serving %s on http://127.0.0.1:%d/ (127.0.0.1 only; Ctrl-C stops)\n", n->out, port);
    }
    fflush(stdout);
    if (cli_json_stream) fflush(cli_json_stream);
}

int cmd_view(int argc, char **argv) {
    enum { O_HELP, O_OUT, O_JSON, O_SERVE, O_PORT, O_REQUESTS, O_TILES, O_RAYS };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0},        [O_OUT] = {NULL, 'o', 1},
                                   [O_JSON] = {"json", 0, 0},          [O_SERVE] = {"serve", 0, 0},
                                   [O_PORT] = {"port", 0, 1},          [O_REQUESTS] = {"requests", 0, 1},
                                   [O_TILES] = {"max-tile-mib", 0, 1}, [O_RAYS] = {"max-rays", 0, 1},
                                   {NULL, 0, 0}};
    const char *out = NULL, *in = NULL;
    int json = 0, serve = 0, port_given = 0;
    long port = 8765, requests = 0, tile_mib = 64, max_rays = 1000000;
    cli_args args;
    int rc = cli_args_init(&args, "view", opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&args)) != CLI_ARGS_END;) {
        const char *v = args.value;
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_HELP) { view_help(stdout); cli_args_free(&args); return 0; }
        else if (o == O_OUT) out = v;
        else if (o == O_JSON) json = 1;
        else if (o == O_SERVE) serve = 1;
        else if (o == O_PORT) {
            port_given = 1;
            if (!cli_parse_int(v, 0, 65535, &port)) rc = cli_usage_error("view", "--port wants 0..65535, not '%s'", v);
        } else if (o == O_REQUESTS) {
            if (!cli_parse_int(v, 1, 1000000000, &requests)) rc = cli_usage_error("view", "--requests wants a count >= 1, not '%s'", v);
        } else if (o == O_TILES) {
            if (!cli_parse_int(v, 1, 4096, &tile_mib)) rc = cli_usage_error("view", "--max-tile-mib wants 1..4096, not '%s'", v);
        } else if (o == O_RAYS) {
            if (!cli_parse_int(v, 1000, 100000000, &max_rays)) rc = cli_usage_error("view", "--max-rays wants 1000..100000000, not '%s'", v);
        }
    }
    if (!rc && args.npos > 1) rc = cli_usage_error("view", "one input only ('%s' is extra)", args.pos[1]);
    if (!rc && args.npos == 1) in = args.pos[0];
    cli_args_free(&args);
    if (rc) return rc;
    if (!in) return cli_usage_error("view", "needs FILE (a .cls.exr, an IES or EULUMDAT file, or a TM-25 file)");
    if (!serve && (port_given || requests)) return cli_usage_error("view", "--port and --requests are for --serve");
    if (!strncmp(in, "lamp:", 5))
        return cli_usage_error("view", "shows files, not '%s': make its canned source first ('cls synth rays %s', then "
                                       "'cls resample'), or view that", in, in + 5);
    char outbuf[4096];
    if ((rc = cli_output_file("view", out ? out : ".", in, ".html", (const char *const[]){".html", NULL}, outbuf, sizeof outbuf)))
        return rc;
    if (out && !cli_has_suffix(outbuf, ".html") && !cli_has_suffix(outbuf, ".htm"))
        return cli_usage_error("view", "-o %s: the page's name must end in .html", out);
    if (cli_same_file(in, outbuf)) return cli_usage_error("view", "the output '%s' is the input — choose another name", outbuf);

    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_source s;
    cls_status st = cls_source_open(&s, ctx, in);
    if (st) { rc = cli_fail(ctx, st); cls_ctx_free(ctx); return rc; }
    const char *slash = strrchr(in, '/');
    cls_view_source src;
    memset(&src, 0, sizeof src);
    src.name = slash ? slash + 1 : in;
    src.box = cls_source_box(&s);
    src.quantity = cls_source_quantity_of(&s);
    if (s.kind == CLS_SRC_CANNED) src.lf = s.lf;
    else if (s.kind == CLS_SRC_FARFIELD) src.ff = s.ff;
    else if (s.kind == CLS_SRC_TM25) {
        src.rays = &s.rays;
        src.n_rays = cls_tm25_get_header(s.tm25)->rays;
    } else {
        cls_source_close(&s);
        cls_ctx_free(ctx);
        return cli_usage_error("view", "cannot show '%s'", in);
    }
    cls_view_opts vo = {.max_tile_bytes = (size_t)tile_mib << 20, .max_rays = (uint64_t)max_rays};
    cls_view_report r;
    st = cls_view_write(ctx, outbuf, &src, &vo, &r);
    const char *kind = src.lf ? "lightfield" : src.ff ? "farfield" : "rays";
    cls_source_close(&s);
    if (st) { rc = cli_fail(ctx, st); cls_ctx_free(ctx); return rc; }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double secs = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    const char *fu = cls_quantity_flux_unit(src.quantity);
    if (json) {
        json_object *o = json_object_new_object();
        json_object_object_add(o, "input", json_object_new_string(in));
        json_object_object_add(o, "output", json_object_new_string(outbuf));
        json_object_object_add(o, "kind", json_object_new_string(kind));
        json_object_object_add(o, "html_size_bytes", json_object_new_int64((int64_t)r.html_bytes));
        json_object_object_add(o, "data_bytes", json_object_new_int64((int64_t)r.data_bytes));
        json_object_object_add(o, "packed_bytes", json_object_new_int64((int64_t)r.packed_bytes));
        if (src.lf) {
            json_object_object_add(o, "decimation", json_object_new_int(r.decimation));
            json_object *g = json_object_new_array();
            const int gv[4] = {r.nu, r.nv, r.ns, r.nt};
            for (int i = 0; i < 4; i++) json_object_array_add(g, json_object_new_int(gv[i]));
            json_object_object_add(o, "grid", g);
            json_object_object_add(o, "tiles", json_object_new_int64((int64_t)r.tiles));
            json_object_object_add(o, "tiles_total", json_object_new_int64((int64_t)r.tiles_total));
        }
        if (src.rays) {
            json_object_object_add(o, "rays", json_object_new_int64((int64_t)r.rays));
            json_object_object_add(o, "rays_total", json_object_new_int64((int64_t)r.rays_total));
        }
        cli_json_add_unit(o, "flux", fu, r.flux);
        cli_json_add_unit(o, "flux_sent", fu, r.flux_sent);
        json_object_object_add(o, "time_s", cli_json_num(secs));
        cli_print_json(o);
    } else {
        printf("%s: %s page, %.1f MiB (%.1f MiB of data, %.1f MiB gzip), %.1f s\n", in, kind, r.html_bytes / 1048576.0,
               r.data_bytes / 1048576.0, r.packed_bytes / 1048576.0, secs);
        if (src.lf)
            printf("  grid %dx%d uv x %dx%d st, %llu of %llu st images nonzero%s\n", r.nu, r.nv, r.ns, r.nt,
                   (unsigned long long)r.tiles, (unsigned long long)r.tiles_total,
                   r.decimation > 1 ? "" : ", as stored");
        if (src.lf && r.decimation > 1)
            printf("  uv decimated by %d per axis to fit --max-tile-mib %ld (flux %.6g -> %.6g %s)\n", r.decimation, tile_mib,
                   r.flux, r.flux_sent, fu);
        if (src.rays)
            printf("  %llu of %llu rays%s\n", (unsigned long long)r.rays, (unsigned long long)r.rays_total,
                   r.rays < r.rays_total ? " (every k-th, fluxes scaled; --max-rays)" : "");
        printf("  wrote %s\n", outbuf);
    }
    fflush(stdout);
    if (serve) {
        serve_note n = {json, outbuf};
        st = cls_view_serve(ctx, outbuf, (int)port, requests, on_ready, &n);
        if (st) { rc = cli_fail(ctx, st); cls_ctx_free(ctx); return rc; }
    }
    cli_print_warnings(ctx);
    cls_ctx_free(ctx);
    return 0;
}
