/* outfile.c — output files that appear whole or not at all (docs/ARCHITECTURE.md §7).
 *
 * cls_out_open makes the file's data in the destination's folder without a name (O_TMPFILE,
 * Linux), so a process killed at any moment — even by SIGKILL — leaves nothing behind;
 * cls_out_commit links it under a temporary name and renames that over the destination.
 * Where the link is not allowed (a sandbox without /proc's magic links or the capability),
 * the commit copies the data, which it can read back (the file is opened read-write), into a
 * named temporary instead, so it is never lost.
 * Where the file system has no O_TMPFILE (or /proc is missing), the data goes to a named
 * temporary `<destination>.<6 hex digits>.tmp` from the start: the one naming scheme cls
 * uses for temporary files and folders, so that a user (or a script) can recognise and remove
 * what a killed run left. */
#define _GNU_SOURCE /* O_TMPFILE, linkat's AT_EMPTY_PATH */
#include "cls_core.h"

#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

cls_status cls_check_output(cls_ctx *ctx, const char *path) {
    struct stat sb;
    if (lstat(path, &sb) != 0 || S_ISREG(sb.st_mode)) return CLS_OK; /* absent (or unreadable: the write says why) */
    const char *what = S_ISDIR(sb.st_mode) ? "a directory" : S_ISLNK(sb.st_mode) ? "a symbolic link"
                       : S_ISFIFO(sb.st_mode) ? "a FIFO" : S_ISSOCK(sb.st_mode) ? "a socket" : "a device";
    return cls_error(ctx, CLS_ERR_USAGE, path, 0,
                     "the output exists and is %s, not a regular file — cls replaces only regular files; "
                     "remove it or give another name", what);
}

/* `<path>.<6 hex>.tmp` into buf (malloc'ed, n bytes). No shared counter (threads may write
 * concurrently): time, pid and the buffer's address make collisions rare; callers create with
 * O_EXCL (or link, or mkdir) and retry on EEXIST. */
static void temp_name(char *buf, size_t n, const char *path, uint64_t *seed) {
    if (*seed == 0) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        *seed = ((uint64_t)ts.tv_sec * 1000000007ull) ^ (uint64_t)ts.tv_nsec ^ ((uint64_t)getpid() << 32) ^
                (uint64_t)(uintptr_t)buf;
    }
    *seed = *seed * 6364136223846793005ull + 1442695040888963407ull;
    snprintf(buf, n, "%s.%06llx.tmp", path, (unsigned long long)((*seed >> 20) & 0xffffff));
}

char *cls_temp_path(const char *path, int (*create)(const char *name, void *user), void *user) {
    size_t n = strlen(path) + 16;
    char *tmp = malloc(n);
    if (!tmp) { errno = ENOMEM; return NULL; }
    uint64_t seed = 0;
    for (int attempt = 0; attempt < 100; attempt++) {
        temp_name(tmp, n, path, &seed);
        if (create(tmp, user) == 0) return tmp;
        if (errno != EEXIST) break;
    }
    int e = errno;
    free(tmp);
    errno = e;
    return NULL;
}

const char *cls_output_hint(int err) {
    switch (err) {
    case ENOENT: return "check that the directory exists";
    case ENOTDIR: return "a component of the path is not a directory";
    case EACCES: case EPERM: return "check the permissions of the directory";
    case EROFS: return "the file system is read-only; choose another directory";
    case ENOSPC: case EDQUOT: return "free some disk space or choose another directory";
    case EISDIR: return "the destination is a directory; give a file name";
    case EFBIG: return "the file is larger than the file system or a limit (ulimit -f) allows";
    case ENAMETOOLONG: return "choose a shorter path";
    default: return "check the destination path";
    }
}

FILE *cls_out_stream(cls_out *o) {
    int fd = o->fd >= 0 ? dup(o->fd) : -1;
    FILE *f = fd >= 0 ? fdopen(fd, "wb") : NULL;
    if (!f && fd >= 0) {
        int e = errno;
        close(fd);
        errno = e;
    }
    return f;
}

static int create_file(const char *name, void *user) {
    int fd = open(name, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0) return -1;
    *(int *)user = fd;
    return 0;
}

/* The folder of `path` ("." when it names none). */
static char *folder_of(const char *path) {
    const char *slash = strrchr(path, '/');
    if (!slash) return strdup(".");
    size_t n = slash == path ? 1 : (size_t)(slash - path);
    char *d = malloc(n + 1);
    if (d) { memcpy(d, path, n); d[n] = 0; }
    return d;
}

#ifdef O_TMPFILE
static int link_fd(const char *name, void *user) {
    int fd = *(int *)user;
    const char *nolink = getenv("CLS_OUT_NOLINK"); /* "1": act as a sandbox that forbids it (tests) */
    if (nolink && nolink[0] == '1') { errno = EPERM; return -1; }
    char proc[64];
    snprintf(proc, sizeof proc, "/proc/self/fd/%d", fd);
    if (linkat(AT_FDCWD, proc, AT_FDCWD, name, AT_SYMLINK_FOLLOW) == 0) return 0;
    if (errno == EEXIST) return -1;
    return linkat(fd, "", AT_FDCWD, name, AT_EMPTY_PATH); /* needs CAP_DAC_READ_SEARCH */
}
#endif

cls_status cls_out_open(cls_out *o, cls_ctx *ctx, const char *path, int flags) {
    memset(o, 0, sizeof *o);
    o->fd = -1;
    if (!path || !*path) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_out_open: no path");
    cls_status st = cls_check_output(ctx, path);
    if (st != CLS_OK) return st;
    o->flags = flags;
    if (!(o->path = strdup(path))) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    const char *named = getenv("CLS_OUT_NAMED"); /* "1": always a named temporary (tests, odd file systems) */
    int err = 0;
#ifdef O_TMPFILE
    if (!(named && named[0] == '1') && access("/proc/self/fd", X_OK) == 0) {
        char *dir = folder_of(path);
        if (!dir) { cls_out_abort(o); return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory"); }
        o->fd = open(dir, O_TMPFILE | O_RDWR | O_CLOEXEC, 0666); /* read-write: see copy_named */
        err = errno;
        free(dir);
        if (o->fd >= 0) return CLS_OK;
        /* no O_TMPFILE here (EOPNOTSUPP, EISDIR, EINVAL): a named temporary instead; a missing
         * or unwritable folder fails the same way below and is reported there */
    }
#endif
    (void)err;
    o->tmp = cls_temp_path(path, create_file, &o->fd);
    if (!o->tmp) {
        int e = errno;
        cls_out_abort(o);
        return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot create a temporary file next to it: %s — %s", strerror(e),
                         cls_output_hint(e));
    }
    return CLS_OK;
}


#ifdef O_TMPFILE
/* The unnamed file could not be linked: its bytes into a new named temporary (o->tmp), whose
 * descriptor replaces o->fd. 0, or -1 with errno. */
static int copy_named(cls_out *o) {
    int fd = -1;
    char *tmp = cls_temp_path(o->path, create_file, &fd);
    if (!tmp) return -1;
    static const size_t B = 1 << 16;
    char *buf = malloc(B);
    off_t off = 0;
    int rc = buf ? 0 : -1;
    for (ssize_t n; rc == 0 && (n = pread(o->fd, buf, B, off)) != 0;) {
        if (n < 0) { if (errno != EINTR) rc = -1; continue; }
        for (ssize_t done = 0; rc == 0 && done < n;) {
            ssize_t w = write(fd, buf + done, (size_t)(n - done));
            if (w < 0 && errno != EINTR) rc = -1;
            else if (w > 0) done += w;
        }
        off += n;
    }
    int e = errno;
    free(buf);
    if (rc != 0 || ((o->flags & CLS_OUT_SYNC) && fsync(fd) != 0 && errno != EINVAL && errno != EROFS)) {
        e = rc ? e : errno;
        close(fd);
        unlink(tmp);
        free(tmp);
        errno = e;
        return -1;
    }
    close(o->fd);
    o->fd = fd;
    o->tmp = tmp;
    return 0;
}
#endif

cls_status cls_out_commit(cls_out *o, cls_ctx *ctx) {
    if (!o->path || o->fd < 0) {
        cls_out_abort(o);
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_out_commit: no open output");
    }
    const char *what = NULL;
    int err = 0;
    /* Without the fsync a crash after the rename can leave an empty file under the name. */
    if ((o->flags & CLS_OUT_SYNC) && fsync(o->fd) != 0 && errno != EINVAL && errno != EROFS)
        what = "cannot flush the file", err = errno;
#ifdef O_TMPFILE
    if (!what && !o->tmp && !(o->tmp = cls_temp_path(o->path, link_fd, &o->fd)) && copy_named(o) != 0)
        what = "cannot give the file a name in its folder", err = errno;
#endif
    if (close(o->fd) != 0 && !what) what = "cannot write the file", err = errno;
    o->fd = -1;
    if (!what && rename(o->tmp, o->path) != 0) what = "cannot rename the file into place", err = errno;
    if (what) {
        cls_status st = cls_error(ctx, CLS_ERR_IO, o->path, 0, "%s: %s — %s", what, strerror(err), cls_output_hint(err));
        cls_out_abort(o);
        return st;
    }
    free(o->tmp);
    free(o->path);
    memset(o, 0, sizeof *o);
    o->fd = -1;
    return CLS_OK;
}

void cls_out_abort(cls_out *o) {
    if (o->fd >= 0) close(o->fd);
    if (o->tmp) unlink(o->tmp);
    free(o->tmp);
    free(o->path);
    memset(o, 0, sizeof *o);
    o->fd = -1;
}

/* ---------------------------------------------------------------- groups of outputs */

#include <dirent.h>
#include <ftw.h>

static int rm_entry(const char *p, const struct stat *sb, int flag, struct FTW *ftw) {
    (void)sb; (void)flag; (void)ftw;
    return remove(p) != 0 && errno != ENOENT ? -1 : 0;
}

void cls_remove_tree(const char *path) { (void)nftw(path, rm_entry, 16, FTW_DEPTH | FTW_PHYS); }

static int make_dir(const char *name, void *user) {
    (void)user;
    return mkdir(name, 0777);
}

static char *join(const char *a, const char *b) {
    size_t n = strlen(a) + strlen(b) + 2;
    char *p = malloc(n);
    if (p) snprintf(p, n, "%s/%s", a, b);
    return p;
}

void cls_out_group_abort(cls_out_group *g) {
    if (g->tmp) cls_remove_tree(g->tmp);
    free(g->tmp);
    free(g->dest_dir);
    free(g->prefix);
    memset(g, 0, sizeof *g);
}

cls_status cls_out_group_open(cls_out_group *g, cls_ctx *ctx, const char *prefix) {
    memset(g, 0, sizeof *g);
    if (!prefix || !*prefix || prefix[strlen(prefix) - 1] == '/')
        return cls_error(ctx, CLS_ERR_USAGE, prefix, 0, "an output name is needed, not a folder");
    const char *slash = strrchr(prefix, '/');
    const char *base = slash ? slash + 1 : prefix;
    g->dest_dir = folder_of(prefix);
    g->tmp = g->dest_dir ? cls_temp_path(prefix, make_dir, NULL) : NULL;
    int e = errno;
    if (g->tmp) g->prefix = join(g->tmp, base);
    if (!g->dest_dir || !g->tmp || !g->prefix) {
        cls_out_group_abort(g);
        if (!g->dest_dir && e == ENOMEM) return cls_error(ctx, CLS_ERR_NOMEM, prefix, 0, "out of memory");
        return cls_error(ctx, CLS_ERR_IO, prefix, 0, "cannot create a temporary folder next to it: %s — %s", strerror(e),
                         cls_output_hint(e));
    }
    return CLS_OK;
}

cls_status cls_out_group_commit(cls_out_group *g, cls_ctx *ctx) {
    if (!g->tmp) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_out_group_commit: no open group");
    /* the names the writers made, in the temporary folder */
    DIR *d = opendir(g->tmp);
    char **names = NULL;
    size_t n = 0, cap = 0;
    cls_status st = CLS_OK;
    for (struct dirent *e; d && (e = readdir(d));) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
        if (n == cap) {
            char **p = realloc(names, (cap = cap ? 2 * cap : 16) * sizeof *p);
            if (!p) { st = cls_error(ctx, CLS_ERR_NOMEM, g->tmp, 0, "out of memory"); break; }
            names = p;
        }
        if (!(names[n] = strdup(e->d_name))) { st = cls_error(ctx, CLS_ERR_NOMEM, g->tmp, 0, "out of memory"); break; }
        n++;
    }
    if (d) closedir(d);
    else st = cls_error(ctx, CLS_ERR_IO, g->tmp, 0, "cannot read the temporary folder: %s", strerror(errno));
    char **src = calloc(n ? n : 1, sizeof *src), **dst = calloc(n ? n : 1, sizeof *dst);
    char **aside = calloc(n ? n : 1, sizeof *aside);
    if (!st && (!src || !dst || !aside)) st = cls_error(ctx, CLS_ERR_NOMEM, g->tmp, 0, "out of memory");
    /* each destination may be replaced only by its own kind: a file by a file, a folder by a folder */
    for (size_t i = 0; i < n && !st; i++) {
        src[i] = join(g->tmp, names[i]);
        dst[i] = join(g->dest_dir, names[i]);
        if (!src[i] || !dst[i]) { st = cls_error(ctx, CLS_ERR_NOMEM, g->tmp, 0, "out of memory"); break; }
        struct stat a, b;
        if (lstat(dst[i], &b) != 0) continue;
        if (lstat(src[i], &a) != 0 || (S_ISDIR(a.st_mode) ? !S_ISDIR(b.st_mode) : !S_ISREG(b.st_mode)))
            st = cls_error(ctx, CLS_ERR_USAGE, dst[i], 0,
                           "exists and is not a %s — cls replaces a file only by a file and a folder only by a folder; "
                           "remove it or give another name", S_ISDIR(a.st_mode) ? "folder" : "regular file");
    }
    /* move: what is there goes aside first (into a second temporary folder), so that a failure
     * can put everything back as it was */
    char *old = NULL;
    size_t done = 0;
    for (; done < n && !st; done++) {
        struct stat b;
        if (lstat(dst[done], &b) == 0) {
            if (!old && !(old = cls_temp_path(g->tmp, make_dir, NULL))) {
                st = cls_error(ctx, CLS_ERR_IO, dst[done], 0, "cannot create a folder for the files it replaces: %s",
                               strerror(errno));
                break;
            }
            if (!(aside[done] = join(old, names[done])) || rename(dst[done], aside[done]) != 0) {
                st = cls_error(ctx, CLS_ERR_IO, dst[done], 0, "cannot move the old file aside: %s — %s", strerror(errno),
                               cls_output_hint(errno));
                free(aside[done]);
                aside[done] = NULL;
                break;
            }
        }
        if (rename(src[done], dst[done]) != 0) {
            st = cls_error(ctx, CLS_ERR_IO, dst[done], 0, "cannot rename the new file into place: %s — %s",
                           strerror(errno), cls_output_hint(errno));
            if (aside[done]) (void)rename(aside[done], dst[done]);
            break;
        }
    }
    if (st)
        for (size_t i = done; i-- > 0;) { /* undo, newest first */
            (void)rename(dst[i], src[i]);
            if (aside[i]) (void)rename(aside[i], dst[i]);
        }
    if (old) cls_remove_tree(old);
    for (size_t i = 0; i < n; i++) {
        free(names[i]);
        if (src) free(src[i]);
        if (dst) free(dst[i]);
        if (aside) free(aside[i]);
    }
    free(names);
    free(src);
    free(dst);
    free(aside);
    free(old);
    cls_out_group_abort(g); /* removes the (now empty, or after a failure full) temporary folder */
    return st;
}

/* ---------------------------------------------------------------- names inside files */

#include <limits.h>

/* Whether the real path `p` is `root` or lies below it. */
static int below(const char *root, const char *p) {
    size_t n = strlen(root);
    if (n == 1 && root[0] == '/') return 1;
    return strncmp(p, root, n) == 0 && (p[n] == 0 || p[n] == '/');
}

/* Whether `name` (relative) climbs above its starting folder by its text alone. */
static int climbs(const char *name) {
    long depth = 0;
    for (const char *s = name; *s;) {
        while (*s == '/') s++;
        const char *e = s;
        while (*e && *e != '/') e++;
        size_t len = (size_t)(e - s);
        if (len == 2 && s[0] == '.' && s[1] == '.') {
            if (--depth < 0) return 1;
        } else if (len && !(len == 1 && s[0] == '.')) depth++;
        s = e;
    }
    return 0;
}

int cls_path_inside(const char *dir, const char *name, char **resolved) {
    *resolved = NULL;
    if (!dir || !*dir) dir = ".";
    size_t n = strlen(dir) + strlen(name) + 2;
    char *full = malloc(n);
    if (!full) return -1;
    if (name[0] == '/') snprintf(full, n, "%s", name);
    else snprintf(full, n, "%s/%s", dir, name);
    *resolved = full;
    char *root = realpath(dir, NULL);
    if (!root) return name[0] == '/' || climbs(name); /* the folder itself is gone: judge the text */
    int inside;
    char *real = realpath(full, NULL);
    if (real) {
        inside = below(root, real);
    } else {
        /* not there (yet): its folder decides, if that exists */
        char *parent = folder_of(full);
        char *rp = parent ? realpath(parent, NULL) : NULL;
        if (rp) inside = below(root, rp);
        else inside = name[0] != '/' && !climbs(name);
        free(rp);
        free(parent);
    }
    free(real);
    free(root);
    return inside ? 0 : 1;
}

cls_status cls_output_error(cls_ctx *ctx, const char *dest, int err, const char *what) {
    return cls_error(ctx, CLS_ERR_IO, dest, 0, "%s: %s — %s", what, strerror(err), cls_output_hint(err));
}

int cls_write_all(int fd, const void *buf, size_t n) {
    const char *p = buf;
    while (n > 0) {
        ssize_t w = write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        if (w == 0) { errno = EIO; return -1; }
        p += w;
        n -= (size_t)w;
    }
    return 0;
}
