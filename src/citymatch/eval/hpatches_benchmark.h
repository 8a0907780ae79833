#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "citymatch/eval/pair_runner.h"
#include <string>
#include <vector>

#include "citymatch/matching/method.h"

namespace citymatch {

// The RANSAC thresholds swept when --ransac-th is -1 (glue-factory's list).
const std::vector<double>& HPatchesSweepThresholds();

struct HPatchesEvalOptions {
  // On-disk feature and match cache shared across runs (the CLI passes
  // DefaultFeatureCacheDir()); empty: memory only.
  std::string cache_dir;
  std::string data_dir;  // holds hpatches-sequences-release/ (or is it)
  std::string method;
  std::string subset;                // "", "i" or "v"
  std::string out_dir;               // empty: write nothing, no resume
  double ransac_th = -1.0;           // -1: sweep HPatchesSweepThresholds(), report the best
  std::string estimator = "opencv";  // "opencv" (RANSAC) or "magsac" (USAC_MAGSAC)
  int jobs = 0;                      // <= 0: number of cores
  bool overwrite = false;            // recompute stored records
  bool progress = true;
  // PROTOCOLS.md: short side 480 px, 1024 keypoints, no black/white mask.
  int resize = 480;
  int max_keypoints = 1024;
  std::map<std::string, std::string> method_settings;  // --set KEY=VALUE
};

struct HPatchesEvalResult {
  nlohmann::json summary;             // the keys of summary.json
  std::vector<nlohmann::json> pairs;  // one record per pair (pairs.jsonl)
};

// S1 H S0^-1 with S = diag(scale_x, scale_y, 1): the GT homography between
// the resized images, exactly as glue-factory corrects it.
Eigen::Matrix3d ResizeHomography(const Eigen::Matrix3d& image1_from_image0, double scale0_x,
                                 double scale0_y, double scale1_x, double scale1_y);

struct HPatchesPairOptions {
  std::vector<double> thresholds = {3.0};  // one robust estimate per threshold
  std::string estimator = "opencv";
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

// Evaluates a method on HPatches (PROTOCOLS.md) with RunPairs (parallel,
// stored records, resume) and a FeatureCache (image 1 of a sequence is
// extracted once for its five pairs). Writes OUT/summary.json and
// OUT/pairs.jsonl atomically when out_dir is set.
HPatchesEvalResult RunHPatchesEval(const HPatchesEvalOptions& options);

// Match pictures of the first n pairs: the matches of the run (features
// from OUT/features) with the RANSAC inliers at threshold th in green.
std::vector<PairPicture> HPatchesPairPictures(const HPatchesEvalOptions& options, int n,
                                              double th);

// A text table, one row per summary (values rounded to 4 decimals here only).
std::string FormatHPatchesTable(const std::vector<nlohmann::json>& summaries);

}  // namespace citymatch
