#include "citymatch/eval/metrics.h"

#include <gtest/gtest.h>

#include <limits>

namespace citymatch {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(ErrorAuc, HandComputedCase) {
  // Sorted errors 0.5, 1, 2, inf (N = 4).
  // T = 1: points (0,0) (0.5,.25) then (1,.25): area .0625 + .125 = .1875.
  // T = 3: (0,0) (.5,.25) (1,.5) (2,.75) (3,.75): .0625+.1875+.625+.75 = 1.625.
  const std::vector<double> aucs = ErrorAuc({1.0, 2.0, kInf, 0.5}, {1.0, 3.0});
  ASSERT_EQ(aucs.size(), 2u);
  EXPECT_DOUBLE_EQ(aucs[0], 0.1875);
  EXPECT_DOUBLE_EQ(aucs[1], 1.625 / 3.0);
}

TEST(ErrorAuc, PerfectAndFailedAndEmpty) {
  const std::vector<double> perfect = ErrorAuc({0.0, 0.0, 0.0}, {1.0, 5.0});
  EXPECT_DOUBLE_EQ(perfect[0], 1.0);
  EXPECT_DOUBLE_EQ(perfect[1], 1.0);
  const std::vector<double> failed = ErrorAuc({kInf, kInf}, {1.0});
  EXPECT_DOUBLE_EQ(failed[0], 0.0);
  EXPECT_DOUBLE_EQ(ErrorAuc({}, {1.0})[0], 0.0);
  // NaN is a failure, never a success.
  EXPECT_DOUBLE_EQ(ErrorAuc({std::nan("")}, {1.0})[0], 0.0);
}

TEST(ErrorAuc, ErrorEqualToThresholdDoesNotCount) {
  // Strictly below: an error of exactly T contributes nothing.
  EXPECT_DOUBLE_EQ(ErrorAuc({1.0}, {1.0})[0], 0.0);
  // A single error e < T: triangle to e, then full recall: (T - e/2) / T.
  EXPECT_DOUBLE_EQ(ErrorAuc({0.4}, {2.0})[0], (2.0 - 0.2) / 2.0);
}

TEST(Metrics, FractionBelowMeanMedian) {
  EXPECT_DOUBLE_EQ(FractionBelow({1, 2, 3, 4}, 3), 0.5);
  EXPECT_DOUBLE_EQ(FractionBelow({}, 3), 0.0);
  EXPECT_DOUBLE_EQ(Mean({1, 2, 6}), 3.0);
  EXPECT_DOUBLE_EQ(Median({5, 1, 3}), 3.0);
  EXPECT_DOUBLE_EQ(Median({4, 1, 3, 2}), 2.5);
}

TEST(Metrics, ReprojectionErrorBehindCameraIsInfinite) {
  Camera cam;
  cam.K << 1000, 0, 500, 0, 1000, 400, 0, 0, 1;
  const Rigid3d pose;  // identity
  EXPECT_NEAR(ReprojectionError(cam, pose, Eigen::Vector3d(0, 0, 10), Eigen::Vector2d(503, 404)),
              5.0, 1e-12);
  EXPECT_EQ(ReprojectionError(cam, pose, Eigen::Vector3d(0, 0, -10), Eigen::Vector2d(500, 400)),
            kInf);
}

TEST(Metrics, ReferenceTranslationErrorMixesRotationAndCenterErrorDoesNot) {
  const Eigen::Vector3d c(691000.0, 5336000.0, 520.0);
  const Eigen::Matrix3d r_gt = RotationFromAngleAxis(Eigen::Vector3d(1.2, -0.3, 0.4));
  const Rigid3d gt(r_gt, -(r_gt * c));
  // Same centre, rotated by 1 degree: centre error 0, reference translation
  // error = |(R_est - R_gt)(o - C)|: the rotation error times the lever arm.
  const Eigen::Matrix3d r_est = RotationFromAngleAxis(Eigen::Vector3d(0, 0, M_PI / 180.0)) * r_gt;
  const Rigid3d est(r_est, -(r_est * c));
  const Eigen::Vector3d origin = c + Eigen::Vector3d(30, 40, 0);  // 50 m away
  const Eigen::Vector3d t_centered = est.translation + r_est * origin;
  const AbsolutePoseErrors e = ComputeAbsolutePoseErrors(est, t_centered, origin, gt);
  EXPECT_NEAR(e.rotation_deg, 1.0, 1e-6);
  EXPECT_NEAR(e.center, 0.0, 1e-6);
  // The rotation is about the optical axis, so only the part of the lever
  // arm across the axis moves: 2 sin(0.5 deg) |v_perp|.
  const Eigen::Vector3d v = r_gt * (origin - c);
  EXPECT_NEAR(e.translation, 2 * std::sin(M_PI / 360.0) * v.head<2>().norm(), 1e-6);
  EXPECT_GT(e.translation, 0.1);
}

TEST(ReprojectionInlierFlags, ThirtyPixelConvention) {
  Camera cam;
  cam.K << 1000, 0, 500, 0, 1000, 400, 0, 0, 1;
  const Rigid3d pose;
  const std::vector<Eigen::Vector3d> world = {{0, 0, 10}, {0, 0, 10}, {0, 0, -10}};
  const std::vector<Eigen::Vector2d> px = {{529, 400}, {530, 400}, {500, 400}};
  const std::vector<bool> flags = ReprojectionInlierFlags(world, px, cam, pose);
  EXPECT_EQ(flags, std::vector<bool>({true, false, false}));
}

}  // namespace
}  // namespace citymatch
