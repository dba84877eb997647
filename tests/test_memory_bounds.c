/* Limits bound memory, not only the values parsed (issue 13, finding 3): the peak resident
 * memory of the cls command (wait4's ru_maxrss) on hostile inputs of 256 MiB, each at most
 * 4 x the input or refused early, with the limit named:
 *  - a scene of one 256 MiB line: refused at the 1 MiB line limit without reading the line
 *    (getline read it whole first: 151 MB for a 100 MB line);
 *  - an IES file of a valid 2 x 2 table followed by 256 MiB of "0 " tokens: read, warned about
 *    (the IES reader kept 24 bytes per token: 14 x the input, 3.5 GB here).
 * CLS_TEST_SCALE=asan uses 32 MiB (AddressSanitizer's shadow memory counts in the RSS). */
#define _DEFAULT_SOURCE /* wait4 */
#include "testutil.h"

#include <sys/resource.h>
#include <sys/wait.h>

/* Runs cls with args (stdout to /dev/null, stderr to errpath); returns the exit status and the
 * peak RSS in bytes. */
static int run_cls(char *const args[], const char *errpath, long *maxrss) {
    pid_t pid = fork();
    if (pid == 0) {
        int o = open("/dev/null", O_WRONLY), e = open(errpath, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        dup2(o, 1);
        dup2(e, 2);
        execv(CLS_BINARY, args);
        _exit(127);
    }
    int status = 0;
    struct rusage ru;
    memset(&ru, 0, sizeof ru);
    while (wait4(pid, &status, 0, &ru) < 0 && errno == EINTR) {}
    *maxrss = ru.ru_maxrss * 1024L;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

static char *slurp_text(const char *path) {
    static char buf[4096];
    FILE *f = fopen(path, "r");
    size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
    if (f) fclose(f);
    buf[n] = 0;
    return buf;
}

/* writes `head`, then `bytes` bytes of the two-byte pattern `pat`, then `tail` */
static int write_big(const char *path, const char *head, size_t bytes, const char *pat, const char *tail) {
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    fputs(head, f);
    static char block[1 << 16];
    for (size_t i = 0; i < sizeof block; i++) block[i] = pat[i & 1];
    for (size_t done = 0; done < bytes;) {
        size_t k = bytes - done < sizeof block ? bytes - done : sizeof block;
        fwrite(block, 1, k, f);
        done += k;
    }
    fputs(tail, f);
    return fclose(f) == 0;
}

int main(void) {
    const char *scale = getenv("CLS_TEST_SCALE");
    size_t big = scale && !strcmp(scale, "asan") ? (size_t)32 << 20 : (size_t)256 << 20;
    char dir[600], scene[700], ies[700], err[700];
    snprintf(dir, sizeof dir, "%s/memory_bounds", t_tmpdir());
    mkdir(dir, 0755);
    snprintf(scene, sizeof scene, "%s/one_line.scene", dir);
    snprintf(ies, sizeof ies, "%s/tokens.ies", dir);
    snprintf(err, sizeof err, "%s/stderr.txt", dir);
    long rss;

    CHECK(write_big(scene, "camera ", big, "xx", "\n"));
    char png[720];
    snprintf(png, sizeof png, "%s/x.png", dir);
    char *a1[] = {"cls", "render", scene, "-o", png, NULL};
    int rc = run_cls(a1, err, &rss);
    printf("scene of one %zu MiB line: exit %d, peak RSS %.1f MiB (%.2f x the input): %s", big >> 20, rc, rss / 1048576.0,
           (double)rss / (double)big, slurp_text(err));
    CHECK(rc == 1);
    CHECK(strstr(slurp_text(err), "line longer than 1048576 bytes") != NULL);
    CHECK((double)rss <= 4.0 * (double)big);
    CHECK(rss < 256L << 20); /* refused early: never near the input's size */
    unlink(scene);

    CHECK(write_big(ies, "IESNA:LM-63-2002\n[TEST] memory\nTILT=NONE\n1 1000 1 2 2 1 2 0.1 0.1 0\n1 1 10\n0 90\n0 90\n"
                         "100 50\n100 50\n", big - 4096, "0 ", "\n")); /* just under the 256 MiB file limit */
    char *a2[] = {"cls", "info", ies, NULL};
    rc = run_cls(a2, err, &rss);
    printf("IES file of %zu MiB (a 2 x 2 table, then tokens): exit %d, peak RSS %.1f MiB (%.2f x the input): %s", big >> 20,
           rc, rss / 1048576.0, (double)rss / (double)big, slurp_text(err));
    CHECK(rc == 0);
    CHECK(strstr(slurp_text(err), "values after the candela table") != NULL);
    CHECK((double)rss <= 4.0 * (double)big);
    unlink(ies);
    unlink(err);
    return t_report("test_memory_bounds");
}
