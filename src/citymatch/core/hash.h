#pragma once

#include <string>

namespace citymatch {

// 64-bit FNV-1a (the published offset basis and prime) of a byte string, as 16 hex digits (cache
// and record keys, checksums of cache entries).
std::string HashHex(const std::string& bytes);

}  // namespace citymatch
