/* Start-up of the cls command, measured by running the process (issue 11): the wall time of
 * `cls --help`, `cls info` of an IES file, of a canned source and of a TM-25 file, next to
 * `exrheader` of the same canned source (the yardstick: a small program on the same OpenEXR
 * library), `cls-all --help` (the binary with every library, which the heavy commands run) and
 * a command handed from cls to cls-all. Runs alternate, so a drift of the machine's speed
 * touches every case alike; each figure is the median and the minimum of N runs.
 * With a corpus folder: `cls info --json` of all its .ies and .ldt files, one process each and
 * all in one call, in files per second. Then `cls info` of a file of RAYS rays (default 10^7,
 * 280 MB in /tmp; 0 leaves it out) against `cat` of the same file from the page cache, 15
 * runs each, alternating.
 * usage: bench_startup [N (default 50)] [CORPUS_DIR (default ../shared/corpus, if present)] [RAYS] */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Runs argv with stdout and stderr to /dev/null; returns the exit status (or -1), *secs. */
static int run(char *const argv[], double *secs) {
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    double t0 = now();
    pid_t pid;
    int rc = posix_spawnp(&pid, argv[0], &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) return -1;
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    *secs = now() - t0;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

static int cmp_double(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static int has_suffix(const char *s, const char *suf) {
    size_t a = strlen(s), b = strlen(suf);
    return a >= b && strcasecmp(s + a - b, suf) == 0;
}

/* every .ies / .ldt file below dir */
static void collect(const char *dir, char ***list, size_t *n, size_t *cap) {
    DIR *d = opendir(dir);
    if (!d) return;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') continue;
        char p[4096];
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        struct stat sb;
        if (stat(p, &sb) != 0) continue;
        if (S_ISDIR(sb.st_mode)) collect(p, list, n, cap);
        else if (S_ISREG(sb.st_mode) && (has_suffix(p, ".ies") || has_suffix(p, ".ldt"))) {
            if (*n == *cap) *list = realloc(*list, (*cap = *cap ? 2 * *cap : 64) * sizeof **list);
            (*list)[(*n)++] = strdup(p);
        }
    }
    closedir(d);
}

static const char ies_text[] =
    "IESNA:LM-63-2002\n[TEST] bench_startup\n[MANUFAC] cls\nTILT=NONE\n"
    "1 1000 1 5 1 1 2 0.1 0.1 0\n1 1 10\n0 22.5 45 67.5 90\n0\n300 280 200 90 0\n";

int main(int argc, char **argv) {
    int N = argc > 1 ? atoi(argv[1]) : 50;
    if (N < 3) N = 3;
    const char *corpus = argc > 2 ? argv[2] : CLS_CORPUS_DEFAULT;
    char cls[4096], all[4096];
    snprintf(cls, sizeof cls, "%s", CLS_BINARY);
    snprintf(all, sizeof all, "%s", CLS_BINARY);
    char *slash = strrchr(all, '/');
    snprintf(slash ? slash + 1 : all, sizeof all - (size_t)(slash ? slash + 1 - all : 0), "cls-all");

    char dir[] = "/tmp/bench_startup.XXXXXX";
    if (!mkdtemp(dir)) { perror("mkdtemp"); return 1; }
    char ies[4200], rays[4200], exr[4200];
    snprintf(ies, sizeof ies, "%s/t.ies", dir);
    snprintf(rays, sizeof rays, "%s/d.tm25ray", dir);
    snprintf(exr, sizeof exr, "%s/d.cls.exr", dir);
    FILE *f = fopen(ies, "w");
    if (!f || fputs(ies_text, f) < 0 || fclose(f) != 0) { perror(ies); return 1; }
    double t;
    char *mk_rays[] = {cls, "synth", "rays", "disk", "-n", "20000", "-o", rays, NULL};
    char *mk_exr[] = {cls, "resample", rays, "-o", exr, "--res", "4,4,8,8", NULL};
    if (run(mk_rays, &t) != 0 || run(mk_exr, &t) != 0) {
        fprintf(stderr, "bench_startup: cannot make the test files with %s\n", cls);
        return 1;
    }

    char *c_exrh[] = {"exrheader", exr, NULL};
    char *c_help[] = {cls, "--help", NULL};
    char *c_ies[] = {cls, "info", ies, NULL};
    char *c_exr[] = {cls, "info", exr, NULL};
    char *c_tm25[] = {cls, "info", rays, NULL};
    char *c_all[] = {all, "--help", NULL};
    char *c_hand[] = {cls, "compare", "--help", NULL};
    struct { const char *name; char **argv; double *t; int ok; } cs[] = {
        {"exrheader F.cls.exr", c_exrh, NULL, 1}, {"cls --help", c_help, NULL, 1},
        {"cls info F.ies", c_ies, NULL, 1},       {"cls info F.cls.exr (4,4,8,8)", c_exr, NULL, 1},
        {"cls info F.tm25ray (20000 rays)", c_tm25, NULL, 1}, {"cls-all --help", c_all, NULL, 1},
        {"cls compare --help (handed to cls-all)", c_hand, NULL, 1},
    };
    enum { NC = sizeof cs / sizeof cs[0] };
    int have_exrheader = run(c_exrh, &t) == 0;
    for (int c = 0; c < NC; c++) cs[c].t = calloc((size_t)N, sizeof(double));
    for (int i = 0; i < N; i++)
        for (int c = have_exrheader ? 0 : 1; c < NC; c++)
            if (run(cs[c].argv, &cs[c].t[i]) != 0) cs[c].ok = 0;
    printf("start-up, %d runs each, alternating (wall time of the process):\n", N);
    printf("  %-40s %9s %9s %9s\n", "command", "median ms", "min ms", "/ exrheader");
    double ref = 0;
    for (int c = have_exrheader ? 0 : 1; c < NC; c++) {
        qsort(cs[c].t, (size_t)N, sizeof(double), cmp_double);
        double med = cs[c].t[N / 2];
        if (c == 0) ref = med;
        printf("  %-40s %9.2f %9.2f", cs[c].name, 1e3 * med, 1e3 * cs[c].t[0]);
        if (ref > 0) printf(" %9.2fx", med / ref);
        printf("%s\n", cs[c].ok ? "" : "   (a run failed)");
    }
    if (!have_exrheader) printf("  (exrheader not found: install the openexr package for the yardstick)\n");

    /* the corpus: one process per file, then all files in one call */
    char **list = NULL;
    size_t nf = 0, cap = 0;
    collect(corpus, &list, &nf, &cap);
    if (nf == 0) {
        printf("corpus: no .ies or .ldt files under %s — skipped\n", corpus);
    } else {
        double t0 = now(), ti;
        int failed = 0;
        for (size_t i = 0; i < nf; i++) {
            char *a[] = {cls, "info", "--json", list[i], NULL};
            if (run(a, &ti) < 0) failed++;
        }
        double t_each = now() - t0;
        char **a = malloc((nf + 4) * sizeof *a);
        a[0] = cls;
        a[1] = "info";
        a[2] = "--json";
        for (size_t i = 0; i < nf; i++) a[3 + i] = list[i];
        a[3 + nf] = NULL;
        double t_one = 0;
        int rc = run(a, &t_one);
        printf("corpus %s: %zu IES/LDT files\n", corpus, nf);
        printf("  cls info --json, one process a file:  %.3f s, %.0f files/s%s\n", t_each, (double)nf / t_each,
               failed ? " (some runs failed to start)" : "");
        printf("  cls info --json, all in one call:     %.3f s, %.0f files/s (exit status %d%s)\n", t_one,
               (double)nf / t_one, rc, rc == 1 ? ": some files have errors" : "");
        free(a);
        for (size_t i = 0; i < nf; i++) free(list[i]);
        free(list);
    }
    /* a large ray file: cls info reads every ray; cat is the page cache's own speed */
    long long nbig = argc > 3 ? atoll(argv[3]) : 10000000LL;
    char big[4200];
    snprintf(big, sizeof big, "%s/big.tm25ray", dir);
    if (nbig > 0) {
        char nstr[32];
        snprintf(nstr, sizeof nstr, "%lld", nbig);
        char *mk_big[] = {cls, "synth", "rays", "parabolic", "-n", nstr, "-o", big, NULL};
        char *c_cat[] = {"cat", big, NULL};
        char *c_info[] = {cls, "info", big, NULL};
        enum { NB = 15 };
        double tc[NB], ti[NB];
        int ok = run(mk_big, &t) == 0 && run(c_cat, &t) == 0; /* the second: into the page cache */
        for (int i = 0; i < NB && ok; i++) ok = run(c_cat, &tc[i]) == 0 && run(c_info, &ti[i]) == 0;
        if (!ok) {
            printf("ray file of %lld rays: could not be made or read — skipped\n", nbig);
        } else {
            qsort(tc, NB, sizeof(double), cmp_double);
            qsort(ti, NB, sizeof(double), cmp_double);
            struct stat sb;
            double mb = stat(big, &sb) == 0 ? (double)sb.st_size / 1e6 : 0;
            printf("ray file of %lld rays (%.0f MB), page cache, %d runs each, alternating:\n", nbig, mb, NB);
            printf("  cat:      median %.3f s, min %.3f s\n", tc[NB / 2], tc[0]);
            printf("  cls info: median %.3f s, min %.3f s — %.2fx cat (medians)\n", ti[NB / 2], ti[0],
                   ti[NB / 2] / tc[NB / 2]);
        }
        unlink(big);
    }
    for (int c = 0; c < NC; c++) free(cs[c].t);
    unlink(ies);
    unlink(rays);
    unlink(exr);
    rmdir(dir);
    return 0;
}
