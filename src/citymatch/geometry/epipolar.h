#pragma once

#include <Eigen/Core>

#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// Epipolar error of normalised correspondences (x = K^-1 p, homogeneous
// z = 1) under E = [t]x R: |x1^T E x0| (1/|(E x0)_12| + 1/|(E^T x1)_12|) / 2,
// where each squared norm is clamped to >= 1e-6 as glue-factory does.
double SymmetricEpipolarDistance(const Eigen::Vector2d& x0, const Eigen::Vector2d& x1,
                                 const Eigen::Matrix3d& E);

// Essential matrix [t]x R of T_0to1.
Eigen::Matrix3d EssentialFromPose(const Rigid3d& cam1_from_cam0);

// The reference translation error: angle between t_est and t_gt in degrees
// (the norm product clipped at 1e-10, so a zero vector gives 90), folded to
// min(e, 180 - e) because E fixes t only up to sign.
double TranslationAngleErrorFolded(const Eigen::Vector3d& t_est, const Eigen::Vector3d& t_gt);

// Scales intrinsics with a resize: K' = diag(sx, sy, 1) K.
Eigen::Matrix3d ScaleIntrinsics(const Eigen::Matrix3d& K, double scale_x, double scale_y);

}  // namespace citymatch
