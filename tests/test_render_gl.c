/* The OpenGL reconstruction (render/gl.c): (a) a headless EGL/OpenGL 4.5 context comes up;
 * (b) on a hand-built floor under a canned parabolic lamp, the GL image equals a reference
 * computed here with the same basis (constant in uv, bilinear in st: a sum over the uv nodes
 * of L(u_node, v_node, s, t) cos cos / r^2 du dv), without and with an occluding plate
 * (shadow maps against exact shadow rays to the uv nodes), and umbra pixels are dark; (c) on
 * examples/floor-wall.scene, GL against cls_render_cpu (quadrilinear) at uv 16 x 16 and
 * 32 x 32: the difference is the reconstruction basis and shrinks with the finer uv grid. */
#include "testutil.h"
#include "cls_core.h"
#include "cls_render.h"
#include "cls_resample.h"
#include "cls_generators.h"
#include "internal_render.h"

#include <stdint.h>

#define BLOCK 65536

typedef struct lamp_src { const cls_lamp *lamp; uint64_t n, next; } lamp_src;

static cls_status src_read(void *u, cls_ray *buf, size_t max, size_t *n) {
    lamp_src *s = u;
    uint64_t b = s->next / BLOCK;
    if (s->next >= s->n) { *n = 0; return CLS_OK; }
    size_t cnt = (size_t)(s->n - s->next < BLOCK ? s->n - s->next : BLOCK);
    if (cnt > max) cnt = max; /* the resampler asks for blocks of at least BLOCK */
    cls_lamp_sample_rays(s->lamp, 7, b, cnt, buf);
    for (size_t i = 0; i < cnt; i++) buf[i].flux *= (double)cnt / (double)s->n;
    s->next += cnt;
    *n = cnt;
    return CLS_OK;
}
static cls_status src_rewind(void *u) { ((lamp_src *)u)->next = 0; return CLS_OK; }

static cls_lightfield *make_parabolic(cls_ctx *ctx, uint64_t nrays, int nuv) {
    cls_lamp *lamp;
    if (cls_lamp_create(&lamp, ctx, "parabolic")) return NULL;
    lamp_src ls = {lamp, nrays, 0};
    cls_ray_source src = {src_read, src_rewind, &ls, CLS_LUMINANCE, "parabolic rays", 0};
    cls_resample_opts o;
    cls_resample_opts_default(&o);
    if (nuv > 0) { o.nu = o.nv = nuv; o.ns = o.nt = 64; } /* the grid is given whole */
    cls_lightfield *lf = NULL;
    cls_resample_report rep;
    if (cls_resample_rays(&lf, ctx, &src, &o, &rep)) {
        fprintf(stderr, "resample: %s\n", cls_ctx_message(ctx));
        lf = NULL;
    }
    cls_lamp_free(lamp);
    return lf;
}

/* A hand-built scene: floor z = 0 (2 m square), camera above and in front, the canned
 * source `lf` 0.3 m above the floor aimed down (lamp +z = world -z); optionally a plate. */
static void hand_scene(cls_scene *s, cls_quad *q, cls_scene_light *l, cls_lightfield *lf, int plate, int w, int h) {
    memset(s, 0, sizeof *s);
    s->path = "hand-built";
    s->cam.eye = cls_v3(0.05, -0.45, 0.45);
    s->cam.look = cls_v3(0, 0, 0);
    s->cam.up = cls_v3(0, 0, 1);
    s->cam.fov_deg = 40;
    s->cam.width = w;
    s->cam.height = h;
    q[0] = (cls_quad){cls_v3(-1, -1, 0), cls_v3(2, 0, 0), cls_v3(0, 2, 0), cls_v3(0, 0, 1), 0.8, 1};
    /* plate at z = 0.15, 0.12 m square, normal down, off-centre: it shadows half of the
     * spot, with an umbra around (0.05, 0, 0) */
    q[1] = (cls_quad){cls_v3(0, -0.06, 0.15), cls_v3(0, 0.12, 0), cls_v3(0.12, 0, 0), cls_v3(0, 0, -1), 0.5, 2};
    s->quads = q;
    s->nquads = plate ? 2 : 1;
    memset(l, 0, sizeof *l);
    l->spec = "parabolic (resampled in the test)";
    l->lf = lf;
    l->box = lf->box;
    /* lamp x -> world x, lamp y -> world -y, lamp z -> world -z */
    double R[3][3] = {{1, 0, 0}, {0, -1, 0}, {0, 0, -1}};
    memcpy(l->R, R, sizeof R);
    l->t = cls_v3(0, 0, 0.3);
    l->scale = 1;
    s->lights = l;
    s->nlights = 1;
}

/* The GL basis evaluated in double precision, with exact shadow rays to the uv nodes. */
static double ref_pixel(const cls_scene *s, int x, int y, int w, int h, int *hit) {
    cls_vec3 o, d;
    cls_scene_camera_ray(s, w, h, x, y, &o, &d);
    double tq;
    int q = cls_scene_hit(s, o, d, 0, INFINITY, &tq);
    *hit = q >= 0;
    if (q < 0) return 0;
    const cls_quad *Q = &s->quads[q];
    cls_vec3 P = cls_v3_add(o, cls_v3_scale(d, tq)), n = Q->normal;
    if (cls_v3_dot(n, d) > 0) n = cls_v3_scale(n, -1);
    double Lo = 0;
    for (int li = 0; li < s->nlights; li++) {
        const cls_scene_light *l = &s->lights[li];
        const cls_lightfield *lf = l->lf;
        cls_vec3 p = cls_world_to_light_point(l, P), nl = cls_world_to_light_dir(l, n);
        double E = 0;
        for (int k = 0; k < CLS_SLABS; k++) {
            const cls_slab *sl = &lf->slab[k];
            int a1 = (sl->axis + 1) % 3, a2 = (sl->axis + 2) % 3;
            double du = (sl->u1 - sl->u0) / lf->nu, dv = (sl->v1 - sl->v0) / lf->nv;
            for (int iv = 0; iv < lf->nv; iv++)
                for (int iu = 0; iu < lf->nu; iu++) {
                    cls_vec3 xl;
                    cls_v3_set(&xl, sl->axis, sl->w);
                    cls_v3_set(&xl, a1, sl->u0 + (iu + 0.5) * du);
                    cls_v3_set(&xl, a2, sl->v0 + (iv + 0.5) * dv);
                    cls_vec3 r = cls_v3_sub(p, xl);
                    double c = sl->sign * cls_v3_get(r, sl->axis);
                    if (!(c > 0)) continue;
                    double r2 = cls_v3_dot(r, r), rl = sqrt(r2);
                    double cr = -cls_v3_dot(nl, r) / rl;
                    if (!(cr > 0)) continue;
                    double u = cls_v3_get(xl, a1), v = cls_v3_get(xl, a2);
                    double L = cls_lf_slab_lookup(lf, k, u, v, u + sl->h * cls_v3_get(r, a1) / c,
                                                  v + sl->h * cls_v3_get(r, a2) / c);
                    if (L == 0) continue;
                    cls_vec3 X = cls_light_to_world_point(l, xl), D = cls_v3_sub(X, P);
                    double tt, len = cls_v3_len(D);
                    if (cls_scene_hit(s, P, D, 1e-6 / len, 1 - 1e-6 / len, &tt) >= 0) continue;
                    E += L * (c / rl) * cr / r2 * du * dv;
                }
        }
        Lo += l->scale * Q->reflectance / CLS_PI * E;
    }
    return Lo;
}

static double rel_l2(const float *a, const float *ref, const unsigned char *m, size_t n, double *maxref) {
    double num = 0, den = 0, mx = 0;
    for (size_t i = 0; i < n; i++) {
        if (m && !m[i]) continue;
        double e = (double)a[i] - ref[i];
        num += e * e;
        den += (double)ref[i] * ref[i];
        if (ref[i] > mx) mx = ref[i];
    }
    if (maxref) *maxref = mx;
    return den > 0 ? sqrt(num / den) : INFINITY;
}

/* Source directory from this file's path (CMake passes it absolute). */
static void source_path(char *out, size_t n, const char *rel) {
    const char *f = __FILE__, *t = strstr(f, "tests/test_render_gl.c");
    snprintf(out, n, "%.*s%s", t ? (int)(t - f) : 0, f, rel);
}

static void part_b(cls_ctx *ctx, cls_lightfield *lf, int plate) {
    int W = 96, H = 72;
    cls_scene s;
    cls_quad q[2];
    cls_scene_light l;
    hand_scene(&s, q, &l, lf, plate, W, H);
    float *gl = NULL;
    int w = 0, h = 0;
    unsigned char *mask = malloc((size_t)W * H);
    cls_status st = cls_render_gl(&gl, &w, &h, mask, ctx, &s, NULL);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    if (st) { free(mask); return; }
    CHECK(w == W && h == H);
    float *ref = malloc((size_t)W * H * sizeof(float));
    unsigned char *both = malloc((size_t)W * H);
    size_t nmis = 0, nlit = 0;
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : nmis)
    for (int y = 0; y < H; y++)
        for (int x = 0; x < W; x++) {
            int hit;
            size_t i = (size_t)y * W + x;
            ref[i] = (float)ref_pixel(&s, x, y, W, H, &hit);
            nmis += hit != mask[i];
            both[i] = hit && mask[i];
        }
    double mx;
    double e = rel_l2(gl, ref, both, (size_t)W * H, &mx);
    /* umbra: the reference is exactly 0 there, with lit pixels within 3 pixels */
    size_t numbra = 0, ndark_bad = 0;
    for (int y = 3; y < H - 3; y++)
        for (int x = 3; x < W - 3; x++) {
            size_t i = (size_t)y * W + x;
            if (ref[i] > 1e-2 * mx) nlit++;
            if (!both[i] || ref[i] != 0) continue;
            int ok = 1, near_lit = 0;
            for (int dy = -3; dy <= 3; dy++)
                for (int dx = -3; dx <= 3; dx++) {
                    size_t j = (size_t)(y + dy) * W + x + dx;
                    if (ref[j] != 0) { if (abs(dx) <= 2 && abs(dy) <= 2) ok = 0; else near_lit = 1; }
                }
            if (!ok || !near_lit) continue;
            numbra++;
            if (gl[i] > 1e-3 * mx) ndark_bad++;
        }
    printf("(b) floor%s, %d x %d, uv %dx%d: GL vs same-basis reference rel L2 = %.4f %% (max %.4g cd/m^2, %zu lit px, "
           "%zu mask mismatches; umbra px %zu, bright in GL %zu)\n",
           plate ? " + occluding plate" : "", W, H, lf->nu, lf->nv, 100 * e, mx, nlit, nmis, numbra, ndark_bad);
    CHECK(nmis <= (size_t)(W + H) / 8);
    CHECK(nlit > (size_t)(W * H) / 20);
    CHECK_MSG(e <= (plate ? 0.02 : 0.01), "rel L2 %.4f", e);
    if (plate) {
        CHECK(numbra > 10);
        CHECK(ndark_bad == 0);
    }
    free(both);
    free(ref);
    free(gl);
    free(mask);
}

/* (c) GL against the CPU ray tracer on examples/floor-wall.scene. Returns the rel L2 on lit
 * pixels, or -1 when the scene is unavailable. */
static double part_c(cls_ctx *ctx, cls_lightfield *lf, const char *tag) {
    char scene[4096], exr[4096];
    source_path(scene, sizeof scene, "examples/floor-wall.scene");
    FILE *f = fopen(scene, "r");
    if (!f) return -1;
    fclose(f);
    snprintf(exr, sizeof exr, "%s/render_gl_%s.cls.exr", t_tmpdir(), tag);
    if (cls_lf_write_exr(ctx, exr, lf)) { CHECK_MSG(0, "%s", cls_ctx_message(ctx)); return -1; }
    cls_scene *s = NULL;
    if (cls_scene_load(&s, ctx, scene, &(cls_scene_opts){.light_override = exr, .open_emitter = cls_lamp_open_emitter})) { CHECK_MSG(0, "%s", cls_ctx_message(ctx)); return -1; }
    int W, H;
    cls_scene_resolution(s, &W, &H);
    const char *scale = getenv("CLS_TEST_SCALE");
    cls_render_opts o = {.threads = 0};
    if (scale && !strcmp(scale, "asan")) { o.width = W / 4; o.height = H / 4; }
    unsigned char *mg = malloc((size_t)W * H), *mc = malloc((size_t)W * H);
    float *g = NULL, *c = NULL;
    int wg, hg, wc, hc;
    cls_status st = cls_render_gl(&g, &wg, &hg, mg, ctx, s, &o);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    cls_status st2 = st ? st : cls_render_cpu(&c, &wc, &hc, mc, ctx, s, &o);
    CHECK_MSG(st2 == CLS_OK, "%s", cls_ctx_message(ctx));
    double e = -1;
    if (!st && !st2 && wg == wc && hg == hc) {
        size_t n = (size_t)wg * hg, nlit = 0, numbra = 0, nbad = 0;
        double mx = 0;
        for (size_t i = 0; i < n; i++) if (mc[i] && c[i] > mx) mx = c[i];
        unsigned char *lit = calloc(n, 1);
        for (size_t i = 0; i < n; i++) { lit[i] = mc[i] && mg[i] && c[i] > 1e-3 * mx; nlit += lit[i]; }
        e = rel_l2(g, c, lit, n, NULL);
        /* umbra: seen surface, CPU exactly dark in a 5 x 5 neighbourhood, CPU lit within 4 px */
        for (int y = 4; y < hg - 4; y++)
            for (int x = 4; x < wg - 4; x++) {
                size_t i = (size_t)y * wg + x;
                if (!mc[i] || c[i] != 0) continue;
                int ok = 1, near = 0;
                for (int dy = -4; dy <= 4; dy++)
                    for (int dx = -4; dx <= 4; dx++) {
                        size_t j = (size_t)(y + dy) * wg + x + dx;
                        if (c[j] != 0) { if (abs(dx) <= 2 && abs(dy) <= 2) ok = 0; else near = 1; }
                    }
                if (!ok || !near) continue;
                numbra++;
                if (g[i] > 1e-3 * mx) nbad++;
            }
        /* The CPU with one quadrature point per uv cell, at the node, has the GL basis: what
         * remains is shadow maps against shadow rays. */
        cls_render_opts o1 = o;
        o1.sub = 1;
        float *c1 = NULL;
        double e1 = -1;
        if (cls_render_cpu(&c1, &wc, &hc, NULL, ctx, s, &o1) == CLS_OK) e1 = rel_l2(g, c1, lit, n, NULL);
        else CHECK_MSG(0, "%s", cls_ctx_message(ctx));
        free(c1);
        printf("(c) %s, %d x %d, uv %dx%d st %dx%d, %zu lit px: GL vs CPU (quadrilinear, sub 2) rel L2 = %.3f %%; "
               "GL vs CPU sub 1 (the GL basis) = %.3f %%; umbra px %zu, bright in GL %zu\n",
               scene, wg, hg, lf->nu, lf->nv, lf->ns, lf->nt, nlit, 100 * e, 100 * e1, numbra, nbad);
        /* shadow-map quantisation: along the tray's edge, which is parallel to a uv grid axis,
         * a whole column of uv nodes changes visibility within one shadow texel at once */
        CHECK(e1 >= 0 && e1 <= 0.025);
        CHECK(nlit > n / 20);
        CHECK(nbad == 0);
        free(lit);
    }
    remove(exr);
    free(g);
    free(c);
    free(mg);
    free(mc);
    cls_scene_free(s);
    return e;
}

int main(void) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);

    /* (a) the context comes up headless; an empty light list renders black with a mask. */
    {
        cls_scene s;
        cls_quad q[2];
        cls_scene_light l;
        cls_lightfield *dummy;
        cls_lf_params p;
        memset(&p, 0, sizeof p);
        p.nu = p.nv = 1;
        p.ns = p.nt = 2;
        p.box = (cls_box){{-0.01, -0.01, -0.01}, {0.01, 0.01, 0.01}};
        if (cls_lf_create(&dummy, ctx, &p)) { fprintf(stderr, "%s\n", cls_ctx_message(ctx)); return 1; }
        hand_scene(&s, q, &l, dummy, 0, 32, 24);
        s.nlights = 0;
        s.cam.look = cls_v3(0.05, 0.55, 0.45); /* level: sky above, floor below */
        float *img = NULL;
        unsigned char mask[32 * 24];
        int w, h;
        cls_status st = cls_render_gl(&img, &w, &h, mask, ctx, &s, NULL);
        if (st && strstr(cls_ctx_message(ctx), "no EGL display")) {
            printf("test_render_gl: skipped: EGL cannot initialise here: %s\n", cls_ctx_message(ctx));
            cls_lf_free(dummy);
            cls_ctx_free(ctx);
            return 77;
        }
        CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
        if (!st) {
            int seen = 0;
            double sum = 0;
            for (int i = 0; i < w * h; i++) { seen += mask[i]; sum += img[i]; }
            CHECK(w == 32 && h == 24);
            CHECK(seen > 0 && seen < w * h); /* the floor below the horizon, sky above */
            CHECK(mask[0] == 0 && mask[w * h - 1] == 1); /* row 0 is the top: sky */
            CHECK(sum == 0);
            printf("(a) headless EGL/OpenGL context: ok (%d of %d pixels see the floor)\n", seen, w * h);
        }
        free(img);
        /* exact lamps are refused with a usage error */
        cls_lamp *lamp;
        cls_lamp_create(&lamp, ctx, "disk");
        l.lf = NULL;
        cls_lamp_emitter(&l.em, lamp);
        s.nlights = 1;
        cls_ctx_clear(ctx);
        st = cls_render_gl(&img, &w, &h, NULL, ctx, &s, NULL);
        CHECK(st == CLS_ERR_USAGE && img == NULL);
        CHECK(strstr(cls_ctx_message(ctx), "exact lamp") != NULL);
        cls_lamp_free(lamp);
        cls_lf_free(dummy);
        cls_ctx_clear(ctx);
    }

    const char *scale = getenv("CLS_TEST_SCALE");
    int asan = scale && !strcmp(scale, "asan");
    uint64_t nrays = asan ? 200000 : 500000;

    /* (b) */
    cls_lightfield *lf16 = make_parabolic(ctx, nrays, 0);
    CHECK(lf16 != NULL);
    if (!lf16) return t_report("test_render_gl");
    part_b(ctx, lf16, 0);
    part_b(ctx, lf16, 1);

    /* (c) */
    double e16 = part_c(ctx, lf16, "uv16");
    if (e16 < 0) {
        printf("(c) skipped: examples/floor-wall.scene is not there\n");
    } else {
        cls_lightfield *lf32 = make_parabolic(ctx, nrays, 32);
        CHECK(lf32 != NULL);
        double e32 = lf32 ? part_c(ctx, lf32, "uv32") : -1;
        printf("(c) GL vs CPU: %.3f %% at uv 16x16, %.3f %% at uv 32x32\n", 100 * e16, 100 * e32);
        CHECK_MSG(e16 <= 0.03 || (e32 >= 0 && e32 < e16), "basis difference does not shrink with uv: %.4f -> %.4f", e16, e32);
        CHECK(e32 >= 0 && e32 <= e16);
        cls_lf_free(lf32);
    }
    cls_lf_free(lf16);
    cls_ctx_free(ctx);
    return t_report("test_render_gl");
}
