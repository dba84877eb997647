/* view.c — writes the self-contained viewer page (docs/VIEW.md).
 *
 * The page is view/page.html (embedded at build time as cls_view_page) with three markers
 * replaced: the title (HTML-escaped), a JSON description of the source (geometry, grid, scales,
 * offsets into the payload) and the payload: one binary buffer of 4-byte-aligned sections —
 * per slab the uv indices of its nonzero st tiles (uint32) and the tiles as half floats, the
 * far field as half floats, or the rays as float32 — gzip-compressed (zlib) and base64-encoded
 * into a <script> element. Half floats carry 11 significant bits over 2^-24..65504, so every
 * table is divided by a scale (its maximum / 32768) that the description states. */
#include "cls_view.h"

#include <Imath/half.h>
#include <json-c/json.h>
#include <zlib.h>

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

extern const unsigned char cls_view_page[];
extern const size_t cls_view_page_size;

#define VIEW_TILE_BYTES_DEFAULT ((size_t)64 << 20)
#define VIEW_RAYS_DEFAULT 1000000u
/* The point source's table: phi (atan2(y, x)) at the centres of VIEW_NPHI cells of 360 deg,
 * theta (from +z) at VIEW_NTHETA nodes from 0 to 180 deg. */
#define VIEW_NPHI 360
#define VIEW_NTHETA 361

/* ---------------------------------------------------------------- payload buffer */

typedef struct buf {
    unsigned char *p;
    size_t n, cap;
    int oom;
} buf;

static size_t buf_reserve(buf *b, size_t bytes) {
    size_t off = (b->n + 3) & ~(size_t)3;
    if (b->oom) return (size_t)-1;
    if (off + bytes > b->cap) {
        size_t cap = b->cap ? b->cap : 1 << 20;
        while (cap < off + bytes) cap *= 2;
        unsigned char *q = realloc(b->p, cap);
        if (!q) { b->oom = 1; return (size_t)-1; }
        b->p = q;
        b->cap = cap;
    }
    memset(b->p + b->n, 0, off + bytes - b->n);
    b->n = off + bytes;
    return off;
}

static uint16_t to_half(double v) { return imath_float_to_half((float)v); }

/* ---------------------------------------------------------------- gzip + base64 out */

typedef struct b64out {
    FILE *f;
    unsigned char carry[3];
    int ncarry;
    int err;
} b64out;

static const char B64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

static void b64_put(b64out *o, const unsigned char *p, size_t n) {
    char line[4096 + 4];
    size_t k = 0;
    while (n > 0) {
        while (o->ncarry < 3 && n > 0) { o->carry[o->ncarry++] = *p++; n--; }
        if (o->ncarry < 3) break;
        unsigned v = (unsigned)o->carry[0] << 16 | (unsigned)o->carry[1] << 8 | o->carry[2];
        line[k++] = B64[v >> 18 & 63];
        line[k++] = B64[v >> 12 & 63];
        line[k++] = B64[v >> 6 & 63];
        line[k++] = B64[v & 63];
        o->ncarry = 0;
        if (k >= 4096) {
            if (fwrite(line, 1, k, o->f) != k) o->err = 1;
            k = 0;
        }
    }
    if (k && fwrite(line, 1, k, o->f) != k) o->err = 1;
}

static void b64_end(b64out *o) {
    if (!o->ncarry) return;
    unsigned char c[3] = {o->carry[0], o->ncarry > 1 ? o->carry[1] : 0, 0};
    unsigned v = (unsigned)c[0] << 16 | (unsigned)c[1] << 8 | c[2];
    char q[4] = {B64[v >> 18 & 63], B64[v >> 12 & 63], o->ncarry > 1 ? B64[v >> 6 & 63] : '=', '='};
    if (fwrite(q, 1, 4, o->f) != 4) o->err = 1;
    o->ncarry = 0;
}

/* gzip (RFC 1952, zlib's deflate with windowBits 15 + 16) of data into the base64 stream;
 * returns the compressed size, or (uint64_t)-1 when zlib fails. */
static uint64_t gzip_b64(b64out *o, const unsigned char *data, size_t n, int level) {
    z_stream z;
    memset(&z, 0, sizeof z);
    if (deflateInit2(&z, level, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) return (uint64_t)-1;
    unsigned char out[1 << 16];
    uint64_t total = 0;
    size_t pos = 0;
    int flush, ret;
    do {
        size_t chunk = n - pos > (1u << 20) ? (1u << 20) : n - pos;
        z.next_in = (unsigned char *)(data + pos);
        z.avail_in = (uInt)chunk;
        pos += chunk;
        flush = pos == n ? Z_FINISH : Z_NO_FLUSH;
        do {
            z.next_out = out;
            z.avail_out = sizeof out;
            ret = deflate(&z, flush);
            if (ret == Z_STREAM_ERROR) { deflateEnd(&z); return (uint64_t)-1; }
            size_t have = sizeof out - z.avail_out;
            b64_put(o, out, have);
            total += have;
        } while (z.avail_out == 0);
    } while (flush != Z_FINISH);
    deflateEnd(&z);
    b64_end(o);
    return ret == Z_STREAM_END ? total : (uint64_t)-1;
}

/* ---------------------------------------------------------------- sections */

static json_object *jnum(double v) { return isfinite(v) ? json_object_new_double(v) : NULL; }

static json_object *jvec(cls_vec3 v) {
    json_object *a = json_object_new_array();
    json_object_array_add(a, jnum(v.x));
    json_object_array_add(a, jnum(v.y));
    json_object_array_add(a, jnum(v.z));
    return a;
}

/* The point source's intensity table I(phi_i, theta_j) in cd (or W/sr): half floats over
 * I / scale, row theta_j; the JSON entry "ff". */
static cls_status add_farfield(cls_ctx *ctx, buf *b, json_object *meta, const cls_lightfield *lf, const cls_farfield *ff,
                               cls_vec3 origin, const char *what) {
    size_t n = (size_t)VIEW_NPHI * VIEW_NTHETA;
    double *I = malloc(n * sizeof *I);
    if (!I) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "view: no memory for the far-field table");
#pragma omp parallel for schedule(dynamic, 4)
    for (int j = 0; j < VIEW_NTHETA; j++) {
        double th = CLS_PI * j / (VIEW_NTHETA - 1);
        for (int i = 0; i < VIEW_NPHI; i++) {
            double ph = 2 * CLS_PI * (i + 0.5) / VIEW_NPHI;
            cls_vec3 w = cls_v3(sin(th) * cos(ph), sin(th) * sin(ph), cos(th));
            double v = lf ? cls_lf_intensity(lf, w, 2) : cls_farfield_intensity(ff, w);
            I[(size_t)j * VIEW_NPHI + i] = isfinite(v) && v > 0 ? v : 0;
        }
    }
    double mx = 0;
    for (size_t i = 0; i < n; i++) if (I[i] > mx) mx = I[i];
    double scale = mx > 0 ? mx / 32768.0 : 1.0;
    size_t off = buf_reserve(b, n * 2);
    if (off == (size_t)-1) { free(I); return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "view: no memory for the page's data"); }
    uint16_t *h = (uint16_t *)(b->p + off);
    for (size_t i = 0; i < n; i++) h[i] = to_half(I[i] / scale);
    free(I);
    json_object *o = json_object_new_object();
    json_object_object_add(o, "nphi", json_object_new_int(VIEW_NPHI));
    json_object_object_add(o, "ntheta", json_object_new_int(VIEW_NTHETA));
    json_object_object_add(o, "scale", jnum(scale));
    json_object_object_add(o, "max", jnum(mx));
    json_object_object_add(o, "off", json_object_new_int64((int64_t)off));
    json_object_object_add(o, "origin_m", jvec(origin));
    json_object_object_add(o, "what", json_object_new_string(what));
    json_object_object_add(meta, "ff", o);
    return CLS_OK;
}

/* The light field with its uv grid decimated by f per axis: each new node's st image is the
 * etendue-weighted mean of the old nodes it covers (old node iu -> new node iu * nu' / nu), so
 * that sum L G, the flux, is unchanged. */
static cls_status decimate(cls_ctx *ctx, const cls_lightfield *lf, int f, cls_lightfield **out) {
    cls_lf_params p;
    memset(&p, 0, sizeof p);
    p.nu = (lf->nu + f - 1) / f;
    p.nv = (lf->nv + f - 1) / f;
    p.ns = lf->ns;
    p.nt = lf->nt;
    p.box = lf->box;
    p.h = lf->slab[0].h;
    p.quantity = lf->quantity;
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &lf->slab[k];
        p.st_tan[k][0] = (sl->s0 - sl->u0) / sl->h;
        p.st_tan[k][1] = (sl->s1 - sl->u1) / sl->h;
        p.st_tan[k][2] = (sl->t0 - sl->v0) / sl->h;
        p.st_tan[k][3] = (sl->t1 - sl->v1) / sl->h;
    }
    cls_lightfield *r = NULL;
    cls_status st = cls_lf_create(&r, ctx, &p);
    if (st) return st;
    for (int k = 0; k < CLS_SLABS; k++) r->slab[k] = lf->slab[k]; /* the same windows exactly */
    cls_etendue *G0 = NULL, *G1 = NULL;
    st = cls_lf_etendue_table(&G0, ctx, lf);
    if (!st) st = cls_lf_etendue_table(&G1, ctx, r);
    double *acc = NULL;
    size_t cells1 = cls_lf_slab_cells(r);
    if (!st && !(acc = calloc(cells1, sizeof *acc))) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "view: no memory to decimate the grid");
    for (int k = 0; !st && k < CLS_SLABS; k++) {
        memset(acc, 0, cells1 * sizeof *acc);
        for (int iv = 0; iv < lf->nv; iv++)
            for (int iu = 0; iu < lf->nu; iu++) {
                int ju = iu * r->nu / lf->nu, jv = iv * r->nv / lf->nv;
                for (int it = 0; it < lf->nt; it++)
                    for (int is = 0; is < lf->ns; is++) {
                        size_t i0 = cls_lf_index(lf, iu, iv, is, it);
                        acc[cls_lf_index(r, ju, jv, is, it)] += (double)lf->L[k][i0] * G0->G[k][i0];
                    }
            }
        for (size_t i = 0; i < cells1; i++) r->L[k][i] = G1->G[k][i] > 0 ? (float)(acc[i] / G1->G[k][i]) : 0.0f;
    }
    free(acc);
    cls_etendue_free(G0);
    cls_etendue_free(G1);
    if (st) { cls_lf_free(r); return st; }
    r->flux = lf->flux;
    *out = r;
    return CLS_OK;
}

/* Whether an st tile (n values) holds any light. */
static int tile_lit(const float *L, size_t n) {
    for (size_t i = 0; i < n; i++) if (L[i] > 0) return 1;
    return 0;
}

/* The light field's nonzero st tiles per slab; the JSON entry "lf". */
static cls_status add_lightfield(cls_ctx *ctx, buf *b, json_object *meta, const cls_lightfield *lf0, const cls_view_opts *o,
                                 cls_view_report *rep) {
    size_t tile = (size_t)lf0->ns * lf0->nt;
    uint64_t nonzero = 0;
    for (int k = 0; k < CLS_SLABS; k++)
        for (size_t u = 0; u < (size_t)lf0->nu * lf0->nv; u++) nonzero += tile_lit(lf0->L[k] + u * tile, tile);
    /* decimation: the smallest power of two that brings the tiles under the budget */
    int f = 1;
    while ((double)nonzero * tile * 2 / ((double)f * f) > (double)o->max_tile_bytes && f < lf0->nu && f < lf0->nv) f *= 2;
    const cls_lightfield *lf = lf0;
    cls_lightfield *red = NULL;
    if (f > 1) {
        cls_status st = decimate(ctx, lf0, f, &red);
        if (st) return st;
        lf = red;
    }
    double Lmax = 0;
    for (int k = 0; k < CLS_SLABS; k++)
        for (size_t i = 0; i < cls_lf_slab_cells(lf); i++) if (lf->L[k][i] > Lmax) Lmax = lf->L[k][i];
    double scale = Lmax > 0 ? Lmax / 32768.0 : 1.0;
    json_object *jl = json_object_new_object(), *slabs = json_object_new_array();
    json_object_object_add(jl, "nu", json_object_new_int(lf->nu));
    json_object_object_add(jl, "nv", json_object_new_int(lf->nv));
    json_object_object_add(jl, "ns", json_object_new_int(lf->ns));
    json_object_object_add(jl, "nt", json_object_new_int(lf->nt));
    json_object_object_add(jl, "nu_file", json_object_new_int(lf0->nu));
    json_object_object_add(jl, "nv_file", json_object_new_int(lf0->nv));
    json_object_object_add(jl, "decimation", json_object_new_int(f));
    json_object_object_add(jl, "scale", jnum(scale));
    json_object_object_add(jl, "max", jnum(Lmax));
    json_object_object_add(jl, "slabs", slabs);
    json_object_object_add(meta, "lf", jl);
    uint64_t sent = 0;
    cls_status st = CLS_OK;
    for (int k = 0; k < CLS_SLABS && !st; k++) {
        const cls_slab *sl = &lf->slab[k];
        size_t nuv = (size_t)lf->nu * lf->nv, n = 0;
        for (size_t u = 0; u < nuv; u++) n += tile_lit(lf->L[k] + u * tile, tile);
        size_t ioff = buf_reserve(b, n * 4), doff = buf_reserve(b, n * tile * 2);
        if (ioff == (size_t)-1 || doff == (size_t)-1) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "view: no memory for the page's data"); break; }
        uint32_t *idx = (uint32_t *)(b->p + ioff);
        uint16_t *h = (uint16_t *)(b->p + doff);
        size_t m = 0;
        for (size_t u = 0; u < nuv; u++) {
            const float *L = lf->L[k] + u * tile;
            if (!tile_lit(L, tile)) continue;
            idx[m] = (uint32_t)u;
            for (size_t i = 0; i < tile; i++) h[m * tile + i] = to_half(L[i] > 0 ? L[i] / scale : 0.0);
            m++;
        }
        sent += n;
        json_object *js = json_object_new_object();
        json_object_object_add(js, "face", json_object_new_string(cls_face_name(k)));
        json_object_object_add(js, "axis", json_object_new_int(sl->axis));
        json_object_object_add(js, "sign", json_object_new_int(sl->sign));
        json_object_object_add(js, "w", jnum(sl->w));
        json_object_object_add(js, "h", jnum(sl->h));
        json_object *win = json_object_new_array();
        const double wv[8] = {sl->u0, sl->u1, sl->v0, sl->v1, sl->s0, sl->s1, sl->t0, sl->t1};
        for (int i = 0; i < 8; i++) json_object_array_add(win, jnum(wv[i]));
        json_object_object_add(js, "uvst", win);
        json_object_object_add(js, "tiles", json_object_new_int64((int64_t)n));
        json_object_object_add(js, "index_off", json_object_new_int64((int64_t)ioff));
        json_object_object_add(js, "data_off", json_object_new_int64((int64_t)doff));
        json_object_array_add(slabs, js);
    }
    if (!st && rep) {
        rep->decimation = f;
        rep->nu = lf->nu;
        rep->nv = lf->nv;
        rep->ns = lf->ns;
        rep->nt = lf->nt;
        rep->tiles = sent;
        rep->tiles_total = (uint64_t)CLS_SLABS * lf0->nu * lf0->nv;
        double fl = NAN;
        if (f > 1 && cls_lf_total_flux(&fl, ctx, lf) != CLS_OK) fl = NAN; /* only the report's figure */
        rep->flux_sent = f > 1 ? fl : lf0->flux;
    }
    if (!st) st = add_farfield(ctx, b, meta, lf, NULL, cls_v3_scale(cls_v3_add(lf0->box.min, lf0->box.max), 0.5),
                               "the canned source's own far field, at the centre of its box");
    cls_lf_free(red);
    return st;
}

/* The rays (every k-th when there are more than max_rays), float32 x y z dx dy dz flux. */
static cls_status add_rays(cls_ctx *ctx, buf *b, json_object *meta, cls_ray_source *rs, uint64_t n_file, const cls_view_opts *o,
                           cls_view_report *rep) {
    uint64_t k = n_file > o->max_rays ? (n_file + o->max_rays - 1) / o->max_rays : 1;
    uint64_t cap = n_file / k + 2;
    size_t off = buf_reserve(b, (size_t)cap * 28);
    if (off == (size_t)-1) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "view: no memory for %llu rays", (unsigned long long)cap);
    cls_status st = rs->rewind ? rs->rewind(rs->user) : CLS_OK;
    cls_ray chunk[4096];
    uint64_t index = 0, m = 0;
    double flux_all = 0, flux_kept = 0;
    while (!st) {
        size_t n = 0;
        st = rs->read(rs->user, chunk, 4096, &n);
        if (st || n == 0) break;
        for (size_t i = 0; i < n; i++, index++) {
            const cls_ray *r = &chunk[i];
            if (!isfinite(r->flux)) continue;
            flux_all += r->flux;
            if (index % k || m >= cap) continue;
            float *v = (float *)(b->p + off) + m * 7;
            v[0] = (float)r->p.x; v[1] = (float)r->p.y; v[2] = (float)r->p.z;
            v[3] = (float)r->d.x; v[4] = (float)r->d.y; v[5] = (float)r->d.z;
            v[6] = (float)r->flux;
            flux_kept += r->flux;
            m++;
        }
    }
    if (st) return st;
    b->n = off + (size_t)m * 28;
    double fscale = flux_kept > 0 ? flux_all / flux_kept : 1.0;
    json_object *jr = json_object_new_object();
    json_object_object_add(jr, "n", json_object_new_int64((int64_t)m));
    json_object_object_add(jr, "n_file", json_object_new_int64((int64_t)index));
    json_object_object_add(jr, "every", json_object_new_int64((int64_t)k));
    json_object_object_add(jr, "flux_scale", jnum(fscale));
    json_object_object_add(jr, "off", json_object_new_int64((int64_t)off));
    json_object_object_add(meta, "rays", jr);
    if (rep) {
        rep->rays = m;
        rep->rays_total = index;
        rep->flux = flux_all;
        rep->flux_sent = flux_all;
    }
    return CLS_OK;
}

/* ---------------------------------------------------------------- the page */

static void put_escaped(FILE *f, const char *s) {
    for (; *s; s++) {
        switch (*s) {
        case '<': fputs("&lt;", f); break;
        case '>': fputs("&gt;", f); break;
        case '&': fputs("&amp;", f); break;
        case '"': fputs("&quot;", f); break;
        default: fputc(*s, f);
        }
    }
}

/* The markers view/page.html holds: the title (any number of times), the description, the payload. */
static const char *const MARKERS[] = {"@CLS_TITLE@", "@CLS_META@", "@CLS_DATA@"};

cls_status cls_view_write(cls_ctx *ctx, const char *path, const cls_view_source *src, const cls_view_opts *opts,
                          cls_view_report *rep) {
    cls_view_opts o = {0};
    if (opts) o = *opts;
    if (!o.max_tile_bytes) o.max_tile_bytes = VIEW_TILE_BYTES_DEFAULT;
    if (!o.max_rays) o.max_rays = VIEW_RAYS_DEFAULT;
    if (o.compression < 1 || o.compression > 9) o.compression = 6;
    int nsrc = !!src->lf + !!src->ff + !!src->rays;
    if (nsrc != 1) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "view: give exactly one of a light field, a far field or rays");
    cls_view_report r;
    memset(&r, 0, sizeof r);
    r.decimation = 1;
    r.flux = NAN;
    r.flux_sent = NAN;

    /* the template must hold each marker (the title may appear more than once) */
    const char *page = (const char *)cls_view_page;
    for (int i = 0; i < 3; i++) {
        size_t ml = strlen(MARKERS[i]), count = 0;
        for (size_t j = 0; j + ml <= cls_view_page_size; j++) count += !memcmp(page + j, MARKERS[i], ml);
        if (count == 0 || (i > 0 && count != 1))
            return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "view: the page template holds %s %zu times (a build error)", MARKERS[i], count);
    }

    json_object *meta = json_object_new_object();
    buf b = {0};
    cls_status st = CLS_OK;
    const char *kind = src->lf ? "lightfield" : src->ff ? "farfield" : "rays";
    json_object_object_add(meta, "cls_view", json_object_new_int(1));
    json_object_object_add(meta, "kind", json_object_new_string(kind));
    json_object_object_add(meta, "name", json_object_new_string(src->name ? src->name : ""));
    json_object_object_add(meta, "quantity", json_object_new_string(src->quantity == CLS_RADIANCE ? "radiometric" : "photometric"));
    json_object_object_add(meta, "box_min_m", jvec(src->box.min));
    json_object_object_add(meta, "box_max_m", jvec(src->box.max));
    json_object_object_add(meta, "tool_version", json_object_new_string(CLS_VERSION_STRING));
    if (src->lf) {
        r.flux = src->lf->flux;
        st = add_lightfield(ctx, &b, meta, src->lf, &o, &r);
    } else if (src->ff) {
        r.flux = cls_farfield_flux(src->ff);
        r.flux_sent = r.flux;
        st = add_farfield(ctx, &b, meta, NULL, src->ff, cls_v3(0, 0, 0), "the far-field file, a point source at the origin");
    } else {
        st = add_rays(ctx, &b, meta, src->rays, src->n_rays, &o, &r);
    }
    if (!st && b.oom) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "view: no memory for the page's data");
    json_object_object_add(meta, "flux", jnum(r.flux));
    json_object_object_add(meta, "flux_sent", jnum(r.flux_sent));
    json_object_object_add(meta, "data_bytes", json_object_new_int64((int64_t)b.n));

    cls_out out;
    FILE *f = NULL;
    if (!st) st = cls_out_open(&out, ctx, path, CLS_OUT_SYNC);
    if (!st && !(f = cls_out_stream(&out))) {
        st = cls_output_error(ctx, path, errno, "cannot write");
        cls_out_abort(&out);
    }
    if (!st) {
        const char *title = src->name && *src->name ? src->name : "canned light source";
        uint64_t packed = 0;
        b64out bo = {f, {0}, 0, 0};
        /* copy the template, writing each marker's content where it stands */
        size_t from = 0;
        for (size_t j = 0; j < cls_view_page_size; j++) {
            int m = -1;
            if (page[j] == '@')
                for (int i = 0; i < 3; i++)
                    if (j + strlen(MARKERS[i]) <= cls_view_page_size && !memcmp(page + j, MARKERS[i], strlen(MARKERS[i]))) m = i;
            if (m < 0) continue;
            fwrite(page + from, 1, j - from, f);
            if (m == 0) put_escaped(f, title);
            /* JSON inside <script>: json-c escapes '/', so "</script" cannot occur */
            else if (m == 1) fputs(json_object_to_json_string_ext(meta, JSON_C_TO_STRING_PLAIN), f);
            else packed = gzip_b64(&bo, b.p ? b.p : (const unsigned char *)"", b.n, o.compression);
            j += strlen(MARKERS[m]) - 1;
            from = j + 1;
        }
        fwrite(page + from, 1, cls_view_page_size - from, f);
        long size = ftell(f);
        int werr = ferror(f) || bo.err;
        int cerr = fclose(f);
        if (packed == (uint64_t)-1) {
            cls_out_abort(&out);
            st = cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "view: zlib failed to compress the page's data");
        } else if (werr || cerr) {
            int e = errno;
            cls_out_abort(&out);
            st = cls_output_error(ctx, path, e, "cannot write");
        } else {
            st = cls_out_commit(&out, ctx);
            r.packed_bytes = packed;
            r.html_bytes = size > 0 ? (uint64_t)size : 0;
        }
    }
    r.data_bytes = b.n;
    free(b.p);
    json_object_put(meta);
    if (!st && rep) *rep = r;
    return st;
}
