/* Helpers for tests that run the cls command: run a command line, capture its stdout and
 * stderr, parse the JSON object it printed. */
#ifndef CLS_CLIUTIL_H
#define CLS_CLIUTIL_H
#include "cls_core.h"
#include "testutil.h"
#include <json-c/json.h>
#include <stdarg.h>
#include <sys/wait.h>
#include <unistd.h>

typedef struct { int status; char *out; char *err; } t_run_result;

/* A file's text, "" when it cannot be read (never NULL). */
static inline char *t_slurp(const char *path) {
    char *s = t_read_file(path, NULL);
    return s ? s : strdup("");
}

/* Runs `cls ARGS` (ARGS is a shell fragment). */
static inline t_run_result t_cls(const char *fmt, ...) {
    char args[8192], cmd[16384], o[512], e[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(args, sizeof args, fmt, ap);
    va_end(ap);
    snprintf(o, sizeof o, "%s/run-%d.out", t_tmpdir(), (int)getpid());
    snprintf(e, sizeof e, "%s/run-%d.err", t_tmpdir(), (int)getpid());
    snprintf(cmd, sizeof cmd, "%s %s >%s 2>%s </dev/null", CLS_BINARY, args, o, e);
    int rc = system(cmd);
    t_run_result r;
    r.status = WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
    r.out = t_slurp(o);
    r.err = t_slurp(e);
    remove(o);
    remove(e);
    fprintf(stderr, "$ cls %s  -> %d\n", args, r.status);
    if (r.status != 0 && *r.err) fprintf(stderr, "%s", r.err);
    return r;
}
static inline void t_run_free(t_run_result *r) { free(r->out); free(r->err); }

static inline json_object *t_json(const char *s) {
    json_object *o = json_tokener_parse(s);
    if (!o) fprintf(stderr, "not JSON: %.300s\n", s);
    return o;
}
static inline double t_jnum(json_object *o, const char *key) {
    json_object *v;
    if (!o || !json_object_object_get_ex(o, key, &v) || !v) return NAN;
    return json_object_get_double(v);
}
static inline int t_exists(const char *path) { struct stat st; return stat(path, &st) == 0; }
/* Directory listing contains a file whose name starts with prefix (temporary leftovers). */
#include <dirent.h>
static inline int t_dir_has_prefix(const char *dir, const char *prefix) {
    DIR *d = opendir(dir);
    if (!d) return 0;
    struct dirent *e;
    int found = 0;
    while ((e = readdir(d)))
        if (strncmp(e->d_name, prefix, strlen(prefix)) == 0) found = 1;
    closedir(d);
    return found;
}
/* Under the sanitizer build the suite runs smaller workloads (CLS_TEST_SCALE=asan). */
static inline int t_asan(void) { const char *s = getenv("CLS_TEST_SCALE"); return s && !strcmp(s, "asan"); }
#endif
