#include "citymatch/eval/bench.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/log.h"
#include "citymatch/core/machine.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/eval/run_timing.h"
#include "citymatch/image/image.h"
#include "citymatch/nn/flop_counter.h"
#include "citymatch/nn/torch_threads.h"

namespace citymatch {
namespace {

std::string Format(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string Format(const char* format, ...) {
  va_list args;
  va_start(args, format);
  va_list copy;
  va_copy(copy, args);
  const int n = std::vsnprintf(nullptr, 0, format, copy);
  va_end(copy);
  std::string s(n > 0 ? n : 0, '\0');
  if (n > 0) std::vsnprintf(s.data(), s.size() + 1, format, args);
  va_end(args);
  return s;
}

MethodOptions BenchMethodOptions(int size, int keypoints, const MethodSettings& settings) {
  MethodOptions mo;
  mo.resize = size;
  mo.max_keypoints = keypoints;
  mo.settings = settings;
  return mo;
}

}  // namespace

double SteadyClockSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

BenchTimes TimeRuns(int repeat, const std::function<void()>& run, const BenchClock& clock) {
  run();
  std::vector<double> t;
  for (int r = 0; r < std::max(1, repeat); ++r) {
    const double start = clock();
    run();
    t.push_back(clock() - start);
  }
  std::sort(t.begin(), t.end());
  return {t[t.size() / 2], t.front(), t.back(), t.size()};
}

double PeakRssMiB() {
  struct rusage usage;
  ::getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // Linux reports KiB
}

std::string FormatBenchTimes(const std::string& what, const BenchTimes& t) {
  return Format("%s: median %.1f ms (min %.1f, max %.1f, %zu runs)\n", what.c_str(), 1e3 * t.median,
                1e3 * t.min, 1e3 * t.max, t.runs);
}

NetworkThroughput MeasureNetworkThroughput(const std::function<void()>& run,
                                           const BenchTimes& times) {
  NetworkThroughput n;
  {
    FlopCounter counter;
    run();
    n.flops = counter.flops();
  }
  n.sgemm_gflops_per_s = MeasureSgemmGflops();
  n.gflops_per_s = n.flops / times.median / 1e9;
  return n;
}

std::string FormatNetworkThroughput(const NetworkThroughput& n) {
  return Format("network: %.2f GFLOP per call (convolutions and matrix products), %.1f GFLOP/s\n",
                n.flops / 1e9, n.gflops_per_s) +
         Format(
             "machine sgemm (LibTorch, 1024^3, same run): %.1f GFLOP/s; network at %.0f %% of "
             "it\n",
             n.sgemm_gflops_per_s, 100.0 * n.gflops_per_s / n.sgemm_gflops_per_s);
}

BenchScene::BenchScene() {
  char tmpl[] = "/tmp/citymatch-bench-XXXXXX";
  if (::mkdtemp(tmpl) == nullptr) ThrowError("bench: cannot create a temporary folder in /tmp");
  root_ = tmpl;
  SynthProceduralOptions so;
  so.out_dir = root_;
  so.max_pairs = 1;
  // The scene's own report would drown the measurements.
  const LogLevel level = GetLogLevel();
  SetLogLevel(LogLevel::kWarning);
  try {
    SynthesizeProcedural(so);
  } catch (...) {
    SetLogLevel(level);
    std::error_code ec;
    std::filesystem::remove_all(root_, ec);
    throw;
  }
  SetLogLevel(level);
  const std::vector<TumPair> pairs = ReadTumPairs(JoinPath(root_, "pairs.txt"));
  if (pairs.empty()) ThrowError("bench: the procedural scene has no pairs");
  facade_ = JoinPath(root_, pairs.front().facade_path);
  camera_ = JoinPath(root_, pairs.front().image_path);
}

BenchScene::~BenchScene() {
  std::error_code ec;
  std::filesystem::remove_all(root_, ec);
}

BenchExtractResult BenchExtract(const BenchExtractOptions& options) {
  BenchExtractResult r;
  r.method = options.method;
  r.image = options.image;
  r.size = options.size;
  std::unique_ptr<BenchScene> scene;
  if (r.image.empty()) {
    scene = std::make_unique<BenchScene>();
    r.image = scene->camera();
  }
  const cv::Mat rgb = LoadImageRGB(r.image);
  r.width = rgb.cols;
  r.height = rgb.rows;
  const std::unique_ptr<Method> method =
      CreateMethod(options.method, BenchMethodOptions(options.size, 2048, options.settings));
  if (!method->sparse()) {
    ThrowError("bench extract: " + options.method + " does not extract per image");
  }
  const auto run = [&] { r.keypoints = method->Extract(rgb).size(); };
  r.times = TimeRuns(options.repeat, run);
  r.threads = TorchThreads();
  r.network = MeasureNetworkThroughput(run, r.times);
  r.peak_rss_mib = PeakRssMiB();
  return r;
}

std::string FormatBenchExtract(const BenchExtractResult& r) {
  return Format("method %s  image %s (%dx%d) resized to long side %d  keypoints %zu  threads %d\n",
                r.method.c_str(), r.image.c_str(), r.width, r.height, r.size, r.keypoints,
                r.threads) +
         FormatBenchTimes("extract per image", r.times) + FormatNetworkThroughput(r.network) +
         Format("peak memory (max RSS): %.1f MiB\n", r.peak_rss_mib);
}

BenchMatchResult BenchMatch(const BenchMatchOptions& options) {
  BenchMatchResult r;
  r.method = options.method;
  r.image0 = options.image0;
  r.image1 = options.image1;
  r.max_keypoints = options.keypoints;
  std::unique_ptr<BenchScene> scene;
  if (r.image0.empty() != r.image1.empty()) {
    ThrowError("bench match: give both --image0 and --image1");
  }
  if (r.image0.empty()) {
    scene = std::make_unique<BenchScene>();
    r.image0 = scene->facade();
    r.image1 = scene->camera();
  }
  r.size =
      options.size < 0 ? ReferenceResize(options.method, Benchmark::kMegadepth1500) : options.size;
  const cv::Mat rgb0 = LoadImageRGB(r.image0), rgb1 = LoadImageRGB(r.image1);
  r.width0 = rgb0.cols;
  r.height0 = rgb0.rows;
  r.width1 = rgb1.cols;
  r.height1 = rgb1.rows;
  const std::unique_ptr<Method> method =
      CreateMethod(options.method, BenchMethodOptions(r.size, options.keypoints, options.settings));
  r.threads = TorchThreads();
  r.sparse = method->sparse();
  if (r.sparse) {
    const Features f0 = method->Extract(rgb0), f1 = method->Extract(rgb1);
    r.keypoints0 = f0.size();
    r.keypoints1 = f1.size();
    const auto run = [&] { r.matches = method->MatchFeatures(f0, f1).size(); };
    r.match = TimeRuns(options.repeat, run);
    r.network = MeasureNetworkThroughput(run, r.match);
    r.whole_pair =
        TimeRuns(std::max(1, options.repeat / 2), [&] { method->MatchPair(rgb0, rgb1, nullptr); });
  } else {
    const auto run = [&] { r.matches = method->MatchPair(rgb0, rgb1, nullptr).matches.size(); };
    r.match = TimeRuns(options.repeat, run);
    r.network = MeasureNetworkThroughput(run, r.match);
  }
  r.peak_rss_mib = PeakRssMiB();
  return r;
}

std::string FormatBenchMatch(const BenchMatchResult& r) {
  std::string s =
      Format("method %s  images %s (%dx%d), %s (%dx%d) resized to long side %d  threads %d\n",
             r.method.c_str(), r.image0.c_str(), r.width0, r.height0, r.image1.c_str(), r.width1,
             r.height1, r.size, r.threads);
  if (r.sparse) {
    s += Format("keypoints %zu / %zu (at most %d per image)\n", r.keypoints0, r.keypoints1,
                r.max_keypoints);
  }
  s += Format("matches %zu\n", r.matches);
  s += FormatBenchTimes(
      r.sparse ? "match per pair (matcher only)" : "match per pair (dense, whole pair)", r.match);
  s += FormatNetworkThroughput(r.network);
  if (r.sparse) s += FormatBenchTimes("whole pair (extract both + match)", r.whole_pair);
  return s + Format("peak memory (max RSS): %.1f MiB\n", r.peak_rss_mib);
}

nlohmann::json BenchTimesJson(const BenchTimes& t) {
  return {{"median_s", t.median}, {"min_s", t.min}, {"max_s", t.max}, {"runs", t.runs}};
}

namespace {

nlohmann::json NetworkJson(const NetworkThroughput& n) {
  nlohmann::json j = {{"flops", n.flops},
                      {"gflops_per_s", n.gflops_per_s},
                      {"sgemm_gflops_per_s", n.sgemm_gflops_per_s}};
  j["share_of_sgemm"] = n.sgemm_gflops_per_s > 0
                            ? nlohmann::json(n.gflops_per_s / n.sgemm_gflops_per_s)
                            : nlohmann::json(nullptr);
  return j;
}

nlohmann::json Environment(int threads) {
  return {{"threads", threads},
          {"machine", {{"cpu", CpuModel()}, {"cores", CpuCores()}}},
          {"versions", LibraryVersionsJson()}};
}

}  // namespace

nlohmann::json BenchExtractJson(const BenchExtractResult& r) {
  nlohmann::json j = {{"bench", "extract"},
                      {"method", r.method},
                      {"image", r.image},
                      {"width", r.width},
                      {"height", r.height},
                      {"size", r.size},
                      {"keypoints", r.keypoints},
                      {"extract", BenchTimesJson(r.times)},
                      {"network", NetworkJson(r.network)},
                      {"peak_rss_mib", r.peak_rss_mib}};
  j.update(Environment(r.threads));
  return j;
}

nlohmann::json BenchMatchJson(const BenchMatchResult& r) {
  nlohmann::json j = {{"bench", "match"},
                      {"method", r.method},
                      {"image0", r.image0},
                      {"image1", r.image1},
                      {"width0", r.width0},
                      {"height0", r.height0},
                      {"width1", r.width1},
                      {"height1", r.height1},
                      {"size", r.size},
                      {"sparse", r.sparse},
                      {"matches", r.matches},
                      {"match", BenchTimesJson(r.match)},
                      {"network", NetworkJson(r.network)},
                      {"peak_rss_mib", r.peak_rss_mib}};
  if (r.sparse) {
    j["keypoints0"] = r.keypoints0;
    j["keypoints1"] = r.keypoints1;
    j["max_keypoints"] = r.max_keypoints;
    j["whole_pair"] = BenchTimesJson(r.whole_pair);
  }
  j.update(Environment(r.threads));
  return j;
}

}  // namespace citymatch
