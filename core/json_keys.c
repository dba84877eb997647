/* json_keys.c — repeated keys in a JSON object (issue 13, finding 8). json-c keeps the last of
 * two equal keys without a word, so `"format": "nope", "format": "cls-measurement-set"` would
 * pass; the manifest and calibration readers call this before parsing and refuse such a text
 * with the line and column. A plain scan of the text: strings (with their escapes), and a stack
 * of the open objects, each with the keys seen so far, checked when the object closes (sorted:
 * O(k log k) for an object of k keys). Memory: the keys of the objects open at once. */
#include "cls_core.h"

#include <stdlib.h>
#include <string.h>

typedef struct key { const char *s; size_t at, len; } key; /* the text s[0 .. len), its quote at `at` */

typedef struct frame {
    int object;      /* 1 object, 0 array */
    int want_key;    /* in an object: the next string is a key */
    key *keys;
    size_t n, cap;
} frame;

static int by_text(const void *a, const void *b) {
    const key *x = a, *y = b;
    size_t n = x->len < y->len ? x->len : y->len;
    int c = memcmp(x->s, y->s, n);
    if (c) return c;
    if (x->len != y->len) return x->len < y->len ? -1 : 1;
    return x->at < y->at ? -1 : x->at > y->at; /* equal keys: in the order of the text */
}

/* The later of the first repeated pair in f (smallest such offset), or (size_t)-1. */
static size_t repeated(frame *f) {
    if (f->n < 2) return (size_t)-1;
    qsort(f->keys, f->n, sizeof *f->keys, by_text);
    size_t best = (size_t)-1;
    for (size_t i = 1; i < f->n; i++) {
        const key *a = &f->keys[i - 1], *b = &f->keys[i];
        if (a->len == b->len && memcmp(a->s, b->s, a->len) == 0 && b->at < best) best = b->at;
    }
    return best;
}

/* An object ends: 1, with the repeated key's offset and length, when it repeats one. */
static int closed(frame *f, size_t *at, size_t *len) {
    size_t r = repeated(f);
    if (r == (size_t)-1) return 0;
    *at = r;
    for (size_t j = 0; j < f->n; j++)
        if (f->keys[j].at == r) *len = f->keys[j].len;
    return 1;
}

int cls_json_find_duplicate_key(const char *buf, size_t len, size_t *at, size_t *key_len) {
    frame *st = NULL;
    size_t depth = 0, cap = 0;
    int found = 0;
    size_t first = (size_t)-1, first_len = 0;
    for (size_t i = 0; i < len && !found; i++) {
        char c = buf[i];
        if (c == '"') {
            size_t s = i++;
            while (i < len && buf[i] != '"') i += buf[i] == '\\' ? 2 : 1;
            if (i >= len) break; /* unterminated: the parser says so */
            if (depth && st[depth - 1].object && st[depth - 1].want_key) {
                frame *f = &st[depth - 1];
                if (f->n == f->cap) {
                    size_t nc = f->cap ? 2 * f->cap : 8;
                    key *k = realloc(f->keys, nc * sizeof *k);
                    if (!k) break; /* no memory for the check: the parser will need more anyway */
                    f->keys = k;
                    f->cap = nc;
                }
                f->keys[f->n++] = (key){buf + s + 1, s, i - s - 1};
                f->want_key = 0;
            }
        } else if (c == '{' || c == '[') {
            if (depth == cap) {
                size_t nc = cap ? 2 * cap : 16;
                frame *f = realloc(st, nc * sizeof *f);
                if (!f) break;
                st = f;
                cap = nc;
            }
            st[depth++] = (frame){c == '{', c == '{', NULL, 0, 0};
        } else if (c == '}' || c == ']') {
            if (!depth) break;
            frame *f = &st[--depth];
            if (f->object) found = closed(f, &first, &first_len);
            free(f->keys);
        } else if (c == ',' && depth && st[depth - 1].object) {
            st[depth - 1].want_key = 1;
        }
    }
    /* objects still open at the end (or after a break): check them too, innermost first */
    while (depth) {
        frame *f = &st[--depth];
        if (!found && f->object) found = closed(f, &first, &first_len);
        free(f->keys);
    }
    free(st);
    if (found) {
        if (at) *at = first;
        if (key_len) *key_len = first_len;
    }
    return found;
}
