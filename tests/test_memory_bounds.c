/* Limits bound memory, not only the values parsed (issue 13, finding 3): the peak resident
 * memory of the cls command (wait4's ru_maxrss) on hostile inputs of 256 MiB, each at most
 * 4 x the input or refused early, with the limit named:
 *  - a scene of one 256 MiB line: refused at the 1 MiB line limit without reading the line
 *    (getline read it whole first: 151 MB for a 100 MB line);
 *  - an IES file of a valid 2 x 2 table followed by 256 MiB of "0 " tokens: read, warned about
 *    (the IES reader kept 24 bytes per token: 14 x the input, 3.5 GB here);
 *  - a manifest of 256 MiB of valid frames, more than the 10^6 the reader takes: refused by the
 *    count of a scan before any frame is parsed (json-c parsed it whole first: 38 x the input);
 *  - a manifest whose one unknown member holds 256 MiB of nested arrays: refused at the 4 MiB
 *    limit for one member, unparsed.
 * The scene's line is 1 GiB (the figure; reading stops at 1 MiB). CLS_TEST_SCALE=asan
 * uses 32 MiB for all (AddressSanitizer's shadow memory counts in the RSS). */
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

/* writes `head`, then copies of `unit` separated by `sep` until `bytes` are written, then `tail` */
static int write_repeat(const char *path, const char *head, size_t bytes, const char *unit, const char *sep,
                        const char *tail) {
    FILE *f = fopen(path, "wb");
    if (!f) return 0;
    fputs(head, f);
    size_t done = 0, ul = strlen(unit), sl = strlen(sep);
    for (size_t i = 0; done + ul + sl < bytes; i++) {
        if (i) fputs(sep, f);
        fputs(unit, f);
        done += ul + (i ? sl : 0);
    }
    fputs(tail, f);
    return fclose(f) == 0;
}

/* A measurement set's header: every member the reader checks before the frames. */
static const char *const set_head =
    "{\"format\":\"cls-measurement-set\",\"version\":1,\"name\":\"hostile\",\"goniometer\":{\"type\":"
    "\"lamp-rotating-two-axis\",\"outer_range_deg\":[-90,90],\"inner_range_deg\":[-180,180],\"nominal_distance_m\":0.8},"
    "\"camera\":{\"model\":\"m\",\"width_px\":640,\"height_px\":480,\"pixel_pitch_m\":6e-06,\"focal_length_m\":0.0048,"
    "\"bit_depth\":12,\"saturation_dn\":4095,\"conversion_gain_e_per_dn\":4,\"read_noise_dn\":2,"
    "\"dark_frames_averaged\":16},\"lamp\":{\"description\":\"d\",\"quantity\":\"luminance\",\"envelope_min_m\":"
    "[-0.05,-0.05,-0.001],\"envelope_max_m\":[0.05,0.05,0.001]}";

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

    size_t line = scale && !strcmp(scale, "asan") ? big : (size_t)1 << 30;
    CHECK(write_big(scene, "camera ", line, "xx", "\n"));
    char png[720];
    snprintf(png, sizeof png, "%s/x.png", dir);
    char *a1[] = {"cls", "render", scene, "-o", png, NULL};
    int rc = run_cls(a1, err, &rss);
    printf("scene of one %zu MiB line: exit %d, peak RSS %.1f MiB (%.3f x the input): %s", line >> 20, rc, rss / 1048576.0,
           (double)rss / (double)line, slurp_text(err));
    CHECK(rc == 1);
    CHECK(strstr(slurp_text(err), "line longer than 1048576 bytes") != NULL);
    CHECK((double)rss <= 4.0 * (double)line);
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

    /* manifests: the set's folder holds the two images every frame names (never opened) */
    char set[700], manifest[760], img[760], dark[760], cal[760];
    snprintf(set, sizeof set, "%s/set", dir);
    mkdir(set, 0755);
    snprintf(manifest, sizeof manifest, "%s/manifest.json", set);
    snprintf(img, sizeof img, "%s/img.png", set);
    snprintf(dark, sizeof dark, "%s/dark.png", set);
    snprintf(cal, sizeof cal, "%s/cal.json", set);
    t_write_text(img, "");
    t_write_text(dark, "");
    char head[2048];
    snprintf(head, sizeof head, "%s,\"frames\":[", set_head);
    size_t mbig = ((size_t)256 << 20) - 4096; /* refused unparsed: the same size under ASan */
    CHECK(write_repeat(manifest, head, mbig,
                       "{\"outer_deg\":0,\"inner_deg\":0,\"exposures\":[{\"file\":\"img.png\",\"exposure_s\":1,\"dark\":"
                       "\"dark.png\"}]}", ",", "]}"));
    char *a3[] = {"cls", "calibrate", set, "-o", cal, NULL};
    rc = run_cls(a3, err, &rss);
    printf("manifest of %zu MiB (2.6e6 frames): exit %d, peak RSS %.1f MiB (%.2f x the input): %s", mbig >> 20, rc,
           rss / 1048576.0, (double)rss / (double)mbig, slurp_text(err));
    CHECK(rc == 1);
    CHECK(strstr(slurp_text(err), "frames: 2") != NULL &&
          strstr(slurp_text(err), "entries is more than the limit of 1000000") != NULL);
    CHECK((double)rss <= 4.0 * (double)mbig);
    CHECK(rss < (long)(mbig + ((size_t)64 << 20))); /* the text and little else */

    snprintf(head, sizeof head, "%s,\"junk\":[", set_head);
    CHECK(write_repeat(manifest, head, mbig, "[[1,2],[3]]", ",", "],\"frames\":[]}"));
    rc = run_cls(a3, err, &rss);
    printf("manifest with a %zu MiB unknown member: exit %d, peak RSS %.1f MiB (%.2f x the input): %s", mbig >> 20, rc,
           rss / 1048576.0, (double)rss / (double)mbig, slurp_text(err));
    CHECK(rc == 1);
    CHECK(strstr(slurp_text(err), "junk: ") != NULL && strstr(slurp_text(err), "more than the limit of 4 MiB") != NULL);
    CHECK((double)rss <= 4.0 * (double)mbig);
    CHECK(rss < (long)(mbig + ((size_t)64 << 20)));
    unlink(manifest);
    unlink(img);
    unlink(dark);
    rmdir(set);
    unlink(err);
    return t_report("test_memory_bounds");
}
