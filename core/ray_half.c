/* ray_half.c — every other ray of a ray source (cls_ray_source_half, cls_geom.h): the split
 * halves of the resampler's held-out validation and of `cls verify --split-half`. */
#include "cls_core.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

enum { HALF_BLOCK = 65536 }; /* rays read from the whole source at a time */

/* Every other ray of a source: those whose index has the given parity. */
typedef struct {
    cls_ray_source *in;
    int parity;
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
        for (size_t i = 0; i < m; i++)
            if ((int)((p->index + i) & 1u) == p->parity) buf[(*n)++] = p->tmp[i];
        p->index += m;
        if (*n > 0) return CLS_OK;
    }
}

static cls_status parity_rewind(void *user) {
    parity_src *p = user;
    p->index = 0;
    return p->in->rewind(p->in->user);
}

cls_status cls_ray_source_half(cls_ray_source *out, cls_ctx *ctx, cls_ray_source *in, int parity) {
    memset(out, 0, sizeof *out);
    parity_src *p = calloc(1, sizeof *p);
    if (p) p->tmp = malloc(HALF_BLOCK * sizeof(cls_ray));
    if (!p || !p->tmp) {
        free(p);
        return cls_error(ctx, CLS_ERR_NOMEM, in->name, 0, "out of memory for a half of the rays");
    }
    p->in = in;
    p->parity = parity & 1;
    *out = (cls_ray_source){parity_read, parity_rewind, p, in->quantity, in->name};
    return CLS_OK;
}

void cls_ray_source_half_free(cls_ray_source *out) {
    parity_src *p = out->user;
    if (p) free(p->tmp);
    free(p);
    memset(out, 0, sizeof *out);
}
