#pragma once

#include <map>
#include <mutex>
#include <string>

namespace citymatch {

// 64-bit FNV-1a (the published offset basis and prime) of a byte string, as 16 hex digits (cache
// and record keys, checksums of cache entries).
std::string HashHex(const std::string& bytes);

// HashHex of a file's bytes, read in blocks (Error naming the file when it
// cannot be read).
std::string HashFileHex(const std::string& path);

// The content hashes of the input files of one run, each file read once
// (a run's records share their images and texture files). Thread-safe.
class FileHashCache {
 public:
  std::string Of(const std::string& path);

 private:
  std::mutex mutex_;
  std::map<std::string, std::string> hashes_;
};

}  // namespace citymatch
