/* solve_ceres.cpp — the Ceres adapter of the calibrate module: the one joint least-squares
 * problem over the 20 geometric parameters of the rig, and its covariance
 * (docs/CALIBRATION.md, "The joint problem").
 *
 * Every residual goes through core's model (cls_rig_project): the adapter never restates
 * it. The model is plain C, not templated on Ceres's Jet type, so its derivatives are central
 * differences (ceres::NumericDiffCostFunction). Ceres solves in scaled units (px, percent of
 * distortion, mrad, mm), which keeps the normal matrix well conditioned for the covariance's
 * rank test and puts each numeric-difference step (relative 1e-6, at least 1.5e-8) well above
 * rounding noise. No state outside the call: thread-safe; every exception becomes a status. */
#include "cls_calibrate.h"

#include <ceres/ceres.h>
#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <new>
#include <string>
#include <vector>

namespace {

/* Parameter blocks, in CLS_RIG_* order: intrinsics + distortion, camera pose, goniometer
 * (tilt, offset, zero), lamp offset. */
constexpr int kIntr = 8, kPose = 6, kGonio = 3, kLamp = 3;
constexpr int kOff[4] = {0, kIntr, kIntr + kPose, kIntr + kPose + kGonio};
static_assert(kIntr + kPose + kGonio + kLamp == CLS_RIG_GEOM_COUNT, "blocks cover the geometry");

/* Solver unit of each parameter, in its own unit: value_solver = value / unit. */
constexpr double kUnit[CLS_RIG_GEOM_COUNT] = {
    1.0, 1.0, 1.0, 1.0,             /* fx, fy, cx, cy: px */
    1e-2, 1e-2, 1e-2, 1e-2,         /* k1, k2, p1, p2: percent */
    1e-3, 1e-3, 1e-3,               /* camera rotation: mrad */
    1e-3, 1e-3, 1e-3,               /* camera translation: mm */
    1e-3, 1e-3, 1e-3,               /* inner tilt mrad, offset mm, zero mrad */
    1e-3, 1e-3, 1e-3,               /* lamp offset: mm */
};

constexpr double kHuberPx = 1.0;
constexpr double kMinRcondNorm = 1e-6;  /* of the column-normalised Jacobian */
constexpr double kMinRcondJtJ = 1e-14;  /* of J^T J, Ceres's own test (its default) */

/* One corner of one view: (projected - observed) through core's model. */
struct CornerResidual {
    const double *fixed; /* the rig's full parameter vector (photometric entries unused) */
    double a_deg, b_deg;
    cls_vec3 xl;
    double ox, oy;

    bool operator()(const double *intr, const double *pose, const double *gonio, const double *lamp,
                    double *r) const {
        double p[CLS_RIG_COUNT];
        std::memcpy(p, fixed, sizeof p);
        const double *blk[4] = {intr, pose, gonio, lamp};
        const int len[4] = {kIntr, kPose, kGonio, kLamp};
        for (int b = 0; b < 4; b++)
            for (int k = 0; k < len[b]; k++) p[kOff[b] + k] = blk[b][k] * kUnit[kOff[b] + k];
        double px, py;
        if (!cls_rig_project(p, a_deg, b_deg, xl, &px, &py)) return false;
        r[0] = px - ox;
        r[1] = py - oy;
        return std::isfinite(r[0]) && std::isfinite(r[1]);
    }
};

using CornerCost = ceres::NumericDiffCostFunction<CornerResidual, ceres::CENTRAL, 2, kIntr, kPose, kGonio, kLamp>;

struct Corner {
    double a_deg, b_deg;
    cls_vec3 xl;
    double ox, oy;
};

cls_vec3 board_to_lamp(const cls_calib_target *tg, int i, int j) {
    double xb = i * tg->square_m, yb = j * tg->square_m;
    const double *R = tg->R;
    return cls_v3(R[0] * xb + R[1] * yb + tg->t[0], R[3] * xb + R[4] * yb + tg->t[1],
                  R[6] * xb + R[7] * yb + tg->t[2]);
}

/* How well the Jacobian (solver units) resolves the parameters, from the eigenvalues of
 * N = J^T J: the reciprocal condition number of N itself (Ceres's own rank test) and that of
 * J after normalising its columns (sqrt of the eigenvalue ratio of D^-1 N D^-1, D = sqrt
 * diag N), which compares parameters on an equal footing; and the parameters the data
 * resolve worst: the components of the eigenvector of the smallest eigenvalue over 0.3. */
struct Conditioning {
    double rcond_jtj = 0, rcond_norm = 0;
    std::string weakest;
};

bool conditioning(ceres::Problem &problem, const std::vector<double *> &blocks, Conditioning *out) {
    ceres::Problem::EvaluateOptions eo;
    eo.parameter_blocks = blocks;
    eo.apply_loss_function = true; /* as ceres::Covariance sees it */
    ceres::CRSMatrix crs;
    double cost = 0;
    if (!problem.Evaluate(eo, &cost, nullptr, nullptr, &crs)) return false;
    const int n = crs.num_cols;
    Eigen::MatrixXd N = Eigen::MatrixXd::Zero(n, n);
    for (int i = 0; i < crs.num_rows; i++) {
        int k0 = crs.rows[(size_t)i], k1 = crs.rows[(size_t)i + 1];
        for (int a = k0; a < k1; a++)
            for (int b = k0; b < k1; b++)
                N(crs.cols[(size_t)a], crs.cols[(size_t)b]) += crs.values[(size_t)a] * crs.values[(size_t)b];
    }
    if (!N.allFinite()) return false;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> raw(N, Eigen::EigenvaluesOnly);
    double lmax = raw.eigenvalues()(n - 1), lmin = raw.eigenvalues()(0);
    out->rcond_jtj = lmax > 0 ? std::max(0.0, lmin) / lmax : 0.0;
    Eigen::VectorXd d = N.diagonal().cwiseSqrt();
    for (int i = 0; i < n; i++)
        if (!(d(i) > 0)) d(i) = 1.0;
    Eigen::MatrixXd Nn = d.cwiseInverse().asDiagonal() * N * d.cwiseInverse().asDiagonal();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Nn);
    double nmax = es.eigenvalues()(n - 1), nmin = es.eigenvalues()(0);
    out->rcond_norm = nmax > 0 ? std::sqrt(std::max(0.0, nmin) / nmax) : 0.0;
    Eigen::VectorXd v = es.eigenvectors().col(0);
    int order[CLS_RIG_GEOM_COUNT];
    for (int i = 0; i < n; i++) order[i] = i;
    std::sort(order, order + n, [&](int a, int b) { return std::abs(v(a)) > std::abs(v(b)); });
    for (int k = 0; k < n && k < 4; k++) {
        if (k > 0 && std::abs(v(order[k])) < 0.3) break;
        if (k > 0) out->weakest += ", ";
        out->weakest += cls_rig_param_name(order[k]);
    }
    return true;
}

/* The starting rig, the target and the observations are usable at all. */
cls_status check_inputs(const cls_rig *rig, cls_ctx *ctx, const cls_calib_target *tg, size_t n_obs, const cls_calib_obs *obs) {
    for (int i = 0; i < CLS_RIG_COUNT; i++)
        if (!std::isfinite(rig->p[i]))
            return cls_error(ctx, CLS_ERR_USAGE, nullptr, 0, "cls_calib_solve: starting parameter %s is not finite",
                             cls_rig_param_name(i));
    if (!(tg->cols >= 2 && tg->rows >= 2 && tg->square_m > 0 && std::isfinite(tg->square_m)))
        return cls_error(ctx, CLS_ERR_USAGE, nullptr, 0, "cls_calib_solve: the target needs at least 2 x 2 corners and a positive square size");
    for (int k = 0; k < 9; k++)
        if (!std::isfinite(tg->R[k]) || (k < 3 && !std::isfinite(tg->t[k])))
            return cls_error(ctx, CLS_ERR_USAGE, nullptr, 0, "cls_calib_solve: the target's pose in the lamp frame is not finite");
    if (n_obs > 0 && !obs) return cls_error(ctx, CLS_ERR_USAGE, nullptr, 0, "cls_calib_solve: NULL observations");
    return CLS_OK;
}

/* Usable corners: finite angles and coordinates; a view counts with at least 4. Returns the
 * number of views that count. */
size_t usable_corners(const cls_calib_target *tg, size_t n_obs, const cls_calib_obs *obs, std::vector<Corner> &corners) {
    size_t n_views = 0;
    for (size_t v = 0; v < n_obs; v++) {
        const cls_calib_obs &o = obs[v];
        if (!o.corners || !std::isfinite(o.outer_deg) || !std::isfinite(o.inner_deg)) continue;
        size_t before = corners.size();
        for (int j = 0; j < tg->rows; j++)
            for (int i = 0; i < tg->cols; i++) {
                double x = o.corners[2 * (j * tg->cols + i)], y = o.corners[2 * (j * tg->cols + i) + 1];
                if (std::isfinite(x) && std::isfinite(y))
                    corners.push_back(Corner{o.outer_deg, o.inner_deg, board_to_lamp(tg, i, j), x, y});
            }
        if (corners.size() - before >= 4) n_views++;
        else corners.resize(before);
    }
    return n_views;
}

/* Levenberg-Marquardt (dense QR, one thread: the same answer every run), its summary into
 * the report; an error unless it converged. */
cls_status run_solver(cls_ctx *ctx, ceres::Problem &problem, cls_calib_solve_report *rep) {
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = 100;
    so.function_tolerance = 1e-12;
    so.parameter_tolerance = 1e-12;
    so.gradient_tolerance = 1e-12;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    ceres::Solver::Summary sum;
    ceres::Solve(so, &problem, &sum);

    if (rep) {
        rep->iterations = sum.iterations.empty() ? 0 : (int)sum.iterations.size() - 1;
        rep->initial_cost = sum.initial_cost;
        rep->final_cost = sum.final_cost;
        std::string msg = sum.message.substr(0, sum.message.find('.'));
        std::snprintf(rep->termination, sizeof rep->termination, "%s: %s",
                      ceres::TerminationTypeToString(sum.termination_type), msg.c_str());
    }
    if (sum.termination_type != ceres::CONVERGENCE && sum.termination_type != ceres::USER_SUCCESS)
        return cls_error(ctx, CLS_ERR_INPUT, nullptr, 0,
                         "the calibration did not converge after %d iterations (%s: %s) — check the corner "
                         "detections and the nominal rig", (int)sum.iterations.size() - 1,
                         ceres::TerminationTypeToString(sum.termination_type), sum.message.c_str());
    return CLS_OK;
}

/* Covariance: (J^T J)^-1 by SVD (so a rank deficiency is detected rather than hidden), scaled
 * by the residual variance ssr / (m - n), in the rig's units, into C. */
cls_status rig_covariance(cls_ctx *ctx, ceres::Problem &problem, const std::vector<double *> &blocks, const Conditioning &cond,
                          double ssr, size_t m, size_t n, double *C) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = 0;
    co.min_reciprocal_condition_number = kMinRcondJtJ;
    co.apply_loss_function = true;
    co.num_threads = 1;
    ceres::Covariance covariance(co);
    std::vector<const double *> cblocks(blocks.begin(), blocks.end());
    if (!covariance.Compute(cblocks, &problem) || !covariance.GetCovarianceMatrix(cblocks, C))
        return cls_error(ctx, CLS_ERR_INPUT, nullptr, 0,
                         "the covariance is rank-deficient: Ceres cannot invert the normal matrix; %s is resolved worst "
                         "(reciprocal condition %.2g) — spread the views over both goniometer angles",
                         cond.weakest.c_str(), cond.rcond_norm);
    const double s2 = ssr / (double)(m - n);
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++)
        for (int j = 0; j < CLS_RIG_GEOM_COUNT; j++) {
            double v = C[i * CLS_RIG_GEOM_COUNT + j] * kUnit[i] * kUnit[j] * s2;
            if (!std::isfinite(v))
                return cls_error(ctx, CLS_ERR_INTERNAL, nullptr, 0, "the covariance of %s is not finite — this is a bug in cls",
                                 cls_rig_param_name(i));
            C[i * CLS_RIG_GEOM_COUNT + j] = v;
        }
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++)
        if (!(C[i * CLS_RIG_GEOM_COUNT + i] >= 0))
            return cls_error(ctx, CLS_ERR_INTERNAL, nullptr, 0, "negative variance of %s — this is a bug in cls",
                             cls_rig_param_name(i));
    return CLS_OK;
}

cls_status solve(cls_rig *rig, cls_ctx *ctx, const cls_calib_target *tg, size_t n_obs,
                 const cls_calib_obs *obs, cls_calib_solve_report *rep) {
    cls_status st0 = check_inputs(rig, ctx, tg, n_obs, obs);
    if (st0) return st0;
    std::vector<Corner> corners;
    size_t n_views = usable_corners(tg, n_obs, obs, corners);
    if (rep) {
        rep->n_views = n_views;
        rep->n_points = corners.size();
    }
    if (n_views < 6)
        return cls_error(ctx, CLS_ERR_INPUT, nullptr, 0,
                         "only %zu target views usable; need at least 6 — the target must be found in more views, "
                         "spread over both goniometer angles", n_views);
    const size_t m = 2 * corners.size(), n = CLS_RIG_GEOM_COUNT;
    if (m <= n)
        return cls_error(ctx, CLS_ERR_INPUT, nullptr, 0, "%zu residuals cannot determine %zu parameters", m, n);

    /* Parameter blocks in solver units, started from rig->p. */
    double x[CLS_RIG_GEOM_COUNT];
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++) x[i] = rig->p[i] / kUnit[i];
    std::vector<double *> blocks = {x + kOff[0], x + kOff[1], x + kOff[2], x + kOff[3]};

    ceres::Problem problem; /* owns the cost functions and the (shared) loss */
    ceres::LossFunction *loss = new ceres::HuberLoss(kHuberPx);
    for (const Corner &c : corners) {
        auto *fn = new CornerResidual{rig->p, c.a_deg, c.b_deg, c.xl, c.ox, c.oy};
        problem.AddResidualBlock(new CornerCost(fn), loss, blocks[0], blocks[1], blocks[2], blocks[3]);
    }
    /* A corner the starting rig cannot project (behind the camera) makes the start unusable. */
    {
        double cost0 = 0;
        if (!problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost0, nullptr, nullptr, nullptr) ||
            !std::isfinite(cost0))
            return cls_error(ctx, CLS_ERR_INPUT, nullptr, 0,
                             "the starting rig cannot project every target corner — check the nominal camera pose and the angles");
    }

    cls_status st = run_solver(ctx, problem, rep);
    if (st) return st;

    /* Residuals of the solution, through the model, without the loss. */
    double p[CLS_RIG_COUNT];
    std::memcpy(p, rig->p, sizeof p);
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++) p[i] = x[i] * kUnit[i];
    double ssr = 0, maxr = 0;
    for (const Corner &c : corners) {
        double px, py;
        if (!cls_rig_project(p, c.a_deg, c.b_deg, c.xl, &px, &py))
            return cls_error(ctx, CLS_ERR_INPUT, nullptr, 0, "the solved rig puts a target corner behind the camera — the solution is unusable");
        double r2 = (px - c.ox) * (px - c.ox) + (py - c.oy) * (py - c.oy);
        ssr += r2;
        if (r2 > maxr) maxr = r2;
    }
    double rms = std::sqrt(ssr / (double)m); /* per coordinate: comparable with the per-axis noise */
    if (rep) {
        rep->rms_px = rms;
        rep->max_px = std::sqrt(maxr);
    }
    /* Rank test first, on the Jacobian itself: a column-normalised reciprocal condition
     * under 1e-6 means a parameter the views do not resolve (an exact degeneracy shows as
     * 1e-8 or less, the noise floor of the numeric derivatives; a sound set of views gives
     * about 1e-3). Testing here also keeps Ceres from
     * logging its own complaint to stderr. */
    Conditioning cond;
    if (!conditioning(problem, blocks, &cond))
        return cls_error(ctx, CLS_ERR_INPUT, nullptr, 0, "the Jacobian of the solved rig is not finite — the solution is unusable");
    if (cond.rcond_norm < kMinRcondNorm || cond.rcond_jtj < 10 * kMinRcondJtJ)
        return cls_error(ctx, CLS_ERR_INPUT, nullptr, 0,
                         "the covariance is rank-deficient: the views cannot resolve %s (reciprocal condition %.2g) — "
                         "spread the views over both goniometer angles", cond.weakest.c_str(), cond.rcond_norm);

    double C[CLS_RIG_GEOM_COUNT * CLS_RIG_GEOM_COUNT];
    if ((st = rig_covariance(ctx, problem, blocks, cond, ssr, m, n, C))) return st;

    /* Success: only now is the rig changed. */
    for (int i = 0; i < CLS_RIG_GEOM_COUNT; i++) {
        rig->p[i] = p[i];
        rig->sigma[i] = std::sqrt(C[i * CLS_RIG_GEOM_COUNT + i]);
    }
    std::memcpy(rig->cov, C, sizeof C);
    return CLS_OK;
}

} // namespace

extern "C" cls_status cls_calib_solve(cls_rig *rig, cls_ctx *ctx, const cls_calib_target *tg, size_t n_obs,
                                      const cls_calib_obs *obs, cls_calib_solve_report *rep) {
    if (!rig || !tg) return cls_error(ctx, CLS_ERR_USAGE, nullptr, 0, "cls_calib_solve: NULL rig or target");
    if (rep) std::memset(rep, 0, sizeof *rep);
    try {
        auto t0 = std::chrono::steady_clock::now();
        cls_status st = solve(rig, ctx, tg, n_obs, obs, rep);
        if (rep) rep->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        return st;
    } catch (const std::bad_alloc &) {
        return cls_error(ctx, CLS_ERR_NOMEM, nullptr, 0, "out of memory in the calibration solve");
    } catch (const std::exception &e) {
        return cls_error(ctx, CLS_ERR_INTERNAL, nullptr, 0, "the calibration solve failed: %s — this is a bug in cls or Ceres", e.what());
    } catch (...) {
        return cls_error(ctx, CLS_ERR_INTERNAL, nullptr, 0, "the calibration solve failed with an unknown exception — this is a bug in cls or Ceres");
    }
}
