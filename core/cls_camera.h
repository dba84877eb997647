/* cls_camera.h — the camera and goniometer rig of a camera goniophotometer.
 * Part of the core module; include "cls_core.h" for all of it (docs/ARCHITECTURE.md §2). */
#ifndef CLS_CAMERA_H
#define CLS_CAMERA_H

#include "cls_ctx.h"
#include "cls_geom.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The camera-goniophotometer model (docs/MEASUREMENT_SET.md §Geometry). It lives here, once,
 * and serves the simulator (acquire/), the calibrator (calibrate/, through its Ceres adapter)
 * and the resampler (resample/).
 *
 * Goniometer ("lamp-rotating, two axes"): the world frame W is the goniometer's. Its z axis
 * is the outer (vertical) axis; the origin is the point of that axis closest to the inner
 * axis; x is the inner axis's direction at outer angle 0, projected on the plane z = 0. The
 * outer stage turns by A (degrees, right-handed about +z). The inner axis rides on it, through
 * q = (0, delta, 0) with direction a = (cos tau, 0, sin tau) (tau: tilt from the horizontal,
 * delta: offset between the axes, both 0 nominally); the inner stage turns by B + b0 about it
 * (b0: the inner encoder's zero error). The lamp frame L sits in the inner stage with its
 * origin at o (the lamp offset) and its axes parallel to the stage's:
 *     X_W = Rz(A) [ q + Ra(B + b0) (X_L + o - q) ].
 * Camera: X_C = R(r) X_W + t (r a Rodrigues vector), pinhole looking along +z_C, image x
 * right, y down, pixel centres at integer coordinates (OpenCV's convention). Lens:
 * Brown-Conrady with k1, k2 (radial) and p1, p2 (tangential) on normalised coordinates.
 * Vignetting: V = 1 + v1 r^2 + v2 r^4, r^2 = x^2 + y^2 of the undistorted normalised
 * coordinates. A pixel's dark-subtracted rate (DN/s at gain 1) is S * V * L, S the
 * photometric scale and L the luminance along the pixel's ray.
 *
 * All parameters are one flat vector of doubles, indexed below; names carry units and are
 * the names of `truth.json` and `cls calibrate --json`. */
enum {
    CLS_RIG_FX = 0, CLS_RIG_FY, CLS_RIG_CX, CLS_RIG_CY,        /* px */
    CLS_RIG_K1, CLS_RIG_K2, CLS_RIG_P1, CLS_RIG_P2,            /* lens distortion */
    CLS_RIG_CAM_RX, CLS_RIG_CAM_RY, CLS_RIG_CAM_RZ,            /* world->camera rotation (rad) */
    CLS_RIG_CAM_TX, CLS_RIG_CAM_TY, CLS_RIG_CAM_TZ,            /* world->camera translation (m) */
    CLS_RIG_INNER_TILT, CLS_RIG_INNER_OFFSET, CLS_RIG_INNER_ZERO, /* tau (rad), delta (m), b0 (rad) */
    CLS_RIG_LAMP_X, CLS_RIG_LAMP_Y, CLS_RIG_LAMP_Z,            /* lamp offset o (m) */
    CLS_RIG_GEOM_COUNT,                                        /* 20: what the Ceres problem solves */
    CLS_RIG_PHOT_SCALE = CLS_RIG_GEOM_COUNT,                   /* S: DN/s per cd/m^2 at gain 1 */
    CLS_RIG_VIG1, CLS_RIG_VIG2,
    CLS_RIG_COUNT                                              /* 23 */
};

/* A rig: parameter values, their 1-sigma uncertainties (0 = exact/unknown) and the sensor. */
typedef struct cls_rig {
    double p[CLS_RIG_COUNT];
    double sigma[CLS_RIG_COUNT];
    double cov[CLS_RIG_GEOM_COUNT * CLS_RIG_GEOM_COUNT]; /* covariance of the geometry (row
                                                            major); all 0 when unknown */
    int width, height;                                   /* sensor (px) */
} cls_rig;

const char *cls_rig_param_name(int i);        /* "fx_px", ..., NULL out of range */
int cls_rig_param_index(const char *name);    /* -1 if unknown */

/* The nominal rig: focal f_px on both axes, principal point at the sensor centre, no
 * distortion or vignetting; camera on the world -y axis at distance d looking at the origin
 * (image x = world +x, image y = world -z); goniometer and lamp offsets zero; scale 1. */
void cls_rig_nominal(cls_rig *rig, int width, int height, double f_px, double distance_m);

/* Rodrigues vector -> row-major rotation matrix. */
void cls_rotation_from_vector(const double r[3], double R[9]);
/* Lens distortion of normalised coordinates, and its inverse (Newton; returns 0 when it
 * does not converge to 1e-12, e.g. outside the lens's monotonic range). */
void cls_cam_distort(const double *p, double x, double y, double *xd, double *yd);
int cls_cam_undistort(const double *p, double xd, double yd, double *x, double *y);
/* Camera-frame point -> pixel; 0 when behind the camera. */
int cls_cam_project(const double *p, cls_vec3 xc, double *px, double *py);
/* Pixel -> unit ray direction in the camera frame; 0 when undistortion fails. */
int cls_cam_unproject(const double *p, double px, double py, cls_vec3 *dir);
/* Vignetting factor V at a pixel (1 where undistortion fails). */
double cls_cam_vignetting(const double *p, double px, double py);
/* Lamp frame -> camera frame for goniometer angles (A, B) in degrees: X_C = R X_L + t. */
void cls_rig_lamp_to_camera(const double *p, double a_deg, double b_deg, double R[9], double t[3]);
/* A lamp-frame point to its pixel; 0 when behind the camera. */
int cls_rig_project(const double *p, double a_deg, double b_deg, cls_vec3 xl, double *px, double *py);
/* The line a pixel sees, in the lamp frame: through the camera centre `origin`, with unit
 * direction `w` pointing from the lamp toward the camera (the outgoing direction of the
 * light the pixel records). 0 when undistortion fails. */
int cls_rig_pixel_line(const double *p, double a_deg, double b_deg, double px, double py,
                       cls_vec3 *origin, cls_vec3 *w);
/* cls_rig_pixel_line in two steps, for the many pixels of one goniometer position: the pose
 * once (the rig's rotation, the camera centre in the lamp frame), then each pixel's line —
 * the same numbers, without the rotations' trigonometry per pixel. */
typedef struct cls_rig_pose { double R[9]; cls_vec3 origin; } cls_rig_pose;
void cls_rig_pose_at(cls_rig_pose *pose, const double *p, double a_deg, double b_deg);
int cls_rig_pose_line(const cls_rig_pose *pose, const double *p, double px, double py, cls_vec3 *origin, cls_vec3 *w);
/* cls_rig_pose_line's second half, for a caller that keeps each pixel's camera-frame
 * direction d (cls_cam_unproject's, which depends on the lens only): the same numbers. */
void cls_rig_pose_dir(const cls_rig_pose *pose, cls_vec3 d, cls_vec3 *origin, cls_vec3 *w);
/* Camera centre in the lamp frame (for coverage and distance). */
cls_vec3 cls_rig_camera_in_lamp(const double *p, double a_deg, double b_deg);
/* Goniometer angles (degrees, A in [-90, 90], B in (-180, 180]) that put the nominal camera
 * (on world -y) in lamp-frame direction v (unit), ignoring offsets and tilts. */
void cls_gonio_angles_for_direction(cls_vec3 v, double *a_deg, double *b_deg);

#ifdef __cplusplus
}
#endif
#endif
