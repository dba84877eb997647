/* Bad input through the command: each broken TM-25 file gives exit status 1, a message that
 * names the file and the problem, no output file and no temporary left behind, and the
 * input untouched. Usage errors give 2. */
#include "cliutil.h"
#include <stdint.h>

static unsigned char *g_good;
static long g_size;
static long g_rays = 1000;


/* Writes a corrupted copy, runs info and resample on it, checks the outcome. */
static void expect_bad(const char *name, long cut, long off, const void *bytes, int nbytes, const char *word) {
    const char *tmp = t_tmpdir();
    char in[1024], out[1024];
    snprintf(in, sizeof in, "%s/bad-%s.tm25ray", tmp, name);
    snprintf(out, sizeof out, "%s/bad-%s.cls.exr", tmp, name);
    unsigned char *d = malloc((size_t)g_size);
    memcpy(d, g_good, (size_t)g_size);
    if (off >= 0) memcpy(d + off, bytes, (size_t)nbytes);
    long n = cut > 0 ? cut : g_size;
    t_write_file(in, d, (size_t)(n));
    free(d);
    remove(out);
    const char *cmds[2] = {"info '%s' --json", "resample '%s' -o '%s'"};
    for (int c = 0; c < 2; c++) {
        t_run_result r = c == 0 ? t_cls(cmds[0], in) : t_cls(cmds[1], in, out);
        CHECK_MSG(r.status == 1, "%s: exit %d", name, r.status);
        CHECK_MSG(strstr(r.err, in) != NULL, "%s: message does not name the file: %s", name, r.err);
        CHECK_MSG(strstr(r.err, word) != NULL, "%s: message lacks '%s': %s", name, word, r.err);
        CHECK_MSG(!t_exists(out), "%s: output file left behind", name);
        char prefix[256];
        snprintf(prefix, sizeof prefix, "bad-%s.cls.exr.", name);
        CHECK_MSG(!t_dir_has_prefix(tmp, prefix), "%s: temporary file left behind", name);
        t_run_free(&r);
    }
    /* the input is untouched */
    FILE *f = fopen(in, "rb");
    fseek(f, 0, SEEK_END);
    CHECK(ftell(f) == n);
    fclose(f);
}

int main(void) {
    const char *tmp = t_tmpdir();
    char good[1024];
    snprintf(good, sizeof good, "%s/good.tm25ray", tmp);
    t_run_result r = t_cls("synth rays disk -n %ld -o %s", g_rays, good);
    CHECK(r.status == 0);
    t_run_free(&r);
    FILE *f = fopen(good, "rb");
    if (!f) return t_report("test_cli_badinput");
    fseek(f, 0, SEEK_END);
    g_size = ftell(f);
    fseek(f, 0, SEEK_SET);
    g_good = malloc((size_t)g_size);
    CHECK(fread(g_good, 1, (size_t)g_size, f) == (size_t)g_size);
    fclose(f);
    long rec = 28, block = g_size - g_rays * rec;
    CHECK(block >= 36288);

    float nan = NAN, inf = INFINITY, neg = -1.0f;
    uint64_t beyond = (uint64_t)g_rays + 1000, zero = 0;
    int32_t off = 0;
    expect_bad("cut-header", 200, -1, NULL, 0, "truncated");
    expect_bad("cut-rays", g_size - 10, -1, NULL, 0, "rays");
    expect_bad("magic", 0, 0, "XM25", 4, "magic");
    expect_bad("count", 0, 20, &beyond, 8, "rays");
    expect_bad("zero", 0, 20, &zero, 8, "no rays");
    expect_bad("nan", 0, block, &nan, 4, "NaN");
    expect_bad("inf", 0, block + 16, &inf, 4, "infinite");
    expect_bad("negflux", 0, block + 24, &neg, 4, "negative");
    /* no flux column at all: luminous flag (5th) cleared */
    expect_bad("noflux", 0, 256 + 4 * 4, &off, 4, "flux");
    /* Stokes without radiant flux */
    int32_t one = 1;
    expect_bad("stokes", 0, 256 + 5 * 4, &one, 4, "Stokes");

    /* other bad input and usage */
    r = t_cls("info %s/does-not-exist.tm25ray", tmp);
    CHECK(r.status == 1 && strstr(r.err, "does-not-exist"));
    t_run_free(&r);
    r = t_cls("render lamp:disk --plane z=0.5 -o %s/x.txt", tmp);
    CHECK(r.status == 2);
    t_run_free(&r);
    r = t_cls("render lamp:nosuchlamp --plane z=0.5 -o %s/x.csv", tmp);
    CHECK(r.status == 2 && strstr(r.err, "disk"));
    t_run_free(&r);
    r = t_cls("render lamp:disk --plane z=-1 -o %s/x.csv", tmp);
    CHECK(r.status == 2);
    t_run_free(&r);
    r = t_cls("resample %s -o %s/x.cls.exr --res 0,1,2,2", good, tmp);
    CHECK(r.status == 2);
    t_run_free(&r);
    r = t_cls("resample %s -o %s/x.cls.exr --half middle", good, tmp);
    CHECK(r.status == 2 && strstr(r.err, "even or odd"));
    t_run_free(&r);
    r = t_cls("verify %s --against lamp:disk --plane z=13mm:-1", good);
    CHECK(r.status == 2 && strstr(r.err, "z=D:S"));
    t_run_free(&r);
    r = t_cls("render lamp:disk --plane z=1 --cell-points 0 -o %s/x.csv", tmp);
    CHECK(r.status == 2 && strstr(r.err, "cell-points"));
    t_run_free(&r);
    r = t_cls("verify %s --against lamp:disk", good);
    CHECK(r.status == 1 && strstr(r.err, "cls.exr"));
    t_run_free(&r);
    /* an output that is the input is refused and the input survives */
    r = t_cls("resample %s -o %s", good, good);
    CHECK(r.status == 2);
    t_run_free(&r);
    r = t_cls("info %s", good);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("frobnicate");
    CHECK(r.status == 2);
    t_run_free(&r);
    free(g_good);
    return t_report("test_cli_badinput");
}
