#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "citymatch/eval/pair_runner.h"

namespace citymatch {

// Side-by-side picture of one evaluated pair (image 0 left, image 1 right):
// its matches green where `inlier` holds, red otherwise, with its title and
// metric line in the header.
cv::Mat DrawPairPicture(const PairPicture& picture);

// Writes picture i to PairPicturePath(out_dir, i) (OUT/viz/pair_0007.png).
void WritePairPictures(const std::vector<PairPicture>& pictures, const std::string& out_dir);

}  // namespace citymatch
