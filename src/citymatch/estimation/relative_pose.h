#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "citymatch/estimation/ransac.h"
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// glue-factory's OpenCV estimator: findEssentialMat with RANSAC (or
// USAC_MAGSAC), 1 px, OpenCV's 1000 iterations, confidence 0.99999.
// local_optimization and refine are not used.
struct RelativePoseOptions {
  RansacOptions ransac{RobustEstimator::kRansac, 1.0, 1000, 0.99999};
  int min_matches = 5;  // fewer: failure without calling OpenCV
};

// Cheirality inliers of the chosen essential matrix (a subset of the RANSAC
// inliers), one entry per correspondence.
struct RelativePoseReport : RansacStats {
  Rigid3d cam1_from_cam0;  // T_0to1; translation has unit norm
  int num_candidates = 0;  // essential matrices findEssentialMat returned
};

// Relative pose from pixel correspondences (points0[i] <-> points1[i]) of two
// pinhole cameras, exactly as glue-factory's OpenCV estimator: points
// normalised with fx fy cx cy of each K, findEssentialMat with an identity
// camera, threshold = px / mean(fx0, fy0, fx1, fy1); recoverPose on every
// candidate E with one shared mask (the reference passes its mask in place,
// so each call narrows it for the next), keeping the candidate with the most
// cheirality inliers. The distance threshold of recoverPose is OpenCV's
// default 50: the reference's positional `1e9` binds to the R output slot of
// the Python overload, not to distanceThresh. OpenCV's global RNG is set to
// its fresh-process state for the call and restored afterwards, so results
// do not depend on what ran before (OpenCV 4.6's RANSAC and USAC seed their
// own generators, so this only guards other versions). Never throws for
// degenerate input: too few or non-finite points give a failure report.
RelativePoseReport EstimateRelativePose(const std::vector<Eigen::Vector2d>& points0,
                                        const std::vector<Eigen::Vector2d>& points1,
                                        const Eigen::Matrix3d& K0, const Eigen::Matrix3d& K1,
                                        const RelativePoseOptions& options);

// The RANSAC thresholds (px) swept when the threshold is given as -1.
const std::vector<double>& RelativePoseSweepThresholds();

}  // namespace citymatch
