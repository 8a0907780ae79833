#pragma once

// Validation of image files before OpenCV decodes them. cv::imread turns a
// truncated JPEG into an image with grey fill and a damaged PNG into
// whatever rows it got, and says so only on stderr; here each file is run
// through its format's own decoder (libjpeg, libpng, libtiff; PNM by its
// structure) with every decoder warning raised as an error, the pixels
// discarded, so that only intact files reach cv::imdecode.

#include <cstdint>
#include <string>

namespace citymatch {

enum class ImageFormat { kJpeg, kPng, kTiff, kPnm, kOther };

// The format from the file's first bytes (the extension is not consulted,
// as OpenCV does not consult it).
ImageFormat SniffImageFormat(const std::string& bytes);
const char* ImageFormatName(ImageFormat format);

// Images beyond this are refused before any pixel buffer is allocated: 2^28
// pixels (16384 x 16384) already take 768 MiB as 8-bit RGB and four times
// that as float.
constexpr int64_t kMaxImagePixels = int64_t{1} << 28;

struct ImageHeader {
  ImageFormat format = ImageFormat::kOther;
  int64_t width = 0;  // 0 for kOther (not examined)
  int64_t height = 0;
};

// Decodes `bytes` (the content of `path`, which errors name) completely with
// the format's decoder and throws Error "path: <format>: <problem>" for a
// truncated or corrupt file, a decoder warning, or dimensions over
// kMaxImagePixels. kOther files are left to OpenCV.
ImageHeader CheckImageBytes(const std::string& path, const std::string& bytes);

namespace image_check_internal {
// Per format, for image_check*.cc: throw Error on any problem.
ImageHeader CheckJpeg(const std::string& path, const std::string& bytes);
ImageHeader CheckPng(const std::string& path, const std::string& bytes);
ImageHeader CheckTiff(const std::string& path, const std::string& bytes);
ImageHeader CheckPnm(const std::string& path, const std::string& bytes);
// Error unless width x height is positive and within kMaxImagePixels.
void CheckDimensions(const std::string& path, ImageFormat format, int64_t width, int64_t height);
[[noreturn]] void Fail(const std::string& path, ImageFormat format, const std::string& what);
}  // namespace image_check_internal

}  // namespace citymatch
