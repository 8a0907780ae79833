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

// Everything besides the method configuration and the image that a cached
// value depends on. A change of any part makes every entry a miss.
struct CacheKeyParts {
  int schema = 0;       // the entry format and what an entry means
  std::string program;  // citymatch version and build id (core/build_id.h)
  std::string opencv;   // OpenCV version
  std::string torch;    // LibTorch version
  std::string ToString() const;
};
// The entry format version; raise it when an entry changes meaning.
constexpr int kFeatureCacheSchema = 2;
// The parts of this program: kFeatureCacheSchema, CITYMATCH_VERSION +
// BuildId(), CV_VERSION, TORCH_VERSION.
CacheKeyParts CurrentCacheKeyParts();

struct FeatureCacheOptions {
  std::string dir;  // on-disk entries; empty: memory only (for this run)
  // false (--overwrite): entries on disk are not read, only replaced.
  bool read = true;
  // The output this run produces (its folder and configuration key). An
  // entry records who computed it; its time counts as measured only for the
  // same producer, otherwise it came from elsewhere (a shared cache).
  std::string producer;
  CacheKeyParts key_parts = CurrentCacheKeyParts();
};

// Per-image features shared across pairs and runs: in memory for the run,
// and on disk under options.dir, keyed by the key parts, the method
// configuration (name, resize, keypoint budget, mask...) and the image
// file's content hash. Disk entries are written atomically with a checksum;
// a corrupt or foreign entry is recomputed, never trusted. Thread-safe; an
// image requested by two threads at once is extracted once. Within a
// WorkLedgerScope every value handed out is noted in the ledger (measured,
// or from elsewhere).
class FeatureCache {
 public:
  FeatureCache(FeatureCacheOptions options, std::string method_config);
  // Options with `dir` (empty: memory only) and no producer name.
  FeatureCache(std::string dir, std::string method_config);

  struct Entry {
    Features features;
    double extract_seconds = 0.0;  // as measured when it was extracted
    std::string key;               // content key (per image path when memory only)
    std::string producer;          // who extracted it (FeatureCacheOptions::producer)
  };
  // `load` decodes the image; it is called only when the features are not
  // cached.
  std::shared_ptr<const Entry> Get(const std::string& image_path,
                                   const std::function<cv::Mat()>& load, const Method& method);

  // The matches of two cached images, kept on disk beside the features
  // (matching is deterministic), with the matching time measured when they
  // were computed and who computed them.
  struct MatchEntry {
    Matches matches;
    double match_seconds = 0.0;
    std::string producer;
  };
  // `rng_state`: the OpenCV random state matchers that draw from it start
  // from (rng_stream.h; null: a fresh one); part of the disk key.
  std::shared_ptr<const MatchEntry> GetMatches(const Entry& f0, const Entry& f1,
                                               const Method& method,
                                               const uint64_t* rng_state = nullptr);

  int disk_hits() const { return disk_hits_; }
  int extractions() const { return extractions_; }
  int match_disk_hits() const { return match_disk_hits_; }
  const FeatureCacheOptions& options() const { return options_; }

 private:
  // Notes an entry in the current ledger.
  void Note(bool extract, const std::string& key, double seconds,
            const std::string& producer) const;

  FeatureCacheOptions options_;
  std::string method_config_;
  std::string key_prefix_;  // key parts + method configuration
  std::mutex mutex_;
  std::map<std::string, std::shared_future<std::shared_ptr<const Entry>>> entries_;
  std::atomic<int> disk_hits_{0};
  std::atomic<int> extractions_{0};
  std::atomic<int> match_disk_hits_{0};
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
std::string EncodeFeatures(const Features& f, double extract_seconds,
                           const std::string& producer = "");
bool DecodeFeatures(const std::string& bytes, Features* f, double* extract_seconds,
                    std::string* producer = nullptr);

std::string EncodeMatches(const Matches& m, double seconds, const std::string& producer = "");
bool DecodeMatches(const std::string& bytes, Matches* m, double* seconds,
                   std::string* producer = nullptr);

}  // namespace citymatch
