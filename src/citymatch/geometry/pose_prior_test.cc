#include "citymatch/geometry/pose_prior.h"

#include <gtest/gtest.h>

#include <cmath>

#include "citymatch/core/error.h"
#include "citymatch/core/test_util.h"
#include "citymatch/geometry/pose_io.h"

namespace citymatch {
namespace {

using json = nlohmann::json;

const Eigen::Vector3d kUtmCenter(691000.25, 5336000.75, 515.5);

double Deg(double d) { return d * M_PI / 180.0; }

// The camera axes (rows of cam_from_world) in world coordinates.
Eigen::Vector3d ImageX(const Eigen::Matrix3d& r) { return r.row(0).transpose(); }
Eigen::Vector3d ImageY(const Eigen::Matrix3d& r) { return r.row(1).transpose(); }
Eigen::Vector3d View(const Eigen::Matrix3d& r) { return r.row(2).transpose(); }

void ExpectNear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol) {
  EXPECT_LE((a - b).norm(), tol) << a.transpose() << " vs " << b.transpose();
}

TEST(PosePriorAngles, YawZeroLooksNorthImageXEastImageYDown) {
  const Eigen::Matrix3d r = CamFromWorldFromYawPitchRoll(0, 0, 0);
  Eigen::Matrix3d expected;
  expected << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  EXPECT_EQ(r, expected);
}

TEST(PosePriorAngles, YawIsClockwiseHeading) {
  const Eigen::Matrix3d east = CamFromWorldFromYawPitchRoll(90, 0, 0);
  ExpectNear(View(east), Eigen::Vector3d(1, 0, 0), 1e-15);
  ExpectNear(ImageX(east), Eigen::Vector3d(0, -1, 0), 1e-15);  // right of east is south
  ExpectNear(ImageY(east), Eigen::Vector3d(0, 0, -1), 1e-15);
  ExpectNear(View(CamFromWorldFromYawPitchRoll(180, 0, 0)), Eigen::Vector3d(0, -1, 0), 1e-15);
  ExpectNear(View(CamFromWorldFromYawPitchRoll(-90, 0, 0)), Eigen::Vector3d(-1, 0, 0), 1e-15);
  ExpectNear(View(CamFromWorldFromYawPitchRoll(30, 0, 0)),
             Eigen::Vector3d(std::sin(Deg(30)), std::cos(Deg(30)), 0), 1e-15);
}

TEST(PosePriorAngles, PitchTiltsTheViewUp) {
  const Eigen::Matrix3d up10 = CamFromWorldFromYawPitchRoll(0, 10, 0);
  ExpectNear(View(up10), Eigen::Vector3d(0, std::cos(Deg(10)), std::sin(Deg(10))), 1e-15);
  ExpectNear(ImageX(up10), Eigen::Vector3d(1, 0, 0), 1e-15);  // pitch keeps image x level
  // Image y (down) leans forward when the camera looks up.
  ExpectNear(ImageY(up10), Eigen::Vector3d(0, std::sin(Deg(10)), -std::cos(Deg(10))), 1e-15);
  ExpectNear(View(CamFromWorldFromYawPitchRoll(0, 90, 0)), Eigen::Vector3d(0, 0, 1), 1e-15);
  ExpectNear(View(CamFromWorldFromYawPitchRoll(0, -90, 0)), Eigen::Vector3d(0, 0, -1), 1e-15);
  // Pitch after yaw: looking east and 20 deg down.
  ExpectNear(View(CamFromWorldFromYawPitchRoll(90, -20, 0)),
             Eigen::Vector3d(std::cos(Deg(20)), 0, -std::sin(Deg(20))), 1e-15);
}

TEST(PosePriorAngles, RollIsClockwiseSeenFromBehind) {
  const Eigen::Matrix3d roll90 = CamFromWorldFromYawPitchRoll(0, 0, 90);
  // The camera turned clockwise: its x (right) axis now points down, its y
  // (down) axis points west; the view stays north.
  ExpectNear(ImageX(roll90), Eigen::Vector3d(0, 0, -1), 1e-15);
  ExpectNear(ImageY(roll90), Eigen::Vector3d(-1, 0, 0), 1e-15);
  ExpectNear(View(roll90), Eigen::Vector3d(0, 1, 0), 1e-15);
  // So a point east of the view axis (straight right before the roll) now
  // appears at the top of the image (y_cam < 0).
  const Eigen::Vector3d east_ahead(1, 10, 0);
  EXPECT_LT((roll90 * east_ahead).y(), 0.0);
  const Eigen::Matrix3d roll30 = CamFromWorldFromYawPitchRoll(0, 0, 30);
  ExpectNear(ImageX(roll30), Eigen::Vector3d(std::cos(Deg(30)), 0, -std::sin(Deg(30))), 1e-15);
}

TEST(PosePriorAngles, MatchesTheDocumentedProduct) {
  auto rz = [](double deg) { return Eigen::AngleAxisd(Deg(deg), Eigen::Vector3d::UnitZ()); };
  auto rx = [](double deg) { return Eigen::AngleAxisd(Deg(deg), Eigen::Vector3d::UnitX()); };
  Eigen::Matrix3d r0;
  r0 << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  for (const Eigen::Vector3d& ypr : {Eigen::Vector3d(37, 12, -5), Eigen::Vector3d(-120, -40, 170),
                                     Eigen::Vector3d(200, 80, 45)}) {
    const Eigen::Matrix3d product = rz(-ypr.z()).toRotationMatrix() *
                                    rx(-ypr.y()).toRotationMatrix() * r0 *
                                    rz(ypr.x()).toRotationMatrix();
    const Eigen::Matrix3d r = CamFromWorldFromYawPitchRoll(ypr.x(), ypr.y(), ypr.z());
    EXPECT_LE((r - product).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_LE(RotationDefect(r), 1e-15);
  }
}

TEST(PosePriorAngles, RoundTrip) {
  for (double yaw : {-179.5, -90.0, -12.25, 0.0, 33.3, 90.0, 135.0, 180.0}) {
    for (double pitch : {-89.0, -45.0, -3.5, 0.0, 10.0, 60.0, 89.0}) {
      for (double roll : {-170.0, -30.0, 0.0, 2.5, 90.0, 180.0}) {
        double y, p, r;
        YawPitchRollFromCamFromWorld(CamFromWorldFromYawPitchRoll(yaw, pitch, roll), &y, &p, &r);
        EXPECT_NEAR(y, yaw, 1e-9) << yaw << " " << pitch << " " << roll;
        EXPECT_NEAR(p, pitch, 1e-9) << yaw << " " << pitch << " " << roll;
        EXPECT_NEAR(r, roll, 1e-9) << yaw << " " << pitch << " " << roll;
      }
    }
  }
}

TEST(PosePriorAngles, StraightUpPutsAllTheTurnIntoYaw) {
  const Eigen::Matrix3d r = CamFromWorldFromYawPitchRoll(20, 90, 30);
  double y, p, rl;
  YawPitchRollFromCamFromWorld(r, &y, &p, &rl);
  EXPECT_NEAR(p, 90, 1e-9);
  EXPECT_EQ(rl, 0.0);
  EXPECT_LE(RotationErrorDeg(CamFromWorldFromYawPitchRoll(y, p, rl), r), 1e-6);
}

TEST(PosePrior, CenterFromCamFromWorld) {
  PosePrior prior;
  EXPECT_NE(ErrorOf([&] { prior.CamFromWorld(); }).find("position-only"), std::string::npos);
  prior.center = kUtmCenter;
  prior.has_orientation = true;
  prior.rotation = CamFromWorldFromYawPitchRoll(70, -5, 1);
  const Rigid3d cam_from_world = prior.CamFromWorld();
  EXPECT_EQ(cam_from_world.rotation, prior.rotation);
  ExpectNear(cam_from_world.Center(), kUtmCenter, 1e-8);
  ExpectNear(cam_from_world * kUtmCenter, Eigen::Vector3d::Zero(), 1e-8);
}

TEST(PosePrior, ReadsCamFromWorldForm) {
  ScopedTempDir dir;
  const Eigen::Matrix3d r = CamFromWorldFromYawPitchRoll(12, 3, -4);
  const Eigen::Vector3d t = -(r * kUtmCenter);
  json j;
  j["cam_from_world"]["R"] = {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1),
                              r(1, 2), r(2, 0), r(2, 1), r(2, 2)};
  j["cam_from_world"]["t"] = {t.x(), t.y(), t.z()};
  j["sigma_position_m"] = 2;
  j["sigma_rotation_deg"] = 0.5;
  const PosePrior prior = ReadPosePrior(dir.Write("prior.json", j.dump(2)));
  EXPECT_TRUE(prior.has_orientation);
  EXPECT_EQ(prior.rotation, r);
  ExpectNear(prior.center, kUtmCenter, 1e-8);
  EXPECT_EQ(prior.sigma_position_m, 2.0);
  EXPECT_EQ(prior.sigma_rotation_deg, 0.5);
}

TEST(PosePrior, ReadsYawPitchRollForm) {
  ScopedTempDir dir;
  const std::string file =
      dir.Write("prior.json",
                R"({"center": [691000.25, 5336000.75, 515.5], "yaw_deg": 90, "pitch_deg": 10,
          "roll_deg": 0, "sigma_rotation_deg": 3})");
  const PosePrior prior = ReadPosePrior(file);
  EXPECT_TRUE(prior.has_orientation);
  EXPECT_EQ(prior.center, kUtmCenter);
  EXPECT_EQ(prior.rotation, CamFromWorldFromYawPitchRoll(90, 10, 0));
  EXPECT_EQ(prior.sigma_position_m, 5.0);  // default
  EXPECT_EQ(prior.sigma_rotation_deg, 3.0);
}

TEST(PosePrior, ReadsPositionOnlyForm) {
  const PosePrior prior =
      ParsePosePrior(json::parse(R"({"center": [691000.25, 5336000.75, 515.5]})"), "p.json");
  EXPECT_FALSE(prior.has_orientation);
  EXPECT_EQ(prior.center, kUtmCenter);
  EXPECT_EQ(prior.rotation, Eigen::Matrix3d::Identity());
  EXPECT_EQ(prior.sigma_position_m, 5.0);
  EXPECT_EQ(prior.sigma_rotation_deg, 5.0);
}

TEST(PosePrior, JsonRoundTrip) {
  PosePrior oriented;
  oriented.center = kUtmCenter;
  oriented.has_orientation = true;
  oriented.rotation = CamFromWorldFromYawPitchRoll(-33.3, 4.4, 0.7);
  oriented.sigma_position_m = 1.25;
  oriented.sigma_rotation_deg = 0.1;
  const json j = PosePriorToJson(oriented);
  ASSERT_TRUE(j.contains("cam_from_world"));
  EXPECT_FALSE(j.contains("center"));
  // Through text, as a file would hold it.
  const PosePrior back = ParsePosePrior(json::parse(j.dump()), "-");
  EXPECT_TRUE(back.has_orientation);
  EXPECT_EQ(back.rotation, oriented.rotation);
  // R and t go through the text exactly; the centre is recomputed from them,
  // which costs rounding at 5e6 m (one ulp is ~1e-9 m).
  const json again = PosePriorToJson(back);
  EXPECT_EQ(again["cam_from_world"]["R"], j["cam_from_world"]["R"]);
  ExpectNear(back.CamFromWorld().translation, oriented.CamFromWorld().translation, 1e-8);
  ExpectNear(back.center, oriented.center, 1e-8);
  EXPECT_EQ(back.sigma_position_m, 1.25);
  EXPECT_EQ(back.sigma_rotation_deg, 0.1);

  PosePrior position_only;
  position_only.center = Eigen::Vector3d(691000.1, 5336000.2, 515.3);
  const json jp = PosePriorToJson(position_only);
  EXPECT_FALSE(jp.contains("cam_from_world"));
  const PosePrior back_p = ParsePosePrior(json::parse(jp.dump()), "-");
  EXPECT_FALSE(back_p.has_orientation);
  EXPECT_EQ(back_p.center, position_only.center);
}

// Each bad document fails with the location and the key named.
TEST(PosePrior, ErrorsNameTheKey) {
  auto expect = [](const std::string& text, const std::vector<std::string>& pieces) {
    SCOPED_TRACE(text);
    std::vector<std::string> all = {"p.json: "};
    all.insert(all.end(), pieces.begin(), pieces.end());
    ExpectErrorContaining([&] { ParsePosePrior(json::parse(text), "p.json"); }, all);
  };
  const std::string r_ok = R"("R": [1, 0, 0, 0, 1, 0, 0, 0, 1])";
  expect("[1, 2, 3]", {"expected a JSON object", "array"});
  expect("{}", {"missing key", "cam_from_world", "center"});
  expect(R"({"sigma_position_m": 1})", {"missing key"});
  expect(R"({"center": [1, 2, 3], "cam_from_world": {)" + r_ok + R"(, "t": [0, 0, 0]}})",
         {"'cam_from_world' and 'center' are both given"});
  expect(R"({"center": [1, 2, 3], "heading": 4})", {"key 'heading': unknown key"});
  expect(R"({"center": [1, 2]})",
         {"key 'center'", "expected an array of 3 numbers", "found 2 entries"});
  expect(R"({"center": 5})", {"key 'center'", "expected an array of 3 numbers, found 5"});
  expect(R"({"center": [1, null, 3]})",
         {"key 'center[1]'", "expected a finite number", "found null"});
  expect(R"({"center": [1, "2", 3]})", {"key 'center[1]'", "found string"});
  expect(R"({"center": [1, 2, true]})", {"key 'center[2]'", "found boolean"});
  expect(R"({"center": [1, 2, 3], "yaw_deg": 1, "pitch_deg": 2})", {"key 'roll_deg': missing"});
  expect(R"({"center": [1, 2, 3], "yaw_deg": 1, "pitch_deg": "x", "roll_deg": 0})",
         {"key 'pitch_deg'", "expected a finite number"});
  expect(R"({"center": [1, 2, 3], "sigma_position_m": 0})",
         {"key 'sigma_position_m'", "must be > 0, found 0"});
  expect(R"({"center": [1, 2, 3], "sigma_rotation_deg": -1})",
         {"key 'sigma_rotation_deg'", "must be > 0, found -1"});
  expect(R"({"center": [1, 2, 3], "sigma_rotation_deg": null})",
         {"key 'sigma_rotation_deg'", "expected a finite number"});
  expect(R"({"cam_from_world": [1, 2]})", {"key 'cam_from_world'", "expected an object"});
  expect(R"({"cam_from_world": {)" + r_ok + "}}", {"key 'cam_from_world.t': missing"});
  expect(R"({"cam_from_world": {"t": [0, 0, 0]}})", {"key 'cam_from_world.R': missing"});
  expect(R"({"cam_from_world": {)" + r_ok + R"(, "t": [0, 0, 0], "C": 1}})",
         {"key 'cam_from_world.C': unknown key"});
  expect(R"({"cam_from_world": {"R": [1, 0, 0, 0, 1, 0, 0, 0], "t": [0, 0, 0]}})",
         {"key 'cam_from_world.R'", "expected an array of 9 numbers", "found 8 entries"});
  expect(R"({"cam_from_world": {)" + r_ok + R"(, "t": [0, 0]}})",
         {"key 'cam_from_world.t'", "expected an array of 3 numbers"});
  expect(R"({"cam_from_world": {"R": [1, 0, 0, 0, 1, 0, 0, 0, 2], "t": [0, 0, 0]}})",
         {"key 'cam_from_world.R'", "not a rotation (max defect 3.0e+00 > 1e-4)"});
  // A reflection is orthogonal but not a rotation.
  expect(R"({"cam_from_world": {"R": [1, 0, 0, 0, 1, 0, 0, 0, -1], "t": [0, 0, 0]}})",
         {"key 'cam_from_world.R'", "not a rotation"});
  expect(R"({"cam_from_world": {)" + r_ok + R"(, "t": [0, 0, 0]}, "yaw_deg": 3})",
         {"key 'yaw_deg': not allowed with 'cam_from_world'"});
}

TEST(PosePrior, NonFiniteNumbersAreRejected) {
  json j;
  j["center"] = {1.0, std::nan(""), 3.0};
  ExpectErrorContaining([&] { ParsePosePrior(j, "p.json"); },
                        {"p.json: key 'center[1]': expected a finite number"});
  json k;
  k["center"] = {1.0, 2.0, 3.0};
  k["sigma_position_m"] = HUGE_VAL;
  ExpectErrorContaining([&] { ParsePosePrior(k, "p.json"); },
                        {"p.json: key 'sigma_position_m': expected a finite number, found inf"});
}

TEST(PosePrior, FileErrorsNameTheFile) {
  ScopedTempDir dir;
  const std::string bad = dir.Write("bad.json", R"({"center": [1, 2, 3],})");
  ExpectErrorContaining([&] { ReadPosePrior(bad); }, {bad + ": malformed JSON"});
  const std::string missing = dir.path() + "/missing.json";
  ExpectErrorContaining([&] { ReadPosePrior(missing); }, {missing, "not found"});
  const std::string bad_key = dir.Write("key.json", R"({"center": [1, 2, 3], "sigma": 1})");
  ExpectErrorContaining([&] { ReadPosePrior(bad_key); }, {bad_key + ": key 'sigma'"});
  // nlohmann refuses a number too large for a double while parsing.
  const std::string huge = dir.Write("huge.json", R"({"center": [1, 2, 1e999]})");
  ExpectErrorContaining([&] { ReadPosePrior(huge); }, {huge + ": malformed JSON", "overflow"});
}

Rigid3d UtmPose() {
  const Eigen::Matrix3d r = CamFromWorldFromYawPitchRoll(71, -3, 2);
  return Rigid3d(r, -(r * Eigen::Vector3d(691000, 5336000, 515)));
}

TEST(PosePriorPerturb, ExactMagnitudes) {
  const Rigid3d local(CamFromWorldFromYawPitchRoll(10, 20, 30), Eigen::Vector3d(1, -2, 3));
  for (uint64_t stream = 0; stream < 50; ++stream) {
    for (double position_m : {0.0, 0.5, 3.0, 25.0}) {
      for (double rotation_deg : {0.0, 0.01, 2.0, 10.0, 179.0}) {
        const PosePerturbation p = PerturbPose(local, position_m, rotation_deg, 7, stream);
        EXPECT_NEAR((p.cam_from_world.Center() - local.Center()).norm(), position_m, 1e-9);
        EXPECT_NEAR(RotationErrorDeg(p.cam_from_world.rotation, local.rotation), rotation_deg,
                    1e-9);
        EXPECT_NEAR(p.direction.norm(), 1.0, 1e-15);
        EXPECT_NEAR(p.axis.norm(), 1.0, 1e-15);
        EXPECT_LE(RotationDefect(p.cam_from_world.rotation), 1e-14);
      }
    }
  }
}

TEST(PosePriorPerturb, DisplacementAndAxisAreTheReturnedOnes) {
  const Rigid3d pose = UtmPose();
  const PosePerturbation p = PerturbPose(pose, 4.0, 3.0, 11, 2);
  ExpectNear(p.cam_from_world.Center(), pose.Center() + 4.0 * p.direction, 1e-8);
  // R' R^T = exp(angle * axis): its axis is the returned camera-frame axis.
  const Eigen::AngleAxisd delta(p.cam_from_world.rotation * pose.rotation.transpose());
  EXPECT_NEAR(delta.angle(), Deg(3.0), 1e-12);
  ExpectNear(delta.axis(), p.axis, 1e-9);
}

TEST(PosePriorPerturb, UtmMagnitudes) {
  const Rigid3d pose = UtmPose();
  for (uint64_t stream = 0; stream < 50; ++stream) {
    const PosePerturbation p = PerturbPose(pose, 2.0, 1.5, 3, stream);
    // The centre goes through t = -R C and back at 5e6 m, where one ulp is
    // ~1e-9 m: measured up to 1.7e-9 m, so a few ulps of tolerance.
    EXPECT_NEAR((p.cam_from_world.Center() - pose.Center()).norm(), 2.0, 1e-8);
    EXPECT_NEAR(RotationErrorDeg(p.cam_from_world.rotation, pose.rotation), 1.5, 1e-9);
  }
}

TEST(PosePriorPerturb, DeterministicAndStreamsDiffer) {
  const Rigid3d pose = UtmPose();
  const PosePerturbation a = PerturbPose(pose, 2.0, 1.0, 42, 0);
  const PosePerturbation b = PerturbPose(pose, 2.0, 1.0, 42, 0);
  EXPECT_EQ(a.direction, b.direction);
  EXPECT_EQ(a.axis, b.axis);
  EXPECT_EQ(a.cam_from_world.rotation, b.cam_from_world.rotation);
  EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
  const PosePerturbation other_stream = PerturbPose(pose, 2.0, 1.0, 42, 1);
  const PosePerturbation other_seed = PerturbPose(pose, 2.0, 1.0, 43, 0);
  EXPECT_GT((a.direction - other_stream.direction).norm(), 1e-3);
  EXPECT_GT((a.axis - other_stream.axis).norm(), 1e-3);
  EXPECT_GT((a.direction - other_seed.direction).norm(), 1e-3);
  EXPECT_GT((a.direction - a.axis).norm(), 1e-3);
  // The draws depend on (seed, stream) only, not on the magnitudes.
  const PosePerturbation c = PerturbPose(pose, 0.0, 0.0, 42, 0);
  EXPECT_EQ(c.direction, a.direction);
  EXPECT_EQ(c.axis, a.axis);
}

// The draws are integers divided by a correctly rounded sqrt, so these bits
// are the same with every compiler and standard library.
TEST(PosePriorPerturb, PinnedDraws) {
  const PosePerturbation p = PerturbPose(Rigid3d(), 1.0, 1.0, 1, 0);
  EXPECT_EQ(p.direction,
            Eigen::Vector3d(0x1.72ea45b55d843p-5, -0x1.b70f03ca14f7cp-2, 0x1.cdf789e582677p-1));
  EXPECT_EQ(p.axis,
            Eigen::Vector3d(-0x1.806121147ea57p-1, -0x1.3a8276988143cp-2, -0x1.2b71f4cba661bp-1));
}

TEST(PosePriorPerturb, DirectionsAreSpreadOverTheSphere) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int positive_z = 0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const PosePerturbation p = PerturbPose(Rigid3d(), 1.0, 1.0, 5, i);
    mean += p.direction;
    positive_z += p.axis.z() > 0 ? 1 : 0;
  }
  mean /= n;
  // Mean of n uniform unit vectors: each coordinate has sd 1/sqrt(3n) ~ 0.009.
  EXPECT_LT(mean.norm(), 0.05);
  EXPECT_NEAR(positive_z, n / 2, 200);
}

TEST(PosePriorPerturb, RejectsBadMagnitudes) {
  EXPECT_NE(ErrorOf([] { PerturbPose(Rigid3d(), -1.0, 1.0, 0, 0); }).find("position_m"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { PerturbPose(Rigid3d(), 1.0, std::nan(""), 0, 0); }).find("rotation_deg"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { PerturbPose(Rigid3d(), 1.0, 181.0, 0, 0); }).find("rotation_deg"),
            std::string::npos);
}

}  // namespace
}  // namespace citymatch
