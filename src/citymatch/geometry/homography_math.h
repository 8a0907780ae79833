#pragma once

#include <Eigen/Core>

namespace citymatch {

// pi(H x) (no epsilon: a point at infinity maps to inf/nan).
Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& x);

// (|pi(H x0) - x1| + |pi(H^-1 x1) - x0|) / 2, glue-factory's
// sym_homography_error.
double SymmetricHomographyError(const Eigen::Matrix3d& image1_from_image0,
                                const Eigen::Vector2d& x0, const Eigen::Vector2d& x1);

// Mean distance between the corners (0,0), (W,0), (W,H), (0,H) of image 0
// mapped by the estimate and by the ground truth (glue-factory's
// homography_corner_error: W and H, not W-1 and H-1). Non-finite results are
// returned as +inf.
double HomographyCornerError(const Eigen::Matrix3d& estimate, const Eigen::Matrix3d& ground_truth,
                             int width, int height);

// S1 H S0^-1 with S = diag(scale_x, scale_y, 1): the GT homography between
// the resized images, exactly as glue-factory corrects it.
Eigen::Matrix3d ResizeHomography(const Eigen::Matrix3d& image1_from_image0, double scale0_x,
                                 double scale0_y, double scale1_x, double scale1_y);

}  // namespace citymatch
