#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>

#include "citymatch/core/test_paths.h"
#include "citymatch/core/error.h"
#include "citymatch/core/timer.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/method.h"
#include "citymatch/datasets/hpatches.h"
#include "citymatch/nn/weights.h"
#include "citymatch/nn/weights_test_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

const std::string kData = std::string(CITYMATCH_SHARED_DIR) + "/data/";
const std::string kWeights = std::string(CITYMATCH_SHARED_DIR) + "/weights";


class LearnedNnMethod : public ::testing::TestWithParam<std::string> {};

TEST_P(LearnedNnMethod, BoatGivesManyCorrectMatches) {
  ScopedWeightsDir weights(kWeights);
  const auto method = CreateMethod(GetParam(), MethodOptions{});
  const cv::Mat img0 = LoadImageRGB(kData + "boat/boat1.png");
  const cv::Mat img1 = LoadImageRGB(kData + "boat/boat2.png");
  const Eigen::Matrix3d h = ReadHPatchesHomography(kData + "boat/H.txt");
  method->Extract(img0);  // warm-up (allocators, thread pool)
  Timer timer;
  const PairMatches pm = method->MatchPair(img0, img1, nullptr);
  std::printf("%s: %zu / %zu keypoints, %zu matches, extract %.3f s per image at %dx%d "
              "(scale %.3f), match %.3f s\n",
              GetParam().c_str(), pm.keypoints0.size(), pm.keypoints1.size(),
              pm.matches.size(), pm.extract_seconds / 2, static_cast<int>(img0.cols * pm.scale0_x),
              static_cast<int>(img0.rows * pm.scale0_y), pm.scale0_x, pm.match_seconds);
  EXPECT_GT(pm.scale0_x, 1.8);  // 850 px long side -> 1600
  for (const auto& kp : pm.keypoints0) {
    ASSERT_GE(kp.x(), -0.5);
    ASSERT_LE(kp.x(), img0.cols - 0.5);
    ASSERT_GE(kp.y(), -0.5);
    ASSERT_LE(kp.y(), img0.rows - 0.5);
  }
  int good = 0;
  for (const Match& m : pm.matches) {
    const Eigen::Vector2d p = (h * pm.keypoints0[m.i0].homogeneous()).hnormalized();
    if ((p - pm.keypoints1[m.i1]).norm() < 3.0) ++good;
    ASSERT_LE(m.score, 1.0001f);
  }
  const double fraction = pm.matches.empty() ? 0.0 : double(good) / pm.matches.size();
  std::printf("%s: %d of %zu matches within 3 px (%.1f%%)\n", GetParam().c_str(), good,
              pm.matches.size(), 100 * fraction);
  EXPECT_GT(pm.matches.size(), 300u);
  // XFeat's own reference (match_xfeat: mutual NN, no similarity threshold)
  // gets 60.1% on this pair at 1600 px and 61.6% at the native size, so 80%
  // holds for ALIKED only (82% here).
  EXPECT_GT(fraction, GetParam() == "aliked+nn" ? 0.8 : 0.55);
  EXPECT_LE(pm.keypoints0.size(), 2048u);
}

TEST_P(LearnedNnMethod, ListedAsAvailable) {
  ScopedWeightsDir weights(kWeights);
  bool found = false;
  for (const MethodInfo& info : ListMethods()) {
    if (info.name != GetParam()) continue;
    found = true;
    EXPECT_TRUE(info.available) << info.missing_reason;
  }
  EXPECT_TRUE(found);
}

TEST_P(LearnedNnMethod, MissingWeightsGiveTheWeightManagersMessage) {
  {
    ScopedWeightsDir weights(EmptyWeightsDir());
    const std::string file = GetParam() == "aliked+nn" ? "aliked-n16" : "xfeat";
    std::string expected;
    try {
      ResolveWeights(file);
    } catch (const Error& e) {
      expected = e.what();
    }
    ASSERT_FALSE(expected.empty());
    try {
      CreateMethod(GetParam(), MethodOptions{});
      ADD_FAILURE() << "expected Error";
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()), expected);
    }
    for (const MethodInfo& info : ListMethods()) {
      if (info.name == GetParam()) {
        EXPECT_FALSE(info.available);
        EXPECT_EQ(info.missing_reason, expected);
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, LearnedNnMethod, ::testing::Values("aliked+nn", "xfeat+nn"),
                         [](const auto& info) {
                           return info.param == "aliked+nn" ? std::string("aliked")
                                                            : std::string("xfeat");
                         });

}  // namespace
}  // namespace citymatch
