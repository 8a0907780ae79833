#include "citymatch/core/test_paths.h"
#include "citymatch/matching/render_match.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

const std::string kTum = std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade/";

struct Scene {
  RenderModel model;
  Camera camera;
  Rigid3d pose;
};

Scene RealFacadeScene() {
  Scene s;
  const auto faces = ReadTextureCoords(kTum + "texture_coords.json");
  const TexturedFace& face = faces.at("DEBY_LOD2_4906981_DSC04694.jpg");
  s.model.AddFace(face, LoadImageRGB(kTum + "facade/gabelsburgerstrasse/build3/"
                                            "DEBY_LOD2_4906981_DSC04694.jpg"));
  const std::vector<Eigen::Vector3d> ring = OpenRing(face.xyz);
  const Eigen::Vector3d c = RingCentroid(ring);
  s.camera.K << 900, 0, 479.5, 0, 900, 359.5, 0, 0, 1;
  s.camera.width = 960;
  s.camera.height = 720;
  s.pose =
      LookAt(c + 30.0 * RingNormal(ring) + Eigen::Vector3d(6, -4, -5), c, Eigen::Vector3d::UnitZ());
  return s;
}

// Matching a render against itself: every lifted point is the world point
// under the matched image pixel, so it reprojects onto it.
TEST(RenderMatch, RenderAgainstItselfLiftsToReprojectingPoints) {
  const Scene s = RealFacadeScene();
  const Rendering r = RenderView(s.model, s.camera, s.pose);
  const auto method = CreateMethod("sift+flann", [] {
    MethodOptions o;
    o.resize = 0;
    return o;
  }());
  for (int max_side : {0, 400}) {
    RenderMatchOptions o;
    o.max_side = max_side;
    const RenderCorrespondences c = MatchImageToRendering(*method, r.image, s.model, r, o);
    ASSERT_GT(c.world_points.size(), 50u) << max_side;
    EXPECT_EQ(c.world_points.size(), c.image_points.size());
    // The crop holds the whole face and lies in the image.
    const cv::Rect shown = cv::boundingRect(r.valid);
    EXPECT_EQ(c.crop & shown, shown);
    EXPECT_EQ(c.crop & cv::Rect(0, 0, 960, 720), c.crop);
    if (max_side > 0) EXPECT_LE(std::max(c.crop.width, c.crop.height) * c.scale, max_side + 0.5);
    int close = 0;
    for (size_t i = 0; i < c.world_points.size(); ++i) {
      EXPECT_EQ(c.face[i], 0);
      const Eigen::Vector2d p = s.camera.Project(s.pose * c.world_points[i]);
      close += (p - c.image_points[i]).norm() < 1.0;
      // Kept render keypoints are inside the valid mask.
      const Eigen::Vector2d& q = c.render_points[i];
      EXPECT_EQ(r.valid.at<uchar>(static_cast<int>(std::lround(q.y())),
                                  static_cast<int>(std::lround(q.x()))),
                255);
    }
    EXPECT_GT(close, 0.95 * c.world_points.size()) << max_side;
  }
}

TEST(RenderMatch, ImageOfAnotherSizeIsAnError) {
  const Scene s = RealFacadeScene();
  const Rendering r = RenderView(s.model, s.camera, s.pose);
  const auto method = CreateMethod("sift+flann");
  EXPECT_THROW(MatchImageToRendering(*method, cv::Mat(100, 100, CV_8UC3), s.model, r), Error);
}

TEST(RenderMatch, NothingRenderedGivesNoMatches) {
  const Scene s = RealFacadeScene();
  // Looking away from the facade.
  Rigid3d back = s.pose;
  back.rotation =
      Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()).toRotationMatrix() * s.pose.rotation;
  back.translation = -back.rotation * s.pose.Center();
  const Rendering r = RenderView(s.model, s.camera, back);
  ASSERT_EQ(cv::countNonZero(r.valid), 0);
  const auto method = CreateMethod("sift+flann");
  const RenderCorrespondences c = MatchImageToRendering(*method, r.image, s.model, r);
  EXPECT_TRUE(c.world_points.empty());
  EXPECT_TRUE(c.matches.matches.empty());
}

}  // namespace
}  // namespace citymatch
