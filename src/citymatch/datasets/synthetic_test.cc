#include "citymatch/datasets/synthetic.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

const std::string kTum = std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade";

// Texture pixel seen at camera pixel q under the GT pose: the ray through q
// intersected with the face's plane. The plane origin is subtracted before
// the solve (world coordinates are ~1e6).
bool TexturePixelAt(const TumPair& pair, const TextureMapping& m, const Eigen::Vector2d& q,
                    int tex_w, int tex_h, Eigen::Vector2d* pixel) {
  const Eigen::Matrix3d& r = pair.cam_from_world.rotation;
  const Eigen::Vector3d c = r * m.origin() + pair.cam_from_world.translation;
  const Eigen::Vector3d center_minus_origin = -(r.transpose() * c);
  const Eigen::Vector3d ray = r.transpose() * (pair.K.inverse() * Eigen::Vector3d(q.x(), q.y(), 1));
  Eigen::Matrix3d a;
  a.leftCols<2>() = m.basis();
  a.col(2) = -ray;
  const Eigen::Vector3d sol = a.partialPivLu().solve(center_minus_origin);
  if (!(sol(2) > 0)) return false;
  *pixel = PixelFromSt(m.st_origin() + sol.head<2>(), tex_w, tex_h);
  return true;
}

cv::Vec3d Bilinear(const cv::Mat& rgb, const Eigen::Vector2d& p) {
  const double x = std::clamp(p.x(), 0.0, rgb.cols - 1.0);
  const double y = std::clamp(p.y(), 0.0, rgb.rows - 1.0);
  const int x0 = std::min(static_cast<int>(x), rgb.cols - 2);
  const int y0 = std::min(static_cast<int>(y), rgb.rows - 2);
  const double fx = x - x0, fy = y - y0;
  cv::Vec3d out;
  for (int c = 0; c < 3; ++c) {
    out[c] = (1 - fx) * (1 - fy) * rgb.at<cv::Vec3b>(y0, x0)[c] +
             fx * (1 - fy) * rgb.at<cv::Vec3b>(y0, x0 + 1)[c] +
             (1 - fx) * fy * rgb.at<cv::Vec3b>(y0 + 1, x0)[c] +
             fx * fy * rgb.at<cv::Vec3b>(y0 + 1, x0 + 1)[c];
  }
  return out;
}

struct ColourCheck {
  int checked = 0;
  int matching = 0;
  double Fraction() const { return checked ? static_cast<double>(matching) / checked : 0; }
};

// Texture grid points inside the ring (shrunk to 80 % about its centroid)
// are mapped st -> world -> camera with the GT; the camera pixel they land on
// must show the texture colour at that pixel's back-projection.
ColourCheck CheckColours(const TumDataset& ds, const TumPair& pair, const TumPair& pose,
                         double tolerance) {
  const TexturedFace& face = ds.FaceFor(pair);
  const TextureMapping m = TextureMapping::Seed(face);
  const cv::Mat tex = LoadImageRGB(ds.FacadeImagePath(pair));
  const cv::Mat cam = LoadImageRGB(ds.CameraImagePath(pair));
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const auto& st : face.st) centroid += st / face.st.size();
  std::vector<Eigen::Vector2d> inner;
  for (const auto& st : face.st) inner.push_back(centroid + 0.8 * (st - centroid));
  Eigen::Vector2d lo = inner[0], hi = inner[0];
  for (const auto& st : inner) {
    lo = lo.cwiseMin(st);
    hi = hi.cwiseMax(st);
  }
  ColourCheck check;
  constexpr int kGrid = 25;
  for (int i = 0; i <= kGrid; ++i) {
    for (int j = 0; j <= kGrid; ++j) {
      const Eigen::Vector2d st = lo + (hi - lo).cwiseProduct(Eigen::Vector2d(i, j) / kGrid);
      if (!InsidePolygon2d(inner, st)) continue;
      const Eigen::Vector3d x_cam =
          pose.cam_from_world.rotation * (m.WorldFromSt(st) - m.origin()) +
          (pose.cam_from_world.rotation * m.origin() + pose.cam_from_world.translation);
      if (x_cam.z() < 0.1) continue;
      const Eigen::Vector3d p = pose.K * x_cam;
      const Eigen::Vector2d q(std::round(p.x() / p.z()), std::round(p.y() / p.z()));
      if (q.x() < 2 || q.y() < 2 || q.x() > cam.cols - 3 || q.y() > cam.rows - 3) continue;
      Eigen::Vector2d tex_px;
      if (!TexturePixelAt(pose, m, q, tex.cols, tex.rows, &tex_px)) continue;
      const cv::Vec3d expected = Bilinear(tex, tex_px);
      const cv::Vec3b got = cam.at<cv::Vec3b>(static_cast<int>(q.y()), static_cast<int>(q.x()));
      double diff = 0;
      for (int c = 0; c < 3; ++c) diff = std::max(diff, std::abs(got[c] - expected[c]));
      ++check.checked;
      if (diff <= tolerance) ++check.matching;
    }
  }
  return check;
}

// Fraction of camera pixels (sampled every 4th) whose back-projection falls
// inside the ring, ignoring occlusion.
double ProjectedCoverage(const TumDataset& ds, const TumPair& pair, int width, int height) {
  const TexturedFace& face = ds.FaceFor(pair);
  const TextureMapping m = TextureMapping::Seed(face);
  int inside = 0, total = 0;
  for (int y = 0; y < height; y += 4) {
    for (int x = 0; x < width; x += 4) {
      ++total;
      Eigen::Vector2d px;
      // Texture size 1x1 makes PixelFromSt's result an st offset we undo.
      if (!TexturePixelAt(pair, m, Eigen::Vector2d(x, y), 1, 1, &px)) continue;
      const Eigen::Vector2d st = StFromPixel(px, 1, 1);
      if (InsidePolygon2d(face.st, st)) ++inside;
    }
  }
  return static_cast<double>(inside) / total;
}

std::map<std::string, std::string> ReadTree(const std::string& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), root).string()] = ReadFile(e.path());
  }
  return files;
}

// The first line of pairs_offline.txt whose facade covers >= 2 % of the image.
TumPair OfflinePair() {
  for (const TumPair& p : ReadTumPairs(kTum + "/pairs_offline.txt")) {
    if (p.image_path.find("296588_752") != std::string::npos) return p;
  }
  throw Error("pairs_offline.txt changed");
}

TEST(SynthFromPairs, RendersTexturesExactlyUnderTheGtPose) {
  const std::string out = FreshTempDir("synth", "exact");
  SynthFromPairsOptions o;
  o.pairs_file = kTum + "/pairs.txt";
  o.out_dir = out;
  o.max_pairs = 3;
  o.seed = 11;
  o.photometric = false;
  o.image_extension = ".png";  // lossless, so colours can be compared tightly
  const SynthReport report = SynthesizeFromPairs(o);
  EXPECT_EQ(report.written, 3);
  EXPECT_GT(report.skipped_coverage, 0);  // the first lines of pairs.txt see the wall far away
  EXPECT_EQ(report.skipped_coverage, static_cast<int>(report.messages.size()));

  const TumDataset ds = LoadTumDataset(out);
  ASSERT_EQ(ds.pairs.size(), 3u);
  for (const TumPair& pair : ds.pairs) {
    SCOPED_TRACE(pair.image_path);
    EXPECT_EQ(pair.image_path.substr(pair.image_path.size() - 4), ".png");
    EXPECT_EQ(ReadFile(ds.FacadeImagePath(pair)), ReadFile(kTum + "/" + pair.facade_path));
    const cv::Mat cam = LoadImageRGB(ds.CameraImagePath(pair));
    EXPECT_EQ(cam.cols, 2464);  // the seed car camera's image size
    EXPECT_EQ(cam.rows, 2056);
    const ColourCheck good = CheckColours(ds, pair, pair, 4.0);
    EXPECT_GE(good.checked, 40);
    EXPECT_GE(good.Fraction(), 0.97);
    // Control: a pose 0.5 m off must not pass, or the check proves nothing.
    TumPair moved = pair;
    moved.cam_from_world.translation += Eigen::Vector3d(0.5, 0, 0);
    const ColourCheck bad = CheckColours(ds, pair, moved, 4.0);
    EXPECT_LT(bad.Fraction(), 0.6);
    EXPECT_GE(ProjectedCoverage(ds, pair, cam.cols, cam.rows), 0.02);
  }
}

TEST(SynthFromPairs, DefaultOutputIsJpegCloseToTexture) {
  const std::string out = FreshTempDir("synth", "jpeg");
  SynthFromPairsOptions o;
  o.pairs_file = kTum + "/pairs_offline.txt";
  o.out_dir = out;
  o.max_pairs = 1;
  const SynthReport report = SynthesizeFromPairs(o);
  ASSERT_EQ(report.written, 1);
  const TumDataset ds = LoadTumDataset(out);
  ASSERT_EQ(ds.pairs.size(), 1u);
  // Input path kept (.jpg); the camera image of the real dataset is replaced.
  EXPECT_EQ(ds.pairs[0].image_path, OfflinePair().image_path);
  // With photometric change, blur, noise and JPEG the colour moves, but far
  // less than under a wrong pose.
  const ColourCheck good = CheckColours(ds, ds.pairs[0], ds.pairs[0], 45.0);
  TumPair moved = ds.pairs[0];
  moved.cam_from_world.translation += Eigen::Vector3d(0.5, 0, 0);
  const ColourCheck bad = CheckColours(ds, ds.pairs[0], moved, 45.0);
  EXPECT_GE(good.checked, 40);
  EXPECT_GT(good.Fraction(), bad.Fraction() + 0.15);
}

// A small input dataset: one facade texture, texture_coords.json, and the
// given pairs lines.
std::string MakeInput(const std::string& name, const std::vector<TumPair>& pairs,
                      bool with_coords = true, bool with_texture = true) {
  const std::string dir = FreshTempDir("synth", name);
  const std::string facade = pairs.at(0).facade_path;
  if (with_texture) {
    WriteFileAtomic(JoinPath(dir, facade), ReadFile(JoinPath(kTum, facade)));
  }
  if (with_coords) {
    WriteFileAtomic(JoinPath(dir, "texture_coords.json"),
                    ReadFile(JoinPath(kTum, "texture_coords.json")));
  }
  WriteFileAtomic(JoinPath(dir, "pairs.txt"), FormatTumPairs(pairs));
  return JoinPath(dir, "pairs.txt");
}

TEST(SynthFromPairs, SkipsFacadesBehindOrTooSmall) {
  const TumPair good = OfflinePair();
  TumPair behind = good;  // turned around: x_cam -> diag(-1, 1, -1) x_cam
  const Eigen::Matrix3d flip = Eigen::Vector3d(-1, 1, -1).asDiagonal();
  behind.cam_from_world.rotation = flip * good.cam_from_world.rotation;
  behind.cam_from_world.translation = flip * good.cam_from_world.translation;
  behind.image_path = "car/behind.jpg";
  TumPair far = good;  // 3 km back along the optical axis
  far.cam_from_world.translation += Eigen::Vector3d(0, 0, 3000);
  far.image_path = "car/far.jpg";
  const std::string pairs = MakeInput("skip", {behind, far, good});
  SynthFromPairsOptions o;
  o.pairs_file = pairs;
  o.out_dir = FreshTempDir("synth", "skip_out");
  const SynthReport report = SynthesizeFromPairs(o);
  EXPECT_EQ(report.written, 1);
  EXPECT_EQ(report.skipped_other, 1);
  EXPECT_EQ(report.skipped_coverage, 1);
  ASSERT_EQ(report.messages.size(), 2u);
  EXPECT_NE(report.messages[0].find("behind"), std::string::npos) << report.messages[0];
  EXPECT_NE(report.messages[0].find("pairs.txt:1"), std::string::npos) << report.messages[0];
  EXPECT_NE(report.messages[1].find("covers too little"), std::string::npos);
  const TumDataset ds = LoadTumDataset(o.out_dir);
  ASSERT_EQ(ds.pairs.size(), 1u);
  EXPECT_EQ(ds.pairs[0].image_path, good.image_path);
  EXPECT_FALSE(FileExists(JoinPath(o.out_dir, "car/behind.jpg")));
  EXPECT_EQ(ds.faces.size(), 1u);
}

TEST(SynthFromPairs, SameSeedSameBytesOtherSeedDiffers) {
  SynthFromPairsOptions o;
  o.pairs_file = kTum + "/pairs_offline.txt";
  o.max_pairs = 2;
  o.seed = 5;
  o.out_dir = FreshTempDir("synth", "seed_a");
  SynthesizeFromPairs(o);
  const auto a = ReadTree(o.out_dir);
  o.out_dir = FreshTempDir("synth", "seed_b");
  SynthesizeFromPairs(o);
  const auto b = ReadTree(o.out_dir);
  o.seed = 6;
  o.out_dir = FreshTempDir("synth", "seed_c");
  SynthesizeFromPairs(o);
  const auto c = ReadTree(o.out_dir);
  EXPECT_EQ(a.size(), 5u);  // 2 camera images, 1 texture, pairs.txt, texture_coords.json
  EXPECT_TRUE(a == b);
  ASSERT_EQ(a.size(), c.size());
  int differing = 0;
  for (const auto& [path, bytes] : a) {
    if (c.at(path) != bytes) ++differing;
  }
  EXPECT_EQ(differing, 2);  // only the camera images
}

TEST(SynthFromPairs, ScalesLargeCamerasByPowersOfTwo) {
  // The UAV camera (5280x3956) is rendered at half size with K scaled.
  TumPair uav = OfflinePair();
  uav.K << 3717.199209, 0, 2649.878510, 0, 3717.199209, 1951.823293, 0, 0, 1;
  uav.image_path = "uav/x.JPG";
  const std::string pairs = MakeInput("uav", {uav});
  SynthFromPairsOptions o;
  o.pairs_file = pairs;
  o.out_dir = FreshTempDir("synth", "uav_out");
  o.min_coverage = 0;
  ASSERT_EQ(SynthesizeFromPairs(o).written, 1);
  const TumDataset ds = LoadTumDataset(o.out_dir);
  const cv::Mat img = LoadImageRGB(ds.CameraImagePath(ds.pairs[0]));
  EXPECT_EQ(img.cols, 2640);
  EXPECT_EQ(img.rows, 1978);
  EXPECT_DOUBLE_EQ(ds.pairs[0].K(0, 0), 3717.199209 / 2);
  EXPECT_DOUBLE_EQ(ds.pairs[0].K(0, 2), (2649.878510 + 0.5) / 2 - 0.5);
}

TEST(SynthFromPairs, BadInputNamesTheFile) {
  SynthFromPairsOptions o;
  o.out_dir = FreshTempDir("synth", "bad_out");
  o.pairs_file = "/nonexistent/citymatch/pairs.txt";
  try {
    SynthesizeFromPairs(o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/citymatch/pairs.txt"), std::string::npos);
  }
  const TumPair good = OfflinePair();
  o.pairs_file = MakeInput("bad_coords", {good}, /*with_coords=*/false);
  try {
    SynthesizeFromPairs(o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(DirName(o.pairs_file) + "/texture_coords.json"),
              std::string::npos)
        << e.what();
  }
  o.pairs_file = MakeInput("bad_texture", {good}, true, /*with_texture=*/false);
  try {
    SynthesizeFromPairs(o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(good.facade_path), std::string::npos) << e.what();
  }
  EXPECT_FALSE(FileExists(JoinPath(o.out_dir, "pairs.txt")));
}

TEST(SynthProcedural, StreetSceneLoadsAndEveryPairSeesItsFacade) {
  SynthProceduralOptions o;
  o.out_dir = FreshTempDir("synth", "procedural");
  o.seed = 3;
  o.photometric = false;
  const SynthReport report = SynthesizeProcedural(o);
  EXPECT_GE(report.written, 8);
  EXPECT_LE(report.written, o.max_pairs);
  const TumDataset ds = LoadTumDataset(o.out_dir);
  ASSERT_EQ(static_cast<int>(ds.pairs.size()), report.written);
  for (const TumPair& pair : ds.pairs) {
    SCOPED_TRACE(pair.image_path + " " + pair.facade_path);
    const TexturedFace& face = ds.FaceFor(pair);
    ASSERT_EQ(face.xyz.size(), 5u);
    for (const Eigen::Vector3d& x : face.xyz) {
      EXPECT_GT(x.norm(), 1e5);
      EXPECT_GT((pair.cam_from_world * x).z(), 0.1);  // whole ring in front
    }
    const cv::Mat cam = LoadImageRGB(ds.CameraImagePath(pair));
    EXPECT_EQ(cam.cols, o.image_width);
    EXPECT_EQ(cam.rows, o.image_height);
    EXPECT_GE(ProjectedCoverage(ds, pair, cam.cols, cam.rows), 0.02);
    const ColourCheck good = CheckColours(ds, pair, pair, 24.0);  // JPEG on both images
    EXPECT_GE(good.checked, 30);
    EXPECT_GE(good.Fraction(), 0.95);
  }
}

TEST(SynthProcedural, Deterministic) {
  SynthProceduralOptions o;
  o.num_cameras = 3;
  o.num_buildings = 2;
  o.out_dir = FreshTempDir("synth", "proc_a");
  SynthesizeProcedural(o);
  const auto a = ReadTree(o.out_dir);
  o.out_dir = FreshTempDir("synth", "proc_b");
  SynthesizeProcedural(o);
  EXPECT_TRUE(a == ReadTree(o.out_dir));
  o.seed = 1;
  o.out_dir = FreshTempDir("synth", "proc_c");
  SynthesizeProcedural(o);
  EXPECT_FALSE(a == ReadTree(o.out_dir));
}

}  // namespace
}  // namespace citymatch

namespace citymatch {
namespace {

TEST(SynthNearestRotation, ProjectsToSo3AndKeepsTheCentre) {
  // A seed line's R (6 decimals) and t: R is a rotation only to ~1e-6.
  Eigen::Matrix3d r;
  r << -0.435871, -0.898433, 0.053233, -0.182398, 0.03026, -0.982759, 0.881333, -0.438066,
      -0.177062;
  const Eigen::Vector3d t(5095102.751199759, -34933.12752251777, 1728641.8615355024);
  const Rigid3d in(r, t);
  const Rigid3d out = NearestRotationKeepingCenter(in);
  EXPECT_LT(RotationDefect(out.rotation), 1e-14);
  EXPECT_GT(RotationDefect(r), 1e-7);
  const Eigen::Vector3d c_in = -(r.inverse() * t);
  EXPECT_LT((out.Center() - c_in).norm(), 1e-6);
  EXPECT_LT((out.rotation - r).cwiseAbs().maxCoeff(), 1e-5);
}

}  // namespace
}  // namespace citymatch
