// citymatch eval tum | hpatches | megadepth1500
#include <iostream>
#include <memory>

#include "citymatch/apps/commands.h"
#include "citymatch/core/file_util.h"
#include "citymatch/eval/hpatches_benchmark.h"
#include "citymatch/eval/megadepth_benchmark.h"
#include "citymatch/eval/output_paths.h"
#include "citymatch/eval/tum_benchmark.h"
#include "citymatch/image/image.h"
#include "citymatch/viz/error_curves.h"
#include "citymatch/viz/match_image.h"
#include "citymatch/viz/plot.h"
#include "citymatch/viz/tum_pair_picture.h"

namespace citymatch {
namespace {

// The flags every eval command has beside its options struct.
struct EvalFlags {
  std::string out;
  int viz = 0;
  std::vector<std::string> sets;
};

void AddOut(CLI::App* cmd, Benchmark benchmark, EvalFlags* flags) {
  cmd->add_option("--out", flags->out,
                  "output folder (default results/" + BenchmarkName(benchmark) + "_<method>)");
}

void AddVizAndSet(CLI::App* cmd, EvalFlags* flags) {
  cmd->add_option("--viz", flags->viz, "write match pictures of the first N pairs to OUT/viz");
  AddSetOption(cmd, &flags->sets);
}

void AddTumEvalOptions(CLI::App* cmd, TumEvalOptions* o) {
  cmd->add_option("--data", o->data_dir,
                  "dataset root in the seed layout (pairs.txt, texture_coords.json, images)")
      ->required();
  cmd->add_option("--pairs", o->pairs, "pairs file, relative to --data unless absolute")
      ->capture_default_str();
  cmd->add_option("--ransac-th", o->ransac_th,
                  "PnP RANSAC threshold in px; -1 sweeps 4, 8, 12, 20, 30 and reports the best")
      ->capture_default_str();
  cmd->add_option("--resize", o->resize,
                  "long side in px for both images (0: original size; default: the method's "
                  "reference, 1600, 1024 for loftr and disk+lightglue)");
  cmd->add_option("--max-pairs", o->max_pairs, "evaluate only the first N pairs (0: all)")
      ->capture_default_str();
  cmd->add_flag("--skip-missing-images", o->skip_missing_images,
                "skip (and count) pairs whose camera image is absent instead of failing");
  cmd->add_flag("--refine", o->refine, "Levenberg-Marquardt refinement of the PnP inliers");
  cmd->add_option("--pnp-iterations", o->pnp_iterations, "RANSAC iterations (OpenCV default 100)")
      ->capture_default_str();
  cmd->add_option("--estimator", o->estimator, "PnP estimator: opencv (reference) or magsac")
      ->capture_default_str();
  cmd->add_option("--jobs", o->jobs, "pairs evaluated in parallel (default: all cores)");
  cmd->add_flag("--overwrite", o->overwrite, "recompute pairs already stored in --out");
  cmd->add_option("--cache-dir", o->cache_dir,
                  "on-disk feature cache (default ~/.cache/citymatch/features; '' disables)");
  cmd->add_option(
         "--mapping", o->mapping,
         "texture pixel -> world: 'seed' (the reference basis) or 'affine' (least squares)")
      ->capture_default_str();
}

std::string WrittenFiles(const std::string& out_dir, const std::string& curve) {
  return "wrote " + JoinPath(out_dir, "summary.json") + ", " + JoinPath(out_dir, "pairs.jsonl") +
         " and " + curve;
}

int RunEvalTum(TumEvalOptions o, const EvalFlags& flags) {
  o.method_settings = ParseSets(flags.sets);
  o.out_dir = flags.out.empty() ? DefaultResultDir(Benchmark::kTum, o.method) : flags.out;
  o.progress = true;
  if (flags.viz > 0) {
    o.viz_pairs = flags.viz;
    const std::string out_dir = o.out_dir;
    const std::string method = o.method;
    o.visualize = [out_dir, method](const TumPairDetail& d) {
      WriteTumPairPicture(out_dir, method, d);
    };
  }
  const TumEvalResult r = RunTumEval(o);
  const std::string curve = JoinPath(o.out_dir, "error_curve.png");
  WriteErrorCurvePng(r.summary, r.pairs, curve);
  std::cout << FormatTumTable({r.summary});
  std::cout << WrittenFiles(o.out_dir, curve);
  if (flags.viz > 0) std::cout << " (match pictures in " << JoinPath(o.out_dir, "viz") << ")";
  std::cout << "\n";
  return 0;
}

// The threshold a summary's numbers belong to (the best one after a sweep).
double ReportedThreshold(const nlohmann::json& summary) {
  if (summary.contains("best_ransac_th") && summary["best_ransac_th"].is_number()) {
    return summary["best_ransac_th"].get<double>();
  }
  return summary["ransac_th"].get<double>();
}

void DrawPictures(const std::vector<PairPicture>& pictures, const std::string& out_dir) {
  for (size_t i = 0; i < pictures.size(); ++i) {
    const PairPicture& p = pictures[i];
    DrawMatchesOptions options;
    options.title = p.title;
    options.metric = p.metric;
    const cv::Mat picture =
        DrawMatches(LoadImageRGB(p.image0), LoadImageRGB(p.image1), p.matches.keypoints0,
                    p.matches.keypoints1, p.matches.matches, p.inlier, options);
    WritePngRGB(PairPicturePath(out_dir, static_cast<int>(i)), picture);
  }
  if (!pictures.empty()) {
    std::cout << "wrote " << pictures.size() << " match pictures to " << JoinPath(out_dir, "viz")
              << "\n";
  }
}

// The summary table, the error curve and the files written, then the
// pictures of the first `viz` pairs at the reported threshold.
template <typename Options, typename Result, typename Pictures>
int FinishEval(const Options& o, const Result& r, const std::string& table, int viz,
               const Pictures& pictures) {
  const std::string curve = JoinPath(o.out_dir, "error_curve.png");
  WriteErrorCurvePng(r.summary, r.pairs, curve);
  std::cout << table << WrittenFiles(o.out_dir, curve) << "\n";
  if (viz > 0) DrawPictures(pictures(o, viz, ReportedThreshold(r.summary)), o.out_dir);
  return 0;
}

int RunEvalHPatches(HPatchesEvalOptions o, const EvalFlags& flags) {
  o.method_settings = ParseSets(flags.sets);
  o.out_dir = flags.out.empty() ? DefaultResultDir(Benchmark::kHpatches, o.method) : flags.out;
  const HPatchesEvalResult r = RunHPatchesEval(o);
  return FinishEval(o, r, FormatHPatchesTable({r.summary}), flags.viz, HPatchesPairPictures);
}

int RunEvalMegaDepth(MegaDepthEvalOptions o, const EvalFlags& flags) {
  o.method_settings = ParseSets(flags.sets);
  o.out_dir = flags.out.empty() ? DefaultResultDir(Benchmark::kMegadepth1500, o.method) : flags.out;
  const MegaDepthEvalResult r = RunMegaDepthEval(o);
  return FinishEval(o, r, FormatMegaDepthTable({r.summary}), flags.viz, MegaDepthPairPictures);
}

template <typename Options>
struct EvalState {
  Options options;
  EvalFlags flags;
};

void AddTumCommand(CLI::App* eval, CommandList* commands) {
  auto s = std::make_shared<EvalState<TumEvalOptions>>();
  s->options.cache_dir = DefaultFeatureCacheDir();
  CLI::App* cmd = eval->add_subcommand(
      "tum", "camera-to-texture pairs (the seed's TUM facade benchmark, PROTOCOLS.md)");
  AddTumEvalOptions(cmd, &s->options);
  cmd->add_option("--method", s->options.method, "method name (see `citymatch methods`)")
      ->required();
  AddOut(cmd, Benchmark::kTum, &s->flags);
  AddVizAndSet(cmd, &s->flags);
  commands->push_back({cmd, [s] { return RunEvalTum(s->options, s->flags); }});
}

// The options hpatches and megadepth1500 share (the same names in both
// options structs).
template <typename Options>
void AddRansacThreshold(CLI::App* cmd, Options* o) {
  cmd->add_option("--ransac-th", o->ransac_th,
                  "RANSAC threshold in px; -1 sweeps 0.5..3 px and reports the best")
      ->capture_default_str();
}

template <typename Options>
void AddRunnerOptions(CLI::App* cmd, Options* o) {
  cmd->add_option("--estimator", o->estimator, "opencv (RANSAC, reference) or magsac")
      ->check(CLI::IsMember({"opencv", "magsac"}))
      ->capture_default_str();
  cmd->add_option("--jobs", o->jobs, "pairs evaluated in parallel (default: all cores)");
  cmd->add_flag("--overwrite", o->overwrite, "recompute pairs already stored in --out");
  cmd->add_option("--cache-dir", o->cache_dir,
                  "feature/match cache (default ~/.cache/citymatch/features; '' disables)");
}

void AddHPatchesCommand(CLI::App* eval, CommandList* commands) {
  auto s = std::make_shared<EvalState<HPatchesEvalOptions>>();
  HPatchesEvalOptions& o = s->options;
  o.cache_dir = DefaultFeatureCacheDir();
  CLI::App* cmd = eval->add_subcommand(
      "hpatches", "HPatches homographies with the glue-factory protocol (PROTOCOLS.md)");
  cmd->add_option("--data", o.data_dir, "folder holding hpatches-sequences-release/ (or it)")
      ->required();
  cmd->add_option("--method", o.method, "method name (see `citymatch methods`)")->required();
  cmd->add_option("--subset", o.subset, "i (illumination) or v (viewpoint); default both")
      ->check(CLI::IsMember({"", "i", "v"}));
  AddOut(cmd, Benchmark::kHpatches, &s->flags);
  AddRansacThreshold(cmd, &o);
  AddRunnerOptions(cmd, &o);
  AddVizAndSet(cmd, &s->flags);
  commands->push_back({cmd, [s] { return RunEvalHPatches(s->options, s->flags); }});
}

void AddMegaDepthCommand(CLI::App* eval, CommandList* commands) {
  auto s = std::make_shared<EvalState<MegaDepthEvalOptions>>();
  MegaDepthEvalOptions& o = s->options;
  o.cache_dir = DefaultFeatureCacheDir();
  CLI::App* cmd = eval->add_subcommand(
      "megadepth1500",
      "calibrated image pairs (MegaDepth-1500 layout) with the glue-factory protocol");
  cmd->add_option("--data", o.data_dir, "folder holding pairs_calibrated.txt and images/")
      ->required();
  cmd->add_option("--pairs", o.pairs, "pairs file, relative to --data unless absolute")
      ->capture_default_str();
  cmd->add_option("--method", o.method, "method name (see `citymatch methods`)")->required();
  AddOut(cmd, Benchmark::kMegadepth1500, &s->flags);
  AddRansacThreshold(cmd, &o);
  cmd->add_option("--resize", o.resize,
                  "long side in px (0: original size; default: the method's reference, "
                  "1600, 1024 for loftr)");
  cmd->add_option("--max-pairs", o.max_pairs, "evaluate only the first N pairs (0: all)");
  AddRunnerOptions(cmd, &o);
  AddVizAndSet(cmd, &s->flags);
  commands->push_back({cmd, [s] { return RunEvalMegaDepth(s->options, s->flags); }});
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
