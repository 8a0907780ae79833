#pragma once

// Sparse XFeat (Potje et al., CVPR 2024) as verlab/accelerated_features'
// XFeat.detectAndCompute runs it: the image is resized (bilinear) down to
// multiples of 32, keypoints come from the 8x8-cell logits (softmax, NMS 5x5,
// threshold), scores are keypoint probability x reliability, descriptors are
// 64-d, bicubically interpolated and L2-normalised. Official state_dict key
// names (XFeatModel); the fine_matcher keys are not needed.

#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "citymatch/features/features.h"
#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

struct XFeatOptions {
  int top_k = 4096;  // the reference default
  float detection_threshold = 0.05f;
  bool channels_last = true;  // convolutions in channels-last format
};

class XFeat {
 public:
  // Throws Error naming the key when a parameter is missing or misshapen.
  XFeat(const StateDict& state_dict, const XFeatOptions& options);
  ~XFeat();
  XFeat(const XFeat&) = delete;
  XFeat& operator=(const XFeat&) = delete;

  // Float RGB (CV_32FC3) or gray (CV_32FC1) image, values in [0, 1].
  // Keypoints are in the pixels of that image, mapped back from the
  // multiple-of-32 resize as the reference does (x * W / W32); sorted by
  // score, strongest first. Thread-safe.
  Features Extract(const cv::Mat& image_float) const;

  const XFeatOptions& options() const { return options_; }

 private:
  struct Net;
  XFeatOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
