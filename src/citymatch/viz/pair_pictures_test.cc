#include "citymatch/viz/pair_pictures.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/image/image.h"
#include "citymatch/viz/match_image.h"
#include "citymatch/viz/plot.h"

namespace citymatch {
namespace {

// Pixels within 40 of the colour in every channel (the lines are antialiased).
int CountPixels(const cv::Mat& rgb, const cv::Scalar& colour) {
  int n = 0;
  for (int y = 0; y < rgb.rows; ++y) {
    for (int x = 0; x < rgb.cols; ++x) {
      const cv::Vec3b& p = rgb.at<cv::Vec3b>(y, x);
      bool near = true;
      for (int c = 0; c < 3; ++c) near = near && std::abs(p[c] - colour[c]) < 40;
      n += near;
    }
  }
  return n;
}

// A gray 300x200 texture and 150x100 camera image with two matches.
class PairPicturesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/citymatch_pair_pictures_XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    picture_.image0 = JoinPath(dir_, "facade.png");
    picture_.image1 = JoinPath(dir_, "camera.png");
    WritePngRGB(picture_.image0, cv::Mat(200, 300, CV_8UC3, cv::Scalar(128, 128, 128)));
    WritePngRGB(picture_.image1, cv::Mat(100, 150, CV_8UC3, cv::Scalar(128, 128, 128)));
    picture_.matches.keypoints0 = {{50, 50}, {50, 150}};
    picture_.matches.keypoints1 = {{75, 30}, {75, 70}};
    picture_.matches.matches = {{0, 0, 1.f}, {1, 1, 1.f}};
    picture_.inlier = {true, true};
    picture_.title = "orb+nn  pair 3";
    picture_.metric = "green: reprojection < 30 px with the GT pose; P@30px 0.500";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string dir_;
  PairPicture picture_;
};

TEST_F(PairPicturesTest, PictureIsGreenForInliersAndRedForOutliers) {
  const cv::Mat all_in = DrawPairPicture(picture_);
  ASSERT_EQ(all_in.type(), CV_8UC3);
  EXPECT_EQ(all_in.cols, 300 + 10 + 300);  // the camera image is scaled to height 200
  EXPECT_GT(CountPixels(all_in, kInlierColor), 0);
  EXPECT_EQ(CountPixels(all_in, kOutlierColor), 0);

  picture_.inlier = {true, false};
  const cv::Mat one_out = DrawPairPicture(picture_);
  EXPECT_GT(CountPixels(one_out, kInlierColor), 0);
  EXPECT_GT(CountPixels(one_out, kOutlierColor), 0);
}

TEST_F(PairPicturesTest, WritesNumberedPicturesUnderViz) {
  WritePairPictures({picture_, picture_}, dir_);
  for (const char* name : {"viz/pair_0000.png", "viz/pair_0001.png"}) {
    const std::string path = JoinPath(dir_, name);
    ASSERT_TRUE(FileExists(path)) << path;
    const cv::Mat written = LoadImageRGB(path);
    EXPECT_EQ(written.cols, 610);
    EXPECT_EQ(cv::norm(written, DrawPairPicture(picture_), cv::NORM_INF), 0.0);
  }
  EXPECT_FALSE(FileExists(JoinPath(dir_, "viz/pair_0002.png")));
}

TEST_F(PairPicturesTest, InlierFlagsMustMatchTheMatches) {
  picture_.inlier = {true};
  EXPECT_THROW(DrawPairPicture(picture_), Error);
}

}  // namespace
}  // namespace citymatch
