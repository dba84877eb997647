/* The light field's geometry and queries against closed forms: exit faces and (u,v,s,t),
 * reconstruction at the nodes, the node etendues against the exact etendue of parallel
 * rectangles, illuminance and intensity of a uniform slab. */
#include "cls_core.h"
#include "testutil.h"

/* pi * A1 * F12 for parallel rectangles [x1,x2]x[y1,y2] and [u1,u2]x[v1,v2] at distance h
 * (Howell's catalogue, configuration C-11, by superposition over the corners). */
static double Gfun(double x, double y, double h) {
    double h2 = h * h;
    double sy = sqrt(h2 + y * y), sx = sqrt(h2 + x * x);
    return x * sy * atan(x / sy) + y * sx * atan(y / sx) - 0.5 * h2 * log(h2 + x * x + y * y);
}
static double rect_etendue(double x1, double x2, double y1, double y2, double u1, double u2, double v1, double v2, double h) {
    double xs[2] = {x1, x2}, ys[2] = {y1, y2}, us[2] = {u1, u2}, vs[2] = {v1, v2};
    double sum = 0;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++)
            for (int k = 0; k < 2; k++)
                for (int l = 0; l < 2; l++) {
                    double sign = ((i + j + k + l) % 2) ? -1 : 1;
                    sum += sign * Gfun(us[k] - xs[i], vs[l] - ys[j], h);
                }
    return 0.5 * sum; /* pi * (1/2pi) * sum */
}

/* Configuration factor from a differential area to a parallel rectangle with a corner at
 * the foot of its normal (sides a, b, distance d). */
static double corner_factor(double a, double b, double d) {
    double A = a / d, B = b / d;
    return (A / sqrt(1 + A * A) * atan(B / sqrt(1 + A * A)) + B / sqrt(1 + B * B) * atan(A / sqrt(1 + B * B))) / (2 * CLS_PI);
}

int main(void) {
    cls_ctx *ctx;
    CHECK(cls_ctx_create(&ctx) == CLS_OK);
    cls_lf_params p = {0};
    p.nu = 8; p.nv = 6; p.ns = 32; p.nt = 24;
    p.box.min = cls_v3(-0.05, -0.04, -0.02);
    p.box.max = cls_v3(0.05, 0.04, 0.03);
    p.h = 0.1;
    for (int k = 0; k < CLS_SLABS; k++) { p.st_tan[k][0] = -3; p.st_tan[k][1] = 2.5; p.st_tan[k][2] = -2; p.st_tan[k][3] = 3; }
    cls_lightfield *lf = NULL;
    CHECK(cls_lf_create(&lf, ctx, &p) == CLS_OK);
    if (!lf) return t_report("test_lightfield");

    /* exit faces and coordinates */
    double c[4];
    int inwin;
    int k = cls_lf_line_coords(lf, cls_v3(0.01, 0.02, 0), cls_v3(0, 0, 1), c, &inwin);
    CHECK(k == CLS_FACE_PZ && inwin);
    CHECK_NEAR(c[0], 0.01, 1e-12); CHECK_NEAR(c[1], 0.02, 1e-12);
    CHECK_NEAR(c[2], 0.01, 1e-12); CHECK_NEAR(c[3], 0.02, 1e-12);
    k = cls_lf_line_coords(lf, cls_v3(0, 0, 0), cls_v3(-1, 0.2, 0.1), c, &inwin);
    CHECK(k == CLS_FACE_NX && inwin);
    /* -x face: a1 = y, a2 = z; exit at x = -0.05 -> y = 0.01, z = 0.005; s = y + h*0.2 */
    CHECK_NEAR(c[0], 0.01, 1e-12); CHECK_NEAR(c[1], 0.005, 1e-12);
    CHECK_NEAR(c[2], 0.01 + 0.1 * 0.2, 1e-12); CHECK_NEAR(c[3], 0.005 + 0.1 * 0.1, 1e-12);
    CHECK(cls_lf_line_coords(lf, cls_v3(1, 1, 1), cls_v3(1, 0, 0), c, &inwin) == -1);
    /* a line through the box from outside is stored where it leaves */
    k = cls_lf_line_coords(lf, cls_v3(0, 0, -1), cls_v3(0, 0, 1), c, &inwin);
    CHECK(k == CLS_FACE_PZ);

    /* reconstruction returns the node values at the nodes */
    cls_rng rng;
    cls_rng_seed(&rng, 7);
    for (int s = 0; s < CLS_SLABS; s++)
        for (size_t i = 0; i < cls_lf_slab_cells(lf); i++) lf->L[s][i] = (float)cls_rng_uniform(&rng);
    const cls_slab *sl = &lf->slab[CLS_FACE_PY];
    int bad = 0;
    for (int n = 0; n < 200; n++) {
        int iu = (int)(cls_rng_uniform(&rng) * lf->nu), iv = (int)(cls_rng_uniform(&rng) * lf->nv);
        int is = (int)(cls_rng_uniform(&rng) * lf->ns), it = (int)(cls_rng_uniform(&rng) * lf->nt);
        double u = sl->u0 + (iu + 0.5) * (sl->u1 - sl->u0) / lf->nu, v = sl->v0 + (iv + 0.5) * (sl->v1 - sl->v0) / lf->nv;
        double s = sl->s0 + (is + 0.5) * (sl->s1 - sl->s0) / lf->ns, t = sl->t0 + (it + 0.5) * (sl->t1 - sl->t0) / lf->nt;
        double L = cls_lf_slab_lookup(lf, CLS_FACE_PY, u, v, s, t);
        if (fabs(L - lf->L[CLS_FACE_PY][cls_lf_index(lf, iu, iv, is, it)]) > 1e-6) bad++;
    }
    CHECK_MSG(bad == 0, "%d node lookups differ", bad);
    /* outside the st window: zero */
    CHECK(cls_lf_slab_lookup(lf, CLS_FACE_PY, 0, 0, sl->s1 + 1e-6, 0) == 0);

    /* a uniform field: flux = L * exact etendue of face x window for every slab */
    for (int s = 0; s < CLS_SLABS; s++)
        for (size_t i = 0; i < cls_lf_slab_cells(lf); i++) lf->L[s][i] = 2.0f;
    cls_etendue *et = NULL;
    CHECK(cls_lf_etendue_table(&et, ctx, lf) == CLS_OK);
    if (!et) return t_report("test_lightfield");
    double flux = cls_lf_flux(lf, et), exact = 0;
    for (int s = 0; s < CLS_SLABS; s++) {
        const cls_slab *b = &lf->slab[s];
        double e = rect_etendue(b->u0, b->u1, b->v0, b->v1, b->s0, b->s1, b->t0, b->t1, b->h);
        const float *g = et->G[s];
        double sum = 0;
        for (size_t i = 0; i < cls_lf_slab_cells(lf); i++) sum += g[i];
        CHECK_REL(sum, e, 1e-5);
        exact += 2.0 * e;
    }
    /* the two-point Gauss rule of each hat: 8.7e-7 (each hat piece's centroid in two parts,
     * the rule before it, was 4.5e-5 off) */
    CHECK_REL(flux, exact, 1e-5);
    printf("uniform field: flux %.9g, exact %.9g, rel %.2e\n", flux, exact, (flux - exact) / exact);
    /* node by node: the table's rule against a near-exact reference, the centroid rule with
     * 8 and 16 parts a hat piece extrapolated (its error falls as 1/parts^2: (4 G16 - G8) / 3):
     * the two-point Gauss rule 5.8e-4 at worst, the 2-part centroid rule it replaced 4.6e-3.
     * Then, since the table is tabulated and interpolated (lf_query.c), against the direct
     * sum with its own rule, to float rounding. */
    const float *g = et->G[CLS_FACE_PZ];
    float *r8 = cls_lf_etendue_reference(lf, CLS_FACE_PZ, 8), *r16 = cls_lf_etendue_reference(lf, CLS_FACE_PZ, 16);
    float *own = cls_lf_etendue_reference(lf, CLS_FACE_PZ, 0);
    CHECK(r8 && r16 && own);
    double worst_ref = 0, worst_own = 0;
    for (size_t i = 0; r8 && r16 && own && i < cls_lf_slab_cells(lf); i++) {
        double R = (4.0 * r16[i] - r8[i]) / 3.0, dr = fabs(g[i] - R) / R, dn = fabs(g[i] - own[i]) / own[i];
        if (dr > worst_ref) worst_ref = dr;
        if (dn > worst_own) worst_own = dn;
    }
    printf("node etendue: worst relative difference to the extrapolated 8/16-part quadrature %.2e, to the direct sum "
           "of the table's own rule %.2e\n", worst_ref, worst_own);
    CHECK(worst_ref < 1e-3 && worst_own < 1e-6);
    free(r8);
    free(r16);
    free(own);
    cls_etendue_free(et);

    /* illuminance above the +z face from the uniform field (only the +z face is seen from
     * a point straight above the box centre): E = pi L F with the corner factors */
    double d = 0.5, a = 0.05, b = 0.04;
    cls_vec3 P = cls_v3(0, 0, 0.03 + d);
    double E = cls_lf_illuminance(lf, P, cls_v3(0, 0, -1), 4);
    double Eex = 2.0 * CLS_PI * 4 * corner_factor(a, b, d);
    CHECK_REL(E, Eex, 1e-3);
    printf("uniform field: E %.9g exact %.9g\n", E, Eex);
    /* intensity along +z: L * face area */
    double I = cls_lf_intensity(lf, cls_v3(0, 0, 1), 2);
    CHECK_REL(I, 2.0 * 0.1 * 0.08, 1e-9);
    /* oblique, still inside every window it leaves through: L * projected area of the box */
    cls_vec3 w = cls_v3_norm(cls_v3(0.5, -0.6, 0.7));
    double proj = 0.1 * 0.08 * fabs(w.z) + 0.08 * 0.05 * fabs(w.x) + 0.1 * 0.05 * fabs(w.y);
    CHECK_REL(cls_lf_intensity(lf, w, 2), 2.0 * proj, 1e-9);
    CHECK_NEAR(cls_lf_radiance(lf, cls_v3(0, 0, 0), w), 2.0, 1e-6);

    /* bad parameters */
    cls_lightfield *bad_lf = NULL;
    cls_lf_params q = p;
    q.ns = 1;
    CHECK(cls_lf_create(&bad_lf, ctx, &q) == CLS_ERR_USAGE && bad_lf == NULL);
    q = p;
    q.box.max.x = q.box.min.x;
    CHECK(cls_lf_create(&bad_lf, ctx, &q) == CLS_ERR_USAGE);
    q = p;
    q.nu = q.nv = q.ns = q.nt = 4096;
    CHECK(cls_lf_create(&bad_lf, ctx, &q) == CLS_ERR_LIMIT);
    CHECK(strstr(cls_ctx_message(ctx), "limit") != NULL);

    /* photometric angles */
    /* LM-63: C counter-clockwise seen from above the luminaire (-z side): C90 along -y */
    cls_vec3 dz = cls_dir_from_cgamma(90, 90);
    CHECK_NEAR(dz.y, -1, 1e-12);
    CHECK_NEAR(dz.x, 0, 1e-12);
    double C, G;
    cls_dir_to_cgamma(cls_v3(-1, 0, -1), &C, &G);
    CHECK_NEAR(C, 180, 1e-9);
    CHECK_NEAR(G, 135, 1e-9);
    cls_dir_to_cgamma(cls_v3(0, 1, 0.2), &C, &G);
    CHECK_NEAR(C, 270, 1e-9);
    for (int c = 0; c < 360; c += 15)
        for (int g = 5; g < 180; g += 20) {
            cls_dir_to_cgamma(cls_dir_from_cgamma(c, g), &C, &G);
            CHECK_NEAR(C, c, 1e-9);
            CHECK_NEAR(G, g, 1e-9);
        }

    cls_lf_free(lf);
    cls_ctx_free(ctx);
    return t_report("test_lightfield");
}
