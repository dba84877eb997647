/* The pbrt exports. Near field: projection lights, one per uv sample, whose summed intensity
 * (looked up as pbrt does, nearest pixel) is the light field's far field; frames are
 * right-handed with z along each face's outward normal. Then both exports as pbrt-v4 itself
 * would read them: the files written by cls_export_pbrt_nearfield and
 * cls_export_pbrt_goniometric are parsed and looked up through a re-implementation of
 * pbrt-v4's own code, written from its source (mmp/pbrt-v4, src/pbrt/lights.cpp:
 * ProjectionLight::Create, ProjectionLight::I, GoniometricLight::Create, GoniometricLight::I;
 * src/pbrt/util/math.cpp: EqualAreaSphereToSquare; src/pbrt/util/image.h:
 * LookupNearestChannel; src/pbrt/scene.cpp: ConcatTransform), not through ours, on the
 * slide projector, whose far field is not symmetric, so a mirrored image shows. */
#include "cls_acquire.h"
#include "cls_export.h"
#include "cls_generators.h"
#include "testutil.h"

/* A light field holding the exact lamp's radiance at every node (nu x nu x ns x ns). */
static cls_lightfield *exact_lf(cls_ctx *ctx, const char *name, int nu, int ns, cls_lamp **lamp_out) {
    cls_lamp *lamp;
    CHECK(cls_lamp_create(&lamp, ctx, name) == CLS_OK);
    cls_box b = cls_lamp_box(lamp);
    double half = 0.5 * cls_box_size(b), cz = 0.5 * (b.min.z + b.max.z);
    cls_lf_params p = {0};
    p.nu = p.nv = nu; p.ns = p.nt = ns;
    p.box.min = cls_v3(-half, -half, cz - half);
    p.box.max = cls_v3(half, half, cz + half);
    for (int k = 0; k < CLS_SLABS; k++) { p.st_tan[k][0] = -1.6; p.st_tan[k][1] = 1.6; p.st_tan[k][2] = -1.6; p.st_tan[k][3] = 1.6; }
    cls_lightfield *lf;
    CHECK(cls_lf_create(&lf, ctx, &p) == CLS_OK);
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &lf->slab[k];
        int a1 = (sl->axis + 1) % 3, a2 = (sl->axis + 2) % 3;
        for (int iv = 0; iv < lf->nv; iv++)
            for (int iu = 0; iu < lf->nu; iu++)
                for (int it = 0; it < lf->nt; it++)
                    for (int is = 0; is < lf->ns; is++) {
                        double u = sl->u0 + (iu + 0.5) * (sl->u1 - sl->u0) / lf->nu, v = sl->v0 + (iv + 0.5) * (sl->v1 - sl->v0) / lf->nv;
                        double s = sl->s0 + (is + 0.5) * (sl->s1 - sl->s0) / lf->ns, t = sl->t0 + (it + 0.5) * (sl->t1 - sl->t0) / lf->nt;
                        cls_vec3 x = cls_v3(0, 0, 0), d = cls_v3(0, 0, 0);
                        cls_v3_set(&x, sl->axis, sl->w); cls_v3_set(&x, a1, u); cls_v3_set(&x, a2, v);
                        cls_v3_set(&d, sl->axis, sl->sign * sl->h); cls_v3_set(&d, a1, s - u); cls_v3_set(&d, a2, t - v);
                        lf->L[k][cls_lf_index(lf, iu, iv, is, it)] = (float)cls_lamp_radiance(lamp, x, cls_v3_norm(d));
                    }
    }
    *lamp_out = lamp;
    return lf;
}

/* ---------------------------------------------------------------- pbrt-v4, re-implemented */

/* LookupNearestChannel (image.h): pixel (int(u W), int(v H)), WrapMode::Clamp; row 0 is the
 * image's first scanline. */
static double pbrt_lookup_nearest(const float *img, int W, int H, double u, double v) {
    int px = (int)(u * W), py = (int)(v * H);
    if (px < 0) px = 0;
    if (py < 0) py = 0;
    if (px > W - 1) px = W - 1;
    if (py > H - 1) py = H - 1;
    return img[(size_t)py * W + px];
}

/* ProjectionLight::I for a lamp-frame unit direction w. The light's frame is the CTM at
 * LightSource (here: ConcatTransform M, column-major, onto the identity) times
 * Scale(1, -1, 1) (ProjectionLight::Create); screenFromLight = Perspective(fov): (x / (z tan),
 * y / (z tan)); w.z < hither (1e-3) or outside the screen bounds [-1, 1]^2 (square image) is
 * dark; uv = Bounds2::Offset; I = scale (1) times the pixel. */
static double pbrt_projection_I(const float *img, int W, int H, double fov_deg, const double M[16], cls_vec3 w, int flip_y) {
    cls_vec3 wl = cls_v3(w.x * M[0] + w.y * M[1] + w.z * M[2], w.x * M[4] + w.y * M[5] + w.z * M[6],
                         w.x * M[8] + w.y * M[9] + w.z * M[10]); /* the rotation's transpose: light space */
    if (flip_y) wl.y = -wl.y;                                     /* Scale(1, -1, 1) */
    if (wl.z < 1e-3) return 0;
    double t = tan(fov_deg * CLS_PI / 360), sx = wl.x / (wl.z * t), sy = wl.y / (wl.z * t);
    if (!(sx >= -1 && sx <= 1 && sy >= -1 && sy <= 1)) return 0;
    return pbrt_lookup_nearest(img, W, H, 0.5 * (sx + 1), 0.5 * (sy + 1));
}

/* EqualAreaSphereToSquare (math.cpp), with the exact arctangent in place of pbrt's
 * polynomial (they agree to about 1e-6). */
static void pbrt_sphere_to_square(cls_vec3 d, double *uo, double *vo) {
    double x = fabs(d.x), y = fabs(d.y), z = fabs(d.z);
    double r = sqrt(fmax(0.0, 1 - z));
    double a = fmax(x, y), b = fmin(x, y);
    b = a == 0 ? 0 : b / a;
    double phi = atan(b) * 2 / CLS_PI;
    if (x < y) phi = 1 - phi;
    double v = phi * r, u = r - v;
    if (d.z < 0) {
        double tmp = u;
        u = 1 - v;
        v = 1 - tmp;
    }
    u = copysign(u, d.x);
    v = copysign(v, d.y);
    *uo = 0.5 * (u + 1);
    *vo = 0.5 * (v + 1);
}

/* GoniometricLight::I: the light frame times swapYZ (GoniometricLight::Create), then
 * EqualAreaSphereToSquare and LookupNearestChannel; scale 1 (the snippet's). */
static double pbrt_goniometric_I(const float *img, int N, cls_vec3 w) {
    double u, v;
    pbrt_sphere_to_square(cls_v3_norm(cls_v3(w.x, w.z, w.y)), &u, &v);
    return pbrt_lookup_nearest(img, N, N, u, v);
}

typedef struct pbrt_light { double M[16], fov; float *img; int w, h; } pbrt_light;

/* The projection lights of a near-field snippet: each AttributeBegin block's ConcatTransform,
 * filename and fov, the image read as written. Returns the count (0 on a parse failure). */
static int read_nearfield(cls_ctx *ctx, const char *scene, const char *dir, pbrt_light **out) {
    size_t len = 0;
    char *text = t_read_file(scene, &len);
    *out = NULL;
    if (!text) return 0;
    int n = 0, cap = 0, bad = 0;
    pbrt_light *L = NULL;
    for (char *p = strstr(text, "ConcatTransform ["); p && !bad; p = strstr(p + 1, "ConcatTransform [")) {
        if (n == cap) { cap = cap ? 2 * cap : 64; L = realloc(L, (size_t)cap * sizeof *L); }
        pbrt_light *q = &L[n];
        char *e = p + strlen("ConcatTransform [");
        for (int i = 0; i < 16; i++) q->M[i] = strtod(e, &e);
        char *f = strstr(e, "\"string filename\" [ \""), name[512];
        char *g = strstr(e, "\"float fov\" [");
        if (!f || !g || sscanf(f + strlen("\"string filename\" [ \""), "%511[^\"]", name) != 1) { bad = 1; break; }
        q->fov = strtod(g + strlen("\"float fov\" ["), NULL);
        char path[2048];
        snprintf(path, sizeof path, "%s/%s", dir, name);
        if (cls_image_read_exr(&q->img, &q->w, &q->h, ctx, path) != CLS_OK) { bad = 1; break; }
        n++;
    }
    free(text);
    if (bad) { for (int i = 0; i < n; i++) free(L[i].img); free(L); return 0; }
    *out = L;
    return n;
}

/* Both exports of the lamp's exact light field, looked up as pbrt-v4 would, against the
 * canned source's own far field (cls_lf_intensity). */
static void through_pbrt(cls_ctx *ctx, const char *name, int gonio_res, double max_near, double max_gonio) {
    cls_lamp *lamp;
    cls_lightfield *lf = exact_lf(ctx, name, 12, 48, &lamp);
    char dir[1200], prefix[1300], scene[1400], gscene[1400];
    snprintf(dir, sizeof dir, "%s/pbrt_%s", t_tmpdir(), name);
    t_rm_tree(dir);
    mkdir(dir, 0755);
    snprintf(prefix, sizeof prefix, "%s/lamp", dir);
    CHECK_MSG(cls_export_pbrt_nearfield(ctx, prefix, lf, CLS_PBRT_NEAR_RES, name) == CLS_OK, "%s", cls_ctx_message(ctx));
    cls_farfield *ff = NULL;
    CHECK(cls_farfield_from_lightfield(&ff, ctx, lf, 1.0, 0.5) == CLS_OK);
    CHECK_MSG(cls_export_pbrt_goniometric(ctx, prefix, ff, gonio_res, name) == CLS_OK, "%s", cls_ctx_message(ctx));
    snprintf(scene, sizeof scene, "%s-nearfield.pbrt", prefix);
    snprintf(gscene, sizeof gscene, "%s.pbrt", prefix);
    pbrt_light *L = NULL;
    int n = read_nearfield(ctx, scene, dir, &L);
    CHECK_MSG(n > 0, "%s: no projection lights read from %s", name, scene);
    size_t glen = 0;
    char *gtext = t_read_file(gscene, &glen);
    CHECK(gtext && strstr(gtext, "lamp-goniometric.exr"));
    free(gtext);
    char gimg[1500];
    snprintf(gimg, sizeof gimg, "%s-goniometric.exr", prefix);
    float *G = NULL;
    int gw = 0, gh = 0;
    CHECK(cls_image_read_exr(&G, &gw, &gh, ctx, gimg) == CLS_OK && gw == gh);
    /* directions where the lamp sends light: gamma <= 60 deg */
    double num = 0, numf = 0, numg = 0, den = 0;
    for (int g = 0; g <= 60; g += 2)
        for (int c = 0; c < 360; c += 5) {
            cls_vec3 w = cls_dir_from_cgamma(c, g);
            double I = cls_lf_intensity(lf, w, 2), J = 0, Jf = 0;
            for (int i = 0; i < n; i++) {
                J += pbrt_projection_I(L[i].img, L[i].w, L[i].h, L[i].fov, L[i].M, w, 1);
                Jf += pbrt_projection_I(L[i].img, L[i].w, L[i].h, L[i].fov, L[i].M, w, 0); /* as if pbrt did not flip */
            }
            double Gi = G ? pbrt_goniometric_I(G, gw, w) : 0;
            num += (J - I) * (J - I);
            numf += (Jf - I) * (Jf - I);
            numg += (Gi - I) * (Gi - I);
            den += I * I;
        }
    double rel = sqrt(num / den), relf = sqrt(numf / den), relg = sqrt(numg / den);
    printf("%s through pbrt-v4's lookups: %d projection lights %.4f (with pbrt's y flip undone: %.4f), goniometric %d^2 %.4f\n",
           name, n, rel, relf, gw, relg);
    CHECK_MSG(rel <= max_near, "%s: near field %.4f", name, rel);
    CHECK_MSG(relg <= max_gonio, "%s: goniometric %.4f", name, relg);
    if (!strcmp(name, "projector")) CHECK_MSG(relf > 4 * rel, "%s: the flip must matter on an asymmetric lamp (%.4f vs %.4f)", name, relf, rel);
    for (int i = 0; i < n; i++) free(L[i].img);
    free(L);
    free(G);
    cls_farfield_free(ff);
    cls_lf_free(lf);
    cls_lamp_free(lamp);
}

int main(void) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_lamp *lamp;
    cls_lightfield *lf = exact_lf(ctx, "parabolic", 12, 48, &lamp);
    cls_pbrt_projector *pr = NULL;
    size_t n = 0;
    double dropped = 0;
    CHECK(cls_pbrt_projectors(&pr, &n, &dropped, ctx, lf, 256, 1e-4) == CLS_OK);
    double flux = NAN, sum = 0;
    CHECK(cls_lf_total_flux(&flux, ctx, lf) == CLS_OK);
    for (size_t i = 0; i < n; i++) sum += pr[i].flux;
    printf("%zu projection lights, %.6g lm of %.6g (dropped %.3g lm)\n", n, sum, flux, dropped);
    CHECK(n > 0);
    CHECK_REL(sum + dropped, flux, 1e-9);
    CHECK(dropped < 1e-3 * flux);
    for (size_t i = 0; i < n; i++) {
        cls_vec3 c = cls_v3_cross(pr[i].x, pr[i].y);
        CHECK_NEAR(cls_v3_dot(c, pr[i].z), 1, 1e-12);
    }
    /* Reference: the same reconstruction the lights express — constant in uv over each node's
       cell, bilinear in st — evaluated exactly; and, for scale, the quadrilinear intensity. */
    double num = 0, den = 0, numq = 0, denq = 0;
    for (int g = 0; g <= 60; g += 5)
        for (int c = 0; c < 360; c += 15) {
            cls_vec3 w = cls_dir_from_cgamma(c, g);
            double ref = 0;
            for (int k = 0; k < CLS_SLABS; k++) {
                const cls_slab *sl = &lf->slab[k];
                double wn = sl->sign * cls_v3_get(w, sl->axis);
                if (!(wn > 0)) continue;
                int a1 = (sl->axis + 1) % 3, a2 = (sl->axis + 2) % 3;
                double du = (sl->u1 - sl->u0) / lf->nu, dv = (sl->v1 - sl->v0) / lf->nv;
                for (int iv = 0; iv < lf->nv; iv++)
                    for (int iu = 0; iu < lf->nu; iu++) {
                        double u = sl->u0 + (iu + 0.5) * du, v = sl->v0 + (iv + 0.5) * dv;
                        ref += cls_lf_slab_lookup(lf, k, u, v, u + sl->h * cls_v3_get(w, a1) / wn, v + sl->h * cls_v3_get(w, a2) / wn) * du * dv * wn;
                    }
            }
            double J = 0, I = cls_lf_intensity(lf, w, 2);
            for (size_t i = 0; i < n; i++) J += cls_pbrt_projector_intensity(&pr[i], w);
            num += (J - ref) * (J - ref);
            den += ref * ref;
            numq += (J - I) * (J - I);
            denq += I * I;
        }
    double rel = sqrt(num / den), relq = sqrt(numq / denq);
    printf("summed projection lights (nearest pixel) vs the constant-in-uv reconstruction they express: rel L2 %.4f;\n"
           "vs the quadrilinear intensity: %.4f (the uv basis, docs/EXPORT.md)\n", rel, relq);
    CHECK(rel < 0.035);
    cls_pbrt_projectors_free(pr, n);
    cls_lf_free(lf);
    cls_lamp_free(lamp);
    /* issue 15's acceptance: the near field within 2 %, the goniometric image within 3.5 % at
       the default 256^2 (and 3 % at 512^2) */
    through_pbrt(ctx, "parabolic", CLS_PBRT_RES, 0.02, 0.035);
    through_pbrt(ctx, "projector", CLS_PBRT_RES, 0.02, 0.035);
    through_pbrt(ctx, "projector", 512, 0.02, 0.03);
    cls_ctx_free(ctx);
    return t_report("test_pbrt_nearfield");
}
