#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace citymatch {

// Robust homography estimation as glue-factory's OpenCV estimator.
struct HomographyOptions {
  // "opencv": cv::findHomography with RANSAC; "magsac": cv::USAC_MAGSAC.
  std::string estimator = "opencv";
  double ransac_threshold = 3.0;  // reprojection threshold in px
  int max_iterations = 3000;
  double confidence = 0.995;
};

struct HomographyReport {
  bool success = false;
  std::string failure;  // why, when !success
  // x1 ~ H x0; identity when !success (as glue-factory returns).
  Eigen::Matrix3d image1_from_image0 = Eigen::Matrix3d::Identity();
  std::vector<char> inlier_mask;  // one per correspondence; all 0 on failure
  int num_inliers = 0;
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
// an empty result give failure, never an exception. Throws Error for an
// unknown estimator name.
HomographyReport EstimateHomographyRobust(const std::vector<Eigen::Vector2d>& points0,
                                          const std::vector<Eigen::Vector2d>& points1,
                                          const HomographyOptions& options);

// pi(H x) (no epsilon: a point at infinity maps to inf/nan).
Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& x);

// (|pi(H x0) - x1| + |pi(H^-1 x1) - x0|) / 2, glue-factory's
// sym_homography_error.
double SymmetricHomographyError(const Eigen::Matrix3d& image1_from_image0,
                                const Eigen::Vector2d& x0, const Eigen::Vector2d& x1);

// Mean distance between the corners (0,0), (W,0), (W,H), (0,H) of image 0
// mapped by the estimate and by the ground truth (glue-factory's
// homography_corner_error: W and H, not W-1 and H-1). Non-finite results are
// returned as +inf.
double HomographyCornerError(const Eigen::Matrix3d& estimate, const Eigen::Matrix3d& ground_truth,
                             int width, int height);

}  // namespace citymatch
