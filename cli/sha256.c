/* SHA-256 of an input file, for the provenance a canned source keeps (libcrypto). Apart from
 * common.c because only the commands that write canned sources need it: the light `cls`
 * (main.c) links no libcrypto. */
#include "cli.h"

#include <openssl/evp.h>
#include <stdio.h>
#include <unistd.h>

int cli_sha256_file(const char *path, char hex[65]) {
    int fd = cls_open_input(path);
    FILE *f = fd >= 0 ? fdopen(fd, "rb") : NULL;
    if (!f) {
        if (fd >= 0) close(fd);
        return 0;
    }
    EVP_MD_CTX *md = EVP_MD_CTX_new();
    int ok = md && EVP_DigestInit_ex(md, EVP_sha256(), NULL);
    static unsigned char buf[1 << 20];
    size_t n;
    while (ok && (n = fread(buf, 1, sizeof buf, f)) > 0) ok = EVP_DigestUpdate(md, buf, n);
    if (ferror(f)) ok = 0;
    unsigned char d[32];
    unsigned int dl = 0;
    if (ok) ok = EVP_DigestFinal_ex(md, d, &dl) && dl == 32;
    EVP_MD_CTX_free(md);
    fclose(f);
    if (!ok) return 0;
    for (int i = 0; i < 32; i++) sprintf(hex + 2 * i, "%02x", d[i]);
    hex[64] = 0;
    return 1;
}
