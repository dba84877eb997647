/* benchrun.h — for the benchmarks that drive the cls command as a user does (bench_camera,
 * bench_bigfile): run it as a child process and measure it. */
#ifndef CLS_BENCHRUN_H
#define CLS_BENCHRUN_H

#include <json-c/json.h>
#include <math.h>
#include <omp.h>
#include <stdio.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

/* Runs `cls args...` (CLS_BINARY) with stdout to out_path; returns the exit status, the wall
 * time and the peak RSS (MiB, the child's maximum resident set from wait4). */
static inline int bench_run(char *const argv[], const char *out_path, double *secs, double *rss_mib) {
    double t0 = omp_get_wtime();
    fflush(stdout); /* the child must not inherit unwritten output */
    pid_t pid = fork();
    if (pid < 0) return -1;
    if (pid == 0) {
        FILE *f = freopen(out_path, "w", stdout);
        (void)f;
        execv(CLS_BINARY, argv);
        _exit(127);
    }
    int status = 0;
    struct rusage ru;
    if (wait4(pid, &status, 0, &ru) < 0) return -1;
    *secs = omp_get_wtime() - t0;
    *rss_mib = ru.ru_maxrss / 1024.0;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

/* A number of a JSON object, NaN when absent. */
static inline double bench_jnum(json_object *o, const char *key) {
    json_object *v;
    return o && json_object_object_get_ex(o, key, &v) ? json_object_get_double(v) : NAN;
}

#endif
