#pragma once

// Test helper for eval results (header-only, for *_test.cc files).
#include <nlohmann/json.hpp>
#include <string>

namespace citymatch {

// A summary or a record without what differs from run to run, at any depth:
// the times ("time_*", "timing"), the work ledger (it holds times) and the
// checksum of pairs.jsonl (whose lines hold the times).
inline nlohmann::json WithoutRunTimes(nlohmann::json j) {
  if (j.is_array()) {
    for (nlohmann::json& v : j) v = WithoutRunTimes(std::move(v));
    return j;
  }
  if (!j.is_object()) return j;
  for (auto it = j.begin(); it != j.end();) {
    const std::string& k = it.key();
    if (k.rfind("time_", 0) == 0 || k == "timing" || k == "work" || k == "pairs_checksum") {
      it = j.erase(it);
    } else {
      *it = WithoutRunTimes(std::move(*it));
      ++it;
    }
  }
  return j;
}

}  // namespace citymatch
