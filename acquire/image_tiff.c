/* image_tiff.c — raw images in TIFF through libtiff (for image_raw.c). The first image of
 * the file: one sample a pixel, 8- or 16-bit unsigned or 32-bit float, black is zero, in
 * strips or tiles and any compression libtiff decodes. libtiff's errors and warnings go to
 * handlers set per file (TIFFOpenOptions, libtiff >= 4.5), never to stderr or a global handler,
 * so images are read from several threads at once. */
#include "internal_image.h"

#include <tiffio.h>

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef struct tiff_err {
    const char *path; /* the message already names it */
    char msg[240];
} tiff_err;

/* The first error is the cause; later ones are its consequences. */
static int on_error(TIFF *tif, void *user, const char *module, const char *fmt, va_list ap) {
    (void)tif;
    tiff_err *e = user;
    if (e && !e->msg[0]) {
        char text[200];
        vsnprintf(text, sizeof text, fmt, ap);
        const char *t = text;
        size_t n = e->path ? strlen(e->path) : 0;
        if (n && strncmp(t, e->path, n) == 0 && t[n] == ':') t += n + 1 + (t[n + 1] == ' ');
        if (module && e->path && strcmp(module, e->path) == 0) module = NULL;
        snprintf(e->msg, sizeof e->msg, "%s%s%s", module ? module : "", module ? ": " : "", t);
    }
    return 1; /* handled: libtiff calls no global handler */
}

static int on_warning(TIFF *tif, void *user, const char *module, const char *fmt, va_list ap) {
    (void)tif; (void)user; (void)module; (void)fmt; (void)ap; /* unknown tags and the like */
    return 1;
}

static TIFF *open_fd(int fd, const char *path, const char *mode, tiff_err *err, size_t max_alloc) {
    TIFFOpenOptions *o = TIFFOpenOptionsAlloc();
    if (!o) return NULL;
    TIFFOpenOptionsSetErrorHandlerExtR(o, on_error, err);
    TIFFOpenOptionsSetWarningHandlerExtR(o, on_warning, err);
    if (max_alloc) TIFFOpenOptionsSetMaxSingleMemAlloc(o, (tmsize_t)max_alloc);
    TIFF *tif = TIFFFdOpenExt(fd, path, mode, o);
    TIFFOpenOptionsFree(o);
    return tif;
}

static const char *format_name(int fmt) {
    switch (fmt) {
    case SAMPLEFORMAT_UINT: return "unsigned";
    case SAMPLEFORMAT_INT: return "signed";
    case SAMPLEFORMAT_IEEEFP: return "float";
    default: return "untyped";
    }
}

/* Widens one decoded run of n samples (8/16-bit unsigned or 32-bit float, native order after
 * libtiff) to floats; non-finite floats are an error (the count of the pixel is unknown). */
static int widen(float *d, const unsigned char *s, size_t n, int bits) {
    if (bits == 8)
        for (size_t i = 0; i < n; i++) d[i] = (float)s[i];
    else if (bits == 16)
        for (size_t i = 0; i < n; i++) {
            uint16_t v;
            memcpy(&v, s + 2 * i, 2);
            d[i] = (float)v;
        }
    else
        for (size_t i = 0; i < n; i++) {
            memcpy(d + i, s + 4 * i, 4);
            if (!isfinite(d[i])) return (int)i + 1;
        }
    return 0;
}

cls_status cls_tiff_read(cls_image *out, cls_ctx *ctx, const char *path, int fd, int expect_w, int expect_h) {
    tiff_err err = {path, {0}};
    size_t max_alloc = cls_ctx_limits(ctx)->max_image_pixels * sizeof(float);
    TIFF *tif = open_fd(fd, path, "rm", &err, max_alloc); /* "m": read(2), no mapping a file that may shrink */
    if (!tif) {
        close(fd);
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged TIFF file: %s", err.msg[0] ? err.msg : "cannot open it");
    }
    uint32_t w = 0, h = 0;
    uint16_t spp = 1, bits = 1, fmt = SAMPLEFORMAT_UINT, photo = PHOTOMETRIC_MINISBLACK;
    cls_status st = CLS_OK;
    TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &w);
    TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &h);
    TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &spp);
    TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bits);
    TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &fmt);
    if (!TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photo)) photo = PHOTOMETRIC_MINISBLACK; /* absent: grey */
    float *data = NULL;
    unsigned char *buf = NULL;
    if (spp != 1) {
        st = cls_error(ctx, CLS_ERR_INPUT, path, 0, "expected one channel (raw counts), found %u", (unsigned)spp);
        goto done;
    }
    if (!((fmt == SAMPLEFORMAT_UINT && (bits == 8 || bits == 16)) || (fmt == SAMPLEFORMAT_IEEEFP && bits == 32))) {
        st = cls_error(ctx, CLS_ERR_INPUT, path, 0,
                       "unsupported pixel depth %u-bit %s — raw images are 8- or 16-bit unsigned (PNG, TIFF) or 32-bit float (TIFF, EXR)",
                       (unsigned)bits, format_name(fmt));
        goto done;
    }
    if (photo != PHOTOMETRIC_MINISBLACK) {
        st = cls_error(ctx, CLS_ERR_INPUT, path, 0,
                       "photometric interpretation %u%s — raw counts are stored with black as zero (1, MinIsBlack)",
                       (unsigned)photo, photo == PHOTOMETRIC_MINISWHITE ? " (white is zero)"
                                        : photo == PHOTOMETRIC_PALETTE ? " (palette)" : "");
        goto done;
    }
    if ((st = cls_raw_check_size(ctx, path, (long)w, (long)h, expect_w, expect_h)) != CLS_OK) goto done;
    size_t npix = (size_t)w * (size_t)h, bps = bits / 8u;
    data = malloc(npix * sizeof *data);
    if (!data) {
        st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for a %lu x %lu image", (unsigned long)w,
                       (unsigned long)h);
        goto done;
    }
    int bad = 0;
    if (TIFFIsTiled(tif)) {
        uint32_t tw = 0, th = 0;
        TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw);
        TIFFGetField(tif, TIFFTAG_TILELENGTH, &th);
        tmsize_t tsize = TIFFTileSize(tif);
        if (tw < 1 || th < 1 || tsize < (tmsize_t)((size_t)tw * th * bps)) {
            st = cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged TIFF file: tiles of %lu x %lu pixels in %lld bytes",
                           (unsigned long)tw, (unsigned long)th, (long long)tsize);
            goto done;
        }
        if (!(buf = malloc((size_t)tsize))) {
            st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for a TIFF tile");
            goto done;
        }
        for (uint32_t ty = 0; ty < h && !bad; ty += th)
            for (uint32_t tx = 0; tx < w && !bad; tx += tw) {
                if (TIFFReadEncodedTile(tif, TIFFComputeTile(tif, tx, ty, 0, 0), buf, tsize) < 0) {
                    st = cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged or truncated TIFF file: tile at (%lu, %lu): %s",
                                   (unsigned long)tx, (unsigned long)ty, err.msg[0] ? err.msg : "read error");
                    goto done;
                }
                uint32_t nx = w - tx < tw ? w - tx : tw, ny = h - ty < th ? h - ty : th;
                for (uint32_t y = 0; y < ny && !bad; y++) {
                    int b = widen(data + (size_t)(ty + y) * w + tx, buf + (size_t)y * tw * bps, nx, bits);
                    if (b) bad = 1, st = cls_error(ctx, CLS_ERR_INPUT, path, 0,
                                                   "pixel (%lu, %lu) is not finite — raw counts must be finite",
                                                   (unsigned long)(tx + (uint32_t)b - 1), (unsigned long)(ty + y));
                }
            }
    } else {
        uint32_t rps = 0;
        TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rps);
        if (rps < 1 || rps > h) rps = h;
        tmsize_t ssize = TIFFStripSize(tif);
        if (ssize < (tmsize_t)((size_t)rps * w * bps)) {
            st = cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged TIFF file: strips of %lu rows in %lld bytes",
                           (unsigned long)rps, (long long)ssize);
            goto done;
        }
        if (!(buf = malloc((size_t)ssize))) {
            st = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for a TIFF strip");
            goto done;
        }
        for (uint32_t y0 = 0; y0 < h && !bad; y0 += rps) {
            uint32_t ny = h - y0 < rps ? h - y0 : rps;
            tmsize_t want = (tmsize_t)((size_t)ny * w * bps);
            if (TIFFReadEncodedStrip(tif, TIFFComputeStrip(tif, y0, 0), buf, want) < want) {
                st = cls_error(ctx, CLS_ERR_INPUT, path, 0, "damaged or truncated TIFF file: rows %lu to %lu: %s",
                               (unsigned long)y0, (unsigned long)(y0 + ny - 1), err.msg[0] ? err.msg : "read error");
                goto done;
            }
            int b = widen(data + (size_t)y0 * w, buf, (size_t)ny * w, bits);
            if (b) bad = 1, st = cls_error(ctx, CLS_ERR_INPUT, path, 0,
                                           "pixel (%lu, %lu) is not finite — raw counts must be finite",
                                           (unsigned long)((size_t)(b - 1) % w), (unsigned long)(y0 + (size_t)(b - 1) / w));
        }
    }
    if (st == CLS_OK) {
        out->w = (int)w;
        out->h = (int)h;
        out->data = data;
        data = NULL;
    }
done:
    free(buf);
    free(data);
    TIFFClose(tif); /* closes fd */
    return st;
}

cls_status cls_tiff_write(cls_ctx *ctx, const char *path, int fd, uint16_t *px, int w, int h) {
    tiff_err err = {path, {0}};
    TIFF *tif = open_fd(fd, path, "w", &err, 0);
    if (!tif) {
        close(fd);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "cannot write the TIFF image: %s", err.msg[0] ? err.msg : "libtiff");
    }
    /* strips of about 64 KiB: libtiff's own suggestion */
    uint32_t rps = TIFFDefaultStripSize(tif, (uint32_t)(65536 / (2 * (size_t)w) + 1));
    int ok = TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, (uint32_t)w) && TIFFSetField(tif, TIFFTAG_IMAGELENGTH, (uint32_t)h) &&
             TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 16) && TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 1) &&
             TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_UINT) &&
             TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK) &&
             TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) &&
             TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_ADOBE_DEFLATE) &&
             TIFFSetField(tif, TIFFTAG_PREDICTOR, PREDICTOR_HORIZONTAL) && TIFFSetField(tif, TIFFTAG_ZIPQUALITY, 1) &&
             TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, rps);
    for (int y = 0; ok && y < h; y++)
        ok = TIFFWriteScanline(tif, px + (size_t)y * (size_t)w, (uint32_t)y, 0) == 1;
    errno = 0;
    ok = ok && TIFFFlush(tif) == 1;
    int e = errno;
    TIFFClose(tif); /* closes fd */
    if (!ok)
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot write the TIFF image: %s%s%s",
                         err.msg[0] ? err.msg : "write error", e ? " — " : "", e ? strerror(e) : "");
    return CLS_OK;
}
