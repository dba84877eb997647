/* A probe of an OpenEXR file's channels and size before cls_image_read_exr (which would form
 * luminance from R, G, B) decodes it, for acquire/image_raw.c. Writing single-channel EXR
 * images is core's (cls_image_write_exr, core/lf_exr.c). No global state. */
#include "cls_acquire.h"
#include "internal_image.h"

#include <openexr.h>
#include <unistd.h>

/* Silences OpenEXR's default handler (which prints) while probing. */
static void quiet(exr_const_context_t c, exr_result_t code, const char *msg) {
    (void)c; (void)code; (void)msg;
}

/* The first part's channel count and data-window size without decoding any pixel; 0 when
 * the file cannot be opened as OpenEXR (cls_image_read_exr then says why). */
int cls_raw_exr_probe(const char *path, int *channels, long *w, long *h) {
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = quiet;
    exr_context_t f = NULL;
    int fd = cls_open_input(path); /* OpenEXR would wait on a FIFO */
    if (fd < 0) return 0;
    close(fd);
    if (exr_start_read(&f, path, &init) != EXR_ERR_SUCCESS) {
        if (f) exr_finish(&f);
        return 0;
    }
    const exr_attr_chlist_t *ch = NULL;
    exr_attr_box2i_t dw;
    int ok = exr_get_channels(f, 0, &ch) == EXR_ERR_SUCCESS && ch && exr_get_data_window(f, 0, &dw) == EXR_ERR_SUCCESS;
    if (ok) {
        *channels = ch->num_channels;
        *w = (long)dw.max.x - (long)dw.min.x + 1;
        *h = (long)dw.max.y - (long)dw.min.y + 1;
    }
    exr_finish(&f);
    return ok;
}
