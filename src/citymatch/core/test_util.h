#pragma once

// Test helpers (header-only, for *_test.cc files): temporary folders and
// error messages.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <string>
#include <system_error>
#include <vector>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_paths.h"

namespace citymatch {

// A fresh, empty folder "citymatch_<prefix>_<name>_<pid>" below the system
// temporary folder, left in place afterwards: for fixtures that share one
// folder across a suite and for outputs worth inspecting after a failure.
// The process id keeps concurrent test runs apart.
inline std::string FreshTempDir(const std::string& prefix, const std::string& name) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("citymatch_" + prefix + "_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

// A fresh folder named after the running test, removed with its contents
// when the object goes out of scope.
class ScopedTempDir {
 public:
  ScopedTempDir() : path_(FreshTempDir(CurrentSuite(), CurrentTest())) {}
  ~ScopedTempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScopedTempDir(const ScopedTempDir&) = delete;
  ScopedTempDir& operator=(const ScopedTempDir&) = delete;

  const std::string& path() const { return path_; }
  // Writes `contents` to path()/name (folders created as needed) and returns
  // the file's path.
  std::string Write(const std::string& name, const std::string& contents) const {
    const std::string p = JoinPath(path_, name);
    CreateDirectories(DirName(p));
    WriteFileAtomic(p, contents);
    return p;
  }

 private:
  static std::string CurrentSuite() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    return info ? info->test_suite_name() : "nosuite";
  }
  static std::string CurrentTest() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    return info ? info->name() : "notest";
  }

  std::string path_;
};

// The message of the Error that `f` throws; empty when it throws none.
inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Expects `fn` to throw an Error whose message contains every piece.
template <typename Fn>
void ExpectErrorContaining(Fn fn, const std::vector<std::string>& pieces) {
  try {
    fn();
    ADD_FAILURE() << "expected Error containing '" << pieces.front() << "'";
  } catch (const Error& e) {
    const std::string msg = e.what();
    for (const std::string& piece : pieces) {
      EXPECT_NE(msg.find(piece), std::string::npos) << "missing '" << piece << "' in: " << msg;
    }
  }
}

}  // namespace citymatch
