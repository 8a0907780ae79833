#include "citymatch/core/hash.h"

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

constexpr uint64_t kFnvOffset = 14695981039346656037ULL;  // the FNV-1a 64-bit offset basis
constexpr uint64_t kFnvPrime = 1099511628211ULL;

void Update(const char* data, size_t n, uint64_t* h) {
  for (size_t i = 0; i < n; ++i) {
    *h ^= static_cast<unsigned char>(data[i]);
    *h *= kFnvPrime;
  }
}

std::string Hex(uint64_t h) {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace

std::string HashHex(const std::string& bytes) {
  uint64_t h = kFnvOffset;
  Update(bytes.data(), bytes.size(), &h);
  return Hex(h);
}

std::string HashFileHex(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowError(path + ": cannot open to hash its content: " + std::strerror(errno));
  uint64_t h = kFnvOffset;
  char buf[1 << 16];
  while (in) {
    in.read(buf, sizeof(buf));
    Update(buf, static_cast<size_t>(in.gcount()), &h);
  }
  if (in.bad()) ThrowError(path + ": read failed while hashing its content");
  return Hex(h);
}

std::string FileHashCache::Of(const std::string& path) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = hashes_.find(path);
    if (it != hashes_.end()) return it->second;
  }
  // Hashed outside the lock: two threads may hash the same file once each,
  // which is harmless, and no thread waits on another's read.
  const std::string h = HashFileHex(path);
  std::lock_guard<std::mutex> lock(mutex_);
  hashes_.emplace(path, h);
  return h;
}

}  // namespace citymatch
