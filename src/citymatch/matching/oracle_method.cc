// Placeholder until the oracle lands.
#include "citymatch/core/error.h"
#include "citymatch/matching/registry_internal.h"

namespace citymatch {
namespace internal {
std::unique_ptr<Method> CreateOracleMethod(const MethodOptions&) {
  ThrowError("method oracle is not built yet");
}
}  // namespace internal
}  // namespace citymatch
