/* image_png.c — raw images in PNG through libpng (for image_raw.c). One grey channel of 1 to
 * 16 bits, read as the stored counts: no gamma, sBIT, tRNS or palette transform. libpng's
 * errors end in a longjmp to the call that set it up, its warnings are dropped; nothing is
 * printed and nothing is global, so images are read from several threads at once. */
#include "internal_image.h"

#include <png.h>

#include <errno.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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

cls_status cls_png_read(cls_image *out, cls_ctx *ctx, const char *path, int fd) {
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
