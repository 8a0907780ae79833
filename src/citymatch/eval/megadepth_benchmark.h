#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/estimation/ransac.h"
#include "citymatch/eval/benchmark_runner.h"
#include "citymatch/geometry/epipolar.h"
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// MegaDepth-1500 protocol on calibrated pairs (PROTOCOLS.md, glue-factory's
// eval/megadepth1500.py). Like the reference, everything is evaluated in the
// RESIZED images: keypoints are mapped to the resized resolution and K is
// scaled with K' = diag(sx, sy, 1) K. The reference resizes every image so
// its long side is `resize`, upscaling small ones too (the 640x480 temple
// images become 1600x1200), and so does this benchmark.
struct MegaDepthEvalOptions : EvalOptions {
  std::string pairs = "pairs_calibrated.txt";  // relative to data_dir unless absolute
  double ransac_th = -1.0;                     // px; -1: sweep RelativePoseSweepThresholds()
  std::string estimator = "opencv";            // "opencv" (RANSAC) or "magsac"
};

// Evaluates one pair (pure; thread-safe). `pm` holds original-resolution
// keypoints and the method's resize scales; K0, K1 are the original
// intrinsics. The record holds num_keypoints{0,1,}, num_matches,
// epi_prec@1e-4/5e-4/1e-3 and "poses": one object per threshold, keyed by
// FormatMegaDepthThreshold(th), with ransac_th, success, rotation_error,
// translation_error (folded), rel_pose_error = max of both (null = +inf on
// failure), ransac_inl, ransac_inl% (inliers / matches), R, t.
nlohmann::json EvaluateMegaDepthPair(const PairMatches& pm, const Eigen::Matrix3d& K0,
                                     const Eigen::Matrix3d& K1, const Rigid3d& cam1_from_cam0,
                                     const std::vector<double>& thresholds,
                                     RobustEstimator estimator);

// glue-factory's aggregation over records of EvaluateMegaDepthPair. Per
// threshold: AUC@5/10/20 deg of rel_pose_error and their mean (mAA); the
// best threshold maximises the mAA of the AUCs rounded to 4 decimals (the
// reference rounds inside cal_error_auc; the first wins ties), and its
// UNROUNDED AUCs are reported. mepi_prec@*, mnum_keypoints, mnum_matches
// are MEANS over pairs; mransac_inl, mransac_inl% and mrel_pose_error are
// MEDIANS (the reference's eval_poses takes np.median for the pose keys).
// Nothing is rounded (the reference rounds the m* keys to 3 decimals).
// With several thresholds, `sweep_rel_pose_error_mAA` lists each mAA.
nlohmann::json SummarizeMegaDepth(const std::vector<nlohmann::json>& records,
                                  const std::vector<double>& thresholds);

// Runs the benchmark with RunEval (pictures: the essential-matrix inliers
// at the reported threshold in green).
EvalResult RunMegaDepthEval(const MegaDepthEvalOptions& options);

// The summary keys in report order.
const std::vector<std::string>& MegaDepthSummaryKeys();

// A text table, one row per summary.
std::string FormatMegaDepthTable(const std::vector<nlohmann::json>& summaries);

}  // namespace citymatch
