#include "citymatch/core/hash.h"

#include <cstdint>
#include <cstdio>

namespace citymatch {

std::string HashHex(const std::string& bytes) {
  uint64_t h = 14695981039346656037ULL;  // the FNV-1a 64-bit offset basis
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace citymatch
