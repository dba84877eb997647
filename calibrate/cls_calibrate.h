/* cls_calibrate.h — the calibrate module: camera intrinsics and distortion, goniometer
 * geometry, lamp offset and photometric scale, with uncertainties (docs/CALIBRATION.md).
 * Depends on core only; OpenCV finds the target's corners and Ceres solves, each behind a
 * thin C++ adapter (calibrate/corners_cv.cpp, calibrate/solve_ceres.cpp). The camera model
 * is core's (cls_rig_*): the adapter calls it, it never restates it.
 *
 * Ownership: inputs are borrowed; results are plain values in caller-provided structs. */
#ifndef CLS_CALIBRATE_H
#define CLS_CALIBRATE_H

#include "cls_core.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The chessboard: inner corners cols x rows, square size; corner (i, j) (i fastest) sits at
 * board coordinates (i*square, j*square, 0); board -> lamp frame: X_L = R X_B + t. */
typedef struct cls_calib_target {
    int cols, rows;
    double square_m;
    double R[9], t[3];
} cls_calib_target;

/* Finds the target's inner corners in a dark-subtracted image (OpenCV chessboard detector on
 * an 8-bit copy, then sub-pixel refinement on the float image). corners: 2*cols*rows doubles
 * (x, y), in the order of the board's (i, j) with i fastest, oriented so that corner 0 is
 * the board origin (the detector's ordering ambiguity is resolved with the nominal rig and
 * the view's angles). Returns 1 when found, 0 when not (no error set). */
int cls_calib_find_corners(const cls_image *im, const cls_calib_target *tg, const cls_rig *nominal,
                           double outer_deg, double inner_deg, double *corners);

/* One view's observations: angles and the found corners (2*cols*rows doubles, borrowed). */
typedef struct cls_calib_obs {
    double outer_deg, inner_deg;
    const double *corners;
} cls_calib_obs;

typedef struct cls_calib_solve_report {
    double rms_px, max_px;     /* reprojection residuals: rms of the x and y components (so
                                  comparable with a per-axis noise), largest residual length */
    size_t n_views, n_points;
    int iterations;
    double initial_cost, final_cost;
    char termination[64];
    double seconds;
} cls_calib_solve_report;

/* The one Ceres problem: starting from rig->p (the nominal guess), jointly refines the 20
 * geometric parameters (intrinsics, distortion, camera pose, the inner axis's tilt, offset
 * and zero, the lamp offset) with a Huber loss on reprojection residuals; then the
 * covariance, scaled by the residual variance, gives rig->sigma and rig->cov for them.
 * Fails (CLS_ERR_INPUT) with fewer than 6 views, when Ceres does not converge, or when the
 * covariance is rank-deficient (naming the parameter it cannot resolve). */
cls_status cls_calib_solve(cls_rig *rig, cls_ctx *ctx, const cls_calib_target *tg, size_t n_obs,
                           const cls_calib_obs *obs, cls_calib_solve_report *rep);

/* Photometric scale and vignetting from the luminance standard's merged rate image (DN/s at
 * gain 1, NaN = unusable; var its variance): rate = S (1 + v1 r^2 + v2 r^4) L_ref, fitted by
 * weighted linear least squares on the geometry in rig->p; sigma of S includes the
 * standard's relative uncertainty. Fills rig->p/sigma [CLS_RIG_PHOT_SCALE .. VIG2]. */
typedef struct cls_calib_phot_report { double rms_rel; size_t n_pixels; } cls_calib_phot_report;
cls_status cls_calib_photometric(cls_rig *rig, cls_ctx *ctx, int w, int h, const float *rate,
                                 const float *var, double ref_luminance, double ref_rel_uncertainty,
                                 cls_calib_phot_report *rep);

/* The calibration file (JSON, docs/CALIBRATION.md): format version, set name, every
 * parameter with value and sigma, the covariance, residual figures. The writer goes through a
 * temporary file and rename; the reader checks names, finiteness and the format version. */
typedef struct cls_calib_file_info {
    const char *set_name;
    const cls_calib_solve_report *solve;
    const cls_calib_phot_report *phot;
    size_t n_views_skipped;
    double camera_distance_m;
} cls_calib_file_info;
cls_status cls_calib_write(cls_ctx *ctx, const char *path, const cls_rig *rig, const cls_calib_file_info *info);
cls_status cls_calib_read(cls_rig *rig, cls_ctx *ctx, const char *path);

/* Distance from the camera centre to the goniometer centre (world origin), m. */
double cls_calib_camera_distance(const cls_rig *rig);

#ifdef __cplusplus
}
#endif
#endif
