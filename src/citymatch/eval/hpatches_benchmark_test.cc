#include "citymatch/eval/hpatches_benchmark.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/LU>
#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/datasets/hpatches.h"
#include "citymatch/estimation/homography.h"
#include "citymatch/eval/eval_test_util.h"
#include "citymatch/image/image.h"
#include "citymatch/matching/rng_stream.h"

namespace citymatch {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

const std::string kHPatchesRoot = std::string(CITYMATCH_SHARED_DIR) + "/data/hpatches";
const std::string kReferenceFixture =
    JoinPath(DirName(__FILE__), "testdata/hpatches_graffiti_reference.json");

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = (fs::temp_directory_path() / ("citymatch_" + std::string(info->test_suite_name()) +
                                          "_" + info->name() + "_" + std::to_string(::getpid())))
                .string();
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

double Num(const json& j) {
  return j.is_null() ? std::numeric_limits<double>::infinity() : j.get<double>();
}

TEST(HPatchesBenchmark, ResizeHomographyIsS1HS0inv) {
  Eigen::Matrix3d h;
  h << 1.1, 0.1, 20, -0.05, 0.9, 10, 1e-4, 2e-4, 1;
  const Eigen::Matrix3d r = ResizeHomography(h, 0.75, 0.5, 0.6, 0.8);
  // A point of resized image 0 -> original -> H -> resized image 1.
  const Eigen::Vector2d x(123.0, 45.0);
  const Eigen::Vector2d orig(x.x() / 0.75, x.y() / 0.5);
  const Eigen::Vector2d y = ApplyHomography(h, orig);
  const Eigen::Vector2d expected(y.x() * 0.6, y.y() * 0.8);
  EXPECT_LT((ApplyHomography(r, x) - expected).norm(), 1e-9);
}

// Matches generated from a known H in original resolution, reported as a
// method would: original-resolution keypoints plus the resize scales.
PairMatches SyntheticPair(const Eigen::Matrix3d& h_orig, double s0, double s1, int n_good,
                          int n_bad) {
  PairMatches pm;
  pm.scale0_x = pm.scale0_y = s0;
  pm.scale1_x = pm.scale1_y = s1;
  for (int i = 0; i < n_good + n_bad; ++i) {
    const Eigen::Vector2d x0(50.0 + (i * 37) % 700, 40.0 + (i * 53) % 560);
    Eigen::Vector2d x1 = ApplyHomography(h_orig, x0);
    if (i >= n_good) x1 += Eigen::Vector2d(40.0 + i, -30.0);
    pm.keypoints0.push_back(x0);
    pm.keypoints1.push_back(x1);
    pm.matches.push_back({i, i, 1.0f});
  }
  pm.keypoints0.push_back({1, 1});  // an unmatched keypoint
  return pm;
}

TEST(HPatchesBenchmark, PairMetricsOnSyntheticMatches) {
  Eigen::Matrix3d h;
  h << 0.95, 0.05, 12, -0.03, 1.02, -8, 5e-5, -3e-5, 1;
  const PairMatches pm = SyntheticPair(h, 0.75, 0.75, 60, 20);
  HPatchesPairOptions o;
  o.thresholds = {1.0, 3.0};
  const json r = EvaluateHPatchesPair(pm, h, 800, 640, o);
  EXPECT_EQ(r["num_matches"], 80);
  EXPECT_EQ(r["num_keypoints0"], 81);
  EXPECT_DOUBLE_EQ(r["num_keypoints"].get<double>(), 80.5);
  EXPECT_DOUBLE_EQ(r["prec@1px"].get<double>(), 0.75);
  EXPECT_DOUBLE_EQ(r["prec@3px"].get<double>(), 0.75);
  EXPECT_EQ(r["image0_size"], json({600, 480}));
  // The DLT uses the outliers too: a large but finite error.
  EXPECT_GT(Num(r["H_error_dlt"]), 1.0);
  for (const char* th : {"1", "3"}) {
    const json& t = r["ransac"][th];
    EXPECT_TRUE(t["ransac_success"].get<bool>());
    // Not 0: keypoints map with the pixel-centre convention but the GT H
    // with S1 H S0^-1 (glue-factory's convention), which differ by a
    // fraction of a pixel once the image is scaled.
    EXPECT_LT(t["H_error_ransac"].get<double>(), 0.05) << th;
    EXPECT_EQ(t["ransac_inl"], 60);
    EXPECT_DOUBLE_EQ(t["ransac_inl%"].get<double>(), 0.75);
  }
  // Without outliers and without a resize the DLT and RANSAC are exact.
  const json clean = EvaluateHPatchesPair(SyntheticPair(h, 1.0, 1.0, 30, 0), h, 800, 640, o);
  EXPECT_LT(Num(clean["H_error_dlt"]), 1e-6);
  EXPECT_LT(Num(clean["ransac"]["1"]["H_error_ransac"]), 1e-3);  // float32 points
  EXPECT_DOUBLE_EQ(clean["prec@1px"].get<double>(), 1.0);
  // Different scales per image: still within the half-pixel convention gap.
  const json scaled = EvaluateHPatchesPair(SyntheticPair(h, 0.75, 0.6, 30, 0), h, 800, 640, o);
  EXPECT_LT(Num(scaled["H_error_dlt"]), 0.5);
  EXPECT_DOUBLE_EQ(scaled["prec@1px"].get<double>(), 1.0);
}

TEST(HPatchesBenchmark, PairWithFewMatchesFails) {
  const Eigen::Matrix3d h = Eigen::Matrix3d::Identity();
  HPatchesPairOptions o;
  const json none = EvaluateHPatchesPair(SyntheticPair(h, 1, 1, 0, 0), h, 800, 640, o);
  EXPECT_EQ(none["num_matches"], 0);
  EXPECT_DOUBLE_EQ(none["prec@1px"].get<double>(), 0.0);
  EXPECT_TRUE(none["H_error_dlt"].is_null());
  EXPECT_TRUE(none["ransac"]["3"]["H_error_ransac"].is_null());
  EXPECT_EQ(none["ransac"]["3"]["ransac_inl"], 0);
  EXPECT_DOUBLE_EQ(none["ransac"]["3"]["ransac_inl%"].get<double>(), 0.0);
  const json three = EvaluateHPatchesPair(SyntheticPair(h, 1, 1, 3, 0), h, 800, 640, o);
  EXPECT_TRUE(three["H_error_dlt"].is_null());
  EXPECT_FALSE(three["ransac"]["3"]["ransac_success"].get<bool>());
}

json Record(double dlt, const std::vector<double>& ransac_errors, double prec, int matches,
            int inl) {
  json r;
  r["H_error_dlt"] = std::isfinite(dlt) ? json(dlt) : json(nullptr);
  r["prec@1px"] = prec;
  r["prec@3px"] = prec * 2;
  r["num_keypoints"] = 1000.0;
  r["num_matches"] = matches;
  const std::vector<std::string> keys = {"0.5", "1"};
  for (size_t i = 0; i < keys.size(); ++i) {
    json t;
    t["H_error_ransac"] = std::isfinite(ransac_errors[i]) ? json(ransac_errors[i]) : json(nullptr);
    t["ransac_inl"] = inl + static_cast<int>(i);
    t["ransac_inl%"] = matches ? double(inl + i) / matches : 0.0;
    r["ransac"][keys[i]] = t;
  }
  return r;
}

TEST(HPatchesBenchmark, SummaryMediansAucsAndBestThreshold) {
  const double inf = std::numeric_limits<double>::infinity();
  // Threshold 1 is better on every pair but the last.
  const std::vector<json> records = {Record(0.5, {2.0, 0.5}, 0.1, 100, 50),
                                     Record(inf, {inf, 1.5}, 0.2, 10, 5),
                                     Record(4.0, {0.2, 0.4}, 0.4, 40, 30)};
  const json s = SummarizeHPatches(records, {0.5, 1.0});
  for (const std::string& key : HPatchesSummaryKeys()) {
    if (key == "method" || key == "estimator" || key == "time_per_pair_s") continue;
    EXPECT_TRUE(s.contains(key)) << key;
  }
  EXPECT_EQ(s["num_pairs"], 3);
  EXPECT_DOUBLE_EQ(s["best_ransac_th"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(s["ransac_th"].get<double>(), 1.0);
  // Errors at th 1: 0.4, 0.5, 1.5 -> AUC@1 = (0.4*(1/3)/2 + 0.1*(1/3+2/3)/2 + 0.5*2/3)/1.
  const double auc1 = 0.4 / 3 / 2 + 0.1 * 0.5 + 0.5 * 2.0 / 3;
  EXPECT_NEAR(s["H_error_ransac@1px"].get<double>(), auc1, 1e-12);
  const double auc3 = (0.4 / 3 / 2 + 0.1 * 0.5 + 1.0 * (2.0 / 3 + 1) / 2 + 1.5) / 3;
  EXPECT_NEAR(s["H_error_ransac@3px"].get<double>(), auc3, 1e-12);
  const double auc5 = (0.4 / 3 / 2 + 0.1 * 0.5 + 1.0 * (2.0 / 3 + 1) / 2 + 3.5) / 5;
  EXPECT_NEAR(s["H_error_ransac@5px"].get<double>(), auc5, 1e-12);
  EXPECT_NEAR(s["H_error_ransac_mAA"].get<double>(), (auc1 + auc3 + auc5) / 3, 1e-12);
  EXPECT_NEAR(s["sweep_H_error_ransac_mAA"]["1"].get<double>(), (auc1 + auc3 + auc5) / 3, 1e-12);
  EXPECT_LT(s["sweep_H_error_ransac_mAA"]["0.5"].get<double>(),
            s["sweep_H_error_ransac_mAA"]["1"].get<double>());
  // DLT errors 0.5, 4, inf: AUC@1 = 0.5 * (1/3) / 2 + 0.5 * 1/3.
  EXPECT_NEAR(s["H_error_dlt@1px"].get<double>(), 0.5 / 3 / 2 + 0.5 / 3, 1e-12);
  // A failed DLT is NaN in glue-factory, and so is the median (null).
  EXPECT_TRUE(s["mH_error_dlt"].is_null());
  // Medians, not means.
  EXPECT_DOUBLE_EQ(s["mprec@1px"].get<double>(), 0.2);
  EXPECT_DOUBLE_EQ(s["mprec@3px"].get<double>(), 0.4);
  EXPECT_DOUBLE_EQ(s["mnum_matches"].get<double>(), 40.0);
  EXPECT_DOUBLE_EQ(s["mransac_inl"].get<double>(), 31.0);  // inl + 1 at th 1: 51, 6, 31
  EXPECT_DOUBLE_EQ(s["mransac_inl%"].get<double>(), 0.6);  // 0.51, 0.6, 0.775
  EXPECT_DOUBLE_EQ(s["mH_error_ransac"].get<double>(), 0.5);

  // Ties keep the first threshold; a single threshold has no best_ransac_th.
  const json tie = SummarizeHPatches({Record(1, {0.1, 0.1}, 0, 0, 0)}, {0.5, 1.0});
  EXPECT_DOUBLE_EQ(tie["best_ransac_th"].get<double>(), 0.5);
  const json single = SummarizeHPatches(records, {1.0});
  EXPECT_FALSE(single.contains("best_ransac_th"));
  EXPECT_DOUBLE_EQ(single["ransac_th"].get<double>(), 1.0);
}

TEST(HPatchesBenchmark, TableHasOneRowPerSummary) {
  json s = SummarizeHPatches({Record(0.5, {2.0, 0.5}, 0.1, 100, 50)}, {0.5, 1.0});
  s["method"] = "sift+flann";
  const std::string t = FormatHPatchesTable({s, s});
  EXPECT_NE(t.find("sift+flann"), std::string::npos);
  EXPECT_NE(t.find("RANSAC@1"), std::string::npos);
  EXPECT_EQ(std::count(t.begin(), t.end(), '\n'), 4);
}

HPatchesEvalOptions GraffitiOptions() {
  HPatchesEvalOptions o;
  o.data_dir = kHPatchesRoot;
  o.method = "sift+flann";
  o.progress = false;
  o.jobs = 2;
  return o;
}

// Writes our sift+flann keypoints and matches on v_graffiti (in resized
// coordinates), the input of scripts/fixtures/hpatches_reference.py, to
// $CITYMATCH_HPATCHES_DUMP (or a temporary file), and checks the dump reads
// back with the pairs and keypoint counts the committed reference saw.
TEST(HPatchesBenchmark, DumpGraffitiMatchesForReference) {
  const char* env = std::getenv("CITYMATCH_HPATCHES_DUMP");
  const std::string out_path =
      env ? std::string(env)
          : (std::filesystem::temp_directory_path() / "citymatch_graffiti_dump.json").string();
  const char* out = out_path.c_str();
  MethodOptions mo;
  mo.resize = 480;
  mo.resize_side = ResizeSide::kShort;
  mo.max_keypoints = 1024;
  mo.black_white_mask = false;
  const auto method = CreateMethod("sift+flann", mo);
  json dump = json::array();
  // FLANN's random state runs on from pair to pair, as in an eval.
  uint64_t state = kCvRngDefaultState;
  for (const HPatchesPair& p : ListHPatchesPairs(kHPatchesRoot, "")) {
    const Features f0 = method->Extract(LoadImageRGB(p.image0_path));
    const Features f1 = method->Extract(LoadImageRGB(p.image1_path));
    const Matches m = method->MatchFeatures(f0, f1, state);
    state = AdvanceCvRng(state, method->RngDraws(f0.size(), f1.size()));
    json j;
    j["name"] = p.name();
    for (const auto& [f, key] : {std::pair{&f0, "keypoints0"}, std::pair{&f1, "keypoints1"}}) {
      json kps = json::array();
      for (const Eigen::Vector2d& k : f->keypoints) {
        const Eigen::Vector2d r = ToResizedResolution(k, f->scale_x, f->scale_y);
        kps.push_back({r.x(), r.y()});
      }
      j[key] = kps;
    }
    json mj = json::array();
    for (const Match& x : m) mj.push_back({x.i0, x.i1, x.score});
    j["matches"] = mj;
    j["scales0"] = {f0.scale_x, f0.scale_y};
    j["scales1"] = {f1.scale_x, f1.scale_y};
    dump.push_back(j);
  }
  WriteFileAtomic(out, dump.dump() + "\n");
  const json back = json::parse(ReadFile(out));
  const json ref = json::parse(ReadFile(kReferenceFixture));
  ASSERT_EQ(back.size(), ref["pairs"].size());
  for (size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i]["name"], ref["pairs"][i]["name"]);
    EXPECT_EQ(back[i]["matches"].size(), ref["pairs"][i]["num_matches"].get<size_t>());
    EXPECT_DOUBLE_EQ((back[i]["keypoints0"].size() + back[i]["keypoints1"].size()) / 2.0,
                     ref["pairs"][i]["num_keypoints"].get<double>());
  }
  // Our own evaluation beside it, for the parity report.
  HPatchesEvalOptions o = GraffitiOptions();
  o.out_dir = std::string(out) + ".eval";
  o.overwrite = true;  // a fresh report, whatever an earlier version left there
  RunHPatchesEval(o);
}

// Parity with glue-factory's own eval functions (eval_matches_homography,
// eval_homography_dlt, eval_homography_robust with the OpenCV estimator,
// eval_poses) run on our matches by scripts/fixtures/hpatches_reference.py.
TEST(HPatchesBenchmark, MatchesGlueFactoryReferenceOnGraffiti) {
  const json ref = json::parse(ReadFile(kReferenceFixture));
  const EvalResult ours = RunHPatchesEval(GraffitiOptions());
  ASSERT_EQ(ours.pairs.size(), ref["pairs"].size());
  for (size_t i = 0; i < ours.pairs.size(); ++i) {
    const json& o = ours.pairs[i];
    const json& r = ref["pairs"][i];
    ASSERT_EQ(o["name"], r["name"]);
    // Identical matches are the premise of the comparison.
    ASSERT_EQ(o["num_matches"].get<int>(), r["num_matches"].get<int>()) << o["name"];
    EXPECT_DOUBLE_EQ(o["num_keypoints"].get<double>(), r["num_keypoints"].get<double>());
    // The reference computes the symmetric error in float32 with
    // torch.pinverse of H, which is off by up to ~0.02 px here: a match
    // within that of the threshold can fall on the other side (measured: 3
    // of 342 on v_graffiti/2 lie within 0.005 px of 1 px and one flips,
    // 262 vs 261). Allow two such matches.
    const double flips = 2.0 / std::max(1, o["num_matches"].get<int>()) + 1e-6;
    EXPECT_NEAR(o["prec@1px"].get<double>(), r["prec@1px"].get<double>(), flips) << o["name"];
    EXPECT_NEAR(o["prec@3px"].get<double>(), r["prec@3px"].get<double>(), flips) << o["name"];
    // The reference DLT runs in float32 (measured: 3e-6 relative).
    const double dlt_o = Num(o["H_error_dlt"]), dlt_r = Num(r["H_error_dlt"]);
    if (std::isfinite(dlt_r)) {
      EXPECT_NEAR(dlt_o, dlt_r, 1e-4 * std::max(1.0, dlt_r)) << o["name"];
    }
    for (auto it = r["ransac"].begin(); it != r["ransac"].end(); ++it) {
      const json& ot = o["ransac"][it.key()];
      const json& rt = it.value();
      const double eo = Num(ot["H_error_ransac"]), er = Num(rt["H_error_ransac"]);
      if (std::isfinite(er)) {
        EXPECT_NEAR(eo, er, 1e-3 * std::max(1.0, er)) << o["name"] << " th " << it.key();
      } else {
        EXPECT_FALSE(std::isfinite(eo));
      }
      EXPECT_EQ(ot["ransac_inl"].get<double>(), rt["ransac_inl"].get<double>())
          << o["name"] << " th " << it.key();
    }
  }
  const json& rs = ref["summary"];
  const json& s = ours.summary;
  // glue-factory rounds AUCs to 4 and medians to 3 decimals; we do not.
  for (const char* key :
       {"H_error_ransac@1px", "H_error_ransac@3px", "H_error_ransac@5px", "H_error_ransac_mAA",
        "H_error_dlt@1px", "H_error_dlt@3px", "H_error_dlt@5px"}) {
    EXPECT_NEAR(s[key].get<double>(), rs[key].get<double>(), 1e-4) << key;
  }
  for (const char* key : {"mprec@1px", "mprec@3px", "mnum_keypoints", "mnum_matches", "mransac_inl",
                          "mransac_inl%"}) {
    EXPECT_NEAR(s[key].get<double>(), rs[key].get<double>(),
                5e-4 * std::max(1.0, rs[key].get<double>()))
        << key;
  }
  EXPECT_DOUBLE_EQ(s["best_ransac_th"].get<double>(), rs["best_ransac_th"].get<double>());
}

TEST(HPatchesBenchmark, ResumeAfterLostAndCorruptRecords) {
  TempDir dir;
  HPatchesEvalOptions o = GraffitiOptions();
  o.out_dir = dir.path();
  o.cache_dir = JoinPath(dir.path(), "features");
  const EvalResult first = RunHPatchesEval(o);
  ASSERT_TRUE(FileExists(JoinPath(dir.path(), "summary.json")));
  ASSERT_TRUE(FileExists(JoinPath(dir.path(), "pairs.jsonl")));
  const json stored = json::parse(ReadFile(JoinPath(dir.path(), "summary.json")));
  EXPECT_EQ(stored["method"], "sift+flann");
  EXPECT_EQ(stored["estimator"], "opencv");
  EXPECT_TRUE(stored.contains("ransac_th"));

  std::vector<fs::path> record_files, feature_files;
  for (const auto& e : fs::recursive_directory_iterator(JoinPath(dir.path(), "records"))) {
    if (e.path().extension() == ".json") record_files.push_back(e.path());
  }
  for (const auto& e : fs::recursive_directory_iterator(JoinPath(dir.path(), "features"))) {
    if (e.path().extension() == ".feat") feature_files.push_back(e.path());
  }
  ASSERT_EQ(record_files.size(), 5u);
  ASSERT_EQ(feature_files.size(), 6u);  // image 1 once for its five pairs
  std::sort(record_files.begin(), record_files.end());
  fs::remove(record_files[0]);
  fs::remove(record_files[3]);
  WriteFileAtomic(record_files[1].string(), "{\"_config\": \"trunc");
  fs::remove(feature_files[2]);

  const EvalResult second = RunHPatchesEval(o);
  EXPECT_EQ(WithoutRunTimes(second.summary), WithoutRunTimes(first.summary));
  for (size_t i = 0; i < first.pairs.size(); ++i) {
    EXPECT_EQ(WithoutRunTimes(second.pairs[i]), WithoutRunTimes(first.pairs[i])) << i;
  }
}

TEST(HPatchesBenchmark, JobsDoNotChangeRecords) {
  HPatchesEvalOptions o = GraffitiOptions();
  o.ransac_th = 2.0;
  o.jobs = 1;
  const EvalResult one = RunHPatchesEval(o);
  o.jobs = 2;
  const EvalResult two = RunHPatchesEval(o);
  ASSERT_EQ(one.pairs.size(), two.pairs.size());
  for (size_t i = 0; i < one.pairs.size(); ++i) {
    EXPECT_EQ(WithoutRunTimes(one.pairs[i]), WithoutRunTimes(two.pairs[i])) << i;
  }
  EXPECT_EQ(WithoutRunTimes(one.summary), WithoutRunTimes(two.summary));
  EXPECT_DOUBLE_EQ(one.summary["ransac_th"].get<double>(), 2.0);
  EXPECT_FALSE(one.summary.contains("best_ransac_th"));
}

TEST(HPatchesBenchmark, RejectsBadOptions) {
  HPatchesEvalOptions o = GraffitiOptions();
  o.ransac_th = 0;
  EXPECT_THROW(RunHPatchesEval(o), Error);
  o = GraffitiOptions();
  o.estimator = "poselib";
  EXPECT_THROW(RunHPatchesEval(o), Error);
}

}  // namespace
}  // namespace citymatch
