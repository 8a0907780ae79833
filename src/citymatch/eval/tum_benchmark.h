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
