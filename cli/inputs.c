/* The input list of the commands that take several files (info, validate, export): each
 * argument is a file, taken as given, or a folder, which stands for the files below it whose
 * names end in one of the command's extensions — walked to any depth, in path order, hidden
 * entries and symbolic links to folders skipped (no loops). */
#include "cli.h"

#include <dirent.h>
#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

enum { MAX_DEPTH = 32 };

static int ends_in(const char *name, const char *const *exts) {
    size_t a = strlen(name);
    for (; *exts; exts++) {
        size_t b = strlen(*exts);
        if (a > b && strcasecmp(name + a - b, *exts) == 0) return 1;
    }
    return 0;
}

static int push(cli_inputs *in, const char *path) {
    if (in->n == in->cap) {
        size_t cap = in->cap ? 2 * in->cap : 16;
        char **p = realloc(in->path, cap * sizeof *p);
        if (!p) return -1;
        in->path = p;
        in->cap = cap;
    }
    if (!(in->path[in->n] = strdup(path))) return -1;
    in->n++;
    return 0;
}

static int by_name(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

/* Adds the matching files below dir; -1 (with the message printed) when a folder cannot be read. */
static int walk(cli_inputs *in, const char *cmd, const char *dir, const char *const *exts, int depth) {
    DIR *d = opendir(dir);
    if (!d) {
        cli_err("%s: %s: cannot read the folder: %s", cmd, dir, strerror(errno));
        return -1;
    }
    /* names first, sorted, so that the order does not depend on the file system */
    char **names = NULL;
    size_t n = 0, cap = 0;
    int rc = 0;
    for (struct dirent *e; (e = readdir(d));) {
        if (e->d_name[0] == '.') continue;
        if (n == cap) {
            char **p = realloc(names, (cap = cap ? 2 * cap : 64) * sizeof *p);
            if (!p) { rc = -1; break; }
            names = p;
        }
        if (!(names[n] = strdup(e->d_name))) { rc = -1; break; }
        n++;
    }
    closedir(d);
    if (rc) cli_err("%s: %s: out of memory for the folder's list", cmd, dir);
    if (!rc && n > 1) qsort(names, n, sizeof *names, by_name);
    size_t dl = strlen(dir);
    int slash = dl > 0 && dir[dl - 1] == '/';
    for (size_t i = 0; i < n && !rc; i++) {
        size_t len = dl + strlen(names[i]) + 2;
        char *p = malloc(len);
        if (!p) { rc = -1; break; }
        snprintf(p, len, "%s%s%s", dir, slash ? "" : "/", names[i]);
        struct stat lsb, sb;
        if (lstat(p, &lsb) == 0) {
            if (S_ISDIR(lsb.st_mode)) {
                if (depth + 1 >= MAX_DEPTH) {
                    cli_err("%s: %s: folders nested more than %d deep — give a folder further down", cmd, p, MAX_DEPTH);
                    rc = -1;
                } else rc = walk(in, cmd, p, exts, depth + 1);
            } else if (ends_in(names[i], exts) && stat(p, &sb) == 0 && S_ISREG(sb.st_mode)) {
                if (push(in, p)) { cli_err("%s: out of memory for the list of inputs", cmd); rc = -1; }
            }
        }
        free(p);
    }
    for (size_t i = 0; i < n; i++) free(names[i]);
    free(names);
    return rc;
}

int cli_inputs_add(cli_inputs *in, const char *cmd, const char *arg, const char *const *exts) {
    struct stat sb;
    if (stat(arg, &sb) == 0 && S_ISDIR(sb.st_mode)) {
        size_t before = in->n;
        if (walk(in, cmd, arg, exts, 0)) return -1;
        if (in->n == before) {
            char list[128] = "";
            for (const char *const *e = exts; *e; e++)
                snprintf(list + strlen(list), sizeof list - strlen(list), "%s%s", e == exts ? "" : ", ", *e);
            cli_err("%s: %s: a folder without any %s file", cmd, arg, list);
            return -1;
        }
        return 0;
    }
    if (push(in, arg)) { cli_err("%s: out of memory for the list of inputs", cmd); return -1; }
    return 0; /* a missing or unreadable file is the command's to report, with the others processed */
}

void cli_inputs_free(cli_inputs *in) {
    for (size_t i = 0; i < in->n; i++) free(in->path[i]);
    free(in->path);
    memset(in, 0, sizeof *in);
}
