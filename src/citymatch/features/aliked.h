#pragma once

// ALIKED (Zhao et al., 2023) as cvg/LightGlue's `lightglue/aliked.py` runs it:
// the four published configurations, the official state_dict key names, DKD
// keypoint detection (NMS, threshold or top-k, soft-argmax refinement) and the
// SDDH deformable descriptor head.

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "citymatch/features/features.h"
#include "citymatch/nn/torch_fwd.h"

namespace citymatch {

struct AlikedOptions {
  // "aliked-n16", "aliked-n16rot", "aliked-t16" or "aliked-n32".
  std::string model_name = "aliked-n16";
  // LightGlue's max_num_keypoints: with a positive detection threshold, the
  // cap of the threshold mode (strongest first when more are found; -1 keeps
  // up to 20000); with detection_threshold <= 0, the k of top-k.
  int max_keypoints = -1;
  float detection_threshold = 0.2f;
  int nms_radius = 2;
  // Run the convolutions in channels-last memory format (faster on CPU).
  bool channels_last = true;
};

// The configuration names accepted by AlikedOptions::model_name.
const std::vector<std::string>& AlikedModelNames();

class Aliked {
 public:
  // Throws Error naming the key when a parameter is missing or has the wrong
  // shape for the configuration.
  Aliked(const StateDict& state_dict, const AlikedOptions& options);
  ~Aliked();
  Aliked(const Aliked&) = delete;
  Aliked& operator=(const Aliked&) = delete;

  // Float RGB image (CV_32FC3, values in [0, 1]) as the network sees it.
  // Keypoints are pixel coordinates of that image; descriptors are CV_32F,
  // L2-normalised, one row per keypoint. Thread-safe (no state is changed).
  Features Extract(const cv::Mat& rgb_float) const;

  // The state_dict entries a configuration reads (BatchNorm's
  // num_batches_tracked is not among them), in loading order.
  static std::vector<std::pair<std::string, std::vector<int64_t>>> ParameterShapes(
      const std::string& model_name);

  const AlikedOptions& options() const { return options_; }
  int descriptor_dim() const;

 private:
  struct Net;
  AlikedOptions options_;
  std::unique_ptr<Net> net_;
};

}  // namespace citymatch
