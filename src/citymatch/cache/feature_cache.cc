#include "citymatch/cache/feature_cache.h"

#include <cstdlib>
#include <cstring>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/hash.h"
#include "citymatch/core/log.h"
#include "citymatch/core/timer.h"
#include "citymatch/image/image.h"

namespace citymatch {

namespace {

constexpr char kMagic[8] = {'C', 'M', 'F', 'E', 'A', 'T', '1', '\0'};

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
  size_t pos() const { return pos_; }

 private:
  const std::string& s_;
  size_t pos_ = 0;
};

}  // namespace

std::string EncodeFeatures(const Features& f, double extract_seconds) {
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
  Put(&payload, extract_seconds);
  std::string out(kMagic, sizeof(kMagic));
  out += payload;
  out += HashHex(payload);
  return out;
}

bool DecodeFeatures(const std::string& bytes, Features* f, double* extract_seconds) {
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
  if (!r.Get(&binary) || !r.Get(&w) || !r.Get(&h) || !r.Get(&out.scale_x) || !r.Get(&out.scale_y) ||
      !r.Get(extract_seconds)) {
    return false;
  }
  if (r.pos() != payload.size()) return false;
  out.binary = binary != 0;
  out.image_width = w;
  out.image_height = h;
  *f = std::move(out);
  return true;
}

FeatureCache::FeatureCache(std::string dir, std::string method_config)
    : dir_(std::move(dir)), method_config_(std::move(method_config)) {
  if (!dir_.empty()) CreateDirectories(dir_);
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
  if (!owner) return future.get();
  try {
    std::string disk_path;
    std::string entry_key;
    if (!dir_.empty()) {
      const std::string key = HashHex(method_config_ + "|" + HashHex(ReadFile(image_path)));
      disk_path = JoinPath(dir_, key + ".feat");
      entry_key = key;
      if (FileExists(disk_path)) {
        auto entry = std::make_shared<Entry>();
        entry->key = entry_key;
        if (DecodeFeatures(ReadFile(disk_path), &entry->features, &entry->extract_seconds)) {
          ++disk_hits_;
          promise.set_value(entry);
          return future.get();
        }
        LogWarning(disk_path + ": corrupt feature cache entry, extracting again");
      }
    }
    auto entry = std::make_shared<Entry>();
    entry->key = entry_key;
    const cv::Mat rgb = load();
    Timer timer;
    entry->features = method.Extract(rgb);
    entry->extract_seconds = timer.ElapsedSeconds();
    ++extractions_;
    if (!disk_path.empty()) {
      WriteFileAtomic(disk_path, EncodeFeatures(entry->features, entry->extract_seconds));
    }
    promise.set_value(entry);
  } catch (...) {
    promise.set_exception(std::current_exception());
    // Forget the failed entry so nobody waits on it again.
    std::lock_guard<std::mutex> lock(mutex_);
    entries_.erase(image_path);
  }
  return future.get();
}

namespace {
constexpr char kMatchMagic[8] = {'C', 'M', 'M', 'A', 'T', 'C', '1', '\0'};
}  // namespace

std::string EncodeMatches(const Matches& m, double seconds) {
  std::string payload;
  const uint64_t n = m.size();
  Put(&payload, n);
  for (const Match& x : m) {
    const int32_t i0 = x.i0, i1 = x.i1;
    Put(&payload, i0);
    Put(&payload, i1);
    Put(&payload, x.score);
  }
  Put(&payload, seconds);
  std::string out(kMatchMagic, sizeof(kMatchMagic));
  out += payload;
  out += HashHex(payload);
  return out;
}

bool DecodeMatches(const std::string& bytes, Matches* m, double* seconds) {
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
  if (!r.Get(seconds) || r.pos() != payload.size()) return false;
  *m = std::move(out);
  return true;
}

std::shared_ptr<const FeatureCache::MatchEntry> FeatureCache::GetMatches(
    const Entry& f0, const Entry& f1, const Method& method, const uint64_t* rng_state) {
  std::string disk_path;
  if (!dir_.empty() && !f0.key.empty() && !f1.key.empty()) {
    std::string key = method_config_ + "|" + f0.key + "|" + f1.key;
    if (rng_state && method.UsesRngStream()) key += "|rng=" + std::to_string(*rng_state);
    disk_path = JoinPath(dir_, HashHex(key) + ".match");
    if (FileExists(disk_path)) {
      auto entry = std::make_shared<MatchEntry>();
      if (DecodeMatches(ReadFile(disk_path), &entry->matches, &entry->match_seconds)) {
        return entry;
      }
      LogWarning(disk_path + ": corrupt match cache entry, matching again");
    }
  }
  auto entry = std::make_shared<MatchEntry>();
  Timer timer;
  entry->matches = rng_state ? method.MatchFeatures(f0.features, f1.features, *rng_state)
                             : method.MatchFeatures(f0.features, f1.features);
  entry->match_seconds = timer.ElapsedSeconds();
  if (!disk_path.empty()) {
    WriteFileAtomic(disk_path, EncodeMatches(entry->matches, entry->match_seconds));
  }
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

std::string DefaultFeatureCacheDir() {
  if (const char* env = std::getenv("CITYMATCH_CACHE")) return JoinPath(env, "features");
  if (const char* xdg = std::getenv("XDG_CACHE_HOME")) {
    return JoinPath(JoinPath(xdg, "citymatch"), "features");
  }
  if (const char* home = std::getenv("HOME")) {
    return JoinPath(JoinPath(JoinPath(home, ".cache"), "citymatch"), "features");
  }
  return "";
}

}  // namespace citymatch
