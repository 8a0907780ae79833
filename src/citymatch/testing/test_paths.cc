#include "citymatch/core/test_paths.h"

namespace citymatch {

const char* TestBinaryPath() { return CITYMATCH_BINARY_PATH; }
const char* TestSharedDir() { return CITYMATCH_SHARED_PATH; }
const char* TestSourceDir() { return CITYMATCH_SOURCE_PATH; }

}  // namespace citymatch
