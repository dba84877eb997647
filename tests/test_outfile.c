/* core's output files (core/outfile.c, issue 13 finding 5): a file appears whole under its
 * name or not at all. While it is written nothing shows in its folder (O_TMPFILE) — or, with
 * CLS_OUT_NAMED=1 / without O_TMPFILE, exactly one `<name>.<hex>.tmp`; commit replaces a
 * regular file, abort leaves the folder as it was; a process killed with SIGKILL in the middle
 * of writing leaves nothing (unnamed) or only names of the documented scheme; a missing folder
 * and a directory destination are refused with their messages; the mode follows the umask.
 * And names inside files (cls_path_inside): the cached check a measurement set's images go
 * through gives the uncached answer and path for every kind of name. */
#include "cls_core.h"
#include "testutil.h"

#include <signal.h>
#include <sys/wait.h>

static int entries(const char *dir) {
    DIR *d = opendir(dir);
    int n = 0;
    for (struct dirent *e; d && (e = readdir(d));)
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) n++;
    if (d) closedir(d);
    return n;
}

static void fresh(const char *dir) {
    DIR *d = opendir(dir);
    char p[1200];
    for (struct dirent *e; d && (e = readdir(d));)
        if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) {
            snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
            unlink(p);
        }
    if (d) closedir(d);
    mkdir(dir, 0755);
}

static char *slurp(const char *path, size_t *n) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    static char buf[1 << 16];
    *n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    return buf;
}

static void run(cls_ctx *ctx, const char *dir, int named) {
    const char *mode = named ? "named temporaries" : "default";
    if (named) setenv("CLS_OUT_NAMED", "1", 1);
    else unsetenv("CLS_OUT_NAMED");
    int unnamed = t_unnamed_outputs(dir);
    printf("--- %s: outputs in %s are %s while written\n", mode, dir, unnamed ? "unnamed (O_TMPFILE)" : "named");
    CHECK(!named || !unnamed);
    fresh(dir);
    char path[1100];
    snprintf(path, sizeof path, "%s/out.bin", dir);

    /* open, write, commit: the content under the name, nothing else */
    cls_out o;
    mode_t old = umask(027);
    CHECK(cls_out_open(&o, ctx, path, 0) == CLS_OK);
    umask(old);
    CHECK(write(o.fd, "first", 5) == 5);
    int during = entries(dir);
    printf("entries while writing: %d\n", during);
    CHECK(during == (unnamed ? 0 : 1));
    CHECK(t_count_temporaries(dir, "out.bin.") == (unnamed ? 0 : 1));
    CHECK(cls_out_commit(&o, ctx) == CLS_OK);
    size_t n = 0;
    char *got = slurp(path, &n);
    CHECK(got && n == 5 && memcmp(got, "first", 5) == 0);
    CHECK(entries(dir) == 1);
    struct stat sb;
    CHECK(stat(path, &sb) == 0 && (sb.st_mode & 0777) == 0640); /* 0666 under umask 027 */

    /* commit replaces it; with CLS_OUT_SYNC too */
    CHECK(cls_out_open(&o, ctx, path, CLS_OUT_SYNC) == CLS_OK);
    CHECK(write(o.fd, "second!", 7) == 7);
    CHECK(cls_out_commit(&o, ctx) == CLS_OK);
    got = slurp(path, &n);
    CHECK(got && n == 7 && memcmp(got, "second!", 7) == 0);
    CHECK(entries(dir) == 1);

    /* abort: the old content stays, no new entry */
    CHECK(cls_out_open(&o, ctx, path, 0) == CLS_OK);
    CHECK(write(o.fd, "third", 5) == 5);
    cls_out_abort(&o);
    got = slurp(path, &n);
    CHECK(got && n == 7 && memcmp(got, "second!", 7) == 0);
    CHECK(entries(dir) == 1);

    /* killed with SIGKILL while writing: the old file, and no debris (or only the scheme) */
    for (int k = 0; k < 3; k++) {
        pid_t pid = fork();
        if (pid == 0) {
            cls_ctx *c2;
            cls_ctx_create(&c2);
            cls_out o2;
            if (cls_out_open(&o2, c2, path, 0) != CLS_OK) _exit(2);
            static char big[1 << 20];
            memset(big, 'x', sizeof big);
            for (int i = 0; i < 4; i++)
                if (write(o2.fd, big, sizeof big) < 0) _exit(3);
            raise(SIGKILL);
            _exit(4);
        }
        int status = 0;
        waitpid(pid, &status, 0);
        CHECK(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
    }
    got = slurp(path, &n);
    CHECK(got && n == 7 && memcmp(got, "second!", 7) == 0);
    int left = entries(dir) - 1, scheme = t_count_temporaries(dir, "out.bin.");
    printf("after 3 runs killed while writing 4 MiB: %d entries besides the output, %d of them <name>.<hex>.tmp\n", left,
           scheme);
    CHECK(left == (unnamed ? 0 : 3) && scheme == left);

    /* a folder where an unnamed file cannot be linked (a sandbox; CLS_OUT_NOLINK=1 acts as
     * one): the commit copies the data into a named temporary and renames that instead */
    {
        setenv("CLS_OUT_NOLINK", "1", 1);
        int before = entries(dir);
        CHECK(cls_out_open(&o, ctx, path, CLS_OUT_SYNC) == CLS_OK);
        static char big[3 << 20];
        for (size_t i = 0; i < sizeof big; i++) big[i] = (char)(i * 7 + i / 4099);
        CHECK(write(o.fd, big, sizeof big) == (ssize_t)sizeof big);
        CHECK(cls_out_commit(&o, ctx) == CLS_OK);
        FILE *f = fopen(path, "rb");
        static char back[(3 << 20) + 1];
        size_t got = f ? fread(back, 1, sizeof back, f) : 0;
        if (f) fclose(f);
        printf("link refused: %zu bytes committed through a copy, entries %d before, %d after\n", got, before,
               entries(dir));
        CHECK(got == sizeof big && memcmp(back, big, sizeof big) == 0);
        CHECK(entries(dir) == before);
        unsetenv("CLS_OUT_NOLINK");
    }

    /* refusals: a folder that does not exist; a directory as the destination */
    char bad[1200];
    snprintf(bad, sizeof bad, "%s/no_such_folder/x.bin", dir);
    CHECK(cls_out_open(&o, ctx, bad, 0) == CLS_ERR_IO);
    printf("missing folder: %s\n", cls_ctx_message(ctx));
    CHECK(strstr(cls_ctx_message(ctx), "cannot create a temporary file next to it: No such file or directory"));
    CHECK(o.fd == -1 && o.path == NULL);
    CHECK(cls_out_open(&o, ctx, dir, 0) == CLS_ERR_USAGE);
    CHECK(strstr(cls_ctx_message(ctx), "is a directory, not a regular file"));
    unsetenv("CLS_OUT_NAMED");
}

/* A tree with folders, links inside and out, and missing names: cls_path_inside_cached
 * answers every name as cls_path_inside does, in an order that makes its folder cache
 * evict and refill. */
static void paths(const char *base) {
    char set[700], p[1400], q[1400];
    snprintf(set, sizeof set, "%s/paths_set", base);
    const char *mk[] = {"", "/lamp", "/dark", "/deep", "/deep/er"};
    for (size_t i = 0; i < sizeof mk / sizeof *mk; i++) {
        snprintf(p, sizeof p, "%s%s", set, mk[i]);
        mkdir(p, 0755);
    }
    snprintf(p, sizeof p, "%s/paths_outside", base);
    mkdir(p, 0755);
    const char *files[] = {"/lamp/a.png", "/dark/b.exr", "/deep/er/c.png", "/top.png"};
    for (size_t i = 0; i < sizeof files / sizeof *files; i++) {
        snprintf(p, sizeof p, "%s%s", set, files[i]);
        FILE *f = fopen(p, "w");
        if (f) fclose(f);
    }
    snprintf(p, sizeof p, "%s/paths_outside/x.png", base);
    FILE *f = fopen(p, "w");
    if (f) fclose(f);
    /* links: a file link out, a file link in, a folder link out, a folder link in */
    snprintf(p, sizeof p, "%s/paths_outside/x.png", base); snprintf(q, sizeof q, "%s/lamp/out.png", set);
    unlink(q); CHECK(symlink(p, q) == 0);
    snprintf(p, sizeof p, "%s/lamp/a.png", set); snprintf(q, sizeof q, "%s/dark/in.png", set);
    unlink(q); CHECK(symlink(p, q) == 0);
    snprintf(p, sizeof p, "%s/paths_outside", base); snprintf(q, sizeof q, "%s/away", set);
    unlink(q); CHECK(symlink(p, q) == 0);
    snprintf(p, sizeof p, "%s/deep/er", set); snprintf(q, sizeof q, "%s/near", set);
    unlink(q); CHECK(symlink(p, q) == 0);
    const char *names[] = {"lamp/a.png", "dark/b.exr", "deep/er/c.png", "top.png", "lamp/out.png", "dark/in.png",
                           "away/x.png", "away/missing.png", "near/c.png", "lamp/missing.png", "nowhere/missing.png",
                           "../paths_outside/x.png", "lamp/../top.png", "./top.png", "lamp//a.png", "/etc/passwd",
                           "lamp/a.png/", "deep/er/../../top.png", "", "a1/b1.png", "a2/b2.png", "a3/b3.png",
                           "a4/b4.png", "a5/b5.png", "a6/b6.png", "a7/b7.png", "a8/b8.png", "lamp/a.png", "away/x.png"};
    cls_path_cache c = {0};
    int same = 0, n = 0, outside = 0;
    for (int round = 0; round < 3; round++)
        for (size_t i = 0; i < sizeof names / sizeof *names; i++) {
            char *r1 = NULL, *r2 = NULL;
            int a = cls_path_inside(set, names[i], &r1), b = cls_path_inside_cached(&c, set, names[i], &r2);
            int ok = a == b && r1 && r2 && strcmp(r1, r2) == 0;
            if (!ok) printf("  %s: uncached %d (%s), cached %d (%s)\n", names[i], a, r1 ? r1 : "-", b, r2 ? r2 : "-");
            same += ok;
            outside += a == 1;
            n++;
            free(r1);
            free(r2);
        }
    cls_path_cache_free(&c);
    printf("paths inside a folder: %d of %d names judged alike cached and uncached (%d outside)\n", same, n, outside);
    CHECK(same == n && outside == 3 * 6);
}

int main(void) {
    char dir[600];
    snprintf(dir, sizeof dir, "%s/outfile", t_tmpdir());
    mkdir(dir, 0755);
    cls_ctx *ctx;
    if (cls_ctx_create(&ctx)) return 3;
    run(ctx, dir, 0);
    run(ctx, dir, 1);
    paths(t_tmpdir());
    cls_ctx_free(ctx);
    return t_report("test_outfile");
}
