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
    const ResizedImage resized = PrepareForExtraction(name_, rgb_u8, options_);
    Features f = superpoint_ ? superpoint_->Extract(RgbToGrayFloat(resized.image))
                             : disk_->Extract(resized.image);
    ToOriginalImage(resized, rgb_u8, &f);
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
