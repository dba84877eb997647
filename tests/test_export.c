/* test_export.c — receiver-plane writers (CSV, EXR, PNG) and the false-colour panels:
 * content, orientation, sizes, the temporary-file discipline on failure. Also writes demo
 * pictures (scratch dir and /tmp/export_sample_panels.png) for a person to look at. */
#include "testutil.h"
#include "cls_export.h"
#include "internal_export.h"

#include <cairo.h>
#include <dirent.h>
#include <openexr.h>
#include <stdint.h>
#include <unistd.h>

static char scratch[1024];

/* fontconfig (reached through cairo's text) keeps a block of its parsed configuration for
 * the life of the process, which LeakSanitizer reports. Matched by library because the
 * default fast unwinder stops inside fontconfig. Read by LeakSanitizer builds only. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void) { return "leak:libfontconfig.so\n"; }

static void join(char *out, size_t cap, const char *dir, const char *name) {
    snprintf(out, cap, "%s/%s", dir, name);
}

/* A fresh empty directory under the scratch dir. */
static const char *fresh_dir(const char *name) {
    static char d[1200];
    join(d, sizeof d, scratch, name);
    DIR *dp = opendir(d);
    if (dp) {
        struct dirent *e;
        char p[1500];
        while ((e = readdir(dp))) {
            if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
            join(p, sizeof p, d, e->d_name);
            if (unlink(p) != 0) rmdir(p);
        }
        closedir(dp);
    } else {
        mkdir(d, 0755);
    }
    return d;
}

static int dir_entries(const char *d) {
    DIR *dp = opendir(d);
    if (!dp) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(dp)))
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) n++;
    closedir(dp);
    return n;
}



static mode_t current_umask(void) {
    mode_t m = umask(022);
    umask(m);
    return m;
}

/* ------------------------------------------------------------------ CSV */

static void test_csv(cls_ctx *ctx) {
    const char *d = fresh_dir("csv");
    char path[1500];
    join(path, sizeof path, d, "plane.csv");
    enum { N = 4 };
    double v[N * N];
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) v[j * N + i] = 100.0 * j + i + 0.25;
    cls_plane_grid g = {N, 0.4, 1.5, v, "lx"};
    CHECK_MSG(cls_export_plane(ctx, path, &g) == CLS_OK, "%s", cls_ctx_message(ctx));
    char *txt = t_read_file(path, NULL);
    CHECK(txt != NULL);
    if (!txt) return;
    CHECK(strncmp(txt, "x_m,y_m,E\n", 10) == 0);
    int rows = 0, ok_order = 1, found = 0;
    char *save = NULL;
    char *line = strtok_r(txt, "\n", &save); /* header */
    while ((line = strtok_r(NULL, "\n", &save))) {
        double x, y, e;
        if (sscanf(line, "%lf,%lf,%lf", &x, &y, &e) != 3) { ok_order = 0; continue; }
        int i = rows % N, j = rows / N; /* x runs fastest */
        double xc = -0.2 + (i + 0.5) * 0.1, yc = -0.2 + (j + 0.5) * 0.1;
        if (fabs(x - xc) > 1e-12 || fabs(y - yc) > 1e-12 || e != v[j * N + i]) ok_order = 0;
        if (fabs(x - -0.05) < 1e-12 && fabs(y - 0.05) < 1e-12) { found = 1; CHECK_NEAR(e, 201.25, 0); }
        rows++;
    }
    CHECK(rows == N * N);
    CHECK(ok_order);
    CHECK(found);
    free(txt);
    /* the finished file has the permissions of an ordinary new file, not mkstemp's 0600 */
    struct stat st;
    CHECK(stat(path, &st) == 0 && (st.st_mode & 0777) == (0666 & ~current_umask()));
    CHECK(dir_entries(d) == 1);

    /* %.9g: a value that needs all nine digits comes back to 1e-9 relative */
    double w = 1.0 / 3.0;
    cls_plane_grid g1 = {1, 1.0, 2.0, &w, NULL};
    CHECK(cls_export_plane(ctx, path, &g1) == CLS_OK);
    txt = t_read_file(path, NULL);
    CHECK(txt && strcmp(txt, "x_m,y_m,E\n0,0,0.333333333\n") == 0);
    free(txt);
}

/* ------------------------------------------------------------------ EXR */

static void test_exr(cls_ctx *ctx) {
    const char *d = fresh_dir("exr");
    char path[1500];
    join(path, sizeof path, d, "plane.exr");
    enum { N = 37 }; /* not a multiple of the 16 lines of a ZIP chunk */
    double v[N * N];
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) v[j * N + i] = 1000.0 * j + i + 0.5;
    cls_plane_grid g = {N, 0.3, 0.75, v, "W/m^2"};
    CHECK_MSG(cls_export_plane(ctx, path, &g) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(dir_entries(d) == 1);

    exr_context_t ex = NULL;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    CHECK(exr_start_read(&ex, path, &init) == EXR_ERR_SUCCESS);
    if (!ex) return;
    int parts = 0;
    CHECK(exr_get_count(ex, &parts) == EXR_ERR_SUCCESS && parts == 1);
    exr_storage_t storage;
    CHECK(exr_get_storage(ex, 0, &storage) == EXR_ERR_SUCCESS && storage == EXR_STORAGE_SCANLINE);
    exr_attr_box2i_t dw;
    CHECK(exr_get_data_window(ex, 0, &dw) == EXR_ERR_SUCCESS);
    CHECK(dw.min.x == 0 && dw.min.y == 0 && dw.max.x == N - 1 && dw.max.y == N - 1);
    const exr_attr_chlist_t *ch = NULL;
    CHECK(exr_get_channels(ex, 0, &ch) == EXR_ERR_SUCCESS && ch && ch->num_channels == 1);
    if (ch && ch->num_channels == 1) {
        CHECK(strcmp(ch->entries[0].name.str, "Y") == 0);
        CHECK(ch->entries[0].pixel_type == EXR_PIXEL_FLOAT);
    }
    double z = 0, size = 0;
    const char *unit = NULL;
    int32_t ulen = 0;
    CHECK(exr_attr_get_double(ex, 0, "clsPlaneZ", &z) == EXR_ERR_SUCCESS && z == 0.75);
    CHECK(exr_attr_get_double(ex, 0, "clsSize", &size) == EXR_ERR_SUCCESS && size == 0.3);
    CHECK(exr_attr_get_string(ex, 0, "clsUnit", &ulen, &unit) == EXR_ERR_SUCCESS && unit &&
          ulen == 5 && strncmp(unit, "W/m^2", 5) == 0);

    float *img = calloc((size_t)N * N, sizeof *img);
    int32_t lpc = 1;
    CHECK(exr_get_scanlines_per_chunk(ex, 0, &lpc) == EXR_ERR_SUCCESS);
    exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
    int live = 0, okdec = 1;
    for (int y = 0; y < N && okdec; y += lpc) {
        exr_chunk_info_t ci;
        if (exr_read_scanline_chunk_info(ex, 0, y, &ci) != EXR_ERR_SUCCESS) { okdec = 0; break; }
        exr_result_t rv = live ? exr_decoding_update(ex, 0, &ci, &dec) : exr_decoding_initialize(ex, 0, &ci, &dec);
        if (rv != EXR_ERR_SUCCESS) { okdec = 0; break; }
        live = 1;
        dec.channels[0].decode_to_ptr = (uint8_t *)(img + (size_t)y * N);
        dec.channels[0].user_pixel_stride = 4;
        dec.channels[0].user_line_stride = 4 * N;
        dec.channels[0].user_data_type = EXR_PIXEL_FLOAT;
        dec.channels[0].user_bytes_per_element = 4;
        if (exr_decoding_choose_default_routines(ex, 0, &dec) != EXR_ERR_SUCCESS ||
            exr_decoding_run(ex, 0, &dec) != EXR_ERR_SUCCESS) okdec = 0;
    }
    if (live) exr_decoding_destroy(ex, &dec);
    CHECK(okdec);
    /* row r of the image is j = N-1-r: row 0 holds the largest y (upright in viewers) */
    int mism = 0;
    for (int r = 0; r < N; r++)
        for (int i = 0; i < N; i++)
            if (img[(size_t)r * N + i] != (float)v[(N - 1 - r) * N + i]) mism++;
    CHECK_MSG(mism == 0, "%d pixels differ", mism);
    CHECK(img[0] == (float)(1000.0 * (N - 1) + 0.5));          /* top left: i=0, j=N-1 */
    CHECK(img[(size_t)(N - 1) * N + N - 1] == (float)(N - 1 + 0.5)); /* bottom right: i=N-1, j=0 */
    free(img);
    exr_finish(&ex);

    /* a value beyond float range is refused rather than written as infinity */
    double big[4] = {1, 2, 1e300, 3};
    cls_plane_grid gb = {2, 0.1, 1, big, "lx"};
    const char *d2 = fresh_dir("exr_big");
    join(path, sizeof path, d2, "big.exr");
    CHECK(cls_export_plane(ctx, path, &gb) == CLS_ERR_INPUT);
    CHECK(strstr(cls_ctx_message(ctx), "i=0, j=1") != NULL);
    CHECK(dir_entries(d2) == 0);
}

/* ------------------------------------------------------------------ PNG */

static int png_size(const char *path, int *w, int *h) {
    size_t len = 0;
    unsigned char *b = (unsigned char *)t_read_file(path, &len);
    int ok = b && len > 24 && memcmp(b, "\x89PNG\r\n\x1a\n", 8) == 0 && memcmp(b + 12, "IHDR", 4) == 0;
    if (ok) {
        *w = (b[16] << 24) | (b[17] << 16) | (b[18] << 8) | b[19];
        *h = (b[20] << 24) | (b[21] << 16) | (b[22] << 8) | b[23];
    }
    free(b);
    return ok;
}

static void rgb_at(cairo_surface_t *s, int x, int y, int rgb[3]) {
    uint32_t px = *(uint32_t *)(cairo_image_surface_get_data(s) + (size_t)y * cairo_image_surface_get_stride(s) + 4 * (size_t)x);
    rgb[0] = (px >> 16) & 255;
    rgb[1] = (px >> 8) & 255;
    rgb[2] = px & 255;
}

static int near_rgb(const int a[3], int r, int g, int b, int tol) {
    return abs(a[0] - r) <= tol && abs(a[1] - g) <= tol && abs(a[2] - b) <= tol;
}

static void test_png(cls_ctx *ctx) {
    const char *d = fresh_dir("png");
    char path[1500];
    join(path, sizeof path, d, "plane.png");
    enum { N = 50 };
    double v[N * N];
    /* bright only in the quadrant x < 0, y > 0: must show top left if +y is up */
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) v[j * N + i] = (i < N / 2 && j >= N / 2) ? 40.0 : 0.0;
    cls_plane_grid g = {N, 0.2, 1.0, v, "lx"};
    CHECK_MSG(cls_export_plane(ctx, path, &g) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(dir_entries(d) == 1);
    int w = 0, h = 0;
    CHECK(png_size(path, &w, &h));
    cls_picture_layout lay;
    CHECK(cls_picture_layout_for(&lay, 1, N, 0, "one line of caption"));
    CHECK_MSG(w == lay.width && h == lay.height, "%d x %d, layout %d x %d", w, h, lay.width, lay.height);
    CHECK(lay.side >= 320 && lay.side % N == 0);
    cairo_surface_t *s = cairo_image_surface_create_from_png(path);
    CHECK(cairo_surface_status(s) == CAIRO_STATUS_SUCCESS);
    if (cairo_surface_status(s) == CAIRO_STATUS_SUCCESS) {
        int tl[3], bl[3], tr[3], corner[3];
        int q = lay.side / 4;
        rgb_at(s, lay.panel_x[0] + q, lay.panel_y + q, tl);
        rgb_at(s, lay.panel_x[0] + q, lay.panel_y + 3 * q, bl);
        rgb_at(s, lay.panel_x[0] + 3 * q, lay.panel_y + q, tr);
        rgb_at(s, 2, 2, corner);
        CHECK_MSG(near_rgb(tl, 253, 231, 37, 2), "top left %d %d %d", tl[0], tl[1], tl[2]); /* viridis(1) */
        CHECK_MSG(near_rgb(bl, 68, 1, 84, 2), "bottom left %d %d %d", bl[0], bl[1], bl[2]); /* viridis(0) */
        CHECK(near_rgb(tr, 68, 1, 84, 2));
        CHECK(near_rgb(corner, 255, 255, 255, 0)); /* white background */
        /* the scale bar: bright at the top, dark at the bottom */
        int bt[3], bb[3];
        rgb_at(s, lay.bar_x + lay.bar_w / 2, lay.panel_y + 1, bt);
        rgb_at(s, lay.bar_x + lay.bar_w / 2, lay.panel_y + lay.side - 2, bb);
        CHECK(near_rgb(bt, 253, 231, 37, 3) && near_rgb(bb, 68, 1, 84, 3));
    }
    cairo_surface_destroy(s);

    /* large n is averaged down into a bounded panel */
    enum { NB = 1500 };
    double *vb = malloc(sizeof *vb * NB * NB);
    for (size_t k = 0; k < (size_t)NB * NB; k++) vb[k] = (double)(k % 7);
    cls_plane_grid gb = {NB, 3.0, 2.0, vb, "W/m^2"};
    join(path, sizeof path, d, "big.png");
    CHECK_MSG(cls_export_plane(ctx, path, &gb) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(cls_picture_layout_for(&lay, 1, NB, 0, "x"));
    CHECK(png_size(path, &w, &h) && w == lay.width && h == lay.height && lay.side <= 840);
    free(vb);

    /* panels: size follows the layout, header and caption included */
    enum { NP = 64 };
    double a[NP * NP], b[NP * NP], c[NP * NP];
    for (int k = 0; k < NP * NP; k++) { a[k] = k % NP; b[k] = k / NP; c[k] = 1.0; }
    cls_panel p[3] = {{"a", {NP, 0.5, 1, a, "lx"}}, {"b", {NP, 0.5, 1, b, "lx"}}, {"c", {NP, 0.5, 1, c, "lx"}}};
    const char *cap = "a caption line";
    join(path, sizeof path, d, "panels.png");
    CHECK_MSG(cls_export_panels_png(ctx, path, p, 3, 0, cap) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(cls_picture_layout_for(&lay, 3, NP, 1, cap));
    CHECK(png_size(path, &w, &h) && w == lay.width && h == lay.height);
    CHECK(lay.side >= 320 && lay.panel_x[1] >= lay.panel_x[0] + lay.side);
    /* a long caption wraps onto more lines and makes the picture taller */
    char longcap[2000] = "";
    for (int k = 0; k < 60; k++) strcat(longcap, "word and more ");
    cls_picture_layout lay2;
    CHECK(cls_picture_layout_for(&lay2, 3, NP, 1, longcap) && lay2.caption_lines > 1 && lay2.height > lay.height);
    CHECK(cls_export_panels_png(ctx, path, p, 3, 0, longcap) == CLS_OK);
    CHECK(png_size(path, &w, &h) && w == lay2.width && h == lay2.height);
}

/* ------------------------------------------------------------------ failures */

static void test_failures(cls_ctx *ctx) {
    char path[1500];
    double v[25];
    for (int k = 0; k < 25; k++) v[k] = k;
    cls_plane_grid g = {5, 0.1, 1, v, "lx"};

    /* unknown extensions */
    const char *d = fresh_dir("fail_ext");
    const char *bad_names[] = {"out.txt", "out", "out.csv.bak", ".png"};
    for (size_t k = 0; k < sizeof bad_names / sizeof *bad_names; k++) {
        join(path, sizeof path, d, bad_names[k]);
        CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_USAGE);
        const char *m = cls_ctx_message(ctx);
        CHECK_MSG(strstr(m, ".csv") && strstr(m, ".exr") && strstr(m, ".png") && strstr(m, " — "), "%s", m);
    }
    CHECK(dir_entries(d) == 0 && !t_file_exists(path));
    join(path, sizeof path, d, "OUT.CSV"); /* extensions are case-blind */
    CHECK(cls_export_plane(ctx, path, &g) == CLS_OK);
    CHECK(dir_entries(d) == 1);

    /* NaN and infinity, for every format; the message names the cell */
    d = fresh_dir("fail_nan");
    const char *exts[] = {"csv", "exr", "png"};
    for (int k = 0; k < 3; k++) {
        char name[32];
        snprintf(name, sizeof name, "nan.%s", exts[k]);
        join(path, sizeof path, d, name);
        v[3 * 5 + 2] = NAN;
        CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_INPUT);
        CHECK_MSG(strstr(cls_ctx_message(ctx), "i=2, j=3") && strstr(cls_ctx_message(ctx), "NaN"), "%s", cls_ctx_message(ctx));
        v[3 * 5 + 2] = INFINITY;
        CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_INPUT);
        CHECK(strstr(cls_ctx_message(ctx), "infinite") != NULL);
        v[3 * 5 + 2] = 17;
    }
    CHECK(dir_entries(d) == 0);

    /* limits */
    g.n = 0;
    join(path, sizeof path, d, "n0.csv");
    CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_LIMIT);
    g.n = 5;
    cls_limits *lim = cls_ctx_limits(ctx);
    size_t old = lim->max_image_pixels;
    lim->max_image_pixels = 24;
    CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_LIMIT);
    CHECK(strstr(cls_ctx_message(ctx), "max_image_pixels") != NULL);
    lim->max_image_pixels = old;
    g.size_m = -1;
    CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_USAGE);
    g.size_m = 0.1;
    CHECK(dir_entries(d) == 0);

    /* a failed write leaves an existing destination untouched; a good one replaces it */
    join(path, sizeof path, d, "keep.csv");
    CHECK(cls_export_plane(ctx, path, &g) == CLS_OK);
    char *before = t_read_file(path, NULL);
    v[0] = NAN;
    CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_INPUT);
    v[0] = 0;
    char *after = t_read_file(path, NULL);
    CHECK(before && after && strcmp(before, after) == 0);
    free(after);
    v[0] = 99;
    CHECK(cls_export_plane(ctx, path, &g) == CLS_OK);
    after = t_read_file(path, NULL);
    CHECK(after && strstr(after, ",99\n") != NULL);
    free(before);
    free(after);
    v[0] = 0;
    CHECK(dir_entries(d) == 1);

    /* unwritable destinations fail with CLS_ERR_IO and leave nothing behind */
    d = fresh_dir("fail_io");
    join(path, sizeof path, d, "missing/out.csv");
    CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_IO);
    CHECK_MSG(strstr(cls_ctx_message(ctx), "missing/out.csv") && strstr(cls_ctx_message(ctx), " — "), "%s", cls_ctx_message(ctx));
    char sub[1500];
    join(sub, sizeof sub, d, "file");
    FILE *f = fopen(sub, "w");
    if (f) fclose(f);
    join(path, sizeof path, d, "file/out.png");
    CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_IO);
    /* the destination is a directory: refused before anything is written (an output replaces
     * only a regular file, cls_check_output; before that check the rename failed at the end) */
    for (int k = 0; k < 3; k++) {
        char name[32];
        snprintf(name, sizeof name, "isdir.%s", exts[k]);
        join(path, sizeof path, d, name);
        mkdir(path, 0755);
        CHECK_MSG(cls_export_plane(ctx, path, &g) == CLS_ERR_USAGE && strstr(cls_ctx_message(ctx), "a directory"),
                  "%s: %s", exts[k], cls_ctx_message(ctx));
    }
    CHECK(dir_entries(d) == 4); /* "file" and the three directories: no temporaries */
    char ro[1500];
    join(ro, sizeof ro, d, "readonly");
    mkdir(ro, 0755);
    chmod(ro, 0555);
    if (geteuid() != 0) { /* root writes anywhere */
        for (int k = 0; k < 3; k++) {
            char name[32];
            snprintf(name, sizeof name, "readonly/out.%s", exts[k]);
            join(path, sizeof path, d, name);
            CHECK(cls_export_plane(ctx, path, &g) == CLS_ERR_IO);
            CHECK(strstr(cls_ctx_message(ctx), "permission") != NULL);
        }
        CHECK(dir_entries(ro) == 0);
    }
    chmod(ro, 0755);

    /* panels */
    d = fresh_dir("fail_panels");
    cls_panel p[2] = {{"one", g}, {"two", g}};
    join(path, sizeof path, d, "p.csv");
    CHECK(cls_export_panels_png(ctx, path, p, 2, 0, NULL) == CLS_ERR_USAGE);
    join(path, sizeof path, d, "p.png");
    CHECK(cls_export_panels_png(ctx, path, p, 0, 0, NULL) == CLS_ERR_USAGE);
    CHECK(cls_export_panels_png(ctx, path, p, 2, NAN, NULL) == CLS_ERR_USAGE);
    double v2[16] = {0};
    p[1].grid.n = 4;
    p[1].grid.value = v2;
    CHECK(cls_export_panels_png(ctx, path, p, 2, 0, NULL) == CLS_ERR_USAGE);
    p[1].grid = g;
    p[1].grid.unit = "W/m^2";
    CHECK(cls_export_panels_png(ctx, path, p, 2, 0, NULL) == CLS_ERR_USAGE);
    p[1].grid = g;
    double v3[25] = {0};
    v3[24] = NAN;
    p[1].grid.value = v3;
    CHECK(cls_export_panels_png(ctx, path, p, 2, 0, NULL) == CLS_ERR_INPUT);
    CHECK_MSG(strstr(cls_ctx_message(ctx), "panel 2") && strstr(cls_ctx_message(ctx), "i=4, j=4"), "%s", cls_ctx_message(ctx));
    CHECK(dir_entries(d) == 0);
}

/* ------------------------------------------------------------------ demo pictures */

static double gauss(double x, double y, double x0, double y0, double s) {
    return exp(-((x - x0) * (x - x0) + (y - y0) * (y - y0)) / (2 * s * s));
}

static double rel_l2(const double *a, const double *r, size_t n) {
    double num = 0, den = 0;
    for (size_t k = 0; k < n; k++) { num += (a[k] - r[k]) * (a[k] - r[k]); den += r[k] * r[k]; }
    return sqrt(num / den);
}

static void demo(cls_ctx *ctx) {
    enum { N = 96 };
    const double size = 0.3, z = 0.5;
    static double spot[N * N], blur[N * N], point[N * N];
    for (int j = 0; j < N; j++)
        for (int i = 0; i < N; i++) {
            double x = -size / 2 + (i + 0.5) * size / N, y = -size / 2 + (j + 0.5) * size / N;
            /* an off-centre spot, so a mirrored picture would be obvious (x = 30 mm, y = 20 mm) */
            spot[j * N + i] = 1200.0 * gauss(x, y, 0.03, 0.02, 0.018);
            /* the same flux spread wider: the Gaussian convolved with a 15 mm Gaussian */
            double s2 = sqrt(0.018 * 0.018 + 0.015 * 0.015);
            blur[j * N + i] = 1200.0 * (0.018 * 0.018) / (s2 * s2) * gauss(x, y, 0.03, 0.02, s2);
            /* a point-like spot: 5 mm wide, the same peak, a little off the first one */
            point[j * N + i] = 1200.0 * gauss(x, y, -0.04, -0.05, 0.005);
        }
    cls_panel p[3] = {
        {"Gaussian spot", {N, size, z, spot, "lx"}},
        {"Blurred (15 mm)", {N, size, z, blur, "lx"}},
        {"Point-like spot", {N, size, z, point, "lx"}},
    };
    char cap[256];
    snprintf(cap, sizeof cap, "Relative L2 error against the spot: blurred %.3f, point-like %.3f. "
             "Shared scale; %d × %d cells of %.3g mm.",
             rel_l2(blur, spot, N * N), rel_l2(point, spot, N * N), N, N, 1000 * size / N);
    char path[1500];
    join(path, sizeof path, scratch, "demo_panels.png");
    CHECK_MSG(cls_export_panels_png(ctx, path, p, 3, 0, cap) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK_MSG(cls_export_panels_png(ctx, "/tmp/export_sample_panels.png", p, 3, 0, cap) == CLS_OK, "%s", cls_ctx_message(ctx));
    join(path, sizeof path, scratch, "demo_plane.png");
    CHECK_MSG(cls_export_plane(ctx, path, &p[0].grid) == CLS_OK, "%s", cls_ctx_message(ctx));

    /* metres on the axes and an engineering exponent on the scale */
    static double wide[64 * 64];
    for (int j = 0; j < 64; j++)
        for (int i = 0; i < 64; i++) {
            double x = -2.5 + (i + 0.5) * 5.0 / 64, y = -2.5 + (j + 0.5) * 5.0 / 64;
            wide[j * 64 + i] = 3.2e5 * gauss(x, y, -0.8, 0.5, 0.9);
        }
    cls_plane_grid gw = {64, 5.0, 3.0, wide, "W/m^2"};
    join(path, sizeof path, scratch, "demo_plane_wide.png");
    CHECK_MSG(cls_export_plane(ctx, path, &gw) == CLS_OK, "%s", cls_ctx_message(ctx));
    printf("demo pictures: %s/demo_panels.png, %s/demo_plane.png, %s/demo_plane_wide.png, /tmp/export_sample_panels.png\n",
           scratch, scratch, scratch);
}

int main(void) {
    snprintf(scratch, sizeof scratch, "%s/export", t_tmpdir());
    mkdir(scratch, 0755);
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) { fprintf(stderr, "cannot create a context\n"); return 1; }
    test_csv(ctx);
    test_exr(ctx);
    test_png(ctx);
    test_failures(ctx);
    demo(ctx);
    cls_ctx_free(ctx);
    cairo_debug_reset_static_data();
    return t_report("test_export");
}
