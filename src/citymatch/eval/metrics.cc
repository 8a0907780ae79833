#include "citymatch/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "citymatch/core/error.h"

namespace citymatch {

std::vector<double> ErrorAuc(const std::vector<double>& errors,
                             const std::vector<double>& thresholds) {
  std::vector<double> sorted = errors;
  for (double& e : sorted) {
    if (std::isnan(e)) e = std::numeric_limits<double>::infinity();
  }
  std::sort(sorted.begin(), sorted.end());
  const size_t n = sorted.size();
  std::vector<double> aucs;
  aucs.reserve(thresholds.size());
  for (double t : thresholds) {
    if (n == 0 || !(t > 0)) {
      aucs.push_back(0.0);
      continue;
    }
    // Points (0,0), (e_0, 1/N), ..., (e_{k-1}, k/N) for the k errors < t,
    // then (t, k/N).
    const size_t k =
        static_cast<size_t>(std::lower_bound(sorted.begin(), sorted.end(), t) - sorted.begin());
    double area = 0.0, prev_e = 0.0, prev_r = 0.0;
    for (size_t i = 0; i < k; ++i) {
      const double r = static_cast<double>(i + 1) / n;
      area += (sorted[i] - prev_e) * (r + prev_r) / 2.0;
      prev_e = sorted[i];
      prev_r = r;
    }
    area += (t - prev_e) * (prev_r + prev_r) / 2.0;
    aucs.push_back(area / t);
  }
  return aucs;
}

double FractionBelow(const std::vector<double>& values, double threshold) {
  if (values.empty()) return 0.0;
  const auto count =
      std::count_if(values.begin(), values.end(), [threshold](double v) { return v < threshold; });
  return static_cast<double>(count) / values.size();
}

double Mean(const std::vector<double>& values) {
  if (values.empty()) return 0.0;
  return std::accumulate(values.begin(), values.end(), 0.0) / values.size();
}

double Median(const std::vector<double>& values) {
  if (values.empty()) return 0.0;
  std::vector<double> v = values;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2.0;
}

double ReprojectionError(const Camera& camera, const Rigid3d& cam_from_world,
                         const Eigen::Vector3d& world, const Eigen::Vector2d& pixel) {
  const Eigen::Vector3d x_cam = cam_from_world * world;
  if (!(x_cam.z() > 0)) return std::numeric_limits<double>::infinity();
  const double e = (camera.Project(x_cam) - pixel).norm();
  return std::isfinite(e) ? e : std::numeric_limits<double>::infinity();
}

AbsolutePoseErrors ComputeAbsolutePoseErrors(const Rigid3d& cam_from_world_est,
                                             const Eigen::Vector3d& translation_centered,
                                             const Eigen::Vector3d& origin,
                                             const Rigid3d& cam_from_world_gt) {
  AbsolutePoseErrors e;
  e.rotation_deg = RotationErrorDeg(cam_from_world_est.rotation, cam_from_world_gt.rotation);
  const Eigen::Vector3d t_gt_centered =
      cam_from_world_gt.translation + cam_from_world_gt.rotation * origin;
  e.translation = (translation_centered - t_gt_centered).norm();
  // Centres relative to the origin, so no 1e6-sized values are subtracted.
  const Eigen::Vector3d c_est = -(cam_from_world_est.rotation.transpose() * translation_centered);
  const Eigen::Vector3d c_gt = -(cam_from_world_gt.rotation.transpose() * t_gt_centered);
  e.center = (c_est - c_gt).norm();
  return e;
}

std::vector<bool> ReprojectionInlierFlags(const std::vector<Eigen::Vector3d>& world_points,
                                          const std::vector<Eigen::Vector2d>& camera_pixels,
                                          const Camera& camera, const Rigid3d& cam_from_world_gt,
                                          double threshold_px) {
  if (world_points.size() != camera_pixels.size()) {
    ThrowError("ReprojectionInlierFlags: " + std::to_string(world_points.size()) +
               " world points for " + std::to_string(camera_pixels.size()) + " pixels");
  }
  std::vector<bool> flags(world_points.size());
  for (size_t k = 0; k < world_points.size(); ++k) {
    // Strictly below, as prec@Tpx counts; a point behind the camera is inf.
    flags[k] = ReprojectionError(camera, cam_from_world_gt, world_points[k], camera_pixels[k]) <
               threshold_px;
  }
  return flags;
}

}  // namespace citymatch
