#pragma once

#include <vector>

namespace citymatch {

// A correspondence: indices into the keypoints of image 0 and image 1.
struct Match {
  int i0 = -1;
  int i1 = -1;
  float score = 1.0f;
};
using Matches = std::vector<Match>;

}  // namespace citymatch
