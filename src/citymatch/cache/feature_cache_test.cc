#include "citymatch/cache/feature_cache.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>

#include "citymatch/core/file_util.h"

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

TEST(FeatureCache, ExtractsOncePerImageAndRecoversFromCorruptEntries) {
  const std::string dir = FreshDir("cache");
  const std::string img = FreshDir("cache_img") + ".bin";
  WriteFileAtomic(img, "image bytes");
  std::atomic<int> calls{0};
  const Method method("counting", std::make_unique<CountingExtractor>(&calls),
                      std::make_unique<NoMatcher>());
  auto load = [] { return cv::Mat(4, 7, CV_8UC3, cv::Scalar(1, 2, 3)); };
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

}  // namespace
}  // namespace citymatch
