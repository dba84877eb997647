/* image_png.c — raw images in PNG through libpng (for image_raw.c). One grey channel of 1 to
 * 16 bits, read as the stored counts: no gamma, sBIT, tRNS or palette transform. libpng's
 * errors end in a longjmp to the call that set it up, its warnings are dropped; nothing is
 * printed and nothing is global, so images are read from several threads at once.
 *
 * The common case — 8 or 16 bits of grey, not interlaced, every chunk's CRC right, no
 * critical chunk but IHDR, IDAT and IEND, one zlib stream that fills the image exactly — is
 * decoded by png_fast instead: the file read at once, the stream inflated by libdeflate, the
 * five row filters undone here. libpng inflates through zlib, and on the demo's frames
 * (150 x 151 pixels, 16 bits) that made reading a PNG 4.6 times slower. Anything else, every
 * damaged file included, goes to libpng, so what is accepted and what each error says stay
 * libpng's (docs/MEASUREMENT_SET.md, "Cost"). */
#include "internal_image.h"

#include <libdeflate.h>
#include <png.h>

#include <errno.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stdint.h>
#include <sys/stat.h>
#include <unistd.h>

typedef struct png_err {
    char msg[200];
} png_err;

static void on_error(png_structp png, png_const_charp msg) {
    png_err *e = (png_err *)png_get_error_ptr(png);
    if (e) snprintf(e->msg, sizeof e->msg, "%s", msg ? msg : "unknown error");
    png_longjmp(png, 1);
}

static void on_warning(png_structp png, png_const_charp msg) {
    (void)png; /* ancillary trouble (a bad iCCP profile, a text chunk) does not touch the counts */
    (void)msg;
}

static const char *colour_name(int ct) {
    switch (ct) {
    case PNG_COLOR_TYPE_GRAY_ALPHA: return "grey + alpha";
    case PNG_COLOR_TYPE_RGB: return "RGB";
    case PNG_COLOR_TYPE_RGB_ALPHA: return "RGB + alpha";
    case PNG_COLOR_TYPE_PALETTE: return "palette";
    default: return "unknown";
    }
}

/* The decoded state that must survive a longjmp lives here, not in locals. */
typedef struct png_job {
    FILE *f;
    png_structp png;
    png_infop info;
    float *data;
    png_bytep *rows;
} png_job;

static void job_end(png_job *j) {
    png_destroy_read_struct(&j->png, j->info ? &j->info : NULL, NULL);
    if (j->f) fclose(j->f);
    free(j->rows);
    free(j->data);
}

/* ---------------------------------------------------------------- the fast path */

/* Files up to this size are read whole (a 24 MP 16-bit frame deflates to about 40 MB); a
 * larger one streams through libpng, so a file padded with huge chunks takes no more memory. */
#define PNG_FAST_MAX_FILE ((size_t)64 << 20)

static inline uint32_t rd32(const unsigned char *p) {
    return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
}

static int read_all(int fd, unsigned char *buf, size_t n) {
    size_t done = 0;
    while (done < n) {
        ssize_t r = pread(fd, buf + done, n - done, (off_t)done);
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) return 0;
        done += (size_t)r;
    }
    return 1;
}

/* Undoes the row filters of h rows of rb bytes (each after its filter byte) in place, bpp
 * bytes a pixel; 0 on a filter type other than 0-4. */
static int unfilter(unsigned char *raw, size_t rb, size_t h, size_t bpp) {
    const unsigned char *prev = NULL;
    for (size_t y = 0; y < h; y++) {
        unsigned char *row = raw + y * (rb + 1), f = row[0], *x = row + 1;
        switch (f) {
        case 0: break;
        case 1:
            for (size_t i = bpp; i < rb; i++) x[i] = (unsigned char)(x[i] + x[i - bpp]);
            break;
        case 2:
            if (prev)
                for (size_t i = 0; i < rb; i++) x[i] = (unsigned char)(x[i] + prev[i]);
            break;
        case 3:
            for (size_t i = 0; i < rb; i++) {
                unsigned a = i >= bpp ? x[i - bpp] : 0, b = prev ? prev[i] : 0;
                x[i] = (unsigned char)(x[i] + ((a + b) >> 1));
            }
            break;
        case 4:
            for (size_t i = 0; i < rb; i++) {
                int a = i >= bpp ? x[i - bpp] : 0, b = prev ? prev[i] : 0, c = i >= bpp && prev ? prev[i - bpp] : 0;
                int pp = a + b - c, pa = abs(pp - a), pb = abs(pp - b), pc = abs(pp - c);
                x[i] = (unsigned char)(x[i] + (pa <= pb && pa <= pc ? a : pb <= pc ? b : c));
            }
            break;
        default: return 0;
        }
        prev = x;
    }
    return 1;
}

/* The common case (see the top of the file). Returns 1 when it decoded the image into *out,
 * 0 when libpng is to read it instead (nothing reported); -1 when out of memory (reported). */
static int png_fast(cls_image *out, cls_ctx *ctx, const char *path, int fd) {
    struct stat sb;
    if (fstat(fd, &sb) != 0 || sb.st_size < 8 + 25 + 12 || (uint64_t)sb.st_size > PNG_FAST_MAX_FILE) return 0;
    size_t n = (size_t)sb.st_size;
    unsigned char *file = malloc(n), *zcat = NULL, *raw = NULL;
    float *data = NULL;
    struct libdeflate_decompressor *dc = NULL;
    int rc = 0;
    if (!file) { rc = -1; goto done; }
    if (!read_all(fd, file, n)) goto done;
    /* the chunks: bounds, CRCs, the header, where the image data lies */
    uint32_t w = 0, h = 0;
    size_t bpp = 0, zbytes = 0, nidat = 0;
    const unsigned char *z1 = NULL; /* the IDAT data when there is one IDAT */
    int idat_state = 0;             /* 0 none yet, 1 in the IDAT run, 2 after it */
    size_t off = 8;
    for (int k = 0;; k++) {
        if (n - off < 12) goto done;
        uint32_t len = rd32(file + off);
        const unsigned char *type = file + off + 4, *d = file + off + 8;
        if (len > n - off - 12) goto done;
        if ((uint32_t)libdeflate_crc32(0, type, (size_t)len + 4) != rd32(d + len)) goto done;
        int is_idat = memcmp(type, "IDAT", 4) == 0;
        if (k == 0) {
            if (memcmp(type, "IHDR", 4) != 0 || len != 13) goto done;
            w = rd32(d);
            h = rd32(d + 4);
            /* grey, 8 or 16 bits, deflate, adaptive filters, not interlaced */
            if (!(d[9] == 0 && (d[8] == 8 || d[8] == 16) && d[10] == 0 && d[11] == 0 && d[12] == 0)) goto done;
            if (w == 0 || h == 0 || w > 0x7fffffffu || h > 0x7fffffffu) goto done;
            bpp = d[8] / 8;
        } else if (is_idat) {
            if (idat_state == 2) goto done; /* IDATs must be consecutive */
            idat_state = 1;
            zbytes += len;
            z1 = d;
            nidat++;
        } else {
            if (idat_state == 1) idat_state = 2;
            if (memcmp(type, "IEND", 4) == 0) break;
            if (!(type[0] & 0x20)) goto done; /* a critical chunk libpng would judge */
        }
        off += 12 + (size_t)len;
    }
    if (nidat == 0) goto done;
    size_t rb = (size_t)w * bpp, npix = (size_t)w * (size_t)h;
    if (rb + 1 > SIZE_MAX / h) goto done;
    size_t need = (rb + 1) * (size_t)h;
    const unsigned char *z = z1;
    if (nidat > 1) {
        if (!(zcat = malloc(zbytes))) { rc = -1; goto done; }
        size_t at = 0;
        for (size_t o = 8;;) {
            uint32_t len = rd32(file + o);
            if (memcmp(file + o + 4, "IDAT", 4) == 0) {
                memcpy(zcat + at, file + o + 8, len);
                at += len;
            } else if (memcmp(file + o + 4, "IEND", 4) == 0) break;
            o += 12 + (size_t)len;
        }
        z = zcat;
    }
    raw = malloc(need);
    data = malloc(npix * sizeof(float));
    dc = libdeflate_alloc_decompressor();
    if (!raw || !data || !dc) { rc = -1; goto done; }
    size_t in_used = 0, got = 0;
    if (libdeflate_zlib_decompress_ex(dc, z, zbytes, raw, need, &in_used, &got) != LIBDEFLATE_SUCCESS || got != need ||
        in_used != zbytes)
        goto done;
    if (!unfilter(raw, rb, h, bpp)) goto done;
    for (size_t y = 0; y < h; y++) {
        const unsigned char *r = raw + y * (rb + 1) + 1;
        float *o = data + y * (size_t)w;
        if (bpp == 2)
            for (size_t x = 0; x < w; x++) o[x] = (float)((unsigned)r[2 * x] << 8 | r[2 * x + 1]);
        else
            for (size_t x = 0; x < w; x++) o[x] = (float)r[x];
    }
    out->w = (int)w;
    out->h = (int)h;
    out->data = data;
    data = NULL;
    rc = 1;
done:
    if (rc < 0) cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for a PNG image of %lld bytes", (long long)sb.st_size);
    libdeflate_free_decompressor(dc);
    free(file);
    free(zcat);
    free(raw);
    free(data);
    return rc;
}

/* ---------------------------------------------------------------- through libpng */

cls_status cls_png_read(cls_image *out, cls_ctx *ctx, const char *path, int fd) {
    int fast = png_fast(out, ctx, path, fd);
    if (fast != 0) {
        close(fd);
        return fast > 0 ? CLS_OK : CLS_ERR_NOMEM;
    }
    png_err err = {{0}};
    png_job job = {0}, *j = &job;
    j->f = fdopen(fd, "rb");
    if (!j->f) {
        int e = errno;
        close(fd);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "cannot read image: %s", strerror(e));
    }
    j->png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &err, on_error, on_warning);
    if (j->png) j->info = png_create_info_struct(j->png);
    if (!j->png || !j->info) {
        job_end(j);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for the PNG decoder");
    }
    cls_status st = CLS_OK;
    if (setjmp(png_jmpbuf(j->png))) {
        /* the chunk walk found every chunk complete, so what fails here is the content */
        st = cls_error(ctx, strstr(err.msg, "memory") ? CLS_ERR_NOMEM : CLS_ERR_INPUT, path, 0,
                       "damaged PNG file: %s", err.msg);
        job_end(j);
        return st;
    }
    png_set_crc_action(j->png, PNG_CRC_ERROR_QUIT, PNG_CRC_ERROR_QUIT); /* a damaged byte is an error */
    png_init_io(j->png, j->f);
    png_read_info(j->png, j->info);
    png_uint_32 w = 0, h = 0;
    int depth = 0, ct = 0, interlace = 0;
    png_get_IHDR(j->png, j->info, &w, &h, &depth, &ct, &interlace, NULL, NULL);
    if (ct != PNG_COLOR_TYPE_GRAY) {
        int nch = ct == PNG_COLOR_TYPE_GRAY_ALPHA ? 2 : ct == PNG_COLOR_TYPE_RGB ? 3 : ct == PNG_COLOR_TYPE_RGB_ALPHA ? 4 : 0;
        if (nch) st = cls_error(ctx, CLS_ERR_INPUT, path, 0, "expected one channel (raw counts), found %d (%s)", nch,
                                colour_name(ct));
        else st = cls_error(ctx, CLS_ERR_INPUT, path, 0,
                            "a %s PNG — raw counts are one grey channel, stored as the counts themselves",
                            colour_name(ct));
        job_end(j);
        return st;
    }
    if (depth < 8) png_set_packing(j->png); /* 1, 2, 4 bits: one byte a pixel, the value unchanged */
    if (interlace != PNG_INTERLACE_NONE) (void)png_set_interlace_handling(j->png);
    png_read_update_info(j->png, j->info);
    size_t rowbytes = png_get_rowbytes(j->png, j->info);
    size_t npix = (size_t)w * (size_t)h; /* the walk checked w x h against the limit */
    if (rowbytes > (size_t)w * sizeof(float) || rowbytes < (size_t)w * (depth == 16 ? 2u : 1u)) {
        job_end(j);
        return cls_error(ctx, CLS_ERR_INTERNAL, path, 0, "PNG row of %zu bytes for %lu pixels", rowbytes,
                         (unsigned long)w);
    }
    j->data = malloc(npix * sizeof(float));
    j->rows = malloc((size_t)h * sizeof *j->rows);
    if (!j->data || !j->rows) {
        job_end(j);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for a %lu x %lu image", (unsigned long)w,
                         (unsigned long)h);
    }
    /* Each row decodes into the first bytes of its own float row, then widens in place from
     * the right end: the float at x (bytes 4x..) lies at or after the sample at x (bytes 2x or
     * x), so no sample is overwritten before it is read. */
    for (png_uint_32 y = 0; y < h; y++) j->rows[y] = (png_bytep)(j->data + (size_t)y * w);
    png_read_image(j->png, j->rows);
    png_read_end(j->png, NULL);
    for (png_uint_32 y = 0; y < h; y++) {
        const unsigned char *s = j->rows[y];
        float *d = j->data + (size_t)y * w;
        if (depth == 16)
            for (size_t x = w; x-- > 0;) d[x] = (float)((unsigned)s[2 * x] << 8 | s[2 * x + 1]);
        else
            for (size_t x = w; x-- > 0;) d[x] = (float)s[x];
    }
    out->w = (int)w;
    out->h = (int)h;
    out->data = j->data;
    j->data = NULL;
    job_end(j);
    return CLS_OK;
}

/* Write side: the state a longjmp must find. */
typedef struct png_wjob {
    FILE *f;
    png_structp png;
    png_infop info;
} png_wjob;

cls_status cls_png_write(cls_ctx *ctx, const char *path, int fd, uint16_t *px, int w, int h) {
    png_err err = {{0}};
    png_wjob job = {0}, *j = &job;
    j->f = fdopen(fd, "wb");
    if (!j->f) {
        int e = errno;
        close(fd);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "cannot write the image: %s", strerror(e));
    }
    j->png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, on_error, on_warning);
    if (j->png) j->info = png_create_info_struct(j->png);
    unsigned char *row = malloc(2 * (size_t)w);
    if (!j->png || !j->info || !row) {
        png_destroy_write_struct(&j->png, j->info ? &j->info : NULL);
        fclose(j->f);
        free(row);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory for the PNG encoder");
    }
    unsigned char *volatile vrow = row;
    if (setjmp(png_jmpbuf(j->png))) {
        png_destroy_write_struct(&j->png, &j->info);
        fclose(j->f);
        free(vrow);
        return cls_error(ctx, errno == ENOSPC || errno == EIO ? CLS_ERR_IO : CLS_ERR_INTERNAL, path, 0,
                         "cannot write the PNG image: %s%s%s", err.msg, errno ? " — " : "", errno ? strerror(errno) : "");
    }
    png_init_io(j->png, j->f);
    png_set_IHDR(j->png, j->info, (png_uint_32)w, (png_uint_32)h, 16, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    /* noisy raw data: speed over size. No row filter: libpng's default tries all five on
     * every row and keeps the best, which on sensor noise gains nothing (the demo's lamp
     * frames: 179 MB unfiltered, 180 MB with the search) and was a quarter of the camera
     * simulator's time (docs/MEASUREMENT_SET.md, "Cost") */
    png_set_compression_level(j->png, 1);
    png_set_filter(j->png, PNG_FILTER_TYPE_BASE, PNG_FILTER_NONE);
    png_write_info(j->png, j->info);
    for (int y = 0; y < h; y++) {
        const uint16_t *s = px + (size_t)y * (size_t)w;
        for (int x = 0; x < w; x++) {
            row[2 * x] = (unsigned char)(s[x] >> 8); /* PNG samples are big-endian */
            row[2 * x + 1] = (unsigned char)(s[x] & 0xff);
        }
        png_write_row(j->png, row);
    }
    png_write_end(j->png, NULL);
    png_destroy_write_struct(&j->png, &j->info);
    free(row);
    int bad = ferror(j->f);
    errno = 0;
    if (fclose(j->f) != 0 || bad)
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot write: %s — check free space",
                         errno ? strerror(errno) : "write error");
    return CLS_OK;
}
