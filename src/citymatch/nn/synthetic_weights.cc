#include "citymatch/nn/synthetic_weights.h"

#include <torch/torch.h>

#include <cmath>

namespace citymatch {

StateDict SyntheticStateDict(const ParameterShapes& shapes) {
  StateDict dict;
  for (size_t i = 0; i < shapes.size(); ++i) {
    const std::string& name = shapes[i].first;
    const std::vector<int64_t>& shape = shapes[i].second;
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    const bool is_bias = name.size() >= 4 && name.compare(name.size() - 4, 4, "bias") == 0;
    const bool is_kernel = shape.size() >= 2;
    const double scale = is_kernel ? std::sqrt(6.0 / static_cast<double>(n / shape[0])) : 0.0;
    torch::Tensor t = torch::empty(shape, torch::kFloat32);
    float* out = t.data_ptr<float>();
    for (int64_t k = 0; k < n; ++k) {
      // Plain double arithmetic in the script's order; ISO mode (no
      // -ffp-contract=fast) keeps the compiler from fusing into FMAs.
      const double x =
          43758.5453 * std::sin(0.37 * static_cast<double>(k) + 0.11 * static_cast<double>(i));
      const double u = 2.0 * (x - std::floor(x)) - 1.0;
      double v;
      if (is_bias) {
        v = 0.1 * u;
      } else if (is_kernel) {
        v = u * scale;
      } else {
        v = 0.25 + 0.1 * u;
      }
      out[k] = static_cast<float>(v);
    }
    dict[name] = t;
  }
  return dict;
}

}  // namespace citymatch
