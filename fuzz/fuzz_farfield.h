/* fuzz_farfield.h — the IES and EULUMDAT harnesses' common body: read the file as
 * `cls validate` does, check it, and on success make the queries every later stage makes
 * (intensity in a few directions, the flux, the summary). */
#ifndef CLS_FUZZ_FARFIELD_H
#define CLS_FUZZ_FARFIELD_H

#include "cls_photometry.h"
#include "fuzz_util.h"

typedef cls_status (*fuzz_ff_reader)(cls_farfield **out, cls_ctx *ctx, const char *path, cls_diags *diags);

static int fuzz_farfield(fuzz_ff_reader read, const char *name, const uint8_t *data, size_t size) {
    cls_ctx *ctx = fuzz_ctx();
    cls_diags d = {0};
    cls_farfield *ff = NULL;
    int ok = read(&ff, ctx, fuzz_write(name, data, size), &d) == CLS_OK && ff;
    if (ok) {
        cls_farfield_check(ff, &d);
        static const cls_vec3 w[] = {{0, 0, -1}, {0, 0, 1}, {1, 0, 0}, {0.6, -0.8, 0}, {0.3, 0.4, -0.866}};
        double s = cls_farfield_flux(ff);
        for (size_t i = 0; i < sizeof w / sizeof w[0]; i++) s += cls_farfield_intensity(ff, w[i]);
        fuzz_sink += s;
        cls_farfield_summary sum;
        cls_farfield_summarize(ff, &sum);
        cls_farfield_free(ff);
    }
    ok = ok && cls_diags_errors(&d) == 0;
    cls_diags_clear(&d);
    fuzz_done(ctx, ok);
    return 0;
}

#endif
