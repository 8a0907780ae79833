#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/core/benchmark.h"

namespace citymatch {

// What a comparison shows for one benchmark. The key tables live here so
// they can follow the runners' record layouts in one place.
struct BenchmarkSpec {
  Benchmark benchmark;
  std::string detect_key;  // a summary key only this benchmark writes
  // Table columns: header (the summary key it normally comes from) and the
  // keys tried in order, so renamed keys of older or newer runs still fill.
  struct Column {
    std::string header;
    std::vector<std::string> keys;
  };
  std::vector<Column> columns;
  // The per-pair error the cumulative curve shows (pairs.jsonl).
  std::string error_key;
  bool error_per_ransac_threshold = false;  // stored per RANSAC threshold in the record
  std::string error_label;                  // x axis
  std::string unit;                         // of the thresholds
  std::vector<double> auc_thresholds;
  double x_max = 0.0;
  std::string title;
};
const BenchmarkSpec& GetBenchmarkSpec(Benchmark benchmark);

// Which benchmark wrote a summary.json (from its keys, or its "benchmark"
// entry when present). Throws Error naming `file` when it is none of them.
Benchmark DetectBenchmark(const nlohmann::json& summary, const std::string& file);

// One result directory as the comparison reads it.
struct RunSummary {
  std::string dir;
  std::string file;  // DIR/summary.json
  nlohmann::json summary;
  Benchmark benchmark;
  std::string label;  // the method; with the directory name when methods repeat
};
// Reads DIR/summary.json of every directory. Throws Error naming the file
// when one is missing or malformed, and when the directories mix benchmarks.
std::vector<RunSummary> ReadRunSummaries(const std::vector<std::string>& dirs);

// The comparison table: rows = methods (in the order given), columns as the
// papers' tables for the benchmark plus time per pair. format "md": a pipe
// table, 4 decimals; "csv": full precision (round-trip), RFC 4180 quoting.
// Missing values: "-" (md) or empty (csv).
std::string FormatCompareTable(const std::vector<RunSummary>& runs, const std::string& format);
std::string CompareTable(const std::vector<std::string>& dirs, const std::string& format);

// Per-pair primary errors of a run (+inf = failure or null), from pair
// records of its pairs.jsonl. For errors stored per RANSAC threshold, the
// value at the summary's ransac_th (best_ransac_th after a sweep) is used.
// `file` names the source in errors.
std::vector<double> PrimaryErrors(const nlohmann::json& summary,
                                  const std::vector<nlohmann::json>& pairs, Benchmark benchmark,
                                  const std::string& file);

// Reads DIR/pairs.jsonl (one JSON object a line; blank lines skipped).
// Throws Error with file:line for a malformed line, and naming the file
// when it is missing.
std::vector<nlohmann::json> ReadPairRecords(const std::string& dir);

}  // namespace citymatch
