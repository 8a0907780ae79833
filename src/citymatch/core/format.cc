#include "citymatch/core/format.h"

#include <cstdio>

namespace citymatch {

std::string FormatRoundTrip(double value) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", value);
  return buf;
}

std::string FormatShort(double value, int significant) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%.*g", significant, value);
  return buf;
}

}  // namespace citymatch
