/* fuzz_clsexr.c — the canned light source reader (core/lf_exr.c over OpenEXR): header
 * attributes, the six slab parts, the tiles, the checksums; on success the queries of
 * `cls info` and of a renderer (radiance, illuminance, intensity at a few points). */
#include "fuzz_util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    cls_ctx *ctx = fuzz_ctx();
    cls_lightfield *lf = NULL;
    int ok = cls_lf_read_exr(&lf, ctx, fuzz_write("input.cls.exr", data, size)) == CLS_OK && lf;
    if (ok) {
        static const cls_vec3 x[] = {{0, 0, 0.5}, {0.3, -0.2, -0.4}, {-1, 0.1, 0}};
        static const cls_vec3 n[] = {{0, 0, -1}, {0, 0, 1}, {1, 0, 0}};
        double s = 0;
        for (int i = 0; i < 3; i++) {
            cls_vec3 w = {-x[i].x, -x[i].y, -x[i].z};
            s += cls_lf_radiance(lf, x[i], w) + cls_lf_illuminance(lf, x[i], n[i], 2) + cls_lf_intensity(lf, n[i], 2);
        }
        fuzz_sink += s;
        cls_lf_free(lf);
    }
    fuzz_done(ctx, ok);
    return 0;
}
