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
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* ---------------------------------------------------------------- fault injection (tests) */

/* CLS_FAULT=KIND:N makes the Nth operation of KIND in this process fail, as a full disk would
 * (ENOSPC; EIO for sync): write (each cls_write_all / cls_pwrite_all call, through which every
 * writer's bytes go, streams included), create (opening an output's file), sync, link (naming
 * an unnamed file), rename (into place, and a group's moves), mkdir (a group's temporary
 * folders), alloc (the output helpers' own allocations: names, buffers, lists; ENOMEM).
 * CLS_FAULT=count prints how many of each the process made, at exit. For
 * tests/cli_faults.sh; unset, a branch on a static. */
enum { F_WRITE, F_CREATE, F_SYNC, F_LINK, F_RENAME, F_MKDIR, F_ALLOC, F_KINDS };
static const char *const fault_names[F_KINDS] = {"write", "create", "sync", "link", "rename", "mkdir", "alloc"};
static pthread_once_t fault_once = PTHREAD_ONCE_INIT;
static int fault_state; /* 0 off, 1 on (read once from the environment) */
static int fault_kind = -1;
static unsigned long fault_at, fault_seen[F_KINDS]; /* counted atomically: writers run in threads */

static void fault_report(void) {
    fprintf(stderr, "cls fault points:");
    for (int k = 0; k < F_KINDS; k++) fprintf(stderr, " %s %lu", fault_names[k], fault_seen[k]);
    fprintf(stderr, "\n");
}

static void fault_init(void) {
    const char *e = getenv("CLS_FAULT");
    if (e && !strcmp(e, "count")) {
        fault_state = 1;
        atexit(fault_report);
    } else if (e && *e) {
        for (int k = 0; k < F_KINDS; k++) {
            size_t n = strlen(fault_names[k]);
            if (!strncmp(e, fault_names[k], n) && e[n] == ':') {
                fault_kind = k;
                fault_at = strtoul(e + n + 1, NULL, 10);
                fault_state = 1;
            }
        }
    }
}

/* 0, or the errno with which operation `kind` is to fail now. */
static int fault(int kind) {
    pthread_once(&fault_once, fault_init);
    if (!fault_state) return 0;
    unsigned long nth = __atomic_add_fetch(&fault_seen[kind], 1, __ATOMIC_RELAXED);
    if (kind != fault_kind || nth != fault_at) return 0;
    return kind == F_SYNC ? EIO : kind == F_ALLOC ? ENOMEM : ENOSPC;
}

/* an allocation of the output helpers, which the fault injection can fail */
#define OUT_ALLOC(expr) (failed(F_ALLOC) ? NULL : (expr))

/* fault() as a failed call: errno set, -1 */
static int failed(int kind) {
    int e = fault(kind);
    if (!e) return 0;
    errno = e;
    return -1;
}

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
    char *tmp = OUT_ALLOC(malloc(n));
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

/* ---------------------------------------------------------------- streams */

/* A stream on a copy of the output's descriptor whose bytes go through cls_write_all (so they
 * meet the fault injection), seekable (the TM-25 writer patches its header). A failed write
 * is also kept in the cls_out (stdio can lose it: a buffered fwrite reports success, and an
 * error flag does not make fflush or fclose fail), so that the commit refuses the file. */
typedef struct out_cookie { int fd; cls_out *o; } out_cookie;

static ssize_t cookie_write(void *c, const char *buf, size_t n) {
    out_cookie *k = c;
    if (cls_write_all(k->fd, buf, n) == 0) return (ssize_t)n;
    if (!k->o->stream_err) k->o->stream_err = errno ? errno : EIO;
    return 0; /* fopencookie(3): 0 on error, never negative (glibc's buffer breaks on -1) */
}
static int cookie_seek(void *c, off64_t *off, int whence) {
    off_t r = lseek(((out_cookie *)c)->fd, (off_t)*off, whence);
    if (r < 0) return -1;
    *off = (off64_t)r;
    return 0;
}
static int cookie_close(void *c) {
    int rc = close(((out_cookie *)c)->fd);
    free(c);
    return rc;
}

FILE *cls_out_stream(cls_out *o) {
    out_cookie *k = o->fd >= 0 ? OUT_ALLOC(malloc(sizeof *k)) : NULL;
    int fd = k ? dup(o->fd) : -1;
    cookie_io_functions_t io = {.read = NULL, .write = cookie_write, .seek = cookie_seek, .close = cookie_close};
    FILE *f = NULL;
    if (fd >= 0) {
        *k = (out_cookie){fd, o};
        f = fopencookie(k, "wb", io);
    }
    if (!f) {
        int e = o->fd < 0 ? EBADF : errno;
        if (fd >= 0) close(fd);
        free(k);
        errno = e;
    }
    return f;
}

static int create_file(const char *name, void *user) {
    if (failed(F_CREATE)) return -1;
    int fd = open(name, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0) return -1;
    *(int *)user = fd;
    return 0;
}

/* The folder of `path` ("." when it names none). */
static char *folder_of(const char *path) {
    const char *slash = strrchr(path, '/');
    if (!slash) return OUT_ALLOC(strdup("."));
    size_t n = slash == path ? 1 : (size_t)(slash - path);
    char *d = OUT_ALLOC(malloc(n + 1));
    if (d) { memcpy(d, path, n); d[n] = 0; }
    return d;
}

#ifdef O_TMPFILE
static int link_fd(const char *name, void *user) {
    int fd = *(int *)user;
    if (failed(F_LINK)) return -1;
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
    if (!(o->path = OUT_ALLOC(strdup(path)))) return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory");
    const char *named = getenv("CLS_OUT_NAMED"); /* "1": always a named temporary (tests, odd file systems) */
    int err = 0;
#ifdef O_TMPFILE
    if (!(named && named[0] == '1') && access("/proc/self/fd", X_OK) == 0) {
        char *dir = folder_of(path);
        if (!dir) { cls_out_abort(o); return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "out of memory"); }
        o->fd = failed(F_CREATE) ? -1 : open(dir, O_TMPFILE | O_RDWR | O_CLOEXEC, 0666); /* read-write: see copy_named */
        err = errno;
        free(dir);
        if (o->fd >= 0) return CLS_OK;
        if (err == ENOSPC) {
            cls_out_abort(o);
            return cls_output_error(ctx, path, err, "cannot create the file");
        }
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
    char *buf = OUT_ALLOC(malloc(B));
    off_t off = 0;
    int rc = buf ? 0 : -1;
    for (ssize_t n; rc == 0 && (n = pread(o->fd, buf, B, off)) != 0;) {
        if (n < 0) { if (errno != EINTR) rc = -1; continue; }
        if (cls_write_all(fd, buf, (size_t)n) != 0) rc = -1;
        off += n;
    }
    int e = errno;
    free(buf);
    if (rc != 0 || ((o->flags & CLS_OUT_SYNC) && (failed(F_SYNC) || fsync(fd) != 0) && errno != EINVAL && errno != EROFS)) {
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
    if (o->stream_err) what = "cannot write the file", err = o->stream_err;
    /* Without the fsync a crash after the rename can leave an empty file under the name. */
    if (!what && (o->flags & CLS_OUT_SYNC) && (failed(F_SYNC) || fsync(o->fd) != 0) && errno != EINVAL && errno != EROFS)
        what = "cannot flush the file", err = errno;
#ifdef O_TMPFILE
    if (!what && !o->tmp && !(o->tmp = cls_temp_path(o->path, link_fd, &o->fd)) && copy_named(o) != 0)
        what = "cannot give the file a name in its folder", err = errno;
#endif
    if (close(o->fd) != 0 && !what) what = "cannot write the file", err = errno;
    o->fd = -1;
    if (!what && (failed(F_RENAME) || rename(o->tmp, o->path) != 0)) what = "cannot rename the file into place", err = errno;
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
    return failed(F_MKDIR) ? -1 : mkdir(name, 0777);
}

static char *join(const char *a, const char *b) {
    size_t n = strlen(a) + strlen(b) + 2;
    char *p = OUT_ALLOC(malloc(n));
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
            char **p = OUT_ALLOC(realloc(names, (cap = cap ? 2 * cap : 16) * sizeof *p));
            if (!p) { st = cls_error(ctx, CLS_ERR_NOMEM, g->tmp, 0, "out of memory"); break; }
            names = p;
        }
        if (!(names[n] = OUT_ALLOC(strdup(e->d_name)))) { st = cls_error(ctx, CLS_ERR_NOMEM, g->tmp, 0, "out of memory"); break; }
        n++;
    }
    if (d) closedir(d);
    else st = cls_error(ctx, CLS_ERR_IO, g->tmp, 0, "cannot read the temporary folder: %s", strerror(errno));
    char **src = OUT_ALLOC(calloc(n ? n : 1, sizeof *src)), **dst = OUT_ALLOC(calloc(n ? n : 1, sizeof *dst));
    char **aside = OUT_ALLOC(calloc(n ? n : 1, sizeof *aside));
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
            if (!(aside[done] = join(old, names[done])) || failed(F_RENAME) || rename(dst[done], aside[done]) != 0) {
                st = cls_error(ctx, CLS_ERR_IO, dst[done], 0, "cannot move the old file aside: %s — %s", strerror(errno),
                               cls_output_hint(errno));
                free(aside[done]);
                aside[done] = NULL;
                break;
            }
        }
        if (failed(F_RENAME) || rename(src[done], dst[done]) != 0) {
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

/* A relative name of plain parts: none empty, none `.` or `..`. */
static int plain_name(const char *name) {
    if (!*name || name[0] == '/') return 0;
    for (const char *s = name;;) {
        const char *e = strchr(s, '/');
        size_t len = e ? (size_t)(e - s) : strlen(s);
        if (len == 0 || (len == 1 && s[0] == '.') || (len == 2 && s[0] == '.' && s[1] == '.')) return 0;
        if (!e) return 1;
        s = e + 1;
    }
}

int cls_path_inside_cached(cls_path_cache *c, const char *dir, const char *name, char **resolved) {
    *resolved = NULL;
    if (!c->tried) {
        c->tried = 1;
        c->dir_real = realpath(dir && *dir ? dir : ".", NULL);
    }
    if (!c->dir_real || !plain_name(name)) return cls_path_inside(dir, name, resolved);
    if (!dir || !*dir) dir = ".";
    const char *slash = strrchr(name, '/');
    size_t flen = slash ? (size_t)(slash - name) : 0;
    int e = -1;
    for (int j = 0; j < CLS_PATH_CACHE_FOLDERS && e < 0; j++)
        if (c->folder[j] && strlen(c->folder[j]) == flen && strncmp(c->folder[j], name, flen) == 0) e = j;
    if (e < 0) { /* a folder not seen lately: resolved, in place of the oldest */
        e = c->next;
        c->next = (c->next + 1) % CLS_PATH_CACHE_FOLDERS;
        free(c->folder[e]);
        free(c->folder_real[e]);
        c->folder_real[e] = NULL;
        if (!(c->folder[e] = malloc(flen + 1))) return -1;
        memcpy(c->folder[e], name, flen);
        c->folder[e][flen] = 0;
        if (flen == 0) c->folder_real[e] = strdup(c->dir_real);
        else {
            size_t n = strlen(dir) + flen + 2;
            char *f = malloc(n);
            if (!f) return -1;
            snprintf(f, n, "%s/%s", dir, c->folder[e]);
            c->folder_real[e] = realpath(f, NULL);
            free(f);
        }
    }
    const char *folder_real = c->folder_real[e];
    size_t n = strlen(dir) + strlen(name) + 2;
    char *full = malloc(n);
    if (!full) return -1;
    snprintf(full, n, "%s/%s", dir, name);
    struct stat lb;
    int there = lstat(full, &lb) == 0;
    if (!folder_real || (there && S_ISLNK(lb.st_mode))) { /* the general case */
        free(full);
        return cls_path_inside(dir, name, resolved);
    }
    int inside;
    if (there) { /* realpath(full) is the folder's real path and the last part */
        const char *base = slash ? slash + 1 : name;
        size_t m = strlen(folder_real) + strlen(base) + 2;
        char *real = malloc(m);
        if (!real) {
            free(full);
            return -1;
        }
        snprintf(real, m, "%s/%s", folder_real, base);
        inside = below(c->dir_real, real);
        free(real);
    } else {
        inside = below(c->dir_real, folder_real); /* not there (yet): its folder decides */
    }
    *resolved = full;
    return inside ? 0 : 1;
}

void cls_path_cache_free(cls_path_cache *c) {
    if (!c) return;
    free(c->dir_real);
    for (int j = 0; j < CLS_PATH_CACHE_FOLDERS; j++) {
        free(c->folder[j]);
        free(c->folder_real[j]);
    }
    memset(c, 0, sizeof *c);
}

cls_status cls_output_error(cls_ctx *ctx, const char *dest, int err, const char *what) {
    return cls_error(ctx, CLS_ERR_IO, dest, 0, "%s: %s — %s", what, strerror(err), cls_output_hint(err));
}

/* The whole buffer by write(2) (off < 0) or pwrite(2) at off, retrying short writes and EINTR. */
static int write_loop(int fd, const char *p, size_t n, int64_t off) {
    if (failed(F_WRITE)) return -1;
    while (n > 0) {
        ssize_t w = off < 0 ? write(fd, p, n) : pwrite(fd, p, n, (off_t)off);
        if (w < 0) {
            if (errno == EINTR) continue;
            return -1;
        }
        if (w == 0) { errno = EIO; return -1; }
        p += w;
        n -= (size_t)w;
        if (off >= 0) off += (int64_t)w;
    }
    return 0;
}

int cls_write_all(int fd, const void *buf, size_t n) { return write_loop(fd, buf, n, -1); }

int cls_pwrite_all(int fd, const void *buf, size_t n, uint64_t off) {
    if (off > (uint64_t)INT64_MAX - n) {
        errno = EOVERFLOW;
        return -1;
    }
    return write_loop(fd, buf, n, (int64_t)off);
}
