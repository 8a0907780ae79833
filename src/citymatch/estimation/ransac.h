#pragma once

#include <string>
#include <vector>

namespace citymatch {

// The robust estimator behind every model (homography, relative pose,
// absolute pose): OpenCV's RANSAC (the reference pipelines' choice) or
// OpenCV's USAC with MAGSAC++ scoring.
enum class RobustEstimator { kRansac, kMagsac };

// "opencv" -> kRansac, "magsac" -> kMagsac; Error listing the names otherwise.
RobustEstimator ParseRobustEstimator(const std::string& name);
std::string RobustEstimatorName(RobustEstimator estimator);
const std::vector<std::string>& RobustEstimatorNames();

// One set of robust-estimation options for every model (as PoseLib's
// RansacOptions). Each model's options start from its reference values.
struct RansacOptions {
  RobustEstimator estimator = RobustEstimator::kRansac;
  double max_error = 1.0;  // inlier threshold, px
  int max_iterations = 1000;
  double confidence = 0.99;
  // Local optimisation: refit the model on the inliers of the best sample
  // and keep the refit when more correspondences are inliers under it
  // (cheirality included). Off on the reference paths, whose published
  // numbers use OpenCV's model as it is.
  bool local_optimization = false;
  // Levenberg-Marquardt refinement on the inliers of the final model.
  bool refine = false;
};

// What every robust estimate reports besides its model.
struct RansacStats {
  bool success = false;
  std::string failure;            // why, when !success
  std::vector<char> inlier_mask;  // one per correspondence
  int num_inliers = 0;
};

// Error naming the field unless the options are usable.
void CheckRansacOptions(const RansacOptions& options, const std::string& what);

}  // namespace citymatch
