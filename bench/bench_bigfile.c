#define _DEFAULT_SOURCE /* wait4 */
/* Benchmark of a large ray file end to end, as a user runs it (issue 11, "Big ray files"):
 * N rays of a synthetic lamp written to a TM-25 file by `cls synth rays` (kept and reused
 * when a file of N rays is already there), the time to read the file once (a plain
 * sequential read in 4 MiB blocks: the disk's or the page cache's own speed, measured right
 * before), then `cls resample` with default flags: its wall time, its own report of the
 * validation's share, and its peak resident set (the child's maximum, from wait4).
 *
 * usage: bench_bigfile N [DIR] [LAMP]   (default DIR /tmp/bench_bigfile, LAMP parabolic)
 * e.g.   bench_bigfile 100000000        (2.8 GB)
 *        bench_bigfile 1000000000 /big  (28 GB: more than this machine's memory, so every
 *                                        pass reads from the disk) */
#include "cls_core.h"
#include "benchrun.h"

#include <errno.h>
#include <fcntl.h>
#include <json-c/json.h>
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysinfo.h>
#include <sys/wait.h>
#include <unistd.h>


/* One sequential read of the whole file; bytes read, or -1. */
static long long read_once(const char *path, double *secs) {
    int fd = open(path, O_RDONLY);
    if (fd < 0) return -1;
    size_t cap = (size_t)4 << 20;
    char *buf = malloc(cap);
    if (!buf) { close(fd); return -1; }
    double t0 = omp_get_wtime();
    long long total = 0;
    for (;;) {
        ssize_t n = read(fd, buf, cap);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        total += n;
    }
    *secs = omp_get_wtime() - t0;
    free(buf);
    close(fd);
    return total;
}

static json_object *load_json(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    char buf[1 << 16];
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    return json_tokener_parse(buf);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: bench_bigfile N [DIR] [LAMP]\n");
        return 2;
    }
    long long n = atoll(argv[1]);
    const char *dir = argc > 2 ? argv[2] : "/tmp/bench_bigfile";
    const char *lamp = argc > 3 ? argv[3] : "parabolic";
    if (n < 1000) { fprintf(stderr, "bench_bigfile: N must be at least 1000\n"); return 2; }
    mkdir(dir, 0755);
    char rays[4096], exr[4096], js[4096], nbuf[32], marker[4200];
    snprintf(rays, sizeof rays, "%s/%s-%lld.tm25ray", dir, lamp, n);
    snprintf(exr, sizeof exr, "%s/%s-%lld.cls.exr", dir, lamp, n);
    snprintf(js, sizeof js, "%s/out.json", dir);
    snprintf(marker, sizeof marker, "%s.complete", rays);
    snprintf(nbuf, sizeof nbuf, "%lld", n);
    struct sysinfo si;
    double ram_gib = sysinfo(&si) == 0 ? (double)si.totalram * si.mem_unit / (1 << 30) : NAN;
    printf("bench_bigfile: %lld rays of '%s' in %s; this machine: %d threads, %.1f GiB of memory\n", n, lamp, dir,
           omp_get_max_threads(), ram_gib);

    double secs, rss;
    struct stat st;
    if (stat(marker, &st) != 0 || stat(rays, &st) != 0) {
        char *a[] = {"cls", "synth", "rays", (char *)lamp, "-n", nbuf, "-o", rays, NULL};
        int rc = bench_run(a, js, &secs, &rss);
        if (rc != 0) { fprintf(stderr, "bench_bigfile: cls synth rays failed (%d)\n", rc); return 1; }
        FILE *m = fopen(marker, "w");
        if (m) fclose(m);
        printf("  synth rays: %.1f s, peak RSS %.0f MiB\n", secs, rss);
    } else {
        printf("  synth rays: the file is there already (reused)\n");
    }
    if (stat(rays, &st) != 0) { perror(rays); return 1; }
    double gb = (double)st.st_size / 1e9;
    long long got = read_once(rays, &secs);
    if (got < 0) { perror(rays); return 1; }
    printf("  file: %.2f GB (%s this machine's memory); one sequential read: %.1f s (%.0f MB/s)\n", gb,
           gb * 1e9 > ram_gib * (1 << 30) ? "more than" : "less than", secs, (double)got / 1e6 / secs);
    char *b[] = {"cls", "resample", rays, "-o", exr, "--json", NULL};
    int rc = bench_run(b, js, &secs, &rss);
    if (rc != 0) { fprintf(stderr, "bench_bigfile: cls resample failed (%d)\n", rc); return 1; }
    json_object *o = load_json(js);
    json_object *val = NULL;
    if (o) json_object_object_get_ex(o, "validation", &val);
    printf("  cls resample: %.1f s wall (its own total %.1f s, validation %.1f s), peak RSS %.0f MiB, %.1f M rays/s\n",
           secs, bench_jnum(o, "time_s"), bench_jnum(val, "time_s"), rss, (double)n / 1e6 / secs);
    json_object_put(o);
    return 0;
}
