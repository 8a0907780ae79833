#include "citymatch/estimation/absolute_pose.h"

#include <gtest/gtest.h>

#include <random>

#include "citymatch/core/error.h"
#include "citymatch/eval/metrics.h"

namespace citymatch {
namespace {

struct Scene {
  Camera camera;
  Rigid3d cam_from_world;
  std::vector<Eigen::Vector3d> world;
  std::vector<Eigen::Vector2d> pixels;
};

// A facade-like set of points 20-60 m in front of a car camera, at UTM
// magnitude (5e6), so any float32 rounding of world coordinates shows.
Scene MakeScene(int n, double noise_px, double outlier_fraction, uint32_t seed) {
  Scene s;
  s.camera.K << 2382.57, 0, 1228.63, 0, 2380.20, 1041.75, 0, 0, 1;
  s.camera.width = 2464;
  s.camera.height = 2056;
  const Eigen::Vector3d center(690921.8, 5335938.7, 516.5);
  s.cam_from_world = LookAt(center, center + Eigen::Vector3d(30, 25, 3), Eigen::Vector3d::UnitZ());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  const Rigid3d world_from_cam = s.cam_from_world.Inverse();
  while (static_cast<int>(s.world.size()) < n) {
    // Points on two walls (not a single plane: PnP is well conditioned).
    const double depth = 20 + 40 * (u(rng) + 1) / 2;
    const Eigen::Vector3d x_cam(u(rng) * depth * 0.45, u(rng) * depth * 0.4,
                                depth + (u(rng) > 0 ? 3.0 : 0.0));
    const Eigen::Vector3d x_world = world_from_cam * x_cam;
    Eigen::Vector2d p = s.camera.Project(x_cam);
    if (p.x() < 0 || p.y() < 0 || p.x() >= s.camera.width || p.y() >= s.camera.height) continue;
    if (u(rng) * 0.5 + 0.5 < outlier_fraction) {
      p = Eigen::Vector2d((u(rng) + 1) / 2 * s.camera.width, (u(rng) + 1) / 2 * s.camera.height);
    } else {
      p += noise_px * Eigen::Vector2d(g(rng), g(rng));
    }
    s.world.push_back(x_world);
    s.pixels.push_back(p);
  }
  return s;
}

TEST(AbsolutePose, ExactCorrespondencesAtUtmMagnitude) {
  const Scene s = MakeScene(200, 0.0, 0.0, 1);
  const AbsolutePoseReport r = EstimateAbsolutePose(s.pixels, s.world, s.camera, {});
  ASSERT_TRUE(r.success) << r.failure;
  EXPECT_EQ(r.num_inliers, 200);
  EXPECT_EQ(r.num_inliers_final, 200);
  const AbsolutePoseErrors e = ComputeAbsolutePoseErrors(r.cam_from_world, r.translation_centered,
                                                         r.origin, s.cam_from_world);
  EXPECT_LT(e.rotation_deg, 1e-3);
  EXPECT_LT(e.center, 1e-3);
  EXPECT_LT(e.translation, 1e-3);
  // The world-frame pose is consistent with the centred one.
  EXPECT_LT((r.cam_from_world.Center() - s.cam_from_world.Center()).norm(), 1e-3);
}

TEST(AbsolutePose, NoisyWithOutliersAndRefinement) {
  const Scene s = MakeScene(400, 1.0, 0.3, 2);
  AbsolutePoseOptions options;
  options.ransac.max_iterations = 1000;
  const AbsolutePoseReport r = EstimateAbsolutePose(s.pixels, s.world, s.camera, options);
  ASSERT_TRUE(r.success) << r.failure;
  EXPECT_GT(r.num_inliers, 240);
  EXPECT_LT(r.num_inliers, 330);
  const AbsolutePoseErrors e = ComputeAbsolutePoseErrors(r.cam_from_world, r.translation_centered,
                                                         r.origin, s.cam_from_world);
  EXPECT_LT(e.rotation_deg, 0.1);
  EXPECT_LT(e.center, 0.3);

  options.ransac.refine = true;
  const AbsolutePoseReport rr = EstimateAbsolutePose(s.pixels, s.world, s.camera, options);
  ASSERT_TRUE(rr.success);
  const AbsolutePoseErrors er = ComputeAbsolutePoseErrors(
      rr.cam_from_world, rr.translation_centered, rr.origin, s.cam_from_world);
  EXPECT_LT(er.rotation_deg, 0.1);
  EXPECT_LT(er.center, 0.3);
}

TEST(AbsolutePose, MagsacEstimator) {
  const Scene s = MakeScene(400, 1.0, 0.3, 6);
  AbsolutePoseOptions options;
  options.ransac.estimator = RobustEstimator::kMagsac;
  options.ransac.max_iterations = 1000;
  const AbsolutePoseReport r = EstimateAbsolutePose(s.pixels, s.world, s.camera, options);
  ASSERT_TRUE(r.success) << r.failure;
  EXPECT_GT(r.num_inliers, 240);
  const AbsolutePoseErrors e = ComputeAbsolutePoseErrors(r.cam_from_world, r.translation_centered,
                                                         r.origin, s.cam_from_world);
  EXPECT_LT(e.rotation_deg, 0.1);
  EXPECT_LT(e.center, 0.3);
  // Estimator names are parsed once, where they come in.
  EXPECT_THROW(ParseRobustEstimator("bogus"), Error);
}

TEST(AbsolutePose, HonoursLensDistortion) {
  Scene s = MakeScene(150, 0.0, 0.0, 3);
  s.camera.distortion = {-0.12, 0.03, 0.001, -0.0005, 0.0};
  const Rigid3d world_from_cam = s.cam_from_world.Inverse();
  (void)world_from_cam;
  for (size_t i = 0; i < s.world.size(); ++i) {
    s.pixels[i] = s.camera.Project(s.cam_from_world * s.world[i]);
  }
  const AbsolutePoseReport r = EstimateAbsolutePose(s.pixels, s.world, s.camera, {});
  ASSERT_TRUE(r.success);
  EXPECT_LT(RotationErrorDeg(r.cam_from_world.rotation, s.cam_from_world.rotation), 1e-3);
  EXPECT_LT((r.cam_from_world.Center() - s.cam_from_world.Center()).norm(), 1e-3);
}

TEST(AbsolutePose, TooFewMatchesFailsWithReason) {
  const Scene s = MakeScene(5, 0.0, 0.0, 4);
  const AbsolutePoseReport r = EstimateAbsolutePose(s.pixels, s.world, s.camera, {});
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure.find("too few matches"), std::string::npos);
  EXPECT_EQ(r.num_inliers, 0);
}

TEST(AbsolutePose, NonFiniteInputIsAnError) {
  Scene s = MakeScene(20, 0.0, 0.0, 5);
  s.world[3].x() = std::nan("");
  EXPECT_THROW(EstimateAbsolutePose(s.pixels, s.world, s.camera, {}), Error);
  s = MakeScene(20, 0.0, 0.0, 5);
  AbsolutePoseOptions bad;
  bad.ransac.max_error = -1;
  EXPECT_THROW(EstimateAbsolutePose(s.pixels, s.world, s.camera, bad), Error);
}

TEST(AbsolutePose, CentroidKeepsDigits) {
  const std::vector<Eigen::Vector3d> pts = {{5336000.125, 691000.5, 515.25},
                                            {5336000.375, 691000.75, 515.75}};
  const Eigen::Vector3d c = CentroidOf(pts);
  EXPECT_EQ(c.x(), 5336000.25);
  EXPECT_EQ(c.y(), 691000.625);
  EXPECT_EQ(c.z(), 515.5);
}

}  // namespace
}  // namespace citymatch

namespace citymatch {
namespace {

// Two consistent sets: 60 % of the points follow a pose 12 m away from the
// truth, 40 % the truth. Without a prior the larger set wins; with a
// plausibility test (a 3 m ball about the truth) the true pose does.
TEST(AbsolutePoseRobust, PlausibilityLetsTheTruthBeatABiggerWrongSet) {
  Scene s = MakeScene(300, 0.5, 0.0, 21);
  Rigid3d wrong = s.cam_from_world;
  const Eigen::Vector3d shift(12, -4, 1);
  wrong.translation = -wrong.rotation * (s.cam_from_world.Center() + shift);
  std::vector<Eigen::Vector2d> pixels = s.pixels;
  int moved = 0;
  for (size_t i = 0; i < pixels.size(); ++i) {
    if (i % 5 < 3) {
      const Eigen::Vector3d x = wrong * s.world[i];
      if (x.z() <= 0) continue;
      pixels[i] = s.camera.Project(x);
      ++moved;
    }
  }
  ASSERT_GT(moved, 150);
  const std::vector<int> groups(pixels.size(), 0);
  RobustAbsolutePoseOptions o;
  o.pnp.ransac.max_error = 4.0;
  const RobustAbsolutePoseReport free =
      EstimateAbsolutePoseRobust(pixels, s.world, groups, s.camera, o);
  ASSERT_TRUE(free.success);
  EXPECT_LT((free.cam_from_world.Center() - (s.cam_from_world.Center() + shift)).norm(), 0.5);
  const Eigen::Vector3d c = s.cam_from_world.Center();
  o.plausible = [c](const Rigid3d& p) { return (p.Center() - c).norm() <= 3.0; };
  const RobustAbsolutePoseReport held =
      EstimateAbsolutePoseRobust(pixels, s.world, groups, s.camera, o);
  ASSERT_TRUE(held.success) << held.failure;
  EXPECT_LT((held.cam_from_world.Center() - c).norm(), 0.05);
  EXPECT_GE(held.inliers.size(), 100u);
  EXPECT_LT(held.inliers.size(), free.inliers.size());
  // The rejected best fit is reported, for the failure message.
  EXPECT_GT(held.implausible_inliers, static_cast<int>(held.inliers.size()));
  EXPECT_LT((held.implausible_pose.Center() - (c + shift)).norm(), 1.0);
  // Nothing plausible: a failure, not a pose.
  o.plausible = [](const Rigid3d&) { return false; };
  const RobustAbsolutePoseReport none =
      EstimateAbsolutePoseRobust(pixels, s.world, groups, s.camera, o);
  EXPECT_FALSE(none.success);
  EXPECT_FALSE(none.failure.empty());
}

}  // namespace
}  // namespace citymatch
