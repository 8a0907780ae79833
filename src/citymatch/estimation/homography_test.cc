#include "citymatch/estimation/homography.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "citymatch/core/error.h"

namespace citymatch {
namespace {

Eigen::Matrix3d TestHomography() {
  Eigen::Matrix3d h;
  h << 0.9, 0.12, 15.0, -0.08, 1.1, -7.0, 2e-4, -1e-4, 1.0;
  return h;
}

void MakeCorrespondences(int n, std::vector<Eigen::Vector2d>* p0, std::vector<Eigen::Vector2d>* p1,
                         unsigned seed = 3) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 600.0);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d x(u(rng), u(rng) * 0.8);
    p0->push_back(x);
    p1->push_back(ApplyHomography(TestHomography(), x));
  }
}

TEST(HomographyDlt, ExactOnNoiseFreeCorrespondences) {
  std::vector<Eigen::Vector2d> p0, p1;
  MakeCorrespondences(50, &p0, &p1);
  std::vector<double> w(p0.size(), 1.0);
  const HomographyReport r = EstimateHomographyDlt(p0, p1, w);
  ASSERT_TRUE(r.success) << r.failure;
  EXPECT_LT(HomographyCornerError(r.image1_from_image0, TestHomography(), 600, 480), 1e-6);
  EXPECT_NEAR(r.image1_from_image0(2, 2), 1.0, 1e-7);
  // Also with four points only and with unequal weights.
  std::vector<Eigen::Vector2d> q0(p0.begin(), p0.begin() + 4), q1(p1.begin(), p1.begin() + 4);
  const HomographyReport r4 = EstimateHomographyDlt(q0, q1, {1, 0.5, 2, 1});
  ASSERT_TRUE(r4.success);
  EXPECT_LT(HomographyCornerError(r4.image1_from_image0, TestHomography(), 600, 480), 1e-5);
}

TEST(HomographyDlt, WeightsDecide) {
  std::vector<Eigen::Vector2d> p0, p1;
  MakeCorrespondences(40, &p0, &p1);
  std::vector<double> w(p0.size(), 1.0);
  // Gross outliers with zero weight do not move the estimate.
  for (int i = 0; i < 10; ++i) {
    p0.push_back(Eigen::Vector2d(10.0 * i, 300.0));
    p1.push_back(Eigen::Vector2d(500.0 - 7.0 * i, 20.0 * i));
    w.push_back(0.0);
  }
  const HomographyReport r = EstimateHomographyDlt(p0, p1, w);
  ASSERT_TRUE(r.success);
  EXPECT_LT(HomographyCornerError(r.image1_from_image0, TestHomography(), 600, 480), 1e-6);
  std::fill(w.begin(), w.end(), 1.0);
  const HomographyReport bad = EstimateHomographyDlt(p0, p1, w);
  EXPECT_GT(HomographyCornerError(bad.image1_from_image0, TestHomography(), 600, 480), 1.0);
}

TEST(HomographyDlt, TooFewOrDegenerateIsFailureNotCrash) {
  std::vector<Eigen::Vector2d> p0, p1;
  MakeCorrespondences(3, &p0, &p1);
  EXPECT_FALSE(EstimateHomographyDlt(p0, p1, {1, 1, 1}).success);
  EXPECT_FALSE(EstimateHomographyDlt({}, {}, {}).success);
  EXPECT_FALSE(EstimateHomographyDlt(p0, p1, {1, 1}).success);
  // All weights zero: M = 0.
  MakeCorrespondences(5, &p0, &p1);
  const HomographyReport r = EstimateHomographyDlt(p0, p1, std::vector<double>(p0.size(), 0.0));
  EXPECT_FALSE(r.success);
  EXPECT_TRUE(r.image1_from_image0.isIdentity());
}

TEST(HomographyRobust, RansacAndMagsacRejectOutliers) {
  std::vector<Eigen::Vector2d> p0, p1;
  MakeCorrespondences(200, &p0, &p1);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (auto& x : p1) x += Eigen::Vector2d(noise(rng), noise(rng));
  std::uniform_real_distribution<double> u(0.0, 600.0);
  for (int i = 0; i < 80; ++i) {  // 80 / 280 outliers
    p0.push_back(Eigen::Vector2d(u(rng), u(rng)));
    p1.push_back(Eigen::Vector2d(u(rng), u(rng)));
  }
  for (const char* est : {"opencv", "magsac"}) {
    HomographyOptions o;
    o.ransac.estimator = ParseRobustEstimator(est);
    o.ransac.max_error = 2.0;
    const HomographyReport r = EstimateHomographyRobust(p0, p1, o);
    ASSERT_TRUE(r.success) << est << ": " << r.failure;
    EXPECT_LT(HomographyCornerError(r.image1_from_image0, TestHomography(), 600, 480), 1.0) << est;
    ASSERT_EQ(r.inlier_mask.size(), p0.size());
    int inliers_among_true = 0;
    for (int i = 0; i < 200; ++i) inliers_among_true += r.inlier_mask[i];
    EXPECT_GT(inliers_among_true, 190) << est;
    EXPECT_LT(r.num_inliers, 215) << est;
  }
}

TEST(HomographyRobust, TooFewMatchesAndUnknownEstimator) {
  std::vector<Eigen::Vector2d> p0, p1;
  MakeCorrespondences(3, &p0, &p1);
  const HomographyReport r = EstimateHomographyRobust(p0, p1, {});
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.num_inliers, 0);
  EXPECT_EQ(r.inlier_mask.size(), 3u);
  EXPECT_FALSE(EstimateHomographyRobust({}, {}, {}).success);
  EXPECT_THROW(ParseRobustEstimator("poselib"), Error);
  HomographyOptions o;
  o.ransac.max_error = 0;  // unusable options are an error, not a failed estimate
  EXPECT_THROW(EstimateHomographyRobust(p0, p1, o), Error);
}

TEST(HomographyErrors, CornerErrorClosedForm) {
  const Eigen::Matrix3d id = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d shift = id;
  shift(0, 2) = 3.0;
  shift(1, 2) = 4.0;
  EXPECT_DOUBLE_EQ(HomographyCornerError(shift, id, 600, 480), 5.0);
  // Scaling by 2 about the origin moves the corners by 0, |(W,0)|, |(W,H)|,
  // |(0,H)|: the corners are (0,0),(W,0),(W,H),(0,H), not W-1/H-1.
  Eigen::Matrix3d scale = id;
  scale(0, 0) = scale(1, 1) = 2.0;
  EXPECT_DOUBLE_EQ(HomographyCornerError(scale, id, 600, 480),
                   (0.0 + 600.0 + std::hypot(600.0, 480.0) + 480.0) / 4.0);
  Eigen::Matrix3d inf = id * std::numeric_limits<double>::infinity();
  EXPECT_EQ(HomographyCornerError(inf, id, 600, 480), std::numeric_limits<double>::infinity());
}

TEST(HomographyErrors, SymmetricError) {
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift(0, 2) = 2.0;
  // Forward error |x0 + (2,0) - x1|, backward |x1 - (2,0) - x0|: equal here.
  EXPECT_DOUBLE_EQ(SymmetricHomographyError(shift, {10, 10}, {12, 10}), 0.0);
  EXPECT_DOUBLE_EQ(SymmetricHomographyError(shift, {10, 10}, {15, 14}), 5.0);
  Eigen::Matrix3d scale = Eigen::Matrix3d::Identity();
  scale(0, 0) = scale(1, 1) = 2.0;
  // Forward: |(20,0) - (10,0)| = 10; backward: |(5,0) - (10,0)| = 5.
  EXPECT_DOUBLE_EQ(SymmetricHomographyError(scale, {10, 0}, {10, 0}), 7.5);
}

}  // namespace
}  // namespace citymatch
