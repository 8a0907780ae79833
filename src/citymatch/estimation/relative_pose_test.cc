#include "citymatch/estimation/relative_pose.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <random>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

struct Scene {
  std::vector<Eigen::Vector2d> points0, points1;
  Eigen::Matrix3d K0, K1;
  Rigid3d cam1_from_cam0;
};

// Exact projections of random points in front of both cameras.
Scene MakeScene(int n, unsigned seed) {
  Scene s;
  s.K0 << 800, 0, 320, 0, 780, 240, 0, 0, 1;
  s.K1 << 900, 0, 300, 0, 910, 250, 0, 0, 1;
  s.cam1_from_cam0 = Rigid3d(RotationFromAngleAxis(Eigen::Vector3d(0.05, -0.3, 0.02)),
                             Eigen::Vector3d(0.8, 0.1, -0.2));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  while (static_cast<int>(s.points0.size()) < n) {
    const Eigen::Vector3d x0(u(rng), u(rng), 4.0 + u(rng));
    const Eigen::Vector3d x1 = s.cam1_from_cam0 * x0;
    if (x1.z() <= 0.1) continue;
    s.points0.push_back((s.K0 * x0).hnormalized());
    s.points1.push_back((s.K1 * x1).hnormalized());
  }
  return s;
}

TEST(RelativePose, RecoversExactPoseFromSyntheticCorrespondences) {
  const Scene s = MakeScene(100, 3);
  for (const char* estimator : {"opencv", "magsac"}) {
    RelativePoseOptions o;
    o.ransac.estimator = ParseRobustEstimator(estimator);
    o.ransac.max_error = 1.0;
    const RelativePoseReport r = EstimateRelativePose(s.points0, s.points1, s.K0, s.K1, o);
    ASSERT_TRUE(r.success) << estimator << ": " << r.failure;
    EXPECT_LT(RotationErrorDeg(r.cam1_from_cam0.rotation, s.cam1_from_cam0.rotation), 1e-3)
        << estimator;
    EXPECT_LT(AngleBetweenDeg(r.cam1_from_cam0.translation, s.cam1_from_cam0.translation), 1e-3)
        << estimator;
    EXPECT_NEAR(r.cam1_from_cam0.translation.norm(), 1.0, 1e-9);
    EXPECT_EQ(r.num_inliers, 100) << estimator;
    EXPECT_EQ(r.inlier_mask.size(), 100u);
  }
}

TEST(RelativePose, FewerThanFiveMatchesFailWithoutThrowing) {
  const Scene s = MakeScene(4, 1);
  const RelativePoseReport r = EstimateRelativePose(s.points0, s.points1, s.K0, s.K1, {});
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure.find("fewer than 5"), std::string::npos);
  EXPECT_EQ(r.inlier_mask.size(), 4u);
  const RelativePoseReport empty = EstimateRelativePose({}, {}, s.K0, s.K1, {});
  EXPECT_FALSE(empty.success);
}

TEST(RelativePose, DegenerateInputFailsWithoutThrowing) {
  // All points identical: no essential matrix can be found.
  const std::vector<Eigen::Vector2d> same(20, Eigen::Vector2d(10, 10));
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = K(1, 1) = 500;
  for (const char* estimator : {"opencv", "magsac"}) {
    RelativePoseOptions o;
    o.ransac.estimator = ParseRobustEstimator(estimator);
    RelativePoseReport r;
    EXPECT_NO_THROW(r = EstimateRelativePose(same, same, K, K, o));
    EXPECT_FALSE(r.success) << estimator;
    EXPECT_FALSE(r.failure.empty()) << estimator;
    EXPECT_EQ(r.inlier_mask.size(), 20u) << estimator;
  }
}

TEST(RelativePose, ReproducibleAndLeavesTheCallersRngAlone) {
  Scene s = MakeScene(200, 5);
  std::mt19937 rng(9);
  std::normal_distribution<double> noise(0.0, 40.0);
  for (int i = 0; i < 60; ++i) s.points1[i] += Eigen::Vector2d(noise(rng), noise(rng));
  cv::theRNG().state = 12345;
  const RelativePoseReport a = EstimateRelativePose(s.points0, s.points1, s.K0, s.K1, {});
  EXPECT_EQ(cv::theRNG().state, 12345u);
  cv::theRNG().next();
  const RelativePoseReport b = EstimateRelativePose(s.points0, s.points1, s.K0, s.K1, {});
  ASSERT_TRUE(a.success);
  EXPECT_EQ(a.inlier_mask, b.inlier_mask);
  EXPECT_EQ(a.cam1_from_cam0.rotation, b.cam1_from_cam0.rotation);
  EXPECT_EQ(a.cam1_from_cam0.translation, b.cam1_from_cam0.translation);
}

TEST(RelativePose, UnknownEstimatorIsAnError) {
  EXPECT_THROW(ParseRobustEstimator("poselib"), Error);
  EXPECT_EQ(ParseRobustEstimator("magsac"), RobustEstimator::kMagsac);
  EXPECT_EQ(RobustEstimatorName(ParseRobustEstimator("opencv")), "opencv");
}

}  // namespace
}  // namespace citymatch
