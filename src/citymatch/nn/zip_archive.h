#pragma once

// The zip container of torch.save (torch >= 1.6), internal to ReadCheckpoint:
// stored (uncompressed) entries "<archive>/data.pkl" and "<archive>/data/<key>",
// with zip64 end records.

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

namespace citymatch {
namespace zip {

// Where an entry's bytes lie in the file buffer.
struct Entry {
  uint64_t offset = 0;  // of the data
  uint64_t size = 0;
};

using Directory = std::unordered_map<std::string, Entry>;

// The n-byte little-endian unsigned number at p (n <= 8).
uint64_t ReadLe(const uint8_t* p, int n);

// The central directory of the zip file `buf` (read from `path`, which errors
// name). Every offset and size is checked against the buffer; compressed
// entries, which torch.save never writes, are an Error.
Directory ReadDirectory(const std::string& path, const std::vector<uint8_t>& buf);

}  // namespace zip
}  // namespace citymatch
