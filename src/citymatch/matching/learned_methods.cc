// Every learned method: a LibTorch extractor (SuperPoint, DISK, ALIKED,
// XFeat) loaded from its official checkpoint with glue-factory's
// preprocessing, followed by a matcher (mutual nearest neighbour, LightGlue,
// SuperGlue); and LoFTR, which matches a pair of images densely.
//
// Keypoints leave Extract in the original resolution (so the caches and the
// benchmarks see one frame). LightGlue and SuperGlue normalise keypoints
// with the image size, so they are handed the keypoints in the frame of the
// resized image the extractor saw, with that image's size, exactly as in
// glue-factory.
#include <opencv2/imgproc.hpp>

#include <atomic>
#include <cmath>
#include <functional>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/features/aliked.h"
#include "citymatch/features/disk.h"
#include "citymatch/features/superpoint.h"
#include "citymatch/features/xfeat.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/lightglue.h"
#include "citymatch/matching/loftr.h"
#include "citymatch/matching/nn_matcher.h"
#include "citymatch/matching/registry_internal.h"
#include "citymatch/matching/superglue.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/synthetic_weights.h"
#include "citymatch/nn/weights.h"

namespace citymatch {
namespace {

std::atomic<bool> g_synthetic_when_missing{false};

// The official parameter shapes of a weight-manifest entry, where known.
ParameterShapes ShapesOf(const std::string& name) {
  if (name == "superpoint") return SuperPoint::OfficialParameters();
  if (name == "disk") return Disk::OfficialParameters();
  if (name == "superglue-outdoor" || name == "superglue-indoor") {
    return SuperGlue::OfficialParameters();
  }
  if (name == "superpoint-lightglue") return LightGlue::OfficialParameters("superpoint", 9);
  if (name == "disk-lightglue") return LightGlue::OfficialParameters("disk", 9);
  if (name == "aliked-lightglue") return LightGlue::OfficialParameters("aliked", 9);
  if (name == "lighterglue") return LightGlue::OfficialParameters("xfeat", 6);
  if (name == "loftr-outdoor") return Loftr::OfficialParameters();
  ThrowError("no synthetic stand-in is known for the weights '" + name + "'");
}

// The weights of a manifest entry: the file, or (bench only, see
// UseSyntheticWeightsWhenMissing) stand-ins with the official shapes.
StateDict LoadWeights(const std::string& name) {
  if (g_synthetic_when_missing && !WeightsPresent(name)) {
    LogWarning(name + ": file missing; using synthetic weights with the official shapes "
               "(for timing only: the matches mean nothing)");
    return SyntheticStateDict(ShapesOf(name));
  }
  return ReadCheckpoint(ResolveWeights(name));
}

}  // namespace

void UseSyntheticWeightsWhenMissing(bool on) { g_synthetic_when_missing = on; }

namespace internal {
namespace {

// Reads the `--set` values a method knows (the registry has already rejected
// unknown keys).
class Settings {
 public:
  explicit Settings(const MethodOptions& o) : o_(o) {}
  double Number(const std::string& key, double fallback) const {
    const auto it = o_.settings.find(key);
    if (it == o_.settings.end()) return fallback;
    double v = 0.0;
    if (!ParseFiniteDouble(it->second, &v)) {
      ThrowError("--set " + key + "=" + it->second + ": not a finite number");
    }
    return v;
  }
  int Integer(const std::string& key, int fallback) const {
    const double v = Number(key, fallback);
    if (v != std::floor(v)) ThrowError("--set " + key + ": expects an integer");
    return static_cast<int>(v);
  }
  std::string Text(const std::string& key, const std::string& fallback) const {
    const auto it = o_.settings.find(key);
    return it == o_.settings.end() ? fallback : it->second;
  }

 private:
  const MethodOptions& o_;
};

// The extractor half of a sparse learned method.
class LearnedExtractor {
 public:
  LearnedExtractor(const std::string& kind, const MethodOptions& options, bool glue_config)
      : options_(options) {
    if (kind == "superpoint") {
      SuperPointOptions o;
      o.max_keypoints = options.max_keypoints;
      superpoint_ = std::make_unique<SuperPoint>(LoadWeights("superpoint"), o);
    } else if (kind == "disk") {
      DiskOptions o;
      o.max_keypoints = options.max_keypoints;
      disk_ = std::make_unique<Disk>(LoadWeights("disk"), o);
    } else if (kind == "aliked") {
      AlikedOptions o;
      o.model_name = "aliked-n16";
      o.max_keypoints = options.max_keypoints;
      // glue-factory's aliked+lightglue takes the top max_keypoints
      // (threshold 0); LightGlue's own ALIKED wrapper (aliked+nn) keeps
      // scores above 0.2, at most max_keypoints.
      o.detection_threshold = glue_config ? 0.0f : 0.2f;
      aliked_ = std::make_unique<Aliked>(LoadWeights(o.model_name), o);
    } else if (kind == "xfeat") {
      XFeatOptions o;
      o.top_k = options.max_keypoints;
      xfeat_ = std::make_unique<XFeat>(LoadWeights("xfeat"), o);
    } else {
      ThrowError("unknown learned extractor '" + kind + "'");
    }
  }

  Features Extract(const std::string& method, const cv::Mat& rgb_u8) const {
    const ResizedImage resized = PrepareForExtraction(method, rgb_u8, options_);
    Features f;
    if (superpoint_) {
      f = superpoint_->Extract(RgbToGrayFloat(resized.image));
    } else if (disk_) {
      f = disk_->Extract(resized.image);
    } else if (aliked_) {
      f = aliked_->Extract(resized.image);
    } else {
      f = xfeat_->Extract(resized.image);
    }
    ToOriginalImage(resized, rgb_u8, &f);
    return f;
  }

 private:
  MethodOptions options_;
  std::unique_ptr<SuperPoint> superpoint_;
  std::unique_ptr<Disk> disk_;
  std::unique_ptr<Aliked> aliked_;
  std::unique_ptr<XFeat> xfeat_;
};

// Features of the original image -> the same features in the frame of the
// resized image the extractor saw, with its size, shifted by `offset` px.
// glue-factory's SuperPoint reports pixel centres at +0.5 (its other
// extractors at +0), and that is what its LightGlue / SuperGlue are fed.
Features InExtractorFrame(const Features& f, double offset) {
  Features r;
  r.keypoints.reserve(f.size());
  for (const Eigen::Vector2d& kp : f.keypoints) {
    r.keypoints.push_back(ToResizedResolution(kp, f.scale_x, f.scale_y) +
                          Eigen::Vector2d(offset, offset));
  }
  r.scores = f.scores;
  r.descriptors = f.descriptors;  // shared, not copied
  r.binary = f.binary;
  r.image_width = static_cast<int>(std::lround(f.image_width * f.scale_x));
  r.image_height = static_cast<int>(std::lround(f.image_height * f.scale_y));
  return r;
}

class SparseLearnedMethod : public Method {
 public:
  SparseLearnedMethod(std::string name, const std::string& extractor, const std::string& matcher,
                      const MethodOptions& options)
      : name_(std::move(name)),
        extractor_(extractor, options, matcher != "nn"),
        offset_(extractor == "superpoint" ? 0.5 : 0.0) {
    const Settings s(options);
    if (matcher == "nn") {
      nn_.ratio = options.nn_ratio;
      nn_.distance = options.nn_distance;
      // ALIKED and XFeat matches carry their descriptor similarity; the
      // glue-factory SuperPoint/DISK baselines score every match 1.
      nn_.similarity_scores = extractor == "aliked" || extractor == "xfeat";
      match_ = [this](const Features& a, const Features& b) {
        return MatchNearestNeighbor(a, b, nn_);
      };
    } else if (matcher == "lightglue") {
      LightGlueOptions o;
      o.features = extractor;
      o.n_layers = s.Integer("matcher.n_layers", 0);
      o.depth_confidence = static_cast<float>(s.Number("matcher.depth_confidence", -1));
      o.width_confidence = static_cast<float>(s.Number("matcher.width_confidence", -1));
      o.filter_threshold = static_cast<float>(s.Number("matcher.filter_threshold", 0.1));
      const std::string weights = extractor == "xfeat" ? "lighterglue" : extractor + "-lightglue";
      lightglue_ = std::make_unique<LightGlue>(LoadWeights(weights), o);
      match_ = [this](const Features& a, const Features& b) {
        return lightglue_->Match(InExtractorFrame(a, offset_), InExtractorFrame(b, offset_));
      };
    } else if (matcher == "superglue") {
      SuperGlueOptions o;
      o.sinkhorn_iterations = s.Integer("matcher.sinkhorn_iterations", 50);
      o.match_threshold = static_cast<float>(s.Number("matcher.match_threshold", 0.2));
      o.keypoint_offset = 0.0f;  // InExtractorFrame applies it
      superglue_ = std::make_unique<SuperGlue>(
          LoadWeights("superglue-" + s.Text("matcher.weights", "outdoor")), o);
      match_ = [this](const Features& a, const Features& b) {
        return superglue_->Match(InExtractorFrame(a, offset_), InExtractorFrame(b, offset_));
      };
    } else {
      ThrowError("unknown matcher '" + matcher + "'");
    }
  }

  std::string name() const override { return name_; }
  Features Extract(const cv::Mat& rgb_u8) const override {
    return extractor_.Extract(name_, rgb_u8);
  }
  Matches MatchFeatures(const Features& f0, const Features& f1) const override {
    return match_(f0, f1);
  }

 private:
  std::string name_;
  LearnedExtractor extractor_;
  double offset_;  // keypoint shift for the glue matchers (see InExtractorFrame)
  NnMatcherOptions nn_;
  std::unique_ptr<LightGlue> lightglue_;
  std::unique_ptr<SuperGlue> superglue_;
  std::function<Matches(const Features&, const Features&)> match_;
};

// LoFTR on glue-factory's resized grayscale images, each cropped at the
// bottom/right to sides that are multiples of 8 (fewer than 8 px lost; the
// scale, hence the mapping back to the original, is unchanged).
class LoftrMethod : public Method {
 public:
  LoftrMethod(const MethodOptions& options, const StateDict& weights) : options_(options) {
    const Settings s(options);
    LoftrOptions o;
    o.coarse_threshold = static_cast<float>(s.Number("matcher.coarse_threshold", 0.2));
    o.max_matches = s.Integer("matcher.max_matches", options.max_keypoints);
    // NHWC convolutions: faster here, equal to the reference within 3e-3 px
    // rather than bit for bit (loftr_test.cc), hence off by default.
    o.channels_last = s.Integer("matcher.channels_last", 0) != 0;
    loftr_ = std::make_unique<Loftr>(weights, o);
  }

  std::string name() const override { return "loftr"; }
  bool sparse() const override { return false; }

  PairMatches MatchPair(const cv::Mat& rgb0, const cv::Mat& rgb1,
                        const PairGroundTruth* /*gt*/) const override {
    Timer timer;
    const ResizedImage r0 = PrepareForExtraction("loftr", rgb0, options_);
    const ResizedImage r1 = PrepareForExtraction("loftr", rgb1, options_);
    const LoftrMatches m = loftr_->Match(CropToMultipleOf8(RgbToGrayFloat(r0.image)),
                                         CropToMultipleOf8(RgbToGrayFloat(r1.image)));
    PairMatches out;
    out.scale0_x = r0.scale_x;
    out.scale0_y = r0.scale_y;
    out.scale1_x = r1.scale_x;
    out.scale1_y = r1.scale_y;
    out.keypoints0.reserve(m.keypoints0.size());
    out.keypoints1.reserve(m.keypoints1.size());
    for (size_t i = 0; i < m.keypoints0.size(); ++i) {
      out.keypoints0.push_back(ToOriginalResolution(m.keypoints0[i], r0.scale_x, r0.scale_y));
      out.keypoints1.push_back(ToOriginalResolution(m.keypoints1[i], r1.scale_x, r1.scale_y));
      out.matches.push_back({static_cast<int>(i), static_cast<int>(i), m.confidence[i]});
    }
    out.match_seconds = timer.ElapsedSeconds();
    return out;
  }

 private:
  static cv::Mat CropToMultipleOf8(const cv::Mat& gray) {
    const int w = gray.cols / 8 * 8, h = gray.rows / 8 * 8;
    if (w == 0 || h == 0) {
      ThrowError("loftr: the resized image of " + std::to_string(gray.cols) + "x" +
                 std::to_string(gray.rows) + " px is smaller than 8 px");
    }
    return gray(cv::Rect(0, 0, w, h)).clone();
  }

  MethodOptions options_;
  std::unique_ptr<Loftr> loftr_;
};

}  // namespace

std::unique_ptr<Method> CreateLearnedMethod(const std::string& name,
                                            const MethodOptions& options) {
  if (name == "loftr") {
    return std::make_unique<LoftrMethod>(options, LoadWeights("loftr-outdoor"));
  }
  const size_t plus = name.find('+');
  if (plus == std::string::npos) ThrowError("unknown learned method '" + name + "'");
  std::string matcher = name.substr(plus + 1);
  if (matcher == "lighterglue") matcher = "lightglue";
  return std::make_unique<SparseLearnedMethod>(name, name.substr(0, plus), matcher, options);
}

std::unique_ptr<Method> CreateLoftrMethod(const MethodOptions& options, const StateDict& weights) {
  return std::make_unique<LoftrMethod>(options, weights);
}

}  // namespace internal
}  // namespace citymatch
