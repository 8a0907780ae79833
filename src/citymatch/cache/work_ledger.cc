#include "citymatch/cache/work_ledger.h"

namespace citymatch {
namespace {

thread_local WorkLedger* g_current = nullptr;

nlohmann::json ItemsJson(const std::map<std::string, std::optional<double>>& items) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [key, seconds] : items) {
    j[key] = seconds ? nlohmann::json(*seconds) : nlohmann::json(nullptr);
  }
  return j;
}

// Adds the items of `j` to `seen`; false when one is not measured or `j` is
// not an object of numbers and nulls.
bool AddItems(const nlohmann::json& j, std::map<std::string, double>* seen) {
  if (!j.is_object()) return false;
  bool measured = true;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it->is_number() && it->get<double>() >= 0.0) {
      seen->emplace(it.key(), it->get<double>());
    } else {
      measured = false;
    }
  }
  return measured;
}

}  // namespace

void WorkLedger::Add(Kind kind, const std::string& key, double seconds) {
  auto& items = kind == Kind::kExtract ? extract_ : match_;
  auto it = items.find(key);
  if (it == items.end()) {
    items.emplace(key, seconds);
  } else if (!it->second) {
    it->second = seconds;
  }
}

void WorkLedger::AddElsewhere(Kind kind, const std::string& key, const std::string& producer) {
  auto& items = kind == Kind::kExtract ? extract_ : match_;
  if (items.find(key) == items.end()) items.emplace(key, std::nullopt);
  elsewhere_.insert(producer);
}

nlohmann::json WorkLedger::ToJson() const {
  nlohmann::json j;
  j["extract"] = ItemsJson(extract_);
  j["match"] = ItemsJson(match_);
  j["own_s"] = own_seconds_;
  j["elsewhere"] = std::vector<std::string>(elsewhere_.begin(), elsewhere_.end());
  return j;
}

WorkLedger* CurrentWorkLedger() { return g_current; }

WorkLedgerScope::WorkLedgerScope(WorkLedger* ledger) : previous_(g_current) { g_current = ledger; }

WorkLedgerScope::~WorkLedgerScope() { g_current = previous_; }

WorkTotals SumWork(const std::vector<nlohmann::json>& ledgers) {
  WorkTotals t;
  std::map<std::string, double> extract, match;
  std::set<std::string> elsewhere;
  for (const nlohmann::json& l : ledgers) {
    bool measured = l.is_object();
    if (measured) {
      measured = AddItems(l.value("extract", nlohmann::json()), &extract) && measured;
      measured = AddItems(l.value("match", nlohmann::json()), &match) && measured;
      const nlohmann::json own = l.value("own_s", nlohmann::json());
      if (own.is_number() && own.get<double>() >= 0.0) {
        t.own_s += own.get<double>();
      } else {
        measured = false;
      }
      const nlohmann::json from = l.value("elsewhere", nlohmann::json());
      if (from.is_array()) {
        for (const nlohmann::json& p : from) {
          if (p.is_string()) elsewhere.insert(p.get<std::string>());
        }
      }
    }
    if (!measured) ++t.pairs_not_measured;
  }
  for (const auto& [key, s] : extract) t.extract_s += s;
  for (const auto& [key, s] : match) t.match_s += s;
  t.extract_items = static_cast<int>(extract.size());
  t.match_items = static_cast<int>(match.size());
  t.elsewhere.assign(elsewhere.begin(), elsewhere.end());
  return t;
}

}  // namespace citymatch
