// KorniaResizeBilinear / KorniaResizeNearest against kornia v0.7.4 itself
// (testdata/kornia_resize_reference.json, made by
// scripts/fixtures/kornia_resize_reference.py with Debian's python3-torch
// 1.13.1 from crops and whole images of the shared data): bit for bit.
#include "citymatch/nn/kornia_resize.h"

#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

const std::string kFixture = JoinPath(DirName(__FILE__), "testdata/kornia_resize_reference.json");

nlohmann::json LoadFixture() {
  std::ifstream in(kFixture);
  if (!in) ADD_FAILURE() << "missing fixture " << kFixture;
  return nlohmann::json::parse(in);
}

std::string Base64Decode(const std::string& text) {
  std::string out;
  int value = 0, bits = -8;
  for (const char ch : text) {
    int d;
    if (ch >= 'A' && ch <= 'Z')
      d = ch - 'A';
    else if (ch >= 'a' && ch <= 'z')
      d = ch - 'a' + 26;
    else if (ch >= '0' && ch <= '9')
      d = ch - '0' + 52;
    else if (ch == '+')
      d = 62;
    else if (ch == '/')
      d = 63;
    else
      break;  // '=' padding
    value = (value << 6) | d;
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<char>((value >> bits) & 0xff));
      bits -= 8;
    }
  }
  return out;
}

std::string Bytes(const cv::Mat& m) {
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  return std::string(reinterpret_cast<const char*>(c.data), c.total() * c.elemSize());
}

cv::Mat LoadFloat(const std::string& relative) {
  const std::string path = std::string(CITYMATCH_SHARED_DIR) + "/data/" + relative;
  if (!FileExists(path)) ADD_FAILURE() << "missing shared image " << path;
  return ToFloat(LoadImageRGB(path));
}

cv::Mat Crop(const cv::Mat& image, const nlohmann::json& c) {
  return image(cv::Rect(c["x"], c["y"], c["w"], c["h"])).clone();
}

TEST(KorniaResize, CropsEqualKorniaBitForBit) {
  const nlohmann::json fx = LoadFixture();
  const cv::Mat crop = Crop(LoadFloat(fx["crop"]["image"]), fx["crop"]);
  ASSERT_EQ(fx["cases"].size(), 6u);
  for (const nlohmann::json& c : fx["cases"]) {
    const cv::Size size(c["width"], c["height"]);
    const cv::Mat ours = KorniaResizeBilinear(crop, size);
    ASSERT_EQ(ours.size(), size);
    ASSERT_EQ(ours.type(), CV_32FC3);
    EXPECT_EQ(HashHex(Bytes(ours)), c["fnv1a64"].get<std::string>()) << size;
    if (c.contains("data")) {
      const std::string want = Base64Decode(c["data"]);
      ASSERT_EQ(want.size(), ours.total() * ours.elemSize());
      const float* w = reinterpret_cast<const float*>(want.data());
      const float* o = ours.ptr<float>();
      int differing = 0;
      for (size_t i = 0; i < ours.total() * 3; ++i) differing += std::memcmp(&w[i], &o[i], 4) != 0;
      EXPECT_EQ(differing, 0) << size;
    }
  }
}

TEST(KorniaResize, WholeImagesEqualKorniaBitForBit) {
  const nlohmann::json fx = LoadFixture();
  for (const nlohmann::json& f : fx["full"]) {
    cv::Mat image = LoadFloat(f["image"]);
    if (f.contains("crop")) image = Crop(image, f["crop"]);
    const cv::Mat ours = KorniaResizeBilinear(image, cv::Size(f["width"], f["height"]));
    EXPECT_EQ(HashHex(Bytes(ours)), f["fnv1a64"].get<std::string>()) << f["image"];
  }
}

TEST(KorniaResize, NearestEqualsKornia) {
  const nlohmann::json fx = LoadFixture();
  const cv::Mat crop = Crop(LoadFloat(fx["crop"]["image"]), fx["crop"]);
  cv::Mat mask(crop.size(), CV_8U);
  for (int y = 0; y < crop.rows; ++y) {
    for (int x = 0; x < crop.cols; ++x) mask.at<uchar>(y, x) = crop.at<cv::Vec3f>(y, x)[0] > 0.5f;
  }
  for (const nlohmann::json& c : fx["nearest"]) {
    const cv::Mat ours = KorniaResizeNearest(mask, cv::Size(c["width"], c["height"]));
    std::string ones;
    for (int y = 0; y < ours.rows; ++y) {
      for (int x = 0; x < ours.cols; ++x) ones += static_cast<char>('0' + ours.at<uchar>(y, x));
    }
    EXPECT_EQ(ones, c["ones"].get<std::string>());
  }
}

// The blur loop against torch's own convolution on a larger real image and
// kernels of 3 to 9 taps (the convolution is what kornia runs).
TEST(KorniaResize, BlurLoopEqualsTorchConvolution) {
  const cv::Mat image =
      Crop(LoadFloat("tum_facade/car/gabelsburgerstrasse/build3/307t_2021_031121_296586_251_9.jpg"),
           {{"x", 600}, {"y", 500}, {"w", 320}, {"h", 240}});
  for (const auto& [ky, kx, sy, sx] : std::vector<std::tuple<int, int, double, double>>{
           {3, 3, 0.27, 0.27}, {5, 3, 1.1, 0.166}, {9, 7, 2.2, 1.6}, {3, 3, 0.001, 0.4}}) {
    const cv::Mat loop = KorniaGaussianBlur(image, ky, kx, sy, sx);
    const cv::Mat torch = KorniaGaussianBlur(image, ky, kx, sy, sx, /*through_torch=*/true);
    ASSERT_EQ(loop.size(), torch.size());
    EXPECT_EQ(Bytes(loop), Bytes(torch)) << ky << "x" << kx;
  }
}

// The OpenCV fast path (sepFilter2D + INTER_LINEAR) computes the same
// filter and sampling with other float rounding (OpenCV's own kernel weights
// and interpolation coefficients): measured at most 2.7e-5 (0.007 of a gray
// level) on these images, never zero.
TEST(KorniaResize, OpenCvFastPathDiffersByRoundingOnly) {
  for (const auto& [image_path, side, size] : std::vector<std::tuple<std::string, ResizeSide, int>>{
           {"hpatches/hpatches-sequences-release/v_graffiti/1.ppm", ResizeSide::kShort, 480},
           {"temple_md1500/images/templeSR0001.png", ResizeSide::kLong, 1600}}) {
    const cv::Mat image = LoadFloat(image_path);
    const ResizedImage fast = ResizeGlueFactory(image, size, side);
    const cv::Mat exact = KorniaResizeBilinear(image, fast.image.size());
    ASSERT_EQ(fast.image.size(), exact.size());
    cv::Mat diff;
    cv::absdiff(fast.image, exact, diff);
    double max_diff = 0;
    cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
    std::printf("%s: fast vs exact resize, max |diff| %.3g\n", image_path.c_str(), max_diff);
    EXPECT_LT(max_diff, 1e-4) << image_path;
    EXPECT_GT(max_diff, 0.0) << image_path;  // not the same computation
  }
}

TEST(KorniaResize, SameSizeIsACopyAndBadInputIsAnError) {
  const cv::Mat image(10, 12, CV_32FC3, cv::Scalar(0.25, 0.5, 0.75));
  const cv::Mat same = KorniaResizeBilinear(image, image.size());
  EXPECT_EQ(Bytes(same), Bytes(image));
  EXPECT_THROW(KorniaResizeBilinear(cv::Mat(10, 12, CV_8UC3), cv::Size(6, 5)), Error);
  EXPECT_THROW(KorniaResizeBilinear(image, cv::Size(0, 5)), Error);
  EXPECT_THROW(KorniaResizeNearest(cv::Mat(), cv::Size(6, 5)), Error);
}

}  // namespace
}  // namespace citymatch
