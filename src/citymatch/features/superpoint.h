#pragma once

#include <memory>
#include <opencv2/core.hpp>

#include "citymatch/features/features.h"
#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

// Defaults are the glue-factory configuration of MagicLeap's SuperPoint in
// the reference pipelines (PROTOCOLS.md); LightGlue's own defaults are
// nms_radius 4 and detection_threshold 0.0005.
struct SuperPointOptions {
  int max_keypoints = 2048;          // <= 0 keeps every detection
  float detection_threshold = 0.0f;  // on the softmax probability, strict '>'
  int nms_radius = 3;
  int remove_borders = 4;     // px set to -1 along each image edge
  bool channels_last = true;  // NHWC convolutions (faster on CPU)
};

// MagicLeap SuperPoint v1 (the 24 keys of superpoint_v1.pth: conv1a ...
// convDb) with LightGlue's post-processing: softmax over 65 cells, NMS by
// max-pooling, border removal, threshold, top-k by score (sorted), and
// descriptors sampled bilinearly at the keypoints (MagicLeap's
// normalisation, align_corners=True) then L2-normalised.
class SuperPoint {
 public:
  // Throws Error naming a missing key or a wrong shape.
  explicit SuperPoint(const StateDict& weights, const SuperPointOptions& options = {});
  ~SuperPoint();
  SuperPoint(const SuperPoint&) = delete;
  SuperPoint& operator=(const SuperPoint&) = delete;

  // gray: CV_32F in [0, 1]. Keypoints are pixels of this image (x right, y
  // down, integers: SuperPoint detects on the pixel grid), descriptors CV_32F
  // rows of 256. Thread-safe.
  Features Extract(const cv::Mat& gray) const;

  const SuperPointOptions& options() const { return options_; }
  static const ParameterShapes& OfficialParameters();

 private:
  struct Net;
  SuperPointOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
