#pragma once

#include <memory>
#include <string>

#include "citymatch/features/features.h"
#include "citymatch/features/torch_fwd.h"
#include "citymatch/matching/matches.h"

namespace citymatch {

// The reference configuration (PROTOCOLS.md): adaptivity off, filter 0.1.
struct LightGlueOptions {
  // Feature type the weights were trained for: "superpoint" (256-d input),
  // "disk" (128-d), "aliked" (128-d) -> 256 wide, 4 heads; "xfeat"
  // (LighterGlue: 64-d input, 96 wide, 1 head).
  std::string features = "superpoint";
  int n_layers = 0;               // 0: every layer the checkpoint holds
  // double, as the reference's Python floats: 1 - width_confidence is formed
  // in double and rounded to float once, like the reference's comparison.
  double depth_confidence = -1.0;  // > 0 enables early stopping (reference: 0.95)
  double width_confidence = -1.0;  // > 0 enables point pruning (reference: 0.99)
  float filter_threshold = 0.1f;  // on the match probability, strict '>'
};

// LightGlue (cvg/LightGlue lightglue.py): input projection, rotary encoding
// of normalised keypoints, self/cross attention per layer, log-assignment
// with matchability, mutual check and threshold.
class LightGlue {
 public:
  // Keys as in the official files; a leading "matcher." (glue-factory /
  // verlab bundles) is stripped and legacy "self_attn.N"/"cross_attn.N" names
  // are mapped. Error naming a missing key or wrong shape.
  LightGlue(const StateDict& weights, const LightGlueOptions& options = {});
  ~LightGlue();
  LightGlue(const LightGlue&) = delete;
  LightGlue& operator=(const LightGlue&) = delete;

  // Keypoints of each Features are pixels of an image of size
  // image_width x image_height (the size used for normalisation), with
  // descriptors (CV_32F rows). Thread-safe. Scores are match probabilities.
  Matches Match(const Features& f0, const Features& f1) const;
  int num_layers() const;
  const LightGlueOptions& options() const { return options_; }

  // Names/shapes of the official state_dict for a feature type and depth.
  static ParameterShapes OfficialParameters(const std::string& features, int n_layers);

 private:
  struct Net;
  LightGlueOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
