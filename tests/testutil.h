/* Test helpers shared by tests/test_*.c: CHECK macros that count failures, the corpus
 * directory, a scratch directory, reading, writing and removing files. */
#ifndef CLS_TESTUTIL_H
#define CLS_TESTUTIL_H
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <sys/stat.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <unistd.h>

#include "cls_io.h" /* cls_remove_tree */

static int t_failures = 0;
static int t_checks = 0;
#define CHECK(cond) do { t_checks++; if (!(cond)) { t_failures++; \
    fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); } } while (0)
#define CHECK_MSG(cond, ...) do { t_checks++; if (!(cond)) { t_failures++; \
    fprintf(stderr, "%s:%d: CHECK failed: %s: ", __FILE__, __LINE__, #cond); \
    fprintf(stderr, __VA_ARGS__); fputc('\n', stderr); } } while (0)
#define CHECK_NEAR(a, b, tol) do { double _a = (a), _b = (b), _t = (tol); t_checks++; \
    if (!(fabs(_a - _b) <= _t)) { t_failures++; fprintf(stderr, \
    "%s:%d: CHECK_NEAR failed: %s = %.9g, %s = %.9g, tol %.3g\n", __FILE__, __LINE__, \
    #a, _a, #b, _b, _t); } } while (0)
#define CHECK_REL(a, b, rel) CHECK_NEAR(a, b, fabs((double)(b)) * (rel))

static inline int t_report(const char *name) {
    printf("%s: %d checks, %d failed\n", name, t_checks, t_failures);
    return t_failures ? 1 : 0;
}
/* The corpus directory, or NULL (then the caller skips with exit code 77). */
static inline const char *t_corpus(void) {
    const char *d = getenv("CLS_CORPUS_DIR");
    if (!d || !*d) d = CLS_CORPUS_DEFAULT;
    struct stat st;
    if (stat(d, &st) != 0 || !S_ISDIR(st.st_mode)) return NULL;
    return d;
}
/* Entries of dir whose name starts with prefix ("" for any) and ends in ".tmp": cls's one
 * naming scheme for temporary files and folders (core/outfile.c), so what a failed or killed
 * run would leave. -1 when dir cannot be read. */
static inline int t_count_temporaries(const char *dir, const char *prefix) {
    DIR *d = opendir(dir);
    if (!d) return -1;
    int n = 0;
    size_t pl = strlen(prefix);
    for (struct dirent *e; (e = readdir(d));) {
        size_t l = strlen(e->d_name);
        if (l > 4 && strncmp(e->d_name, prefix, pl) == 0 && strcmp(e->d_name + l - 4, ".tmp") == 0) n++;
    }
    closedir(d);
    return n;
}
/* Whether cls makes outputs in dir without a name while writing them (O_TMPFILE; see
 * cls_out_open), so that no entry shows until the commit. */
static inline int t_unnamed_outputs(const char *dir) {
#if defined(__linux__)
    const char *named = getenv("CLS_OUT_NAMED");
    if (named && named[0] == '1') return 0;
    if (access("/proc/self/fd", X_OK) != 0) return 0;
    int fd = open(dir, 020000000 | O_DIRECTORY | O_RDWR, 0600); /* O_TMPFILE, as cls_out_open */
    if (fd < 0) return 0;
    close(fd);
    return 1;
#else
    (void)dir;
    return 0;
#endif
}
/* The whole file, NUL-terminated (malloc'd; *len, if given, its size without the NUL), or
 * NULL when it cannot be opened or read. */
static inline char *t_read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    char *buf = NULL;
    size_t n = 0, cap = 0;
    for (;;) {
        if (n + 1 >= cap) {
            size_t nc = cap ? 2 * cap : 4096;
            char *b = realloc(buf, nc);
            if (!b) { free(buf); fclose(f); return NULL; }
            buf = b;
            cap = nc;
        }
        size_t got = fread(buf + n, 1, cap - 1 - n, f);
        n += got;
        if (got == 0) break;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad) { free(buf); return NULL; }
    buf[n] = 0;
    if (len) *len = n;
    return buf;
}
static inline int t_file_exists(const char *path) {
    struct stat st;
    return stat(path, &st) == 0;
}
/* Writes n bytes to path (replacing it); a CHECK fails when it cannot. */
static inline void t_write_file(const char *path, const void *data, size_t n) {
    FILE *f = fopen(path, "wb");
    CHECK_MSG(f != NULL, "cannot write %s", path);
    if (!f) return;
    CHECK(fwrite(data, 1, n, f) == n);
    CHECK(fclose(f) == 0);
}
static inline void t_write_text(const char *path, const char *text) { t_write_file(path, text, strlen(text)); }
/* Removes a file or a folder with everything below it (symbolic links are not followed):
 * core's cls_remove_tree. */
static inline void t_rm_tree(const char *path) { cls_remove_tree(path); }
/* A scratch directory for this test (created). */
static inline const char *t_tmpdir(void) {
    mkdir(CLS_TEST_TMP, 0755);
    return CLS_TEST_TMP;
}
#endif
