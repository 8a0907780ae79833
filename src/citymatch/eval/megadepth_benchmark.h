#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/eval/pair_runner.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/matching/method.h"

namespace citymatch {

// MegaDepth-1500 protocol on calibrated pairs (PROTOCOLS.md, glue-factory's
// eval/megadepth1500.py). Like the reference, everything is evaluated in the
// RESIZED images: keypoints are mapped to the resized resolution and K is
// scaled with K' = diag(sx, sy, 1) K. The reference resizes every image so
// its long side is `resize`, upscaling small ones too (the 640x480 temple
// images become 1600x1200), and so does this benchmark.
struct MegaDepthEvalOptions {
  // On-disk feature and match cache shared across runs (the CLI passes
  // DefaultFeatureCacheDir()); empty: memory only.
  std::string cache_dir;
  std::string data_dir;                        // holds images/ and the pairs file
  std::string pairs = "pairs_calibrated.txt";  // relative to data_dir unless absolute
  std::string method;
  std::string out_dir;               // empty: write nothing, no resume
  double ransac_th = -1.0;           // px; -1: sweep RelativePoseSweepThresholds()
  int resize = -1;  // long side; 0 keeps the size; -1: the method's reference (1600, LoFTR 1024)
  std::map<std::string, std::string> method_settings;  // --set KEY=VALUE
  std::string estimator = "opencv";  // "opencv" (RANSAC) or "magsac"
  int jobs = 0;                      // <= 0: number of cores
  bool overwrite = false;            // recompute stored records
  int max_pairs = 0;                 // 0: all
  bool progress = true;
};

struct MegaDepthEvalResult {
  nlohmann::json summary;             // summary.json
  std::vector<nlohmann::json> pairs;  // pairs.jsonl, in pair order
};

// Epipolar error of normalised correspondences (x = K^-1 p, homogeneous
// z = 1) under E = [t]x R: |x1^T E x0| (1/|(E x0)_12| + 1/|(E^T x1)_12|) / 2,
// where each squared norm is clamped to >= 1e-6 as glue-factory does.
double SymmetricEpipolarDistance(const Eigen::Vector2d& x0, const Eigen::Vector2d& x1,
                                 const Eigen::Matrix3d& E);

// Essential matrix [t]x R of T_0to1.
Eigen::Matrix3d EssentialFromPose(const Rigid3d& cam1_from_cam0);

// The reference translation error: angle between t_est and t_gt in degrees
// (the norm product clipped at 1e-10, so a zero vector gives 90), folded to
// min(e, 180 - e) because E fixes t only up to sign.
double TranslationAngleErrorFolded(const Eigen::Vector3d& t_est, const Eigen::Vector3d& t_gt);

// Scales intrinsics with a resize: K' = diag(sx, sy, 1) K.
Eigen::Matrix3d ScaleIntrinsics(const Eigen::Matrix3d& K, double scale_x, double scale_y);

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
                                     const std::string& estimator);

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


// The MethodOptions of the benchmark: long side `resize` (-1: the method's
// reference size), 2048 keypoints, no black/white mask, the --set settings.
MethodOptions MegaDepthMethodOptions(const MegaDepthEvalOptions& options);

// "0.5", "1", "1.5", ... (the keys of a record's "poses").
std::string FormatMegaDepthThreshold(double th);

// Runs the benchmark (RunPairs: parallel, stored records, resume; features
// shared across pairs through a FeatureCache under OUT/features). Writes
// OUT/summary.json and OUT/pairs.jsonl atomically when out_dir is set.
MegaDepthEvalResult RunMegaDepthEval(const MegaDepthEvalOptions& options);

// Match pictures of the first n pairs: the matches of the run (features
// from OUT/features) with the essential-matrix inliers at th px in green.
std::vector<PairPicture> MegaDepthPairPictures(const MegaDepthEvalOptions& options, int n,
                                               double th);

// The summary keys in report order.
const std::vector<std::string>& MegaDepthSummaryKeys();

// A text table, one row per summary.
std::string FormatMegaDepthTable(const std::vector<nlohmann::json>& summaries);

}  // namespace citymatch
