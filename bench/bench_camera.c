#define _DEFAULT_SOURCE /* wait4 */
/* Benchmark of the camera-goniophotometer path on the demo's measurement set: the time of
 * the simulator, of the calibration (corner detection and the Ceres solve apart), the
 * resampling throughput in pixels (radiance samples) per second, and each step's peak
 * memory (the child's maximum resident set, from wait4). It drives the cls command, as a
 * user would.
 *
 * usage: bench_camera [LAMP] [DIR]   (default parabolic, /tmp/bench_camera) */
#include "cls_core.h"
#include "benchrun.h"

#include <json-c/json.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>


int main(int argc, char **argv) {
    const char *lamp = argc > 1 ? argv[1] : "parabolic";
    const char *dir = argc > 2 ? argv[2] : "/tmp/bench_camera";
    char set[4096], exr[4096], out[4096], cmd[8192];
    snprintf(set, sizeof set, "%s/set", dir);
    snprintf(exr, sizeof exr, "%s/lf.cls.exr", dir);
    snprintf(out, sizeof out, "%s/out.json", dir);
    snprintf(cmd, sizeof cmd, "rm -rf '%s' && mkdir -p '%s'", set, dir);
    if (system(cmd) != 0) return 1;
    printf("bench_camera: lamp %s, %d threads, cls = %s\n", lamp, omp_get_max_threads(), CLS_BINARY);
    double s, m;
    char *a1[] = {"cls", "synth", "camera", (char *)lamp, "-o", set, "--json", NULL};
    if (bench_run(a1, out, &s, &m) != 0) { fprintf(stderr, "synth camera failed\n"); return 1; }
    json_object *j = json_object_from_file(out);
    printf("simulate:  %.1f s, peak %.0f MiB: %.0f positions, %.0f lamp images, %.0f target poses\n", s, m,
           bench_jnum(j, "frames"), bench_jnum(j, "lamp_images"), bench_jnum(j, "target_frames"));
    json_object_put(j);
    snprintf(cmd, sizeof cmd, "du -sm '%s' | cut -f1", set);
    FILE *p = popen(cmd, "r");
    int mb = 0;
    if (p) { if (fscanf(p, "%d", &mb) != 1) mb = 0; pclose(p); }
    printf("           set on disk: %d MiB\n", mb);
    char *a2[] = {"cls", "calibrate", set, "--json", NULL};
    if (bench_run(a2, out, &s, &m) != 0) { fprintf(stderr, "calibrate failed\n"); return 1; }
    j = json_object_from_file(out);
    printf("calibrate: %.2f s wall (corner detection %.2f s, Ceres solve %.3f s), peak %.0f MiB; %.0f views, "
           "%.0f corners, rms %.4f px\n", s, bench_jnum(j, "time_detect_s"), bench_jnum(j, "time_solve_s"), m, bench_jnum(j, "views_used"),
           bench_jnum(j, "points"), bench_jnum(j, "reprojection_rms_px"));
    json_object_put(j);
    char *a3[] = {"cls", "resample", set, "-o", exr, "--json", NULL};
    if (bench_run(a3, out, &s, &m) != 0) { fprintf(stderr, "resample failed\n"); return 1; }
    j = json_object_from_file(out);
    double n = bench_jnum(j, "rays"), rs = bench_jnum(j, "time_s"), rf = bench_jnum(j, "time_frames_s");
    printf("resample:  %.2f s wall, peak %.0f MiB; %.3g radiance samples (calibrated pixels in the windows):\n"
           "           %.3g pixels/s over the whole command, %.3g pixels/s in the resampler (%.2f s), of which the\n"
           "           frame pass (reading the PNGs, HDR merge, pixel lines) takes %.2f s (%.3g pixels/s)\n",
           s, m, n, n / s, n / rs, rs, rf, n / rf);
    json_object_put(j);
    return 0;
}
