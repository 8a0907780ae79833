#pragma once

// Shared by localize.cc (the pose), localize_texture.cc (the texture
// reference) and localize_render.cc (the render reference).

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/localization/localize.h"
#include "citymatch/localization/pair_selection.h"

namespace citymatch {
namespace localize_internal {

// printf-style formatting of up to two numbers.
std::string Fmt(const char* fmt, double a, double b = 0);

// `r` as a failure with `reason`, every pose field cleared.
LocalizeResult Fail(LocalizeResult r, const std::string& reason);

// The matches of one plane that one homography verifies (all of them when
// the filter is off, none when too few agree).
std::vector<uchar> VerifyOnPlane(const std::vector<cv::Point2d>& src,
                                 const std::vector<cv::Point2d>& dst,
                                 const LocalizeOptions& options);

// The facades a localization matches against: those with a texture and a
// texture mapping, and, with a prior, near it and facing it. A facade
// without a mapping (no seed basis) is skipped with a warning naming it:
// its matches would have no world points, and one such facade must not
// stop the run. With a prior and CandidateSearch::kIndex only the facades
// whose ring box comes within prior_radius + candidate_range of the prior
// are looked at (the facade index); kBruteForce looks at every facade.
// Both give the same candidates.
struct Candidates {
  std::vector<std::string> names;                // name order
  std::vector<Eigen::Vector3d> normals, points;  // one ring point each
  int facades_tested = 0;                        // facades whose ring was looked at
};
Candidates SelectCandidates(const FacadeSet& facades, const LocalizeOptions& options,
                            CandidateSearch search = CandidateSearch::kIndex);

// The camera image against the candidate facades' textures.
LocalizeResult LocalizeTextures(const LocalizeOptions& options, const FacadeSet& facades,
                                const Camera& camera, const cv::Mat& image);

// The camera image against renders of the model from the prior (then from
// the prior moved by one sigma, then from the texture estimate).
LocalizeResult LocalizeRendered(const LocalizeOptions& options, const FacadeSet& facades,
                                const Camera& camera, const cv::Mat& image);

}  // namespace localize_internal
}  // namespace citymatch
