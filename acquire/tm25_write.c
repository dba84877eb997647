/* IES TM-25-13 ray file writer (docs/TM25.md): x, y, z (mm), kx, ky, kz and one flux column,
 * written to a temporary file in the target's directory and renamed into place on finish,
 * so that a failure never leaves a half-written file under the target name. */
/* 64-bit file offsets for fseeko on 32-bit hosts too. */
#define _FILE_OFFSET_BITS 64
#include "cls_acquire.h"
#include "internal_tm25.h"

#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define TM25W_RECORD 28u
#define TM25W_BUF_RAYS (((size_t)1 << 20) / TM25W_RECORD)

struct cls_tm25_writer {
    cls_ctx *ctx;
    char *path;
    cls_out out;             /* the file in the making (whole or not at all) */
    FILE *f;                 /* a stream on a duplicate of out.fd */
    cls_quantity quantity;
    unsigned char *buf;
    size_t buf_n;            /* rays waiting in buf */
    uint64_t count;          /* rays accepted */
    double flux;             /* sum of the flux values as written (float) */
    cls_status sticky;
};

/* ------------------------------------------------------------------ UTF-8 to UTF-32 */

/* One code point from UTF-8 at s (NUL-terminated); returns bytes consumed (>= 1). */
static size_t get_utf8(const unsigned char *s, uint32_t *cp) {
    unsigned c = s[0];
    size_t len;
    uint32_t v, min;
    if (c < 0x80) { *cp = c; return 1; }
    if (c >= 0xc2 && c <= 0xdf) { len = 2; v = c & 0x1f; min = 0x80; }
    else if (c >= 0xe0 && c <= 0xef) { len = 3; v = c & 0x0f; min = 0x800; }
    else if (c >= 0xf0 && c <= 0xf4) { len = 4; v = c & 0x07; min = 0x10000; }
    else { *cp = 0xfffd; return 1; }
    for (size_t i = 1; i < len; i++) {
        if ((s[i] & 0xc0) != 0x80) { *cp = 0xfffd; return i; } /* also stops at the NUL */
        v = v << 6 | (s[i] & 0x3f);
    }
    if (v < min || v > 0x10ffff || (v >= 0xd800 && v <= 0xdfff)) v = 0xfffd;
    *cp = v;
    return len;
}

size_t cls_tm25_utf8_to_utf32(unsigned char *out, size_t nchars, const char *in) {
    memset(out, 0, 4 * nchars);
    if (!in) return 0;
    const unsigned char *s = (const unsigned char *)in;
    size_t n = 0;
    while (*s && n < nchars) {
        uint32_t cp;
        s += get_utf8(s, &cp);
        tm25_st32(out + 4 * n++, cp);
    }
    return n;
}

/* ------------------------------------------------------------------ writer */

static void free_writer(cls_tm25_writer *w) {
    free(w->buf);
    free(w->path);
    free(w);
}

cls_status cls_tm25_writer_open(cls_tm25_writer **out, cls_ctx *ctx, const char *path,
                                const cls_tm25_write_info *info) {
    if (!out || !ctx || !path || !info)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_tm25_writer_open: NULL argument");
    *out = NULL;
    if (info->quantity != CLS_LUMINANCE && info->quantity != CLS_RADIANCE)
        return cls_error(ctx, CLS_ERR_USAGE, path, 0, "cls_tm25_writer_open: unknown quantity %d",
                         (int)info->quantity);
    cls_tm25_writer *w = calloc(1, sizeof *w);
    if (!w) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    w->ctx = ctx;
    w->quantity = info->quantity;
    w->path = strdup(path);
    w->buf = malloc(TM25W_BUF_RAYS * TM25W_RECORD);
    unsigned char *hdr = calloc(1, TM25_FIXED_END);
    if (!w->path || !w->buf || !hdr) {
        free(hdr);
        free_writer(w);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    }
    /* No CLS_OUT_SYNC (a ray file can be tens of GB; the rename already keeps a failed or
     * killed run from leaving part of one) */
    cls_status cst = cls_out_open(&w->out, ctx, path, 0);
    if (cst != CLS_OK) {
        free(hdr);
        free_writer(w);
        return cst;
    }
    if (!(w->f = cls_out_stream(&w->out))) {
        cls_status s = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot open a stream on the new file: %s", strerror(errno));
        cls_out_abort(&w->out);
        free(hdr);
        free_writer(w);
        return s;
    }

    /* Header with the ray count and fluxes left unknown; finish patches them in. */
    memcpy(hdr + TM25_OFF_MAGIC, "TM25", 4);
    tm25_st32(hdr + TM25_OFF_VERSION, 2013);
    tm25_st32(hdr + TM25_OFF_CREATION, (uint32_t)info->creation_method);
    tm25_st32(hdr + TM25_OFF_FLUX_LM, TM25_NAN_BITS);
    tm25_st32(hdr + TM25_OFF_FLUX_W, TM25_NAN_BITS);
    tm25_st64(hdr + TM25_OFF_RAYS, 0);
    time_t now = time(NULL);
    struct tm tmv;
    char date[TM25_DATE_BYTES + 1] = "";
    if (gmtime_r(&now, &tmv)) strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", &tmv);
    memcpy(hdr + TM25_OFF_DATE, date, strlen(date));
    tm25_st32(hdr + TM25_OFF_START_POS, 0);      /* unknown */
    tm25_st32(hdr + TM25_OFF_SPECTRUM, 0);       /* no spectral data */
    tm25_st32(hdr + TM25_OFF_WL_SINGLE, TM25_NAN_BITS);
    tm25_st32(hdr + TM25_OFF_WL_MIN, TM25_NAN_BITS);
    tm25_st32(hdr + TM25_OFF_WL_MAX, TM25_NAN_BITS);
    tm25_st32(hdr + TM25_FLAGS_OFFSET + 4 * CLS_TM25_FLAG_POSITION, 1);
    tm25_st32(hdr + TM25_FLAGS_OFFSET + 4 * CLS_TM25_FLAG_DIRECTION, 1);
    tm25_st32(hdr + TM25_FLAGS_OFFSET + 4 * (info->quantity == CLS_LUMINANCE ? CLS_TM25_FLAG_LUMINOUS
                                                                            : CLS_TM25_FLAG_RADIANT), 1);
    const char *text[CLS_TM25_NTEXT] = {info->name, info->manufacturer, NULL,
                                        info->creator ? info->creator : "cls " CLS_VERSION_STRING,
                                        NULL, NULL, NULL, info->additional_info, NULL};
    for (int i = 0; i < CLS_TM25_NTEXT; i++)
        cls_tm25_utf8_to_utf32(hdr + TM25_TEXT_OFFSET + (size_t)i * TM25_TEXT_BYTES, TM25_TEXT_CHARS, text[i]);
    size_t wrote = fwrite(hdr, 1, TM25_FIXED_END, w->f);
    free(hdr);
    if (wrote != TM25_FIXED_END) {
        cls_status s = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot write the header: %s", strerror(errno));
        cls_tm25_writer_abort(w);
        return s;
    }
    *out = w;
    return CLS_OK;
}

static cls_status flush_buf(cls_tm25_writer *w) {
    if (w->buf_n && fwrite(w->buf, TM25W_RECORD, w->buf_n, w->f) != w->buf_n)
        return w->sticky = cls_error(w->ctx, CLS_ERR_IO, w->path, 0, "cannot write rays: %s", strerror(errno));
    w->buf_n = 0;
    return CLS_OK;
}

static cls_status bad_ray(cls_tm25_writer *w, uint64_t idx, const char *what) {
    return w->sticky = cls_error(w->ctx, CLS_ERR_INPUT, w->path, 0, "ray %" PRIu64 " to be written: %s", idx, what);
}

cls_status cls_tm25_writer_write(cls_tm25_writer *w, const cls_ray *rays, size_t n) {
    if (!w) return CLS_ERR_USAGE;
    if (w->sticky) return w->sticky;
    if (n && !rays) return cls_error(w->ctx, CLS_ERR_USAGE, w->path, 0, "cls_tm25_writer_write: NULL rays");
    uint64_t max = cls_ctx_limits(w->ctx)->max_rays;
    if ((uint64_t)n > max || w->count > max - (uint64_t)n)
        return w->sticky = cls_error(w->ctx, CLS_ERR_LIMIT, w->path, 0,
                                     "more than the limit of %" PRIu64 " rays", max);
    for (size_t i = 0; i < n; i++) {
        const cls_ray *r = &rays[i];
        float v[7] = {(float)(r->p.x * 1e3), (float)(r->p.y * 1e3), (float)(r->p.z * 1e3),
                      (float)r->d.x, (float)r->d.y, (float)r->d.z, (float)r->flux};
        unsigned finite = 1;
        for (int c = 0; c < 7; c++) finite &= (unsigned)isfinite(v[c]);
        if (!finite || !(v[6] >= 0) || (v[3] == 0 && v[4] == 0 && v[5] == 0)) {
            uint64_t idx = w->count + i;
            if (!isfinite(r->p.x) || !isfinite(r->p.y) || !isfinite(r->p.z)) return bad_ray(w, idx, "position is NaN or infinite");
            if (!isfinite(v[0]) || !isfinite(v[1]) || !isfinite(v[2])) return bad_ray(w, idx, "position too large for float32 millimetres");
            if (!isfinite(v[3]) || !isfinite(v[4]) || !isfinite(v[5])) return bad_ray(w, idx, "direction is NaN or infinite");
            if (!isfinite(v[6])) return bad_ray(w, idx, "flux is NaN or infinite");
            if (v[6] < 0) return bad_ray(w, idx, "flux is negative");
            return bad_ray(w, idx, "zero-length direction");
        }
        unsigned char *q = w->buf + w->buf_n * TM25W_RECORD;
        for (int c = 0; c < 7; c++) tm25_stf32(q + 4 * c, v[c]);
        w->flux += v[6];
        if (++w->buf_n == TM25W_BUF_RAYS) {
            cls_status s = flush_buf(w);
            if (s) return s;
        }
    }
    w->count += n;
    return CLS_OK;
}

cls_status cls_tm25_writer_finish(cls_tm25_writer *w) {
    if (!w) return CLS_ERR_USAGE;
    cls_status s = w->sticky;
    if (!s && w->count == 0)
        s = cls_error(w->ctx, CLS_ERR_USAGE, w->path, 0, "no rays written; a TM-25 file needs at least one");
    if (!s) s = flush_buf(w);
    if (!s) {
        unsigned char patch[16];
        float flux = (float)w->flux;
        tm25_st32(patch, w->quantity == CLS_LUMINANCE ? tm25_float_to_bits(flux) : TM25_NAN_BITS);
        tm25_st32(patch + 4, w->quantity == CLS_RADIANCE ? tm25_float_to_bits(flux) : TM25_NAN_BITS);
        tm25_st64(patch + 8, w->count);
        if (fflush(w->f) != 0 || fseeko(w->f, TM25_OFF_FLUX_LM, SEEK_SET) != 0 ||
            fwrite(patch, 1, sizeof patch, w->f) != sizeof patch || fflush(w->f) != 0)
            s = cls_error(w->ctx, CLS_ERR_IO, w->path, 0, "cannot write the header: %s", strerror(errno));
    }
    int closed = fclose(w->f);
    w->f = NULL;
    if (!s && closed != 0) s = cls_error(w->ctx, CLS_ERR_IO, w->path, 0, "cannot close: %s", strerror(errno));
    if (!s) s = cls_out_commit(&w->out, w->ctx);
    else cls_out_abort(&w->out);
    free_writer(w);
    return s;
}

void cls_tm25_writer_abort(cls_tm25_writer *w) {
    if (!w) return;
    if (w->f) fclose(w->f);
    cls_out_abort(&w->out);
    free_writer(w);
}
