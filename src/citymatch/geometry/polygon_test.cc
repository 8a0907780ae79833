#include "citymatch/geometry/polygon.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace citymatch {
namespace {

// A 4 m x 3 m wall in the plane y = 5 at UTM-like magnitude; every vertex
// and every difference of vertices is exact in double.
const Eigen::Vector3d kOffset(691000.0, 5336000.0, 515.0);

std::vector<Eigen::Vector3d> Wall(bool closed) {
  std::vector<Eigen::Vector3d> ring = {
      kOffset + Eigen::Vector3d(0, 5, 0), kOffset + Eigen::Vector3d(4, 5, 0),
      kOffset + Eigen::Vector3d(4, 5, 3), kOffset + Eigen::Vector3d(0, 5, 3)};
  if (closed) ring.push_back(ring.front());
  return ring;
}

TEST(Polygon, ClosingAndOpeningRings) {
  const auto open = Wall(false), closed = Wall(true);
  EXPECT_FALSE(IsClosedRing(open));
  EXPECT_TRUE(IsClosedRing(closed));
  EXPECT_EQ(ClosedRing(open), closed);
  EXPECT_EQ(ClosedRing(closed), closed);
  EXPECT_EQ(OpenRing(closed), open);
  EXPECT_EQ(OpenRing(open), open);
  EXPECT_TRUE(ClosedRing({}).empty());
  EXPECT_FALSE(IsClosedRing({kOffset}));
  // A closing vertex a fraction of a nanometre off is a duplicate only
  // within a tolerance.
  auto nearly = open;
  nearly.push_back(open.front() + Eigen::Vector3d(0, 0, 1e-9 / 4));
  EXPECT_EQ(OpenRing(nearly).size(), 5u);
  EXPECT_EQ(OpenRingWithin(nearly, 1e-9), open);
  EXPECT_EQ(OpenRingWithin(nearly, 1e-10).size(), 5u);
}

TEST(Polygon, CentroidKeepsTheDigitsOfLargeCoordinates) {
  const Eigen::Vector3d c = RingCentroid(Wall(true));
  EXPECT_EQ(c, kOffset + Eigen::Vector3d(2, 5, 1.5));
  EXPECT_EQ(RingCentroid(Wall(false)), c);
  // CentroidOf counts every point, the closing duplicate too.
  EXPECT_EQ(CentroidOf(Wall(true)), kOffset + Eigen::Vector3d(1.6, 5, 1.2));
  EXPECT_EQ(CentroidOf({}), Eigen::Vector3d::Zero());
}

TEST(Polygon, NewellNormalAndArea) {
  // Counter-clockwise seen from -y: the normal points to -y.
  EXPECT_EQ(RingNormal(Wall(false)), Eigen::Vector3d(0, -1, 0));
  EXPECT_EQ(RingNormal(Wall(true)), Eigen::Vector3d(0, -1, 0));
  EXPECT_EQ(RingArea(Wall(false)), 12.0);
  EXPECT_EQ(RingArea(Wall(true)), 12.0);
  const std::vector<Eigen::Vector3d> line = {kOffset, kOffset + Eigen::Vector3d(1, 0, 0),
                                             kOffset + Eigen::Vector3d(2, 0, 0)};
  EXPECT_EQ(RingNormal(line), Eigen::Vector3d::Zero());
  EXPECT_EQ(RingArea(line), 0.0);
  EXPECT_EQ(RingNormal({kOffset, kOffset}), Eigen::Vector3d::Zero());
}

TEST(Polygon, PlaneDeviation) {
  auto ring = Wall(false);
  EXPECT_EQ(MaxPlaneDeviation(ring, RingNormal(ring)), 0.0);
  // One vertex 0.5 m out of the wall: the centroid moves 0.125 m, so that
  // vertex lies 0.375 m from the plane through it.
  ring[2].y() += 0.5;
  EXPECT_EQ(MaxPlaneDeviation(ring, Eigen::Vector3d(0, -1, 0)), 0.375);
  EXPECT_EQ(MaxPlaneDeviation(ring, Eigen::Vector3d::Zero()), 0.0);
  EXPECT_EQ(MaxPlaneDeviation({}, Eigen::Vector3d(0, -1, 0)), 0.0);
}

TEST(Polygon, SelfIntersection) {
  const Eigen::Vector3d n(0, -1, 0);
  EXPECT_FALSE(RingSelfIntersects(Wall(true), n));
  // Swapping two vertices makes a bow tie.
  auto bow = Wall(false);
  std::swap(bow[2], bow[3]);
  EXPECT_TRUE(RingSelfIntersects(bow, n));
  EXPECT_TRUE(RingSelfIntersects(ClosedRing(bow), n));
  // A triangle cannot cross itself.
  EXPECT_FALSE(RingSelfIntersects({bow[0], bow[1], bow[2]}, n));
}

TEST(Polygon, DistanceToPolygon) {
  const auto ring = Wall(true);
  // In front of the inside: the distance to the plane.
  EXPECT_EQ(DistanceToPolygon(ring, kOffset + Eigen::Vector3d(1, 2, 1)), 3.0);
  // Beside the wall: the distance to the nearest edge (a 3-4-5 triangle).
  EXPECT_EQ(DistanceToPolygon(ring, kOffset + Eigen::Vector3d(7, 9, 1.5)), 5.0);
  // Beyond a corner: the distance to the corner.
  EXPECT_EQ(DistanceToPolygon(ring, kOffset + Eigen::Vector3d(-3, 5, -4)), 5.0);
  EXPECT_EQ(DistanceToPolygon({}, kOffset), std::numeric_limits<double>::infinity());
}

TEST(Polygon, InsidePolygon2d) {
  const std::vector<Eigen::Vector2d> square = {{0, 0}, {4, 0}, {4, 4}, {0, 4}};
  EXPECT_TRUE(InsidePolygon2d(square, {1, 1}));
  EXPECT_FALSE(InsidePolygon2d(square, {5, 1}));
  EXPECT_FALSE(InsidePolygon2d(square, {1, -1}));
  // A concave L: the notch is outside.
  const std::vector<Eigen::Vector2d> ell = {{0, 0}, {4, 0}, {4, 1}, {1, 1}, {1, 4}, {0, 4}};
  EXPECT_TRUE(InsidePolygon2d(ell, {0.5, 3}));
  EXPECT_FALSE(InsidePolygon2d(ell, {3, 3}));
}

TEST(Polygon, SignedAreas) {
  const std::vector<Eigen::Vector2d> ccw = {{1, 1}, {4, 1}, {4, 3}, {1, 3}};
  const std::vector<Eigen::Vector2d> cw(ccw.rbegin(), ccw.rend());
  EXPECT_EQ(SignedArea2d(ccw), 6.0);
  EXPECT_EQ(SignedArea2d(cw), -6.0);
  EXPECT_EQ(SignedArea2dAboutOrigin(ccw), 6.0);
  EXPECT_EQ(SignedArea2dAboutOrigin(cw), -6.0);
  EXPECT_EQ(SignedArea2d({{0, 0}, {1, 1}}), 0.0);
  EXPECT_EQ(SignedArea2dAboutOrigin({}), 0.0);
  // Relative to vertex 0 a large offset costs no digits.
  std::vector<Eigen::Vector2d> far = ccw;
  for (Eigen::Vector2d& p : far) p += Eigen::Vector2d(691000.0, 5336000.0);
  EXPECT_EQ(SignedArea2d(far), 6.0);
}

TEST(Polygon, ClipNearPlane) {
  // A square from z = -1 to z = 3: the part beyond z = 1 remains, the cut
  // edges meeting the plane exactly at z = 1.
  const std::vector<Eigen::Vector3d> quad = {{0, 0, -1}, {2, 0, -1}, {2, 0, 3}, {0, 0, 3}};
  const std::vector<Eigen::Vector3d> clipped = ClipPolygonNearPlane(quad, 1.0);
  const std::vector<Eigen::Vector3d> expected = {{2, 0, 1}, {2, 0, 3}, {0, 0, 3}, {0, 0, 1}};
  EXPECT_EQ(clipped, expected);
  EXPECT_TRUE(ClipPolygonNearPlane(quad, 5.0).empty());
  EXPECT_EQ(ClipPolygonNearPlane(quad, -2.0), quad);
}

TEST(Polygon, ClipToBox) {
  // A diamond around (2, 2) clipped to [0, 4] x [0, 3]: the top corner is
  // cut at y = 3.
  const std::vector<Eigen::Vector2d> diamond = {{2, 0}, {4, 2}, {2, 4}, {0, 2}};
  const std::vector<Eigen::Vector2d> clipped = ClipPolygonToBox(diamond, 0, 0, 4, 3);
  ASSERT_EQ(clipped.size(), 5u);
  EXPECT_EQ(SignedArea2d(clipped), 8.0 - 1.0);
  for (const Eigen::Vector2d& p : clipped) EXPECT_LE(p.y(), 3.0);
  EXPECT_EQ(ClipPolygonToBox(diamond, -1, -1, 5, 5), diamond);
  EXPECT_TRUE(ClipPolygonToBox(diamond, 10, 10, 11, 11).empty());
}

}  // namespace
}  // namespace citymatch
