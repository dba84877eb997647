/* Raw camera images (acquire/image_raw.c, image_png.c, image_tiff.c): PNG and TIFF read as the
 * stored counts, whatever layout the file uses (bit depth, interlace, strips or tiles,
 * compression, byte order), round trips of what cls writes, and each refusal — colour, a
 * palette, a signed or unsupported depth, white-is-zero, non-finite floats, a wrong size, a
 * damaged or truncated file — with its message, and nothing printed by either library.
 * The test files are written here with libpng and libtiff directly, not by the code under test. */
#include "cls_acquire.h"
#include "testutil.h"

#include <png.h>
#include <tiffio.h>

#include <fcntl.h>
#include <stdint.h>
#include <unistd.h>

static cls_ctx *ctx;
static char dir[512];

static char *pth(const char *name) {
    static char buf[4][600];
    static int k;
    k = (k + 1) % 4;
    snprintf(buf[k], sizeof buf[k], "%s/%s", dir, name);
    return buf[k];
}

/* value of pixel (x, y) in the test pattern for a depth of `bits` */
static unsigned pattern(int x, int y, int bits) {
    unsigned v = (unsigned)(x * 2654435761u ^ y * 40503u) + (unsigned)(x + 7 * y);
    return bits >= 32 ? v : v % (1u << bits);
}

/* A PNG written with libpng: grey of `bits` (1..16), optionally interlaced, with a gAMA and an
 * sBIT chunk that a viewer would apply and a raw reader must not; or another colour type. */
/* Row filter for write_png (-1: libpng's choice, row by row) and the most bytes an IDAT
 * chunk holds (0: libpng's default). */
static int g_png_filter = -1;
static size_t g_png_idat = 0;

static int write_png(const char *path, int w, int h, int bits, int colour, int interlace) {
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    png_structp p = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(p);
    if (setjmp(png_jmpbuf(p))) {
        png_destroy_write_struct(&p, &info);
        fclose(f);
        return 0;
    }
    png_init_io(p, f);
    png_set_IHDR(p, info, (png_uint_32)w, (png_uint_32)h, bits, colour,
                 interlace ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
                 PNG_FILTER_TYPE_DEFAULT);
    png_set_gAMA(p, info, 1.0 / 2.2);
    if (g_png_filter >= 0) png_set_filter(p, PNG_FILTER_TYPE_BASE, g_png_filter);
    if (g_png_idat) png_set_compression_buffer_size(p, g_png_idat);
    if (colour == PNG_COLOR_TYPE_GRAY) {
        png_color_8 sig = {0};
        sig.gray = (png_byte)(bits > 12 ? 12 : bits);
        png_set_sBIT(p, info, &sig);
    }
    png_color pal[4] = {{0, 0, 0}, {80, 0, 0}, {0, 160, 0}, {0, 0, 255}};
    if (colour == PNG_COLOR_TYPE_PALETTE) png_set_PLTE(p, info, pal, 4);
    png_write_info(p, info);
    if (bits < 8) png_set_packing(p);
    int nch = colour == PNG_COLOR_TYPE_GRAY || colour == PNG_COLOR_TYPE_PALETTE ? 1
              : colour == PNG_COLOR_TYPE_GRAY_ALPHA ? 2 : colour == PNG_COLOR_TYPE_RGB ? 3 : 4;
    int bpsamp = bits == 16 ? 2 : 1;
    unsigned char *img = calloc((size_t)w * h * nch * bpsamp, 1);
    png_bytep *rows = malloc((size_t)h * sizeof *rows);
    for (int y = 0; y < h; y++) {
        rows[y] = img + (size_t)y * w * nch * bpsamp;
        for (int x = 0; x < w * nch; x++) {
            unsigned v = pattern(x, y, colour == PNG_COLOR_TYPE_PALETTE ? 2 : bits);
            if (bits == 16) rows[y][2 * x] = (unsigned char)(v >> 8), rows[y][2 * x + 1] = (unsigned char)v;
            else rows[y][x] = (unsigned char)v;
        }
    }
    png_write_image(p, rows);
    png_write_end(p, NULL);
    png_destroy_write_struct(&p, &info);
    free(rows);
    free(img);
    return fclose(f) == 0;
}

enum { T_STRIPS, T_TILES };

/* A TIFF written with libtiff. `fmt` SAMPLEFORMAT_*, `bits`, `spp` samples a pixel, layout
 * strips (rows_per_strip) or 16 x 16 tiles, compression, big-endian or not. Floats get the
 * pattern scaled by 0.25; `nan_at` >= 0 puts a NaN at that pixel index. */
static int write_tiff(const char *path, int w, int h, int bits, int fmt, int spp, int photo, int layout,
                      int compression, int big_endian, long nan_at) {
    TIFF *t = TIFFOpen(path, big_endian ? "wb" : "wl");
    if (!t) return 0;
    TIFFSetField(t, TIFFTAG_IMAGEWIDTH, (uint32_t)w);
    TIFFSetField(t, TIFFTAG_IMAGELENGTH, (uint32_t)h);
    TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, bits);
    TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, spp);
    TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, fmt);
    TIFFSetField(t, TIFFTAG_PHOTOMETRIC, photo);
    TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(t, TIFFTAG_COMPRESSION, compression);
    if (compression == COMPRESSION_LZW && fmt != SAMPLEFORMAT_IEEEFP) TIFFSetField(t, TIFFTAG_PREDICTOR, PREDICTOR_HORIZONTAL);
    size_t bps = (size_t)bits / 8, rowb = (size_t)w * spp * bps;
    unsigned char *img = calloc(rowb * h, 1);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w * spp; x++) {
            unsigned char *d = img + (size_t)y * rowb + (size_t)x * bps;
            unsigned v = pattern(x, y, bits);
            if (fmt == SAMPLEFORMAT_IEEEFP) {
                float fv = (long)y * w + x == nan_at ? NAN : 0.25f * (float)(v % 100000u);
                memcpy(d, &fv, 4);
            } else if (bits == 8) *d = (unsigned char)v;
            else { uint16_t s = (uint16_t)v; memcpy(d, &s, 2); }
        }
    int ok = 1;
    if (layout == T_TILES) {
        TIFFSetField(t, TIFFTAG_TILEWIDTH, 16);
        TIFFSetField(t, TIFFTAG_TILELENGTH, 16);
        size_t tb = (size_t)16 * 16 * spp * bps;
        unsigned char *tile = malloc(tb);
        for (int ty = 0; ty < h; ty += 16)
            for (int tx = 0; tx < w; tx += 16) {
                memset(tile, 0, tb);
                for (int y = 0; y < 16 && ty + y < h; y++)
                    for (int x = 0; x < 16 && tx + x < w; x++)
                        memcpy(tile + ((size_t)y * 16 + x) * spp * bps, img + (size_t)(ty + y) * rowb + (size_t)(tx + x) * spp * bps,
                               spp * bps);
                ok = ok && TIFFWriteTile(t, tile, (uint32_t)tx, (uint32_t)ty, 0, 0) >= 0;
            }
        free(tile);
    } else {
        TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, 5);
        for (int y = 0; y < h; y++) ok = ok && TIFFWriteScanline(t, img + (size_t)y * rowb, (uint32_t)y, 0) == 1;
    }
    TIFFClose(t);
    free(img);
    return ok;
}

/* reads `name` and compares with the pattern; returns the number of differing pixels (or -1) */
static long read_and_compare(const char *name, int w, int h, int bits, int is_float) {
    cls_image im;
    if (cls_raw_read(&im, ctx, pth(name), w, h) != CLS_OK) {
        fprintf(stderr, "%s: %s\n", name, cls_ctx_message(ctx));
        return -1;
    }
    long bad = 0;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            unsigned v = pattern(x, y, bits);
            float want = is_float ? 0.25f * (float)(v % 100000u) : (float)v;
            if (im.data[(size_t)y * w + x] != want) bad++;
        }
    cls_image_free(&im);
    return bad;
}

/* the message of a read that must fail, or "" if it did not fail */
static const char *refusal(const char *name) {
    cls_image im;
    cls_status st = cls_raw_read(&im, ctx, pth(name), 0, 0);
    if (st == CLS_OK) {
        cls_image_free(&im);
        return "";
    }
    CHECK(im.data == NULL);
    return cls_ctx_message(ctx);
}

#define EXPECT_REFUSED(name, text) do { const char *_m = refusal(name); printf("%-16s %s\n", name, _m); \
    CHECK_MSG(strstr(_m, text) && strstr(_m, name), "%s: '%s' lacks '%s'", name, _m, text); } while (0)

int main(void) {
    snprintf(dir, sizeof dir, "%s/raw_images", t_tmpdir());
    mkdir(dir, 0755);
    cls_ctx_create(&ctx);
    const int W = 37, H = 29; /* odd sizes: partial tiles and strips, packed rows that end mid-byte */

    /* whatever either library would print goes to a file that must stay empty */
    fflush(stderr);
    int saved = dup(2);
    char *errpath = strdup(pth("stderr.txt"));
    int efd = open(errpath, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(efd, 2);
    close(efd);

    /* ---- PNG: every grey depth, plain and interlaced, read as stored (gAMA and sBIT ignored) */
    int depths[] = {1, 2, 4, 8, 16};
    for (int i = 0; i < 5; i++)
        for (int il = 0; il < 2; il++) {
            char name[64];
            snprintf(name, sizeof name, "grey%d%s.png", depths[i], il ? "i" : "");
            CHECK(write_png(pth(name), W, H, depths[i], PNG_COLOR_TYPE_GRAY, il));
            long bad = read_and_compare(name, W, H, depths[i], 0);
            printf("%-16s %ld pixels differ\n", name, bad);
            CHECK(bad == 0);
        }
    /* ---- every row filter alone, 8 and 16 bits, in one IDAT and in many of 97 bytes: the
     * files image_png.c decodes itself (libdeflate) rather than through libpng */
    {
        static const struct { int flag; const char *name; } flt[] = {
            {PNG_FILTER_NONE, "none"}, {PNG_FILTER_SUB, "sub"}, {PNG_FILTER_UP, "up"},
            {PNG_FILTER_AVG, "avg"}, {PNG_FILTER_PAETH, "paeth"}, {PNG_ALL_FILTERS, "all"}};
        for (int b = 8; b <= 16; b += 8)
            for (int fi = 0; fi < 6; fi++)
                for (int split = 0; split < 2; split++) {
                    char name[64];
                    snprintf(name, sizeof name, "grey%d_%s%s.png", b, flt[fi].name, split ? "_idat97" : "");
                    g_png_filter = flt[fi].flag;
                    g_png_idat = split ? 97 : 0;
                    CHECK(write_png(pth(name), W, H, b, PNG_COLOR_TYPE_GRAY, 0));
                    long bad = read_and_compare(name, W, H, b, 0);
                    if (bad) printf("%-24s %ld pixels differ\n", name, bad);
                    CHECK(bad == 0);
                }
        g_png_filter = -1;
        g_png_idat = 0;
        printf("grey 8 and 16 bits, each row filter alone and libpng's mix, one IDAT and 97-byte IDATs: read as written\n");
    }
    CHECK(write_png(pth("rgb.png"), W, H, 8, PNG_COLOR_TYPE_RGB, 0));
    CHECK(write_png(pth("greyalpha.png"), W, H, 16, PNG_COLOR_TYPE_GRAY_ALPHA, 0));
    CHECK(write_png(pth("palette.png"), W, H, 8, PNG_COLOR_TYPE_PALETTE, 0));
    EXPECT_REFUSED("rgb.png", "expected one channel (raw counts), found 3");
    EXPECT_REFUSED("greyalpha.png", "expected one channel (raw counts), found 2");
    EXPECT_REFUSED("palette.png", "a palette PNG");

    /* ---- TIFF: strips and tiles, none / LZW+predictor / Deflate, both byte orders, 8, 16, float */
    struct { const char *name; int bits, fmt, layout, comp, be; } tt[] = {
        {"u8_strips.tif", 8, SAMPLEFORMAT_UINT, T_STRIPS, COMPRESSION_NONE, 0},
        {"u16_strips_lzw.tif", 16, SAMPLEFORMAT_UINT, T_STRIPS, COMPRESSION_LZW, 0},
        {"u16_tiles_zip.tif", 16, SAMPLEFORMAT_UINT, T_TILES, COMPRESSION_ADOBE_DEFLATE, 0},
        {"u16_be.tif", 16, SAMPLEFORMAT_UINT, T_STRIPS, COMPRESSION_NONE, 1},
        {"u16_tiles_be.tif", 16, SAMPLEFORMAT_UINT, T_TILES, COMPRESSION_LZW, 1},
        {"f32_strips.tif", 32, SAMPLEFORMAT_IEEEFP, T_STRIPS, COMPRESSION_ADOBE_DEFLATE, 0},
        {"f32_tiles_be.tif", 32, SAMPLEFORMAT_IEEEFP, T_TILES, COMPRESSION_NONE, 1},
    };
    for (size_t i = 0; i < sizeof tt / sizeof tt[0]; i++) {
        CHECK(write_tiff(pth(tt[i].name), W, H, tt[i].bits, tt[i].fmt, 1, PHOTOMETRIC_MINISBLACK, tt[i].layout,
                         tt[i].comp, tt[i].be, -1));
        long bad = read_and_compare(tt[i].name, W, H, tt[i].bits, tt[i].fmt == SAMPLEFORMAT_IEEEFP);
        printf("%-16s %ld pixels differ\n", tt[i].name, bad);
        CHECK(bad == 0);
    }
    CHECK(write_tiff(pth("rgb.tif"), W, H, 16, SAMPLEFORMAT_UINT, 3, PHOTOMETRIC_RGB, T_STRIPS, COMPRESSION_NONE, 0, -1));
    CHECK(write_tiff(pth("s16.tif"), W, H, 16, SAMPLEFORMAT_INT, 1, PHOTOMETRIC_MINISBLACK, T_STRIPS, COMPRESSION_NONE, 0, -1));
    CHECK(write_tiff(pth("white0.tif"), W, H, 16, SAMPLEFORMAT_UINT, 1, PHOTOMETRIC_MINISWHITE, T_STRIPS, COMPRESSION_NONE, 0, -1));
    CHECK(write_tiff(pth("nan.tif"), W, H, 32, SAMPLEFORMAT_IEEEFP, 1, PHOTOMETRIC_MINISBLACK, T_TILES, COMPRESSION_NONE, 0,
                     (long)20 * W + 17));
    EXPECT_REFUSED("rgb.tif", "expected one channel (raw counts), found 3");
    EXPECT_REFUSED("s16.tif", "unsupported pixel depth 16-bit signed");
    EXPECT_REFUSED("white0.tif", "(white is zero)");
    EXPECT_REFUSED("nan.tif", "pixel (17, 20) is not finite");

    /* ---- damaged and truncated files */
    {
        FILE *f = fopen(pth("u16_strips_lzw.tif"), "rb");
        static unsigned char data[1 << 16];
        size_t n = f ? fread(data, 1, sizeof data, f) : 0;
        if (f) fclose(f);
        CHECK(n > 200 && n < sizeof data);
        /* LZW strips first, the directory last: cutting keeps the header's pointer dangling */
        FILE *g = fopen(pth("cut.tif"), "wb");
        fwrite(data, 1, n / 2, g);
        fclose(g);
        EXPECT_REFUSED("cut.tif", "TIFF file");
        /* uncompressed, the directory after the pixels */
        CHECK(write_tiff(pth("u16_strips.tif"), W, H, 16, SAMPLEFORMAT_UINT, 1, PHOTOMETRIC_MINISBLACK, T_STRIPS,
                         COMPRESSION_NONE, 0, -1));
        f = fopen(pth("u16_strips.tif"), "rb");
        n = fread(data, 1, sizeof data, f);
        fclose(f);
        /* a complete directory whose first strip lies past the end of the file */
        uint32_t off = (uint32_t)n * 4;
        /* find the StripOffsets tag (273) in the directory and point its first entry past the end */
        uint32_t ifd;
        memcpy(&ifd, data + 4, 4);
        uint16_t nent;
        memcpy(&nent, data + ifd, 2);
        int patched = 0;
        for (int e = 0; e < nent; e++) {
            unsigned char *ent = data + ifd + 2 + 12 * e;
            uint16_t tag, type;
            uint32_t cnt, val;
            memcpy(&tag, ent, 2); memcpy(&type, ent + 2, 2); memcpy(&cnt, ent + 4, 4); memcpy(&val, ent + 8, 4);
            if (tag == 273 && type == 4 && cnt > 1) { memcpy(data + val, &off, 4); patched = 1; }
        }
        CHECK(patched);
        g = fopen(pth("badstrip.tif"), "wb");
        fwrite(data, 1, n, g);
        fclose(g);
        EXPECT_REFUSED("badstrip.tif", "damaged or truncated TIFF file: rows 0 to 4");
        /* a PNG whose pixel data is damaged but complete in length: found while decoding */
        f = fopen(pth("grey16.png"), "rb");
        n = fread(data, 1, sizeof data, f);
        fclose(f);
        data[n / 2] ^= 0x5a;
        g = fopen(pth("crc.png"), "wb");
        fwrite(data, 1, n, g);
        fclose(g);
        EXPECT_REFUSED("crc.png", "damaged PNG file");
        /* a TIFF header and nothing else */
        g = fopen(pth("header.tif"), "wb");
        fwrite("II*\0\x08\0\0\0", 1, 8, g);
        fclose(g);
        EXPECT_REFUSED("header.tif", "damaged TIFF file");
    }

    /* ---- what cls writes reads back exactly: 16-bit PNG and TIFF, rounded half up and clamped */
    {
        cls_image im = {W, H, malloc(sizeof(float) * W * H)}, back;
        for (int i = 0; i < W * H; i++) im.data[i] = (float)(i * 47 % 70000) - 10.5f + (i % 3) * 0.5f;
        const char *names[] = {"written.png", "written.tif", "written.TIFF"};
        for (int k = 0; k < 3; k++) {
            CHECK_MSG(cls_raw_write(ctx, pth(names[k]), &im) == CLS_OK, "%s", cls_ctx_message(ctx));
            CHECK_MSG(cls_raw_read(&back, ctx, pth(names[k]), W, H) == CLS_OK, "%s", cls_ctx_message(ctx));
            long bad = 0;
            for (int i = 0; back.data && i < W * H; i++) {
                double v = floor((double)im.data[i] + 0.5);
                v = v < 0 ? 0 : v > 65535 ? 65535 : v;
                if (back.data[i] != (float)v) bad++;
            }
            printf("%-16s written and read back: %ld pixels differ\n", names[k], bad);
            CHECK(back.data && bad == 0);
            cls_image_free(&back);
        }
        /* the wrong size is named with both sizes */
        cls_status st = cls_raw_read(&back, ctx, pth("written.tif"), 40, 30);
        CHECK(st == CLS_ERR_INPUT && strstr(cls_ctx_message(ctx), "image is 37 x 29 pixels, expected 40 x 30"));
        cls_image_free(&im);
    }

    fflush(stderr);
    dup2(saved, 2);
    close(saved);
    struct stat sb;
    CHECK(stat(errpath, &sb) == 0);
    printf("bytes printed to stderr while reading and writing: %lld\n", (long long)sb.st_size);
    if (sb.st_size > 0) { /* a failed CHECK above, or a library talking: show it */
        FILE *f = fopen(errpath, "r");
        int c;
        while (f && (c = fgetc(f)) != EOF) fputc(c, stderr);
        if (f) fclose(f);
    }
    CHECK(sb.st_size == 0);
    free(errpath);
    cls_ctx_free(ctx);
    return t_report("test_raw_images");
}
