#include "citymatch/eval/compare.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/eval/eval_outputs.h"

namespace citymatch {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();

std::vector<BenchmarkSpec> MakeSpecs() {
  std::vector<BenchmarkSpec> specs(3);
  BenchmarkSpec& tum = specs[0];
  tum.benchmark = Benchmark::kTum;
  tum.detect_key = "auc_R@1deg";
  for (const char* k : {"mprec@5px", "mprec@10px", "mprec@30px", "auc_R@1deg", "auc_R@3deg",
                        "auc_R@10deg", "auc_t@0.5m", "auc_t@1m", "auc_t@5m", "auc_center@0.5m",
                        "auc_center@1m", "auc_center@5m", "ransac_success", "time_per_pair_s"}) {
    tum.columns.push_back({k, {k}});
  }
  // The camera-centre error, not the reference translation error, which
  // mixes the rotation error times the lever arm into it (PROTOCOLS.md).
  tum.error_key = "center_error";
  tum.error_label = "camera centre error [m]";
  tum.unit = "m";
  tum.auc_thresholds = {0.5, 1, 5};
  tum.x_max = 5;
  tum.title = "camera-to-texture: cumulative camera centre error";

  BenchmarkSpec& hp = specs[1];
  hp.benchmark = Benchmark::kHpatches;
  hp.detect_key = "H_error_ransac@1px";
  for (const char* k : {"H_error_ransac@1px", "H_error_ransac@3px", "H_error_ransac@5px"}) {
    hp.columns.push_back({k, {k}});
  }
  hp.columns.push_back({"H_error_ransac_mAA", {"H_error_ransac_mAA", "mH_error_ransac"}});
  for (const char* k : {"H_error_dlt@1px", "H_error_dlt@3px", "H_error_dlt@5px", "mprec@1px",
                        "mprec@3px", "mnum_matches", "time_per_pair_s"}) {
    hp.columns.push_back({k, {k}});
  }
  hp.error_key = "H_error_ransac";
  hp.error_per_ransac_threshold = true;
  hp.error_label = "homography corner error (RANSAC) [px]";
  hp.unit = "px";
  hp.auc_thresholds = {1, 3, 5};
  hp.x_max = 5;
  hp.title = "HPatches: cumulative homography corner error";

  BenchmarkSpec& md = specs[2];
  md.benchmark = Benchmark::kMegadepth1500;
  md.detect_key = "rel_pose_error@5deg";
  for (const char* k : {"rel_pose_error@5deg", "rel_pose_error@10deg", "rel_pose_error@20deg"}) {
    md.columns.push_back({k, {k}});
  }
  md.columns.push_back({"mAA", {"rel_pose_mAA", "rel_pose_error_mAA", "mAA"}});
  md.columns.push_back({"mepi_prec@1e-4", {"mepi_prec@1e-4", "mepi_prec@0.0001"}});
  md.columns.push_back({"mepi_prec@5e-4", {"mepi_prec@5e-4", "mepi_prec@0.0005"}});
  md.columns.push_back({"mepi_prec@1e-3", {"mepi_prec@1e-3", "mepi_prec@0.001"}});
  md.columns.push_back({"mnum_matches", {"mnum_matches"}});
  md.columns.push_back({"time_per_pair_s", {"time_per_pair_s"}});
  md.error_key = "rel_pose_error";
  md.error_per_ransac_threshold = true;
  md.error_label = "relative pose error max(e_R, e_t) [deg]";
  md.unit = "deg";
  md.auc_thresholds = {5, 10, 20};
  md.x_max = 20;
  md.title = "MegaDepth-1500: cumulative relative pose error";
  return specs;
}

const std::vector<BenchmarkSpec>& Specs() {
  static const std::vector<BenchmarkSpec> kSpecs = MakeSpecs();
  return kSpecs;
}

const json* FindColumnValue(const json& summary, const BenchmarkSpec::Column& column,
                            std::string* found_key = nullptr) {
  for (const std::string& key : column.keys) {
    if (summary.contains(key)) {
      if (found_key) *found_key = key;
      return &summary[key];
    }
  }
  return nullptr;
}

// Precisions, accuracies, AUCs and success rates lie in [0, 1]; counts,
// times and mean errors are only >= 0.
void CheckColumnValue(const json& v, const std::string& key, const std::string& file) {
  if (v.is_null()) return;  // no value (no pair succeeded)
  if (!v.is_number()) {
    ThrowError(file + ": field '" + key + "': expected a number (or null), got " + v.dump());
  }
  const double x = v.get<double>();
  const bool unbounded = key == "time_per_pair_s" || key == "mnum_matches" ||
                         (key[0] == 'm' && key.find("_error") != std::string::npos);
  if (!std::isfinite(x) || x < 0 || (!unbounded && x > 1)) {
    ThrowError(file + ": field '" + key + "': " + v.dump() + " is out of range (expected " +
               (unbounded ? "a number >= 0" : "a fraction in [0, 1]") + ")");
  }
}

std::string FormatFixed(double v, int decimals) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string MarkdownField(const std::string& s) {
  std::string out;
  for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}

std::string StripTrailingSlashes(std::string s) {
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

bool SameThreshold(double a, double b) {
  return std::fabs(a - b) <= 1e-9 * std::max(1.0, std::fabs(a));
}

bool ParseNumber(const std::string& s, double* v) { return ParseFiniteDouble(s, v); }

// A stored error: a number, or null / "inf" for a failure.
bool ErrorValue(const json& j, double* v) {
  if (j.is_number()) {
    *v = j.get<double>();
    if (std::isnan(*v)) *v = kInf;
    return true;
  }
  if (j.is_null()) {
    *v = kInf;
    return true;
  }
  if (j.is_string()) {
    const std::string s = j.get<std::string>();
    if (s == "inf" || s == "Infinity" || s == "nan" || s == "NaN") {
      *v = kInf;
      return true;
    }
  }
  return false;
}

double ThresholdOf(const json& j) {
  for (const char* k : {"ransac_th", "th", "threshold"}) {
    if (j.is_object() && j.contains(k) && j[k].is_number()) return j[k].get<double>();
  }
  return std::nan("");
}

// Finds `key` for RANSAC threshold `th` in a pair record. The runners store
// per-threshold results either flat (the record is for one threshold), as
// sub-objects keyed by the threshold ({"1.5": {...}} directly or one level
// down, e.g. {"ransac": {"1.5": {...}}}), or as a list of objects carrying
// "ransac_th" ({"sweep": [{"ransac_th": 1.5, ...}]}).
bool LookupAtThreshold(const json& record, const std::string& key, double th, double* value) {
  if (record.contains(key)) return ErrorValue(record[key], value);
  auto in_keyed = [&](const json& obj) -> bool {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      double t;
      if (it.value().is_object() && ParseNumber(it.key(), &t) && SameThreshold(t, th) &&
          it.value().contains(key)) {
        return ErrorValue(it.value()[key], value);
      }
    }
    return false;
  };
  auto in_list = [&](const json& arr) -> bool {
    for (const json& e : arr) {
      if (e.is_object() && SameThreshold(ThresholdOf(e), th) && e.contains(key)) {
        return ErrorValue(e[key], value);
      }
    }
    return false;
  };
  if (in_keyed(record)) return true;
  for (auto it = record.begin(); it != record.end(); ++it) {
    if (it.value().is_object() && in_keyed(it.value())) return true;
    if (it.value().is_array() && in_list(it.value())) return true;
  }
  return false;
}

}  // namespace

const BenchmarkSpec& GetBenchmarkSpec(Benchmark benchmark) {
  for (const BenchmarkSpec& s : Specs()) {
    if (s.benchmark == benchmark) return s;
  }
  ThrowError("no spec for benchmark " + BenchmarkName(benchmark));
}

Benchmark DetectBenchmark(const json& summary, const std::string& file) {
  if (!summary.is_object()) ThrowError(file + ": expected a JSON object");
  if (summary.contains("benchmark")) {
    const json& field = summary["benchmark"];
    std::string known;
    for (const BenchmarkSpec& s : Specs()) {
      if (field.is_string() && BenchmarkName(s.benchmark) == field.get<std::string>()) {
        return s.benchmark;
      }
      known += (known.empty() ? "" : ", ") + BenchmarkName(s.benchmark);
    }
    if (field == "tum_facade" || field == "tum-facade") return Benchmark::kTum;
    if (field == "megadepth" || field == "megadepth-1500") return Benchmark::kMegadepth1500;
    // Never guessed from the other keys: an unknown benchmark's numbers are
    // not comparable with any of these.
    ThrowError(file + ": field 'benchmark': unknown benchmark " + field.dump() + " (expected " +
               known + ")");
  }
  std::vector<Benchmark> found;
  for (const BenchmarkSpec& s : Specs()) {
    if (summary.contains(s.detect_key)) found.push_back(s.benchmark);
  }
  if (found.size() == 1) return found[0];
  std::string keys;
  for (const BenchmarkSpec& s : Specs()) {
    keys += (keys.empty() ? "" : ", ") + s.detect_key + " (" + BenchmarkName(s.benchmark) + ")";
  }
  if (found.empty()) {
    ThrowError(file + ": not a citymatch benchmark summary: expected one of the keys " + keys);
  }
  ThrowError(file + ": ambiguous benchmark summary: it has more than one of the keys " + keys);
}

std::vector<RunSummary> ReadRunSummaries(const std::vector<std::string>& dirs) {
  if (dirs.empty()) ThrowError("compare: no result directories given");
  std::vector<RunSummary> runs;
  for (const std::string& dir : dirs) {
    RunSummary run;
    run.dir = StripTrailingSlashes(dir);
    run.file = JoinPath(run.dir, "summary.json");
    if (!FileExists(run.file)) {
      ThrowError(run.file + ": missing (is " + dir + " a result directory of citymatch eval?)");
    }
    try {
      run.summary = json::parse(ReadFile(run.file));
    } catch (const json::exception& e) {  // syntax, or a number out of double range (1e999)
      ThrowError(run.file + ": malformed JSON: " + e.what());
    }
    run.benchmark = DetectBenchmark(run.summary, run.file);
    for (const BenchmarkSpec::Column& c : GetBenchmarkSpec(run.benchmark).columns) {
      std::string key;
      if (const json* v = FindColumnValue(run.summary, c, &key))
        CheckColumnValue(*v, key, run.file);
    }
    const std::string pairs_file = JoinPath(run.dir, "pairs.jsonl");
    if (FileExists(pairs_file)) {
      CheckPairsChecksum(run.summary, ReadFile(pairs_file), run.file, pairs_file);
    }
    if (!runs.empty() && run.benchmark != runs[0].benchmark) {
      ThrowError("compare: the result directories mix benchmarks: " + runs[0].file + " is " +
                 BenchmarkName(runs[0].benchmark) + ", " + run.file + " is " +
                 BenchmarkName(run.benchmark));
    }
    run.label = run.summary.contains("method") && run.summary["method"].is_string()
                    ? run.summary["method"].get<std::string>()
                    : BaseName(run.dir);
    runs.push_back(std::move(run));
  }
  // The same method twice (other thresholds, resize...): name the folders.
  std::map<std::string, int> count;
  for (const RunSummary& r : runs) ++count[r.label];
  for (RunSummary& r : runs) {
    if (count[r.label] > 1) r.label += " (" + BaseName(r.dir) + ")";
  }
  return runs;
}

std::string FormatCompareTable(const std::vector<RunSummary>& runs, const std::string& format) {
  if (format != "md" && format != "csv") {
    ThrowError("compare: --format must be 'md' or 'csv', got '" + format + "'");
  }
  if (runs.empty()) return "";
  const BenchmarkSpec& spec = GetBenchmarkSpec(runs[0].benchmark);
  const bool md = format == "md";
  // Columns no run has (a key a runner does not write) would only be noise.
  std::vector<const BenchmarkSpec::Column*> columns;
  for (const BenchmarkSpec::Column& c : spec.columns) {
    for (const RunSummary& r : runs) {
      if (FindColumnValue(r.summary, c)) {
        columns.push_back(&c);
        break;
      }
    }
  }
  std::vector<std::string> header = {"method"};
  for (const auto* c : columns) header.push_back(c->header);
  std::vector<std::vector<std::string>> rows;
  for (const RunSummary& r : runs) {
    std::vector<std::string> row = {r.label};
    for (const auto* c : columns) {
      const json* v = FindColumnValue(r.summary, *c);
      if (!v || v->is_null()) {
        row.push_back(md ? "-" : "");
      } else if (v->is_number()) {
        // md: 4 decimals as the papers print; csv: the stored value exactly
        // (the JSON text is the shortest round-trip form).
        row.push_back(md ? FormatFixed(v->get<double>(), 4) : v->dump());
      } else if (v->is_string()) {
        row.push_back(v->get<std::string>());
      } else {
        row.push_back(v->dump());
      }
    }
    rows.push_back(std::move(row));
  }
  std::string out;
  if (md) {
    auto line = [](const std::vector<std::string>& cells) {
      std::string s = "|";
      for (const std::string& c : cells) s += " " + MarkdownField(c) + " |";
      return s + "\n";
    };
    out += line(header);
    out += "|---|";
    for (size_t i = 0; i < columns.size(); ++i) out += "---:|";
    out += "\n";
    for (const auto& row : rows) out += line(row);
  } else {
    auto line = [](const std::vector<std::string>& cells) {
      std::string s;
      for (size_t i = 0; i < cells.size(); ++i) s += (i ? "," : "") + CsvField(cells[i]);
      return s + "\n";
    };
    out += line(header);
    for (const auto& row : rows) out += line(row);
  }
  return out;
}

std::string CompareTable(const std::vector<std::string>& dirs, const std::string& format) {
  if (format != "md" && format != "csv") {
    ThrowError("compare: --format must be 'md' or 'csv', got '" + format + "'");
  }
  return FormatCompareTable(ReadRunSummaries(dirs), format);
}

std::vector<double> PrimaryErrors(const json& summary, const std::vector<json>& pairs,
                                  Benchmark benchmark, const std::string& file) {
  const BenchmarkSpec& spec = GetBenchmarkSpec(benchmark);
  double th = std::nan("");
  if (spec.error_per_ransac_threshold) {
    for (const char* k : {"ransac_th", "best_ransac_th"}) {
      if (summary.contains(k) && summary[k].is_number() && summary[k].get<double>() > 0) {
        th = summary[k].get<double>();
        break;
      }
    }
  }
  std::vector<double> errors;
  errors.reserve(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    const json& p = pairs[i];
    double e = kInf;
    bool ok = false;
    if (p.is_object()) {
      ok = spec.error_per_ransac_threshold && !std::isnan(th)
               ? LookupAtThreshold(p, spec.error_key, th, &e)
               : (p.contains(spec.error_key) && ErrorValue(p[spec.error_key], &e));
    }
    if (!ok) {
      std::string what = "record " + std::to_string(i + 1) + ": no " + spec.error_key;
      if (!std::isnan(th)) {
        char buf[48];
        std::snprintf(buf, sizeof(buf), "%g", th);
        what += std::string(" for ransac_th ") + buf;
      }
      ThrowError(file + ": " + what + " (number, or null for a failure)");
    }
    errors.push_back(e);
  }
  return errors;
}

std::vector<json> ReadPairRecords(const std::string& dir) {
  const std::string file = JoinPath(StripTrailingSlashes(dir), "pairs.jsonl");
  if (!FileExists(file)) ThrowError(file + ": missing");
  const std::vector<std::string> lines = SplitLines(ReadFile(file));
  std::vector<json> records;
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].find_first_not_of(" \t") == std::string::npos) continue;
    try {
      records.push_back(json::parse(lines[i]));
    } catch (const json::exception& e) {
      ThrowInputError(file, static_cast<int>(i + 1), std::string("malformed JSON: ") + e.what());
    }
    if (!records.back().is_object()) {
      ThrowInputError(file, static_cast<int>(i + 1), "expected a JSON object");
    }
  }
  return records;
}

}  // namespace citymatch
