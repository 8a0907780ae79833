#include "citymatch/citygml/texture_mapping.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "citymatch/core/error.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {
namespace {

// A vertical 20 m x 15 m wall at UTM magnitude (EPSG:25832 around Munich),
// its horizontal axis at 68 deg from east as the Luisenstrasse walls.
struct Wall {
  Eigen::Vector3d corner{690867.637, 5336079.573, 512.64};
  Eigen::Vector3d along{std::cos(68 * M_PI / 180), std::sin(68 * M_PI / 180), 0.0};
  Eigen::Vector3d up{0.0, 0.0, 1.0};
  double width = 20.0;
  double height = 15.0;
  // The seed's textures leave a small margin: st spans [0.001, 0.999].
  Eigen::Vector3d At(double s, double t) const {
    const double a = (s - 0.001) / 0.998 * width;
    const double b = (t - 0.001) / 0.998 * height;
    return corner + a * along + b * up;
  }
};

TexturedFace AffineWallFace() {
  const Wall w;
  TexturedFace face;
  face.name = "synthetic_affine.jpg";
  // Closed ring; vertex 2 lies on the 0->1 edge and vertex 3 on the
  // diagonal (|cos| 0.71), so the seed basis must skip both and pick k = 4.
  const std::vector<Eigen::Vector2d> st = {{0.001, 0.001}, {0.4, 0.001},   {0.999, 0.001},
                                           {0.999, 0.999}, {0.001, 0.999}, {0.001, 0.001}};
  for (const Eigen::Vector2d& p : st) {
    face.st.push_back(p);
    face.xyz.push_back(w.At(p.x(), p.y()));
  }
  return face;
}

TEST(TextureConvention, PixelCentresAndCorners) {
  const int w = 2048, h = 1330;
  // (0,0) is the centre of the top-left pixel: half a pixel inside s = 0,
  // t = 1 (t = 0 is the bottom row).
  const Eigen::Vector2d st00 = StFromPixel(Eigen::Vector2d(0, 0), w, h);
  EXPECT_DOUBLE_EQ(st00.x(), 0.5 / w);
  EXPECT_DOUBLE_EQ(st00.y(), 1.0 - 0.5 / h);
  // The outer corners of the image are st (0, 1) and (1, 0).
  EXPECT_EQ(StFromPixel(Eigen::Vector2d(-0.5, -0.5), w, h), Eigen::Vector2d(0.0, 1.0));
  EXPECT_EQ(StFromPixel(Eigen::Vector2d(w - 0.5, h - 0.5), w, h), Eigen::Vector2d(1.0, 0.0));
  EXPECT_EQ(PixelFromSt(Eigen::Vector2d(0.0, 0.0), w, h), Eigen::Vector2d(-0.5, h - 0.5));
}

TEST(TextureConvention, PixelStPixelRoundTrip) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(-0.5, 2047.5), uy(-0.5, 1329.5);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector2d px(ux(rng), uy(rng));
    const Eigen::Vector2d back = PixelFromSt(StFromPixel(px, 2048, 1330), 2048, 1330);
    EXPECT_LT((back - px).cwiseAbs().maxCoeff(), 1e-9) << px.transpose();
  }
  // s = u / W is exact for a power-of-two width; t = 1 - v / H rounds once
  // (1 - x is inexact for x < 1/2), which costs ~1e-13 px and no more.
  for (int y = 0; y < 1330; y += 7) {
    for (int x = 0; x < 2048; x += 13) {
      const Eigen::Vector2d back =
          PixelFromSt(StFromPixel(Eigen::Vector2d(x, y), 2048, 1330), 2048, 1330);
      EXPECT_EQ(back.x(), x);
      EXPECT_NEAR(back.y(), y, 1e-12 * 1330);
    }
  }
}

TEST(TextureMapping, SeedAndAffineFitAgreeOnAffineRing) {
  const TexturedFace face = AffineWallFace();
  const TextureMapping seed = TextureMapping::Seed(face);
  const TextureMapping fit = TextureMapping::AffineFit(face);
  EXPECT_EQ(seed.seed_k(), 4);
  EXPECT_EQ(fit.seed_k(), -1);
  EXPECT_LT(seed.residual_max(), 1e-8);
  EXPECT_LT(fit.residual_max(), 1e-8);
  EXPECT_LT(fit.residual_rms(), 1e-8);
  const Wall w;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.2, 1.2);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector2d st(u(rng), u(rng));
    const Eigen::Vector3d expected = w.At(st.x(), st.y());
    EXPECT_LT((seed.WorldFromSt(st) - expected).norm(), 1e-6);
    EXPECT_LT((fit.WorldFromSt(st) - expected).norm(), 1e-6);
  }
}

TEST(TextureMapping, WorldPixelWorldRoundTripAtUtmMagnitude) {
  const TexturedFace face = AffineWallFace();
  const Wall w;
  const int tw = 1613, th = 2048;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ua(-5.0, 25.0), ub(-3.0, 18.0);
  for (const TextureMapping& m : {TextureMapping::Seed(face), TextureMapping::AffineFit(face)}) {
    double worst = 0.0;
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector3d x = w.corner + ua(rng) * w.along + ub(rng) * w.up;
      const Eigen::Vector2d px = m.PixelFromWorld(x, tw, th);
      worst = std::max(worst, (m.WorldFromPixel(px, tw, th) - x).norm());
    }
    EXPECT_LT(worst, 1e-6);
    // Pixel -> world -> pixel as well.
    const Eigen::Vector2d px(812.25, 1999.75);
    EXPECT_LT((m.PixelFromWorld(m.WorldFromPixel(px, tw, th), tw, th) - px).norm(), 1e-6);
  }
}

TEST(TextureMapping, StFromWorldIsOrthogonalProjection) {
  const TexturedFace face = AffineWallFace();
  const TextureMapping m = TextureMapping::Seed(face);
  const Eigen::Vector3d normal = RingNormal(face.xyz);
  const Eigen::Vector2d st(0.3, 0.7);
  const Eigen::Vector3d on_plane = m.WorldFromSt(st);
  for (double off : {-4.0, 0.5, 12.0}) {
    EXPECT_LT((m.StFromWorld(on_plane + off * normal) - st).norm(), 1e-10);
  }
}

TEST(TextureMapping, NonAffineRingReportsResidual) {
  // A texture whose top edge is shorter in st than the bottom edge while the
  // wall is a rectangle: no affine map fits all four corners.
  const Wall w;
  TexturedFace face;
  face.name = "keystone.jpg";
  face.st = {{0.0, 0.0}, {1.0, 0.0}, {0.9, 1.0}, {0.1, 1.0}, {0.0, 0.0}};
  face.xyz = {w.At(0.001, 0.001), w.At(0.999, 0.001), w.At(0.999, 0.999), w.At(0.001, 0.999),
              w.At(0.001, 0.001)};
  const TextureMapping fit = TextureMapping::AffineFit(face);
  const TextureMapping seed = TextureMapping::Seed(face);
  // Worked by hand in wall coordinates (a along, b up; W = 20 m): b = 15 t
  // fits exactly; centred least squares gives a = W/2 + (0.9 W / 0.82)(s - 1/2),
  // missing the corners by W * 0.04/0.82 (bottom) and W * 0.05/0.82 (top).
  const double kW = 20.0;
  EXPECT_NEAR(fit.residual_rms(), kW / 0.82 * std::sqrt((0.04 * 0.04 + 0.05 * 0.05) / 2), 1e-9);
  EXPECT_NEAR(fit.residual_max(), kW * 0.05 / 0.82, 1e-9);
  // Seed: vertex 2 is at |cos| 0.67 from edge 0->1, so k = 3; exact at
  // vertices 0, 1, 3 and a = W s - 0.1 W t misses vertex 2 by 0.2 W.
  EXPECT_EQ(seed.seed_k(), 3);
  EXPECT_NEAR(seed.residual_max(), 0.2 * kW, 1e-9);
  EXPECT_NEAR(seed.residual_rms(), 0.2 * kW / 2.0, 1e-9);
  for (int i : {0, 1, 3}) {
    EXPECT_LT((seed.WorldFromSt(face.st[i]) - face.xyz[i]).norm(), 1e-8) << i;
  }
}

TEST(TextureMapping, SeedThrowsWithoutValidBasis) {
  TexturedFace face;
  face.name = "sliver_face.jpg";
  // Every direction from vertex 0 is within 60 deg of the first one.
  face.st = {{0.0, 0.0}, {1.0, 0.0}, {2.0, 0.5}, {1.0, 0.3}, {0.0, 0.0}};
  const Wall w;
  for (const Eigen::Vector2d& p : face.st) face.xyz.push_back(w.At(p.x(), p.y()));
  try {
    TextureMapping::Seed(face);
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sliver_face.jpg"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("|cos| <= 0.5"), std::string::npos) << e.what();
  }
  // The least-squares fit has no such restriction.
  EXPECT_LT(TextureMapping::AffineFit(face).residual_max(), 1e-8);
}

TEST(TextureMapping, TooFewDistinctVerticesThrow) {
  TexturedFace face;
  face.name = "two_points.jpg";
  face.st = {{0, 0}, {1, 0}, {0, 0}};
  face.xyz = {{690000, 5336000, 500}, {690010, 5336000, 500}, {690000, 5336000, 500}};
  EXPECT_THROW(TextureMapping::Seed(face), Error);
  EXPECT_THROW(TextureMapping::AffineFit(face), Error);
}

TEST(RingGeometry, NewellAreaAndNormalAtUtmMagnitude) {
  const TexturedFace face = AffineWallFace();
  const Wall w;
  // The ring spans the full 20 x 15 m wall (the extra vertex is on an edge).
  EXPECT_NEAR(RingArea(face.xyz), 300.0, 1e-7);
  const Eigen::Vector3d n = RingNormal(face.xyz);
  EXPECT_NEAR(n.norm(), 1.0, 1e-12);
  EXPECT_LT((n - w.along.cross(w.up)).norm(), 1e-9);
  // Open and closed rings give the same result.
  std::vector<Eigen::Vector3d> open(face.xyz.begin(), face.xyz.end() - 1);
  EXPECT_NEAR(RingArea(open), 300.0, 1e-7);
  // Collinear: no normal, no area.
  const std::vector<Eigen::Vector3d> line = {w.corner, w.corner + 3.0 * w.along,
                                             w.corner + 7.0 * w.along, w.corner};
  EXPECT_EQ(RingNormal(line), Eigen::Vector3d::Zero());
  // Only the rounding of the 5e6-magnitude inputs is left (~1e-9 m^2).
  EXPECT_LT(RingArea(line), 1e-7);
}

}  // namespace
}  // namespace citymatch
