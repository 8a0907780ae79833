// superpoint+nn and disk+nn: glue-factory's preprocessing (resize with
// antialiasing per MethodOptions; kornia grayscale for SuperPoint, RGB for
// DISK), a LibTorch extractor loaded from its official checkpoint, and the
// mutual nearest-neighbour matcher. Keypoints leave in original resolution.
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/features/disk.h"
#include "citymatch/features/superpoint.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/nn_matcher.h"
#include "citymatch/matching/registry_internal.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/weights.h"

namespace citymatch {
namespace internal {
namespace {

class LearnedNnMethod : public Method {
 public:
  LearnedNnMethod(std::string name, const MethodOptions& options)
      : name_(std::move(name)), options_(options) {
    nn_.ratio = options.nn_ratio;
    nn_.distance = options.nn_distance;
    if (name_ == "superpoint+nn") {
      SuperPointOptions o;
      o.max_keypoints = options.max_keypoints;
      superpoint_ = std::make_unique<SuperPoint>(ReadCheckpoint(ResolveWeights("superpoint")), o);
    } else {
      DiskOptions o;
      o.max_keypoints = options.max_keypoints;
      disk_ = std::make_unique<Disk>(ReadCheckpoint(ResolveWeights("disk")), o);
    }
  }

  std::string name() const override { return name_; }

  Features Extract(const cv::Mat& rgb_u8) const override {
    if (rgb_u8.empty() || rgb_u8.depth() != CV_8U ||
        (rgb_u8.channels() != 3 && rgb_u8.channels() != 1)) {
      ThrowError(name_ + ": Extract expects a non-empty 8-bit RGB image");
    }
    cv::Mat rgb = rgb_u8;
    if (rgb.channels() == 1) cv::cvtColor(rgb_u8, rgb, cv::COLOR_GRAY2RGB);
    const ResizedImage resized =
        ResizeGlueFactory(ToFloat(rgb), options_.resize, options_.resize_side, /*antialias=*/true);
    Features f = superpoint_ ? superpoint_->Extract(RgbToGrayFloat(resized.image))
                             : disk_->Extract(resized.image);
    for (Eigen::Vector2d& kp : f.keypoints) {
      kp = ToOriginalResolution(kp, resized.scale_x, resized.scale_y);
    }
    f.image_width = rgb_u8.cols;
    f.image_height = rgb_u8.rows;
    f.scale_x = resized.scale_x;
    f.scale_y = resized.scale_y;
    return f;
  }

  Matches MatchFeatures(const Features& f0, const Features& f1) const override {
    return MatchNearestNeighbor(f0, f1, nn_);
  }

 private:
  std::string name_;
  MethodOptions options_;
  NnMatcherOptions nn_;
  std::unique_ptr<SuperPoint> superpoint_;
  std::unique_ptr<Disk> disk_;
};

}  // namespace

std::unique_ptr<Method> CreateLearnedNnMethod(const std::string& name,
                                              const MethodOptions& options) {
  if (name != "superpoint+nn" && name != "disk+nn") {
    ThrowError("unknown learned method '" + name + "' (known: superpoint+nn, disk+nn)");
  }
  return std::make_unique<LearnedNnMethod>(name, options);
}

}  // namespace internal
}  // namespace citymatch
