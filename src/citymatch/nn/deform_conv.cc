#include "citymatch/nn/deform_conv.h"

#include <torch/torch.h>

#include <sstream>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

std::string ShapeString(const torch::Tensor& t) {
  std::ostringstream s;
  s << t.sizes();
  return s.str();
}

}  // namespace

torch::Tensor DeformConv2d(const torch::Tensor& input, const torch::Tensor& offset,
                           const torch::Tensor& weight, const torch::Tensor& bias,
                           const torch::Tensor& mask, const DeformConvParams& params) {
  if (input.dim() != 4 || weight.dim() != 4 || offset.dim() != 4) {
    ThrowError("DeformConv2d: expected 4-d input, offset and weight, got " + ShapeString(input) +
               ", " + ShapeString(offset) + ", " + ShapeString(weight));
  }
  const int64_t b = input.size(0), c = input.size(1), h = input.size(2), w = input.size(3);
  const int64_t o = weight.size(0), kh = weight.size(2), kw = weight.size(3);
  const int64_t taps = kh * kw;
  const int64_t ho = (h + 2 * params.padding - params.dilation * (kh - 1) - 1) / params.stride + 1;
  const int64_t wo = (w + 2 * params.padding - params.dilation * (kw - 1) - 1) / params.stride + 1;
  if (weight.size(1) != c || offset.size(0) != b || offset.size(1) != 2 * taps ||
      offset.size(2) != ho || offset.size(3) != wo) {
    ThrowError("DeformConv2d: input " + ShapeString(input) + ", weight " + ShapeString(weight) +
               " and offset " + ShapeString(offset) + " do not fit (one offset group, output " +
               std::to_string(ho) + "x" + std::to_string(wo) + ")");
  }
  if (mask.defined() && (mask.size(0) != b || mask.size(1) != taps || mask.size(2) != ho ||
                         mask.size(3) != wo)) {
    ThrowError("DeformConv2d: mask " + ShapeString(mask) + " does not fit offset " +
               ShapeString(offset));
  }
  const auto opts = input.options();
  // Regular sampling positions of each tap, [taps, Ho, 1] and [taps, 1, Wo].
  const torch::Tensor tap = torch::arange(taps, opts.dtype(torch::kLong));
  const torch::Tensor tap_y = torch::floor_divide(tap, kw).to(opts.dtype()) * params.dilation;
  const torch::Tensor tap_x = torch::remainder(tap, kw).to(opts.dtype()) * params.dilation;
  const torch::Tensor row = torch::arange(ho, opts) * params.stride - params.padding;
  const torch::Tensor col = torch::arange(wo, opts) * params.stride - params.padding;
  const torch::Tensor base_y = (tap_y.view({taps, 1, 1}) + row.view({1, ho, 1}));
  const torch::Tensor base_x = (tap_x.view({taps, 1, 1}) + col.view({1, 1, wo}));
  const torch::Tensor off = offset.reshape({b, taps, 2, ho, wo});
  const torch::Tensor y = off.select(2, 0) + base_y;  // [B, taps, Ho, Wo]
  const torch::Tensor x = off.select(2, 1) + base_x;
  // Pixel -> grid_sample coordinates with align_corners=false: g = (2p + 1) / n - 1,
  // which grid_sample maps back to p exactly up to rounding (also for n == 1).
  const torch::Tensor gx = (2.0 * x + 1.0) / static_cast<double>(w) - 1.0;
  const torch::Tensor gy = (2.0 * y + 1.0) / static_cast<double>(h) - 1.0;
  const torch::Tensor grid = torch::stack({gx, gy}, -1).view({b, taps * ho, wo, 2});
  // [B, C, taps * Ho, Wo]: zero padding matches torchvision's out-of-image rule.
  torch::Tensor sampled = torch::grid_sampler_2d(input, grid, /*interpolation=*/0,
                                                 /*padding=*/0, /*align_corners=*/false);
  if (mask.defined()) sampled = sampled * mask.reshape({b, 1, taps * ho, wo});
  const torch::Tensor columns = sampled.reshape({b, c * taps, ho * wo});
  torch::Tensor out = torch::matmul(weight.reshape({o, c * taps}), columns);
  if (bias.defined()) out = out + bias.view({1, o, 1});
  return out.view({b, o, ho, wo});
}

}  // namespace citymatch
