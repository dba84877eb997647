/* The two-plane light field: geometry of the six slabs, allocation, provenance. The
 * queries (lookup, illuminance, intensity, etendue, flux) are in lf_query.c. */
#include "cls_core.h"

#include <stdlib.h>
#include <string.h>

static void slab_geometry(cls_slab *sl, int face, cls_box b, double h, const double tan4[4]) {
    int axis = face / 2, sign = (face % 2) ? -1 : 1;
    int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    sl->axis = axis;
    sl->sign = sign;
    sl->w = sign > 0 ? cls_v3_get(b.max, axis) : cls_v3_get(b.min, axis);
    sl->h = h;
    sl->u0 = cls_v3_get(b.min, a1);
    sl->u1 = cls_v3_get(b.max, a1);
    sl->v0 = cls_v3_get(b.min, a2);
    sl->v1 = cls_v3_get(b.max, a2);
    sl->s0 = sl->u0 + h * tan4[0];
    sl->s1 = sl->u1 + h * tan4[1];
    sl->t0 = sl->v0 + h * tan4[2];
    sl->t1 = sl->v1 + h * tan4[3];
}

size_t cls_lf_slab_cells(const cls_lightfield *lf) {
    return (size_t)lf->nu * (size_t)lf->nv * (size_t)lf->ns * (size_t)lf->nt;
}

cls_status cls_lf_create(cls_lightfield **out, cls_ctx *ctx, const cls_lf_params *p) {
    if (!out || !p) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_lf_create: NULL argument");
    *out = NULL;
    if (p->nu < 1 || p->nv < 1 || p->ns < 2 || p->nt < 2)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0,
                         "light-field resolution %d,%d,%d,%d is invalid — nu,nv >= 1 and ns,nt >= 2",
                         p->nu, p->nv, p->ns, p->nt);
    size_t cells = 1;
    if (!cls_size_mul(&cells, (size_t)p->nu, (size_t)p->nv) || !cls_size_mul(&cells, cells, (size_t)p->ns) ||
        !cls_size_mul(&cells, cells, (size_t)p->nt) || cells > cls_ctx_limits(ctx)->max_grid_cells)
        return cls_error(ctx, CLS_ERR_LIMIT, NULL, 0,
                         "light-field resolution %d,%d,%d,%d exceeds the limit of %zu cells per slab",
                         p->nu, p->nv, p->ns, p->nt, cls_ctx_limits(ctx)->max_grid_cells);
    cls_box b = p->box;
    for (int a = 0; a < 3; a++) {
        double mn = cls_v3_get(b.min, a), mx = cls_v3_get(b.max, a);
        if (!(isfinite(mn) && isfinite(mx) && mx > mn))
            return cls_error(ctx, CLS_ERR_USAGE, NULL, 0,
                             "light-field box is empty or not finite along axis %c", "xyz"[a]);
    }
    double h = p->h > 0 ? p->h : CLS_LF_H_BOXES * cls_box_size(b);
    if (!isfinite(h)) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "st-plane distance h is not finite");
    cls_lightfield *lf = calloc(1, sizeof *lf);
    if (!lf) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for a light field");
    lf->nu = p->nu; lf->nv = p->nv; lf->ns = p->ns; lf->nt = p->nt;
    lf->box = b;
    lf->quantity = p->quantity;
    lf->coverage = 1.0;
    for (int k = 0; k < CLS_SLABS; k++) {
        const double *t = p->st_tan[k];
        double def[4] = {-2.5, 2.5, -2.5, 2.5};
        int zero = t[0] == 0 && t[1] == 0 && t[2] == 0 && t[3] == 0;
        slab_geometry(&lf->slab[k], k, b, h, zero ? def : t);
        if (!(lf->slab[k].s1 > lf->slab[k].s0 && lf->slab[k].t1 > lf->slab[k].t0)) {
            cls_lf_free(lf);
            return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "st window of slab %s is empty", cls_face_name(k));
        }
        if (p->geometry_only) continue;
        lf->L[k] = calloc(cells, sizeof(float));
        if (p->with_stats) {
            lf->weight[k] = calloc(cells, sizeof(float));
            lf->sigma[k] = calloc(cells, sizeof(float));
        }
        if (!p->small_pages) {
            cls_mem_hint_huge(lf->L[k], cells * sizeof(float));
            cls_mem_hint_huge(lf->weight[k], cells * sizeof(float));
            cls_mem_hint_huge(lf->sigma[k], cells * sizeof(float));
        }
        if (!lf->L[k] || (p->with_stats && (!lf->weight[k] || !lf->sigma[k]))) {
            cls_lf_free(lf);
            return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0,
                             "out of memory for a light field of %zu cells per slab", cells);
        }
    }
    *out = lf;
    return CLS_OK;
}

void cls_lf_free(cls_lightfield *lf) {
    if (!lf) return;
    for (int k = 0; k < CLS_SLABS; k++) {
        free(lf->L[k]);
        free(lf->weight[k]);
        free(lf->sigma[k]);
    }
    free(lf->source_name);
    free(lf->source_sha256);
    free(lf->tool_version);
    free(lf->command_line);
    free(lf->validation);
    free(lf);
}

cls_status cls_lf_set_text(cls_lightfield *lf, cls_ctx *ctx, const char *which, const char *value) {
    char **slot = NULL;
    if (!lf || !which) return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_lf_set_text: NULL argument");
    if (strcmp(which, "source_name") == 0) slot = &lf->source_name;
    else if (strcmp(which, "source_sha256") == 0) slot = &lf->source_sha256;
    else if (strcmp(which, "tool_version") == 0) slot = &lf->tool_version;
    else if (strcmp(which, "command_line") == 0) slot = &lf->command_line;
    else if (strcmp(which, "validation") == 0) slot = &lf->validation;
    else return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_lf_set_text: unknown field '%s'", which);
    char *copy = NULL;
    if (value) {
        copy = strdup(value);
        if (!copy) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory");
    }
    free(*slot);
    *slot = copy;
    return CLS_OK;
}
