/* cls_reduce.h — one computation spread over several processes: how it combines its sums.
 *
 * The library never calls MPI. A caller that runs one resampling or render on several
 * processes (the cluster module under `mpirun`, docs/SCALE.md) gives each process its share
 * of the input and a cls_reduce whose `all` combines every process's values in place, on
 * every process, as MPI_Allreduce does. The computation calls it at fixed points (after each
 * pass over its share), so every process must make the same calls in the same order: the
 * functions that take a cls_reduce say what each process reads and where they combine.
 * NULL, or size 1, is one process: nothing is combined. */
#ifndef CLS_REDUCE_H
#define CLS_REDUCE_H

#include "cls_ctx.h"

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum cls_reduce_op { CLS_REDUCE_SUM = 0, CLS_REDUCE_MIN = 1, CLS_REDUCE_MAX = 2 } cls_reduce_op;
typedef enum cls_reduce_type {
    CLS_REDUCE_F64 = 0, /* double */
    CLS_REDUCE_F32 = 1, /* float */
    CLS_REDUCE_U64 = 2, /* uint64_t */
    CLS_REDUCE_U8 = 3,  /* unsigned char */
    CLS_REDUCE_I32 = 4  /* int */
} cls_reduce_type;

typedef struct cls_reduce {
    int rank, size; /* this process, and how many take part (0 <= rank < size) */
    /* v[0..n) := op over the processes of their v[0..n), on every process; CLS_OK or an error
     * kept in ctx. The caller's pointer (may be NULL for n 0). */
    cls_status (*all)(void *user, cls_ctx *ctx, void *v, size_t n, cls_reduce_type type, cls_reduce_op op);
    void *user;
} cls_reduce;

/* Whether r spreads the work (non-NULL, size > 1). */
int cls_reduce_spread(const cls_reduce *r);

/* Combines a status, then the values: every process passes its own `local` status; if any
 * process failed, the data are not combined and every process returns an error (its own, or
 * CLS_ERR_INTERNAL "process R failed" naming the first failing one), so that no process
 * waits for one that has stopped. Otherwise v is combined as by r->all and CLS_OK returned.
 * With one process: returns `local`. */
cls_status cls_reduce_all(const cls_reduce *r, cls_ctx *ctx, cls_status local, void *v, size_t n, cls_reduce_type type,
                          cls_reduce_op op);

/* Items [*first, *end) of n for process `rank` of `size`: contiguous, sizes differing by at most
 * one, in rank order. */
void cls_reduce_share(uint64_t n, int rank, int size, uint64_t *first, uint64_t *end);

#ifdef __cplusplus
}
#endif
#endif
