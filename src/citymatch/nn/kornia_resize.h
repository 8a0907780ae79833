#pragma once

// kornia v0.7.4's resize as glue-factory's ImagePreprocessor calls it, bit
// for bit: the same float32 operations in the same order as
// kornia.geometry.transform.resize(img, size, antialias=True,
// interpolation="bilinear") on a (1, C, H, W) tensor with Debian's torch
// 1.13.1 (the seed pipeline), which is the LibTorch this program links.
//
// The antialias Gaussian (kornia's gaussian_blur2d, separable, reflect
// border) runs through oneDNN's depthwise convolution in torch; that
// convolution accumulates the taps in kernel order with fused multiply-adds
// starting from zero, which is what this code does directly (the torch op
// costs about 7 s on a 2464x2056 RGB image on 2 cores, this loop well under
// one). The kernel weights and the bilinear interpolation are computed by
// the torch ops themselves. nn/kornia_resize_test.cc checks the result
// against kornia's own output (fixture) and against torch's convolution.

#include <opencv2/core.hpp>

namespace citymatch {

// `image`: CV_32FC1 or CV_32FC3 (HWC, values as glue-factory's
// numpy_image_to_torch gives them). Returns the resized image of `size`
// (width, height) in the same type. The input is returned (cloned) when the
// size is unchanged, as kornia does; the blur runs only when an axis
// shrinks (kornia's antialias condition).
cv::Mat KorniaResizeBilinear(const cv::Mat& image, cv::Size size, bool antialias = true);

// kornia's resize(mask.float(), size, interpolation="nearest") of an 8-bit
// single-channel image (torch's upsample_nearest2d index rule).
cv::Mat KorniaResizeNearest(const cv::Mat& mask_u8, cv::Size size);

// The separable Gaussian of kornia's gaussian_blur2d(input, (ky, kx),
// (sigma_y, sigma_x), "reflect") alone, computed as torch computes it
// (exposed for the tests). `through_torch` runs the torch convolution
// itself instead of the equivalent loop.
cv::Mat KorniaGaussianBlur(const cv::Mat& image, int ky, int kx, double sigma_y, double sigma_x,
                           bool through_torch = false);

}  // namespace citymatch
