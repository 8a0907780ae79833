#include "citymatch/image/image.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

cv::Mat RandomFloat(int w, int h, int channels, unsigned seed) {
  cv::Mat m(h, w, CV_MAKETYPE(CV_32F, channels));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (int y = 0; y < h; ++y) {
    float* p = m.ptr<float>(y);
    for (int i = 0; i < w * channels; ++i) p[i] = u(rng);
  }
  return m;
}

TEST(GlueFactoryNewSize, MatchesReferenceSizes) {
  // Car image, long side 1600 (MegaDepth / facade protocol).
  EXPECT_EQ(GlueFactoryNewSize(2464, 2056, 1600, ResizeSide::kLong), cv::Size(1600, 1335));
  // HPatches short side 480.
  EXPECT_EQ(GlueFactoryNewSize(800, 640, 480, ResizeSide::kShort), cv::Size(600, 480));
  // Portrait texture: height fixed for long, width fixed for short.
  EXPECT_EQ(GlueFactoryNewSize(1252, 1674, 1600, ResizeSide::kLong), cv::Size(1196, 1600));
  EXPECT_EQ(GlueFactoryNewSize(1252, 1674, 480, ResizeSide::kShort), cv::Size(480, 641));
  // Square: aspect 1 counts as landscape; both sides give the same.
  EXPECT_EQ(GlueFactoryNewSize(500, 500, 100, ResizeSide::kLong), cv::Size(100, 100));
  EXPECT_EQ(GlueFactoryNewSize(500, 500, 100, ResizeSide::kShort), cv::Size(100, 100));
}

TEST(KorniaAntialiasGaussian, SigmaAndKernelSize) {
  // 2464 -> 1600: factor 1.54, sigma 0.27, kernel at least 3.
  AntialiasGaussian g = KorniaAntialiasGaussian(2464.0 / 1600.0);
  EXPECT_NEAR(g.sigma, 0.27, 1e-12);
  EXPECT_EQ(g.kernel_size, 3);
  g = KorniaAntialiasGaussian(4.0);  // 4 sigma = 6, even -> 7
  EXPECT_DOUBLE_EQ(g.sigma, 1.5);
  EXPECT_EQ(g.kernel_size, 7);
  g = KorniaAntialiasGaussian(10.0);  // 18 -> 19
  EXPECT_EQ(g.kernel_size, 19);
  g = KorniaAntialiasGaussian(6.5);  // int(11) odd stays
  EXPECT_EQ(g.kernel_size, 11);
  g = KorniaAntialiasGaussian(0.5);  // upscaling: tiny sigma, identity kernel
  EXPECT_DOUBLE_EQ(g.sigma, 0.001);
  EXPECT_EQ(g.kernel_size, 3);
}

TEST(ResizeGlueFactory, SizesAndScales) {
  const cv::Mat img(2056, 2464, CV_32F, cv::Scalar(0.25));
  const ResizedImage r = ResizeGlueFactory(img, 1600, ResizeSide::kLong);
  EXPECT_EQ(r.image.size(), cv::Size(1600, 1335));
  EXPECT_DOUBLE_EQ(r.scale_x, 1600.0 / 2464.0);
  EXPECT_DOUBLE_EQ(r.scale_y, 1335.0 / 2056.0);
  const ResizedImage s =
      ResizeGlueFactory(cv::Mat(640, 800, CV_32FC3, cv::Scalar::all(0.5)), 480, ResizeSide::kShort);
  EXPECT_EQ(s.image.size(), cv::Size(600, 480));
  EXPECT_EQ(s.image.type(), CV_32FC3);
  EXPECT_DOUBLE_EQ(s.scale_x, 0.75);
  EXPECT_DOUBLE_EQ(s.scale_y, 0.75);
  // size <= 0: unchanged, scale 1.
  const ResizedImage u = ResizeGlueFactory(img, 0, ResizeSide::kLong);
  EXPECT_EQ(u.image.size(), img.size());
  EXPECT_EQ(u.scale_x, 1.0);
  EXPECT_EQ(cv::norm(u.image, img, cv::NORM_INF), 0.0);
}

TEST(ResizeGlueFactory, ConstantStaysConstant) {
  for (int size : {123, 480, 1000}) {
    const cv::Mat img(640, 800, CV_32FC3, cv::Scalar(0.2, 0.6, 1.0));
    const ResizedImage r = ResizeGlueFactory(img, size, ResizeSide::kLong);
    std::vector<cv::Mat> ch;
    cv::split(r.image, ch);
    const double expected[3] = {0.2, 0.6, 1.0};
    for (int c = 0; c < 3; ++c) {
      double lo, hi;
      cv::minMaxLoc(ch[c], &lo, &hi);
      EXPECT_NEAR(lo, expected[c], 1e-6) << size;
      EXPECT_NEAR(hi, expected[c], 1e-6) << size;
    }
  }
}

// A linear function survives a symmetric blur and bilinear interpolation
// exactly (away from the border, where the reflection bends it), so the
// output must be the ramp evaluated at the new pixel centres mapped back
// with (x' + 0.5) / s - 0.5. This pins both the sampling convention and
// the scale.
TEST(ResizeGlueFactory, LinearRampMapsToPixelCentres) {
  const int w = 800, h = 640;
  cv::Mat img(h, w, CV_32F);
  auto f = [](double x, double y) { return 0.1 + 0.0007 * x + 0.0005 * y; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.at<float>(y, x) = static_cast<float>(f(x, y));
  for (int size : {200, 333, 600, 1200}) {
    const ResizedImage r = ResizeGlueFactory(img, size, ResizeSide::kLong);
    const int margin = 12;  // beyond the blur's reach (kernel <= 7 px here)
    double max_err = 0.0;
    for (int y = margin; y < r.image.rows - margin; ++y) {
      for (int x = margin; x < r.image.cols - margin; ++x) {
        const double sx = (x + 0.5) / r.scale_x - 0.5;
        const double sy = (y + 0.5) / r.scale_y - 0.5;
        max_err = std::max(max_err, std::abs(r.image.at<float>(y, x) - f(sx, sy)));
      }
    }
    EXPECT_LT(max_err, 2e-6) << size;
  }
}

// torch's bilinear interpolate with align_corners=False, written out
// directly: source = (dst + 0.5) * in / out - 0.5, negative clamped to 0,
// the upper neighbour clamped to the last pixel.
double TorchBilinear(const cv::Mat& img, int out_w, int out_h, int x, int y) {
  auto src = [](int d, int in, int out) {
    return std::max((d + 0.5) * static_cast<double>(in) / out - 0.5, 0.0);
  };
  const double sx = src(x, img.cols, out_w), sy = src(y, img.rows, out_h);
  const int x0 = static_cast<int>(sx), y0 = static_cast<int>(sy);
  const int x1 = std::min(x0 + 1, img.cols - 1), y1 = std::min(y0 + 1, img.rows - 1);
  const double lx = sx - x0, ly = sy - y0;
  auto at = [&](int yy, int xx) { return static_cast<double>(img.at<float>(yy, xx)); };
  return (1 - ly) * ((1 - lx) * at(y0, x0) + lx * at(y0, x1)) +
         ly * ((1 - lx) * at(y1, x0) + lx * at(y1, x1));
}

TEST(ResizeGlueFactory, OpenCvLinearMatchesTorchBilinear) {
  const cv::Mat img = RandomFloat(97, 61, 1, 7);
  const cv::Size sizes[] = {{40, 25}, {48, 30}, {150, 100}, {97, 30}, {13, 61}, {200, 122}};
  for (const cv::Size& s : sizes) {
    cv::Mat out;
    cv::resize(img, out, s, 0, 0, cv::INTER_LINEAR);
    double max_err = 0.0;
    for (int y = 0; y < s.height; ++y)
      for (int x = 0; x < s.width; ++x)
        max_err = std::max(
            max_err, std::abs(out.at<float>(y, x) - TorchBilinear(img, s.width, s.height, x, y)));
    EXPECT_LT(max_err, 1e-5) << s;
  }
  // Exact 2x downscale takes OpenCV's area fast path; it must agree too.
  const cv::Mat even = RandomFloat(96, 64, 1, 8);
  cv::Mat half;
  cv::resize(even, half, cv::Size(48, 32), 0, 0, cv::INTER_LINEAR);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 48; ++x)
      EXPECT_NEAR(half.at<float>(y, x), TorchBilinear(even, 48, 32, x, y), 1e-6);
}

// Blur by direct 2D convolution with torch-style reflect padding; checks
// the kernel (size, sigma, normalisation, centring) and the border mode.
TEST(ResizeGlueFactory, BlurMatchesDirectReflectConvolution) {
  const cv::Mat img = RandomFloat(90, 70, 1, 9);
  const cv::Mat input_copy = img.clone();
  const int out_w = 30;  // factors 3 (x) and 70 / 23 (y)
  const ResizedImage r = ResizeGlueFactory(img, out_w, ResizeSide::kLong);
  ASSERT_EQ(r.image.size(), cv::Size(out_w, 23));  // int(30 / (90/70)) = 23
  // The blur must not write through to the caller's image.
  EXPECT_EQ(cv::norm(img, input_copy, cv::NORM_INF), 0.0);
  const AntialiasGaussian gx = KorniaAntialiasGaussian(90.0 / 30.0);
  const AntialiasGaussian gy = KorniaAntialiasGaussian(70.0 / 23.0);
  auto kernel = [](const AntialiasGaussian& g) {
    std::vector<double> k(g.kernel_size);
    double sum = 0;
    for (int i = 0; i < g.kernel_size; ++i) {
      const double x = i - g.kernel_size / 2;
      k[i] = std::exp(-x * x / (2 * g.sigma * g.sigma));
      sum += k[i];
    }
    for (double& v : k) v /= sum;
    return k;
  };
  const std::vector<double> kx = kernel(gx), ky = kernel(gy);
  auto reflect = [](int i, int n) {
    if (i < 0) return -i;
    if (i >= n) return 2 * n - 2 - i;
    return i;
  };
  cv::Mat blurred(img.size(), CV_32F);
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < img.cols; ++x) {
      double acc = 0;
      for (int j = 0; j < gy.kernel_size; ++j)
        for (int i = 0; i < gx.kernel_size; ++i)
          acc += ky[j] * kx[i] *
                 img.at<float>(reflect(y + j - gy.kernel_size / 2, img.rows),
                               reflect(x + i - gx.kernel_size / 2, img.cols));
      blurred.at<float>(y, x) = static_cast<float>(acc);
    }
  }
  for (int y = 0; y < r.image.rows; ++y)
    for (int x = 0; x < r.image.cols; ++x)
      EXPECT_NEAR(r.image.at<float>(y, x), TorchBilinear(blurred, out_w, 23, x, y), 1e-5);
}

TEST(ToOriginalResolution, RoundTripsWithForwardMap) {
  const double sx = 1600.0 / 2464.0, sy = 1335.0 / 2056.0;
  for (const Eigen::Vector2d p : {Eigen::Vector2d(0, 0), Eigen::Vector2d(2463, 2055),
                                  Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(1234.25, 77.5)}) {
    const Eigen::Vector2d resized((p.x() + 0.5) * sx - 0.5, (p.y() + 0.5) * sy - 0.5);
    EXPECT_LT((ToOriginalResolution(resized, sx, sy) - p).norm(), 1e-9);
  }
  // The image corner (-0.5, -0.5) is fixed by the pixel-centre convention.
  EXPECT_LT(
      (ToOriginalResolution(Eigen::Vector2d(-0.5, -0.5), 0.3, 0.7) - Eigen::Vector2d(-0.5, -0.5))
          .norm(),
      1e-12);
}

TEST(ImageConversions, ToFloatGrayAndTruncation) {
  cv::Mat rgb(1, 3, CV_8UC3);
  rgb.at<cv::Vec3b>(0, 0) = {255, 255, 255};
  rgb.at<cv::Vec3b>(0, 1) = {0, 0, 0};
  rgb.at<cv::Vec3b>(0, 2) = {200, 100, 50};
  const cv::Mat f = ToFloat(rgb);
  ASSERT_EQ(f.type(), CV_32FC3);
  EXPECT_EQ(f.at<cv::Vec3f>(0, 2)[0], static_cast<float>(200 / 255.0));
  EXPECT_EQ(f.at<cv::Vec3f>(0, 0)[1], 1.0f);
  const cv::Mat g = RgbToGrayFloat(f);
  ASSERT_EQ(g.type(), CV_32F);
  EXPECT_NEAR(g.at<float>(0, 0), 1.0, 1e-6);
  EXPECT_EQ(g.at<float>(0, 1), 0.0f);
  EXPECT_NEAR(g.at<float>(0, 2), (0.299 * 200 + 0.587 * 100 + 0.114 * 50) / 255.0, 1e-6);

  cv::Mat gray(1, 5, CV_32F);
  gray.at<float>(0, 0) = 0.5f;        // 127.5 -> 127 (truncation, not rounding)
  gray.at<float>(0, 1) = 0.999f;      // 254.7 -> 254
  gray.at<float>(0, 2) = 1.0f;        // 255
  gray.at<float>(0, 3) = 0.0f;        // 0
  gray.at<float>(0, 4) = 1.0000001f;  // blur overshoot stays 255
  const cv::Mat u8 = GrayFloatToU8(gray);
  EXPECT_EQ(u8.at<uchar>(0, 0), 127);
  EXPECT_EQ(u8.at<uchar>(0, 1), 254);
  EXPECT_EQ(u8.at<uchar>(0, 2), 255);
  EXPECT_EQ(u8.at<uchar>(0, 3), 0);
  EXPECT_EQ(u8.at<uchar>(0, 4), 255);
}

TEST(BlackWhiteMask, BorderBandIsGrownAndSpecklesIgnored) {
  const int w = 120, h = 80, band = 20;
  cv::Mat img(h, w, CV_8UC3);
  cv::randu(img, cv::Scalar::all(1), cv::Scalar::all(254));  // no pure values
  img.colRange(0, band).setTo(cv::Scalar::all(255));         // white left band
  img.at<cv::Vec3b>(40, 80) = {0, 0, 0};                     // isolated black pixel
  img.at<cv::Vec3b>(50, 90) = {255, 255, 255};               // isolated white pixel
  img.at<cv::Vec3b>(60, 100) = {255, 0, 255};                // not all channels equal
  const cv::Mat mask = BlackWhiteMask(img);
  ASSERT_EQ(mask.type(), CV_8UC1);
  // Band [0, 19]; the 3x3 erosion trims one column, five 5x5 dilations add
  // ten: columns 0..28 are masked, 29 onward valid.
  for (int y = 0; y < h; ++y) {
    EXPECT_EQ(mask.at<uchar>(y, 28), 0) << y;
    EXPECT_EQ(mask.at<uchar>(y, 29), 255) << y;
    EXPECT_EQ(mask.at<uchar>(y, 0), 0);
  }
  EXPECT_EQ(mask.at<uchar>(40, 80), 255);
  EXPECT_EQ(mask.at<uchar>(50, 90), 255);
  EXPECT_EQ(mask.at<uchar>(60, 100), 255);
  // Gray images work too.
  cv::Mat gray(h, w, CV_8U, cv::Scalar(0));
  EXPECT_EQ(cv::countNonZero(BlackWhiteMask(gray)), 0);
}

TEST(ImageIo, WriteAndLoadKeepRgbOrder) {
  const ScopedTempDir dir;
  const std::string path = JoinPath(dir.path(), "rgb.png");
  cv::Mat rgb(4, 5, CV_8UC3, cv::Scalar(10, 20, 30));
  WriteImageRGB(path, rgb);
  const cv::Mat back = LoadImageRGB(path);
  ASSERT_EQ(back.type(), CV_8UC3);
  EXPECT_EQ(back.at<cv::Vec3b>(2, 3), cv::Vec3b(10, 20, 30));
  EXPECT_NE(ErrorOf([&] { WriteImageRGB(JoinPath(dir.path(), "noext"), rgb); }), "");
}

TEST(ImageIo, LoadsRealHpatchesPpm) {
  const cv::Mat img = LoadImageRGB(std::string(CITYMATCH_SHARED_DIR) +
                                   "/data/hpatches/hpatches-sequences-release/v_graffiti/1.ppm");
  EXPECT_EQ(img.size(), cv::Size(800, 640));
  EXPECT_EQ(img.type(), CV_8UC3);
}

TEST(ImageIo, ErrorsNameTheFile) {
  const ScopedTempDir temp;
  const std::string dir = temp.path();
  const std::string missing = JoinPath(dir, "does_not_exist.png");
  EXPECT_NE(ErrorOf([&] { LoadImageRGB(missing); }).find(missing), std::string::npos);
  const std::string corrupt = JoinPath(dir, "corrupt.png");
  WriteFileAtomic(corrupt, "this is not a png");
  EXPECT_NE(ErrorOf([&] { LoadImageRGB(corrupt); }).find(corrupt), std::string::npos);
  const std::string empty = JoinPath(dir, "empty.jpg");
  WriteFileAtomic(empty, "");
  EXPECT_NE(ErrorOf([&] { LoadImageRGB(empty); }).find(empty), std::string::npos);
}

}  // namespace
}  // namespace citymatch
