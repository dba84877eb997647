/* rays.c — ray synthesis (cls_generators.h): TM-25 files drawn from a lamp or any sampler,
 * and a ray stream drawn from a far-field table's luminous opening. */
#include "cls_generators.h"

#include <stdlib.h>
#include <string.h>

#define SYNTH_BLOCK 65536

cls_status cls_rays_write(cls_ctx *ctx, const char *out, const cls_tm25_write_info *info, uint64_t n, uint64_t seed,
                          cls_draw_fn draw, const void *user, void (*progress_fn)(void *user, double fraction),
                          void *progress_user) {
    cls_tm25_writer *w = NULL;
    cls_status st = cls_tm25_writer_open(&w, ctx, out, info);
    if (st) return st;
    cls_ray *buf = malloc(2 * SYNTH_BLOCK * sizeof(cls_ray));
    if (!buf) { cls_tm25_writer_abort(w); return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); }
    uint64_t nblocks = (n + SYNTH_BLOCK - 1) / SYNTH_BLOCK;
    for (uint64_t b = 0; b < nblocks && !st; b += 2) {
        size_t cnt[2] = {0, 0};
#pragma omp parallel for
        for (int j = 0; j < 2; j++) {
            uint64_t blk = b + (uint64_t)j;
            if (blk >= nblocks) continue;
            uint64_t first = blk * SYNTH_BLOCK;
            cnt[j] = (size_t)(n - first < SYNTH_BLOCK ? n - first : SYNTH_BLOCK);
            draw(user, seed, blk, first, cnt[j], n, buf + (size_t)j * SYNTH_BLOCK);
        }
        for (int j = 0; j < 2 && !st; j++)
            if (cnt[j]) st = cls_tm25_writer_write(w, buf + (size_t)j * SYNTH_BLOCK, cnt[j]);
        if (progress_fn && b % 16 == 0) progress_fn(progress_user, b + 2 >= nblocks ? 1.0 : (double)(b + 2) / nblocks);
    }
    free(buf);
    if (st) { cls_tm25_writer_abort(w); return st; }
    if (progress_fn) progress_fn(progress_user, 1.0);
    return cls_tm25_writer_finish(w);
}

/* Lamp blocks carry the lamp's whole flux (flux/cnt per ray): rescale to flux/n_total. */
static void draw_lamp(const void *user, uint64_t seed, uint64_t stream, uint64_t first, size_t cnt, uint64_t n_total,
                      cls_ray *out) {
    (void)first; /* measurements: independent rays, Poisson noise like a real ray file's */
    cls_lamp_sample_rays((const cls_lamp *)user, seed, stream, cnt, out);
    double scale = (double)cnt / (double)n_total;
    for (size_t i = 0; i < cnt; i++) out[i].flux *= scale;
}

cls_status cls_lamp_write_rays(cls_ctx *ctx, const char *out, const cls_lamp *lamp, uint64_t n, uint64_t seed,
                               void (*progress_fn)(void *user, double fraction), void *progress_user) {
    cls_tm25_write_info info = {.quantity = cls_lamp_quantity(lamp), .creation_method = 0,
                                .name = cls_lamp_name(lamp), .manufacturer = "cls synthetic lamp",
                                .creator = "cls " CLS_VERSION_STRING, .additional_info = cls_lamp_description(lamp)};
    return cls_rays_write(ctx, out, &info, n, seed, draw_lamp, lamp, progress_fn, progress_user);
}

/* ---------------------------------------------------------------- far field -> rays */

typedef struct ff_stream {
    cls_ff_sampler *sampler;
    uint64_t n, next, seed;
    uint64_t block;
} ff_stream;

static cls_status ff_read_cb(void *user, cls_ray *buf, size_t max, size_t *n) {
    ff_stream *f = user;
    size_t k = f->n - f->next < max ? (size_t)(f->n - f->next) : max;
    if (k) {
        /* draw in sub-blocks of equal size so the stream does not depend on max */
        size_t done = 0;
        while (done < k) {
            size_t m = k - done < 4096 ? k - done : 4096;
            cls_ff_sampler_draw(f->sampler, f->seed, f->block++, m, f->n, buf + done);
            done += m;
        }
    }
    f->next += k;
    *n = k;
    return CLS_OK;
}

static cls_status ff_rewind_cb(void *user) {
    ff_stream *f = user;
    f->next = 0;
    f->block = 0;
    return CLS_OK;
}

cls_status cls_ff_ray_source(cls_ray_source *rs, cls_ctx *ctx, const cls_farfield *ff, uint64_t n, uint64_t seed) {
    memset(rs, 0, sizeof *rs);
    ff_stream *f = calloc(1, sizeof *f);
    if (!f) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    cls_status st = cls_ff_sampler_create(&f->sampler, ctx, ff);
    if (st) { free(f); return st; }
    f->n = n;
    f->seed = seed;
    rs->read = ff_read_cb;
    rs->rewind = ff_rewind_cb;
    rs->user = f;
    rs->quantity = CLS_LUMINANCE;
    rs->name = ff->source;
    return CLS_OK;
}

void cls_ff_ray_source_free(cls_ray_source *rs) {
    ff_stream *f = rs->user;
    if (!f) return;
    cls_ff_sampler_free(f->sampler);
    free(f);
    rs->user = NULL;
}
