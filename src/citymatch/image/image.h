#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>

namespace citymatch {

// Loads an image as 8-bit RGB (3 channels, RGB order as glue-factory), with
// exactly cv::imread's pixels. Throws Error naming the file when it is
// missing, a folder, empty, not an image, larger than kMaxImagePixels, or
// truncated or corrupt: JPEG, PNG, TIFF and PNM files are first decoded by
// their own decoder with warnings as errors (image_check.h).
cv::Mat LoadImageRGB(const std::string& path);
// Width and height of an image file (decodes it; Error as LoadImageRGB).
cv::Size ImageSizeOf(const std::string& path);
// Writes an 8-bit RGB image atomically (format from the extension).
void WriteImageRGB(const std::string& path, const cv::Mat& rgb);

enum class ResizeSide { kLong, kShort };

// The glue-factory ImagePreprocessor resize: the new size is
// int(side / aspect) on the other edge (truncated as glue-factory does), a
// Gaussian antialias blur as kornia's resize (sigma = (factor - 1) / 2,
// kernel max(4 sigma, 3) made odd, reflect border) and bilinear
// interpolation (align_corners=False). Input and output: float images
// (CV_32F, 1 or 3 channels, values in [0, 1]). size <= 0 leaves the image
// unchanged. scale = (new_w / w, new_h / h).
struct ResizedImage {
  cv::Mat image;
  double scale_x = 1.0;
  double scale_y = 1.0;
};
ResizedImage ResizeGlueFactory(const cv::Mat& image_float, int size, ResizeSide side,
                               bool antialias = true);

// The output size (width, height) that ResizeGlueFactory produces.
cv::Size GlueFactoryNewSize(int width, int height, int size, ResizeSide side);

// kornia's antialias Gaussian for a downscale factor (input / output size)
// along one axis.
struct AntialiasGaussian {
  double sigma = 0.0;
  int kernel_size = 0;
};
AntialiasGaussian KorniaAntialiasGaussian(double factor);

// Maps a keypoint of the resized image back to the original resolution
// (pixel-centre convention): (x + 0.5) / scale - 0.5.
Eigen::Vector2d ToOriginalResolution(const Eigen::Vector2d& kp, double scale_x, double scale_y);
// The inverse: original-resolution pixel -> resized pixel, (x + 0.5) s - 0.5.
Eigen::Vector2d ToResizedResolution(const Eigen::Vector2d& kp, double scale_x, double scale_y);

// 8-bit RGB -> float RGB in [0, 1].
cv::Mat ToFloat(const cv::Mat& rgb_u8);
// float RGB -> float gray with kornia's weights 0.299 R + 0.587 G + 0.114 B.
cv::Mat RgbToGrayFloat(const cv::Mat& rgb_float);
// float gray in [0, 1] -> uint8 by truncation, as (img * 255).astype(uint8).
cv::Mat GrayFloatToU8(const cv::Mat& gray_float);

// Detection mask for classical extractors: 255 where features may be
// detected. Pure black or pure white pixels (all channels 0 or all 255 of the
// 8-bit image) are invalid; the invalid region is eroded 3x3, then dilated
// 5x5 five times.
cv::Mat BlackWhiteMask(const cv::Mat& image_u8);

// The seed pipeline's mask (glue-factory fork's ImagePreprocessor with
// create_mask): a pixel is invalid when EVERY channel is 0 or 255 (so pure
// red counts as well as black and white), on the original pixels. Returns
// 255 for invalid pixels, 0 elsewhere; *any (when set) says whether any is.
cv::Mat SaturatedPixels(const cv::Mat& image_u8, bool* any = nullptr);
// The detection mask from invalid pixels (resized to the detector's image):
// eroded 3x3, dilated 5x5 five times, inverted (255 where features may be).
cv::Mat DetectionMaskFromInvalid(const cv::Mat& invalid_u8);

}  // namespace citymatch
