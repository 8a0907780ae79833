#pragma once

#include "citymatch/features/features.h"
#include "citymatch/matching/matches.h"

namespace citymatch {

struct FlannRatioOptions {
  double ratio = 0.7;  // the reference sift+flann configuration
};

// FLANN kd-tree (5 trees, 50 checks) 2-NN from image 0 into image 1 with
// Lowe's ratio test d1 < ratio * d2 on L2 distances; no mutual check (the
// reference sift+flann configuration). Deterministic: the kd-tree build starts
// from a fixed random state (see the .cc). Scores are 1.
Matches MatchFlannRatio(const Features& f0, const Features& f1,
                        double ratio = FlannRatioOptions().ratio);

// Brute-force nearest neighbour with cross-check, Hamming distance for
// binary descriptors and L2 otherwise; no ratio test. Scores are 1.
Matches MatchBruteForceCrossCheck(const Features& f0, const Features& f1);

}  // namespace citymatch
