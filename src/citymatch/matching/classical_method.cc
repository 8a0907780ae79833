// The classical methods sift+flann, orb+nn and akaze+nn: glue-factory's
// preprocessing (long-side resize with antialiasing, kornia grayscale,
// truncation to uint8), an optional black/white detection mask, an OpenCV
// extractor and an OpenCV matcher. Keypoints leave in original resolution.
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/features/features.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/classical_matchers.h"
#include "citymatch/matching/registry_internal.h"

namespace citymatch {
namespace internal {
namespace {

enum class MatcherKind { kFlannRatio, kBruteForceCrossCheck };

class ClassicalMethod : public Method {
 public:
  ClassicalMethod(std::string name, const std::string& extractor_name, MatcherKind matcher,
                  const MethodOptions& options)
      : name_(std::move(name)), matcher_(matcher), options_(options) {
    ClassicalExtractorOptions extractor_options;
    extractor_options.max_keypoints = options.max_keypoints;
    // The extractor holds only options and creates its OpenCV objects per
    // call, so sharing it between threads is safe.
    extractor_ = CreateClassicalExtractor(extractor_name, extractor_options);
  }

  std::string name() const override { return name_; }

  Features Extract(const cv::Mat& rgb_u8) const override {
    const ResizedImage resized = PrepareForExtraction(name_, rgb_u8, options_);
    const cv::Mat gray_u8 = GrayFloatToU8(RgbToGrayFloat(resized.image));
    cv::Mat mask;
    if (options_.black_white_mask) {
      // The mask is computed on the image the detector sees, so the 3x3 / 5x5
      // morphology works in detector pixels at every resize setting. Rounding
      // (not truncating) the resized colours keeps large pure-white areas at
      // 255 even where the blur leaves them an ulp below 1.0.
      cv::Mat resized_u8;
      resized.image.convertTo(resized_u8, CV_8U, 255.0);
      mask = BlackWhiteMask(resized_u8);
    }
    Features f = extractor_->Extract(gray_u8, mask);
    ToOriginalImage(resized, rgb_u8, &f);
    return f;
  }

  Matches MatchFeatures(const Features& f0, const Features& f1) const override {
    switch (matcher_) {
      case MatcherKind::kFlannRatio:
        return MatchFlannRatio(f0, f1, options_.ratio);
      case MatcherKind::kBruteForceCrossCheck:
        return MatchBruteForceCrossCheck(f0, f1);
    }
    ThrowError(name_ + ": unknown matcher");
  }

 private:
  std::string name_;
  MatcherKind matcher_;
  MethodOptions options_;
  std::unique_ptr<Extractor> extractor_;
};

}  // namespace

std::unique_ptr<Method> CreateClassicalMethod(const std::string& name,
                                              const MethodOptions& options) {
  if (name == "sift+flann") {
    return std::make_unique<ClassicalMethod>(name, "sift", MatcherKind::kFlannRatio, options);
  }
  if (name == "orb+nn") {
    return std::make_unique<ClassicalMethod>(name, "orb", MatcherKind::kBruteForceCrossCheck,
                                             options);
  }
  if (name == "akaze+nn") {
    return std::make_unique<ClassicalMethod>(name, "akaze", MatcherKind::kBruteForceCrossCheck,
                                             options);
  }
  ThrowError("unknown classical method '" + name + "' (known: sift+flann, orb+nn, akaze+nn)");
}

}  // namespace internal
}  // namespace citymatch
