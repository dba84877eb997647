/* test_render_cpu.c — the CPU scene renderer (render/scene.c, render/cpu.c):
 * (a) scene files: errors name file:line;
 * (b) examples/floor-wall.scene lit by a canned source of `parabolic` against the exact lamp;
 * (c) the tray's shadow: umbra, lit and penumbra pixels where the geometry puts them;
 * (d) energy: the illuminance under a lamp equals cls_lf_illuminance / cls_lamp_illuminance.
 * Prints its numbers (docs/RENDER.md quotes them). */
#include "testutil.h"
#include "lamprays.h"
#include "internal_render.h"
#include "cls_resample.h"
#include "cls_generators.h"

#include <omp.h>

static char g_examples[4096];


/* ---------------------------------------------------------------- (a) parsing */

static void expect_error(cls_ctx *ctx, const char *dir, const char *name, const char *text, long line,
                         cls_status want, const char *what) {
    char path[4096], where[4200];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    t_write_text(path, text);
    cls_scene *s = NULL;
    cls_status st = cls_scene_load(&s, ctx, path, &(cls_scene_opts){.light_override = NULL, .open_emitter = cls_lamp_open_emitter});
    const char *msg = cls_ctx_message(ctx);
    if (line > 0) snprintf(where, sizeof where, "%s:%ld: ", path, line);
    else snprintf(where, sizeof where, "%s: ", path);
    CHECK_MSG(st == want, "%s: status %d, want %d (%s)", name, (int)st, (int)want, msg);
    CHECK_MSG(strstr(msg, where) != NULL, "%s: message '%s' lacks '%s'", name, msg, where);
    CHECK_MSG(strstr(msg, what) != NULL, "%s: message '%s' lacks '%s'", name, msg, what);
    CHECK(s == NULL);
    printf("  %-14s -> %s\n", name, msg);
    cls_scene_free(s);
    cls_ctx_clear(ctx);
}

static void test_parse(cls_ctx *ctx, const char *tmp) {
    printf("(a) scene file errors\n");
    const char *cam = "camera eye 0 0 2 look 0 0 0 up 0 1 0 fov 40 res 8 8\n";
    char buf[2048];
    expect_error(ctx, tmp, "unknown.scene", "# c\ncamera eye 0 0 2 look 0 0 0 up 0 1 0 fov 40 res 8 8\nsphere 1 2 3\n", 3,
                 CLS_ERR_INPUT, "unknown statement 'sphere'");
    snprintf(buf, sizeof buf, "%squad origin 0 0 0 edge1 1 0 0 edge2 0 1\nlight lamp:disk\n", cam);
    expect_error(ctx, tmp, "short.scene", buf, 2, CLS_ERR_INPUT, "the line ends early");
    snprintf(buf, sizeof buf, "%s\n\nquad origin 0 0 nan edge1 1 0 0 edge2 0 1 0 reflectance 0.5\n", cam);
    expect_error(ctx, tmp, "nan.scene", buf, 4, CLS_ERR_INPUT, "finite");
    snprintf(buf, sizeof buf, "%squad origin 0 0 0 edge1 0 0 0 edge2 0 1 0 reflectance 0.5\n", cam);
    expect_error(ctx, tmp, "zeroedge.scene", buf, 2, CLS_ERR_INPUT, "zero length");
    snprintf(buf, sizeof buf, "%sbox min 0 0 0 max 1 1 1 reflectance 1.5\n", cam);
    expect_error(ctx, tmp, "refl.scene", buf, 2, CLS_ERR_INPUT, "reflectance must lie in [0, 1]");
    expect_error(ctx, tmp, "fov.scene", "camera eye 0 0 2 look 0 0 0 up 0 1 0 fov 180 res 8 8\n", 1, CLS_ERR_INPUT,
                 "fov must lie in (0, 180)");
    expect_error(ctx, tmp, "res.scene", "camera eye 0 0 2 look 0 0 0 up 0 1 0 fov 40 res 100000 100000\n", 1,
                 CLS_ERR_LIMIT, "exceeds the limit");
    expect_error(ctx, tmp, "res0.scene", "camera eye 0 0 2 look 0 0 0 up 0 1 0 fov 40 res 0 8\n", 1, CLS_ERR_INPUT,
                 "positive whole numbers");
    expect_error(ctx, tmp, "nocam.scene", "quad origin 0 0 0 edge1 1 0 0 edge2 0 1 0 reflectance 0.5\nlight lamp:disk\n", 0,
                 CLS_ERR_INPUT, "no camera");
    snprintf(buf, sizeof buf, "%squad origin 0 0 0 edge1 1mm 0 0 edge2 0 1cm 0 reflectance 0.5\n", cam);
    expect_error(ctx, tmp, "nolight.scene", buf, 0, CLS_ERR_INPUT, "no light");
    snprintf(buf, sizeof buf, "%slight @light position 0 0 1\n", cam);
    expect_error(ctx, tmp, "override.scene", buf, 2, CLS_ERR_INPUT, "@light");
    snprintf(buf, sizeof buf, "%slight lamp:nosuch\n", cam);
    expect_error(ctx, tmp, "lampname.scene", buf, 2, CLS_ERR_INPUT, "lamp:nosuch");
    snprintf(buf, sizeof buf, "%slight missing.cls.exr\n", cam);
    expect_error(ctx, tmp, "exr.scene", buf, 2, CLS_ERR_IO, "missing.cls.exr");
    snprintf(buf, sizeof buf, "%slight lamp:disk aim 0 0 1 up 0 0 2\n", cam);
    expect_error(ctx, tmp, "pose.scene", buf, 2, CLS_ERR_INPUT, "parallel to its aim");
    snprintf(buf, sizeof buf, "%squad origin 0 0 0 edge1 1 0 0 edge2 0 1 0 reflectance 0.5 extra\n", cam);
    expect_error(ctx, tmp, "extra.scene", buf, 2, CLS_ERR_INPUT, "unexpected 'extra'");
    snprintf(buf, sizeof buf, "%squad origin 0 0 0 edge1 1furlong 0 0 edge2 0 1 0 reflectance 0.5\n", cam);
    expect_error(ctx, tmp, "unit.scene", buf, 2, CLS_ERR_INPUT, "units: mm, cm, m");

    /* a good file: units, comments, a box's six outward faces, the pose */
    char path[4096];
    snprintf(path, sizeof path, "%s/good.scene", tmp);
    t_write_text(path, "# a comment\ncamera eye 0 -2 1 look 0 0 0 up 0 0 1 fov 45 res 32 24   # trailing\n"
                     "box min -100mm -10cm -0.1 max 0.1m 0.1 0.1 reflectance 0.25\n"
                     "light @light position 0 0 0.5 aim 1 0 0 up 0 0 1 scale 2\n");
    cls_scene *s = NULL;
    cls_status st = cls_scene_load(&s, ctx, path, &(cls_scene_opts){.light_override = "lamp:disk", .open_emitter = cls_lamp_open_emitter});
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    if (st) return;
    int w, h;
    cls_scene_resolution(s, &w, &h);
    CHECK(w == 32 && h == 24 && s->nquads == 6 && s->nlights == 1);
    for (int i = 0; i < s->nquads; i++) {
        cls_vec3 c = cls_v3_add(s->quads[i].origin, cls_v3_scale(cls_v3_add(s->quads[i].e1, s->quads[i].e2), 0.5));
        CHECK_MSG(cls_v3_dot(c, s->quads[i].normal) > 0, "box face %d normal points inward", i);
        CHECK_NEAR(cls_v3_len(c), 0.1, 1e-12);
    }
    const cls_scene_light *l = &s->lights[0];
    cls_vec3 z = cls_light_to_world_dir(l, cls_v3(0, 0, 1)), y = cls_light_to_world_dir(l, cls_v3(0, 1, 0));
    CHECK_NEAR(z.x, 1, 1e-12);
    CHECK_NEAR(y.z, 1, 1e-12);
    cls_vec3 q = cls_world_to_light_point(l, cls_light_to_world_point(l, cls_v3(0.1, 0.2, 0.3)));
    CHECK_NEAR(q.x, 0.1, 1e-12); CHECK_NEAR(q.y, 0.2, 1e-12); CHECK_NEAR(q.z, 0.3, 1e-12);
    CHECK(l->scale == 2 && l->em.radiance && !strcmp(l->spec, "lamp:disk"));
    /* the centre ray hits the box's -y face at y = -0.1 */
    cls_vec3 o, d;
    cls_scene_camera_ray(s, 32, 24, 15.5, 11.5, &o, &d);
    double t;
    int hit = cls_scene_hit(s, o, d, 0, INFINITY, &t);
    CHECK(hit >= 0 && fabs(o.y + t * d.y + 0.1) < 1e-9);
    /* a ray through a shared edge of two faces still hits the box */
    hit = cls_scene_hit(s, cls_v3(0.1, -1, 0.1), cls_v3(0, 1, 0), 0, INFINITY, &t);
    CHECK(hit >= 0 && fabs(t - 0.9) < 1e-12);
    cls_scene_free(s);
}

/* ---------------------------------------------------------------- helpers */

/* The pixel whose camera ray hits quad `quad` nearest to world point `target`. */
static void find_pixel(const cls_scene *s, int w, int h, cls_vec3 target, int quad, int *px, int *py, double *dist) {
    double best = INFINITY;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            cls_vec3 o, d;
            double t;
            cls_scene_camera_ray(s, w, h, x, y, &o, &d);
            if (cls_scene_hit(s, o, d, 0, INFINITY, &t) != quad) continue;
            double e = cls_v3_len(cls_v3_sub(cls_v3_add(o, cls_v3_scale(d, t)), target));
            if (e < best) { best = e; *px = x; *py = y; }
        }
    *dist = best;
}

/* The pixel's surface point, normal toward the camera, and reflectance. */
static int pixel_point(const cls_scene *s, int w, int h, int x, int y, cls_vec3 *P, cls_vec3 *n, double *refl) {
    cls_vec3 o, d;
    double t;
    cls_scene_camera_ray(s, w, h, x, y, &o, &d);
    int q = cls_scene_hit(s, o, d, 0, INFINITY, &t);
    if (q < 0) return -1;
    *P = cls_v3_add(o, cls_v3_scale(d, t));
    *n = s->quads[q].normal;
    if (cls_v3_dot(*n, d) > 0) *n = cls_v3_scale(*n, -1);
    *refl = s->quads[q].reflectance;
    return q;
}

static float *render(cls_ctx *ctx, const cls_scene *s, int w, int h, int sub, unsigned char *mask, double *secs) {
    cls_render_opts o = {.width = w, .height = h, .sub = sub};
    float *img = NULL;
    int ow, oh;
    double t0 = omp_get_wtime();
    cls_status st = cls_render_cpu(&img, &ow, &oh, mask, ctx, s, &o);
    *secs = omp_get_wtime() - t0;
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(st || (ow == w && oh == h));
    return img;
}

/* ---------------------------------------------------------------- (b), (c) */

#define W 80
#define H 60

static double compare(cls_ctx *ctx, const char *path, const char *exr, const char *label, int shadows_too);

static void test_floor_wall(cls_ctx *ctx, const char *tmp) {
    cls_lamp *lamp;
    if (cls_lamp_create(&lamp, ctx, "parabolic")) { CHECK_MSG(0, "%s", cls_ctx_message(ctx)); return; }
    /* the canned source: 10^6 rays of the lamp, resampled with the default options */
    double t0 = omp_get_wtime();
    lamp_rays lr = {lamp, 1000000, 0, 0, 20240611};
    cls_ray_source src = {lamp_rays_read, lamp_rays_rewind, &lr, cls_lamp_quantity(lamp), "parabolic rays", 0};
    cls_resample_opts ro;
    cls_resample_opts_default(&ro);
    cls_lightfield *lf = NULL;
    cls_resample_report rep;
    cls_status st = cls_resample_rays(&lf, ctx, &src, &ro, &rep);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    if (st) { cls_lamp_free(lamp); return; }
    char exr[4096];
    snprintf(exr, sizeof exr, "%s/render_cpu_parabolic.cls.exr", tmp);
    st = cls_lf_write_exr(ctx, exr, lf);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    printf("(b) canned parabolic: 1e6 rays, grid %d,%d,%d,%d, coverage %.4f, %.1f s\n", lf->nu, lf->nv, lf->ns, lf->nt,
           rep.coverage, omp_get_wtime() - t0);

    char path[4200];
    snprintf(path, sizeof path, "%s/floor-wall.scene", g_examples);
    /* As the issue sizes it (0.4 m, five box sizes) the error is the canned source's own: this
     * ray path's default grid (64 st cells) gives 4.3 % at 5 box sizes on a plane
     * (docs/RESAMPLING.md); the bound guards the renderer against regressions. The issue's
     * 3 % is checked on the camera path's canned source in test_cli_camera. */
    double far = compare(ctx, path, exr, "floor-wall (lamp 0.4 m up)", 1);
    CHECK_MSG(far <= 0.06, "floor-wall: relative L2 %.2f %% > 6 %%", 100 * far);
    /* the same scene in the near field, examples/floor-wall-near.scene: lamp 0.1 m up */
    snprintf(path, sizeof path, "%s/floor-wall-near.scene", g_examples);
    double nearv = compare(ctx, path, exr, "floor-wall near (lamp 0.1 m up)", 0);
    CHECK_MSG(nearv <= 0.03, "floor-wall near: relative L2 %.2f %% > 3 %%", 100 * nearv);
    cls_lf_free(lf);
    cls_lamp_free(lamp);
}

/* Renders the scene with the exact lamp and with the canned source `exr`; prints and
 * returns the relative L2 on the lit pixels; with `shadows_too` runs the shadow checks (c). */
static double compare(cls_ctx *ctx, const char *path, const char *exr, const char *label, int shadows_too) {
    cls_status st;
    cls_scene *se = NULL, *sc = NULL;
    if ((st = cls_scene_load(&se, ctx, path, &(cls_scene_opts){.light_override = "lamp:parabolic", .open_emitter = cls_lamp_open_emitter})) || (st = cls_scene_load(&sc, ctx, path, &(cls_scene_opts){.light_override = exr, .open_emitter = cls_lamp_open_emitter}))) {
        CHECK_MSG(0, "%s", cls_ctx_message(ctx));
        cls_scene_free(se);
        return 1;
    }
    static unsigned char mask[W * H];
    double te, tc;
    /* the exact lamp at sub 1: 64 x 64 points per face (0.25 % in the beam, measured in (d)) */
    float *ie = render(ctx, se, W, H, 1, mask, &te);
    float *ic = render(ctx, sc, W, H, 2, NULL, &tc);
    if (!ie || !ic) { free(ie); free(ic); cls_scene_free(se); cls_scene_free(sc); return 1; }
    double mx = 0;
    int seen = 0;
    for (int i = 0; i < W * H; i++) { if (ie[i] > mx) mx = ie[i]; seen += mask[i]; }
    double num = 0, den = 0;
    int lit = 0;
    for (int i = 0; i < W * H; i++)
        if (ie[i] > 0.01 * mx) { num += (ic[i] - ie[i]) * (ic[i] - (double)ie[i]); den += (double)ie[i] * ie[i]; lit++; }
    double rel = sqrt(num / den);
    printf("(b) %s\n    %dx%d: exact lamp %.2f s, canned %.2f s; %d pixels see a surface, %d lit (> 1 %% of max %.1f cd/m^2)\n", label, W, H,
           te, tc, seen, lit, mx);
    printf("    relative L2 canned vs exact on the lit pixels: %.2f %%\n", 100 * rel);
    CHECK(seen > W * H / 2);

    /* (c) the tray's shadow. Its edge x = 0 at z = 0.16 m lies under the lamp's axis, so the
     * floor at x = 0 sees half the aperture; at x = 0.08 the tray (0 <= x <= 0.15, |y| <= 0.15,
     * z 0.13..0.16) hides the whole aperture (radius 0.04 at z = 0.388); at x = -0.06 no line
     * to the aperture meets it (it passes z = 0.16 at x <= 0.0048 - ... < 0). */
    if (!shadows_too) { free(ie); free(ic); cls_scene_free(se); cls_scene_free(sc); return rel; }
    printf("(c) shadow pixels (floor-wall, %dx%d): value / unshadowed\n", W, H);
    struct { const char *name; cls_vec3 p; double lo, hi; } cases[3] = {
        {"umbra", {0.08, 0, 0}, -1, 0.05}, {"lit", {-0.06, 0, 0}, 0.95, 2}, {"penumbra", {0, 0, 0}, 0.10, 0.90}};
    for (int c = 0; c < 3; c++) {
        int x = -1, y = -1;
        double dist;
        find_pixel(se, W, H, cases[c].p, 0, &x, &y, &dist);
        CHECK_MSG(dist < 0.02, "%s: nearest floor pixel %.3f m from the point", cases[c].name, dist);
        if (x < 0) continue;
        cls_vec3 P, n;
        double refl;
        pixel_point(se, W, H, x, y, &P, &n, &refl);
        /* the same point without the occluder: no shadow rays (only the tray can block here) */
        double ue = refl / CLS_PI * cls_render_light_illuminance(se, &se->lights[0], P, n, 1, 0);
        double uc = refl / CLS_PI * cls_render_light_illuminance(sc, &sc->lights[0], P, n, 2, 0);
        double fe = ie[y * W + x] / ue, fc = ic[y * W + x] / uc;
        printf("    %-8s pixel (%2d,%2d) at (%+.3f, %+.3f) m: exact %8.1f / %8.1f = %.3f, canned %8.1f / %8.1f = %.3f\n",
               cases[c].name, x, y, P.x, P.y, ie[y * W + x], ue, fe, ic[y * W + x], uc, fc);
        CHECK_MSG(ue > 0.05 * mx, "%s: the point is not in the beam", cases[c].name);
        if (cases[c].lo < 0) {
            CHECK(fe <= cases[c].hi && fc <= cases[c].hi);
        } else if (cases[c].hi > 1) {
            CHECK(fe >= cases[c].lo && fc >= cases[c].lo);
        } else {
            CHECK(fe > cases[c].lo && fe < cases[c].hi && fc > cases[c].lo && fc < cases[c].hi);
        }
    }
    free(ie);
    free(ic);
    cls_scene_free(se);
    cls_scene_free(sc);
    return rel;
}

/* ---------------------------------------------------------------- (d) energy */

static void test_energy(cls_ctx *ctx, const char *tmp, const char *lamp_name) {
    char path[4096];
    snprintf(path, sizeof path, "%s/energy.scene", tmp);
    /* a 4 m floor 0.5 m under the lamp, looked at from straight above (the lamp is no geometry) */
    t_write_text(path, "camera eye 0 0 3 look 0 0 0 up 0 1 0 fov 30 res 33 33\n"
                     "quad origin -2 -2 0 edge1 4 0 0 edge2 0 4 0 reflectance 0.8\n"
                     "light @light position 0 0 0.5 aim 0 0 -1\n");
    char spec[64];
    snprintf(spec, sizeof spec, "lamp:%s", lamp_name);
    cls_scene *s = NULL;
    if (cls_scene_load(&s, ctx, path, &(cls_scene_opts){.light_override = spec, .open_emitter = cls_lamp_open_emitter})) { CHECK_MSG(0, "%s", cls_ctx_message(ctx)); return; }
    /* the canned source of the same lamp, from 2e5 rays (the comparison is with its own
     * cls_lf_illuminance, so noise does not matter) */
    lamp_rays lr = {(cls_lamp *)s->lights[0].em.self, 200000, 0, 0, 20240611};
    cls_ray_source src = {lamp_rays_read, lamp_rays_rewind, &lr, CLS_LUMINANCE, "rays", 0};
    cls_resample_opts ro;
    cls_resample_opts_default(&ro);
    cls_lightfield *lf = NULL;
    if (cls_resample_rays(&lf, ctx, &src, &ro, NULL)) { CHECK_MSG(0, "%s", cls_ctx_message(ctx)); cls_scene_free(s); return; }
    double secs;
    float *ie = render(ctx, s, 33, 33, 2, NULL, &secs);
    /* swap the light's source for the canned one (same pose) */
    cls_emitter keep = s->lights[0].em;
    s->lights[0].em = (cls_emitter){0};
    s->lights[0].lf = lf;
    s->lights[0].box = lf->box;
    float *ic = render(ctx, s, 33, 33, 2, NULL, &secs);
    cls_vec3 P, n;
    double refl;
    int q = pixel_point(s, 33, 33, 16, 16, &P, &n, &refl);
    CHECK(q == 0 && fabs(P.x) < 1e-9 && fabs(P.y) < 1e-9);
    /* the lamp frame: the point lies 0.5 m along +z, and the floor's normal faces -z */
    cls_vec3 pl = cls_world_to_light_point(&s->lights[0], P), nl = cls_world_to_light_dir(&s->lights[0], n);
    double Ee = cls_lamp_illuminance(keep.self, pl, nl), Ec = cls_lf_illuminance(lf, pl, nl, 2);
    if (ie && ic) {
        double re = ie[16 * 33 + 16] * CLS_PI / refl, rc = ic[16 * 33 + 16] * CLS_PI / refl;
        printf("(d) %s 0.5 m above a floor, E below it: exact render %.3f lx vs cls_lamp_illuminance %.3f (%+.3f %%); "
               "canned render %.3f vs cls_lf_illuminance %.3f (%+.2e)\n",
               lamp_name, re, Ee, 100 * (re / Ee - 1), rc, Ec, rc / Ec - 1);
        CHECK_REL(re, Ee, 0.01);
        CHECK_REL(rc, Ec, 1e-5); /* float image; the quadrature is the same one */
    }
    s->lights[0].em = keep;
    free(ie);
    free(ic);
    cls_scene_free(s); /* frees lf too */
}

int main(void) {
    double t0 = omp_get_wtime();
    snprintf(g_examples, sizeof g_examples, "%s", __FILE__);
    char *sl = strrchr(g_examples, '/');
    if (sl) *sl = '\0'; /* tests */
    sl = strrchr(g_examples, '/');
    if (sl) strcpy(sl, "/examples"); else strcpy(g_examples, "../examples");
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    const char *tmp = t_tmpdir();
    test_parse(ctx, tmp);
    test_energy(ctx, tmp, "parabolic");
    test_energy(ctx, tmp, "disk");
    test_floor_wall(ctx, tmp);
    cls_ctx_free(ctx);
    printf("total %.1f s\n", omp_get_wtime() - t0);
    return t_report("test_render_cpu");
}
