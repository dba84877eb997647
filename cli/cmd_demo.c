/* cls demo: the main job on the embedded default lamp, end to end. */
#define _XOPEN_SOURCE 700 /* nftw */
#include "cli.h"

#include <errno.h>
#include <stdarg.h>
#include <omp.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>


/* The demo's narration on stdout; with --json only the summary object is printed there. */
static int demo_json;
static void say(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void say(const char *fmt, ...) {
    if (demo_json) return;
    va_list ap;
    va_start(ap, fmt);
    vprintf(fmt, ap);
    va_end(ap);
}

#define DEMO_RAYS 1000000
#define DEMO_LAMP "parabolic"

#include <ftw.h>
#include <unistd.h>

/* Removes the demo's own previous measurement set (only a directory that holds truth.json,
 * i.e. one the simulator wrote). */
static int rm_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw) {
    (void)sb; (void)flag; (void)ftw;
    return remove(path);
}
static int remove_old_set(const char *dir) {
    char t[4200];
    struct stat sb;
    if (stat(dir, &sb) != 0) return 0;
    snprintf(t, sizeof t, "%s/truth.json", dir);
    if (stat(t, &sb) != 0) return -1; /* not ours: leave it alone */
    return nftw(dir, rm_entry, 16, FTW_DEPTH | FTW_PHYS);
}

/* Calibration errors against the truth the simulator returned (never read from truth.json). */
static void print_calibration_errors(const cls_rig *cal, const cls_rig *truth, double rms) {
    double d = cls_v3_len(cls_rig_camera_in_lamp(truth->p, 0, 0)); /* ~ camera distance */
    say("     reprojection rms %.4f px; errors against the simulator's truth (and in sigmas):\n", rms);
    say("     focal %+.4f %% (%.1f sigma), principal point %.3f / %.3f px, k1 %+.3f %%\n",
           100 * (cal->p[CLS_RIG_FX] / truth->p[CLS_RIG_FX] - 1),
           fabs(cal->p[CLS_RIG_FX] - truth->p[CLS_RIG_FX]) / cal->sigma[CLS_RIG_FX],
           fabs(cal->p[CLS_RIG_CX] - truth->p[CLS_RIG_CX]), fabs(cal->p[CLS_RIG_CY] - truth->p[CLS_RIG_CY]),
           100 * (cal->p[CLS_RIG_K1] / truth->p[CLS_RIG_K1] - 1));
    double lo = 0, go = 0, worst = 0;
    int wi = 0;
    for (int i = CLS_RIG_LAMP_X; i <= CLS_RIG_LAMP_Z; i++) lo = fmax(lo, fabs(cal->p[i] - truth->p[i]));
    go = fabs(cal->p[CLS_RIG_INNER_OFFSET] - truth->p[CLS_RIG_INNER_OFFSET]);
    for (int i = 0; i < CLS_RIG_COUNT; i++) {
        if (!(cal->sigma[i] > 0)) continue;
        double z = fabs(cal->p[i] - truth->p[i]) / cal->sigma[i];
        if (z > worst) { worst = z; wi = i; }
    }
    say("     lamp offset %.3f mm, inner-axis offset %.3f mm (%.4f %% of the %.3f m distance);\n"
           "     photometric scale %+.3f %%; largest deviation %.2f sigma (%s)\n",
           1e3 * lo, 1e3 * go, 100 * fmax(lo, go) / d, d,
           100 * (cal->p[CLS_RIG_PHOT_SCALE] / truth->p[CLS_RIG_PHOT_SCALE] - 1), worst, cls_rig_param_name(wi));
}

static void path_join(char *buf, size_t cap, const char *dir, const char *name) { snprintf(buf, cap, "%s/%s", dir, name); }

static void demo_help(void) {
    printf("usage: cls demo [--out DIR] [--from camera|rays] [--json]\n\n"
           "The main job on the embedded default, the synthetic '%s' lamp (a small emitter\n"
           "in the focus of a parabolic mirror):\n"
           "  camera (default): a simulated camera-goniophotometer measurement -> calibration\n"
           "         (camera, goniometer, lamp offset, photometric scale; errors against the\n"
           "         simulator's truth) -> resampling of the calibrated pixels;\n"
           "  rays:   %d synthetic rays in a TM-25 file -> resampling;\n"
           "then the canned light source (.cls.exr) -> verification against the exact lamp ->\n"
           "a picture comparing truth, canned light source and point source on one scale ->\n"
           "IES and EULUMDAT exports. Writes into DIR (default cls-demo) and prints a summary.\n"
           "--json: one JSON object at the end (docs/CLI.md): lamp, from, flux_exact_lm, files,\n"
           "resample, verify, better_than_pointsource, time_s.\n",
           DEMO_LAMP, DEMO_RAYS);
}

/* The camera path of the demo: a simulated measurement, its calibration (errors against the
 * simulator's truth printed), the calibrated pixels resampled into *lf. */
static cls_status demo_camera(cls_ctx *ctx, const cls_lamp *lamp, const char *setdir, const char *calib, int *step,
                              cls_resample_opts *o, cls_lightfield **lf, cls_resample_report *rep) {
    double t = omp_get_wtime();
    if (remove_old_set(setdir) != 0)
        return cls_error(ctx, CLS_ERR_USAGE, setdir, 0, "exists and is not a set the demo simulated; remove it or choose --out");
    cls_synth_camera_opts so;
    cls_synth_camera_opts_default(&so);
    cls_rig truth;
    so.truth_out = &truth;
    so.progress_fn = cli_progress;
    so.progress_user = (void *)"synth camera";
    cls_status st = cls_synth_camera(ctx, setdir, lamp, &so);
    if (st) return st;
    cls_mset *set = NULL;
    size_t nf = 0, nimg = 0, nt = 0;
    if (cls_mset_read(&set, ctx, setdir) == CLS_OK) {
        nf = set->n_frames;
        nt = set->n_target_frames;
        for (size_t i = 0; i < nf; i++) nimg += set->frames[i].n_exposures;
    }
    cls_mset_free(set);
    say("  %d. simulated camera-goniophotometer measurement: %zu lamp positions (%zu images), %zu target\n"
           "     poses, flat field -> %s (%.1f s)\n", (*step)++, nf, nimg, nt, setdir, omp_get_wtime() - t);
    t = omp_get_wtime();
    cls_rig cal;
    double rms, secs;
    st = cli_calibrate_set_file(ctx, setdir, calib, &cal, &rms, &secs);
    if (st) return st;
    say("  %d. calibrated (OpenCV corners, one Ceres problem, luminance standard) -> %s (%.1f s)\n", (*step)++, calib,
           omp_get_wtime() - t);
    print_calibration_errors(&cal, &truth, rms);
    cls_resample_pixels_opts_default(o);
    return cli_resample_set(ctx, setdir, calib, o, lf, rep);
}

/* The picture at one box size: truth | canned light source | point source, on one scale. */
static cls_status demo_picture(cls_ctx *ctx, cls_lightfield *lf, cls_source *ref, const cls_lamp *lamp, const char *png,
                               const char *exr) {
    cls_receiver pl;
    cls_verify_plane_geometry(lf, 1, &pl, 160);
    pl.size_m = 0.5 * pl.size_m; /* the beam: zoom on the middle half */
    size_t cells = (size_t)pl.n * pl.n;
    double *E[3] = {NULL, NULL, NULL};
    cls_status st = CLS_OK;
    for (int i = 0; i < 3; i++)
        if (!(E[i] = malloc(cells * sizeof(double)))) { st = cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory"); goto done; }
    cls_source self = {.kind = CLS_SRC_CANNED, .lf = lf, .quantity = lf->quantity, .box = lf->box, .spec = exr};
    pl.sub = 0; /* a picture: point values */
    st = cls_source_receiver(ref, ctx, &pl, E[0], NULL, NULL);
    if (!st) st = cls_source_receiver(&self, ctx, &pl, E[1], NULL, NULL);
    if (st) goto done;
    for (size_t c = 0; c < cells; c++) {
        cls_vec3 p = cls_receiver_point(&pl, (int)(c % pl.n), (int)(c / pl.n));
        double d = cls_v3_len(p);
        E[2][c] = cls_lamp_intensity(lamp, cls_v3_scale(p, 1 / d)) * (p.z / d) / (d * d);
    }
    double e1 = cls_rel_l2(E[1], E[0], cells), e2 = cls_rel_l2(E[2], E[0], cells);
    char t1[128], t2[128], t3[128], cap[256];
    snprintf(t1, sizeof t1, "exact lamp");
    snprintf(t2, sizeof t2, "canned light source (%.1f %%)", 100 * e1);
    snprintf(t3, sizeof t3, "point source (%.1f %%)", 100 * e2);
    double emax = 0;
    for (size_t c = 0; c < cells; c++) if (E[0][c] > emax) emax = E[0][c];
    snprintf(cap, sizeof cap, "%s lamp, 1 box size in front of its box; relative L2 errors against the exact lamp in "
             "brackets; the scale is clipped at 1.5x the exact maximum", DEMO_LAMP);
    cls_panel panels[3] = {{t1, {pl.n, pl.size_m, pl.z_m, E[0], "lx"}},
                           {t2, {pl.n, pl.size_m, pl.z_m, E[1], "lx"}},
                           {t3, {pl.n, pl.size_m, pl.z_m, E[2], "lx"}}};
    st = cls_export_panels_png(ctx, png, panels, 3, 1.5 * emax, cap);
done:
    for (int i = 0; i < 3; i++) free(E[i]);
    return st;
}

int cmd_demo(int argc, char **argv) {
    const char *dir = "cls-demo";
    int from_rays = 0;
    enum { O_HELP, O_OUT, O_FROM, O_JSON };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0}, [O_OUT] = {"out", 0, 1}, [O_FROM] = {"from", 0, 1},
                                   [O_JSON] = {"json", 0, 0},   {NULL, 0, 0}};
    cli_args a;
    int rc = cli_args_init(&a, "demo", opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&a)) != CLI_ARGS_END;) {
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_OUT) dir = a.value;
        else if (o == O_JSON) demo_json = 1;
        else if (o == O_FROM) {
            if (!strcmp(a.value, "rays")) from_rays = 1;
            else if (!strcmp(a.value, "camera")) from_rays = 0;
            else rc = cli_usage_error("demo", "--from is camera or rays, not '%s'", a.value);
        } else if (o == O_HELP) {
            demo_help();
            cli_args_free(&a);
            return 0;
        }
    }
    if (!rc && a.npos) rc = cli_usage_error("demo", "unknown argument '%s'", a.pos[0]);
    cli_args_free(&a);
    if (rc) return rc;
    if (mkdir(dir, 0755) != 0 && errno != EEXIST) {
        cli_err("%s: cannot create the output directory: %s", dir, strerror(errno));
        return 1;
    }
    char rays[4096], exr[4096], png[4096], setdir[4096], calib[4096], ies[4096], ldt[4096];
    path_join(rays, sizeof rays, dir, DEMO_LAMP ".tm25ray");
    path_join(setdir, sizeof setdir, dir, DEMO_LAMP "-set");
    path_join(calib, sizeof calib, dir, DEMO_LAMP "-calibration.json");
    path_join(ies, sizeof ies, dir, DEMO_LAMP ".ies");
    path_join(ldt, sizeof ldt, dir, DEMO_LAMP ".ldt");
    path_join(exr, sizeof exr, dir, DEMO_LAMP ".cls.exr");
    path_join(png, sizeof png, dir, DEMO_LAMP "-compare.png");
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    double t0 = omp_get_wtime(), t;
    cls_lamp *lamp = NULL;
    cls_lightfield *lf = NULL;
    cls_source ref;
    memset(&ref, 0, sizeof ref);
    cls_resample_report rep;
    cls_verify_result vr;
    cls_farfield *ff = NULL;
    cls_status st = cls_lamp_create(&lamp, ctx, DEMO_LAMP);
    if (st) goto done;
    say("cls demo: lamp '%s' — %s\n", DEMO_LAMP, cls_lamp_description(lamp));
    say("  exact flux %.6g lm\n", cls_lamp_flux(lamp));
    cls_resample_opts o;
    cls_resample_opts_default(&o);
    int step = 1;
    if (from_rays) {
        t = omp_get_wtime();
        st = cls_lamp_write_rays(ctx, rays, lamp, DEMO_RAYS, 1, cli_progress, "rays");
        if (st) goto done;
        say("  %d. %d rays sampled -> %s (%.1f s)\n", step++, DEMO_RAYS, rays, omp_get_wtime() - t);
        t = omp_get_wtime();
        st = cli_resample_file(ctx, rays, &o, 0, -1, &lf, &rep);
        if (st) goto done;
    } else {
        st = demo_camera(ctx, lamp, setdir, calib, &step, &o, &lf, &rep);
        if (st) goto done;
        t = omp_get_wtime() - rep.seconds_total; /* the line below states the resampling's time */
    }
    st = cls_lf_write_exr(ctx, exr, lf);
    if (st) goto done;
    say("  %d. resampled %s to a %d,%d,%d,%d grid on six slabs -> %s (%.1f s)\n", step++,
           from_rays ? "rays" : "calibrated pixels", rep.nu, rep.nv, rep.ns, rep.nt, exr, omp_get_wtime() - t);
    t = omp_get_wtime();
    st = cls_source_open(&ref, ctx, "lamp:" DEMO_LAMP);
    if (st) goto done;
    cls_verify_opts vo;
    cls_verify_opts_default(&vo);
    vo.progress_fn = cli_progress;
    vo.progress_user = "verify";
    st = cls_verify_run(ctx, lf, &ref, &vo, &vr);
    if (st) goto done;
    say("  %d. verified against the exact lamp (%.1f s):\n", step++, omp_get_wtime() - t);
    say("     flux error %+.3f %%, far-field I(C,gamma) error %.2f %%\n", 100 * vr.flux_rel_err, 100 * vr.farfield_rel_l2);
    say("     %-10s %-10s %-16s %-16s\n", "distance", "z [m]", "canned source", "point source");
    for (int i = 0; i < vr.nplanes; i++)
        say("     %-4g box   %-10.4g %6.2f %%         %6.2f %%\n", vr.planes[i].boxes, vr.planes[i].z_m,
               100 * vr.planes[i].E_rel_l2, 100 * vr.planes[i].E_rel_l2_ps);
    t = omp_get_wtime();
    st = demo_picture(ctx, lf, &ref, lamp, png, exr);
    if (st) goto done;
    say("  %d. picture: truth | canned light source | point source -> %s (%.1f s)\n", step++, png, omp_get_wtime() - t);
    t = omp_get_wtime();
    st = cls_farfield_from_lightfield(&ff, ctx, lf, 2.5, 0.5); /* as cls export */
    if (!st) st = cls_export_ies(ctx, ies, ff);
    if (!st) st = cls_export_ldt(ctx, ldt, ff);
    if (st) goto done;
    say("  %d. far field exported: %s, %s (%.1f s)\n", step++, ies, ldt, omp_get_wtime() - t);
    int ok = 1;
    for (int i = 0; i < vr.nplanes && vr.planes[i].boxes <= 2; i++) ok &= vr.planes[i].E_rel_l2 * 5 <= vr.planes[i].E_rel_l2_ps;
    say("summary: the canned light source is %s the point source near the lamp "
           "(%.1f %% vs %.1f %% at 1 box size), flux within %.2f %%; total %.1f s\n",
           ok ? "at least 5x better than" : "NOT 5x better than", 100 * vr.planes[0].E_rel_l2, 100 * vr.planes[0].E_rel_l2_ps,
           100 * fabs(vr.flux_rel_err), omp_get_wtime() - t0);
    if (demo_json) {
        json_object *j = json_object_new_object(), *files = json_object_new_object();
        json_object_object_add(j, "lamp", json_object_new_string(DEMO_LAMP));
        json_object_object_add(j, "from", json_object_new_string(from_rays ? "rays" : "camera"));
        json_object_object_add(j, "flux_exact_lm", cli_json_num(cls_lamp_flux(lamp)));
        if (from_rays) json_object_object_add(files, "rays", json_object_new_string(rays));
        else {
            json_object_object_add(files, "set", json_object_new_string(setdir));
            json_object_object_add(files, "calibration", json_object_new_string(calib));
        }
        json_object_object_add(files, "canned_source", json_object_new_string(exr));
        json_object_object_add(files, "picture", json_object_new_string(png));
        json_object_object_add(files, "ies", json_object_new_string(ies));
        json_object_object_add(files, "ldt", json_object_new_string(ldt));
        json_object_object_add(j, "files", files);
        json_object_object_add(j, "resample", cli_resample_report_json(&rep, lf));
        json_object_object_add(j, "verify", cli_verify_json(&vr, lf->quantity));
        json_object_object_add(j, "better_than_pointsource", json_object_new_boolean(ok));
        json_object_object_add(j, "time_s", cli_json_num(omp_get_wtime() - t0));
        cli_print_json(j);
    }
done:;
    rc = st ? cli_fail(ctx, st) : 0;
    if (!st) cli_print_warnings(ctx);
    cls_source_close(&ref);
    cls_farfield_free(ff);
    cls_lf_free(lf);
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return rc;
}
