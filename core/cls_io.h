/* cls_io.h — files: outputs that appear whole or not at all, inputs opened without waiting, names found inside files, JSON key checks, and the memory hint for large grids.
 * Part of the core module; include "cls_core.h" for all of it (docs/ARCHITECTURE.md §2). */
#ifndef CLS_IO_H
#define CLS_IO_H

#include "cls_ctx.h"

#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Output files appear whole or not at all (core/outfile.c). cls_out_open checks the
 * destination (cls_check_output) and creates the file's data in its folder with no name
 * (O_TMPFILE: a killed process leaves nothing), or where that is not possible as the named
 * temporary `<path>.<6 hex>.tmp` (umask-filtered 0666 either way). Write to o->fd (for a
 * stdio stream: cls_out_stream, fclose it and check its errors before committing).
 * cls_out_commit (fsync first with CLS_OUT_SYNC) names it and renames it over the destination;
 * cls_out_abort drops it. Both close the descriptor and free what open took; on failure
 * commit has already aborted. The struct is the caller's; nothing is global. */
typedef struct cls_out {
    int fd;     /* the new file's descriptor */
    char *path; /* the destination (a copy) */
    char *tmp;  /* its temporary name, once it has one */
    int flags;
    int stream_err; /* errno of the first failed write through cls_out_stream (0: none); a
                       commit after one fails, whether or not the writer noticed */
} cls_out;
enum { CLS_OUT_SYNC = 1 };
cls_status cls_out_open(cls_out *o, cls_ctx *ctx, const char *path, int flags);
cls_status cls_out_commit(cls_out *o, cls_ctx *ctx);
void cls_out_abort(cls_out *o);
/* A stdio stream (seekable; its bytes through cls_write_all) on a duplicate of o->fd (o->fd
 * stays open for the commit): fclose it, and check its errors, before cls_out_commit. NULL
 * with errno on failure. */
FILE *cls_out_stream(cls_out *o);
/* write(2) / pwrite(2) at `off` of the whole buffer, retrying short writes and EINTR; 0 ok,
 * -1 with errno. Every writer's bytes go through these two (cls_out_stream's too), as do the
 * other steps of an output (create, sync, link, rename, mkdir) through core/outfile.c, where
 * CLS_FAULT=KIND:N makes the Nth of a kind fail for the fault-injection test. */
int cls_write_all(int fd, const void *buf, size_t n);
int cls_pwrite_all(int fd, const void *buf, size_t n, uint64_t off);
/* Records a CLS_ERR_IO for dest from errno `err`: "what: strerror — hint" (cls_output_hint). */
cls_status cls_output_error(cls_ctx *ctx, const char *dest, int err, const char *what);
/* A hint for an errno met while writing an output ("check that the directory exists", "free
 * some disk space ...") for messages of the form "what: strerror — hint". */
const char *cls_output_hint(int err);
/* A new name `<path>.<6 hex>.tmp` for which create(name, user) returned 0 (it returns -1 with
 * errno; EEXIST makes it try another name): for temporary folders (mkdir). Malloc'ed; NULL
 * with errno on failure. */
char *cls_temp_path(const char *path, int (*create)(const char *name, void *user), void *user);
/* Removes a file or a folder with everything in it (symbolic links are removed, not
 * followed): for what a writer made itself and abandons. */
void cls_remove_tree(const char *path);
/* Several outputs that appear together or not at all (an export of 23 files). open makes the
 * folder `<prefix>.<6 hex>.tmp` beside `prefix`; the writers write into g->prefix (that folder
 * + "/" + prefix's last component, so names and relative references stay as they will be).
 * commit moves every entry of the folder beside `prefix` — replacing a regular file by a file
 * and a folder by a folder, nothing else — and, if a move fails, puts everything back as it
 * was; abort removes the folder and all in it. Both free what open took. */
typedef struct cls_out_group {
    char *prefix;   /* write here: <tmp>/<last component of the prefix> */
    char *tmp;      /* the temporary folder */
    char *dest_dir; /* where the entries go */
} cls_out_group;
cls_status cls_out_group_open(cls_out_group *g, cls_ctx *ctx, const char *prefix);
cls_status cls_out_group_commit(cls_out_group *g, cls_ctx *ctx);
void cls_out_group_abort(cls_out_group *g);
/* An output may replace a regular file, nothing else: CLS_OK when `path` does not exist or is
 * a regular file; CLS_ERR_USAGE, with the message, for a directory, a symlink, a device, a
 * FIFO or a socket (a rename would replace the link or the node itself). cls_out_open calls it. */
cls_status cls_check_output(cls_ctx *ctx, const char *path);
/* Input files are opened without waiting: read-only and non-blocking (a FIFO with no writer
 * would block open(2) otherwise), and refused unless regular. Returns the descriptor, or -1
 * with errno: open(2)'s, EISDIR for a directory, EINVAL for a FIFO, device or socket. */
int cls_open_input(const char *path);
/* For messages: what an errno from cls_open_input or cls_read_file means ("not a regular file
 * (a FIFO, device or socket)", "a directory", ..., else strerror). */
const char *cls_input_error(int err);
/* Input files read whole: the regular file `path`, at most `max` bytes, into *buf (malloc'd,
 * NUL-terminated after *len bytes; the caller frees it). Returns 0, or an errno value for the
 * caller's message: open(2)'s, EISDIR or EINVAL (not a regular file: a FIFO or device is
 * refused rather than waited on), EFBIG (more than max bytes), ENOMEM, EIO. */
int cls_read_file(const char *path, size_t max, char **buf, size_t *len);
/* Where a name found inside a file leads (docs/ARCHITECTURE.md §7): `name` resolved against
 * `dir`, the naming file's folder (an absolute name as it is), into *resolved (malloc'd).
 * Returns 0 when it lies inside `dir` — after `..` and symbolic links are resolved, for the
 * parts of the path that exist; a name that does not exist is judged by its existing folder,
 * or, failing that, by its text (no absolute name, no `..` climbing above `dir`) — 1 when it
 * leads outside, -1 out of memory. The caller refuses 1 unless cls_limits.allow_outside. */
int cls_path_inside(const char *dir, const char *name, char **resolved);
/* The same answers for many names against one `dir` (a measurement set's thousands of
 * images): the folder's real path is resolved once, and a plain relative name (no `.` or
 * `..` parts, no empty ones) whose last part is not a symbolic link is judged by its own
 * folder's real path, resolved once (the last CLS_PATH_CACHE_FOLDERS folders are kept): one
 * lstat a name instead of a realpath of every part and of `dir`. Anything else goes to
 * cls_path_inside. Zero-initialise the cache; one cache serves one `dir`;
 * cls_path_cache_free frees what it holds. */
#define CLS_PATH_CACHE_FOLDERS 8
typedef struct cls_path_cache {
    int tried;          /* dir_real was looked for */
    char *dir_real;     /* realpath(dir), NULL when it has none */
    char *folder[CLS_PATH_CACHE_FOLDERS];      /* folder parts seen (relative to dir) */
    char *folder_real[CLS_PATH_CACHE_FOLDERS]; /* their realpaths, NULL when they have none */
    int next;           /* the entry replaced next */
} cls_path_cache;
int cls_path_inside_cached(cls_path_cache *c, const char *dir, const char *name, char **resolved);
void cls_path_cache_free(cls_path_cache *c);
/* JSON texts whose objects repeat a key (json-c keeps the last one silently): 1, with the
 * byte offset of the repeated key's opening quote in *at and its length (between the quotes)
 * in *key_len; 0 when no object repeats a key — also for text that is not JSON, which the
 * parser then reports. Keys compare as written, byte for byte. core/json_keys.c. */
int cls_json_find_duplicate_key(const char *buf, size_t len, size_t *at, size_t *key_len);
/* The extent of a JSON value without parsing it (core/json_scan.c), for readers that hand a
 * parser one piece of a large document at a time. cls_json_skip_ws: the first offset from pos
 * on that is not JSON white space. cls_json_value_end: the value starting at buf[pos] ends at
 * *end (one past its last byte); 0 on success, -1 when the text is not a value there (*end:
 * the offending byte, len when the text ends first), -2 when brackets nest deeper than
 * CLS_JSON_MAX_DEPTH (*end: the bracket). Strings and brackets are checked; a scalar ends at
 * the next delimiter and is left for the parser. */
#define CLS_JSON_MAX_DEPTH 64
size_t cls_json_skip_ws(const char *buf, size_t len, size_t pos);
int cls_json_value_end(const char *buf, size_t len, size_t pos, size_t *end);

/* Asks the kernel to back [p, p + bytes) with huge pages where it can (transparent huge
 * pages in "madvise" mode; a no-op elsewhere). For the resampler's large grids, written
 * sparsely but in clusters: one fault per 2 MiB instead of per 4 KiB page. Pages already
 * touched are unaffected; the hint never fails. */
void cls_mem_hint_huge(void *p, size_t bytes);
/* The memory this process may fill, in bytes: the machine's physical memory, or the
 * cgroup's limit (memory.max, cgroup v2) where that is lower; 0 if neither can be read.
 * The page cache counts against both, so a file larger than half of it is read from the
 * disk again on every pass. */
uint64_t cls_mem_physical(void);

#ifdef __cplusplus
}
#endif
#endif
