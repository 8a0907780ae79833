// The learned components: LibTorch extractors (SuperPoint, DISK, ALIKED,
// XFeat) loaded from their official checkpoints with glue-factory's
// preprocessing; matchers on their features (mutual nearest neighbour,
// LightGlue / LighterGlue, SuperGlue); and LoFTR, a dense matcher.
//
// Keypoints leave Extract in the original resolution (so the caches and the
// benchmarks see one frame). LightGlue and SuperGlue normalise keypoints
// with the image size, so they are handed the keypoints in the frame of the
// resized image the extractor saw, with that image's size, exactly as in
// glue-factory.
#include "citymatch/matching/learned_components.h"

#include <atomic>
#include <cmath>

#include "citymatch/core/error.h"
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
#include "citymatch/matching/registry.h"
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
    LogWarning(name +
               ": file missing; using synthetic weights with the official shapes "
               "(for timing only: the matches mean nothing)");
    return SyntheticStateDict(ShapesOf(name));
  }
  return ReadCheckpoint(ResolveWeights(name));
}

// A network `Net` with an Extract(image) taking what `Input` makes of the
// resized float RGB image (gray for SuperPoint, RGB for the others).
template <typename Net, cv::Mat (*Input)(const cv::Mat&)>
class NetworkExtractor : public FeatureExtractor {
 public:
  template <typename Options>
  NetworkExtractor(const std::string& weights, const Options& options,
                   const ComponentContext& context)
      : method_(context.method), protocol_(context.protocol), net_(LoadWeights(weights), options) {}

  Features Extract(const cv::Mat& rgb_u8) const override {
    const ResizedImage resized = PrepareForExtraction(method_, rgb_u8, protocol_);
    Features f = net_.Extract(Input(resized.image));
    ToOriginalImage(resized, rgb_u8, &f);
    return f;
  }

 private:
  std::string method_;
  MethodOptions protocol_;
  Net net_;
};

cv::Mat AsIs(const cv::Mat& rgb) { return rgb; }
cv::Mat Gray(const cv::Mat& rgb) { return RgbToGrayFloat(rgb); }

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

class NnFeatureMatcher : public FeatureMatcher {
 public:
  explicit NnFeatureMatcher(const NnMatcherOptions& options) : options_(options) {}
  Matches Match(const Features& f0, const Features& f1) const override {
    return MatchNearestNeighbor(f0, f1, options_);
  }

 private:
  NnMatcherOptions options_;
};

// LightGlue or SuperGlue on features in the extractor's frame.
template <typename Net>
class GlueMatcher : public FeatureMatcher {
 public:
  template <typename Options>
  GlueMatcher(const std::string& weights, const Options& options, double offset)
      : net_(LoadWeights(weights), options), offset_(offset) {}
  Matches Match(const Features& f0, const Features& f1) const override {
    return net_.Match(InExtractorFrame(f0, offset_), InExtractorFrame(f1, offset_));
  }

 private:
  Net net_;
  double offset_;
};

// LoFTR on glue-factory's resized grayscale images, each cropped at the
// bottom/right to sides that are multiples of 8 (fewer than 8 px lost; the
// scale, hence the mapping back to the original, is unchanged).
class LoftrMatcher : public DenseMatcher {
 public:
  LoftrMatcher(const StateDict& weights, const LoftrOptions& options, const MethodOptions& protocol)
      : protocol_(protocol), loftr_(weights, options) {}

  PairMatches Match(const cv::Mat& rgb0, const cv::Mat& rgb1,
                    const PairGroundTruth* /*gt*/) const override {
    Timer timer;
    const ResizedImage r0 = PrepareForExtraction("loftr", rgb0, protocol_);
    const ResizedImage r1 = PrepareForExtraction("loftr", rgb1, protocol_);
    const LoftrMatches m = loftr_.Match(CropToMultipleOf8(RgbToGrayFloat(r0.image)),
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

  MethodOptions protocol_;
  Loftr loftr_;
};

}  // namespace

void UseSyntheticWeightsWhenMissing(bool on) { g_synthetic_when_missing = on; }

namespace internal {
namespace {

// Options of each component, named for --set. Their defaults are those of
// the structs; a method entry's `reference` sets what differs.
void BindSuperPoint(SuperPointOptions* o, OptionFields* f) {
  f->Add("max_keypoints", &o->max_keypoints, "top keypoints by score (<= 0: all)");
  f->Add("detection_threshold", &o->detection_threshold, "on the softmax probability");
  f->Add("nms_radius", &o->nms_radius, "non-maximum suppression radius (px)");
  f->Add("remove_borders", &o->remove_borders, "px discarded along each image edge");
  f->Add("channels_last", &o->channels_last, "NHWC convolutions");
}
void CheckSuperPoint(const SuperPointOptions& o, const OptionFields& f) {
  RequireField(f, "nms_radius", o.nms_radius >= 0, ">= 0");
  RequireField(f, "remove_borders", o.remove_borders >= 0, ">= 0");
}
void BindDisk(DiskOptions* o, OptionFields* f) {
  f->Add("max_keypoints", &o->max_keypoints, "top keypoints by score (<= 0: all)");
  f->Add("detection_threshold", &o->detection_threshold, "on the heatmap logit");
  f->Add("nms_window", &o->nms_window, "non-maximum suppression window (odd, px)");
  f->Add("channels_last", &o->channels_last, "NHWC convolutions");
}
void CheckDisk(const DiskOptions& o, const OptionFields& f) {
  RequireField(f, "nms_window", o.nms_window > 0 && o.nms_window % 2 == 1, "odd and positive");
}
void BindAliked(AlikedOptions* o, OptionFields* f) {
  f->Add("model", &o->model_name, "ALIKED configuration (its weight file)", AlikedModelNames());
  f->Add("max_keypoints", &o->max_keypoints, "at most this many keypoints (<= 0: all)");
  f->Add("detection_threshold", &o->detection_threshold, "on the score map (0: top-k only)");
  f->Add("nms_radius", &o->nms_radius, "non-maximum suppression radius (px)");
  f->Add("channels_last", &o->channels_last, "NHWC convolutions");
}
void CheckAliked(const AlikedOptions& o, const OptionFields& f) {
  RequireField(f, "nms_radius", o.nms_radius >= 0, ">= 0");
}
void BindXFeat(XFeatOptions* o, OptionFields* f) {
  f->Add("max_keypoints", &o->top_k, "top keypoints by score");
  f->Add("detection_threshold", &o->detection_threshold, "on the keypoint heatmap");
  f->Add("channels_last", &o->channels_last, "NHWC convolutions");
}
void CheckXFeat(const XFeatOptions& o, const OptionFields& f) {
  RequireField(f, "max_keypoints", o.top_k > 0, "a positive count");
}

void BindNn(NnMatcherOptions* o, OptionFields* f) {
  f->Add("ratio", &o->ratio, "ratio test on the two nearest neighbours (<= 0: off)");
  f->Add("distance", &o->distance, "largest L2 descriptor distance (<= 0: off)");
  f->Add("similarity_scores", &o->similarity_scores,
         "score matches by descriptor similarity (else 1)");
}
void CheckNn(const NnMatcherOptions& o, const OptionFields& f) {
  RequireField(f, "ratio", o.ratio <= 1, "<= 1");
}
void BindLightGlue(LightGlueOptions* o, OptionFields* f) {
  f->Add("depth_confidence", &o->depth_confidence, "> 0: early stopping (reference 0.95)");
  f->Add("width_confidence", &o->width_confidence, "> 0: point pruning (reference 0.99)");
  f->Add("filter_threshold", &o->filter_threshold, "on the match probability");
  f->Add("n_layers", &o->n_layers, "layers run (0: every layer of the checkpoint)");
}
void CheckLightGlue(const LightGlueOptions& o, const OptionFields& f) {
  RequireField(f, "depth_confidence", o.depth_confidence <= 1, "<= 1");
  RequireField(f, "width_confidence", o.width_confidence <= 1, "<= 1");
  RequireField(f, "filter_threshold", o.filter_threshold >= 0 && o.filter_threshold <= 1,
               "in [0, 1]");
  RequireField(f, "n_layers", o.n_layers >= 0, ">= 0");
}

// SuperGlue's network options plus the choice of weights.
struct SuperGlueMatcherOptions {
  SuperGlueOptions net;
  std::string weights = "outdoor";
};
void BindSuperGlue(SuperGlueMatcherOptions* o, OptionFields* f) {
  f->Add("sinkhorn_iterations", &o->net.sinkhorn_iterations, "Sinkhorn iterations");
  f->Add("match_threshold", &o->net.match_threshold, "on exp(log-assignment)");
  f->Add("weights", &o->weights, "outdoor or indoor weights", {"outdoor", "indoor"});
}
void CheckSuperGlue(const SuperGlueMatcherOptions& o, const OptionFields& f) {
  RequireField(f, "sinkhorn_iterations", o.net.sinkhorn_iterations >= 0, ">= 0");
  RequireField(f, "match_threshold", o.net.match_threshold >= 0 && o.net.match_threshold <= 1,
               "in [0, 1]");
}
void BindLoftr(LoftrOptions* o, OptionFields* f) {
  f->Add("coarse_threshold", &o->coarse_threshold, "dual-softmax confidence");
  f->Add("max_matches", &o->max_matches, "top matches by confidence (<= 0: all)");
  // NHWC: faster here, equal to the reference within 3e-3 px rather than
  // bit for bit (loftr_test.cc), hence off by default.
  f->Add("channels_last", &o->channels_last, "NHWC backbone convolutions");
}
void CheckLoftr(const LoftrOptions& o, const OptionFields& f) {
  RequireField(f, "coarse_threshold", o.coarse_threshold >= 0 && o.coarse_threshold <= 1,
               "in [0, 1]");
}

template <typename Net, cv::Mat (*Input)(const cv::Mat&), typename Options>
ExtractorSpec NetworkSpec(const std::string& name, const std::string& description,
                          const std::string& glue_features,
                          typename TypedOptions<Options>::Bind bind,
                          typename TypedOptions<Options>::Validate check,
                          std::function<std::string(const Options&)> weights) {
  ExtractorSpec spec;
  spec.name = name;
  spec.description = description;
  spec.glue_features = glue_features;
  spec.glue_keypoint_offset = name == "superpoint" ? 0.5 : 0.0;
  spec.options = OptionsFactory<Options>(bind, check);
  spec.weights = [weights](const ComponentOptions& o) {
    return std::vector<std::string>{weights(OptionsAs<Options>(o))};
  };
  spec.create = [weights](const ComponentOptions& o, const ComponentContext& c) {
    const Options& options = OptionsAs<Options>(o);
    return std::make_unique<NetworkExtractor<Net, Input>>(weights(options), options, c);
  };
  return spec;
}

std::string LightGlueWeights(const ComponentContext& c) {
  const std::string& features = c.extractor->glue_features;
  if (features.empty()) ThrowError(c.method + ": LightGlue has no weights for these features");
  return features == "xfeat" ? "lighterglue" : features + "-lightglue";
}

void RegisterExtractors() {
  RegisterExtractor(NetworkSpec<SuperPoint, Gray, SuperPointOptions>(
      "superpoint", "SuperPoint (MagicLeap v1)", "superpoint", BindSuperPoint, CheckSuperPoint,
      [](const SuperPointOptions&) { return std::string("superpoint"); }));
  RegisterExtractor(
      NetworkSpec<Disk, AsIs, DiskOptions>("disk", "DISK (depth)", "disk", BindDisk, CheckDisk,
                                           [](const DiskOptions&) { return std::string("disk"); }));
  RegisterExtractor(NetworkSpec<Aliked, AsIs, AlikedOptions>(
      "aliked", "ALIKED", "aliked", BindAliked, CheckAliked,
      [](const AlikedOptions& o) { return o.model_name; }));
  RegisterExtractor(NetworkSpec<XFeat, AsIs, XFeatOptions>(
      "xfeat", "XFeat sparse", "xfeat", BindXFeat, CheckXFeat,
      [](const XFeatOptions&) { return std::string("xfeat"); }));
}

void RegisterMatchers() {
  MatcherSpec nn;
  nn.name = "nn";
  nn.description = "mutual nearest neighbour";
  nn.options = OptionsFactory<NnMatcherOptions>(BindNn, CheckNn);
  nn.create = [](const ComponentOptions& o, const ComponentContext&) {
    return std::make_unique<NnFeatureMatcher>(OptionsAs<NnMatcherOptions>(o));
  };
  RegisterMatcher(nn);

  MatcherSpec lightglue;
  lightglue.name = "lightglue";
  lightglue.description = "LightGlue (LighterGlue for XFeat; layers as in the checkpoint)";
  lightglue.options = OptionsFactory<LightGlueOptions>(BindLightGlue, CheckLightGlue);
  lightglue.weights = [](const ComponentOptions&, const ComponentContext& c) {
    return std::vector<std::string>{LightGlueWeights(c)};
  };
  lightglue.create = [](const ComponentOptions& o, const ComponentContext& c) {
    LightGlueOptions options = OptionsAs<LightGlueOptions>(o);
    options.features = c.extractor->glue_features;
    return std::make_unique<GlueMatcher<LightGlue>>(LightGlueWeights(c), options,
                                                    c.extractor->glue_keypoint_offset);
  };
  RegisterMatcher(lightglue);

  MatcherSpec superglue;
  superglue.name = "superglue";
  superglue.description = "SuperGlue (log-space Sinkhorn with dustbin)";
  superglue.options = OptionsFactory<SuperGlueMatcherOptions>(BindSuperGlue, CheckSuperGlue);
  superglue.weights = [](const ComponentOptions& o, const ComponentContext&) {
    return std::vector<std::string>{"superglue-" + OptionsAs<SuperGlueMatcherOptions>(o).weights};
  };
  superglue.create = [](const ComponentOptions& o, const ComponentContext& c) {
    const SuperGlueMatcherOptions& options = OptionsAs<SuperGlueMatcherOptions>(o);
    SuperGlueOptions net = options.net;
    net.keypoint_offset = 0.0f;  // InExtractorFrame applies the extractor's offset
    return std::make_unique<GlueMatcher<SuperGlue>>("superglue-" + options.weights, net,
                                                    c.extractor->glue_keypoint_offset);
  };
  RegisterMatcher(superglue);

  MatcherSpec loftr;
  loftr.name = "loftr";
  loftr.description =
      "LoFTR outdoor (dense; gray, sides cropped to multiples of 8, top matches by confidence)";
  loftr.dense = true;
  loftr.budget_field = "max_matches";
  loftr.options = OptionsFactory<LoftrOptions>(BindLoftr, CheckLoftr);
  loftr.weights = [](const ComponentOptions&, const ComponentContext&) {
    return std::vector<std::string>{"loftr-outdoor"};
  };
  loftr.create_dense = [](const ComponentOptions& o, const ComponentContext& c) {
    return std::make_unique<LoftrMatcher>(LoadWeights("loftr-outdoor"), OptionsAs<LoftrOptions>(o),
                                          c.protocol);
  };
  RegisterMatcher(loftr);
}

}  // namespace

void RegisterLearnedComponents() {
  RegisterExtractors();
  RegisterMatchers();
  // ALIKED and XFeat matches carry their descriptor similarity; the
  // glue-factory SuperPoint/DISK baselines score every match 1.
  const std::string similarity = "matcher.similarity_scores=1";
  RegisterMethod({"superpoint+nn", "superpoint", "nn", {}, {}, ""});
  RegisterMethod({"disk+nn", "disk", "nn", {}, {}, ""});
  RegisterMethod({"aliked+nn",
                  "aliked",
                  "nn",
                  {similarity},
                  {},
                  "LightGlue's ALIKED wrapper: scores above extractor.detection_threshold, at most "
                  "the budget"});
  RegisterMethod({"xfeat+nn", "xfeat", "nn", {similarity}, {}, ""});
  RegisterMethod({"superpoint+superglue", "superpoint", "superglue", {}, {}, ""});
  RegisterMethod({"superpoint+lightglue", "superpoint", "lightglue", {}, {}, ""});
  RegisterMethod({"disk+lightglue", "disk", "lightglue", {}, {1024, 480, 1600}, ""});
  // glue-factory's aliked+lightglue takes the top max_keypoints (threshold 0).
  RegisterMethod({"aliked+lightglue",
                  "aliked",
                  "lightglue",
                  {"extractor.detection_threshold=0"},
                  {},
                  "glue-factory's configuration: the top budget, no threshold"});
  RegisterMethod({"xfeat+lighterglue", "xfeat", "lightglue", {}, {}, ""});
  RegisterMethod({"loftr", "", "loftr", {}, {1024, 480, 1024}, ""});
}

std::unique_ptr<Method> CreateLoftrMethod(const MethodOptions& options, const StateDict& weights) {
  LoftrOptions o;
  o.max_matches = options.max_keypoints;
  OptionFields fields("matcher.");
  BindLoftr(&o, &fields);
  for (const auto& [key, value] : options.settings) fields.Set(key, value);
  CheckLoftr(o, fields);
  return std::make_unique<Method>("loftr", std::make_unique<LoftrMatcher>(weights, o, options),
                                  /*needs_ground_truth=*/false);
}

}  // namespace internal
}  // namespace citymatch
