#pragma once

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

// The reference configuration (LoFTR outdoor as kornia.feature.LoFTR, with
// glue-factory's top-k of the matches).
struct LoftrOptions {
  float coarse_threshold = 0.2f;  // dual-softmax confidence
  int max_matches = 2048;         // top-k by confidence (<= 0: all)
  // Channels-last (NHWC) backbone convolutions: the same network up to
  // rounding (other oneDNN kernels). Off by default: NCHW reproduces the
  // reference bit for bit.
  bool channels_last = false;
};

// When there are more than max_matches, the top max_matches by confidence in
// torch.topk's order (descending); otherwise all, in the reference's order
// (row-major coarse cell of image 0).
struct LoftrMatches {
  std::vector<Eigen::Vector2d> keypoints0;  // pixels of image 0 (coarse cell, 8 px grid)
  std::vector<Eigen::Vector2d> keypoints1;  // pixels of image 1 (fine-refined)
  std::vector<float> confidence;            // coarse dual-softmax confidence
  // Coarse cells (row-major index into each image's 1/8 grid) of the match.
  std::vector<int64_t> cells0, cells1;
  size_t size() const { return confidence.size(); }
};

// LoFTR (zju3dv/LoFTR, kornia.feature.LoFTR): ResNet-FPN 8/2 backbone,
// linear-attention coarse transformer, dual-softmax coarse matching with
// border removal, fine refinement by expectation in a 5x5 window.
class Loftr {
 public:
  // Keys of the official Lightning checkpoint's state_dict; a leading
  // "matcher." is stripped. Error naming a missing key or wrong shape.
  Loftr(const StateDict& weights, const LoftrOptions& options = {});
  ~Loftr();
  Loftr(const Loftr&) = delete;
  Loftr& operator=(const Loftr&) = delete;

  // gray0/gray1: CV_32F in [0, 1], each side a multiple of 8 (Error
  // otherwise). Thread-safe.
  LoftrMatches Match(const cv::Mat& gray0, const cv::Mat& gray1) const;
  const LoftrOptions& options() const { return options_; }

  static ParameterShapes OfficialParameters();  // outdoor (names without "matcher.")

 private:
  struct Net;
  LoftrOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
