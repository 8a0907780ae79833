#include "citymatch/cache/feature_cache.h"

#include <cstdlib>
#include <cstring>
#include <opencv2/core/version.hpp>

#include "citymatch/cache/work_ledger.h"
#include "citymatch/core/build_id.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/core/version.h"
#include "citymatch/image/image.h"
#include "citymatch/nn/torch_threads.h"

namespace citymatch {

namespace {

constexpr char kMagic[8] = {'C', 'M', 'F', 'E', 'A', 'T', '2', '\0'};

template <typename T>
void Put(std::string* s, const T& v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

class Reader {
 public:
  explicit Reader(const std::string& s) : s_(s) {}
  template <typename T>
  bool Get(T* v) {
    if (pos_ + sizeof(T) > s_.size()) return false;
    std::memcpy(v, s_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool GetBytes(void* dst, size_t n) {
    if (pos_ + n > s_.size()) return false;
    std::memcpy(dst, s_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  bool GetString(std::string* out) {
    uint32_t n = 0;
    if (!Get(&n) || n > s_.size() - pos_) return false;
    out->assign(s_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  size_t pos() const { return pos_; }

 private:
  const std::string& s_;
  size_t pos_ = 0;
};

void PutString(std::string* s, const std::string& v) {
  const uint32_t n = static_cast<uint32_t>(v.size());
  Put(s, n);
  s->append(v);
}

}  // namespace

std::string CacheKeyParts::ToString() const {
  return "schema=" + std::to_string(schema) + "|program=" + program + "|opencv=" + opencv +
         "|torch=" + torch;
}

CacheKeyParts CurrentCacheKeyParts() {
  CacheKeyParts p;
  p.schema = kFeatureCacheSchema;
  p.program = std::string(CITYMATCH_VERSION) + "+" + BuildId();
  p.opencv = CV_VERSION;
  p.torch = TorchVersion();
  return p;
}

std::string EncodeFeatures(const Features& f, double extract_seconds, const std::string& producer) {
  std::string payload;
  const uint64_t n = f.keypoints.size();
  Put(&payload, n);
  for (const Eigen::Vector2d& k : f.keypoints) {
    Put(&payload, k.x());
    Put(&payload, k.y());
  }
  const uint64_t ns = f.scores.size();
  Put(&payload, ns);
  for (float s : f.scores) Put(&payload, s);
  cv::Mat d = f.descriptors.isContinuous() ? f.descriptors : f.descriptors.clone();
  const int32_t rows = d.rows, cols = d.cols, type = d.type();
  Put(&payload, rows);
  Put(&payload, cols);
  Put(&payload, type);
  const uint64_t nbytes = d.empty() ? 0 : d.total() * d.elemSize();
  Put(&payload, nbytes);
  if (nbytes) payload.append(reinterpret_cast<const char*>(d.data), nbytes);
  const uint8_t binary = f.binary ? 1 : 0;
  Put(&payload, binary);
  const int32_t w = f.image_width, h = f.image_height;
  Put(&payload, w);
  Put(&payload, h);
  Put(&payload, f.scale_x);
  Put(&payload, f.scale_y);
  PutString(&payload, producer);
  Put(&payload, extract_seconds);
  std::string out(kMagic, sizeof(kMagic));
  out += payload;
  out += HashHex(payload);
  return out;
}

bool DecodeFeatures(const std::string& bytes, Features* f, double* extract_seconds,
                    std::string* producer) {
  if (bytes.size() < sizeof(kMagic) + 16) return false;
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) return false;
  const std::string payload = bytes.substr(sizeof(kMagic), bytes.size() - sizeof(kMagic) - 16);
  if (HashHex(payload) != bytes.substr(bytes.size() - 16)) return false;
  Reader r(payload);
  Features out;
  uint64_t n = 0;
  if (!r.Get(&n) || n > payload.size() / 16) return false;
  out.keypoints.resize(n);
  for (auto& k : out.keypoints) {
    if (!r.Get(&k.x()) || !r.Get(&k.y())) return false;
  }
  uint64_t ns = 0;
  if (!r.Get(&ns) || ns > payload.size() / 4) return false;
  out.scores.resize(ns);
  for (float& s : out.scores) {
    if (!r.Get(&s)) return false;
  }
  int32_t rows, cols, type;
  uint64_t nbytes;
  if (!r.Get(&rows) || !r.Get(&cols) || !r.Get(&type) || !r.Get(&nbytes)) return false;
  if (rows < 0 || cols < 0 || nbytes > payload.size()) return false;
  if (rows > 0 && cols > 0) {
    if (type != CV_32F && type != CV_8U) return false;
    out.descriptors.create(rows, cols, type);
    if (nbytes != out.descriptors.total() * out.descriptors.elemSize()) return false;
    if (!r.GetBytes(out.descriptors.data, nbytes)) return false;
  } else if (nbytes != 0) {
    return false;
  }
  uint8_t binary;
  int32_t w, h;
  std::string who;
  double seconds = 0.0;
  if (!r.Get(&binary) || !r.Get(&w) || !r.Get(&h) || !r.Get(&out.scale_x) || !r.Get(&out.scale_y) ||
      !r.GetString(&who) || !r.Get(&seconds)) {
    return false;
  }
  if (r.pos() != payload.size() || !(seconds >= 0.0)) return false;
  *extract_seconds = seconds;
  if (producer) *producer = who;
  out.binary = binary != 0;
  out.image_width = w;
  out.image_height = h;
  *f = std::move(out);
  return true;
}

FeatureCache::FeatureCache(FeatureCacheOptions options, std::string method_config)
    : options_(std::move(options)), method_config_(std::move(method_config)) {
  key_prefix_ = options_.key_parts.ToString() + "|" + method_config_;
  if (!options_.dir.empty()) CreateDirectories(options_.dir);
}

namespace {
FeatureCacheOptions OptionsWithDir(std::string dir) {
  FeatureCacheOptions o;
  o.dir = std::move(dir);
  return o;
}
}  // namespace

FeatureCache::FeatureCache(std::string dir, std::string method_config)
    : FeatureCache(OptionsWithDir(std::move(dir)), std::move(method_config)) {}

void FeatureCache::Note(bool extract, const std::string& key, double seconds,
                        const std::string& producer) const {
  WorkLedger* ledger = CurrentWorkLedger();
  if (!ledger) return;
  const WorkLedger::Kind kind = extract ? WorkLedger::Kind::kExtract : WorkLedger::Kind::kMatch;
  if (producer == options_.producer) {
    ledger->Add(kind, key, seconds);
  } else {
    ledger->AddElsewhere(kind, key, producer.empty() ? "an unnamed run" : producer);
  }
}

std::shared_ptr<const FeatureCache::Entry> FeatureCache::Get(const std::string& image_path,
                                                             const std::function<cv::Mat()>& load,
                                                             const Method& method) {
  std::promise<std::shared_ptr<const Entry>> promise;
  std::shared_future<std::shared_ptr<const Entry>> future;
  bool owner = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = entries_.find(image_path);
    if (it != entries_.end()) {
      future = it->second;
    } else {
      future = promise.get_future().share();
      entries_.emplace(image_path, future);
      owner = true;
    }
  }
  if (!owner) {
    std::shared_ptr<const Entry> entry = future.get();
    Note(true, entry->key, entry->extract_seconds, entry->producer);
    return entry;
  }
  try {
    // The content key, also without a disk cache: a pair's ledger names the
    // same work whether or not it was cached.
    const std::string key = HashHex(key_prefix_ + "|" + HashHex(ReadFile(image_path)));
    std::string disk_path;
    if (!options_.dir.empty()) {
      disk_path = JoinPath(options_.dir, key + ".feat");
      if (options_.read && FileExists(disk_path)) {
        auto entry = std::make_shared<Entry>();
        entry->key = key;
        if (DecodeFeatures(ReadFile(disk_path), &entry->features, &entry->extract_seconds,
                           &entry->producer)) {
          ++disk_hits_;
          promise.set_value(entry);
          Note(true, entry->key, entry->extract_seconds, entry->producer);
          return entry;
        }
        LogWarning(disk_path + ": corrupt feature cache entry, extracting again");
      }
    }
    auto entry = std::make_shared<Entry>();
    entry->key = key;
    entry->producer = options_.producer;
    const cv::Mat rgb = load();
    Timer timer;
    entry->features = method.Extract(rgb);
    entry->extract_seconds = timer.ElapsedSeconds();
    ++extractions_;
    if (!disk_path.empty()) {
      WriteFileAtomic(disk_path,
                      EncodeFeatures(entry->features, entry->extract_seconds, entry->producer));
    }
    promise.set_value(entry);
    Note(true, entry->key, entry->extract_seconds, entry->producer);
    return entry;
  } catch (...) {
    promise.set_exception(std::current_exception());
    // Forget the failed entry so nobody waits on it again.
    {
      std::lock_guard<std::mutex> lock(mutex_);
      entries_.erase(image_path);
    }
    throw;
  }
}

namespace {
constexpr char kMatchMagic[8] = {'C', 'M', 'M', 'A', 'T', 'C', '2', '\0'};
}  // namespace

std::string EncodeMatches(const Matches& m, double seconds, const std::string& producer) {
  std::string payload;
  const uint64_t n = m.size();
  Put(&payload, n);
  for (const Match& x : m) {
    const int32_t i0 = x.i0, i1 = x.i1;
    Put(&payload, i0);
    Put(&payload, i1);
    Put(&payload, x.score);
  }
  PutString(&payload, producer);
  Put(&payload, seconds);
  std::string out(kMatchMagic, sizeof(kMatchMagic));
  out += payload;
  out += HashHex(payload);
  return out;
}

bool DecodeMatches(const std::string& bytes, Matches* m, double* seconds, std::string* producer) {
  if (bytes.size() < sizeof(kMatchMagic) + 16) return false;
  if (std::memcmp(bytes.data(), kMatchMagic, sizeof(kMatchMagic)) != 0) return false;
  const std::string payload =
      bytes.substr(sizeof(kMatchMagic), bytes.size() - sizeof(kMatchMagic) - 16);
  if (HashHex(payload) != bytes.substr(bytes.size() - 16)) return false;
  Reader r(payload);
  uint64_t n = 0;
  if (!r.Get(&n) || n > payload.size() / 12) return false;
  Matches out(n);
  for (Match& x : out) {
    int32_t i0, i1;
    if (!r.Get(&i0) || !r.Get(&i1) || !r.Get(&x.score)) return false;
    x.i0 = i0;
    x.i1 = i1;
  }
  std::string who;
  double t = 0.0;
  if (!r.GetString(&who) || !r.Get(&t) || r.pos() != payload.size() || !(t >= 0.0)) return false;
  *seconds = t;
  if (producer) *producer = who;
  *m = std::move(out);
  return true;
}

std::shared_ptr<const FeatureCache::MatchEntry> FeatureCache::GetMatches(
    const Entry& f0, const Entry& f1, const Method& method, const uint64_t* rng_state) {
  // Matchers that draw from OpenCV's random state depend on the state they
  // start from: it is part of the key.
  std::string key_text = key_prefix_ + "|" + f0.key + "|" + f1.key;
  if (rng_state && method.UsesRngStream()) key_text += "|rng=" + std::to_string(*rng_state);
  const std::string key = HashHex(key_text);
  const std::string disk_path =
      options_.dir.empty() ? std::string() : JoinPath(options_.dir, key + ".match");
  if (!disk_path.empty() && options_.read && FileExists(disk_path)) {
    auto entry = std::make_shared<MatchEntry>();
    if (DecodeMatches(ReadFile(disk_path), &entry->matches, &entry->match_seconds,
                      &entry->producer)) {
      ++match_disk_hits_;
      Note(false, key, entry->match_seconds, entry->producer);
      return entry;
    }
    LogWarning(disk_path + ": corrupt match cache entry, matching again");
  }
  auto entry = std::make_shared<MatchEntry>();
  entry->producer = options_.producer;
  Timer timer;
  entry->matches = rng_state ? method.MatchFeatures(f0.features, f1.features, *rng_state)
                             : method.MatchFeatures(f0.features, f1.features);
  entry->match_seconds = timer.ElapsedSeconds();
  if (!disk_path.empty()) {
    WriteFileAtomic(disk_path,
                    EncodeMatches(entry->matches, entry->match_seconds, entry->producer));
  }
  Note(false, key, entry->match_seconds, entry->producer);
  return entry;
}

PairMatches MatchImagePair(const Method& method, FeatureCache& cache, const std::string& path0,
                           const std::string& path1, const PairGroundTruth* gt,
                           const uint64_t* rng_state) {
  PairMatches pm;
  if (!method.sparse()) {
    const cv::Mat rgb0 = LoadImageRGB(path0);
    const cv::Mat rgb1 = LoadImageRGB(path1);
    Timer timer;
    pm = method.MatchPair(rgb0, rgb1, gt);
    if (pm.match_seconds == 0.0 && pm.extract_seconds == 0.0) {
      pm.match_seconds = timer.ElapsedSeconds();
    }
    // A dense method's work belongs to its pair alone.
    if (WorkLedger* ledger = CurrentWorkLedger()) {
      ledger->AddOwn(pm.extract_seconds + pm.match_seconds);
    }
    pm.width0 = rgb0.cols;
    pm.height0 = rgb0.rows;
    pm.width1 = rgb1.cols;
    pm.height1 = rgb1.rows;
    return pm;
  }
  const auto f0 = cache.Get(
      path0, [&] { return LoadImageRGB(path0); }, method);
  const auto f1 = cache.Get(
      path1, [&] { return LoadImageRGB(path1); }, method);
  const auto m = cache.GetMatches(*f0, *f1, method, rng_state);
  pm.matches = m->matches;
  pm.match_seconds = m->match_seconds;
  pm.extract_seconds = f0->extract_seconds + f1->extract_seconds;
  pm.keypoints0 = f0->features.keypoints;
  pm.keypoints1 = f1->features.keypoints;
  pm.scale0_x = f0->features.scale_x;
  pm.scale0_y = f0->features.scale_y;
  pm.scale1_x = f1->features.scale_x;
  pm.scale1_y = f1->features.scale_y;
  pm.width0 = f0->features.image_width;
  pm.height0 = f0->features.image_height;
  pm.width1 = f1->features.image_width;
  pm.height1 = f1->features.image_height;
  return pm;
}

}  // namespace citymatch
