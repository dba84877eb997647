/* cluster_mpi.c — cls_cluster.h on MPI (built with -DCLS_MPI=ON; docs/SCALE.md). Every
 * combination is an MPI_Allreduce in place on MPI_COMM_WORLD, in pieces of at most 2^27
 * elements (MPI counts are int). Only the calling thread uses MPI (MPI_THREAD_FUNNELED):
 * the OpenMP threads inside a process never do. */
#include "cls_cluster.h"

#include <mpi.h>
#include <stdlib.h>
#include <time.h>

#define PIECE ((size_t)1 << 27)

struct cls_cluster {
    int rank, size, joined; /* joined: MPI_Init was called (a launcher started us) */
    double seconds;         /* spent in the combinations (MPI_Wtime) */
    MPI_Comm leave_comm;    /* a duplicate of MPI_COMM_WORLD for cls_cluster_leave's barrier,
                               which so never meets another process's pending collective */
    cls_reduce red;
};

static cls_status mpi_error(cls_ctx *ctx, const char *what, int rc) {
    char msg[MPI_MAX_ERROR_STRING];
    int len = 0;
    if (MPI_Error_string(rc, msg, &len) != MPI_SUCCESS) len = 0;
    msg[len < MPI_MAX_ERROR_STRING ? len : MPI_MAX_ERROR_STRING - 1] = 0;
    return cls_error(ctx, CLS_ERR_INTERNAL, NULL, 0, "%s failed: %s", what, len ? msg : "(no message)");
}

static cls_status mpi_all(void *user, cls_ctx *ctx, void *v, size_t n, cls_reduce_type type, cls_reduce_op op) {
    cls_cluster *c = user;
    double t0 = MPI_Wtime();
    MPI_Datatype dt;
    size_t esz;
    switch (type) {
    case CLS_REDUCE_F64: dt = MPI_DOUBLE; esz = sizeof(double); break;
    case CLS_REDUCE_F32: dt = MPI_FLOAT; esz = sizeof(float); break;
    case CLS_REDUCE_U64: dt = MPI_UINT64_T; esz = sizeof(uint64_t); break;
    case CLS_REDUCE_U8: dt = MPI_UNSIGNED_CHAR; esz = 1; break;
    case CLS_REDUCE_I32: dt = MPI_INT; esz = sizeof(int); break;
    default: return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cluster: unknown reduce type %d", (int)type);
    }
    MPI_Op mop = op == CLS_REDUCE_MIN ? MPI_MIN : op == CLS_REDUCE_MAX ? MPI_MAX : MPI_SUM;
    for (size_t off = 0; off < n; off += PIECE) {
        size_t m = n - off < PIECE ? n - off : PIECE;
        int rc = MPI_Allreduce(MPI_IN_PLACE, (char *)v + off * esz, (int)m, dt, mop, MPI_COMM_WORLD);
        if (rc != MPI_SUCCESS) return mpi_error(ctx, "MPI_Allreduce", rc);
    }
    c->seconds += MPI_Wtime() - t0;
    return CLS_OK;
}

double cls_cluster_seconds(const cls_cluster *c) { return c ? c->seconds : 0.0; }

cls_status cls_cluster_join(cls_cluster **out, cls_ctx *ctx, int *argc, char ***argv) {
    *out = calloc(1, sizeof **out);
    if (!*out) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    cls_cluster *c = *out;
    c->size = 1;
    /* MPI_Init only under a launcher: a singleton start of Open MPI forks its runtime, slow
     * and refused in some sandboxes, for nothing when there is one process */
    if (!getenv("OMPI_COMM_WORLD_SIZE") && !getenv("PMI_SIZE") && !getenv("PMIX_RANK")) return CLS_OK;
    int provided = 0;
    int rc = MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
    if (rc != MPI_SUCCESS) return mpi_error(ctx, "MPI_Init_thread", rc);
    c->joined = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &c->rank);
    MPI_Comm_size(MPI_COMM_WORLD, &c->size);
    if ((rc = MPI_Comm_dup(MPI_COMM_WORLD, &c->leave_comm)) != MPI_SUCCESS) return mpi_error(ctx, "MPI_Comm_dup", rc);
    c->red.rank = c->rank;
    c->red.size = c->size;
    c->red.all = mpi_all;
    c->red.user = c;
    return CLS_OK;
}

int cls_cluster_rank(const cls_cluster *c) { return c ? c->rank : 0; }
int cls_cluster_size(const cls_cluster *c) { return c ? c->size : 1; }
const cls_reduce *cls_cluster_reduce(const cls_cluster *c) { return c && c->size > 1 ? &c->red : NULL; }

cls_status cls_cluster_gather_u64(const cls_cluster *c, cls_ctx *ctx, uint64_t v, uint64_t *out) {
    if (!c || c->size <= 1) {
        out[0] = v;
        return CLS_OK;
    }
    int rc = MPI_Allgather(&v, 1, MPI_UINT64_T, out, 1, MPI_UINT64_T, MPI_COMM_WORLD);
    return rc == MPI_SUCCESS ? CLS_OK : mpi_error(ctx, "MPI_Allgather", rc);
}

/* Every process meets at a barrier before MPI_Finalize. One that failed waits there at most
 * LEAVE_WAIT_S for the others: when they all failed too (an error every process saw, or one
 * that cls_reduce_all passed on), the run ends cleanly with the error; when one is still
 * computing, it would wait forever in the next combination, so the run is aborted. */
#define LEAVE_WAIT_S 10.0
void cls_cluster_leave(cls_cluster *c, int rc) {
    if (c && c->joined) {
        MPI_Request req;
        int done = 0;
        if (MPI_Ibarrier(c->leave_comm, &req) != MPI_SUCCESS) done = -1;
        else if (rc == 0) done = MPI_Wait(&req, MPI_STATUS_IGNORE) == MPI_SUCCESS;
        else {
            struct timespec t0, t, nap = {0, 10000000};
            clock_gettime(CLOCK_MONOTONIC, &t0);
            for (;;) {
                if (MPI_Test(&req, &done, MPI_STATUS_IGNORE) != MPI_SUCCESS) { done = 0; break; }
                if (done) break;
                clock_gettime(CLOCK_MONOTONIC, &t);
                if ((double)(t.tv_sec - t0.tv_sec) + 1e-9 * (double)(t.tv_nsec - t0.tv_nsec) > LEAVE_WAIT_S) break;
                nanosleep(&nap, NULL);
            }
        }
        if (done != 1 && c->size > 1) MPI_Abort(MPI_COMM_WORLD, rc ? rc : 3);
        MPI_Comm_free(&c->leave_comm);
        MPI_Finalize();
    }
    free(c);
}
