#pragma once

// Test-only helpers: reading the torch.save fixtures (zip format, plain
// dicts of tensors) written by scripts/fixtures/*.py.

#include <torch/torch.h>

#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include "citymatch/core/error.h"

namespace citymatch {
namespace testing_util {

inline void FlattenIValue(const c10::IValue& v, const std::string& prefix,
                          std::map<std::string, torch::Tensor>& out) {
  if (v.isTensor()) {
    out[prefix] = v.toTensor();
  } else if (v.isGenericDict()) {
    for (const auto& item : v.toGenericDict()) {
      if (!item.key().isString()) continue;
      const std::string key = item.key().toStringRef();
      FlattenIValue(item.value(), prefix.empty() ? key : prefix + "." + key, out);
    }
  }
}

// Nested dicts are flattened with '.'; non-tensor values are dropped.
inline std::map<std::string, torch::Tensor> LoadTorchFixture(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowError("cannot open fixture " + path);
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
  std::map<std::string, torch::Tensor> out;
  FlattenIValue(torch::pickle_load(bytes), "", out);
  return out;
}

}  // namespace testing_util
}  // namespace citymatch
