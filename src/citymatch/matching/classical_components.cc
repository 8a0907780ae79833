// The classical components: OpenCV SIFT / ORB / AKAZE behind glue-factory's
// preprocessing (long-side resize with antialiasing, kornia grayscale,
// truncation to uint8) and an optional black/white detection mask, and the
// OpenCV matchers (FLANN with the ratio test, brute force with cross-check).
#include <opencv2/imgproc.hpp>

#include "citymatch/features/features.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/classical_matchers.h"
#include "citymatch/matching/registry.h"
#include "citymatch/nn/kornia_resize.h"

namespace citymatch {
namespace internal {
namespace {

class ClassicalFeatureExtractor : public FeatureExtractor {
 public:
  ClassicalFeatureExtractor(const std::string& kind, const ClassicalExtractorOptions& options,
                            const ComponentContext& context)
      : method_(context.method), protocol_(context.protocol) {
    // The extractor holds only options and creates its OpenCV objects per
    // call, so sharing it between threads is safe.
    extractor_ = CreateClassicalExtractor(kind, options);
  }

  Features Extract(const cv::Mat& rgb_u8) const override {
    const ResizedImage resized = PrepareForExtraction(method_, rgb_u8, protocol_);
    const cv::Mat gray_u8 = GrayFloatToU8(RgbToGrayFloat(resized.image));
    cv::Mat mask;
    if (protocol_.black_white_mask) {
      // As the seed pipeline: saturated pixels of the ORIGINAL image, resized
      // by nearest neighbour to the detector's image (kornia's rule), then
      // eroded and dilated there; no mask at all when the image has none.
      bool any = false;
      const cv::Mat invalid = SaturatedPixels(rgb_u8, &any);
      if (any) mask = DetectionMaskFromInvalid(KorniaResizeNearest(invalid, gray_u8.size()));
    }
    Features f = extractor_->Extract(gray_u8, mask);
    ToOriginalImage(resized, rgb_u8, &f);
    return f;
  }

 private:
  std::string method_;
  MethodOptions protocol_;
  std::unique_ptr<Extractor> extractor_;
};

class FlannRatioMatcher : public FeatureMatcher {
 public:
  explicit FlannRatioMatcher(const FlannRatioOptions& options) : options_(options) {}
  Matches Match(const Features& f0, const Features& f1) const override {
    return MatchFlannRatio(f0, f1, options_.ratio);
  }
  uint64_t RngDraws(size_t n0, size_t n1) const override {
    return options_.run_rng_stream ? FlannKdTreeRngDraws(n0, n1) : 0;
  }
  Matches MatchFromRngState(const Features& f0, const Features& f1, uint64_t state) const override {
    return MatchFlannRatio(f0, f1, options_.ratio, &state);
  }

 private:
  FlannRatioOptions options_;
};

class CrossCheckMatcher : public FeatureMatcher {
 public:
  Matches Match(const Features& f0, const Features& f1) const override {
    return MatchBruteForceCrossCheck(f0, f1);
  }
};

struct NoOptions {};
void BindNothing(NoOptions*, OptionFields*) {}

void BindBudget(ClassicalExtractorOptions* o, OptionFields* f) {
  f->Add("max_keypoints", &o->max_keypoints, "strongest keypoints kept");
}
void BindSift(ClassicalExtractorOptions* o, OptionFields* f) {
  BindBudget(o, f);
  f->Add("contrast_threshold", &o->sift_contrast_threshold, "SIFT contrast threshold");
  f->Add("octave_layers", &o->sift_octave_layers,
         "SIFT nOctaveLayers (glue-factory passes its num_octaves=4 here)");
  f->Add("edge_threshold", &o->sift_edge_threshold, "SIFT edge threshold");
  f->Add("rootsift", &o->rootsift, "RootSIFT descriptors (L1 normalise, square root)");
}
void CheckClassical(const ClassicalExtractorOptions& o, const OptionFields& f) {
  RequireField(f, "max_keypoints", o.max_keypoints > 0, "a positive count");
  if (f.Has(f.prefix() + "octave_layers")) {
    RequireField(f, "octave_layers", o.sift_octave_layers > 0, "a positive count");
    RequireField(f, "contrast_threshold", o.sift_contrast_threshold >= 0, ">= 0");
    RequireField(f, "edge_threshold", o.sift_edge_threshold > 0, "> 0");
  }
}

void BindFlann(FlannRatioOptions* o, OptionFields* f) {
  f->Add("ratio", &o->ratio, "Lowe's ratio test on the two nearest neighbours");
  f->Add("run_rng_stream", &o->run_rng_stream,
         "1: the kd-trees' random state carried across an eval's pairs in pair order, as in the "
         "seed pipeline's process; 0: a fresh state per pair");
}
void CheckFlann(const FlannRatioOptions& o, const OptionFields& f) {
  RequireField(f, "ratio", o.ratio > 0 && o.ratio <= 1, "in (0, 1]");
}

ExtractorSpec ClassicalExtractor(const std::string& kind, const std::string& description,
                                 TypedOptions<ClassicalExtractorOptions>::Bind bind) {
  ExtractorSpec spec;
  spec.name = kind;
  spec.description = description;
  spec.options = OptionsFactory<ClassicalExtractorOptions>(bind, CheckClassical);
  spec.create = [kind](const ComponentOptions& o, const ComponentContext& c) {
    return std::make_unique<ClassicalFeatureExtractor>(kind,
                                                       OptionsAs<ClassicalExtractorOptions>(o), c);
  };
  return spec;
}

}  // namespace

void RegisterClassicalComponents() {
  RegisterExtractor(
      ClassicalExtractor("sift", "OpenCV SIFT (glue-factory's configuration)", BindSift));
  RegisterExtractor(ClassicalExtractor("orb", "OpenCV ORB", BindBudget));
  RegisterExtractor(ClassicalExtractor("akaze", "OpenCV AKAZE (the strongest kept)", BindBudget));

  MatcherSpec flann;
  flann.name = "flann-ratio";
  flann.description = "FLANN kd-tree (5 trees, 50 checks) with the ratio test";
  flann.options = OptionsFactory<FlannRatioOptions>(BindFlann, CheckFlann);
  flann.create = [](const ComponentOptions& o, const ComponentContext&) {
    return std::make_unique<FlannRatioMatcher>(OptionsAs<FlannRatioOptions>(o));
  };
  RegisterMatcher(flann);

  MatcherSpec cross;
  cross.name = "bf-crosscheck";
  cross.description = "brute force (Hamming for binary descriptors) with cross-check";
  cross.options = OptionsFactory<NoOptions>(BindNothing);
  cross.create = [](const ComponentOptions&, const ComponentContext&) {
    return std::make_unique<CrossCheckMatcher>();
  };
  RegisterMatcher(cross);

  RegisterMethod({"sift+flann", "sift", "flann-ratio", {}, {}, ""});
  RegisterMethod({"orb+nn", "orb", "bf-crosscheck", {}, {}, ""});
  RegisterMethod({"akaze+nn", "akaze", "bf-crosscheck", {}, {}, ""});
}

}  // namespace internal
}  // namespace citymatch
