/* Structured diagnostics (codes, lines, messages, hints) for `cls validate`. Appending never
 * fails loudly: a diagnostic lost to a failed allocation is better than a failed read. */
#include "cls_photometry.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void cls_diags_add(cls_diags *d, cls_diag_severity sev, const char *code, long line,
                   const char *hint, const char *fmt, ...) {
    if (!d) return;
    if (d->n == d->cap) {
        size_t cap = d->cap ? d->cap * 2 : 8;
        if (cap < d->cap || cap > ((size_t)-1) / sizeof *d->items) return;
        cls_diag *items = realloc(d->items, cap * sizeof *items);
        if (!items) return;
        d->items = items;
        d->cap = cap;
    }
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    if (fmt) vsnprintf(buf, sizeof buf, fmt, ap);
    else buf[0] = 0;
    va_end(ap);
    cls_diag *g = &d->items[d->n];
    memset(g, 0, sizeof *g);
    g->severity = sev;
    snprintf(g->code, sizeof g->code, "%s", code ? code : "");
    g->line = line;
    g->message = strdup(buf);
    if (!g->message) return;
    if (hint) {
        g->hint = strdup(hint);
        if (!g->hint) { free(g->message); return; }
    }
    d->n++;
}

void cls_diags_clear(cls_diags *d) {
    if (!d) return;
    for (size_t i = 0; i < d->n; i++) {
        free(d->items[i].message);
        free(d->items[i].hint);
    }
    free(d->items);
    d->items = NULL;
    d->n = d->cap = 0;
}

size_t cls_diags_errors(const cls_diags *d) {
    size_t k = 0;
    if (!d) return 0;
    for (size_t i = 0; i < d->n; i++) k += d->items[i].severity == CLS_DIAG_ERROR;
    return k;
}
