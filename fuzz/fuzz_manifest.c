/* fuzz_manifest.c — the measurement set's manifest reader (acquire/mset.c): the input is
 * the folder's manifest.json. The reader checks that every image it names exists inside the
 * set's folder but does not open it, so the folder holds two empty files, img.png and
 * dark.png, the names the seeds use. On success, the frame table is walked as the resampler
 * walks it. */
#include "cls_acquire.h"
#include "fuzz_util.h"

int LLVMFuzzerInitialize(int *argc, char ***argv) {
    (void)argc;
    (void)argv;
    fuzz_write("img.png", (const uint8_t *)"", 0);
    fuzz_write("dark.png", (const uint8_t *)"", 0);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    cls_ctx *ctx = fuzz_ctx();
    fuzz_write("manifest.json", data, size);
    cls_mset *set = NULL;
    int ok = cls_mset_read(&set, ctx, fuzz_dir()) == CLS_OK && set;
    if (ok) {
        double s = 0;
        for (size_t i = 0; i < set->n_frames; i++)
            for (size_t e = 0; e < set->frames[i].n_exposures; e++)
                s += set->frames[i].outer_deg + set->frames[i].exposures[e].exposure_s + (double)strlen(set->frames[i].exposures[e].file);
        fuzz_sink += s;
        cls_mset_free(set);
    }
    fuzz_done(ctx, ok);
    return 0;
}
