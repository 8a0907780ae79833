#pragma once

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/core/benchmark.h"
#include "citymatch/features/feature_extractor.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/feature_matcher.h"

namespace citymatch {

using MethodSettings = std::map<std::string, std::string>;

// What a protocol (not the method) decides about a run of a method: the
// resize, the keypoint budget and the classical mask. Everything else is a
// component setting, changed with `settings` (`--set KEY=VALUE`).
struct MethodOptions {
  int resize = 1600;                           // px; <= 0 keeps the size
  ResizeSide resize_side = ResizeSide::kLong;  // HPatches resizes the short side
  // Goes to the extractor's max_keypoints (a dense matcher's max_matches)
  // unless a setting overrides it.
  int max_keypoints = 2048;
  bool black_white_mask = true;  // classical extractors skip pure black/white areas
  // false: the resize is kornia's, bit for bit (nn/kornia_resize.h; eval's
  // default, so the numbers equal the seed pipeline's); true: OpenCV's
  // sepFilter2D + INTER_LINEAR, the same filter and sampling up to float
  // rounding and 2-6x faster here (localize's default, --fast-resize).
  bool fast_resize = false;
  // Overrides of the method's reference settings (e.g.
  // matcher.depth_confidence=0.95); CreateMethod rejects keys the method
  // does not have, listing those it has.
  MethodSettings settings;
};

// Parses "KEY=VALUE" into options->settings (Error naming the bad text).
void AddMethodSetting(const std::string& key_value, MethodOptions* options);

// The method's reference resize on a benchmark (its registry entry;
// PROTOCOLS.md): long side 1600 px, 1024 for LoFTR (and disk+lightglue on
// the camera-to-texture pairs); HPatches short side 480.
int ReferenceResize(const std::string& method, Benchmark benchmark);

// The MethodOptions a benchmark's protocol runs `method` with: its
// reference resize and the protocol's side, keypoint budget and mask
// (camera-to-texture: long side, 2048, mask; HPatches: short side 480, 1024,
// no mask; MegaDepth-1500: long side, 2048, no mask).
MethodOptions ProtocolMethodOptions(const std::string& method, Benchmark benchmark);

// A named method (`sift+flann`, `superpoint+lightglue`, `loftr`): a
// FeatureExtractor and a FeatureMatcher, or one DenseMatcher, as its
// registry entry composes them. Sparse methods extract per image (a texture
// paired with many images is extracted once) and match per pair.
class Method {
 public:
  Method(std::string name, std::unique_ptr<FeatureExtractor> extractor,
         std::unique_ptr<FeatureMatcher> matcher);
  Method(std::string name, std::unique_ptr<DenseMatcher> dense, bool needs_ground_truth);

  const std::string& name() const { return name_; }
  bool sparse() const { return dense_ == nullptr; }
  bool needs_ground_truth() const { return needs_ground_truth_; }

  // Sparse methods only (Error otherwise).
  Features Extract(const cv::Mat& rgb_u8) const;
  Matches MatchFeatures(const Features& f0, const Features& f1) const;
  // The same from OpenCV random state `rng_state` for matchers that draw
  // from it (FLANN; rng_stream.h); others ignore it.
  Matches MatchFeatures(const Features& f0, const Features& f1, uint64_t rng_state) const;
  // The random draws matching n0 x n1 features takes (0: the matcher draws
  // none, or runs from a fresh state per pair).
  uint64_t RngDraws(size_t n0, size_t n1) const;
  bool UsesRngStream() const { return RngDraws(2, 2) > 0; }
  // Whole pair: extract both and match, or the dense matcher.
  PairMatches MatchPair(const cv::Mat& rgb0, const cv::Mat& rgb1, const PairGroundTruth* gt) const;

 private:
  std::string name_;
  std::unique_ptr<FeatureExtractor> extractor_;
  std::unique_ptr<FeatureMatcher> matcher_;
  std::unique_ptr<DenseMatcher> dense_;
  bool needs_ground_truth_ = false;
};

// The preprocessing every per-image extractor shares: checks the 8-bit
// input (naming the method), expands gray to RGB and applies the
// glue-factory resize of `options` to the float image.
ResizedImage PrepareForExtraction(const std::string& method, const cv::Mat& rgb_u8,
                                  const MethodOptions& options);
// Maps keypoints found on `resized` back to the original image and records
// its size and the scales.
void ToOriginalImage(const ResizedImage& resized, const cv::Mat& original, Features* features);

struct MethodInfo {
  std::string name;
  std::string description;
  bool available = true;
  std::string missing_reason;
  std::vector<std::string> weights;   // weight-manifest names it loads (extractor, matcher)
  std::vector<std::string> settings;  // keys `--set` accepts with the reference values, "key=value"
  std::string reference;              // the reference sizes per benchmark, for people
};

// For `bench --synthetic-weights`: a weight file that is missing is replaced
// by deterministic weights with the official shapes (a warning says so).
// Timings only; never for results.
void UseSyntheticWeightsWhenMissing(bool on);

// The weight-manifest names a method loads (empty when it needs none);
// `settings` can change them (superpoint+superglue matcher.weights=indoor).
std::vector<std::string> MethodWeights(const std::string& method,
                                       const MethodSettings& settings = {});
// The "weights" entry of summary.json: one WeightsSummaryEntry per file.
nlohmann::json MethodWeightsSummary(const std::string& method, const MethodSettings& settings = {});
// True when any weight file the method loads is a known reconstruction.
bool MethodUsesReconstructedWeights(const std::string& method, const MethodSettings& settings = {});
// Adds summary.json's "weights" (each file the method loaded) and
// "reconstructed_weights" to `summary`, for methods that load weights.
void AddWeightsProvenance(const std::string& method, const MethodSettings& settings,
                          nlohmann::json* summary);

// Every setting of the method as it runs with `options` ("key=value", exact
// numbers), after the protocol's budget, the reference configuration and
// the overrides: what summary.json records as "method_config".
std::vector<std::string> ResolvedMethodSettings(const std::string& method,
                                                const MethodOptions& options);
// A stable description of everything a method's features and matches depend
// on (name, weights' checksums, preprocessing, every resolved setting), for
// cache and record keys.
std::string MethodConfigString(const std::string& method, const MethodOptions& options);

std::vector<MethodInfo> ListMethods();
// Throws Error for an unknown method (listing the known ones), an unknown
// or bad setting (naming it), or missing weights (naming file, folders, URL).
std::unique_ptr<Method> CreateMethod(const std::string& name, const MethodOptions& options = {});

}  // namespace citymatch
