/* fuzz_calib.c — the calibration file reader (calibrate/calib_file.c: JSON, names,
 * finiteness, format version, the covariance); on success the rig is used as the resampler
 * uses it (a pixel unprojected, a lamp point projected). */
#include "cls_calibrate.h"
#include "fuzz_util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    cls_ctx *ctx = fuzz_ctx();
    cls_rig rig;
    int ok = cls_calib_read(&rig, ctx, fuzz_write("calibration.json", data, size)) == CLS_OK;
    if (ok) {
        cls_vec3 d;
        double px, py;
        double s = cls_calib_camera_distance(&rig);
        if (cls_cam_unproject(rig.p, rig.width / 2.0, rig.height / 3.0, &d)) s += d.x;
        if (cls_rig_project(rig.p, 30, 45, (cls_vec3){0.01, 0.02, 0.03}, &px, &py)) s += px + py;
        fuzz_sink += s;
    }
    fuzz_done(ctx, ok);
    return 0;
}
