#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/eval/tum_benchmark.h"

namespace citymatch {

// The threshold of the TUM match pictures' colouring, the prec@30px one.
inline constexpr double kTumPictureThresholdPx = 30.0;

// Per match of the pair: does its world point reproject within threshold_px
// of its camera pixel under the GT pose?
std::vector<bool> TumPairInlierFlags(const TumPairDetail& detail,
                                     double threshold_px = kTumPictureThresholdPx);

// Side-by-side picture of a camera-to-texture pair (texture left, camera
// image right): green where TumPairInlierFlags holds, red otherwise; the
// header names the method, the pair and the record's P@30px.
cv::Mat DrawTumPairPicture(const std::string& method, const TumPairDetail& detail);

// Writes DrawTumPairPicture to PairPicturePath(out_dir, detail.index).
void WriteTumPairPicture(const std::string& out_dir, const std::string& method,
                         const TumPairDetail& detail);

}  // namespace citymatch
