#pragma once

#include <Eigen/Core>
#include <vector>

namespace citymatch {

// Pinhole camera with OpenCV's radial/tangential distortion
// (k1, k2, p1, p2[, k3[, k4, k5, k6]]); an empty vector means no distortion.
// Pixels follow OpenCV: (0,0) is the centre of the top-left pixel.
struct Camera {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  std::vector<double> distortion;
  int width = 0;
  int height = 0;

  bool HasDistortion() const;
  // Projects a point in camera coordinates (z > 0 expected) to pixels.
  Eigen::Vector2d Project(const Eigen::Vector3d& x_cam) const;
  // Scales the intrinsics after an image resize by (sx, sy) (glue-factory:
  // K' = diag(sx, sy, 1) K).
  Camera Scaled(double sx, double sy) const;
};

}  // namespace citymatch
