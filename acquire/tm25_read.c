/* IES TM-25-13 ray file reader (docs/TM25.md).
 *
 * The header region is parsed and checked in full on open; the rays are then streamed
 * through two reusable buffers, never the whole file: while the caller converts one, a
 * thread reads the next (pread at the block's offset), so reading overlaps the work; the
 * scan instead reads and sums whole blocks on several threads. The ray block is located from the end of the file, because real files carry bytes the header sizes
 * do not account for. */
/* 64-bit file offsets for fseeko on 32-bit hosts too. */
#define _FILE_OFFSET_BITS 64
#include "cls_acquire.h"
#include "internal_tm25.h"

#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <float.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <sys/stat.h>
#include <sys/types.h>

/* Hostile-input bounds that have no field in cls_limits: far above anything real files
 * use, low enough that a lying header cannot make us loop or allocate for long. */
#define TM25_MAX_EXTRA 4096          /* additional ray items */
#define TM25_MAX_SPECTRA 65536       /* spectral tables */
/* Read buffer: large enough that fread cost is per block, small enough to stay in L2/L3. */
#define TM25_BUF_BYTES ((size_t)4 << 20) /* each of the two buffers: few threads started, in L3 */

#define SZ_ABSENT ((size_t)-1)

struct cls_tm25_reader {
    cls_ctx *ctx;
    char *path;
    FILE *f;
    cls_tm25_header h;
    char *additional_text;
    cls_quantity quantity;
    size_t rec_bytes;
    size_t off_flux;             /* byte offset in a record of the flux we deliver */
    size_t off_other;            /* the other flux column (checked, not used), or SZ_ABSENT */
    size_t off_rad, off_lum;     /* SZ_ABSENT when the column is absent */
    unsigned char *buf;
    size_t buf_cap;              /* rays a buffer holds */
    /* the read ahead: rays [pre_first, pre_first + pre_k) into pre, by pre_thread */
    unsigned char *pre;
    pthread_t pre_thread;
    int pre_running;             /* a thread was started and not yet joined */
    uint64_t pre_first;
    size_t pre_k, pre_got;       /* rays asked for, whole rays read */
    int pre_errno;               /* 0, or the read error */
    size_t buf_n, buf_pos;       /* rays in the buffer, next one to convert */
    uint64_t loaded;             /* rays read from the file so far */
    uint64_t next;               /* index of the next ray to deliver */
    uint64_t first, end;         /* the rays read: [first, end) (cls_tm25_set_range) */
    cls_status sticky;           /* a failed read stays failed until rewind */
};

/* A read buffer; from 2 MiB on aligned to and backed by huge pages where the kernel allows
 * (cls_mem_hint_huge): filling a fresh 4 MiB buffer otherwise takes 1024 page faults, a
 * tenth of a page-cache scan's time. Freed with free(). */
static unsigned char *buf_alloc(size_t bytes) {
    const size_t huge = (size_t)2 << 20;
    if (bytes < huge) return malloc(bytes ? bytes : 1);
    size_t whole = (bytes + huge - 1) / huge * huge;
    void *p = NULL;
    if (posix_memalign(&p, huge, whole) != 0) return NULL;
    cls_mem_hint_huge(p, whole);
    return p;
}

/* ------------------------------------------------------------------ UTF-32 text */

static size_t put_utf8(char *o, uint32_t c) {
    if (c < 0x80) { o[0] = (char)c; return 1; }
    if (c < 0x800) { o[0] = (char)(0xc0 | c >> 6); o[1] = (char)(0x80 | (c & 0x3f)); return 2; }
    if (c < 0x10000) {
        o[0] = (char)(0xe0 | c >> 12); o[1] = (char)(0x80 | ((c >> 6) & 0x3f));
        o[2] = (char)(0x80 | (c & 0x3f));
        return 3;
    }
    o[0] = (char)(0xf0 | c >> 18); o[1] = (char)(0x80 | ((c >> 12) & 0x3f));
    o[2] = (char)(0x80 | ((c >> 6) & 0x3f)); o[3] = (char)(0x80 | (c & 0x3f));
    return 4;
}

size_t cls_tm25_utf32_to_utf8(char *out, const unsigned char *in, size_t nchars, size_t *replaced) {
    size_t n = 0, bad = 0;
    for (size_t i = 0; i < nchars; i++) {
        uint32_t c = tm25_ld32(in + 4 * i);
        if (c == 0) break;
        if (c > 0x10ffff || (c >= 0xd800 && c <= 0xdfff)) { c = 0xfffd; bad++; }
        n += put_utf8(out + n, c);
    }
    out[n] = 0;
    if (replaced) *replaced = bad;
    return n;
}

/* ------------------------------------------------------------------ small helpers */

static char *dup_str(const char *s, size_t n) {
    char *p = malloc(n + 1);
    if (p) { memcpy(p, s, n); p[n] = 0; }
    return p;
}

static cls_status read_at(cls_tm25_reader *r, uint64_t off, void *dst, size_t n, const char *what) {
    if (off > (uint64_t)INT64_MAX || fseeko(r->f, (off_t)off, SEEK_SET) != 0)
        return cls_error(r->ctx, CLS_ERR_IO, r->path, 0, "cannot seek to byte %" PRIu64 " (%s): %s",
                         off, what, strerror(errno));
    if (n && fread(dst, 1, n, r->f) != n) {
        if (ferror(r->f))
            return cls_error(r->ctx, CLS_ERR_IO, r->path, 0, "read error at byte %" PRIu64 " (%s): %s",
                             off, what, strerror(errno));
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                         "truncated: file ended inside the %s at byte %" PRIu64
                         " — the file is shorter than its header says; was it cut off?", what, off);
    }
    return CLS_OK;
}

/* A header flux: NaN means unknown. A tiny nonzero value is what a byte-swapped NaN looks
 * like (7f 80 00 01 read backwards is 2.36e-38): also unknown, with a warning. */
static double header_flux(cls_tm25_reader *r, const unsigned char *hb, unsigned off, const char *unit) {
    uint32_t bits = tm25_ld32(hb + off);
    float v = tm25_bits_to_float(bits);
    if (isnan(v)) return NAN;
    if (v != 0 && fabsf(v) < 1e-30f) {
        cls_warn(r->ctx, r->path, 0,
                 "header total flux (%s) at byte %u is %g (bytes %08" PRIx32 "), which is a byte-swapped NaN "
                 "pattern; treated as unknown", unit, off, (double)v, bits);
        return NAN;
    }
    if (!isfinite(v) || v < 0) {
        cls_warn(r->ctx, r->path, 0, "header total flux (%s) at byte %u is %g; treated as unknown",
                 unit, off, (double)v);
        return NAN;
    }
    return v;
}

static const char *flag_name(int i) {
    static const char *names[CLS_TM25_NFLAGS] = {
        "position flag", "direction flag", "radiant flux flag", "wavelength flag",
        "luminous flux flag", "Stokes flag", "tristimulus flag", "spectrum index flag"};
    return names[i];
}
#define FLAG_OFF(i) (TM25_FLAGS_OFFSET + 4u * (unsigned)(i))

/* The rules of TM-25-13 on the known-data flags (docs/TM25.md). */
static cls_status check_flags(cls_tm25_reader *r) {
    const int32_t *fl = r->h.flags;
    const int st = r->h.spectrum_type;
    for (int i = 0; i < CLS_TM25_NFLAGS; i++)
        if (fl[i] != 0 && fl[i] != 1)
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                             "byte %u (%s) is %" PRId32 ", a flag must be 0 or 1 — not a valid TM-25 file",
                             FLAG_OFF(i), flag_name(i), fl[i]);
    for (int i = CLS_TM25_FLAG_POSITION; i <= CLS_TM25_FLAG_DIRECTION; i++)
        if (fl[i] != 1)
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                             "byte %u (%s) is 0, the rule is that it must be 1 — every ray needs a %s",
                             FLAG_OFF(i), flag_name(i), i == CLS_TM25_FLAG_POSITION ? "position" : "direction");
    if (!fl[CLS_TM25_FLAG_RADIANT] && !fl[CLS_TM25_FLAG_LUMINOUS])
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                         "neither the radiant flux flag (byte %u) nor the luminous flux flag (byte %u) is set; "
                         "the rule is that rays carry at least one flux", FLAG_OFF(CLS_TM25_FLAG_RADIANT),
                         FLAG_OFF(CLS_TM25_FLAG_LUMINOUS));
    if ((st == 2 || st == 4) && !(fl[CLS_TM25_FLAG_RADIANT] == 1 && fl[CLS_TM25_FLAG_LUMINOUS] == 0))
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                         "spectrum type (byte %u) is %d, which requires radiant flux flag (byte %u) = 1 and "
                         "luminous flux flag (byte %u) = 0, but they are %" PRId32 " and %" PRId32,
                         TM25_OFF_SPECTRUM, st, FLAG_OFF(CLS_TM25_FLAG_RADIANT), FLAG_OFF(CLS_TM25_FLAG_LUMINOUS),
                         fl[CLS_TM25_FLAG_RADIANT], fl[CLS_TM25_FLAG_LUMINOUS]);
    if (st == 2 && !fl[CLS_TM25_FLAG_WAVELENGTH])
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                         "spectrum type (byte %u) is 2 (wavelength per ray), which requires the wavelength "
                         "flag (byte %u) = 1, but it is 0", TM25_OFF_SPECTRUM, FLAG_OFF(CLS_TM25_FLAG_WAVELENGTH));
    if (fl[CLS_TM25_FLAG_STOKES] && !fl[CLS_TM25_FLAG_RADIANT])
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                         "the Stokes flag (byte %u) is set, which requires the radiant flux flag (byte %u) = 1, "
                         "but it is 0", FLAG_OFF(CLS_TM25_FLAG_STOKES), FLAG_OFF(CLS_TM25_FLAG_RADIANT));
    if (fl[CLS_TM25_FLAG_TRISTIMULUS] && !(fl[CLS_TM25_FLAG_LUMINOUS] && st == 0))
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                         "the tristimulus flag (byte %u) is set, which requires the luminous flux flag (byte %u) "
                         "= 1 and spectrum type (byte %u) = 0, but they are %" PRId32 " and %d",
                         FLAG_OFF(CLS_TM25_FLAG_TRISTIMULUS), FLAG_OFF(CLS_TM25_FLAG_LUMINOUS), TM25_OFF_SPECTRUM,
                         fl[CLS_TM25_FLAG_LUMINOUS], st);
    if ((fl[CLS_TM25_FLAG_SPECTRUM_INDEX] != 0) != (st == 4))
        return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                         "the spectrum index flag (byte %u) is %" PRId32 " with spectrum type (byte %u) %d; the "
                         "rule is that the flag is set exactly when the spectrum type is 4",
                         FLAG_OFF(CLS_TM25_FLAG_SPECTRUM_INDEX), fl[CLS_TM25_FLAG_SPECTRUM_INDEX],
                         TM25_OFF_SPECTRUM, st);
    return CLS_OK;
}

/* Column layout of one record, in the order of TM-25-13 section 4.8. */
static void layout(cls_tm25_reader *r) {
    const int32_t *fl = r->h.flags;
    size_t col = 6;
    r->off_rad = r->off_lum = SZ_ABSENT;
    if (fl[CLS_TM25_FLAG_RADIANT]) r->off_rad = 4 * col++;
    if (fl[CLS_TM25_FLAG_WAVELENGTH]) col++;
    if (fl[CLS_TM25_FLAG_LUMINOUS]) r->off_lum = 4 * col++;
    if (fl[CLS_TM25_FLAG_STOKES]) col += 6;      /* S1 S2 S3, polarisation ellipse x y z */
    if (fl[CLS_TM25_FLAG_TRISTIMULUS]) col += 2; /* X, Z (Y is the luminous flux) */
    if (fl[CLS_TM25_FLAG_SPECTRUM_INDEX]) col++;
    col += (size_t)r->h.n_extra;
    r->h.record_floats = (int)col;
    r->rec_bytes = 4 * col;
    if (r->off_lum != SZ_ABSENT) {
        r->quantity = CLS_LUMINANCE;
        r->off_flux = r->off_lum;
        r->off_other = r->off_rad;
    } else {
        r->quantity = CLS_RADIANCE;
        r->off_flux = r->off_rad;
        r->off_other = SZ_ABSENT;
    }
}

/* Spectral tables: an int32 count n then n (wavelength, weight) float pairs each. TM-25-13
 * pads the block to a multiple of 32 bytes; some writers pad each table instead, so a zero
 * count at an unaligned position is taken as padding and skipped once. */
static cls_status skip_spectra(cls_tm25_reader *r, uint64_t *pos) {
    const uint64_t start = *pos, size = r->h.file_size;
    uint64_t p = start;
    for (int32_t t = 0; t < r->h.n_spectral_tables; t++) {
        unsigned char b[4];
        int32_t n = 0;
        for (int attempt = 0; attempt < 2; attempt++) {
            if (p + 4 > size)
                return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                                 "truncated: spectral table %" PRId32 " of %" PRId32 " would start at byte %" PRIu64
                                 ", past the end of the %" PRIu64 "-byte file", t + 1, r->h.n_spectral_tables, p, size);
            cls_status s = read_at(r, p, b, 4, "spectral table count");
            if (s) return s;
            n = tm25_ldi32(b);
            if (n != 0 || (p - start) % 32 == 0 || attempt == 1) break;
            p = start + ((p - start) + 31) / 32 * 32;
        }
        if (n <= 0)
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                             "spectral table %" PRId32 " at byte %" PRIu64 " has %" PRId32
                             " entries; the rule is at least one (wavelength, weight) pair", t + 1, p, n);
        if ((uint64_t)n > (size - p - 4) / 8)
            return cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                             "truncated: spectral table %" PRId32 " at byte %" PRIu64 " says %" PRId32
                             " pairs (%" PRIu64 " bytes), more than the %" PRIu64 " bytes left in the file",
                             t + 1, p, n, (uint64_t)n * 8, size - p - 4);
        p += 4 + 8 * (uint64_t)n;
    }
    p = start + ((p - start) + 31) / 32 * 32;
    *pos = p;
    return CLS_OK;
}

/* ------------------------------------------------------------------ open */

/* The header's fixed fields and flag block: read, checked, the record layout derived. */
static cls_status parse_fixed(cls_tm25_reader *r) {
    cls_tm25_header *h = &r->h;
    cls_ctx *ctx = r->ctx;
    const char *path = r->path;
    const uint64_t size = h->file_size;
    unsigned char hb[TM25_TEXT_OFFSET];
    size_t have = size < sizeof hb ? (size_t)size : sizeof hb;
    cls_status s = read_at(r, 0, hb, have, "header");
    if (s) return s;

    if (have >= 4 && memcmp(hb, "TM25", 4) != 0) {
        char shown[20];
        int k = 0;
        for (int i = 0; i < 4; i++) k += snprintf(shown + k, sizeof shown - (size_t)k, "%02x", hb[i]);
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "not a TM-25 ray file: wrong magic at byte 0 (bytes %s, expected \"TM25\")", shown);
    }
    if (have < sizeof hb)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "truncated: the file has %" PRIu64 " bytes, fewer than the %u bytes of the TM-25 header "
                         "and flag block", size, (unsigned)sizeof hb);

    h->version = tm25_ldi32(hb + TM25_OFF_VERSION);
    if (tm25_ld32(hb + TM25_OFF_VERSION) == 0xdd070000u)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "byte 4 (version) reads 2013 only when byte-swapped: a big-endian file, which "
                         "TM-25 does not allow and this reader does not support");
    if (h->version != 2013)
        cls_warn(ctx, path, 0, "byte 4 (version) is %" PRId32 ", expected 2013; reading it as TM-25-13",
                 h->version);
    h->creation_method = tm25_ldi32(hb + TM25_OFF_CREATION);
    if (h->creation_method != 0 && h->creation_method != 1)
        cls_warn(ctx, path, 0, "byte 8 (creation method) is %" PRId32 ", expected 0 or 1", h->creation_method);
    h->header_flux_lm = header_flux(r, hb, TM25_OFF_FLUX_LM, "lm");
    h->header_flux_W = header_flux(r, hb, TM25_OFF_FLUX_W, "W");
    h->rays = tm25_ld64(hb + TM25_OFF_RAYS);
    for (unsigned i = 0; i < TM25_DATE_BYTES; i++) {
        unsigned char c = hb[TM25_OFF_DATE + i];
        if (!c) break;
        h->date[i] = (c >= 0x20 && c < 0x7f) ? (char)c : '?';
    }
    h->start_position = tm25_ldi32(hb + TM25_OFF_START_POS);
    if (h->start_position < 0 || h->start_position > 7)
        cls_warn(ctx, path, 0, "byte 56 (ray start position) is %" PRId32 ", expected 0..7", h->start_position);
    h->spectrum_type = tm25_ldi32(hb + TM25_OFF_SPECTRUM);
    h->single_wavelength_nm = tm25_ldf32(hb + TM25_OFF_WL_SINGLE);
    h->min_wavelength_nm = tm25_ldf32(hb + TM25_OFF_WL_MIN);
    h->max_wavelength_nm = tm25_ldf32(hb + TM25_OFF_WL_MAX);
    h->n_spectral_tables = tm25_ldi32(hb + TM25_OFF_NSPECTRA);
    h->n_extra = tm25_ldi32(hb + TM25_OFF_NEXTRA);
    h->text_size = tm25_ldi32(hb + TM25_OFF_TEXTSIZE);
    for (int i = 0; i < CLS_TM25_NFLAGS; i++) h->flags[i] = tm25_ldi32(hb + FLAG_OFF(i));

    if (h->spectrum_type < 0 || h->spectrum_type > 4)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "byte 60 (spectrum type) is %" PRId32 ", the rule is 0..4", h->spectrum_type);
    if ((s = check_flags(r))) return s;
    if (h->n_spectral_tables < 0)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "byte 76 (number of spectral tables) is %" PRId32 ", must not be negative",
                         h->n_spectral_tables);
    if (h->n_spectral_tables > TM25_MAX_SPECTRA)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0,
                         "byte 76 (number of spectral tables) is %" PRId32 ", more than this reader's limit of %d",
                         h->n_spectral_tables, TM25_MAX_SPECTRA);
    if ((h->spectrum_type == 3 || h->spectrum_type == 4) && h->n_spectral_tables == 0)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "spectrum type (byte 60) %" PRId32 " refers to spectral tables, but byte 76 (number of "
                         "spectral tables) is 0", h->spectrum_type);
    if (h->spectrum_type == 1 && !(h->single_wavelength_nm > 0))
        cls_warn(ctx, path, 0, "spectrum type (byte 60) is 1 (single wavelength) but the single wavelength "
                 "(byte 64) is %g; ignored", h->single_wavelength_nm);
    if (h->n_extra < 0)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "byte 80 (number of additional ray items) is %" PRId32 ", must not be negative", h->n_extra);
    if (h->n_extra > TM25_MAX_EXTRA)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0,
                         "byte 80 (number of additional ray items) is %" PRId32 ", more than this reader's limit of %d",
                         h->n_extra, TM25_MAX_EXTRA);
    if (h->text_size < 0 || h->text_size % 4 != 0)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "byte 84 (size of the additional text block) is %" PRId32
                         ", must be a non-negative multiple of 4 (whole UTF-32 characters)", h->text_size);
    if (h->text_size % 32 != 0)
        cls_warn(ctx, path, 0, "byte 84 (size of the additional text block) is %" PRId32
                 ", not a multiple of 32 as TM-25-13 requires", h->text_size);
    layout(r);
    return CLS_OK;
}

/* The nine description blocks (UTF-32) into h->text as UTF-8. */
static cls_status read_text_blocks(cls_tm25_reader *r) {
    cls_tm25_header *h = &r->h;
    cls_ctx *ctx = r->ctx;
    const char *path = r->path;
    const uint64_t size = h->file_size;
    cls_status s;
    if (size < TM25_FIXED_END)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "truncated: the file has %" PRIu64 " bytes, fewer than the %u bytes of the header "
                         "and its nine text blocks", size, TM25_FIXED_END);
    unsigned char *tb = malloc(9 * TM25_TEXT_BYTES);
    char *utf8 = malloc(4 * TM25_TEXT_CHARS + 1);
    if (!tb || !utf8) { free(tb); free(utf8); return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory"); }
    s = read_at(r, TM25_TEXT_OFFSET, tb, 9 * TM25_TEXT_BYTES, "text blocks");
    size_t replaced = 0;
    for (int i = 0; i < CLS_TM25_NTEXT && !s; i++) {
        size_t rep;
        size_t n = cls_tm25_utf32_to_utf8(utf8, tb + (size_t)i * TM25_TEXT_BYTES, TM25_TEXT_CHARS, &rep);
        replaced += rep;
        if (!(h->text[i] = dup_str(utf8, n))) s = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    }
    free(tb);
    free(utf8);
    if (s) return s;
    if (replaced)
        cls_warn(ctx, path, 0, "%zu invalid UTF-32 code units in the text blocks replaced by U+FFFD", replaced);
    return CLS_OK;
}

/* The additional columns' names and the additional text block, from *pos on. */
static cls_status read_extras(cls_tm25_reader *r, uint64_t *pos_io) {
    cls_tm25_header *h = &r->h;
    cls_ctx *ctx = r->ctx;
    const char *path = r->path;
    const uint64_t size = h->file_size;
    cls_status s;
    uint64_t pos = *pos_io;
    if (h->n_extra > 0) {
        uint64_t need = (uint64_t)h->n_extra * TM25_COLNAME_BYTES;
        if (pos > size || need > size - pos)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                             "truncated: %" PRId32 " additional column names (%" PRIu64 " bytes from byte %" PRIu64
                             ") reach past the end of the %" PRIu64 "-byte file", h->n_extra, need, pos, size);
        h->extra_names = calloc((size_t)h->n_extra, sizeof *h->extra_names);
        if (!h->extra_names) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
        unsigned char nb[TM25_COLNAME_BYTES];
        char utf8[TM25_COLNAME_BYTES + 1];
        for (int32_t i = 0; i < h->n_extra; i++) {
            if ((s = read_at(r, pos, nb, sizeof nb, "additional column names"))) return s;
            size_t n = cls_tm25_utf32_to_utf8(utf8, nb, TM25_COLNAME_BYTES / 4, NULL);
            if (!(h->extra_names[i] = dup_str(utf8, n))) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
            pos += TM25_COLNAME_BYTES;
        }
    }
    if (h->text_size > 0) {
        size_t ts = (size_t)h->text_size;
        if ((uint64_t)ts / 4 > cls_ctx_limits(ctx)->max_string)
            return cls_error(ctx, CLS_ERR_LIMIT, path, 0,
                             "byte 84: the additional text block has %zu bytes, more than the limit of %zu characters",
                             ts, cls_ctx_limits(ctx)->max_string);
        if (pos > size || (uint64_t)ts > size - pos)
            return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                             "truncated: the additional text block (%zu bytes from byte %" PRIu64
                             ") reaches past the end of the %" PRIu64 "-byte file", ts, pos, size);
        unsigned char *raw = malloc(ts);
        char *utf8 = malloc(ts + 1);
        if (!raw || !utf8) { free(raw); free(utf8); return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory"); }
        s = read_at(r, pos, raw, ts, "additional text block");
        if (!s) {
            size_t n = cls_tm25_utf32_to_utf8(utf8, raw, ts / 4, NULL);
            if (!(r->additional_text = dup_str(utf8, n))) s = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
        }
        free(raw);
        free(utf8);
        if (s) return s;
        pos += ts;
    }
    *pos_io = pos;
    return CLS_OK;
}

/* The ray block: its count checked against the limit and the file, located from the end. */
static cls_status locate_rays(cls_tm25_reader *r, uint64_t pos) {
    cls_tm25_header *h = &r->h;
    cls_ctx *ctx = r->ctx;
    const char *path = r->path;
    const uint64_t size = h->file_size;
    if (h->rays == 0)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "byte 20 (number of rays) is zero: the file holds no rays");
    if (h->rays > cls_ctx_limits(ctx)->max_rays)
        return cls_error(ctx, CLS_ERR_LIMIT, path, 0,
                         "byte 20 (number of rays) is %" PRIu64 ", more than the limit of %" PRIu64 " rays",
                         h->rays, cls_ctx_limits(ctx)->max_rays);
    size_t block;
    if (h->rays > SIZE_MAX || !cls_size_mul(&block, (size_t)h->rays, r->rec_bytes) || pos > size ||
        (uint64_t)block > size - pos)
        return cls_error(ctx, CLS_ERR_INPUT, path, 0,
                         "ray count beyond the file (truncated?): byte 20 says %" PRIu64 " rays of %zu bytes, "
                         "but the file has %" PRIu64 " bytes and the rays cannot start before byte %" PRIu64,
                         h->rays, r->rec_bytes, size, pos);
    h->ray_offset = size - (uint64_t)block;
    if (h->ray_offset > h->header_end)
        cls_warn(ctx, path, 0, "%" PRIu64 " bytes between the end of the header (byte %" PRIu64 ") and the ray "
                 "block (byte %" PRIu64 ", located from the end of the file) ignored",
                 h->ray_offset - h->header_end, h->header_end, h->ray_offset);
    return CLS_OK;
}

static cls_status parse_header(cls_tm25_reader *r) {
    cls_status s;
    if ((s = parse_fixed(r)) || (s = read_text_blocks(r))) return s;
    uint64_t pos = TM25_FIXED_END;
    if ((s = skip_spectra(r, &pos)) || (s = read_extras(r, &pos))) return s;
    r->h.header_end = pos;
    return locate_rays(r, pos);
}

cls_status cls_tm25_open(cls_tm25_reader **out, cls_ctx *ctx, const char *path) {
    if (!out || !ctx || !path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_tm25_open: NULL argument");
    *out = NULL;
    cls_tm25_reader *r = calloc(1, sizeof *r);
    if (!r || !(r->path = strdup(path))) {
        free(r);
        return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    }
    r->ctx = ctx;
    r->h.header_flux_lm = r->h.header_flux_W = NAN;
    cls_status s = CLS_OK;
    int fd = cls_open_input(path);
    if (fd < 0 && (errno == EINVAL || errno == EISDIR)) {
        s = cls_error(ctx, CLS_ERR_INPUT, path, 0, "%s (a TM-25 reader needs to seek)", cls_input_error(errno));
        goto fail;
    }
    r->f = fd >= 0 ? fdopen(fd, "rb") : NULL;
    if (!r->f) {
        s = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot open: %s", strerror(errno));
        if (fd >= 0) close(fd);
        goto fail;
    }
    struct stat st;
    if (fstat(fileno(r->f), &st) != 0) {
        s = cls_error(ctx, CLS_ERR_IO, path, 0, "cannot stat: %s", strerror(errno));
        goto fail;
    }
    if (!S_ISREG(st.st_mode)) {
        s = cls_error(ctx, CLS_ERR_INPUT, path, 0, "not a regular file (a TM-25 reader needs to seek)");
        goto fail;
    }
    r->h.file_size = (uint64_t)st.st_size;
    if ((s = parse_header(r))) goto fail;

    size_t cap = TM25_BUF_BYTES / r->rec_bytes;
    if (cap == 0) cap = 1;
    if ((uint64_t)cap > r->h.rays) cap = (size_t)r->h.rays;
    r->buf_cap = cap;
    r->first = 0;
    r->end = r->h.rays;
    if (!(r->buf = buf_alloc(cap * r->rec_bytes)) || !(r->pre = buf_alloc(cap * r->rec_bytes))) {
        s = cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
        goto fail;
    }
    if ((s = cls_tm25_rewind(r))) goto fail;
    *out = r;
    return CLS_OK;
fail:
    cls_tm25_close(r);
    return s;
}

static void pre_join(cls_tm25_reader *r);

void cls_tm25_close(cls_tm25_reader *r) {
    if (!r) return;
    pre_join(r);
    if (r->f) fclose(r->f);
    for (int i = 0; i < CLS_TM25_NTEXT; i++) free(r->h.text[i]);
    if (r->h.extra_names)
        for (int32_t i = 0; i < r->h.n_extra; i++) free(r->h.extra_names[i]);
    free(r->h.extra_names);
    free(r->additional_text);
    free(r->buf);
    free(r->pre);
    free(r->path);
    free(r);
}

const cls_tm25_header *cls_tm25_get_header(const cls_tm25_reader *r) { return &r->h; }
cls_quantity cls_tm25_quantity(const cls_tm25_reader *r) { return r->quantity; }
const char *cls_tm25_additional_text(const cls_tm25_reader *r) {
    return r->additional_text ? r->additional_text : "";
}

cls_status cls_tm25_rewind(cls_tm25_reader *r) {
    pre_join(r); /* a read ahead of the old position is dropped */
    r->buf_n = r->buf_pos = 0;
    r->loaded = r->next = r->first;
    r->sticky = CLS_OK;
    uint64_t at = r->h.ray_offset + r->first * (uint64_t)r->rec_bytes;
    if (at > (uint64_t)INT64_MAX || fseeko(r->f, (off_t)at, SEEK_SET) != 0)
        return r->sticky = cls_error(r->ctx, CLS_ERR_IO, r->path, 0, "cannot seek to ray %" PRIu64 " at byte %" PRIu64
                                     ": %s", r->first, at, strerror(errno));
    return CLS_OK;
}

cls_status cls_tm25_set_range(cls_tm25_reader *r, uint64_t first, uint64_t end) {
    if (!(first <= end && end <= r->h.rays))
        return cls_error(r->ctx, CLS_ERR_USAGE, r->path, 0, "cls_tm25_set_range: rays [%" PRIu64 ", %" PRIu64
                         ") are not within the file's %" PRIu64, first, end, r->h.rays);
    r->first = first;
    r->end = end;
    return cls_tm25_rewind(r);
}

/* ------------------------------------------------------------------ the rays */

/* The read ahead: whole records of [pre_first, pre_first + pre_k) into pre, with pread, so
 * that the stream's FILE position is never touched from two threads. */
/* Reads records [first, first + k) into dst; returns the whole records read, *err the read
 * error (0 when none; fewer records and no error: the file ended early). */
static size_t read_records(const cls_tm25_reader *r, unsigned char *dst, uint64_t first, size_t k, int *err) {
    int fd = fileno(r->f);
    size_t want = k * r->rec_bytes, done = 0;
    uint64_t off = r->h.ray_offset + first * (uint64_t)r->rec_bytes;
    *err = 0;
    while (done < want) {
        ssize_t n = pread(fd, dst + done, want - done, (off_t)(off + done));
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) { *err = errno ? errno : EIO; break; }
        if (n == 0) break; /* the file ended early */
        done += (size_t)n;
    }
    return done / r->rec_bytes;
}

static void *pre_read(void *arg) {
    cls_tm25_reader *r = arg;
    r->pre_got = read_records(r, r->pre, r->pre_first, r->pre_k, &r->pre_errno);
    return NULL;
}

/* Starts reading the block after what is loaded (on a thread; in this one if none starts). */
static void pre_start(cls_tm25_reader *r) {
    uint64_t left = r->end - r->loaded;
    r->pre_first = r->loaded;
    r->pre_k = left < (uint64_t)r->buf_cap ? (size_t)left : r->buf_cap;
    r->pre_running = pthread_create(&r->pre_thread, NULL, pre_read, r) == 0;
    if (!r->pre_running) pre_read(r);
}

static void pre_join(cls_tm25_reader *r) {
    if (r->pre_running) pthread_join(r->pre_thread, NULL);
    r->pre_running = 0;
    r->pre_k = 0;
}

/* A read that stopped at ray `at`: its error, or the file's early end. */
static cls_status short_read(cls_tm25_reader *r, uint64_t at, int err) {
    if (err)
        return r->sticky = cls_error(r->ctx, CLS_ERR_IO, r->path, 0, "read error in ray %" PRIu64 ": %s", at,
                                     strerror(err));
    return r->sticky = cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                                 "truncated: the file ended at ray %" PRIu64 " of %" PRIu64
                                 " — did it change while being read?", at, r->h.rays);
}

/* Makes the next block of records the buffer, and starts reading the one after it. */
static cls_status refill(cls_tm25_reader *r) {
    if (r->pre_k == 0 || r->pre_first != r->loaded) {
        pre_join(r);
        pre_start(r);
    }
    pre_join(r);
    size_t k = r->pre_first == r->loaded ? (size_t)(r->end - r->loaded < (uint64_t)r->buf_cap
                                                        ? r->end - r->loaded : r->buf_cap) : 0;
    size_t got = r->pre_got;
    int err = r->pre_errno;
    if (got != k || k == 0) return short_read(r, r->loaded + got, err);
    unsigned char *t = r->buf;
    r->buf = r->pre;
    r->pre = t;
    r->buf_n = k;
    r->buf_pos = 0;
    r->loaded += k;
    if (r->loaded < r->end) pre_start(r); /* the next block, while this one is converted */
    return CLS_OK;
}

static inline int nonfinite_bits(uint32_t u) { return (u & 0x7f800000u) == 0x7f800000u; }

#if defined(__GNUC__)
#define TM25_INLINE static inline __attribute__((always_inline))
#else
#define TM25_INLINE static inline
#endif

/* Converts n records to rays; returns nonzero when any record is invalid (the caller then
 * finds which). Written so that one call per block has no branches per ray. */
TM25_INLINE int convert(const unsigned char *src, size_t n, cls_ray *out, size_t rb, size_t fo, size_t go,
                        int has_other) {
    unsigned bad = 0;
    for (size_t i = 0; i < n; i++) {
        const unsigned char *q = src + i * rb;
        uint32_t ux = tm25_ld32(q), uy = tm25_ld32(q + 4), uz = tm25_ld32(q + 8);
        uint32_t ukx = tm25_ld32(q + 12), uky = tm25_ld32(q + 16), ukz = tm25_ld32(q + 20);
        uint32_t uf = tm25_ld32(q + fo);
        uint32_t ug = has_other ? tm25_ld32(q + go) : 0;
        bad |= (unsigned)nonfinite_bits(ux) | (unsigned)nonfinite_bits(uy) | (unsigned)nonfinite_bits(uz) |
               (unsigned)nonfinite_bits(ukx) | (unsigned)nonfinite_bits(uky) | (unsigned)nonfinite_bits(ukz) |
               (unsigned)nonfinite_bits(uf) | (unsigned)nonfinite_bits(ug);
        float f = tm25_bits_to_float(uf), g = tm25_bits_to_float(ug);
        bad |= (unsigned)(f < 0) | (unsigned)(g < 0);
        double kx = tm25_bits_to_float(ukx), ky = tm25_bits_to_float(uky), kz = tm25_bits_to_float(ukz);
        double l2 = kx * kx + ky * ky + kz * kz;
        bad |= (unsigned)(l2 == 0);
        double inv = 1.0 / sqrt(l2 > 0 ? l2 : 1.0);
        out[i].p.x = (double)tm25_bits_to_float(ux) * 1e-3;
        out[i].p.y = (double)tm25_bits_to_float(uy) * 1e-3;
        out[i].p.z = (double)tm25_bits_to_float(uz) * 1e-3;
        out[i].d.x = kx * inv;
        out[i].d.y = ky * inv;
        out[i].d.z = kz * inv;
        out[i].flux = f;
    }
    return bad != 0;
}

static const char *column_name(const cls_tm25_reader *r, size_t off) {
    static const char *xyz[6] = {"x", "y", "z", "kx", "ky", "kz"};
    if (off < 24) return xyz[off / 4];
    if (off == r->off_rad) return "radiant flux";
    if (off == r->off_lum) return "luminous flux";
    return "?";
}

/* Finds the first invalid record of a block that convert() or the scan flagged. */
static cls_status report_bad(cls_tm25_reader *r, const unsigned char *src, size_t n, uint64_t first) {
    size_t offs[8] = {0, 4, 8, 12, 16, 20, r->off_rad, r->off_lum};
    for (size_t i = 0; i < n; i++) {
        const unsigned char *q = src + i * r->rec_bytes;
        uint64_t idx = first + i;
        for (int c = 0; c < 8; c++) {
            if (offs[c] == SZ_ABSENT) continue;
            uint32_t u = tm25_ld32(q + offs[c]);
            float v = tm25_bits_to_float(u);
            const char *what = isnan(v) ? "NaN" : isinf(v) ? (v > 0 ? "+infinite" : "-infinite") : NULL;
            if (what)
                return r->sticky = cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                                             "ray %" PRIu64 " (0-based, at byte %" PRIu64 "): column %s is %s "
                                             "(bytes %08" PRIx32 ") — every value a ray uses must be finite",
                                             idx, r->h.ray_offset + idx * r->rec_bytes, column_name(r, offs[c]),
                                             what, u);
            if (c >= 6 && v < 0)
                return r->sticky = cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                                             "ray %" PRIu64 " (0-based, at byte %" PRIu64 "): %s is negative (%g) "
                                             "— flux must be >= 0", idx, r->h.ray_offset + idx * r->rec_bytes,
                                             column_name(r, offs[c]), (double)v);
        }
        double kx = tm25_ldf32(q + 12), ky = tm25_ldf32(q + 16), kz = tm25_ldf32(q + 20);
        if (kx * kx + ky * ky + kz * kz == 0)
            return r->sticky = cls_error(r->ctx, CLS_ERR_INPUT, r->path, 0,
                                         "ray %" PRIu64 " (0-based, at byte %" PRIu64 "): zero-length direction "
                                         "(kx, ky, kz all 0) — a ray needs a direction",
                                         idx, r->h.ray_offset + idx * r->rec_bytes);
    }
    return r->sticky = cls_error(r->ctx, CLS_ERR_INTERNAL, r->path, 0, "invalid ray in block at %" PRIu64
                                 " not found again", first);
}

cls_status cls_tm25_read(cls_tm25_reader *r, cls_ray *out, size_t max, size_t *n) {
    if (!n) return cls_error(r->ctx, CLS_ERR_USAGE, r->path, 0, "cls_tm25_read: NULL count");
    *n = 0;
    if (r->sticky) return r->sticky;
    if (max && !out) return cls_error(r->ctx, CLS_ERR_USAGE, r->path, 0, "cls_tm25_read: NULL output");
    size_t done = 0;
    while (done < max && r->next < r->end) {
        if (r->buf_pos == r->buf_n) {
            cls_status s = refill(r);
            if (s) return s;
        }
        size_t k = r->buf_n - r->buf_pos;
        if (k > max - done) k = max - done;
        const unsigned char *src = r->buf + r->buf_pos * r->rec_bytes;
        int bad;
        if (r->rec_bytes == 28 && r->off_flux == 24 && r->off_other == SZ_ABSENT)
            bad = convert(src, k, out + done, 28, 24, 0, 0); /* the common 7-column layout */
        else
            bad = convert(src, k, out + done, r->rec_bytes, r->off_flux,
                          r->off_other == SZ_ABSENT ? 0 : r->off_other, r->off_other != SZ_ABSENT);
        if (bad) return report_bad(r, src, k, r->next);
        r->buf_pos += k;
        r->next += k;
        done += k;
    }
    *n = done;
    return CLS_OK;
}

/* Sums and extents of one block; nonzero when a record is invalid. */
/* One ray of scan_block into lane accumulators. */
#define SCAN_RAY(q, SR, SL, MN0, MN1, MN2, MX0, MX1, MX2)                                                     \
    do {                                                                                                      \
        uint32_t ux = tm25_ld32(q), uy = tm25_ld32((q) + 4), uz = tm25_ld32((q) + 8);                            \
        uint32_t ukx = tm25_ld32((q) + 12), uky = tm25_ld32((q) + 16), ukz = tm25_ld32((q) + 20);               \
        uint32_t ur = has_r ? tm25_ld32((q) + ro) : 0, ul = has_l ? tm25_ld32((q) + lo) : 0;                    \
        bad |= (unsigned)nonfinite_bits(ux) | (unsigned)nonfinite_bits(uy) | (unsigned)nonfinite_bits(uz) |   \
               (unsigned)nonfinite_bits(ukx) | (unsigned)nonfinite_bits(uky) | (unsigned)nonfinite_bits(ukz) | \
               (unsigned)nonfinite_bits(ur) | (unsigned)nonfinite_bits(ul);                                   \
        float fr = tm25_bits_to_float(ur), fl = tm25_bits_to_float(ul);                                       \
        bad |= (unsigned)(fr < 0) | (unsigned)(fl < 0);                                                       \
        bad |= (unsigned)((ukx | uky | ukz) << 1 == 0); /* all three +-0 */                                   \
        SR += fr;                                                                                             \
        SL += fl;                                                                                             \
        float x = tm25_bits_to_float(ux), y = tm25_bits_to_float(uy), z = tm25_bits_to_float(uz);             \
        MN0 = x < MN0 ? x : MN0; MX0 = x > MX0 ? x : MX0;                                                     \
        MN1 = y < MN1 ? y : MN1; MX1 = y > MX1 ? y : MX1;                                                     \
        MN2 = z < MN2 ? z : MN2; MX2 = z > MX2 ? z : MX2;                                                     \
    } while (0)

/* Sums, extent and validity of n records. Two lanes (even and odd records) with their own
 * accumulators, so that the additions of one ray need not wait for the previous ray's: twice
 * the rate of one lane. The sums are (even lane) + (odd lane), each in record order. */
TM25_INLINE int scan_block(const unsigned char *src, size_t n, size_t rb, size_t ro, size_t lo, int has_r,
                           int has_l, double *sum_r, double *sum_l, float mn[3], float mx[3]) {
    unsigned bad = 0;
    double sr0 = 0, sl0 = 0, sr1 = 0, sl1 = 0;
    float a0 = mn[0], a1 = mn[1], a2 = mn[2], b0 = mx[0], b1 = mx[1], b2 = mx[2];
    float c0 = a0, c1 = a1, c2 = a2, d0 = b0, d1 = b1, d2 = b2;
    size_t i = 0;
    for (; i + 2 <= n; i += 2) {
        const unsigned char *q = src + i * rb;
        SCAN_RAY(q, sr0, sl0, a0, a1, a2, b0, b1, b2);
        SCAN_RAY(q + rb, sr1, sl1, c0, c1, c2, d0, d1, d2);
    }
    if (i < n) SCAN_RAY(src + i * rb, sr0, sl0, a0, a1, a2, b0, b1, b2);
    mn[0] = a0 < c0 ? a0 : c0; mn[1] = a1 < c1 ? a1 : c1; mn[2] = a2 < c2 ? a2 : c2;
    mx[0] = b0 > d0 ? b0 : d0; mx[1] = b1 > d1 ? b1 : d1; mx[2] = b2 > d2 ? b2 : d2;
    *sum_r += sr0 + sr1;
    *sum_l += sl0 + sl1;
    return bad != 0;
}
#undef SCAN_RAY

static int disagrees(double header, double sum) {
    return !isnan(header) && !isnan(sum) && fabs(header - sum) > 0.005 * fmax(fabs(header), fabs(sum));
}

/* The scan's blocks go to several threads, each with its own buffer: pread's copy out of the
 * page cache costs as much as the scan, so one thread reading ahead of another still leaves
 * one core doing both halves in turn. A block's sums are kept apart and added in block order,
 * so the totals are the ones a single thread gets, bit for bit. */
#define TM25_SCAN_THREADS 4

typedef struct scan_job {
    cls_tm25_reader *r;
    uint64_t base;               /* first ray of block 0 */
    size_t nblocks, cap;
    int has_r, has_l;
    size_t ro, lo;
    atomic_size_t next_block;
    atomic_size_t first_fail;    /* the lowest failed block (nblocks: none) */
    double *part;                /* per block: radiant, luminous sums */
    size_t *fail_got;            /* per block: records read when the read came up short */
    int *fail_err;               /* per block: 0, or the read error */
    unsigned char *fail_kind;    /* per block: 0 fine, 1 short read, 2 invalid record */
} scan_job;

typedef struct scan_worker {
    scan_job *j;
    unsigned char *buf;
    float mn[3], mx[3];
    pthread_t th;
    int running;
} scan_worker;

static void scan_failed(scan_job *j, size_t b) {
    size_t cur = atomic_load(&j->first_fail);
    while (b < cur && !atomic_compare_exchange_weak(&j->first_fail, &cur, b)) {
    }
}

static void *scan_work(void *arg) {
    scan_worker *w = arg;
    scan_job *j = w->j;
    const cls_tm25_reader *r = j->r;
    for (;;) {
        size_t b = atomic_fetch_add(&j->next_block, 1);
        if (b >= j->nblocks || b > atomic_load(&j->first_fail)) break;
        uint64_t first = j->base + (uint64_t)b * j->cap;
        size_t k = r->end - first < (uint64_t)j->cap ? (size_t)(r->end - first) : j->cap;
        int err;
        size_t got = read_records(r, w->buf, first, k, &err);
        if (got != k) {
            j->fail_kind[b] = 1;
            j->fail_got[b] = got;
            j->fail_err[b] = err;
            scan_failed(j, b);
            continue;
        }
        double sr = 0, sl = 0;
        int bad = r->rec_bytes == 28 && j->has_l && !j->has_r && j->lo == 24
                      ? scan_block(w->buf, k, 28, 0, 24, 0, 1, &sr, &sl, w->mn, w->mx)
                      : scan_block(w->buf, k, r->rec_bytes, j->ro, j->lo, j->has_r, j->has_l, &sr, &sl, w->mn, w->mx);
        j->part[2 * b] = sr;
        j->part[2 * b + 1] = sl;
        if (bad) {
            j->fail_kind[b] = 2;
            scan_failed(j, b);
        }
    }
    return NULL;
}

static int scan_threads(void) {
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1 : n > TM25_SCAN_THREADS ? TM25_SCAN_THREADS : (int)n;
}

/* Scans rays [r->loaded, r->end) into the sums and extents; r's buffers are the first two
 * threads' (what they held is spent). */
static cls_status scan_blocks(cls_tm25_reader *r, int has_r, int has_l, size_t ro, size_t lo, double *sum_r,
                              double *sum_l, float mn[3], float mx[3]) {
    scan_job j = {.r = r, .base = r->loaded, .cap = r->buf_cap, .has_r = has_r, .has_l = has_l, .ro = ro, .lo = lo};
    uint64_t left = r->end - r->loaded;
    j.nblocks = (size_t)((left + j.cap - 1) / j.cap);
    atomic_init(&j.next_block, 0);
    atomic_init(&j.first_fail, j.nblocks);
    int nt = scan_threads();
    if ((size_t)nt > j.nblocks) nt = (int)j.nblocks;
    scan_worker w[TM25_SCAN_THREADS] = {{0}};
    cls_status st = CLS_OK;
    j.part = calloc(2 * j.nblocks, sizeof *j.part);
    j.fail_got = calloc(j.nblocks, sizeof *j.fail_got);
    j.fail_err = calloc(j.nblocks, sizeof *j.fail_err);
    j.fail_kind = calloc(j.nblocks, 1);
    if (!j.part || !j.fail_got || !j.fail_err || !j.fail_kind) {
        st = r->sticky = cls_error(r->ctx, CLS_ERR_NOMEM, r->path, 0, "out of memory");
        goto done;
    }
    for (int t = 0; t < nt; t++) {
        w[t].j = &j;
        for (int c = 0; c < 3; c++) w[t].mn[c] = mn[c], w[t].mx[c] = mx[c];
        w[t].buf = t == 0 ? r->buf : t == 1 ? r->pre : buf_alloc(j.cap * r->rec_bytes);
        if (!w[t].buf) { nt = t; break; } /* fewer threads */
    }
    for (int t = 1; t < nt; t++) w[t].running = pthread_create(&w[t].th, NULL, scan_work, &w[t]) == 0;
    scan_work(&w[0]); /* takes blocks until none is left, so a thread that did not start costs only time */
    for (int t = 1; t < nt; t++)
        if (w[t].running) pthread_join(w[t].th, NULL);
    size_t ff = atomic_load(&j.first_fail);
    if (ff < j.nblocks) {
        uint64_t first = j.base + (uint64_t)ff * j.cap;
        if (j.fail_kind[ff] == 1) {
            st = short_read(r, first + j.fail_got[ff], j.fail_err[ff]);
        } else {
            size_t k = r->end - first < (uint64_t)j.cap ? (size_t)(r->end - first) : j.cap;
            int err;
            size_t got = read_records(r, r->buf, first, k, &err);
            st = got != k ? short_read(r, first + got, err) : report_bad(r, r->buf, k, first);
        }
        goto done;
    }
    for (size_t b = 0; b < j.nblocks; b++) {
        *sum_r += j.part[2 * b];
        *sum_l += j.part[2 * b + 1];
    }
    for (int t = 0; t < nt; t++)
        for (int c = 0; c < 3; c++) {
            if (w[t].mn[c] < mn[c]) mn[c] = w[t].mn[c];
            if (w[t].mx[c] > mx[c]) mx[c] = w[t].mx[c];
        }
    r->loaded = r->next = r->end;
    r->buf_n = r->buf_pos = 0;
done:
    for (int t = 2; t < TM25_SCAN_THREADS; t++) free(w[t].buf);
    free(j.part);
    free(j.fail_got);
    free(j.fail_err);
    free(j.fail_kind);
    return st;
}

cls_status cls_tm25_scan(cls_tm25_reader *r, cls_tm25_summary *out) {
    if (!out) return cls_error(r->ctx, CLS_ERR_USAGE, r->path, 0, "cls_tm25_scan: NULL summary");
    memset(out, 0, sizeof *out);
    out->flux_lm = out->flux_W = NAN;
    if (r->sticky) return r->sticky;
    const int has_r = r->off_rad != SZ_ABSENT, has_l = r->off_lum != SZ_ABSENT;
    const size_t ro = has_r ? r->off_rad : 0, lo = has_l ? r->off_lum : 0;
    const uint64_t start = r->next;
    double sum_r = 0, sum_l = 0;
    float mn[3] = {FLT_MAX, FLT_MAX, FLT_MAX}, mx[3] = {-FLT_MAX, -FLT_MAX, -FLT_MAX};
    if (r->buf_pos < r->buf_n) { /* what the buffer still holds */
        size_t k = r->buf_n - r->buf_pos;
        const unsigned char *src = r->buf + r->buf_pos * r->rec_bytes;
        if (scan_block(src, k, r->rec_bytes, ro, lo, has_r, has_l, &sum_r, &sum_l, mn, mx))
            return report_bad(r, src, k, r->next);
        r->buf_pos += k;
        r->next += k;
    }
    pre_join(r); /* its block is read again by the scan */
    if (r->loaded < r->end) {
        cls_status s = scan_blocks(r, has_r, has_l, ro, lo, &sum_r, &sum_l, mn, mx);
        if (s) return s;
    }
    out->rays = r->next - start;
    out->flux_W = has_r ? sum_r : NAN;
    out->flux_lm = has_l ? sum_l : NAN;
    if (out->rays) {
        out->bbox.min = cls_v3(mn[0] * 1e-3, mn[1] * 1e-3, mn[2] * 1e-3);
        out->bbox.max = cls_v3(mx[0] * 1e-3, mx[1] * 1e-3, mx[2] * 1e-3);
    }
    if (start == 0 && r->end == r->h.rays) {
        if (disagrees(r->h.header_flux_lm, out->flux_lm))
            cls_warn(r->ctx, r->path, 0, "header total luminous flux (byte 12) is %.6g lm but the rays sum to "
                     "%.6g lm; using the rays", r->h.header_flux_lm, out->flux_lm);
        if (disagrees(r->h.header_flux_W, out->flux_W))
            cls_warn(r->ctx, r->path, 0, "header total radiant flux (byte 16) is %.6g W but the rays sum to "
                     "%.6g W; using the rays", r->h.header_flux_W, out->flux_W);
    }
    return CLS_OK;
}

/* ---------------------------------------------------------------- as a ray stream */

static cls_status tm25_read_cb(void *user, cls_ray *buf, size_t max, size_t *n) {
    return cls_tm25_read((cls_tm25_reader *)user, buf, max, n);
}
static cls_status tm25_rewind_cb(void *user) { return cls_tm25_rewind((cls_tm25_reader *)user); }

void cls_tm25_ray_source(cls_ray_source *rs, cls_tm25_reader *r, const char *name) {
    rs->read = tm25_read_cb;
    rs->rewind = tm25_rewind_cb;
    rs->user = r;
    rs->quantity = cls_tm25_quantity(r);
    rs->name = name;
}
