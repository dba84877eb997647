/* args.c — every subcommand's options through getopt_long (docs/ARCHITECTURE.md §7).
 *
 * A command lists its options in a table (cli_opt) and loops over cli_args_next. What this
 * gives every command alike: "--name value" and "--name=value", "-o value" and "-ovalue",
 * unambiguous abbreviations of long names (GNU getopt_long's rule), "--" before positional
 * arguments that begin with '-', options and positional arguments in any order (whatever
 * POSIXLY_CORRECT says: the optstring's leading '-' returns positional arguments in place),
 * and one wording for the errors, with a "did you mean" for a mistyped name. */
#include "cli.h"

#include <getopt.h>
#include <stdlib.h>
#include <string.h>

/* Edit distance of a and b with transpositions counted as one edit (optimal string
 * alignment; at most 63 characters each are compared). */
static int edit_distance(const char *a, const char *b) {
    int la = (int)strlen(a), lb = (int)strlen(b);
    if (la > 63) la = 63;
    if (lb > 63) lb = 63;
    int d[64][64];
    for (int i = 0; i <= la; i++) d[i][0] = i;
    for (int j = 0; j <= lb; j++) d[0][j] = j;
    for (int i = 1; i <= la; i++)
        for (int j = 1; j <= lb; j++) {
            int sub = d[i - 1][j - 1] + (a[i - 1] != b[j - 1]);
            int del = d[i - 1][j] + 1, ins = d[i][j - 1] + 1;
            int v = sub < del ? (sub < ins ? sub : ins) : (del < ins ? del : ins);
            if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] && d[i - 2][j - 2] + 1 < v)
                v = d[i - 2][j - 2] + 1;
            d[i][j] = v;
        }
    return d[la][lb];
}

const char *cli_nearest(const char *word, const char *const *names, size_t n) {
    const char *best = NULL;
    int bd = 1 << 30;
    for (size_t i = 0; i < n; i++) {
        if (!names[i]) continue;
        int d = edit_distance(word, names[i]);
        if (d < bd) { bd = d; best = names[i]; }
    }
    /* close enough to be a typo: words of 3 letters or more, one edit (two from 6 letters) */
    size_t len = strlen(word);
    return best && len >= 3 && bd <= (len >= 6 ? 2 : 1) ? best : NULL;
}

static void unknown(cli_args *a, const char *text);

int cli_args_init(cli_args *a, const char *cmd, const cli_opt *opts, int argc, char **argv) {
    memset(a, 0, sizeof *a);
    a->cmd = cmd;
    a->opts = opts;
    a->argc = argc;
    a->argv = argv;
    while (opts[a->nopts].name || opts[a->nopts].letter) a->nopts++;
    a->lo = calloc((size_t)a->nopts + 1, sizeof(struct option));
    a->pos = calloc((size_t)argc + 1, sizeof(char *));
    a->so = malloc(3 + 2 * (size_t)a->nopts);
    if (!a->lo || !a->pos || !a->so) {
        cli_args_free(a);
        cli_err("%s: out of memory", cmd);
        return 3;
    }
    /* '-': positional arguments are returned in place (as option 1); ':' a missing value
     * is told apart from an unknown option */
    size_t k = 0, m = 0;
    a->so[k++] = '-';
    a->so[k++] = ':';
    for (int i = 0; i < a->nopts; i++) {
        if (opts[i].letter) {
            a->so[k++] = opts[i].letter;
            if (opts[i].value) a->so[k++] = ':';
        }
        if (opts[i].name) {
            struct option *o = &a->lo[m++];
            o->name = opts[i].name;
            o->has_arg = opts[i].value ? required_argument : no_argument;
            o->flag = NULL;
            o->val = 256 + i;
        }
    }
    a->so[k] = 0;
    optind = 0; /* glibc: start afresh (a command may parse twice, e.g. `synth camera`) */
    opterr = 0;
    /* "-res" is the short options r, e, s to getopt: a long name with one dash is a common
     * slip, so say so before getopt reports "-r" (unless its first letter is an option that
     * takes a value: "-ofile") */
    for (int i = 1; i < argc; i++) {
        const char *s = argv[i];
        if (!strcmp(s, "--")) break;
        if (s[0] != '-' || s[1] == '-' || !s[1] || !s[2]) continue;
        int takes = 0, known = 0;
        for (int j = 0; j < a->nopts; j++)
            if (opts[j].letter == s[1]) { known = 1; takes = opts[j].value; }
        if (takes || (known && s[2] == 0)) continue;
        int whole = 1; /* a cluster of known flags ("-h") is getopt's */
        for (const char *c = s + 1; *c && whole; c++) {
            int f = 0;
            for (int j = 0; j < a->nopts; j++) f |= opts[j].letter == *c && !opts[j].value;
            whole = f;
        }
        if (whole) continue;
        unknown(a, s);
        cli_args_free(a);
        return 2;
    }
    return 0;
}

void cli_args_free(cli_args *a) {
    free(a->lo);
    free(a->pos);
    free(a->so);
    a->lo = NULL;
    a->pos = NULL;
    a->so = NULL;
}

/* The option's name as the user would write it: "--name" or "-c". */
static void shown(const cli_opt *o, char *buf, size_t cap) {
    if (o->name) snprintf(buf, cap, "--%s", o->name);
    else snprintf(buf, cap, "-%c", o->letter);
}

/* "unknown option" with the nearest known name, or "ambiguous" with the candidates; printed. */
static void unknown(cli_args *a, const char *text) {
    char word[128];
    const char *w = text;
    while (*w == '-') w++;
    snprintf(word, sizeof word, "%.*s", (int)strcspn(w, "="), w);
    const char *names[128] = {0};
    size_t n = 0, prefixed = 0;
    char list[512] = "";
    for (int i = 0; i < a->nopts && n < 128; i++) {
        if (!a->opts[i].name) continue;
        names[n++] = a->opts[i].name;
        if (text[0] == '-' && text[1] == '-' && *word && strncmp(a->opts[i].name, word, strlen(word)) == 0) {
            size_t l = strlen(list);
            snprintf(list + l, sizeof list - l, "%s--%s", prefixed ? ", " : "", a->opts[i].name);
            prefixed++;
        }
    }
    const char *near = *word ? cli_nearest(word, names, n) : NULL;
    if (prefixed > 1) cli_usage_error(a->cmd, "option '%s' is ambiguous: %s", text, list);
    else if (near && !strcmp(near, word)) cli_usage_error(a->cmd, "unknown option '%s' — did you mean '--%s' (two dashes)?", text, near);
    else if (near) cli_usage_error(a->cmd, "unknown option '%s' — did you mean '--%s'?", text, near);
    else cli_usage_error(a->cmd, "unknown option '%s'", text);
}

int cli_args_next(cli_args *a) {
    for (;;) {
        int c = getopt_long(a->argc, a->argv, a->so, a->lo, NULL);
        a->value = optarg;
        if (c == -1) {
            /* after "--": the rest is positional */
            for (int i = optind; i < a->argc; i++) a->pos[a->npos++] = a->argv[i];
            a->pos[a->npos] = NULL;
            return CLI_ARGS_END;
        }
        if (c == 1) { /* a positional argument, in its place */
            a->pos[a->npos++] = optarg;
            continue;
        }
        if (c >= 256) return c - 256;
        if (c == ':' || c == '?') {
            /* the text of the offending argument: for a long option argv[optind - 1]; for a
             * short one in a cluster, optopt */
            const char *text = optind >= 1 && optind - 1 < a->argc ? a->argv[optind - 1] : "";
            if (optopt > 0 && optopt < 256) {
                char sh[8];
                snprintf(sh, sizeof sh, "-%c", optopt);
                if (c == ':') cli_usage_error(a->cmd, "option '%s' needs a value", sh);
                else unknown(a, sh);
            } else if (optopt >= 256 && optopt < 256 + a->nopts) {
                char nm[80];
                shown(&a->opts[optopt - 256], nm, sizeof nm);
                if (c == ':') cli_usage_error(a->cmd, "option '%s' needs a value", nm);
                else cli_usage_error(a->cmd, "option '%s' takes no value ('%s')", nm, text);
            } else
                unknown(a, text);
            return CLI_ARGS_ERROR;
        }
        for (int i = 0; i < a->nopts; i++)
            if (a->opts[i].letter == c) return i;
        cli_usage_error(a->cmd, "unexpected option character '%c'", c);
        return CLI_ARGS_ERROR;
    }
}
