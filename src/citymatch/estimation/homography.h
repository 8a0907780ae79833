#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "citymatch/estimation/ransac.h"
#include "citymatch/geometry/homography_math.h"

namespace citymatch {

// Robust homography estimation as glue-factory's OpenCV estimator:
// cv::findHomography with RANSAC (or USAC_MAGSAC), 3 px, 3000 iterations,
// confidence 0.995. local_optimization and refine are not used.
struct HomographyOptions {
  RansacOptions ransac{RobustEstimator::kRansac, 3.0, 3000, 0.995};
};

// inlier_mask: one per correspondence; all 0 on failure.
struct HomographyReport : RansacStats {
  // x1 ~ H x0; identity when !success (as glue-factory returns).
  Eigen::Matrix3d image1_from_image0 = Eigen::Matrix3d::Identity();
};

// Weighted DLT on all correspondences, numerically as kornia's
// find_homography_dlt (solver "lu") that glue-factory's eval uses: Hartley
// normalisation of both point sets (mean distance sqrt(2)), M = A^T W A with
// two rows per match, h = M^-1 * ones (not the smallest singular vector),
// de-normalised and divided by H(2,2) + 1e-8. Fewer than 4 correspondences,
// mismatched sizes or a singular system give failure.
HomographyReport EstimateHomographyDlt(const std::vector<Eigen::Vector2d>& points0,
                                       const std::vector<Eigen::Vector2d>& points1,
                                       const std::vector<double>& weights);

// cv::findHomography (RANSAC or USAC_MAGSAC) on float32 points, as
// glue-factory passes them. Fewer than 4 correspondences, an OpenCV error or
// an empty result give failure, never an exception.
HomographyReport EstimateHomographyRobust(const std::vector<Eigen::Vector2d>& points0,
                                          const std::vector<Eigen::Vector2d>& points1,
                                          const HomographyOptions& options);

}  // namespace citymatch
