#pragma once

#include <opencv2/core.hpp>

#include "citymatch/features/features.h"

namespace citymatch {

// The first half of a sparse method: keypoints and descriptors of one image.
// An extractor does its own preprocessing (resize, grayscale, mask) and
// reports keypoints in the ORIGINAL resolution of the image, with the resize
// scales it applied, so caches and benchmarks see one frame. Implementations
// must be safe to call from several threads at once.
class FeatureExtractor {
 public:
  virtual ~FeatureExtractor() = default;
  // `rgb_u8`: an 8-bit RGB (or gray) image.
  virtual Features Extract(const cv::Mat& rgb_u8) const = 0;
};

}  // namespace citymatch
