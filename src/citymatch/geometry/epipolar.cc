#include "citymatch/geometry/epipolar.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace citymatch {
namespace {
constexpr double kRadToDeg = 180.0 / M_PI;
}  // namespace

Eigen::Matrix3d EssentialFromPose(const Rigid3d& cam1_from_cam0) {
  const Eigen::Vector3d& t = cam1_from_cam0.translation;
  Eigen::Matrix3d tx;
  tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return tx * cam1_from_cam0.rotation;
}

double SymmetricEpipolarDistance(const Eigen::Vector2d& x0, const Eigen::Vector2d& x1,
                                 const Eigen::Matrix3d& E) {
  const Eigen::Vector3d p0 = x0.homogeneous();
  const Eigen::Vector3d p1 = x1.homogeneous();
  const Eigen::Vector3d e_p0 = E * p0;
  const Eigen::Vector3d et_p1 = E.transpose() * p1;
  // The clamp keeps a point on the epipole from dividing by zero; the
  // reference clamps the squared norms at 1e-6.
  const double d0 = std::max(e_p0.x() * e_p0.x() + e_p0.y() * e_p0.y(), 1e-6);
  const double d1 = std::max(et_p1.x() * et_p1.x() + et_p1.y() * et_p1.y(), 1e-6);
  return std::abs(p1.dot(e_p0)) * (1.0 / std::sqrt(d0) + 1.0 / std::sqrt(d1)) / 2.0;
}

double TranslationAngleErrorFolded(const Eigen::Vector3d& t_est, const Eigen::Vector3d& t_gt) {
  const double n = std::max(t_est.norm() * t_gt.norm(), 1e-10);
  const double c = std::clamp(t_est.dot(t_gt) / n, -1.0, 1.0);
  const double e = std::acos(c) * kRadToDeg;
  return std::min(e, 180.0 - e);
}

Eigen::Matrix3d ScaleIntrinsics(const Eigen::Matrix3d& K, double scale_x, double scale_y) {
  Eigen::Matrix3d out = K;
  out.row(0) *= scale_x;
  out.row(1) *= scale_y;
  return out;
}

}  // namespace citymatch
