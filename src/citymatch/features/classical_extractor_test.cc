#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <set>

#include "citymatch/core/test_paths.h"
#include "citymatch/core/error.h"
#include "citymatch/features/features.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

const std::string kGraffiti =
    std::string(CITYMATCH_SHARED_DIR) + "/data/hpatches/hpatches-sequences-release/v_graffiti/";

// The glue-factory preprocessing at full resolution.
cv::Mat GrayU8(const std::string& path) {
  return GrayFloatToU8(RgbToGrayFloat(ToFloat(LoadImageRGB(path))));
}

void ExpectIdentical(const Features& a, const Features& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a.keypoints[i], b.keypoints[i]) << i;
    ASSERT_EQ(a.scores[i], b.scores[i]) << i;
  }
  ASSERT_EQ(a.descriptors.size(), b.descriptors.size());
  if (!a.descriptors.empty()) {
    EXPECT_EQ(cv::norm(a.descriptors, b.descriptors, cv::NORM_INF), 0.0);
  }
}

TEST(ClassicalExtractor, SiftRootSiftOnGraffiti) {
  const cv::Mat gray = GrayU8(kGraffiti + "1.ppm");
  const auto sift = CreateClassicalExtractor("sift", {});
  EXPECT_EQ(sift->name(), "sift");
  const Features f = sift->Extract(gray, cv::Mat());
  EXPECT_GT(f.size(), 1000u);
  EXPECT_LE(f.size(), 2048u);
  EXPECT_FALSE(f.binary);
  EXPECT_EQ(f.image_width, 800);
  EXPECT_EQ(f.image_height, 640);
  ASSERT_EQ(f.descriptors.rows, static_cast<int>(f.size()));
  ASSERT_EQ(f.descriptors.cols, 128);
  ASSERT_EQ(f.descriptors.type(), CV_32F);
  ASSERT_EQ(f.scores.size(), f.size());
  for (int r = 0; r < f.descriptors.rows; ++r) {
    EXPECT_NEAR(cv::norm(f.descriptors.row(r), cv::NORM_L2), 1.0, 1e-5) << r;
    double lo;
    cv::minMaxLoc(f.descriptors.row(r), &lo);
    EXPECT_GT(lo, 0.0) << r;  // clipped at eps before the square root
  }
  // filter_dog_point leaves one keypoint per integer pixel.
  std::set<std::pair<long, long>> pixels;
  for (const Eigen::Vector2d& kp : f.keypoints) {
    EXPECT_TRUE(pixels.insert({std::lrint(kp.x() - 0.5), std::lrint(kp.y() - 0.5)}).second)
        << kp.transpose();
    EXPECT_GE(kp.x(), -0.5);
    EXPECT_LT(kp.x(), 799.5);
  }
  for (float s : f.scores) EXPECT_GT(s, 0.f);
}

TEST(ClassicalExtractor, MaxKeypointsAndPlainSift) {
  const cv::Mat gray = GrayU8(kGraffiti + "1.ppm");
  ClassicalExtractorOptions options;
  options.max_keypoints = 300;
  options.rootsift = false;
  const Features f = CreateClassicalExtractor("sift", options)->Extract(gray, cv::Mat());
  EXPECT_LE(f.size(), 300u);
  // OpenCV keeps 300 before the duplicate filter, so fewer remain.
  EXPECT_GT(f.size(), 200u);
  // Plain OpenCV SIFT descriptors are L2-normalised then scaled to 512.
  EXPECT_GT(cv::norm(f.descriptors.row(0), cv::NORM_L2), 100.0);
  for (const char* name : {"orb", "akaze"}) {
    const Features g = CreateClassicalExtractor(name, options)->Extract(gray, cv::Mat());
    EXPECT_LE(g.size(), 300u) << name;
    EXPECT_GT(g.size(), 200u) << name;
  }
}

TEST(ClassicalExtractor, Deterministic) {
  const cv::Mat gray = GrayU8(kGraffiti + "2.ppm");
  for (const char* name : {"sift", "orb", "akaze"}) {
    const auto e = CreateClassicalExtractor(name, {});
    SCOPED_TRACE(name);
    ExpectIdentical(e->Extract(gray, cv::Mat()), e->Extract(gray, cv::Mat()));
  }
}

TEST(ClassicalExtractor, OrbAndAkazeBinary) {
  const cv::Mat gray = GrayU8(kGraffiti + "1.ppm");
  for (const char* name : {"orb", "akaze"}) {
    SCOPED_TRACE(name);
    const Features f = CreateClassicalExtractor(name, {})->Extract(gray, cv::Mat());
    EXPECT_TRUE(f.binary);
    EXPECT_GT(f.size(), 500u);
    EXPECT_LE(f.size(), 2048u);
    EXPECT_EQ(f.descriptors.type(), CV_8U);
    EXPECT_EQ(f.descriptors.rows, static_cast<int>(f.size()));
    EXPECT_EQ(f.scores.size(), f.size());
  }
  // AKAZE keeps the strongest: with a small cap, every kept response is at
  // least as large as any response the full run has beyond the cap.
  ClassicalExtractorOptions small;
  small.max_keypoints = 100;
  const Features top = CreateClassicalExtractor("akaze", small)->Extract(gray, cv::Mat());
  const Features all = CreateClassicalExtractor("akaze", {})->Extract(gray, cv::Mat());
  ASSERT_EQ(top.size(), 100u);
  std::vector<float> sorted = all.scores;
  std::sort(sorted.rbegin(), sorted.rend());
  EXPECT_EQ(*std::min_element(top.scores.begin(), top.scores.end()), sorted[99]);
}

// A textured image with a pure white band on the left and pure black at the
// bottom, as a texture's no-data area: with the mask no keypoint may lie in
// the band or on its (high-contrast) edge.
TEST(ClassicalExtractor, MaskKeepsKeypointsOutOfNoDataBands) {
  const cv::Mat rgb = LoadImageRGB(kGraffiti + "1.ppm");
  cv::Mat img = rgb.clone();
  img.colRange(0, 150).setTo(cv::Scalar::all(255));
  img.rowRange(560, 640).setTo(cv::Scalar::all(0));
  const cv::Mat mask = BlackWhiteMask(img);
  // Band x < 150 grows to x < 159; bottom band y >= 560 to y >= 551.
  EXPECT_EQ(mask.at<uchar>(300, 158), 0);
  EXPECT_EQ(mask.at<uchar>(300, 159), 255);
  EXPECT_EQ(mask.at<uchar>(551, 400), 0);
  EXPECT_EQ(mask.at<uchar>(550, 400), 255);
  const cv::Mat gray = GrayFloatToU8(RgbToGrayFloat(ToFloat(img)));
  for (const char* name : {"sift", "orb", "akaze"}) {
    SCOPED_TRACE(name);
    const auto e = CreateClassicalExtractor(name, {});
    const Features unmasked = e->Extract(gray, cv::Mat());
    int on_edge = 0;
    for (const Eigen::Vector2d& kp : unmasked.keypoints) on_edge += kp.x() < 159 || kp.y() > 551;
    EXPECT_GT(on_edge, 0);  // the band's edge does attract keypoints
    const Features f = e->Extract(gray, mask);
    EXPECT_GT(f.size(), 300u);
    for (const Eigen::Vector2d& kp : f.keypoints) {
      EXPECT_GE(kp.x(), 158.5) << kp.transpose();
      EXPECT_LE(kp.y(), 551.5) << kp.transpose();
    }
  }
}

TEST(ClassicalExtractor, RejectsBadInput) {
  EXPECT_THROW(CreateClassicalExtractor("surf", {}), Error);
  const auto sift = CreateClassicalExtractor("sift", {});
  EXPECT_THROW(sift->Extract(cv::Mat(10, 10, CV_8UC3), cv::Mat()), Error);
  EXPECT_THROW(sift->Extract(cv::Mat(10, 10, CV_8U), cv::Mat(5, 5, CV_8U)), Error);
  // A flat image has no keypoints but a well-formed empty result.
  const Features f = sift->Extract(cv::Mat(64, 64, CV_8U, cv::Scalar(7)), cv::Mat());
  EXPECT_EQ(f.size(), 0u);
  EXPECT_EQ(f.descriptors.rows, 0);
}

}  // namespace
}  // namespace citymatch
