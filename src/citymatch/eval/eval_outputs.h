#pragma once

// What an eval leaves in its --out folder: one configuration per folder
// (refused otherwise, unless --overwrite), and the files of one result
// committed together (summary.json last, carrying the checksum of
// pairs.jsonl).

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace citymatch {

// Everything a run's records depend on besides the pair inputs, as stored in
// summary.json ("run_config"): benchmark, method, method_config, protocol.
nlohmann::json RunConfigJson(const std::string& benchmark, const std::string& method,
                             const std::string& method_config, const std::string& protocol);

// The records folder's key of a run configuration (records/<key>/).
std::string RunConfigKey(const nlohmann::json& run_config);

// Error, naming `out_dir` and the first setting that differs, when the folder
// holds a summary or records of another configuration, unless `overwrite`
// (then true: the commit replaces that configuration's outputs).
bool CheckOutputDir(const std::string& out_dir, const nlohmann::json& run_config, bool overwrite);

// The checksum summary.json carries of its pairs.jsonl.
std::string PairsChecksum(const std::string& pairs_jsonl);

// Error naming the files when `summary` carries a pairs checksum that does
// not match `pairs_jsonl` (a commit that was interrupted, or an edited file).
void CheckPairsChecksum(const nlohmann::json& summary, const std::string& pairs_jsonl,
                        const std::string& summary_file, const std::string& pairs_file);

// Writes pairs.jsonl, whatever `extra` writes into the folder it is given
// (plots, match pictures) and summary.json (with "pairs_checksum" set) into a
// staging folder of `out_dir`, then moves them into place, summary last.
// When anything fails the earlier outputs stay as they were. Afterwards the
// records of other configurations (kept only by an --overwrite run) go, and
// with `replaces_other` (CheckOutputDir's answer) also the plot and pictures
// this result did not write.
void CommitEvalOutputs(const std::string& out_dir, nlohmann::json* summary,
                       const std::vector<nlohmann::json>& pairs,
                       const std::function<void(const std::string& dir)>& extra,
                       bool replaces_other = false);

}  // namespace citymatch
