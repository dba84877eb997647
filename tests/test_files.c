/* core's whole-file reader (cls_read_file), which every text reader uses (IES and its tilt
 * files, EULUMDAT, the measurement set's manifest, the calibration file): contents exact and
 * NUL-terminated, the size limit to the byte, and the refusals — a missing file, a directory,
 * a FIFO (refused at once, not waited on) and a device. */
#include "cls_core.h"
#include "testutil.h"

#include <sys/stat.h>
#include <unistd.h>

static void write_file(const char *path, const char *data, size_t n) {
    FILE *f = fopen(path, "wb");
    CHECK(f != NULL);
    if (!f) return;
    CHECK(fwrite(data, 1, n, f) == n);
    fclose(f);
}

int main(void) {
    const char *dir = t_tmpdir();
    char path[512], fifo[512], sub[512];
    snprintf(path, sizeof path, "%s/files-text.txt", dir);
    snprintf(fifo, sizeof fifo, "%s/files-fifo", dir);
    snprintf(sub, sizeof sub, "%s/files-dir", dir);

    /* 100 000 bytes with NUL bytes inside: read whole, the NULs kept, a NUL after the end */
    size_t n = 100000;
    char *data = malloc(n);
    for (size_t i = 0; i < n; i++) data[i] = (char)(i % 251);
    write_file(path, data, n);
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
    write_file(path, "", 0);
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
