/* Photometric types A, B and C in the coordinates of LM-63 (issue 12, item 1): the far field
 * of exact lamps tabulated as type A, B and C IES files, written and read back, must give the
 * lamp's flux (<= 0.2 %) and its intensity in 100 random directions (<= 0.5 % of the
 * maximum); a type B file converted to EULUMDAT (type C) must keep the flux (<= 0.2 %) and,
 * for the smooth distributions, give back B's stored values at B's own angles (<= 0.1 % of the
 * maximum; the reflector's sharp beam edge is reported: no resampling keeps a step). Type B is where the error was: its planes of constant V share the
 * horizontal x axis and H is measured within a plane toward that axis, so dOmega =
 * cos H dH dV; integrated as cos V dV dH (type A's element) the same table gave +6.7 % on a
 * real floodlight file. Distributions: the disk (Lambertian, rotationally symmetric), the
 * parabolic reflector (a narrow beam), and the disk's intensity times (1 + 0.4 x + 0.2 y),
 * asymmetric, whose flux is the disk's (the odd terms integrate to zero). All three emit into
 * z > 0 only, which the front-hemisphere A and B tables (H, V in -90..90) cover. */
#include "cls_core.h"
#include "cls_generators.h"
#include "cls_photometry.h"
#include "testutil.h"

typedef struct dist { const cls_lamp *lamp; int tilt; } dist;

static double intensity(const dist *d, cls_vec3 w) {
    double i = cls_lamp_intensity(d->lamp, w);
    return d->tilt ? i * (1 + 0.4 * w.x + 0.2 * w.y) : i;
}

/* The distribution as a table of the given type: C over C 0..355 step 5 and gamma 0..90 step
 * 0.5; A and B over H, V -90..90 step 0.5 (the front hemisphere). */
static cls_farfield *tabulate(const dist *d, cls_phot_type type) {
    cls_farfield *ff = calloc(1, sizeof *ff);
    int tc = type == CLS_PHOT_C;
    ff->format = strdup("ies");
    ff->version = strdup("LM-63-2019");
    ff->type = type;
    ff->symmetry = CLS_SYM_NONE;
    ff->nh = tc ? 72 : 361;
    ff->nv = tc ? 181 : 361;
    ff->h_deg = malloc(sizeof(double) * ff->nh);
    ff->v_deg = malloc(sizeof(double) * ff->nv);
    ff->cd = malloc(sizeof(double) * ff->nh * ff->nv);
    for (int i = 0; i < ff->nh; i++) ff->h_deg[i] = tc ? 5.0 * i : -90 + 0.5 * i;
    for (int j = 0; j < ff->nv; j++) ff->v_deg[j] = tc ? 0.5 * j : -90 + 0.5 * j;
    for (int i = 0; i < ff->nh; i++)
        for (int j = 0; j < ff->nv; j++) {
            double v = intensity(d, cls_hv_to_dir(type, ff->h_deg[i], ff->v_deg[j]));
            ff->cd[(size_t)i * ff->nv + j] = v > 0 ? v : 0;
        }
    ff->multiplier = 1;
    ff->absolute = 1;
    ff->lamp_flux_lm = NAN;
    ff->ballast_factor = 1;
    ff->input_watts = 10;
    ff->width_m = 0.1;
    ff->length_m = 0.1;
    for (int i = 0; i < 4; i++) ff->ldt_area_heights[i] = NAN;
    ff->ldt_dff = ff->ldt_lorl = ff->ldt_conversion = ff->ldt_tilt = ff->ldt_dc = ff->ldt_dg = NAN;
    return ff;
}

static cls_farfield *write_read(cls_ctx *ctx, const cls_farfield *ff, const char *name, int ldt) {
    char path[600];
    snprintf(path, sizeof path, "%s/%s", t_tmpdir(), name);
    cls_status st = ldt ? cls_export_ldt(ctx, path, ff) : cls_export_ies(ctx, path, ff);
    CHECK_MSG(st == CLS_OK, "write %s: %s", name, cls_ctx_message(ctx));
    cls_farfield *back = NULL;
    cls_diags d = {0};
    st = ldt ? cls_ldt_read(&back, ctx, path, &d) : cls_ies_read(&back, ctx, path, &d);
    CHECK_MSG(st == CLS_OK, "read %s: %s", name, cls_ctx_message(ctx));
    cls_diags_clear(&d);
    return back;
}

static uint64_t rng = 88172645463325252ull;
static double urand(void) {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) / 9007199254740992.0;
}

static void test_lamp(cls_ctx *ctx, const char *lamp_name, int tilt, int sharp) {
    cls_lamp *lamp = NULL;
    CHECK(cls_lamp_create(&lamp, ctx, lamp_name) == CLS_OK);
    if (!lamp) return;
    dist d = {lamp, tilt};
    double flux = cls_lamp_flux(lamp), imax = 0;
    for (int k = 0; k < 20000; k++) {
        double g = 0.5 * CLS_PI * k / 20000.0; /* the maximum lies on a great circle through +z */
        for (int q = 0; q < 8; q++) {
            double a = q * CLS_PI / 4;
            double v = intensity(&d, cls_v3(sin(g) * cos(a), sin(g) * sin(a), cos(g)));
            if (v > imax) imax = v;
        }
    }
    static const cls_phot_type types[3] = {CLS_PHOT_A, CLS_PHOT_B, CLS_PHOT_C};
    static const char *const tn[3] = {"A", "B", "C"};
    cls_farfield *tab[3];
    for (int t = 0; t < 3; t++) {
        char name[64];
        snprintf(name, sizeof name, "types_%s%s_%s.ies", lamp_name, tilt ? "_tilted" : "", tn[t]);
        cls_farfield *ff = tabulate(&d, types[t]);
        tab[t] = write_read(ctx, ff, name, 0);
        cls_farfield_free(ff);
        if (!tab[t]) continue;
        CHECK(tab[t]->type == types[t]);
        double f = cls_farfield_flux(tab[t]), worst = 0;
        for (int k = 0; k < 100; k++) {
            double z = 0.02 + 0.98 * urand(), a = 2 * CLS_PI * urand(), r = sqrt(1 - z * z);
            cls_vec3 w = cls_v3(r * cos(a), r * sin(a), z);
            double e = fabs(cls_farfield_intensity(tab[t], w) - intensity(&d, w)) / imax;
            if (e > worst) worst = e;
        }
        printf("%s%s type %s: flux %.6g lm (exact %.6g, %+.4f %%), intensity in 100 directions within %.4f %% of the "
               "maximum %.5g cd\n", lamp_name, tilt ? " x (1 + 0.4x + 0.2y)" : "", tn[t], f, flux,
               100 * (f / flux - 1), 100 * worst, imax);
        CHECK(fabs(f / flux - 1) <= 0.002);
        CHECK(worst <= 0.005);
    }
    /* type B -> EULUMDAT (type C) -> B's own angles */
    if (tab[1]) {
        char name[64];
        snprintf(name, sizeof name, "types_%s%s_B.ldt", lamp_name, tilt ? "_tilted" : "");
        cls_farfield *c = write_read(ctx, tab[1], name, 1);
        if (c) {
            CHECK(c->type == CLS_PHOT_C);
            double worst = 0;
            for (int i = 0; i < tab[1]->nh; i += 3)
                for (int j = 0; j < tab[1]->nv; j += 3) {
                    double h = tab[1]->h_deg[i], v = tab[1]->v_deg[j];
                    if (fabs(h) > 88 || fabs(v) > 88) continue; /* the rim: gamma beyond the C table's 90 */
                    double back = cls_farfield_intensity(c, cls_hv_to_dir(CLS_PHOT_B, h, v));
                    double e = fabs(back - tab[1]->cd[(size_t)i * tab[1]->nv + j]) / imax;
                    if (e > worst) worst = e;
                }
            printf("  B -> EULUMDAT -> B at the stored angles: within %.4f %% of the maximum; flux %+.4f %%%s\n",
                   100 * worst, 100 * (cls_farfield_flux(c) / cls_farfield_flux(tab[1]) - 1),
                   sharp ? " (a sharp cut-off: reported, not checked)" : "");
            /* A smooth distribution comes back to its stored values; one with a cut-off (the
             * reflector's beam edge) cannot, on any grid that is not the stored one: bilinear
             * interpolation across the step differs at the nodes beside it. */
            if (!sharp) CHECK(worst <= 0.001);
            CHECK(fabs(cls_farfield_flux(c) / cls_farfield_flux(tab[1]) - 1) <= 0.002);
            cls_farfield_free(c);
        }
    }
    for (int t = 0; t < 3; t++) cls_farfield_free(tab[t]);
    cls_lamp_free(lamp);
}

/* The mapping itself: each type's (h, v) and its direction, both ways, and the axes. */
static void test_mapping(void) {
    static const cls_phot_type types[3] = {CLS_PHOT_A, CLS_PHOT_B, CLS_PHOT_C};
    for (int t = 0; t < 3; t++)
        for (int k = 0; k < 200; k++) {
            double z = 0.05 + 0.95 * urand(), a = 2 * CLS_PI * urand(), r = sqrt(1 - z * z);
            cls_vec3 w = cls_v3(r * cos(a), r * sin(a), z), back;
            double h, v;
            cls_dir_to_hv(types[t], w, &h, &v);
            back = cls_hv_to_dir(types[t], h, v);
            CHECK(cls_v3_len(cls_v3_sub(back, w)) < 1e-12);
        }
    double h, v;
    /* B: V turns the plane about x toward +y, H leans toward +x within it */
    cls_dir_to_hv(CLS_PHOT_B, cls_v3(0, sin(0.5), cos(0.5)), &h, &v);
    CHECK_NEAR(h, 0, 1e-12);
    CHECK_NEAR(v, 0.5 * 180 / CLS_PI, 1e-12);
    cls_vec3 w = cls_hv_to_dir(CLS_PHOT_B, 30, 60); /* the plane V = 60, 30 deg toward +x */
    CHECK_NEAR(w.x, 0.5, 1e-12);
    CHECK_NEAR(w.y / w.z, tan(60 * CLS_PI / 180), 1e-12);
    /* A: H turns the plane about y toward +x, V rises toward +y within it */
    w = cls_hv_to_dir(CLS_PHOT_A, 60, 30);
    CHECK_NEAR(w.y, 0.5, 1e-12);
    CHECK_NEAR(w.x / w.z, tan(60 * CLS_PI / 180), 1e-12);
    /* B's element: a cell of 0..90 x 0..90 is an eighth of the sphere (pi/2) */
    CHECK_NEAR(cls_farfield_cell_omega(CLS_PHOT_B, 0, 90, 0, 90), CLS_PI / 2, 1e-12);
    CHECK_NEAR(cls_farfield_cell_omega(CLS_PHOT_B, 60, 90, 0, 90), (1 - sin(CLS_PI / 3)) * CLS_PI / 2, 1e-12);
    CHECK_NEAR(cls_farfield_cell_omega(CLS_PHOT_A, 0, 90, 60, 90), (1 - sin(CLS_PI / 3)) * CLS_PI / 2, 1e-12);
}

int main(void) {
    cls_ctx *ctx;
    cls_ctx_create(&ctx);
    test_mapping();
    test_lamp(ctx, "disk", 0, 0);
    test_lamp(ctx, "disk", 1, 0);
    test_lamp(ctx, "parabolic", 0, 1);
    cls_ctx_free(ctx);
    return t_report("test_phot_types");
}
