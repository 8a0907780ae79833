#include "citymatch/features/aliked.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "citymatch/core/error.h"
#include "citymatch/features/aliked_xfeat_test_util.h"

namespace citymatch {
namespace {

using namespace testing_util;  // NOLINT

StateDict WeightsFor(const std::string& model, bool synthetic) {
  if (!synthetic) return ReadCheckpoint(SharedWeights(model + ".pth"));
  StateDict dict;
  for (const auto& [key, shape] : Aliked::ParameterShapes(model)) {
    dict[key] = SyntheticTensor(key, shape);
  }
  return dict;
}

struct ParityCase {
  std::string model;
  bool synthetic;
};

class AlikedParity : public ::testing::TestWithParam<ParityCase> {};

TEST_P(AlikedParity, MatchesLightGlueReference) {
  const auto fx = LoadTorchFixture(FeaturesTestdata("aliked_reference.pt"));
  const cv::Mat image = BoatCrop();
  ASSERT_NEAR(ImageSum(image), fx.at("image_sum").item<double>(), 1e-2);
  const StateDict weights = WeightsFor(GetParam().model, GetParam().synthetic);
  for (const int max_kp : {-1, 256}) {
    for (const bool channels_last : {true, false}) {
      AlikedOptions options;
      options.model_name = GetParam().model;
      options.max_keypoints = max_kp;
      options.channels_last = channels_last;
      const Aliked aliked(weights, options);
      const Features f = aliked.Extract(image);
      const std::string key =
          GetParam().model + "/" + (max_kp < 0 ? std::string("all") : std::to_string(max_kp));
      SCOPED_TRACE(key + (channels_last ? " channels-last" : " contiguous"));
      const torch::Tensor kp = fx.at(key + ".keypoints");
      const torch::Tensor scores = fx.at(key + ".scores");
      // Synthetic weights give smooth score maps whose NMS has near-ties
      // (e.g. 0.52355993 vs 0.52355969 one pixel apart on n16rot): float
      // rounding may move one such maximum; real weights must agree exactly.
      const int tolerated = GetParam().synthetic ? 2 : 0;
      ASSERT_EQ(CompareKeypoints(f, kp, scores, tolerated), "");
      if (!GetParam().synthetic) {
        EXPECT_LT(MaxAbsDiff(ScoresTensor(f), scores), 1e-4);
        // The default path (channels-last) reproduces the order exactly.
        if (channels_last) EXPECT_LT(MaxAbsDiff(KeypointsTensor(f), kp), 1e-4);
      }
      const torch::Tensor desc = fx.at(key + ".descriptors");
      ASSERT_EQ(f.descriptors.cols, desc.size(1));
      EXPECT_GE(CompareDescriptorRows(f, kp, desc), desc.size(0) - 4);
      EXPECT_EQ(f.image_width, 320);
      EXPECT_EQ(f.image_height, 240);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllConfigurations, AlikedParity,
                         ::testing::Values(ParityCase{"aliked-n16", false},
                                           ParityCase{"aliked-t16", false},
                                           ParityCase{"aliked-n16rot", true},
                                           ParityCase{"aliked-n32", true}),
                         [](const auto& info) {
                           std::string n = info.param.model.substr(7);
                           return n + (info.param.synthetic ? "_synthetic" : "_official");
                         });

TEST(Aliked, ParameterShapesCoverTheOfficialFile) {
  const StateDict official = ReadCheckpoint(SharedWeights("aliked-n16.pth"));
  const auto shapes = Aliked::ParameterShapes("aliked-n16");
  size_t tracked = 0;
  for (const auto& [key, value] : official) {
    if (key.find("num_batches_tracked") != std::string::npos) ++tracked;
  }
  EXPECT_EQ(shapes.size() + tracked, official.size());
  for (const auto& [key, shape] : shapes) {
    ASSERT_TRUE(official.count(key)) << key;
    EXPECT_EQ(official.at(key).sizes(), c10::IntArrayRef(shape)) << key;
  }
}

TEST(Aliked, MissingOrMisshapenWeightsNameTheKey) {
  StateDict weights = WeightsFor("aliked-t16", true);
  weights.erase("desc_head.agg_weights");
  try {
    Aliked a(weights, AlikedOptions{"aliked-t16"});
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("desc_head.agg_weights"), std::string::npos);
  }
  // n16 weights do not fit n32 (16 vs 32 sampling positions).
  EXPECT_THROW(Aliked(WeightsFor("aliked-n16", true), AlikedOptions{"aliked-n32"}), Error);
  EXPECT_THROW(Aliked(weights, AlikedOptions{"aliked-x99"}), Error);
}

TEST(Aliked, TopKModeReturnsExactlyK) {
  AlikedOptions options{"aliked-t16"};
  options.detection_threshold = 0;
  options.max_keypoints = 100;
  const Aliked aliked(WeightsFor("aliked-t16", false), options);
  const Features f = aliked.Extract(BoatCrop());
  ASSERT_EQ(f.size(), 100u);
  for (size_t i = 1; i < f.size(); ++i) EXPECT_GE(f.keypoints[i].x(), 0.0);
}

}  // namespace
}  // namespace citymatch
