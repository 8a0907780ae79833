// citymatch eval tum | hpatches | megadepth1500: each binds the common
// EvalOptions and its protocol's options, runs the benchmark through the one
// runner and prints the table; the error curve and the match pictures are
// drawn from the result.
#include <algorithm>
#include <cstdlib>
#include <functional>
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/apps/mpi_eval.h"
#include "citymatch/cache/feature_cache.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/machine.h"
#include "citymatch/eval/hpatches_benchmark.h"
#include "citymatch/eval/megadepth_benchmark.h"
#include "citymatch/eval/output_paths.h"
#include "citymatch/eval/shard_merge.h"
#include "citymatch/eval/tum_benchmark.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/viz/error_curves.h"
#include "citymatch/viz/pair_pictures.h"

namespace citymatch {
namespace {

// An eval command's options and the flags that are not options fields.
template <typename Options>
struct EvalState {
  Options options;
  std::string out;
  std::vector<std::string> sets;
  std::vector<double> prior_noise;  // eval tum --prior-noise POS_M ROT_DEG
  std::string shard;                // --shard K/N
};

// The flags every eval has (bound to EvalOptions).
template <typename Options>
void AddCommonOptions(CLI::App* cmd, Benchmark benchmark, const std::string& data_help,
                      const std::string& resize_help, EvalState<Options>* s) {
  EvalOptions& o = s->options;
  cmd->add_option("--data", o.data_dir, data_help)->required();
  cmd->add_option("--method", o.method, "method name (see `citymatch methods`)")->required();
  cmd->add_option("--out", s->out,
                  "output folder (default results/" + BenchmarkName(benchmark) + "_<method>)");
  cmd->add_option("--resize", o.resize, resize_help)->check(AtLeast(0));
  cmd->add_flag("--fast-resize", o.fast_resize,
                "OpenCV's resize (2-6x faster; the same filter up to float rounding) instead "
                "of kornia's, which the seed pipeline's numbers need bit for bit");
  cmd->add_option("--max-pairs", o.max_pairs, "evaluate only the first N pairs (0: all)")
      ->check(AtLeast(0))
      ->capture_default_str();
  cmd->add_option("--jobs", o.jobs,
                  "pairs evaluated in parallel, >= 1; jobs x --threads never exceed the cores "
                  "(default: 1 for networks, else one per core)")
      ->check(AtLeast(1));
  cmd->add_flag("--overwrite", o.overwrite,
                "recompute every pair and cached value; replace results of another "
                "configuration in --out");
  cmd->add_option("--cache-dir", o.cache_dir,
                  "a shared feature/match cache (opt-in; default: inside --out; its entries "
                  "from other runs are reported as not measured)");
  cmd->add_flag("--no-cache", o.no_cache, "keep features in memory only (nothing cached on disk)");
  cmd->add_option("--viz", o.viz_pairs, "write match pictures of the first N pairs to OUT/viz")
      ->check(AtLeast(0));
  cmd->add_option("--shard", s->shard,
                  "evaluate shard K of N (pairs i with i % N == K) into --out; join the N "
                  "folders with `citymatch merge`");
  AddSetOption(cmd, &s->sets);
}

void AddEstimatorOption(CLI::App* cmd, std::string* estimator, const std::string& help) {
  cmd->add_option("--estimator", *estimator, help)
      ->check(CLI::IsMember(RobustEstimatorNames()))
      ->capture_default_str();
}

// Under mpirun: rank k evaluates shard k/N into OUT/ranks/k; the records
// of every rank are gathered on rank 0, which then runs the eval over them
// into OUT (true; `o` set for that), as `merge` does. Other ranks: false.
// A rank that fails keeps what it finished; rank 0 names it.
template <typename Options>
bool RunMpiShards(Options* o, const std::function<EvalResult(const Options&)>& run) {
  const int rank = MpiRank(), size = MpiSize();
  const std::string out = o->out_dir;
  const auto rank_dir = [&](int k) { return JoinPath(JoinPath(out, "ranks"), std::to_string(k)); };
  Options shard = *o;
  shard.shard_index = rank;
  shard.shard_count = size;
  shard.out_dir = rank_dir(rank);
  shard.progress = o->progress && rank == 0;
  shard.cores = std::max(1, CpuCores() / MpiLocalSize());
  shard.write_extra = nullptr;
  std::string payload;
  try {
    run(shard);
    payload = nlohmann::json({{"files", PackShardFolder(shard.out_dir)}}).dump();
  } catch (const std::exception& e) {
    payload = nlohmann::json({{"error", e.what()}}).dump();
  }
  const std::vector<std::string> parts = MpiGatherToRoot(payload);
  if (rank != 0) return false;
  std::string failed;
  std::vector<std::string> dirs;
  for (int k = 0; k < size; ++k) {
    const nlohmann::json p = nlohmann::json::parse(parts.at(k));
    if (p.contains("error")) {
      failed += "\n  rank " + std::to_string(k) + ": " + p["error"].get<std::string>();
      continue;
    }
    UnpackShardFolder(p["files"].get<std::string>(), rank_dir(k));
    dirs.push_back(rank_dir(k));
  }
  if (!failed.empty()) {
    ThrowError("mpirun: ranks failed (the records the others finished are kept under " +
               JoinPath(out, "ranks") + "; run again to resume):" + failed);
  }
  PrepareShardMerge(out, dirs);
  o->cores = std::max(1, CpuCores() / MpiLocalSize());
  return true;
}

// Runs one eval and reports what it wrote.
template <typename Options>
int RunEvalCommand(Benchmark benchmark, EvalState<Options> s,
                   const std::function<EvalResult(const Options&)>& run,
                   const std::function<std::string(const std::vector<nlohmann::json>&)>& table) {
  Options& o = s.options;
  o.method_settings = ParseSets(s.sets);
  o.out_dir = s.out.empty() ? DefaultResultDir(benchmark, o.method) : s.out;
  // The global --threads (or $CITYMATCH_TORCH_THREADS) is the threads per job.
  o.threads = TorchThreadsFlag();
  if (o.threads == 0) {
    if (const char* env = std::getenv("CITYMATCH_TORCH_THREADS"))
      o.threads = std::max(0, std::atoi(env));
  }
  // The plot and the pictures are committed with summary.json and
  // pairs.jsonl: a run that fails leaves all of the earlier ones.
  o.write_extra = [](const EvalResult& r, const std::string& dir) {
    WriteErrorCurvePng(r.summary, r.pairs, JoinPath(dir, "error_curve.png"));
    WritePairPictures(r.pictures, dir);
  };
  if (!s.shard.empty()) {
    ParseShard(s.shard, &o.shard_index, &o.shard_count);
    if (s.out.empty()) ThrowError("--shard needs --out (the shard's folder)");
  }
  o.command = WithoutOutAndShard(CliArguments());
  if (MpiSize() > 1) {
    if (!s.shard.empty()) ThrowError("give --shard or run under mpirun, not both");
    if (!RunMpiShards(&o, run)) return 0;  // a rank other than 0: its part is done
  }
  const EvalResult r = run(o);
  if (o.shard_count > 1) {
    std::cout << "shard " << o.shard_index << "/" << o.shard_count << ": "
              << r.summary.value("pairs_in_shard", 0) << " of " << r.summary.value("num_pairs", 0)
              << " pairs in " << o.out_dir << "; join the shards with `citymatch merge OUT "
              << "SHARD_DIR...`\n";
    return 0;
  }
  const std::string curve = JoinPath(o.out_dir, "error_curve.png");
  std::cout << table({r.summary}) << "wrote " << JoinPath(o.out_dir, "summary.json") << ", "
            << JoinPath(o.out_dir, "pairs.jsonl") << " and " << curve << "\n";
  if (!r.pictures.empty()) {
    std::cout << "wrote " << r.pictures.size() << " match pictures to "
              << JoinPath(o.out_dir, "viz") << "\n";
  }
  return 0;
}

void AddTumCommand(CLI::App* eval, CommandList* commands) {
  auto s = std::make_shared<EvalState<TumEvalOptions>>();
  TumEvalOptions& o = s->options;
  CLI::App* cmd = eval->add_subcommand(
      "tum", "camera-to-texture pairs (the seed's TUM facade benchmark, PROTOCOLS.md)");
  AddCommonOptions(cmd, Benchmark::kTum,
                   "dataset root in the seed layout (pairs.txt, texture_coords.json, images)",
                   "long side in px for both images (0: original size; default: the method's "
                   "reference, 1600, 1024 for loftr and disk+lightglue)",
                   s.get());
  cmd->add_option("--pairs", o.pairs, "pairs file, relative to --data unless absolute")
      ->capture_default_str();
  cmd->add_option("--ransac-th", o.ransac_th,
                  "PnP RANSAC threshold in px; -1 sweeps 4, 8, 12, 20, 30 and reports the best")
      ->capture_default_str();
  cmd->add_flag("--skip-missing-images", o.skip_missing_images,
                "skip (and count) pairs whose camera image is absent instead of failing");
  cmd->add_flag("--refine", o.refine, "Levenberg-Marquardt refinement of the PnP inliers");
  cmd->add_option("--pnp-iterations", o.pnp_iterations, "RANSAC iterations (OpenCV default 100)")
      ->check(AtLeast(1))
      ->capture_default_str();
  AddEstimatorOption(cmd, &o.estimator, "PnP estimator: opencv (reference) or magsac");
  cmd->add_option(
         "--mapping", o.mapping,
         "texture pixel -> world: 'seed' (the reference basis) or 'affine' (least squares)")
      ->capture_default_str();
  cmd->add_option("--reference", o.reference,
                  "match against the facade 'texture' (the paper's protocol) or a 'render' of the "
                  "model at a perturbed prior")
      ->capture_default_str();
  cmd->add_option("--prior-noise", s->prior_noise,
                  "render: the prior is the GT moved by exactly POS_M metres (random direction) "
                  "and turned by exactly ROT_DEG degrees (random axis)")
      ->expected(2)
      ->check(AtLeast(0));
  cmd->add_option("--prior-seed", o.prior_seed, "render: seed of the prior perturbations")
      ->capture_default_str();
  cmd->add_option("--render-scope", o.render_scope,
                  "render: 'all' facades of the dataset (a city model) or the 'pair' facade only")
      ->capture_default_str();
  cmd->add_option("--render-rounds", o.render_rounds,
                  "render: renders per pair (after the first, at the previous PnP estimate)")
      ->check(CLI::Range(1, 10))
      ->capture_default_str();
  commands->push_back({cmd, [s] {
                         if (!s->prior_noise.empty()) {
                           s->options.prior_noise_m = s->prior_noise[0];
                           s->options.prior_noise_deg = s->prior_noise[1];
                         }
                         return RunEvalCommand<TumEvalOptions>(Benchmark::kTum, *s, RunTumEval,
                                                               FormatTumTable);
                       }});
}

void AddHPatchesCommand(CLI::App* eval, CommandList* commands) {
  auto s = std::make_shared<EvalState<HPatchesEvalOptions>>();
  HPatchesEvalOptions& o = s->options;
  CLI::App* cmd = eval->add_subcommand(
      "hpatches", "HPatches homographies with the glue-factory protocol (PROTOCOLS.md)");
  AddCommonOptions(cmd, Benchmark::kHpatches, "folder holding hpatches-sequences-release/ (or it)",
                   "short side in px (0: original size; default: 480, the protocol's)", s.get());
  cmd->add_option("--subset", o.subset, "i (illumination) or v (viewpoint); default both")
      ->check(CLI::IsMember({"", "i", "v"}));
  cmd->add_option("--ransac-th", o.ransac_th,
                  "RANSAC threshold in px; -1 sweeps 0.5..3 px and reports the best")
      ->capture_default_str();
  AddEstimatorOption(cmd, &o.estimator, "opencv (RANSAC, reference) or magsac");
  commands->push_back({cmd, [s] {
                         return RunEvalCommand<HPatchesEvalOptions>(
                             Benchmark::kHpatches, *s, RunHPatchesEval, FormatHPatchesTable);
                       }});
}

void AddMegaDepthCommand(CLI::App* eval, CommandList* commands) {
  auto s = std::make_shared<EvalState<MegaDepthEvalOptions>>();
  MegaDepthEvalOptions& o = s->options;
  CLI::App* cmd = eval->add_subcommand(
      "megadepth1500",
      "calibrated image pairs (MegaDepth-1500 layout) with the glue-factory protocol");
  AddCommonOptions(cmd, Benchmark::kMegadepth1500,
                   "folder holding pairs_calibrated.txt and images/",
                   "long side in px (0: original size; default: the method's reference, "
                   "1600, 1024 for loftr)",
                   s.get());
  cmd->add_option("--pairs", o.pairs, "pairs file, relative to --data unless absolute")
      ->capture_default_str();
  cmd->add_option("--ransac-th", o.ransac_th,
                  "RANSAC threshold in px; -1 sweeps 0.5..3 px and reports the best")
      ->capture_default_str();
  AddEstimatorOption(cmd, &o.estimator, "opencv (RANSAC, reference) or magsac");
  commands->push_back({cmd, [s] {
                         return RunEvalCommand<MegaDepthEvalOptions>(
                             Benchmark::kMegadepth1500, *s, RunMegaDepthEval, FormatMegaDepthTable);
                       }});
}

}  // namespace

void AddEvalCommands(CLI::App* app, CommandList* commands) {
  CLI::App* eval = app->add_subcommand("eval", "evaluate a method on a benchmark");
  eval->require_subcommand(1);
  AddTumCommand(eval, commands);
  AddHPatchesCommand(eval, commands);
  AddMegaDepthCommand(eval, commands);
}

}  // namespace citymatch
