/* json_scan.c — the extent of a JSON value without parsing it. The measurement set's manifest
 * can hold 10^5–10^6 frames; json-c builds a tree of about 40 bytes per byte of text, so the
 * manifest reader (acquire/mset.c) walks the top-level object and the frame lists with this
 * scan and hands json-c one member or one frame at a time. A plain scan: strings with their
 * escapes, brackets matched on a fixed stack; scalars end at the next delimiter and are left
 * for the parser to check. No allocation. */
#include "cls_core.h"

size_t cls_json_skip_ws(const char *buf, size_t len, size_t pos) {
    while (pos < len && (buf[pos] == ' ' || buf[pos] == '\t' || buf[pos] == '\n' || buf[pos] == '\r')) pos++;
    return pos;
}

static int is_delimiter(char c) {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == ',' || c == ':' || c == '[' || c == ']' ||
           c == '{' || c == '}' || c == '"';
}

int cls_json_value_end(const char *buf, size_t len, size_t pos, size_t *end) {
    unsigned char open[CLS_JSON_MAX_DEPTH];
    size_t depth = 0, i = pos;
    if (i >= len) {
        *end = len;
        return -1;
    }
    char c = buf[i];
    if (c != '{' && c != '[' && c != '"') {
        if (is_delimiter(c)) {
            *end = i;
            return -1;
        }
        while (i < len && !is_delimiter(buf[i])) i++;
        *end = i;
        return 0;
    }
    for (; i < len; i++) {
        c = buf[i];
        if (c == '"') {
            for (i++; i < len && buf[i] != '"'; i += buf[i] == '\\' ? 2 : 1) {}
            if (i >= len) break;
            if (!depth) {
                *end = i + 1;
                return 0;
            }
        } else if (c == '{' || c == '[') {
            if (depth == CLS_JSON_MAX_DEPTH) {
                *end = i;
                return -2;
            }
            open[depth++] = (unsigned char)c;
        } else if (c == '}' || c == ']') {
            if (!depth || open[depth - 1] != (c == '}' ? '{' : '[')) {
                *end = i;
                return -1;
            }
            if (--depth == 0) {
                *end = i + 1;
                return 0;
            }
        }
    }
    *end = len;
    return -1;
}
