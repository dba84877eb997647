/* lf_diff — how far apart two canned light sources are, node by node (tests/mpi_run.sh, the
 * MPI build's check that N processes give one process's result; docs/SCALE.md).
 *
 *   lf_diff A.cls.exr B.cls.exr [BOUND]
 *
 * Both must have the same grid, box, h and windows. Prints, over all parts: the
 * etendue-weighted relative L1 difference of the radiance, sum G |L_A - L_B| / sum G L_A; the
 * largest relative difference of a node, |L_A - L_B| / max(L_A, L_B), over nodes holding at
 * least 1e-6 of the largest radiance; the nodes that differ at all; the relative flux
 * difference. Exit 1 when the L1 difference or the flux difference exceeds BOUND (default
 * 1e-6), or the geometries differ; 2 on a usage or read error. */
#include "cls_core.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int same_geometry(const cls_lightfield *a, const cls_lightfield *b, const char **why) {
    if (a->nu != b->nu || a->nv != b->nv || a->ns != b->ns || a->nt != b->nt) { *why = "grid"; return 0; }
    if (memcmp(&a->box, &b->box, sizeof a->box) != 0) { *why = "box"; return 0; }
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *p = &a->slab[k], *q = &b->slab[k];
        if (p->h != q->h) { *why = "h"; return 0; }
        if (p->s0 != q->s0 || p->s1 != q->s1 || p->t0 != q->t0 || p->t1 != q->t1) { *why = "st windows"; return 0; }
    }
    return 1;
}

int main(int argc, char **argv) {
    if (argc < 3 || argc > 4) {
        fprintf(stderr, "usage: lf_diff A.cls.exr B.cls.exr [BOUND]\n");
        return 2;
    }
    double bound = argc == 4 ? atof(argv[3]) : 1e-6;
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) return 2;
    cls_lightfield *a = NULL, *b = NULL;
    cls_etendue *et = NULL;
    if (cls_lf_read_exr(&a, ctx, argv[1]) || cls_lf_read_exr(&b, ctx, argv[2]) || cls_lf_etendue_table(&et, ctx, a)) {
        fprintf(stderr, "lf_diff: %s\n", cls_ctx_message(ctx));
        cls_lf_free(a);
        cls_lf_free(b);
        cls_ctx_free(ctx);
        return 2;
    }
    const char *why = NULL;
    int rc = 0;
    if (!same_geometry(a, b, &why)) {
        printf("lf_diff: %s and %s differ in their %s\n", argv[1], argv[2], why);
        rc = 1;
    } else {
        size_t cells = cls_lf_slab_cells(a), differ = 0;
        double num = 0, den = 0, worst = 0, lmax = 0;
        for (int k = 0; k < CLS_SLABS; k++)
            for (size_t i = 0; i < cells; i++) lmax = fmax(lmax, a->L[k][i]);
        for (int k = 0; k < CLS_SLABS; k++)
            for (size_t i = 0; i < cells; i++) {
                double la = a->L[k][i], lb = b->L[k][i], g = et->G[k][i];
                if (la != lb) differ++;
                num += g * fabs(la - lb);
                den += g * la;
                double m = fmax(la, lb);
                if (m >= 1e-6 * lmax) worst = fmax(worst, fabs(la - lb) / m);
            }
        double l1 = den > 0 ? num / den : 0;
        double dflux = fabs(a->flux - b->flux) / fmax(fabs(a->flux), 1e-300);
        printf("lf_diff: L1 %.3g, largest node %.3g, %zu of %zu nodes differ, flux %.3g (bound %.3g)\n", l1, worst, differ,
               cells * CLS_SLABS, dflux, bound);
        if (!(l1 <= bound) || !(dflux <= bound)) rc = 1;
    }
    cls_etendue_free(et);
    cls_lf_free(a);
    cls_lf_free(b);
    cls_ctx_free(ctx);
    return rc;
}
