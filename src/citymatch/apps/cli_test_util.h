#pragma once

// Runs the built citymatch binary for end-to-end tests of the commands.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

#include "citymatch/core/test_paths.h"

namespace citymatch {

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

// Runs `citymatch ARGS` through the shell; `prefix` goes before the binary
// (e.g. "env -u CITYMATCH_WEIGHTS HOME=dir ").
inline RunResult RunCitymatchWith(const std::string& prefix, const std::string& args) {
  const std::string cmd = prefix + std::string(CITYMATCH_BINARY) + " " + args + " 2>&1";
  RunResult r;
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

inline RunResult RunCitymatch(const std::string& args) { return RunCitymatchWith("", args); }

}  // namespace citymatch
