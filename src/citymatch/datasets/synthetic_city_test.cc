#include <gtest/gtest.h>

#include <map>

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/datasets/facade_set.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

SynthCityReport MakeCity(const std::string& dir, int buildings, int cameras, uint64_t seed,
                         bool textures = false) {
  SynthCityOptions o;
  o.out_dir = dir;
  o.num_buildings = buildings;
  o.num_cameras = cameras;
  o.seed = seed;
  o.write_textures = textures;
  o.texture_long_side = 16;
  return SynthesizeCity(o);
}

TEST(SynthCity, DeterministicFromTheSeed) {
  ScopedTempDir dir;
  const std::string a = JoinPath(dir.path(), "a"), b = JoinPath(dir.path(), "b"),
                    c = JoinPath(dir.path(), "c");
  MakeCity(a, 37, 20, 3);
  MakeCity(b, 37, 20, 3);
  MakeCity(c, 37, 20, 4);
  for (const char* f : {"texture_coords.json", "facades.json", "cameras.txt"}) {
    EXPECT_EQ(ReadFile(JoinPath(a, f)), ReadFile(JoinPath(b, f))) << f;
  }
  EXPECT_NE(ReadFile(JoinPath(a, "texture_coords.json")),
            ReadFile(JoinPath(c, "texture_coords.json")));
}

TEST(SynthCity, WallsAreClosedOutwardFacingBoxesThatDoNotOverlap) {
  ScopedTempDir dir;
  const SynthCityReport r = MakeCity(dir.path(), 45, 30, 0, /*textures=*/true);
  EXPECT_EQ(r.buildings, 45);
  EXPECT_EQ(r.walls, 180);
  EXPECT_EQ(r.cameras, 30);
  const FacadeSet set = LoadFacadeSet(dir.path(), /*require_images=*/true);
  ASSERT_EQ(set.faces.size(), 180u);
  // Per building: four walls whose normals point away from its centre, and
  // footprints (x-y boxes) that are disjoint.
  std::map<std::string, std::vector<const TexturedFace*>> by_building;
  for (const auto& [name, face] : set.faces) {
    by_building[name.substr(0, name.rfind("_w"))].push_back(&face);
    EXPECT_TRUE(IsClosedRing(face.xyz)) << name;
    EXPECT_NEAR(RingNormal(face.xyz).z(), 0.0, 1e-12) << name;  // vertical
    const cv::Mat tex = LoadImageRGB(set.ImagePath(name));
    EXPECT_EQ(std::max(tex.cols, tex.rows), 16) << name;
  }
  ASSERT_EQ(by_building.size(), 45u);
  std::vector<Eigen::AlignedBox2d> footprints;
  for (const auto& [id, walls] : by_building) {
    ASSERT_EQ(walls.size(), 4u) << id;
    Eigen::AlignedBox2d box;
    for (const TexturedFace* w : walls) {
      for (const Eigen::Vector3d& x : w->xyz) box.extend(x.head<2>());
    }
    for (const TexturedFace* w : walls) {
      const Eigen::Vector3d out =
          RingCentroid(w->xyz) -
          Eigen::Vector3d(box.center().x(), box.center().y(), RingCentroid(w->xyz).z());
      EXPECT_GT(RingNormal(w->xyz).dot(out), 0) << w->name;
    }
    for (const Eigen::AlignedBox2d& other : footprints) {
      EXPECT_FALSE(box.intersects(other)) << id;
    }
    footprints.push_back(box);
  }
  // Cameras stand in the streets, outside every footprint, about 2 m up.
  for (const CameraListEntry& cam : ReadCameraList(JoinPath(dir.path(), "cameras.txt"))) {
    const Eigen::Vector3d c = cam.cam_from_world.Center();
    EXPECT_NEAR(c.z(), 515.0 + 2.1, 0.25);
    for (const Eigen::AlignedBox2d& box : footprints) {
      EXPECT_FALSE(box.contains(c.head<2>())) << cam.image_path;
    }
  }
}

TEST(SynthCity, BadOptionsAreErrors) {
  ScopedTempDir dir;
  EXPECT_NE(ErrorOf([&] { MakeCity(dir.path(), 0, 1, 0); }).find("invalid options"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { MakeCity("", 3, 1, 0); }).find("no output folder"), std::string::npos);
}

}  // namespace
}  // namespace citymatch
