#include "citymatch/geometry/rigid3d.h"

#include <gtest/gtest.h>

#include "citymatch/geometry/camera.h"

namespace citymatch {
namespace {

TEST(Rigid3d, CenterIsMinusRtransposeT) {
  const Eigen::Matrix3d r = RotationFromAngleAxis(Eigen::Vector3d(0.1, -0.4, 0.7));
  const Eigen::Vector3d c(690921.808, 5335938.713, 531.357);
  const Rigid3d cam_from_world(r, -(r * c));
  EXPECT_LT((cam_from_world.Center() - c).norm(), 1e-9);
  EXPECT_LT((cam_from_world * c).norm(), 1e-9);
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  EXPECT_LT((world_from_cam * Eigen::Vector3d::Zero() - c).norm(), 1e-9);
  const Rigid3d ident = cam_from_world * world_from_cam;
  EXPECT_LT((ident.rotation - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_LT(ident.translation.norm(), 1e-8);
}

TEST(Rigid3d, RotationErrorMatchesKnownAngle) {
  const Eigen::Matrix3d a = RotationFromAngleAxis(Eigen::Vector3d(0.3, 0.2, -0.1));
  const Eigen::Matrix3d delta = RotationFromAngleAxis(Eigen::Vector3d(0, 0, 2.5 * M_PI / 180));
  EXPECT_NEAR(RotationErrorDeg(a * delta, a), 2.5, 1e-9);
  // arccos near 1 loses half the digits: the reference formula, kept as is.
  EXPECT_NEAR(RotationErrorDeg(a, a), 0.0, 1e-5);
  EXPECT_NEAR(AngleBetweenDeg(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 2, 0)), 90.0, 1e-12);
}

TEST(Rigid3d, IsRotationTolerance) {
  Eigen::Matrix3d r = RotationFromAngleAxis(Eigen::Vector3d(0.5, 0.1, 0.2));
  EXPECT_TRUE(IsRotation(r));
  r(0, 0) += 5e-5;
  EXPECT_TRUE(IsRotation(r, 1e-4));
  r(0, 0) += 5e-4;
  EXPECT_FALSE(IsRotation(r, 1e-4));
  EXPECT_FALSE(IsRotation(-Eigen::Matrix3d::Identity()));  // reflection, det = -1
  Eigen::Matrix3d nan = Eigen::Matrix3d::Identity();
  nan(1, 1) = std::nan("");
  EXPECT_FALSE(IsRotation(nan));
}

TEST(Rigid3d, LookAtPutsTargetOnOpticalAxisWithImageYDown) {
  const Eigen::Vector3d c(100, 200, 10), target(110, 200, 10);
  const Rigid3d pose = LookAt(c, target, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d t_cam = pose * target;
  EXPECT_NEAR(t_cam.x(), 0, 1e-12);
  EXPECT_NEAR(t_cam.y(), 0, 1e-12);
  EXPECT_NEAR(t_cam.z(), 10, 1e-12);
  // A point above the target appears higher in the image (smaller y).
  EXPECT_LT((pose * Eigen::Vector3d(110, 200, 12)).y(), 0);
  EXPECT_TRUE(IsRotation(pose.rotation, 1e-12));
}

TEST(Camera, ProjectWithoutAndWithDistortion) {
  Camera cam;
  cam.K << 1000, 0, 320, 0, 900, 240, 0, 0, 1;
  const Eigen::Vector2d p = cam.Project(Eigen::Vector3d(0.1, -0.2, 2.0));
  EXPECT_NEAR(p.x(), 320 + 1000 * 0.05, 1e-12);
  EXPECT_NEAR(p.y(), 240 - 900 * 0.1, 1e-12);
  cam.distortion = {0.1, 0, 0, 0};
  const Eigen::Vector2d pd = cam.Project(Eigen::Vector3d(0.1, -0.2, 2.0));
  const double r2 = 0.05 * 0.05 + 0.1 * 0.1;
  EXPECT_NEAR(pd.x(), 320 + 1000 * 0.05 * (1 + 0.1 * r2), 1e-12);
  EXPECT_NEAR(pd.y(), 240 - 900 * 0.1 * (1 + 0.1 * r2), 1e-12);
}

}  // namespace
}  // namespace citymatch
