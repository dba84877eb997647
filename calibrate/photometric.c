/* photometric.c — photometric scale and vignetting from the luminance standard's image
 * (docs/CALIBRATION.md, "Photometric fit").
 *
 * The standard fills the view with a known, uniform luminance L_ref, so every usable pixel
 * gives y = rate / L_ref = S (1 + v1 r^2 + v2 r^4) = a0 + a1 r^2 + a2 r^4, linear in
 * (a0, a1, a2), with r^2 from the pixel's undistorted normalised coordinates under the
 * solved geometry (core's cls_cam_undistort, the model's own definition). Weighted linear
 * least squares, weights 1 / var(y) = L_ref^2 / var(rate); the covariance of a is the
 * inverse normal matrix times the reduced chi^2, carried to (S, v1, v2) to first order;
 * the standard's own relative uncertainty adds to S's. */
#include "cls_calibrate.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PHOT_STRIDE 2        /* every 2nd pixel in x and y: ample for three parameters */
#define PHOT_MIN_PIXELS 100

typedef struct phot_px { double r2, y, w; } phot_px;

/* Inverse of a symmetric positive definite 3 x 3 matrix; 0 when (numerically) singular. */
static int inv3(const double A[9], double X[9]) {
    double c00 = A[4] * A[8] - A[5] * A[7], c01 = A[5] * A[6] - A[3] * A[8], c02 = A[3] * A[7] - A[4] * A[6];
    double det = A[0] * c00 + A[1] * c01 + A[2] * c02;
    double scale = fabs(A[0] * A[4] * A[8]);
    if (!(det > 1e-13 * scale) || !isfinite(det)) return 0;
    X[0] = c00 / det;
    X[1] = (A[2] * A[7] - A[1] * A[8]) / det;
    X[2] = (A[1] * A[5] - A[2] * A[4]) / det;
    X[3] = c01 / det;
    X[4] = (A[0] * A[8] - A[2] * A[6]) / det;
    X[5] = (A[2] * A[3] - A[0] * A[5]) / det;
    X[6] = c02 / det;
    X[7] = (A[1] * A[6] - A[0] * A[7]) / det;
    X[8] = (A[0] * A[4] - A[1] * A[3]) / det;
    return 1;
}

cls_status cls_calib_photometric(cls_rig *rig, cls_ctx *ctx, int w, int h, const float *rate,
                                 const float *var, double ref_luminance, double ref_rel_uncertainty,
                                 cls_calib_phot_report *rep) {
    if (!rig || !rate || w <= 0 || h <= 0)
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_calib_photometric: NULL rig or image, or an empty image");
    if (rep) memset(rep, 0, sizeof *rep);
    if ((rig->width > 0 && rig->width != w) || (rig->height > 0 && rig->height != h))
        return cls_error(ctx, CLS_ERR_INPUT, NULL, 0,
                         "the luminance standard's image is %d x %d px but the sensor is %d x %d — use an image of this camera",
                         w, h, rig->width, rig->height);
    if (!(isfinite(ref_luminance) && ref_luminance > 0))
        return cls_error(ctx, CLS_ERR_INPUT, NULL, 0,
                         "the luminance standard's reference luminance %g is not a positive finite number — check the measurement set",
                         ref_luminance);
    if (!(isfinite(ref_rel_uncertainty) && ref_rel_uncertainty >= 0))
        return cls_error(ctx, CLS_ERR_INPUT, NULL, 0,
                         "the luminance standard's relative uncertainty %g is not a finite number >= 0 — check the measurement set",
                         ref_rel_uncertainty);
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++)
        if (!isfinite(rig->p[i]))
            return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_calib_photometric: geometry parameter %s is not finite",
                             cls_rig_param_name(i));
    if (!(rig->p[CLS_RIG_FX] > 0 && rig->p[CLS_RIG_FY] > 0))
        return cls_error(ctx, CLS_ERR_USAGE, NULL, 0, "cls_calib_photometric: the focal lengths must be positive");

    size_t cap = ((size_t)w / PHOT_STRIDE + 1) * ((size_t)h / PHOT_STRIDE + 1);
    phot_px *px = malloc(cap * sizeof *px);
    if (!px) return cls_error(ctx, CLS_ERR_NOMEM, NULL, 0, "out of memory for the photometric fit");

    const double *p = rig->p;
    const double L2 = ref_luminance * ref_luminance;
    double N[9] = {0}, b[3] = {0};
    size_t n = 0;
    for (int iy = 0; iy < h; iy += PHOT_STRIDE)
        for (int ix = 0; ix < w; ix += PHOT_STRIDE) {
            size_t k = (size_t)iy * (size_t)w + (size_t)ix;
            float r = rate[k];
            if (!isfinite(r)) continue;
            double wt = 1.0;
            if (var) {
                if (!(isfinite(var[k]) && var[k] > 0)) continue;
                wt = L2 / var[k];
            }
            double x, y;
            if (!cls_cam_undistort(p, (ix - p[CLS_RIG_CX]) / p[CLS_RIG_FX], (iy - p[CLS_RIG_CY]) / p[CLS_RIG_FY], &x, &y))
                continue;
            double r2 = x * x + y * y, f[3] = {1.0, r2, r2 * r2}, yy = r / ref_luminance;
            for (int i = 0; i < 3; i++) {
                b[i] += wt * f[i] * yy;
                for (int j = 0; j < 3; j++) N[3 * i + j] += wt * f[i] * f[j];
            }
            px[n].r2 = r2;
            px[n].y = yy;
            px[n].w = wt;
            n++;
        }
    if (rep) rep->n_pixels = n;
    if (n < PHOT_MIN_PIXELS) {
        free(px);
        return cls_error(ctx, CLS_ERR_INPUT, NULL, 0,
                         "only %zu usable pixels in the luminance standard's image (every %d-th row and column); need at least %d — "
                         "the standard must fill the view without saturating", n, PHOT_STRIDE, PHOT_MIN_PIXELS);
    }
    double Ni[9];
    if (!inv3(N, Ni)) {
        free(px);
        return cls_error(ctx, CLS_ERR_INPUT, NULL, 0,
                         "the usable pixels of the luminance standard's image do not span enough image radii to separate "
                         "scale and vignetting — the standard must fill the view");
    }
    double a[3];
    for (int i = 0; i < 3; i++) a[i] = Ni[3 * i] * b[0] + Ni[3 * i + 1] * b[1] + Ni[3 * i + 2] * b[2];
    if (!(a[0] > 0) || !isfinite(a[0]) || !isfinite(a[1]) || !isfinite(a[2])) {
        free(px);
        return cls_error(ctx, CLS_ERR_INPUT, NULL, 0,
                         "the photometric scale came out %g, not positive — check the dark subtraction and the reference luminance", a[0]);
    }
    double chi2 = 0, rel2 = 0;
    for (size_t i = 0; i < n; i++) {
        double m = a[0] + px[i].r2 * (a[1] + a[2] * px[i].r2), d = px[i].y - m;
        chi2 += px[i].w * d * d;
        rel2 += m != 0 ? (d / m) * (d / m) : 0.0;
    }
    free(px);
    double chi2_red = chi2 / (double)(n - 3);

    /* (S, v1, v2) = (a0, a1/a0, a2/a0); J the Jacobian of that map. */
    double S = a[0], v1 = a[1] / a[0], v2 = a[2] / a[0];
    double J[3][3] = {{1.0, 0.0, 0.0}, {-a[1] / (S * S), 1.0 / S, 0.0}, {-a[2] / (S * S), 0.0, 1.0 / S}};
    double var_out[3];
    for (int r = 0; r < 3; r++) {
        double s = 0;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) s += J[r][i] * Ni[3 * i + j] * J[r][j];
        var_out[r] = s * chi2_red;
    }
    var_out[0] += (S * ref_rel_uncertainty) * (S * ref_rel_uncertainty);

    rig->p[CLS_RIG_PHOT_SCALE] = S;
    rig->p[CLS_RIG_VIG1] = v1;
    rig->p[CLS_RIG_VIG2] = v2;
    for (int r = 0; r < 3; r++) rig->sigma[CLS_RIG_PHOT_SCALE + r] = sqrt(var_out[r] > 0 ? var_out[r] : 0.0);
    if (rep) rep->rms_rel = sqrt(rel2 / (double)n);
    return CLS_OK;
}
