#pragma once

// What one pair's evaluation used, for honest timing. Every feature
// extraction and matching a pair needs is an item with a key: the same key
// for work that pairs share (a facade matched by many camera images, a
// sequence's reference image), so that a summary counts shared work once,
// not once per pair. An item carries the seconds measured when it was done
// for this output, or, when it came from a cache that another run filled,
// the name of that run instead of a time.

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace citymatch {

class WorkLedger {
 public:
  enum class Kind { kExtract, kMatch };
  // Work done for this output: measured.
  void Add(Kind kind, const std::string& key, double seconds);
  // Work whose result came from a cache filled by `producer` (another run).
  void AddElsewhere(Kind kind, const std::string& key, const std::string& producer);
  // Work of this pair alone (rendering, matching a render): measured.
  void AddOwn(double seconds) { own_seconds_ += seconds; }

  // {"extract": {key: seconds | null}, "match": {...}, "own_s": s,
  //  "elsewhere": [producer, ...]} (null: not measured here).
  nlohmann::json ToJson() const;

 private:
  std::map<std::string, std::optional<double>> extract_, match_;
  std::set<std::string> elsewhere_;
  double own_seconds_ = 0.0;
};

// The ledger of the pair evaluated on this thread; null outside a
// WorkLedgerScope (then nothing is noted).
WorkLedger* CurrentWorkLedger();

class WorkLedgerScope {
 public:
  explicit WorkLedgerScope(WorkLedger* ledger);
  ~WorkLedgerScope();
  WorkLedgerScope(const WorkLedgerScope&) = delete;
  WorkLedgerScope& operator=(const WorkLedgerScope&) = delete;

 private:
  WorkLedger* previous_;
};

// The work of many pairs, shared items counted once (the first measured time
// of a key wins; pairs agree on it).
struct WorkTotals {
  double extract_s = 0.0, match_s = 0.0, own_s = 0.0;
  int extract_items = 0, match_items = 0;
  // Pairs with at least one item not measured here (or with no ledger, a
  // record of an older version), and the runs those items came from.
  int pairs_not_measured = 0;
  std::vector<std::string> elsewhere;
};
// `ledgers` are ToJson() values; a null or malformed one counts as not
// measured.
WorkTotals SumWork(const std::vector<nlohmann::json>& ledgers);

}  // namespace citymatch
