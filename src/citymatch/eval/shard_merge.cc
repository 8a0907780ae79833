#include "citymatch/eval/shard_merge.h"

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/eval/benchmark_runner.h"
#include "citymatch/eval/eval_outputs.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Shard {
  std::string dir;
  json manifest;
  int index = 0, count = 0, num_pairs = 0;
};

Shard ReadShard(const std::string& dir) {
  Shard s;
  s.dir = dir;
  const std::string path = JoinPath(dir, kShardManifest);
  if (!FileExists(path)) {
    ThrowError(dir + ": not a shard (no " + std::string(kShardManifest) +
               "; was it run with --shard K/N and finished?)");
  }
  try {
    s.manifest = json::parse(ReadFile(path));
    s.index = s.manifest.at("shard").get<int>();
    s.count = s.manifest.at("shards").get<int>();
    s.num_pairs = s.manifest.at("num_pairs").get<int>();
    s.manifest.at("run_config").get<json>();
    s.manifest.at("config").get<std::string>();
    s.manifest.at("command").get<std::vector<std::string>>();
  } catch (const json::exception& e) {
    ThrowError(path + ": malformed shard manifest: " + e.what());
  }
  if (s.count < 1 || s.index < 0 || s.index >= s.count || s.num_pairs < 0) {
    ThrowError(path + ": shard " + std::to_string(s.index) + "/" + std::to_string(s.count) +
               " of " + std::to_string(s.num_pairs) + " pairs is not a shard");
  }
  return s;
}

// Whether `path` holds a record of `config`.
bool HasRecord(const std::string& path, const std::string& config) {
  if (!FileExists(path)) return false;
  try {
    const json j = json::parse(ReadFile(path));
    return j.is_object() && j.contains("record") && j.value("_config", "") == config;
  } catch (const json::exception&) {
    return false;
  }
}

std::string ListPairs(const std::vector<int>& pairs) {
  std::string s;
  for (size_t i = 0; i < pairs.size() && i < 20; ++i)
    s += (i ? ", " : "") + std::to_string(pairs[i]);
  if (pairs.size() > 20) s += " and " + std::to_string(pairs.size() - 20) + " more";
  return s;
}

}  // namespace

void ParseShard(const std::string& text, int* index, int* count) {
  const size_t slash = text.find('/');
  auto parse = [&](const std::string& t, int* out) {
    if (t.empty() || t.size() > 9 || t.find_first_not_of("0123456789") != std::string::npos) {
      return false;
    }
    *out = std::stoi(t);
    return true;
  };
  if (slash == std::string::npos || !parse(text.substr(0, slash), index) ||
      !parse(text.substr(slash + 1), count) || *count < 1 || *index >= *count) {
    ThrowError("--shard: expected K/N with 0 <= K < N (e.g. 0/4), got '" + text + "'");
  }
}

std::vector<std::string> WithoutOutAndShard(const std::vector<std::string>& args) {
  std::vector<std::string> out;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--out" || a == "--shard") {
      ++i;  // and its value
      continue;
    }
    if (a.rfind("--out=", 0) == 0 || a.rfind("--shard=", 0) == 0) continue;
    out.push_back(a);
  }
  return out;
}

std::vector<std::string> PrepareShardMerge(const std::string& out_dir,
                                           const std::vector<std::string>& shard_dirs) {
  if (shard_dirs.empty()) ThrowError("merge: no shard folders given");
  std::vector<Shard> shards;
  for (const std::string& d : shard_dirs) shards.push_back(ReadShard(d));
  const Shard& first = shards.front();
  for (const Shard& s : shards) {
    for (const char* key : {"shards", "num_pairs", "run_config", "config", "command"}) {
      if (s.manifest[key] != first.manifest[key]) {
        ThrowError("merge: " + s.dir + " and " + first.dir + " are shards of different runs (" +
                   key + ": " + s.manifest[key].dump() + " vs " + first.manifest[key].dump() + ")");
      }
    }
  }
  std::map<int, const Shard*> by_index;
  for (const Shard& s : shards) {
    if (!by_index.emplace(s.index, &s).second) {
      ThrowError("merge: shard " + std::to_string(s.index) + "/" + std::to_string(s.count) +
                 " given twice (" + by_index[s.index]->dir + ", " + s.dir + ")");
    }
  }
  std::string missing;
  for (int k = 0; k < first.count; ++k) {
    if (!by_index.count(k)) {
      missing +=
          "\n  shard " + std::to_string(k) + "/" + std::to_string(first.count) + ": not given";
    }
  }
  const std::string config = first.manifest["config"];
  const std::string key = HashHex(config);
  for (const auto& [k, s] : by_index) {
    const std::string records = JoinPath(JoinPath(s->dir, "records"), key);
    std::vector<int> lacking;
    for (int i = k; i < first.num_pairs; i += first.count) {
      if (!HasRecord(JoinPath(records, std::to_string(i) + ".json"), config)) lacking.push_back(i);
    }
    if (!lacking.empty()) {
      missing += "\n  shard " + std::to_string(k) + "/" + std::to_string(first.count) + " (" +
                 s->dir + "): " + std::to_string(lacking.size()) +
                 " of its pairs missing: " + ListPairs(lacking) + " (rerun it: it resumes)";
    }
  }
  if (!missing.empty()) {
    ThrowError("merge: the shards do not hold every pair of the " +
               std::to_string(first.num_pairs) + ":" + missing);
  }
  // The records go where the eval resumes from.
  const std::string target = JoinPath(JoinPath(out_dir, "records"), key);
  CreateDirectories(target);
  WriteFileAtomic(JoinPath(target, "config.txt"), config + "\n");
  for (const auto& [k, s] : by_index) {
    const std::string records = JoinPath(JoinPath(s->dir, "records"), key);
    for (int i = k; i < first.num_pairs; i += first.count) {
      const std::string name = std::to_string(i) + ".json";
      WriteFileAtomic(JoinPath(target, name), ReadFile(JoinPath(records, name)));
    }
  }
  return first.manifest["command"].get<std::vector<std::string>>();
}

std::string PackShardFolder(const std::string& dir) {
  nlohmann::json files = nlohmann::json::object();
  const fs::path root(dir);
  if (fs::exists(root / "shard.json"))
    files["shard.json"] = ReadFile((root / "shard.json").string());
  std::error_code ec;
  for (const fs::directory_entry& config : fs::directory_iterator(root / "records", ec)) {
    if (!config.is_directory()) continue;
    for (const fs::directory_entry& e : fs::directory_iterator(config.path())) {
      if (!e.is_regular_file()) continue;
      const std::string ext = e.path().extension().string();
      if (ext != ".json" && e.path().filename() != "config.txt") continue;
      files[fs::relative(e.path(), root).generic_string()] = ReadFile(e.path().string());
    }
  }
  return files.dump();
}

void UnpackShardFolder(const std::string& pack, const std::string& dir) {
  nlohmann::json files;
  try {
    files = nlohmann::json::parse(pack);
  } catch (const nlohmann::json::exception& e) {
    ThrowError("shard pack: malformed records: " + std::string(e.what()));
  }
  if (!files.is_object()) ThrowError("shard pack: malformed records");
  for (auto it = files.begin(); it != files.end(); ++it) {
    const fs::path rel = fs::path(it.key()).lexically_normal();
    if (rel.is_absolute() || rel.empty() || *rel.begin() == "..") {
      ThrowError("shard pack: a file outside its folder: " + it.key());
    }
    if (!it->is_string()) ThrowError("shard pack: a malformed file: " + it.key());
    const fs::path target = fs::path(dir) / rel;
    CreateDirectories(target.parent_path().string());
    WriteFileAtomic(target.string(), it->get<std::string>());
  }
}

}  // namespace citymatch
