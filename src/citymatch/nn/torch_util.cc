#include "citymatch/nn/torch_util.h"

#include <sstream>

#include "citymatch/core/error.h"

namespace citymatch {
namespace internal {
namespace {

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::ostringstream s;
  s << "[";
  for (size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
  s << "]";
  return s.str();
}

}  // namespace

void CheckParameters(const StateDict& dict, const std::string& model,
                     const ParameterShapes& shapes) {
  std::string missing;
  int n_missing = 0;
  for (const auto& [name, shape] : shapes) {
    if (dict.count(name)) continue;
    if (n_missing < 5) missing += (missing.empty() ? "" : ", ") + name;
    ++n_missing;
  }
  if (n_missing > 0) {
    ThrowError(model + " weights: " + std::to_string(n_missing) + " of " +
               std::to_string(shapes.size()) + " parameters missing (" + missing +
               (n_missing > 5 ? ", ..." : "") + "); the state dict has " +
               std::to_string(dict.size()) + " entries");
  }
}

torch::Tensor TakeParameter(const StateDict& dict, const std::string& model,
                            const std::string& name, const std::vector<int64_t>& shape,
                            bool channels_last) {
  auto it = dict.find(name);
  if (it == dict.end()) ThrowError(model + " weights: parameter '" + name + "' is missing");
  torch::Tensor t = it->second;
  if (t.sizes().vec() != shape) {
    ThrowError(model + " weights: parameter '" + name + "' has shape " +
               ShapeString(t.sizes().vec()) + ", expected " + ShapeString(shape));
  }
  t = t.to(torch::kCPU, torch::kFloat32).contiguous();
  if (channels_last && t.dim() == 4) t = t.contiguous(at::MemoryFormat::ChannelsLast);
  return t;
}

torch::Tensor L2Normalize(const torch::Tensor& x, int64_t dim) {
  namespace F = torch::nn::functional;
  return F::normalize(x, F::NormalizeFuncOptions().p(2).dim(dim));
}

}  // namespace internal
}  // namespace citymatch
