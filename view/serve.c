/* serve.c — a minimal static responder for the viewer page (docs/VIEW.md, "--serve").
 *
 * Listens on 127.0.0.1 only (never another interface), answers one connection at a time:
 * GET or HEAD of "/" or "/NAME" (the page's own file name, query and fragment ignored) with the
 * file, 404 for any other path, 405 for any other method, 400 for a request line it cannot read.
 * The file is read once, before listening; nothing else on the disk is ever opened. A client
 * gets 10 s to send its request head (at most 8 KiB) and to take the answer. */
#include "cls_view.h"

#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#define HEAD_MAX 8192

static int send_all(int fd, const void *p, size_t n) {
    const char *c = p;
    while (n > 0) {
        ssize_t k = send(fd, c, n, MSG_NOSIGNAL);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) return -1;
        c += k;
        n -= (size_t)k;
    }
    return 0;
}

static void reply(int fd, int code, const char *reason, const char *type, const void *body, size_t n, int head_only) {
    char h[512];
    int k = snprintf(h, sizeof h,
                     "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\nCache-Control: no-store\r\n"
                     "X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
                     code, reason, type, n);
    if (send_all(fd, h, (size_t)k) == 0 && !head_only && n) send_all(fd, body, n);
}

/* Reads the request head (up to the blank line) and answers it. */
static void answer(int fd, const char *name, const unsigned char *page, size_t size) {
    char req[HEAD_MAX + 1];
    size_t n = 0;
    while (n < HEAD_MAX) {
        ssize_t k = recv(fd, req + n, HEAD_MAX - n, 0);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) break;
        n += (size_t)k;
        req[n] = 0;
        if (strstr(req, "\r\n\r\n") || strstr(req, "\n\n")) break;
    }
    req[n] = 0;
    char method[16], target[1024];
    if (sscanf(req, "%15s %1023s", method, target) != 2) {
        static const char msg[] = "bad request\n";
        reply(fd, 400, "Bad Request", "text/plain; charset=utf-8", msg, sizeof msg - 1, 0);
        return;
    }
    int head = !strcmp(method, "HEAD");
    if (strcmp(method, "GET") && !head) {
        static const char msg[] = "only GET and HEAD\n";
        reply(fd, 405, "Method Not Allowed", "text/plain; charset=utf-8", msg, sizeof msg - 1, 0);
        return;
    }
    char *q = strpbrk(target, "?#");
    if (q) *q = 0;
    if (!strcmp(target, "/") || (target[0] == '/' && !strcmp(target + 1, name))) {
        reply(fd, 200, "OK", "text/html; charset=utf-8", page, size, head);
    } else {
        static const char msg[] = "not found: this server serves one page, at /\n";
        reply(fd, 404, "Not Found", "text/plain; charset=utf-8", msg, sizeof msg - 1, head);
    }
}

cls_status cls_view_serve(cls_ctx *ctx, const char *path, int port, long max_requests,
                          void (*ready)(int port, void *user), void *user) {
    if (port < 0 || port > 65535) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "view: port %d is not 0..65535", port);
    FILE *f = fopen(path, "rb");
    if (!f) return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot open the page to serve: %s", strerror(errno));
    unsigned char *page = NULL;
    size_t size = 0, cap = 0;
    for (;;) {
        if (size == cap) {
            cap = cap ? cap * 2 : 1 << 20;
            unsigned char *p = realloc(page, cap);
            if (!p) { free(page); fclose(f); return cls_error(ctx, CLS_ERR_NOMEM, path, 0, "no memory to hold the page"); }
            page = p;
        }
        size_t k = fread(page + size, 1, cap - size, f);
        size += k;
        if (k == 0) break;
    }
    int rerr = ferror(f);
    fclose(f);
    if (rerr) { free(page); return cls_error(ctx, CLS_ERR_IO, path, 0, "cannot read the page to serve"); }
    const char *name = strrchr(path, '/');
    name = name ? name + 1 : path;

    int s = socket(AF_INET, SOCK_STREAM, 0);
    if (s < 0) { free(page); return cls_error(ctx, CLS_ERR_IO, NULL, 0, "view: no socket: %s", strerror(errno)); }
    int one = 1;
    setsockopt(s, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    struct sockaddr_in a;
    memset(&a, 0, sizeof a);
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK); /* 127.0.0.1 only */
    if (bind(s, (struct sockaddr *)&a, sizeof a) || listen(s, 8)) {
        int e = errno;
        close(s);
        free(page);
        return cls_error(ctx, CLS_ERR_IO, NULL, 0, "view: cannot listen on 127.0.0.1:%d: %s%s", port, strerror(e),
                         e == EADDRINUSE ? " — another program uses the port; choose one with --port, or --port 0" : "");
    }
    socklen_t al = sizeof a;
    getsockname(s, (struct sockaddr *)&a, &al);
    if (ready) ready(ntohs(a.sin_port), user);
    for (long served = 0; max_requests <= 0 || served < max_requests;) {
        int c = accept(s, NULL, NULL);
        if (c < 0) {
            if (errno == EINTR || errno == ECONNABORTED) continue;
            int e = errno;
            close(s);
            free(page);
            return cls_error(ctx, CLS_ERR_IO, NULL, 0, "view: accept failed: %s", strerror(e));
        }
        struct timeval tv = {10, 0};
        setsockopt(c, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
        setsockopt(c, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
        answer(c, name, page, size);
        shutdown(c, SHUT_WR);
        close(c);
        served++;
    }
    close(s);
    free(page);
    return CLS_OK;
}
