/* internal_image.h — what the raw image reader (image_raw.c) shares with its decoders
 * (image_png.c, image_tiff.c, image_exr_probe.c). Not public: the module's interface is
 * cls_raw_read and cls_raw_write in cls_acquire.h. */
#ifndef CLS_INTERNAL_IMAGE_H
#define CLS_INTERNAL_IMAGE_H

#include "cls_acquire.h"

#include <stdint.h>

/* CLS_ERR_LIMIT for an empty image or one over the context's max_image_pixels; CLS_ERR_INPUT,
 * naming both sizes, when expect_w/h > 0 and the size differs. */
cls_status cls_raw_check_size(cls_ctx *ctx, const char *path, long w, long h, int expect_w, int expect_h);

/* Decoders: `fd` is open on `path` (already checked to start with the format's signature, and
 * for PNG walked chunk by chunk and its size checked); they close it. On success *out holds a
 * malloc'ed one-channel float image of the stored values. */
cls_status cls_png_read(cls_image *out, cls_ctx *ctx, const char *path, int fd);
cls_status cls_tiff_read(cls_image *out, cls_ctx *ctx, const char *path, int fd, int expect_w, int expect_h);

/* Encoders: 16-bit grey `px` (w x h, row-major) into `fd`, a new temporary file for `path`
 * (named in messages); they close it and say whether everything reached the file. `px` is
 * scratch: libtiff's predictor differences each row in place as it writes it. */
cls_status cls_png_write(cls_ctx *ctx, const char *path, int fd, uint16_t *px, int w, int h);
cls_status cls_tiff_write(cls_ctx *ctx, const char *path, int fd, uint16_t *px, int w, int h);

/* The first part's channel count and data-window size of an OpenEXR file without decoding any
 * pixel; 0 when it cannot be opened as OpenEXR (cls_image_read_exr then says why). */
int cls_raw_exr_probe(const char *path, int *channels, long *w, long *h);

#endif
