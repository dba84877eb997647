/* cls lamps: the built-in synthetic lamps. */
#include "cli.h"

#include <string.h>

int cmd_lamps(int argc, char **argv) {
    enum { O_HELP, O_JSON };
    static const cli_opt opts[] = {[O_HELP] = {"help", 'h', 0}, [O_JSON] = {"json", 0, 0}, {NULL, 0, 0}};
    int json = 0;
    cli_args a;
    int rc = cli_args_init(&a, "lamps", opts, argc, argv);
    if (rc) return rc;
    for (int o; rc == 0 && (o = cli_args_next(&a)) != CLI_ARGS_END;) {
        if (o == CLI_ARGS_ERROR) rc = 2;
        else if (o == O_JSON) json = 1;
        else if (o == O_HELP) {
            printf("usage: cls lamps [--json]\n\nLists the synthetic lamps with exact light fields: name, box, flux and\n"
                   "parameters. Use them as lamp:NAME wherever a source is expected.\n"
                   "  --json  {\"lamps\": [{name, description, quantity, box_min_m, box_max_m, flux_lm, flux_rel_error,\n"
                   "          illuminance_rel_error, params}]}\n");
            cli_args_free(&a);
            return 0;
        }
    }
    if (!rc && a.npos) rc = cli_usage_error("lamps", "unknown argument '%s'", a.pos[0]);
    cli_args_free(&a);
    if (rc) return rc;
    cls_ctx *ctx;
    if (cli_ctx_create(&ctx)) return 3;
    json_object *arr = json_object_new_array();
    for (size_t i = 0; i < cls_lamp_count(); i++) {
        cls_lamp *l;
        cls_status st = cls_lamp_create(&l, ctx, cls_lamp_name_at(i));
        if (st) { json_object_put(arr); int rc = cli_fail(ctx, st); cls_ctx_free(ctx); return rc; }
        cls_box b = cls_lamp_box(l);
        if (json) {
            json_object *o = json_object_new_object();
            json_object_object_add(o, "name", json_object_new_string(cls_lamp_name(l)));
            json_object_object_add(o, "description", json_object_new_string(cls_lamp_description(l)));
            json_object_object_add(o, "quantity", json_object_new_string(cls_quantity_name(cls_lamp_quantity(l))));
            json_object_object_add(o, "box_min_m", cli_json_vec3(b.min));
            json_object_object_add(o, "box_max_m", cli_json_vec3(b.max));
            cli_json_add_unit(o, "flux", cls_quantity_flux_unit(cls_lamp_quantity(l)), cls_lamp_flux(l));
            json_object_object_add(o, "flux_rel_error", cli_json_num(cls_lamp_flux_rel_error(l)));
            json_object_object_add(o, "illuminance_rel_error", cli_json_num(cls_lamp_illuminance_rel_error(l)));
            json_object *p = json_object_new_object();
            for (size_t k = 0; k < cls_lamp_param_count(l); k++)
                json_object_object_add(p, cls_lamp_param_name(l, k), cli_json_num(cls_lamp_param_value(l, k)));
            json_object_object_add(o, "params", p);
            json_object_array_add(arr, o);
        } else {
            printf("%s — %s\n", cls_lamp_name(l), cls_lamp_description(l));
            printf("  box [%g, %g, %g] .. [%g, %g, %g] m, flux %.6g %s (stated error %.2g %%)\n", b.min.x, b.min.y,
                   b.min.z, b.max.x, b.max.y, b.max.z, cls_lamp_flux(l), cls_quantity_flux_unit(cls_lamp_quantity(l)),
                   100 * cls_lamp_flux_rel_error(l));
            for (size_t k = 0; k < cls_lamp_param_count(l); k++)
                printf("  %-22s %g\n", cls_lamp_param_name(l, k), cls_lamp_param_value(l, k));
        }
        cls_lamp_free(l);
    }
    if (json) {
        json_object *o = json_object_new_object();
        json_object_object_add(o, "lamps", arr);
        cli_print_json(o);
    } else json_object_put(arr);
    cls_ctx_free(ctx);
    return 0;
}
