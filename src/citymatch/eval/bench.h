#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/matching/method.h"

namespace citymatch {

// The measurements of `citymatch bench extract|match`.

struct BenchTimes {
  double median = 0, min = 0, max = 0;  // seconds
  size_t runs = 0;
};

// Seconds on a monotonic clock; tests pass a fake one.
using BenchClock = std::function<double()>;
double SteadyClockSeconds();

// One untimed warm-up call (first-call allocations, lazy initialisation),
// then max(1, repeat) timed calls. The median of an even count is the upper
// middle value.
BenchTimes TimeRuns(int repeat, const std::function<void()>& run,
                    const BenchClock& clock = SteadyClockSeconds);

// The process's peak resident memory (getrusage max RSS) in MiB.
double PeakRssMiB();

// "WHAT: median 12.3 ms (min 11.0, max 14.2, 5 runs)\n".
std::string FormatBenchTimes(const std::string& what, const BenchTimes& times);

// A network's useful arithmetic per call (convolutions and matrix products,
// nn/flop_counter) and its throughput at the median time, against the
// machine's sgemm throughput measured in the same process.
struct NetworkThroughput {
  double flops = 0;
  double gflops_per_s = 0;
  double sgemm_gflops_per_s = 0;
};
// Counts in one extra untimed call of `run` (counting slows the ops down).
NetworkThroughput MeasureNetworkThroughput(const std::function<void()>& run,
                                           const BenchTimes& times);
std::string FormatNetworkThroughput(const NetworkThroughput& network);

// A procedural street scene (one pair) in a temporary folder, the bench
// commands' default input; removed with the object.
class BenchScene {
 public:
  BenchScene();
  ~BenchScene();
  BenchScene(const BenchScene&) = delete;
  BenchScene& operator=(const BenchScene&) = delete;

  const std::string& root() const { return root_; }
  const std::string& facade() const { return facade_; }  // the pair's texture
  const std::string& camera() const { return camera_; }  // the pair's camera image

 private:
  std::string root_, facade_, camera_;
};

struct BenchExtractOptions {
  std::string method;
  int size = 1600;  // long side in px
  int repeat = 5;
  std::string image;  // empty: the BenchScene camera image
  MethodSettings settings;
};

struct BenchExtractResult {
  std::string method, image;
  int width = 0, height = 0, size = 0;
  size_t keypoints = 0;
  int threads = 0;  // LibTorch intra-op threads
  BenchTimes times;
  NetworkThroughput network;
  double peak_rss_mib = 0;
};

// Extraction speed of a sparse method per image (2048 keypoints at most).
// Throws Error for a dense method.
BenchExtractResult BenchExtract(const BenchExtractOptions& options);
std::string FormatBenchExtract(const BenchExtractResult& result);

struct BenchMatchOptions {
  std::string method;
  int size = -1;  // long side in px; -1: the method's MegaDepth reference
  int keypoints = 2048;
  int repeat = 5;
  std::string image0, image1;  // both empty: the BenchScene facade and camera image
  MethodSettings settings;
};

struct BenchMatchResult {
  std::string method, image0, image1;
  int width0 = 0, height0 = 0, width1 = 0, height1 = 0, size = 0;
  int threads = 0;
  bool sparse = true;
  size_t keypoints0 = 0, keypoints1 = 0;  // sparse only
  int max_keypoints = 0;
  size_t matches = 0;
  BenchTimes match;  // sparse: the matcher alone; dense: the whole pair
  NetworkThroughput network;
  BenchTimes whole_pair;  // sparse only: extract both + match, repeat / 2 runs
  double peak_rss_mib = 0;
};

// Matching speed per pair: for sparse methods the matcher alone on the
// features of the two images (extracted once, untimed) plus the whole pair;
// for dense ones (LoFTR) the whole pair. Throws Error when only one image
// is given.
BenchMatchResult BenchMatch(const BenchMatchOptions& options);
std::string FormatBenchMatch(const BenchMatchResult& result);

// The results as JSON (`bench --json FILE`), every figure of the report plus
// the sgemm baseline of the same process, the network's share of it, the
// machine and the library versions, so that two runs can be compared.
nlohmann::json BenchTimesJson(const BenchTimes& times);
nlohmann::json BenchExtractJson(const BenchExtractResult& result);
nlohmann::json BenchMatchJson(const BenchMatchResult& result);

}  // namespace citymatch
