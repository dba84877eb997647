/* core's output files (core/outfile.c, issue 13 finding 5): a file appears whole under its
 * name or not at all. While it is written nothing shows in its folder (O_TMPFILE) — or, with
 * CLS_OUT_NAMED=1 / without O_TMPFILE, exactly one `<name>.<hex>.tmp`; commit replaces a
 * regular file, abort leaves the folder as it was; a process killed with SIGKILL in the middle
 * of writing leaves nothing (unnamed) or only names of the documented scheme; a missing folder
 * and a directory destination are refused with their messages; the mode follows the umask. */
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

int main(void) {
    char dir[600];
    snprintf(dir, sizeof dir, "%s/outfile", t_tmpdir());
    mkdir(dir, 0755);
    cls_ctx *ctx;
    if (cls_ctx_create(&ctx)) return 3;
    run(ctx, dir, 0);
    run(ctx, dir, 1);
    cls_ctx_free(ctx);
    return t_report("test_outfile");
}
