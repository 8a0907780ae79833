#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <future>
#include <sstream>

#include "citymatch/core/error.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/hpatches.h"
#include "citymatch/features/features.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/classical_matchers.h"
#include "citymatch/matching/method.h"
#include "citymatch/nn/kornia_resize.h"

namespace citymatch {
namespace {

const std::string kData = std::string(CITYMATCH_SHARED_DIR) + "/data/";
const std::string kGraffiti = kData + "hpatches/hpatches-sequences-release/v_graffiti/";

Eigen::Vector2d Apply(const Eigen::Matrix3d& h, const Eigen::Vector2d& p) {
  return (h * p.homogeneous()).hnormalized();
}

// Fraction of matches whose keypoint in image 1 is within `px` of the
// keypoint of image 0 mapped by the GT homography.
double InlierFraction(const std::vector<Eigen::Vector2d>& kp0,
                      const std::vector<Eigen::Vector2d>& kp1, const Matches& matches,
                      const Eigen::Matrix3d& h, double px, double* median = nullptr) {
  if (matches.empty()) return 0.0;
  std::vector<double> errors;
  for (const Match& m : matches) errors.push_back((Apply(h, kp0[m.i0]) - kp1[m.i1]).norm());
  const double inliers =
      std::count_if(errors.begin(), errors.end(), [&](double e) { return e < px; });
  if (median) {
    std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
    *median = errors[errors.size() / 2];
  }
  return inliers / errors.size();
}

struct PairResult {
  size_t matches = 0;
  double inlier_fraction = 0.0;
  double median = 0.0;
};

PairResult RunPair(const std::string& method_name, const MethodOptions& options,
                   const std::string& path0, const std::string& path1, const Eigen::Matrix3d& h) {
  const auto method = CreateMethod(method_name, options);
  const PairMatches pm = method->MatchPair(LoadImageRGB(path0), LoadImageRGB(path1), nullptr);
  PairResult r;
  r.matches = pm.matches.size();
  r.inlier_fraction = InlierFraction(pm.keypoints0, pm.keypoints1, pm.matches, h, 3.0, &r.median);
  std::printf("[ info ] %s resize %d: %zu matches, %.1f%% within 3 px, median %.2f px\n",
              method_name.c_str(), options.resize, r.matches, 100 * r.inlier_fraction, r.median);
  return r;
}

TEST(ClassicalMethod, SiftFlannGraffitiFullResolution) {
  MethodOptions options;
  options.resize = 0;
  const PairResult r = RunPair("sift+flann", options, kGraffiti + "1.ppm", kGraffiti + "2.ppm",
                               ReadHPatchesHomography(kGraffiti + "H_1_2"));
  EXPECT_GT(r.matches, 500u);
  EXPECT_GT(r.inlier_fraction, 0.7);
  EXPECT_LT(r.median, 1.5);
}

// HPatches protocol: short side 480 (800x640 -> 600x480, i.e. long side
// 600). The method returns original-resolution keypoints, so the original H
// applies; the extractor on the resized images needs the corrected H.
TEST(ClassicalMethod, SiftFlannGraffitiShortSide480) {
  const Eigen::Matrix3d h = ReadHPatchesHomography(kGraffiti + "H_1_2");
  MethodOptions options;
  options.resize = 600;
  const PairResult r = RunPair("sift+flann", options, kGraffiti + "1.ppm", kGraffiti + "2.ppm", h);
  EXPECT_GT(r.matches, 400u);
  EXPECT_GT(r.inlier_fraction, 0.7);

  std::vector<Features> f;
  std::vector<ResizedImage> resized;
  for (const char* name : {"1.ppm", "2.ppm"}) {
    resized.push_back(
        ResizeGlueFactory(ToFloat(LoadImageRGB(kGraffiti + name)), 480, ResizeSide::kShort));
    ASSERT_EQ(resized.back().image.size(), cv::Size(600, 480));
    // The method resizes as kornia does (the fast path only gives the scales).
    resized.back().image =
        KorniaResizeBilinear(ToFloat(LoadImageRGB(kGraffiti + name)), cv::Size(600, 480));
    f.push_back(CreateClassicalExtractor("sift", {})
                    ->Extract(GrayFloatToU8(RgbToGrayFloat(resized.back().image)), cv::Mat()));
  }
  const Eigen::Matrix3d s0 =
      Eigen::Vector3d(resized[0].scale_x, resized[0].scale_y, 1.0).asDiagonal();
  const Eigen::Matrix3d s1 =
      Eigen::Vector3d(resized[1].scale_x, resized[1].scale_y, 1.0).asDiagonal();
  const Eigen::Matrix3d h_resized = s1 * h * s0.inverse();
  const Matches m = MatchFlannRatio(f[0], f[1], 0.7);
  EXPECT_EQ(m.size(), r.matches);  // same pipeline, same matches
  EXPECT_GT(InlierFraction(f[0].keypoints, f[1].keypoints, m, h_resized, 3.0), 0.7);
}

TEST(ClassicalMethod, OrbAndAkazeOnBoat) {
  const Eigen::Matrix3d h = ReadHPatchesHomography(kData + "boat/H.txt");
  for (const char* name : {"orb+nn", "akaze+nn", "sift+flann"}) {
    SCOPED_TRACE(name);
    const PairResult r =
        RunPair(name, MethodOptions(), kData + "boat/boat1.png", kData + "boat/boat2.png", h);
    EXPECT_GT(r.matches, 300u);
    EXPECT_GT(r.inlier_fraction, 0.5);
  }
}

TEST(ClassicalMethod, KeypointsInOriginalResolution) {
  const cv::Mat rgb = LoadImageRGB(kGraffiti + "1.ppm");
  MethodOptions small;
  small.resize = 400;  // 800x640 -> 400x320, scale 0.5
  const auto method = CreateMethod("sift+flann", small);
  const Features f = method->Extract(rgb);
  EXPECT_EQ(f.image_width, 800);
  EXPECT_EQ(f.image_height, 640);
  ASSERT_GT(f.size(), 100u);
  // Same keypoints as the extractor on the resized image, mapped by
  // (x + 0.5) / 0.5 - 0.5.
  const ResizedImage r = ResizeGlueFactory(ToFloat(rgb), 400, ResizeSide::kLong);
  const Features g = CreateClassicalExtractor("sift", {})
                         ->Extract(GrayFloatToU8(RgbToGrayFloat(r.image)), BlackWhiteMask([&] {
                                     cv::Mat u8;
                                     r.image.convertTo(u8, CV_8U, 255.0);
                                     return u8;
                                   }()));
  ASSERT_EQ(f.size(), g.size());
  for (size_t i = 0; i < f.size(); ++i) {
    EXPECT_NEAR(f.keypoints[i].x(), 2 * g.keypoints[i].x() + 0.5, 1e-9);
    EXPECT_NEAR(f.keypoints[i].y(), 2 * g.keypoints[i].y() + 0.5, 1e-9);
    EXPECT_GE(f.keypoints[i].x(), -0.5);
    EXPECT_LE(f.keypoints[i].x(), 799.5);
  }
}

// A facade texture whose no-data area (pure black/white, about 70% of this
// one) must stay free of keypoints: every keypoint, mapped to the resized
// image the detector saw, falls on a valid pixel of the mask there.
TEST(ClassicalMethod, BlackWhiteMaskOnFacadeTexture) {
  const cv::Mat rgb = LoadImageRGB(
      kData +
      "tum_facade/facade/arcisstrasse/build1/DEBY_LOD2_4959457_DSC04702_I5lTdwF0EKTZhEGgPCgo.jpg");
  const ResizedImage r = ResizeGlueFactory(ToFloat(rgb), 1600, ResizeSide::kLong);
  // As the seed pipeline: saturated pixels of the original image, resized
  // by nearest neighbour, then eroded and dilated in detector pixels.
  const cv::Mat mask =
      DetectionMaskFromInvalid(KorniaResizeNearest(SaturatedPixels(rgb), r.image.size()));
  EXPECT_GT(1.0 - cv::countNonZero(mask) / static_cast<double>(mask.total()), 0.5);
  auto masked_count = [&](const Features& f) {
    int n = 0;
    for (const Eigen::Vector2d& kp : f.keypoints) {
      const int x = cvRound((kp.x() + 0.5) * r.scale_x - 0.5);
      const int y = cvRound((kp.y() + 0.5) * r.scale_y - 0.5);
      n += mask.at<uchar>(y, x) == 0;
    }
    return n;
  };
  for (const char* name : {"sift+flann", "orb+nn", "akaze+nn"}) {
    SCOPED_TRACE(name);
    MethodOptions options;
    const Features with_mask = CreateMethod(name, options)->Extract(rgb);
    options.black_white_mask = false;
    const Features without = CreateMethod(name, options)->Extract(rgb);
    EXPECT_GT(with_mask.size(), 500u);
    EXPECT_EQ(masked_count(with_mask), 0);
    EXPECT_GT(masked_count(without), 10);  // the no-data edge attracts detections
  }
}

TEST(ClassicalMethod, DeterministicAndThreadSafe) {
  const cv::Mat rgb0 = LoadImageRGB(kData + "boat/boat1.png");
  const cv::Mat rgb1 = LoadImageRGB(kData + "boat/boat2.png");
  for (const char* name : {"sift+flann", "orb+nn", "akaze+nn"}) {
    SCOPED_TRACE(name);
    MethodOptions options;
    options.resize = 0;  // the default 1600 upsamples boat; slow and not needed here
    const auto method = CreateMethod(name, options);
    const PairMatches a = method->MatchPair(rgb0, rgb1, nullptr);
    // Two more runs at once on the same method object.
    auto run = [&] { return method->MatchPair(rgb0, rgb1, nullptr); };
    auto fb = std::async(std::launch::async, run);
    auto fc = std::async(std::launch::async, run);
    for (const PairMatches& b : {fb.get(), fc.get()}) {
      ASSERT_EQ(a.keypoints0, b.keypoints0);
      ASSERT_EQ(a.keypoints1, b.keypoints1);
      ASSERT_EQ(a.matches.size(), b.matches.size());
      for (size_t i = 0; i < a.matches.size(); ++i) {
        EXPECT_EQ(a.matches[i].i0, b.matches[i].i0);
        EXPECT_EQ(a.matches[i].i1, b.matches[i].i1);
        EXPECT_EQ(b.matches[i].score, 1.0f);
      }
    }
  }
}

TEST(ClassicalMethod, MatchersHandleEmptyAndMismatchedInput) {
  Features empty;
  empty.descriptors = cv::Mat(0, 128, CV_32F);
  Features one;
  one.keypoints = {Eigen::Vector2d(1, 2)};
  one.descriptors = cv::Mat(1, 128, CV_32F, cv::Scalar(0.1));
  EXPECT_TRUE(MatchFlannRatio(empty, one).empty());
  EXPECT_TRUE(MatchFlannRatio(one, one).empty());  // no second neighbour
  EXPECT_EQ(MatchBruteForceCrossCheck(one, one).size(), 1u);
  Features broken = one;
  broken.keypoints.push_back(Eigen::Vector2d(3, 4));
  EXPECT_THROW(MatchBruteForceCrossCheck(broken, one), Error);
  EXPECT_THROW(CreateMethod("sift+nn"), Error);
}

// Runtime of extraction at the 1600 px protocol on a car image (2464x2056);
// printed, not asserted (the machine is shared).
TEST(ClassicalMethod, TimingAt1600) {
  const std::string car =
      kData + "tum_facade/car/gabelsburgerstrasse/build3/307t_2021_031121_296586_251_9.jpg";
  const cv::Mat rgb = LoadImageRGB(car);
  for (const char* name : {"sift+flann", "orb+nn", "akaze+nn"}) {
    const auto method = CreateMethod(name);
    Timer timer;
    const Features f = method->Extract(rgb);
    const double extract = timer.ElapsedSeconds();
    timer.Restart();
    const Matches m = method->MatchFeatures(f, f);
    std::printf("[ info ] %s at 1600 px: %zu keypoints, extract %.3f s, self-match %.3f s\n", name,
                f.size(), extract, timer.ElapsedSeconds());
    EXPECT_GT(f.size(), 100u);
    EXPECT_EQ(f.image_width, 2464);
  }
}

}  // namespace
}  // namespace citymatch
