#pragma once

// Test helper: the weight manager sees only the given folders for a test's
// lifetime ($CITYMATCH_WEIGHTS and $HOME, hence ~/.cache, are hidden).
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "citymatch/nn/weights.h"

namespace citymatch {

class ScopedWeightsDir {
 public:
  explicit ScopedWeightsDir(const std::string& dir) {
    for (const char* name : {"CITYMATCH_WEIGHTS", "HOME"}) {
      const char* v = std::getenv(name);
      saved_.emplace_back(name, v ? std::optional<std::string>(v) : std::nullopt);
      unsetenv(name);
    }
    SetWeightsDir(dir);
  }
  ~ScopedWeightsDir() {
    SetWeightsDir("");
    for (const auto& [name, v] : saved_) {
      if (v) setenv(name.c_str(), v->c_str(), 1);
    }
  }
  ScopedWeightsDir(const ScopedWeightsDir&) = delete;
  ScopedWeightsDir& operator=(const ScopedWeightsDir&) = delete;

 private:
  std::vector<std::pair<std::string, std::optional<std::string>>> saved_;
};

// An empty folder (per process): no weight file can be found with it.
inline std::string EmptyWeightsDir() {
  const std::filesystem::path p = std::filesystem::temp_directory_path() /
                                  ("citymatch_noweights_" + std::to_string(::getpid()));
  std::filesystem::create_directories(p);
  return p.string();
}

}  // namespace citymatch
