#pragma once

#include <memory>
#include <string>

#include "citymatch/features/features.h"
#include "citymatch/matching/matches.h"
#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

// The reference configuration (PROTOCOLS.md): adaptivity off, filter 0.1.
struct LightGlueOptions {
  // Feature type the weights were trained for: "superpoint" (256-d input),
  // "disk" (128-d), "aliked" (128-d) -> 256 wide, 4 heads; "xfeat"
  // (LighterGlue: 64-d input, 96 wide, 1 head).
  std::string features = "superpoint";
  // 0: every layer the checkpoint holds (transformers.0..N-1); n > 0: the
  // first n layers. The final head is log_assignment.{n-1} (or that of the
  // layer the network stopped at).
  int n_layers = 0;
  // double, as the reference's Python floats: 1 - width_confidence is formed
  // in double and rounded to float once, like the reference's comparison.
  double depth_confidence = -1.0;  // > 0 enables early stopping (reference: 0.95)
  double width_confidence = -1.0;  // > 0 enables point pruning (reference: 0.99)
  float filter_threshold = 0.1f;   // on the match probability, strict '>'
};

// LightGlue (cvg/LightGlue lightglue.py): input projection, rotary encoding
// of normalised keypoints, self/cross attention per layer, log-assignment
// with matchability, mutual check and threshold.
class LightGlue {
 public:
  // Keys as in the official files; a leading "matcher." (glue-factory /
  // verlab bundles; whatever precedes "posenc.Wr.weight") is stripped, legacy
  // "self_attn.N"/"cross_attn.N" names are mapped, other entries (extractor,
  // confidence_thresholds) are ignored. Needed: the layers, the last
  // log_assignment head, and for adaptivity every log_assignment head
  // (width/depth) and token_confidence head (depth). Error naming a missing
  // key or a wrong shape.
  LightGlue(const StateDict& weights, const LightGlueOptions& options = {});
  ~LightGlue();
  LightGlue(const LightGlue&) = delete;
  LightGlue& operator=(const LightGlue&) = delete;

  // Keypoints of each Features are pixels of an image of size
  // image_width x image_height (the size used for normalisation; when unset,
  // the keypoints' extent + 1, like the reference without image_size), with
  // descriptors (CV_32F rows, input_dim wide, else Error). Matches in
  // ascending i0; scores are match probabilities. Either side empty -> none.
  // Thread-safe. Scratch buffers are kept per thread between calls (about
  // 230 MB at 2048 x 2048 SuperPoint points; released after calls needing
  // more than 1 GiB).
  Matches Match(const Features& f0, const Features& f1) const;
  int num_layers() const;
  const LightGlueOptions& options() const { return options_; }

  // Names/shapes of the official state_dict (parameters in module order, no
  // confidence_thresholds buffer) for a feature type and depth (0: the
  // default, 9, or 6 for xfeat).
  static ParameterShapes OfficialParameters(const std::string& features, int n_layers);

 private:
  struct Net;
  LightGlueOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
