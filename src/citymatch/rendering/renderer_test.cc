#include "citymatch/core/test_paths.h"
#include "citymatch/rendering/renderer.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/datasets/synthetic_internal.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

const std::string kTum = std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade/";
const char* kTexture = "DEBY_LOD2_4906981_DSC04694.jpg";

// A camera at `center` looking at `target`, z up.
Rigid3d Look(const Eigen::Vector3d& center, const Eigen::Vector3d& target) {
  return LookAt(center, target, Eigen::Vector3d::UnitZ());
}

Camera MakeCamera(int w, int h, double f) {
  Camera c;
  c.K << f, 0, (w - 1) / 2.0, 0, f, (h - 1) / 2.0, 0, 0, 1;
  c.width = w;
  c.height = h;
  return c;
}

// A vertical w x h rectangle (texture fills it) whose lower left corner is
// `corner`, running along `along` (unit, horizontal); its front faces
// along x up.
TexturedFace Rectangle(const std::string& name, const Eigen::Vector3d& corner,
                       const Eigen::Vector3d& along, double w, double h) {
  TexturedFace f;
  f.name = name;
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  f.xyz = {corner, corner + w * along, corner + w * along + h * up, corner + h * up};
  f.st = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  return f;
}

cv::Mat Solid(int w, int h, cv::Vec3b c) { return cv::Mat(h, w, CV_8UC3, cv::Scalar(c)); }

TEST(Renderer, SingleFacadeEqualsTheSynthWarp) {
  const auto faces = ReadTextureCoords(kTum + "texture_coords.json");
  const TexturedFace& face = faces.at(kTexture);
  const cv::Mat tex =
      LoadImageRGB(kTum + "facade/gabelsburgerstrasse/build3/DEBY_LOD2_4906981_DSC04694.jpg");
  RenderModel model;
  model.AddFace(face, tex);
  // Close and frontal enough that the texture is magnified: both draw
  // level 0 bilinearly.
  const std::vector<Eigen::Vector3d> ring = OpenRing(face.xyz);
  const Eigen::Vector3d c = RingCentroid(ring);
  const Eigen::Vector3d n = RingNormal(ring);
  const Camera camera = MakeCamera(1000, 800, 1400);
  const Rigid3d pose = Look(c + 6.0 * n + Eigen::Vector3d(0.7, -0.4, 0.3), c);
  const Rendering r = RenderView(model, camera, pose);

  synthetic_internal::SceneFace sf;
  sf.texture = &tex;
  std::string why;
  ASSERT_TRUE(synthetic_internal::SeedPlane(face, &sf.plane, &why)) << why;
  sf.ring = ring;
  synthetic_internal::ViewGeometry view;
  view.K = camera.K;
  view.R = pose.rotation;
  view.t = pose.translation;
  view.width = camera.width;
  view.height = camera.height;
  const auto synth = synthetic_internal::RenderView({sf}, view, 1, /*photometric=*/false);

  cv::Mat inner;
  cv::erode(r.valid, inner, cv::Mat::ones(7, 7, CV_8U));
  ASSERT_GT(cv::countNonZero(inner), 100000);
  long n_px = 0, over1 = 0;
  int worst = 0;
  for (int y = 0; y < inner.rows; ++y) {
    for (int x = 0; x < inner.cols; ++x) {
      if (!inner.at<uchar>(y, x)) continue;
      const cv::Vec3b a = r.image.at<cv::Vec3b>(y, x), b = synth.image.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k) {
        const int d = std::abs(a[k] - b[k]);
        worst = std::max(worst, d);
        over1 += d > 1;
        ++n_px;
      }
    }
  }
  // warpPerspective quantises its interpolation weights to 1/32 px, which
  // can move a sharp edge's in-between value by 1-2 levels.
  EXPECT_LT(static_cast<double>(over1) / n_px, 1e-3) << "worst " << worst;
  EXPECT_LE(worst, 3);
}

TEST(Renderer, OverlappingFacadesAreOrderedByDepth) {
  // Two parallel walls facing -y, the red one 10 m away, the blue one 20 m;
  // added far first and near first, the near one always wins.
  const Eigen::Vector3d o(691000.0, 5336000.0, 515.0);
  const TexturedFace near = Rectangle("near", o + Eigen::Vector3d(-2, 10, 0), {1, 0, 0}, 4, 4);
  const TexturedFace far = Rectangle("far", o + Eigen::Vector3d(-20, 20, -10), {1, 0, 0}, 40, 30);
  const Camera camera = MakeCamera(400, 300, 300);
  const Rigid3d pose = Look(o + Eigen::Vector3d(0, 0, 2), o + Eigen::Vector3d(0, 10, 2));
  for (int order = 0; order < 2; ++order) {
    RenderModel model;
    if (order == 0) {
      model.AddFace(far, Solid(64, 64, {0, 0, 255}));
      model.AddFace(near, Solid(64, 64, {255, 0, 0}));
    } else {
      model.AddFace(near, Solid(64, 64, {255, 0, 0}));
      model.AddFace(far, Solid(64, 64, {0, 0, 255}));
    }
    const Rendering r = RenderView(model, camera, pose);
    const int near_id = model.FaceIndex("near"), far_id = model.FaceIndex("far");
    // The image centre sees the near wall, a corner pixel the far one.
    EXPECT_EQ(r.face_id.at<int>(150, 200), near_id);
    EXPECT_EQ(r.image.at<cv::Vec3b>(150, 200), cv::Vec3b(255, 0, 0));
    EXPECT_NEAR(r.depth.at<float>(150, 200), 10.0, 1e-4);
    EXPECT_EQ(r.face_id.at<int>(20, 20), far_id);
    EXPECT_EQ(r.image.at<cv::Vec3b>(20, 20), cv::Vec3b(0, 0, 255));
    EXPECT_NEAR(r.depth.at<float>(20, 20), 20.0, 1e-4);
    // 4 m at 10 m with f = 300: 120 px square (pixel centres inside).
    EXPECT_NEAR(r.visible_pixels[near_id], 120 * 120, 2 * 120 + 1);
    EXPECT_EQ(cv::countNonZero(r.valid), r.visible_pixels[near_id] + r.visible_pixels[far_id]);
  }
}

TEST(Renderer, OccludersHideAndAreMasked) {
  const Eigen::Vector3d o(691000.0, 5336000.0, 515.0);
  RenderModel model;
  model.AddFace(Rectangle("wall", o + Eigen::Vector3d(-20, 20, -10), {1, 0, 0}, 40, 30),
                Solid(64, 64, {0, 200, 0}));
  model.AddFace(Rectangle("occluder", o + Eigen::Vector3d(-2, 10, 0), {1, 0, 0}, 4, 4), cv::Mat());
  const Camera camera = MakeCamera(400, 300, 300);
  const Rendering r =
      RenderView(model, camera, Look(o + Eigen::Vector3d(0, 0, 2), o + Eigen::Vector3d(0, 10, 2)));
  EXPECT_EQ(r.face_id.at<int>(150, 200), 1);
  EXPECT_EQ(r.valid.at<uchar>(150, 200), 0);
  EXPECT_EQ(r.valid.at<uchar>(20, 20), 255);
  Eigen::Vector3d x;
  EXPECT_FALSE(LiftRenderPixel(model, r, {200, 150}, &x));
  EXPECT_TRUE(LiftRenderPixel(model, r, {20, 20}, &x));
  EXPECT_NEAR(x.y(), o.y() + 20, 1e-6);
}

TEST(Renderer, LiftedPixelReprojectsToItselfAtUtmMagnitudes) {
  const auto faces = ReadTextureCoords(kTum + "texture_coords.json");
  const TexturedFace& face = faces.at(kTexture);
  RenderModel model;
  model.AddFace(face, Solid(512, 500, {128, 128, 128}));
  const std::vector<Eigen::Vector3d> ring = OpenRing(face.xyz);
  const Eigen::Vector3d c = RingCentroid(ring);
  const Eigen::Vector3d n = RingNormal(ring);
  ASSERT_GT(c.y(), 1e6);  // UTM northing
  const TextureMapping mapping = TextureMapping::Seed(face);
  for (int distortion = 0; distortion < 2; ++distortion) {
    Camera camera = MakeCamera(800, 600, 900);
    if (distortion) camera.distortion = {-0.12, 0.03, 0.001, -0.0005};
    const Rigid3d pose = Look(c + 25.0 * n + Eigen::Vector3d(8, -5, 1.5), c);
    const Rendering r = RenderView(model, camera, pose);
    ASSERT_GT(cv::countNonZero(r.valid), 10000);
    int checked = 0;
    double worst_px = 0, worst_plane = 0;
    for (int y = 3; y < camera.height; y += 37) {
      for (int x = 5; x < camera.width; x += 41) {
        const Eigen::Vector2d p(x + 0.31, y - 0.27);
        Eigen::Vector3d world;
        if (!LiftRenderPixel(model, r, p, &world)) continue;
        const Eigen::Vector2d back = camera.Project(pose * world);
        worst_px = std::max(worst_px, (back - p).norm());
        // On the texture mapping's plane: the world point of its own st.
        worst_plane =
            std::max(worst_plane, (mapping.WorldFromSt(mapping.StFromWorld(world)) - world).norm());
        ++checked;
      }
    }
    EXPECT_GT(checked, 50);
    EXPECT_LT(worst_px, 1e-6) << "distortion " << distortion;
    EXPECT_LT(worst_plane, 1e-6);
  }
}

// Standard deviation of the grey values of the valid pixels.
double ValidGreyStd(const Rendering& r) {
  cv::Mat grey;
  cv::cvtColor(r.image, grey, cv::COLOR_RGB2GRAY);
  cv::Scalar mean, std;
  cv::meanStdDev(grey, mean, std, r.valid);
  return std[0];
}

TEST(Renderer, CheckerboardAtGrazingIncidenceDoesNotAlias) {
  // 4-texel checks on a 10 m wall, seen at 80 degrees from its normal.
  cv::Mat board(1024, 1024, CV_8UC3);
  for (int y = 0; y < board.rows; ++y) {
    for (int x = 0; x < board.cols; ++x) {
      board.at<cv::Vec3b>(y, x) =
          ((x / 4 + y / 4) % 2) ? cv::Vec3b(255, 255, 255) : cv::Vec3b(0, 0, 0);
    }
  }
  const Eigen::Vector3d o(691000.0, 5336000.0, 515.0);
  RenderModel model;
  model.AddFace(Rectangle("board", o, {1, 0, 0}, 10, 10), board);
  const double a = 80.0 * M_PI / 180.0;
  const Eigen::Vector3d target = o + Eigen::Vector3d(5, 0, 5);
  const Eigen::Vector3d eye = target + 30.0 * Eigen::Vector3d(std::sin(a), -std::cos(a), 0);
  const Camera camera = MakeCamera(640, 480, 500);
  RenderOptions mip;
  const Rendering filtered = RenderView(model, camera, Look(eye, target), mip);
  RenderOptions raw;
  raw.mipmap = false;
  const Rendering aliased = RenderView(model, camera, Look(eye, target), raw);
  ASSERT_GT(cv::countNonZero(filtered.valid), 2000);
  const cv::Scalar m = cv::mean(filtered.image, filtered.valid);
  EXPECT_NEAR(m[0], 127.5, 12);
  EXPECT_LT(ValidGreyStd(filtered), 12.0);
  EXPECT_GT(ValidGreyStd(aliased), 60.0);  // point sampling: checks and moire
}

TEST(Renderer, FacesBehindTheCameraOrCrossingTheNearPlaneAreClipped) {
  const Eigen::Vector3d o(691000.0, 5336000.0, 515.0);
  const Camera camera = MakeCamera(400, 300, 300);
  const Rigid3d pose = Look(o, o + Eigen::Vector3d(0, 10, 0));
  {
    // Wholly behind: projected without clipping it would land mirrored in
    // the image.
    RenderModel model;
    model.AddFace(Rectangle("behind", o + Eigen::Vector3d(-2, -10, -2), {1, 0, 0}, 4, 4),
                  Solid(8, 8, {255, 255, 255}));
    const Rendering r = RenderView(model, camera, pose);
    EXPECT_EQ(r.visible_pixels[0], 0);
    EXPECT_EQ(cv::countNonZero(r.valid), 0);
  }
  {
    // A wall along the viewing direction, from 20 m behind to 20 m ahead,
    // 1 m to the right: only its part ahead is drawn, on the right half.
    RenderModel model;
    model.AddFace(Rectangle("side", o + Eigen::Vector3d(1, -20, -3), {0, 1, 0}, 40, 6),
                  Solid(8, 8, {255, 255, 255}));
    const Rendering r = RenderView(model, camera, pose);
    EXPECT_GT(r.visible_pixels[0], 1000);
    for (int y = 0; y < r.valid.rows; ++y) {
      for (int x = 0; x < r.valid.cols; ++x) {
        if (!r.valid.at<uchar>(y, x)) continue;
        ASSERT_GE(x, 200) << y;
        Eigen::Vector3d w;
        ASSERT_TRUE(LiftRenderPixel(model, r, Eigen::Vector2d(x, y), &w));
        ASSERT_GT((pose * w).z(), 0.0);
        ASSERT_GT(r.depth.at<float>(y, x), 0.0f);
      }
    }
  }
}

TEST(Renderer, DegenerateFaceIsAnErrorNamingIt) {
  TexturedFace f;
  f.name = "flat.jpg";
  f.xyz = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  f.st = {{0, 0}, {1, 0}, {1, 1}};
  RenderModel model;
  try {
    model.AddFace(f, cv::Mat());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("flat.jpg"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace citymatch
