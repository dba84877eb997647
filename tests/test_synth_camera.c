/* The camera-goniophotometer simulator (cls_synth_camera): a coarse set of the `disk` lamp,
 * read back with cls_mset_read and checked against its truth.json: frame and file counts,
 * the 12-bit range, the luminance of the disk recovered from the raw counts, the target in
 * view, the flat field; refusal to write into a non-empty directory; no partial directory
 * after a failure; the same set for one thread and for several. */
#include "cls_acquire.h"
#include "cls_generators.h"
#include "testutil.h"

#include <dirent.h>
#include <json-c/json.h>
#include <unistd.h>
#ifdef _OPENMP
#include <omp.h>
#endif

#define W 640
#define H 480


/* Entries of a directory (-1 when it cannot be opened). */
static int count_entries(const char *path) {
    DIR *d = opendir(path);
    if (!d) return -1;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) n++;
    closedir(d);
    return n;
}

static int exists(const char *path) {
    struct stat st;
    return stat(path, &st) == 0;
}

static double last_progress = -1.0;
static int progress_calls = 0, progress_backwards = 0;
static void on_progress(void *user, double f) {
    (void)user;
    if (f < last_progress) progress_backwards++;
    last_progress = f;
    progress_calls++;
}

static long file_bytes(const char *path, unsigned char **out) {
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    *out = malloc((size_t)n + 1);
    if (!*out || fread(*out, 1, (size_t)n, f) != (size_t)n) n = -1;
    fclose(f);
    return n;
}

static int same_file(const char *a, const char *b) {
    unsigned char *x = NULL, *y = NULL;
    long na = file_bytes(a, &x), nb = file_bytes(b, &y);
    int same = na >= 0 && na == nb && memcmp(x, y, (size_t)na) == 0;
    free(x);
    free(y);
    return same;
}

/* Mean over a (2r+1)^2 patch around sensor pixel (cx, cy) of (raw - dark) / (t S V). */
static double patch_luminance(const cls_image *raw, const cls_image *dark, const int roi[4], const double *p,
                              double t, int cx, int cy, int r) {
    double sum = 0.0;
    int n = 0;
    for (int y = cy - r; y <= cy + r; y++)
        for (int x = cx - r; x <= cx + r; x++) {
            int i = x - roi[0], j = y - roi[1];
            if (i < 0 || j < 0 || i >= raw->w || j >= raw->h) continue;
            double v = raw->data[(size_t)j * raw->w + i] - dark->data[(size_t)y * dark->w + x];
            sum += v / (t * p[CLS_RIG_PHOT_SCALE] * cls_cam_vignetting(p, x, y));
            n++;
        }
    return n ? sum / n : NAN;
}

int main(void) {
    const char *scale = getenv("CLS_TEST_SCALE");
    int asan = scale && !strcmp(scale, "asan");
    const char *tmp = t_tmpdir();
    char dir[1024], path[2048];
    snprintf(dir, sizeof dir, "%s/synth_disk", tmp);
    t_rm_tree(dir);

    cls_ctx *ctx = NULL;
    cls_lamp *lamp = NULL;
    CHECK(cls_ctx_create(&ctx) == CLS_OK);
    CHECK(cls_lamp_create(&lamp, ctx, "disk") == CLS_OK);
    if (!ctx || !lamp) return t_report("test_synth_camera");

    cls_synth_camera_opts o;
    cls_synth_camera_opts_default(&o);
    CHECK(o.seed == 1 && o.n_exposures == 3 && o.n_target == 40 && o.distance_m == 0.8);
    o.cap_step_deg = asan ? 10.0 : 5.0;
    o.sphere_step_deg = asan ? 40.0 : 20.0;
    o.n_target = asan ? 4 : 8;
    o.progress_fn = on_progress;
    cls_status st = cls_synth_camera(ctx, dir, lamp, &o);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    CHECK(progress_calls > 2 && progress_backwards == 0 && last_progress == 1.0);
    CHECK(t_count_temporaries(tmp, "synth_disk.") == 0);

    /* the expected counts: Fibonacci cap and sphere */
    double cz = cos(15.0 * CLS_PI / 180.0), cs = o.cap_step_deg * CLS_PI / 180.0, ss = o.sphere_step_deg * CLS_PI / 180.0;
    long n_cap = lround(2.0 * CLS_PI * (1.0 - cz) / (cs * cs));
    long n_sph = lround(4.0 * CLS_PI / (ss * ss)), n_sph_kept = 0;
    for (long k = 0; k < n_sph; k++)
        if (1.0 - 2.0 * (k + 0.5) / n_sph <= cz) n_sph_kept++;
    /* the survey (whole sphere at the survey step, here the sphere step) comes first; the
     * dense sphere points are those of the full spiral near a lit survey direction */
    double sv = fmax(10.0, o.sphere_step_deg) * CLS_PI / 180.0;
    long n_survey = lround(4.0 * CLS_PI / (sv * sv));
    size_t n_frames = 0; /* from truth.json's sampling, checked against the counts above */

    /* truth.json */
    snprintf(path, sizeof path, "%s/truth.json", dir);
    json_object *truth = json_object_from_file(path), *v = NULL, *par = NULL;
    CHECK(truth != NULL);
    double p[CLS_RIG_COUNT] = {0};
    double ref_true = NAN;
    if (truth) {
        CHECK(json_object_object_get_ex(truth, "format", &v) && !strcmp(json_object_get_string(v), "cls-truth"));
        CHECK(json_object_object_get_ex(truth, "version", &v) && json_object_get_int(v) == 1);
        CHECK(json_object_object_get_ex(truth, "lamp", &v) && !strcmp(json_object_get_string(v), "disk"));
        CHECK(json_object_object_get_ex(truth, "seed", &v) && json_object_get_int64(v) == 1);
        CHECK(json_object_object_get_ex(truth, "parameters", &par));
        CHECK(par && json_object_object_length(par) == CLS_RIG_COUNT);
        for (int i = 0; i < CLS_RIG_COUNT && par; i++) {
            CHECK_MSG(json_object_object_get_ex(par, cls_rig_param_name(i), &v), "%s", cls_rig_param_name(i));
            p[i] = v ? json_object_get_double(v) : NAN;
        }
        CHECK(json_object_object_get_ex(truth, "reference_luminance_true_cd_m2", &v));
        ref_true = v ? json_object_get_double(v) : NAN;
        CHECK(fabs(ref_true - 1000.0) < 50.0);
        json_object *smp = NULL;
        CHECK(json_object_object_get_ex(truth, "sensor", &v));
        CHECK(json_object_object_get_ex(truth, "sampling", &smp));
        long nf = -1, nsv = -1, ncp = -1, nsp = -1;
        if (smp && json_object_object_get_ex(smp, "frames", &v)) nf = (long)json_object_get_int64(v);
        if (smp && json_object_object_get_ex(smp, "survey_frames", &v)) nsv = (long)json_object_get_int64(v);
        if (smp && json_object_object_get_ex(smp, "cap_frames", &v)) ncp = (long)json_object_get_int64(v);
        if (smp && json_object_object_get_ex(smp, "sphere_frames", &v)) nsp = (long)json_object_get_int64(v);
        CHECK_MSG(nsv == n_survey && ncp == n_cap, "survey %ld (expected %ld), cap %ld (expected %ld)", nsv, n_survey, ncp, n_cap);
        /* the disk lights only the upper hemisphere: some of the dense sphere points, not all */
        CHECK_MSG(nsp > 0 && nsp < n_sph_kept, "dense sphere frames %ld of %ld", nsp, n_sph_kept);
        CHECK(nf == nsv + ncp + nsp);
        n_frames = nf > 0 ? (size_t)nf : 0;
        CHECK(smp && json_object_object_get_ex(smp, "cap_half_angle_deg", &v) && json_object_get_double(v) == 15.0);
        CHECK(smp && json_object_object_get_ex(smp, "cap_step_deg", &v) && json_object_get_double(v) == o.cap_step_deg);
    }
    /* the perturbations are of the stated size */
    CHECK(fabs(p[CLS_RIG_FX] / 800.0 - 1.0) < 0.05);
    CHECK(fabs(p[CLS_RIG_CX] - 319.5) < 20.0 && fabs(p[CLS_RIG_CY] - 239.5) < 20.0);
    CHECK(fabs(p[CLS_RIG_CAM_TZ] - 0.8) < 0.015);
    CHECK(fabs(p[CLS_RIG_PHOT_SCALE] - 40.0) < 10.0);

    /* the manifest */
    cls_mset *set = NULL;
    st = cls_mset_read(&set, ctx, dir);
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    if (!set) {
        json_object_put(truth);
        cls_lamp_free(lamp);
        cls_ctx_free(ctx);
        return t_report("test_synth_camera");
    }
    CHECK(set->n_frames == n_frames);
    CHECK(set->n_target_frames == (size_t)o.n_target);
    CHECK(set->n_flat == 8);
    CHECK(set->width == W && set->height == H && set->bit_depth == 12 && set->saturation_dn == 4095.0);
    CHECK(set->dark_frames_averaged == 16 && set->conversion_gain_e_per_dn == 4.0 && set->read_noise_dn == 2.0);
    CHECK(set->nominal_distance_m == 0.8);
    CHECK(set->target_cols == 14 && set->target_rows == 10 && set->target_square_m == 0.036);
    CHECK(set->reference_luminance == 1000.0 && set->reference_rel_uncertainty == 0.005);
    cls_box b = cls_lamp_box(lamp);
    CHECK(set->lamp_envelope.min.x == b.min.x && set->lamp_envelope.max.z == b.max.z);
    snprintf(path, sizeof path, "%s/lamp", dir);
    CHECK(count_entries(path) == (int)(3 * n_frames));
    snprintf(path, sizeof path, "%s/target", dir);
    CHECK(count_entries(path) == o.n_target);
    snprintf(path, sizeof path, "%s/flat", dir);
    CHECK(count_entries(path) == 8);
    snprintf(path, sizeof path, "%s/dark", dir);
    CHECK(count_entries(path) == 5); /* three lamp exposures, the target's, the flat's */

    /* the 12-bit range and the window sizes of every raw image */
    int over = 0, wrong_size = 0, unread = 0;
    for (size_t i = 0; i < set->n_frames; i++) {
        const cls_mset_frame *f = &set->frames[i];
        CHECK(f->n_exposures == 3);
        CHECK(f->roi[2] > 0 && f->roi[3] > 0 && f->roi[0] + f->roi[2] <= W && f->roi[1] + f->roi[3] <= H);
        for (size_t e = 0; e < f->n_exposures; e++) {
            cls_image im = {0, 0, NULL};
            if (cls_raw_read(&im, ctx, f->exposures[e].file, 0, 0) != CLS_OK) { unread++; continue; }
            if (im.w != f->roi[2] || im.h != f->roi[3]) wrong_size++;
            for (size_t k = 0; k < (size_t)im.w * im.h; k++)
                if (im.data[k] > 4095.0f || im.data[k] < 0.0f) over++;
            cls_image_free(&im);
            if (e) CHECK(f->exposures[e].exposure_s == 16.0 * f->exposures[e - 1].exposure_s);
        }
    }
    for (size_t i = 0; i < set->n_target_frames + set->n_flat; i++) {
        const cls_mset_exposure *x = i < set->n_target_frames ? &set->target_frames[i].image : &set->flat[i - set->n_target_frames];
        cls_image im = {0, 0, NULL};
        if (cls_raw_read(&im, ctx, x->file, W, H) != CLS_OK) { unread++; continue; }
        for (size_t k = 0; k < (size_t)im.w * im.h; k++)
            if (im.data[k] > 4095.0f || im.data[k] < 0.0f) over++;
        cls_image_free(&im);
    }
    CHECK_MSG(unread == 0, "%s", cls_ctx_message(ctx));
    CHECK(over == 0 && wrong_size == 0);

    /* the frame that faces the disk: its luminance from the counts */
    size_t best = 0;
    double bestz = -2.0;
    for (size_t i = 0; i < set->n_frames; i++) {
        cls_vec3 c = cls_v3_norm(cls_rig_camera_in_lamp(p, set->frames[i].outer_deg, set->frames[i].inner_deg));
        if (c.z > bestz) { bestz = c.z; best = i; }
    }
    const cls_mset_frame *f = &set->frames[best];
    CHECK(bestz > 0.99);
    double px = NAN, py = NAN;
    CHECK(cls_rig_project(p, f->outer_deg, f->inner_deg, cls_v3(0, 0, 0), &px, &py));
    int cx = (int)lround(px), cy = (int)lround(py);
    CHECK(cx > f->roi[0] + 10 && cx < f->roi[0] + f->roi[2] - 10 && cy > f->roi[1] + 10 && cy < f->roi[1] + f->roi[3] - 10);
    cls_image raw = {0, 0, NULL}, dark = {0, 0, NULL};
    CHECK(cls_raw_read(&raw, ctx, f->exposures[0].file, f->roi[2], f->roi[3]) == CLS_OK);
    CHECK(cls_raw_read(&dark, ctx, f->exposures[0].dark, W, H) == CLS_OK);
    if (raw.data && dark.data) {
        double L = patch_luminance(&raw, &dark, f->roi, p, f->exposures[0].exposure_s, cx, cy, 2);
        printf("facing frame %zu (camera %.2f deg off axis): disk luminance from raw counts %.1f cd/m^2\n", best + 1,
               acos(bestz) * 180.0 / CLS_PI, L);
        CHECK_REL(L, 10000.0, 0.02);
        /* the shortest exposure is not saturated, and its brightest pixel is near 70 % */
        float mx = 0.0f;
        for (size_t k = 0; k < (size_t)raw.w * raw.h; k++) mx = raw.data[k] > mx ? raw.data[k] : mx;
        CHECK(mx < 4095.0f && mx > 0.6f * 4095.0f);
    }
    cls_image_free(&raw);
    cls_image_free(&dark);
    cls_hdr hdr;
    memset(&hdr, 0, sizeof hdr);
    st = cls_mset_merge(&hdr, ctx, set, f->exposures, f->n_exposures, f->roi, "facing frame");
    CHECK_MSG(st == CLS_OK, "%s", cls_ctx_message(ctx));
    if (st == CLS_OK && hdr.rate) {
        double sum = 0.0;
        int n = 0;
        for (int y = cy - 2; y <= cy + 2; y++)
            for (int x = cx - 2; x <= cx + 2; x++) {
                double r = hdr.rate[(size_t)(y - f->roi[1]) * hdr.w + (x - f->roi[0])];
                if (isfinite(r)) { sum += r / (p[CLS_RIG_PHOT_SCALE] * cls_cam_vignetting(p, x, y)); n++; }
            }
        CHECK(n == 25);
        printf("merged: %.1f cd/m^2\n", n ? sum / n : NAN);
        CHECK_REL(n ? sum / n : NAN, 10000.0, 0.02);
    }
    cls_hdr_free(&hdr);

    /* the chessboard: every corner in view, black and white where they belong */
    int out_of_view = 0, contrast_bad = 0;
    for (size_t k = 0; k < set->n_target_frames; k++) {
        const cls_mset_target_frame *tf = &set->target_frames[k];
        for (int j = 0; j < set->target_rows; j++)
            for (int i = 0; i < set->target_cols; i++) {
                cls_vec3 xb = cls_v3(i * set->target_square_m, j * set->target_square_m, 0.0);
                cls_vec3 xl = cls_v3(xb.x + set->target_t[0], xb.y + set->target_t[1], xb.z + set->target_t[2]);
                double u, w;
                if (!cls_rig_project(p, tf->outer_deg, tf->inner_deg, xl, &u, &w) || u < 0 || w < 0 || u > W - 1 || w > H - 1)
                    out_of_view++;
            }
        cls_image im = {0, 0, NULL};
        if (cls_raw_read(&im, ctx, tf->image.file, W, H) != CLS_OK) { contrast_bad++; continue; }
        /* square (0, 0) is black (square (-1, -1) is), square (1, 0) white */
        double ub, wb, uw, ww, sq = set->target_square_m;
        cls_rig_project(p, tf->outer_deg, tf->inner_deg, cls_v3(0.5 * sq + set->target_t[0], 0.5 * sq + set->target_t[1], 0), &ub, &wb);
        cls_rig_project(p, tf->outer_deg, tf->inner_deg, cls_v3(1.5 * sq + set->target_t[0], 0.5 * sq + set->target_t[1], 0), &uw, &ww);
        float black = im.data[(size_t)lround(wb) * W + lround(ub)], white = im.data[(size_t)lround(ww) * W + lround(uw)];
        if (!(black < 200.0f && white > 1800.0f && white < 4095.0f)) contrast_bad++;
        cls_image_free(&im);
    }
    CHECK(out_of_view == 0);
    CHECK(contrast_bad == 0);

    /* the flat field: the true luminance of the standard, from the counts */
    {
        cls_image im = {0, 0, NULL}, dk = {0, 0, NULL};
        int full[4] = {0, 0, W, H};
        CHECK(cls_raw_read(&im, ctx, set->flat[0].file, W, H) == CLS_OK);
        CHECK(cls_raw_read(&dk, ctx, set->flat[0].dark, W, H) == CLS_OK);
        if (im.data && dk.data) {
            double L = patch_luminance(&im, &dk, full, p, set->flat[0].exposure_s, W / 2, H / 2, 20);
            printf("flat field: %.2f cd/m^2 (true %.2f)\n", L, ref_true);
            CHECK_REL(L, ref_true, 0.003);
        }
        cls_image_free(&im);
        cls_image_free(&dk);
    }
    cls_mset_free(set);
    json_object_put(truth);

    /* an existing, non-empty directory is refused and left as it was */
    char keep[1024];
    snprintf(keep, sizeof keep, "%s/synth_nonempty", tmp);
    t_rm_tree(keep);
    mkdir(keep, 0755);
    snprintf(path, sizeof path, "%s/keep.txt", keep);
    FILE *kf = fopen(path, "w");
    if (kf) { fputs("mine\n", kf); fclose(kf); }
    cls_synth_camera_opts small;
    cls_synth_camera_opts_default(&small);
    small.cap_step_deg = 15.0;
    small.sphere_step_deg = 60.0;
    small.n_target = 2;
    cls_ctx_clear(ctx);
    st = cls_synth_camera(ctx, keep, lamp, &small);
    CHECK(st == CLS_ERR_USAGE);
    CHECK(strstr(cls_ctx_message(ctx), "not empty") != NULL);
    CHECK(count_entries(keep) == 1 && exists(path));
    CHECK(t_count_temporaries(tmp, "synth_nonempty.") == 0);
    /* a file in the way, a missing parent, bad options */
    cls_ctx_clear(ctx);
    CHECK(cls_synth_camera(ctx, path, lamp, &small) == CLS_ERR_USAGE);
    snprintf(path, sizeof path, "%s/no/such/parent", tmp);
    CHECK(cls_synth_camera(ctx, path, lamp, &small) == CLS_ERR_IO);
    cls_synth_camera_opts bad = small;
    bad.n_exposures = 2;
    CHECK(cls_synth_camera(ctx, keep, lamp, &bad) == CLS_ERR_USAGE);
    bad = small;
    bad.distance_m = 0.1;
    CHECK(cls_synth_camera(ctx, keep, lamp, &bad) == CLS_ERR_USAGE);
    /* options are taken as given: a zeroed struct is refused, not filled with defaults */
    memset(&bad, 0, sizeof bad);
    CHECK(cls_synth_camera(ctx, keep, lamp, &bad) == CLS_ERR_USAGE);
    CHECK_MSG(strstr(cls_ctx_message(ctx), "seed") != NULL, "%s", cls_ctx_message(ctx));
    t_rm_tree(keep);

    /* a failure half-way (the full-sensor target images exceed the image limit, after the
     * lamp frames were written) leaves no directory behind */
    char fail[1024];
    snprintf(fail, sizeof fail, "%s/synth_fail", tmp);
    t_rm_tree(fail);
    cls_ctx_clear(ctx);
    size_t saved = cls_ctx_limits(ctx)->max_image_pixels;
    cls_ctx_limits(ctx)->max_image_pixels = 100000;
    st = cls_synth_camera(ctx, fail, lamp, &small);
    cls_ctx_limits(ctx)->max_image_pixels = saved;
    CHECK(st == CLS_ERR_LIMIT);
    CHECK(!exists(fail));
    CHECK(t_count_temporaries(tmp, "synth_fail.") == 0);

    /* the same set whatever the thread count */
    char one[1024], two[1024];
    snprintf(one, sizeof one, "%s/synth_t1", tmp);
    snprintf(two, sizeof two, "%s/synth_t2", tmp);
    t_rm_tree(one);
    t_rm_tree(two);
#ifdef _OPENMP
    int nth = omp_get_max_threads();
    omp_set_num_threads(1);
#endif
    cls_ctx_clear(ctx);
    CHECK_MSG(cls_synth_camera(ctx, one, lamp, &small) == CLS_OK, "%s", cls_ctx_message(ctx));
#ifdef _OPENMP
    omp_set_num_threads(nth > 1 ? nth : 2);
#endif
    CHECK_MSG(cls_synth_camera(ctx, two, lamp, &small) == CLS_OK, "%s", cls_ctx_message(ctx));
#ifdef _OPENMP
    omp_set_num_threads(nth);
#endif
    static const char *const files[] = {"truth.json", "manifest.json", "lamp/f0001_e0.png", "lamp/f0005_e2.png",
                                        "target/t002.png", "flat/flat08.png", "dark/lamp_e0.exr", "dark/flat.exr"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        char a[2048], c[2048];
        snprintf(a, sizeof a, "%s/%s", one, files[i]);
        snprintf(c, sizeof c, "%s/%s", two, files[i]);
        CHECK_MSG(same_file(a, c), "%s differs between 1 and several threads", files[i]);
    }
    t_rm_tree(one);
    t_rm_tree(two);
    t_rm_tree(dir);

    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return t_report("test_synth_camera");
}
