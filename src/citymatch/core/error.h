#pragma once

#include <stdexcept>
#include <string>

namespace citymatch {

// Every problem with user input or the environment is reported through this
// exception. The message is complete as it stands ("file:line: what"), so the
// CLI prints it unchanged and exits non-zero.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// Builds "file:line: what" (line <= 0 omits the line).
std::string FormatLocation(const std::string& file, int line, const std::string& what);

[[noreturn]] void ThrowError(const std::string& message);
[[noreturn]] void ThrowInputError(const std::string& file, int line, const std::string& what);

}  // namespace citymatch
