/* cls_cluster.h — the cluster module: one cls command on several processes, through MPI
 * (docs/SCALE.md). `mpirun -np N cls resample ...` and `mpirun -np N cls render SCENE ...`
 * split their input over the processes and combine the sums with MPI collectives, through
 * core's cls_reduce (cls_reduce.h); rank 0 writes the one result.
 *
 * Two implementations of this header, one per build: cluster_mpi.c with -DCLS_MPI=ON (Open
 * MPI from Debian), cluster_one.c otherwise (always one process; it refuses to run as one of
 * several, so that N copies never write the same file). The command links it; libcls does not
 * (a program that uses the library spreads its work by passing its own cls_reduce). */
#ifndef CLS_CLUSTER_H
#define CLS_CLUSTER_H

#include "cls_core.h"

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct cls_cluster cls_cluster;

/* Joins the processes an MPI launcher started (MPI_Init_thread, when the environment says that
 * a launcher started this one: OMPI_COMM_WORLD_SIZE, PMI_SIZE or PMIX_RANK), or stands alone
 * as the one process. *out is the caller's, released by cls_cluster_leave. Without MPI, and
 * started as one of several: CLS_ERR_USAGE saying so. */
cls_status cls_cluster_join(cls_cluster **out, cls_ctx *ctx, int *argc, char ***argv);
int cls_cluster_rank(const cls_cluster *c); /* 0 .. size - 1; 0 for NULL */
int cls_cluster_size(const cls_cluster *c); /* 1 for NULL */
/* The combination the library's spread computations take; NULL with one process. Owned by c. */
const cls_reduce *cls_cluster_reduce(const cls_cluster *c);
/* Seconds this process spent in the combinations so far (waiting for the others included). */
double cls_cluster_seconds(const cls_cluster *c);
/* Every process's v, in rank order, into out[0 .. size) on every process. */
cls_status cls_cluster_gather_u64(const cls_cluster *c, cls_ctx *ctx, uint64_t v, uint64_t *out);
/* Ends the process's part: exit status 0 leaves cleanly (MPI_Finalize); any other aborts the
 * whole run with it (MPI_Abort), so that no process waits on one that stopped. Frees c;
 * accepts NULL. */
void cls_cluster_leave(cls_cluster *c, int rc);

#ifdef __cplusplus
}
#endif
#endif
