#include "citymatch/geometry/camera.h"

#include <cmath>

namespace citymatch {

bool Camera::HasDistortion() const {
  for (double d : distortion) {
    if (d != 0.0) return true;
  }
  return false;
}

Eigen::Vector2d Camera::Project(const Eigen::Vector3d& x_cam) const {
  double x = x_cam.x() / x_cam.z();
  double y = x_cam.y() / x_cam.z();
  if (HasDistortion()) {
    auto d = [this](size_t i) { return i < distortion.size() ? distortion[i] : 0.0; };
    const double k1 = d(0), k2 = d(1), p1 = d(2), p2 = d(3), k3 = d(4), k4 = d(5), k5 = d(6),
                 k6 = d(7);
    const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
    const double radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6);
    const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
    const double yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    x = xd;
    y = yd;
  }
  return Eigen::Vector2d(K(0, 0) * x + K(0, 1) * y + K(0, 2), K(1, 1) * y + K(1, 2));
}

Camera Camera::Scaled(double sx, double sy) const {
  Camera c = *this;
  c.K.row(0) *= sx;
  c.K.row(1) *= sy;
  c.width = static_cast<int>(std::lround(width * sx));
  c.height = static_cast<int>(std::lround(height * sy));
  return c;
}

}  // namespace citymatch
