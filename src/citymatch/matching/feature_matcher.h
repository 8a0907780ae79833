#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/features/features.h"
#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/matching/matches.h"

namespace citymatch {

// The second half of a sparse method: matches between the features of two
// images (as a FeatureExtractor returned them). Thread-safe.
class FeatureMatcher {
 public:
  virtual ~FeatureMatcher() = default;
  virtual Matches Match(const Features& f0, const Features& f1) const = 0;
  // Matchers that draw from OpenCV's global random state (FLANN's kd-trees,
  // see rng_stream.h): the draws matching n0 x n1 features takes (0, the
  // default: none), and the match starting from a given state.
  virtual uint64_t RngDraws(size_t /*n0*/, size_t /*n1*/) const { return 0; }
  virtual Matches MatchFromRngState(const Features& f0, const Features& f1,
                                    uint64_t /*state*/) const {
    return Match(f0, f1);
  }
};

// Ground truth of a pair, for matchers that are defined from it (oracle).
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
  // Original image sizes (set by MatchImagePair).
  int width0 = 0, height0 = 0, width1 = 0, height1 = 0;
  Matches matches;
  double extract_seconds = 0.0;
  double match_seconds = 0.0;
};

// A method that matches a pair of images as a whole (LoFTR, the oracle).
// Thread-safe.
class DenseMatcher {
 public:
  virtual ~DenseMatcher() = default;
  // `gt` is null unless the matcher's registry entry declares that it needs
  // ground truth.
  virtual PairMatches Match(const cv::Mat& rgb0, const cv::Mat& rgb1,
                            const PairGroundTruth* gt) const = 0;
};

}  // namespace citymatch
