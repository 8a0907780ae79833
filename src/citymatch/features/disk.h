#pragma once

#include <memory>
#include <opencv2/core.hpp>

#include "citymatch/features/features.h"
#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

// Defaults are the reference configuration (LightGlue / glue-factory DISK).
struct DiskOptions {
  int max_keypoints = 2048;          // <= 0 keeps every detection
  float detection_threshold = 0.0f;  // on the heatmap logit, strict '>'
  int nms_window = 5;                // odd
  bool pad_to_16 = true;             // zero-pad to a multiple of 16, crop back
  bool channels_last = true;
};

// DISK (kornia's U-Net: down 16-32-64-64-64, up 64-64-64-129, 5x5 convs,
// instance norm + PReLU) with kornia's detection: NMS by max-pool indices,
// threshold, and its top-k (a kth-value cut that keeps raster order).
// Descriptors are the 128 first output channels at the keypoint pixels,
// L2-normalised.
class Disk {
 public:
  // `weights`: kornia's DISK state_dict names ("unet.path_down.0.1.3.weight",
  // ...). The official depth-save.pth nests them under "extractor."; that
  // prefix is accepted too. Throws Error naming a missing key or bad shape.
  explicit Disk(const StateDict& weights, const DiskOptions& options = {});
  ~Disk();
  Disk(const Disk&) = delete;
  Disk& operator=(const Disk&) = delete;

  // rgb: CV_32FC3 in [0, 1], RGB order. Keypoints are pixels of this image.
  // Thread-safe.
  Features Extract(const cv::Mat& rgb) const;

  const DiskOptions& options() const { return options_; }
  static const ParameterShapes& OfficialParameters();

 private:
  struct Net;
  DiskOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
