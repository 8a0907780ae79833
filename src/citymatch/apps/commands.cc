#include "citymatch/apps/commands.h"

#include <sys/resource.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>

#include "citymatch/citygml/extract.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/core/version.h"
#include "citymatch/cache/feature_cache.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/eval/compare.h"
#include "citymatch/eval/hpatches_benchmark.h"
#include "citymatch/eval/megadepth_benchmark.h"
#include "citymatch/eval/tum_benchmark.h"
#include "citymatch/image/image.h"
#include "citymatch/localization/localize.h"
#include "citymatch/localization/pair_selection.h"
#include "citymatch/nn/flop_counter.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/nn/weights.h"
#include "citymatch/viz/error_curves.h"
#include "citymatch/viz/match_image.h"
#include "citymatch/viz/plot.h"
#include "citymatch/matching/method.h"

namespace citymatch {
namespace {

std::string SafeName(const std::string& method) {
  std::string s = method;
  for (char& c : s) {
    if (c == '+' || c == '/' || c == ' ') c = '_';
  }
  return s;
}

void AddSetOption(CLI::App* cmd, std::vector<std::string>* sets) {
  cmd->add_option("--set", *sets,
                  "KEY=VALUE override of a method setting (repeatable; `citymatch methods` lists "
                  "them), e.g. matcher.depth_confidence=0.95");
}

MethodSettings ParseSets(const std::vector<std::string>& sets) {
  MethodOptions mo;
  for (const std::string& kv : sets) AddMethodSetting(kv, &mo);
  return mo.settings;
}

void AddTumEvalOptions(CLI::App* cmd, TumEvalOptions* o) {
  cmd->add_option("--data", o->data_dir, "dataset root in the seed layout (pairs.txt, texture_coords.json, images)")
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
  cmd->add_option("--mapping", o->mapping,
                  "texture pixel -> world: 'seed' (the reference basis) or 'affine' (least squares)")
      ->capture_default_str();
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
    char name[64];
    std::snprintf(name, sizeof(name), "pair_%04zu.png", i);
    WritePngRGB(JoinPath(JoinPath(out_dir, "viz"), name), picture);
  }
  if (!pictures.empty()) {
    std::cout << "wrote " << pictures.size() << " match pictures to " << JoinPath(out_dir, "viz")
              << "\n";
  }
}

void FinishEval(const EvalResult& r, const std::string& out_dir, const std::string& table) {
  const std::string curve = JoinPath(out_dir, "error_curve.png");
  WriteErrorCurvePng(r.summary, r.pairs, curve);
  std::cout << table << "wrote " << JoinPath(out_dir, "summary.json") << ", "
            << JoinPath(out_dir, "pairs.jsonl") << " and " << curve << "\n";
  DrawPictures(r.pictures, out_dir);
}

int RunEvalTum(TumEvalOptions o, const std::string& out, int viz) {
  o.out_dir = out.empty() ? JoinPath("results", "tum_" + SafeName(o.method)) : out;
  o.viz_pairs = viz;
  const EvalResult r = RunTumEval(o);
  FinishEval(r, o.out_dir, FormatTumTable({r.summary}));
  return 0;
}

int RunEvalHPatches(HPatchesEvalOptions o, const std::string& out, int viz) {
  o.out_dir = out.empty() ? JoinPath("results", "hpatches_" + SafeName(o.method)) : out;
  o.viz_pairs = viz;
  const EvalResult r = RunHPatchesEval(o);
  FinishEval(r, o.out_dir, FormatHPatchesTable({r.summary}));
  return 0;
}

int RunEvalMegaDepth(MegaDepthEvalOptions o, const std::string& out, int viz) {
  o.out_dir = out.empty() ? JoinPath("results", "megadepth1500_" + SafeName(o.method)) : out;
  o.viz_pairs = viz;
  const EvalResult r = RunMegaDepthEval(o);
  FinishEval(r, o.out_dir, FormatMegaDepthTable({r.summary}));
  return 0;
}

// A procedural street scene in a temporary folder, for the bench commands'
// default inputs; removed when the object goes.
class BenchScene {
 public:
  BenchScene() {
    char tmpl[] = "/tmp/citymatch-bench-XXXXXX";
    if (::mkdtemp(tmpl) == nullptr) ThrowError("bench: cannot create a temporary folder in /tmp");
    root_ = tmpl;
    SynthProceduralOptions so;
    so.out_dir = root_;
    so.max_pairs = 1;
    const LogLevel level = GetLogLevel();
    SetLogLevel(LogLevel::kWarning);
    SynthesizeProcedural(so);
    SetLogLevel(level);
    const std::vector<TumPair> pairs = ReadTumPairs(JoinPath(root_, "pairs.txt"));
    if (pairs.empty()) ThrowError("bench: the procedural scene has no pairs");
    facade_ = JoinPath(root_, pairs.front().facade_path);
    camera_ = JoinPath(root_, pairs.front().image_path);
  }
  ~BenchScene() {
    std::error_code ec;
    std::filesystem::remove_all(root_, ec);
  }
  const std::string& facade() const { return facade_; }
  const std::string& camera() const { return camera_; }

 private:
  std::string root_, facade_, camera_;
};

struct BenchTimes {
  double median = 0, min = 0, max = 0;
  size_t runs = 0;
};

// One warm-up call (first-call allocations), then `repeat` timed calls.
BenchTimes TimeRuns(int repeat, const std::function<void()>& run) {
  run();
  std::vector<double> t;
  for (int r = 0; r < std::max(1, repeat); ++r) {
    Timer timer;
    run();
    t.push_back(timer.ElapsedSeconds());
  }
  std::sort(t.begin(), t.end());
  return {t[t.size() / 2], t.front(), t.back(), t.size()};
}

double PeakRssMiB() {
  struct rusage usage;
  ::getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

void PrintTimes(const char* what, const BenchTimes& t) {
  std::printf("%s: median %.1f ms (min %.1f, max %.1f, %zu runs)\n", what, 1e3 * t.median,
              1e3 * t.min, 1e3 * t.max, t.runs);
}

// Network arithmetic of `run` (convolutions and products, counted in a
// separate untimed run) and its throughput at the median time, against the
// machine's sgemm throughput measured in the same process.
void PrintThroughput(const std::function<void()>& run, const BenchTimes& t) {
  double flops = 0;
  {
    FlopCounter counter;
    run();
    flops = counter.flops();
  }
  const double sgemm = MeasureSgemmGflops();
  const double gflops = flops / t.median / 1e9;
  std::printf("network: %.2f GFLOP per call (convolutions and matrix products), %.1f GFLOP/s\n",
              flops / 1e9, gflops);
  std::printf("machine sgemm (LibTorch, 1024^3, same run): %.1f GFLOP/s; network at %.0f %% of it\n",
              sgemm, 100.0 * gflops / sgemm);
}

MethodOptions BenchMethodOptions(int size, int keypoints, const std::vector<std::string>& sets) {
  MethodOptions mo;
  mo.resize = size;
  mo.max_keypoints = keypoints;
  for (const std::string& kv : sets) AddMethodSetting(kv, &mo);
  return mo;
}

// Extraction speed of a method: median wall time per image, network
// GFLOP/s and its fraction of sgemm, and the process's peak memory.
int RunBenchExtract(const std::string& method_name, int size, int repeat, std::string image,
                    const std::vector<std::string>& sets) {
  std::unique_ptr<BenchScene> scene;
  if (image.empty()) {
    scene = std::make_unique<BenchScene>();
    image = scene->camera();
  }
  const cv::Mat rgb = LoadImageRGB(image);
  const std::unique_ptr<Method> method =
      CreateMethod(method_name, BenchMethodOptions(size, 2048, sets));
  if (!method->sparse()) ThrowError("bench extract: " + method_name + " does not extract per image");
  size_t keypoints = 0;
  const auto run = [&] { keypoints = method->Extract(rgb).size(); };
  const BenchTimes t = TimeRuns(repeat, run);
  std::printf("method %s  image %s (%dx%d) resized to long side %d  keypoints %zu  threads %d\n",
              method_name.c_str(), image.c_str(), rgb.cols, rgb.rows, size, keypoints,
              TorchThreads());
  PrintTimes("extract per image", t);
  PrintThroughput(run, t);
  std::printf("peak memory (max RSS): %.1f MiB\n", PeakRssMiB());
  return 0;
}

// Matching speed of a method per pair: for sparse methods the matcher alone
// on the features of the two images (extracted once, untimed) plus the whole
// pair; for dense ones (LoFTR) the whole pair.
int RunBenchMatch(const std::string& method_name, int size, int keypoints, int repeat,
                  std::string image0, std::string image1, const std::vector<std::string>& sets) {
  std::unique_ptr<BenchScene> scene;
  if (image0.empty() != image1.empty()) ThrowError("bench match: give both --image0 and --image1");
  if (image0.empty()) {
    scene = std::make_unique<BenchScene>();
    image0 = scene->facade();
    image1 = scene->camera();
  }
  if (size < 0) size = ReferenceResize(method_name, Benchmark::kMegadepth1500);
  const cv::Mat rgb0 = LoadImageRGB(image0), rgb1 = LoadImageRGB(image1);
  const std::unique_ptr<Method> method =
      CreateMethod(method_name, BenchMethodOptions(size, keypoints, sets));
  std::printf("method %s  images %s (%dx%d), %s (%dx%d) resized to long side %d  threads %d\n",
              method_name.c_str(), image0.c_str(), rgb0.cols, rgb0.rows, image1.c_str(), rgb1.cols,
              rgb1.rows, size, TorchThreads());
  size_t matches = 0;
  if (method->sparse()) {
    const Features f0 = method->Extract(rgb0), f1 = method->Extract(rgb1);
    std::printf("keypoints %zu / %zu (at most %d per image)\n", f0.size(), f1.size(), keypoints);
    const auto run = [&] { matches = method->MatchFeatures(f0, f1).size(); };
    const BenchTimes t = TimeRuns(repeat, run);
    std::printf("matches %zu\n", matches);
    PrintTimes("match per pair (matcher only)", t);
    PrintThroughput(run, t);
    const BenchTimes whole =
        TimeRuns(std::max(1, repeat / 2), [&] { method->MatchPair(rgb0, rgb1, nullptr); });
    PrintTimes("whole pair (extract both + match)", whole);
  } else {
    const auto run = [&] { matches = method->MatchPair(rgb0, rgb1, nullptr).matches.size(); };
    const BenchTimes t = TimeRuns(repeat, run);
    std::printf("matches %zu\n", matches);
    PrintTimes("match per pair (dense, whole pair)", t);
    PrintThroughput(run, t);
  }
  std::printf("peak memory (max RSS): %.1f MiB\n", PeakRssMiB());
  return 0;
}

int RunCompare(const std::vector<std::string>& dirs, const std::string& format,
               const std::string& out, const std::string& plot) {
  const std::string table = CompareTable(dirs, format);
  if (out.empty()) {
    std::cout << table;
  } else {
    WriteFileAtomic(out, table);
    std::cout << "wrote " << out << "\n";
  }
  std::string png = plot;
  if (png.empty()) {
    png = out.empty() ? "compare.png" : out.substr(0, out.rfind('.')) + ".png";
  }
  WriteComparePlot(dirs, png);
  std::cout << "wrote " << png << "\n";
  return 0;
}

int RunMethods() {
  std::printf("%-20s %-9s %s\n", "method", "status", "description");
  for (const MethodInfo& m : ListMethods()) {
    std::string note;
    if (!m.available) {
      note = " (" + m.missing_reason + ")";
    } else {
      for (const std::string& name : m.weights) {
        const WeightStatus w = CheckWeights(name);
        note += " [weights " + w.path + ": " +
                (w.reconstruction ? "a reconstruction, not the official file" : w.state) + "]";
      }
    }
    std::printf("%-20s %-9s %s%s\n", m.name.c_str(), m.available ? "runnable" : "missing",
                m.description.c_str(), note.c_str());
    std::printf("%-20s %-9s reference: %s\n", "", "", m.reference.c_str());
    if (!m.settings.empty()) {
      std::string keys;
      for (const std::string& kv : m.settings) keys += (keys.empty() ? "" : ", ") + kv;
      std::printf("%-20s %-9s --set %s\n", "", "", keys.c_str());
    }
  }
  return 0;
}

void PrintSynthReport(const SynthReport& r) {
  for (const std::string& m : r.messages) std::cerr << m << "\n";
  std::cout << "wrote " << r.written << " pairs; skipped " << r.skipped_coverage
            << " below the coverage threshold and " << r.skipped_other << " for other reasons\n";
}

int RunDemo(const std::string& out, bool keep, int max_pairs, uint64_t seed) {
  Timer timer;
  std::string root;
  bool temporary = false;
  if (out.empty()) {
    char tmpl[] = "/tmp/citymatch-demo-XXXXXX";
    if (::mkdtemp(tmpl) == nullptr) ThrowError("demo: cannot create a temporary folder in /tmp");
    root = tmpl;
    temporary = true;
  } else {
    root = out;
    CreateDirectories(root);
  }
  const std::string data = JoinPath(root, "data");
  std::cout << "demo: generating the procedural street scene in " << data << "\n";
  SynthProceduralOptions so;
  so.out_dir = data;
  so.seed = seed;
  PrintSynthReport(SynthesizeProcedural(so));

  std::vector<nlohmann::json> summaries;
  std::vector<std::string> missing;
  for (const MethodInfo& m : ListMethods()) {
    if (!m.available) {
      missing.push_back(m.name + ": " + m.missing_reason);
      continue;
    }
    TumEvalOptions o;
    o.data_dir = data;
    o.method = m.name;
    o.max_pairs = max_pairs;
    o.out_dir = JoinPath(JoinPath(root, "results"), "tum_" + SafeName(m.name));
    std::cout << "demo: evaluating " << m.name << "\n" << std::flush;
    summaries.push_back(RunTumEval(o).summary);
  }
  std::cout << "\nCamera-to-texture pairs of the procedural scene ("
            << (summaries.empty() ? 0 : summaries.front()["num_pairs"].get<int>())
            << " pairs; AUC of rotation error in deg, translation and centre error in m):\n\n"
            << FormatTumTable(summaries);
  for (const std::string& m : missing) std::cout << "not run: " << m << "\n";
  std::printf("demo finished in %.1f s\n", timer.ElapsedSeconds());
  if (temporary && !keep) {
    std::error_code ec;
    std::filesystem::remove_all(root, ec);
  } else {
    std::cout << "data and results kept in " << root << "\n";
  }
  return 0;
}

}  // namespace

int RunCli(int argc, char** argv) {
  CLI::App app{"citymatch: localize cameras against textured city models and benchmark matchers"};
  app.set_version_flag("--version", std::string("citymatch ") + CITYMATCH_VERSION);
  app.require_subcommand(1);
  bool quiet = false;
  app.add_flag("-q,--quiet", quiet, "only warnings and errors on stderr");
  std::string weights_dir;
  app.add_option("--weights-dir", weights_dir,
                 "folder searched first for weight files (then $CITYMATCH_WEIGHTS, "
                 "~/.cache/citymatch/weights)");
  int threads = 0;
  app.add_option("--threads", threads,
                 "LibTorch intra-op threads (default: all cores, or $CITYMATCH_TORCH_THREADS)");

  // eval
  CLI::App* eval = app.add_subcommand("eval", "evaluate a method on a benchmark");
  eval->require_subcommand(1);
  TumEvalOptions tum;
  tum.cache_dir = DefaultFeatureCacheDir();
  std::string tum_out;
  CLI::App* eval_tum = eval->add_subcommand(
      "tum", "camera-to-texture pairs (the seed's TUM facade benchmark, PROTOCOLS.md)");
  AddTumEvalOptions(eval_tum, &tum);
  eval_tum->add_option("--method", tum.method, "method name (see `citymatch methods`)")->required();
  eval_tum->add_option("--out", tum_out, "output folder (default results/tum_<method>)");
  int tum_viz = 0;
  eval_tum->add_option("--viz", tum_viz, "write match pictures of the first N pairs to OUT/viz");
  std::vector<std::string> tum_sets, hp_sets, md_sets, lo_sets;
  AddSetOption(eval_tum, &tum_sets);

  HPatchesEvalOptions hp;
  hp.cache_dir = DefaultFeatureCacheDir();
  std::string hp_out;
  CLI::App* eval_hp = eval->add_subcommand(
      "hpatches", "HPatches homographies with the glue-factory protocol (PROTOCOLS.md)");
  eval_hp->add_option("--data", hp.data_dir, "folder holding hpatches-sequences-release/ (or it)")
      ->required();
  eval_hp->add_option("--method", hp.method, "method name (see `citymatch methods`)")->required();
  eval_hp->add_option("--subset", hp.subset, "i (illumination) or v (viewpoint); default both")
      ->check(CLI::IsMember({"", "i", "v"}));
  eval_hp->add_option("--out", hp_out, "output folder (default results/hpatches_<method>)");
  eval_hp->add_option("--ransac-th", hp.ransac_th,
                      "RANSAC threshold in px; -1 sweeps 0.5..3 px and reports the best")
      ->capture_default_str();
  eval_hp->add_option("--estimator", hp.estimator, "opencv (RANSAC, reference) or magsac")
      ->check(CLI::IsMember({"opencv", "magsac"}))
      ->capture_default_str();
  eval_hp->add_option("--jobs", hp.jobs, "pairs evaluated in parallel (default: all cores)");
  eval_hp->add_flag("--overwrite", hp.overwrite, "recompute pairs already stored in --out");
  eval_hp->add_option("--cache-dir", hp.cache_dir,
                      "feature/match cache (default ~/.cache/citymatch/features; '' disables)");
  int hp_viz = 0;
  eval_hp->add_option("--viz", hp_viz, "write match pictures of the first N pairs to OUT/viz");
  AddSetOption(eval_hp, &hp_sets);

  MegaDepthEvalOptions md;
  md.cache_dir = DefaultFeatureCacheDir();
  std::string md_out;
  CLI::App* eval_md = eval->add_subcommand(
      "megadepth1500",
      "calibrated image pairs (MegaDepth-1500 layout) with the glue-factory protocol");
  eval_md->add_option("--data", md.data_dir, "folder holding pairs_calibrated.txt and images/")
      ->required();
  eval_md->add_option("--pairs", md.pairs, "pairs file, relative to --data unless absolute")
      ->capture_default_str();
  eval_md->add_option("--method", md.method, "method name (see `citymatch methods`)")->required();
  eval_md->add_option("--out", md_out, "output folder (default results/megadepth1500_<method>)");
  eval_md->add_option("--ransac-th", md.ransac_th,
                      "RANSAC threshold in px; -1 sweeps 0.5..3 px and reports the best")
      ->capture_default_str();
  eval_md->add_option("--resize", md.resize,
                      "long side in px (0: original size; default: the method's reference, "
                      "1600, 1024 for loftr)");
  eval_md->add_option("--max-pairs", md.max_pairs, "evaluate only the first N pairs (0: all)");
  eval_md->add_option("--estimator", md.estimator, "opencv (RANSAC, reference) or magsac")
      ->check(CLI::IsMember({"opencv", "magsac"}))
      ->capture_default_str();
  eval_md->add_option("--jobs", md.jobs, "pairs evaluated in parallel (default: all cores)");
  eval_md->add_flag("--overwrite", md.overwrite, "recompute pairs already stored in --out");
  eval_md->add_option("--cache-dir", md.cache_dir,
                      "feature/match cache (default ~/.cache/citymatch/features; '' disables)");
  int md_viz = 0;
  eval_md->add_option("--viz", md_viz, "write match pictures of the first N pairs to OUT/viz");
  AddSetOption(eval_md, &md_sets);

  // methods
  CLI::App* methods = app.add_subcommand("methods", "list every method and whether it can run here");

  // synth
  CLI::App* synth = app.add_subcommand(
      "synth", "render a synthetic camera-to-texture dataset with exact ground truth");
  std::string synth_from, synth_out;
  int synth_max = 0;
  uint64_t synth_seed = 0;
  double synth_cov = 0.02;
  bool synth_procedural = false;
  synth->add_option("--from", synth_from, "seed-layout pairs file whose poses and textures to render");
  synth->add_flag("--procedural", synth_procedural,
                  "generate textures, a street scene and a trajectory (needs no input)");
  synth->add_option("--out", synth_out, "output dataset folder")->required();
  synth->add_option("--max-pairs", synth_max, "stop after writing N pairs (0: all)")
      ->capture_default_str();
  synth->add_option("--seed", synth_seed, "random seed")->capture_default_str();
  synth->add_option("--min-coverage", synth_cov,
                    "skip pairs whose facade covers less than this fraction of the image")
      ->capture_default_str();

  // weights
  CLI::App* weights = app.add_subcommand("weights", "pretrained weight files: list, verify, fetch");
  weights->require_subcommand(1);
  CLI::App* weights_list =
      weights->add_subcommand("list", "every model: present / missing / checksum, and where");
  CLI::App* weights_verify =
      weights->add_subcommand("verify", "check the checksums of every present weight file");
  CLI::App* weights_fetch = weights->add_subcommand(
      "fetch", "download a model's official file (needs a network), verify it, store it");
  std::string fetch_name;
  weights_fetch->add_option("name", fetch_name, "model name (see `citymatch weights list`)")
      ->required();

  // citygml extract
  CLI::App* citygml = app.add_subcommand("citygml", "read textured city models");
  citygml->require_subcommand(1);
  ExtractOptions ex;
  CLI::App* extract = citygml->add_subcommand(
      "extract",
      "write one facade image per textured surface + texture_coords.json + facades.json");
  extract->add_option("models", ex.models, "CityGML (.gml, .xml) or CityJSON (.json) files")
      ->required();
  extract->add_option("--out", ex.out_dir, "output folder (a facades folder in the seed layout)")
      ->required();
  extract->add_option("--theme", ex.theme, "appearance theme (default: every theme)");
  extract->add_option("--surfaces", ex.surfaces, "wall, roof, ground, other or all")
      ->check(CLI::IsMember({"wall", "roof", "ground", "other", "all"}))
      ->capture_default_str();
  extract->add_option("--min-texture-px", ex.min_texture_px,
                      "skip crops narrower or lower than N px")
      ->capture_default_str();
  extract->add_option("--min-area", ex.min_area, "skip surfaces smaller than M2 square metres")
      ->capture_default_str();
  extract->add_option("--max-blank", ex.max_blank,
                      "skip surfaces whose texture is blank (black, white, uniform) above F")
      ->capture_default_str();
  extract->add_option("--target-crs", ex.target_crs,
                      "transform every coordinate with PROJ, e.g. EPSG:25832 or EPSG:6677");
  extract->add_option("--height-offset", ex.height_offset,
                      "metres added to every height (height-system differences)")
      ->capture_default_str();

  // pairs
  PairSelectionOptions ps;
  std::string ps_measure = "facade";
  CLI::App* pairs_cmd = app.add_subcommand(
      "pairs", "facade/camera pairs where the facade is visible (seed pairs format)");
  pairs_cmd->add_option("--facades", ps.facades_dir, "facades folder (texture_coords.json, images)")
      ->required();
  pairs_cmd->add_option("--cameras", ps.cameras_file,
                        "one line per image: image_path K(9) R(9) t(3) width height")
      ->required();
  pairs_cmd->add_option("--out", ps.out_file, "pairs file to write")->required();
  pairs_cmd->add_option("--max-distance", ps.max_distance_m, "metres (0: no limit)")
      ->capture_default_str();
  pairs_cmd->add_option("--min-visible", ps.min_visible,
                        "least visible fraction (see --visible-measure)")
      ->capture_default_str();
  pairs_cmd->add_option("--max-angle", ps.max_angle_deg,
                        "largest angle between the view and the facade normal (deg)")
      ->capture_default_str();
  pairs_cmd->add_flag("--occlusion", ps.occlusion, "drop pairs hidden by other faces (depth test)");
  pairs_cmd->add_option("--visible-measure", ps_measure,
                        "facade: visible part of the facade's projection; image: share of the "
                        "image the facade covers")
      ->check(CLI::IsMember({"facade", "image"}))
      ->capture_default_str();

  // localize
  LocalizeOptions lo;
  std::vector<double> prior;
  CLI::App* localize = app.add_subcommand(
      "localize", "absolute pose of an image from its matches to the model's facades");
  localize->add_option("--facades", lo.facades_dir, "facades folder (texture_coords.json, images)")
      ->required();
  localize->add_option("--image", lo.image_path, "camera image")->required();
  localize->add_option("--camera", lo.camera_file,
                       "CAM.json: fx, fy, cx, cy, width, height, optional distortion")
      ->required();
  localize->add_option("--prior-position", prior, "E N U of a position prior (model CRS)")
      ->expected(3);
  localize->add_option("--prior-radius", lo.prior_radius_m, "metres around the prior")
      ->capture_default_str();
  localize->add_option("--method", lo.method, "matching method")->capture_default_str();
  localize->add_option("--estimator", lo.estimator, "PnP estimator: opencv or magsac")
      ->check(CLI::IsMember({"opencv", "magsac"}))
      ->capture_default_str();
  localize->add_option("--out", lo.out_file, "pose.json (written only for an accepted pose)");
  localize->add_option("--viz", lo.viz_file, "PNG of the matches of the best facade");
  AddSetOption(localize, &lo_sets);

  // bench
  CLI::App* bench = app.add_subcommand("bench", "speed and memory measurements");
  bench->require_subcommand(1);
  CLI::App* bench_extract = bench->add_subcommand("extract", "time per image of an extractor");
  std::string bench_method, bench_image;
  int bench_size = 1600, bench_repeat = 5;
  bench_extract->add_option("--method", bench_method, "method name")->required();
  bench_extract->add_option("--size", bench_size, "long side in px")->capture_default_str();
  bench_extract->add_option("--repeat", bench_repeat, "timed runs")->capture_default_str();
  bench_extract->add_option("--image", bench_image,
                            "image to extract (default: a procedural street image)");
  std::vector<std::string> bench_sets;
  AddSetOption(bench_extract, &bench_sets);
  bool bench_synthetic = false;
  const char* kSyntheticHelp =
      "replace missing weight files by synthetic ones with the official shapes (timings only; "
      "the results mean nothing)";
  bench_extract->add_flag("--synthetic-weights", bench_synthetic, kSyntheticHelp);
  CLI::App* bench_match = bench->add_subcommand(
      "match", "time per pair of a matcher (2048 keypoints per image) and peak memory");
  std::string bench_image0, bench_image1;
  int bench_match_size = -1, bench_keypoints = 2048, bench_match_repeat = 5;
  bench_match->add_option("--method", bench_method, "method name")->required();
  bench_match->add_option("--size", bench_match_size,
                          "long side in px (default: the method's reference, 1600; LoFTR 1024)");
  bench_match->add_option("--keypoints", bench_keypoints, "keypoints per image (LoFTR: matches)")
      ->capture_default_str();
  bench_match->add_option("--repeat", bench_match_repeat, "timed runs")->capture_default_str();
  bench_match->add_option("--image0", bench_image0, "first image (default: a procedural facade)");
  bench_match->add_option("--image1", bench_image1, "second image (default: a procedural view)");
  AddSetOption(bench_match, &bench_sets);
  bench_match->add_flag("--synthetic-weights", bench_synthetic, kSyntheticHelp);

  // compare
  CLI::App* compare = app.add_subcommand(
      "compare", "one table (and one error-curve plot) across the results of several evals");
  std::vector<std::string> compare_dirs;
  std::string compare_format = "md", compare_out, compare_plot;
  compare->add_option("dirs", compare_dirs, "result folders (each with summary.json, pairs.jsonl)")
      ->required();
  compare->add_option("--format", compare_format, "md or csv")
      ->check(CLI::IsMember({"md", "csv"}))
      ->capture_default_str();
  compare->add_option("--out", compare_out, "write the table to this file instead of stdout");
  compare->add_option("--plot", compare_plot,
                      "PNG of every method's cumulative error curve (default: beside --out, "
                      "or compare.png)");

  // demo
  CLI::App* demo = app.add_subcommand(
      "demo", "generate the built-in procedural dataset and compare every available method");
  std::string demo_out;
  bool demo_keep = false;
  int demo_max = 0;
  uint64_t demo_seed = 0;
  demo->add_option("--out", demo_out, "keep data and results in this folder");
  demo->add_flag("--keep", demo_keep, "keep the temporary folder");
  demo->add_option("--max-pairs", demo_max, "evaluate only the first N pairs")->capture_default_str();
  demo->add_option("--seed", demo_seed, "seed of the procedural scene")->capture_default_str();

  CLI11_PARSE(app, argc, argv);
  if (quiet) SetLogLevel(LogLevel::kWarning);
  if (!weights_dir.empty()) SetWeightsDir(weights_dir);
  if (threads < 0) ThrowError("--threads: expected a positive count");
  SetTorchThreads(threads);
  tum.method_settings = ParseSets(tum_sets);
  hp.method_settings = ParseSets(hp_sets);
  md.method_settings = ParseSets(md_sets);
  lo.method_options.settings = ParseSets(lo_sets);

  if (eval_tum->parsed()) return RunEvalTum(tum, tum_out, tum_viz);
  if (eval_hp->parsed()) return RunEvalHPatches(hp, hp_out, hp_viz);
  if (eval_md->parsed()) return RunEvalMegaDepth(md, md_out, md_viz);
  if (weights_list->parsed()) {
    std::cout << WeightsListTable();
    return 0;
  }
  if (weights_verify->parsed()) {
    std::string report;
    const int rc = WeightsVerify(&report);
    std::cout << report;
    return rc;
  }
  if (weights_fetch->parsed()) {
    WeightsFetch(fetch_name);
    std::cout << "stored " << ResolveWeights(fetch_name) << "\n";
    return 0;
  }
  if (extract->parsed()) {
    const ExtractReport report = RunCitygmlExtract(ex);
    std::cout << report.Format();
    return report.ok() ? 0 : 1;
  }
  if (pairs_cmd->parsed()) {
    ps.visible_measure = ParseVisibleMeasure(ps_measure);
    const PairSelectionReport r = RunPairsSelection(ps);
    std::cout << "pairs: " << r.pairs.size() << " of " << r.num_facades << " facades x "
              << r.num_cameras << " cameras; rejected: " << r.rejected_behind << " behind, "
              << r.rejected_distance << " too far, " << r.rejected_angle << " too oblique, "
              << r.rejected_visible << " too little visible, " << r.rejected_occluded
              << " occluded\nwrote " << ps.out_file << "\n";
    return 0;
  }
  if (localize->parsed()) {
    if (!prior.empty()) {
      lo.has_prior = true;
      lo.prior_position = Eigen::Vector3d(prior[0], prior[1], prior[2]);
    }
    lo.feature_cache_dir = DefaultFeatureCacheDir();
    const LocalizeResult r = Localize(lo);
    std::cout << r.ToJson().dump(2) << "\n";
    if (!r.success) {
      std::fprintf(stderr, "citymatch: cannot localize %s: %s\n", lo.image_path.c_str(),
                   r.reason.c_str());
      return 3;
    }
    if (!lo.out_file.empty()) std::cout << "wrote " << lo.out_file << "\n";
    return 0;
  }
  if (bench_extract->parsed()) {
    UseSyntheticWeightsWhenMissing(bench_synthetic);
    return RunBenchExtract(bench_method, bench_size, bench_repeat, bench_image, bench_sets);
  }
  if (bench_match->parsed()) {
    UseSyntheticWeightsWhenMissing(bench_synthetic);
    return RunBenchMatch(bench_method, bench_match_size, bench_keypoints, bench_match_repeat,
                         bench_image0, bench_image1, bench_sets);
  }
  if (compare->parsed()) return RunCompare(compare_dirs, compare_format, compare_out, compare_plot);
  if (methods->parsed()) return RunMethods();
  if (synth->parsed()) {
    if (synth_procedural == !synth_from.empty()) {
      ThrowError("synth: give exactly one of --from PAIRS_FILE or --procedural");
    }
    if (synth_procedural) {
      SynthProceduralOptions o;
      o.out_dir = synth_out;
      o.seed = synth_seed;
      PrintSynthReport(SynthesizeProcedural(o));
    } else {
      SynthFromPairsOptions o;
      o.pairs_file = synth_from;
      o.out_dir = synth_out;
      o.max_pairs = synth_max;
      o.seed = synth_seed;
      o.min_coverage = synth_cov;
      PrintSynthReport(SynthesizeFromPairs(o));
    }
    return 0;
  }
  if (demo->parsed()) return RunDemo(demo_out, demo_keep, demo_max, demo_seed);
  return 0;
}

}  // namespace citymatch
