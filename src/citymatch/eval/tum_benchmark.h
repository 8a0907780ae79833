#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/matching/method.h"

namespace citymatch {

// What a picture of one evaluated pair needs (see TumEvalOptions::visualize).
struct TumPairDetail {
  int index = 0;
  std::string facade_image;  // full paths
  std::string camera_image;
  const PairMatches* matches = nullptr;               // original-resolution keypoints
  const std::vector<Eigen::Vector3d>* world = nullptr;  // world point of each match
  Camera camera;
  Rigid3d cam_from_world_gt;
  const nlohmann::json* record = nullptr;
};

struct TumEvalOptions {
  std::string data_dir;
  std::string pairs = "pairs.txt";  // relative to data_dir unless absolute
  std::string method;
  std::string out_dir;              // empty: write nothing
  double ransac_th = 10.0;          // -1: sweep AbsolutePoseSweepThresholds()
  int resize = -1;   // long side for both images; 0 keeps the size; -1: the method's reference
  std::map<std::string, std::string> method_settings;  // --set KEY=VALUE
  int max_pairs = 0;                // 0: all
  bool refine = false;              // LM refinement of the PnP inliers
  int pnp_iterations = 100;
  std::string mapping = "seed";     // texture pixel -> world: "seed" or "affine"
  bool skip_missing_images = false; // skip pairs whose camera image is absent (and say so)
  std::string estimator = "opencv"; // PnP: "opencv" (reference) or "magsac"
  int jobs = 0;                     // pairs evaluated in parallel; <= 0: all cores
  bool overwrite = false;           // ignore stored per-pair records
  std::string cache_dir;            // on-disk feature cache; empty: memory only
  bool progress = true;
  // Called (from worker threads) for pairs with index < viz_pairs that are
  // evaluated in this run; the apps layer draws the match pictures.
  int viz_pairs = 0;
  std::function<void(const TumPairDetail&)> visualize;
};

// ~/.cache/citymatch/features ($CITYMATCH_CACHE/features or
// $XDG_CACHE_HOME/citymatch/features when set).
std::string DefaultFeatureCacheDir();

struct TumEvalResult {
  nlohmann::json summary;             // the keys of summary.json
  std::vector<nlohmann::json> pairs;  // one object per pair (pairs.jsonl)
};

// Evaluates a method on camera-to-texture pairs (PROTOCOLS.md). Writes
// OUT/pairs.jsonl and OUT/summary.json atomically when out_dir is set.
TumEvalResult RunTumEval(const TumEvalOptions& options);

// Summary from per-pair metrics (exposed for tests): `per_threshold[i]` are
// the pair records for thresholds[i].
nlohmann::json SummarizeTum(const std::vector<std::vector<nlohmann::json>>& per_threshold,
                            const std::vector<double>& thresholds, size_t* best_index);

// The summary keys in their report order.
const std::vector<std::string>& TumSummaryKeys();

// A text table: one row per summary, the camera-to-texture columns.
std::string FormatTumTable(const std::vector<nlohmann::json>& summaries);

}  // namespace citymatch
