/* cls compare A.exr B.exr: relative L2 difference of two images over the lit pixels. Images
 * that state a receiver plane in their headers (`cls render --plane`) are compared only when
 * they show the same plane, extent and quantity, or with --resample on the common region. */
#include "cli.h"

#include <stdlib.h>
#include <string.h>

static void compare_help(void) {
    printf("usage: cls compare A.exr B.exr [--lit F] [--resample] [--json]\n\n"
           "Relative L2 difference |A - B| / |B| of two luminance images (EXR, Y or RGB) over the\n"
           "pixels where either is lit: above F times the larger image maximum (default 0,\n"
           "i.e. non-zero). Prints rel_l2, the pixel count used and both maxima (--json:\n"
           "rel_l2, pixels, max_a_UNIT, max_b_UNIT with the headers' unit, resampled, extent_m).\n"
           "Receiver-plane images (cls render --plane) carry their plane, width and unit in the\n"
           "header: images of different planes or units are refused (exit 1), and so are images\n"
           "of different widths or pixel counts unless --resample is given, which compares them on\n"
           "the common region, on the pixels of the narrower image with the other one sampled\n"
           "bilinearly between its pixel centres (which adds that interpolation's error: render\n"
           "both with one --size for the figure without it).\n");
}

/* Value of image I (w x h, row 0 at +y, the plane `size` wide about the axis) at (x, y) m,
 * bilinear between pixel centres, clamped at the edge. */
static double sample_at(const float *I, int w, int h, double size, double x, double y) {
    double cx = (x + 0.5 * size) / size * w - 0.5, cj = (y + 0.5 * size) / size * h - 0.5;
    double cr = (h - 1) - cj; /* rows run from +y down */
    if (cx < 0) cx = 0;
    if (cr < 0) cr = 0;
    if (cx > w - 1) cx = w - 1;
    if (cr > h - 1) cr = h - 1;
    int i = (int)cx, r = (int)cr;
    if (i > w - 2) i = w - 2 < 0 ? 0 : w - 2;
    if (r > h - 2) r = h - 2 < 0 ? 0 : h - 2;
    double fx = cx - i, fr = cr - r;
    int i1 = i + 1 < w ? i + 1 : i, r1 = r + 1 < h ? r + 1 : r;
    return (1 - fr) * ((1 - fx) * I[(size_t)r * w + i] + fx * I[(size_t)r * w + i1]) +
           fr * ((1 - fx) * I[(size_t)r1 * w + i] + fx * I[(size_t)r1 * w + i1]);
}

/* What stops the two images from being compared as they are, or CLS_OK; *resample set when
 * they differ only in extent or pixel count and resample is allowed. */
static cls_status check_geometry(cls_ctx *ctx, const char *a, const char *b, const cls_image_plane *pa,
                                 const cls_image_plane *pb, int wa, int ha, int wb, int hb, int allow, int *resample) {
    *resample = 0;
    if (pa->found != pb->found)
        return cls_error(ctx, CLS_ERR_INPUT, pa->found ? b : a, 0,
                         "states no receiver plane, but %s is the plane z = %.6g m, %.6g m wide — compare two renders of "
                         "the same kind (both cls render --plane, or both scene renders)",
                         pa->found ? a : b, pa->found ? pa->z_m : pb->z_m, pa->found ? pa->size_m : pb->size_m);
    if (pa->found) {
        if (pa->unit[0] && pb->unit[0] && strcmp(pa->unit, pb->unit))
            return cls_error(ctx, CLS_ERR_INPUT, b, 0, "is in %s but %s is in %s — compare one quantity (illuminance with "
                             "illuminance)", pb->unit, a, pa->unit);
        double zs = fmax(fabs(pa->z_m), fabs(pb->z_m));
        if (fabs(pa->z_m - pb->z_m) > 1e-9 * zs)
            return cls_error(ctx, CLS_ERR_INPUT, b, 0, "shows the plane z = %.6g m but %s shows z = %.6g m — render both "
                             "at one --plane (no --resample can compare two planes)", pb->z_m, a, pa->z_m);
        double ss = fmax(pa->size_m, pb->size_m);
        if (fabs(pa->size_m - pb->size_m) > 1e-9 * ss && !allow)
            return cls_error(ctx, CLS_ERR_INPUT, b, 0, "is %.6g m wide but %s is %.6g m wide (z = %.6g m): the same pixel "
                             "shows different places — render both with one --size, or add --resample to compare the "
                             "common %.6g m", pb->size_m, a, pa->size_m, pa->z_m, fmin(pa->size_m, pb->size_m));
        if (fabs(pa->size_m - pb->size_m) > 1e-9 * ss || wa != wb || ha != hb) *resample = 1;
    }
    if ((wa != wb || ha != hb) && !(*resample && allow))
        return cls_error(ctx, CLS_ERR_INPUT, b, 0, "is %d x %d but %s is %d x %d — render both at one size (%s)", wb, hb, a, wa,
                         ha, pa->found ? "one --res, or add --resample" : "one --pixels");
    return CLS_OK;
}

int cmd_compare(int argc, char **argv) {
    enum { O_HELP, O_JSON, O_LIT, O_RESAMPLE };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0}, [O_JSON] = {"json", 0, 0}, [O_LIT] = {"lit", 0, 1},
                                   [O_RESAMPLE] = {"resample", 0, 0}, {NULL, 0, 0}};
    const char *a = NULL, *b = NULL;
    int json = 0, allow = 0;
    double thresh = 0.0;
    cli_args args;
    int rc = cli_args_init(&args, "compare", opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&args)) != CLI_ARGS_END;) {
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_JSON) json = 1;
        else if (o == O_RESAMPLE) allow = 1;
        else if (o == O_LIT) {
            if (!cli_parse_double(args.value, &thresh) || thresh < 0 || thresh >= 1)
                rc = cli_usage_error("compare", "--lit wants a fraction in [0, 1)");
        } else if (o == O_HELP) {
            compare_help();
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
    float *A = NULL, *B = NULL, *Ar = NULL, *Br = NULL;
    int wa, ha, wb, hb, resample = 0;
    cls_image_plane pa, pb;
    cls_status st = cls_image_read_exr(&A, &wa, &ha, ctx, a);
    if (!st) st = cls_image_read_exr(&B, &wb, &hb, ctx, b);
    if (!st) st = cls_image_exr_plane(ctx, a, &pa);
    if (!st) st = cls_image_exr_plane(ctx, b, &pb);
    if (!st) st = check_geometry(ctx, a, b, &pa, &pb, wa, ha, wb, hb, allow, &resample);
    /* --resample: both on the narrower image's pixels (its extent is the common region) */
    int w = wa, h = ha;
    double extent = pa.found ? fmin(pa.size_m, pb.size_m) : NAN;
    if (!st && resample) {
        int a_narrow = pa.size_m < pb.size_m || (pa.size_m == pb.size_m && (size_t)wa * ha <= (size_t)wb * hb);
        w = a_narrow ? wa : wb;
        h = a_narrow ? ha : hb;
        Ar = malloc((size_t)w * h * sizeof(float));
        Br = malloc((size_t)w * h * sizeof(float));
        if (!Ar || !Br) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the resampled images");
        for (int r = 0; !st && r < h; r++)
            for (int i = 0; i < w; i++) {
                double x = -0.5 * extent + (i + 0.5) * extent / w, y = 0.5 * extent - (r + 0.5) * extent / h;
                Ar[(size_t)r * w + i] = (float)sample_at(A, wa, ha, pa.size_m, x, y);
                Br[(size_t)r * w + i] = (float)sample_at(B, wb, hb, pb.size_m, x, y);
            }
    }
    if (st) rc = cli_fail(ctx, st);
    else {
        const float *PA = resample ? Ar : A, *PB = resample ? Br : B;
        size_t n = (size_t)w * h, used = 0;
        double ma = 0, mb = 0, num = 0, den = 0;
        for (size_t i = 0; i < n; i++) { if (PA[i] > ma) ma = PA[i]; if (PB[i] > mb) mb = PB[i]; }
        double lim = thresh * (ma > mb ? ma : mb);
        for (size_t i = 0; i < n; i++) {
            if (!(PA[i] > lim || PB[i] > lim)) continue;
            double d = (double)PA[i] - PB[i];
            num += d * d;
            den += (double)PB[i] * PB[i];
            used++;
        }
        double rel = den > 0 ? sqrt(num / den) : NAN;
        if (json) {
            json_object *o = json_object_new_object();
            json_object_object_add(o, "rel_l2", cli_json_num(rel));
            json_object_object_add(o, "pixels", json_object_new_int64((int64_t)used));
            /* the images' unit in the key where their headers state one (docs/CLI.md) */
            cli_json_add_unit(o, "max_a", pa.unit, ma);
            cli_json_add_unit(o, "max_b", pb.unit, mb);
            json_object_object_add(o, "resampled", json_object_new_boolean(resample));
            json_object_object_add(o, "extent_m", cli_json_num(extent));
            cli_print_json(o);
        } else {
            printf("rel_l2 %.6f over %zu lit pixels (max %.6g vs %.6g)", rel, used, ma, mb);
            if (resample) printf(", resampled onto the common %.6g m x %.6g m at %d x %d", extent, extent, w, h);
            printf("\n");
        }
    }
    free(A);
    free(B);
    free(Ar);
    free(Br);
    cls_ctx_free(ctx);
    return rc;
}
