/* cls compare A.exr B.exr: relative L2 difference of two images over the lit pixels. */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

int cmd_compare(int argc, char **argv) {
    enum { O_HELP, O_JSON, O_LIT };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0}, [O_JSON] = {"json", 0, 0}, [O_LIT] = {"lit", 0, 1},
                                   {NULL, 0, 0}};
    const char *a = NULL, *b = NULL;
    int json = 0;
    double thresh = 0.0;
    cli_args args;
    int rc = cli_args_init(&args, "compare", opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&args)) != CLI_ARGS_END;) {
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_JSON) json = 1;
        else if (o == O_LIT) {
            if (!cli_parse_double(args.value, &thresh) || thresh < 0 || thresh >= 1)
                rc = cli_usage_error("compare", "--lit wants a fraction in [0, 1)");
        } else if (o == O_HELP) {
            printf("usage: cls compare A.exr B.exr [--lit F] [--json]\n\n"
                   "Relative L2 difference |A - B| / |B| of two luminance images (EXR, Y or RGB) over the\n"
                   "pixels where either is lit: above F times the larger image maximum (default 0,\n"
                   "i.e. non-zero). Prints rel_l2, the pixel count used and both maxima.\n");
            cli_args_free(&args);
            return 0;
        }
    }
    if (!rc && args.npos > 2) rc = cli_usage_error("compare", "two images only ('%s' is extra)", args.pos[2]);
    if (!rc && args.npos < 2) rc = cli_usage_error("compare", "needs two images");
    if (!rc) { a = args.pos[0]; b = args.pos[1]; }
    cli_args_free(&args);
    if (rc) return rc;
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    float *A = NULL, *B = NULL;
    int wa, ha, wb, hb;
    cls_status st = cls_image_read_exr(&A, &wa, &ha, ctx, a);
    if (!st) st = cls_image_read_exr(&B, &wb, &hb, ctx, b);
    if (!st && (wa != wb || ha != hb))
        st = cls_error(ctx, CLS_ERR_INPUT, b, 0, "is %d x %d but %s is %d x %d — render both at one size", wb, hb, a, wa, ha);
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
