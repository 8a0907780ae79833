#pragma once

// Helpers shared by the LibTorch extractors and matchers. Include only from
// .cc files: it pulls in <torch/torch.h>.

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "citymatch/nn/torch_fwd.h"

namespace citymatch {
namespace internal {

// The parameter `name` of `dict` as float32 with the expected shape, in the
// memory format the convolutions want; Error naming the model otherwise.
torch::Tensor TakeParameter(const StateDict& dict, const std::string& model,
                            const std::string& name, const std::vector<int64_t>& shape,
                            bool channels_last);

// Checks that every official parameter is present (and nothing is missing)
// before any is used, so the error lists all missing keys at once.
void CheckParameters(const StateDict& dict, const std::string& model,
                     const ParameterShapes& shapes);

// F.normalize(x, p=2, dim): x / max(||x||, 1e-12).
torch::Tensor L2Normalize(const torch::Tensor& x, int64_t dim);

}  // namespace internal
}  // namespace citymatch
