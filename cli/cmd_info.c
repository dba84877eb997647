/* cls info: what files hold (TM-25 ray files, canned light sources, IES and EULUMDAT), one or
 * many in a call. */
#include "cli.h"

#include <math.h>
#include <string.h>

static json_object *str_or_null(const char *s) { return s ? json_object_new_string(s) : NULL; }

/* "  label  X lm, Y W", leaving out a quantity the file does not carry (NaN) */
static void print_flux_pair(const char *label, double lm, double w) {
    if (isfinite(lm) && isfinite(w)) printf("  %s  %.6g lm, %.6g W\n", label, lm, w);
    else if (isfinite(lm)) printf("  %s  %.6g lm (no radiant flux in the file)\n", label, lm);
    else if (isfinite(w)) printf("  %s  %.6g W (no luminous flux in the file)\n", label, w);
    else printf("  %s  none stated\n", label);
}

static int info_tm25(cls_ctx *ctx, cls_source *s, int json) {
    const cls_tm25_header *h = cls_tm25_get_header(s->tm25);
    cls_tm25_summary sum;
    cls_status st = cls_tm25_rewind(s->tm25);
    if (!st) st = cls_tm25_scan(s->tm25, &sum);
    if (st) return cli_fail(ctx, st);
    cli_print_warnings(ctx);
    static const char *const text_keys[CLS_TM25_NTEXT] = {"name", "manufacturer", "model_creator", "rayfile_creator",
                                                         "equipment", "camera", "source_operation", "additional_info",
                                                         "data_reference"};
    static const char *const flag_keys[CLS_TM25_NFLAGS] = {"position", "direction", "radiant_flux", "wavelength",
                                                          "luminous_flux", "stokes", "tristimulus", "spectrum_index"};
    if (json) {
        json_object *o = json_object_new_object();
        json_object_object_add(o, "file", json_object_new_string(s->spec));
        json_object_object_add(o, "format", json_object_new_string("tm25"));
        json_object_object_add(o, "version", json_object_new_int(h->version));
        json_object_object_add(o, "rays", json_object_new_int64((int64_t)sum.rays));
        json_object_object_add(o, "flux_lm", cli_json_num(sum.flux_lm));
        json_object_object_add(o, "flux_W", cli_json_num(sum.flux_W));
        json_object_object_add(o, "header_flux_lm", cli_json_num(h->header_flux_lm));
        json_object_object_add(o, "header_flux_W", cli_json_num(h->header_flux_W));
        json_object_object_add(o, "bbox_min_m", cli_json_vec3(sum.bbox.min));
        json_object_object_add(o, "bbox_max_m", cli_json_vec3(sum.bbox.max));
        json_object_object_add(o, "quantity", json_object_new_string(cls_quantity_name(cls_tm25_quantity(s->tm25))));
        json_object_object_add(o, "creation_method", json_object_new_int(h->creation_method));
        json_object_object_add(o, "date", json_object_new_string(h->date));
        json_object_object_add(o, "start_position", json_object_new_int(h->start_position));
        json_object_object_add(o, "spectrum_type", json_object_new_int(h->spectrum_type));
        json_object *fl = json_object_new_object();
        for (int i = 0; i < CLS_TM25_NFLAGS; i++) json_object_object_add(fl, flag_keys[i], json_object_new_boolean(h->flags[i] != 0));
        json_object_object_add(o, "flags", fl);
        json_object_object_add(o, "record_bytes", json_object_new_int(4 * h->record_floats));
        json_object_object_add(o, "ray_offset_bytes", json_object_new_int64((int64_t)h->ray_offset));
        json_object_object_add(o, "header_end_bytes", json_object_new_int64((int64_t)h->header_end));
        json_object_object_add(o, "file_size_bytes", json_object_new_int64((int64_t)h->file_size));
        json_object *tx = json_object_new_object();
        for (int i = 0; i < CLS_TM25_NTEXT; i++) json_object_object_add(tx, text_keys[i], str_or_null(h->text[i]));
        json_object_object_add(o, "text", tx);
        json_object *w = json_object_new_array();
        for (size_t i = 0; i < cls_ctx_warning_count(ctx); i++) json_object_array_add(w, json_object_new_string(cls_ctx_warning(ctx, i)));
        json_object_object_add(o, "warnings", w);
        cli_print_json(o);
    } else {
        printf("TM-25 ray file, version %d, %s\n", h->version, h->creation_method ? "measurement" : "simulation");
        printf("  rays           %llu (%d bytes each, block at byte %llu of %llu)\n", (unsigned long long)sum.rays,
               4 * h->record_floats, (unsigned long long)h->ray_offset, (unsigned long long)h->file_size);
        print_flux_pair("flux (rays)  ", sum.flux_lm, sum.flux_W);
        print_flux_pair("flux (header)", h->header_flux_lm, h->header_flux_W);
        printf("  start points   [%.6g, %.6g, %.6g] .. [%.6g, %.6g, %.6g] m\n", sum.bbox.min.x, sum.bbox.min.y,
               sum.bbox.min.z, sum.bbox.max.x, sum.bbox.max.y, sum.bbox.max.z);
        for (int i = 0; i < CLS_TM25_NTEXT; i++)
            if (h->text[i] && *h->text[i]) printf("  %-14s %s\n", text_keys[i], h->text[i]);
    }
    return 0;
}

static int info_cls(cls_ctx *ctx, cls_source *s, int json) {
    cls_lightfield *lf = s->lf;
    cls_etendue *et;
    cls_status st = cls_lf_etendue_table(&et, ctx, lf);
    if (st) return cli_fail(ctx, st);
    double flux = cls_lf_flux(lf, et);
    if (json) {
        json_object *o = json_object_new_object();
        json_object_object_add(o, "file", json_object_new_string(s->spec));
        json_object_object_add(o, "format", json_object_new_string("cls"));
        json_object *res = json_object_new_array();
        json_object_array_add(res, json_object_new_int(lf->nu));
        json_object_array_add(res, json_object_new_int(lf->nv));
        json_object_array_add(res, json_object_new_int(lf->ns));
        json_object_array_add(res, json_object_new_int(lf->nt));
        json_object_object_add(o, "res", res);
        json_object_object_add(o, "slabs", json_object_new_int(CLS_SLABS));
        json_object_object_add(o, "box_min_m", cli_json_vec3(lf->box.min));
        json_object_object_add(o, "box_max_m", cli_json_vec3(lf->box.max));
        json_object_object_add(o, "quantity", json_object_new_string(cls_quantity_name(lf->quantity)));
        const char *fu = cls_quantity_flux_unit(lf->quantity);
        cli_json_add_unit(o, "flux", fu, lf->flux);
        cli_json_add_unit(o, "flux_reconstructed", fu, flux);
        json_object_object_add(o, "coverage", cli_json_num(lf->coverage));
        json_object *sl = json_object_new_array();
        for (int k = 0; k < CLS_SLABS; k++) {
            const cls_slab *b = &lf->slab[k];
            json_object *q = json_object_new_object();
            json_object_object_add(q, "face", json_object_new_string(cls_face_name(k)));
            json_object_object_add(q, "h_m", cli_json_num(b->h));
            json_object *w = json_object_new_array();
            json_object_array_add(w, cli_json_num(b->s0)); json_object_array_add(w, cli_json_num(b->s1));
            json_object_array_add(w, cli_json_num(b->t0)); json_object_array_add(w, cli_json_num(b->t1));
            json_object_object_add(q, "st_window_m", w);
            cli_json_add_unit(q, "flux", fu, cls_lf_slab_flux(lf, et, k));
            json_object_array_add(sl, q);
        }
        json_object_object_add(o, "slab_info", sl);
        json_object_object_add(o, "source_name", str_or_null(lf->source_name));
        json_object_object_add(o, "source_sha256", str_or_null(lf->source_sha256));
        json_object_object_add(o, "tool_version", str_or_null(lf->tool_version));
        json_object_object_add(o, "command_line", str_or_null(lf->command_line));
        if (lf->n_checks > 0) {
            json_object *va = json_object_new_object();
            json_object_object_add(va, "method", str_or_null(lf->validation));
            json_object_object_add(va, "planes", cli_checks_json(lf->checks, lf->n_checks));
            json_object_object_add(o, "validation", va);
        }
        cli_print_json(o);
    } else {
        printf("canned light source (%s), grid %d,%d,%d,%d on six slabs\n", cls_quantity_name(lf->quantity), lf->nu,
               lf->nv, lf->ns, lf->nt);
        printf("  box       [%.6g, %.6g, %.6g] .. [%.6g, %.6g, %.6g] m\n", lf->box.min.x, lf->box.min.y, lf->box.min.z,
               lf->box.max.x, lf->box.max.y, lf->box.max.z);
        printf("  flux      %.6g %s (stored), %.6g reconstructed; coverage %.4f %%\n", lf->flux,
               cls_quantity_flux_unit(lf->quantity), flux, 100 * lf->coverage);
        if (lf->source_name) printf("  source    %s (sha256 %s)\n", lf->source_name, lf->source_sha256 ? lf->source_sha256 : "?");
        if (lf->command_line) printf("  made by   %s\n", lf->command_line);
        cli_print_checks(lf->checks, lf->n_checks);
    }
    cls_etendue_free(et);
    return 0;
}

/* An IES keyword's value, or NULL. */
static const char *keyword(const cls_farfield *ff, const char *key) {
    for (int i = 0; i < ff->nkeywords; i++)
        if (ff->keywords[i].key && !strcmp(ff->keywords[i].key, key) && ff->keywords[i].value && *ff->keywords[i].value)
            return ff->keywords[i].value;
    return NULL;
}

/* The lines a datasheet reads first: who made it, what lamp, power and efficacy, tilt, and the
 * luminous opening in words (LM-63: a negative width is a round opening of that diameter;
 * EULUMDAT: width 0 is round with the length as diameter). Nothing is printed that the file
 * does not state. */
static void print_datasheet(const cls_farfield *ff, double flux_lm) {
    int ldt = ff->format && !strcmp(ff->format, "ldt");
    const char *maker = ldt ? ff->ldt_text[0] : keyword(ff, "MANUFAC");
    const char *name = ldt ? ff->ldt_text[2] : keyword(ff, "LUMINAIRE");
    const char *cat = ldt ? ff->ldt_text[3] : keyword(ff, "LUMCAT");
    const char *lamp = keyword(ff, "LAMP");
    if (!lamp && ff->nlampsets > 0 && ff->lampsets[0].type && *ff->lampsets[0].type) lamp = ff->lampsets[0].type;
    if (maker && *maker) printf("  manufacturer   %s\n", maker);
    if ((name && *name) || (cat && *cat))
        printf("  luminaire      %s%s%s%s\n", name && *name ? name : "", name && *name && cat && *cat ? " (" : "",
               cat && *cat ? cat : "", name && *name && cat && *cat ? ")" : "");
    if (lamp) printf("  lamp           %s\n", lamp);
    if (isfinite(ff->input_watts) && ff->input_watts > 0)
        printf("  input power    %.4g W, efficacy %.4g lm/W (table flux / power)\n", ff->input_watts, flux_lm / ff->input_watts);
    if (!ldt) {
        if (ff->tilt_kind == 1) printf("  tilt           INCLUDE (%d angles in the file)\n", ff->ntilt);
        else if (ff->tilt_kind == 2) printf("  tilt           from %s (%d angles)\n", ff->tilt_file ? ff->tilt_file : "a file", ff->ntilt);
        else printf("  tilt           NONE\n");
    }
    double w = ff->width_m, l = ff->length_m, h = ff->height_m;
    if (!isfinite(w) || !isfinite(l)) printf("  opening        not stated\n");
    else if (w < 0 || l < 0 || (ldt && w == 0 && l > 0)) {
        double d = fmax(fabs(w), fabs(l));
        printf("  opening        round, diameter %.4g mm", d * 1000);
        if (isfinite(h) && h != 0) printf(", height %.4g mm", fabs(h) * 1000);
        printf("\n");
    } else if (w == 0 && l == 0) printf("  opening        a point (no luminous dimensions stated)\n");
    else {
        printf("  opening        rectangular, %.4g mm wide x %.4g mm long", w * 1000, l * 1000);
        if (isfinite(h) && h != 0) printf(", %.4g mm high", fabs(h) * 1000);
        printf("\n");
    }
}

/* A UGR value as a datasheet table holds it: two decimals in JSON (null where none). */
static json_object *ugr_num(double v) {
    if (!isfinite(v)) return NULL;
    char b[32];
    snprintf(b, sizeof b, "%.2f", v);
    return json_object_new_double_s(v, b);
}

static json_object *ugr_rows(const double (*t)[CLS_UGR_REFLECTANCES]) {
    json_object *a = json_object_new_array();
    for (int r = 0; r < CLS_UGR_ROOMS; r++) {
        json_object *row = json_object_new_array();
        for (int k = 0; k < CLS_UGR_REFLECTANCES; k++) json_object_array_add(row, ugr_num(t[r][k]));
        json_object_array_add(a, row);
    }
    return a;
}

/* `ugr_table` of `cls info --json` (docs/PHOTOMETRY.md, "UGR tables"). */
static json_object *ugr_json(const cls_ugr_table *u) {
    json_object *o = json_object_new_object();
    json_object_object_add(o, "method", json_object_new_string("CIE 117 tabular method, CIE 190:2010"));
    json_object_object_add(o, "spacing_h", cli_json_num(u->spacing_h));
    json_object_object_add(o, "flux_lm", cli_json_num(u->flux_lm));
    json_object_object_add(o, "correction", ugr_num(u->correction));
    json_object *rooms = json_object_new_array(), *refl = json_object_new_array();
    for (int r = 0; r < CLS_UGR_ROOMS; r++) {
        json_object *xy = json_object_new_array();
        json_object_array_add(xy, json_object_new_int((int)u->rooms[r][0]));
        json_object_array_add(xy, json_object_new_int((int)u->rooms[r][1]));
        json_object_array_add(rooms, xy);
    }
    for (int k = 0; k < CLS_UGR_REFLECTANCES; k++) {
        json_object *t = json_object_new_array();
        for (int i = 0; i < 3; i++) json_object_array_add(t, cli_json_num(u->reflectances[k][i]));
        json_object_array_add(refl, t);
    }
    json_object_object_add(o, "rooms", rooms);
    json_object_object_add(o, "reflectances", refl);
    json_object_object_add(o, "crosswise", ugr_rows(u->crosswise));
    json_object_object_add(o, "endwise", ugr_rows(u->endwise));
    json_object_object_add(o, "crosswise_1000lm", ugr_rows(u->crosswise_1000));
    json_object_object_add(o, "endwise_1000lm", ugr_rows(u->endwise_1000));
    return o;
}

/* The table as datasheets print it: reflectances above, rooms down the side, crosswise then
 * endwise. */
static void print_ugr(const cls_ugr_table *u) {
    printf("  UGR table      CIE 117 tabular method (CIE 190), spacing %.4g H; for %.6g lm (the 1000 lm values %+.1f)\n",
           u->spacing_h, u->flux_lm, u->correction);
    static const char *const names[3] = {"ceiling", "walls", "floor"};
    for (int i = 0; i < 3; i++) {
        printf("    %-9s", names[i]);
        for (int v = 0; v < 2; v++) {
            for (int k = 0; k < CLS_UGR_REFLECTANCES; k++) printf(" %5.2f", u->reflectances[k][i]);
            printf(v ? "\n" : "  |");
        }
    }
    printf("    %-9s %-29s  | %s\n", "X x Y", "viewed crosswise", "viewed endwise");
    for (int r = 0; r < CLS_UGR_ROOMS; r++) {
        char room[64];
        snprintf(room, sizeof room, "%gH x %gH", u->rooms[r][0], u->rooms[r][1]);
        printf("    %-9s", room);
        for (int v = 0; v < 2; v++) {
            const double(*t)[CLS_UGR_REFLECTANCES] = v ? u->endwise : u->crosswise;
            for (int k = 0; k < CLS_UGR_REFLECTANCES; k++) {
                if (isfinite(t[r][k])) printf(" %5.1f", t[r][k]);
                else printf("     -");
            }
            printf(v ? "\n" : "  |");
        }
    }
}

static int info_farfield(cls_ctx *ctx, cls_source *s, int json) {
    const cls_farfield *ff = s->ff;
    cls_farfield_summary sm;
    cls_farfield_summarize(ff, &sm);
    cli_print_warnings(ctx);
    /* the UGR table, or why there is none: its failure is not the command's, so it runs in a
     * context of its own (clearing this one would drop the file's warnings) */
    cls_ugr_table ugr;
    char ugr_why[512] = "";
    cls_ctx *uctx = NULL;
    if (cls_ctx_create(&uctx) != CLS_OK) snprintf(ugr_why, sizeof ugr_why, "no UGR table: out of memory");
    else {
        if (cls_ugr_table_compute(uctx, ff, 0.25, &ugr) != CLS_OK) snprintf(ugr_why, sizeof ugr_why, "%s", cls_ctx_message(uctx));
        cls_ctx_free(uctx);
    }
    const char *pt = ff->type == CLS_PHOT_A ? "A" : ff->type == CLS_PHOT_B ? "B" : "C";
    static const char *const csyms[] = {"none (0-360)", "rotational", "C0-C180 plane", "C90-C270 plane", "both planes"};
    /* types A and B: lateral symmetry when H is stored from 0 (docs/PHOTOMETRY.md) */
    const char *sym = ff->type != CLS_PHOT_C ? (ff->nh >= 1 && ff->h_deg[0] >= 0 ? "lateral (H 0..90 mirrored)" : "none")
                                             : csyms[ff->symmetry];
    if (json) {
        json_object *o = json_object_new_object();
        json_object_object_add(o, "file", json_object_new_string(s->spec));
        json_object_object_add(o, "format", json_object_new_string(ff->format ? ff->format : ""));
        json_object_object_add(o, "version", json_object_new_string(ff->version ? ff->version : ""));
        json_object_object_add(o, "photometric_type", json_object_new_string(pt));
        json_object_object_add(o, "symmetry", json_object_new_string(sym));
        json_object_object_add(o, "horizontal_angles", json_object_new_int(ff->nh));
        json_object_object_add(o, "vertical_angles", json_object_new_int(ff->nv));
        json_object_object_add(o, "flux_lm", cli_json_num(sm.flux_lm));
        json_object_object_add(o, "lamp_flux_lm", cli_json_num(ff->absolute ? NAN : sm.lamp_flux_lm));
        json_object_object_add(o, "lor", cli_json_num(sm.lor));
        json_object_object_add(o, "lor_integrated", cli_json_num(sm.lor_integrated));
        json_object_object_add(o, "max_cd", cli_json_num(sm.max_cd));
        json_object_object_add(o, "beam_angle_ies_deg", cli_json_num(sm.beam_angle_ies_deg));
        json_object_object_add(o, "field_angle_ies_deg", cli_json_num(sm.field_angle_ies_deg));
        json_object_object_add(o, "beam_angle_cie_deg", cli_json_num(sm.beam_angle_cie_deg));
        json_object_object_add(o, "downward_fraction", cli_json_num(sm.downward_fraction));
        json_object *z = json_object_new_array();
        for (int i = 0; i < 18; i++) json_object_array_add(z, cli_json_num(sm.zonal_lm[i]));
        json_object_object_add(o, "zonal_lm", z);
        json_object *dims = json_object_new_object();
        json_object_object_add(dims, "width_m", cli_json_num(ff->width_m));
        json_object_object_add(dims, "length_m", cli_json_num(ff->length_m));
        json_object_object_add(dims, "height_m", cli_json_num(ff->height_m));
        json_object_object_add(o, "luminous_dimensions", dims);
        json_object_object_add(o, "candela_multiplier", cli_json_num(ff->multiplier));
        json_object_object_add(o, "lamp_sets", json_object_new_int(ff->nlampsets));
        json_object_object_add(o, "ugr_table", ugr_why[0] ? NULL : ugr_json(&ugr));
        if (ugr_why[0]) json_object_object_add(o, "ugr_table_note", json_object_new_string(ugr_why));
        json_object *w = json_object_new_array();
        for (size_t i = 0; i < cls_ctx_warning_count(ctx); i++) json_object_array_add(w, json_object_new_string(cls_ctx_warning(ctx, i)));
        json_object_object_add(o, "warnings", w);
        cli_print_json(o);
    } else {
        printf("%s file (%s), photometric type %s, %d x %d angles, symmetry %s\n", ff->format, ff->version, pt, ff->nh,
               ff->nv, sym);
        printf("  flux (table)   %.6g lm\n", sm.flux_lm);
        if (!ff->absolute) printf("  lamp flux      %.6g lm, LOR %.4g %% (table: %.4g %%)\n", sm.lamp_flux_lm, 100 * sm.lor,
                                  100 * sm.lor_integrated);
        else printf("  absolute photometry (no rated lamp flux)\n");
        printf("  max            %.6g cd\n", sm.max_cd);
        printf("  beam / field   %.4g / %.4g deg (IES, 50 %% / 10 %% of max), %.4g deg (CIE, 50 %% of centre)\n",
               sm.beam_angle_ies_deg, sm.field_angle_ies_deg, sm.beam_angle_cie_deg);
        print_datasheet(ff, sm.flux_lm);
        const char *why = strstr(ugr_why, "no UGR table");
        if (ugr_why[0]) printf("  UGR table      none: %s\n", why ? why + strlen("no UGR table: ") : ugr_why);
        else print_ugr(&ugr);
    }
    return 0;
}

/* One input: its summary on stdout; on failure the message on stderr and, under --json, a
 * line {"file", "error", "exit_status"} so that a reader of the lines misses no input.
 * Returns the exit status. */
static int info_one(const char *in, int json) {
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    cls_source s;
    memset(&s, 0, sizeof s);
    int rc;
    cls_status st = !strncmp(in, "lamp:", 5)
                        ? cls_error(ctx, CLS_ERR_USAGE, in, 0, "info reads files; for lamps use 'cls lamps'")
                        : cls_source_open_unscanned(&s, ctx, in); /* info_tm25 makes the one pass */
    if (st) {
        rc = cli_fail(ctx, st);
        if (json) {
            json_object *o = json_object_new_object();
            json_object_object_add(o, "file", json_object_new_string(in));
            json_object_object_add(o, "error", json_object_new_string(cls_ctx_message(ctx)));
            json_object_object_add(o, "exit_status", json_object_new_int(rc));
            cli_print_json(o);
        }
    }
    else if (s.kind == CLS_SRC_TM25) rc = info_tm25(ctx, &s, json);
    else if (s.kind == CLS_SRC_FARFIELD) rc = info_farfield(ctx, &s, json);
    else rc = info_cls(ctx, &s, json);
    cls_source_close(&s);
    cls_ctx_free(ctx);
    return rc;
}

int cmd_info(int argc, char **argv) {
    static const char *const exts[] = {".ies", ".ldt", ".tm25ray", ".cls.exr", NULL};
    enum { O_HELP, O_JSON };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0}, [O_JSON] = {"json", 0, 0}, {NULL, 0, 0}};
    cli_inputs in = {0};
    int json = 0;
    cli_args a;
    int rc = cli_args_init(&a, "info", opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&a)) != CLI_ARGS_END;) {
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_JSON) json = 1;
        else if (o == O_HELP) {
            printf("usage: cls info FILE|FOLDER... [--json]\n\nHeader, counts, flux and extents of TM-25 ray files, canned\n"
                   "light sources (.cls.exr), and IES / EULUMDAT files. A FOLDER stands for its .ies,\n"
                   ".ldt, .tm25ray and .cls.exr files, to any depth, in path order. Every input is\n"
                   "reported, in order, even after one fails; the exit status is then the worst of\n"
                   "them (1 bad input, 2 usage, 3 internal).\n"
                   "--json prints one object a line, one line an input, each with its \"file\"; an input\n"
                   "that failed gives {file, error, exit_status}. TM-25: format, rays, flux_lm, flux_W,\n"
                   "header_flux_lm, header_flux_W, bbox_min_m, bbox_max_m, file_size_bytes, ...; cls:\n"
                   "format, res, slabs, box_min_m, box_max_m, quantity, flux_lm (flux_W when radiometric),\n"
                   "flux_reconstructed_lm, coverage, ...; IES/LDT: format, version,\n"
                   "photometric_type, flux_lm (integrated), lamp_flux_lm, lor (as stated: EULUMDAT LORL,\n"
                   "else integrated), lor_integrated, max_cd, beam_angle_ies_deg, field_angle_ies_deg,\n"
                   "beam_angle_cie_deg, zonal_lm, luminous_dimensions, ... (docs/CLI.md: units in the keys,\n"
                   "fractions as fractions).\n");
            cli_args_free(&a);
            return 0;
        }
    }
    for (int i = 0; rc == 0 && i < a.npos; i++)
        if (cli_inputs_add(&in, "info", a.pos[i], exts)) rc = 2;
    cli_args_free(&a);
    if (!rc && in.n == 0) rc = cli_usage_error("info", "needs a FILE");
    if (rc) {
        cli_inputs_free(&in);
        return rc;
    }
    for (size_t i = 0; i < in.n; i++) {
        if (!json && in.n > 1) printf("%s%s:\n", i ? "\n" : "", in.path[i]);
        fflush(stdout); /* the lines of each input stay together with its messages on stderr */
        int r = info_one(in.path[i], json);
        if (r > rc) rc = r;
    }
    fflush(stdout);
    cli_inputs_free(&in);
    return rc;
}
