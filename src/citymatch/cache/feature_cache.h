#pragma once

#include <atomic>
#include <functional>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "citymatch/features/features.h"
#include "citymatch/matching/method.h"

namespace citymatch {

// Per-image features shared across pairs and runs: in memory for the run,
// and on disk under `dir` (empty: memory only), keyed by the method
// configuration (name, resize, keypoint budget, mask...) and the image file's
// content hash. Disk entries are written atomically with a checksum; a
// corrupt or foreign entry is recomputed, never trusted. Thread-safe; an
// image requested by two threads at once is extracted once.
class FeatureCache {
 public:
  FeatureCache(std::string dir, std::string method_config);

  struct Entry {
    Features features;
    double extract_seconds = 0.0;  // as measured when it was extracted
    std::string key;               // content key (empty when not on disk)
  };
  // `load` decodes the image; it is called only when the features are not
  // cached.
  std::shared_ptr<const Entry> Get(const std::string& image_path,
                                   const std::function<cv::Mat()>& load, const Method& method);

  // The matches of two cached images, kept on disk beside the features
  // (matching is deterministic), with the matching time measured when they
  // were computed: a rerun, or a resumed run, reproduces every number of
  // the first, timings included.
  struct MatchEntry {
    Matches matches;
    double match_seconds = 0.0;
  };
  // `rng_state`: the OpenCV random state matchers that draw from it start
  // from (rng_stream.h; null: a fresh one); part of the disk key.
  std::shared_ptr<const MatchEntry> GetMatches(const Entry& f0, const Entry& f1,
                                               const Method& method,
                                               const uint64_t* rng_state = nullptr);

  int disk_hits() const { return disk_hits_; }
  int extractions() const { return extractions_; }

 private:
  std::string dir_;
  std::string method_config_;
  std::mutex mutex_;
  std::map<std::string, std::shared_future<std::shared_ptr<const Entry>>> entries_;
  std::atomic<int> disk_hits_{0};
  std::atomic<int> extractions_{0};
};

// The correspondences of one pair as the benchmarks compute them: sparse
// methods extract through `cache` (images recur across pairs) and match per
// pair; dense methods match the decoded images (`gt` is passed on to those
// defined from ground truth). The image sizes are set. Thread-safe.
PairMatches MatchImagePair(const Method& method, FeatureCache& cache, const std::string& path0,
                           const std::string& path1, const PairGroundTruth* gt = nullptr,
                           const uint64_t* rng_state = nullptr);

// Binary (de)serialisation of features with a trailing checksum; Decode
// returns false for anything malformed.
std::string EncodeFeatures(const Features& f, double extract_seconds);
bool DecodeFeatures(const std::string& bytes, Features* f, double* extract_seconds);

std::string EncodeMatches(const Matches& m, double seconds);
bool DecodeMatches(const std::string& bytes, Matches* m, double* seconds);

// ~/.cache/citymatch/features ($CITYMATCH_CACHE/features or
// $XDG_CACHE_HOME/citymatch/features when set).
std::string DefaultFeatureCacheDir();

}  // namespace citymatch
