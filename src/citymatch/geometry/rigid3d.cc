#include "citymatch/geometry/rigid3d.h"

#include <algorithm>
#include <cmath>

namespace citymatch {

double RotationDefect(const Eigen::Matrix3d& r) {
  const double ortho = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = std::abs(r.determinant() - 1.0);
  return std::max(ortho, det);
}

bool IsRotation(const Eigen::Matrix3d& r, double tolerance) {
  if (!r.allFinite()) return false;
  return RotationDefect(r) <= tolerance;
}

double RotationErrorDeg(const Eigen::Matrix3d& r_est, const Eigen::Matrix3d& r_gt) {
  const double cos = std::clamp(((r_est.transpose() * r_gt).trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(cos) * 180.0 / M_PI;
}

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double na = a.norm(), nb = b.norm();
  if (na == 0.0 || nb == 0.0) return 0.0;
  const double cos = std::clamp(a.dot(b) / (na * nb), -1.0, 1.0);
  return std::acos(cos) * 180.0 / M_PI;
}

Eigen::Matrix3d RotationFromAngleAxis(const Eigen::Vector3d& rvec) {
  const double angle = rvec.norm();
  if (angle < 1e-300) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, rvec / angle).toRotationMatrix();
}

Eigen::Vector3d AngleAxisFromRotation(const Eigen::Matrix3d& r) {
  const Eigen::AngleAxisd aa(r);
  return aa.axis() * aa.angle();
}

Rigid3d LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target,
               const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - center).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();  // image right
  const Eigen::Vector3d y = z.cross(x);                // image down
  Eigen::Matrix3d r;
  r.row(0) = x.transpose();
  r.row(1) = y.transpose();
  r.row(2) = z.transpose();
  return Rigid3d(r, -(r * center));
}

}  // namespace citymatch
