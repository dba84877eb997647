/* .cls.exr: the canned light source as one multi-part tiled OpenEXR file (docs/FORMAT.md).
 *
 * Both directions go through the OpenEXR C API with our own file callbacks: that keeps the
 * context's user_data ours (the default file I/O replaces it with its handle), so that the
 * error handler can put OpenEXR's messages into our message instead of on stderr, and it
 * lets the writer own a uniquely named temporary file that is renamed only when complete. */
#include "cls_core.h"

#include <libdeflate.h>
#include <openexr.h>
#include <xxhash.h>

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define EXR_MSG_MAX 512

static const char *const UNITS_LUMINANCE = "cd/m^2";
static const char *const UNITS_RADIANCE = "W/(sr m^2)";
static const char *const NODE_PLACEMENT = "cell-centres";
static const char *const RECONSTRUCTION = "quadrilinear";

/* What the OpenEXR callbacks share with us through the context's user_data. */
typedef struct exr_io {
    int fd;
    int io_errno;            /* errno of the first failed read or write, 0 if none */
    char msg[EXR_MSG_MAX];   /* the last message OpenEXR reported */
} exr_io;

/* The exr_io of the file this thread is writing. OpenEXR 3.1.5 calls the error handler of a
 * write context with the context's lock held, and exr_get_user_data takes that lock: asking it
 * from the handler deadlocks on the first failed write (found by tests/cli_faults.sh: a full
 * disk hung `cls resample` for ever). Writes happen on the thread that started them; reads
 * take no lock and use user_data. */
static _Thread_local exr_io *writing_io;

static void on_exr_error(exr_const_context_t c, exr_result_t code, const char *msg) {
    void *ud = NULL;
    exr_io *io = writing_io;
    if (!io && (!c || exr_get_user_data(c, &ud) != EXR_ERR_SUCCESS || !(io = ud))) return;
    snprintf(io->msg, sizeof io->msg, "%s", msg && *msg ? msg : exr_get_default_error_message(code));
}

/* OpenEXR's message for a failed call, or the generic text of its code. */
static const char *exr_why(const exr_io *io, exr_result_t rv) {
    return io->msg[0] ? io->msg : exr_get_default_error_message(rv);
}

static int64_t io_read(exr_const_context_t c, void *ud, void *buf, uint64_t sz, uint64_t off,
                       exr_stream_error_func_ptr_t err) {
    exr_io *io = ud;
    uint8_t *p = buf;
    uint64_t done = 0;
    if (sz > (uint64_t)SSIZE_MAX || off > (uint64_t)INT64_MAX) {
        if (err) err(c, EXR_ERR_READ_IO, "read request of %llu bytes is out of range", (unsigned long long)sz);
        return -1;
    }
    while (done < sz) {
        ssize_t r = pread(io->fd, p + done, (size_t)(sz - done), (off_t)(off + done));
        if (r < 0) {
            if (errno == EINTR) continue;
            if (!io->io_errno) io->io_errno = errno;
            if (err) err(c, EXR_ERR_READ_IO, "read failed: %s", strerror(errno));
            return -1;
        }
        if (r == 0) break; /* end of file: OpenEXR reports the short read */
        done += (uint64_t)r;
    }
    return (int64_t)done;
}

static int64_t io_size(exr_const_context_t c, void *ud) {
    (void)c;
    exr_io *io = ud;
    struct stat st;
    return fstat(io->fd, &st) == 0 ? (int64_t)st.st_size : -1;
}

static int64_t io_write(exr_const_context_t c, void *ud, const void *buf, uint64_t sz, uint64_t off,
                        exr_stream_error_func_ptr_t err) {
    exr_io *io = ud;
    if (sz > (uint64_t)SSIZE_MAX || off > (uint64_t)INT64_MAX) {
        if (err) err(c, EXR_ERR_WRITE_IO, "write request of %llu bytes is out of range", (unsigned long long)sz);
        return -1;
    }
    if (cls_pwrite_all(io->fd, buf, (size_t)sz, off) != 0) {
        if (!io->io_errno) io->io_errno = errno;
        if (err) err(c, EXR_ERR_WRITE_IO, "write failed: %s", strerror(errno));
        return -1;
    }
    return (int64_t)sz;
}

/* An OpenEXR write context whose bytes go to io->fd through io_write (path names the file in
 * OpenEXR's messages only). */
static exr_result_t start_write(exr_context_t *ex, const char *path, exr_io *io) {
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = on_exr_error;
    init.user_data = io;
    init.write_fn = io_write;
    writing_io = io;
    exr_result_t rv = exr_start_write(ex, path, EXR_WRITE_FILE_DIRECTLY, &init);
    if (rv != EXR_ERR_SUCCESS) writing_io = NULL;
    return rv;
}

/* exr_finish of a context start_write made (it writes the chunk offset tables). */
static exr_result_t finish_write(exr_context_t *ex) {
    exr_result_t rv = exr_finish(ex);
    writing_io = NULL;
    return rv;
}

/* ---------------------------------------------------------------- the ZIP equal-size guard
 *
 * A chunk whose packed size equals the part's unpacked chunk size is raw: every OpenEXR
 * reader decodes it so, whatever the part's compression. OpenEXR 3.1.5 (Debian 12) keeps the
 * deflated bytes when they are exactly as long as the raw chunk (its ZIP encoder tests
 * `deflated > raw` where `>=` is meant; OpenEXR issue 2306), so such a chunk reads back as
 * its own deflate stream taken for pixels: NaN and 1e38 in an image that wrote without an
 * error. The guard wraps the pipeline's compress step and, in exactly that case, puts the
 * raw packed bytes in the compressed buffer instead. That is the file a fixed encoder
 * writes; the raw bytes are the same length, so nothing else in the pipeline changes.
 * The packed buffer is the encoder's input and still holds the raw bytes: ZIP reorders and
 * predicts into a scratch buffer (as do the other compressors). */
static exr_result_t guarded_compress(exr_encode_pipeline_t *enc) {
    cls_exr_guard *g = enc->encoding_user_data;
    exr_result_t rv = g->inner(enc);
    if (rv == EXR_ERR_SUCCESS && enc->packed_bytes > 0 && enc->compressed_bytes == enc->packed_bytes &&
        enc->compressed_buffer && enc->compressed_buffer != enc->packed_buffer) {
        memcpy(enc->compressed_buffer, enc->packed_buffer, (size_t)enc->packed_bytes);
        g->stored_raw++;
    }
    return rv;
}

void cls_exr_guard_compress(exr_encode_pipeline_t *enc, cls_exr_guard *guard) {
    if (!enc || !guard || !enc->compress_fn) return; /* no compression: chunks are raw already */
    if (enc->compress_fn != guarded_compress) {
        guard->inner = enc->compress_fn;
        enc->compress_fn = guarded_compress;
    }
    enc->encoding_user_data = guard;
}

static const char *units_of(cls_quantity q) { return q == CLS_RADIANCE ? UNITS_RADIANCE : UNITS_LUMINANCE; }

/* World point of the slab plane at in-plane coordinates (a, b), at `off` along the normal. */
static cls_vec3 slab_point(const cls_slab *sl, double a, double b, double off) {
    cls_vec3 p = cls_v3(0, 0, 0);
    cls_v3_set(&p, sl->axis, sl->w + sl->sign * off);
    cls_v3_set(&p, (sl->axis + 1) % 3, a);
    cls_v3_set(&p, (sl->axis + 2) % 3, b);
    return p;
}

static cls_vec3 slab_edge(const cls_slab *sl, int which, double len) {
    cls_vec3 e = cls_v3(0, 0, 0);
    cls_v3_set(&e, (sl->axis + which) % 3, len);
    return e;
}

/* The redundant geometric description: plane origins and full edge vectors (world, m). */
static void slab_frame(const cls_slab *sl, cls_vec3 out[6]) {
    out[0] = slab_point(sl, sl->u0, sl->v0, 0.0);
    out[1] = slab_edge(sl, 1, sl->u1 - sl->u0);
    out[2] = slab_edge(sl, 2, sl->v1 - sl->v0);
    out[3] = slab_point(sl, sl->s0, sl->t0, sl->h);
    out[4] = slab_edge(sl, 1, sl->s1 - sl->s0);
    out[5] = slab_edge(sl, 2, sl->t1 - sl->t0);
}

static const char *const FRAME_ATTR[6] = {"clsUVOrigin", "clsUVEdgeU", "clsUVEdgeV",
                                          "clsSTOrigin", "clsSTEdgeS", "clsSTEdgeT"};

static exr_attr_v3d_t to_v3d(cls_vec3 v) {
    exr_attr_v3d_t r;
    r.x = v.x; r.y = v.y; r.z = v.z;
    return r;
}

static exr_attr_v2d_t to_v2d(double a, double b) {
    exr_attr_v2d_t r;
    r.x = a; r.y = b;
    return r;
}

/* What is wrong with a slab's geometry, or NULL: the rules both directions enforce, so that
 * the writer never produces a file the reader refuses. */
static const char *slab_problem(const cls_slab *sl, int k, cls_box box) {
    int axis = k / 2, sign = (k % 2) ? -1 : 1;
    int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    if (sl->axis != axis || sl->sign != sign) return "its axis and sign are not those of its face";
    double v[10] = {sl->w, sl->h, sl->u0, sl->u1, sl->v0, sl->v1, sl->s0, sl->s1, sl->t0, sl->t1};
    for (int i = 0; i < 10; i++)
        if (!isfinite(v[i])) return "a plane coordinate, window or h is not finite";
    if (!(sl->h > 0)) return "the st-plane distance h is not positive";
    if (!(sl->s1 > sl->s0 && sl->t1 > sl->t0)) return "the st window is empty";
    double want_w = sign > 0 ? cls_v3_get(box.max, axis) : cls_v3_get(box.min, axis);
    if (sl->w != want_w || sl->u0 != cls_v3_get(box.min, a1) || sl->u1 != cls_v3_get(box.max, a1) ||
        sl->v0 != cls_v3_get(box.min, a2) || sl->v1 != cls_v3_get(box.max, a2))
        return "the uv plane (w and the u,v windows) is not the box face";
    return NULL;
}

static const char *box_problem(cls_box b) {
    for (int a = 0; a < 3; a++) {
        double mn = cls_v3_get(b.min, a), mx = cls_v3_get(b.max, a);
        if (!(isfinite(mn) && isfinite(mx) && mx > mn)) return "the box is empty or not finite";
    }
    return NULL;
}

/* ================================================================ writing */

/* Which optional arrays a light field carries: 1 all six, 0 none, -1 a mixture. */
static int stats_presence(float *const arr[CLS_SLABS]) {
    int n = 0;
    for (int k = 0; k < CLS_SLABS; k++) n += arr[k] != NULL;
    return n == CLS_SLABS ? 1 : n == 0 ? 0 : -1;
}

static exr_result_t set_string_opt(exr_context_t ex, int part, const char *name, const char *s) {
    return s ? exr_attr_set_string(ex, part, name, s) : EXR_ERR_SUCCESS;
}

/* All header attributes of part `k`. */
/* ---------------------------------------------------------------- checksum */

/* The checksum of a part (clsChecksum, docs/FORMAT.md): XXH3-64 of its node values as stored —
 * Y, then weight and sigma when the file has them — as IEEE-754 binary32 little-endian bytes,
 * each channel in the light field's node order (tile by tile). EXR has no checksum of its
 * own, and an uncompressed (or stored-raw) tile with a flipped bit decodes without a word. */
#define CHECKSUM_PREFIX "xxh3-64:"

static void hash_floats(XXH3_state_t *h, const float *v, size_t n) {
    const uint32_t one = 1;
    unsigned char le;
    memcpy(&le, &one, 1);
    if (le) {
        XXH3_64bits_update(h, v, n * sizeof(float));
        return;
    }
    unsigned char buf[4096];
    for (size_t i = 0; i < n;) { /* big-endian host: the bytes as the file stores them */
        size_t m = 0;
        for (; m + 4 <= sizeof buf && i < n; i++, m += 4) {
            uint32_t u;
            memcpy(&u, v + i, 4);
            buf[m] = (unsigned char)u; buf[m + 1] = (unsigned char)(u >> 8);
            buf[m + 2] = (unsigned char)(u >> 16); buf[m + 3] = (unsigned char)(u >> 24);
        }
        XXH3_64bits_update(h, buf, m);
    }
}

/* "xxh3-64:<16 hex digits>" of part k into out[32]; 0 when out of memory. */
static int part_checksum(const cls_lightfield *lf, int k, int with_w, int with_s, char out[32]) {
    XXH3_state_t *h = XXH3_createState();
    if (!h) return 0;
    size_t cells = cls_lf_slab_cells(lf);
    XXH3_64bits_reset(h);
    hash_floats(h, lf->L[k], cells);
    if (with_w) hash_floats(h, lf->weight[k], cells);
    if (with_s) hash_floats(h, lf->sigma[k], cells);
    snprintf(out, 32, CHECKSUM_PREFIX "%016llx", (unsigned long long)XXH3_64bits_digest(h));
    XXH3_freeState(h);
    return 1;
}

static exr_result_t write_part_attrs(exr_context_t ex, int k, const cls_lightfield *lf, int has_w, int has_s) {
    const cls_slab *sl = &lf->slab[k];
    exr_result_t rv = EXR_ERR_SUCCESS;
    exr_attr_v2i_t uvres, stres;
    uvres.x = lf->nu; uvres.y = lf->nv;
    stres.x = lf->ns; stres.y = lf->nt;
    exr_attr_v3d_t bmin = to_v3d(lf->box.min), bmax = to_v3d(lf->box.max);
    exr_attr_v2d_t uw = to_v2d(sl->u0, sl->u1), vw = to_v2d(sl->v0, sl->v1);
    exr_attr_v2d_t sw = to_v2d(sl->s0, sl->s1), tw = to_v2d(sl->t0, sl->t1);
    cls_vec3 frame[6];
    slab_frame(sl, frame);
#define TRY(call) do { if (rv == EXR_ERR_SUCCESS) rv = (call); } while (0)
    TRY(exr_attr_set_int(ex, k, "clsFormatVersion", CLS_FORMAT_VERSION));
    TRY(exr_attr_set_string(ex, k, "clsFace", cls_face_name(k)));
    TRY(exr_attr_set_v2i(ex, k, "clsUVResolution", &uvres));
    TRY(exr_attr_set_v2i(ex, k, "clsSTResolution", &stres));
    TRY(exr_attr_set_v3d(ex, k, "clsBoxMin", &bmin));
    TRY(exr_attr_set_v3d(ex, k, "clsBoxMax", &bmax));
    TRY(exr_attr_set_int(ex, k, "clsAxis", sl->axis));
    TRY(exr_attr_set_int(ex, k, "clsSign", sl->sign));
    TRY(exr_attr_set_double(ex, k, "clsPlaneW", sl->w));
    TRY(exr_attr_set_double(ex, k, "clsH", sl->h));
    TRY(exr_attr_set_v2d(ex, k, "clsUWindow", &uw));
    TRY(exr_attr_set_v2d(ex, k, "clsVWindow", &vw));
    TRY(exr_attr_set_v2d(ex, k, "clsSWindow", &sw));
    TRY(exr_attr_set_v2d(ex, k, "clsTWindow", &tw));
    for (int i = 0; i < 6; i++) {
        exr_attr_v3d_t v = to_v3d(frame[i]);
        TRY(exr_attr_set_v3d(ex, k, FRAME_ATTR[i], &v));
    }
    TRY(exr_attr_set_string(ex, k, "clsNodePlacement", NODE_PLACEMENT));
    TRY(exr_attr_set_string(ex, k, "clsReconstruction", RECONSTRUCTION));
    TRY(exr_attr_set_string(ex, k, "clsQuantity", cls_quantity_name(lf->quantity)));
    TRY(exr_attr_set_string(ex, k, "clsUnits", units_of(lf->quantity)));
    TRY(exr_attr_set_double(ex, k, "clsFlux", lf->flux));
    TRY(exr_attr_set_string(ex, k, "clsFluxUnit", cls_quantity_flux_unit(lf->quantity)));
    TRY(exr_attr_set_double(ex, k, "clsCoverage", lf->coverage));
    TRY(set_string_opt(ex, k, "clsSourceName", lf->source_name));
    TRY(set_string_opt(ex, k, "clsSourceSHA256", lf->source_sha256));
    TRY(set_string_opt(ex, k, "clsToolVersion", lf->tool_version));
    TRY(set_string_opt(ex, k, "clsCommandLine", lf->command_line));
    if (lf->n_checks > 0) {
        /* held-out checks: 5 floats each (face, distance, side, error, noise) */
        float v[5 * CLS_LF_MAX_CHECKS];
        int n = lf->n_checks > CLS_LF_MAX_CHECKS ? CLS_LF_MAX_CHECKS : lf->n_checks;
        for (int i = 0; i < n; i++) {
            const cls_lf_check *c = &lf->checks[i];
            v[5 * i + 0] = (float)c->face;
            v[5 * i + 1] = (float)c->distance_m;
            v[5 * i + 2] = (float)c->side_m;
            v[5 * i + 3] = (float)c->error;
            v[5 * i + 4] = (float)c->noise;
        }
        TRY(exr_attr_set_float_vector(ex, k, "clsValidationChecks", 5 * n, v));
        TRY(set_string_opt(ex, k, "clsValidation", lf->validation));
    }
    char sum[32];
    if (!part_checksum(lf, k, has_w, has_s, sum)) return EXR_ERR_OUT_OF_MEMORY;
    TRY(exr_attr_set_string(ex, k, "clsChecksum", sum));
#undef TRY
    return rv;
}

/* Encodes and writes every tile of part k: tile (iu,iv) is the contiguous st image of uv
 * sample (iu,iv). Tiles go in increasing y, which is the file's line order. */
/* Tiles are encoded (packed and deflated) in parallel, a batch at a time, each thread with
 * its own pipeline whose write step keeps the chunk's bytes instead of writing them; one
 * thread then writes the batch's chunks in tile order, so the file is byte for byte the one
 * a serial writer makes. The pipeline's own bytes pass through the equal-size guard above. */
#define TILE_BATCH 32

typedef struct {
    cls_exr_guard guard; /* first: guarded_compress reads the pipeline's user data as this */
    uint8_t **data;      /* the batch's chunk bytes, by tile */
    uint64_t *size;
    int slot;            /* the tile being encoded, within the batch */
    struct libdeflate_compressor *zc, *zc_runs; /* this thread's deflaters (tile_deflate: the
                                                   dense tiles', the mostly zero ones'); NULL:
                                                   OpenEXR's */
    uint8_t *scratch, *zbuf;          /* tile_deflate's buffers, zcap bytes each; the chunk's
                                         enc->compressed_bytes bytes are in zbuf */
    size_t zcap;
} tile_capture;

/* The ZIP compression of a chunk, done here with libdeflate instead of OpenEXR's zlib
 * compress2: the same format (OpenEXR's ZIP: the bytes split into the even and the odd
 * ones, each byte replaced by its difference from the one before plus 128, then one zlib
 * stream), and any OpenEXR reader decodes it. libdeflate's level 1 is its fastest on the
 * noisy floats of a measured light field (1.3-2x level 6, files 1 % larger), but on long
 * runs of one byte (a tile mostly zero) it is half as fast as level 2, which is then as fast
 * as any: a tile with at least CLS_EXR_RUNS_PERCENT % zero values gets level 2
 * (docs/FORMAT.md §1 has the measurements). A chunk that does not deflate to fewer bytes
 * than its raw size is stored raw, as the format says (so OpenEXR 3.1.5's equal-size
 * mistake, the guard above, cannot happen here). */
#define CLS_EXR_DEFLATE_LEVEL 1
#define CLS_EXR_DEFLATE_LEVEL_RUNS 2
#define CLS_EXR_RUNS_PERCENT 50
static exr_result_t tile_deflate(exr_encode_pipeline_t *enc) {
    tile_capture *c = enc->encoding_user_data;
    size_t n = (size_t)enc->packed_bytes;
    const uint8_t *src = enc->packed_buffer;
    if (!src) return EXR_ERR_INVALID_ARGUMENT;
    if (c->zcap < n) {
        uint8_t *a = realloc(c->scratch, n), *b = a ? realloc(c->zbuf, n) : NULL;
        if (a) c->scratch = a;
        if (b) c->zbuf = b;
        if (!a || !b) return EXR_ERR_OUT_OF_MEMORY;
        c->zcap = n;
    }
    /* the even bytes, then the odd ones (into zbuf, free until the deflate) */
    uint8_t *t1 = c->zbuf, *t2 = c->zbuf + (n + 1) / 2;
    size_t half = n / 2;
    for (size_t i = 0; i < half; i++) {
        t1[i] = src[2 * i];
        t2[i] = src[2 * i + 1];
    }
    if (n & 1) t1[half] = src[n - 1];
    /* each byte's difference from the one before, plus 128 (mod 256) */
    uint8_t *d = c->scratch;
    if (n) d[0] = c->zbuf[0];
    for (size_t i = 1; i < n; i++) d[i] = (uint8_t)(c->zbuf[i] - c->zbuf[i - 1] + 128u);
    /* the share of zero values (the pipeline packs whole 4-byte floats) */
    size_t words = n / 4, zeros = 0;
    for (size_t i = 0; i < words; i++) {
        uint32_t w;
        memcpy(&w, src + 4 * i, sizeof w);
        zeros += w == 0;
    }
    struct libdeflate_compressor *z = 100 * zeros >= (size_t)CLS_EXR_RUNS_PERCENT * words ? c->zc_runs : c->zc;
    size_t m = n > 1 ? libdeflate_zlib_compress(z, c->scratch, n, c->zbuf, n - 1) : 0;
    if (m == 0) { /* not smaller: raw */
        memcpy(c->zbuf, src, n);
        m = n;
        c->guard.stored_raw++;
    }
    enc->compressed_bytes = m;
    return EXR_ERR_SUCCESS;
}

static exr_result_t capture_chunk(exr_encode_pipeline_t *enc) {
    tile_capture *c = enc->encoding_user_data;
    uint64_t n = enc->compressed_bytes;
    const uint8_t *from = enc->compress_fn == tile_deflate ? c->zbuf : enc->compressed_buffer;
    uint8_t *d = malloc(n ? (size_t)n : 1);
    if (!d) return EXR_ERR_OUT_OF_MEMORY;
    if (n) memcpy(d, from, (size_t)n);
    c->data[c->slot] = d;
    c->size[c->slot] = n;
    return EXR_ERR_SUCCESS;
}

/* Points the pipeline's channels at tile (iu, iv) of slab k. */
static exr_result_t tile_channels(exr_encode_pipeline_t *enc, const cls_lightfield *lf, int k, int iu, int iv) {
    size_t base = ((size_t)iv * (size_t)lf->nu + (size_t)iu) * (size_t)lf->ns * (size_t)lf->nt;
    for (int c = 0; c < enc->channel_count; c++) {
        exr_coding_channel_info_t *ch = &enc->channels[c];
        const float *src = NULL;
        if (strcmp(ch->channel_name, "Y") == 0) src = lf->L[k];
        else if (strcmp(ch->channel_name, "weight") == 0) src = lf->weight[k];
        else if (strcmp(ch->channel_name, "sigma") == 0) src = lf->sigma[k];
        if (!src) return EXR_ERR_INVALID_ARGUMENT;
        ch->user_bytes_per_element = 4;
        ch->user_data_type = EXR_PIXEL_FLOAT;
        ch->user_pixel_stride = 4;
        ch->user_line_stride = 4 * lf->ns;
        ch->encode_from_ptr = (const uint8_t *)(src + base);
    }
    return EXR_ERR_SUCCESS;
}

static exr_result_t write_part_tiles(exr_context_t ex, int k, const cls_lightfield *lf) {
    int ntiles = lf->nu * lf->nv;
    exr_chunk_info_t *ci = malloc((size_t)ntiles * sizeof *ci);
    uint8_t *data[TILE_BATCH] = {0};
    uint64_t size[TILE_BATCH] = {0};
    if (!ci) return EXR_ERR_OUT_OF_MEMORY;
    exr_result_t rv = EXR_ERR_SUCCESS;
    for (int t = 0; t < ntiles && rv == EXR_ERR_SUCCESS; t++)
        rv = exr_write_tile_chunk_info(ex, k, t % lf->nu, t / lf->nu, 0, 0, &ci[t]);
    int stop = rv != EXR_ERR_SUCCESS; /* read and set atomically: a thread's failure stops all */
#pragma omp parallel if (!stop)
    {
        exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
        tile_capture cap = {{0}, data, size, 0, NULL, NULL, NULL, NULL, 0};
        cap.zc = libdeflate_alloc_compressor(CLS_EXR_DEFLATE_LEVEL);
        cap.zc_runs = libdeflate_alloc_compressor(CLS_EXR_DEFLATE_LEVEL_RUNS);
        if (!cap.zc || !cap.zc_runs) { /* OpenEXR's compressor instead */
            if (cap.zc) libdeflate_free_compressor(cap.zc);
            if (cap.zc_runs) libdeflate_free_compressor(cap.zc_runs);
            cap.zc = cap.zc_runs = NULL;
        }
        int first = 1, stopped = 0;
        for (int t0 = 0; t0 < ntiles && !stopped; t0 += TILE_BATCH) {
            int n = ntiles - t0 < TILE_BATCH ? ntiles - t0 : TILE_BATCH;
#pragma omp for schedule(dynamic, 1)
            for (int j = 0; j < n; j++) {
                int halt;
#pragma omp atomic read
                halt = stop;
                if (halt) continue;
                int t = t0 + j;
                exr_result_t r = first ? exr_encoding_initialize(ex, k, &ci[t], &enc) : exr_encoding_update(ex, k, &ci[t], &enc);
                if (r == EXR_ERR_SUCCESS) r = tile_channels(&enc, lf, k, t % lf->nu, t / lf->nu);
                if (r == EXR_ERR_SUCCESS && first) {
                    r = exr_encoding_choose_default_routines(ex, k, &enc);
                    cls_exr_guard_compress(&enc, &cap.guard);
                    if (enc.compress_fn && cap.zc) enc.compress_fn = tile_deflate; /* the parts are ZIP */
                    enc.encoding_user_data = &cap;
                    enc.yield_until_ready_fn = NULL; /* chunks are written in order below */
                    enc.write_fn = capture_chunk;
                }
                if (r == EXR_ERR_SUCCESS) first = 0;
                cap.slot = j;
                if (r == EXR_ERR_SUCCESS) r = exr_encoding_run(ex, k, &enc);
                if (r != EXR_ERR_SUCCESS) {
#pragma omp critical(cls_exr_tiles)
                    if (rv == EXR_ERR_SUCCESS) rv = r;
#pragma omp atomic write
                    stop = 1;
                }
            }
            /* the loop's implicit barrier: the batch is encoded (or has failed) */
#pragma omp single
            {
                for (int j = 0; j < n; j++) {
                    if (rv == EXR_ERR_SUCCESS)
                        rv = exr_write_tile_chunk(ex, k, (t0 + j) % lf->nu, (t0 + j) / lf->nu, 0, 0, data[j], size[j]);
                    free(data[j]);
                    data[j] = NULL;
                }
                if (rv != EXR_ERR_SUCCESS) {
#pragma omp atomic write
                    stop = 1;
                }
            }
            /* single's implicit barrier: every thread reads the same stop, and the barrier
             * after keeps a thread that fails in the next batch from changing it first */
#pragma omp atomic read
            stopped = stop;
#pragma omp barrier
        }
        if (!first) {
            exr_result_t d = exr_encoding_destroy(ex, &enc);
            if (d != EXR_ERR_SUCCESS) {
#pragma omp critical(cls_exr_tiles)
                if (rv == EXR_ERR_SUCCESS) rv = d;
            }
        }
        if (cap.zc) libdeflate_free_compressor(cap.zc);
        if (cap.zc_runs) libdeflate_free_compressor(cap.zc_runs);
        free(cap.scratch);
        free(cap.zbuf);
    }
    for (int j = 0; j < TILE_BATCH; j++) free(data[j]);
    free(ci);
    return rv;
}

static cls_status check_writable(cls_ctx *ctx, const cls_lightfield *lf, const char *path,
                                 int *has_w, int *has_s) {
    if (lf->nu < 1 || lf->nv < 1 || lf->ns < 1 || lf->nt < 1 ||
        (size_t)lf->nu * (size_t)lf->ns > INT32_MAX || (size_t)lf->nv * (size_t)lf->nt > INT32_MAX)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0,
                         "cannot write a light field of resolution %d,%d,%d,%d — it does not fit an OpenEXR image",
                         lf->nu, lf->nv, lf->ns, lf->nt);
    if (lf->quantity != CLS_LUMINANCE && lf->quantity != CLS_RADIANCE)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "light field has an unknown quantity %d", (int)lf->quantity);
    *has_w = stats_presence(lf->weight);
    *has_s = stats_presence(lf->sigma);
    if (*has_w < 0 || *has_s < 0)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0,
                         "some slabs carry weight/sigma arrays and others not — all six must be alike");
    const char *why = box_problem(lf->box);
    if (why) return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cannot write the light field: %s", why);
    if (!isfinite(lf->flux) || !isfinite(lf->coverage) || lf->coverage < 0)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0,
                         "cannot write the light field: flux %g or coverage %g is not a finite (non-negative) number",
                         lf->flux, lf->coverage);
    size_t cells = cls_lf_slab_cells(lf);
    for (int k = 0; k < CLS_SLABS; k++) {
        if (!lf->L[k])
            return cls_error(ctx, CLS_ERR_USAGE, path, 0, "slab %s has no radiance array", cls_face_name(k));
        if ((why = slab_problem(&lf->slab[k], k, lf->box)) != NULL)
            return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cannot write slab %s: %s", cls_face_name(k), why);
        /* The reader refuses non-finite radiance, so never write a file it cannot read. */
        const float *L = lf->L[k];
        for (size_t i = 0; i < cells; i++)
            if (!isfinite(L[i]))
                return cls_error(ctx, CLS_ERR_USAGE, path, 0,
                                 "slab %s node %zu holds %s radiance — refusing to write a file no reader accepts",
                                 cls_face_name(k), i, isnan(L[i]) ? "NaN" : "infinite");
    }
    return CLS_OK;
}

/* OpenEXR compresses each tile with zlib's compress2, which mallocs and frees about 260 KiB
 * of state per call. With glibc's initial trim threshold (128 KiB) every free shrinks the
 * heap and the next call grows it again: 0.45 s of page faults and TLB flushes for 1536
 * tiles, against 0.03 s of real work. Freeing one mmapped block raises the mmap and trim
 * thresholds the way glibc does for any program that frees a large block (mallopt(3),
 * "dynamic mmap threshold"); nothing is fixed, an explicit mallopt setting still wins. */
static void raise_trim_threshold(void) {
#if defined(__GLIBC__)
    void *volatile block = malloc((size_t)1 << 20); /* volatile: the pair must not be elided */
    free(block);
#endif
}

cls_status cls_lf_write_exr(cls_ctx *ctx, const char *path, const cls_lightfield *lf) {
    if (!lf || !path || !*path)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_lf_write_exr: NULL light field or path");
    int has_w = 0, has_s = 0;
    cls_status st = check_writable(ctx, lf, path, &has_w, &has_s);
    if (st != CLS_OK) return st;
    raise_trim_threshold();

    exr_io io;
    memset(&io, 0, sizeof io);
    cls_out out;
    if ((st = cls_out_open(&out, ctx, path, CLS_OUT_SYNC)) != CLS_OK) return st;
    io.fd = out.fd;

    exr_context_t ex = NULL;
    const char *stage = "creating the OpenEXR context";
    exr_result_t rv = start_write(&ex, path, &io);
    int W = lf->nu * lf->ns, H = lf->nv * lf->nt;
    for (int k = 0; k < CLS_SLABS && rv == EXR_ERR_SUCCESS; k++) {
        int idx = -1;
        stage = "defining the parts";
        rv = exr_add_part(ex, cls_face_name(k), EXR_STORAGE_TILED, &idx);
        if (rv == EXR_ERR_SUCCESS && idx != k) rv = EXR_ERR_INCORRECT_PART;
        if (rv == EXR_ERR_SUCCESS) rv = exr_initialize_required_attr_simple(ex, k, W, H, EXR_COMPRESSION_ZIP);
        if (rv == EXR_ERR_SUCCESS)
            rv = exr_set_tile_descriptor(ex, k, (uint32_t)lf->ns, (uint32_t)lf->nt, EXR_TILE_ONE_LEVEL,
                                         EXR_TILE_ROUND_DOWN);
        if (rv == EXR_ERR_SUCCESS)
            rv = exr_add_channel(ex, k, "Y", EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LOGARITHMIC, 1, 1);
        if (rv == EXR_ERR_SUCCESS && has_w)
            rv = exr_add_channel(ex, k, "weight", EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LINEAR, 1, 1);
        if (rv == EXR_ERR_SUCCESS && has_s)
            rv = exr_add_channel(ex, k, "sigma", EXR_PIXEL_FLOAT, EXR_PERCEPTUALLY_LINEAR, 1, 1);
        if (rv == EXR_ERR_SUCCESS) {
            stage = "setting the header attributes";
            rv = write_part_attrs(ex, k, lf, has_w, has_s);
        }
    }
    if (rv == EXR_ERR_SUCCESS) {
        stage = "writing the header";
        rv = exr_write_header(ex);
    }
    for (int k = 0; k < CLS_SLABS && rv == EXR_ERR_SUCCESS; k++) {
        stage = "writing the tiles";
        rv = write_part_tiles(ex, k, lf);
    }
    /* Keep the first failure's message: exr_finish may report follow-up errors. */
    char why[EXR_MSG_MAX] = "";
    if (rv != EXR_ERR_SUCCESS) snprintf(why, sizeof why, "%s", exr_why(&io, rv));
    if (ex) {
        /* exr_finish writes the chunk offset tables; a failure there is a failed write too. */
        io.msg[0] = 0;
        exr_result_t fr = finish_write(&ex);
        if (rv == EXR_ERR_SUCCESS && fr != EXR_ERR_SUCCESS) {
            stage = "writing the chunk offset tables";
            rv = fr;
            snprintf(why, sizeof why, "%s", exr_why(&io, rv));
        }
    }
    if (rv != EXR_ERR_SUCCESS) {
        st = cls_error(ctx, io.io_errno ? CLS_ERR_IO : CLS_ERR_INTERNAL, path, 0,
                       "OpenEXR failed while %s: %s — %s", stage, why,
                       io.io_errno ? "check free space and permissions" : "this is a bug in cls or OpenEXR");
        cls_out_abort(&out);
        return st;
    }
    return cls_out_commit(&out, ctx);
}

/* ================================================================ reading */

/* The attributes every part carries. `shared` ones must be identical in all six parts. */
typedef struct attr_spec {
    const char *name;
    exr_attribute_type_t type;
    int required, shared;
} attr_spec;

static const attr_spec SPECS[] = {
    {"clsFormatVersion", EXR_ATTR_INT, 1, 1},
    {"clsFace", EXR_ATTR_STRING, 1, 0},
    {"clsUVResolution", EXR_ATTR_V2I, 1, 1},
    {"clsSTResolution", EXR_ATTR_V2I, 1, 1},
    {"clsBoxMin", EXR_ATTR_V3D, 1, 1},
    {"clsBoxMax", EXR_ATTR_V3D, 1, 1},
    {"clsAxis", EXR_ATTR_INT, 1, 0},
    {"clsSign", EXR_ATTR_INT, 1, 0},
    {"clsPlaneW", EXR_ATTR_DOUBLE, 1, 0},
    {"clsH", EXR_ATTR_DOUBLE, 1, 0},
    {"clsUWindow", EXR_ATTR_V2D, 1, 0},
    {"clsVWindow", EXR_ATTR_V2D, 1, 0},
    {"clsSWindow", EXR_ATTR_V2D, 1, 0},
    {"clsTWindow", EXR_ATTR_V2D, 1, 0},
    {"clsUVOrigin", EXR_ATTR_V3D, 1, 0},
    {"clsUVEdgeU", EXR_ATTR_V3D, 1, 0},
    {"clsUVEdgeV", EXR_ATTR_V3D, 1, 0},
    {"clsSTOrigin", EXR_ATTR_V3D, 1, 0},
    {"clsSTEdgeS", EXR_ATTR_V3D, 1, 0},
    {"clsSTEdgeT", EXR_ATTR_V3D, 1, 0},
    {"clsNodePlacement", EXR_ATTR_STRING, 1, 1},
    {"clsReconstruction", EXR_ATTR_STRING, 1, 1},
    {"clsQuantity", EXR_ATTR_STRING, 1, 1},
    {"clsUnits", EXR_ATTR_STRING, 1, 1},
    {"clsFlux", EXR_ATTR_DOUBLE, 1, 1},
    {"clsFluxUnit", EXR_ATTR_STRING, 1, 1},
    {"clsCoverage", EXR_ATTR_DOUBLE, 1, 1},
    {"clsSourceName", EXR_ATTR_STRING, 0, 1},
    {"clsSourceSHA256", EXR_ATTR_STRING, 0, 1},
    {"clsToolVersion", EXR_ATTR_STRING, 0, 1},
    {"clsCommandLine", EXR_ATTR_STRING, 0, 1},
    {"clsValidation", EXR_ATTR_STRING, 0, 1},
    {"clsValidationChecks", EXR_ATTR_FLOAT_VECTOR, 0, 1},
    {"clsChecksum", EXR_ATTR_STRING, 0, 0}, /* absent in files written before it existed */
};
#define NSPECS (sizeof SPECS / sizeof SPECS[0])

static const char *type_name(exr_attribute_type_t t) {
    switch (t) {
    case EXR_ATTR_INT: return "int";
    case EXR_ATTR_DOUBLE: return "double";
    case EXR_ATTR_FLOAT: return "float";
    case EXR_ATTR_STRING: return "string";
    case EXR_ATTR_FLOAT_VECTOR: return "floatvector";
    case EXR_ATTR_V2I: return "v2i";
    case EXR_ATTR_V2F: return "v2f";
    case EXR_ATTR_V2D: return "v2d";
    case EXR_ATTR_V3I: return "v3i";
    case EXR_ATTR_V3F: return "v3f";
    case EXR_ATTR_V3D: return "v3d";
    default: return "another type";
    }
}

static int attr_equal(const exr_attribute_t *a, const exr_attribute_t *b) {
    if (!a || !b) return a == b;
    if (a->type != b->type) return 0;
    switch (a->type) {
    case EXR_ATTR_INT: return a->i == b->i;
    case EXR_ATTR_DOUBLE: return memcmp(&a->d, &b->d, sizeof a->d) == 0;
    case EXR_ATTR_V2I: return memcmp(a->v2i, b->v2i, sizeof *a->v2i) == 0;
    case EXR_ATTR_V2D: return memcmp(a->v2d, b->v2d, sizeof *a->v2d) == 0;
    case EXR_ATTR_V3D: return memcmp(a->v3d, b->v3d, sizeof *a->v3d) == 0;
    case EXR_ATTR_FLOAT_VECTOR:
        return a->floatvector->length == b->floatvector->length &&
               (a->floatvector->length == 0 ||
                memcmp(a->floatvector->arr, b->floatvector->arr, (size_t)a->floatvector->length * sizeof(float)) == 0);
    case EXR_ATTR_STRING:
        return a->string->length == b->string->length &&
               (a->string->length == 0 || memcmp(a->string->str, b->string->str, (size_t)a->string->length) == 0);
    default: return 0;
    }
}

/* One part's attributes, looked up and type-checked. */
typedef struct part_attrs {
    const exr_attribute_t *a[NSPECS];
} part_attrs;

static int spec_index(const char *name) {
    for (size_t i = 0; i < NSPECS; i++)
        if (strcmp(SPECS[i].name, name) == 0) return (int)i;
    return -1;
}

static const exr_attribute_t *get(const part_attrs *pa, const char *name) {
    int i = spec_index(name);
    return i >= 0 ? pa->a[i] : NULL;
}

static double get_d(const part_attrs *pa, const char *name) { return get(pa, name)->d; }
static int get_i(const part_attrs *pa, const char *name) { return get(pa, name)->i; }
static const exr_attr_v2d_t *get_v2d(const part_attrs *pa, const char *name) { return get(pa, name)->v2d; }
static const exr_attr_v3d_t *get_v3d(const part_attrs *pa, const char *name) { return get(pa, name)->v3d; }

/* A string attribute equals `s` exactly (length-delimited, no embedded NUL). */
static int str_is(const exr_attribute_t *a, const char *s) {
    size_t n = strlen(s);
    return a && a->string && (size_t)a->string->length == n && (n == 0 || memcmp(a->string->str, s, n) == 0);
}

typedef struct reader {
    cls_ctx *ctx;
    const char *path;
    exr_context_t ex;
    exr_io io;
} reader;

static cls_status load_attrs(reader *r, int k, part_attrs *pa) {
    for (size_t i = 0; i < NSPECS; i++) {
        const exr_attribute_t *a = NULL;
        r->io.msg[0] = 0;
        exr_result_t rv = exr_get_attribute_by_name(r->ex, k, SPECS[i].name, &a);
        if (rv == EXR_ERR_NO_ATTR_BY_NAME || (rv == EXR_ERR_SUCCESS && !a)) {
            if (SPECS[i].required)
                return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s lacks the attribute %s — not a canned light source (.cls.exr format %d)",
                           cls_face_name(k), SPECS[i].name, CLS_FORMAT_VERSION);
            pa->a[i] = NULL;
            continue;
        }
        if (rv != EXR_ERR_SUCCESS)
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "cannot read attribute %s of part %s: %s — the header is damaged",
                       SPECS[i].name, cls_face_name(k), exr_why(&r->io, rv));
        if (a->type != SPECS[i].type)
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "attribute %s of part %s has type %s, expected %s — the file is not a valid .cls.exr",
                       SPECS[i].name, cls_face_name(k), a->type_name ? a->type_name : type_name(a->type),
                       type_name(SPECS[i].type));
        if (a->type == EXR_ATTR_STRING &&
            (!a->string || a->string->length < 0 || (a->string->length > 0 && !a->string->str)))
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "attribute %s of part %s is a damaged string", SPECS[i].name, cls_face_name(k));
        if (a->type == EXR_ATTR_STRING && (size_t)a->string->length > cls_ctx_limits(r->ctx)->max_string)
            return cls_error(r->ctx, CLS_ERR_LIMIT, r->path, 0,
                             "attribute %s of part %s is %d bytes long, over the limit of %zu — raise the string limit if this is intended",
                             SPECS[i].name, cls_face_name(k), (int)a->string->length,
                             cls_ctx_limits(r->ctx)->max_string);
        if (a->type == EXR_ATTR_STRING && a->string->length > 0 &&
            memchr(a->string->str, 0, (size_t)a->string->length))
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "attribute %s of part %s contains a NUL byte", SPECS[i].name, cls_face_name(k));
        pa->a[i] = a;
    }
    return CLS_OK;
}

/* The v3d `got` matches `want` within `tol` per component. */
static int near3(const exr_attr_v3d_t *got, cls_vec3 want, double tol) {
    return isfinite(got->x) && isfinite(got->y) && isfinite(got->z) && fabs(got->x - want.x) <= tol &&
           fabs(got->y - want.y) <= tol && fabs(got->z - want.z) <= tol;
}

/* Image structure of part k: tiled, one level, the right window, tile size and channels.
 * Sets has_w / has_s from part 0 and requires the same of the others. */
static cls_status check_image(reader *r, int k, int nu, int nv, int ns, int nt, int *has_w, int *has_s) {
    const char *face = cls_face_name(k);
    exr_storage_t stor;
    r->io.msg[0] = 0;
    exr_result_t rv = exr_get_storage(r->ex, k, &stor);
    if (rv != EXR_ERR_SUCCESS || stor != EXR_STORAGE_TILED)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s is not a tiled image — a .cls.exr stores one tile per uv sample", face);
    exr_attr_box2i_t dw;
    rv = exr_get_data_window(r->ex, k, &dw);
    if (rv != EXR_ERR_SUCCESS) return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: cannot read its data window: %s", face, exr_why(&r->io, rv));
    int64_t w = (int64_t)dw.max.x - dw.min.x + 1, h = (int64_t)dw.max.y - dw.min.y + 1;
    if (w != (int64_t)nu * ns || h != (int64_t)nv * nt)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s has a %lldx%lld data window, expected %lldx%lld from the resolutions — the file is inconsistent",
                   face, (long long)w, (long long)h, (long long)nu * ns, (long long)nv * nt);
    uint32_t tx = 0, ty = 0;
    exr_tile_level_mode_t lm;
    exr_tile_round_mode_t rm;
    rv = exr_get_tile_descriptor(r->ex, k, &tx, &ty, &lm, &rm);
    if (rv != EXR_ERR_SUCCESS) return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: cannot read its tile description: %s", face, exr_why(&r->io, rv));
    if (tx != (uint32_t)ns || ty != (uint32_t)nt || lm != EXR_TILE_ONE_LEVEL)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s has %ux%u tiles (level mode %d), expected %dx%d one-level tiles — one tile per uv sample",
                   face, (unsigned)tx, (unsigned)ty, (int)lm, ns, nt);
    const exr_attr_chlist_t *cl = NULL;
    rv = exr_get_channels(r->ex, k, &cl);
    if (rv != EXR_ERR_SUCCESS || !cl) return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: cannot read its channel list", face);
    int y = 0, wgt = 0, sig = 0;
    for (int c = 0; c < cl->num_channels; c++) {
        const exr_attr_chlist_entry_t *e = &cl->entries[c];
        const char *nm = e->name.str ? e->name.str : "";
        int *slot = strcmp(nm, "Y") == 0 ? &y : strcmp(nm, "weight") == 0 ? &wgt : strcmp(nm, "sigma") == 0 ? &sig : NULL;
        if (!slot) continue; /* other channels are not ours; they are left unread */
        if (e->pixel_type != EXR_PIXEL_FLOAT || e->x_sampling != 1 || e->y_sampling != 1)
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "channel %s of part %s is not full-resolution FLOAT — a .cls.exr stores 32-bit floats",
                       nm, face);
        *slot = 1;
    }
    if (!y) return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s has no FLOAT channel Y — it holds no radiance", face);
    if (k == 0) {
        *has_w = wgt;
        *has_s = sig;
    } else if (wgt != *has_w || sig != *has_s) {
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s has a different set of weight/sigma channels than part +x — all six parts must be alike", face);
    }
    return CLS_OK;
}

/* Checks part k's geometry against the box and face and returns its slab. */
static cls_status check_slab(reader *r, int k, const part_attrs *pa, cls_box box, cls_slab *out) {
    const char *face = cls_face_name(k);
    int axis = k / 2, sign = (k % 2) ? -1 : 1;
    if (!str_is(get(pa, "clsFace"), face))
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s has clsFace different from its name — the file is inconsistent", face);
    if (get_i(pa, "clsAxis") != axis || get_i(pa, "clsSign") != sign)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s has clsAxis %d clsSign %d, expected %d and %d for that face", face,
                   get_i(pa, "clsAxis"), get_i(pa, "clsSign"), axis, sign);
    cls_slab sl;
    memset(&sl, 0, sizeof sl);
    sl.axis = axis;
    sl.sign = sign;
    sl.w = get_d(pa, "clsPlaneW");
    sl.h = get_d(pa, "clsH");
    const exr_attr_v2d_t *uw = get_v2d(pa, "clsUWindow"), *vw = get_v2d(pa, "clsVWindow");
    const exr_attr_v2d_t *sw = get_v2d(pa, "clsSWindow"), *tw = get_v2d(pa, "clsTWindow");
    sl.u0 = uw->x; sl.u1 = uw->y; sl.v0 = vw->x; sl.v1 = vw->y;
    sl.s0 = sw->x; sl.s1 = sw->y; sl.t0 = tw->x; sl.t1 = tw->y;
    const char *why = slab_problem(&sl, k, box);
    if (why)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: %s (clsPlaneW, clsH, clsUWindow..clsTWindow) — the file is inconsistent", face, why);
    /* The redundant frame was computed from the same doubles; allow for other writers'
     * rounding but not for a different geometry. */
    cls_vec3 frame[6];
    slab_frame(&sl, frame);
    double scale = fabs(sl.w) + fabs(sl.h);
    for (int a = 0; a < 3; a++)
        scale = fmax(scale, fmax(fabs(cls_v3_get(box.min, a)), fabs(cls_v3_get(box.max, a))));
    scale = fmax(scale, fmax(fmax(fabs(sl.s0), fabs(sl.s1)), fmax(fabs(sl.t0), fabs(sl.t1))));
    double tol = 1e-9 * scale;
    for (int i = 0; i < 6; i++)
        if (!near3(get_v3d(pa, FRAME_ATTR[i]), frame[i], tol))
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: %s disagrees with the windows and clsH — the file is inconsistent", face,
                       FRAME_ATTR[i]);
    *out = sl;
    return CLS_OK;
}

static cls_status copy_text(reader *r, cls_lightfield *lf, const exr_attribute_t *a, const char *which) {
    if (!a) return CLS_OK;
    size_t n = (size_t)a->string->length;
    char *s = malloc(n + 1);
    if (!s) return cls_error(r->ctx, CLS_ERR_NOMEM, r->path, 0, "out of memory");
    if (n) memcpy(s, a->string->str, n);
    s[n] = 0;
    cls_status st = cls_lf_set_text(lf, r->ctx, which, s);
    free(s);
    return st;
}

/* Decodes every tile of part k into the light field's arrays. */
static cls_status read_part_tiles(reader *r, int k, cls_lightfield *lf) {
    exr_decode_pipeline_t dec = EXR_DECODE_PIPELINE_INITIALIZER;
    exr_result_t rv = EXR_ERR_SUCCESS;
    size_t tile = (size_t)lf->ns * (size_t)lf->nt;
    int inited = 0, bad_iu = 0, bad_iv = 0;
    const char *what = "";
    for (int iv = 0; iv < lf->nv && rv == EXR_ERR_SUCCESS; iv++) {
        for (int iu = 0; iu < lf->nu && rv == EXR_ERR_SUCCESS; iu++) {
            bad_iu = iu;
            bad_iv = iv;
            exr_chunk_info_t ci;
            r->io.msg[0] = 0; /* a message left from an earlier, harmless query is not this one's */
            what = "locating";
            rv = exr_read_tile_chunk_info(r->ex, k, iu, iv, 0, 0, &ci);
            if (rv != EXR_ERR_SUCCESS) break;
            if (ci.width != lf->ns || ci.height != lf->nt) { rv = EXR_ERR_CORRUPT_CHUNK; break; }
            what = "decoding";
            if (inited) {
                rv = exr_decoding_update(r->ex, k, &ci, &dec);
            } else {
                rv = exr_decoding_initialize(r->ex, k, &ci, &dec);
                inited = rv == EXR_ERR_SUCCESS;
            }
            if (rv != EXR_ERR_SUCCESS) break;
            size_t base = ((size_t)iv * (size_t)lf->nu + (size_t)iu) * tile;
            for (int c = 0; c < dec.channel_count; c++) {
                exr_coding_channel_info_t *ch = &dec.channels[c];
                float *dst = NULL;
                if (strcmp(ch->channel_name, "Y") == 0) dst = lf->L[k];
                else if (strcmp(ch->channel_name, "weight") == 0) dst = lf->weight[k];
                else if (strcmp(ch->channel_name, "sigma") == 0) dst = lf->sigma[k];
                ch->decode_to_ptr = dst ? (uint8_t *)(dst + base) : NULL;
                ch->user_bytes_per_element = 4;
                ch->user_data_type = EXR_PIXEL_FLOAT;
                ch->user_pixel_stride = 4;
                ch->user_line_stride = 4 * lf->ns;
            }
            rv = exr_decoding_choose_default_routines(r->ex, k, &dec);
            if (rv == EXR_ERR_SUCCESS) rv = exr_decoding_run(r->ex, k, &dec);
        }
    }
    if (inited) exr_decoding_destroy(r->ex, &dec);
    if (rv != EXR_ERR_SUCCESS)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: error %s tile (%d,%d): %s — the file is truncated or damaged", cls_face_name(k),
                   what, bad_iu, bad_iv, exr_why(&r->io, rv));
    size_t cells = cls_lf_slab_cells(lf);
    const float *L = lf->L[k];
    for (size_t i = 0; i < cells; i++) {
        if (!isfinite(L[i])) {
            size_t is = i % (size_t)lf->ns, it = (i / (size_t)lf->ns) % (size_t)lf->nt;
            size_t iuv = i / tile;
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: Y at node (iu=%zu, iv=%zu, is=%zu, it=%zu) is %s — radiance must be finite",
                       cls_face_name(k), iuv % (size_t)lf->nu, iuv / (size_t)lf->nu, is, it,
                       isnan(L[i]) ? "NaN" : "infinite");
        }
    }
    return CLS_OK;
}

/* clsValidationChecks: 5 floats per check, at most CLS_LF_MAX_CHECKS, each finite, the face
 * an integer 0..5, distance and side positive, error and noise non-negative. */
static cls_status read_checks(reader *r, cls_lightfield *lf, const exr_attribute_t *a) {
    lf->n_checks = 0;
    if (!a) return CLS_OK;
    const exr_attr_float_vector_t *fv = a->floatvector;
    if (!fv || fv->length < 0 || fv->length % 5 != 0 || fv->length / 5 > CLS_LF_MAX_CHECKS || (fv->length > 0 && !fv->arr))
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "clsValidationChecks holds %d floats; expected 5 per check (face, distance, side, error, noise), at most %d checks",
                   fv ? fv->length : -1, CLS_LF_MAX_CHECKS);
    for (int i = 0; i < fv->length / 5; i++) {
        const float *v = fv->arr + 5 * i;
        int face = (int)v[0];
        if (!(isfinite(v[0]) && v[0] == (float)face && face >= 0 && face < CLS_SLABS && v[1] > 0 && isfinite(v[1]) &&
              v[2] > 0 && isfinite(v[2]) && v[3] >= 0 && isfinite(v[3]) && v[4] >= 0 && isfinite(v[4])))
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "clsValidationChecks: check %d (%g, %g, %g, %g, %g) is not a face 0..5, two positive lengths and two non-negative errors",
                       i, (double)v[0], (double)v[1], (double)v[2], (double)v[3], (double)v[4]);
        cls_lf_check *c = &lf->checks[lf->n_checks++];
        c->face = face;
        c->distance_m = v[1];
        c->side_m = v[2];
        c->error = v[3];
        c->noise = v[4];
    }
    return CLS_OK;
}

static cls_status read_all(reader *r, cls_lightfield **out) {
    int count = 0;
    exr_result_t rv = exr_get_count(r->ex, &count);
    if (rv != EXR_ERR_SUCCESS) return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "cannot count the parts: %s", exr_why(&r->io, rv));
    if (count != CLS_SLABS)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "has %d part%s, expected 6 (+x,-x,+y,-y,+z,-z) — not a canned light source", count,
                   count == 1 ? "" : "s");
    part_attrs pa[CLS_SLABS];
    for (int k = 0; k < CLS_SLABS; k++) {
        const char *name = NULL;
        rv = exr_get_name(r->ex, k, &name);
        if (rv != EXR_ERR_SUCCESS || !name || strcmp(name, cls_face_name(k)) != 0)
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %d is named '%s', expected '%s' — parts must be +x,-x,+y,-y,+z,-z in that order", k,
                       name ? name : "(none)", cls_face_name(k));
        cls_status st = load_attrs(r, k, &pa[k]);
        if (st != CLS_OK) return st;
    }
    for (int k = 1; k < CLS_SLABS; k++)
        for (size_t i = 0; i < NSPECS; i++)
            if (SPECS[i].shared && !attr_equal(pa[0].a[i], pa[k].a[i]))
                return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "attribute %s of part %s differs from part +x — it must be the same in all six parts",
                           SPECS[i].name, cls_face_name(k));

    const part_attrs *p0 = &pa[0];
    int ver = get_i(p0, "clsFormatVersion");
    if (ver != CLS_FORMAT_VERSION)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "has format version %d, this cls reads version %d — %s", ver, CLS_FORMAT_VERSION,
                   ver > CLS_FORMAT_VERSION ? "use a newer cls" : "the version number is invalid");
    if (!str_is(get(p0, "clsNodePlacement"), NODE_PLACEMENT) || !str_is(get(p0, "clsReconstruction"), RECONSTRUCTION))
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "uses a node placement or reconstruction other than '%s'/'%s' — cls cannot interpret it",
                   NODE_PLACEMENT, RECONSTRUCTION);
    cls_quantity q;
    if (str_is(get(p0, "clsQuantity"), "luminance")) q = CLS_LUMINANCE;
    else if (str_is(get(p0, "clsQuantity"), "radiance")) q = CLS_RADIANCE;
    else return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "clsQuantity is neither 'luminance' nor 'radiance'");
    if (!str_is(get(p0, "clsUnits"), units_of(q)) || !str_is(get(p0, "clsFluxUnit"), cls_quantity_flux_unit(q)))
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "clsUnits/clsFluxUnit do not match clsQuantity %s (expected '%s' and '%s')",
                   cls_quantity_name(q), units_of(q), cls_quantity_flux_unit(q));
    double flux = get_d(p0, "clsFlux"), coverage = get_d(p0, "clsCoverage");
    if (!isfinite(flux) || !isfinite(coverage) || coverage < 0)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "clsFlux = %g or clsCoverage = %g is not a finite (non-negative) number", flux, coverage);

    const exr_attr_v2i_t *uv = get(p0, "clsUVResolution")->v2i, *stv = get(p0, "clsSTResolution")->v2i;
    int nu = uv->x, nv = uv->y, ns = stv->x, nt = stv->y;
    if (nu < 1 || nv < 1 || ns < 2 || nt < 2)
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "has resolution %d,%d,%d,%d — nu,nv >= 1 and ns,nt >= 2 are required", nu, nv, ns, nt);
    size_t cells = 1, maxc = cls_ctx_limits(r->ctx)->max_grid_cells;
    if (!cls_size_mul(&cells, (size_t)nu, (size_t)nv) || !cls_size_mul(&cells, cells, (size_t)ns) ||
        !cls_size_mul(&cells, cells, (size_t)nt) || cells > maxc)
        return cls_error(r->ctx, CLS_ERR_LIMIT, r->path, 0,
                         "resolution %d,%d,%d,%d exceeds the limit of %zu cells per slab — raise the grid limit if the file is trusted",
                         nu, nv, ns, nt, maxc);
    cls_box box;
    const exr_attr_v3d_t *bmin = get_v3d(p0, "clsBoxMin"), *bmax = get_v3d(p0, "clsBoxMax");
    box.min = cls_v3(bmin->x, bmin->y, bmin->z);
    box.max = cls_v3(bmax->x, bmax->y, bmax->z);
    if (box_problem(box)) return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "clsBoxMin/clsBoxMax: %s", box_problem(box));

    int has_w = 0, has_s = 0;
    cls_slab slabs[CLS_SLABS];
    for (int k = 0; k < CLS_SLABS; k++) {
        cls_status st = check_image(r, k, nu, nv, ns, nt, &has_w, &has_s);
        if (st == CLS_OK) st = check_slab(r, k, &pa[k], box, &slabs[k]);
        if (st != CLS_OK) return st;
    }

    cls_lf_params p;
    memset(&p, 0, sizeof p);
    p.nu = nu; p.nv = nv; p.ns = ns; p.nt = nt;
    p.box = box;
    p.h = slabs[0].h;
    p.quantity = q;
    p.with_stats = has_w || has_s;
    cls_lightfield *lf = NULL;
    cls_status st = cls_lf_create(&lf, r->ctx, &p);
    if (st != CLS_OK) {
        /* Put the file name in front of cls_lf_create's message. */
        char msg[1024];
        snprintf(msg, sizeof msg, "%s", cls_ctx_message(r->ctx));
        return cls_error(r->ctx, st, r->path, 0, "%s", msg);
    }
    for (int k = 0; k < CLS_SLABS; k++) {
        lf->slab[k] = slabs[k]; /* the stored doubles, not ones recomputed from tangents */
        if (!has_w) { free(lf->weight[k]); lf->weight[k] = NULL; }
        if (!has_s) { free(lf->sigma[k]); lf->sigma[k] = NULL; }
    }
    lf->flux = flux;
    lf->coverage = coverage;
    st = copy_text(r, lf, get(p0, "clsSourceName"), "source_name");
    if (st == CLS_OK) st = copy_text(r, lf, get(p0, "clsSourceSHA256"), "source_sha256");
    if (st == CLS_OK) st = copy_text(r, lf, get(p0, "clsToolVersion"), "tool_version");
    if (st == CLS_OK) st = copy_text(r, lf, get(p0, "clsCommandLine"), "command_line");
    if (st == CLS_OK) st = copy_text(r, lf, get(p0, "clsValidation"), "validation");
    if (st == CLS_OK) st = read_checks(r, lf, get(p0, "clsValidationChecks"));
    for (int k = 0; k < CLS_SLABS && st == CLS_OK; k++) {
        st = read_part_tiles(r, k, lf);
        const exr_attribute_t *c = get(&pa[k], "clsChecksum");
        if (st != CLS_OK || !c) continue;
        char want[64] = "", got[32];
        snprintf(want, sizeof want, "%.*s", c->string->length < 63 ? (int)c->string->length : 63, c->string->str);
        if (strncmp(want, CHECKSUM_PREFIX, strlen(CHECKSUM_PREFIX)) != 0 || strlen(want) != strlen(CHECKSUM_PREFIX) + 16)
            st = cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: clsChecksum '%s' is not of the form " CHECKSUM_PREFIX "<16 hex digits>",
                     cls_face_name(k), want);
        else if (!part_checksum(lf, k, has_w, has_s, got))
            st = cls_error(r->ctx, CLS_ERR_NOMEM, r->path, 0, "out of memory for the checksum");
        else if (strcmp(want, got) != 0)
            st = cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0, "part %s: the node values do not match the checksum stored with them (clsChecksum %s, "
                        "computed %s) — the file is damaged; make it again from its source",
                     cls_face_name(k), want + strlen(CHECKSUM_PREFIX), got + strlen(CHECKSUM_PREFIX));
    }
    if (st != CLS_OK) {
        cls_lf_free(lf);
        return st;
    }
    *out = lf;
    return CLS_OK;
}

cls_status cls_lf_read_exr(cls_lightfield **out, cls_ctx *ctx, const char *path) {
    if (!out || !path || !*path)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_lf_read_exr: NULL output or path");
    *out = NULL;
    reader r;
    memset(&r, 0, sizeof r);
    r.ctx = ctx;
    r.path = path;
    r.io.fd = cls_open_input(path);
    if (r.io.fd < 0 && (errno == EINVAL || errno == EISDIR))
        return cls_error(ctx, CLS_ERR_INPUT, path, 0, "%s — give the path of a .cls.exr file", cls_input_error(errno));
    if (r.io.fd < 0)
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot open: %s — check the path and permissions", strerror(errno));
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = on_exr_error;
    init.user_data = &r.io;
    init.read_fn = io_read;
    init.size_fn = io_size;
    /* A damaged chunk table is an error, not something to guess around. */
    init.flags = EXR_CONTEXT_FLAG_DISABLE_CHUNK_RECONSTRUCTION;
    /* Bound the image OpenEXR will accept before it allocates chunk tables. */
    size_t maxc = cls_ctx_limits(ctx)->max_grid_cells;
    int maxdim = maxc > (size_t)INT32_MAX ? INT32_MAX : (int)maxc;
    init.max_image_width = init.max_image_height = maxdim;
    init.max_tile_width = init.max_tile_height = maxdim;
    exr_result_t rv = exr_start_read(&r.ex, path, &init);
    cls_status st;
    if (rv != EXR_ERR_SUCCESS) {
        st = cls_error(ctx, CLS_ERR_INPUT, path, 0,
                       "not a readable OpenEXR file (%s) — a .cls.exr is written by 'cls' and must be complete",
                       exr_why(&r.io, rv));
    } else {
        st = read_all(&r, out);
    }
    if (r.ex) exr_finish(&r.ex);
    close(r.io.fd);
    return st;
}

/* ---------------------------------------------------------------- single-channel float images */

/* One FLOAT channel "Y", scanlines, ZIP: the raw and dark frames of measurement sets
 * (acquire/), through the same callbacks as the light field. */
static exr_result_t write_gray_chunks(exr_context_t ex, const cls_image *im) {
    int32_t spc = 1;
    exr_result_t rv = exr_get_scanlines_per_chunk(ex, 0, &spc);
    if (rv != EXR_ERR_SUCCESS) return rv;
    exr_encode_pipeline_t enc = EXR_ENCODE_PIPELINE_INITIALIZER;
    cls_exr_guard guard = {0};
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
        if (first) {
            rv = exr_encoding_choose_default_routines(ex, 0, &enc);
            cls_exr_guard_compress(&enc, &guard);
        }
        first = 0;
        if (rv == EXR_ERR_SUCCESS) rv = exr_encoding_run(ex, 0, &enc);
    }
    if (!first) {
        exr_result_t d = exr_encoding_destroy(ex, &enc);
        if (rv == EXR_ERR_SUCCESS) rv = d;
    }
    return rv;
}

cls_status cls_image_write_exr(cls_ctx *ctx, const char *path, const cls_image *im) {
    cls_out out;
    cls_status cst = cls_out_open(&out, ctx, path, CLS_OUT_SYNC);
    if (cst != CLS_OK) return cst;
    exr_io io;
    memset(&io, 0, sizeof io);
    io.fd = out.fd;

    exr_context_t ex = NULL;
    const char *stage = "creating the OpenEXR context";
    exr_result_t rv = start_write(&ex, path, &io);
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
        rv = write_gray_chunks(ex, im);
    }
    char why[EXR_MSG_MAX] = "";
    if (rv != EXR_ERR_SUCCESS) snprintf(why, sizeof why, "%s", io.msg[0] ? io.msg : exr_get_default_error_message(rv));
    if (ex) {
        /* exr_finish writes the chunk offset table: its failure is a failed write too */
        io.msg[0] = 0;
        exr_result_t fr = finish_write(&ex);
        if (rv == EXR_ERR_SUCCESS && fr != EXR_ERR_SUCCESS) {
            rv = fr;
            stage = "writing the chunk offset table";
            snprintf(why, sizeof why, "%s", io.msg[0] ? io.msg : exr_get_default_error_message(fr));
        }
    }
    if (rv != EXR_ERR_SUCCESS) {
        cls_status st = cls_error(ctx, io.io_errno ? CLS_ERR_IO : CLS_ERR_INTERNAL, path, 0,
                                  "OpenEXR failed while %s: %s — %s", stage, why,
                                  io.io_errno ? "check free space and permissions" : "this is a bug in cls or OpenEXR");
        cls_out_abort(&out);
        return st;
    }
    return cls_out_commit(&out, ctx);
}

