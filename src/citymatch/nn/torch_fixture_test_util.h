#pragma once

// Test-only: reading the torch.save fixtures (plain dicts of tensors, nested
// dicts flattened with '.') written by scripts/fixtures/*.py.

#include <string>

#include "citymatch/nn/checkpoint.h"

namespace citymatch {
namespace testing_util {

inline StateDict LoadTorchFixture(const std::string& path) { return ReadCheckpoint(path); }

}  // namespace testing_util
}  // namespace citymatch
