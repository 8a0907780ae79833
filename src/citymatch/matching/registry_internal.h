#pragma once

#include <memory>
#include <string>

#include "citymatch/matching/method.h"

namespace citymatch {
namespace internal {

// classical_method.cc: "sift+flann", "orb+nn", "akaze+nn".
std::unique_ptr<Method> CreateClassicalMethod(const std::string& name,
                                              const MethodOptions& options);
// aliked_xfeat_method.cc: "aliked+nn", "xfeat+nn". Throws the weight
// manager's Error when the weight file is absent.
std::unique_ptr<Method> CreateAlikedXFeatMethod(const std::string& name,
                                                const MethodOptions& options);
// oracle_method.cc
std::unique_ptr<Method> CreateOracleMethod(const MethodOptions& options);
// learned_nn_method.cc: "superpoint+nn", "disk+nn" (loads the weights; Error
// from the weights manager when they are missing).
std::unique_ptr<Method> CreateLearnedNnMethod(const std::string& name,
                                              const MethodOptions& options);

}  // namespace internal
}  // namespace citymatch
