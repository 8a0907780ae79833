#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "citymatch/apps/commands.h"

namespace citymatch {
namespace {

std::string Shortest(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// CLI11 prefixes the message with the option's name ("--jobs: ...").
CLI::Validator Bound(double bound, bool strict) {
  const std::string what = std::string(strict ? "> " : ">= ") + Shortest(bound);
  return CLI::Validator(
      [bound, strict, what](std::string& input) -> std::string {
        errno = 0;
        char* end = nullptr;
        const double v = std::strtod(input.c_str(), &end);
        if (input.empty() || end != input.c_str() + input.size() || errno == ERANGE ||
            !std::isfinite(v)) {
          return "expected a number " + what + ", got '" + input + "'";
        }
        if (strict ? !(v > bound) : !(v >= bound)) return "must be " + what + ", got " + input;
        return std::string();
      },
      "NUMBER" + what.substr(0, what.find(' ')) + Shortest(bound));
}

}  // namespace

CLI::Validator AtLeast(double min) { return Bound(min, /*strict=*/false); }
CLI::Validator Positive() { return Bound(0.0, /*strict=*/true); }

}  // namespace citymatch
