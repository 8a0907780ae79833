#pragma once

// The timing protocol of every eval: how many pairs run at once and with how
// many threads each, and what summary.json says about time.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/eval/pair_runner.h"

namespace citymatch {

// Pairs in parallel and threads per pair (LibTorch intra-op and OpenCV).
struct RunThreads {
  int jobs = 1;
  int threads = 1;
};

// Jobs x threads never exceed `cores`. jobs/threads <= 0 are unset: a
// method with weights (a network, itself multi-threaded) runs one pair at a
// time with every core, any other method one pair per core with one thread
// each; an unset count is what the cores leave. Error naming both options
// when the two given exceed the cores.
RunThreads ResolveRunThreads(int jobs, int threads, int cores, bool learned);

// Sets the thread counts of LibTorch and OpenCV for its lifetime.
class ScopedRunThreads {
 public:
  explicit ScopedRunThreads(int threads);
  ~ScopedRunThreads();
  ScopedRunThreads(const ScopedRunThreads&) = delete;
  ScopedRunThreads& operator=(const ScopedRunThreads&) = delete;

 private:
  struct Impl;
  Impl* impl_;
};

// What the run observed beside the records.
struct RunTimingFacts {
  PairRunStats stats;
  RunThreads threads;
  int torch_threads_observed = 0;  // LibTorch's count read inside a worker
};

// The timing fields of summary.json from the records' work ledgers
// ("work") and wall times ("time_wall_s"): shared work counted once,
// time_extract_per_pair_s / time_match_per_pair_s / time_per_pair_s as
// totals over the pairs (null when any pair's work came from elsewhere),
// and "timing" with the totals, the wall time and throughput of this
// invocation, jobs, threads, machine and library versions.
void AddTimingFields(const std::vector<nlohmann::json>& records, const RunTimingFacts& facts,
                     nlohmann::json* summary);

// citymatch, build, OpenCV, LibTorch and cache schema versions.
nlohmann::json LibraryVersionsJson();

}  // namespace citymatch
