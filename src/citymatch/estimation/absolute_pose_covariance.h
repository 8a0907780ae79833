#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// First-order uncertainty of an absolute pose from its 2D-3D inliers.
//
// Parameters (the order of the 6x6 covariance): a left rotation perturbation
// w (radians, camera axes: R = exp([w]x) R0) followed by the camera centre
// C (metres, world axes). The centre is used instead of the translation
// because t = -R C mixes the rotation uncertainty times the distance into
// the translation, while the centre's block reads directly as "where is the
// camera, to how many metres". The world points are centred by their mean
// before anything is computed, so the Jacobian never sees 1e6-sized
// coordinates.
//
// Residuals are in pinhole pixels: with lens distortion, the observations are
// undistorted first (locally the distortion is a near-identity map, so pixel
// noise carries over).
struct PoseCovarianceReport {
  bool valid = false;
  std::string failure;  // why, when !valid
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  int num_points = 0;
  double rmse_px = 0.0;   // sqrt(RSS / n), n = number of points
  double sigma_px = 0.0;  // sqrt(RSS / (2n - 6)), the noise estimate the covariance uses
  // Condition number of J^T J after scaling each parameter to unit diagonal
  // (so metres vs radians do not count as ill-conditioning).
  double condition = 0.0;
  Eigen::Vector3d center_std_m = Eigen::Vector3d::Zero();  // sqrt of the diagonal
  Eigen::Vector3d rotation_std_deg = Eigen::Vector3d::Zero();
};

// sigma^2 = RSS / (2n - 6), covariance = sigma^2 (J^T J)^-1 with J the
// Jacobian of the stacked reprojection residuals at `cam_from_world`.
// Invalid (with a reason) for fewer than 4 points, points behind the camera,
// a singular or non-finite J^T J.
PoseCovarianceReport EstimatePoseCovariance(const std::vector<Eigen::Vector2d>& points2d,
                                            const std::vector<Eigen::Vector3d>& points3d,
                                            const Camera& camera, const Rigid3d& cam_from_world);

// Levenberg-Marquardt on the same parameters and residuals, so that the
// covariance is evaluated at the least-squares minimum it assumes. Returns
// the refined pose (the input when no step lowers the cost).
Rigid3d RefineAbsolutePose(const std::vector<Eigen::Vector2d>& points2d,
                           const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                           const Rigid3d& cam_from_world, int max_iterations = 30);

}  // namespace citymatch
