#include "citymatch/eval/run_timing.h"

#include <opencv2/core.hpp>
#include <opencv2/core/version.hpp>

#include "citymatch/cache/feature_cache.h"
#include "citymatch/cache/work_ledger.h"
#include "citymatch/core/build_id.h"
#include "citymatch/core/error.h"
#include "citymatch/core/machine.h"
#include "citymatch/core/version.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/nn/torch_threads.h"

namespace citymatch {

RunThreads ResolveRunThreads(int jobs, int threads, int cores, bool learned) {
  cores = std::max(1, cores);
  RunThreads r;
  if (jobs > 0 && threads > 0) {
    if (static_cast<long>(jobs) * threads > cores) {
      ThrowError("--jobs " + std::to_string(jobs) + " x --threads " + std::to_string(threads) +
                 " = " + std::to_string(static_cast<long>(jobs) * threads) +
                 " threads exceed the " + std::to_string(cores) +
                 " cores (times would depend on what else runs)");
    }
    r.jobs = jobs;
    r.threads = threads;
  } else if (jobs > 0) {
    if (jobs > cores) {
      ThrowError("--jobs " + std::to_string(jobs) + " exceeds the " + std::to_string(cores) +
                 " cores");
    }
    r.jobs = jobs;
    r.threads = std::max(1, cores / jobs);
  } else if (threads > 0) {
    if (threads > cores) {
      ThrowError("--threads " + std::to_string(threads) + " exceeds the " + std::to_string(cores) +
                 " cores");
    }
    r.threads = threads;
    r.jobs = learned ? 1 : std::max(1, cores / threads);
  } else {
    r.jobs = learned ? 1 : cores;
    r.threads = learned ? cores : 1;
  }
  return r;
}

struct ScopedRunThreads::Impl {
  explicit Impl(int threads) : torch(threads), previous_cv(cv::getNumThreads()) {
    cv::setNumThreads(threads);
  }
  ~Impl() { cv::setNumThreads(previous_cv); }
  ScopedTorchThreads torch;
  int previous_cv;
};

ScopedRunThreads::ScopedRunThreads(int threads) : impl_(new Impl(threads)) {}

ScopedRunThreads::~ScopedRunThreads() { delete impl_; }

nlohmann::json LibraryVersionsJson() {
  return {{"citymatch", CITYMATCH_VERSION},
          {"build", BuildId()},
          {"opencv", CV_VERSION},
          {"libtorch", TorchVersion()},
          {"feature_cache_schema", kFeatureCacheSchema}};
}

namespace {

nlohmann::json PerPairOrNull(double total, int pairs, bool measured) {
  if (!measured || pairs <= 0) return nullptr;
  return total / pairs;
}

nlohmann::json RatioOrNull(double a, double b) {
  if (!(b > 0.0)) return nullptr;
  return a / b;
}

}  // namespace

void AddTimingFields(const std::vector<nlohmann::json>& records, const RunTimingFacts& facts,
                     nlohmann::json* summary) {
  std::vector<nlohmann::json> ledgers;
  std::vector<double> pair_wall;
  for (const nlohmann::json& r : records) {
    ledgers.push_back(r.is_object() ? r.value("work", nlohmann::json()) : nlohmann::json());
    const nlohmann::json w = r.is_object() ? r.value("time_wall_s", nlohmann::json()) : nullptr;
    if (w.is_number()) pair_wall.push_back(w.get<double>());
  }
  const WorkTotals t = SumWork(ledgers);
  const int n = static_cast<int>(records.size());
  const bool measured = t.pairs_not_measured == 0;
  nlohmann::json& s = *summary;
  s["time_extract_per_pair_s"] = PerPairOrNull(t.extract_s, n, measured);
  s["time_match_per_pair_s"] = PerPairOrNull(t.match_s, n, measured);
  s["time_per_pair_s"] = PerPairOrNull(t.extract_s + t.match_s + t.own_s, n, measured);

  nlohmann::json timing;
  timing["protocol"] =
      "work shared by pairs (an image's features, a pair's matches) is counted once per output; "
      "per-pair times are totals divided by the pairs; null when work came from elsewhere";
  timing["extract_s"] = t.extract_s;
  timing["match_s"] = t.match_s;
  timing["pair_own_s"] = t.own_s;
  timing["extractions"] = t.extract_items;
  timing["matchings"] = t.match_items;
  timing["pairs_not_measured"] = t.pairs_not_measured;
  if (!t.elsewhere.empty()) timing["not_measured_from"] = t.elsewhere;
  timing["pairs_evaluated"] = facts.stats.evaluated;
  timing["pairs_resumed"] = facts.stats.resumed;
  timing["wall_s"] = facts.stats.wall_s;
  timing["wall_per_pair_s"] = facts.stats.evaluated > 0
                                  ? nlohmann::json(facts.stats.wall_s / facts.stats.evaluated)
                                  : nlohmann::json(nullptr);
  timing["pairs_per_s"] = facts.stats.evaluated > 0
                              ? RatioOrNull(facts.stats.evaluated, facts.stats.wall_s)
                              : nlohmann::json(nullptr);
  timing["mean_pair_wall_s"] =
      pair_wall.empty() ? nlohmann::json(nullptr) : nlohmann::json(Mean(pair_wall));
  timing["jobs"] = facts.threads.jobs;
  timing["threads_per_job"] = facts.threads.threads;
  timing["torch_threads_observed"] = facts.torch_threads_observed;
  timing["machine"] = {{"cpu", CpuModel()}, {"cores", CpuCores()}};
  timing["versions"] = LibraryVersionsJson();
  s["timing"] = timing;
}

}  // namespace citymatch
