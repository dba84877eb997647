/* reduce.c — cls_reduce_all and the shares of a spread computation (cls_reduce.h). */
#include "cls_core.h"

#include <stdint.h>

int cls_reduce_spread(const cls_reduce *r) { return r && r->all && r->size > 1; }

cls_status cls_reduce_all(const cls_reduce *r, cls_ctx *ctx, cls_status local, void *v, size_t n, cls_reduce_type type,
                          cls_reduce_op op) {
    if (!cls_reduce_spread(r)) return local;
    /* the first failing process: its rank, or size when none failed */
    int first = local != CLS_OK ? r->rank : r->size;
    cls_status st = r->all(r->user, ctx, &first, 1, CLS_REDUCE_I32, CLS_REDUCE_MIN);
    if (st) return st;
    if (local != CLS_OK) return local;
    if (first < r->size)
        return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "process %d of %d failed (its message is on its standard error)",
                         first, r->size);
    if (n == 0) return CLS_OK;
    return r->all(r->user, ctx, v, n, type, op);
}

void cls_reduce_share(uint64_t n, int rank, int size, uint64_t *first, uint64_t *end) {
    if (size < 1) size = 1;
    if (rank < 0) rank = 0;
    if (rank >= size) rank = size - 1;
    uint64_t q = n / (uint64_t)size, rem = n % (uint64_t)size, r = (uint64_t)rank;
    *first = r * q + (r < rem ? r : rem);
    *end = *first + q + (r < rem ? 1 : 0);
}
