/* Files that are not regular files, as inputs and as outputs (issue 13, findings 1 and 6).
 * Inputs: every reader opens non-blocking and refuses what is not a regular file before
 * reading, so a FIFO with no writer — given as a ray file, a canned source, an IES file, an IES
 * file's TILT= file, a scene, a scene's light or an image — is an error at once (exit 1, the
 * path named), never a hang; each command runs under an alarm, so a hang fails the test
 * instead of stalling the suite. Outputs: a writer replaces only a regular file, so `-o` naming
 * a symbolic link, a FIFO or a directory is refused (exit 2, said), and the link and the file
 * it points to are left as they were. */
#include "cliutil.h"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

static void on_alarm(int sig) {
    (void)sig;
    static const char msg[] = "test_cli_special_files: a command waited on a FIFO for 60 s\n";
    ssize_t r = write(2, msg, sizeof msg - 1);
    (void)r;
    _exit(1);
}

/* Runs `cls ARGS` and expects exit 1 with `fifo` and `word` in the message. */
static void expect_refused(const char *what, const char *fifo, const char *word, const char *fmt, const char *a,
                           const char *b) {
    alarm(60);
    t_run_result r = t_cls(fmt, a, b);
    alarm(0);
    CHECK_MSG(r.status == 1, "%s: exit %d", what, r.status);
    /* errors go to stderr; `validate` reports its diagnostics on stdout */
    const char *msg = strstr(r.err, fifo) ? r.err : r.out;
    CHECK_MSG(strstr(msg, fifo) != NULL, "%s: the message does not name %s: %s%s", what, fifo, r.err, r.out);
    CHECK_MSG(strstr(msg, word) != NULL, "%s: the message lacks '%s': %s", what, word, msg);
    t_run_free(&r);
}


int main(void) {
    signal(SIGALRM, on_alarm);
    const char *tmp = t_tmpdir();
    const char *names[] = {"fifo.tm25ray", "fifo.cls.exr", "fifo.ies", "fifo.scene", "fifo.exr", "fifo.tilt"};
    char p[6][512];
    for (int i = 0; i < 6; i++) {
        snprintf(p[i], sizeof p[i], "%s/%s", tmp, names[i]);
        unlink(p[i]);
        if (mkfifo(p[i], 0600) != 0) {
            printf("cannot make a FIFO here (%s): skipped\n", strerror(errno));
            return 77;
        }
    }
    char out[512];
    snprintf(out, sizeof out, "%s/fifo-out.cls.exr", tmp);
    expect_refused("resample from a FIFO", p[0], "not a regular file", "resample '%s' -o '%s'", p[0], out);
    CHECK(!t_exists(out));
    expect_refused("info of a FIFO ray file", p[0], "regular file", "info '%s'%s", p[0], "");
    expect_refused("info of a FIFO canned source", p[1], "regular file", "info '%s'%s", p[1], "");
    expect_refused("validate a FIFO IES file", p[2], "not a regular file", "validate '%s'%s", p[2], "");

    /* an IES file whose TILT= names the FIFO */
    char ies[512];
    snprintf(ies, sizeof ies, "%s/fifo-tilt.ies", tmp);
    char text[2048];
    snprintf(text, sizeof text,
             "IESNA:LM-63-2002\n[TEST] fifo\nTILT=%s\n1 1000 1 3 1 1 2 0.1 0.1 0.0\n1.0 1.0 10\n0 45 90\n0\n"
             "100 80 0\n", p[5]);
    t_write_text(ies, text);
    expect_refused("an IES file's TILT= FIFO", p[5], "not a regular file", "validate '%s'%s", ies, "");

    /* a scene file that is a FIFO, and a scene whose light is one */
    char img[512], scene[512];
    snprintf(img, sizeof img, "%s/fifo-out.png", tmp);
    expect_refused("render a FIFO scene", p[3], "not a regular file", "render '%s' -o '%s'", p[3], img);
    snprintf(scene, sizeof scene, "%s/fifo-light.scene", tmp);
    snprintf(text, sizeof text,
             "camera eye 0 -1 0.5 look 0 0 0 up 0 0 1 fov 50 res 16 12\n"
             "quad origin -1 -1 0 edge1 2 0 0 edge2 0 2 0 reflectance 0.5\n"
             "light %s position 0 0 0.4 aim 0 0 -1\n", p[1]);
    t_write_text(scene, text);
    expect_refused("a scene's FIFO light", p[1], "regular file", "render '%s' -o '%s'", scene, img);
    CHECK(!t_exists(img));

    /* an image */
    expect_refused("compare a FIFO image", p[4], "not a regular file", "compare '%s' '%s'", p[4], p[4]);

    /* outputs: a symlink to a regular file, a FIFO, a directory — each as X.exr (resample,
     * render), X.tm25ray (synth) and as Y.ies (export -o Y appends the format's extension).
     * A directory given to resample or synth is a folder to write into (FOLDER/STEM.EXT);
     * the others refuse it, as they refuse the link and the FIFO. */
    char target[512], rays[512], canned[512];
    snprintf(target, sizeof target, "%s/special-target.txt", tmp);
    snprintf(rays, sizeof rays, "%s/special-rays.tm25ray", tmp);
    snprintf(canned, sizeof canned, "%s/special-canned.cls.exr", tmp);
    t_write_text(target, "keep me\n");
    t_run_result r = t_cls("synth rays disk -n 2000 -o '%s'", rays);
    CHECK(r.status == 0);
    t_run_free(&r);
    r = t_cls("resample '%s' --no-validate --res 4,4,8,8 -o '%s'", rays, canned);
    CHECK(r.status == 0);
    t_run_free(&r);
    const char *kinds[3] = {"a symbolic link", "a FIFO", "a directory"};
    char x[3][512], xt[3][512], y[3][512], yb[3][512];
    for (int i = 0; i < 3; i++) {
        snprintf(x[i], sizeof x[i], "%s/special-%d.exr", tmp, i);
        snprintf(xt[i], sizeof xt[i], "%s/special-%d.tm25ray", tmp, i);
        snprintf(yb[i], sizeof yb[i], "%s/special-%d", tmp, i);
        snprintf(y[i], sizeof y[i], "%s/special-%d.ies", tmp, i);
        for (int j = 0; j < 3; j++) {
            const char *q = j == 2 ? y[i] : j ? xt[i] : x[i];
            unlink(q);
            rmdir(q);
            CHECK(i == 0 ? symlink(target, q) == 0 : i == 1 ? mkfifo(q, 0600) == 0 : mkdir(q, 0755) == 0);
        }
        const char *cmds[4] = {"resample '%s' --no-validate -o '%s'", "synth rays disk -n 10 -o '%s'%s",
                               "render lamp:disk --plane z=0.3 --res 8 -o '%s'%s", "export '%s' --to ies -o '%s'"};
        for (int c = 0; c < 4; c++) {
            alarm(60);
            r = c == 0 ? t_cls(cmds[c], rays, x[i]) : c == 3 ? t_cls(cmds[c], canned, yb[i])
                                                    : t_cls(cmds[c], c == 1 ? xt[i] : x[i], "");
            alarm(0);
            if (i == 2 && c < 2) { /* a folder to write into */
                char inner[600];
                snprintf(inner, sizeof inner, "%s/%s", c ? xt[i] : x[i], c ? "disk.tm25ray" : "special-rays.cls.exr");
                CHECK_MSG(r.status == 0, "output a directory, command %d: exit %d: %s", c, r.status, r.err);
                CHECK_MSG(t_exists(inner), "output a directory, command %d: %s not written", c, inner);
                unlink(inner);
                t_run_free(&r);
                continue;
            }
            CHECK_MSG(r.status == 2, "output %s, command %d: exit %d", kinds[i], c, r.status);
            CHECK_MSG(strstr(r.err, kinds[i]) && strstr(r.err, "not a regular file"),
                      "output %s, command %d: the message does not say so: %s", kinds[i], c, r.err);
            t_run_free(&r);
        }
        for (int j = 0; j < 3; j++) {
            const char *q = j == 2 ? y[i] : j ? xt[i] : x[i];
            struct stat st;
            CHECK(lstat(q, &st) == 0 && (i == 0 ? S_ISLNK(st.st_mode) : i == 1 ? S_ISFIFO(st.st_mode) : S_ISDIR(st.st_mode)));
            if (i == 2) CHECK_MSG(rmdir(q) == 0, "%s: not empty after the commands", q);
            else unlink(q);
        }
    }
    char *kept = t_slurp(target);
    CHECK(kept && strcmp(kept, "keep me\n") == 0);
    free(kept);
    unlink(target);
    unlink(rays);
    unlink(canned);

    for (int i = 0; i < 6; i++) unlink(p[i]);
    unlink(ies);
    unlink(scene);
    return t_report("test_cli_special_files");
}
