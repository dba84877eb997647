/* cls render SOURCE --plane z=D: illuminance on a receiver plane. */
#include "cli.h"
#include "cls_render.h"
#include "cls_cluster.h"

#ifdef _OPENMP
#include <omp.h>
#endif

#include <stdlib.h>
#include <string.h>

static void render_help(FILE *f) {
    fprintf(f, "usage: cls render SOURCE --plane z=D [--size S] [--res N] [--point | --cell-points K]\n"
               "                  -o OUT.{csv,png,exr} [--json]\n"
               "       cls render SCENE.scene -o IMG.{exr,png} [--gl] [--light F] [--pixels WxH] [--sub K]\n"
               "                  [--false-colour] [--json]\n\n"
               "Illuminance on the receiver plane z = D (normal facing the lamp, -z) over the square\n"
               "x, y in [-S/2, S/2] with N x N cells (default N = 128; default S = the box's larger\n"
               "xy edge + 2 (D - box top) tan 60 deg). SOURCE: F.cls.exr (quadrilinear\n"
               "reconstruction), a TM-25 file (rays propagated to the plane and binned), or lamp:NAME\n"
               "(exact). Each cell holds its mean illuminance: rays binned, other sources integrated\n"
               "with K x K points per cell (default K = 256 / N within 2..8; the estimated quadrature\n"
               "error is printed); --point gives the values at the cell centres instead.\n"
               "CSV: header x_m,y_m,E, one row per cell (x, y its centre); E in lx (W/m^2 for\n"
               "radiometric sources). PNG: false colour with a labelled scale bar.\n"
               "\n"
               "With a scene file (docs/SCENE.md): an image of its diffuse surfaces lit by its canned\n"
               "light sources, by ray tracing with shadows (quadrilinear reconstruction, K x K points\n"
               "per uv cell, default 2) or with --gl by the paper's OpenGL projective textures\n"
               "(headless EGL). --light F replaces the scene's @light (a .cls.exr or lamp:NAME).\n"
               "--pixels WxH: the image's size (default: the scene camera's). EXR: linear luminance;\n"
               "PNG: tone-mapped, or false colour with a scale bar. Progress on stderr (docs/CLI.md).\n"
               "Under 'mpirun -np N' (a cls built with -DCLS_MPI=ON, docs/SCALE.md) the CPU renderer\n"
               "shares a scene's image by bands of rows: rank 0 writes the image, bit for bit the\n"
               "one process's. Receiver planes and --gl run as one process.\n");
}

/* The options of both forms, as given (interpreted by the form the first argument picks). */
enum { O_HELP, O_JSON, O_OUT, O_POINT, O_CELLPTS, O_PLANE, O_SIZE, O_RES, O_GL, O_FC, O_FC_US, O_LIGHT, O_SUB, O_PIXELS, O_N };
static const cli_opt render_opts[] = {
    [O_HELP] = {"help", 'h', 0},           [O_JSON] = {"json", 0, 0},          [O_OUT] = {NULL, 'o', 1},
    [O_POINT] = {"point", 0, 0},           [O_CELLPTS] = {"cell-points", 0, 1}, [O_PLANE] = {"plane", 0, 1},
    [O_SIZE] = {"size", 0, 1},             [O_RES] = {"res", 0, 1},            [O_GL] = {"gl", 0, 0},
    [O_FC] = {"false-colour", 0, 0},       [O_FC_US] = {"false-color", 0, 0},  [O_LIGHT] = {"light", 0, 1},
    [O_SUB] = {"sub", 0, 1},               [O_PIXELS] = {"pixels", 0, 1},      {NULL, 0, 0}};
typedef struct { int given[O_N]; const char *v[O_N]; char **pos; int npos; } render_args;

/* "unknown option" for one given in the other form's options. */
static int render_misplaced(const render_args *r, const int *bad, int nbad, const char *form) {
    for (int i = 0; i < nbad; i++)
        if (r->given[bad[i]])
            return cli_usage_error("render", "option '--%s' is not for %s", render_opts[bad[i]].name, form);
    return 0;
}

/* cls render SCENE -o IMG [--gl] [--light F] [--pixels WxH] [--false-colour] [--json] */
static int render_scene(const render_args *r) {
    static const int bad[] = {O_POINT, O_CELLPTS, O_PLANE, O_RES};
    int rc = render_misplaced(r, bad, 4, "a scene");
    if (rc) return rc;
    if (r->npos > 1) return cli_usage_error("render", "one scene only ('%s' is extra)", r->pos[1]);
    const char *scene = r->pos[0], *out = r->v[O_OUT], *light = r->v[O_LIGHT];
    int gl = r->given[O_GL], fc = r->given[O_FC] || r->given[O_FC_US], json = r->given[O_JSON];
    long W = 0, H = 0, sub = 0;
    if (r->given[O_SUB] && !cli_parse_int(r->v[O_SUB], 1, 64, &sub)) return cli_usage_error("render", "--sub wants 1..64");
    /* --size is a length everywhere (docs/CLI.md); an image's size is --pixels */
    if (r->given[O_SIZE])
        return cli_usage_error("render", "--size is a length (a receiver plane's side); an image's size is --pixels WxH, e.g. --pixels %s",
                               r->v[O_SIZE]);
    if (r->given[O_PIXELS]) {
        const char *v = r->v[O_PIXELS], *x = strchr(v, 'x');
        char wb[32];
        if (!x || x - v >= (long)sizeof wb) return cli_usage_error("render", "--pixels wants WxH, e.g. 512x512");
        snprintf(wb, sizeof wb, "%.*s", (int)(x - v), v);
        if (!cli_parse_int(wb, 1, 16384, &W) || !cli_parse_int(x + 1, 1, 16384, &H))
            return cli_usage_error("render", "--pixels wants WxH with 1..16384 each, not '%s'", v);
    }
    if (!scene || !out) return cli_usage_error("render", "needs SCENE and -o IMG.{exr,png}");
    if (!(cli_has_suffix(out, ".exr") || cli_has_suffix(out, ".png"))) return cli_usage_error("render", "IMG must end in .exr or .png");
    if (cli_same_file(scene, out) || (light && cli_same_file(light, out))) return cli_usage_error("render", "the output '%s' is an input", out);
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_scene *sc = NULL;
    float *img = NULL;
    int w = 0, h = 0;
    cls_status st = cls_scene_load(&sc, ctx, scene, &(cls_scene_opts){.light_override = light, .open_emitter = cls_lamp_open_emitter});
    cls_render_opts o = {(int)W, (int)H, (int)sub, 0, cli_progress, gl ? "render --gl" : "render",
                         cls_cluster_reduce(cli_cluster)};
    if (!st && gl && cli_ranks > 1)
        st = cls_error(ctx, CLS_ERR_USAGE, scene, 0, "render --gl runs as one process (the GPU's own parallelism); "
                       "under mpirun the CPU renderer shares the image");
    double t0 = 0;
#ifdef _OPENMP
    t0 = omp_get_wtime();
#endif
    if (!st) st = gl ? cls_render_gl(&img, &w, &h, NULL, ctx, sc, &o) : cls_render_cpu(&img, &w, &h, NULL, ctx, sc, &o);
    double secs = 0;
#ifdef _OPENMP
    secs = omp_get_wtime() - t0;
#endif
    if (!st && cli_rank == 0) st = cls_export_image(ctx, out, w, h, img, fc, "cd/m^2"); /* rank 0 writes */
    if (st) rc = cli_fail(ctx, st);
    else {
        cli_print_warnings(ctx);
        double mx = 0;
        for (size_t i = 0; i < (size_t)w * h; i++) if (img[i] > mx) mx = img[i];
        if (json) {
            json_object *j = json_object_new_object();
            json_object_object_add(j, "scene", json_object_new_string(scene));
            json_object_object_add(j, "renderer", json_object_new_string(gl ? "gl" : "cpu"));
            json_object_object_add(j, "width_px", json_object_new_int(w));
            json_object_object_add(j, "height_px", json_object_new_int(h));
            json_object_object_add(j, "luminance_max_cd_per_m2", cli_json_num(mx));
            json_object_object_add(j, "time_s", cli_json_num(secs));
            json_object_object_add(j, "processes", json_object_new_int(cli_ranks));
            json_object_object_add(j, "output", json_object_new_string(out));
            cli_print_json(j);
        } else
            printf("%s: %d x %d, %s renderer, %.2f s, max luminance %.6g cd/m^2 -> %s\n", scene, w, h, gl ? "OpenGL" : "CPU",
                   secs, mx, out);
    }
    free(img);
    cls_scene_free(sc);
    cls_ctx_free(ctx);
    return rc;
}

/* cls render SOURCE --plane z=D -o OUT [--size S] [--res N] [--cell-points K | --point] [--json] */
static int render_plane(const render_args *r) {
    static const int bad[] = {O_GL, O_FC, O_FC_US, O_LIGHT, O_SUB, O_PIXELS};
    int rc = render_misplaced(r, bad, 6, "a receiver plane (they are for a .scene)");
    if (rc) return rc;
    if (cli_ranks > 1)
        return cli_usage_error("render", "a receiver plane renders as one process; under mpirun only a SCENE's image is shared "
                               "(docs/SCALE.md)");
    if (r->npos > 1) return cli_usage_error("render", "one source only ('%s' is extra)", r->pos[1]);
    const char *in = r->npos ? r->pos[0] : NULL, *out = r->v[O_OUT];
    double z = NAN, size = NAN;
    long res = 128, sub = -1;
    int json = r->given[O_JSON];
    if (r->given[O_POINT]) sub = 0;
    if (r->given[O_CELLPTS] && !cli_parse_int(r->v[O_CELLPTS], 1, 16, &sub))
        return cli_usage_error("render", "--cell-points wants 1..16, not '%s'", r->v[O_CELLPTS]);
    if (r->given[O_PLANE]) {
        const char *p = r->v[O_PLANE];
        if (strncmp(p, "z=", 2) || !cli_parse_length(p + 2, &z) || !(z > 0))
            return cli_usage_error("render", "--plane wants z=D with D > 0 (e.g. z=0.5 or z=300mm), not '%s'", p);
    }
    if (r->given[O_SIZE] && (!cli_parse_length(r->v[O_SIZE], &size) || !(size > 0)))
        return cli_usage_error("render", "--size wants a positive length, not '%s'", r->v[O_SIZE]);
    if (r->given[O_RES] && !cli_parse_int(r->v[O_RES], 1, 8192, &res))
        return cli_usage_error("render", "--res wants 1..8192, not '%s'", r->v[O_RES]);
    if (!in || !out || !isfinite(z)) return cli_usage_error("render", "needs SOURCE, --plane z=D and -o OUT");
    if (cli_same_file(in, out)) return cli_usage_error("render", "the output '%s' is the input — choose another name", out);
    if (!(cli_has_suffix(out, ".csv") || cli_has_suffix(out, ".png") || cli_has_suffix(out, ".exr")))
        return cli_usage_error("render", "the output's extension picks the format: .csv, .png or .exr ('%s')", out);
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_source s;
    cls_status st = cls_source_open(&s, ctx, in);
    double *E = NULL;
    cls_receiver pl = {z, size, (int)res, sub < 0 ? cls_receiver_default_sub((int)res) : (int)sub};
    double quad = NAN;
    char values[64];
    if (!st) {
        if (!isfinite(size)) pl.size_m = cls_receiver_default_size(s.box, z);
        if (z <= s.box.max.z)
            cls_warn(ctx, in, 0, "the plane z = %g m cuts the source's box (top at z = %g m); values there are not meaningful",
                     z, s.box.max.z);
        E = malloc((size_t)res * res * sizeof(double));
        if (!E) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for a %ld x %ld grid", res, res);
    }
    if (!st) st = cls_source_receiver(&s, ctx, &pl, E, NULL, &quad);
    cls_plane_grid g = {pl.n, pl.size_m, pl.z_m, E, s.quantity == CLS_RADIANCE ? "W/m^2" : "lx"};
    if (!st) st = cls_export_plane(ctx, out, &g);
    if (st) rc = cli_fail(ctx, st);
    else {
        cli_print_warnings(ctx);
        double mx = 0, sum = 0;
        size_t cells = (size_t)res * res;
        for (size_t c = 0; c < cells; c++) { if (E[c] > mx) mx = E[c]; sum += E[c]; }
        double cell = pl.size_m / pl.n;
        if (json) {
            json_object *o = json_object_new_object();
            json_object_object_add(o, "source", json_object_new_string(in));
            json_object_object_add(o, "z_m", cli_json_num(pl.z_m));
            json_object_object_add(o, "size_m", cli_json_num(pl.size_m));
            json_object_object_add(o, "res", json_object_new_int(pl.n));
            json_object_object_add(o, "unit", json_object_new_string(g.unit));
            json_object_object_add(o, "values", json_object_new_string(s.kind == CLS_SRC_TM25 || pl.sub >= 1 ? "cell means" : "point values"));
            if (s.kind != CLS_SRC_TM25) json_object_object_add(o, "points_per_cell", json_object_new_int(pl.sub >= 1 ? pl.sub * pl.sub : 1));
            if (isfinite(quad)) json_object_object_add(o, "quadrature_rel_l2", cli_json_num(quad));
            /* illuminance in lx, or irradiance in W/m^2 for a radiometric source */
            const char *eq = s.quantity == CLS_RADIANCE ? "irradiance" : "illuminance";
            char key[64];
            snprintf(key, sizeof key, "%s_max", eq);
            cli_json_add_unit(o, key, g.unit, mx);
            snprintf(key, sizeof key, "%s_mean", eq);
            cli_json_add_unit(o, key, g.unit, sum / cells);
            cli_json_add_unit(o, "flux_on_plane", cls_quantity_flux_unit(s.quantity), sum * cell * cell);
            json_object_object_add(o, "output", json_object_new_string(out));
            cli_print_json(o);
        } else {
            printf("%s: plane z = %g m, %g m square, %d x %d cells; E max %.6g %s, flux on the plane %.6g %s -> %s\n", in,
                   pl.z_m, pl.size_m, pl.n, pl.n, mx, g.unit, sum * cell * cell, cls_quantity_flux_unit(s.quantity), out);
            printf("  values: %s", cls_receiver_values(&s, &pl, values, sizeof values));
            if (isfinite(quad) && s.kind != CLS_SRC_TM25) printf(", estimated quadrature error %.3g %%", 100 * quad);
            printf("\n");
        }
    }
    free(E);
    cls_source_close(&s);
    cls_ctx_free(ctx);
    return rc;
}

int cmd_render(int argc, char **argv) {
    render_args r;
    memset(&r, 0, sizeof r);
    cli_args a;
    int rc = cli_args_init(&a, "render", render_opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&a)) != CLI_ARGS_END;) {
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_HELP) { render_help(stdout); cli_args_free(&a); return 0; }
        else { r.given[o] = 1; r.v[o] = a.value; }
    }
    r.pos = a.pos;
    r.npos = a.npos;
    /* the first argument picks the form: a .scene file, or a source on a receiver plane */
    if (!rc) rc = r.npos && cli_has_suffix(r.pos[0], ".scene") ? render_scene(&r) : render_plane(&r);
    cli_args_free(&a);
    return rc;
}
