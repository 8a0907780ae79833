#pragma once

// One runner for every benchmark: a Protocol says how to read the pairs,
// evaluate one pair, summarise and picture a pair; RunEval owns everything
// else (the method and its cache, parallel evaluation with stored records
// and resume, the common summary fields, atomic output, match pictures).

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/cache/feature_cache.h"
#include "citymatch/core/benchmark.h"
#include "citymatch/eval/pair_runner.h"
#include "citymatch/matching/method.h"
#include "citymatch/matching/rng_stream.h"

namespace citymatch {

// What every eval takes, whatever the benchmark.
struct EvalOptions {
  std::string data_dir;
  std::string method;
  MethodSettings method_settings;  // --set KEY=VALUE
  int resize = -1;         // px; -1: the method's reference on the benchmark; 0: original size
  int max_keypoints = -1;  // -1: the protocol's budget (HPatches 1024, else 2048)
  // OpenCV's resize instead of kornia's exact one (MethodOptions::fast_resize).
  bool fast_resize = false;
  int max_pairs = 0;       // evaluate only the first N pairs (0: all)
  std::string out_dir;     // empty: write nothing, no resume
  // Pairs in parallel and LibTorch/OpenCV threads per pair; 0: chosen so
  // that jobs x threads = the cores (ResolveRunThreads in run_timing.h).
  int jobs = 0;
  int threads = 0;
  int cores = 0;  // the cores this run may use; 0: all of the machine's
  // Recompute every pair and every cached value, and replace results of
  // another configuration in out_dir.
  bool overwrite = false;
  // The feature/match cache lives in the output folder
  // (OUT/records/<config>/cache), so a resumed run reuses exactly what this
  // output computed. `cache_dir` names a shared cache instead (opt-in: its
  // entries from other runs count as not measured here); `no_cache` keeps
  // features in memory only. Without out_dir: cache_dir or memory.
  std::string cache_dir;
  bool no_cache = false;
  // Shard `shard_index` of `shard_count` (--shard K/N): evaluates the pairs
  // i with i % N == K only, keeps their records in out_dir and writes
  // OUT/shard.json instead of a summary; `citymatch merge` joins the shards
  // into the result one process would have written. `command` (the eval's
  // arguments, without --out and --shard) is stored for the merge.
  int shard_index = 0;
  int shard_count = 1;
  std::vector<std::string> command;
  bool progress = true;
  int viz_pairs = 0;  // match pictures of the first N pairs (EvalResult::pictures)
  // Writes what else belongs to the result (plots, match pictures) into the
  // folder it is given; committed together with summary.json and pairs.jsonl.
  std::function<void(const struct EvalResult& result, const std::string& dir)> write_extra;
};

// What a protocol's EvaluatePair / Picture use to match a pair: the run's
// method through the run's cache. Thread-safe.
class MatchContext {
 public:
  MatchContext(const Method& method, FeatureCache& cache, PairRngStream* rng_stream = nullptr)
      : method_(method), cache_(cache), rng_stream_(rng_stream) {}
  const Method& method() const { return method_; }
  PairMatches Match(const std::string& path0, const std::string& path1,
                    const PairGroundTruth* gt = nullptr) const {
    return MatchImagePair(method_, cache_, path0, path1, gt);
  }
  // Pair `index` of the run: matchers that draw from OpenCV's random state
  // start from the state the reference process has before that pair
  // (rng_stream.h), when the run has a stream.
  PairMatches Match(int index, const std::string& path0, const std::string& path1,
                    const PairGroundTruth* gt = nullptr) const {
    if (!rng_stream_) return Match(path0, path1, gt);
    const uint64_t state = rng_stream_->StateBefore(index);
    return MatchImagePair(method_, cache_, path0, path1, gt, &state);
  }

 private:
  const Method& method_;
  FeatureCache& cache_;
  PairRngStream* rng_stream_;
};

struct ProtocolSummary {
  nlohmann::json summary;             // the protocol's metrics and settings
  std::vector<nlohmann::json> pairs;  // the lines of pairs.jsonl
};

class Protocol {
 public:
  virtual ~Protocol() = default;
  virtual Benchmark benchmark() const = 0;
  virtual int NumPairs() const = 0;
  // Everything besides the method that determines a record (estimator,
  // thresholds, the pair list and its ground truth).
  virtual std::string RecordConfig() const = 0;
  // What pair `index` is (its names and ground-truth values as parsed) and
  // the files its record is computed from (images, texture coordinates,
  // ground-truth files): with their content hashes they key the stored
  // record, so a changed input is recomputed on resume.
  virtual std::string PairKey(int index) const = 0;
  virtual std::vector<std::string> PairInputFiles(int index) const = 0;
  // The two image files pair `index` matches (false: the protocol has none to
  // give, and matchers that draw from OpenCV's random state start each pair
  // from a fresh one).
  virtual bool PairImages(int /*index*/, std::string* /*path0*/, std::string* /*path1*/) const {
    return false;
  }
  // Error when the protocol cannot evaluate the method (default: methods
  // that need facade ground truth).
  virtual void CheckMethod(const Method& method) const;
  // The record of pair `index`; called concurrently from worker threads.
  virtual nlohmann::json EvaluatePair(int index, const MatchContext& matcher) const = 0;
  virtual ProtocolSummary Summarize(const std::vector<nlohmann::json>& records) const = 0;
  // The match picture of pair `index` from its record and the summary (the
  // threshold reported).
  virtual PairPicture Picture(int index, const nlohmann::json& record,
                              const nlohmann::json& summary, const MatchContext& matcher) const = 0;
};

struct EvalResult {
  nlohmann::json summary;             // summary.json
  std::vector<nlohmann::json> pairs;  // pairs.jsonl, in pair order
  std::vector<PairPicture> pictures;  // the first viz_pairs pairs, also after a resume
};

// The matched keypoints of `pm` in the resized images' pixels (the frame
// glue-factory evaluates in), in the order of `order` (indices into
// pm.matches; null: match order). Error for a match index out of range.
void ResizedMatchPoints(const PairMatches& pm, const std::vector<size_t>* order,
                        std::vector<Eigen::Vector2d>* pts0, std::vector<Eigen::Vector2d>* pts1);

// The MethodOptions a run uses: the protocol's (ProtocolMethodOptions) with
// the overrides of `options`.
MethodOptions EvalMethodOptions(const EvalOptions& options, Benchmark benchmark);

// Runs `protocol` with `options`. With out_dir set: refuses a folder that
// holds another configuration's results (unless overwrite), resumes from the
// stored records whose inputs are unchanged, and commits OUT/pairs.jsonl,
// what write_extra writes and OUT/summary.json together (eval_outputs.h).
EvalResult RunEval(const Protocol& protocol, const EvalOptions& options);

// OUT/shard.json of a shard: {"shard": K, "shards": N, "num_pairs",
// "pairs_in_shard", "run_config", "config", "command"}.
constexpr const char* kShardManifest = "shard.json";

// Checks what every eval shares (Error naming the option).
void CheckEvalOptions(const EvalOptions& options);

}  // namespace citymatch
