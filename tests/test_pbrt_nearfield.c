/* The pbrt near-field export: projection lights, one per uv sample, whose summed intensity
 * (looked up as pbrt does, nearest pixel) is the light field's far field; frames are
 * right-handed with z along each face's outward normal. */
#include "cls_export.h"
#include "cls_generators.h"
#include "testutil.h"

int main(void) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_lamp *lamp;
    CHECK(cls_lamp_create(&lamp, ctx, "parabolic") == CLS_OK);
    cls_box b = cls_lamp_box(lamp);
    double half = 0.5 * cls_box_size(b), cz = 0.5 * (b.min.z + b.max.z);
    cls_lf_params p = {0};
    p.nu = p.nv = 12; p.ns = p.nt = 48;
    p.box.min = cls_v3(-half, -half, cz - half);
    p.box.max = cls_v3(half, half, cz + half);
    for (int k = 0; k < CLS_SLABS; k++) { p.st_tan[k][0] = -1.6; p.st_tan[k][1] = 1.6; p.st_tan[k][2] = -1.6; p.st_tan[k][3] = 1.6; }
    cls_lightfield *lf;
    CHECK(cls_lf_create(&lf, ctx, &p) == CLS_OK);
    /* the exact lamp's radiance at every node */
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
    cls_ctx_free(ctx);
    return t_report("test_pbrt_nearfield");
}
