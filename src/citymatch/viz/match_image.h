#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"
#include "citymatch/matching/matches.h"

namespace citymatch {

struct DrawMatchesOptions {
  int max_height = 800;          // both images are scaled to min(this, max(h0, h1)) px
  int thickness = 1;             // line thickness in px of the output image
  int point_radius = 2;          // keypoint circles at both ends; 0: none
  int max_drawn_matches = 1000;  // 0: all; otherwise an evenly strided subset
  int gap = 10;                  // white px between the two images
  std::string title;             // e.g. the method and the pair; first part of the header
  std::string metric;            // e.g. "center error 0.42 m"; last part of the header
};

// Colours (RGB) of consistent and inconsistent matches.
inline const cv::Scalar kInlierColor(0, 220, 0);
inline const cv::Scalar kOutlierColor(230, 0, 0);

// Side-by-side image of a pair (8-bit RGB, or gray which is shown as RGB)
// with its matches: green where inlier[k], red otherwise (outliers are drawn
// last: there are usually few, and hidden under the inliers they would not
// show). Keypoints are in the pixels of
// rgb0 / rgb1 and are scaled with the images (pixel-centre convention). A
// header line above the images reads "title | N matches | K inliers (p%) |
// metric". When more than max_drawn_matches are given, every (N/max)-th is
// drawn, so the picture is deterministic and keeps the inlier proportion.
// Throws Error when the index or flag counts do not fit.
cv::Mat DrawMatches(const cv::Mat& rgb0, const cv::Mat& rgb1,
                    const std::vector<Eigen::Vector2d>& keypoints0,
                    const std::vector<Eigen::Vector2d>& keypoints1, const Matches& matches,
                    const std::vector<bool>& inlier, const DrawMatchesOptions& options = {});

// The match indices DrawMatches draws for n matches (exposed for tests).
std::vector<int> SubsampleIndices(int n, int max_count);

}  // namespace citymatch
