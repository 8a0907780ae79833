#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace citymatch {

// A rigid transform b_from_a: x_b = rotation * x_a + translation. Poses are
// stored as cam_from_world, in double precision (world coordinates are
// projected CRS values of magnitude 1e5-1e7).
struct Rigid3d {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) : rotation(r), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  Rigid3d operator*(const Rigid3d& other) const {
    return Rigid3d(rotation * other.rotation, rotation * other.translation + translation);
  }
  Rigid3d Inverse() const {
    return Rigid3d(rotation.transpose(), -(rotation.transpose() * translation));
  }
  // For cam_from_world: the camera centre in world coordinates, C = -R^T t.
  Eigen::Vector3d Center() const { return -(rotation.transpose() * translation); }
};

// Largest deviation of R^T R from identity and det(R) from 1.
double RotationDefect(const Eigen::Matrix3d& r);
bool IsRotation(const Eigen::Matrix3d& r, double tolerance = 1e-4);

// Angle of R_est^T R_gt in degrees: arccos((tr - 1) / 2), argument clipped
// to [-1, 1].
double RotationErrorDeg(const Eigen::Matrix3d& r_est, const Eigen::Matrix3d& r_gt);

// Angle between two directions in degrees (0 when either is zero).
double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

// Rodrigues vector <-> rotation matrix.
Eigen::Matrix3d RotationFromAngleAxis(const Eigen::Vector3d& rvec);
Eigen::Vector3d AngleAxisFromRotation(const Eigen::Matrix3d& r);

// Rotation whose rows are the camera axes so that the camera at `center`
// looks at `target` with `up` roughly up in the image (image y points down).
Rigid3d LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target,
               const Eigen::Vector3d& up);

}  // namespace citymatch
