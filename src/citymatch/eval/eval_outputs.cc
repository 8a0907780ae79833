#include "citymatch/eval/eval_outputs.h"

#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/log.h"
#include "citymatch/core/staged_dir.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<std::string> SplitBars(const std::string& s) {
  std::vector<std::string> parts(1);
  for (char c : s) {
    if (c == '|') {
      parts.emplace_back();
    } else {
      parts.back().push_back(c);
    }
  }
  return parts;
}

std::string Quoted(const json& v) {
  return v.is_string() ? "'" + v.get<std::string>() + "'" : v.dump();
}

// "method: 'orb+nn' here, 'sift+flann' there" for the first field (and the
// first '|' part of it) that differs.
std::string FirstDifference(const json& here, const json& there) {
  for (const char* key : {"benchmark", "method", "method_config", "protocol"}) {
    const json a = here.value(key, json()), b = there.value(key, json());
    if (a == b) continue;
    if (a.is_string() && b.is_string()) {
      const std::vector<std::string> pa = SplitBars(a), pb = SplitBars(b);
      for (size_t i = 0; i < std::max(pa.size(), pb.size()); ++i) {
        const std::string x = i < pa.size() ? pa[i] : "", y = i < pb.size() ? pb[i] : "";
        if (x != y) {
          return std::string(key) + ": '" + x + "' in this run, '" + y + "' in the folder";
        }
      }
    }
    return std::string(key) + ": " + Quoted(a) + " in this run, " + Quoted(b) + " in the folder";
  }
  return "the configuration";
}

std::string Refusal(const std::string& out_dir, const std::string& what,
                    const std::string& difference) {
  return out_dir + ": holds " + what + " of another configuration (" + difference +
         "); choose another --out, or pass --overwrite to replace them";
}

}  // namespace

json RunConfigJson(const std::string& benchmark, const std::string& method,
                   const std::string& method_config, const std::string& protocol) {
  return {{"benchmark", benchmark},
          {"method", method},
          {"method_config", method_config},
          {"protocol", protocol}};
}

std::string RunConfigKey(const json& run_config) {
  return HashHex(run_config.value("benchmark", "") + "|" + run_config.value("method_config", "") +
                 "|" + run_config.value("protocol", ""));
}

// The refusal message when `out_dir` holds another configuration's result
// or records; empty when it holds none.
static std::string OtherConfiguration(const std::string& out_dir, const json& run_config) {
  std::error_code ec;
  const std::string summary_file = JoinPath(out_dir, "summary.json");
  if (FileExists(summary_file)) {
    json stored;
    try {
      stored = json::parse(ReadFile(summary_file));
    } catch (const json::exception& e) {
      return summary_file + ": unreadable summary (" + e.what() +
             "); pass --overwrite to replace it";
    }
    if (!stored.is_object()) return summary_file + ": not a summary object; pass --overwrite";
    if (stored.contains("run_config")) {
      if (stored["run_config"] != run_config) {
        return Refusal(out_dir, "results", FirstDifference(run_config, stored["run_config"]));
      }
    } else {
      // A summary of an earlier version: its method and benchmark must agree.
      for (const char* key : {"benchmark", "method"}) {
        if (stored.value(key, json()) != run_config[key]) {
          return Refusal(out_dir, "results",
                         std::string(key) + ": " + Quoted(run_config[key]) + " in this run, " +
                             Quoted(stored.value(key, json())) + " in the folder");
        }
      }
    }
  }
  const std::string records = JoinPath(out_dir, "records");
  const std::string key = RunConfigKey(run_config);
  for (const fs::directory_entry& e : fs::directory_iterator(records, ec)) {
    if (!e.is_directory() || e.path().filename() == key) continue;
    // config.txt holds the key string "benchmark|method_config|protocol".
    std::string other;
    try {
      other = ReadFile((e.path() / "config.txt").string());
    } catch (const Error&) {
    }
    std::string mine = run_config.value("benchmark", "") + "|" +
                       run_config.value("method_config", "") + "|" +
                       run_config.value("protocol", "");
    std::string difference = "records/" + e.path().filename().string();
    if (!other.empty()) {
      if (other.back() == '\n') other.pop_back();
      const std::vector<std::string> a = SplitBars(mine), b = SplitBars(other);
      for (size_t i = 0; i < std::max(a.size(), b.size()); ++i) {
        const std::string x = i < a.size() ? a[i] : "", y = i < b.size() ? b[i] : "";
        if (x != y) {
          difference = "'" + x + "' in this run, '" + y + "' in " + difference;
          break;
        }
      }
    }
    return Refusal(out_dir, "records", difference);
  }
  return "";
}

bool CheckOutputDir(const std::string& out_dir, const json& run_config, bool overwrite) {
  std::error_code ec;
  if (fs::exists(out_dir, ec) && !fs::is_directory(out_dir, ec)) {
    ThrowError(out_dir + ": --out exists and is not a folder");
  }
  const std::string other = OtherConfiguration(out_dir, run_config);
  if (other.empty()) return false;
  if (!overwrite) ThrowError(other);
  LogInfo(out_dir + ": --overwrite: replacing the results of another configuration");
  return true;
}

std::string PairsChecksum(const std::string& pairs_jsonl) { return HashHex(pairs_jsonl); }

void CheckPairsChecksum(const json& summary, const std::string& pairs_jsonl,
                        const std::string& summary_file, const std::string& pairs_file) {
  const auto it = summary.find("pairs_checksum");
  if (it == summary.end()) return;  // a summary of an earlier version
  if (!it->is_string() || it->get<std::string>() != PairsChecksum(pairs_jsonl)) {
    ThrowError(pairs_file + ": does not match " + summary_file +
               " (its pairs_checksum differs: an interrupted or edited result); rerun the eval");
  }
}

void CommitEvalOutputs(const std::string& out_dir, json* summary, const std::vector<json>& pairs,
                       const std::function<void(const std::string& dir)>& extra,
                       bool replaces_other) {
  StagedDir staged(out_dir);
  std::string lines;
  for (const json& p : pairs) lines += p.dump() + "\n";
  WriteFileAtomic(JoinPath(staged.path(), "pairs.jsonl"), lines);
  (*summary)["pairs_checksum"] = PairsChecksum(lines);
  if (extra) extra(staged.path());
  // An empty folder in the staging area replaces the other result's
  // pictures; its plot goes after the commit unless this result has one.
  if (replaces_other) CreateDirectories(JoinPath(staged.path(), "viz"));
  const bool stale_plot = replaces_other && !FileExists(JoinPath(staged.path(), "error_curve.png"));
  WriteFileAtomic(JoinPath(staged.path(), "summary.json"), summary->dump(2) + "\n");
  staged.Commit({"summary.json"});
  std::error_code ec;
  if (stale_plot) fs::remove(JoinPath(out_dir, "error_curve.png"), ec);

  // The folder now holds this configuration's result; records of another
  // one (left by an --overwrite run) would only mislead a later resume.
  const std::string key =
      summary->contains("run_config") ? RunConfigKey((*summary)["run_config"]) : "";
  for (const fs::directory_entry& e : fs::directory_iterator(JoinPath(out_dir, "records"), ec)) {
    if (key.empty() || !e.is_directory() || e.path().filename() == key) continue;
    fs::remove_all(e.path(), ec);
    if (ec) LogWarning(e.path().string() + ": cannot remove records of another configuration");
  }
}

}  // namespace citymatch
