#pragma once

#include <memory>
#include <string>
#include <vector>

#include "citymatch/features/features.h"
#include "citymatch/matching/matches.h"
#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

// The reference configuration (PROTOCOLS.md).
struct SuperGlueOptions {
  int sinkhorn_iterations = 50;  // the magicleap repository's default is 100
  float match_threshold = 0.2f;  // on exp(log-assignment), strict '>'
  // Added to the (OpenCV-convention) keypoints before normalisation. 0.5 is
  // what the reference pipeline (glue-factory superpoint+superglue-official)
  // feeds SuperGlue: its SuperPoint reports pixel centres at +0.5. 0 gives
  // the magicleap demo's convention (integer pixel centres).
  float keypoint_offset = 0.5f;
};

// The reference's raw outputs (index -1: unmatched).
struct SuperGlueOutput {
  std::vector<int> matches0, matches1;
  std::vector<float> scores0, scores1;  // matching_scores0 / matching_scores1
};

// SuperGlue (magicleap/SuperGluePretrainedNetwork models/superglue.py):
// keypoint encoder (x, y, score), attentional GNN alternating self/cross
// (9 + 9 layers), final projection, log-space Sinkhorn with a dustbin,
// mutual check and threshold. Works for the outdoor and indoor files.
// Descriptor width, keypoint-encoder widths and depth are read from the
// weights (the official files: 256, [32, 64, 128, 256], 18 layers; 4 heads
// always), so smaller models saved by the reference class load too.
class SuperGlue {
 public:
  // The official state_dict (superglue_outdoor.pth / superglue_indoor.pth;
  // a leading "matcher." is stripped; num_batches_tracked entries are
  // ignored). Error naming a missing key or wrong shape.
  SuperGlue(const StateDict& weights, const SuperGlueOptions& options = {});
  ~SuperGlue();
  SuperGlue(const SuperGlue&) = delete;
  SuperGlue& operator=(const SuperGlue&) = delete;

  // Keypoints are pixels of an image of size image_width x image_height,
  // with scores and 256-d descriptors (CV_32F rows). Thread-safe. Scores
  // are the exp of the Sinkhorn log-assignment.
  // Matches ascend in i0; Error for descriptors that are not CV_32F with the
  // model's width, or scores that do not match the keypoints.
  Matches Match(const Features& f0, const Features& f1) const;
  // The reference's matches0/1 and matching_scores0/1.
  SuperGlueOutput Forward(const Features& f0, const Features& f1) const;
  const SuperGlueOptions& options() const { return options_; }
  int descriptor_dim() const;

  // Float parameters and BatchNorm running statistics in state_dict order
  // (bin_score first), without num_batches_tracked.
  static ParameterShapes OfficialParameters();

 private:
  struct Net;
  SuperGlueOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
