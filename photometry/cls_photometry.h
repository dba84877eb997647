/* cls_photometry.h — the photometry module of libcls: IES LM-63 and EULUMDAT files, read
 * (every dialect, with structured diagnostics for `cls validate`), checked and written. The
 * far-field table they fill and the evaluation of it (cls_farfield, its flux, intensity and
 * sampling) are core's (cls_farfield.h); plots of it are export's. docs/PHOTOMETRY.md,
 * docs/VALIDATE.md, docs/PHOTOMETRIC_EXPORT.md. */
#ifndef CLS_PHOTOMETRY_H
#define CLS_PHOTOMETRY_H

#include "cls_core.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---------------------------------------------------------------- reading and checking */

/* Structured diagnostics for `cls validate`: a stable code ("ies.premature_eof",
 * "ldt.flux_mismatch", ... listed in docs/VALIDATE.md), the 1-based line (0 when none),
 * the message and a hint. */
typedef enum cls_diag_severity { CLS_DIAG_WARNING = 0, CLS_DIAG_ERROR = 1 } cls_diag_severity;
typedef struct cls_diag {
    cls_diag_severity severity;
    char code[40];
    long line;
    char *message; /* owned */
    char *hint;    /* owned, may be NULL */
} cls_diag;
typedef struct cls_diags { size_t n, cap; cls_diag *items; } cls_diags;
/* Appends a diagnostic (copies the strings). */
void cls_diags_add(cls_diags *d, cls_diag_severity sev, const char *code, long line,
                   const char *hint, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 6, 7)))
#endif
    ;
void cls_diags_clear(cls_diags *d); /* frees the items; the struct can be reused */
size_t cls_diags_errors(const cls_diags *d);

/* Reads an IES LM-63 file of any dialect (1986 free text, IESNA91, LM-63-1995, -2002,
 * -2019; types A, B, C; TILT NONE, INCLUDE, <file>; docs/PHOTOMETRY.md). Units become
 * metres. On success *out owns the table. Warnings and the error that stopped the reader go
 * to `diags` when given; an error is also the context's message "path:line: what — hint". */
cls_status cls_ies_read(cls_farfield **out, cls_ctx *ctx, const char *path, cls_diags *diags);
/* Reads a EULUMDAT file (all symmetry types, several lamp sets, decimal commas). */
cls_status cls_ldt_read(cls_farfield **out, cls_ctx *ctx, const char *path, cls_diags *diags);
/* Checks of a table that was read (stated versus integrated flux, a type-C table whose first
 * vertical angle suggests type B, zero luminous dimensions, ...), appended to diags. */
void cls_farfield_check(const cls_farfield *ff, cls_diags *diags);


/* ---------------------------------------------------------------- writing */

/* IES LM-63-2019 (all required keywords; [TEST] [TESTLAB] [ISSUEDATE] [MANUFAC] taken from
 * the table's keywords or filled with stated defaults) and EULUMDAT writers of a far-field
 * table; IES <-> EULUMDAT conversion goes through cls_farfield. */
cls_status cls_export_ies(cls_ctx *ctx, const char *path, const cls_farfield *ff);
cls_status cls_export_ldt(cls_ctx *ctx, const char *path, const cls_farfield *ff);

#ifdef __cplusplus
}
#endif
#endif
