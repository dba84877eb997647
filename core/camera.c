/* camera.c — the camera-goniophotometer model of cls_core.h: lens, vignetting, goniometer
 * kinematics. The one definition the simulator, the calibrator and the resampler share. */
#include "cls_core.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static const char *const rig_names[CLS_RIG_COUNT] = {
    "fx_px", "fy_px", "cx_px", "cy_px",
    "k1", "k2", "p1", "p2",
    "camera_rx_rad", "camera_ry_rad", "camera_rz_rad",
    "camera_tx_m", "camera_ty_m", "camera_tz_m",
    "gonio_inner_tilt_rad", "gonio_inner_offset_m", "gonio_inner_zero_rad",
    "lamp_offset_x_m", "lamp_offset_y_m", "lamp_offset_z_m",
    "photometric_scale_dn_per_cd_m2_s", "vignetting_v1", "vignetting_v2",
};

const char *cls_rig_param_name(int i) { return i >= 0 && i < CLS_RIG_COUNT ? rig_names[i] : NULL; }

int cls_rig_param_index(const char *name) {
    if (!name) return -1;
    for (int i = 0; i < CLS_RIG_COUNT; i++)
        if (strcmp(name, rig_names[i]) == 0) return i;
    return -1;
}

void cls_rig_nominal(cls_rig *rig, int width, int height, double f_px, double distance_m) {
    memset(rig, 0, sizeof *rig);
    rig->width = width;
    rig->height = height;
    rig->p[CLS_RIG_FX] = f_px;
    rig->p[CLS_RIG_FY] = f_px;
    rig->p[CLS_RIG_CX] = 0.5 * (width - 1);
    rig->p[CLS_RIG_CY] = 0.5 * (height - 1);
    /* x_C = x_W, y_C = -z_W, z_C = y_W: a quarter turn about +x; centre (0, -d, 0). */
    rig->p[CLS_RIG_CAM_RX] = 0.5 * CLS_PI;
    rig->p[CLS_RIG_CAM_TZ] = distance_m;
    rig->p[CLS_RIG_PHOT_SCALE] = 1.0;
}

void cls_rotation_from_vector(const double r[3], double R[9]) {
    double th2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    double th = sqrt(th2);
    double c, s, k; /* R = I + s [r]x + k [r]x^2 with s = sin th / th, k = (1 - cos th) / th^2 */
    if (th < 1e-6) {
        s = 1.0 - th2 / 6.0;
        k = 0.5 - th2 / 24.0;
    } else {
        s = sin(th) / th;
        k = (1.0 - cos(th)) / th2;
    }
    c = 1.0 - k * th2;
    double x = r[0], y = r[1], z = r[2];
    R[0] = c + k * x * x;     R[1] = k * x * y - s * z; R[2] = k * x * z + s * y;
    R[3] = k * x * y + s * z; R[4] = c + k * y * y;     R[5] = k * y * z - s * x;
    R[6] = k * x * z - s * y; R[7] = k * y * z + s * x; R[8] = c + k * z * z;
}

void cls_cam_distort(const double *p, double x, double y, double *xd, double *yd) {
    double k1 = p[CLS_RIG_K1], k2 = p[CLS_RIG_K2], p1 = p[CLS_RIG_P1], p2 = p[CLS_RIG_P2];
    double r2 = x * x + y * y;
    double radial = 1.0 + r2 * (k1 + k2 * r2);
    *xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    *yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
}

int cls_cam_undistort(const double *p, double xd, double yd, double *xo, double *yo) {
    double k1 = p[CLS_RIG_K1], k2 = p[CLS_RIG_K2], p1 = p[CLS_RIG_P1], p2 = p[CLS_RIG_P2];
    double x = xd, y = yd;
    double tol = 1e-12 * (1.0 + fabs(xd) + fabs(yd));
    for (int it = 0; it < 50; it++) {
        double fx, fy;
        cls_cam_distort(p, x, y, &fx, &fy);
        fx -= xd;
        fy -= yd;
        if (fabs(fx) + fabs(fy) < tol) {
            *xo = x;
            *yo = y;
            return 1;
        }
        double r2 = x * x + y * y;
        double radial = 1.0 + r2 * (k1 + k2 * r2);
        double g = 2.0 * (k1 + 2.0 * k2 * r2); /* d radial / dx = g x */
        double a = radial + x * g * x + 2.0 * p1 * y + 6.0 * p2 * x;
        double b = x * g * y + 2.0 * p1 * x + 2.0 * p2 * y;
        double c = y * g * x + 2.0 * p1 * x + 2.0 * p2 * y;
        double d = radial + y * g * y + 6.0 * p1 * y + 2.0 * p2 * x;
        double det = a * d - b * c;
        if (!(det > 1e-12)) return 0; /* the lens folds back here */
        x -= (d * fx - b * fy) / det;
        y -= (a * fy - c * fx) / det;
        if (!isfinite(x) || !isfinite(y)) return 0;
    }
    return 0;
}

int cls_cam_project(const double *p, cls_vec3 xc, double *px, double *py) {
    if (!(xc.z > 0)) return 0;
    double xd, yd;
    cls_cam_distort(p, xc.x / xc.z, xc.y / xc.z, &xd, &yd);
    *px = p[CLS_RIG_FX] * xd + p[CLS_RIG_CX];
    *py = p[CLS_RIG_FY] * yd + p[CLS_RIG_CY];
    return 1;
}

int cls_cam_unproject(const double *p, double px, double py, cls_vec3 *dir) {
    double x, y;
    if (!cls_cam_undistort(p, (px - p[CLS_RIG_CX]) / p[CLS_RIG_FX], (py - p[CLS_RIG_CY]) / p[CLS_RIG_FY], &x, &y))
        return 0;
    *dir = cls_v3_norm(cls_v3(x, y, 1.0));
    return 1;
}

double cls_cam_vignetting(const double *p, double px, double py) {
    double x, y;
    if (!cls_cam_undistort(p, (px - p[CLS_RIG_CX]) / p[CLS_RIG_FX], (py - p[CLS_RIG_CY]) / p[CLS_RIG_FY], &x, &y))
        return 1.0;
    double r2 = x * x + y * y;
    return 1.0 + r2 * (p[CLS_RIG_VIG1] + p[CLS_RIG_VIG2] * r2);
}

static void mat_mul(const double A[9], const double B[9], double C[9]) {
    double T[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            T[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
    memcpy(C, T, sizeof T);
}

static void mat_vec(const double A[9], const double v[3], double out[3]) {
    double o0 = A[0] * v[0] + A[1] * v[1] + A[2] * v[2];
    double o1 = A[3] * v[0] + A[4] * v[1] + A[5] * v[2];
    double o2 = A[6] * v[0] + A[7] * v[1] + A[8] * v[2];
    out[0] = o0; out[1] = o1; out[2] = o2;
}

void cls_rig_lamp_to_camera(const double *p, double a_deg, double b_deg, double R[9], double t[3]) {
    double deg = CLS_PI / 180.0;
    double tau = p[CLS_RIG_INNER_TILT], delta = p[CLS_RIG_INNER_OFFSET];
    double beta = b_deg * deg + p[CLS_RIG_INNER_ZERO];
    double ra[3] = {cos(tau) * beta, 0.0, sin(tau) * beta};
    double Ra[9], Rz[9], Rc[9];
    cls_rotation_from_vector(ra, Ra);
    double rz[3] = {0.0, 0.0, a_deg * deg};
    cls_rotation_from_vector(rz, Rz);
    cls_rotation_from_vector(&p[CLS_RIG_CAM_RX], Rc);
    /* X_W = Rz [q + Ra (X_L + o - q)] = (Rz Ra) X_L + Rz [q + Ra (o - q)] */
    double q[3] = {0.0, delta, 0.0};
    double oq[3] = {p[CLS_RIG_LAMP_X] - q[0], p[CLS_RIG_LAMP_Y] - q[1], p[CLS_RIG_LAMP_Z] - q[2]};
    double v[3], tw[3];
    mat_vec(Ra, oq, v);
    v[0] += q[0]; v[1] += q[1]; v[2] += q[2];
    mat_vec(Rz, v, tw);
    double Rlw[9];
    mat_mul(Rz, Ra, Rlw);
    mat_mul(Rc, Rlw, R);
    mat_vec(Rc, tw, t);
    t[0] += p[CLS_RIG_CAM_TX];
    t[1] += p[CLS_RIG_CAM_TY];
    t[2] += p[CLS_RIG_CAM_TZ];
}

int cls_rig_project(const double *p, double a_deg, double b_deg, cls_vec3 xl, double *px, double *py) {
    double R[9], t[3], x[3] = {xl.x, xl.y, xl.z}, c[3];
    cls_rig_lamp_to_camera(p, a_deg, b_deg, R, t);
    mat_vec(R, x, c);
    return cls_cam_project(p, cls_v3(c[0] + t[0], c[1] + t[1], c[2] + t[2]), px, py);
}

/* R^T v */
static cls_vec3 mat_tvec(const double R[9], cls_vec3 v) {
    return cls_v3(R[0] * v.x + R[3] * v.y + R[6] * v.z, R[1] * v.x + R[4] * v.y + R[7] * v.z,
                  R[2] * v.x + R[5] * v.y + R[8] * v.z);
}

cls_vec3 cls_rig_camera_in_lamp(const double *p, double a_deg, double b_deg) {
    double R[9], t[3];
    cls_rig_lamp_to_camera(p, a_deg, b_deg, R, t);
    return cls_v3_scale(mat_tvec(R, cls_v3(t[0], t[1], t[2])), -1.0);
}

void cls_rig_pose_at(cls_rig_pose *pose, const double *p, double a_deg, double b_deg) {
    double t[3];
    cls_rig_lamp_to_camera(p, a_deg, b_deg, pose->R, t);
    pose->origin = cls_v3_scale(mat_tvec(pose->R, cls_v3(t[0], t[1], t[2])), -1.0);
}

int cls_rig_pose_line(const cls_rig_pose *pose, const double *p, double px, double py, cls_vec3 *origin, cls_vec3 *w) {
    cls_vec3 d;
    if (!cls_cam_unproject(p, px, py, &d)) return 0;
    cls_rig_pose_dir(pose, d, origin, w);
    return 1;
}

void cls_rig_pose_dir(const cls_rig_pose *pose, cls_vec3 d, cls_vec3 *origin, cls_vec3 *w) {
    *origin = pose->origin;
    *w = cls_v3_scale(mat_tvec(pose->R, d), -1.0);
}

int cls_rig_pixel_line(const double *p, double a_deg, double b_deg, double px, double py,
                       cls_vec3 *origin, cls_vec3 *w) {
    cls_rig_pose pose;
    cls_rig_pose_at(&pose, p, a_deg, b_deg);
    return cls_rig_pose_line(&pose, p, px, py, origin, w);
}

void cls_gonio_angles_for_direction(cls_vec3 v, double *a_deg, double *b_deg) {
    /* With the nominal camera on world -y: v = (-sin A, -cos A cos B, cos A sin B). */
    v = cls_v3_norm(v);
    double sa = -v.x;
    if (sa > 1.0) sa = 1.0;
    if (sa < -1.0) sa = -1.0;
    double a = asin(sa);
    double b = (fabs(v.y) + fabs(v.z) > 1e-15) ? atan2(v.z, -v.y) : 0.0;
    *a_deg = a * 180.0 / CLS_PI;
    *b_deg = b * 180.0 / CLS_PI;
    if (*b_deg <= -180.0) *b_deg += 360.0;
}

void cls_image_free(cls_image *im) {
    if (!im) return;
    free(im->data);
    im->data = NULL;
    im->w = im->h = 0;
}
