#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/estimation/ransac.h"
#include "citymatch/eval/benchmark_runner.h"
#include "citymatch/geometry/homography_math.h"

namespace citymatch {

// The RANSAC thresholds swept when --ransac-th is -1 (glue-factory's list).
const std::vector<double>& HPatchesSweepThresholds();

// The HPatches protocol (PROTOCOLS.md) on the common EvalOptions; the
// resize (short side 480 px), the 1024-keypoint budget and the absence of a
// mask come from ProtocolMethodOptions.
struct HPatchesEvalOptions : EvalOptions {
  std::string subset;                // "", "i" or "v"
  double ransac_th = -1.0;           // -1: sweep HPatchesSweepThresholds(), report the best
  std::string estimator = "opencv";  // "opencv" (RANSAC) or "magsac" (USAC_MAGSAC)
};

struct HPatchesPairOptions {
  std::vector<double> thresholds = {3.0};  // one robust estimate per threshold
  RobustEstimator estimator = RobustEstimator::kRansac;
};

// The per-pair metrics of one pair from the method's matches (keypoints in
// original resolution plus the method's resize scales), the original H_1_q
// and the original size of image 0. Everything is computed in the resized
// images, as glue-factory does: keypoints via ToResizedResolution, the GT H
// via ResizeHomography, the corner error on the resized image 0. Record
// keys: num_keypoints0/1, num_keypoints (their mean), num_matches,
// prec@1px, prec@3px (0 without matches), H_error_dlt, image0_size
// (resized), and "ransac": {"<th>": {H_error_ransac, ransac_inl,
// ransac_inl%, ransac_success}} per threshold; time_extract_s,
// time_match_s, time_s. Failed estimates have error +inf, stored as null.
nlohmann::json EvaluateHPatchesPair(const PairMatches& pm,
                                    const Eigen::Matrix3d& query_from_reference, int width0,
                                    int height0, const HPatchesPairOptions& options);

// glue-factory's HPatches aggregation over the records of EvaluateHPatchesPair:
// AUC@1/3/5 px of the corner errors over all pairs (null = +inf), the
// threshold with the largest H_error_ransac_mAA (the first on ties), and the
// MEDIAN over pairs of prec@1px/@3px, num_keypoints, num_matches,
// ransac_inl, ransac_inl% (and of the errors: mH_error_dlt,
// mH_error_ransac). Unlike glue-factory nothing is rounded (it rounds the
// medians to 3 and the AUCs to 4 decimals); H_error_dlt_mAA, the mean of
// the three DLT AUCs, is ours. With several thresholds also
// sweep_H_error_ransac_mAA. time_per_pair_s is the mean of time_s.
nlohmann::json SummarizeHPatches(const std::vector<nlohmann::json>& records,
                                 const std::vector<double>& thresholds);

// The summary keys in their report order.
const std::vector<std::string>& HPatchesSummaryKeys();

// Evaluates a method on HPatches with RunEval (image 1 of a sequence is
// extracted once for its five pairs; pictures show the RANSAC inliers at
// the reported threshold in green).
EvalResult RunHPatchesEval(const HPatchesEvalOptions& options);

// A text table, one row per summary (values rounded to 4 decimals here only).
std::string FormatHPatchesTable(const std::vector<nlohmann::json>& summaries);

}  // namespace citymatch
