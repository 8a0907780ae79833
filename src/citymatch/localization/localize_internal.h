#pragma once

// Shared by localize.cc (the pose), localize_texture.cc (the texture
// reference) and localize_render.cc (the render reference).

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/localization/localize.h"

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

// The camera image against the candidate facades' textures.
LocalizeResult LocalizeTextures(const LocalizeOptions& options, const FacadeSet& facades,
                                const Camera& camera, const cv::Mat& image);

// The camera image against renders of the model from the prior (then from
// the prior moved by one sigma, then from the texture estimate).
LocalizeResult LocalizeRendered(const LocalizeOptions& options, const FacadeSet& facades,
                                const Camera& camera, const cv::Mat& image);

}  // namespace localize_internal
}  // namespace citymatch
