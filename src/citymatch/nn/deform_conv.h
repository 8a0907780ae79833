#pragma once

// Modulated deformable convolution (DCN v2) with the semantics of
// torchvision.ops.deform_conv2d (one offset group, one weight group): for
// every output pixel and kernel tap k = i * kw + j the input is sampled
// bilinearly (zero outside the image) at
//   y = ho * stride - padding + i * dilation + offset[2k]
//   x = wo * stride - padding + j * dilation + offset[2k + 1]
// multiplied by mask[k] when a mask is given, and contracted with the weight.
// Built from grid_sample and one matrix product per image, so it runs
// wherever LibTorch runs and needs no custom kernel.

#include <torch/types.h>

namespace citymatch {

struct DeformConvParams {
  int stride = 1;
  int padding = 1;
  int dilation = 1;
};

// input [B, C, H, W]; offset [B, 2 kh kw, Ho, Wo]; weight [O, C, kh, kw];
// bias [O] or undefined; mask [B, kh kw, Ho, Wo] or undefined.
// Returns [B, O, Ho, Wo]. Throws Error on inconsistent shapes.
torch::Tensor DeformConv2d(const torch::Tensor& input, const torch::Tensor& offset,
                           const torch::Tensor& weight, const torch::Tensor& bias,
                           const torch::Tensor& mask, const DeformConvParams& params = {});

}  // namespace citymatch
