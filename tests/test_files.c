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

int main(void) {
    test_json_keys();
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
