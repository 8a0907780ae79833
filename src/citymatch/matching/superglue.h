#pragma once

#include <memory>
#include <string>

#include "citymatch/features/features.h"
#include "citymatch/features/torch_fwd.h"
#include "citymatch/matching/matches.h"

namespace citymatch {

// The reference configuration (PROTOCOLS.md).
struct SuperGlueOptions {
  int sinkhorn_iterations = 50;
  float match_threshold = 0.2f;
};

// SuperGlue (magicleap/SuperGluePretrainedNetwork models/superglue.py):
// keypoint encoder (x, y, score), attentional GNN alternating self/cross
// (9 + 9 layers), final projection, log-space Sinkhorn with a dustbin,
// mutual check and threshold. Works for the outdoor and indoor files.
class SuperGlue {
 public:
  // Error naming a missing key or wrong shape.
  SuperGlue(const StateDict& weights, const SuperGlueOptions& options = {});
  ~SuperGlue();
  SuperGlue(const SuperGlue&) = delete;
  SuperGlue& operator=(const SuperGlue&) = delete;

  // Keypoints are pixels of an image of size image_width x image_height,
  // with scores and 256-d descriptors (CV_32F rows). Thread-safe. Scores
  // are the exp of the Sinkhorn log-assignment.
  Matches Match(const Features& f0, const Features& f1) const;
  const SuperGlueOptions& options() const { return options_; }

  static ParameterShapes OfficialParameters();

 private:
  struct Net;
  SuperGlueOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
