#pragma once

#include <cstdint>

#include "citymatch/features/features.h"
#include "citymatch/matching/matches.h"

namespace citymatch {

struct FlannRatioOptions {
  double ratio = 0.7;  // the reference sift+flann configuration
  // The kd-trees' random state: as the seed pipeline's process carries
  // OpenCV's global RNG across a run's pairs in pair order (true, eval's
  // default: the same trees, so the same matches, as the reference), or a
  // fresh default state for every pair (false).
  bool run_rng_stream = true;
};

// FLANN kd-tree (5 trees, 50 checks) 2-NN from image 0 into image 1 with
// Lowe's ratio test d1 < ratio * d2 on L2 distances; no mutual check (the
// reference sift+flann configuration). The randomized trees are built from
// OpenCV random state `rng_state` (null: the default state of a fresh
// process); the caller's cv::theRNG() is left as it was. Scores are 1. As
// OpenCV's ratio test in the reference, a query with a single neighbour
// (image 1 has one feature) is kept.
Matches MatchFlannRatio(const Features& f0, const Features& f1,
                        double ratio = FlannRatioOptions().ratio,
                        const uint64_t* rng_state = nullptr);

// The cv::RNG draws MatchFlannRatio takes from its random state: 5 trees,
// each a shuffle of the n1 train descriptors (n1 draws) and n1 - 1 split
// choices; none when either image has no features (OpenCV returns before
// building). MatchFlannRatio checks this against what OpenCV took.
uint64_t FlannKdTreeRngDraws(size_t n0, size_t n1);

// Brute-force nearest neighbour with cross-check, Hamming distance for
// binary descriptors and L2 otherwise; no ratio test. Scores are 1.
Matches MatchBruteForceCrossCheck(const Features& f0, const Features& f1);

}  // namespace citymatch
