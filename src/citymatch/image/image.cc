#include "citymatch/image/image.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/image/image_check.h"

namespace citymatch {

namespace {

// The whole file, with an Error naming it when it is missing, a folder,
// unreadable or empty.
std::string ReadImageFile(const std::string& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) ThrowError(path + ": image file does not exist");
  if (std::filesystem::is_directory(status)) {
    ThrowError(path + ": is a directory, not an image file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowError(path + ": cannot open image file");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) ThrowError(path + ": read error");
  if (bytes.empty()) ThrowError(path + ": image file is empty (0 bytes)");
  return bytes;
}

std::string FirstBytesHex(const std::string& bytes) {
  static const char* digits = "0123456789abcdef";
  std::string out = "0x";
  for (size_t k = 0; k < std::min<size_t>(bytes.size(), 8); ++k) {
    out += digits[static_cast<unsigned char>(bytes[k]) >> 4];
    out += digits[static_cast<unsigned char>(bytes[k]) & 15];
  }
  return out;
}

}  // namespace

cv::Mat LoadImageRGB(const std::string& path) {
  const std::string bytes = ReadImageFile(path);
  // imread decodes damaged files without failing (grey fill, missing rows),
  // so the format's own decoder checks the file first; OpenCV then decodes
  // the same bytes, so the pixels are exactly imread's.
  const ImageHeader header = CheckImageBytes(path, bytes);
  cv::Mat bgr;
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data()));
    bgr = cv::imdecode(buffer, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    ThrowError(path + ": cannot decode image (" + e.what() + ")");
  }
  if (bgr.empty() || bgr.cols == 0 || bgr.rows == 0) {
    if (header.format == ImageFormat::kOther) {
      ThrowError(path + ": not an image in a format OpenCV reads (first bytes " +
                 FirstBytesHex(bytes) + "), or a corrupt one");
    }
    ThrowError(path + ": " + ImageFormatName(header.format) +
               ": OpenCV cannot decode it (unsupported variant)");
  }
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

cv::Size ImageSizeOf(const std::string& path) { return LoadImageRGB(path).size(); }

void WriteImageRGB(const std::string& path, const cv::Mat& rgb) {
  if (rgb.empty() || rgb.depth() != CV_8U || (rgb.channels() != 3 && rgb.channels() != 1)) {
    ThrowError(path + ": WriteImageRGB expects a non-empty 8-bit RGB or gray image");
  }
  cv::Mat bgr;
  if (rgb.channels() == 3) {
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  } else {
    bgr = rgb;
  }
  const size_t dot = path.find_last_of('.');
  const size_t slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) {
    ThrowError(path + ": cannot write image without a file extension");
  }
  std::vector<uchar> buffer;
  bool ok = false;
  try {
    ok = cv::imencode(path.substr(dot), bgr, buffer);
  } catch (const cv::Exception& e) {
    ThrowError(path + ": cannot encode image (" + e.what() + ")");
  }
  if (!ok) ThrowError(path + ": cannot encode image");
  // Encoding into memory first lets the write go through the atomic
  // temp-file + rename path, which cv::imwrite cannot do.
  WriteFileAtomic(path, std::string(buffer.begin(), buffer.end()));
}

cv::Size GlueFactoryNewSize(int w, int h, int size, ResizeSide side) {
  const double aspect = static_cast<double>(w) / h;
  // Landscape-long and portrait-short both fix the width; the XOR in the
  // reference expresses exactly that.
  const bool fix_height = (side == ResizeSide::kShort) != (aspect < 1.0);
  if (fix_height) return cv::Size(static_cast<int>(size * aspect), size);
  return cv::Size(size, static_cast<int>(size / aspect));
}

AntialiasGaussian KorniaAntialiasGaussian(double factor) {
  AntialiasGaussian g;
  g.sigma = std::max((factor - 1.0) / 2.0, 0.001);
  g.kernel_size = static_cast<int>(std::max(4.0 * g.sigma, 3.0));
  if (g.kernel_size % 2 == 0) ++g.kernel_size;
  return g;
}

namespace {

// kornia's get_gaussian_kernel1d in float32 (odd sizes only here).
cv::Mat GaussianKernel(int ks, double sigma) {
  cv::Mat kernel(ks, 1, CV_32F);
  const float s = static_cast<float>(sigma);
  float sum = 0.f;
  for (int i = 0; i < ks; ++i) {
    const float x = static_cast<float>(i - ks / 2);
    const float v = std::exp(-(x * x) / (2.f * s * s));
    kernel.at<float>(i) = v;
    sum += v;
  }
  kernel /= sum;
  return kernel;
}

}  // namespace

ResizedImage ResizeGlueFactory(const cv::Mat& image_float, int size, ResizeSide side,
                               bool antialias) {
  if (image_float.depth() != CV_32F) ThrowError("ResizeGlueFactory expects a CV_32F image");
  ResizedImage out;
  if (size <= 0 || image_float.empty()) {
    out.image = image_float.clone();
    return out;
  }
  const int h = image_float.rows;
  const int w = image_float.cols;
  const cv::Size new_size = GlueFactoryNewSize(w, h, size, side);
  if (new_size.width <= 0 || new_size.height <= 0) {
    ThrowError("ResizeGlueFactory: image of " + std::to_string(w) + "x" + std::to_string(h) +
               " cannot be resized to side " + std::to_string(size));
  }
  out.scale_x = static_cast<double>(new_size.width) / w;
  out.scale_y = static_cast<double>(new_size.height) / h;
  // kornia returns the input untouched when the size does not change.
  if (new_size.width == w && new_size.height == h) {
    out.image = image_float.clone();
    return out;
  }
  cv::Mat blurred;
  if (!antialias) {
    blurred = image_float;
  } else {
    const AntialiasGaussian gy = KorniaAntialiasGaussian(static_cast<double>(h) / new_size.height);
    const AntialiasGaussian gx = KorniaAntialiasGaussian(static_cast<double>(w) / new_size.width);
    // torch's 'reflect' padding does not repeat the edge pixel, which is
    // OpenCV's BORDER_REFLECT_101.
    cv::sepFilter2D(image_float, blurred, CV_32F, GaussianKernel(gx.kernel_size, gx.sigma),
                    GaussianKernel(gy.kernel_size, gy.sigma), cv::Point(-1, -1), 0.0,
                    cv::BORDER_REFLECT_101);
  }
  // INTER_LINEAR samples at (dst + 0.5) * in / out - 0.5 and clamps at the
  // borders like torch's bilinear interpolate with align_corners=False
  // (image_test.cc checks this against a direct evaluation).
  cv::resize(blurred, out.image, new_size, 0, 0, cv::INTER_LINEAR);
  return out;
}

Eigen::Vector2d ToOriginalResolution(const Eigen::Vector2d& kp, double scale_x, double scale_y) {
  return Eigen::Vector2d((kp.x() + 0.5) / scale_x - 0.5, (kp.y() + 0.5) / scale_y - 0.5);
}

Eigen::Vector2d ToResizedResolution(const Eigen::Vector2d& kp, double scale_x, double scale_y) {
  return Eigen::Vector2d((kp.x() + 0.5) * scale_x - 0.5, (kp.y() + 0.5) * scale_y - 0.5);
}

cv::Mat ToFloat(const cv::Mat& rgb_u8) {
  if (rgb_u8.depth() != CV_8U) ThrowError("ToFloat expects an 8-bit image");
  // The reference divides by 255 in double and rounds to float32 once;
  // multiplying by a float 1/255 differs by an ulp for some values, which the
  // later truncation to uint8 can turn into a whole gray level.
  static const std::array<float, 256> kLut = [] {
    std::array<float, 256> lut{};
    for (int i = 0; i < 256; ++i) lut[i] = static_cast<float>(i / 255.0);
    return lut;
  }();
  cv::Mat out(rgb_u8.size(), CV_MAKETYPE(CV_32F, rgb_u8.channels()));
  const int n = rgb_u8.cols * rgb_u8.channels();
  for (int y = 0; y < rgb_u8.rows; ++y) {
    const uchar* src = rgb_u8.ptr<uchar>(y);
    float* dst = out.ptr<float>(y);
    for (int i = 0; i < n; ++i) dst[i] = kLut[src[i]];
  }
  return out;
}

cv::Mat RgbToGrayFloat(const cv::Mat& rgb_float) {
  if (rgb_float.type() != CV_32FC3) ThrowError("RgbToGrayFloat expects a CV_32FC3 image");
  cv::Mat gray(rgb_float.size(), CV_32F);
  // Same float32 operations in the same order as kornia's rgb_to_grayscale.
  const float wr = 0.299f, wg = 0.587f, wb = 0.114f;
  for (int y = 0; y < rgb_float.rows; ++y) {
    const cv::Vec3f* src = rgb_float.ptr<cv::Vec3f>(y);
    float* dst = gray.ptr<float>(y);
    for (int x = 0; x < rgb_float.cols; ++x) {
      const float r = wr * src[x][0];
      const float g = wg * src[x][1];
      const float b = wb * src[x][2];
      dst[x] = (r + g) + b;
    }
  }
  return gray;
}

cv::Mat GrayFloatToU8(const cv::Mat& gray_float) {
  if (gray_float.type() != CV_32F) ThrowError("GrayFloatToU8 expects a CV_32FC1 image");
  cv::Mat out(gray_float.size(), CV_8U);
  for (int y = 0; y < gray_float.rows; ++y) {
    const float* src = gray_float.ptr<float>(y);
    uchar* dst = out.ptr<uchar>(y);
    for (int x = 0; x < gray_float.cols; ++x) {
      // float32 product then truncation, as numpy's astype(uint8); the clamp
      // only guards against blur overshoot by an ulp above 1.
      const float v = src[x] * 255.0f;
      dst[x] = static_cast<uchar>(std::min(255.f, std::max(0.f, std::trunc(v))));
    }
  }
  return out;
}

cv::Mat BlackWhiteMask(const cv::Mat& image_u8) {
  if (image_u8.depth() != CV_8U || image_u8.empty()) {
    ThrowError("BlackWhiteMask expects a non-empty 8-bit image");
  }
  const int channels = image_u8.channels();
  cv::Mat invalid(image_u8.size(), CV_8U);
  for (int y = 0; y < image_u8.rows; ++y) {
    const uchar* src = image_u8.ptr<uchar>(y);
    uchar* dst = invalid.ptr<uchar>(y);
    for (int x = 0; x < image_u8.cols; ++x) {
      bool all_black = true, all_white = true;
      for (int c = 0; c < channels; ++c) {
        const uchar v = src[x * channels + c];
        all_black = all_black && v == 0;
        all_white = all_white && v == 255;
      }
      dst[x] = (all_black || all_white) ? 255 : 0;
    }
  }
  // Erosion drops isolated saturated pixels inside real texture; the dilation
  // then widens the remaining no-data areas so their edges (strong artificial
  // gradients) do not produce keypoints.
  cv::erode(invalid, invalid, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  cv::dilate(invalid, invalid, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)),
             cv::Point(-1, -1), 5);
  cv::Mat mask;
  cv::bitwise_not(invalid, mask);
  return mask;
}

cv::Mat SaturatedPixels(const cv::Mat& image_u8, bool* any) {
  if (image_u8.depth() != CV_8U || image_u8.empty()) {
    ThrowError("SaturatedPixels expects a non-empty 8-bit image");
  }
  const int channels = image_u8.channels();
  cv::Mat invalid(image_u8.size(), CV_8U);
  bool found = false;
  for (int y = 0; y < image_u8.rows; ++y) {
    const uchar* src = image_u8.ptr<uchar>(y);
    uchar* dst = invalid.ptr<uchar>(y);
    for (int x = 0; x < image_u8.cols; ++x) {
      bool saturated = true;
      for (int c = 0; c < channels; ++c) {
        const uchar v = src[x * channels + c];
        saturated = saturated && (v == 0 || v == 255);
      }
      dst[x] = saturated ? 255 : 0;
      found = found || saturated;
    }
  }
  if (any) *any = found;
  return invalid;
}

cv::Mat DetectionMaskFromInvalid(const cv::Mat& invalid_u8) {
  if (invalid_u8.type() != CV_8UC1 || invalid_u8.empty()) {
    ThrowError("DetectionMaskFromInvalid expects a non-empty CV_8UC1 image");
  }
  cv::Mat m;
  cv::erode(invalid_u8, m, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  cv::dilate(m, m, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)), cv::Point(-1, -1), 5);
  cv::Mat mask;
  cv::bitwise_not(m, mask);
  return mask;
}

}  // namespace citymatch
