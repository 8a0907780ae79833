#include "citymatch/cache/feature_cache.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>

#include "citymatch/cache/work_ledger.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/version.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

std::string FreshDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("citymatch_feature_cache_" + name);
  fs::remove_all(p);
  return p.string();
}

TEST(FeatureCodec, RoundTripAndCorruptionDetected) {
  Features f;
  f.keypoints = {{1.25, 2.5}, {1000.125, 2047.875}};
  f.scores = {0.5f, 0.25f};
  f.descriptors = (cv::Mat_<float>(2, 3) << 1, 2, 3, 4, 5, 6);
  f.image_width = 2464;
  f.image_height = 2056;
  f.scale_x = 0.649;
  f.scale_y = 0.6493;
  const std::string bytes = EncodeFeatures(f, 1.5);
  Features g;
  double secs = 0;
  ASSERT_TRUE(DecodeFeatures(bytes, &g, &secs));
  EXPECT_EQ(secs, 1.5);
  EXPECT_EQ(g.keypoints, f.keypoints);
  EXPECT_EQ(g.scores, f.scores);
  EXPECT_EQ(cv::norm(g.descriptors, f.descriptors, cv::NORM_INF), 0.0);
  EXPECT_EQ(g.image_width, 2464);
  EXPECT_EQ(g.scale_y, 0.6493);
  // Any flipped byte, truncation or garbage is rejected.
  for (size_t pos : {size_t(9), bytes.size() / 2, bytes.size() - 1}) {
    std::string bad = bytes;
    bad[pos] ^= 0x5a;
    EXPECT_FALSE(DecodeFeatures(bad, &g, &secs)) << pos;
  }
  EXPECT_FALSE(DecodeFeatures(bytes.substr(0, bytes.size() - 3), &g, &secs));
  EXPECT_FALSE(DecodeFeatures("garbage", &g, &secs));
  // The producer travels with the entry.
  std::string who;
  ASSERT_TRUE(DecodeFeatures(EncodeFeatures(f, 0.25, "run A"), &g, &secs, &who));
  EXPECT_EQ(who, "run A");
  EXPECT_EQ(secs, 0.25);
  Matches m = {{0, 1, 0.5f}, {1, 0, 0.25f}};
  Matches m2;
  ASSERT_TRUE(DecodeMatches(EncodeMatches(m, 0.125, "run B"), &m2, &secs, &who));
  EXPECT_EQ(who, "run B");
  EXPECT_EQ(secs, 0.125);
  ASSERT_EQ(m2.size(), 2u);
  EXPECT_EQ(m2[1].i0, 1);
  // A negative time is not a time.
  EXPECT_FALSE(DecodeFeatures(EncodeFeatures(f, -1.0), &g, &secs));
}

TEST(CacheKeyParts, NameEveryPart) {
  const CacheKeyParts p = CurrentCacheKeyParts();
  EXPECT_EQ(p.schema, kFeatureCacheSchema);
  EXPECT_NE(p.program.find(CITYMATCH_VERSION), std::string::npos) << p.program;
  EXPECT_FALSE(p.opencv.empty());
  EXPECT_FALSE(p.torch.empty());
  const std::string s = p.ToString();
  for (const std::string& part : {p.program, p.opencv, p.torch}) {
    EXPECT_NE(s.find(part), std::string::npos) << s;
  }
}

// One keypoint at (image width, 0); counts its calls.
class CountingExtractor : public FeatureExtractor {
 public:
  explicit CountingExtractor(std::atomic<int>* calls) : calls_(calls) {}
  Features Extract(const cv::Mat& rgb) const override {
    ++*calls_;
    Features f;
    f.keypoints = {{static_cast<double>(rgb.cols), 0.0}};
    f.scores = {1.0f};
    f.image_width = rgb.cols;
    f.image_height = rgb.rows;
    return f;
  }

 private:
  std::atomic<int>* calls_;
};

class NoMatcher : public FeatureMatcher {
 public:
  Matches Match(const Features&, const Features&) const override { return {}; }
};

// A cache folder, one image file, a counting method and a loader: what the
// cache tests share.
struct CountingSetup {
  explicit CountingSetup(const std::string& name)
      : dir(FreshDir(name)),
        img(FreshDir(name + "_img") + ".bin"),
        method("counting", std::make_unique<CountingExtractor>(&calls),
               std::make_unique<NoMatcher>()) {
    WriteFileAtomic(img, "image bytes");
  }
  static cv::Mat Load() { return cv::Mat(4, 7, CV_8UC3, cv::Scalar(1, 2, 3)); }
  const std::string dir, img;
  std::atomic<int> calls{0};
  const Method method;
};

TEST(FeatureCache, ExtractsOncePerImageAndRecoversFromCorruptEntries) {
  CountingSetup t("cache");
  const std::string &dir = t.dir, &img = t.img;
  std::atomic<int>& calls = t.calls;
  const Method& method = t.method;
  const auto load = &CountingSetup::Load;
  {
    FeatureCache cache(dir, "counting|cfg");
    const auto a = cache.Get(img, load, method);
    const auto b = cache.Get(img, load, method);
    EXPECT_EQ(a.get(), b.get());
    EXPECT_EQ(calls, 1);
    EXPECT_EQ(a->features.keypoints[0].x(), 7.0);
  }
  {
    FeatureCache cache(dir, "counting|cfg");  // a new run: from disk
    cache.Get(img, load, method);
    EXPECT_EQ(calls, 1);
    EXPECT_EQ(cache.disk_hits(), 1);
  }
  {
    FeatureCache cache(dir, "counting|other");  // other configuration: new key
    cache.Get(img, load, method);
    EXPECT_EQ(calls, 2);
  }
  for (const auto& e : fs::directory_iterator(dir)) WriteFileAtomic(e.path().string(), "xx");
  {
    FeatureCache cache(dir, "counting|cfg");
    const auto c = cache.Get(img, load, method);
    EXPECT_EQ(calls, 3);  // corrupt entry recomputed
    EXPECT_EQ(c->features.keypoints[0].x(), 7.0);
  }
  // Changing the image content changes the key.
  WriteFileAtomic(img, "other image bytes");
  {
    FeatureCache cache(dir, "counting|cfg");
    cache.Get(img, load, method);
    EXPECT_EQ(calls, 4);
  }
}

// Each part of the key (schema, program, OpenCV, LibTorch versions) makes a
// warm cache miss when it changes; the same parts hit.
TEST(FeatureCache, AnyKeyPartChangedRecomputes) {
  CountingSetup t("keyparts");
  const std::string &dir = t.dir, &img = t.img;
  std::atomic<int>& calls = t.calls;
  const Method& method = t.method;
  const auto load = &CountingSetup::Load;
  auto run = [&](const CacheKeyParts& parts) {
    FeatureCacheOptions o;
    o.dir = dir;
    o.key_parts = parts;
    FeatureCache cache(o, "counting|cfg");
    const auto f = cache.Get(img, load, method);
    cache.GetMatches(*f, *f, method);
    return std::make_pair(cache.disk_hits(), cache.match_disk_hits());
  };
  const CacheKeyParts base = CurrentCacheKeyParts();
  EXPECT_EQ(run(base), std::make_pair(0, 0));
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(run(base), std::make_pair(1, 1));  // warm: nothing recomputed
  EXPECT_EQ(calls, 1);
  CacheKeyParts schema = base;
  schema.schema = base.schema + 1;
  CacheKeyParts program = base;
  program.program = base.program + "-next";
  CacheKeyParts opencv = base;
  opencv.opencv = "4.99.0";
  CacheKeyParts torch = base;
  torch.torch = "9.9.9";
  int expected = 1;
  for (const CacheKeyParts& changed : {schema, program, opencv, torch}) {
    EXPECT_EQ(run(changed), std::make_pair(0, 0)) << changed.ToString();
    EXPECT_EQ(calls, ++expected) << changed.ToString();
  }
  EXPECT_EQ(run(base), std::make_pair(1, 1));
  EXPECT_EQ(calls, expected);
}

// Reading off (--overwrite) recomputes and replaces the entry.
TEST(FeatureCache, OverwriteDoesNotRead) {
  CountingSetup t("noread");
  const std::string &dir = t.dir, &img = t.img;
  std::atomic<int>& calls = t.calls;
  const Method& method = t.method;
  const auto load = &CountingSetup::Load;
  FeatureCacheOptions o;
  o.dir = dir;
  { FeatureCache(o, "c").Get(img, load, method); }
  o.read = false;
  {
    FeatureCache cache(o, "c");
    cache.Get(img, load, method);
    EXPECT_EQ(cache.disk_hits(), 0);
  }
  EXPECT_EQ(calls, 2);
}

// Within a ledger scope: work this producer did is measured, work of
// another producer's entries is not, shared work keeps one key.
TEST(FeatureCache, NotesWorkInTheLedger) {
  const std::string dir = FreshDir("ledger");
  const std::string img0 = FreshDir("ledger_img0") + ".bin";
  const std::string img1 = FreshDir("ledger_img1") + ".bin";
  WriteFileAtomic(img0, "image 0");
  WriteFileAtomic(img1, "image 1");
  std::atomic<int> calls{0};
  const Method method("counting", std::make_unique<CountingExtractor>(&calls),
                      std::make_unique<NoMatcher>());
  auto load = [] { return cv::Mat(4, 7, CV_8UC3, cv::Scalar(1, 2, 3)); };
  FeatureCacheOptions o;
  o.dir = dir;
  o.producer = "run A";
  nlohmann::json a0, a1;
  {
    FeatureCache cache(o, "c");
    WorkLedger l0, l1;
    {
      const WorkLedgerScope scope(&l0);
      const auto f0 = cache.Get(img0, load, method);
      const auto f1 = cache.Get(img1, load, method);
      cache.GetMatches(*f0, *f1, method);
    }
    {
      const WorkLedgerScope scope(&l1);  // a second pair sharing image 0
      cache.Get(img0, load, method);
    }
    EXPECT_EQ(CurrentWorkLedger(), nullptr);
    a0 = l0.ToJson();
    a1 = l1.ToJson();
  }
  EXPECT_EQ(a0["extract"].size(), 2u);
  EXPECT_EQ(a0["match"].size(), 1u);
  EXPECT_TRUE(a0["elsewhere"].empty());
  ASSERT_EQ(a1["extract"].size(), 1u);
  EXPECT_TRUE(a0["extract"].contains(a1["extract"].begin().key()));
  const WorkTotals t = SumWork({a0, a1});
  EXPECT_EQ(t.extract_items, 2);  // image 0 once
  EXPECT_EQ(t.match_items, 1);
  EXPECT_EQ(t.pairs_not_measured, 0);

  // Another run on the same cache: everything from elsewhere.
  o.producer = "run B";
  FeatureCache cache(o, "c");
  WorkLedger l;
  {
    const WorkLedgerScope scope(&l);
    const auto f0 = cache.Get(img0, load, method);
    const auto f1 = cache.Get(img1, load, method);
    cache.GetMatches(*f0, *f1, method);
  }
  EXPECT_EQ(calls, 2);
  const nlohmann::json b = l.ToJson();
  for (const char* kind : {"extract", "match"}) {
    for (const auto& item : b[kind].items()) EXPECT_TRUE(item.value().is_null()) << kind;
  }
  EXPECT_EQ(b["elsewhere"], nlohmann::json::array({"run A"}));
  const WorkTotals tb = SumWork({b});
  EXPECT_EQ(tb.pairs_not_measured, 1);
  EXPECT_EQ(tb.elsewhere, std::vector<std::string>{"run A"});
}

}  // namespace
}  // namespace citymatch
