#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "citymatch/estimation/ransac.h"
#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/polygon.h"  // CentroidOf: the report's origin
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// PnP + RANSAC as the reference pipeline ran it: OpenCV solvePnPRansac
// (SOLVEPNP_ITERATIVE) with OpenCV's defaults, threshold 10 px
// (PROTOCOLS.md), 100 iterations, confidence 0.99. With `ransac.estimator`
// kMagsac: OpenCV's USAC with MAGSAC++ scoring (same threshold, iterations,
// confidence).
//   ransac.local_optimization: OpenCV refits the final pose on the inliers
//     of the best minimal sample and never checks it; with near-planar
//     points that refit can fail (seen: 34 RANSAC inliers, 0 under the final
//     pose). With local optimisation the final pose is the better (more
//     inliers under it, in front of the camera) of OpenCV's and an SQPnP fit
//     on the same inliers.
//   ransac.refine: Levenberg-Marquardt on those inliers (with local
//     optimisation kept only when it loses no inlier).
// Both are off by default: the reference numbers use OpenCV's pose as it is.
struct AbsolutePoseOptions {
  RansacOptions ransac{RobustEstimator::kRansac, 10.0, 100, 0.99};
  int min_matches = 6;  // fewer correspondences: failure, no estimate
};

struct AbsolutePoseReport : RansacStats {
  // inlier_mask / num_inliers: the inliers of the best minimal-sample model,
  // as OpenCV reports them (the reference value; the final pose is refit on
  // them but they are not recounted, so with planar points they can be a
  // small part of the correct correspondences).
  Rigid3d cam_from_world;  // valid when success
  // The estimator works on world points centred by their mean (`origin`):
  // x_cam = R (X - origin) + t_centered. Kept because the reference
  // translation error is defined on t_centered.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d translation_centered = Eigen::Vector3d::Zero();
  // Correspondences within the threshold and in front of the camera under
  // the FINAL pose.
  int num_inliers_final = 0;
};

// PnP + RANSAC (OpenCV solvePnPRansac, SOLVEPNP_ITERATIVE) on world points
// centred by their mean in double precision, so the float32 that OpenCV uses
// internally never sees 1e6-sized coordinates. Lens distortion of `camera`
// is honoured. Non-finite input points are rejected with an Error.
AbsolutePoseReport EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& points2d,
                                        const std::vector<Eigen::Vector3d>& points3d,
                                        const Camera& camera, const AbsolutePoseOptions& options);

// The robust path (localize) over correspondences in groups of coplanar
// points (`groups[i]`: e.g. the facade of correspondence i):
// EstimateAbsolutePose with local optimisation and refinement, then
//  - one hypothesis per group with at least group_min_points: for coplanar
//    points a pose BEHIND the camera has the same projections, and RANSAC
//    (which scores reprojections only) can settle on it; a group's own fit
//    is a second hypothesis, and the pose with most inliers in front of the
//    camera wins;
//  - Levenberg-Marquardt on the inliers, re-selected after each round,
//    until the set is stable (at most refine_rounds).
// Inliers are always within the threshold AND in front of the camera.
struct RobustAbsolutePoseOptions {
  AbsolutePoseOptions pnp = [] {
    AbsolutePoseOptions o;
    o.ransac.local_optimization = true;
    o.ransac.refine = true;
    return o;
  }();
  int group_min_points = 6;
  int group_max_iterations = 200;
  int refine_rounds = 3;
  // Set: only poses it accepts (a pose prior's ball, say) can win. Besides
  // OpenCV's best hypothesis, a RANSAC over minimal samples (P3P on 4
  // points) keeps the plausible hypothesis with most inliers, so a wrong
  // but better-fitting solution far from the prior cannot hide the right
  // one.
  std::function<bool(const Rigid3d&)> plausible;
  int plausible_iterations = 3000;
  uint64_t seed = 1;
};

struct RobustAbsolutePoseReport {
  bool success = false;
  std::string failure;
  Rigid3d cam_from_world;
  std::vector<int> inliers;  // indices, under cam_from_world
  // With a plausibility test: OpenCV's best hypothesis when the test
  // rejected it, and its inlier count (0 when it passed).
  int implausible_inliers = 0;
  Rigid3d implausible_pose;
};

RobustAbsolutePoseReport EstimateAbsolutePoseRobust(const std::vector<Eigen::Vector2d>& points2d,
                                                    const std::vector<Eigen::Vector3d>& points3d,
                                                    const std::vector<int>& groups,
                                                    const Camera& camera,
                                                    const RobustAbsolutePoseOptions& options);

// The RANSAC threshold list swept when the threshold is given as -1.
const std::vector<double>& AbsolutePoseSweepThresholds();

}  // namespace citymatch
