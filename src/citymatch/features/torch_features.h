#pragma once

// The LibTorch extractors' output as Features. Include only from .cc files:
// it pulls in <torch/torch.h>.

#include <torch/torch.h>

#include "citymatch/features/features.h"

namespace citymatch {
namespace internal {

// (N, 2) float xy, (N) float scores, (N, D) float descriptors -> Features.
Features ToFeatures(const torch::Tensor& xy, const torch::Tensor& scores,
                    const torch::Tensor& descriptors, int width, int height);

}  // namespace internal
}  // namespace citymatch
