#include "citymatch/matching/method.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/timer.h"
#include "citymatch/matching/registry_internal.h"
#include "citymatch/nn/weights.h"

namespace citymatch {

Features Method::Extract(const cv::Mat& /*rgb_u8*/) const {
  ThrowError("method " + name() + " does not extract per image");
}

Matches Method::MatchFeatures(const Features& /*f0*/, const Features& /*f1*/) const {
  ThrowError("method " + name() + " does not match features");
}

PairMatches Method::MatchPair(const cv::Mat& rgb0, const cv::Mat& rgb1,
                              const PairGroundTruth* /*gt*/) const {
  PairMatches out;
  Timer timer;
  const Features f0 = Extract(rgb0);
  const Features f1 = Extract(rgb1);
  out.extract_seconds = timer.ElapsedSeconds();
  timer.Restart();
  out.matches = MatchFeatures(f0, f1);
  out.match_seconds = timer.ElapsedSeconds();
  out.keypoints0 = f0.keypoints;
  out.keypoints1 = f1.keypoints;
  out.scale0_x = f0.scale_x;
  out.scale0_y = f0.scale_y;
  out.scale1_x = f1.scale_x;
  out.scale1_y = f1.scale_y;
  return out;
}

namespace {

const std::vector<std::string> kLightGlueSettings = {
    "matcher.depth_confidence=-1", "matcher.width_confidence=-1", "matcher.filter_threshold=0.1",
    "matcher.n_layers=0"};

MethodInfo LearnedMethodInfo(const std::string& name, const std::vector<std::string>& weights,
                             const std::string& description,
                             const std::vector<std::string>& settings = {}) {
  MethodInfo info{name, description, true, "", weights, settings};
  for (const std::string& w : weights) {
    try {
      ResolveWeights(w);
    } catch (const Error& e) {
      info.available = false;
      info.missing_reason += (info.missing_reason.empty() ? "" : "; ") + std::string(e.what());
    }
  }
  return info;
}

}  // namespace

void AddMethodSetting(const std::string& key_value, MethodOptions* options) {
  const size_t eq = key_value.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == key_value.size()) {
    ThrowError("--set '" + key_value + "': expected KEY=VALUE, e.g. matcher.depth_confidence=0.95");
  }
  options->settings[key_value.substr(0, eq)] = key_value.substr(eq + 1);
}

int ReferenceResize(const std::string& method, const std::string& benchmark) {
  if (benchmark == "hpatches") return 480;
  if (method == "loftr") return 1024;
  if (benchmark == "tum" && method == "disk+lightglue") return 1024;
  return 1600;
}

ResizedImage PrepareForExtraction(const std::string& method, const cv::Mat& rgb_u8,
                                  const MethodOptions& options) {
  if (rgb_u8.empty() || rgb_u8.depth() != CV_8U ||
      (rgb_u8.channels() != 3 && rgb_u8.channels() != 1)) {
    ThrowError(method + ": Extract expects a non-empty 8-bit RGB image");
  }
  cv::Mat rgb = rgb_u8;
  if (rgb.channels() == 1) cv::cvtColor(rgb_u8, rgb, cv::COLOR_GRAY2RGB);
  return ResizeGlueFactory(ToFloat(rgb), options.resize, options.resize_side, /*antialias=*/true);
}

void ToOriginalImage(const ResizedImage& resized, const cv::Mat& original, Features* f) {
  for (Eigen::Vector2d& kp : f->keypoints) {
    kp = ToOriginalResolution(kp, resized.scale_x, resized.scale_y);
  }
  f->image_width = original.cols;
  f->image_height = original.rows;
  f->scale_x = resized.scale_x;
  f->scale_y = resized.scale_y;
}

std::vector<MethodInfo> ListMethods() {
  return {
      {"sift+flann", "OpenCV SIFT (RootSIFT, 2048 kp) + FLANN kd-tree, ratio 0.7", true, "", {},
       {}},
      {"orb+nn", "OpenCV ORB (2048 kp) + brute-force Hamming, cross-check", true, "", {}, {}},
      {"akaze+nn", "OpenCV AKAZE (2048 strongest) + brute-force Hamming, cross-check", true, "", {},
       {}},
      {"oracle", "matches generated from the ground-truth geometry (validates the evaluation)",
       true, "", {}, {}},
      LearnedMethodInfo("superpoint+nn", {"superpoint"},
                        "SuperPoint (MagicLeap v1, 2048 kp) + mutual nearest neighbour"),
      LearnedMethodInfo("disk+nn", {"disk"}, "DISK (depth, 2048 kp) + mutual nearest neighbour"),
      LearnedMethodInfo("aliked+nn", {"aliked-n16"},
                        "ALIKED-n16 (LightGlue configuration: threshold 0.2, NMS radius 2, at "
                        "most max_keypoints) + mutual nearest neighbour"),
      LearnedMethodInfo("xfeat+nn", {"xfeat"},
                        "XFeat sparse (top max_keypoints, threshold 0.05) + mutual nearest "
                        "neighbour"),
      LearnedMethodInfo("superpoint+superglue", {"superpoint", "superglue-outdoor"},
                        "SuperPoint (2048 kp, NMS 3) + SuperGlue outdoor (50 Sinkhorn iterations, "
                        "threshold 0.2)",
                        {"matcher.sinkhorn_iterations=50", "matcher.match_threshold=0.2",
                         "matcher.weights=outdoor"}),
      LearnedMethodInfo("superpoint+lightglue", {"superpoint", "superpoint-lightglue"},
                        "SuperPoint (2048 kp, NMS 3) + LightGlue (9 layers, adaptivity off, "
                        "filter 0.1)",
                        kLightGlueSettings),
      LearnedMethodInfo("disk+lightglue", {"disk", "disk-lightglue"},
                        "DISK (depth, 2048 kp) + LightGlue (adaptivity off, filter 0.1)",
                        kLightGlueSettings),
      LearnedMethodInfo("aliked+lightglue", {"aliked-n16", "aliked-lightglue"},
                        "ALIKED-n16 (top 2048) + LightGlue (adaptivity off, filter 0.1)",
                        kLightGlueSettings),
      LearnedMethodInfo("xfeat+lighterglue", {"xfeat", "lighterglue"},
                        "XFeat sparse (top 2048) + LighterGlue (layers as in the checkpoint, "
                        "adaptivity off, filter 0.1)",
                        kLightGlueSettings),
      LearnedMethodInfo("loftr", {"loftr-outdoor"},
                        "LoFTR outdoor (dense; gray, 1024 px, sides cropped to multiples of 8, "
                        "coarse threshold 0.2, top max_keypoints matches by confidence)",
                        {"matcher.coarse_threshold=0.2", "matcher.max_matches=<max_keypoints>",
                         "matcher.channels_last=0"}),
  };
}

std::vector<std::string> MethodWeights(const std::string& method,
                                       const MethodSettings& settings) {
  for (const MethodInfo& m : ListMethods()) {
    if (m.name != method) continue;
    std::vector<std::string> weights = m.weights;
    const auto it = settings.find("matcher.weights");
    if (method == "superpoint+superglue" && it != settings.end()) {
      weights.back() = "superglue-" + it->second;
    }
    return weights;
  }
  return {};
}

nlohmann::json MethodWeightsSummary(const std::string& method, const MethodSettings& settings) {
  nlohmann::json list = nlohmann::json::array();
  for (const std::string& w : MethodWeights(method, settings)) list.push_back(WeightsSummaryEntry(w));
  return list;
}

bool MethodUsesReconstructedWeights(const std::string& method, const MethodSettings& settings) {
  for (const std::string& w : MethodWeights(method, settings)) {
    if (CheckWeights(w).reconstruction) return true;
  }
  return false;
}

std::unique_ptr<Method> CreateMethod(const std::string& name, const MethodOptions& options) {
  const std::vector<MethodInfo> methods = ListMethods();
  const auto info = std::find_if(methods.begin(), methods.end(),
                                 [&](const MethodInfo& m) { return m.name == name; });
  if (info == methods.end()) {
    std::string known;
    for (const MethodInfo& m : methods) known += (known.empty() ? "" : ", ") + m.name;
    ThrowError("unknown method '" + name + "' (known: " + known + ")");
  }
  // Reject settings the method does not read, naming those it does.
  for (const auto& [key, value] : options.settings) {
    bool known_key = false;
    std::string keys;
    for (const std::string& kv : info->settings) {
      known_key = known_key || kv.substr(0, kv.find('=')) == key;
      keys += (keys.empty() ? "" : ", ") + kv;
    }
    if (!known_key) {
      ThrowError("--set " + key + "=" + value + ": " + name + " has no setting '" + key + "'" +
                 (keys.empty() ? " (it has none)" : " (it has: " + keys + ")"));
    }
  }
  if (const auto it = options.settings.find("matcher.weights");
      it != options.settings.end() && it->second != "outdoor" && it->second != "indoor") {
    ThrowError("--set matcher.weights=" + it->second + ": expected outdoor or indoor");
  }
  if (name == "sift+flann" || name == "orb+nn" || name == "akaze+nn") {
    return internal::CreateClassicalMethod(name, options);
  }
  if (name == "oracle") return internal::CreateOracleMethod(options);
  return internal::CreateLearnedMethod(name, options);
}

}  // namespace citymatch
