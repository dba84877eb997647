/* Benchmark of the ray path: TM-25 read rate, resampling time (pass by pass) and peak
 * memory for 1e5, 1e6 and 1e7 synthetic rays of the parabolic lamp, next to the textbook
 * baseline of one FLANN kNN query per grid node, with the near-field error of each
 * (E_rel_l2 against the exact lamp at 1 and 2 box sizes) so the gain is measured at known
 * accuracy. Each measurement runs in its own process so its peak RSS is its own.
 *
 * The default options: the box shape and the st grid (16,16,64,64 or 16,16,128,128) are
 * chosen by the held-out validation, whose time is printed apart.
 * usage: bench_resample [--dir DIR] [--baseline-max N] [N ...]   (default 1e5 1e6 1e7;
 *        the baseline runs up to 1e6 rays unless --baseline-max says otherwise) */
#include "cls_acquire.h"
#include "cls_core.h"
#include "cls_resample.h"
#include "cls_generators.h"

#include <omp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#define BLOCK 65536

static double peak_rss_mib(void) {
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return ru.ru_maxrss / 1024.0;
}

static int die(cls_ctx *ctx, const char *what) {
    fprintf(stderr, "bench: %s: %s\n", what, cls_ctx_message(ctx));
    return 1;
}

static int make_file(const char *path, uint64_t n) {
    struct stat st;
    if (stat(path, &st) == 0 && st.st_size > (off_t)(n * 28)) return 0;
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_lamp *lamp;
    if (cls_lamp_create(&lamp, ctx, "parabolic")) return die(ctx, "lamp");
    cls_tm25_write_info info = {.quantity = CLS_LUMINANCE, .name = "bench parabolic"};
    cls_tm25_writer *w;
    if (cls_tm25_writer_open(&w, ctx, path, &info)) return die(ctx, "open writer");
    cls_ray *buf = malloc(BLOCK * sizeof(cls_ray));
    for (uint64_t b = 0; b * BLOCK < n; b++) {
        size_t cnt = (size_t)(n - b * BLOCK < BLOCK ? n - b * BLOCK : BLOCK);
        cls_lamp_sample_rays(lamp, 11, b, cnt, buf);
        for (size_t i = 0; i < cnt; i++) buf[i].flux *= (double)cnt / (double)n;
        if (cls_tm25_writer_write(w, buf, cnt)) return die(ctx, "write");
    }
    if (cls_tm25_writer_finish(w)) return die(ctx, "finish");
    free(buf);
    cls_lamp_free(lamp);
    cls_ctx_free(ctx);
    return 0;
}

static int read_rate(const char *path, uint64_t n) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_tm25_reader *r;
    if (cls_tm25_open(&r, ctx, path)) return die(ctx, "open");
    cls_ray *buf = malloc(BLOCK * sizeof(cls_ray));
    double best = 0;
    for (int pass = 0; pass < 3; pass++) { /* the first pass fills the page cache */
        cls_tm25_rewind(r);
        double t = omp_get_wtime(), sum = 0;
        size_t got;
        uint64_t total = 0;
        do {
            if (cls_tm25_read(r, buf, BLOCK, &got)) return die(ctx, "read");
            for (size_t i = 0; i < got; i++) sum += buf[i].flux;
            total += got;
        } while (got);
        double rate = total / (omp_get_wtime() - t);
        if (rate > best) best = rate;
        if (total != n) { fprintf(stderr, "bench: read %llu of %llu rays\n", (unsigned long long)total, (unsigned long long)n); return 1; }
        (void)sum;
    }
    printf("  read:     %.1f M rays/s from page cache (%.0f MB/s)\n", best / 1e6, best * 28 / 1e6);
    free(buf);
    cls_tm25_close(r);
    cls_ctx_free(ctx);
    return 0;
}

static cls_status rd(void *u, cls_ray *b, size_t m, size_t *n) { return cls_tm25_read(u, b, m, n); }
static cls_status rw(void *u) { return cls_tm25_rewind(u); }

/* Near-field error against the exact lamp at `boxes` box sizes, 32 x 32 receiver points. */
static double near_error(cls_lightfield *lf, const cls_lamp *lamp, double boxes) {
    int n = 32;
    double bs = cls_box_size(lf->box), d = boxes * bs;
    double ex = lf->box.max.x - lf->box.min.x, ey = lf->box.max.y - lf->box.min.y;
    double z = lf->box.max.z + d, size = (ex > ey ? ex : ey) + 2 * d * tan(60 * CLS_PI / 180);
    double num = 0, den = 0;
#pragma omp parallel for reduction(+ : num, den) schedule(dynamic, 8)
    for (int c = 0; c < n * n; c++) {
        cls_vec3 p = cls_v3(-0.5 * size + (c % n + 0.5) * size / n, -0.5 * size + (c / n + 0.5) * size / n, z);
        double a = cls_lf_illuminance(lf, p, cls_v3(0, 0, -1), 2), b = cls_lamp_illuminance(lamp, p, cls_v3(0, 0, -1));
        num += (a - b) * (a - b);
        den += b * b;
    }
    return sqrt(num / den);
}

static int resample(const char *path, cls_resample_method m) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    cls_tm25_reader *r;
    if (cls_tm25_open(&r, ctx, path)) return die(ctx, "open");
    cls_ray_source src = {rd, rw, r, CLS_LUMINANCE, path, 0};
    cls_resample_opts o;
    cls_resample_opts_default(&o);
    o.method = m;
    cls_lightfield *lf;
    cls_resample_report rep;
    double t = omp_get_wtime();
    if (cls_resample_rays(&lf, ctx, &src, &o, &rep)) return die(ctx, "resample");
    double wall = omp_get_wtime() - t, rss = peak_rss_mib();
    cls_lamp *lamp;
    cls_lamp_create(&lamp, ctx, "parabolic");
    double e1 = near_error(lf, lamp, 1), e2 = near_error(lf, lamp, 2);
    printf("  %-8s  wall %7.2f s (validation %.2f; final build: extent %.2f, deposit %.2f, index %.2f, queries %.2f),"
           " peak RSS %6.0f MiB, grid %d,%d,%d,%d, box thickness %g, flux out/in %.5f, E_rel_l2 %.4f @1 box, %.4f @2 boxes\n",
           m == CLS_RESAMPLE_BINNED ? "binned" : m == CLS_RESAMPLE_KDE ? "kde" : "node-kNN", wall, rep.seconds_validation,
           rep.seconds_pass1, rep.seconds_bin, rep.seconds_index, rep.seconds_query, rss, rep.nu, rep.nv, rep.ns, rep.nt,
           rep.min_thickness, rep.flux_out / rep.flux_in, e1, e2);
    fflush(stdout);
    cls_lamp_free(lamp);
    cls_lf_free(lf);
    cls_tm25_close(r);
    cls_ctx_free(ctx);
    return 0;
}

static int in_child(int (*fn)(const char *, uint64_t), const char *path, uint64_t n, int method) {
    fflush(stdout);
    pid_t pid = fork();
    if (pid == 0) {
        int rc = fn ? fn(path, n) : resample(path, (cls_resample_method)method);
        fflush(stdout);
        _exit(rc);
    }
    int st;
    waitpid(pid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 1;
}

int main(int argc, char **argv) {
    const char *dir = "/tmp";
    double baseline_max = 1e6;
    uint64_t ns[16];
    int nn = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--dir") && i + 1 < argc) dir = argv[++i];
        else if (!strcmp(argv[i], "--baseline-max") && i + 1 < argc) baseline_max = atof(argv[++i]);
        else if (nn < 16) ns[nn++] = (uint64_t)atof(argv[i]);
    }
    if (!nn) { ns[0] = 100000; ns[1] = 1000000; ns[2] = 10000000; nn = 3; }
    char host[256] = "?";
    gethostname(host, sizeof host);
    printf("bench_resample: parabolic lamp, default options (box and grid chosen by validation), %d threads, host %s\n",
           omp_get_max_threads(), host);
    for (int i = 0; i < nn; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/cls-bench-%llu.tm25ray", dir, (unsigned long long)ns[i]);
        printf("%llu rays (%s)\n", (unsigned long long)ns[i], path);
        if (in_child(make_file, path, ns[i], 0) || in_child(read_rate, path, ns[i], 0)) return 1;
        if (in_child(NULL, path, ns[i], CLS_RESAMPLE_BINNED)) return 1;
        if (in_child(NULL, path, ns[i], CLS_RESAMPLE_KDE)) return 1;
        if (ns[i] <= baseline_max && in_child(NULL, path, ns[i], CLS_RESAMPLE_NODE_KNN)) return 1;
    }
    return 0;
}
