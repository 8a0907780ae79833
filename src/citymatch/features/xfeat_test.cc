#include "citymatch/features/xfeat.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "citymatch/core/error.h"
#include "citymatch/features/aliked_xfeat_test_util.h"

namespace citymatch {
namespace {

using namespace testing_util;  // NOLINT

TEST(XFeat, MatchesReferenceDetectAndCompute) {
  const auto fx = LoadTorchFixture(FeaturesTestdata("xfeat_reference.pt"));
  const cv::Mat image = BoatCrop();
  ASSERT_NEAR(ImageSum(image), fx.at("image_sum").item<double>(), 1e-2);
  const StateDict weights = ReadCheckpoint(SharedWeights("xfeat.pt"));
  for (const int top_k : {4096, 256}) {
    for (const bool channels_last : {true, false}) {
      XFeatOptions options;
      options.top_k = top_k;
      options.channels_last = channels_last;
      const XFeat xfeat(weights, options);
      const Features f = xfeat.Extract(image);
      const std::string key = "xfeat/" + std::to_string(top_k);
      SCOPED_TRACE(key + (channels_last ? " channels-last" : " contiguous"));
      const torch::Tensor kp = fx.at(key + ".keypoints");
      const torch::Tensor scores = fx.at(key + ".scores");
      ASSERT_EQ(CompareKeypoints(f, kp, scores), "");
      EXPECT_LT(MaxAbsDiff(ScoresTensor(f), scores), 1e-4);
      // The default path (channels-last) reproduces the order exactly.
      if (channels_last) EXPECT_LT(MaxAbsDiff(KeypointsTensor(f), kp), 1e-4);
      const torch::Tensor desc = fx.at(key + ".descriptors");
      EXPECT_GE(CompareDescriptorRows(f, kp, desc), desc.size(0) - 4);
    }
  }
}

TEST(XFeat, MissingWeightNamesTheKey) {
  StateDict weights = ReadCheckpoint(SharedWeights("xfeat.pt"));
  weights.erase("keypoint_head.3.weight");
  try {
    XFeat x(weights, XFeatOptions{});
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("keypoint_head.3.weight"), std::string::npos);
  }
}

TEST(XFeat, RejectsTinyImages) {
  const XFeat xfeat(ReadCheckpoint(SharedWeights("xfeat.pt")), XFeatOptions{});
  EXPECT_THROW(xfeat.Extract(cv::Mat(20, 100, CV_32FC3, cv::Scalar::all(0.5))), Error);
}

}  // namespace
}  // namespace citymatch
