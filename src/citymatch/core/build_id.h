#pragma once

namespace citymatch {

// The commit the program was built from ("git describe --always --dirty"),
// with a digest of the uncommitted changes for a modified tree, or
// "unknown" outside a git checkout. Generated at every build
// (scripts/cmake/build_id.cmake): it keys the feature cache, so a rebuilt
// program never reuses what an earlier one computed.
const char* BuildId();

}  // namespace citymatch
