/* corners_cv.cpp — the OpenCV adapter of the calibrate module: finds the chessboard's inner
 * corners in a dark-subtracted float image (docs/CALIBRATION.md, "Detection").
 *
 * The float image is scaled to 8 bits between robust percentiles for the detector
 * (cv::findChessboardCorners, a few ms; cv::findChessboardCornersSB, about 100 ms, when
 * that fails), then every corner is refined by cv::cornerSubPix on the float image itself,
 * lightly smoothed. The detector does not know which
 * corner is the board's origin; the nominal rig and the view's goniometer angles predict
 * where corner 0 and corner cols-1 should fall, and of the four orderings a rectangular grid
 * admits (as found, reversed, rows flipped, columns flipped) the one closest to that
 * prediction wins. No state outside the call: thread-safe; every exception becomes "not
 * found". */
#include "cls_calibrate.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace {

/* Value at fraction q (0..1) of the sorted finite samples (sorted in place). */
double quantile(std::vector<float> &v, double q) {
    size_t k = (size_t)(q * (double)(v.size() - 1));
    std::nth_element(v.begin(), v.begin() + (long)k, v.end());
    return v[k];
}

/* Lamp-frame position of board corner (i, j). */
cls_vec3 board_to_lamp(const cls_calib_target *tg, int i, int j) {
    double xb = i * tg->square_m, yb = j * tg->square_m;
    const double *R = tg->R;
    return cls_v3(R[0] * xb + R[1] * yb + tg->t[0], R[3] * xb + R[4] * yb + tg->t[1],
                  R[6] * xb + R[7] * yb + tg->t[2]);
}

int find_corners(const cls_image *im, const cls_calib_target *tg, const cls_rig *nominal,
                 double outer_deg, double inner_deg, double *corners) {
    if (!im || !im->data || !tg || !nominal || !corners) return 0;
    if (im->w < 16 || im->h < 16 || tg->cols < 2 || tg->rows < 2 || !(tg->square_m > 0)) return 0;
    const int W = im->w, H = im->h, cols = tg->cols, rows = tg->rows, n = cols * rows;

    /* Robust range of the finite pixels: every 3rd pixel is plenty for two percentiles. */
    std::vector<float> samp;
    samp.reserve((size_t)W * (size_t)H / 3 + 1);
    for (size_t k = 0; k < (size_t)W * (size_t)H; k += 3)
        if (std::isfinite(im->data[k])) samp.push_back(im->data[k]);
    if (samp.size() < 100) return 0;
    double lo = quantile(samp, 0.01), hi = quantile(samp, 0.99);
    if (!(hi > lo)) return 0;

    /* The float copy the refinement sees (non-finite pixels at the low level) and the 8-bit
     * copy the detector sees. */
    cv::Mat f32(H, W, CV_32F), u8(H, W, CV_8U);
    const double gain = 255.0 / (hi - lo);
    for (int y = 0; y < H; y++) {
        const float *src = im->data + (size_t)y * (size_t)W;
        float *df = f32.ptr<float>(y);
        unsigned char *du = u8.ptr<unsigned char>(y);
        for (int x = 0; x < W; x++) {
            float v = std::isfinite(src[x]) ? src[x] : (float)lo;
            df[x] = v;
            double s = (v - lo) * gain;
            du[x] = (unsigned char)(s <= 0 ? 0 : s >= 255 ? 255 : (int)(s + 0.5));
        }
    }

    const cv::Size pattern(cols, rows);
    std::vector<cv::Point2f> pts;
    /* FAST_CHECK: without it the classic detector spends seconds on an image without a board. */
    bool found = cv::findChessboardCorners(u8, pattern, pts,
                                           cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK);
    if (!found) {
        pts.clear();
        found = cv::findChessboardCornersSB(u8, pattern, pts, cv::CALIB_CB_NORMALIZE_IMAGE);
    }
    if (!found || (int)pts.size() != n) return 0;

    /* Sub-pixel refinement on the float image, lightly smoothed: a sharp (supersampled, box-
     * filtered) edge makes the gradient condition of cv::cornerSubPix lock towards pixel
     * positions; a Gaussian of 1.5 px keeps the X-junction point-symmetric about the corner
     * (so the estimate stays unbiased) and halves the error on rendered targets
     * (docs/CALIBRATION.md). The window (half-size 5, i.e. 11 x 11) shrinks for small squares. */
    double dmin = INFINITY;
    for (int j = 0; j < rows; j++)
        for (int i = 0; i + 1 < cols; i++) {
            const cv::Point2f &a = pts[(size_t)(j * cols + i)], &b = pts[(size_t)(j * cols + i + 1)];
            dmin = std::min(dmin, (double)std::hypot(a.x - b.x, a.y - b.y));
        }
    for (int j = 0; j + 1 < rows; j++)
        for (int i = 0; i < cols; i++) {
            const cv::Point2f &a = pts[(size_t)(j * cols + i)], &b = pts[(size_t)((j + 1) * cols + i)];
            dmin = std::min(dmin, (double)std::hypot(a.x - b.x, a.y - b.y));
        }
    if (!(dmin >= 6.0)) return 0; /* squares under 6 px: too small to locate */
    int half = std::max(2, std::min(5, (int)(0.3 * dmin)));
    double blur = std::min(1.5, dmin / 10.0);
    cv::Mat smooth;
    cv::GaussianBlur(f32, smooth, cv::Size(0, 0), blur, blur, cv::BORDER_REPLICATE);
    std::vector<cv::Point2f> coarse = pts;
    cv::cornerSubPix(smooth, pts, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 50, 1e-3));
    /* A refinement that wanders off its window found no corner there: distrust the view. */
    for (size_t k = 0; k < pts.size(); k++)
        if (!(std::hypot(pts[k].x - coarse[k].x, pts[k].y - coarse[k].y) <= half)) return 0;

    /* Orientation: predicted pixels of board corners (0, 0) and (cols-1, 0). */
    double e0x, e0y, e1x, e1y;
    if (!cls_rig_project(nominal->p, outer_deg, inner_deg, board_to_lamp(tg, 0, 0), &e0x, &e0y) ||
        !cls_rig_project(nominal->p, outer_deg, inner_deg, board_to_lamp(tg, cols - 1, 0), &e1x, &e1y))
        return 0;
    /* Candidate c maps board (i, j) to detector index: 0 as found, 1 reversed, 2 rows
     * flipped, 3 columns flipped. */
    auto index = [&](int c, int i, int j) {
        switch (c) {
        case 1: return (rows - 1 - j) * cols + (cols - 1 - i);
        case 2: return (rows - 1 - j) * cols + i;
        case 3: return j * cols + (cols - 1 - i);
        default: return j * cols + i;
        }
    };
    int best = 0;
    double best_d = INFINITY;
    for (int c = 0; c < 4; c++) {
        const cv::Point2f &a = pts[(size_t)index(c, 0, 0)], &b = pts[(size_t)index(c, cols - 1, 0)];
        double d = std::hypot(a.x - e0x, a.y - e0y) + std::hypot(b.x - e1x, b.y - e1y);
        if (d < best_d) { best_d = d; best = c; }
    }
    for (int j = 0; j < rows; j++)
        for (int i = 0; i < cols; i++) {
            const cv::Point2f &q = pts[(size_t)index(best, i, j)];
            if (!std::isfinite(q.x) || !std::isfinite(q.y)) return 0;
            corners[2 * (j * cols + i)] = q.x;
            corners[2 * (j * cols + i) + 1] = q.y;
        }
    return 1;
}

} // namespace

extern "C" int cls_calib_find_corners(const cls_image *im, const cls_calib_target *tg, const cls_rig *nominal,
                                      double outer_deg, double inner_deg, double *corners) {
    try {
        return find_corners(im, tg, nominal, outer_deg, inner_deg, corners);
    } catch (...) {
        return 0; /* cv::Exception, std::bad_alloc: the corners were not found */
    }
}
