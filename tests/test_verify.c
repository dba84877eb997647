/* The verify module (verify/, cls_verify.h) on its own, with known answers: the receiver
 * planes' cell means and sizes, the relative error, the sources it opens, and the whole
 * verification of a canned source against an exact lamp, against that lamp's rays (noise
 * subtracted) and by split half. */
#include "cls_verify.h"
#include "testutil.h"

/* f(x, y) = x^2 + 3 y: the midpoint rule with k points per edge over a cell of side w
 * centred at (cx, cy) gives cx^2 + w^2 (1 - 1/k^2) / 12 + 3 cy. */
static double f_quad(const void *user, cls_vec3 p, int m) {
    (void)user; (void)m;
    return p.x * p.x + 3 * p.y;
}

static void test_receiver(void) {
    cls_receiver pl = {.z_m = 0.5, .size_m = 0.4, .n = 8, .sub = 4};
    double w = pl.size_m / pl.n;
    for (int j = 0; j < pl.n; j += 3)
        for (int i = 0; i < pl.n; i += 3) {
            cls_vec3 c = cls_receiver_point(&pl, i, j);
            CHECK_NEAR(c.x, -0.2 + (i + 0.5) * w, 1e-15);
            CHECK_NEAR(c.z, 0.5, 0);
            for (int k = 1; k <= 5; k += 2) {
                double want = c.x * c.x + w * w * (1 - 1.0 / (k * k)) / 12 + 3 * c.y;
                CHECK_NEAR(cls_receiver_cell_mean(&pl, i, j, k, f_quad, NULL), want, 1e-14);
            }
        }
    /* points per cell edge: at least 2, n K >= 256, at most 8 */
    CHECK(cls_receiver_default_sub(32) == 8);
    CHECK(cls_receiver_default_sub(64) == 4);
    CHECK(cls_receiver_default_sub(256) == 2);
    CHECK(cls_receiver_default_sub(4) == 8);
    /* side: the larger xy edge + 2 (z - top) tan 60 deg; a plane cutting the box: + 2 z tan 60 */
    cls_box b = {cls_v3(-0.1, -0.05, 0), cls_v3(0.1, 0.05, 0.2)};
    CHECK_NEAR(cls_receiver_default_size(b, 1.2), 0.2 + 2 * 1.0 * tan(CLS_PI / 3), 1e-12);
    CHECK_NEAR(cls_receiver_default_size(b, 0.1), 0.2 + 2 * 0.1 * tan(CLS_PI / 3), 1e-12);
}

static void test_rel_l2(void) {
    double a[3] = {1, 2, 2}, r[3] = {1, 2, 0};
    CHECK_NEAR(cls_rel_l2(a, r, 3), 2 / sqrt(5), 1e-15);
    CHECK_NEAR(cls_rel_l2(r, r, 3), 0, 0);
    /* a constant far-field grid is looked up as that constant everywhere */
    double I[CLS_VERIFY_FF_NC * CLS_VERIFY_FF_NG];
    for (size_t k = 0; k < sizeof I / sizeof I[0]; k++) I[k] = 7.5;
    CHECK_NEAR(cls_verify_ff_lookup(I, cls_v3_norm(cls_v3(0.3, -0.2, 0.9))), 7.5, 1e-12);
    CHECK_NEAR(cls_verify_ff_lookup(I, cls_v3(0, 0, -1)), 7.5, 1e-12);
}

/* A canned source holding the lamp's exact radiance at its nodes (cube box about the lamp's,
 * st windows |tan| <= 8), times `scale`: what the grid can represent, no rays involved. */
static cls_lightfield *exact_lf(cls_ctx *ctx, const cls_lamp *lamp, int nu, int ns, double scale) {
    const double tw = 8; /* windows to 83 deg: the grazing flux a Lambertian disk sends */
    cls_box b = cls_lamp_box(lamp);
    double half = 0.5 * cls_box_size(b);
    cls_vec3 c = cls_v3_scale(cls_v3_add(b.min, b.max), 0.5);
    cls_lf_params p = {0};
    p.nu = p.nv = nu;
    p.ns = p.nt = ns;
    p.box.min = cls_v3_sub(c, cls_v3(half, half, half));
    p.box.max = cls_v3_add(c, cls_v3(half, half, half));
    for (int k = 0; k < CLS_SLABS; k++) {
        p.st_tan[k][0] = p.st_tan[k][2] = -tw;
        p.st_tan[k][1] = p.st_tan[k][3] = tw;
    }
    cls_lightfield *lf = NULL;
    if (cls_lf_create(&lf, ctx, &p)) return NULL;
    for (int k = 0; k < CLS_SLABS; k++) {
        const cls_slab *sl = &lf->slab[k];
        for (int iv = 0; iv < lf->nv; iv++)
            for (int iu = 0; iu < lf->nu; iu++)
                for (int it = 0; it < lf->nt; it++)
                    for (int is = 0; is < lf->ns; is++) {
                        double u = sl->u0 + (iu + 0.5) * (sl->u1 - sl->u0) / lf->nu;
                        double v = sl->v0 + (iv + 0.5) * (sl->v1 - sl->v0) / lf->nv;
                        double s = sl->s0 + (is + 0.5) * (sl->s1 - sl->s0) / lf->ns;
                        double t = sl->t0 + (it + 0.5) * (sl->t1 - sl->t0) / lf->nt;
                        cls_vec3 x, d;
                        cls_slab_line(sl, u, v, s, t, &x, &d);
                        lf->L[k][cls_lf_index(lf, iu, iv, is, it)] = (float)(scale * cls_lamp_radiance(lamp, x, cls_v3_norm(d)));
                    }
    }
    return lf;
}

static void print_result(const char *what, const cls_verify_result *r) {
    printf("%s: flux %+.3f %%, far field %.2f %%, planes", what, 100 * r->flux_rel_err, 100 * r->farfield_rel_l2);
    for (int i = 0; i < r->nplanes; i++) {
        const cls_verify_plane *p = &r->planes[i];
        printf(" %.4f m: E %.2f %% (point source %.2f %%", p->z_m, 100 * p->E_rel_l2, 100 * p->E_rel_l2_ps);
        if (isfinite(p->noise_rel_l2)) printf(", noise %.2f %%, true %.2f %% <= %.2f %%", 100 * p->noise_rel_l2, 100 * p->E_true, 100 * p->E_true_hi);
        if (isfinite(p->raw_rel_l2)) printf(", raw rays %.2f %%", 100 * p->raw_rel_l2);
        printf(")%s", i + 1 < r->nplanes ? ";" : "\n");
    }
}

static void test_sources(cls_ctx *ctx) {
    cls_source s;
    CHECK(cls_source_open(&s, ctx, "lamp:disk") == CLS_OK);
    CHECK(s.kind == CLS_SRC_LAMP && s.lamp && s.quantity == CLS_LUMINANCE);
    cls_box b = cls_lamp_box(s.lamp);
    CHECK(s.box.min.x == b.min.x && s.box.max.z == b.max.z);
    cls_source_close(&s);
    CHECK(cls_source_open(&s, ctx, "lamp:nope") != CLS_OK);
    CHECK_MSG(strstr(cls_ctx_message(ctx), "disk") != NULL, "%s", cls_ctx_message(ctx)); /* the list of lamps */
    cls_source_close(&s);
    char path[4096];
    snprintf(path, sizeof path, "%s/verify-missing.cls.exr", t_tmpdir());
    unlink(path);
    CHECK(cls_source_open(&s, ctx, path) != CLS_OK);
    CHECK_MSG(strstr(cls_ctx_message(ctx), "verify-missing.cls.exr") != NULL, "%s", cls_ctx_message(ctx));
    cls_source_close(&s);
    int is_ldt = -1;
    CHECK(cls_is_farfield_file("x.LDT", &is_ldt) == 1 && is_ldt == 1);
    CHECK(cls_is_farfield_file("x.ies", &is_ldt) == 1 && is_ldt == 0);
}

/* cls_ray_source_every (core), the shares of a split: ray i of a stream of 10 carries flux i. */
typedef struct { size_t next; } ten_rays;
static cls_status ten_read(void *u, cls_ray *b, size_t max, size_t *n) {
    ten_rays *t = u;
    size_t k = 0;
    while (k < max && k < 3 && t->next < 10) { /* small blocks: the period crosses them */
        b[k] = (cls_ray){cls_v3(0, 0, 0), cls_v3(0, 0, 1), (double)t->next};
        k++;
        t->next++;
    }
    *n = k;
    return CLS_OK;
}
static cls_status ten_rewind(void *u) { ((ten_rays *)u)->next = 0; return CLS_OK; }

static void test_every(cls_ctx *ctx) {
    ten_rays t = {0};
    cls_ray_source in = {ten_read, ten_rewind, &t, CLS_LUMINANCE, "ten", 0};
    const uint64_t cases[4][2] = {{3, 1}, {2, 0}, {4, 3}, {1, 0}};
    for (int c = 0; c < 4; c++) {
        cls_ray_source sh;
        CHECK(cls_ray_source_every(&sh, ctx, &in, cases[c][0], cases[c][1]) == CLS_OK);
        for (int pass = 0; pass < 2; pass++) { /* and again after a rewind */
            CHECK(sh.rewind(sh.user) == CLS_OK);
            cls_ray b[16];
            size_t n = 0, got, m = 0;
            int ok = 1;
            while (sh.read(sh.user, b + m, 16 - m, &got) == CLS_OK && got) m += got;
            for (size_t i = 0; i < m; i++) ok &= b[i].flux == (double)(cases[c][1] + i * cases[c][0]);
            for (uint64_t i = cases[c][1]; i < 10; i += cases[c][0]) n++;
            CHECK_MSG(ok && m == n, "period %llu phase %llu: %zu rays", (unsigned long long)cases[c][0],
                      (unsigned long long)cases[c][1], m);
        }
        cls_ray_source_half_free(&sh);
    }
    cls_ray_source sh;
    CHECK(cls_ray_source_every(&sh, ctx, &in, 2, 2) == CLS_ERR_USAGE); /* phase within the period */
    CHECK(cls_ray_source_every(&sh, ctx, &in, 0, 0) == CLS_ERR_USAGE);
}

int main(void) {
    cls_ctx *ctx;
    if (cls_ctx_create(&ctx)) return 3;
    test_every(ctx);
    test_receiver();
    test_rel_l2();
    test_sources(ctx);

    /* The disk's exact node radiance on 16,16,64,64 in this box is 1.6-1.8 % off at every
     * distance (its sharp rim falls inside uv cells; docs/RESAMPLING.md, "The grid chosen
     * from the data", has 1.0-1.1 % in the resampler's tighter windows); on 8,8,16,16 it is
     * 13-15 % off. Verification must rank them so, with errors neither zero nor wild. */
    cls_lamp *lamp = NULL;
    CHECK(cls_lamp_create(&lamp, ctx, "disk") == CLS_OK);
    cls_lightfield *fine = exact_lf(ctx, lamp, 16, 64, 1), *coarse = exact_lf(ctx, lamp, 8, 16, 1);
    CHECK(fine && coarse);
    cls_source ref;
    CHECK(cls_source_open(&ref, ctx, "lamp:disk") == CLS_OK);
    cls_verify_opts vo;
    cls_verify_opts_default(&vo);
    vo.res = 32;
    cls_verify_result rf, rc, rp;
    CHECK_MSG(cls_verify_run(ctx, fine, &ref, &vo, &rf) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK_MSG(cls_verify_run(ctx, coarse, &ref, &vo, &rc) == CLS_OK, "%s", cls_ctx_message(ctx));
    print_result("exact nodes 16,16,64,64 vs lamp:disk", &rf);
    print_result("exact nodes 8,8,16,16 vs lamp:disk", &rc);
    CHECK(rf.nplanes == 4 && rf.sub == 8);
    for (int i = 0; i < 4; i++) {
        CHECK_MSG(rf.planes[i].E_rel_l2 > 0.005 && rf.planes[i].E_rel_l2 < 0.03, "plane %d: %g", i, rf.planes[i].E_rel_l2);
        CHECK(rc.planes[i].E_rel_l2 > 3 * rf.planes[i].E_rel_l2);
        CHECK(isnan(rf.planes[i].noise_rel_l2)); /* an exact reference has no noise */
        CHECK_NEAR(rf.planes[i].boxes, vo.boxes[i], 0);
    }
    /* the point source loses near the lamp and improves with distance */
    CHECK(rf.planes[0].E_rel_l2_ps > rf.planes[3].E_rel_l2_ps);
    CHECK(rf.planes[0].E_rel_l2_ps > 2 * rf.planes[0].E_rel_l2);
    CHECK(fabs(rf.flux_rel_err) < 0.02);
    /* point values instead of cell means: another number on the same plane */
    vo.sub = 0;
    CHECK(cls_verify_run(ctx, fine, &ref, &vo, &rp) == CLS_OK);
    CHECK(rp.sub == 0 && isnan(rp.planes[0].quad_rel) && rp.planes[0].E_rel_l2 != rf.planes[0].E_rel_l2);
    vo.sub = -1;

    /* Against the lamp's own rays: the rays' Poisson noise is reported, and the true error
     * with it subtracted agrees with the error against the exact lamp to within the noise. */
    char rays[4096];
    snprintf(rays, sizeof rays, "%s/verify-disk.tm25ray", t_tmpdir());
    const char *scale = getenv("CLS_TEST_SCALE");
    uint64_t n = scale && !strcmp(scale, "asan") ? 400000 : 1000000;
    CHECK_MSG(cls_lamp_write_rays(ctx, rays, lamp, n, 5, NULL, NULL) == CLS_OK, "%s", cls_ctx_message(ctx));
    cls_source rr;
    CHECK_MSG(cls_source_open(&rr, ctx, rays) == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(rr.kind == CLS_SRC_TM25);
    cls_verify_result rt;
    CHECK_MSG(cls_verify_run(ctx, fine, &rr, &vo, &rt) == CLS_OK, "%s", cls_ctx_message(ctx));
    print_result("exact nodes 16,16,64,64 vs the disk's rays", &rt);
    for (int i = 0; i < 4; i++) {
        const cls_verify_plane *p = &rt.planes[i];
        double noise = p->noise_rel_l2;
        CHECK_MSG(noise > 0 && noise < 0.05, "noise %g", noise);
        /* 32 x 32 cells of n rays: noise ~ 1/sqrt(rays per cell) in the L2 mean */
        CHECK(p->E_rel_l2 >= p->E_true && p->E_true_hi >= p->E_true);
        CHECK_MSG(fabs(p->E_true - rf.planes[i].E_rel_l2) < 2 * noise + 0.003, "plane %d: true %g vs exact %g (noise %g)", i,
                  p->E_true, rf.planes[i].E_rel_l2, noise);
    }
    CHECK(fabs(rt.flux_rel_err - rf.flux_rel_err) < 1e-3);

    /* Split half: the odd rays judge a source with half the lamp's flux (as one built from
     * the even rays), the even ones binned are the raw baseline; each half holds half the
     * flux, its noise is sqrt(2) times the whole file's, and the raw even rays differ from
     * the odd ones by their two noises alone (sqrt(2) times the odd half's). */
    cls_lightfield *half = exact_lf(ctx, lamp, 16, 64, 0.5);
    CHECK(half != NULL);
    cls_source odd, even;
    CHECK(cls_source_open(&odd, ctx, rays) == CLS_OK && cls_source_open(&even, ctx, rays) == CLS_OK);
    double f_odd = 0, f_even = 0;
    CHECK(cls_source_half(&odd, ctx, 1, &f_odd) == CLS_OK && cls_source_half(&even, ctx, 0, &f_even) == CLS_OK);
    CHECK_NEAR(f_odd / (f_odd + f_even), 0.5, 1e-9); /* equal-flux rays: exactly half */
    vo.raw = &even;
    vo.flux_in = f_even;
    cls_verify_result rs;
    CHECK_MSG(half && cls_verify_run(ctx, half, &odd, &vo, &rs) == CLS_OK, "%s", cls_ctx_message(ctx));
    print_result("split half (judged by the odd rays)", &rs);
    for (int i = 0; i < 4; i++) {
        CHECK_REL(rs.planes[i].noise_rel_l2, sqrt(2) * rt.planes[i].noise_rel_l2, 0.1);
        CHECK_REL(rs.planes[i].raw_rel_l2, sqrt(2) * rs.planes[i].noise_rel_l2, 0.1);
        CHECK_NEAR(rs.planes[i].E_true, rt.planes[i].E_true, 2 * rs.planes[i].noise_rel_l2);
    }
    CHECK_NEAR(rs.flux_rel_err, rf.flux_rel_err, 1e-6);
    cls_lf_free(half);
    cls_source_close(&odd);
    cls_source_close(&even);
    cls_source_close(&rr);
    unlink(rays);

    /* unlike quantities are refused */
    cls_lightfield *rad = exact_lf(ctx, lamp, 4, 8, 1);
    CHECK(rad != NULL);
    if (rad) {
        rad->quantity = CLS_RADIANCE;
        cls_verify_opts_default(&vo);
        CHECK(cls_verify_run(ctx, rad, &ref, &vo, &rp) == CLS_ERR_INPUT);
        CHECK(strstr(cls_ctx_message(ctx), "like with like") != NULL);
    }
    cls_lf_free(rad);
    cls_source_close(&ref);
    cls_lf_free(fine);
    cls_lf_free(coarse);
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return t_report("test_verify");
}
