#pragma once

// Shared by the fuzz targets: the parsers take paths, so each input is
// written to one file per target and process, in a private temporary folder
// that is removed when the process exits normally.

#include <cstddef>
#include <cstdint>
#include <string>

#include "citymatch/core/error.h"

namespace citymatch {
namespace fuzz {

// Writes the input to <process temp dir>/<file_name> (truncating it) and
// returns that path. The folder lies below TMPDIR (or the system default).
const std::string& WriteInput(const uint8_t* data, size_t size, const std::string& file_name);

// Silences the library's warnings (they would flood the fuzzer's output and
// slow it down) once per process.
void QuietLogging();

// Prints the reason and aborts.
[[noreturn]] void RoundTripFailed(const std::string& what);

// Runs `parse` (with quiet logging); a citymatch::Error is the expected
// outcome for bad input. Any other exception escapes to libFuzzer, which
// reports it as a crash ("deadly signal" after std::terminate).
template <typename Parse>
void ExpectOnlyErrors(Parse&& parse) {
  QuietLogging();
  try {
    parse();
  } catch (const Error&) {
  }
}

// Aborts (a finding) when `reread` throws or returns a count other than
// `expected`: for text its own writer produced from accepted input.
template <typename Reread>
void ExpectRoundTrip(size_t expected, Reread&& reread) {
  size_t got = 0;
  try {
    got = reread();
  } catch (const Error& e) {
    RoundTripFailed(e.what());
  }
  if (got != expected) {
    RoundTripFailed("entry count " + std::to_string(expected) + " became " + std::to_string(got));
  }
}

}  // namespace fuzz
}  // namespace citymatch
