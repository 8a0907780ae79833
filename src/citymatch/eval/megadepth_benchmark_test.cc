#include "citymatch/eval/megadepth_benchmark.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <random>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/core/timer.h"
#include "citymatch/datasets/calibrated_pairs.h"
#include "citymatch/estimation/relative_pose.h"
#include "citymatch/eval/eval_test_util.h"
#include "citymatch/eval/metrics.h"
#include "citymatch/eval/record_util.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/rng_stream.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kTempleRoot = std::string(CITYMATCH_SHARED_DIR) + "/data/temple_md1500";
// Written by scripts/fixtures/megadepth_reference.py from glue-factory's
// evaluation functions run on the matches this binary dumps.
// (CMake compiles with absolute source paths, so __FILE__ locates it.)
const std::string kReferenceFixture = JoinPath(DirName(__FILE__), "testdata/temple_reference.json");

constexpr double kInf = std::numeric_limits<double>::infinity();

double Num(const json& j) { return j.is_null() ? kInf : j.get<double>(); }

std::string TempPath(const std::string& name) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return (fs::temp_directory_path() / ("citymatch_" + std::string(info->name()) + "_" +
                                       std::to_string(::getpid()) + "_" + name))
      .string();
}

TEST(MegaDepthEpipolar, ClosedFormForAPureSidewaysTranslation) {
  // t = (1,0,0), R = I: E x0 = (0, -1, y0) and E^T x1 = (0, 1, -y1), both with
  // unit line normals, and x1^T E x0 = y0 - y1, so d = |y0 - y1|.
  const Rigid3d pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 0, 0));
  const Eigen::Matrix3d E = EssentialFromPose(pose);
  EXPECT_NEAR(SymmetricEpipolarDistance({0.7, 0.3}, {-0.2, 0.1}, E), 0.2, 1e-15);
  EXPECT_NEAR(SymmetricEpipolarDistance({0.7, 0.3}, {5.0, 0.3}, E), 0.0, 1e-15);
}

TEST(MegaDepthEpipolar, IsTheMeanOfBothPointToEpipolarLineDistances) {
  const Rigid3d pose(RotationFromAngleAxis(Eigen::Vector3d(0.1, 0.2, -0.05)),
                     Eigen::Vector3d(0.3, -0.5, 0.8));
  const Eigen::Matrix3d E = EssentialFromPose(pose);
  const Eigen::Vector2d x0(0.12, -0.3), x1(0.05, 0.21);
  const Eigen::Vector3d l1 = E * x0.homogeneous();              // line in image 1
  const Eigen::Vector3d l0 = E.transpose() * x1.homogeneous();  // line in image 0
  const double d1 = std::abs(l1.dot(x1.homogeneous())) / l1.head<2>().norm();
  const double d0 = std::abs(l0.dot(x0.homogeneous())) / l0.head<2>().norm();
  EXPECT_NEAR(SymmetricEpipolarDistance(x0, x1, E), (d0 + d1) / 2, 1e-14);
  // A GT correspondence has zero error.
  const Eigen::Vector3d X(0.2, -0.1, 3.0);
  EXPECT_NEAR(SymmetricEpipolarDistance(X.hnormalized(), (pose * X).hnormalized(), E), 0.0, 1e-14);
}

TEST(MegaDepthPoseError, TranslationErrorIsFolded) {
  const Eigen::Vector3d t(0.3, -0.2, 1.0);
  EXPECT_NEAR(TranslationAngleErrorFolded(t, t), 0.0, 1e-6);
  EXPECT_NEAR(TranslationAngleErrorFolded(-t, t), 0.0, 1e-6);
  EXPECT_NEAR(TranslationAngleErrorFolded(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0)), 90.0,
              1e-9);
  const double a = 170.0 * M_PI / 180.0;
  EXPECT_NEAR(TranslationAngleErrorFolded(Eigen::Vector3d(std::cos(a), std::sin(a), 0),
                                          Eigen::Vector3d(1, 0, 0)),
              10.0, 1e-9);
  EXPECT_NEAR(TranslationAngleErrorFolded(Eigen::Vector3d::Zero(), t), 90.0, 1e-9);
}

TEST(MegaDepthPoseError, ScalesIntrinsicsPerAxis) {
  Eigen::Matrix3d K;
  K << 100, 0, 50, 0, 110, 40, 0, 0, 1;
  const Eigen::Matrix3d S = ScaleIntrinsics(K, 2.5, 2.0);
  EXPECT_DOUBLE_EQ(S(0, 0), 250);
  EXPECT_DOUBLE_EQ(S(0, 2), 125);
  EXPECT_DOUBLE_EQ(S(1, 1), 220);
  EXPECT_DOUBLE_EQ(S(1, 2), 80);
  EXPECT_DOUBLE_EQ(S(2, 2), 1);
}

// Exact correspondences in original resolution; the method "resized" both
// images by `scale` (2.5 takes the temple images to 1600 px). `shift` is
// added to every keypoint.
PairMatches SyntheticPair(int n, Eigen::Matrix3d* K0, Eigen::Matrix3d* K1, Rigid3d* pose,
                          double scale = 2.5, double shift = 0.0) {
  *K0 << 1520.4, 0, 302.32, 0, 1525.9, 246.87, 0, 0, 1;
  *K1 = *K0;
  *pose = Rigid3d(RotationFromAngleAxis(Eigen::Vector3d(0.4, 0.05, -0.02)),
                  Eigen::Vector3d(0.005, -0.22, 0.04));
  PairMatches pm;
  pm.scale0_x = pm.scale0_y = pm.scale1_x = pm.scale1_y = scale;
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d X(u(rng), u(rng), 0.6 + u(rng));
    pm.keypoints0.push_back((*K0 * X).hnormalized() + Eigen::Vector2d(shift, shift));
    pm.keypoints1.push_back((*K1 * (*pose * X)).hnormalized() + Eigen::Vector2d(shift, shift));
    pm.matches.push_back({i, i, 1.0f});
  }
  pm.keypoints0.push_back({1, 1});  // an unmatched keypoint
  return pm;
}

TEST(EvaluateMegaDepthPair, ExactMatchesGiveZeroErrorsAtEveryThreshold) {
  Eigen::Matrix3d K0, K1;
  Rigid3d pose;
  const PairMatches pm = SyntheticPair(80, &K0, &K1, &pose, /*scale=*/1.0);
  const json rec = EvaluateMegaDepthPair(pm, K0, K1, pose, RelativePoseSweepThresholds(),
                                         RobustEstimator::kRansac);
  EXPECT_EQ(rec["num_matches"], 80);
  EXPECT_DOUBLE_EQ(rec["num_keypoints"].get<double>(), 80.5);
  EXPECT_DOUBLE_EQ(rec["epi_prec@1e-4"].get<double>(), 1.0);
  ASSERT_EQ(rec["poses"].size(), 6u);
  for (const char* th : {"0.5", "1", "1.5", "2", "2.5", "3"}) {
    const json& p = rec["poses"][th];
    ASSERT_TRUE(p["success"].get<bool>()) << th;
    EXPECT_LT(p["rel_pose_error"].get<double>(), 1e-3) << th;
    EXPECT_EQ(p["ransac_inl"], 80) << th;
    EXPECT_DOUBLE_EQ(p["ransac_inl%"].get<double>(), 1.0);
  }
}

TEST(EvaluateMegaDepthPair, ScalesKWithoutTheHalfPixelShiftAsTheReference) {
  // Keypoints go to the resized frame with the pixel-centre convention,
  // p' = (p + 0.5) s - 0.5, but the reference scales K as K' = diag(s, s, 1) K,
  // which maps p to s p. The two differ by 0.5 (s - 1) px (0.75 px at s = 2.5).
  // Keypoints pre-shifted by -0.5 (s - 1) / s = -0.3 px therefore land on
  // s p exactly and the pose is exact; unshifted ones carry the reference's
  // small systematic offset.
  Eigen::Matrix3d K0, K1;
  Rigid3d pose;
  const PairMatches shifted = SyntheticPair(80, &K0, &K1, &pose, 2.5, -0.3);
  const json a = EvaluateMegaDepthPair(shifted, K0, K1, pose, {1.0}, RobustEstimator::kRansac);
  EXPECT_LT(a["poses"]["1"]["rel_pose_error"].get<double>(), 1e-3);
  const PairMatches plain = SyntheticPair(80, &K0, &K1, &pose, 2.5, 0.0);
  const json b = EvaluateMegaDepthPair(plain, K0, K1, pose, {1.0}, RobustEstimator::kRansac);
  EXPECT_GT(b["poses"]["1"]["rel_pose_error"].get<double>(), 1e-3);
  EXPECT_LT(b["poses"]["1"]["rel_pose_error"].get<double>(), 0.1);
}

TEST(EvaluateMegaDepthPair, KeypointsAreEvaluatedInTheResizedFrame) {
  // With K NOT scaled, the resized keypoints would be off by a factor 2.5
  // and the epipolar error huge; scaling both reproduces the reference.
  Eigen::Matrix3d K0, K1;
  Rigid3d pose;
  PairMatches pm = SyntheticPair(30, &K0, &K1, &pose);
  pm.scale1_x = 2.0;  // anisotropic: x of image 1 scaled differently
  const json rec = EvaluateMegaDepthPair(pm, K0, K1, pose, {1.0}, RobustEstimator::kRansac);
  EXPECT_DOUBLE_EQ(rec["epi_prec@1e-4"].get<double>(), 1.0);
}

TEST(EvaluateMegaDepthPair, NoMatchesIsAFailureNotACrash) {
  Eigen::Matrix3d K0, K1;
  Rigid3d pose;
  PairMatches pm = SyntheticPair(3, &K0, &K1, &pose);
  for (const std::vector<Match>& matches : {std::vector<Match>{}, pm.matches}) {
    pm.matches = matches;
    const json rec = EvaluateMegaDepthPair(pm, K0, K1, pose, {0.5, 1.0}, RobustEstimator::kMagsac);
    EXPECT_DOUBLE_EQ(rec["epi_prec@1e-4"].get<double>(), matches.empty() ? 0.0 : 1.0);
    const json& p = rec["poses"]["0.5"];
    EXPECT_FALSE(p["success"].get<bool>());
    EXPECT_TRUE(p["rel_pose_error"].is_null());
    EXPECT_EQ(p["ransac_inl"], 0);
  }
}

json HandRecord(double epi, double kp, double matches, const std::vector<json>& errors) {
  json r;
  r["epi_prec@1e-4"] = epi;
  r["epi_prec@5e-4"] = epi;
  r["epi_prec@1e-3"] = 1.0;
  r["num_keypoints"] = kp;
  r["num_matches"] = matches;
  json poses;
  const char* keys[] = {"0.5", "1"};
  for (size_t i = 0; i < errors.size(); ++i) {
    json p;
    p["rel_pose_error"] = errors[i];
    p["ransac_inl"] = errors[i].is_null() ? 0 : 10 * (i + 1);
    p["ransac_inl%"] = errors[i].is_null() ? 0.0 : 0.1 * (i + 1);
    poses[keys[i]] = p;
  }
  r["poses"] = poses;
  return r;
}

TEST(SummarizeMegaDepth, ReferenceAggregationOnHandMadeRecords) {
  // Threshold 0.5: errors {1, 4, inf}; threshold 1: {2, 30, 3}.
  const std::vector<json> records = {HandRecord(0.5, 100, 10, {1.0, 2.0}),
                                     HandRecord(0.25, 200, 20, {4.0, 30.0}),
                                     HandRecord(0.0, 300, 60, {nullptr, 3.0})};
  const json s = SummarizeMegaDepth(records, {0.5, 1.0});
  for (const std::string& key : MegaDepthSummaryKeys()) {
    if (key == "method" || key == "estimator" || key == "ransac_th" || key == "time_per_pair_s") {
      continue;  // the runner sets the time
    }
    EXPECT_TRUE(s.contains(key)) << key;
  }
  EXPECT_EQ(s["num_pairs"], 3);
  EXPECT_DOUBLE_EQ(s["mepi_prec@1e-4"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(s["mnum_keypoints"].get<double>(), 200.0);
  EXPECT_DOUBLE_EQ(s["mnum_matches"].get<double>(), 30.0);
  // th 0.5: AUC@5 = [(1)(1/3)/2 + (3)(1/3+2/3)/2 + (1)(2/3)] / 5 = (1/6 + 3/2 + 2/3) / 5.
  const double auc5_05 = (1.0 / 6 + 1.5 + 2.0 / 3) / 5;
  // th 1: errors 2, 3 below 5: [(2)(1/3)/2 + (1)(1/3+2/3)/2 + (2)(2/3)] / 5.
  const double auc5_1 = (1.0 / 3 + 0.5 + 4.0 / 3) / 5;
  const std::vector<double> a05 = ErrorAuc({1, 4, kInf}, {5, 10, 20});
  const std::vector<double> a1 = ErrorAuc({2, 30, 3}, {5, 10, 20});
  EXPECT_NEAR(a05[0], auc5_05, 1e-12);
  EXPECT_NEAR(a1[0], auc5_1, 1e-12);
  const double maa05 = (a05[0] + a05[1] + a05[2]) / 3, maa1 = (a1[0] + a1[1] + a1[2]) / 3;
  const bool first = maa05 >= maa1;
  EXPECT_DOUBLE_EQ(s["best_ransac_th"].get<double>(), first ? 0.5 : 1.0);
  const std::vector<double>& best = first ? a05 : a1;
  EXPECT_DOUBLE_EQ(s["rel_pose_error@5deg"].get<double>(), best[0]);
  EXPECT_DOUBLE_EQ(s["rel_pose_error@10deg"].get<double>(), best[1]);
  EXPECT_DOUBLE_EQ(s["rel_pose_error@20deg"].get<double>(), best[2]);
  EXPECT_DOUBLE_EQ(s["rel_pose_error_mAA"].get<double>(), first ? maa05 : maa1);
  // Medians, as glue-factory's eval_poses.
  EXPECT_DOUBLE_EQ(s["mransac_inl"].get<double>(), first ? 10.0 : 20.0);
  EXPECT_DOUBLE_EQ(s["mrel_pose_error"].get<double>(), first ? 4.0 : 3.0);
  EXPECT_NEAR(s["sweep_rel_pose_error_mAA"]["0.5"].get<double>(), maa05, 1e-15);
  EXPECT_NEAR(s["sweep_rel_pose_error_mAA"]["1"].get<double>(), maa1, 1e-15);
}

TEST(SummarizeMegaDepth, TiesGoToTheFirstThresholdAfterRounding) {
  // The mAAs differ only below the 4th decimal: the reference rounds the
  // AUCs first, so both tie and the first threshold wins.
  std::vector<json> records;
  for (int i = 0; i < 4; ++i) records.push_back(HandRecord(0, 0, 0, {10.0 + 1e-6, 10.0}));
  const json s = SummarizeMegaDepth(records, {0.5, 1.0});
  EXPECT_DOUBLE_EQ(s["best_ransac_th"].get<double>(), 0.5);
}

TEST(FormatMegaDepthTable, OneRowPerSummary) {
  json s = SummarizeMegaDepth({HandRecord(0.5, 100, 10, {1.0})}, {0.5});
  s["method"] = "sift+flann";
  s["estimator"] = "opencv";
  const std::string table = FormatMegaDepthTable({s, s});
  EXPECT_NE(table.find("AUC@5"), std::string::npos);
  EXPECT_NE(table.find("sift+flann"), std::string::npos);
  int lines = 0;
  for (char c : table) lines += c == '\n';
  EXPECT_EQ(lines, 4);
}

MegaDepthEvalOptions WithResize(int resize) {
  MegaDepthEvalOptions o;
  o.method = "sift+flann";
  o.resize = resize;
  return o;
}

// The sift+flann correspondences of all temple pairs at the benchmark's
// settings, computed once per test binary.
const std::vector<PairMatches>& TempleMatches() {
  static const std::vector<PairMatches> kMatches = [] {
    const CalibratedPairsDataset d = LoadCalibratedPairs(kTempleRoot);
    const std::unique_ptr<Method> method =
        CreateMethod("sift+flann", EvalMethodOptions(WithResize(1600), Benchmark::kMegadepth1500));
    FeatureCache cache("", "test");
    std::vector<PairMatches> out;
    // FLANN's random state runs on from pair to pair, as in an eval (and
    // in the seed pipeline's process).
    uint64_t state = kCvRngDefaultState;
    for (const CalibratedPair& p : d.pairs) {
      out.push_back(MatchImagePair(*method, cache, d.ImagePath(p.name0), d.ImagePath(p.name1),
                                   nullptr, &state));
      state = AdvanceCvRng(
          state, method->RngDraws(out.back().keypoints0.size(), out.back().keypoints1.size()));
    }
    return out;
  }();
  return kMatches;
}

// Dumps the temple matches for scripts/fixtures/megadepth_reference.py to
// $CITYMATCH_MEGADEPTH_DUMP (or a temporary file) and checks the dump reads
// back with the pairs and match counts the committed reference saw:
// CITYMATCH_MEGADEPTH_DUMP=temple_matches.json ./citymatch_tests
//   --gtest_filter=MegaDepthParity.DumpTempleMatches
TEST(MegaDepthParity, DumpTempleMatches) {
  const char* env = std::getenv("CITYMATCH_MEGADEPTH_DUMP");
  const std::string path_str =
      env ? std::string(env)
          : (std::filesystem::temp_directory_path() / "citymatch_temple_dump.json").string();
  const char* path = path_str.c_str();
  const CalibratedPairsDataset d = LoadCalibratedPairs(kTempleRoot);
  const std::vector<PairMatches>& all = TempleMatches();
  json out;
  out["method"] = "sift+flann";
  out["resize"] = 1600;
  out["pairs_file"] = d.pairs_file;
  json pairs = json::array();
  for (size_t i = 0; i < all.size(); ++i) {
    const PairMatches& pm = all[i];
    json p;
    p["line"] = d.pairs[i].line;
    p["name0"] = d.pairs[i].name0;
    p["name1"] = d.pairs[i].name1;
    p["scale0"] = {pm.scale0_x, pm.scale0_y};
    p["scale1"] = {pm.scale1_x, pm.scale1_y};
    // Keypoints in the resized images, as the reference's predictions.
    json k0 = json::array(), k1 = json::array(), m = json::array();
    for (const Eigen::Vector2d& k : pm.keypoints0) {
      const Eigen::Vector2d r = ToResizedResolution(k, pm.scale0_x, pm.scale0_y);
      k0.push_back({r.x(), r.y()});
    }
    for (const Eigen::Vector2d& k : pm.keypoints1) {
      const Eigen::Vector2d r = ToResizedResolution(k, pm.scale1_x, pm.scale1_y);
      k1.push_back({r.x(), r.y()});
    }
    for (const Match& mm : pm.matches) m.push_back({mm.i0, mm.i1});
    p["keypoints0"] = k0;
    p["keypoints1"] = k1;
    p["matches"] = m;
    pairs.push_back(p);
  }
  out["pairs"] = pairs;
  WriteFileAtomic(path, out.dump() + "\n");
  const json back = json::parse(ReadFile(path));
  const json ref = json::parse(ReadFile(kReferenceFixture));
  ASSERT_EQ(back["pairs"].size(), ref["pairs"].size());
  for (size_t i = 0; i < back["pairs"].size(); ++i) {
    EXPECT_EQ(back["pairs"][i]["matches"].size(), ref["pairs"][i]["num_matches"].get<size_t>())
        << i;
  }
}

TEST(MegaDepthParity, TempleSummaryMatchesGlueFactory) {
  const json ref = json::parse(ReadFile(kReferenceFixture));
  const CalibratedPairsDataset d = LoadCalibratedPairs(kTempleRoot);
  const std::vector<PairMatches>& all = TempleMatches();
  const std::vector<double> thresholds = ref["thresholds"].get<std::vector<double>>();
  ASSERT_EQ(ref["pairs"].size(), all.size());
  std::vector<json> records;
  int identical_matches = 0, same_inliers = 0, compared = 0;
  double max_pose_diff = 0.0;
  Timer timer;
  for (size_t i = 0; i < all.size(); ++i) {
    const CalibratedPair& p = d.pairs[i];
    records.push_back(EvaluateMegaDepthPair(all[i], p.K0, p.K1, p.cam1_from_cam0, thresholds,
                                            RobustEstimator::kRansac));
    const json& rp = ref["pairs"][i];
    const json& rec = records.back();
    ASSERT_EQ(rp["name0"], p.name0);
    if (rp["num_matches"] != rec["num_matches"]) continue;  // matcher drift, not evaluation
    ++identical_matches;
    for (const char* k : {"epi_prec@1e-4", "epi_prec@5e-4", "epi_prec@1e-3"}) {
      // The reference's fractions are float32.
      EXPECT_NEAR(rec[k].get<double>(), rp[k].get<double>(), 1e-6) << "pair " << i << " " << k;
    }
    for (double th : thresholds) {
      const std::string key = FormatThreshold(th);
      const json& ours = rec["poses"][key];
      const json& theirs = rp["poses"][key];
      ++compared;
      const double a = Num(ours["rel_pose_error"]), b = Num(theirs["rel_pose_error"]);
      if (ours["ransac_inl"] == theirs["ransac_inl"]) {
        ++same_inliers;
      } else {
        std::cout << "[parity] line " << p.line << " th " << key << ": inliers "
                  << ours["ransac_inl"] << " vs " << theirs["ransac_inl"] << ", error " << a
                  << " vs " << b << " (" << rec["num_matches"] << " matches)\n";
      }
      if (std::isfinite(a) && std::isfinite(b) && std::abs(a - b) > 1e-3) {
        std::cout << "[parity] line " << p.line << " th " << key << ": error " << a << " vs " << b
                  << ", inliers " << ours["ransac_inl"] << " (" << rec["num_matches"]
                  << " matches)\n";
      }
      // Only errors inside the AUC range must agree: on pairs with 5-10
      // outlier matches the float32 points of the reference and our doubles
      // can pick different degenerate candidates (errors > 40 deg both).
      if (std::isfinite(a) && std::isfinite(b) && std::min(a, b) < 20.0) {
        max_pose_diff = std::max(max_pose_diff, std::abs(a - b));
      } else {
        EXPECT_EQ(std::isfinite(a), std::isfinite(b)) << "pair " << i << " th " << key;
      }
    }
  }
  const double seconds = timer.ElapsedSeconds();
  const json s = SummarizeMegaDepth(records, thresholds);
  const json& rs = ref["summary"];
  std::cout << "[parity] identical match sets " << identical_matches << "/" << all.size()
            << ", equal inlier counts " << same_inliers << "/" << compared
            << ", max |rel_pose_error diff| below 20 deg " << max_pose_diff << " deg, evaluation "
            << seconds << " s\n";
  for (const char* k :
       {"rel_pose_error@5deg", "rel_pose_error@10deg", "rel_pose_error@20deg", "rel_pose_error_mAA",
        "mepi_prec@1e-4", "mepi_prec@5e-4", "mepi_prec@1e-3", "mnum_keypoints", "mnum_matches",
        "mransac_inl", "mransac_inl%", "best_ransac_th"}) {
    std::cout << "[parity] " << k << ": ours " << s[k].get<double>() << " reference "
              << rs[k].get<double>() << "\n";
  }
  EXPECT_EQ(identical_matches, static_cast<int>(all.size()));
  // The reference's AUCs are rounded to 4 decimals: equal to that rounding.
  for (const char* k : {"rel_pose_error@5deg", "rel_pose_error@10deg", "rel_pose_error@20deg",
                        "rel_pose_error_mAA"}) {
    EXPECT_NEAR(s[k].get<double>(), rs[k].get<double>(), 5.1e-5) << k;
  }
  EXPECT_LT(max_pose_diff, 0.05);
  EXPECT_NEAR(s["mepi_prec@1e-3"].get<double>(), rs["mepi_prec@1e-3"].get<double>(), 1e-6);
}

// README section 4: on pair 1 the GT essential matrix explains the SIFT
// matches to a median symmetric epipolar error of about 0.21 px (original
// resolution); the inverse pose would give about 5 px.
TEST(MegaDepthParity, TemplePairOneGroundTruthExplainsSiftMatches) {
  const CalibratedPairsDataset d = LoadCalibratedPairs(kTempleRoot);
  const CalibratedPair& p = d.pairs[0];
  const std::unique_ptr<Method> method =
      CreateMethod("sift+flann", EvalMethodOptions(WithResize(0), Benchmark::kMegadepth1500));
  const PairMatches pm = method->MatchPair(LoadImageRGB(d.ImagePath(p.name0)),
                                           LoadImageRGB(d.ImagePath(p.name1)), nullptr);
  auto median_px = [&](const Rigid3d& pose) {
    const Eigen::Matrix3d F = p.K1.inverse().transpose() * EssentialFromPose(pose) * p.K0.inverse();
    std::vector<double> e;
    for (const Match& m : pm.matches) {
      const Eigen::Vector3d x0 = pm.keypoints0[m.i0].homogeneous();
      const Eigen::Vector3d x1 = pm.keypoints1[m.i1].homogeneous();
      const Eigen::Vector3d l1 = F * x0, l0 = F.transpose() * x1;
      e.push_back((std::abs(x1.dot(l1)) / l1.head<2>().norm() +
                   std::abs(x0.dot(l0)) / l0.head<2>().norm()) /
                  2);
    }
    return Median(e);
  };
  ASSERT_GT(pm.matches.size(), 100u);
  const double gt = median_px(p.cam1_from_cam0);
  const double inverse = median_px(p.cam1_from_cam0.Inverse());
  std::cout << "[pair 1] " << pm.matches.size() << " matches, median " << gt << " px (inverse pose "
            << inverse << " px)\n";
  EXPECT_LT(gt, 0.5);
  EXPECT_GT(inverse, 2.0);
}

TEST(RunMegaDepthEval, JobsDoNotChangeRecordsAndOutputsAreWritten) {
  MegaDepthEvalOptions o;
  o.data_dir = kTempleRoot;
  o.method = "sift+flann";
  o.resize = 640;  // original size: keeps the test quick
  o.max_pairs = 4;
  o.progress = false;
  o.jobs = 1;
  const EvalResult one = RunMegaDepthEval(o);
  o.jobs = 2;
  o.out_dir = TempPath("out");
  const EvalResult two = RunMegaDepthEval(o);
  ASSERT_EQ(one.pairs.size(), 4u);
  ASSERT_EQ(two.pairs.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(WithoutRunTimes(one.pairs[i]), WithoutRunTimes(two.pairs[i])) << "pair " << i;
  }
  EXPECT_EQ(one.summary["rel_pose_error@5deg"], two.summary["rel_pose_error@5deg"]);
  EXPECT_EQ(two.summary["method"], "sift+flann");
  EXPECT_EQ(two.summary["estimator"], "opencv");
  EXPECT_DOUBLE_EQ(two.summary["ransac_th"].get<double>(), -1.0);
  const json written = json::parse(ReadFile(JoinPath(o.out_dir, "summary.json")));
  EXPECT_EQ(written["num_pairs"], 4);
  EXPECT_EQ(SplitLines(ReadFile(JoinPath(o.out_dir, "pairs.jsonl"))).size(), 4u);
  // A rerun resumes from the stored records.
  const EvalResult again = RunMegaDepthEval(o);
  EXPECT_EQ(again.pairs[0], two.pairs[0]);
  std::error_code ec;
  fs::remove_all(o.out_dir, ec);
}

TEST(RunMegaDepthEval, BadOptionsAreErrors) {
  MegaDepthEvalOptions o;
  o.data_dir = kTempleRoot;
  o.method = "sift+flann";
  o.estimator = "poselib";
  EXPECT_THROW(RunMegaDepthEval(o), Error);
  o.estimator = "opencv";
  o.ransac_th = 0;
  EXPECT_THROW(RunMegaDepthEval(o), Error);
}

}  // namespace
}  // namespace citymatch
