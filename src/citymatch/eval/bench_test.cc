#include "citymatch/eval/bench.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <memory>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"

namespace citymatch {
namespace {

// A clock that moves only when the measured call says so: call k of `run`
// lasts durations[k] seconds.
struct FakeRuns {
  std::vector<double> durations;
  double now = 0;
  size_t calls = 0;
  std::function<void()> Run() {
    return [this] { now += durations.at(calls++); };
  }
  BenchClock Clock() {
    return [this] { return now; };
  }
};

TEST(TimeRuns, WarmUpIsNotTimedAndMedianMinMaxAreOfTheTimedRuns) {
  FakeRuns f{{100, 3, 1, 2, 5}};
  const BenchTimes t = TimeRuns(4, f.Run(), f.Clock());
  EXPECT_EQ(f.calls, 5u);
  EXPECT_EQ(t.runs, 4u);
  EXPECT_DOUBLE_EQ(t.min, 1);
  EXPECT_DOUBLE_EQ(t.max, 5);
  EXPECT_DOUBLE_EQ(t.median, 3);  // upper middle of {1, 2, 3, 5}
}

TEST(TimeRuns, OddCountMedianAndAtLeastOneRun) {
  FakeRuns odd{{0, 0.3, 0.1, 0.2}};
  const BenchTimes t = TimeRuns(3, odd.Run(), odd.Clock());
  EXPECT_DOUBLE_EQ(t.median, 0.2);
  FakeRuns none{{7, 2}};
  const BenchTimes one = TimeRuns(0, none.Run(), none.Clock());
  EXPECT_EQ(none.calls, 2u);
  EXPECT_EQ(one.runs, 1u);
  EXPECT_DOUBLE_EQ(one.median, 2);
  EXPECT_DOUBLE_EQ(one.min, 2);
  EXPECT_DOUBLE_EQ(one.max, 2);
}

TEST(TimeRuns, RealClockCountsCalls) {
  int calls = 0;
  const BenchTimes t = TimeRuns(3, [&] { ++calls; });
  EXPECT_EQ(calls, 4);
  EXPECT_EQ(t.runs, 3u);
  EXPECT_LE(t.min, t.median);
  EXPECT_LE(t.median, t.max);
}

TEST(BenchReport, TimesAndThroughputLines) {
  BenchTimes t{0.0123, 0.011, 0.0142, 5};
  EXPECT_EQ(FormatBenchTimes("extract per image", t),
            "extract per image: median 12.3 ms (min 11.0, max 14.2, 5 runs)\n");
  NetworkThroughput n{2.5e9, 20.0, 80.0};
  EXPECT_EQ(FormatNetworkThroughput(n),
            "network: 2.50 GFLOP per call (convolutions and matrix products), 20.0 GFLOP/s\n"
            "machine sgemm (LibTorch, 1024^3, same run): 80.0 GFLOP/s; network at 25 % of it\n");
}

TEST(BenchReport, PeakRssIsPositive) { EXPECT_GT(PeakRssMiB(), 0.0); }

TEST(NetworkThroughput, NoNetworkArithmeticOutsideLibTorch) {
  int calls = 0;
  const NetworkThroughput n =
      MeasureNetworkThroughput([&] { ++calls; }, BenchTimes{0.5, 0.5, 0.5, 1});
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(n.flops, 0.0);
  EXPECT_EQ(n.gflops_per_s, 0.0);
  EXPECT_GT(n.sgemm_gflops_per_s, 0.0);
}

// One procedural scene for the tests below (generating it takes a moment).
class BenchSceneTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { scene_ = new BenchScene(); }
  static void TearDownTestSuite() {
    delete scene_;
    scene_ = nullptr;
  }
  static BenchScene* scene_;
};
BenchScene* BenchSceneTest::scene_ = nullptr;

TEST_F(BenchSceneTest, OnePairInATemporaryFolderThatGoesWithTheScene) {
  EXPECT_TRUE(FileExists(scene_->facade()));
  EXPECT_TRUE(FileExists(scene_->camera()));
  EXPECT_NE(scene_->facade(), scene_->camera());
  std::string root;
  {
    const BenchScene other;
    root = other.root();
    EXPECT_TRUE(std::filesystem::is_directory(root));
    EXPECT_NE(root, scene_->root());
  }
  EXPECT_FALSE(std::filesystem::exists(root));
}

TEST_F(BenchSceneTest, ExtractAClassicalMethod) {
  BenchExtractOptions o;
  o.method = "orb+nn";
  o.size = 640;
  o.repeat = 2;
  o.image = scene_->camera();
  const BenchExtractResult r = BenchExtract(o);
  EXPECT_EQ(r.image, scene_->camera());
  EXPECT_EQ(r.width, 1280);
  EXPECT_EQ(r.height, 960);
  EXPECT_GT(r.keypoints, 100u);
  EXPECT_LE(r.keypoints, 2048u);
  EXPECT_EQ(r.times.runs, 2u);
  EXPECT_EQ(r.network.flops, 0.0);  // OpenCV, not LibTorch
  const std::string report = FormatBenchExtract(r);
  EXPECT_EQ(
      report.rfind("method orb+nn  image " + r.image + " (1280x960) resized to long side 640", 0),
      0u)
      << report;
  EXPECT_NE(report.find("extract per image: median"), std::string::npos) << report;
  EXPECT_NE(report.find("peak memory (max RSS)"), std::string::npos) << report;
  // The JSON holds the same figures, the baseline and the environment.
  const nlohmann::json j = BenchExtractJson(r);
  EXPECT_EQ(j["bench"], "extract");
  EXPECT_EQ(j["method"], "orb+nn");
  EXPECT_EQ(j["keypoints"], r.keypoints);
  EXPECT_EQ(j["extract"]["median_s"], r.times.median);
  EXPECT_EQ(j["extract"]["runs"], 2);
  EXPECT_EQ(j["network"]["sgemm_gflops_per_s"], r.network.sgemm_gflops_per_s);
  EXPECT_EQ(j["peak_rss_mib"], r.peak_rss_mib);
  EXPECT_EQ(j["threads"], r.threads);
  EXPECT_GE(j["machine"]["cores"].get<int>(), 1);
  EXPECT_TRUE(j["versions"]["libtorch"].is_string());
}

TEST(BenchJson, MatchFiguresAndShareOfSgemm) {
  BenchMatchResult r;
  r.method = "superpoint+lightglue";
  r.sparse = true;
  r.keypoints0 = 2048;
  r.keypoints1 = 2000;
  r.matches = 900;
  r.match = {4.0, 3.5, 4.5, 5};
  r.whole_pair = {10.0, 9.0, 11.0, 2};
  r.network = {8e11, 200.0, 250.0};
  const nlohmann::json j = BenchMatchJson(r);
  EXPECT_EQ(j["bench"], "match");
  EXPECT_EQ(j["match"]["median_s"], 4.0);
  EXPECT_EQ(j["whole_pair"]["min_s"], 9.0);
  EXPECT_DOUBLE_EQ(j["network"]["share_of_sgemm"].get<double>(), 0.8);
  EXPECT_EQ(j["keypoints1"], 2000);
  r.sparse = false;
  r.network.sgemm_gflops_per_s = 0;  // no baseline: no share
  const nlohmann::json d = BenchMatchJson(r);
  EXPECT_FALSE(d.contains("whole_pair"));
  EXPECT_TRUE(d["network"]["share_of_sgemm"].is_null());
}

TEST_F(BenchSceneTest, MatchASparseMethodTimesTheMatcherAndTheWholePair) {
  BenchMatchOptions o;
  o.method = "orb+nn";
  o.keypoints = 500;
  o.repeat = 3;
  o.image0 = scene_->facade();
  o.image1 = scene_->camera();
  const BenchMatchResult r = BenchMatch(o);
  EXPECT_EQ(r.size, 1600);  // the MegaDepth reference
  EXPECT_TRUE(r.sparse);
  EXPECT_GT(r.keypoints0, 0u);
  EXPECT_LE(r.keypoints0, 500u);
  EXPECT_LE(r.keypoints1, 500u);
  EXPECT_GT(r.matches, 0u);
  EXPECT_EQ(r.match.runs, 3u);
  EXPECT_EQ(r.whole_pair.runs, 1u);  // repeat / 2
  const std::string report = FormatBenchMatch(r);
  EXPECT_NE(report.find("(at most 500 per image)\nmatches " + std::to_string(r.matches) +
                        "\nmatch per pair (matcher only): median"),
            std::string::npos)
      << report;
  EXPECT_NE(report.find("whole pair (extract both + match): median"), std::string::npos) << report;
}

TEST(BenchMatch, NeedsBothImagesOrNone) {
  BenchMatchOptions o;
  o.method = "orb+nn";
  o.image0 = "a.png";
  try {
    BenchMatch(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("give both --image0 and --image1"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace citymatch
