/* ray_half.c — every other ray of a ray source (cls_ray_source_half, cls_geom.h): the split
 * halves of the resampler's held-out validation and of `cls verify --split-half`; and every
 * period-th ray (cls_ray_source_every), the validation's share of a large file. */
#include "cls_core.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

enum { HALF_BLOCK = 65536 }; /* rays read from the whole source at a time */

/* Every period-th ray of a source: those whose index is `phase` modulo `period`. */
typedef struct {
    cls_ray_source *in;
    uint64_t period, phase;
    uint64_t index;
    cls_ray *tmp;
} parity_src;

static cls_status parity_read(void *user, cls_ray *buf, size_t max, size_t *n) {
    parity_src *p = user;
    *n = 0;
    if (max > HALF_BLOCK) max = HALF_BLOCK;
    for (;;) {
        size_t m = 0;
        cls_status st = p->in->read(p->in->user, p->tmp, max, &m);
        if (st) return st;
        if (m == 0) return CLS_OK;
        uint64_t k = p->index % p->period; /* the index modulo the period, kept by counting */
        for (size_t i = 0; i < m; i++) {
            if (k == p->phase) buf[(*n)++] = p->tmp[i];
            if (++k == p->period) k = 0;
        }
        p->index += m;
        if (*n > 0) return CLS_OK;
    }
}

static cls_status parity_rewind(void *user) {
    parity_src *p = user;
    p->index = p->in->first_index;
    return p->in->rewind(p->in->user);
}

cls_status cls_ray_source_every(cls_ray_source *out, cls_ctx *ctx, cls_ray_source *in, uint64_t period, uint64_t phase) {
    memset(out, 0, sizeof *out);
    if (period < 1 || phase >= period)
        return cls_error(ctx, CLS_ERR_USAGE, in->name, 0, "cls_ray_source_every: phase %llu of period %llu",
                         (unsigned long long)phase, (unsigned long long)period);
    parity_src *p = calloc(1, sizeof *p);
    if (p) p->tmp = malloc(HALF_BLOCK * sizeof(cls_ray));
    if (!p || !p->tmp) {
        free(p);
        return cls_error(ctx, CLS_ERR_NOMEM, in->name, 0, "out of memory for a share of the rays");
    }
    p->in = in;
    p->period = period;
    p->phase = phase;
    p->index = in->first_index;
    /* the rays of index = phase (mod period) below in->first_index */
    uint64_t before = in->first_index / period + (in->first_index % period > phase ? 1 : 0);
    *out = (cls_ray_source){parity_read, parity_rewind, p, in->quantity, in->name, before};
    return CLS_OK;
}

cls_status cls_ray_source_half(cls_ray_source *out, cls_ctx *ctx, cls_ray_source *in, int parity) {
    return cls_ray_source_every(out, ctx, in, 2, (uint64_t)(parity & 1));
}

void cls_ray_source_half_free(cls_ray_source *out) {
    parity_src *p = out->user;
    if (p) free(p->tmp);
    free(p);
    memset(out, 0, sizeof *out);
}
