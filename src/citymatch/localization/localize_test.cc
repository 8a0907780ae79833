#include "citymatch/localization/localize.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <set>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/geometry/pose_prior.h"
#include "citymatch/image/image.h"
#include "citymatch/nn/weights.h"

namespace citymatch {
namespace {

const std::string kTum = std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade";

void WriteCameraJson(const std::string& path, const Camera& c) {
  nlohmann::json j = {{"fx", c.K(0, 0)}, {"fy", c.K(1, 1)},  {"cx", c.K(0, 2)},
                      {"cy", c.K(1, 2)}, {"width", c.width}, {"height", c.height}};
  WriteFileAtomic(path, j.dump(2));
}

// One procedural street for the whole suite (rendering takes seconds).
class LocalizeProcedural : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SynthProceduralOptions o;
    o.out_dir = FreshTempDir("localize", "procedural");
    o.num_cameras = 10;
    o.max_pairs = 0;
    SynthesizeProcedural(o);
    dir_ = new std::string(o.out_dir);
    cameras_ = new std::vector<TumPair>();
    std::set<std::string> seen;
    for (const TumPair& p : ReadTumPairs(JoinPath(o.out_dir, "pairs.txt"))) {
      if (seen.insert(p.image_path).second) cameras_->push_back(p);
    }
    Camera cam;
    cam.K = cameras_->front().K;
    cam.width = o.image_width;
    cam.height = o.image_height;
    WriteCameraJson(JoinPath(o.out_dir, "camera.json"), cam);
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete cameras_;
  }
  static std::string* dir_;
  static std::vector<TumPair>* cameras_;

  struct Rate {
    int n = 0, ok = 0, localized = 0;
  };
  Rate RunAll(const std::string& method) {
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(0, 1);
    Rate rate;
    for (const TumPair& cam : *cameras_) {
      // A 20 m prior: the prior position is anywhere within 20 m
      // (horizontally) of the true centre.
      const double r = 20.0 * std::sqrt(u(rng)), a = 2 * M_PI * u(rng);
      const Eigen::Vector3d gt_center = cam.cam_from_world.Center();
      LocalizeOptions o;
      o.facades_dir = *dir_;
      o.image_path = JoinPath(*dir_, cam.image_path);
      o.camera_file = JoinPath(*dir_, "camera.json");
      o.has_prior = true;
      o.prior_position = gt_center + Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0);
      o.prior_radius_m = 20.0;
      o.method = method;
      o.ground_truth = &cam.cam_from_world;
      o.feature_cache_dir = JoinPath(*dir_, "cache");
      Timer t;
      const LocalizeResult res = Localize(o);
      ++rate.n;
      double ce = -1, re = -1;
      if (res.success) {
        ++rate.localized;
        ce = (res.center - gt_center).norm();
        re = RotationErrorDeg(res.cam_from_world.rotation, cam.cam_from_world.rotation);
        if (ce < 0.5 && re < 0.5) ++rate.ok;
        EXPECT_TRUE(res.covariance.allFinite());
        EXPECT_GT(res.covariance(3, 3), 0.0);
      }
      int used = 0;
      for (const FacadeLocalizeStats& f : res.facades) used += f.inliers > 0;
      std::printf(
          "%s %s: %s candidates %d corr %d inliers %d (%d facades) centre err %.3f m "
          "rot err %.3f deg std %.3f m rmse %.2f px %.2f s %s\n",
          method.c_str(), cam.image_path.c_str(), res.success ? "ok" : "FAIL", res.num_candidates,
          res.num_correspondences, res.num_inliers, used, ce, re, res.center_std_m.maxCoeff(),
          res.rmse_px, t.ElapsedSeconds(), res.reason.c_str());
    }
    std::printf("%s: %d / %d images within 0.5 m / 0.5 deg (%d localized)\n", method.c_str(),
                rate.ok, rate.n, rate.localized);
    return rate;
  }
};
std::string* LocalizeProcedural::dir_ = nullptr;
std::vector<TumPair>* LocalizeProcedural::cameras_ = nullptr;

TEST_F(LocalizeProcedural, OracleLocalizesEveryImage) {
  const Rate r = RunAll("oracle");
  ASSERT_GE(r.n, 5);
  EXPECT_EQ(r.ok, r.n);
}

TEST_F(LocalizeProcedural, SiftFlannWithTwentyMetrePrior) {
  const Rate r = RunAll("sift+flann");
  ASSERT_GE(r.n, 5);
  EXPECT_GE(r.ok, 0.8 * r.n);
}

TEST_F(LocalizeProcedural, WritesPoseJsonAndViz) {
  const TumPair& cam = cameras_->front();
  LocalizeOptions o;
  o.facades_dir = *dir_;
  o.image_path = JoinPath(*dir_, cam.image_path);
  o.camera_file = JoinPath(*dir_, "camera.json");
  o.out_file = JoinPath(*dir_, "pose.json");
  o.viz_file = JoinPath(*dir_, "viz.png");
  o.feature_cache_dir = JoinPath(*dir_, "cache");
  const LocalizeResult res = Localize(o);  // no prior: every facade is a candidate
  ASSERT_TRUE(res.success) << res.reason;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(o.out_file));
  EXPECT_TRUE(j["success"].get<bool>());
  EXPECT_EQ(j["covariance"].size(), 6u);
  EXPECT_EQ(j["cam_from_world"]["R"].size(), 9u);
  const Eigen::Vector3d c(j["center"][0], j["center"][1], j["center"][2]);
  EXPECT_LT((c - cam.cam_from_world.Center()).norm(), 0.5);
  EXPECT_GT(j["center"][0].get<double>(), 6e5);  // model CRS, not the centred frame
  EXPECT_TRUE(FileExists(o.viz_file));
}

// With an orientation prior the image is matched against renders: each
// camera of the street from a prior 3 m / 3 deg off.
TEST_F(LocalizeProcedural, RenderReferenceFromAThreeMetreThreeDegreePrior) {
  int ok = 0, n = 0;
  for (size_t i = 0; i < cameras_->size(); i += 2) {  // 5 of the 10 (time)
    const TumPair& cam = (*cameras_)[i];
    LocalizeOptions o;
    o.facades_dir = *dir_;
    o.image_path = JoinPath(*dir_, cam.image_path);
    o.camera_file = JoinPath(*dir_, "camera.json");
    const PosePerturbation prior = PerturbPose(cam.cam_from_world, 3.0, 3.0, 7, i);
    o.has_prior = true;
    o.prior_position = prior.cam_from_world.Center();
    o.prior_radius_m = 10;
    o.has_prior_orientation = true;
    o.prior_cam_from_world = prior.cam_from_world;
    if (i == 0) o.viz_file = JoinPath(*dir_, "render_viz.png");
    const LocalizeResult r = Localize(o);
    ++n;
    EXPECT_EQ(r.reference, "render");
    double ce = -1, re = -1;
    if (r.success) {
      ce = (r.center - cam.cam_from_world.Center()).norm();
      re = RotationErrorDeg(r.cam_from_world.rotation, cam.cam_from_world.rotation);
      ok += ce < 0.1 && re < 0.1;
      EXPECT_GE(r.render_rounds, 2);  // the first estimate moves the pose by metres
      EXPECT_LE(r.render_rounds, o.max_render_rounds);
    }
    std::printf("render %s: %s rounds %d inliers %d centre err %.4f m rot err %.4f deg %s\n",
                cam.image_path.c_str(), r.success ? "ok" : "FAIL", r.render_rounds, r.num_inliers,
                ce, re, r.reason.c_str());
  }
  EXPECT_GE(ok, 0.9 * n);
  const cv::Mat viz = LoadImageRGB(JoinPath(*dir_, "render_viz.png"));
  EXPECT_GT(viz.cols, viz.rows);  // 2 x 2 panels of a 4:3 image
}

// A camera turned by 90 degrees about its axis: a method that is not
// rotation invariant needs --rotations 4, which finds the turn.
// One facade without a texture mapping (no seed basis) is left out of the
// candidates with a warning; the image is still localized.
TEST_F(LocalizeProcedural, UnmappableFacadeIsSkipped) {
  const std::string dir = FreshTempDir("localize", "unmappable");
  std::filesystem::copy(*dir_, dir, std::filesystem::copy_options::recursive);
  const std::string coords_file = JoinPath(dir, "texture_coords.json");
  nlohmann::json coords = nlohmann::json::parse(ReadFile(coords_file));
  const TumPair& cam = cameras_->front();
  const std::string facade = BaseName(cam.facade_path);
  ASSERT_TRUE(coords.contains(facade));
  const auto xyz = SplitWhitespace(coords[facade]["xyz"].get<std::string>());
  ASSERT_GE(xyz.size(), 12u);
  std::string four;
  for (size_t i = 0; i < 12; ++i) four += (i ? " " : "") + xyz[i];
  coords[facade] = {{"st", "0 0 1 0 1 0.2 0.5 0.2"}, {"xyz", four}};
  WriteFileAtomic(coords_file, coords.dump(1));
  LocalizeOptions o;
  o.facades_dir = dir;
  o.image_path = JoinPath(dir, cam.image_path);
  o.camera_file = JoinPath(dir, "camera.json");
  o.method = "oracle";
  o.ground_truth = &cam.cam_from_world;
  testing::internal::CaptureStderr();
  const LocalizeResult res = Localize(o);
  const std::string log = testing::internal::GetCapturedStderr();
  EXPECT_NE(log.find("facade '" + facade + "' skipped (no texture mapping)"), std::string::npos)
      << log;
  EXPECT_EQ(res.num_candidates, static_cast<int>(coords.size()) - 1);
  EXPECT_TRUE(res.success) << res.reason;
}

TEST_F(LocalizeProcedural, RotationsFindATurnedCamera) {
  SetWeightsDir(std::string(CITYMATCH_SHARED_DIR) + "/weights");
  const TumPair& cam = (*cameras_)[1];
  const cv::Mat image = LoadImageRGB(JoinPath(*dir_, cam.image_path));
  cv::Mat turned;
  cv::rotate(image, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
  const std::string path = JoinPath(*dir_, "turned.png");
  WriteImageRGB(path, turned);
  // Counter-clockwise: x' = y, y' = w - 1 - x, so the camera axes become
  // x'_cam = y_cam, y'_cam = -x_cam.
  Camera c;
  c.K << cam.K(1, 1), 0, cam.K(1, 2), 0, cam.K(0, 0), image.cols - 1 - cam.K(0, 2), 0, 0, 1;
  c.width = turned.cols;
  c.height = turned.rows;
  Eigen::Matrix3d turn;
  turn << 0, 1, 0, -1, 0, 0, 0, 0, 1;
  const Rigid3d gt(turn * cam.cam_from_world.rotation, turn * cam.cam_from_world.translation);
  LocalizeOptions o;
  o.facades_dir = *dir_;
  o.image_path = path;
  o.camera = c;
  o.method = "xfeat+nn";
  o.rotations = 4;
  // A position prior keeps the candidates to the walls near the camera.
  o.has_prior = true;
  o.prior_position = gt.Center();
  o.prior_radius_m = 2;
  o.candidate_range_m = 12;
  const LocalizeResult r = Localize(o);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_EQ(r.rotation_deg, 90);  // turned back clockwise
  EXPECT_LT((r.center - gt.Center()).norm(), 0.5);
  EXPECT_LT(RotationErrorDeg(r.cam_from_world.rotation, gt.rotation), 0.5);
  o.rotations = 1;
  const LocalizeResult upright = Localize(o);
  EXPECT_LT(upright.num_inliers, r.num_inliers / 2) << upright.reason;
}

TEST_F(LocalizeProcedural, BlankImageFailsWithReasonAndNoPose) {
  const std::string img = JoinPath(*dir_, "blank.png");
  WriteImageRGB(img, cv::Mat(960, 1280, CV_8UC3, cv::Scalar(128, 128, 128)));
  LocalizeOptions o;
  o.facades_dir = *dir_;
  o.image_path = img;
  o.camera_file = JoinPath(*dir_, "camera.json");
  o.out_file = JoinPath(*dir_, "blank_pose.json");
  const LocalizeResult res = Localize(o);
  EXPECT_FALSE(res.success);
  EXPECT_NE(res.reason.find("too few"), std::string::npos) << res.reason;
  EXPECT_FALSE(FileExists(o.out_file));
  EXPECT_FALSE(res.ToJson().contains("cam_from_world"));
}

TEST_F(LocalizeProcedural, ImageSizeMismatchIsAnError) {
  LocalizeOptions o;
  o.facades_dir = *dir_;
  o.image_path = JoinPath(*dir_, cameras_->front().image_path);
  o.camera.K = cameras_->front().K;
  o.camera.width = 640;
  o.camera.height = 480;
  EXPECT_THROW(Localize(o), Error);
}

Camera SyntheticCamera() {
  Camera c;
  c.K << 1100, 0, 639.5, 0, 1100, 479.5, 0, 0, 1;
  c.width = 1280;
  c.height = 960;
  return c;
}

TEST(LocalizeFromCorrespondences, TooFewMatches) {
  PooledCorrespondences c;
  const Camera cam = SyntheticCamera();
  const Rigid3d pose =
      LookAt(Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(0, 10, 2), Eigen::Vector3d::UnitZ());
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d x(i - 2.0, 15, 1 + i % 2);
    c.points3d.push_back(x);
    c.points2d.push_back(cam.Project(pose * x));
    c.facade.push_back(0);
  }
  const LocalizeResult r = LocalizeFromCorrespondences(c, {"f"}, {}, {}, cam, LocalizeOptions());
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.reason.find("too few matches"), std::string::npos) << r.reason;
}

TEST(LocalizeFromCorrespondences, PointsOnOneLineAreRejected) {
  PooledCorrespondences c;
  const Camera cam = SyntheticCamera();
  const Eigen::Vector3d o(691000.0, 5336000.0, 515.0);
  const Rigid3d pose =
      LookAt(o + Eigen::Vector3d(0, 0, 2), o + Eigen::Vector3d(0, 10, 2), Eigen::Vector3d::UnitZ());
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0, 0.5);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d x = o + Eigen::Vector3d(-8 + 0.16 * i, 15, 1 + 0.05 * i);
    c.points3d.push_back(x);
    c.points2d.push_back(cam.Project(pose * x) + Eigen::Vector2d(noise(rng), noise(rng)));
    c.facade.push_back(0);
  }
  const LocalizeResult r = LocalizeFromCorrespondences(c, {"f"}, {}, {}, cam, LocalizeOptions());
  EXPECT_FALSE(r.success);
  EXPECT_FALSE(r.reason.empty());
  std::printf("collinear: %s\n", r.reason.c_str());
  EXPECT_TRUE(r.covariance.isZero());
}

TEST(LocalizeFromCorrespondences, GoodCorrespondencesOnTwoFacades) {
  PooledCorrespondences c;
  const Camera cam = SyntheticCamera();
  const Eigen::Vector3d o(691000.0, 5336000.0, 515.0);
  const Rigid3d pose =
      LookAt(o + Eigen::Vector3d(0, 0, 2), o + Eigen::Vector3d(5, 20, 4), Eigen::Vector3d::UnitZ());
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> noise(0, 1.0);
  while (c.points3d.size() < 200) {
    const int f = c.points3d.size() % 2;
    const Eigen::Vector3d x = f == 0 ? o + Eigen::Vector3d(-6 + 18 * u(rng), 25, 12 * u(rng))
                                     : o + Eigen::Vector3d(12, 8 + 17 * u(rng), 12 * u(rng));
    const Eigen::Vector3d xc = pose * x;
    const Eigen::Vector2d p = cam.Project(xc);
    if (xc.z() < 1 || p.x() < 0 || p.y() < 0 || p.x() > 1279 || p.y() > 959) continue;
    // 30% gross outliers.
    const bool outlier = u(rng) < 0.3;
    c.points2d.push_back(outlier ? Eigen::Vector2d(1279 * u(rng), 959 * u(rng))
                                 : p + Eigen::Vector2d(noise(rng), noise(rng)));
    c.points3d.push_back(x);
    c.facade.push_back(f);
  }
  const std::vector<Eigen::Vector3d> normals = {{0, -1, 0}, {-1, 0, 0}};
  const std::vector<Eigen::Vector3d> points = {o + Eigen::Vector3d(0, 25, 0),
                                               o + Eigen::Vector3d(12, 10, 0)};
  LocalizeOptions opt;
  LocalizeResult r = LocalizeFromCorrespondences(c, {"a", "b"}, normals, points, cam, opt);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_LT((r.center - pose.Center()).norm(), 0.3);
  EXPECT_GT(r.facades[0].inliers, 40);
  EXPECT_GT(r.facades[1].inliers, 40);
  EXPECT_NEAR(r.rmse_px, std::sqrt(2.0), 0.4);
  // Normals flipped: the same pose is now behind both walls.
  r = LocalizeFromCorrespondences(c, {"a", "b"}, {{0, 1, 0}, {1, 0, 0}}, points, cam, opt);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.reason.find("behind"), std::string::npos) << r.reason;
  // A prior far away.
  opt.has_prior = true;
  opt.prior_position = pose.Center() + Eigen::Vector3d(50, 0, 0);
  opt.prior_radius_m = 20;
  r = LocalizeFromCorrespondences(c, {"a", "b"}, normals, points, cam, opt);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.reason.find("prior"), std::string::npos) << r.reason;
}

// A real car image, from a GNSS/INS-like prior 2 m and 2 deg off its
// ground truth (the prior trajectory's perturbation, seed 1): the render at
// the prior is matched, and the pose is accepted with many inliers. The
// ground-truth poses are themselves uncertain by metres, so the pose is
// judged at metre level. (Matching the raw facade texture fails on this
// image: the facade is a grazing sliver of it.)
TEST(LocalizeTum, CarImageLocalizesFromARenderedPrior) {
  const std::string pairs_file = JoinPath(kTum, "pairs_offline.txt");
  if (!FileExists(pairs_file)) FAIL() << "shared test data missing: no " << pairs_file;
  const std::vector<TumPair> pairs = ReadTumPairs(pairs_file);
  const TumPair* p = nullptr;
  for (const TumPair& q : pairs) {
    if (q.image_path.find("296588_251_9") != std::string::npos) p = &q;
  }
  ASSERT_NE(p, nullptr) << "no 296588_251_9 in " << pairs_file;
  SetWeightsDir(std::string(CITYMATCH_SHARED_DIR) + "/weights");
  const std::string dir = FreshTempDir("localize", "tum");
  const PosePerturbation prior =
      PerturbPose(p->cam_from_world, 2.0, 2.0, 1, static_cast<uint64_t>(p->line));
  LocalizeOptions o;
  o.facades_dir = kTum;
  o.image_path = JoinPath(kTum, p->image_path);
  o.camera.K = p->K;
  o.camera.width = 2464;
  o.camera.height = 2056;
  o.has_prior = true;
  o.prior_position = prior.cam_from_world.Center();
  o.prior_radius_m = 6.0;
  o.has_prior_orientation = true;
  o.prior_cam_from_world = prior.cam_from_world;
  o.reference = "render";
  o.method = "xfeat+lighterglue";
  o.out_file = JoinPath(dir, "pose.json");
  Timer t;
  const LocalizeResult r = Localize(o);
  const double centre_err = (r.center - p->cam_from_world.Center()).norm();
  const double rot_err = RotationErrorDeg(r.cam_from_world.rotation, p->cam_from_world.rotation);
  std::printf("tum %s: %s; inliers %d, rounds %d, centre err %.2f m, rot err %.2f deg, %.1f s\n",
              p->image_path.c_str(), r.success ? "localized" : ("failed: " + r.reason).c_str(),
              r.num_inliers, r.render_rounds, centre_err, rot_err, t.ElapsedSeconds());
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_EQ(r.reference, "render");
  EXPECT_GE(r.num_inliers, 30);
  EXPECT_LT(centre_err, 4.0);
  EXPECT_LT(rot_err, 2.0);
  EXPECT_TRUE(r.covariance.allFinite());
  EXPECT_TRUE(FileExists(o.out_file));
}

}  // namespace
}  // namespace citymatch
