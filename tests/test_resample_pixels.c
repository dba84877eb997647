/* cls_resample_pixels against the exact lamps: frames rendered in memory from the exact
 * radiance through a rig with distortion and vignetting (rate = S V L, no noise), from
 * directions on a fine cap about +z plus a coarser sphere (Fibonacci points); the light
 * field's flux and its near-field illuminance 2 box sizes above the box are compared with
 * the lamp's exact values. Also: bad input (a window outside the sensor, no frames, no
 * usable pixel). */
#include "cls_core.h"
#include "cls_resample.h"
#include "cls_generators.h"
#include "testutil.h"

#include <omp.h>
#include <sys/resource.h>

typedef struct tframe {
    double a, b;
    int roi[4];
    float *rate, *var;
} tframe;

typedef struct tsource {
    tframe *f;
    size_t n;
    size_t gets;
} tsource;

static cls_status t_get(void *user, cls_ctx *tctx, size_t i, cls_pixel_frame *f) {
    tsource *s = user;
    (void)tctx;
#pragma omp atomic
    s->gets++;
    f->outer_deg = s->f[i].a;
    f->inner_deg = s->f[i].b;
    memcpy(f->roi, s->f[i].roi, sizeof f->roi);
    f->rate = s->f[i].rate;
    f->var = s->f[i].var;
    f->opaque = NULL;
    return CLS_OK;
}

static void t_release(void *user, cls_pixel_frame *f) { (void)user; (void)f; }

/* A source whose frame 2 cannot be read. */
static cls_status t_get_fail(void *user, cls_ctx *tctx, size_t i, cls_pixel_frame *f) {
    if (i == 2) return cls_error(tctx, CLS_ERR_IO, "frame_0002.exr", 0, "cannot open the file");
    return t_get(user, tctx, i, f);
}

static void free_frames(tsource *s) {
    for (size_t i = 0; i < s->n; i++) { free(s->f[i].rate); free(s->f[i].var); }
    free(s->f);
    s->f = NULL;
    s->n = 0;
}

static double peak_rss_mib(void) {
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return ru.ru_maxrss / 1024.0;
}

/* Fibonacci points on the cap gamma <= cap_deg about +z with spacing step_deg. */
static size_t fib_cap(cls_vec3 *out, double cap_deg, double step_deg) {
    double zc = cos(cap_deg * CLS_PI / 180), st = step_deg * CLS_PI / 180;
    size_t n = (size_t)lround(2 * CLS_PI * (1 - zc) / (st * st));
    if (n < 1) n = 1;
    double ga = CLS_PI * (3 - sqrt(5.0));
    for (size_t i = 0; out && i < n; i++) {
        double z = 1 - (1 - zc) * (i + 0.5) / n, r = sqrt(1 - z * z), ph = ga * i;
        out[i] = cls_v3(r * cos(ph), r * sin(ph), z);
    }
    return n;
}

/* The test rig: nominal 640x480, f = 800 px at 0.8 m, with distortion, vignetting, S = 40,
 * a small lamp offset and a geometry covariance. */
static void test_rig(cls_rig *rig) {
    cls_rig_nominal(rig, 640, 480, 800, 0.8);
    rig->p[CLS_RIG_K1] = -0.08;
    rig->p[CLS_RIG_K2] = 0.02;
    rig->p[CLS_RIG_P1] = 2e-4;
    rig->p[CLS_RIG_P2] = -1e-4;
    rig->p[CLS_RIG_VIG1] = -0.15;
    rig->p[CLS_RIG_VIG2] = 0.03;
    rig->p[CLS_RIG_PHOT_SCALE] = 40.0;
    rig->p[CLS_RIG_LAMP_X] = 0.0005;
    rig->p[CLS_RIG_LAMP_Y] = -0.001;
    rig->p[CLS_RIG_LAMP_Z] = 0.0015;
    rig->sigma[CLS_RIG_PHOT_SCALE] = 0.4;
    const int gi[] = {CLS_RIG_FX, CLS_RIG_CAM_RX, CLS_RIG_CAM_RZ, CLS_RIG_CAM_TX, CLS_RIG_CAM_TY, CLS_RIG_CAM_TZ, CLS_RIG_LAMP_X};
    const double gs[] = {0.5, 1e-4, 1e-4, 1e-4, 1e-4, 2e-4, 1e-4};
    for (size_t j = 0; j < sizeof gi / sizeof gi[0]; j++) {
        rig->sigma[gi[j]] = gs[j];
        rig->cov[gi[j] * CLS_RIG_GEOM_COUNT + gi[j]] = gs[j] * gs[j];
    }
}

/* Renders one frame per direction: window = bounding box of the projection of the sphere
 * circumscribing `cube` (+1 px), rate = S V L exactly, var small. */
static int render_frames(tsource *src, const cls_lamp *lamp, const cls_rig *rig, cls_box cube,
                         const cls_vec3 *dirs, size_t n) {
    src->f = calloc(n, sizeof *src->f);
    src->n = n;
    if (!src->f) return 0;
    cls_vec3 c = cls_v3_scale(cls_v3_add(cube.min, cube.max), 0.5);
    double r = 0.5 * cls_v3_len(cls_v3_sub(cube.max, cube.min));
    const double *p = rig->p;
    int ok = 1;
#pragma omp parallel for schedule(dynamic)
    for (size_t i = 0; i < n; i++) {
        tframe *f = &src->f[i];
        cls_gonio_angles_for_direction(dirs[i], &f->a, &f->b);
        double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
        for (int a = 0; a < 24; a++)
            for (int b = 0; b <= 12; b++) {
                double th = CLS_PI * b / 12, ph = 2 * CLS_PI * a / 24, px, py;
                cls_vec3 q = cls_v3_add(c, cls_v3(r * sin(th) * cos(ph), r * sin(th) * sin(ph), r * cos(th)));
                if (!cls_rig_project(p, f->a, f->b, q, &px, &py)) continue;
                if (px < x0) x0 = px;
                if (px > x1) x1 = px;
                if (py < y0) y0 = py;
                if (py > y1) y1 = py;
            }
        int ix0 = (int)floor(x0) - 1, iy0 = (int)floor(y0) - 1, ix1 = (int)ceil(x1) + 1, iy1 = (int)ceil(y1) + 1;
        if (ix0 < 0) ix0 = 0;
        if (iy0 < 0) iy0 = 0;
        if (ix1 > rig->width - 1) ix1 = rig->width - 1;
        if (iy1 > rig->height - 1) iy1 = rig->height - 1;
        f->roi[0] = ix0; f->roi[1] = iy0; f->roi[2] = ix1 - ix0 + 1; f->roi[3] = iy1 - iy0 + 1;
        size_t np = (size_t)f->roi[2] * f->roi[3];
        f->rate = malloc(np * sizeof(float));
        f->var = malloc(np * sizeof(float));
        if (!f->rate || !f->var) { ok = 0; continue; }
        for (int y = 0; y < f->roi[3]; y++)
            for (int x = 0; x < f->roi[2]; x++) {
                size_t k = (size_t)y * f->roi[2] + x;
                double px = f->roi[0] + x, py = f->roi[1] + y;
                cls_vec3 o, w;
                if (!cls_rig_pixel_line(p, f->a, f->b, px, py, &o, &w)) { f->rate[k] = NAN; f->var[k] = NAN; continue; }
                double L = cls_lamp_radiance(lamp, o, w);
                double rate = p[CLS_RIG_PHOT_SCALE] * cls_cam_vignetting(p, px, py) * L;
                f->rate[k] = (float)rate;
                f->var[k] = (float)(1e-6 * rate * rate + 1e-4);
            }
    }
    return ok;
}

/* The cube the resampler builds about the lamp's box (its default box). */
static cls_box default_cube(cls_box env) {
    double big = cls_box_size(env), half = 0.5 * 1.01 * big;
    cls_box b;
    for (int a = 0; a < 3; a++) {
        double m = 0.5 * (cls_v3_get(env.min, a) + cls_v3_get(env.max, a));
        cls_v3_set(&b.min, a, m - half);
        cls_v3_set(&b.max, a, m + half);
    }
    return b;
}

static void run_lamp(cls_ctx *ctx, const char *lamp_name, int asan, double flux_tol, double e_tol) {
    cls_lamp *lamp = NULL;
    CHECK(cls_lamp_create(&lamp, ctx, lamp_name) == CLS_OK);
    if (!lamp) return;
    cls_rig rig;
    test_rig(&rig);
    cls_box env = cls_lamp_box(lamp);
    cls_box cube = default_cube(env);
    double cap_step = asan ? 3.0 : 1.5, sph_step = asan ? 12.0 : 7.0;
    size_t ncap = fib_cap(NULL, 15.0, cap_step), nsph = fib_cap(NULL, 180.0, sph_step);
    cls_vec3 *dirs = malloc((ncap + nsph) * sizeof *dirs);
    CHECK(dirs != NULL);
    if (!dirs) { cls_lamp_free(lamp); return; }
    fib_cap(dirs, 15.0, cap_step);
    fib_cap(dirs + ncap, 180.0, sph_step);
    tsource ts = {0};
    double t0 = omp_get_wtime();
    CHECK(render_frames(&ts, lamp, &rig, cube, dirs, ncap + nsph));
    double t_render = omp_get_wtime() - t0;
    free(dirs);
    size_t npx = 0;
    for (size_t i = 0; i < ts.n; i++) npx += (size_t)ts.f[i].roi[2] * ts.f[i].roi[3];
    double rss0 = peak_rss_mib();

    cls_frame_source src = {ts.n, t_get, t_release, &ts, cls_lamp_quantity(lamp), lamp_name};
    cls_resample_opts o;
    cls_resample_pixels_opts_default(&o);
    if (asan) { o.nu = o.nv = 8; o.ns = o.nt = 48; }
    cls_resample_report rep;
    cls_lightfield *lf = NULL;
    cls_status st = cls_resample_pixels(&lf, ctx, &rig, env, &src, &o, &rep);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    double rss1 = peak_rss_mib();
    if (!lf) { free_frames(&ts); cls_lamp_free(lamp); return; }
    CHECK(ts.gets == ts.n);
    CHECK(rep.rays > 0 && rep.coverage > 0.9 && rep.coverage <= 1.0);
    CHECK(isnan(rep.flux_in));
    CHECK(rep.nodes_total == cls_lf_slab_cells(lf) * CLS_SLABS);
    CHECK(rep.nodes_nonzero > 0 && rep.nodes_smoothed > 0);
    CHECK(lf->quantity == cls_lamp_quantity(lamp));
    CHECK_NEAR(lf->box.max.x - lf->box.min.x, 1.01 * cls_box_size(env), 1e-12);
    /* weight and sigma: counts where sampled; sigma finite and >= the photometric-scale term */
    size_t cells = cls_lf_slab_cells(lf), bad_sigma = 0, n_sampled = 0, n_nan = 0;
    double sum_w = 0;
    for (int k = 0; k < CLS_SLABS; k++)
        for (size_t i = 0; i < cells; i++) {
            float w = lf->weight[k][i], s = lf->sigma[k][i], L = lf->L[k][i];
            sum_w += w;
            if (w > 0) {
                n_sampled++;
                if (!(isfinite(s) && s >= 0.99 * 0.01 * fabs(L))) bad_sigma++;
            }
            if (isnan(s)) { n_nan++; if (L != 0 || w != 0) bad_sigma++; }
        }
    CHECK(bad_sigma == 0);
    CHECK_NEAR(sum_w, (double)rep.rays, 0.5);

    double flux_ref = cls_lamp_flux(lamp), flux = NAN;
    CHECK(cls_lf_total_flux(&flux, ctx, lf) == CLS_OK);
    CHECK_NEAR(lf->flux, flux, 1e-9 * flux_ref);
    double flux_err = flux / flux_ref - 1;

    /* near-field illuminance on z = top + 2 box sizes, 32 x 32 points over 4 box sizes */
    double size = cls_box_size(lf->box), z = lf->box.max.z + 2 * size;
    double cx = 0.5 * (lf->box.min.x + lf->box.max.x), cy = 0.5 * (lf->box.min.y + lf->box.max.y);
    enum { NR = 32 };
    double d2 = 0, r2 = 0, t1 = omp_get_wtime();
#pragma omp parallel for schedule(dynamic) reduction(+ : d2, r2)
    for (int j = 0; j < NR * NR; j++) {
        double x = cx + 4 * size * ((j % NR + 0.5) / NR - 0.5), y = cy + 4 * size * ((j / NR + 0.5) / NR - 0.5);
        cls_vec3 pt = cls_v3(x, y, z), n = cls_v3(0, 0, -1);
        double e = cls_lf_illuminance(lf, pt, n, 2), ref = cls_lamp_illuminance(lamp, pt, n);
        d2 += (e - ref) * (e - ref);
        r2 += ref * ref;
    }
    double e_err = sqrt(d2 / r2), t_e = omp_get_wtime() - t1;
    printf("%s: %zu frames, %zu pixels (%.1f s to render), grid %d,%d,%d,%d\n", lamp_name, ts.n, npx, t_render,
           rep.nu, rep.nv, rep.ns, rep.nt);
    printf("%s: samples used %llu (coverage %.5f), %.2f s total (frames %.2f, bin %.2f, index %.2f, query %.2f) "
           "= %.1f M samples/s, %d threads\n",
           lamp_name, (unsigned long long)rep.rays, rep.coverage, rep.seconds_total, rep.seconds_pass1, rep.seconds_bin,
           rep.seconds_index, rep.seconds_query, rep.rays / rep.seconds_total * 1e-6, omp_get_max_threads());
    printf("%s: nodes %zu, sampled %zu, nonzero %zu, regressed %zu, without information %zu\n", lamp_name, rep.nodes_total,
           n_sampled, rep.nodes_nonzero, rep.nodes_smoothed, n_nan);
    printf("%s: peak RSS %.0f MiB before resampling, %.0f MiB after (frames held by the test: %.0f MiB)\n", lamp_name,
           rss0, rss1, npx * 8.0 / 1048576.0);
    printf("%s: flux %.4f lm vs exact %.4f lm (%+.3f %%); E_rel_l2 at 2 box sizes %.3f %% (%.1f s)\n", lamp_name, flux,
           flux_ref, 100 * flux_err, 100 * e_err, t_e);
    CHECK_MSG(fabs(flux_err) <= flux_tol, "%s flux error %.3f %% > %.1f %%", lamp_name, 100 * flux_err, 100 * flux_tol);
    CHECK_MSG(e_err <= e_tol, "%s E_rel_l2 %.3f %% > %.1f %%", lamp_name, 100 * e_err, 100 * e_tol);
    cls_lf_free(lf);
    free_frames(&ts);
    cls_lamp_free(lamp);
}

static void bad_input(cls_ctx *ctx) {
    cls_rig rig;
    test_rig(&rig);
    cls_box env = {{-0.05, -0.05, -0.01}, {0.05, 0.05, 0.01}};
    enum { W = 40, H = 30 };
    float *rate = malloc(W * H * sizeof(float));
    CHECK(rate != NULL);
    if (!rate) return;
    for (int i = 0; i < W * H; i++) rate[i] = 1.0f;
    tframe fr[3];
    for (int i = 0; i < 3; i++) {
        fr[i].a = 0; fr[i].b = 10.0 * i;
        fr[i].roi[0] = 300; fr[i].roi[1] = 225; fr[i].roi[2] = W; fr[i].roi[3] = H;
        fr[i].rate = rate; fr[i].var = NULL;
    }
    fr[1].roi[0] = 620; /* 620 + 40 > 640 */
    tsource ts = {fr, 3, 0};
    cls_frame_source src = {3, t_get, t_release, &ts, CLS_LUMINANCE, "bad-frames"};
    cls_resample_opts o;
    cls_resample_pixels_opts_default(&o);
    o.nu = o.nv = 4; o.ns = o.nt = 8;
    cls_lightfield *lf = NULL;
    cls_resample_report rep;
    cls_status st = cls_resample_pixels(&lf, ctx, &rig, env, &src, &o, &rep);
    CHECK(st == CLS_ERR_INPUT && lf == NULL);
    CHECK_MSG(strstr(cls_ctx_message(ctx), "frame 1") != NULL, "%s", cls_ctx_message(ctx));
    printf("bad roi: %s\n", cls_ctx_message(ctx));
    cls_ctx_clear(ctx);
    fr[1].roi[0] = -1;
    CHECK(cls_resample_pixels(&lf, ctx, &rig, env, &src, &o, &rep) == CLS_ERR_INPUT && lf == NULL);
    CHECK(strstr(cls_ctx_message(ctx), "frame 1") != NULL);
    cls_ctx_clear(ctx);
    fr[1].roi[0] = 300;
    /* the source fails on one frame: its status and message, with the frame's number */
    src.get = t_get_fail;
    CHECK(cls_resample_pixels(&lf, ctx, &rig, env, &src, &o, &rep) == CLS_ERR_IO && lf == NULL);
    CHECK(strstr(cls_ctx_message(ctx), "frame 2") != NULL && strstr(cls_ctx_message(ctx), "cannot open") != NULL);
    printf("source error: %s\n", cls_ctx_message(ctx));
    cls_ctx_clear(ctx);
    src.get = t_get;
    /* no frames */
    src.n = 0;
    CHECK(cls_resample_pixels(&lf, ctx, &rig, env, &src, &o, &rep) == CLS_ERR_INPUT && lf == NULL);
    printf("no frames: %s\n", cls_ctx_message(ctx));
    cls_ctx_clear(ctx);
    /* no usable pixel: all NaN */
    src.n = 3;
    for (int i = 0; i < W * H; i++) rate[i] = NAN;
    CHECK(cls_resample_pixels(&lf, ctx, &rig, env, &src, &o, &rep) == CLS_ERR_INPUT && lf == NULL);
    CHECK(strstr(cls_ctx_message(ctx), "no usable pixel") != NULL);
    printf("no usable pixel: %s\n", cls_ctx_message(ctx));
    cls_ctx_clear(ctx);
    /* the sample limit */
    for (int i = 0; i < W * H; i++) rate[i] = 1.0f;
    cls_ctx_limits(ctx)->max_rays = 100;
    CHECK(cls_resample_pixels(&lf, ctx, &rig, env, &src, &o, &rep) == CLS_ERR_LIMIT && lf == NULL);
    printf("limit: %s\n", cls_ctx_message(ctx));
    cls_ctx_limits(ctx)->max_rays = 2000000000ull;
    cls_ctx_clear(ctx);
    /* options are taken as given: a zeroed struct is refused, not filled with defaults */
    cls_resample_opts zero;
    memset(&zero, 0, sizeof zero);
    CHECK(cls_resample_pixels(&lf, ctx, &rig, env, &src, &zero, &rep) == CLS_ERR_USAGE && lf == NULL);
    CHECK(strstr(cls_ctx_message(ctx), "cls_resample_pixels_opts_default") != NULL);
    printf("zeroed options: %s\n", cls_ctx_message(ctx));
    cls_ctx_clear(ctx);
    /* and the same frames are fine */
    CHECK(cls_resample_pixels(&lf, ctx, &rig, env, &src, &o, &rep) == CLS_OK && lf != NULL);
    cls_lf_free(lf);
    free(rate);
}

/* The disk seen by frames on a cap about +z (cap_deg wide, step_deg apart), with the frame
 * source and the options of a small grid (4,4,32,32). */
typedef struct {
    cls_rig rig;
    cls_box env;
    tsource ts;
    cls_frame_source src;
    cls_resample_opts o;
} cap_set;

/* The lamp, or NULL on failure (nothing to free then); s must stay where it is while used. */
static cls_lamp *disk_cap(cls_ctx *ctx, double cap_deg, double step_deg, const char *name, cap_set *s) {
    memset(s, 0, sizeof *s);
    cls_lamp *lamp = NULL;
    CHECK(cls_lamp_create(&lamp, ctx, "disk") == CLS_OK);
    if (!lamp) return NULL;
    test_rig(&s->rig);
    s->env = cls_lamp_box(lamp);
    size_t n = fib_cap(NULL, cap_deg, step_deg);
    cls_vec3 *dirs = malloc(n * sizeof *dirs);
    CHECK(dirs != NULL);
    if (!dirs) { cls_lamp_free(lamp); return NULL; }
    fib_cap(dirs, cap_deg, step_deg);
    CHECK(render_frames(&s->ts, lamp, &s->rig, default_cube(s->env), dirs, n));
    free(dirs);
    cls_frame_source src = {s->ts.n, t_get, t_release, &s->ts, CLS_LUMINANCE, name};
    s->src = src;
    cls_resample_pixels_opts_default(&s->o);
    s->o.nu = s->o.nv = 4;
    s->o.ns = s->o.nt = 32;
    return lamp;
}

/* Frames from the cap about +z only: nodes whose directions no frame saw (down, sideways)
 * carry no information (L 0, weight 0, sigma NaN); those near +z are regressed or sampled. */
static void partial_coverage(cls_ctx *ctx) {
    cap_set cs;
    cls_lamp *lamp = disk_cap(ctx, 20.0, 4.0, "cap-only", &cs);
    if (!lamp) return;
    cls_resample_report rep;
    cls_lightfield *lf = NULL;
    CHECK_MSG(cls_resample_pixels(&lf, ctx, &cs.rig, cs.env, &cs.src, &cs.o, &rep) == CLS_OK, "%s", cls_ctx_message(ctx));
    if (lf) {
        size_t cells = cls_lf_slab_cells(lf), nan_side = 0, nan_top_axis = 0, top_axis = 0, nan_bad = 0;
        for (int k = 0; k < CLS_SLABS; k++)
            for (size_t i = 0; i < cells; i++) {
                float s = lf->sigma[k][i];
                if (isnan(s) && !(lf->L[k][i] == 0 && lf->weight[k][i] == 0)) nan_bad++;
                if (k == CLS_FACE_NZ) nan_side += isnan(s) != 0;
                if (k == CLS_FACE_PZ) {
                    /* the tile-centre nodes looking within ~5 deg of +z */
                    int is = (int)(i % lf->ns), it = (int)(i / lf->ns % lf->nt);
                    const cls_slab *sl = &lf->slab[k];
                    double ds = sl->s0 + (is + 0.5) * (sl->s1 - sl->s0) / lf->ns;
                    double dt = sl->t0 + (it + 0.5) * (sl->t1 - sl->t0) / lf->nt;
                    size_t tile = i / ((size_t)lf->ns * lf->nt);
                    int iu = (int)(tile % lf->nu), iv = (int)(tile / lf->nu);
                    double u = sl->u0 + (iu + 0.5) * (sl->u1 - sl->u0) / lf->nu, v = sl->v0 + (iv + 0.5) * (sl->v1 - sl->v0) / lf->nv;
                    if (hypot(ds - u, dt - v) < 0.08 * sl->h) { top_axis++; nan_top_axis += isnan(s) != 0; }
                }
            }
        printf("cap-only: %zu frames, regressed %zu, -z slab nodes without information %zu of %zu, +z near-axis %zu of %zu\n",
               cs.ts.n, rep.nodes_smoothed, nan_side, cells, nan_top_axis, top_axis);
        CHECK(cls_ctx_warning_count(ctx) >= 1);
        if (cls_ctx_warning_count(ctx)) printf("cap-only warning: %s\n", cls_ctx_warning(ctx, cls_ctx_warning_count(ctx) - 1));
        cls_ctx_clear(ctx);
        CHECK(nan_bad == 0);
        CHECK(nan_side == cells);
        CHECK(top_axis > 0 && nan_top_axis == 0);
        cls_lf_free(lf);
    }
    free_frames(&cs.ts);
    cls_lamp_free(lamp);
}

/* The cell sums by thread count: with one thread every slab is summed by its owner; the cap
 * set puts most samples on +z, so with 2 and 8 threads no slab can be owned and the sums are
 * atomic (resample/pixels.c px_cell_sums). Every node must count the same samples (the
 * counts are whole numbers, exact in any order) and hold the same values up to the order of
 * the float additions. */
static void threads_alike(cls_ctx *ctx) {
    cap_set cs;
    cls_lamp *lamp = disk_cap(ctx, 40.0, 5.0, "threads", &cs);
    if (!lamp) return;
    int nth0 = omp_get_max_threads();
    static const int counts[] = {1, 2, 8};
    cls_lightfield *lf[3] = {NULL, NULL, NULL};
    for (int j = 0; j < 3; j++) {
        omp_set_num_threads(counts[j]);
        cls_resample_report rep;
        CHECK_MSG(cls_resample_pixels(&lf[j], ctx, &cs.rig, cs.env, &cs.src, &cs.o, &rep) == CLS_OK, "%s", cls_ctx_message(ctx));
        cls_ctx_clear(ctx);
    }
    omp_set_num_threads(nth0);
    for (int j = 1; j < 3 && lf[0]; j++) {
        if (!lf[j]) continue;
        size_t cells = cls_lf_slab_cells(lf[0]), wdiff = 0, ldiff = 0;
        double peak = 0, worst = 0;
        for (int k = 0; k < CLS_SLABS; k++)
            for (size_t i = 0; i < cells; i++) peak = fmax(peak, fabs(lf[0]->L[k][i]));
        for (int k = 0; k < CLS_SLABS; k++)
            for (size_t i = 0; i < cells; i++) {
                wdiff += lf[0]->weight[k][i] != lf[j]->weight[k][i];
                double d = fabs((double)lf[0]->L[k][i] - lf[j]->L[k][i]);
                if (d > worst) worst = d;
                ldiff += d > 1e-5 * peak;
            }
        printf("threads 1 vs %d: counts differ at %zu nodes, values at %zu (largest difference %.3g of the peak)\n",
               counts[j], wdiff, ldiff, peak > 0 ? worst / peak : 0.0);
        CHECK(wdiff == 0);
        CHECK(ldiff == 0);
    }
    for (int j = 0; j < 3; j++) cls_lf_free(lf[j]);
    free_frames(&cs.ts);
    cls_lamp_free(lamp);
}

int main(void) {
    const char *scale = getenv("CLS_TEST_SCALE");
    int asan = scale && strcmp(scale, "asan") == 0;
    cls_ctx *ctx = NULL;
    CHECK(cls_ctx_create(&ctx) == CLS_OK);
    if (!ctx) return t_report("test_resample_pixels");
    bad_input(ctx);
    partial_coverage(ctx);
    threads_alike(ctx);
    if (asan) {
        run_lamp(ctx, "disk", 1, 0.05, 0.07); /* sparse plan: flux +4.1 % at h = 4 (docs/RESAMPLING.md) */
        run_lamp(ctx, "parabolic", 1, 0.05, 0.15);
    } else {
        run_lamp(ctx, "disk", 0, 0.02, 0.03);
        run_lamp(ctx, "parabolic", 0, 0.02, 0.05);
    }
    cls_ctx_free(ctx);
    return t_report("test_resample_pixels");
}
