/* fuzz_tm25.c — the IES TM-25 ray-file reader (acquire/tm25_read.c) as `cls info` and
 * `cls resample` drive it: open (header, column layout, additional text), every ray read in
 * blocks, a rewind, and the scan that sums flux and the start positions' box. */
#include "cls_acquire.h"
#include "fuzz_util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    cls_ctx *ctx = fuzz_ctx();
    cls_tm25_reader *r = NULL;
    int ok = cls_tm25_open(&r, ctx, fuzz_write("input.tm25ray", data, size)) == CLS_OK;
    if (ok) {
        (void)cls_tm25_get_header(r);
        (void)cls_tm25_quantity(r);
        (void)cls_tm25_additional_text(r);
        cls_ray buf[64];
        size_t n = 0;
        double s = 0;
        cls_status st;
        while ((st = cls_tm25_read(r, buf, 64, &n)) == CLS_OK && n > 0)
            for (size_t i = 0; i < n; i++) s += buf[i].flux + buf[i].p.x + buf[i].d.z;
        fuzz_sink += s;
        cls_tm25_summary sum;
        ok = st == CLS_OK && cls_tm25_rewind(r) == CLS_OK && cls_tm25_scan(r, &sum) == CLS_OK;
        cls_tm25_close(r);
    }
    fuzz_done(ctx, ok);
    return 0;
}
