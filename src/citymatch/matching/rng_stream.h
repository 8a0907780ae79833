#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <vector>

namespace citymatch {

// OpenCV's random state (cv::RNG, a 64-bit multiply-with-carry generator) as
// the seed pipeline's process carries it from pair to pair: FLANN's
// randomized kd-trees draw from cv::theRNG(), which starts at its default
// state when the process starts and is never reset, so pair i's trees depend
// on how many draws the pairs before it took. Those counts depend only on
// the pairs' feature counts, so the state before pair i is computed from
// them, whatever order worker threads reach the pairs in.
constexpr uint64_t kCvRngDefaultState = 0xffffffffULL;  // cv::RNG() and a fresh theRNG()

// The state after `draws` calls of cv::RNG::next() from `state`.
uint64_t AdvanceCvRng(uint64_t state, uint64_t draws);

class PairRngStream {
 public:
  // draws_of(j): the draws pair j takes (called at most once per pair,
  // possibly from several threads at once, outside any lock of this class).
  explicit PairRngStream(std::function<uint64_t(int)> draws_of);

  // The state pair i starts from: the default state advanced by the draws of
  // pairs 0..i-1. Thread-safe.
  uint64_t StateBefore(int i);

 private:
  uint64_t DrawsOf(int j);

  std::function<uint64_t(int)> draws_of_;
  std::mutex mutex_;
  std::map<int, uint64_t> draws_;
  std::vector<uint64_t> states_{kCvRngDefaultState};  // states_[j]: before pair j
};

}  // namespace citymatch
