#pragma once

#include <Eigen/Core>
#include <vector>

#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// Area under the cumulative error curve up to each threshold, normalised by
// the threshold (glue-factory's cal_error_auc, PROTOCOLS.md): errors sorted,
// recall_i = (i+1)/N, (0,0) prepended; for T the points with error < T plus
// (T, last recall); trapezoid / T. Failed pairs enter as +inf. Empty input
// gives 0 for every threshold.
std::vector<double> ErrorAuc(const std::vector<double>& errors,
                             const std::vector<double>& thresholds);

// Fraction of values strictly below the threshold (0 for an empty list).
double FractionBelow(const std::vector<double>& values, double threshold);

double Mean(const std::vector<double>& values);    // 0 for empty; inf propagates
double Median(const std::vector<double>& values);  // 0 for empty

// Reprojection error |pi(K (R X + t)) - x| (with distortion); +inf when the
// point is behind the camera.
double ReprojectionError(const Camera& camera, const Rigid3d& cam_from_world,
                         const Eigen::Vector3d& world, const Eigen::Vector2d& pixel);

// Absolute pose errors of an estimate against the ground truth.
struct AbsolutePoseErrors {
  double rotation_deg;  // arccos((tr(R_est^T R_gt) - 1) / 2)
  double translation;   // reference: |t_est_centered - (t_gt + R_gt o)|
  double center;        // |C_est - C_gt| in world units
};
// `origin` is the centring offset o the estimator used and
// `translation_centered` its translation in the centred frame.
AbsolutePoseErrors ComputeAbsolutePoseErrors(const Rigid3d& cam_from_world_est,
                                             const Eigen::Vector3d& translation_centered,
                                             const Eigen::Vector3d& origin,
                                             const Rigid3d& cam_from_world_gt);

// The camera-to-texture colouring: a match is consistent when the world
// point of its texture pixel reprojects within threshold_px of its camera
// pixel under the GT pose. world_points[k] and camera_pixels[k] belong to
// match k.
std::vector<bool> ReprojectionInlierFlags(const std::vector<Eigen::Vector3d>& world_points,
                                          const std::vector<Eigen::Vector2d>& camera_pixels,
                                          const Camera& camera, const Rigid3d& cam_from_world_gt,
                                          double threshold_px = 30.0);

}  // namespace citymatch
