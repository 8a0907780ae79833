#include "citymatch/core/error.h"

namespace citymatch {

std::string FormatLocation(const std::string& file, int line, const std::string& what) {
  std::string out = file;
  if (line > 0) out += ":" + std::to_string(line);
  return out + ": " + what;
}

void ThrowError(const std::string& message) { throw Error(message); }

void ThrowInputError(const std::string& file, int line, const std::string& what) {
  throw Error(FormatLocation(file, line, what));
}

}  // namespace citymatch
