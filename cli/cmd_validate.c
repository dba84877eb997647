/* cls validate: errors and warnings of IES and EULUMDAT files, with codes and lines; one or many
 * in a call. */
#include "cli.h"

#include <errno.h>
#include <unistd.h>

#include <string.h>

static const char *phot_name(cls_phot_type t) { return t == CLS_PHOT_A ? "A" : t == CLS_PHOT_B ? "B" : "C"; }

/* One file: its diagnostics on stdout. Returns 0 (no errors), else the exit status (1 errors
 * or not a photometric file, 3 internal). */
static int validate_one(const char *in, int json) {
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_diags d = {0, 0, NULL};
    int is_ldt = 0;
    cls_farfield *ff = NULL;
    cls_status st;
    if (!cls_is_farfield_file(in, &is_ldt)) {
        int fd = cls_open_input(in);
        st = fd >= 0 ? cls_error(ctx, CLS_ERR_INPUT, in, 0, "not an IES or EULUMDAT file — expected a .ies or .ldt name or an IESNA first line")
                     : cls_error(ctx, CLS_ERR_IO, in, 0, "cannot open the file: %s", cls_input_error(errno));
        if (fd >= 0) close(fd);
        int rc = cli_fail(ctx, st);
        if (json) { /* a line for this input too, so that a reader of the lines misses none */
            json_object *o = json_object_new_object();
            json_object_object_add(o, "file", json_object_new_string(in));
            json_object_object_add(o, "ok", json_object_new_boolean(0));
            json_object_object_add(o, "error", json_object_new_string(cls_ctx_message(ctx)));
            json_object_object_add(o, "exit_status", json_object_new_int(rc));
            cli_print_json(o);
        }
        cls_ctx_free(ctx);
        return rc;
    }
    st = is_ldt ? cls_ldt_read(&ff, ctx, in, &d) : cls_ies_read(&ff, ctx, in, &d);
    if (!st) cls_farfield_check(ff, &d);
    if (st && cls_diags_errors(&d) == 0)
        cls_diags_add(&d, CLS_DIAG_ERROR, is_ldt ? "ldt.unreadable" : "ies.unreadable", 0, NULL, "%s", cls_ctx_message(ctx));
    size_t nerr = cls_diags_errors(&d), nwarn = d.n - nerr;
    if (json) {
        json_object *o = json_object_new_object();
        json_object_object_add(o, "file", json_object_new_string(in));
        json_object_object_add(o, "format", json_object_new_string(is_ldt ? "ldt" : "ies"));
        if (ff) {
            json_object_object_add(o, "version", json_object_new_string(ff->version ? ff->version : ""));
            json_object_object_add(o, "photometric_type", json_object_new_string(phot_name(ff->type)));
        }
        json_object_object_add(o, "ok", json_object_new_boolean(nerr == 0));
        json_object_object_add(o, "errors", json_object_new_int((int)nerr));
        json_object_object_add(o, "warnings", json_object_new_int((int)nwarn));
        json_object *a = json_object_new_array();
        for (size_t i = 0; i < d.n; i++) {
            const cls_diag *g = &d.items[i];
            json_object *q = json_object_new_object();
            json_object_object_add(q, "severity", json_object_new_string(g->severity == CLS_DIAG_ERROR ? "error" : "warning"));
            json_object_object_add(q, "code", json_object_new_string(g->code));
            json_object_object_add(q, "line", g->line > 0 ? json_object_new_int64(g->line) : NULL);
            json_object_object_add(q, "message", json_object_new_string(g->message ? g->message : ""));
            json_object_object_add(q, "hint", g->hint ? json_object_new_string(g->hint) : NULL);
            json_object_array_add(a, q);
        }
        json_object_object_add(o, "diagnostics", a);
        cli_print_json(o);
    } else {
        for (size_t i = 0; i < d.n; i++) {
            const cls_diag *g = &d.items[i];
            if (g->line > 0) printf("%s:%ld: ", in, g->line); else printf("%s: ", in);
            printf("%s [%s]: %s", g->severity == CLS_DIAG_ERROR ? "error" : "warning", g->code, g->message ? g->message : "");
            if (g->hint) printf(" — %s", g->hint);
            printf("\n");
        }
        printf("%s: %zu error%s, %zu warning%s\n", in, nerr, nerr == 1 ? "" : "s", nwarn, nwarn == 1 ? "" : "s");
    }
    cls_diags_clear(&d);
    cls_farfield_free(ff);
    cls_ctx_free(ctx);
    return nerr ? 1 : 0;
}


int cmd_validate(int argc, char **argv) {
    static const char *const exts[] = {".ies", ".ldt", NULL};
    enum { O_HELP, O_JSON };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0}, [O_JSON] = {"json", 0, 0}, {NULL, 0, 0}};
    cli_inputs in = {0};
    int json = 0;
    cli_args a;
    int rc = cli_args_init(&a, "validate", opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&a)) != CLI_ARGS_END;) {
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_JSON) json = 1;
        else if (o == O_HELP) {
            printf("usage: cls validate FILE|FOLDER... [--json]\n\n"
                   "Checks IES LM-63 and EULUMDAT files: every error and warning with a stable code,\n"
                   "the line and a hint (docs/VALIDATE.md lists the codes). A FOLDER stands for its\n"
                   ".ies and .ldt files, to any depth, in path order. Exit status 1 when any file has\n"
                   "errors, 0 otherwise (warnings alone pass); every file is checked either way.\n"
                   "  --json  one line a file: {file, format, ok, errors, warnings, diagnostics:\n"
                   "          [{severity, code, line, message, hint}]}\n");
            cli_args_free(&a);
            return 0;
        }
    }
    for (int i = 0; rc == 0 && i < a.npos; i++)
        if (cli_inputs_add(&in, "validate", a.pos[i], exts)) rc = 2;
    cli_args_free(&a);
    if (!rc && in.n == 0) rc = cli_usage_error("validate", "needs a FILE");
    if (rc) {
        cli_inputs_free(&in);
        return rc;
    }
    size_t bad = 0;
    for (size_t i = 0; i < in.n; i++) {
        fflush(stdout);
        int r = validate_one(in.path[i], json);
        if (r) bad++;
        if (r > rc) rc = r;
    }
    if (!json && in.n > 1) printf("%zu files: %zu with errors, %zu without\n", in.n, bad, in.n - bad);
    fflush(stdout);
    cli_inputs_free(&in);
    return rc;
}
