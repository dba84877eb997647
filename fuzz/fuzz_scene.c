/* fuzz_scene.c — the scene reader (render/scene.c). A light may be lamp:NAME (the synthetic
 * lamps, as the command opens them), @light (replaced by lamp:disk, as --light would), or a
 * .cls.exr path, which must lie in the harness's folder: the seeds name light.cls.exr, and
 * LLVMFuzzerInitialize puts a small canned source there when FUZZ_SCENE_LIGHT names one. */
#include "cls_generators.h"
#include "cls_render.h"
#include "fuzz_util.h"

int LLVMFuzzerInitialize(int *argc, char ***argv) {
    (void)argc;
    (void)argv;
    const char *src = getenv("FUZZ_SCENE_LIGHT");
    if (!src || !*src) return 0;
    FILE *in = fopen(src, "rb"), *out = in ? fopen(fuzz_path("light.cls.exr"), "wb") : NULL;
    char buf[1 << 14];
    size_t n;
    while (out && (n = fread(buf, 1, sizeof buf, in)) > 0) fwrite(buf, 1, n, out);
    if (in) fclose(in);
    if (!out || fclose(out) != 0) fprintf(stderr, "fuzz_scene: cannot copy %s\n", src);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    cls_ctx *ctx = fuzz_ctx();
    cls_scene_opts o;
    cls_scene_opts_default(&o);
    o.light_override = "lamp:disk";
    o.open_emitter = cls_lamp_open_emitter;
    cls_scene *s = NULL;
    int ok = cls_scene_load(&s, ctx, fuzz_write("input.scene", data, size), &o) == CLS_OK && s;
    if (ok) {
        int w, h;
        cls_scene_resolution(s, &w, &h);
        cls_scene_free(s);
    }
    fuzz_done(ctx, ok);
    return 0;
}
