#include "citymatch/viz/tum_pair_picture.h"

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

// A 150x100 camera (f 100 px, centre (75, 50)) at the world origin looking
// down +z, two world points 10 m ahead, and a gray texture and camera image.
class TumPairPictureTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/citymatch_tum_picture_XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    detail_.facade_image = JoinPath(dir_, "facade.png");
    detail_.camera_image = JoinPath(dir_, "camera.png");
    WritePngRGB(detail_.facade_image, cv::Mat(200, 300, CV_8UC3, cv::Scalar(128, 128, 128)));
    WritePngRGB(detail_.camera_image, cv::Mat(100, 150, CV_8UC3, cv::Scalar(128, 128, 128)));
    detail_.index = 3;
    detail_.camera.K << 100, 0, 75, 0, 100, 50, 0, 0, 1;
    detail_.camera.width = 150;
    detail_.camera.height = 100;
    // (0, -2, 10) projects to (75, 30), (0, 2, 10) to (75, 70).
    world_ = {{0, -2, 10}, {0, 2, 10}};
    matches_.keypoints0 = {{50, 50}, {50, 150}};
    matches_.keypoints1 = {{75, 30}, {75, 70}};
    matches_.matches = {{0, 0, 1.f}, {1, 1, 1.f}};
    record_ = {{"prec@30px", 0.5}};
    detail_.matches = &matches_;
    detail_.world = &world_;
    detail_.record = &record_;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string dir_;
  PairMatches matches_;
  std::vector<Eigen::Vector3d> world_;
  nlohmann::json record_;
  TumPairDetail detail_;
};

TEST_F(TumPairPictureTest, FlagsFollowTheReprojectionUnderTheGtPose) {
  EXPECT_EQ(TumPairInlierFlags(detail_), std::vector<bool>({true, true}));
  // 29 px off is still consistent, 31 px is not (the 30 px threshold).
  matches_.keypoints1[0] = {75.0 + 29, 30.0};
  matches_.keypoints1[1] = {75.0 - 31, 70.0};
  EXPECT_EQ(TumPairInlierFlags(detail_), std::vector<bool>({true, false}));
  EXPECT_EQ(TumPairInlierFlags(detail_, 40.0), std::vector<bool>({true, true}));
  // Another GT pose moves both reprojections 20 px left, to x = 55: now the
  // first match is 49 px off and the second 11 px.
  detail_.cam_from_world_gt.translation = Eigen::Vector3d(-2, 0, 0);
  EXPECT_EQ(TumPairInlierFlags(detail_), std::vector<bool>({false, true}));
}

TEST_F(TumPairPictureTest, PictureIsGreenForInliersAndRedForOutliers) {
  const cv::Mat all_in = DrawTumPairPicture("orb+nn", detail_);
  ASSERT_EQ(all_in.type(), CV_8UC3);
  EXPECT_EQ(all_in.cols, 300 + 10 + 300);  // the camera image is scaled to height 200
  EXPECT_GT(CountPixels(all_in, kInlierColor), 0);
  EXPECT_EQ(CountPixels(all_in, kOutlierColor), 0);

  matches_.keypoints1[1] = {140.0, 95.0};  // far from (75, 70)
  const cv::Mat one_out = DrawTumPairPicture("orb+nn", detail_);
  EXPECT_GT(CountPixels(one_out, kInlierColor), 0);
  EXPECT_GT(CountPixels(one_out, kOutlierColor), 0);
}

TEST_F(TumPairPictureTest, WritesTheNumberedPictureUnderViz) {
  WriteTumPairPicture(dir_, "orb+nn", detail_);
  const std::string path = JoinPath(dir_, "viz/pair_0003.png");
  ASSERT_TRUE(FileExists(path));
  const cv::Mat written = LoadImageRGB(path);
  EXPECT_EQ(written.cols, 610);
  const cv::Mat drawn = DrawTumPairPicture("orb+nn", detail_);
  EXPECT_EQ(cv::norm(written, drawn, cv::NORM_INF), 0.0);
}

TEST_F(TumPairPictureTest, MissingMatchesAreAnError) {
  detail_.matches = nullptr;
  EXPECT_THROW(TumPairInlierFlags(detail_), Error);
}

}  // namespace
}  // namespace citymatch
