#include "citymatch/matching/rng_stream.h"

#include <opencv2/core.hpp>
#include <utility>

namespace citymatch {

uint64_t AdvanceCvRng(uint64_t state, uint64_t draws) {
  cv::RNG rng(state);
  for (uint64_t k = 0; k < draws; ++k) rng.next();
  return rng.state;
}

PairRngStream::PairRngStream(std::function<uint64_t(int)> draws_of)
    : draws_of_(std::move(draws_of)) {}

uint64_t PairRngStream::DrawsOf(int j) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = draws_.find(j);
    if (it != draws_.end()) return it->second;
  }
  // Outside the lock: this may wait for (or do) feature extraction.
  const uint64_t d = draws_of_(j);
  std::lock_guard<std::mutex> lock(mutex_);
  draws_.emplace(j, d);
  return d;
}

uint64_t PairRngStream::StateBefore(int i) {
  std::vector<uint64_t> draws(i);
  for (int j = 0; j < i; ++j) draws[j] = DrawsOf(j);
  std::lock_guard<std::mutex> lock(mutex_);
  while (static_cast<int>(states_.size()) <= i) {
    const size_t j = states_.size() - 1;
    states_.push_back(AdvanceCvRng(states_.back(), draws[j]));
  }
  return states_[i];
}

}  // namespace citymatch
