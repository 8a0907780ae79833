// citymatch bench extract | match | render | facades
#include <cstdio>
#include <ctime>
#include <iostream>
#include <memory>
#include <opencv2/core.hpp>

#include "citymatch/apps/commands.h"
#include "citymatch/citygml/json_input.h"
#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/facade_set.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/eval/bench.h"
#include "citymatch/localization/localize_internal.h"
#include "citymatch/rendering/renderer.h"

namespace citymatch {
namespace {

// Flags both bench commands share; --method and --set bind to one variable
// for both, as only one command runs.
struct BenchState {
  BenchExtractOptions extract;
  BenchMatchOptions match;
  std::string method;
  std::vector<std::string> sets;
  bool synthetic_weights = false;
  std::string json_file;  // --json FILE
};

constexpr const char* kSyntheticHelp =
    "replace missing weight files by synthetic ones with the official shapes (timings only; "
    "the results mean nothing)";

// Both bench commands: the shared flags into their options, then the
// measurement's report.
template <typename Options, typename Result>
int RunBench(const BenchState& s, Options o, Result (*bench)(const Options&),
             std::string (*format)(const Result&), nlohmann::json (*to_json)(const Result&)) {
  UseSyntheticWeightsWhenMissing(s.synthetic_weights);
  o.method = s.method;
  o.settings = ParseSets(s.sets);
  const Result r = bench(o);
  std::cout << format(r);
  if (!s.json_file.empty()) {
    nlohmann::json j = to_json(r);
    j["synthetic_weights"] = s.synthetic_weights;
    WriteFileAtomic(s.json_file, j.dump(2) + "\n");
    std::cout << "wrote " << s.json_file << "\n";
  }
  return 0;
}

struct BenchRenderOptions {
  std::string data = "../shared/data/tum_facade";
  std::string pairs = "pairs_offline.txt";
  int size = 1600;
  int repeat = 5;
};

// Renders the whole facades folder from the first pair's ground-truth pose,
// the camera scaled to `size` px on its long side; level-0 sampling (what
// synth draws) is the baseline of the same run.
int RunBenchRender(const BenchRenderOptions& o) {
  const TumDataset data = LoadTumDataset(o.data, o.pairs, 1);
  const TumPair& pair = data.pairs.at(0);
  const cv::Size full = ImageSizeOf(data.CameraImagePath(pair));
  const double s = static_cast<double>(o.size) / std::max(full.width, full.height);
  Camera camera;
  camera.K = pair.K;
  camera.K.row(0) *= s;
  camera.K.row(1) *= s;
  camera.K(0, 2) = (pair.K(0, 2) + 0.5) * s - 0.5;
  camera.K(1, 2) = (pair.K(1, 2) + 0.5) * s - 0.5;
  camera.width = static_cast<int>(std::lround(full.width * s));
  camera.height = static_cast<int>(std::lround(full.height * s));
  Timer load;
  const FacadeSet facades = LoadFacadeSet(o.data, /*require_images=*/false);
  const RenderModel model = LoadRenderModel(facades);
  const double load_s = load.ElapsedSeconds();
  int textured = 0;
  for (const RenderFace& f : model.faces()) textured += f.textured();
  RenderOptions mip, level0;
  level0.mipmap = false;
  Rendering r;
  const BenchTimes t_mip =
      TimeRuns(o.repeat, [&] { r = RenderView(model, camera, pair.cam_from_world, mip); });
  Rendering r0;  // kept like `r`, so both allocate alike
  const BenchTimes t_l0 =
      TimeRuns(o.repeat, [&] { r0 = RenderView(model, camera, pair.cam_from_world, level0); });
  std::printf("render %dx%d, %zu faces (%d textured), %d textured pixels; model load %.3f s\n",
              camera.width, camera.height, model.faces().size(), textured,
              cv::countNonZero(r.valid), load_s);
  std::cout << FormatBenchTimes("mip-mapped (trilinear)", t_mip)
            << FormatBenchTimes("level 0 bilinear (baseline)", t_l0);
  std::printf("mip-mapped / baseline: %.2f\n", t_mip.median / t_l0.median);
  return 0;
}

struct BenchFacadesOptions {
  std::string facades;
  std::string cameras;  // priors at these camera centres; default DIR/cameras.txt
  int repeat = 3;
  int priors = 50;
  double prior_radius_m = 20.0;
  double candidate_range_m = 60.0;
};

// Loading a facades folder (texture_coords.json, facades.json, the image
// walk, the index) and localize's candidate selection at priors, through
// the index and by testing every facade.
int RunBenchFacades(const BenchFacadesOptions& o) {
  FacadeSet set;
  // CPU time too: on a shared machine the wall time says as much about the
  // other processes.
  const std::clock_t cpu0 = std::clock();
  const BenchTimes load = TimeRuns(o.repeat, [&] {
    set = FacadeSet();  // one model in memory at a time
    set = LoadFacadeSet(o.facades, /*require_images=*/false);
  });
  const double load_cpu_s =
      static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC / (o.repeat + 1);
  const BenchTimes index = TimeRuns(o.repeat, [&] { BuildFacadeIndex(set); });
  std::printf("facades: %zu (%zu with texture images)\n", set.faces.size(), set.image_paths.size());
  const std::string coords = JoinPath(o.facades, "texture_coords.json");
  const BenchTimes read_coords = TimeRuns(o.repeat, [&] { ReadTextureCoords(coords); });
  const std::string extra = JoinPath(o.facades, "facades.json");
  BenchTimes read_extra;
  if (FileExists(extra)) {
    read_extra = TimeRuns(o.repeat, [&] { ParseJsonInput(extra, ReadFile(extra)); });
  }
  std::cout << FormatBenchTimes("load (texture_coords.json, facades.json, images, index)", load)
            << FormatBenchTimes("  texture_coords.json alone", read_coords)
            << FormatBenchTimes("  facades.json alone", read_extra)
            << FormatBenchTimes("  index build alone", index);
  std::printf("load CPU time (this process, all threads): %.1f ms per load\n", 1e3 * load_cpu_s);
  const std::string cameras_file =
      o.cameras.empty() ? JoinPath(o.facades, "cameras.txt") : o.cameras;
  if (FileExists(cameras_file) && o.priors > 0) {
    const std::vector<CameraListEntry> cams = ReadCameraList(cameras_file);
    LocalizeOptions lo;
    lo.has_prior = true;
    lo.prior_radius_m = o.prior_radius_m;
    lo.candidate_range_m = o.candidate_range_m;
    const size_t step = std::max<size_t>(1, cams.size() / o.priors);
    for (CandidateSearch search : {CandidateSearch::kIndex, CandidateSearch::kBruteForce}) {
      long long tested = 0, found = 0;
      int runs = 0;
      Timer t;
      for (size_t c = 0; c < cams.size() && runs < o.priors; c += step, ++runs) {
        lo.prior_position = cams[c].cam_from_world.Center();
        const localize_internal::Candidates cand =
            localize_internal::SelectCandidates(set, lo, search);
        tested += cand.facades_tested;
        found += static_cast<long long>(cand.names.size());
      }
      std::printf(
          "localize candidates (%s), %d priors: %.3f ms per prior, %.1f facades touched, "
          "%.1f candidates\n",
          search == CandidateSearch::kIndex ? "index" : "brute force", runs,
          runs ? 1e3 * t.ElapsedSeconds() / runs : 0.0, runs ? double(tested) / runs : 0.0,
          runs ? double(found) / runs : 0.0);
    }
  }
  std::printf("peak RSS %.1f MiB\n", PeakRssMiB());
  return 0;
}

}  // namespace

void AddBenchCommands(CLI::App* app, CommandList* commands) {
  auto s = std::make_shared<BenchState>();
  CLI::App* bench = app->add_subcommand("bench", "speed and memory measurements");
  bench->require_subcommand(1);

  CLI::App* extract = bench->add_subcommand("extract", "time per image of an extractor");
  BenchExtractOptions& e = s->extract;
  extract->add_option("--method", s->method, "method name")->required();
  extract->add_option("--size", e.size, "long side in px")
      ->check(AtLeast(1))
      ->capture_default_str();
  extract->add_option("--repeat", e.repeat, "timed runs")->check(AtLeast(1))->capture_default_str();
  extract->add_option("--image", e.image, "image to extract (default: a procedural street image)");
  AddSetOption(extract, &s->sets);
  extract->add_flag("--synthetic-weights", s->synthetic_weights, kSyntheticHelp);
  extract->add_option("--json", s->json_file, "also write the figures as JSON to FILE");

  CLI::App* match = bench->add_subcommand(
      "match", "time per pair of a matcher (2048 keypoints per image) and peak memory");
  BenchMatchOptions& m = s->match;
  match->add_option("--method", s->method, "method name")->required();
  match
      ->add_option("--size", m.size,
                   "long side in px (default: the method's reference, 1600; LoFTR 1024)")
      ->check(AtLeast(1));
  match->add_option("--keypoints", m.keypoints, "keypoints per image (LoFTR: matches)")
      ->check(AtLeast(1))
      ->capture_default_str();
  match->add_option("--repeat", m.repeat, "timed runs")->check(AtLeast(1))->capture_default_str();
  match->add_option("--image0", m.image0, "first image (default: a procedural facade)");
  match->add_option("--image1", m.image1, "second image (default: a procedural view)");
  AddSetOption(match, &s->sets);
  match->add_flag("--synthetic-weights", s->synthetic_weights, kSyntheticHelp);
  match->add_option("--json", s->json_file, "also write the figures as JSON to FILE");

  auto ro = std::make_shared<BenchRenderOptions>();
  CLI::App* render = bench->add_subcommand(
      "render", "time per frame of the model renderer (every facade of a dataset in view)");
  render->add_option("--data", ro->data, "dataset in the seed layout")->capture_default_str();
  render->add_option("--pairs", ro->pairs, "its pairs file (the first pair's camera and pose)")
      ->capture_default_str();
  render->add_option("--size", ro->size, "long side of the render in px")
      ->check(AtLeast(1))
      ->capture_default_str();
  render->add_option("--repeat", ro->repeat, "timed runs")
      ->check(AtLeast(1))
      ->capture_default_str();
  commands->push_back({render, [ro] { return RunBenchRender(*ro); }});
  commands->push_back({extract, [s] {
                         return RunBench(*s, s->extract, BenchExtract, FormatBenchExtract,
                                         BenchExtractJson);
                       }});

  auto fo = std::make_shared<BenchFacadesOptions>();
  CLI::App* facades = bench->add_subcommand(
      "facades", "time to load a facades folder and to find localize's candidates at priors");
  facades->add_option("--facades", fo->facades, "facades folder")->required();
  facades->add_option("--cameras", fo->cameras,
                      "cameras file whose centres are the priors (default: FACADES/cameras.txt)");
  facades->add_option("--repeat", fo->repeat, "timed loads")
      ->check(AtLeast(1))
      ->capture_default_str();
  facades->add_option("--priors", fo->priors, "priors (cameras spread over the list)")
      ->check(AtLeast(0))
      ->capture_default_str();
  facades->add_option("--prior-radius", fo->prior_radius_m, "m")
      ->check(AtLeast(0))
      ->capture_default_str();
  facades->add_option("--candidate-range", fo->candidate_range_m, "m")
      ->check(AtLeast(0))
      ->capture_default_str();
  commands->push_back({facades, [fo] { return RunBenchFacades(*fo); }});
  commands->push_back(
      {match,
       [s] { return RunBench(*s, s->match, BenchMatch, FormatBenchMatch, BenchMatchJson); }});
}

}  // namespace citymatch
