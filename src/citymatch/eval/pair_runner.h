#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/matching/method.h"

namespace citymatch {

struct PairRunnerOptions {
  std::string label;    // progress label, e.g. "eval hpatches sift+flann"
  std::string out_dir;  // empty: nothing stored, no resume
  // Identifies everything that determines a record (benchmark, method and
  // its options, estimator, thresholds, dataset file list). Stored records
  // of another configuration are never reused.
  std::string config;
  // The key of pair i's inputs: the content hashes of every file its record
  // is computed from (null: none). A stored record is reused only while its
  // key is unchanged, so an edited image or ground-truth file is recomputed.
  std::function<std::string(int)> input_key;
  // The pairs to evaluate (null: all); the others' records stay null (a
  // shard of the run).
  std::function<bool(int)> include;
  int jobs = 0;            // <= 0: number of cores
  bool overwrite = false;  // recompute even when stored records exist
  bool progress = true;
};

// What one RunPairs call did.
struct PairRunStats {
  int evaluated = 0;    // pairs evaluated by this call
  int resumed = 0;      // stored records reused
  int jobs = 0;         // worker threads used
  double wall_s = 0.0;  // wall time of the evaluation loop
};

// Evaluates pairs 0..n-1 with `evaluate` (called concurrently from `jobs`
// worker threads; it must be thread-safe) and returns the records in index
// order, so results do not depend on the number of jobs. With out_dir set,
// every record is written atomically to OUT/records/<config-hash>/<i>.json as
// it completes, and a rerun with the same configuration reuses the stored
// records whose input_key is unchanged (resume after Ctrl-C or kill -9). A
// stored record that fails to parse is recomputed, never trusted. The first error thrown by
// `evaluate` stops the run and is rethrown (records already written are kept).
std::vector<nlohmann::json> RunPairs(int n, const std::function<nlohmann::json(int)>& evaluate,
                                     const PairRunnerOptions& options,
                                     PairRunStats* stats = nullptr);

// One pair's matches as a match picture shows them (the apps layer draws).
struct PairPicture {
  std::string image0, image1;  // full paths
  cv::Mat rgb0, rgb1;          // when set, drawn instead of the files (a render, say)
  PairMatches matches;
  std::vector<bool> inlier;  // per match
  std::string title;
  std::string metric;
};

}  // namespace citymatch
