/* The camera-goniophotometer model of core (core/camera.c): project / unproject and
 * distort / undistort round trips on random rigs, the pixel line against projection, the
 * goniometer kinematics against an independent construction, the nominal rig, and the
 * angles that put the camera in a wanted lamp-frame direction. */
#include "cls_core.h"
#include "testutil.h"

static double gauss(cls_rng *r) {
    double u = cls_rng_uniform(r), v = cls_rng_uniform(r);
    return sqrt(-2.0 * log(1.0 - u)) * cos(2.0 * CLS_PI * v);
}

/* A random rig about the nominal one: the simulator's spread, and then some. */
static void random_rig(cls_rig *rig, cls_rng *r) {
    cls_rig_nominal(rig, 640, 480, 800, 0.8);
    double *p = rig->p;
    p[CLS_RIG_FX] *= 1 + 0.02 * gauss(r);
    p[CLS_RIG_FY] = p[CLS_RIG_FX] * (1 + 0.003 * gauss(r));
    p[CLS_RIG_CX] += 6 * gauss(r);
    p[CLS_RIG_CY] += 6 * gauss(r);
    p[CLS_RIG_K1] = -0.15 + 0.05 * gauss(r);
    p[CLS_RIG_K2] = 0.08 + 0.04 * gauss(r);
    p[CLS_RIG_P1] = 1e-3 * gauss(r);
    p[CLS_RIG_P2] = 1e-3 * gauss(r);
    for (int k = 0; k < 3; k++) p[CLS_RIG_CAM_RX + k] += 0.02 * gauss(r);
    for (int k = 0; k < 3; k++) p[CLS_RIG_CAM_TX + k] += 0.005 * gauss(r);
    p[CLS_RIG_INNER_TILT] = 0.01 * gauss(r);
    p[CLS_RIG_INNER_OFFSET] = 0.003 * gauss(r);
    p[CLS_RIG_INNER_ZERO] = 0.01 * gauss(r);
    for (int k = 0; k < 3; k++) p[CLS_RIG_LAMP_X + k] = 0.004 * gauss(r);
    p[CLS_RIG_VIG1] = -0.25;
    p[CLS_RIG_VIG2] = 0.05;
}

static void matvec(const double R[9], const double x[3], double y[3]) {
    for (int i = 0; i < 3; i++) y[i] = R[3 * i] * x[0] + R[3 * i + 1] * x[1] + R[3 * i + 2] * x[2];
}

/* Rotation about unit axis a by angle th (Rodrigues' formula applied to a vector). */
static void rotate(const double a[3], double th, const double x[3], double y[3]) {
    double c = cos(th), s = sin(th), d = a[0] * x[0] + a[1] * x[1] + a[2] * x[2];
    double cr[3] = {a[1] * x[2] - a[2] * x[1], a[2] * x[0] - a[0] * x[2], a[0] * x[1] - a[1] * x[0]};
    for (int i = 0; i < 3; i++) y[i] = x[i] * c + cr[i] * s + a[i] * d * (1 - c);
}

int main(void) {
    cls_rng r;
    cls_rng_seed(&r, 42);

    /* Rodrigues: orthonormal, and a quarter turn about +x maps y to z */
    double R[9], q[3] = {0.5 * CLS_PI, 0, 0};
    cls_rotation_from_vector(q, R);
    double ey[3] = {0, 1, 0}, out[3];
    matvec(R, ey, out);
    CHECK_NEAR(out[0], 0, 1e-15);
    CHECK_NEAR(out[1], 0, 1e-15);
    CHECK_NEAR(out[2], 1, 1e-15);
    for (int k = 0; k < 100; k++) {
        double v[3] = {gauss(&r), gauss(&r), gauss(&r)};
        if (k < 10) for (int i = 0; i < 3; i++) v[i] *= 1e-8; /* the small-angle branch */
        cls_rotation_from_vector(v, R);
        double worst = 0;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                double d = R[3 * i] * R[3 * j] + R[3 * i + 1] * R[3 * j + 1] + R[3 * i + 2] * R[3 * j + 2];
                worst = fmax(worst, fabs(d - (i == j)));
            }
        CHECK_MSG(worst < 1e-14, "rotation %d not orthonormal: %.3g", k, worst);
    }

    /* project / unproject and distort / undistort round trips over the whole sensor */
    double worst_px = 0, worst_dir = 0, worst_und = 0;
    int fails = 0;
    for (int k = 0; k < 20; k++) {
        cls_rig rig;
        random_rig(&rig, &r);
        for (int j = 0; j < 2000; j++) {
            double px = -0.5 + 640 * cls_rng_uniform(&r), py = -0.5 + 480 * cls_rng_uniform(&r);
            cls_vec3 d;
            if (!cls_cam_unproject(rig.p, px, py, &d)) { fails++; continue; }
            CHECK_NEAR(cls_v3_len(d), 1.0, 1e-14);
            double qx, qy;
            CHECK(cls_cam_project(rig.p, cls_v3_scale(d, 0.3 + 5 * cls_rng_uniform(&r)), &qx, &qy));
            worst_px = fmax(worst_px, hypot(qx - px, qy - py));
            /* and from a direction: project then unproject */
            cls_vec3 x = cls_v3(0.4 * (cls_rng_uniform(&r) - 0.5), 0.3 * (cls_rng_uniform(&r) - 0.5), 1);
            if (cls_cam_project(rig.p, x, &qx, &qy) && cls_cam_unproject(rig.p, qx, qy, &d))
                worst_dir = fmax(worst_dir, cls_v3_len(cls_v3_sub(d, cls_v3_norm(x))));
            double xd, yd, xu, yu, x0 = 0.5 * (cls_rng_uniform(&r) - 0.5), y0 = 0.4 * (cls_rng_uniform(&r) - 0.5);
            cls_cam_distort(rig.p, x0, y0, &xd, &yd);
            if (cls_cam_undistort(rig.p, xd, yd, &xu, &yu)) worst_und = fmax(worst_und, hypot(xu - x0, yu - y0));
            else fails++;
        }
    }
    printf("round trips over 20 random rigs x 2000 pixels: pixel %.3g px, direction %.3g, undistort %.3g; %d failures\n",
           worst_px, worst_dir, worst_und, fails);
    CHECK(fails == 0);
    CHECK(worst_px < 1e-8); /* undistortion converges to 1e-12 in normalised units */
    CHECK(worst_dir < 1e-11);
    CHECK(worst_und < 1e-11);
    /* behind the camera: no pixel */
    {
        cls_rig rig;
        cls_rig_nominal(&rig, 640, 480, 800, 0.8);
        double qx, qy;
        CHECK(!cls_cam_project(rig.p, cls_v3(0, 0, -1), &qx, &qy));
        CHECK(!cls_cam_project(rig.p, cls_v3(0, 0, 0), &qx, &qy));
        /* a lens that folds back (strong barrel distortion) refuses to undistort past its fold */
        rig.p[CLS_RIG_K1] = -1.0;
        double xu, yu;
        CHECK(!cls_cam_undistort(rig.p, 0.6, 0.0, &xu, &yu));
        /* vignetting: 1 at the principal point, 1 + v1 r^2 + v2 r^4 off it */
        cls_rig_nominal(&rig, 640, 480, 800, 0.8);
        rig.p[CLS_RIG_VIG1] = -0.25;
        rig.p[CLS_RIG_VIG2] = 0.05;
        CHECK_NEAR(cls_cam_vignetting(rig.p, rig.p[CLS_RIG_CX], rig.p[CLS_RIG_CY]), 1.0, 1e-15);
        double rr = 0.3 * 0.3;
        CHECK_NEAR(cls_cam_vignetting(rig.p, rig.p[CLS_RIG_CX] + 0.3 * 800, rig.p[CLS_RIG_CY]), 1 - 0.25 * rr + 0.05 * rr * rr, 1e-12);
    }

    /* nominal rig: the camera sits at (0, -d, 0), looks at the origin, image x = world +x */
    {
        cls_rig rig;
        cls_rig_nominal(&rig, 640, 480, 800, 0.8);
        cls_vec3 c = cls_rig_camera_in_lamp(rig.p, 0, 0);
        CHECK_NEAR(c.x, 0, 1e-15);
        CHECK_NEAR(c.y, -0.8, 1e-15);
        CHECK_NEAR(c.z, 0, 1e-15);
        double px, py;
        CHECK(cls_rig_project(rig.p, 0, 0, cls_v3(0, 0, 0), &px, &py));
        CHECK_NEAR(px, 319.5, 1e-12);
        CHECK_NEAR(py, 239.5, 1e-12);
        CHECK(cls_rig_project(rig.p, 0, 0, cls_v3(0.01, 0, 0.01), &px, &py));
        CHECK(px > 319.5 && py < 239.5); /* +x right, +z up */
    }

    /* goniometer kinematics against an independent construction:
     * X_W = Rz(A) [q + Ra(B + b0) (X_L + o - q)], X_C = Rc X_W + t */
    double worst_kin = 0, worst_line = 0;
    for (int k = 0; k < 50; k++) {
        cls_rig rig;
        random_rig(&rig, &r);
        const double *p = rig.p;
        double A = -90 + 180 * cls_rng_uniform(&r), B = -180 + 360 * cls_rng_uniform(&r);
        double X[3] = {0.05 * gauss(&r), 0.05 * gauss(&r), 0.05 * gauss(&r)};
        double tau = p[CLS_RIG_INNER_TILT], a[3] = {cos(tau), 0, sin(tau)}, qv[3] = {0, p[CLS_RIG_INNER_OFFSET], 0};
        double v[3], w[3], ez[3] = {0, 0, 1};
        for (int i = 0; i < 3; i++) v[i] = X[i] + p[CLS_RIG_LAMP_X + i] - qv[i];
        rotate(a, B * CLS_PI / 180 + p[CLS_RIG_INNER_ZERO], v, w);
        for (int i = 0; i < 3; i++) w[i] += qv[i];
        rotate(ez, A * CLS_PI / 180, w, v);
        double Rc[9], xc[3];
        cls_rotation_from_vector(&p[CLS_RIG_CAM_RX], Rc);
        matvec(Rc, v, xc);
        for (int i = 0; i < 3; i++) xc[i] += p[CLS_RIG_CAM_TX + i];
        double Rl[9], tl[3], yc[3];
        cls_rig_lamp_to_camera(p, A, B, Rl, tl);
        matvec(Rl, X, yc);
        for (int i = 0; i < 3; i++) worst_kin = fmax(worst_kin, fabs(yc[i] + tl[i] - xc[i]));
        /* the pixel line of the point's pixel passes through the point and points to the camera */
        double px, py;
        if (cls_rig_project(p, A, B, cls_v3(X[0], X[1], X[2]), &px, &py)) {
            cls_vec3 o, wl;
            CHECK(cls_rig_pixel_line(p, A, B, px, py, &o, &wl));
            cls_vec3 xl = cls_v3(X[0], X[1], X[2]);
            cls_vec3 to_cam = cls_v3_norm(cls_v3_sub(o, xl));
            worst_line = fmax(worst_line, cls_v3_len(cls_v3_sub(to_cam, wl)));
        }
    }
    printf("kinematics vs independent construction: %.3g m; pixel line through the point: %.3g\n", worst_kin, worst_line);
    CHECK(worst_kin < 1e-14);
    CHECK(worst_line < 1e-10);

    /* the angles for a wanted lamp-frame direction put the nominal camera there */
    double worst_ang = 0;
    for (int k = 0; k < 500; k++) {
        cls_vec3 v = cls_v3_norm(cls_v3(gauss(&r), gauss(&r), gauss(&r)));
        if (k == 0) v = cls_v3(0, 0, 1);
        if (k == 1) v = cls_v3(1, 0, 0);
        if (k == 2) v = cls_v3(0, 0, -1);
        double A, B;
        cls_gonio_angles_for_direction(v, &A, &B);
        CHECK(A >= -90 && A <= 90 && B > -180 && B <= 180);
        cls_rig rig;
        cls_rig_nominal(&rig, 640, 480, 800, 0.8);
        cls_vec3 c = cls_v3_norm(cls_rig_camera_in_lamp(rig.p, A, B));
        worst_ang = fmax(worst_ang, cls_v3_len(cls_v3_sub(c, v)));
    }
    printf("camera direction from the goniometer angles: %.3g\n", worst_ang);
    CHECK(worst_ang < 1e-12);

    /* parameter names: 23, unique, indexable */
    for (int i = 0; i < CLS_RIG_COUNT; i++) {
        CHECK(cls_rig_param_name(i) != NULL);
        CHECK(cls_rig_param_index(cls_rig_param_name(i)) == i);
    }
    CHECK(cls_rig_param_name(CLS_RIG_COUNT) == NULL);
    CHECK(cls_rig_param_index("no_such_parameter") == -1);
    return t_report("test_camera");
}
