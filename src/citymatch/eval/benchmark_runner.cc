#include "citymatch/eval/benchmark_runner.h"

#include <atomic>
#include <filesystem>

#include "citymatch/cache/work_ledger.h"
#include "citymatch/core/build_id.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/machine.h"
#include "citymatch/core/timer.h"
#include "citymatch/eval/eval_outputs.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/eval/record_util.h"
#include "citymatch/eval/run_timing.h"
#include "citymatch/image/image.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/nn/weights.h"

namespace citymatch {
namespace {

// The fields every summary.json has, beside the protocol's.
void AddCommonFields(const EvalOptions& options, const MethodOptions& method_options,
                     Benchmark benchmark, nlohmann::json* summary) {
  nlohmann::json& s = *summary;
  s["method"] = options.method;
  s["benchmark"] = BenchmarkName(benchmark);
  AddWeightsProvenance(options.method, method_options.settings, &s);
  const nlohmann::json unverified =
      UnverifiedWeightsSummary(MethodWeights(options.method, method_options.settings));
  if (!unverified.empty()) s["unverified_weights"] = unverified;
  s["resize"] = method_options.resize;
  s["max_keypoints"] = method_options.max_keypoints;
  if (!method_options.settings.empty()) s["settings"] = method_options.settings;
  s["method_config"] = ResolvedMethodSettings(options.method, method_options);
}

// "name=hash" of every input file, after the pair's own description.
std::string PairInputKey(const Protocol& protocol, int index, FileHashCache* hashes) {
  // The program that computed a record is part of its key: a rebuilt
  // program recomputes instead of reusing.
  std::string key = protocol.PairKey(index) + "\nprogram=" + CurrentCacheKeyParts().ToString();
  for (const std::string& f : protocol.PairInputFiles(index)) key += "\n" + f + "=" + hashes->Of(f);
  return HashHex(key);
}

}  // namespace

void Protocol::CheckMethod(const Method& method) const {
  if (method.needs_ground_truth()) {
    ThrowError("method " + method.name() + " needs facade ground truth that " +
               BenchmarkName(benchmark()) + " does not provide");
  }
}

void ResizedMatchPoints(const PairMatches& pm, const std::vector<size_t>* order,
                        std::vector<Eigen::Vector2d>* pts0, std::vector<Eigen::Vector2d>* pts1) {
  const size_t n = order ? order->size() : pm.matches.size();
  for (size_t j = 0; j < n; ++j) {
    const Match& m = pm.matches[order ? (*order)[j] : j];
    if (m.i0 < 0 || m.i1 < 0 || m.i0 >= static_cast<int>(pm.keypoints0.size()) ||
        m.i1 >= static_cast<int>(pm.keypoints1.size())) {
      ThrowError("a match index is out of range of the keypoints");
    }
    pts0->push_back(ToResizedResolution(pm.keypoints0[m.i0], pm.scale0_x, pm.scale0_y));
    pts1->push_back(ToResizedResolution(pm.keypoints1[m.i1], pm.scale1_x, pm.scale1_y));
  }
}

void CheckEvalOptions(const EvalOptions& options) {
  if (options.method.empty()) ThrowError("eval: no method given");
  if (options.resize < -1) ThrowError("--resize must be >= 0 (0 keeps the size)");
  if (options.max_keypoints < -1 || options.max_keypoints == 0) {
    ThrowError("the keypoint budget must be positive");
  }
  if (options.max_pairs < 0) ThrowError("--max-pairs must be >= 0 (0: all)");
  if (options.viz_pairs < 0) ThrowError("--viz must be >= 0");
  if (options.jobs < 0) ThrowError("--jobs must be >= 1");
  if (options.threads < 0) ThrowError("--threads must be >= 1");
  if (options.shard_count < 1 || options.shard_index < 0 ||
      options.shard_index >= options.shard_count) {
    ThrowError("--shard K/N needs 0 <= K < N, got " + std::to_string(options.shard_index) + "/" +
               std::to_string(options.shard_count));
  }
  if (options.shard_count > 1 && options.out_dir.empty()) {
    ThrowError("--shard needs --out (the shard's records folder)");
  }
  if (options.no_cache && !options.cache_dir.empty()) {
    ThrowError("give --cache-dir or --no-cache, not both");
  }
}

MethodOptions EvalMethodOptions(const EvalOptions& options, Benchmark benchmark) {
  MethodOptions o = ProtocolMethodOptions(options.method, benchmark);
  if (options.resize >= 0) o.resize = options.resize;
  if (options.max_keypoints > 0) o.max_keypoints = options.max_keypoints;
  o.fast_resize = options.fast_resize;
  o.settings = options.method_settings;
  return o;
}

EvalResult RunEval(const Protocol& protocol, const EvalOptions& options) {
  CheckEvalOptions(options);
  const Benchmark benchmark = protocol.benchmark();
  const MethodOptions method_options = EvalMethodOptions(options, benchmark);
  const std::unique_ptr<Method> method = CreateMethod(options.method, method_options);
  protocol.CheckMethod(*method);
  const std::string method_config = MethodConfigString(options.method, method_options);

  const nlohmann::json run_config = RunConfigJson(BenchmarkName(benchmark), options.method,
                                                  method_config, protocol.RecordConfig());
  const bool replaces_other =
      !options.out_dir.empty() && CheckOutputDir(options.out_dir, run_config, options.overwrite);
  const std::string config_key = RunConfigKey(run_config);

  // Images recur across pairs (a texture, a sequence's reference image):
  // their features are extracted once, and kept on disk in the output
  // folder (or a shared cache) across runs.
  FeatureCacheOptions cache_options;
  if (!options.out_dir.empty()) {
    std::error_code ec;
    const std::filesystem::path abs = std::filesystem::absolute(options.out_dir, ec);
    cache_options.producer =
        (ec ? options.out_dir : abs.lexically_normal().string()) + " (" + config_key + ")";
  }
  if (!options.no_cache) {
    cache_options.dir =
        !options.cache_dir.empty() ? options.cache_dir
        : options.out_dir.empty()
            ? std::string()
            : JoinPath(JoinPath(JoinPath(options.out_dir, "records"), config_key), "cache");
  }
  cache_options.read = !options.overwrite;
  FeatureCache cache(cache_options, method_config);
  // FLANN's kd-trees: pair i starts from the OpenCV random state the seed
  // pipeline's process has after pairs 0..i-1, computed from their feature
  // counts (so it does not depend on --jobs, shards or resumed records).
  std::unique_ptr<PairRngStream> rng_stream;
  std::string probe0, probe1;
  if (method->sparse() && method->UsesRngStream() && protocol.NumPairs() > 0 &&
      protocol.PairImages(0, &probe0, &probe1)) {
    rng_stream = std::make_unique<PairRngStream>([&](int j) -> uint64_t {
      std::string path0, path1;
      protocol.PairImages(j, &path0, &path1);
      const auto f0 = cache.Get(
          path0, [&] { return LoadImageRGB(path0); }, *method);
      const auto f1 = cache.Get(
          path1, [&] { return LoadImageRGB(path1); }, *method);
      return method->RngDraws(f0->features.size(), f1->features.size());
    });
  }
  const MatchContext matcher(*method, cache, rng_stream.get());

  RunTimingFacts facts;
  facts.threads = ResolveRunThreads(
      options.jobs, options.threads, options.cores > 0 ? options.cores : CpuCores(),
      !MethodWeights(options.method, method_options.settings).empty());
  const ScopedRunThreads run_threads(facts.threads.threads);
  std::atomic<int> observed_threads{0};

  FileHashCache hashes;
  PairRunnerOptions runner;
  runner.label = "eval " + BenchmarkName(benchmark) + " " + options.method;
  runner.out_dir = options.out_dir;
  // RunConfigKey hashes the same string: records/<key>/ is this run's.
  runner.config = BenchmarkName(benchmark) + "|" + method_config + "|" + protocol.RecordConfig();
  runner.input_key = [&](int i) { return PairInputKey(protocol, i, &hashes); };
  runner.jobs = facts.threads.jobs;
  const int shard_count = options.shard_count, shard_index = options.shard_index;
  if (shard_count > 1) runner.include = [=](int i) { return i % shard_count == shard_index; };
  if (shard_count > 1)
    runner.label += " shard " + std::to_string(shard_index) + "/" + std::to_string(shard_count);
  runner.overwrite = options.overwrite;
  runner.progress = options.progress;
  const std::vector<nlohmann::json> records = RunPairs(
      protocol.NumPairs(),
      [&](int i) {
        int seen = TorchThreads();
        int prev = observed_threads.load();
        while (seen > prev && !observed_threads.compare_exchange_weak(prev, seen)) {
        }
        WorkLedger ledger;
        const WorkLedgerScope scope(&ledger);
        const Timer wall;
        nlohmann::json rec = protocol.EvaluatePair(i, matcher);
        rec["work"] = ledger.ToJson();
        rec["time_wall_s"] = wall.ElapsedSeconds();
        return rec;
      },
      runner, &facts.stats);
  facts.torch_threads_observed = observed_threads.load();

  if (shard_count > 1) {
    // A shard's records are its result; the summary is the merge's.
    nlohmann::json m;
    m["shard"] = shard_index;
    m["shards"] = shard_count;
    m["num_pairs"] = protocol.NumPairs();
    m["pairs_in_shard"] = facts.stats.evaluated + facts.stats.resumed;
    m["run_config"] = run_config;
    m["config"] = runner.config;
    m["command"] = options.command;
    m["timing"] = {{"pairs_evaluated", facts.stats.evaluated},
                   {"pairs_resumed", facts.stats.resumed},
                   {"wall_s", facts.stats.wall_s},
                   {"jobs", facts.threads.jobs},
                   {"threads_per_job", facts.threads.threads}};
    WriteFileAtomic(JoinPath(options.out_dir, kShardManifest), m.dump(2) + "\n");
    EvalResult shard;
    shard.summary = m;
    return shard;
  }

  ProtocolSummary s = protocol.Summarize(records);
  AddCommonFields(options, method_options, benchmark, &s.summary);
  AddTimingFields(records, facts, &s.summary);
  EvalResult result;
  result.summary = std::move(s.summary);
  result.summary["run_config"] = run_config;
  result.pairs = std::move(s.pairs);
  // After the loop, from the records: a resumed run draws the same pictures.
  const int n = std::min<int>(options.viz_pairs, static_cast<int>(records.size()));
  for (int i = 0; i < n; ++i) {
    result.pictures.push_back(protocol.Picture(i, records[i], result.summary, matcher));
  }
  if (!options.out_dir.empty()) {
    CommitEvalOutputs(
        options.out_dir, &result.summary, result.pairs,
        [&](const std::string& dir) {
          if (options.write_extra) options.write_extra(result, dir);
        },
        replaces_other);
  }
  return result;
}

}  // namespace citymatch
