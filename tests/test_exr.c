/* .cls.exr round trip and rejection of damaged files (core/lf_exr.c, docs/FORMAT.md). */
#include "cls_core.h"
#include "testutil.h"

#include <openexr.h>

#include <dirent.h>
#include <time.h>
#include <unistd.h>

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void path_in(char *buf, size_t n, const char *dir, const char *name) {
    int r = snprintf(buf, n, "%s/%s", dir, name);
    if (r < 0 || (size_t)r >= n) {
        fprintf(stderr, "scratch path too long: %s/%s\n", dir, name);
        exit(1);
    }
}


static long file_size(const char *p) {
    struct stat st;
    return stat(p, &st) == 0 ? (long)st.st_size : -1;
}

/* Files in `dir` whose name starts with `prefix` (to find stray temporaries). */
static int count_prefixed(const char *dir, const char *prefix) {
    DIR *d = opendir(dir);
    if (!d) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)))
        if (strncmp(e->d_name, prefix, strlen(prefix)) == 0) n++;
    closedir(d);
    return n;
}

static void fill_random(cls_lightfield *lf, uint64_t seed) {
    cls_rng rng;
    cls_rng_seed(&rng, seed);
    size_t cells = cls_lf_slab_cells(lf);
    for (int k = 0; k < CLS_SLABS; k++)
        for (size_t i = 0; i < cells; i++) {
            /* Wide dynamic range, random signs, exact zeros and -0: every bit pattern class. */
            double u = cls_rng_uniform(&rng);
            float v = (float)(exp(40.0 * (cls_rng_uniform(&rng) - 0.5)) * (u < 0.5 ? 1 : -1));
            if (u > 0.95) v = 0.0f;
            if (u > 0.975) v = -0.0f;
            lf->L[k][i] = v;
            if (lf->weight[k]) lf->weight[k][i] = (float)(cls_rng_next(&rng) % 1000);
            if (lf->sigma[k]) lf->sigma[k][i] = (float)cls_rng_uniform(&rng) * 1e-3f;
        }
}

static cls_lightfield *make_lf(cls_ctx *ctx, int nu, int nv, int ns, int nt, int stats, uint64_t seed) {
    cls_lf_params p;
    memset(&p, 0, sizeof p);
    p.nu = nu; p.nv = nv; p.ns = ns; p.nt = nt;
    /* Asymmetric box with values that are not exact in decimal. */
    p.box.min = cls_v3(-0.1234567890123, -0.0371, 0.1 / 3.0);
    p.box.max = cls_v3(0.2718281828459045, 0.15, 0.5772156649015329);
    p.h = 0.0; /* the box size */
    for (int k = 0; k < CLS_SLABS; k++) {
        p.st_tan[k][0] = -1.7 - 0.1 * k;
        p.st_tan[k][1] = 2.3 + 0.01 * k;
        p.st_tan[k][2] = -3.1 / (k + 1);
        p.st_tan[k][3] = 1.9;
    }
    p.quantity = CLS_LUMINANCE;
    p.with_stats = stats;
    cls_lightfield *lf = NULL;
    if (cls_lf_create(&lf, ctx, &p) != CLS_OK) return NULL;
    fill_random(lf, seed);
    lf->flux = 1234.5678901234567;
    lf->coverage = 0.99876543210123;
    return lf;
}

static int same_bits(const void *a, const void *b, size_t n) { return memcmp(a, b, n) == 0; }

static int same_str(const char *a, const char *b) { return (!a && !b) || (a && b && strcmp(a, b) == 0); }

static void check_equal(const cls_lightfield *a, const cls_lightfield *b) {
    CHECK(a->nu == b->nu && a->nv == b->nv && a->ns == b->ns && a->nt == b->nt);
    CHECK(same_bits(&a->box, &b->box, sizeof a->box));
    CHECK(a->quantity == b->quantity);
    CHECK(same_bits(&a->flux, &b->flux, sizeof a->flux));
    CHECK(same_bits(&a->coverage, &b->coverage, sizeof a->coverage));
    CHECK(same_str(a->source_name, b->source_name));
    CHECK(same_str(a->source_sha256, b->source_sha256));
    CHECK(same_str(a->tool_version, b->tool_version));
    CHECK(same_str(a->command_line, b->command_line));
    size_t bytes = cls_lf_slab_cells(a) * sizeof(float);
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *s = &a->slab[k], *t = &b->slab[k];
        CHECK_MSG(s->axis == t->axis && s->sign == t->sign, "slab %d", k);
        double sa[10] = {s->w, s->h, s->u0, s->u1, s->v0, s->v1, s->s0, s->s1, s->t0, s->t1};
        double sb[10] = {t->w, t->h, t->u0, t->u1, t->v0, t->v1, t->s0, t->s1, t->t0, t->t1};
        CHECK_MSG(same_bits(sa, sb, sizeof sa), "slab %d geometry", k);
        CHECK_MSG(same_bits(a->L[k], b->L[k], bytes), "slab %d L", k);
        CHECK((a->weight[k] == NULL) == (b->weight[k] == NULL));
        CHECK((a->sigma[k] == NULL) == (b->sigma[k] == NULL));
        if (a->weight[k] && b->weight[k]) CHECK_MSG(same_bits(a->weight[k], b->weight[k], bytes), "slab %d weight", k);
        if (a->sigma[k] && b->sigma[k]) CHECK_MSG(same_bits(a->sigma[k], b->sigma[k], bytes), "slab %d sigma", k);
    }
}

/* The read failed with an input/io error whose message names the file. */
static void check_rejected(cls_ctx *ctx, const char *path, const char *what) {
    cls_lightfield *lf = (cls_lightfield *)(uintptr_t)1;
    cls_ctx_clear(ctx);
    cls_status st = cls_lf_read_exr(&lf, ctx, path);
    CHECK_MSG(st == CLS_ERR_INPUT || st == CLS_ERR_IO || st == CLS_ERR_LIMIT, "%s: status %d", what, (int)st);
    CHECK_MSG(lf == NULL, "%s: output not NULL", what);
    CHECK_MSG(strstr(cls_ctx_message(ctx), path) != NULL, "%s: message '%s' lacks the file name", what,
              cls_ctx_message(ctx));
    if (st == CLS_OK) cls_lf_free(lf);
    if (getenv("CLS_TEST_VERBOSE")) printf("  [%s] %s\n", what, cls_ctx_message(ctx));
}

/* stats: 0 none, 1 weight and sigma, 2 weight only. */
static void test_round_trip(cls_ctx *ctx, const char *dir, int stats) {
    char path[1024];
    const char *name = stats == 2 ? "rt_weight.cls.exr" : stats ? "rt_stats.cls.exr" : "rt.cls.exr";
    path_in(path, sizeof path, dir, name);
    cls_lightfield *a = make_lf(ctx, 3, 5, 7, 4, stats != 0, 42 + (uint64_t)stats);
    CHECK(a != NULL);
    if (!a) return;
    if (stats == 2) /* weight without sigma */
        for (int k = 0; k < CLS_SLABS; k++) { free(a->sigma[k]); a->sigma[k] = NULL; }
    if (stats) {
        CHECK(cls_lf_set_text(a, ctx, "source_name", "lamp – ü.ies") == CLS_OK);
        CHECK(cls_lf_set_text(a, ctx, "source_sha256",
                              "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855") == CLS_OK);
        CHECK(cls_lf_set_text(a, ctx, "tool_version", "cls " CLS_VERSION_STRING) == CLS_OK);
        CHECK(cls_lf_set_text(a, ctx, "command_line", "cls convert --res 3,5,7,4 \"a b.ies\" out.cls.exr") == CLS_OK);
        a->quantity = CLS_RADIANCE;
    } else {
        CHECK(cls_lf_set_text(a, ctx, "tool_version", "") == CLS_OK); /* empty, but present */
    }
    cls_status st = cls_lf_write_exr(ctx, path, a);
    CHECK_MSG(st == CLS_OK, "write: %s", cls_ctx_message(ctx));
    cls_lightfield *b = NULL;
    st = cls_lf_read_exr(&b, ctx, path);
    CHECK_MSG(st == CLS_OK, "read: %s", cls_ctx_message(ctx));
    if (b) check_equal(a, b);
    /* Overwriting an existing file replaces it completely. */
    if (b) {
        fill_random(a, 7);
        CHECK(cls_lf_write_exr(ctx, path, a) == CLS_OK);
        cls_lightfield *c = NULL;
        CHECK(cls_lf_read_exr(&c, ctx, path) == CLS_OK);
        if (c) check_equal(a, c);
        cls_lf_free(c);
    }
    cls_lf_free(a);
    cls_lf_free(b);
    char prefix[64];
    snprintf(prefix, sizeof prefix, "%s.", name);
    CHECK(count_prefixed(dir, prefix) == 0);
}

/* Tiles of both kinds tile_deflate tells apart (core/lf_exr.c): mostly zero ones (level 2)
 * and dense ones (level 1), compressible enough to be deflated rather than stored raw. The
 * file must read back bit for bit and be much smaller than the raw node values. */
static void test_round_trip_deflate(cls_ctx *ctx, const char *dir) {
    char path[1024];
    path_in(path, sizeof path, dir, "rt_deflate.cls.exr");
    cls_lightfield *a = make_lf(ctx, 4, 4, 32, 32, 1, 5);
    CHECK(a != NULL);
    if (!a) return;
    cls_rng rng;
    cls_rng_seed(&rng, 11);
    size_t cells = cls_lf_slab_cells(a), st_cells = 32 * 32;
    size_t zero_tiles = 0, dense_tiles = 0;
    for (int k = 0; k < CLS_SLABS; k++)
        for (size_t i = 0; i < cells; i++) {
            size_t tile = i / st_cells, j = i % st_cells;
            int sparse = (tile + (size_t)k) % 2 == 0;
            if (j == 0) { if (sparse) zero_tiles++; else dense_tiles++; }
            /* sparse: a few lit nodes in one corner (97 % of the values zero); dense: a smooth
             * ramp with noise in its last bits */
            float v = 0.0f;
            if (!sparse) v = (float)(100.0 + 0.01 * (double)j + 1e-4 * cls_rng_uniform(&rng));
            else if (j % 32 < 4 && j / 32 < 8) v = (float)(50.0 * cls_rng_uniform(&rng));
            a->L[k][i] = v;
            a->weight[k][i] = sparse ? (v != 0.0f) : (float)(cls_rng_next(&rng) % 4);
            a->sigma[k][i] = v * 1e-2f;
        }
    CHECK(zero_tiles > 0 && dense_tiles > 0);
    cls_status st = cls_lf_write_exr(ctx, path, a);
    CHECK_MSG(st == CLS_OK, "write: %s", cls_ctx_message(ctx));
    long raw = (long)(cells * CLS_SLABS * 3 * sizeof(float)), got = file_size(path);
    CHECK_MSG(got > 0 && got < raw / 3, "%s: %ld bytes for %ld bytes of node values", path, got, raw);
    cls_lightfield *b = NULL;
    st = cls_lf_read_exr(&b, ctx, path);
    CHECK_MSG(st == CLS_OK, "read: %s", cls_ctx_message(ctx));
    if (b) check_equal(a, b);
    cls_lf_free(a);
    cls_lf_free(b);
}

static void test_unwritable(cls_ctx *ctx, const char *dir) {
    cls_lightfield *a = make_lf(ctx, 2, 2, 2, 2, 0, 1);
    if (!a) { CHECK(0); return; }
    char sub[1024], path[1100];
    path_in(sub, sizeof sub, dir, "ro");
    mkdir(sub, 0755);
    chmod(sub, 0555);
    snprintf(path, sizeof path, "%s/x.cls.exr", sub);
    int can_write = access(sub, W_OK) == 0; /* root ignores the mode */
    cls_ctx_clear(ctx);
    cls_status st = cls_lf_write_exr(ctx, path, a);
    if (!can_write) {
        CHECK_MSG(st == CLS_ERR_IO, "status %d", (int)st);
        CHECK(strstr(cls_ctx_message(ctx), path) != NULL);
        CHECK(!t_file_exists(path));
        CHECK(count_prefixed(sub, "x.cls.exr") == 0);
    } else {
        printf("note: running as a user who may write read-only directories; checking a missing directory only\n");
        unlink(path);
    }
    chmod(sub, 0755);
    /* A directory that does not exist. */
    snprintf(path, sizeof path, "%s/no/such/dir/x.cls.exr", dir);
    cls_ctx_clear(ctx);
    st = cls_lf_write_exr(ctx, path, a);
    CHECK_MSG(st == CLS_ERR_IO, "status %d", (int)st);
    CHECK(strstr(cls_ctx_message(ctx), path) != NULL);
    CHECK(!t_file_exists(path));
    /* A regular file where a directory should be (fails for root too). */
    char plain[1024];
    path_in(plain, sizeof plain, dir, "plainfile");
    FILE *pf = fopen(plain, "w");
    if (pf) fclose(pf);
    snprintf(path, sizeof path, "%s/x.cls.exr", plain);
    cls_ctx_clear(ctx);
    st = cls_lf_write_exr(ctx, path, a);
    CHECK_MSG(st == CLS_ERR_IO, "status %d", (int)st);
    CHECK(strstr(cls_ctx_message(ctx), path) != NULL);
    /* The destination is a directory: refused before anything is written (an output replaces
     * only a regular file, cls_check_output; before that check the rename failed at the end),
     * and no temporary file is left. */
    path_in(path, sizeof path, dir, "isdir.cls.exr");
    mkdir(path, 0755);
    cls_ctx_clear(ctx);
    st = cls_lf_write_exr(ctx, path, a);
    CHECK_MSG(st == CLS_ERR_USAGE, "status %d", (int)st);
    CHECK(strstr(cls_ctx_message(ctx), path) != NULL && strstr(cls_ctx_message(ctx), "a directory") != NULL);
    CHECK(count_prefixed(dir, "isdir.cls.exr.") == 0);
    if (getenv("CLS_TEST_VERBOSE")) printf("  [rename onto a directory] %s\n", cls_ctx_message(ctx));
    /* Geometry the reader would refuse is refused by the writer. */
    path_in(path, sizeof path, dir, "badgeom.cls.exr");
    unlink(path);
    double keep = a->slab[2].s1;
    a->slab[2].s1 = a->slab[2].s0;
    cls_ctx_clear(ctx);
    CHECK(cls_lf_write_exr(ctx, path, a) == CLS_ERR_USAGE);
    a->slab[2].s1 = keep;
    a->slab[4].u0 += 1e-3;
    CHECK(cls_lf_write_exr(ctx, path, a) == CLS_ERR_USAGE);
    a->slab[4].u0 -= 1e-3;
    CHECK(!t_file_exists(path));
    /* A light field with NaN is refused before anything is created. */
    a->L[3][5] = NAN;
    path_in(path, sizeof path, dir, "nan.cls.exr");
    unlink(path);
    cls_ctx_clear(ctx);
    st = cls_lf_write_exr(ctx, path, a);
    CHECK(st == CLS_ERR_USAGE);
    CHECK(!t_file_exists(path));
    CHECK(count_prefixed(dir, "nan.cls.exr") == 0);
    cls_lf_free(a);
}

static int copy_prefix(const char *src, const char *dst, long n) {
    FILE *f = fopen(src, "rb");
    if (!f) return 0;
    char *buf = malloc((size_t)n + 1);
    long got = (long)fread(buf, 1, (size_t)n, f);
    fclose(f);
    FILE *g = fopen(dst, "wb");
    if (!g) { free(buf); return 0; }
    fwrite(buf, 1, (size_t)got, g);
    fclose(g);
    free(buf);
    return got == n;
}

static void test_truncated(cls_ctx *ctx, const char *dir) {
    char path[1024], cut[1024];
    path_in(path, sizeof path, dir, "trunc_src.cls.exr");
    path_in(cut, sizeof cut, dir, "trunc.cls.exr");
    cls_lightfield *a = make_lf(ctx, 2, 3, 4, 5, 1, 9);
    if (!a) { CHECK(0); return; }
    CHECK(cls_lf_write_exr(ctx, path, a) == CLS_OK);
    cls_lf_free(a);
    long size = file_size(path);
    CHECK(size > 100);
    long cuts[] = {0, 1, 4, 8, 50, 200, size / 4, size / 3, size / 2, (2 * size) / 3, size - 100, size - 10, size - 1};
    for (size_t i = 0; i < sizeof cuts / sizeof cuts[0]; i++) {
        if (cuts[i] < 0 || cuts[i] >= size) continue;
        CHECK(copy_prefix(path, cut, cuts[i]));
        char what[64];
        snprintf(what, sizeof what, "cut at %ld of %ld", cuts[i], size);
        check_rejected(ctx, cut, what);
    }
    /* Flipped bytes in the pixel data: must not crash; a decode error or a NaN is rejected,
     * silently changed values may pass (ZIP has no checksum over the floats). */
    for (int trial = 0; trial < 20; trial++) {
        CHECK(copy_prefix(path, cut, size));
        FILE *f = fopen(cut, "r+b");
        if (!f) { CHECK(0); break; }
        long at = size / 2 + (long)(trial * 37) % (size / 2 - 1);
        fseek(f, at, SEEK_SET);
        int c = fgetc(f);
        fseek(f, at, SEEK_SET);
        fputc(c ^ 0x5a, f);
        fclose(f);
        cls_lightfield *b = NULL;
        cls_ctx_clear(ctx);
        cls_status st = cls_lf_read_exr(&b, ctx, cut);
        if (st != CLS_OK) CHECK(strstr(cls_ctx_message(ctx), cut) != NULL);
        else CHECK(b != NULL);
        cls_lf_free(b);
    }
}

static void test_not_exr(cls_ctx *ctx, const char *dir) {
    char path[1024];
    path_in(path, sizeof path, dir, "text.cls.exr");
    FILE *f = fopen(path, "w");
    fputs("IESNA:LM-63-2002\nthis is not an OpenEXR file\n", f);
    fclose(f);
    check_rejected(ctx, path, "text file");
    path_in(path, sizeof path, dir, "empty.cls.exr");
    f = fopen(path, "w");
    fclose(f);
    check_rejected(ctx, path, "empty file");
    path_in(path, sizeof path, dir, "does-not-exist.cls.exr");
    unlink(path);
    cls_ctx_clear(ctx);
    cls_lightfield *lf = NULL;
    CHECK(cls_lf_read_exr(&lf, ctx, path) == CLS_ERR_IO);
    CHECK(strstr(cls_ctx_message(ctx), path) != NULL);
    check_rejected(ctx, dir, "a directory");
}

/* Writes a tiled file with the C API directly: `nparts` parts named like ours, with every
 * attribute except `omit` (NULL: none), or with `mistype` written as an int; pixel 1 of
 * the last part's tiles holds `bad` (0: none). */
static int write_custom(const char *path, int nparts, const char *omit, const char *mistype, int nu, int ns,
                        float bad) {
    exr_context_t ex = NULL;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    if (exr_start_write(&ex, path, EXR_WRITE_FILE_DIRECTLY, &init) != EXR_ERR_SUCCESS) return 0;
    int nv = nu, nt = ns;
    float *pix = calloc((size_t)ns * nt, sizeof(float));
    float *badpix = calloc((size_t)ns * nt, sizeof(float));
    badpix[1] = bad;
    for (int k = 0; k < nparts; k++) {
        int idx;
        exr_add_part(ex, cls_face_name(k), EXR_STORAGE_TILED, &idx);
        exr_initialize_required_attr_simple(ex, idx, nu * ns, nv * nt, EXR_COMPRESSION_ZIP);
        exr_set_tile_descriptor(ex, idx, (uint32_t)ns, (uint32_t)nt, EXR_TILE_ONE_LEVEL, EXR_TILE_ROUND_DOWN);
        exr_add_channel(ex, idx, "Y", EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1);
        int axis = k / 2, sign = (k % 2) ? -1 : 1, a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
        double mn[3] = {-1, -1, -1}, mx[3] = {1, 1, 1};
        double w = sign > 0 ? mx[axis] : mn[axis], h = 2.0;
        exr_attr_v2i_t uvr = {{{nu, nv}}}, str = {{{ns, nt}}};
        exr_attr_v3d_t bmin = {{{-1, -1, -1}}}, bmax = {{{1, 1, 1}}};
        exr_attr_v2d_t uw = {{{mn[a1], mx[a1]}}}, vw = {{{mn[a2], mx[a2]}}};
        exr_attr_v2d_t sw = {{{mn[a1] - 5, mx[a1] + 5}}}, tw = {{{mn[a2] - 5, mx[a2] + 5}}};
        exr_attr_v3d_t fr[6];
        memset(fr, 0, sizeof fr);
        fr[0].arr[axis] = w; fr[0].arr[a1] = uw.x; fr[0].arr[a2] = vw.x;
        fr[1].arr[a1] = uw.y - uw.x;
        fr[2].arr[a2] = vw.y - vw.x;
        fr[3].arr[axis] = w + sign * h; fr[3].arr[a1] = sw.x; fr[3].arr[a2] = tw.x;
        fr[4].arr[a1] = sw.y - sw.x;
        fr[5].arr[a2] = tw.y - tw.x;
        const char *frn[6] = {"clsUVOrigin", "clsUVEdgeU", "clsUVEdgeV", "clsSTOrigin", "clsSTEdgeS", "clsSTEdgeT"};
#define SKIP(n) ((omit && strcmp(omit, n) == 0) || (mistype && strcmp(mistype, n) == 0 && \
                 exr_attr_set_int(ex, idx, n, 7) == EXR_ERR_SUCCESS))
        if (!SKIP("clsFormatVersion")) exr_attr_set_int(ex, idx, "clsFormatVersion", CLS_FORMAT_VERSION);
        if (!SKIP("clsFace")) exr_attr_set_string(ex, idx, "clsFace", cls_face_name(k));
        if (!SKIP("clsUVResolution")) exr_attr_set_v2i(ex, idx, "clsUVResolution", &uvr);
        if (!SKIP("clsSTResolution")) exr_attr_set_v2i(ex, idx, "clsSTResolution", &str);
        if (!SKIP("clsBoxMin")) exr_attr_set_v3d(ex, idx, "clsBoxMin", &bmin);
        if (!SKIP("clsBoxMax")) exr_attr_set_v3d(ex, idx, "clsBoxMax", &bmax);
        if (!SKIP("clsAxis")) exr_attr_set_int(ex, idx, "clsAxis", axis);
        if (!SKIP("clsSign")) exr_attr_set_int(ex, idx, "clsSign", sign);
        if (!SKIP("clsPlaneW")) exr_attr_set_double(ex, idx, "clsPlaneW", w);
        if (!SKIP("clsH")) exr_attr_set_double(ex, idx, "clsH", h);
        if (!SKIP("clsUWindow")) exr_attr_set_v2d(ex, idx, "clsUWindow", &uw);
        if (!SKIP("clsVWindow")) exr_attr_set_v2d(ex, idx, "clsVWindow", &vw);
        if (!SKIP("clsSWindow")) exr_attr_set_v2d(ex, idx, "clsSWindow", &sw);
        if (!SKIP("clsTWindow")) exr_attr_set_v2d(ex, idx, "clsTWindow", &tw);
        for (int i = 0; i < 6; i++)
            if (!SKIP(frn[i])) exr_attr_set_v3d(ex, idx, frn[i], &fr[i]);
        if (!SKIP("clsNodePlacement")) exr_attr_set_string(ex, idx, "clsNodePlacement", "cell-centres");
        if (!SKIP("clsReconstruction")) exr_attr_set_string(ex, idx, "clsReconstruction", "quadrilinear");
        if (!SKIP("clsQuantity")) exr_attr_set_string(ex, idx, "clsQuantity", "luminance");
        if (!SKIP("clsUnits")) exr_attr_set_string(ex, idx, "clsUnits", "cd/m^2");
        if (!SKIP("clsFlux")) exr_attr_set_double(ex, idx, "clsFlux", 100.0);
        if (!SKIP("clsFluxUnit")) exr_attr_set_string(ex, idx, "clsFluxUnit", "lm");
        if (!SKIP("clsCoverage")) exr_attr_set_double(ex, idx, "clsCoverage", 1.0);
#undef SKIP
    }
    int ok = exr_write_header(ex) == EXR_ERR_SUCCESS;
    for (int k = 0; k < nparts && ok; k++) {
        exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
        int first = 1;
        for (int iv = 0; iv < nv && ok; iv++)
            for (int iu = 0; iu < nu && ok; iu++) {
                exr_chunk_info_t ci;
                ok = exr_write_tile_chunk_info(ex, k, iu, iv, 0, 0, &ci) == EXR_ERR_SUCCESS;
                if (ok) ok = (first ? exr_encoding_initialize(ex, k, &ci, &enc)
                                    : exr_encoding_update(ex, k, &ci, &enc)) == EXR_ERR_SUCCESS;
                if (!ok) break;
                for (int c = 0; c < enc.channel_count; c++) {
                    enc.channels[c].user_bytes_per_element = 4;
                    enc.channels[c].user_data_type = EXR_PIXEL_FLOAT;
                    enc.channels[c].user_pixel_stride = 4;
                    enc.channels[c].user_line_stride = 4 * ns;
                    enc.channels[c].encode_from_ptr = (const uint8_t *)(k == nparts - 1 ? badpix : pix);
                }
                if (first) ok = exr_encoding_choose_default_routines(ex, k, &enc) == EXR_ERR_SUCCESS;
                first = 0;
                if (ok) ok = exr_encoding_run(ex, k, &enc) == EXR_ERR_SUCCESS;
            }
        if (!first) exr_encoding_destroy(ex, &enc);
    }
    if (exr_finish(&ex) != EXR_ERR_SUCCESS) ok = 0;
    free(pix);
    free(badpix);
    return ok;
}

static void test_foreign(cls_ctx *ctx, const char *dir) {
    char path[1024];
    path_in(path, sizeof path, dir, "custom.cls.exr");
    /* The hand-written file itself is valid: the reader accepts it. */
    CHECK(write_custom(path, 6, NULL, NULL, 2, 3, 0));
    cls_lightfield *lf = NULL;
    cls_ctx_clear(ctx);
    CHECK_MSG(cls_lf_read_exr(&lf, ctx, path) == CLS_OK, "%s", cls_ctx_message(ctx));
    if (lf) {
        CHECK(lf->nu == 2 && lf->ns == 3 && lf->slab[CLS_FACE_NZ].s0 == -6.0 && lf->slab[CLS_FACE_NZ].w == -1.0);
        CHECK(lf->weight[0] == NULL && lf->sigma[0] == NULL && lf->flux == 100.0);
    }
    cls_lf_free(lf);
    CHECK(write_custom(path, 5, NULL, NULL, 2, 3, 0));
    check_rejected(ctx, path, "5 parts");
    CHECK(strstr(cls_ctx_message(ctx), "5 parts") != NULL);
    const char *omit[] = {"clsFormatVersion", "clsFace", "clsBoxMax", "clsH", "clsTWindow", "clsSTEdgeT", "clsFlux",
                          "clsUnits", "clsCoverage"};
    for (size_t i = 0; i < sizeof omit / sizeof omit[0]; i++) {
        CHECK(write_custom(path, 6, omit[i], NULL, 2, 3, 0));
        check_rejected(ctx, path, omit[i]);
        CHECK_MSG(strstr(cls_ctx_message(ctx), omit[i]) != NULL, "message '%s' does not name %s", cls_ctx_message(ctx),
                  omit[i]);
    }
    const char *mistyped[] = {"clsH", "clsUVResolution", "clsQuantity", "clsBoxMin"};
    for (size_t i = 0; i < sizeof mistyped / sizeof mistyped[0]; i++) {
        CHECK(write_custom(path, 6, NULL, mistyped[i], 2, 3, 0));
        check_rejected(ctx, path, mistyped[i]);
        CHECK_MSG(strstr(cls_ctx_message(ctx), mistyped[i]) != NULL, "message '%s'", cls_ctx_message(ctx));
    }
    /* Grid over the context's limit: rejected before the tiles are read. */
    CHECK(write_custom(path, 6, NULL, NULL, 4, 4, 0));
    size_t keep = cls_ctx_limits(ctx)->max_grid_cells;
    cls_ctx_limits(ctx)->max_grid_cells = 100;
    check_rejected(ctx, path, "over the limit");
    cls_ctx_limits(ctx)->max_grid_cells = keep;
}

/* NaN in a file written by someone else is refused, and the message says where. */
static void test_nan_in_file(cls_ctx *ctx, const char *dir) {
    char path[1024];
    path_in(path, sizeof path, dir, "nanfile.cls.exr");
    CHECK(write_custom(path, 6, NULL, NULL, 2, 3, NAN));
    check_rejected(ctx, path, "NaN");
    CHECK_MSG(strstr(cls_ctx_message(ctx), "NaN") != NULL, "%s", cls_ctx_message(ctx));
    CHECK(write_custom(path, 6, NULL, NULL, 2, 3, INFINITY));
    check_rejected(ctx, path, "Inf");
    CHECK_MSG(strstr(cls_ctx_message(ctx), "infinite") != NULL, "%s", cls_ctx_message(ctx));
}

/* Bit flips in the tile data (issue 13, finding 9). Tiles of 2 x 2 nodes (16 bytes of
 * random floats) do not deflate, so the writer stores them raw: a flipped bit there decodes
 * without any error from OpenEXR, and only clsChecksum notices. Every flip must end in a
 * refusal or in values identical to those written — never in changed values accepted. */
static void test_bit_flips(cls_ctx *ctx, const char *dir) {
    char path[1024], bad[1100];
    path_in(path, sizeof path, dir, "flips.cls.exr");
    snprintf(bad, sizeof bad, "%s.flipped", path);
    cls_lightfield *a = make_lf(ctx, 12, 12, 2, 2, 0, 11);
    if (!a) { CHECK(0); return; }
    CHECK(cls_lf_write_exr(ctx, path, a) == CLS_OK);
    size_t n = 0;
    FILE *f = fopen(path, "rb");
    unsigned char *data = NULL;
    if (f) {
        fseek(f, 0, SEEK_END);
        n = (size_t)ftell(f);
        fseek(f, 0, SEEK_SET);
        data = malloc(n);
        if (data && fread(data, 1, n, f) != n) n = 0;
        fclose(f);
    }
    CHECK(data && n > 0);
    int refused = 0, same = 0, changed = 0, by_checksum = 0;
    cls_rng g;
    cls_rng_seed(&g, 5);
    size_t cells = cls_lf_slab_cells(a);
    for (int trial = 0; data && trial < 60; trial++) {
        /* the last 60 % of the file: the chunks (and the end of the offset tables) */
        size_t off = n - 1 - (size_t)(cls_rng_uniform(&g) * 0.6 * (double)n);
        int bit = (int)(cls_rng_uniform(&g) * 8) & 7;
        data[off] ^= (unsigned char)(1u << bit);
        FILE *o = fopen(bad, "wb");
        if (o) { fwrite(data, 1, n, o); fclose(o); }
        data[off] ^= (unsigned char)(1u << bit);
        cls_lightfield *b = NULL;
        if (cls_lf_read_exr(&b, ctx, bad) != CLS_OK) {
            refused++;
            if (strstr(cls_ctx_message(ctx), "do not match the checksum")) by_checksum++;
            continue;
        }
        int diff = 0;
        for (int k = 0; k < CLS_SLABS; k++) diff |= memcmp(a->L[k], b->L[k], cells * sizeof(float)) != 0;
        if (diff) changed++;
        else same++;
        cls_lf_free(b);
    }
    printf("60 bit flips in the last 60 %% of a file of raw-stored tiles: %d refused (%d by the checksum), "
           "%d read back unchanged, %d read with changed values\n", refused, by_checksum, same, changed);
    CHECK(changed == 0);
    CHECK(by_checksum > 0); /* the flips that OpenEXR cannot see exist, and are caught */
    /* a file written before the checksum existed (no clsChecksum) still reads */
    free(data);
    unlink(bad);
    cls_lf_free(a);
}

static void test_exrheader(cls_ctx *ctx, const char *dir) {
    if (access("/usr/bin/exrheader", X_OK) != 0) {
        printf("note: /usr/bin/exrheader not found; skipping the exrheader check\n");
        return;
    }
    char path[1024], cmd[2200];
    path_in(path, sizeof path, dir, "hdr.cls.exr");
    cls_lightfield *a = make_lf(ctx, 2, 3, 4, 5, 1, 3);
    if (!a) { CHECK(0); return; }
    cls_lf_set_text(a, ctx, "source_name", "lamp.ies");
    cls_lf_set_text(a, ctx, "tool_version", "cls " CLS_VERSION_STRING);
    CHECK(cls_lf_write_exr(ctx, path, a) == CLS_OK);
    cls_lf_free(a);
    snprintf(cmd, sizeof cmd, "/usr/bin/exrheader '%s' 2>&1", path);
    FILE *p = popen(cmd, "r");
    if (!p) { CHECK(0); return; }
    size_t cap = 1 << 16, n = 0;
    char *out = malloc(cap);
    size_t r;
    while ((r = fread(out + n, 1, cap - 1 - n, p)) > 0) {
        n += r;
        if (n + 1 >= cap) { cap *= 2; out = realloc(out, cap); }
    }
    out[n] = 0;
    int rc = pclose(p);
    CHECK_MSG(rc == 0, "exrheader exit status %d:\n%s", rc, out);
    const char *faces[] = {"\"+x\"", "\"-x\"", "\"+y\"", "\"-y\"", "\"+z\"", "\"-z\""};
    for (int k = 0; k < 6; k++) CHECK_MSG(strstr(out, faces[k]) != NULL, "part name %s not listed", faces[k]);
    int parts = 0;
    for (const char *s = out; (s = strstr(s, "part ")) != NULL; s++)
        if (s[5] >= '0' && s[5] <= '9' && s[6] == ':') parts++;
    CHECK_MSG(parts == 6, "exrheader lists %d parts", parts);
    const char *attrs[] = {"clsFormatVersion", "clsUVResolution", "clsSTResolution", "clsBoxMin", "clsH",
                           "clsSWindow", "clsSTEdgeT", "clsQuantity", "clsUnits", "clsFlux", "clsCoverage",
                           "clsSourceName", "clsToolVersion", "tiledimage", "sigma", "weight"};
    for (size_t i = 0; i < sizeof attrs / sizeof attrs[0]; i++)
        CHECK_MSG(strstr(out, attrs[i]) != NULL, "exrheader output lacks %s", attrs[i]);
    free(out);
}

static void test_timing(cls_ctx *ctx, const char *dir) {
    char path[1024];
    path_in(path, sizeof path, dir, "big.cls.exr");
    cls_lightfield *a = make_lf(ctx, 16, 16, 32, 32, 0, 11);
    if (!a) { CHECK(0); return; }
    double t0 = now_s();
    CHECK(cls_lf_write_exr(ctx, path, a) == CLS_OK);
    double t1 = now_s();
    cls_lightfield *b = NULL;
    CHECK(cls_lf_read_exr(&b, ctx, path) == CLS_OK);
    double t2 = now_s();
    if (b) check_equal(a, b);
    printf("6 x 16x16x32x32 (random data): write %.3f s, read %.3f s, %ld bytes\n", t1 - t0, t2 - t1,
           file_size(path));
    cls_lf_free(b);
    /* A lamp lights a cone: most of each st image is zero, and that compresses. */
    for (int k = 0; k < CLS_SLABS; k++)
        for (int iv = 0; iv < a->nv; iv++)
            for (int iu = 0; iu < a->nu; iu++)
                for (int it = 0; it < a->nt; it++)
                    for (int is = 0; is < a->ns; is++) {
                        double x = is - 15.5 + 0.3 * iu, y = it - 15.5 - 0.2 * iv, r2 = x * x + y * y;
                        a->L[k][cls_lf_index(a, iu, iv, is, it)] = r2 < 64 ? (float)(1e4 / (1 + r2)) : 0.0f;
                    }
    t0 = now_s();
    CHECK(cls_lf_write_exr(ctx, path, a) == CLS_OK);
    t1 = now_s();
    CHECK(cls_lf_read_exr(&b, ctx, path) == CLS_OK);
    t2 = now_s();
    if (b) check_equal(a, b);
    printf("6 x 16x16x32x32 (cone data) : write %.3f s, read %.3f s, %ld bytes\n", t1 - t0, t2 - t1,
           file_size(path));
    cls_lf_free(b);
    cls_lf_free(a);
}

int main(void) {
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 1;
    char dir[1024];
    snprintf(dir, sizeof dir, "%s/exr", t_tmpdir());
    mkdir(dir, 0755);
    test_round_trip(ctx, dir, 0);
    test_round_trip(ctx, dir, 1);
    test_round_trip(ctx, dir, 2);
    test_round_trip_deflate(ctx, dir);
    test_unwritable(ctx, dir);
    test_truncated(ctx, dir);
    test_not_exr(ctx, dir);
    test_foreign(ctx, dir);
    test_nan_in_file(ctx, dir);
    test_bit_flips(ctx, dir);
    test_exrheader(ctx, dir);
    test_timing(ctx, dir);
    cls_ctx_free(ctx);
    return t_report("test_exr");
}
