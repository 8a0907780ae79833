#pragma once

#include <memory>

#include "citymatch/matching/method.h"
#include "citymatch/nn/torch_fwd.h"

namespace citymatch {
namespace internal {

// The loftr method on given weights (tests use synthetic ones); `options`
// as for CreateMethod("loftr", options).
std::unique_ptr<Method> CreateLoftrMethod(const MethodOptions& options, const StateDict& weights);

}  // namespace internal
}  // namespace citymatch
