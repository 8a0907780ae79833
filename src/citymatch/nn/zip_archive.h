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
  uint32_t crc32 = 0;  // as the central directory records it
};

using Directory = std::unordered_map<std::string, Entry>;

// The n-byte little-endian unsigned number at p (n <= 8).
uint64_t ReadLe(const uint8_t* p, int n);

// The CRC-32 of zip (and zlib, PNG): polynomial 0xEDB88320, as zlib computes it.
uint32_t Crc32(const uint8_t* p, size_t n);

// The central directory of the zip file `buf` (read from `path`, which errors
// name). Every offset and size is checked against the buffer, and every
// entry's bytes against its CRC-32 (an Error naming the file and the entry);
// compressed entries, which torch.save never writes, are an Error.
Directory ReadDirectory(const std::string& path, const std::vector<uint8_t>& buf);

}  // namespace zip
}  // namespace citymatch
