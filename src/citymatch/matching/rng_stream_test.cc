#include "citymatch/matching/rng_stream.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <thread>

#include "citymatch/core/error.h"
#include "citymatch/matching/classical_matchers.h"

namespace citymatch {
namespace {

Features RandomFeatures(int n, uint64_t seed) {
  Features f;
  f.descriptors.create(n, 128, CV_32F);
  cv::RNG rng(seed);
  rng.fill(f.descriptors, cv::RNG::UNIFORM, 0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    f.keypoints.emplace_back(i, i);
    f.scores.push_back(1.f);
  }
  return f;
}

TEST(RngStream, AdvanceIsRepeatedNext) {
  cv::RNG rng(12345);
  for (int k = 0; k < 1000; ++k) rng.next();
  EXPECT_EQ(AdvanceCvRng(12345, 1000), rng.state);
  EXPECT_EQ(AdvanceCvRng(777, 0), 777u);
  EXPECT_EQ(cv::RNG().state, kCvRngDefaultState);
}

// MatchFlannRatio checks FlannKdTreeRngDraws against what OpenCV took (it
// throws otherwise), restores the caller's state, and depends on the state.
TEST(RngStream, FlannDrawsAsCountedAndCallerStateKept) {
  const Features f0 = RandomFeatures(40, 1);
  cv::theRNG().state = 42;
  for (int n1 : {2, 3, 17, 300}) {
    const Features f1 = RandomFeatures(n1, n1);
    const uint64_t state = 987654321;
    EXPECT_NO_THROW(MatchFlannRatio(f0, f1, 0.7, &state)) << n1;
    EXPECT_EQ(FlannKdTreeRngDraws(40, n1), 5u * (2 * n1 - 1));
  }
  EXPECT_EQ(cv::theRNG().state, 42u);
  EXPECT_EQ(FlannKdTreeRngDraws(0, 10), 0u);
  EXPECT_EQ(FlannKdTreeRngDraws(10, 0), 0u);
  // Another start state builds other trees; over many queries some
  // approximate neighbours differ.
  const Features q = RandomFeatures(400, 7), t = RandomFeatures(400, 8);
  const uint64_t a = kCvRngDefaultState, b = AdvanceCvRng(kCvRngDefaultState, 99);
  const Matches ma = MatchFlannRatio(q, t, 1.0, &a), mb = MatchFlannRatio(q, t, 1.0, &b);
  const Matches again = MatchFlannRatio(q, t, 1.0, &a);
  ASSERT_EQ(ma.size(), again.size());
  for (size_t i = 0; i < ma.size(); ++i) EXPECT_EQ(ma[i].i1, again[i].i1);
  bool differ = ma.size() != mb.size();
  for (size_t i = 0; !differ && i < ma.size(); ++i) differ = ma[i].i1 != mb[i].i1;
  EXPECT_TRUE(differ);
}

TEST(RngStream, StatesDoNotDependOnTheOrderPairsAreReached) {
  const std::vector<uint64_t> draws = {15, 0, 20475, 995, 5};
  PairRngStream sequential([&](int j) { return draws[j]; });
  std::vector<uint64_t> want(draws.size() + 1);
  for (size_t i = 0; i <= draws.size(); ++i) want[i] = sequential.StateBefore(static_cast<int>(i));
  EXPECT_EQ(want[0], kCvRngDefaultState);
  EXPECT_EQ(want[3], AdvanceCvRng(kCvRngDefaultState, 15 + 20475));
  PairRngStream threaded([&](int j) { return draws[j]; });
  std::vector<uint64_t> got(draws.size() + 1);
  std::vector<std::thread> threads;
  for (int i = static_cast<int>(draws.size()); i >= 0; --i) {
    threads.emplace_back([&, i] { got[i] = threaded.StateBefore(i); });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(got, want);
}

}  // namespace
}  // namespace citymatch
