#include "citymatch/viz/match_image.h"

#include <gtest/gtest.h>

#include "citymatch/core/error.h"
#include "citymatch/viz/plot.h"

namespace citymatch {
namespace {

bool IsGreen(const cv::Vec3b& p) { return p[1] > 150 && p[0] < 80 && p[2] < 80; }
bool IsRed(const cv::Vec3b& p) { return p[0] > 150 && p[1] < 80 && p[2] < 80; }

struct Scene {
  cv::Mat rgb0 = cv::Mat(200, 300, CV_8UC3, cv::Scalar(128, 128, 128));
  cv::Mat rgb1 = cv::Mat(100, 150, CV_8UC3, cv::Scalar(128, 128, 128));
  // A horizontal inlier at y = 49.5 (scaled) and an outlier at y = 150.
  std::vector<Eigen::Vector2d> kp0 = {{50, 49.5}, {50, 149.5}};
  std::vector<Eigen::Vector2d> kp1 = {{100, 24.5}, {100, 74.5}};
  Matches matches = {{0, 0, 1.f}, {1, 1, 1.f}};
  std::vector<bool> inlier = {true, false};
};

TEST(DrawMatches, SizeAndColours) {
  Scene s;
  DrawMatchesOptions o;
  o.gap = 10;
  o.thickness = 3;
  o.title = "sift+flann";
  const cv::Mat img = DrawMatches(s.rgb0, s.rgb1, s.kp0, s.kp1, s.matches, s.inlier, o);
  ASSERT_EQ(img.type(), CV_8UC3);
  // Image 1 is scaled x2 to the common height 200: width 300 + 10 + 300.
  EXPECT_EQ(img.cols, 610);
  const int header = img.rows - 200;
  EXPECT_GT(header, 10);
  // Midpoints of the two lines: image-0 x 50 -> image-1 x 100*2+0.5 + 310.
  const int mid_x = (50 + 310 + 200) / 2;
  EXPECT_TRUE(IsGreen(img.at<cv::Vec3b>(header + 50, mid_x)))
      << img.at<cv::Vec3b>(header + 50, mid_x);
  EXPECT_TRUE(IsRed(img.at<cv::Vec3b>(header + 150, mid_x)))
      << img.at<cv::Vec3b>(header + 150, mid_x);
  // Away from the lines the images are untouched.
  EXPECT_EQ(img.at<cv::Vec3b>(header + 100, mid_x), cv::Vec3b(128, 128, 128));
  // The gap stays white, the header has dark text.
  EXPECT_EQ(img.at<cv::Vec3b>(header + 5, 305), cv::Vec3b(255, 255, 255));
  double min_v = 255;
  cv::minMaxLoc(img(cv::Rect(0, 0, img.cols, header)).reshape(1), &min_v);
  EXPECT_LT(min_v, 100);
}

TEST(DrawMatches, MaxHeightScalesBothImages) {
  Scene s;
  DrawMatchesOptions o;
  o.max_height = 100;
  o.gap = 0;
  const cv::Mat img = DrawMatches(s.rgb0, s.rgb1, s.kp0, s.kp1, s.matches, s.inlier, o);
  EXPECT_EQ(img.cols, 150 + 150);
}

TEST(DrawMatches, DeterministicAndSubsampled) {
  Scene s;
  s.matches.clear();
  s.inlier.clear();
  for (int k = 0; k < 500; ++k) {
    s.matches.push_back({k % 2, k % 2, 1.f});
    s.inlier.push_back(k % 3 == 0);
  }
  DrawMatchesOptions o;
  o.max_drawn_matches = 50;
  const cv::Mat a = DrawMatches(s.rgb0, s.rgb1, s.kp0, s.kp1, s.matches, s.inlier, o);
  const cv::Mat b = DrawMatches(s.rgb0, s.rgb1, s.kp0, s.kp1, s.matches, s.inlier, o);
  EXPECT_EQ(EncodePngRGB(a), EncodePngRGB(b));
  const std::vector<int> idx = SubsampleIndices(500, 50);
  ASSERT_EQ(idx.size(), 50u);
  EXPECT_EQ(idx[0], 0);
  EXPECT_EQ(idx[1], 10);
  EXPECT_EQ(idx.back(), 490);
  EXPECT_EQ(SubsampleIndices(5, 0).size(), 5u);
}

TEST(DrawMatches, GrayInputAndBadArguments) {
  Scene s;
  cv::Mat gray(200, 300, CV_8U, cv::Scalar(10));
  EXPECT_EQ(DrawMatches(gray, s.rgb1, s.kp0, s.kp1, s.matches, s.inlier).type(), CV_8UC3);
  EXPECT_THROW(DrawMatches(s.rgb0, s.rgb1, s.kp0, s.kp1, s.matches, {true}), Error);
  Matches bad = {{5, 0, 1.f}};
  EXPECT_THROW(DrawMatches(s.rgb0, s.rgb1, s.kp0, s.kp1, bad, {true}), Error);
}

}  // namespace
}  // namespace citymatch
