#include "citymatch/nn/zip_archive.h"

#include <zlib.h>

#include <algorithm>
#include <cstdio>

#include "citymatch/core/error.h"

namespace citymatch {
namespace zip {

uint64_t ReadLe(const uint8_t* p, int n) {
  uint64_t v = 0;
  for (int k = n - 1; k >= 0; --k) v = (v << 8) | p[k];
  return v;
}

uint32_t Crc32(const uint8_t* p, size_t n) {
  uLong crc = crc32(0L, Z_NULL, 0);
  // zlib takes the length as uInt: feed huge buffers in pieces.
  while (n > 0) {
    const size_t take = std::min<size_t>(n, size_t{1} << 30);
    crc = crc32(crc, p, static_cast<uInt>(take));
    p += take;
    n -= take;
  }
  return static_cast<uint32_t>(crc);
}

namespace {

std::string Hex32(uint32_t v) {
  char s[11];
  std::snprintf(s, sizeof(s), "0x%08x", v);
  return s;
}

}  // namespace

Directory ReadDirectory(const std::string& path, const std::vector<uint8_t>& buf) {
  auto fail = [&](const std::string& what) { ThrowInputError(path, 0, what); };
  const size_t n = buf.size();
  if (n < 22) fail("truncated zip: central directory missing");
  // End of central directory: at the end, before a comment of up to 64 KiB.
  size_t eocd = std::string::npos;
  const size_t lowest = n > 22 + 65535 ? n - 22 - 65535 : 0;
  for (size_t p = n - 22 + 1; p-- > lowest;) {
    if (ReadLe(&buf[p], 4) == 0x06054b50) {
      eocd = p;
      break;
    }
  }
  if (eocd == std::string::npos) fail("truncated zip: central directory missing");
  uint64_t count = ReadLe(&buf[eocd + 10], 2);
  uint64_t cd_size = ReadLe(&buf[eocd + 12], 4);
  uint64_t cd_offset = ReadLe(&buf[eocd + 16], 4);
  if (eocd >= 20 && ReadLe(&buf[eocd - 20], 4) == 0x07064b50) {
    const uint64_t z64 = ReadLe(&buf[eocd - 20 + 8], 8);
    if (z64 > n || n - z64 < 56 || ReadLe(&buf[z64], 4) != 0x06064b50) {
      fail("corrupt zip: bad zip64 end record");
    }
    count = ReadLe(&buf[z64 + 32], 8);
    cd_size = ReadLe(&buf[z64 + 40], 8);
    cd_offset = ReadLe(&buf[z64 + 48], 8);
  }
  if (cd_offset > n || cd_size > n - cd_offset) fail("truncated zip: central directory missing");
  Directory entries;
  size_t p = cd_offset;
  const size_t end = cd_offset + cd_size;
  for (uint64_t e = 0; e < count; ++e) {
    if (p > end || end - p < 46 || ReadLe(&buf[p], 4) != 0x02014b50) {
      fail("corrupt zip: bad central directory entry " + std::to_string(e));
    }
    const uint64_t method = ReadLe(&buf[p + 10], 2);
    const uint32_t crc = static_cast<uint32_t>(ReadLe(&buf[p + 16], 4));
    uint64_t comp_size = ReadLe(&buf[p + 20], 4);
    uint64_t size = ReadLe(&buf[p + 24], 4);
    const size_t name_len = ReadLe(&buf[p + 28], 2);
    const size_t extra_len = ReadLe(&buf[p + 30], 2);
    const size_t comment_len = ReadLe(&buf[p + 32], 2);
    uint64_t local = ReadLe(&buf[p + 42], 4);
    if (end - p - 46 < name_len + extra_len + comment_len) fail("corrupt zip: entry overruns");
    std::string name(reinterpret_cast<const char*>(&buf[p + 46]), name_len);
    // Zip64 extra field: the 64-bit values of the fields saturated above.
    for (size_t x = p + 46 + name_len; x + 4 <= p + 46 + name_len + extra_len;) {
      const uint64_t id = ReadLe(&buf[x], 2), len = ReadLe(&buf[x + 2], 2);
      if (x + 4 + len > p + 46 + name_len + extra_len) break;
      if (id == 1) {
        size_t q = x + 4;
        auto take = [&](uint64_t* field) {
          if (*field == 0xFFFFFFFF && q + 8 <= x + 4 + len) {
            *field = ReadLe(&buf[q], 8);
            q += 8;
          }
        };
        take(&size);
        take(&comp_size);
        take(&local);
      }
      x += 4 + len;
    }
    if (method != 0) {
      fail("zip entry " + name + " is compressed (method " + std::to_string(method) +
           "); torch.save writes stored entries only");
    }
    if (local > n || n - local < 30 || ReadLe(&buf[local], 4) != 0x04034b50) {
      fail("corrupt zip: bad local header of " + name);
    }
    const uint64_t data = local + 30 + ReadLe(&buf[local + 26], 2) + ReadLe(&buf[local + 28], 2);
    if (comp_size != size) {
      fail("corrupt zip: stored entry " + name + " has a compressed size of " +
           std::to_string(comp_size) + " bytes and a size of " + std::to_string(size));
    }
    if (data > n || size > n - data) fail("truncated zip: entry " + name + " cut off");
    // Damage inside a tensor's bytes would otherwise go unnoticed: every
    // other check only covers the structure.
    const uint32_t actual = Crc32(&buf[data], size);
    if (actual != crc) {
      fail("corrupt zip: entry " + name + " fails its CRC-32 (recorded " + Hex32(crc) +
           ", computed " + Hex32(actual) + ")");
    }
    entries[name] = {data, size, crc};
    p += 46 + name_len + extra_len + comment_len;
  }
  return entries;
}
}  // namespace zip
}  // namespace citymatch
