/* cluster_one.c — cls_cluster.h without MPI: always one process. */
#include "cls_cluster.h"

#include <stdlib.h>

struct cls_cluster { int unused; };

cls_status cls_cluster_join(cls_cluster **out, cls_ctx *ctx, int *argc, char ***argv) {
    (void)argc;
    (void)argv;
    *out = NULL;
    const char *n = getenv("OMPI_COMM_WORLD_SIZE");
    if (!n) n = getenv("PMI_SIZE");
    if (n && atoi(n) > 1)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0,
                         "started as one of %d processes (mpirun), but this cls was built without MPI: each would do "
                         "the whole job and write the same file — build with -DCLS_MPI=ON (docs/SCALE.md)", atoi(n));
    *out = calloc(1, sizeof **out);
    if (!*out) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    return CLS_OK;
}

int cls_cluster_rank(const cls_cluster *c) { (void)c; return 0; }
int cls_cluster_size(const cls_cluster *c) { (void)c; return 1; }
const cls_reduce *cls_cluster_reduce(const cls_cluster *c) { (void)c; return NULL; }
double cls_cluster_seconds(const cls_cluster *c) { (void)c; return 0.0; }

cls_status cls_cluster_gather_u64(const cls_cluster *c, cls_ctx *ctx, uint64_t v, uint64_t *out) {
    (void)c;
    (void)ctx;
    out[0] = v;
    return CLS_OK;
}

void cls_cluster_leave(cls_cluster *c, int rc) {
    (void)rc;
    free(c);
}
