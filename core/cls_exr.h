/* cls_exr.h — OpenEXR helpers every writer shares: a float image and the ZIP encoder guard.
 * Part of the core module; include "cls_core.h" for all of it (docs/ARCHITECTURE.md §2). */
#ifndef CLS_EXR_H
#define CLS_EXR_H

#include "cls_ctx.h"

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* A single-channel float image, row major (owned). */
typedef struct cls_image { int w, h; float *data; } cls_image;
void cls_image_free(cls_image *im); /* frees data, zeroes the struct */
/* Writes a single-channel float OpenEXR image (channel "Y", ZIP) through a temporary file
 * and rename; errors name the file. Thread-safe. */
cls_status cls_image_write_exr(cls_ctx *ctx, const char *path, const cls_image *im);

/* Every cls writer that runs an OpenEXR encode pipeline calls this right after
 * exr_encoding_choose_default_routines(). It works around OpenEXR 3.1.5 (Debian 12), whose
 * ZIP encoder writes deflated bytes that are exactly as long as the raw chunk, which every
 * reader then takes for raw pixels (OpenEXR issue 2306): the pipeline's compress step is
 * wrapped so that such a chunk is stored raw, as a fixed encoder does. The guard uses the
 * pipeline's encoding_user_data; `guard` (zeroed by the caller) must outlive the pipeline
 * and counts the chunks it stored raw. Calling it again on the same pipeline is harmless; a
 * pipeline without compression is left alone. */
struct _exr_encode_pipeline;
typedef struct cls_exr_guard {
    int32_t (*inner)(struct _exr_encode_pipeline *enc); /* the library's compress step */
    uint64_t stored_raw; /* chunks the guard stored raw */
} cls_exr_guard;
void cls_exr_guard_compress(struct _exr_encode_pipeline *enc, cls_exr_guard *guard);

#ifdef __cplusplus
}
#endif
#endif
