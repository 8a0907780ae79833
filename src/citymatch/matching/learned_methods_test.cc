// The learned methods' wiring: a method equals its parts (extractor on the
// glue-factory resize, matcher on the features in the resized frame, the
// result mapped back to the original resolution), and with real weights it
// finds the true geometry of a real pair.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include "citymatch/core/error.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/datasets/hpatches.h"
#include "citymatch/features/xfeat.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/learned_components.h"
#include "citymatch/matching/lightglue.h"
#include "citymatch/matching/loftr.h"
#include "citymatch/matching/method.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/synthetic_weights.h"
#include "citymatch/nn/weights.h"

namespace citymatch {
namespace {

const std::string kShared = CITYMATCH_SHARED_DIR;

double TransferError(const Eigen::Matrix3d& h, const Eigen::Vector2d& p0,
                     const Eigen::Vector2d& p1) {
  const Eigen::Vector3d q = h * p0.homogeneous();
  return (q.hnormalized() - p1).norm();
}

TEST(LearnedMethods, XFeatLighterGlueEqualsItsPartsAndFindsTheBoatHomography) {
  for (const char* f : {"xfeat.pt", "lighterglue_L3.pt"}) {
    if (!std::filesystem::exists(kShared + "/weights/" + f)) {
      FAIL() << "shared test data missing: " << kShared << "/weights/" << f << " is absent";
    }
  }
  SetWeightsDir(kShared + "/weights");
  MethodOptions o;
  o.resize = 640;
  const std::unique_ptr<Method> method = CreateMethod("xfeat+lighterglue", o);
  const cv::Mat img0 = LoadImageRGB(kShared + "/data/boat/boat1.png");
  const cv::Mat img1 = LoadImageRGB(kShared + "/data/boat/boat2.png");
  const Features f0 = method->Extract(img0), f1 = method->Extract(img1);
  const Matches m = method->MatchFeatures(f0, f1);

  // The parts: XFeat on the resized image, LighterGlue on its features.
  XFeatOptions xo;
  xo.top_k = o.max_keypoints;
  const XFeat xfeat(ReadCheckpoint(ResolveWeights("xfeat")), xo);
  LightGlueOptions lo;
  lo.features = "xfeat";
  const LightGlue lightglue(ReadCheckpoint(ResolveWeights("lighterglue")), lo);
  EXPECT_EQ(lightglue.num_layers(), 3);  // the reconstruction's depth, read from the file
  auto extract = [&](const cv::Mat& img) {
    // The method's own preprocessing (kornia's resize unless o.fast_resize).
    const ResizedImage r = PrepareForExtraction("xfeat+lighterglue", img, o);
    Features g = xfeat.Extract(r.image);
    g.image_width = r.image.cols;
    g.image_height = r.image.rows;
    return g;
  };
  const Matches direct = lightglue.Match(extract(img0), extract(img1));
  ASSERT_EQ(m.size(), direct.size());
  double max_score = 0;
  for (size_t i = 0; i < m.size(); ++i) {
    ASSERT_EQ(m[i].i0, direct[i].i0) << i;
    ASSERT_EQ(m[i].i1, direct[i].i1) << i;
    max_score = std::max(max_score, std::abs(double(m[i].score) - direct[i].score));
  }
  EXPECT_LE(max_score, 1e-5);

  // Real weights, real pair: most matches agree with the true homography
  // (keypoints in the original resolution).
  const Eigen::Matrix3d h = ReadHPatchesHomography(kShared + "/data/boat/H.txt");
  size_t good = 0;
  for (const Match& x : m) good += TransferError(h, f0.keypoints[x.i0], f1.keypoints[x.i1]) < 5.0;
  std::printf("xfeat+lighterglue on boat at 640 px: %zu matches, %zu within 5 px of H\n", m.size(),
              good);
  EXPECT_GT(m.size(), 100u);
  EXPECT_GT(static_cast<double>(good) / m.size(), 0.6);
  SetWeightsDir("");
}

// LoFTR on synthetic weights (the coarse norm2 scaled as in loftr_test.cc so
// the dual softmax is not flat): resized sides that are no multiple of 8 are
// cropped, and the matches come back in the original resolution.
TEST(LearnedMethods, LoftrCropsToMultiplesOf8AndMapsBackToTheOriginal) {
  StateDict w = SyntheticStateDict(Loftr::OfficialParameters());
  for (int i = 0; i < 8; ++i) {
    for (const char* p : {"weight", "bias"}) {
      const std::string k = "loftr_coarse.layers." + std::to_string(i) + ".norm2." + p;
      w[k] = w[k] * 16.0;
    }
  }
  MethodOptions o;
  o.resize = 210;
  AddMethodSetting("matcher.coarse_threshold=0.0001", &o);
  const std::unique_ptr<Method> method = internal::CreateLoftrMethod(o, w);
  EXPECT_FALSE(method->sparse());
  const cv::Mat img0 = LoadImageRGB(kShared + "/data/boat/boat1.png")(cv::Rect(200, 100, 330, 250));
  const cv::Mat img1 = LoadImageRGB(kShared + "/data/boat/boat2.png")(cv::Rect(200, 100, 330, 250));
  const PairMatches pm = method->MatchPair(img0.clone(), img1.clone(), nullptr);

  LoftrOptions lo;
  lo.coarse_threshold = 1e-4f;
  const Loftr loftr(w, lo);
  auto prepare = [&](const cv::Mat& img, ResizedImage* r) {
    *r = PrepareForExtraction("loftr", img.clone(), o);
    EXPECT_EQ(r->image.cols, 210);
    EXPECT_EQ(r->image.rows, 159);  // int(250 * 210 / 330): cropped to 152 rows
    return RgbToGrayFloat(r->image)(cv::Rect(0, 0, 208, 152)).clone();
  };
  ResizedImage r0, r1;
  const cv::Mat g0 = prepare(img0, &r0), g1 = prepare(img1, &r1);
  const LoftrMatches d = loftr.Match(g0, g1);
  ASSERT_GT(d.size(), 5u);
  ASSERT_EQ(pm.matches.size(), d.size());
  EXPECT_DOUBLE_EQ(pm.scale0_x, r0.scale_x);
  EXPECT_DOUBLE_EQ(pm.scale1_y, r1.scale_y);
  for (size_t i = 0; i < d.size(); ++i) {
    const Match& x = pm.matches[i];
    EXPECT_EQ(x.score, d.confidence[i]);
    EXPECT_LT((pm.keypoints0[x.i0] - ToOriginalResolution(d.keypoints0[i], r0.scale_x, r0.scale_y))
                  .norm(),
              1e-9);
    EXPECT_LT((pm.keypoints1[x.i1] - ToOriginalResolution(d.keypoints1[i], r1.scale_x, r1.scale_y))
                  .norm(),
              1e-9);
  }
}

}  // namespace
}  // namespace citymatch
