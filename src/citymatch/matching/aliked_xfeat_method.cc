// aliked+nn and xfeat+nn: glue-factory's resize (MethodOptions), the learned
// extractor on float RGB, keypoints mapped back to the original resolution,
// and mutual nearest neighbours on the L2-normalised descriptors.
//
// The mutual-NN matcher is private to this file until the shared one
// (matching/nn_matcher, branch h-spdisk) lands.
#include <torch/torch.h>

#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/features/aliked.h"
#include "citymatch/features/xfeat.h"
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
    if (name_ == "aliked+nn") {
      // LightGlue's ALIKED configuration: detection threshold 0.2, NMS
      // radius 2, at most max_keypoints (strongest first).
      AlikedOptions a;
      a.model_name = "aliked-n16";
      a.max_keypoints = options.max_keypoints;
      aliked_ = std::make_unique<Aliked>(ReadCheckpoint(ResolveWeights(a.model_name)), a);
    } else {
      XFeatOptions x;
      x.top_k = options.max_keypoints;
      xfeat_ = std::make_unique<XFeat>(ReadCheckpoint(ResolveWeights("xfeat")), x);
    }
  }

  std::string name() const override { return name_; }

  Features Extract(const cv::Mat& rgb_u8) const override {
    const ResizedImage resized = PrepareForExtraction(name_, rgb_u8, options_);
    Features f = aliked_ ? aliked_->Extract(resized.image) : xfeat_->Extract(resized.image);
    ToOriginalImage(resized, rgb_u8, &f);
    return f;
  }

  Matches MatchFeatures(const Features& f0, const Features& f1) const override {
    NnMatcherOptions nn;
    nn.ratio = options_.nn_ratio;
    nn.distance = options_.nn_distance;
    nn.similarity_scores = true;
    return MatchNearestNeighbor(f0, f1, nn);
  }

 private:
  std::string name_;
  MethodOptions options_;
  std::unique_ptr<Aliked> aliked_;
  std::unique_ptr<XFeat> xfeat_;
};

}  // namespace

std::unique_ptr<Method> CreateAlikedXFeatMethod(const std::string& name,
                                              const MethodOptions& options) {
  if (name != "aliked+nn" && name != "xfeat+nn") {
    ThrowError("unknown method '" + name + "' (known here: aliked+nn, xfeat+nn)");
  }
  return std::make_unique<LearnedNnMethod>(name, options);
}


}  // namespace internal
}  // namespace citymatch
