#include "citymatch/geometry/pose_io.h"

#include <gtest/gtest.h>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

TEST(PoseIo, ParsesFieldsAndNamesTheBadOne) {
  const std::vector<std::string> tok = {"a.png", "1", "2.5", "-3e2", "x"};
  EXPECT_EQ(ParseFiniteFields("f.txt", 4, tok, 1, 3, nullptr), (std::vector<double>{1, 2.5, -300}));
  auto describe = [](int field, const std::string& token) {
    return "field " + std::to_string(field) + " '" + token + "' is not a finite number";
  };
  EXPECT_EQ(ErrorOf([&] { ParseFiniteFields("f.txt", 4, tok, 1, 4, describe); }),
            "f.txt:4: field 5 'x' is not a finite number");
  const std::vector<std::string> inf = {"inf"};
  EXPECT_NE(ErrorOf([&] { ParseFiniteFields("f.txt", 1, inf, 0, 1, describe); }), "");
}

TEST(PoseIo, RowMajorAssembly) {
  std::vector<double> v(12);
  for (int i = 0; i < 12; ++i) v[i] = i;
  Eigen::Matrix3d expected;
  expected << 0, 1, 2, 3, 4, 5, 6, 7, 8;
  EXPECT_EQ(Matrix3dFromRowMajor(v, 0), expected);
  EXPECT_EQ(Vector3dFrom(v, 9), Eigen::Vector3d(9, 10, 11));
}

TEST(PoseIo, IntrinsicDefects) {
  Eigen::Matrix3d k;
  k << 100, 0, 50, 0, 110, 40, 0, 0, 1;
  EXPECT_EQ(IntrinsicDefect(k, false), "");
  Eigen::Matrix3d skew = k;
  skew(0, 1) = 0.5;
  EXPECT_EQ(IntrinsicDefect(skew, true), "");
  EXPECT_EQ(IntrinsicDefect(skew, false),
            "skew K[1] = 0.5 is not supported (the reference camera model has none)");
  Eigen::Matrix3d lower = k;
  lower(1, 0) = 1;
  EXPECT_EQ(IntrinsicDefect(lower, true), "not upper triangular");
  Eigen::Matrix3d scaled = k;
  scaled(2, 2) = 2;
  EXPECT_EQ(IntrinsicDefect(scaled, true), "K[8] = 2, expected 1");
  Eigen::Matrix3d negative = k;
  negative(1, 1) = -110;
  EXPECT_EQ(IntrinsicDefect(negative, true), "focal lengths must be positive (fx 100, fy -110)");
}

TEST(PoseIo, RotationCheck) {
  EXPECT_NO_THROW(CheckPoseFileRotation("p.txt", 2, Eigen::Matrix3d::Identity()));
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  r(0, 0) = 1.5;  // R^T R - I has 1.25 at (0, 0); det - 1 = 0.5
  EXPECT_EQ(ErrorOf([&] { CheckPoseFileRotation("p.txt", 2, r); }),
            "p.txt:2: R is not a rotation (max defect 1.2e+00 > 1e-4)");
}

TEST(PoseIo, CameraLineRoundTrips) {
  Eigen::Matrix3d k;
  k << 1100, 0, 639.5, 0, 1100, 479.5, 0, 0, 1;
  const Rigid3d pose(RotationFromAngleAxis(Eigen::Vector3d(0.1, -0.2, 0.3)),
                     Eigen::Vector3d(691000.125, 5336000.1, 515.3));
  const std::string line = FormatCameraLine("car/cam.jpg", k, pose, 1280, 960);
  ASSERT_EQ(line.back(), '\n');
  const std::vector<std::string> tok = SplitWhitespace(line.substr(0, line.size() - 1));
  ASSERT_EQ(tok.size(), 24u);
  EXPECT_EQ(tok[0], "car/cam.jpg");
  const std::vector<double> v = ParseFiniteFields("-", 1, tok, 1, 23, nullptr);
  EXPECT_EQ(Matrix3dFromRowMajor(v, 0), k);
  EXPECT_EQ(Matrix3dFromRowMajor(v, 9), pose.rotation);
  EXPECT_EQ(Vector3dFrom(v, 18), pose.translation);
  EXPECT_EQ(v[21], 1280);
  EXPECT_EQ(v[22], 960);
}

}  // namespace
}  // namespace citymatch
