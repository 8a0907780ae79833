#include "citymatch/matching/nn_matcher.h"

#include <gtest/gtest.h>

#include <cmath>

namespace citymatch {
namespace {

Features FromRows(const std::vector<std::vector<float>>& rows) {
  Features f;
  f.descriptors = cv::Mat(static_cast<int>(rows.size()), static_cast<int>(rows[0].size()), CV_32F);
  for (size_t i = 0; i < rows.size(); ++i) {
    float norm = 0;
    for (float v : rows[i]) norm += v * v;
    for (size_t d = 0; d < rows[i].size(); ++d) {
      f.descriptors.at<float>(int(i), int(d)) = rows[i][d] / std::sqrt(norm);
    }
    f.keypoints.emplace_back(double(i), 0.0);
    f.scores.push_back(1.f);
  }
  return f;
}

TEST(NnMatcher, MutualCheckRatioAndDistance) {
  const Features a = FromRows({{1, 0, 0}, {0, 1, 0}});
  // b0 ~ a0 (sim 0.9988); b1 and b2 are both close to a1 (0.957, 0.953).
  const Features b = FromRows({{1, 0.05f, 0}, {0.05f, 1, 0.3f}, {0.3f, 1, 0.1f}});
  Matches m = MatchNearestNeighbor(a, b);
  ASSERT_EQ(m.size(), 2u);  // b2's best is a1, but a1 prefers b1: not mutual
  EXPECT_EQ(m[0].i0, 0);
  EXPECT_EQ(m[0].i1, 0);
  EXPECT_EQ(m[1].i0, 1);
  EXPECT_EQ(m[1].i1, 1);
  EXPECT_EQ(m[0].score, 1.0f);

  NnMatcherOptions ratio;
  ratio.ratio = 0.8;  // a1: 0.086 > 0.64 * 0.093 -> ambiguous
  m = MatchNearestNeighbor(a, b, ratio);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].i0, 0);

  NnMatcherOptions dist;
  dist.distance = 0.1;  // squared distance 0.01: only a0-b0 (0.0025)
  dist.similarity_scores = true;
  m = MatchNearestNeighbor(a, b, dist);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_NEAR(m[0].score, 1.0 / std::sqrt(1.0025), 1e-6);

  NnMatcherOptions sim;
  sim.min_similarity = 0.995;
  EXPECT_EQ(MatchNearestNeighbor(a, b, sim).size(), 1u);
}

TEST(NnMatcher, NonMutualAndEmpty) {
  const Features a = FromRows({{1, 0}, {0.9f, 0.1f}});
  const Features b = FromRows({{1, 0.01f}});
  EXPECT_EQ(MatchNearestNeighbor(a, b).size(), 1u);
  NnMatcherOptions o;
  o.mutual_check = false;
  EXPECT_EQ(MatchNearestNeighbor(a, b, o).size(), 2u);
  EXPECT_TRUE(MatchNearestNeighbor(Features{}, b).empty());
  o.ratio = 0.8;  // one candidate only: the ratio test is skipped
  EXPECT_EQ(MatchNearestNeighbor(a, b, o).size(), 2u);
}

}  // namespace
}  // namespace citymatch
