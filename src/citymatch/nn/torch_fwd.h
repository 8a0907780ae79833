#pragma once

// Torch-free declarations for the public headers of the learned extractors
// and matchers, so that code using them does not have to compile <torch/...>.

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace at {
class Tensor;
}  // namespace at

namespace citymatch {

// A flat map of parameter / buffer names to CPU tensors (torch::Tensor is
// at::Tensor).
using StateDict = std::map<std::string, at::Tensor>;

// Parameter names and shapes in the official state_dict order.
using ParameterShapes = std::vector<std::pair<std::string, std::vector<int64_t>>>;

}  // namespace citymatch
