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
std::unique_ptr<Method> CreateLearnedNnMethod(const std::string& name,
                                              const MethodOptions& options);
// The weight manifest name a learned method needs ("aliked-n16", "xfeat").
std::string LearnedNnWeightsName(const std::string& method);
// oracle_method.cc
std::unique_ptr<Method> CreateOracleMethod(const MethodOptions& options);

}  // namespace internal
}  // namespace citymatch
