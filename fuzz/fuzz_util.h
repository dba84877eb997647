/* fuzz_util.h — what the harnesses share (docs/FUZZING.md).
 *
 * Every cls reader takes a path, as the command does, so a harness writes the fuzzer's bytes
 * into a file of its own private folder and hands the reader that path: the input goes
 * through the same opening checks (regular file, size limits) as a user's file. The folder,
 * $TMPDIR/cls-fuzz-PID (or /tmp), is made on the first call and removed at exit.
 * Header-only: each harness is one translation unit. */
#ifndef CLS_FUZZ_UTIL_H
#define CLS_FUZZ_UTIL_H

#include "cls_core.h"

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fuzz_dir_path[512];

static void fuzz_dir_remove(void) {
    if (fuzz_dir_path[0]) cls_remove_tree(fuzz_dir_path);
}

/* The harness's private folder (made once; a failure here is the machine's, so it aborts). */
static const char *fuzz_dir(void) {
    if (!fuzz_dir_path[0]) {
        const char *t = getenv("TMPDIR");
        snprintf(fuzz_dir_path, sizeof fuzz_dir_path, "%s/cls-fuzz-%ld", t && *t ? t : "/tmp", (long)getpid());
        if (mkdir(fuzz_dir_path, 0700) != 0) {
            perror(fuzz_dir_path);
            abort();
        }
        atexit(fuzz_dir_remove);
    }
    return fuzz_dir_path;
}

/* dir/name for a name inside the folder (static storage, overwritten by the next call). */
static const char *fuzz_path(const char *name) {
    static char p[700];
    snprintf(p, sizeof p, "%s/%s", fuzz_dir(), name);
    return p;
}

/* Writes the bytes as dir/name and returns its path. */
static const char *fuzz_write(const char *name, const uint8_t *data, size_t size) {
    const char *p = fuzz_path(name);
    FILE *f = fopen(p, "wb");
    if (!f || (size && fwrite(data, 1, size, f) != size) || fclose(f) != 0) {
        perror(p);
        abort();
    }
    return p;
}

/* Where the harnesses put what the queries return, so that the compiler keeps the calls. */
static volatile double fuzz_sink;

/* Defined by replay.c only (weak here): told whether each input was accepted, and the
 * reader's message when not, so that a seed the reader refuses fails the replay test. */
void fuzz_replay_result(int accepted, const char *message) __attribute__((weak));

/* Frees the context after reporting the input's outcome to the replay driver. */
static void fuzz_done(cls_ctx *ctx, int accepted) {
    if (fuzz_replay_result) fuzz_replay_result(accepted, cls_ctx_message(ctx));
    cls_ctx_free(ctx);
}

/* A context of default limits, one per input. */
static cls_ctx *fuzz_ctx(void) {
    cls_ctx *ctx = NULL;
    if (cls_ctx_create(&ctx) != CLS_OK) abort();
    return ctx;
}

#endif
