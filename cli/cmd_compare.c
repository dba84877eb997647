/* cls compare A.exr B.exr: relative L2 difference of two images over the lit pixels. */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

int cmd_compare(int argc, char **argv) {
    const char *a = NULL, *b = NULL;
    int json = 0;
    double thresh = 0.0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            printf("usage: cls compare A.exr B.exr [--lit F] [--json]\n\n"
                   "Relative L2 difference |A - B| / |B| of two luminance images (EXR, Y or RGB) over the\n"
                   "pixels where either is lit: above F times the larger image maximum (default 0,\n"
                   "i.e. non-zero). Prints rel_l2, the pixel count used and both maxima.\n");
            return 0;
        }
        if (!strcmp(argv[i], "--json")) json = 1;
        else if (!strcmp(argv[i], "--lit") && i + 1 < argc) {
            if (!cli_parse_double(argv[++i], &thresh) || thresh < 0 || thresh >= 1) return cli_usage_error("compare", "--lit wants a fraction in [0, 1)");
        } else if (argv[i][0] == '-') return cli_usage_error("compare", "unknown option '%s'", argv[i]);
        else if (!a) a = argv[i];
        else if (!b) b = argv[i];
        else return cli_usage_error("compare", "two images only ('%s' is extra)", argv[i]);
    }
    if (!a || !b) return cli_usage_error("compare", "needs two images");
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    float *A = NULL, *B = NULL;
    int wa, ha, wb, hb;
    cls_status st = cls_image_read_exr(&A, &wa, &ha, ctx, a);
    if (!st) st = cls_image_read_exr(&B, &wb, &hb, ctx, b);
    if (!st && (wa != wb || ha != hb))
        st = cls_error(ctx, CLS_ERR_INPUT, b, 0, "is %d x %d but %s is %d x %d — render both at one size", wb, hb, a, wa, ha);
    int rc = 0;
    if (st) rc = cli_fail(ctx, st);
    else {
        size_t n = (size_t)wa * ha, used = 0;
        double ma = 0, mb = 0, num = 0, den = 0;
        for (size_t i = 0; i < n; i++) { if (A[i] > ma) ma = A[i]; if (B[i] > mb) mb = B[i]; }
        double lim = thresh * (ma > mb ? ma : mb);
        for (size_t i = 0; i < n; i++) {
            if (!(A[i] > lim || B[i] > lim)) continue;
            double d = (double)A[i] - B[i];
            num += d * d;
            den += (double)B[i] * B[i];
            used++;
        }
        double rel = den > 0 ? sqrt(num / den) : NAN;
        if (json) {
            json_object *o = json_object_new_object();
            json_object_object_add(o, "rel_l2", cli_json_num(rel));
            json_object_object_add(o, "pixels", json_object_new_int64((int64_t)used));
            json_object_object_add(o, "max_a", cli_json_num(ma));
            json_object_object_add(o, "max_b", cli_json_num(mb));
            cli_print_json(o);
        } else printf("rel_l2 %.6f over %zu lit pixels (max %.6g vs %.6g)\n", rel, used, ma, mb);
    }
    free(A);
    free(B);
    cls_ctx_free(ctx);
    return rc;
}
