#include "citymatch/core/format.h"

#include <cstdio>

namespace citymatch {

std::string FormatRoundTrip(double value) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", value);
  return buf;
}

}  // namespace citymatch
