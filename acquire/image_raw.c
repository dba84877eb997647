/* image_raw.c — raw camera images (cls_raw_read, cls_raw_write): PNG through libpng, TIFF
 * through libtiff, OpenEXR through the project's own reader (image_exr.c).
 *
 * The decoders are called directly, not through OpenCV's imgcodecs: imgcodecs links GDAL and
 * about 140 shared libraries, which every cls command paid for at start-up (0.12 s of a 0.13 s
 * `cls --help`; issue 11). Values are the stored ones: no gamma, sBIT or palette transform, so
 * a count reads back as the count the sensor gave.
 *
 * Reading: the file's first bytes pick the kind. PNG files are walked chunk by chunk before
 * decoding, so a truncated file is a clear error and an absurd size is refused before memory
 * is taken; TIFF sizes are checked from the directory before any strip is read. Both libraries'
 * errors and warnings go to a per-call handler, never to stderr and never through global state,
 * so frames are read from several threads at once.
 * Writing: 16-bit grey PNG (zlib level 1: noisy raw data, speed over size) or TIFF (Deflate
 * with horizontal differencing), through a temporary file renamed into place; .exr through
 * core's cls_image_write_exr. */
#include "cls_acquire.h"
#include "internal_image.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

enum kind { K_UNKNOWN, K_PNG, K_TIFF, K_EXR };

static uint32_t be32(const unsigned char *p) {
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | (uint32_t)p[3];
}

/* Reads exactly n bytes at offset off; 0 on a short read or error. */
static int read_at(int fd, unsigned char *buf, size_t n, off_t off) {
    size_t done = 0;
    while (done < n) {
        ssize_t r = pread(fd, buf + done, n - done, off + (off_t)done);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) return 0;
        done += (size_t)r;
    }
    return 1;
}

/* Walks the PNG chunk list: every chunk must lie within the file, IHDR first, IEND last.
 * Gives the IHDR size. Returns CLS_OK or an error naming what is wrong. */
static cls_status png_walk(cls_ctx *ctx, const char *path, int fd, off_t size, long *w, long *h) {
    unsigned char b[8 + 13];
    off_t off = 8;
    for (int n = 0;; n++) {
        if (off + 8 > size)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                             "truncated PNG file: ends at byte %lld without the IEND chunk — the file is incomplete",
                             (long long)size);
        if (!read_at(fd, b, 8, off)) return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read image: read error");
        uint32_t len = be32(b);
        char type[5] = {(char)b[4], (char)b[5], (char)b[6], (char)b[7], 0};
        if (len > 0x7fffffffu)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged PNG file: chunk %d at byte %lld claims %u bytes", n,
                             (long long)off, len);
        if (n == 0) {
            if (strcmp(type, "IHDR") != 0 || len != 13)
                return cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged PNG file: the first chunk is not a valid IHDR");
            if (!read_at(fd, b + 8, 13, off + 8))
                return cls_error(ctx, CLS_ERR_INPUT, path, 0, "truncated PNG file: the header chunk is incomplete");
            *w = (long)be32(b + 8);
            *h = (long)be32(b + 12);
        }
        off_t end = off + 12 + (off_t)len; /* length, type, data, CRC */
        if (end > size)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                             "truncated PNG file: chunk %s at byte %lld needs %lld bytes, the file has %lld — the file is incomplete",
                             type, (long long)off, (long long)end, (long long)size);
        if (strcmp(type, "IEND") == 0) return CLS_OK;
        off = end;
    }
}

cls_status cls_raw_check_size(cls_ctx *ctx, const char *path, long w, long h, int expect_w, int expect_h) {
    if (w < 1 || h < 1 || (double)w * (double)h > (double)cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "image of %ld x %ld pixels is empty or beyond the limit of %zu pixels",
                         w, h, cls_ctx_limits(ctx)->max_image_pixels);
    if (expect_w > 0 && expect_h > 0 && (w != expect_w || h != expect_h))
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "image is %ld x %ld pixels, expected %d x %d", w, h, expect_w,
                         expect_h);
    return CLS_OK;
}

/* OpenEXR through the project's reader (OpenEXR C library); the probe refuses colour, a wrong
 * size or an absurd size before anything is decoded. */
static cls_status read_exr(cls_image *out, cls_ctx *ctx, const char *path, int expect_w, int expect_h) {
    int nch = 0;
    long pw = 0, ph = 0;
    if (cls_raw_exr_probe(path, &nch, &pw, &ph)) {
        if (nch != 1) return cls_error(ctx, CLS_ERR_INPUT, path, 0, "expected one channel (raw counts), found %d", nch);
        if (expect_w > 0 && expect_h > 0 && (pw != expect_w || ph != expect_h))
            return cls_raw_check_size(ctx, path, pw, ph, expect_w, expect_h);
    } /* else cls_image_read_exr gives the reason */
    float *data = NULL;
    int w = 0, h = 0;
    cls_status st = cls_image_read_exr(&data, &w, &h, ctx, path);
    if (st != CLS_OK) return st;
    if ((st = cls_raw_check_size(ctx, path, w, h, expect_w, expect_h)) != CLS_OK) {
        free(data);
        return st;
    }
    out->w = w;
    out->h = h;
    out->data = data;
    return CLS_OK;
}

cls_status cls_raw_read(cls_image *out, cls_ctx *ctx, const char *path, int expect_w, int expect_h) {
    if (!out) return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cls_raw_read: NULL output");
    out->w = out->h = 0;
    out->data = NULL;
    if (!path || !*path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_raw_read: no path");
    int fd = cls_open_input(path);
    if (fd < 0 && (errno == EINVAL || errno == EISDIR))
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read image: %s", cls_input_error(errno));
    if (fd < 0) return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read image: %s — check the path", strerror(errno));
    struct stat sb;
    if (fstat(fd, &sb) != 0) {
        int e = errno;
        close(fd);
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read image: %s", strerror(e));
    }
    unsigned char magic[8] = {0};
    enum kind k = K_UNKNOWN;
    if (sb.st_size >= 8 && read_at(fd, magic, 8, 0)) {
        static const unsigned char png_sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
        if (memcmp(magic, png_sig, 8) == 0) k = K_PNG;
        else if ((magic[0] == 'I' && magic[1] == 'I' && (magic[2] == 42 || magic[2] == 43) && magic[3] == 0) ||
                 (magic[0] == 'M' && magic[1] == 'M' && magic[2] == 0 && (magic[3] == 42 || magic[3] == 43)))
            k = K_TIFF;
        else if (magic[0] == 0x76 && magic[1] == 0x2f && magic[2] == 0x31 && magic[3] == 0x01) k = K_EXR;
    }
    cls_status st = CLS_OK;
    switch (k) {
    case K_UNKNOWN:
        /* nothing of the file's content goes into the message: the path may name any file */
        st = cls_error(ctx, CLS_ERR_INPUT, path, 0,
                       "cannot read image: not a PNG, TIFF or OpenEXR file (%lld bytes, with none of their signatures)",
                       (long long)sb.st_size);
        close(fd);
        return st;
    case K_PNG: {
        long w = 0, h = 0;
        st = png_walk(ctx, path, fd, sb.st_size, &w, &h);
        if (st == CLS_OK) st = cls_raw_check_size(ctx, path, w, h, expect_w, expect_h);
        if (st == CLS_OK) st = cls_png_read(out, ctx, path, fd); /* closes fd */
        else close(fd);
        return st;
    }
    case K_TIFF:
        return cls_tiff_read(out, ctx, path, fd, expect_w, expect_h); /* closes fd */
    case K_EXR:
        close(fd);
        return read_exr(out, ctx, path, expect_w, expect_h);
    }
    close(fd);
    return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "cls_raw_read: unknown image kind");
}

/* Lower-case extension of the file name ("" when none). */
static void extension_of(const char *path, char ext[8]) {
    ext[0] = 0;
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    const char *dot = strrchr(base, '.');
    if (!dot || dot == base || strlen(dot) >= 8) return;
    size_t i = 0;
    for (; dot[i]; i++) ext[i] = (char)((dot[i] >= 'A' && dot[i] <= 'Z') ? dot[i] - 'A' + 'a' : dot[i]);
    ext[i] = 0;
}

cls_status cls_raw_write(cls_ctx *ctx, const char *path, const cls_image *im) {
    if (!path || !*path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_raw_write: no path");
    if (!im || !im->data || im->w < 1 || im->h < 1)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cls_raw_write: empty image");
    size_t npix = (size_t)im->w * (size_t)im->h;
    if (npix > cls_ctx_limits(ctx)->max_image_pixels)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0, "image of %d x %d pixels is beyond the limit", im->w, im->h);
    /* The reader refuses non-finite values: never write a file it would not accept. */
    for (size_t i = 0; i < npix; i++)
        if (!isfinite(im->data[i]))
            return cls_error(ctx, CLS_ERR_USAGE, path, 0, "pixel (%zu, %zu) is not finite — refusing to write it",
                             i % (size_t)im->w, i / (size_t)im->w);
    char ext[8];
    extension_of(path, ext);
    if (strcmp(ext, ".exr") == 0) return cls_image_write_exr(ctx, path, im);
    int png = strcmp(ext, ".png") == 0;
    if (!png && strcmp(ext, ".tif") != 0 && strcmp(ext, ".tiff") != 0)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cannot tell the image format from the name — use .png, .tif or .exr");
    /* 16-bit counts: round half up, then clamp */
    uint16_t *px = malloc(npix * sizeof *px);
    if (!px) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for a %d x %d image", im->w, im->h);
    for (size_t i = 0; i < npix; i++) {
        double v = floor((double)im->data[i] + 0.5);
        px[i] = (uint16_t)(v < 0 ? 0 : v > 65535 ? 65535 : v);
    }
    /* No CLS_OUT_SYNC: cls_out keeps a failing or killed run from leaving a half image;
     * durability against a system crash is not worth a disk flush per image (a set holds
     * thousands, written into a directory that is itself renamed into place). */
    cls_out out;
    cls_status st = cls_out_open(&out, ctx, path, 0);
    if (st != CLS_OK) {
        free(px);
        return st;
    }
    int fd = dup(out.fd); /* the encoder closes its own; out.fd stays open for the commit */
    if (fd < 0) st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot write the image: %s", strerror(errno));
    else st = png ? cls_png_write(ctx, path, fd, px, im->w, im->h) : cls_tiff_write(ctx, path, fd, px, im->w, im->h);
    free(px);
    if (st != CLS_OK) {
        cls_out_abort(&out);
        return st;
    }
    return cls_out_commit(&out, ctx);
}
