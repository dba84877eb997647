/* Raw float images as OpenEXR through the OpenEXR C library, for acquire/image_cv.cpp:
 * writing (one FLOAT channel "Y", scanlines, ZIP), and a probe of a file's channels and size
 * before cls_image_read_exr (which would form luminance from R, G, B) decodes it. Nothing here holds global state: every call has its
 * own OpenEXR context and file descriptor, so frames can be written from several threads. */
#include "cls_acquire.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <openexr.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* Shared with image_cv.cpp (declared there too; there is no private header in acquire/ for
 * the two). */
cls_status cls_raw_exr_write(cls_ctx *ctx, const char *path, const cls_image *im);
int cls_raw_exr_probe(const char *path, int *channels, long *w, long *h);

#define EXR_MSG_MAX 512

typedef struct raw_exr_io {
    int fd;
    int io_errno;          /* errno of the first failed write */
    char msg[EXR_MSG_MAX]; /* OpenEXR's first message */
} raw_exr_io;

static void on_error(exr_const_context_t c, exr_result_t code, const char *msg) {
    void *ud = NULL;
    if (!c || exr_get_user_data(c, &ud) != EXR_ERR_SUCCESS || !ud) return;
    raw_exr_io *io = ud;
    if (!io->msg[0]) snprintf(io->msg, sizeof io->msg, "%s", msg && *msg ? msg : exr_get_default_error_message(code));
}

static int64_t io_write(exr_const_context_t c, void *ud, const void *buf, uint64_t sz, uint64_t off,
                        exr_stream_error_func_ptr_t err) {
    raw_exr_io *io = ud;
    const uint8_t *p = buf;
    uint64_t done = 0;
    if (sz > (uint64_t)SSIZE_MAX || off > (uint64_t)INT64_MAX) {
        if (err) err(c, EXR_ERR_WRITE_IO, "write request of %llu bytes is out of range", (unsigned long long)sz);
        return -1;
    }
    while (done < sz) {
        ssize_t r = pwrite(io->fd, p + done, (size_t)(sz - done), (off_t)(off + done));
        if (r < 0) {
            if (errno == EINTR) continue;
            if (!io->io_errno) io->io_errno = errno;
            if (err) err(c, EXR_ERR_WRITE_IO, "write failed: %s", strerror(errno));
            return -1;
        }
        done += (uint64_t)r;
    }
    return (int64_t)done;
}

/* Writes every scanline chunk of part 0 from the row-major float image. */
static exr_result_t write_chunks(exr_context_t ex, const cls_image *im) {
    int32_t spc = 1;
    exr_result_t rv = exr_get_scanlines_per_chunk(ex, 0, &spc);
    if (rv != EXR_ERR_SUCCESS) return rv;
    exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
    int first = 1;
    for (int y = 0; y < im->h && rv == EXR_ERR_SUCCESS; y += spc) {
        exr_chunk_info_t ci;
        rv = exr_write_scanline_chunk_info(ex, 0, y, &ci);
        if (rv != EXR_ERR_SUCCESS) break;
        rv = first ? exr_encoding_initialize(ex, 0, &ci, &enc) : exr_encoding_update(ex, 0, &ci, &enc);
        if (rv != EXR_ERR_SUCCESS) break;
        for (int c = 0; c < enc.channel_count; c++) {
            exr_coding_channel_info_t *ch = &enc.channels[c];
            ch->user_bytes_per_element = 4;
            ch->user_data_type = EXR_PIXEL_FLOAT;
            ch->user_pixel_stride = 4;
            ch->user_line_stride = 4 * im->w;
            ch->encode_from_ptr = (const uint8_t *)(im->data + (size_t)(ci.start_y) * (size_t)im->w);
        }
        if (first) rv = exr_encoding_choose_default_routines(ex, 0, &enc);
        first = 0;
        if (rv == EXR_ERR_SUCCESS) rv = exr_encoding_run(ex, 0, &enc);
    }
    if (!first) {
        exr_result_t d = exr_encoding_destroy(ex, &enc);
        if (rv == EXR_ERR_SUCCESS) rv = d;
    }
    return rv;
}

cls_status cls_raw_exr_write(cls_ctx *ctx, const char *path, const cls_image *im) {
    size_t n = strlen(path) + 16;
    char *tmp = malloc(n);
    if (!tmp) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    snprintf(tmp, n, "%s.XXXXXX", path);
    raw_exr_io io;
    memset(&io, 0, sizeof io);
    io.fd = mkstemp(tmp);
    if (io.fd < 0) {
        cls_status st = cls_error(ctx, CLS_ERR_IO, path, 0,
                                  "cannot create a temporary file next to it: %s — check that the directory exists and is writable",
                                  strerror(errno));
        free(tmp);
        return st;
    }
    (void)fchmod(io.fd, 0644); /* mkstemp makes 0600; an image is no secret */

    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = on_error;
    init.user_data = &io;
    init.write_fn = io_write;
    exr_context_t ex = NULL;
    const char *stage = "creating the OpenEXR context";
    exr_result_t rv = exr_start_write(&ex, path, EXR_WRITE_FILE_DIRECTLY, &init);
    int idx = -1;
    if (rv == EXR_ERR_SUCCESS) {
        stage = "defining the image";
        rv = exr_add_part(ex, "raw", EXR_STORAGE_SCANLINE, &idx);
    }
    if (rv == EXR_ERR_SUCCESS) rv = exr_initialize_required_attr_simple(ex, idx, im->w, im->h, EXR_COMPRESSION_ZIP);
    if (rv == EXR_ERR_SUCCESS) rv = exr_add_channel(ex, idx, "Y", EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LINEAR, 1, 1);
    if (rv == EXR_ERR_SUCCESS) {
        stage = "writing the header";
        rv = exr_write_header(ex);
    }
    if (rv == EXR_ERR_SUCCESS) {
        stage = "writing the pixels";
        rv = write_chunks(ex, im);
    }
    char why[EXR_MSG_MAX] = "";
    if (rv != EXR_ERR_SUCCESS) snprintf(why, sizeof why, "%s", io.msg[0] ? io.msg : exr_get_default_error_message(rv));
    if (ex) {
        /* exr_finish writes the chunk offset table: its failure is a failed write too */
        io.msg[0] = 0;
        exr_result_t fr = exr_finish(&ex);
        if (rv == EXR_ERR_SUCCESS && fr != EXR_ERR_SUCCESS) {
            rv = fr;
            stage = "writing the chunk offset table";
            snprintf(why, sizeof why, "%s", io.msg[0] ? io.msg : exr_get_default_error_message(fr));
        }
    }
    cls_status st = CLS_OK;
    if (rv != EXR_ERR_SUCCESS)
        st = cls_error(ctx, io.io_errno ? CLS_ERR_IO : CLS_ERR_INTERNAL, path, 0, "OpenEXR failed while %s: %s — %s", stage,
                       why, io.io_errno ? "check free space and permissions" : "this is a bug in cls or OpenEXR");
    else if (fsync(io.fd) != 0)
        st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot flush the file: %s — check free space", strerror(errno));
    if (close(io.fd) != 0 && st == CLS_OK)
        st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot close the file: %s — check free space", strerror(errno));
    if (st == CLS_OK && rename(tmp, path) != 0)
        st = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot rename %s into place: %s", tmp, strerror(errno));
    if (st != CLS_OK) unlink(tmp);
    free(tmp);
    return st;
}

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
