#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/polygon.h"  // CentroidOf: the report's origin
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

struct AbsolutePoseOptions {
  double ransac_threshold_px = 10.0;  // reprojection threshold (PROTOCOLS.md: 10 px)
  int min_matches = 6;                // fewer correspondences: failure, no estimate
  // OpenCV solvePnPRansac defaults, which the reference pipeline used.
  int max_iterations = 100;
  double confidence = 0.99;
  // Levenberg-Marquardt refinement on the RANSAC inliers (off by default for
  // comparability with published numbers).
  bool refine = false;
  // "opencv": solvePnPRansac (the reference); "magsac": OpenCV's USAC with
  // MAGSAC++ scoring (UsacParams, same threshold, iterations, confidence).
  std::string estimator = "opencv";
  // OpenCV refits the final pose on the inliers of the best minimal sample
  // and never checks it; with near-planar points that refit can fail
  // (seen: 34 RANSAC inliers, 0 under the final pose). When set, the final
  // pose is the best (most inliers under it, in front of the camera) of
  // OpenCV's and an SQPnP fit on the same inliers. Off by default: the
  // reference numbers use OpenCV's pose as it is.
  bool verify_final_pose = false;
};

struct AbsolutePoseReport {
  bool success = false;
  std::string failure;         // why, when !success
  Rigid3d cam_from_world;      // valid when success
  // The estimator works on world points centred by their mean (`origin`):
  // x_cam = R (X - origin) + t_centered. Kept because the reference
  // translation error is defined on t_centered.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d translation_centered = Eigen::Vector3d::Zero();
  std::vector<char> inlier_mask;
  // Inliers of the best minimal-sample model, as OpenCV reports them (the
  // reference value; the final pose is refit on them but they are not
  // recounted, so with planar points they can be a small part of the
  // correct correspondences).
  int num_inliers = 0;
  // Correspondences within the threshold under the FINAL pose.
  int num_inliers_final = 0;
};

// PnP + RANSAC (OpenCV solvePnPRansac, SOLVEPNP_ITERATIVE) on world points
// centred by their mean in double precision, so the float32 that OpenCV uses
// internally never sees 1e6-sized coordinates. Lens distortion of `camera`
// is honoured. Non-finite input points are rejected with an Error.
AbsolutePoseReport EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& points2d,
                                        const std::vector<Eigen::Vector3d>& points3d,
                                        const Camera& camera, const AbsolutePoseOptions& options);

// The RANSAC threshold list swept when the threshold is given as -1.
const std::vector<double>& AbsolutePoseSweepThresholds();

}  // namespace citymatch
