#include "citymatch/localization/pair_selection.h"

#include <gtest/gtest.h>

#include <set>

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {
namespace {

// A camera at the origin looking north (+y), principal point at the image
// centre, so frontal closed-form cases are exact.
Camera TestCamera(int w, int h, double f) {
  Camera c;
  c.K << f, 0, (w - 1) * 0.5, 0, f, (h - 1) * 0.5, 0, 0, 1;
  c.width = w;
  c.height = h;
  return c;
}

Rigid3d LookingNorthFrom(const Eigen::Vector3d& center) {
  return LookAt(center, center + Eigen::Vector3d(0, 1, 0), Eigen::Vector3d::UnitZ());
}

// Rectangle in the plane y = y0 over x in [x0, x1], z in [z0, z1], wound so
// its normal points south (-y), towards cameras at smaller y.
std::vector<Eigen::Vector3d> SouthFacingWall(double y0, double x0, double x1, double z0,
                                             double z1) {
  return {{x0, y0, z0}, {x1, y0, z0}, {x1, y0, z1}, {x0, y0, z1}, {x0, y0, z0}};
}

TEST(FacadeVisibility, FrontalWallHalfInsideTheImage) {
  // At depth 10 the image spans x in [-5, 5] (f = 640 / 0.5 / 2... half
  // width 640 px = f * 5 / 10). The wall spans x in [0, 10]: exactly its
  // left half is in the image.
  const Camera cam = TestCamera(1280, 960, 1280.0);
  const Rigid3d pose = LookingNorthFrom(Eigen::Vector3d::Zero());
  const auto wall = SouthFacingWall(10, 0, 10, -1, 1);
  const FacadeVisibility v = ComputeFacadeVisibility(wall, cam, pose);
  EXPECT_TRUE(v.whole_ring_in_front);
  EXPECT_NEAR(v.distance_m, 10.0, 1e-9);
  EXPECT_NEAR(v.view_angle_deg, std::atan2(5.0, 10.0) * 180 / M_PI, 1e-9);  // to the centroid
  EXPECT_NEAR(v.projected_area_px, (1280.0 * 1.0) * (1280.0 * 0.2), 1e-6);
  EXPECT_NEAR(v.facade_fraction, 0.5, 1e-9);
  EXPECT_NEAR(v.image_coverage, 640.0 * 256.0 / (1280.0 * 960.0), 1e-9);
}

TEST(FacadeVisibility, BehindAndStraddlingTheCamera) {
  const Camera cam = TestCamera(640, 480, 500.0);
  const Rigid3d pose = LookingNorthFrom(Eigen::Vector3d::Zero());
  const FacadeVisibility behind =
      ComputeFacadeVisibility(SouthFacingWall(-10, -5, 5, -1, 1), cam, pose);
  EXPECT_FALSE(behind.whole_ring_in_front);
  EXPECT_FALSE(behind.partly_in_front);
  EXPECT_EQ(behind.visible_area_px, 0.0);
  // A wall along the line of sight, from 5 m behind to 20 m ahead: near
  // clipping keeps the part ahead.
  const std::vector<Eigen::Vector3d> side = {{3, -5, -1}, {3, 20, -1}, {3, 20, 1}, {3, -5, 1}};
  const FacadeVisibility s = ComputeFacadeVisibility(side, cam, pose);
  EXPECT_FALSE(s.whole_ring_in_front);
  EXPECT_TRUE(s.partly_in_front);
  EXPECT_GT(s.visible_area_px, 0.0);
  // The ring winds counter-clockwise in (y, z): its normal is +x; the camera
  // sees the centroid (3, 7.5, 0) from the origin, 111.8 deg off the normal.
  EXPECT_NEAR(s.view_angle_deg, std::acos(-3.0 / std::sqrt(9.0 + 7.5 * 7.5)) * 180.0 / M_PI, 1e-9);
}

TEST(FacadeVisibility, OcclusionByNearerWall) {
  const Camera cam = TestCamera(800, 600, 400.0);
  const Rigid3d pose = LookingNorthFrom(Eigen::Vector3d::Zero());
  // Far wall x in [-4, 4] at 20 m; near wall covers x in [0, 4] of it as
  // seen from the camera (x in [0, 2] at 10 m).
  const std::vector<std::vector<Eigen::Vector3d>> rings = {
      OpenRing(SouthFacingWall(20, -4, 4, -2, 2)), OpenRing(SouthFacingWall(10, 0, 2, -1.5, 1.5))};
  const std::vector<FaceOcclusion> f = ComputeOcclusion(rings, cam, pose, 2048);
  EXPECT_NEAR(f[0].unoccluded_fraction, 0.5, 0.01);
  EXPECT_NEAR(f[1].unoccluded_fraction, 1.0, 1e-9);
  // Far wall: 160 x 80 px, half of it visible; rasterised area within a
  // pixel row/column of the exact area.
  EXPECT_NEAR(f[0].visible_area_px, 80.0 * 80.0, 160.0);
}

TEST(PairSelection, DistanceAndAngleFilters) {
  const std::string dir = FreshTempDir("pairs", "filters");
  std::map<std::string, TexturedFace> faces;
  auto add = [&](const std::string& name, const std::vector<Eigen::Vector3d>& ring) {
    TexturedFace f;
    f.name = name;
    f.xyz = ring;
    const Eigen::Vector2d st[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    for (size_t i = 0; i < ring.size(); ++i) f.st.push_back(st[i % 4]);
    faces[name] = f;
  };
  const Eigen::Vector3d o(691000.0, 5336000.0, 500.0);  // UTM-sized
  auto shift = [&](std::vector<Eigen::Vector3d> r) {
    for (Eigen::Vector3d& x : r) x += o;
    return r;
  };
  add("near.jpg", shift(SouthFacingWall(10, -3, 3, -2, 2)));
  add("far.jpg", shift(SouthFacingWall(60, -20, 20, -10, 10)));
  // Seen from behind: same plane as near, wound the other way.
  std::vector<Eigen::Vector3d> back = SouthFacingWall(12, -3, 3, -2, 2);
  std::reverse(back.begin(), back.end());
  add("back.jpg", shift(back));
  WriteFileAtomic(JoinPath(dir, "texture_coords.json"), FormatTextureCoords(faces));
  CameraListEntry cam;
  cam.image_path = "car/c0.jpg";
  cam.camera = TestCamera(1280, 960, 600.0);
  cam.cam_from_world = LookingNorthFrom(o);
  WriteFileAtomic(JoinPath(dir, "cameras.txt"), FormatCameraList({cam}));

  PairSelectionOptions opt;
  opt.facades_dir = dir;
  opt.cameras_file = JoinPath(dir, "cameras.txt");
  opt.out_file = JoinPath(dir, "pairs.txt");
  opt.min_visible = 0.5;
  PairSelectionReport r = RunPairsSelection(opt);
  std::set<std::string> got;
  for (const SelectedPair& p : r.pairs) got.insert(p.facade);
  EXPECT_EQ(got, (std::set<std::string>{"far.jpg", "near.jpg"}));
  EXPECT_EQ(r.rejected_angle, 1);  // back.jpg, seen at 180 deg
  const std::vector<TumPair> written = ReadTumPairs(opt.out_file);
  ASSERT_EQ(written.size(), 2u);
  EXPECT_EQ(written[0].facade_path, "facade/far.jpg");
  EXPECT_LT((written[0].cam_from_world.Center() - o).norm(), 1e-6);

  opt.max_distance_m = 30;
  r = RunPairsSelection(opt);
  ASSERT_EQ(r.pairs.size(), 1u);
  EXPECT_EQ(r.pairs[0].facade, "near.jpg");
  // The index leaves far.jpg out as beyond the view region; tested one by
  // one it is too far.
  EXPECT_EQ(r.rejected_distance + r.rejected_outside_view, 1);
  opt.candidate_search = CandidateSearch::kBruteForce;
  EXPECT_EQ(RunPairsSelection(opt).rejected_distance, 1);
  opt.candidate_search = CandidateSearch::kIndex;

  // Camera moved 10 m east: near.jpg is seen at atan(10/10) = 45 deg from
  // its normal, and only partly in the image.
  cam.cam_from_world = LookAt(o + Eigen::Vector3d(10, 0, 0), o + Eigen::Vector3d(0, 10, 0),
                              Eigen::Vector3d::UnitZ());
  WriteFileAtomic(opt.cameras_file, FormatCameraList({cam}));
  opt.max_distance_m = 0;
  opt.min_visible = 0.0;
  opt.max_angle_deg = 40;
  r = RunPairsSelection(opt);
  for (const SelectedPair& p : r.pairs) EXPECT_NE(p.facade, "near.jpg");
  opt.max_angle_deg = 50;
  r = RunPairsSelection(opt);
  bool near_found = false;
  for (const SelectedPair& p : r.pairs) {
    if (p.facade == "near.jpg") {
      near_found = true;
      EXPECT_NEAR(p.visibility.view_angle_deg, 45.0, 1e-6);
    }
  }
  EXPECT_TRUE(near_found);

  // Nothing passes (1 m): the earlier pairs file stays, the error names it.
  const std::string before = ReadFile(opt.out_file);
  opt.max_distance_m = 1;
  ExpectErrorContaining([&] { RunPairsSelection(opt); }, {opt.out_file, "not written", "too far"});
  EXPECT_EQ(ReadFile(opt.out_file), before);
}

TEST(PairSelection, CameraListErrorsNameTheLine) {
  const std::string dir = FreshTempDir("pairs", "badcams");
  const std::string f = JoinPath(dir, "cams.txt");
  WriteFileAtomic(f, "img.jpg 1 0 0 0 1 0 0 0 1\n");
  try {
    ReadCameraList(f);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(":1:"), std::string::npos) << e.what();
  }
}

// The generator's own visibility (whole ring in front, visible image
// coverage >= min_coverage after occlusion) must be reproduced from the
// cameras alone.
TEST(PairSelection, ReproducesProceduralPairs) {
  SynthProceduralOptions so;
  so.out_dir = FreshTempDir("pairs", "procedural");
  so.photometric = false;
  so.max_pairs = 0;  // no truncation, so pairs.txt is the full visibility
  SynthesizeProcedural(so);
  const std::vector<TumPair> pairs = ReadTumPairs(JoinPath(so.out_dir, "pairs.txt"));
  ASSERT_GE(pairs.size(), 8u);
  // Cameras file from pairs.txt: every distinct camera image.
  std::vector<CameraListEntry> cams;
  std::set<std::string> seen;
  std::set<std::pair<std::string, std::string>> expected;
  for (const TumPair& p : pairs) {
    expected.insert({BaseName(p.facade_path), p.image_path});
    if (!seen.insert(p.image_path).second) continue;
    CameraListEntry e;
    e.image_path = p.image_path;
    e.camera.K = p.K;
    e.camera.width = so.image_width;
    e.camera.height = so.image_height;
    e.cam_from_world = p.cam_from_world;
    cams.push_back(e);
  }
  WriteFileAtomic(JoinPath(so.out_dir, "cameras.txt"), FormatCameraList(cams));
  PairSelectionOptions opt;
  opt.facades_dir = so.out_dir;
  opt.cameras_file = JoinPath(so.out_dir, "cameras.txt");
  opt.out_file = JoinPath(so.out_dir, "selected.txt");
  opt.visible_measure = VisibleMeasure::kImageCoverage;
  opt.min_visible = so.min_coverage;
  opt.max_angle_deg = 180;  // the generator has no angle test
  opt.occlusion = true;
  const PairSelectionReport r = RunPairsSelection(opt);
  std::set<std::pair<std::string, std::string>> got;
  for (const TumPair& p : ReadTumPairs(opt.out_file)) {
    got.insert({BaseName(p.facade_path), p.image_path});
    EXPECT_TRUE(FileExists(JoinPath(so.out_dir, p.facade_path))) << p.facade_path;
  }
  for (const SelectedPair& p : r.pairs) {
    std::printf("%s %s coverage %.4f (unoccluded %.4f) angle %.1f dist %.1f\n",
                p.image_path.c_str(), p.facade.c_str(), p.visibility.image_coverage,
                p.visibility.in_image_area_px / (so.image_width * so.image_height),
                p.visibility.view_angle_deg, p.visibility.distance_m);
  }
  std::printf("generator %zu pairs, selection %zu, occlusion rejected %lld\n", expected.size(),
              got.size(), r.rejected_occluded);
  EXPECT_EQ(got, expected);
}

}  // namespace
}  // namespace citymatch
