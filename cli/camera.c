/* The camera-goniophotometer path of the cls command: `synth camera`, `calibrate`, and the
 * measurement-set input of `resample`. cli/ is where acquire/, calibrate/ and resample/ meet
 * (docs/ARCHITECTURE.md §2): acquire reads the set and merges the brackets, calibrate solves the rig,
 * resample turns calibrated pixels into the light field. */
#include "cli.h"
#include "cls_calibrate.h"

#include <errno.h>
#include <math.h>
#include <omp.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

/* ---------------------------------------------------------------- cls synth camera */

static void synth_camera_help(FILE *f) {
    fprintf(f, "usage: cls synth camera LAMP -o SETDIR [--seed S] [--distance D] [--cap-step DEG]\n"
               "                        [--sphere-step DEG] [--survey-step DEG] [--target-poses N]\n"
               "                        [--exposures N] [--json]\n\n"
               "Simulates a camera-goniophotometer measurement of the synthetic lamp LAMP (see\n"
               "'cls lamps'): a camera with Brown-Conrady distortion and vignetting, a goniometer\n"
               "whose inner axis is tilted and offset, a lamp off the goniometer centre, exposure\n"
               "brackets with 12-bit saturation, shot and read noise, dark frames, a chessboard\n"
               "target and a luminance standard (flat field). Writes SETDIR (which must not exist\n"
               "or be empty): manifest.json, the images, and truth.json with every true parameter\n"
               "(no other command reads it). docs/MEASUREMENT_SET.md describes the set and the\n"
               "sampling of directions.\n"
               "  --seed         truth and noise seed (default 1)\n"
               "  --distance     nominal camera distance (default 0.8 m)\n"
               "  Positions are planned as an operator would: a survey of the whole sphere, then a\n"
               "  dense cap around the lamp's +z axis and dense positions wherever the survey saw\n"
               "  light (dark directions keep the survey's spacing).\n"
               "  --cap-step     step within 15 deg of the lamp's +z axis (default 1.25 deg)\n"
               "  --sphere-step  step elsewhere where the survey saw light (default 2.5 deg)\n"
               "  --survey-step  step of the survey (default 10 deg, at least the sphere step)\n"
               "  --target-poses chessboard poses (default 40)\n"
               "  --exposures    exposures per position, each 16x the previous (default 3)\n");
}

int cli_synth_camera(int argc, char **argv) {
    const char *lamp_name = NULL, *out = NULL;
    int json = 0;
    cls_synth_camera_opts o;
    cls_synth_camera_opts_default(&o);
    enum { O_HELP, O_OUT, O_JSON, O_SEED, O_DIST, O_CAP, O_SPHERE, O_SURVEY, O_POSES, O_EXPO };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0},           [O_OUT] = {NULL, 'o', 1},
                                   [O_JSON] = {"json", 0, 0},             [O_SEED] = {"seed", 0, 1},
                                   [O_DIST] = {"distance", 0, 1},         [O_CAP] = {"cap-step", 0, 1},
                                   [O_SPHERE] = {"sphere-step", 0, 1},    [O_SURVEY] = {"survey-step", 0, 1},
                                   [O_POSES] = {"target-poses", 0, 1},    [O_EXPO] = {"exposures", 0, 1},
                                   {NULL, 0, 0}};
    cli_args args;
    int rc = cli_args_init(&args, "synth", opts, argc, argv);
    if (rc) return rc;
    for (int opt; rc == 0 && (opt = cli_args_next(&args)) != CLI_ARGS_END;) {
        const char *a = args.value;
        long v;
        switch (opt) {
        case CLI_ARGS_ERROR: rc = 2; break;
        case O_HELP: synth_camera_help(stdout); cli_args_free(&args); return 0;
        case O_OUT: out = a; break;
        case O_JSON: json = 1; break;
        case O_SEED:
            if (!cli_parse_int(a, 1, 0x7fffffffL, &v)) rc = cli_usage_error("synth", "--seed wants a positive integer, not '%s'", a);
            else o.seed = (uint64_t)v;
            break;
        case O_DIST:
            if (!cli_parse_length(a, &o.distance_m) || !(o.distance_m >= 0.2 && o.distance_m <= 20))
                rc = cli_usage_error("synth", "--distance wants 0.2 m .. 20 m, not '%s'", a);
            break;
        case O_CAP:
            if (!cli_parse_double(a, &o.cap_step_deg) || !(o.cap_step_deg >= 0.25 && o.cap_step_deg <= 30))
                rc = cli_usage_error("synth", "--cap-step wants 0.25 .. 30 degrees, not '%s'", a);
            break;
        case O_SPHERE:
            if (!cli_parse_double(a, &o.sphere_step_deg) || !(o.sphere_step_deg >= 0.5 && o.sphere_step_deg <= 90))
                rc = cli_usage_error("synth", "--sphere-step wants 0.5 .. 90 degrees, not '%s'", a);
            break;
        case O_SURVEY:
            if (!cli_parse_double(a, &o.survey_step_deg) || !(o.survey_step_deg >= 0.5 && o.survey_step_deg <= 90))
                rc = cli_usage_error("synth", "--survey-step wants 0.5 .. 90 degrees, not '%s'", a);
            break;
        case O_POSES:
            if (!cli_parse_int(a, 1, 1000, &v)) rc = cli_usage_error("synth", "--target-poses wants 1..1000, not '%s'", a);
            else o.n_target = (int)v;
            break;
        case O_EXPO:
            if (!cli_parse_int(a, 3, 8, &v)) rc = cli_usage_error("synth", "--exposures wants 3..8, not '%s'", a);
            else o.n_exposures = (int)v;
            break;
        }
    }
    if (!rc && args.npos > 1) rc = cli_usage_error("synth", "one lamp only ('%s' is extra)", args.pos[1]);
    if (!rc && args.npos == 1) lamp_name = args.pos[0];
    cli_args_free(&args);
    if (rc) return rc;
    if (!lamp_name || !out) return cli_usage_error("synth", "camera needs LAMP and -o SETDIR");
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_lamp *lamp = NULL;
    double t0 = omp_get_wtime();
    o.progress_fn = cli_progress;
    o.progress_user = (void *)"synth camera";
    cls_status st = cls_lamp_create(&lamp, ctx, lamp_name);
    if (!st) st = cls_synth_camera(ctx, out, lamp, &o);
    rc = 0;
    if (st) rc = cli_fail(ctx, st);
    else {
        cli_print_warnings(ctx);
        double secs = omp_get_wtime() - t0;
        cls_mset *set = NULL;
        cls_ctx_clear(ctx);
        size_t nf = 0, nt = 0, nimg = 0;
        if (cls_mset_read(&set, ctx, out) == CLS_OK) {
            nf = set->n_frames;
            nt = set->n_target_frames;
            for (size_t i = 0; i < nf; i++) nimg += set->frames[i].n_exposures;
        }
        if (json) {
            json_object *j = json_object_new_object();
            json_object_object_add(j, "set", json_object_new_string(out));
            json_object_object_add(j, "lamp", json_object_new_string(lamp_name));
            json_object_object_add(j, "frames", json_object_new_int64((int64_t)nf));
            json_object_object_add(j, "lamp_images", json_object_new_int64((int64_t)nimg));
            json_object_object_add(j, "target_frames", json_object_new_int64((int64_t)nt));
            json_object_object_add(j, "time_s", cli_json_num(secs));
            cli_print_json(j);
        } else {
            printf("%s: simulated measurement of '%s': %zu lamp positions (%zu images), %zu target poses, "
                   "flat field; truth.json holds the true parameters (%.1f s)\n", out, lamp_name, nf, nimg, nt, secs);
        }
        cls_mset_free(set);
    }
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return rc;
}

/* ---------------------------------------------------------------- calibration of a set */

static void target_of(const cls_mset *set, cls_calib_target *tg) {
    tg->cols = set->target_cols;
    tg->rows = set->target_rows;
    tg->square_m = set->target_square_m;
    memcpy(tg->R, set->target_R, sizeof tg->R);
    memcpy(tg->t, set->target_t, sizeof tg->t);
}

void cli_nominal_rig(const cls_mset *set, cls_rig *rig);
void cli_nominal_rig(const cls_mset *set, cls_rig *rig) {
    cls_rig_nominal(rig, set->width, set->height, set->focal_length_m / set->pixel_pitch_m, set->nominal_distance_m);
}

typedef struct cli_calibration {
    cls_rig rig;
    cls_calib_solve_report solve;
    cls_calib_phot_report phot;
    size_t n_views, n_skipped;
    double camera_distance_m;
    double seconds_detect, seconds_total;
} cli_calibration;

/* Detection in parallel (the OpenCV detector is the slow part), then one solve. */
static cls_status calibrate_set(cls_ctx *ctx, const cls_mset *set, cli_calibration *c) {
    memset(c, 0, sizeof *c);
    double t0 = omp_get_wtime();
    cls_calib_target tg;
    target_of(set, &tg);
    cls_rig nominal;
    cli_nominal_rig(set, &nominal);
    size_t n = set->n_target_frames, npts = (size_t)tg.cols * (size_t)tg.rows;
    if (n == 0) return cls_error(ctx, CLS_ERR_INPUT, set->manifest_path, 0, "target_frames: none; calibration needs images of the target");
    double *corners = malloc(n * npts * 2 * sizeof(double));
    int *found = calloc(n, sizeof(int));
    char **errs = calloc(n, sizeof(char *));
    if (!corners || !found || !errs) {
        free(corners); free(found); free(errs);
        return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    }
    static char label[] = "calibrate"; /* one pointer: cli_progress tells steps apart by it */
    size_t done = 0;
    cli_progress(label, 0.0);
#pragma omp parallel for schedule(dynamic)
    for (size_t i = 0; i < n; i++) {
        size_t now;
#pragma omp atomic capture
        now = ++done;
        if (omp_get_thread_num() == 0 && now < n) cli_progress(label, 0.9 * (double)now / (double)n); /* the solve: the last tenth */
        cls_ctx *tc = NULL;
        if (cli_ctx_create(&tc)) { errs[i] = strdup("out of memory"); continue; }
        cls_hdr hdr;
        memset(&hdr, 0, sizeof hdr);
        char what[64];
        snprintf(what, sizeof what, "target frame %zu", i + 1);
        const cls_mset_target_frame *tf = &set->target_frames[i];
        if (cls_mset_merge(&hdr, tc, set, &tf->image, 1, NULL, what) != CLS_OK) {
            errs[i] = strdup(cls_ctx_message(tc));
        } else {
            /* unusable pixels (saturated) become the image's maximum for the detector */
            float mx = 0;
            for (size_t k = 0; k < (size_t)hdr.w * hdr.h; k++) if (hdr.rate[k] > mx) mx = hdr.rate[k];
            for (size_t k = 0; k < (size_t)hdr.w * hdr.h; k++) if (!isfinite(hdr.rate[k])) hdr.rate[k] = mx;
            cls_image im = {hdr.w, hdr.h, hdr.rate};
            found[i] = cls_calib_find_corners(&im, &tg, &nominal, tf->outer_deg, tf->inner_deg, corners + i * npts * 2);
        }
        cls_hdr_free(&hdr);
        cls_ctx_free(tc);
    }
    c->seconds_detect = omp_get_wtime() - t0;
    cls_status st = CLS_OK;
    cls_calib_obs *obs = calloc(n, sizeof *obs);
    if (!obs) st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    size_t m = 0;
    for (size_t i = 0; i < n && !st; i++) {
        if (errs[i]) { st = cls_error(ctx, CLS_ERR_INPUT, NULL, 0, "%s", errs[i]); break; }
        if (!found[i]) {
            cls_warn(ctx, set->target_frames[i].image.file, 0, "target not found (%dx%d inner corners expected); view skipped",
                     tg.cols, tg.rows);
            c->n_skipped++;
            continue;
        }
        obs[m].outer_deg = set->target_frames[i].outer_deg;
        obs[m].inner_deg = set->target_frames[i].inner_deg;
        obs[m].corners = corners + i * npts * 2;
        m++;
    }
    c->n_views = m;
    c->rig = nominal;
    if (!st) st = cls_calib_solve(&c->rig, ctx, &tg, m, obs, &c->solve);
    if (!st && set->n_flat == 0) st = cls_error(ctx, CLS_ERR_INPUT, set->manifest_path, 0, "photometric_reference.frames: none; the photometric scale needs the luminance standard's images");
    if (!st) {
        cls_hdr flat;
        memset(&flat, 0, sizeof flat);
        st = cls_mset_merge(&flat, ctx, set, set->flat, set->n_flat, NULL, "photometric reference");
        if (!st) st = cls_calib_photometric(&c->rig, ctx, flat.w, flat.h, flat.rate, flat.var, set->reference_luminance,
                                            set->reference_rel_uncertainty, &c->phot);
        cls_hdr_free(&flat);
    }
    c->camera_distance_m = cls_calib_camera_distance(&c->rig);
    c->seconds_total = omp_get_wtime() - t0;
    cli_progress(label, 1.0);
    for (size_t i = 0; i < n; i++) free(errs[i]);
    free(errs); free(found); free(corners); free(obs);
    return st;
}

static void calibrate_help(FILE *f) {
    fprintf(f, "usage: cls calibrate SETDIR [-o FILE] [--json]\n\n"
               "Calibrates a camera-goniophotometer measurement set (docs/CALIBRATION.md): finds the\n"
               "chessboard's corners (OpenCV, sub-pixel), then one Ceres problem recovers the camera\n"
               "intrinsics and distortion, the camera pose relative to the goniometer, the inner\n"
               "axis's tilt, offset and zero, and the lamp's offset, with a robust loss and 1-sigma\n"
               "uncertainties from the covariance; then the photometric scale and vignetting from\n"
               "the luminance standard. Writes the calibration file (default SETDIR/calibration.json,\n"
               "which 'cls resample SETDIR' reads) and prints the residuals and every parameter.\n"
               "  -o FILE  where to write the calibration (the set itself is never modified)\n"
               "  --json   one JSON object: reprojection_rms_px, camera_distance_m, parameters\n"
               "           {name: {value, sigma}} (the names and units of truth.json), ...\n");
}

static json_object *calibration_json(const cli_calibration *c, const char *file) {
    json_object *j = json_object_new_object();
    json_object_object_add(j, "calibration_file", json_object_new_string(file));
    json_object_object_add(j, "reprojection_rms_px", cli_json_num(c->solve.rms_px));
    json_object_object_add(j, "reprojection_max_px", cli_json_num(c->solve.max_px));
    json_object_object_add(j, "camera_distance_m", cli_json_num(c->camera_distance_m));
    json_object_object_add(j, "views_used", json_object_new_int64((int64_t)c->n_views));
    json_object_object_add(j, "views_skipped", json_object_new_int64((int64_t)c->n_skipped));
    json_object_object_add(j, "points", json_object_new_int64((int64_t)c->solve.n_points));
    json_object_object_add(j, "iterations", json_object_new_int(c->solve.iterations));
    json_object_object_add(j, "termination", json_object_new_string(c->solve.termination));
    json_object_object_add(j, "photometric_fit_rms_rel", cli_json_num(c->phot.rms_rel));
    json_object *p = json_object_new_object();
    for (int i = 0; i < CLS_RIG_COUNT; i++) {
        json_object *e = json_object_new_object();
        json_object_object_add(e, "value", cli_json_num(c->rig.p[i]));
        json_object_object_add(e, "sigma", cli_json_num(c->rig.sigma[i]));
        json_object_object_add(p, cls_rig_param_name(i), e);
    }
    json_object_object_add(j, "parameters", p);
    json_object_object_add(j, "time_detect_s", cli_json_num(c->seconds_detect));
    json_object_object_add(j, "time_solve_s", cli_json_num(c->solve.seconds));
    json_object_object_add(j, "time_s", cli_json_num(c->seconds_total));
    return j;
}

static void calibration_print(const cli_calibration *c, const char *file) {
    printf("calibration: %zu target views (%zu skipped), %zu corners; reprojection rms %.4f px, max %.4f px; "
           "%d iterations (%s); %.1f s\n", c->n_views, c->n_skipped, c->solve.n_points, c->solve.rms_px, c->solve.max_px,
           c->solve.iterations, c->solve.termination, c->seconds_total);
    printf("photometric fit: %zu pixels, rms %.3f %%\n", c->phot.n_pixels, 100 * c->phot.rms_rel);
    printf("camera distance %.5f m\n", c->camera_distance_m);
    printf("  %-34s %16s %14s\n", "parameter", "value", "sigma");
    for (int i = 0; i < CLS_RIG_COUNT; i++)
        printf("  %-34s %16.9g %14.3g\n", cls_rig_param_name(i), c->rig.p[i], c->rig.sigma[i]);
    printf("-> %s\n", file);
}

static cls_status write_calibration(cls_ctx *ctx, const cls_mset *set, const cli_calibration *c, const char *path) {
    cls_calib_file_info info = {.set_name = set->name, .solve = &c->solve, .phot = &c->phot,
                                .n_views_skipped = c->n_skipped, .camera_distance_m = c->camera_distance_m};
    return cls_calib_write(ctx, path, &c->rig, &info);
}

int cmd_calibrate(int argc, char **argv) {
    const char *dir = NULL, *out = NULL;
    int json = 0;
    enum { O_HELP, O_JSON, O_OUT };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0}, [O_JSON] = {"json", 0, 0}, [O_OUT] = {NULL, 'o', 1},
                                   {NULL, 0, 0}};
    cli_args args;
    int rc = cli_args_init(&args, "calibrate", opts, argc, argv);
    if (rc) return rc;
    for (int opt; rc == 0 && (opt = cli_args_next(&args)) != CLI_ARGS_END;) {
        if (opt == CLI_ARGS_ERROR) rc = 2;
        else if (opt == O_HELP) { calibrate_help(stdout); cli_args_free(&args); return 0; }
        else if (opt == O_JSON) json = 1;
        else if (opt == O_OUT) out = args.value;
    }
    if (!rc && args.npos > 1) rc = cli_usage_error("calibrate", "one set only ('%s' is extra)", args.pos[1]);
    if (!rc && args.npos == 1) dir = args.pos[0];
    cli_args_free(&args);
    if (rc) return rc;
    if (!dir) return cli_usage_error("calibrate", "needs SETDIR");
    char def[4096];
    if (!out) {
        snprintf(def, sizeof def, "%s/calibration.json", dir);
        out = def;
    } else {
        char outbuf[4096];
        if ((rc = cli_output_file("calibrate", out, "calibration", ".json", (const char *const[]){".json", NULL}, outbuf,
                                  sizeof outbuf)))
            return rc;
        snprintf(def, sizeof def, "%s", outbuf);
        out = def;
    }
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_mset *set = NULL;
    cli_calibration c;
    cls_status st = cls_mset_read(&set, ctx, dir);
    if (!st && cli_same_file(out, set->manifest_path)) st = cls_error(ctx, CLS_ERR_USAGE, out, 0, "the output is the set's manifest — choose another name");
    if (!st) st = calibrate_set(ctx, set, &c);
    if (!st) st = write_calibration(ctx, set, &c, out);
    rc = 0;
    if (st) rc = cli_fail(ctx, st);
    else {
        cli_print_warnings(ctx);
        if (json) cli_print_json(calibration_json(&c, out));
        else calibration_print(&c, out);
    }
    cls_mset_free(set);
    cls_ctx_free(ctx);
    return rc;
}

/* ---------------------------------------------------------------- resampling of a set */

int cli_is_measurement_set(const char *path) {
    struct stat sb;
    if (stat(path, &sb) != 0 || !S_ISDIR(sb.st_mode)) return 0;
    char m[4096];
    snprintf(m, sizeof m, "%s/manifest.json", path);
    return stat(m, &sb) == 0;
}

typedef struct set_frames { const cls_mset *set; } set_frames;

static cls_status set_get(void *user, cls_ctx *tctx, size_t i, cls_pixel_frame *f) {
    const cls_mset *set = ((set_frames *)user)->set;
    const cls_mset_frame *fr = &set->frames[i];
    cls_hdr *h = calloc(1, sizeof *h);
    if (!h) return cls_error(tctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    char what[64];
    snprintf(what, sizeof what, "frame %zu", i + 1);
    cls_status st = cls_mset_merge(h, tctx, set, fr->exposures, fr->n_exposures, fr->roi, what);
    if (st) { cls_hdr_free(h); free(h); return st; }
    f->outer_deg = fr->outer_deg;
    f->inner_deg = fr->inner_deg;
    memcpy(f->roi, fr->roi, sizeof f->roi);
    f->rate = h->rate;
    f->var = h->var;
    f->opaque = h;
    return CLS_OK;
}

static void set_release(void *user, cls_pixel_frame *f) {
    (void)user;
    cls_hdr *h = f->opaque;
    if (h) { cls_hdr_free(h); free(h); }
    f->opaque = NULL;
}

/* The largest gap the frames may leave on the sphere of directions. */
#define CLI_MAX_COVERAGE_GAP_DEG 15.0

cls_status cli_resample_set(cls_ctx *ctx, const char *dir, const char *calib_path, const cls_resample_opts *o,
                            cls_lightfield **lf, cls_resample_report *rep) {
    char def[4096];
    if (!calib_path) {
        snprintf(def, sizeof def, "%s/calibration.json", dir);
        calib_path = def;
        struct stat sb;
        if (stat(def, &sb) != 0)
            return cls_error(ctx, CLS_ERR_INPUT, dir, 0, "no calibration (%s): run 'cls calibrate %s' first, or pass --calibration FILE", def, dir);
    }
    cls_mset *set = NULL;
    cls_status st = cls_mset_read(&set, ctx, dir);
    if (st) return st;
    cls_rig rig;
    st = cls_calib_read(&rig, ctx, calib_path);
    if (!st && (rig.width != set->width || rig.height != set->height))
        st = cls_error(ctx, CLS_ERR_INPUT, calib_path, 0, "calibration is for a %dx%d sensor, the set's is %dx%d",
                       rig.width, rig.height, set->width, set->height);
    if (!st) {
        cls_mset_coverage cov;
        cls_mset_coverage_of(set, &rig, &cov);
        if (!(cov.max_gap_deg <= CLI_MAX_COVERAGE_GAP_DEG)) {
            double c, g;
            cls_dir_to_cgamma(cov.worst_direction, &c, &g);
            st = cls_error(ctx, CLS_ERR_INPUT, set->manifest_path, 0,
                           "frames: %zu lamp positions leave a gap of %.1f deg on the sphere of directions (around "
                           "C %.0f, gamma %.0f deg); every direction must be within %.0f deg of a position",
                           set->n_frames, cov.max_gap_deg, c, g, CLI_MAX_COVERAGE_GAP_DEG);
        }
    }
    if (!st) {
        set_frames sf = {set};
        cls_frame_source src = {.n = set->n_frames, .get = set_get, .release = set_release, .user = &sf,
                                .quantity = set->quantity, .name = dir};
        cls_resample_opts oo = *o;
        oo.progress_fn = cli_progress;
        oo.progress_user = (void *)"resample";
        st = cls_resample_pixels(lf, ctx, &rig, set->lamp_envelope, &src, &oo, rep);
    }
    if (!st) {
        char hex[65];
        st = cls_lf_set_text(*lf, ctx, "source_name", set->name ? set->name : dir);
        if (!st && cli_sha256_file(set->manifest_path, hex)) st = cls_lf_set_text(*lf, ctx, "source_sha256", hex);
        if (!st) st = cls_lf_set_text(*lf, ctx, "tool_version", "cls " CLS_VERSION_STRING);
        if (!st) st = cls_lf_set_text(*lf, ctx, "command_line", cli_command_line);
        if (st) { cls_lf_free(*lf); *lf = NULL; }
    }
    cls_mset_free(set);
    return st;
}

/* ---------------------------------------------------------------- for the demo */

cls_status cli_calibrate_set_file(cls_ctx *ctx, const char *dir, const char *out, cls_rig *rig, double *rms_px,
                                  double *seconds) {
    cls_mset *set = NULL;
    cli_calibration c;
    cls_status st = cls_mset_read(&set, ctx, dir);
    if (!st) st = calibrate_set(ctx, set, &c);
    if (!st) st = write_calibration(ctx, set, &c, out);
    if (!st) {
        *rig = c.rig;
        *rms_px = c.solve.rms_px;
        *seconds = c.seconds_total;
    }
    cls_mset_free(set);
    return st;
}
