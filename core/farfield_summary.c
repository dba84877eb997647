/* Photometric summary of a far-field table: flux, LOR, maximum, IES and CIE beam angles,
 * field angle, zonal lumens, downward fraction (definitions in docs/PHOTOMETRY.md).
 *
 * Intensities come from cls_farfield_cd, which is linear in the vertical angle between
 * stored angles at any fixed horizontal angle; a plane's profile is therefore exactly
 * piecewise linear with its breakpoints at the stored vertical (or horizontal) angles, and
 * the angles where it crosses a threshold are found exactly by linear interpolation there.
 * Zonal lumens split the very cells that cls_farfield_flux integrates, so they add up to
 * the flux. */
#include "cls_core.h"

#include <stdlib.h>
#include <string.h>

#define RAD (CLS_PI / 180.0)

typedef struct node { double th, I; } node;

static int cmp_node(const void *a, const void *b) {
    double x = ((const node *)a)->th, y = ((const node *)b)->th;
    return x < y ? -1 : x > y;
}

/* Width (degrees) of the region around the start node where the profile stays at or above
 * T: walk both ways to the first node below T and interpolate linearly on that segment.
 * Circular profiles (type C great circles) wrap at +-180. */
static double walk_width(const node *nd, int n, int start, double T, int circular) {
    if (n < 1 || !(nd[start].I >= T)) return 0.0;
    double ext[2];
    for (int dir = -1; dir <= 1; dir += 2) {
        double prev_th = nd[start].th, prev_I = nd[start].I, off = 0, reach = NAN;
        int i = start;
        for (int step = 0; step < 2 * n; step++) {
            int j = i + dir;
            if (j < 0 || j >= n) {
                if (!circular) { reach = prev_th; break; }
                j = j < 0 ? n - 1 : 0;
                off += dir * 360.0;
            }
            double th = nd[j].th + off, I = nd[j].I;
            if (fabs(th - nd[start].th) >= 360.0) { reach = nd[start].th + dir * 180.0; break; }
            if (I < T) {
                double f = prev_I > I ? (prev_I - T) / (prev_I - I) : 0;
                reach = prev_th + f * (th - prev_th);
                break;
            }
            prev_th = th;
            prev_I = I;
            i = j;
        }
        if (!isfinite(reach)) reach = nd[start].th + dir * 180.0;
        ext[dir < 0 ? 0 : 1] = reach;
    }
    double w = ext[1] - ext[0];
    return w > 360.0 ? 360.0 : w;
}

/* Profile of one type-C plane pair (C, C+180) as signed gamma in [-180, 180]. */
static int profile_c(const cls_farfield *ff, double c, node *nd) {
    int n = 0;
    double v0 = ff->v_deg[0], v1 = ff->v_deg[ff->nv - 1];
    for (int side = 0; side < 2; side++) {
        double cc = side ? c + 180.0 : c, sg = side ? -1.0 : 1.0;
        for (int j = 0; j < ff->nv; j++) {
            double v = ff->v_deg[j];
            if (v < 0 || v > 180 || (side && v == 0)) continue;
            nd[n].th = sg * v;
            nd[n].I = cls_farfield_cd(ff, cc, v);
            n++;
        }
        /* outside the stored vertical range the table is dark */
        if (v1 < 180) { nd[n].th = sg * (v1 + 1e-6); nd[n].I = 0; n++; }
        if (v0 > 0) { nd[n].th = sg * (v0 - 1e-6); nd[n].I = 0; n++; }
    }
    qsort(nd, (size_t)n, sizeof *nd, cmp_node);
    return n;
}

/* Profile of a type A/B plane through the axis: along H at V = 0 (which = 0) or along V at
 * H = 0 (which = 1), angles in [-90, 90], dark beyond. */
static int profile_ab(const cls_farfield *ff, int which, node *nd) {
    int n = 0;
    const double *a = which ? ff->v_deg : ff->h_deg;
    int na = which ? ff->nv : ff->nh;
    int mirror = !which && ff->h_deg[0] >= 0;
    for (int side = mirror ? 0 : 1; side < 2; side++)
        for (int j = 0; j < na; j++) {
            double x = side ? a[j] : -a[j];
            if (!side && x == 0) continue;
            nd[n].th = x;
            nd[n].I = which ? cls_farfield_cd(ff, 0, x) : cls_farfield_cd(ff, x, 0);
            n++;
        }
    qsort(nd, (size_t)n, sizeof *nd, cmp_node);
    double lo = nd[0].th, hi = nd[n - 1].th;
    memmove(nd + 1, nd, (size_t)n * sizeof *nd);
    nd[0].th = lo - 1e-6; nd[0].I = 0;
    nd[n + 1].th = hi + 1e-6; nd[n + 1].I = 0;
    return n + 2;
}

static int peak_index(const node *nd, int n) {
    int best = 0;
    for (int i = 1; i < n; i++)
        if (nd[i].I > nd[best].I || (nd[i].I == nd[best].I && fabs(nd[i].th) < fabs(nd[best].th))) best = i;
    return best;
}

static int axis_index(const node *nd, int n) {
    int best = 0;
    for (int i = 1; i < n; i++) if (fabs(nd[i].th) < fabs(nd[best].th)) best = i;
    return best;
}

/* Adds one band's cells to the zones: each cell's four-corner mean times the part of its
 * solid angle inside each 10-degree zone. */
static void band_zones(const cls_farfield *ff, int i0, int i1, double h0, double h1, double scale, double *z) {
    int tc = ff->type == CLS_PHOT_C;
    const double *r0 = ff->cd + (size_t)i0 * ff->nv, *r1 = ff->cd + (size_t)i1 * ff->nv;
    double base = tc ? 0.0 : -90.0;
    for (int j = 0; j + 1 < ff->nv; j++) {
        double m = 0.25 * (r0[j] + r0[j + 1] + r1[j] + r1[j + 1]);
        double a = ff->v_deg[j], b = ff->v_deg[j + 1];
        int k0 = (int)floor((a - base) / 10.0), k1 = (int)floor((b - base) / 10.0);
        if (k0 < 0) k0 = 0;
        if (k1 > 17) k1 = 17;
        for (int k = k0; k <= k1; k++) {
            double lo = fmax(a, base + 10.0 * k), hi = fmin(b, base + 10.0 * (k + 1));
            if (!(hi > lo)) continue;
            z[k] += m * cls_farfield_cell_omega(ff->type, h0, h1, lo, hi) * scale;
        }
    }
}

static void zonal(const cls_farfield *ff, double *z) {
    int tc = ff->type == CLS_PHOT_C;
    if (ff->nv < 2) return;
    if (ff->nh == 1) {
        if (tc) band_zones(ff, 0, 0, 0, 360, 1.0, z);
        else band_zones(ff, 0, 0, -90, 90, 1.0, z);
        return;
    }
    double scale = cls_farfield_h_scale(ff); /* the same symmetry scaling as cls_farfield_flux */
    for (int i = 0; i + 1 < ff->nh; i++) band_zones(ff, i, i + 1, ff->h_deg[i], ff->h_deg[i + 1], scale, z);
    if (tc && ff->symmetry == CLS_SYM_NONE) {
        double gap = ff->h_deg[0] + 360.0 - ff->h_deg[ff->nh - 1];
        if (gap > 1e-9) band_zones(ff, ff->nh - 1, 0, ff->h_deg[ff->nh - 1], ff->h_deg[0] + 360.0, 1.0, z);
    }
}

void cls_farfield_summarize(const cls_farfield *ff, cls_farfield_summary *out) {
    if (!out) return;
    memset(out, 0, sizeof *out);
    out->lamp_flux_lm = out->lor = out->lor_integrated = out->beam_angle_ies_deg = out->field_angle_ies_deg = NAN;
    out->beam_angle_cie_deg = out->downward_fraction = NAN;
    if (!ff || ff->nh < 1 || ff->nv < 1 || !ff->cd || !ff->v_deg || !ff->h_deg) return;
    out->flux_lm = cls_farfield_flux(ff);
    out->lamp_flux_lm = ff->absolute ? NAN : ff->lamp_flux_lm;
    if (isfinite(out->lamp_flux_lm) && out->lamp_flux_lm > 0) {
        out->lor_integrated = out->flux_lm / out->lamp_flux_lm;
        /* A stated LORL is the maker's figure: reported as it is; the validator warns
           (ldt.lor_mismatch) when the table integrates to more than 1 pp away from it. */
        out->lor = isfinite(ff->ldt_lorl) && ff->ldt_lorl > 0 ? ff->ldt_lorl / 100 : out->lor_integrated;
    }
    size_t cells = (size_t)ff->nh * (size_t)ff->nv;
    for (size_t i = 0; i < cells; i++) if (ff->cd[i] > out->max_cd) out->max_cd = ff->cd[i];
    zonal(ff, out->zonal_lm);
    if (ff->type == CLS_PHOT_C && out->flux_lm > 0) {
        double down = 0;
        for (int k = 0; k < 9; k++) down += out->zonal_lm[k];
        out->downward_fraction = down / out->flux_lm;
    }

    int cap = 2 * (ff->nv > ff->nh ? ff->nv : ff->nh) + 8;
    node *nd = malloc((size_t)cap * sizeof *nd);
    if (!nd) return;
    double beam = 0, field = 0, cie = 0;
    int cie_ok = 1;
    for (int p = 0; p < 2; p++) {
        int n = ff->type == CLS_PHOT_C ? profile_c(ff, p ? 90.0 : 0.0, nd) : profile_ab(ff, p, nd);
        int circ = ff->type == CLS_PHOT_C;
        if (out->max_cd > 0) {
            int ip = peak_index(nd, n);
            beam += 0.5 * walk_width(nd, n, ip, 0.5 * out->max_cd, circ);
            field += 0.5 * walk_width(nd, n, ip, 0.1 * out->max_cd, circ);
        }
        int ia = axis_index(nd, n);
        if (fabs(nd[ia].th) > 1e-9 || !(nd[ia].I > 0)) cie_ok = 0;
        else cie += 0.5 * walk_width(nd, n, ia, 0.5 * nd[ia].I, circ);
    }
    free(nd);
    if (out->max_cd > 0) { out->beam_angle_ies_deg = beam; out->field_angle_ies_deg = field; }
    if (cie_ok) out->beam_angle_cie_deg = cie;
}
