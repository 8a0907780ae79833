// Placeholder until the classical pipeline lands (replaced by the features
// branch).
#include "citymatch/core/error.h"
#include "citymatch/matching/registry_internal.h"

namespace citymatch {
namespace internal {
std::unique_ptr<Method> CreateClassicalMethod(const std::string& name, const MethodOptions&) {
  ThrowError("method " + name + " is not built yet");
}
}  // namespace internal
}  // namespace citymatch
