/* A cls_ray_source of a synthetic lamp's rays for tests: `n` rays drawn in blocks of
 * LAMPRAYS_BLOCK, block k from stream k of `seed`, each block carrying the lamp's whole flux
 * and so scaled by its share; rewind() replays the same rays. */
#ifndef CLS_TEST_LAMPRAYS_H
#define CLS_TEST_LAMPRAYS_H
#include "cls_core.h"
#include "cls_resample.h"
#include "cls_generators.h"

#define LAMPRAYS_BLOCK 65536
typedef struct lamp_rays { const cls_lamp *lamp; size_t n, done; uint64_t blk, seed; } lamp_rays;

static inline cls_status lamp_rays_read(void *u, cls_ray *b, size_t max, size_t *n) {
    lamp_rays *r = u;
    size_t k = r->n - r->done;
    if (k > max) k = max;
    if (k > LAMPRAYS_BLOCK) k = LAMPRAYS_BLOCK;
    *n = k;
    if (!k) return CLS_OK;
    cls_lamp_sample_rays(r->lamp, r->seed, r->blk, k, b);
    for (size_t i = 0; i < k; i++) b[i].flux *= (double)k / (double)r->n;
    r->blk++;
    r->done += k;
    return CLS_OK;
}
static inline cls_status lamp_rays_rewind(void *u) {
    lamp_rays *r = u;
    r->done = 0;
    r->blk = 0;
    return CLS_OK;
}
#endif
