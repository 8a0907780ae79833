#include "citymatch/matching/method.h"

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

MethodInfo LearnedMethodInfo(const std::string& name, const std::string& weights,
                             const std::string& description) {
  MethodInfo info{name, description, true, "", weights};
  try {
    ResolveWeights(weights);
  } catch (const Error& e) {
    info.available = false;
    info.missing_reason = e.what();
  }
  return info;
}

}  // namespace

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
      {"sift+flann", "OpenCV SIFT (RootSIFT, 2048 kp) + FLANN kd-tree, ratio 0.7", true, ""},
      {"orb+nn", "OpenCV ORB (2048 kp) + brute-force Hamming, cross-check", true, ""},
      {"akaze+nn", "OpenCV AKAZE (2048 strongest) + brute-force Hamming, cross-check", true, ""},
      {"oracle", "matches generated from the ground-truth geometry (validates the evaluation)",
       true, ""},
      LearnedMethodInfo("superpoint+nn", "superpoint",
                        "SuperPoint (MagicLeap v1, 2048 kp) + mutual nearest neighbour"),
      LearnedMethodInfo("disk+nn", "disk", "DISK (depth, 2048 kp) + mutual nearest neighbour"),
      LearnedMethodInfo("aliked+nn", "aliked-n16",
                        "ALIKED-n16 (LightGlue configuration: threshold 0.2, NMS radius 2, at "
                        "most max_keypoints) + mutual nearest neighbour"),
      LearnedMethodInfo("xfeat+nn", "xfeat",
                        "XFeat sparse (top max_keypoints, threshold 0.05) + mutual nearest "
                        "neighbour"),
  };
}

std::string MethodWeightsName(const std::string& method) {
  for (const MethodInfo& m : ListMethods()) {
    if (m.name == method) return m.weights;
  }
  return "";
}

std::unique_ptr<Method> CreateMethod(const std::string& name, const MethodOptions& options) {
  if (name == "sift+flann" || name == "orb+nn" || name == "akaze+nn") {
    return internal::CreateClassicalMethod(name, options);
  }
  if (name == "oracle") return internal::CreateOracleMethod(options);
  if (name == "superpoint+nn" || name == "disk+nn") {
    return internal::CreateLearnedNnMethod(name, options);
  }
  if (name == "aliked+nn" || name == "xfeat+nn") {
    return internal::CreateAlikedXFeatMethod(name, options);
  }
  std::string known;
  for (const MethodInfo& m : ListMethods()) known += (known.empty() ? "" : ", ") + m.name;
  ThrowError("unknown method '" + name + "' (known: " + known + ")");
}

}  // namespace citymatch
