/* Benchmark of the renderers: frames per second of the OpenGL path (render/gl.c) at
 * 512 x 512 on examples/floor-wall.scene lit by a canned `parabolic` source resampled here
 * (1e6 rays) at uv 8 x 8 and 16 x 16 (st 64 x 64), with the fixed cost of a call (EGL
 * context, shaders, G-buffer: the same call with no light) measured apart; and the time of
 * cls_render_cpu for the same images. Prints the machine (GL_RENDERER, cores).
 *
 * usage: bench_render [--size N] [--frames F] [--no-cpu] [SCENE]  (default 512, 5) */
#define EGL_NO_X11 1
#define MESA_EGL_NO_X11_HEADERS 1
#include "cls_core.h"
#include "cls_render.h"
#include "cls_resample.h"
#include "cls_generators.h"
#include "internal_render.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/gl.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define BLOCK 65536

typedef struct lamp_src { const cls_lamp *lamp; uint64_t n, next; } lamp_src;
static cls_status src_read(void *u, cls_ray *buf, size_t max, size_t *n) {
    lamp_src *s = u;
    if (s->next >= s->n) { *n = 0; return CLS_OK; }
    size_t cnt = (size_t)(s->n - s->next < BLOCK ? s->n - s->next : BLOCK);
    if (cnt > max) cnt = max;
    cls_lamp_sample_rays(s->lamp, 3, s->next / BLOCK, cnt, buf);
    for (size_t i = 0; i < cnt; i++) buf[i].flux *= (double)cnt / (double)s->n;
    s->next += cnt;
    *n = cnt;
    return CLS_OK;
}
static cls_status src_rewind(void *u) { ((lamp_src *)u)->next = 0; return CLS_OK; }

static int die(cls_ctx *ctx, const char *what) {
    fprintf(stderr, "bench_render: %s: %s\n", what, cls_ctx_message(ctx));
    return 1;
}

/* GL_RENDERER of the context render/gl.c would get (the same EGL path, queried here). */
static void print_renderer(void) {
    const char *ren = "(unknown)", *ver = "";
    EGLDisplay d = EGL_NO_DISPLAY;
    PFNEGLGETPLATFORMDISPLAYEXTPROC gpd = (PFNEGLGETPLATFORMDISPLAYEXTPROC)eglGetProcAddress("eglGetPlatformDisplayEXT");
    if (gpd) d = gpd(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
    if (d == EGL_NO_DISPLAY || !eglInitialize(d, NULL, NULL)) { d = eglGetDisplay(EGL_DEFAULT_DISPLAY); eglInitialize(d, NULL, NULL); }
    eglBindAPI(EGL_OPENGL_API);
    EGLConfig cfg = EGL_NO_CONFIG_KHR; /* surfaceless Mesa lists no configs */
    EGLint n = 0;
    const EGLint ca[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    const EGLint xa[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5, EGL_CONTEXT_OPENGL_PROFILE_MASK,
                         EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    EGLContext c = EGL_NO_CONTEXT;
    if (!eglChooseConfig(d, ca, &cfg, 1, &n) || n < 1) cfg = EGL_NO_CONFIG_KHR;
    c = eglCreateContext(d, cfg, EGL_NO_CONTEXT, xa);
    if (c != EGL_NO_CONTEXT && eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, c)) {
        ren = (const char *)glGetString(GL_RENDERER);
        ver = (const char *)glGetString(GL_VERSION);
    }
    printf("machine: GL_RENDERER \"%s\", GL_VERSION \"%s\", %ld cores online, OpenMP %d threads\n", ren ? ren : "?",
           ver ? ver : "?", sysconf(_SC_NPROCESSORS_ONLN), omp_get_max_threads());
    if (c != EGL_NO_CONTEXT) {
        eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
        eglDestroyContext(d, c);
    }
    eglTerminate(d);
    eglReleaseThread();
}

int main(int argc, char **argv) {
    int size = 512, frames = 5, cpu = 1;
    const char *scene = NULL;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--size") && i + 1 < argc) size = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--frames") && i + 1 < argc) frames = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--no-cpu")) cpu = 0;
        else scene = argv[i];
    }
    char def[4096];
    if (!scene) {
        const char *f = __FILE__, *t = strstr(f, "bench/bench_render.c");
        snprintf(def, sizeof def, "%.*sexamples/floor-wall.scene", t ? (int)(t - f) : 0, f);
        scene = def;
    }
    if (size < 16 || frames < 1) { fprintf(stderr, "usage: bench_render [--size N] [--frames F] [--no-cpu] [SCENE]\n"); return 2; }
    print_renderer();
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_lamp *lamp;
    if (cls_lamp_create(&lamp, ctx, "parabolic")) return die(ctx, "lamp");
    cls_render_opts o = {.width = size, .height = size};
    printf("scene %s, %d x %d, parabolic canned source from 1e6 rays, st 64 x 64\n", scene, size, size);
    for (int nuv = 8; nuv <= 16; nuv *= 2) {
        lamp_src ls = {lamp, 1000000, 0};
        cls_ray_source src = {src_read, src_rewind, &ls, CLS_LUMINANCE, "parabolic rays", 0};
        cls_resample_opts ro;
        cls_resample_opts_default(&ro);
        ro.nu = ro.nv = nuv;
        ro.ns = ro.nt = 64; /* the grid is given whole (cls_resample_opts) */
        cls_lightfield *lf;
        cls_resample_report rep;
        if (cls_resample_rays(&lf, ctx, &src, &ro, &rep)) return die(ctx, "resample");
        char dir[] = "/tmp/bench_render_XXXXXX", exr[64];
        if (!mkdtemp(dir)) { perror("mkdtemp"); return 1; }
        snprintf(exr, sizeof exr, "%s/lf.cls.exr", dir);
        if (cls_lf_write_exr(ctx, exr, lf)) return die(ctx, "write");
        cls_scene *s;
        if (cls_scene_load(&s, ctx, scene, &(cls_scene_opts){.light_override = exr, .open_emitter = cls_lamp_open_emitter})) return die(ctx, "scene");
        remove(exr);
        rmdir(dir);
        int nonzero = 0;
        for (int k = 0; k < CLS_SLABS; k++)
            for (int iv = 0; iv < lf->nv; iv++)
                for (int iu = 0; iu < lf->nu; iu++) {
                    const float *tl = lf->L[k] + cls_lf_index(lf, iu, iv, 0, 0);
                    for (int c = 0; c < lf->ns * lf->nt; c++) if (tl[c] != 0) { nonzero++; break; }
                }
        float *img;
        int w, h;
        /* fixed cost: the same call with the light removed */
        int nl = s->nlights;
        s->nlights = 0;
        double t0 = omp_get_wtime();
        for (int f = 0; f < frames; f++) {
            if (cls_render_gl(&img, &w, &h, NULL, ctx, s, &o)) return die(ctx, "gl");
            free(img);
        }
        double fixed = (omp_get_wtime() - t0) / frames;
        s->nlights = nl;
        t0 = omp_get_wtime();
        double sum = 0;
        for (int f = 0; f < frames; f++) {
            if (cls_render_gl(&img, &w, &h, NULL, ctx, s, &o)) return die(ctx, "gl");
            for (int i = 0; i < w * h; i++) sum += img[i];
            free(img);
        }
        double tg = (omp_get_wtime() - t0) / frames;
        printf("  uv %2dx%-2d (%d non-zero st tiles = passes): GL %.3f s/frame = %.2f fps (per call: %.3f s fixed "
               "[context, shaders, G-buffer], %.2f ms per uv pass)\n",
               nuv, nuv, nonzero, tg, 1 / tg, fixed, 1e3 * (tg - fixed) / (nonzero ? nonzero : 1));
        if (cpu) {
            t0 = omp_get_wtime();
            if (cls_render_cpu(&img, &w, &h, NULL, ctx, s, &o)) return die(ctx, "cpu");
            double tc = omp_get_wtime() - t0;
            free(img);
            printf("           CPU ray tracing (sub 2, %d threads): %.2f s/frame (%.1fx the GL time)\n",
                   omp_get_max_threads(), tc, tc / tg);
        }
        fflush(stdout);
        (void)sum;
        cls_scene_free(s);
        cls_lf_free(lf);
    }
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return 0;
}
