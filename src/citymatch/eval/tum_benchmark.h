#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/eval/benchmark_runner.h"

namespace citymatch {

// The camera-to-texture protocol (PROTOCOLS.md) on the common EvalOptions.
struct TumEvalOptions : EvalOptions {
  std::string pairs = "pairs.txt";  // relative to data_dir unless absolute
  double ransac_th = 10.0;          // -1: sweep AbsolutePoseSweepThresholds()
  bool refine = false;              // LM refinement of the PnP inliers
  int pnp_iterations = 100;
  std::string mapping = "seed";      // texture pixel -> world: "seed" or "affine"
  bool skip_missing_images = false;  // skip pairs whose camera image is absent (and say so)
  std::string estimator = "opencv";  // PnP: "opencv" (reference) or "magsac"

  // What the camera image is matched against: "texture" (the paper's
  // protocol: the raw facade texture) or "render" (the model rendered at a
  // prior: the ground-truth pose moved by exactly prior_noise_m metres in a
  // random direction and turned by exactly prior_noise_deg degrees about a
  // random axis, seeded by prior_seed and the pair index).
  std::string reference = "texture";
  double prior_noise_m = 0.0;
  double prior_noise_deg = 0.0;
  uint64_t prior_seed = 0;
  // "all": every facade of the dataset is rendered (as in a city model);
  // "pair": the paired facade alone.
  std::string render_scope = "all";
  // Render, match, PnP; then re-render at the estimate and match again, up
  // to this many renders (the metrics are of the last round).
  int render_rounds = 1;
};

// Evaluates a method on camera-to-texture pairs with RunEval.
EvalResult RunTumEval(const TumEvalOptions& options);

// Summary from per-pair metrics (exposed for tests): `per_threshold[i]` are
// the pair records for thresholds[i].
nlohmann::json SummarizeTum(const std::vector<std::vector<nlohmann::json>>& per_threshold,
                            const std::vector<double>& thresholds, size_t* best_index);

// The summary keys of the metrics, in report order.
const std::vector<std::string>& TumSummaryKeys();

// A text table: one row per summary, the camera-to-texture columns.
std::string FormatTumTable(const std::vector<nlohmann::json>& summaries);

}  // namespace citymatch
