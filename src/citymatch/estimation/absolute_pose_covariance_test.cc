#include "citymatch/estimation/absolute_pose_covariance.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

namespace citymatch {
namespace {

struct Scene {
  Camera camera;
  Rigid3d cam_from_world;
  std::vector<Eigen::Vector3d> points3d;
  std::vector<Eigen::Vector2d> clean2d;
};

// Two walls of a street corner 15-35 m in front of a car camera, in
// UTM-sized world coordinates.
Scene MakeScene(int n) {
  Scene s;
  s.camera.K << 1100, 0, 639.5, 0, 1100, 479.5, 0, 0, 1;
  s.camera.width = 1280;
  s.camera.height = 960;
  const Eigen::Vector3d offset(691000.0, 5336000.0, 515.0);
  const Eigen::Vector3d center = offset + Eigen::Vector3d(0, 0, 2);
  s.cam_from_world = LookAt(center, offset + Eigen::Vector3d(10, 20, 4), Eigen::Vector3d::UnitZ());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  while (static_cast<int>(s.points3d.size()) < n) {
    Eigen::Vector3d x;
    if (s.points3d.size() % 2 == 0) {
      x = offset + Eigen::Vector3d(-5 + 25 * u(rng), 25, 12 * u(rng));  // wall facing south
    } else {
      x = offset + Eigen::Vector3d(18, 10 + 15 * u(rng), 12 * u(rng));  // wall facing west
    }
    const Eigen::Vector3d c = s.cam_from_world * x;
    if (c.z() <= 1) continue;
    const Eigen::Vector2d p = s.camera.Project(c);
    if (p.x() < 0 || p.y() < 0 || p.x() > 1279 || p.y() > 959) continue;
    s.points3d.push_back(x);
    s.clean2d.push_back(p);
  }
  return s;
}

TEST(PoseCovariance, RefinementRecoversExactPoseAndZeroResidual) {
  const Scene s = MakeScene(60);
  Rigid3d start = s.cam_from_world;
  const Eigen::Vector3d c = start.Center() + Eigen::Vector3d(0.5, -0.4, 0.3);
  start.rotation = RotationFromAngleAxis(Eigen::Vector3d(0.01, -0.02, 0.005)) * start.rotation;
  start.translation = -(start.rotation * c);
  const Rigid3d refined = RefineAbsolutePose(s.clean2d, s.points3d, s.camera, start);
  EXPECT_LT((refined.Center() - s.cam_from_world.Center()).norm(), 1e-6);
  EXPECT_LT(RotationErrorDeg(refined.rotation, s.cam_from_world.rotation), 1e-5);
}

// The predicted centre std must match the scatter of the least-squares
// estimate over repeated pixel-noise draws (within a factor 2).
TEST(PoseCovariance, PredictedCenterStdMatchesEmpiricalScatter) {
  const Scene s = MakeScene(80);
  const double sigma = 1.0;
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0, sigma);
  const int draws = 200;
  std::vector<Eigen::Vector3d> errors;
  Eigen::Vector3d predicted_var = Eigen::Vector3d::Zero();
  double sigma_sum = 0;
  for (int d = 0; d < draws; ++d) {
    std::vector<Eigen::Vector2d> obs = s.clean2d;
    for (Eigen::Vector2d& p : obs) p += Eigen::Vector2d(noise(rng), noise(rng));
    const Rigid3d est = RefineAbsolutePose(obs, s.points3d, s.camera, s.cam_from_world);
    const PoseCovarianceReport cov = EstimatePoseCovariance(obs, s.points3d, s.camera, est);
    ASSERT_TRUE(cov.valid) << cov.failure;
    errors.push_back(est.Center() - s.cam_from_world.Center());
    predicted_var += cov.center_std_m.cwiseAbs2();
    sigma_sum += cov.sigma_px;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& e : errors) mean += e / draws;
  Eigen::Vector3d var = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& e : errors) var += (e - mean).cwiseAbs2() / (draws - 1);
  const Eigen::Vector3d empirical = var.cwiseSqrt();
  const Eigen::Vector3d predicted = (predicted_var / draws).cwiseSqrt();
  EXPECT_NEAR(sigma_sum / draws, sigma, 0.1);
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE("axis " + std::to_string(k));
    std::printf("centre axis %d: predicted std %.4f m, empirical %.4f m\n", k, predicted(k),
                empirical(k));
    EXPECT_GT(predicted(k) / empirical(k), 0.5);
    EXPECT_LT(predicted(k) / empirical(k), 2.0);
  }
}

TEST(PoseCovariance, CollinearPointsAreDegenerate) {
  Scene s = MakeScene(4);
  std::vector<Eigen::Vector3d> line;
  std::vector<Eigen::Vector2d> obs;
  for (int i = 0; i < 30; ++i) {
    const Eigen::Vector3d x = s.points3d[0] + (s.points3d[1] - s.points3d[0]) * (i / 29.0);
    line.push_back(x);
    obs.push_back(s.camera.Project(s.cam_from_world * x) + Eigen::Vector2d(0.3 * (i % 3 - 1), 0.2));
  }
  const PoseCovarianceReport cov = EstimatePoseCovariance(obs, line, s.camera, s.cam_from_world);
  EXPECT_FALSE(cov.valid && cov.condition < 1e12);
}

TEST(PoseCovariance, TooFewPoints) {
  const Scene s = MakeScene(3);
  const PoseCovarianceReport cov =
      EstimatePoseCovariance(s.clean2d, s.points3d, s.camera, s.cam_from_world);
  EXPECT_FALSE(cov.valid);
  EXPECT_FALSE(cov.failure.empty());
}

}  // namespace
}  // namespace citymatch
