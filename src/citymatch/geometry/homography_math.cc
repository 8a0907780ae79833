#include "citymatch/geometry/homography_math.h"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <limits>

namespace citymatch {
namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& x) {
  const Eigen::Vector3d y = h * x.homogeneous();
  return y.head<2>() / y.z();
}

double SymmetricHomographyError(const Eigen::Matrix3d& image1_from_image0,
                                const Eigen::Vector2d& x0, const Eigen::Vector2d& x1) {
  const Eigen::Matrix3d inverse = image1_from_image0.inverse();
  return 0.5 * ((ApplyHomography(image1_from_image0, x0) - x1).norm() +
                (ApplyHomography(inverse, x1) - x0).norm());
}

double HomographyCornerError(const Eigen::Matrix3d& estimate, const Eigen::Matrix3d& ground_truth,
                             int width, int height) {
  const Eigen::Vector2d corners[4] = {
      {0.0, 0.0}, {double(width), 0.0}, {double(width), double(height)}, {0.0, double(height)}};
  double sum = 0.0;
  for (const Eigen::Vector2d& c : corners) {
    sum += (ApplyHomography(estimate, c) - ApplyHomography(ground_truth, c)).norm();
  }
  const double e = sum / 4.0;
  return std::isfinite(e) ? e : kInf;
}

Eigen::Matrix3d ResizeHomography(const Eigen::Matrix3d& image1_from_image0, double scale0_x,
                                 double scale0_y, double scale1_x, double scale1_y) {
  const Eigen::Matrix3d s0 = Eigen::Vector3d(scale0_x, scale0_y, 1.0).asDiagonal();
  const Eigen::Matrix3d s1 = Eigen::Vector3d(scale1_x, scale1_y, 1.0).asDiagonal();
  return s1 * image1_from_image0 * s0.inverse();
}

}  // namespace citymatch
