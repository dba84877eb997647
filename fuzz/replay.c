/* replay.c — runs a harness over saved inputs without libFuzzer (docs/FUZZING.md).
 *
 * Linked with each harness in the ordinary build: `fuzz_replay_NAME FILE|FOLDER...` feeds
 * every file (a folder: its files, to any depth, in name order, hidden ones skipped) to
 * LLVMFuzzerTestOneInput once, and prints how many it ran. A crash or a sanitizer report
 * fails the run; so does an argument that does not exist, so that a missing seed folder is not
 * taken for a pass, and so does a seed (a file named before `--optional`) that the reader
 * refuses, since seeds are valid files cls wrote — except after `--optional`, where an absent path (no saved crashes, no
 * ../shared/corpus beside the clone) is named and skipped. Files over 64 MiB are skipped with a note (libFuzzer's own -max_len is far
 * below that). */
#define _DEFAULT_SOURCE /* DT_DIR */
#include <dirent.h>
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerInitialize(int *argc, char ***argv) __attribute__((weak));

#define REPLAY_MAX ((size_t)64 << 20)

static size_t n_run, n_skipped, n_accepted, n_refused_seeds;
static int in_required;        /* the file being run came before --optional: a seed */
static const char *current;    /* its path */

/* Called by the harness (fuzz_util.h's fuzz_done) after each input. */
void fuzz_replay_result(int accepted, const char *message) {
    n_accepted += accepted != 0;
    if (!accepted && in_required) {
        fprintf(stderr, "%s: a seed the reader refuses: %s\n", current, message && *message ? message : "(no message)");
        n_refused_seeds++;
    }
}

static int run_file(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        return 1;
    }
    struct stat sb;
    if (fstat(fileno(f), &sb) != 0 || (size_t)sb.st_size > REPLAY_MAX) {
        fprintf(stderr, "%s: skipped (over %zu MiB)\n", path, REPLAY_MAX >> 20);
        fclose(f);
        n_skipped++;
        return 0;
    }
    size_t n = (size_t)sb.st_size;
    uint8_t *buf = malloc(n ? n : 1);
    if (!buf || fread(buf, 1, n, f) != n) {
        fprintf(stderr, "%s: cannot read\n", path);
        free(buf);
        fclose(f);
        return 1;
    }
    fclose(f);
    current = path;
    LLVMFuzzerTestOneInput(buf, n);
    free(buf);
    n_run++;
    return 0;
}

static int by_name(const struct dirent **a, const struct dirent **b) { return strcmp((*a)->d_name, (*b)->d_name); }

static int run_path(const char *path, int optional) {
    in_required = !optional;
    struct stat sb;
    if (stat(path, &sb) != 0) {
        if (optional && errno == ENOENT) {
            printf("%s: absent, skipped\n", path);
            return 0;
        }
        perror(path);
        return 1;
    }
    if (!S_ISDIR(sb.st_mode)) return S_ISREG(sb.st_mode) ? run_file(path) : 0;
    struct dirent **names;
    int k = scandir(path, &names, NULL, by_name), bad = 0;
    if (k < 0) {
        perror(path);
        return 1;
    }
    for (int i = 0; i < k; i++) {
        if (names[i]->d_name[0] != '.') {
            size_t len = strlen(path) + strlen(names[i]->d_name) + 2;
            char *sub = malloc(len);
            if (!sub) return 1;
            snprintf(sub, len, "%s/%s", path, names[i]->d_name);
            bad |= run_path(sub, optional);
            free(sub);
        }
        free(names[i]);
    }
    free(names);
    return bad;
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s FILE|FOLDER... [--optional FILE|FOLDER...]\n", argv[0]);
        return 2;
    }
    if (LLVMFuzzerInitialize) LLVMFuzzerInitialize(&argc, &argv);
    int bad = 0, optional = 0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--optional")) optional = 1;
        else bad |= run_path(argv[i], optional);
    }
    printf("%s: %zu inputs replayed (%zu accepted by the reader), %zu skipped\n", argv[0], n_run, n_accepted, n_skipped);
    return bad || n_refused_seeds;
}
