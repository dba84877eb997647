/* The OpenEXR ZIP equal-size guard (cls_exr_guard_compress, core/lf_exr.c).
 *
 * OpenEXR 3.1.5 (Debian 12) keeps a chunk's deflated bytes when they are exactly as long as
 * the raw chunk; every reader takes a chunk of that length as raw, so it reads back as
 * garbage (OpenEXR issue 2306). This test crafts pixel data whose ZIP chunk deflates to
 * exactly its raw size, and checks that each cls writer (the light field's tiles, the
 * single-channel frames, the receiver images of `cls render`) stores such a chunk raw and
 * reads back bit for bit. It also writes the crafted chunk through the bare library and, on
 * OpenEXR 3.1 (the version with the bug), checks that the library alone corrupts it — so the
 * crafted data really is the edge case and the writers' checks are not vacuous. Finally, the
 * render the issue reported (lamp:disk, z = 0.3 m, 1.2 m, 64 cells) is compared with its CSV. */
#include "cls_core.h"
#include "cls_acquire.h"
#include "cliutil.h"
#include "testutil.h"

#include <openexr.h>
#include <zlib.h>

#include <stdint.h>
#include <unistd.h>

/* ---------------------------------------------------------------- crafting */

/* The size zlib gives a raw ZIP chunk after OpenEXR's documented ZIP predictor (bytes split
 * into even and odd positions, then each byte replaced by its difference to the previous
 * one plus 128), at `level` (OpenEXR's default -1 is zlib's default). */
static size_t zip_chunk_size(const uint8_t *raw, size_t n, int level) {
    uint8_t *t = malloc(n);
    uLongf cap = compressBound((uLong)n);
    uint8_t *o = malloc(cap);
    size_t a = 0, b = (n + 1) / 2;
    for (size_t i = 0; i < n; i++) {
        if (i % 2 == 0) t[a++] = raw[i];
        else t[b++] = raw[i];
    }
    int p = t[0];
    for (size_t i = 1; i < n; i++) {
        int d = (int)t[i] - p + 384;
        p = t[i];
        t[i] = (uint8_t)d;
    }
    uLongf got = cap;
    size_t r = compress2(o, &got, t, (uLong)n, level) == Z_OK ? (size_t)got : 0;
    free(t);
    free(o);
    return r;
}

static uint64_t xorshift(uint64_t *s) {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    return *s;
}

/* nf finite positive floats whose ZIP chunk deflates to exactly 4 nf bytes: random bit
 * patterns (incompressible: deflate alone would be longer than raw) whose last m values
 * repeat the first m, m and the seed searched until the deflated size hits the raw size. */
static int craft_equal_size(float *out, size_t nf, int level) {
    size_t n = nf * sizeof(float);
    uint32_t *f = malloc(n);
    int found = 0;
    for (uint64_t seed = 1; seed < 4000 && !found; seed++) {
        for (size_t m = 0; m < nf / 4 && !found; m++) {
            uint64_t s = seed * 0x9E3779B97F4A7C15ull;
            for (size_t i = 0; i < nf; i++) {
                uint32_t v = (uint32_t)xorshift(&s) & 0x7FFFFFFFu;         /* positive */
                if (((v >> 23) & 0xFFu) == 0xFFu) v ^= 1u << 23;            /* finite */
                f[i] = i >= nf - m ? f[i - (nf - m)] : v;
            }
            size_t z = zip_chunk_size((const uint8_t *)f, n, level);
            if (z == n) found = 1;
            else if (z + 32 < n) break; /* past the crossing: next seed */
        }
    }
    if (found) memcpy(out, f, n);
    free(f);
    return found;
}

static int default_level(void) {
    int l = -1;
    exr_get_default_zip_compression_level(&l);
    return l < 0 ? Z_DEFAULT_COMPRESSION : l;
}

/* ---------------------------------------------------------------- chunk inspection */

/* The stored bytes of one chunk of `part`: tile (tx, ty) of a tiled part, or the scanline
 * chunk holding line y of a scanline part. *packed and *unpacked are the chunk's sizes;
 * returns the bytes (malloc'd) or NULL. */
static uint8_t *read_chunk(const char *path, int part, int tiled, int tx, int ty, uint64_t *packed,
                           uint64_t *unpacked) {
    exr_context_t ex = NULL;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.flags = EXR_CONTEXT_FLAG_DISABLE_CHUNK_RECONSTRUCTION;
    if (exr_start_read(&ex, path, &init) != EXR_ERR_SUCCESS) return NULL;
    exr_chunk_info_t ci;
    exr_result_t rv = tiled ? exr_read_tile_chunk_info(ex, part, tx, ty, 0, 0, &ci)
                            : exr_read_scanline_chunk_info(ex, part, ty, &ci);
    uint8_t *buf = NULL;
    if (rv == EXR_ERR_SUCCESS) {
        buf = malloc(ci.packed_size ? ci.packed_size : 1);
        if (exr_read_chunk(ex, part, &ci, buf) != EXR_ERR_SUCCESS) {
            free(buf);
            buf = NULL;
        }
        *packed = ci.packed_size;
        *unpacked = ci.unpacked_size;
    }
    exr_finish(&ex);
    return buf;
}

/* The chunk is stored raw (packed size = unpacked size = n) and holds exactly `raw`. */
static int chunk_is_raw(const char *path, int part, int tiled, int tx, int ty, const void *raw, size_t n) {
    uint64_t packed = 0, unpacked = 0;
    uint8_t *b = read_chunk(path, part, tiled, tx, ty, &packed, &unpacked);
    int ok = b && packed == n && unpacked == n && memcmp(b, raw, n) == 0;
    if (!ok)
        fprintf(stderr, "  %s part %d chunk (%d, %d): packed %llu, unpacked %llu, %s\n", path, part, tx, ty,
                (unsigned long long)packed, (unsigned long long)unpacked,
                !b ? "unreadable" : memcmp(b, raw, n < packed ? n : packed) ? "bytes differ from the raw pixels"
                                                                             : "sizes differ");
    free(b);
    return ok;
}

/* ---------------------------------------------------------------- the bare library */

/* One ZIP tile of ns x nt FLOAT "Y" written by OpenEXR alone (no guard). */
static int write_bare_tile(const char *path, const float *pix, int ns, int nt) {
    exr_context_t ex = NULL;
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    if (exr_start_write(&ex, path, EXR_WRITE_FILE_DIRECTLY, &init) != EXR_ERR_SUCCESS) return 0;
    int idx = -1;
    int ok = exr_add_part(ex, "bare", EXR_STORAGE_TILED, &idx) == EXR_ERR_SUCCESS;
    ok = ok && exr_initialize_required_attr_simple(ex, idx, ns, nt, EXR_COMPRESSION_ZIP) == EXR_ERR_SUCCESS;
    ok = ok && exr_set_tile_descriptor(ex, idx, (uint32_t)ns, (uint32_t)nt, EXR_TILE_ONE_LEVEL,
                                       EXR_TILE_ROUND_DOWN) == EXR_ERR_SUCCESS;
    ok = ok && exr_add_channel(ex, idx, "Y", EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LINEAR, 1, 1) == EXR_ERR_SUCCESS;
    ok = ok && exr_write_header(ex) == EXR_ERR_SUCCESS;
    exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
    exr_chunk_info_t ci;
    int live = 0;
    ok = ok && exr_write_tile_chunk_info(ex, idx, 0, 0, 0, 0, &ci) == EXR_ERR_SUCCESS;
    ok = ok && exr_encoding_initialize(ex, idx, &ci, &enc) == EXR_ERR_SUCCESS;
    if (ok) {
        live = 1;
        enc.channels[0].user_bytes_per_element = 4;
        enc.channels[0].user_data_type = EXR_PIXEL_FLOAT;
        enc.channels[0].user_pixel_stride = 4;
        enc.channels[0].user_line_stride = 4 * ns;
        enc.channels[0].encode_from_ptr = (const uint8_t *)pix;
    }
    ok = ok && exr_encoding_choose_default_routines(ex, idx, &enc) == EXR_ERR_SUCCESS;
    ok = ok && exr_encoding_run(ex, idx, &enc) == EXR_ERR_SUCCESS;
    if (live) exr_encoding_destroy(ex, &enc);
    if (exr_finish(&ex) != EXR_ERR_SUCCESS) ok = 0;
    return ok;
}

/* ---------------------------------------------------------------- the cases */

enum { NS = 32, NT = 32 };

static void test_bare_library(const char *dir, const float *tile) {
    char path[1024];
    snprintf(path, sizeof path, "%s/zipguard-bare.exr", dir);
    CHECK(write_bare_tile(path, tile, NS, NT));
    uint64_t packed = 0, unpacked = 0;
    uint8_t *b = read_chunk(path, 0, 1, 0, 0, &packed, &unpacked);
    CHECK(b != NULL);
    size_t n = sizeof(float) * NS * NT;
    /* Either way the stored chunk is exactly the raw size: deflated bytes of that length (the
     * bug) or the raw pixels (a fixed encoder). Any other size means the crafting missed. */
    CHECK_MSG(packed == n, "the crafted tile should deflate to exactly %zu bytes; OpenEXR stored %llu", n,
              (unsigned long long)packed);
    int corrupt = b && packed == n && memcmp(b, tile, n) != 0;
    printf("bare OpenEXR %d.%d.%d: the crafted tile is stored as %s\n", OPENEXR_VERSION_MAJOR,
           OPENEXR_VERSION_MINOR, OPENEXR_VERSION_PATCH,
           corrupt ? "deflate bytes that readers take for raw pixels (the bug)" : "raw pixels (a fixed encoder)");
#if OPENEXR_VERSION_MAJOR == 3 && OPENEXR_VERSION_MINOR == 1
    /* The version with the bug: the crafted tile must trigger it, or the checks below prove
     * nothing about the guard. */
    CHECK_MSG(corrupt, "OpenEXR 3.1 should corrupt the crafted tile; the crafting no longer hits the edge case");
#endif
    free(b);
    unlink(path);
}

static void test_lightfield(cls_ctx *ctx, const char *dir, const float *tile) {
    cls_lf_params p;
    memset(&p, 0, sizeof p);
    p.nu = 2; p.nv = 2; p.ns = NS; p.nt = NT;
    p.box.min = cls_v3(-0.05, -0.05, 0.0);
    p.box.max = cls_v3(0.05, 0.05, 0.1);
    for (int k = 0; k < CLS_SLABS; k++) {
        p.st_tan[k][0] = -1.5; p.st_tan[k][1] = 1.5;
        p.st_tan[k][2] = -1.5; p.st_tan[k][3] = 1.5;
    }
    p.quantity = CLS_LUMINANCE;
    cls_lightfield *lf = NULL;
    CHECK(cls_lf_create(&lf, ctx, &p) == CLS_OK);
    if (!lf) return;
    size_t cells = cls_lf_slab_cells(lf), tcells = (size_t)NS * NT;
    cls_rng rng;
    cls_rng_seed(&rng, 11);
    for (int k = 0; k < CLS_SLABS; k++)
        for (size_t i = 0; i < cells; i++) lf->L[k][i] = (float)cls_rng_uniform(&rng) * 1000.0f;
    /* The crafted tile as uv sample (1, 0) of slab 2 and (0, 1) of slab 5. */
    memcpy(lf->L[2] + 1 * tcells, tile, tcells * sizeof(float));
    memcpy(lf->L[5] + 2 * tcells, tile, tcells * sizeof(float));
    lf->flux = 1.0;
    lf->coverage = 1.0;
    char path[1024];
    snprintf(path, sizeof path, "%s/zipguard.cls.exr", dir);
    CHECK_MSG(cls_lf_write_exr(ctx, path, lf) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(chunk_is_raw(path, 2, 1, 1, 0, tile, tcells * sizeof(float)));
    CHECK(chunk_is_raw(path, 5, 1, 0, 1, tile, tcells * sizeof(float)));
    cls_lightfield *back = NULL;
    cls_ctx_clear(ctx);
    CHECK_MSG(cls_lf_read_exr(&back, ctx, path) == CLS_OK, "%s", cls_ctx_message(ctx));
    if (back) {
        for (int k = 0; k < CLS_SLABS; k++)
            CHECK_MSG(memcmp(back->L[k], lf->L[k], cells * sizeof(float)) == 0, "slab %s reads back changed",
                      cls_face_name(k));
    }
    cls_lf_free(back);
    cls_lf_free(lf);
    unlink(path);
}

/* A measurement frame: ZIP holds 16 scanlines a chunk, so a 32-wide frame's chunk is 512
 * floats; the crafted 512 go to lines 16..31. */
static void test_frame(cls_ctx *ctx, const char *dir, const float *chunk512) {
    cls_image im = {32, 48, calloc(32 * 48, sizeof(float))};
    for (int i = 0; i < 32 * 48; i++) im.data[i] = (float)(i % 97) * 0.25f;
    memcpy(im.data + 16 * 32, chunk512, 512 * sizeof(float));
    char path[1024];
    snprintf(path, sizeof path, "%s/zipguard-frame.exr", dir);
    CHECK_MSG(cls_image_write_exr(ctx, path, &im) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(chunk_is_raw(path, 0, 0, 0, 16, chunk512, 512 * sizeof(float)));
    float *back = NULL;
    int w = 0, h = 0;
    cls_ctx_clear(ctx);
    CHECK_MSG(cls_image_read_exr(&back, &w, &h, ctx, path) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(w == 32 && h == 48);
    if (back && w == 32 && h == 48) CHECK(memcmp(back, im.data, sizeof(float) * 32 * 48) == 0);
    free(back);
    free(im.data);
    unlink(path);
}

/* The render the issue reported: with the bare encoder its EXR held 7 NaN and +-1e38. The
 * EXR must agree with the CSV of the same render (printed to 9 digits) in every cell. */
static void test_render(cls_ctx *ctx, const char *dir) {
    char exr[1024], csv[1024];
    snprintf(exr, sizeof exr, "%s/zipguard-render.exr", dir);
    snprintf(csv, sizeof csv, "%s/zipguard-render.csv", dir);
    t_run_result r = t_cls("render lamp:disk --plane z=0.3 --size 1.2 --res 64 -o %s", exr);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("render lamp:disk --plane z=0.3 --size 1.2 --res 64 -o %s", csv);
    CHECK(r.status == 0);
    t_run_free(&r);
    float *img = NULL;
    int w = 0, h = 0;
    cls_ctx_clear(ctx);
    CHECK_MSG(cls_image_read_exr(&img, &w, &h, ctx, exr) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(w == 64 && h == 64);
    FILE *f = fopen(csv, "r");
    CHECK(f != NULL);
    if (img && f && w == 64 && h == 64) {
        char line[256];
        CHECK(fgets(line, sizeof line, f) && strncmp(line, "x_m,y_m,E", 9) == 0);
        int rows = 0, bad = 0, nonfinite = 0;
        for (int i = 0; i < 64 * 64; i++)
            if (!isfinite(img[i])) nonfinite++;
        for (int j = 0; j < 64; j++)
            for (int i = 0; i < 64; i++) {
                double x, y, e;
                if (!fgets(line, sizeof line, f) || sscanf(line, "%lf,%lf,%lf", &x, &y, &e) != 3) continue;
                rows++;
                float v = img[(size_t)(63 - j) * 64 + (size_t)i]; /* image row 0 is +y */
                if (!(fabs((double)v - e) <= 1e-6 * fabs(e) + 1e-30)) {
                    if (bad < 5) fprintf(stderr, "  cell (%d, %d): EXR %.9g, CSV %.9g\n", i, j, (double)v, e);
                    bad++;
                }
            }
        printf("render z=0.3 size 1.2 res 64: %d non-finite pixels, %d of %d cells differ from the CSV\n",
               nonfinite, bad, rows);
        CHECK(rows == 64 * 64);
        CHECK(nonfinite == 0);
        CHECK(bad == 0);
    }
    if (f) fclose(f);
    free(img);
    unlink(exr);
    unlink(csv);
}

int main(void) {
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 3;
    const char *dir = t_tmpdir();
    int level = default_level();
    float *tile = malloc(sizeof(float) * NS * NT), *chunk = malloc(sizeof(float) * 512);
    int have_tile = craft_equal_size(tile, (size_t)NS * NT, level);
    int have_chunk = craft_equal_size(chunk, 512, level);
    CHECK_MSG(have_tile && have_chunk, "no data found whose ZIP chunk deflates to exactly its raw size");
    if (have_tile && have_chunk) {
        test_bare_library(dir, tile);
        test_lightfield(ctx, dir, tile);
        test_frame(ctx, dir, chunk);
    }
    test_render(ctx, dir);
    free(tile);
    free(chunk);
    cls_ctx_free(ctx);
    return t_report("test_exr_zip_guard");
}
