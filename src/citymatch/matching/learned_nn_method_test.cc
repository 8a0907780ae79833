#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <filesystem>
#include <fstream>

#include "citymatch/core/test_paths.h"
#include "citymatch/core/error.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/method.h"
#include "citymatch/nn/weights.h"
#include "citymatch/nn/weights_test_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
const std::string kShared = CITYMATCH_SHARED_DIR;

// The shared folder holds the approximate SuperPoint reconstruction, which
// the weights manager accepts in place of the official file.
std::string ApproxWeightsDir() { return kShared + "/weights"; }

TEST(LearnedNnMethod, SuperPointNnOnBoat) {
  if (!fs::exists(kShared + "/weights/superpoint_v1_approx.pth"))
    FAIL() << "shared test data missing: "
           << "absent: " << kShared + "/weights/superpoint_v1_approx.pth";
  SetWeightsDir(ApproxWeightsDir());
  MethodOptions options;
  options.resize = 0;  // original 850x680
  const auto method = CreateMethod("superpoint+nn", options);
  const cv::Mat im0 = LoadImageRGB(kShared + "/data/boat/boat1.png");
  const cv::Mat im1 = LoadImageRGB(kShared + "/data/boat/boat2.png");
  Eigen::Matrix3d H;
  std::ifstream h(kShared + "/data/boat/H.txt");
  for (int i = 0; i < 9; ++i) h >> H(i / 3, i % 3);
  const PairMatches pm = method->MatchPair(im0, im1, nullptr);
  int good = 0;
  for (const Match& m : pm.matches) {
    const Eigen::Vector3d p = H * pm.keypoints0[m.i0].homogeneous();
    if ((p.hnormalized() - pm.keypoints1[m.i1]).norm() < 3.0) ++good;
  }
  const double ratio = double(good) / std::max<size_t>(pm.matches.size(), 1);
  std::printf("[sanity] superpoint+nn boat: %zu/%zu kp, %zu matches, %.1f%% within 3 px\n",
              pm.keypoints0.size(), pm.keypoints1.size(), pm.matches.size(), 100 * ratio);
  EXPECT_GT(pm.matches.size(), 300u);
  EXPECT_GT(ratio, 0.8);
  EXPECT_LE(pm.keypoints0.size(), 2048u);
  SetWeightsDir("");
}

TEST(LearnedNnMethod, KeypointsInOriginalResolution) {
  if (!fs::exists(kShared + "/weights/superpoint_v1_approx.pth"))
    FAIL() << "shared test data missing: "
           << "absent: " << kShared + "/weights/superpoint_v1_approx.pth";
  SetWeightsDir(ApproxWeightsDir());
  const cv::Mat im = LoadImageRGB(kShared + "/data/boat/boat1.png");
  MethodOptions small;
  small.resize = 425;  // half size
  const Features f = CreateMethod("superpoint+nn", small)->Extract(im);
  EXPECT_NEAR(f.scale_x, 0.5, 1e-9);
  EXPECT_EQ(f.image_width, im.cols);
  double max_x = 0;
  for (const auto& kp : f.keypoints) max_x = std::max(max_x, kp.x());
  EXPECT_GT(max_x, 425);  // beyond the resized width
  EXPECT_EQ(f.descriptors.cols, 256);
  SetWeightsDir("");
}

TEST(LearnedNnMethod, MissingWeightsGiveTheManagersMessage) {
  const ScopedWeightsDir none(EmptyWeightsDir());
  std::string expected;
  try {
    ResolveWeights("disk");
  } catch (const Error& e) {
    expected = e.what();
  }
  try {
    CreateMethod("disk+nn");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), expected);
  }
  bool listed = false;
  for (const MethodInfo& m : ListMethods()) {
    if (m.name == "disk+nn") {
      listed = true;
      EXPECT_FALSE(m.available);
      EXPECT_EQ(m.missing_reason, expected);
    }
  }
  EXPECT_TRUE(listed);
}

}  // namespace
}  // namespace citymatch
