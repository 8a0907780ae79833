#pragma once

// Where the tests find the citymatch binary and the shared test data. The
// paths are compiled into one file (testing/test_paths.cc) only, so every
// other test object is the same in any checkout and a compiler cache can
// share it between clones and worktrees.

namespace citymatch {

const char* TestBinaryPath();  // the built `citymatch` executable
const char* TestSharedDir();   // the checkout's ../shared
const char* TestSourceDir();   // the checkout itself (docs, sources)

}  // namespace citymatch

#define CITYMATCH_BINARY ::citymatch::TestBinaryPath()
#define CITYMATCH_SHARED_DIR ::citymatch::TestSharedDir()
