/* core's whole-file reader (cls_read_file), which every text reader uses (IES and its tilt
 * files, EULUMDAT, the measurement set's manifest, the calibration file): contents exact and
 * NUL-terminated, the size limit to the byte, and the refusals — a missing file, a directory,
 * a FIFO (refused at once, not waited on) and a device. */
#include "cls_core.h"
#include "testutil.h"

#include <sys/stat.h>
#include <unistd.h>


/* cls_json_find_duplicate_key: where a key repeats within one object, and nothing else.
 * `key` is the repeated key as it appears (quotes included); the answer must be its second
 * occurrence in the text. */
static void test_json_keys(void) {
    struct { const char *text, *key; } cases[] = {
        {"{\"a\": 1, \"b\": 2}", NULL},
        {"{\"a\": 1, \"a\": 2}", "\"a\""},
        {"{\"a\": {\"a\": 1}, \"b\": [{\"a\": 1}, {\"a\": 2}]}", NULL},     /* same key, other objects */
        {"{\"x\": [1, {\"k\": \"a\\\"b\", \"k\": 0}]}", "\"k\""},       /* escaped quote in a value */
        {"{\"v\": \"{\\\"v\\\": 1}\", \"w\": 2}", NULL},                   /* braces inside a string */
        {"{\"ab\": 1, \"a\": 2, \"abc\": 3}", NULL},                          /* prefixes are other keys */
        {"[{\"z\": 1, \"y\": 2, \"z\": 3}]", "\"z\""},
        {"{\"a\": 1, \"a\"", "\"a\""},                                   /* unterminated: still found */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const char *t = cases[i].text;
        size_t at = 0, kl = 0;
        int f = cls_json_find_duplicate_key(t, strlen(t), &at, &kl);
        printf("json keys %zu: %s -> %s at %zu\n", i, t, f ? "repeated" : "unique", f ? at : 0);
        CHECK(f == (cases[i].key != NULL));
        if (f && cases[i].key) {
            const char *second = strstr(strstr(t, cases[i].key) + 1, cases[i].key);
            CHECK(second && at == (size_t)(second - t) && kl == strlen(cases[i].key) - 2);
        }
    }
    /* an object of 100 000 keys, the last one repeating the first: found, in O(k log k) */
    size_t n = 100000, cap = n * 32 + 32, len = 0;
    char *big = malloc(cap);
    len += (size_t)snprintf(big + len, cap - len, "{");
    for (size_t i = 0; i < n; i++) len += (size_t)snprintf(big + len, cap - len, "\"k%zu\": %zu, ", i, i);
    len += (size_t)snprintf(big + len, cap - len, "\"k0\": 1}");
    size_t at = 0, kl = 0;
    CHECK(cls_json_find_duplicate_key(big, len, &at, &kl) == 1 && kl == 2 && at == len - 8); /* the last key, `"k0": 1}` */
    free(big);
}

/* cls_json_value_end: the extent of values without parsing them (the manifest reader's scan). */
static void test_json_scan(void) {
    struct { const char *text; int rc; size_t end; } cases[] = {
        {"{\"a\": [1, {\"b\": \"}\"}]} x", 0, 22}, {"[1, 2]", 0, 6}, {"\"a\\\"b\"", 0, 6}, {"12.5e3, 4", 0, 6},
        {"true}", 0, 4}, {"[1, 2}", -1, 5}, {"{\"a\": 1", -1, 7}, {"\"open", -1, 5}, {"}", -1, 0}, {"", -1, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        size_t end = 99, len = strlen(cases[i].text);
        int rc = cls_json_value_end(cases[i].text, len, 0, &end);
        CHECK_MSG(rc == cases[i].rc && end == cases[i].end, "'%s': rc %d end %zu, wanted %d %zu", cases[i].text, rc, end,
                  cases[i].rc, cases[i].end);
    }
    char deep[200];
    memset(deep, '[', sizeof deep);
    size_t end = 0;
    CHECK(cls_json_value_end(deep, sizeof deep, 0, &end) == -2 && end == CLS_JSON_MAX_DEPTH);
    CHECK(cls_json_skip_ws(" \t\r\n x", 7, 0) == 5);
}

/* The context keeps CLS_MAX_WARNINGS warnings and counts the rest in one last entry. */
static void test_warning_cap(void) {
    cls_ctx *ctx;
    CHECK(cls_ctx_create(&ctx) == CLS_OK);
    for (int i = 0; i < 5000; i++) cls_warn(ctx, "f", i + 1, "warning %d", i);
    CHECK(cls_ctx_warning_count(ctx) == CLS_MAX_WARNINGS + 1);
    CHECK(strstr(cls_ctx_warning(ctx, 0), "warning 0") != NULL);
    CHECK(strstr(cls_ctx_warning(ctx, CLS_MAX_WARNINGS - 1), "warning 999") != NULL);
    CHECK_MSG(!strcmp(cls_ctx_warning(ctx, CLS_MAX_WARNINGS), "... and 4000 more warnings not kept"), "last: '%s'",
              cls_ctx_warning(ctx, CLS_MAX_WARNINGS));
    cls_ctx_clear(ctx);
    cls_warn(ctx, NULL, 0, "again");
    CHECK(cls_ctx_warning_count(ctx) == 1);
    cls_ctx_free(ctx);
}

int main(void) {
    test_json_keys();
    test_json_scan();
    test_warning_cap();
    const char *dir = t_tmpdir();
    char path[512], fifo[512], sub[512];
    snprintf(path, sizeof path, "%s/files-text.txt", dir);
    snprintf(fifo, sizeof fifo, "%s/files-fifo", dir);
    snprintf(sub, sizeof sub, "%s/files-dir", dir);

    /* 100 000 bytes with NUL bytes inside: read whole, the NULs kept, a NUL after the end */
    size_t n = 100000;
    char *data = malloc(n);
    for (size_t i = 0; i < n; i++) data[i] = (char)(i % 251);
    t_write_file(path, data, n);
    char *buf = NULL;
    size_t len = 0;
    int e = cls_read_file(path, n, &buf, &len);
    printf("100000 bytes at a limit of 100000: errno %d, %zu bytes\n", e, len);
    CHECK(e == 0 && buf && len == n && memcmp(buf, data, n) == 0 && buf[n] == 0);
    free(buf);
    /* one byte over the limit */
    e = cls_read_file(path, n - 1, &buf, &len);
    printf("limit 99999: errno %d (%s)\n", e, strerror(e));
    CHECK(e == EFBIG && buf == NULL && len == 0);
    /* an empty file */
    t_write_file(path, "", 0);
    e = cls_read_file(path, 10, &buf, &len);
    CHECK(e == 0 && buf && len == 0 && buf[0] == 0);
    free(buf);
    e = cls_read_file(path, 0, &buf, &len);
    CHECK(e == 0 && buf && len == 0);
    free(buf);
    /* refusals */
    unlink(path);
    e = cls_read_file(path, 10, &buf, &len);
    CHECK(e == ENOENT && buf == NULL);
    mkdir(sub, 0755);
    e = cls_read_file(sub, 10, &buf, &len);
    CHECK(e == EISDIR && buf == NULL);
    rmdir(sub);
    unlink(fifo);
    if (mkfifo(fifo, 0600) == 0) {
        /* opening a FIFO for reading waits for a writer unless told not to: no writer here,
         * and the alarm fails the test instead of letting it hang */
        alarm(20);
        e = cls_read_file(fifo, 10, &buf, &len);
        alarm(0);
        printf("FIFO without a writer: errno %d (%s)\n", e, strerror(e));
        CHECK(e == EINVAL && buf == NULL);
        unlink(fifo);
    }
    e = cls_read_file("/dev/zero", 1 << 20, &buf, &len);
    CHECK(e == EINVAL && buf == NULL);
    free(data);
    return t_report("test_files");
}
