#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/datasets/synthetic.h"

namespace citymatch {

// `citymatch demo`: the procedural street scene, every runnable method
// evaluated on it with the camera-to-texture protocol.
struct DemoOptions {
  std::string out_dir;  // empty: a temporary folder, removed unless `keep`
  bool keep = false;
  int max_pairs = 0;  // evaluate only the first N pairs (0: all)
  uint64_t seed = 0;  // of the procedural scene
  // Which methods (in this order); empty: every method ListMethods() has.
  std::vector<std::string> methods;
  // The scene's generator settings; out_dir and seed are set from above.
  SynthProceduralOptions scene;
  bool progress = true;  // progress bars of the evaluations
  // Told as the demo goes, so the caller can report while it runs.
  std::function<void(const std::string& data_dir)> on_generate;
  std::function<void(const SynthReport& report)> on_generated;
  std::function<void(const std::string& method)> on_evaluate;
};

struct DemoResult {
  std::string root;      // data/ and results/ live here
  std::string data_dir;  // ROOT/data
  bool removed = false;  // the temporary root is gone
  SynthReport scene;
  std::vector<nlohmann::json> summaries;  // one per evaluated method (summary.json)
  std::vector<std::string> not_run;       // "METHOD: why" (e.g. the missing weight file)
  double seconds = 0;                     // the whole demo, clean-up excluded
};

// Results go to ROOT/results/tum_<SafeName(method)>. Throws Error for an
// unknown name in `methods`.
DemoResult RunDemo(const DemoOptions& options);

}  // namespace citymatch
