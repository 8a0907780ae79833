#pragma once

#include <memory>
#include <string>

#include "citymatch/matching/method.h"
#include "citymatch/nn/torch_fwd.h"

namespace citymatch {
namespace internal {

// classical_method.cc: "sift+flann", "orb+nn", "akaze+nn".
std::unique_ptr<Method> CreateClassicalMethod(const std::string& name,
                                              const MethodOptions& options);
// oracle_method.cc
std::unique_ptr<Method> CreateOracleMethod(const MethodOptions& options);
// learned_methods.cc: every method with weights (superpoint+nn ... loftr);
// Error from the weights manager when a file is missing.
std::unique_ptr<Method> CreateLearnedMethod(const std::string& name, const MethodOptions& options);
// The loftr method on given weights (tests use synthetic ones).
std::unique_ptr<Method> CreateLoftrMethod(const MethodOptions& options, const StateDict& weights);

}  // namespace internal
}  // namespace citymatch
