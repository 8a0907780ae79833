#pragma once

#include "citymatch/features/features.h"
#include "citymatch/matching/matches.h"

namespace citymatch {

// glue-factory's nearest_neighbor_matcher on L2-normalised float
// descriptors. Thresholds are off when <= 0. With sim = d0 . d1 and the
// squared distance dist = 2 (1 - sim):
//   ratio:    dist(best) <= ratio^2 * dist(second best)
//   distance: dist(best) <= distance^2 (an L2 distance threshold)
//   min_similarity: sim(best) >= min_similarity (the same test written on
//             the similarity; citymatch's addition)
// each applied in both directions before the mutual check.
struct NnMatcherOptions {
  bool mutual_check = true;
  double ratio = 0.0;
  double distance = 0.0;
  double min_similarity = 0.0;
  // glue-factory scores every match 1; with this set a match is scored by
  // its descriptor similarity instead.
  bool similarity_scores = false;
};

// Matches in order of i0. Error when the descriptors are not CV_32F or
// their widths differ.
Matches MatchNearestNeighbor(const Features& f0, const Features& f1,
                             const NnMatcherOptions& options = {});

}  // namespace citymatch
