#pragma once

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/features/features.h"
#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/matches.h"

namespace citymatch {

struct MethodOptions {
  int resize = 1600;            // side length in px for both images; <= 0 keeps the size
  ResizeSide resize_side = ResizeSide::kLong;  // HPatches resizes the short side
  int max_keypoints = 2048;
  bool black_white_mask = true; // classical extractors skip pure black/white areas
  double ratio = 0.7;           // sift+flann ratio test
  double nn_ratio = 0.0;        // superpoint+nn / disk+nn ratio test (<= 0: off, glue-factory)
  double nn_distance = 0.0;     // their L2 descriptor distance threshold (<= 0: off)
  // The CLI's `--set KEY=VALUE` overrides of a method's reference settings
  // (e.g. matcher.depth_confidence=0.95). CreateMethod rejects keys the
  // method does not know, listing those it does.
  std::map<std::string, std::string> settings;
};

// Parses "KEY=VALUE" into options->settings (Error naming the bad text).
void AddMethodSetting(const std::string& key_value, MethodOptions* options);

// The reference resize of a method on a benchmark ("tum", "megadepth",
// "hpatches"; PROTOCOLS.md): long side 1600 px, 1024 for LoFTR (and for
// disk+lightglue on the camera-to-texture pairs); HPatches short side 480.
int ReferenceResize(const std::string& method, const std::string& benchmark);

// Ground truth of a pair, for methods that are defined from it (oracle).
struct PairGroundTruth {
  const TexturedFace* face = nullptr;
  int texture_width = 0;
  int texture_height = 0;
  Camera camera;  // intrinsics, distortion and size of image 1
  Rigid3d cam_from_world;
};

// The correspondences of one pair, in the ORIGINAL resolution of each image.
struct PairMatches {
  std::vector<Eigen::Vector2d> keypoints0;
  std::vector<Eigen::Vector2d> keypoints1;
  // Resize scales (new / original) the method applied to each image.
  double scale0_x = 1.0, scale0_y = 1.0, scale1_x = 1.0, scale1_y = 1.0;
  // Original image sizes (set by the benchmarks' MatchImagePair).
  int width0 = 0, height0 = 0, width1 = 0, height1 = 0;
  Matches matches;
  double extract_seconds = 0.0;
  double match_seconds = 0.0;
};

// A named matching method (`sift+flann`, `orb+nn`, ...). Sparse methods
// extract per image (so a texture paired with many images is extracted once)
// and match per pair; other methods only implement MatchPair.
class Method {
 public:
  virtual ~Method() = default;
  virtual std::string name() const = 0;
  virtual bool sparse() const { return true; }
  virtual bool needs_ground_truth() const { return false; }

  // Features of an 8-bit RGB image, keypoints in its original resolution.
  virtual Features Extract(const cv::Mat& rgb_u8) const;
  virtual Matches MatchFeatures(const Features& f0, const Features& f1) const;

  // Whole pair. The default extracts both images and matches them.
  virtual PairMatches MatchPair(const cv::Mat& rgb0, const cv::Mat& rgb1,
                                const PairGroundTruth* gt) const;
};

// The preprocessing every per-image method shares: checks the 8-bit input
// (naming the method), expands gray to RGB and applies the glue-factory
// resize of `options` to the float image.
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
  std::vector<std::string> weights;  // weight-manifest names it loads (extractor, matcher)
  std::vector<std::string> settings;  // keys `--set` accepts, with their defaults "key=value"
};

using MethodSettings = std::map<std::string, std::string>;
// For `bench match --synthetic-weights`: a weight file that is missing is
// replaced by deterministic weights with the official shapes (a warning says
// so). Timings only; never for results.
void UseSyntheticWeightsWhenMissing(bool on);

// The weight-manifest names a method loads (empty when it needs none);
// `settings` can change them (superpoint+superglue matcher.weights=indoor).
std::vector<std::string> MethodWeights(const std::string& method,
                                       const MethodSettings& settings = {});
// The "weights" entry of summary.json: one WeightsSummaryEntry per file.
nlohmann::json MethodWeightsSummary(const std::string& method, const MethodSettings& settings = {});
// True when any weight file the method loads is a known reconstruction.
bool MethodUsesReconstructedWeights(const std::string& method,
                                    const MethodSettings& settings = {});

std::vector<MethodInfo> ListMethods();
// Throws Error for an unknown method (listing the known ones).
std::unique_ptr<Method> CreateMethod(const std::string& name, const MethodOptions& options = {});

}  // namespace citymatch
