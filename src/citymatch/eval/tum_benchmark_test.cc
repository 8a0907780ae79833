#include "citymatch/eval/tum_benchmark.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "citymatch/eval/eval_test_util.h"

namespace citymatch {
namespace {

using nlohmann::json;

json PairRecord(double r_err, double t_err, double c_err, bool success, double prec5) {
  json p;
  p["abs_pose_error_R"] = success ? json(r_err) : json(nullptr);
  p["abs_pose_error_t"] = success ? json(t_err) : json(nullptr);
  p["center_error"] = success ? json(c_err) : json(nullptr);
  p["ransac_success"] = success;
  p["ransac_inl"] = success ? 50 : 0;
  p["ransac_inl%"] = success ? 0.5 : 0.0;
  p["num_keypoints"] = 1000;
  p["num_matches"] = 100;
  p["prec@5px"] = prec5;
  p["prec@10px"] = prec5;
  p["prec@30px"] = prec5;
  return p;
}

TEST(SummarizeTum, KeysMeansAndAucs) {
  const std::vector<json> pairs = {PairRecord(0.5, 0.25, 0.1, true, 1.0),
                                   PairRecord(0, 0, 0, false, 0.0)};
  size_t best = 99;
  const json s = SummarizeTum({pairs}, {10.0}, &best);
  EXPECT_EQ(best, 0u);
  for (const std::string& key : TumSummaryKeys()) {
    if (key == "method" || key == "time_per_pair_s") continue;  // the runner's
    EXPECT_TRUE(s.contains(key)) << key;
  }
  EXPECT_EQ(s["num_pairs"], 2);
  EXPECT_DOUBLE_EQ(s["ransac_success"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(s["mprec@5px"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(s["mransac_inl"].get<double>(), 25.0);
  // Errors {0.5, inf} at T = 1: (0.5 * 0.5 / 2 + 0.5 * 0.5) / 1 = 0.375.
  EXPECT_DOUBLE_EQ(s["auc_R@1deg"].get<double>(), 0.375);
  // {0.25, inf} at 0.5 m: (0.25 * 0.5 / 2 + 0.25 * 0.5) / 0.5 = 0.375.
  EXPECT_DOUBLE_EQ(s["auc_t@0.5m"].get<double>(), 0.375);
  EXPECT_FALSE(s.contains("best_ransac_th"));
}

TEST(SummarizeTum, SweepPicksTheThresholdWithTheBestMaa) {
  const std::vector<json> bad = {PairRecord(5, 5, 5, true, 1.0), PairRecord(0, 0, 0, false, 1.0)};
  const std::vector<json> good = {PairRecord(0.1, 0.1, 0.1, true, 1.0),
                                  PairRecord(0.2, 0.2, 0.2, true, 1.0)};
  size_t best = 99;
  const json s = SummarizeTum({bad, good, bad}, {4, 8, 12}, &best);
  EXPECT_EQ(best, 1u);
  EXPECT_EQ(s["best_ransac_th"].get<double>(), 8.0);
  EXPECT_EQ(s["ransac_th"].get<double>(), 8.0);
  EXPECT_DOUBLE_EQ(s["ransac_success"].get<double>(), 1.0);
  EXPECT_EQ(s["sweep_abs_pose_mAA"].size(), 3u);
}

TEST(FormatTumTable, OneRowPerSummary) {
  json a = SummarizeTum({{PairRecord(0.5, 0.25, 0.1, true, 1.0)}}, {10.0}, nullptr);
  a["method"] = "alpha";
  json b = a;
  b["method"] = "beta";
  const std::string table = FormatTumTable({a, b});
  EXPECT_NE(table.find("alpha"), std::string::npos);
  EXPECT_NE(table.find("beta"), std::string::npos);
  EXPECT_NE(table.find("P@30px"), std::string::npos);
  int lines = 0;
  for (char c : table) lines += c == '\n';
  EXPECT_EQ(lines, 4);  // header, rule, two rows
}

}  // namespace
}  // namespace citymatch

// End to end on the procedural street (exact GT): the oracle must give
// perfect metrics, and the runner's resume and parallelism must not change
// any result.
#include <unistd.h>

#include <filesystem>

#include "citymatch/core/file_util.h"
#include "citymatch/datasets/synthetic.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

const std::string& ProceduralData() {
  static const std::string dir = [] {
    // ctest runs tests as parallel processes: one folder per process.
    const fs::path p = fs::temp_directory_path() /
                       ("citymatch_tum_benchmark_test_street_" + std::to_string(::getpid()));
    fs::remove_all(p);
    SynthProceduralOptions o;
    o.out_dir = p.string();
    o.seed = 3;
    SynthesizeProcedural(o);
    return p.string();
  }();
  return dir;
}

TEST(TumEvalEndToEnd, OracleIsPerfectOnProceduralData) {
  TumEvalOptions o;
  o.data_dir = ProceduralData();
  o.method = "oracle";
  o.progress = false;
  const EvalResult r = RunTumEval(o);
  const json& s = r.summary;
  ASSERT_GE(s["num_pairs"].get<int>(), 5);
  for (const char* key : {"mprec@5px", "mprec@10px", "mprec@30px", "auc_R@1deg", "auc_t@0.5m",
                          "auc_center@0.5m", "ransac_success"}) {
    EXPECT_GE(s[key].get<double>(), 0.999) << key;
  }
  for (const json& p : r.pairs) {
    EXPECT_LT(p["center_error"].get<double>(), 1e-3);
    EXPECT_LT(p["abs_pose_error_R"].get<double>(), 0.01);
    // Every oracle correspondence fits the final pose (OpenCV's own inlier
    // count, of its best minimal sample, can be much smaller on a plane).
    EXPECT_EQ(p["ransac_inl_final"], p["num_matches"]);
    EXPECT_GT(p["ransac_inl"].get<int>(), 0);
  }
}

TEST(TumEvalEndToEnd, SweepReportsBestThreshold) {
  TumEvalOptions o;
  o.data_dir = ProceduralData();
  o.method = "oracle";
  o.ransac_th = -1;
  o.max_pairs = 3;
  o.progress = false;
  const json s = RunTumEval(o).summary;
  EXPECT_TRUE(s.contains("best_ransac_th"));
  EXPECT_EQ(s["sweep_abs_pose_mAA"].size(), 5u);
  EXPECT_EQ(s["num_pairs"], 3);
}

TEST(TumEvalEndToEnd, ResumeAndJobsGiveIdenticalResults) {
  const fs::path out = fs::temp_directory_path() / "citymatch_tum_resume_test";
  const fs::path cache = fs::temp_directory_path() / "citymatch_tum_resume_cache";
  fs::remove_all(out);
  fs::remove_all(cache);
  TumEvalOptions o;
  o.data_dir = ProceduralData();
  o.method = "orb+nn";
  o.max_pairs = 6;
  o.out_dir = out.string();
  o.cache_dir = cache.string();
  o.jobs = 1;
  o.progress = false;
  const EvalResult first = RunTumEval(o);
  const std::string first_summary = ReadFile((out / "summary.json").string());

  // An interrupted run loses the records of the pairs in flight: with the
  // feature and match caches intact, the rerun reproduces summary.json, the
  // per-pair times included (they are stored with the cached entries, and
  // shared work is counted once); only this invocation's wall time differs.
  fs::path records_dir;
  for (const auto& e : fs::directory_iterator(out / "records")) records_dir = e.path();
  ASSERT_FALSE(records_dir.empty());
  fs::remove(records_dir / "0.json");
  fs::remove(records_dir / "3.json");
  RunTumEval(o);
  const json resumed = json::parse(ReadFile((out / "summary.json").string()));
  const json first_json = json::parse(first_summary);
  EXPECT_EQ(WithoutRunTimes(first_json).dump(), WithoutRunTimes(resumed).dump());
  for (const char* k : {"time_per_pair_s", "time_extract_per_pair_s", "time_match_per_pair_s"}) {
    EXPECT_TRUE(first_json[k].is_number()) << k;
    EXPECT_EQ(first_json[k], resumed[k]) << k;
  }
  EXPECT_EQ(resumed["timing"]["pairs_evaluated"], 2);
  EXPECT_EQ(resumed["timing"]["pairs_resumed"], 4);

  // Lost and corrupt records and a corrupt cached feature file: the rerun
  // (2 jobs) recomputes them; every result except the timings is the same.
  fs::path record_dir;
  for (const auto& e : fs::directory_iterator(out / "records")) record_dir = e.path();
  ASSERT_FALSE(record_dir.empty());
  fs::remove(record_dir / "1.json");
  fs::remove(record_dir / "4.json");
  WriteFileAtomic((record_dir / "2.json").string(), "{\"_config\": \"trunc");
  for (const auto& e : fs::directory_iterator(cache)) {
    WriteFileAtomic(e.path().string(), "garbage");
    break;
  }
  o.jobs = 2;
  const EvalResult second = RunTumEval(o);
  ASSERT_EQ(first.pairs.size(), second.pairs.size());
  for (size_t i = 0; i < first.pairs.size(); ++i) {
    EXPECT_EQ(WithoutRunTimes(first.pairs[i]).dump(), WithoutRunTimes(second.pairs[i]).dump()) << i;
  }
  EXPECT_EQ(WithoutRunTimes(first.summary).dump(), WithoutRunTimes(second.summary).dump());

  // A third run reuses every stored record: summary.json is the same but
  // for this invocation's wall time and throughput.
  RunTumEval(o);
  const std::string third_summary = ReadFile((out / "summary.json").string());
  const json a = json::parse(ReadFile((out / "summary.json").string()));
  EXPECT_EQ(WithoutRunTimes(json::parse(first_summary)).dump(), WithoutRunTimes(a).dump());
  o.overwrite = false;
  RunTumEval(o);
  const json fourth = json::parse(ReadFile((out / "summary.json").string()));
  EXPECT_EQ(WithoutRunTimes(json::parse(third_summary)).dump(), WithoutRunTimes(fourth).dump());
  EXPECT_EQ(json::parse(third_summary)["time_per_pair_s"], fourth["time_per_pair_s"]);
}

// Pictures come from the records after the loop, so a resumed run (every
// record stored) has them too; they are the pictures of a fresh run.
TEST(TumEvalEndToEnd, PicturesAlsoAfterAResume) {
  const fs::path out = fs::temp_directory_path() / "citymatch_tum_viz_resume_test";
  fs::remove_all(out);
  TumEvalOptions o;
  o.data_dir = ProceduralData();
  o.method = "orb+nn";
  o.max_pairs = 4;
  o.out_dir = out.string();
  o.progress = false;
  o.viz_pairs = 3;
  const EvalResult fresh = RunTumEval(o);
  ASSERT_EQ(fresh.pictures.size(), 3u);
  const EvalResult resumed = RunTumEval(o);
  ASSERT_EQ(resumed.pictures.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    const PairPicture& a = fresh.pictures[i];
    const PairPicture& b = resumed.pictures[i];
    EXPECT_EQ(a.image1, b.image1);
    EXPECT_EQ(a.matches.matches.size(), b.matches.matches.size());
    EXPECT_EQ(a.inlier, b.inlier);
    EXPECT_EQ(a.inlier.size(), a.matches.matches.size());
    EXPECT_EQ(a.title, "orb+nn  pair " + std::to_string(i));
    // Green means within 30 px under the GT pose: the share of green is the
    // record's prec@30px.
    const double green = std::count(a.inlier.begin(), a.inlier.end(), true);
    EXPECT_NEAR(green / std::max<size_t>(a.inlier.size(), 1),
                fresh.pairs[i]["prec@30px"].get<double>(), 1e-12);
  }
  o.viz_pairs = 10;  // more than there are pairs
  EXPECT_EQ(RunTumEval(o).pictures.size(), 4u);
}

}  // namespace
}  // namespace citymatch

// The render setting on the procedural street: each pair's prior is the GT
// moved by exactly 3 m and turned by exactly 3 deg (seeded, recorded), and
// matching the render at it gives the pose.
#include "citymatch/core/error.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/geometry/pose_prior.h"

namespace citymatch {
namespace {

TEST(TumEvalRender, PerturbedPriorsAreExactRecordedAndLocalize) {
  TumEvalOptions o;
  o.data_dir = ProceduralData();
  o.method = "sift+flann";
  o.max_pairs = 4;
  o.progress = false;
  o.reference = "render";
  o.prior_noise_m = 3.0;
  o.prior_noise_deg = 3.0;
  o.prior_seed = 11;
  const EvalResult r = RunTumEval(o);
  const json& s = r.summary;
  EXPECT_EQ(s["reference"], "render");
  EXPECT_EQ(s["prior_noise_m"], 3.0);
  EXPECT_EQ(s["render_scope"], "all");
  EXPECT_GE(s["ransac_success"].get<double>(), 0.99);
  EXPECT_GE(s["auc_R@1deg"].get<double>(), 0.8);
  const std::vector<TumPair> pairs = ReadTumPairs(JoinPath(o.data_dir, "pairs.txt"));
  ASSERT_EQ(r.pairs.size(), 4u);
  for (const json& p : r.pairs) {
    const TumPair& gt = pairs[p["index"].get<int>()];
    const Eigen::Vector3d c(p["prior"]["center"][0], p["prior"]["center"][1],
                            p["prior"]["center"][2]);
    EXPECT_NEAR((c - gt.cam_from_world.Center()).norm(), 3.0, 1e-6);
    // The same perturbation as PerturbPose with the pair index as stream.
    const PosePerturbation expect = PerturbPose(gt.cam_from_world, 3.0, 3.0, 11, p["index"]);
    EXPECT_LT((c - expect.cam_from_world.Center()).norm(), 1e-6);
    EXPECT_LT(p["center_error"].get<double>(), 0.1);
    EXPECT_GT(p["prec@5px"].get<double>(), 0.8);
    EXPECT_GT(p["render"]["valid_fraction"].get<double>(), 0.01);
  }
  // A different seed gives different priors; the texture setting is the
  // default and has none.
  o.prior_seed = 12;
  o.max_pairs = 1;
  const EvalResult other = RunTumEval(o);
  EXPECT_NE(other.pairs[0]["prior"]["center"], r.pairs[0]["prior"]["center"]);
  TumEvalOptions texture;
  texture.data_dir = ProceduralData();
  texture.method = "sift+flann";
  texture.max_pairs = 1;
  texture.progress = false;
  const EvalResult t = RunTumEval(texture);
  EXPECT_EQ(t.summary["reference"], "texture");
  EXPECT_FALSE(t.pairs[0].contains("prior"));
}

// A facade whose texture mapping has no seed basis: its pairs are skipped
// and counted, the others are evaluated.
TEST(TumEvalEndToEnd, UnmappableFacadeIsSkippedAndCounted) {
  const fs::path dir =
      fs::temp_directory_path() / ("citymatch_tum_unmappable_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::copy(ProceduralData(), dir, fs::copy_options::recursive);
  const std::vector<std::string> lines = SplitLines(ReadFile((dir / "pairs.txt").string()));
  ASSERT_FALSE(lines.empty());
  const std::string facade = fs::path(SplitWhitespace(lines[0])[0]).filename().string();
  int on_facade = 0, total = 0;
  for (const std::string& l : lines) {
    if (SplitWhitespace(l).empty()) continue;
    ++total;
    on_facade += fs::path(SplitWhitespace(l)[0]).filename().string() == facade;
  }
  json coords = json::parse(ReadFile((dir / "texture_coords.json").string()));
  ASSERT_TRUE(coords.contains(facade));
  // st directions all within 60 degrees of the first (not collinear).
  const std::vector<std::string> xyz = SplitWhitespace(coords[facade]["xyz"].get<std::string>());
  ASSERT_GE(xyz.size(), 12u);
  std::string four;
  for (size_t i = 0; i < 12; ++i) four += (i ? " " : "") + xyz[i];
  coords[facade] = {{"st", "0 0 1 0 1 0.2 0.5 0.2"}, {"xyz", four}};
  WriteFileAtomic((dir / "texture_coords.json").string(), coords.dump(1));
  TumEvalOptions o;
  o.data_dir = dir.string();
  o.method = "oracle";
  o.progress = false;
  const EvalResult r = RunTumEval(o);
  EXPECT_EQ(r.summary["skipped_facades"], 1);
  EXPECT_EQ(r.summary["skipped_facade_pairs"], on_facade);
  EXPECT_EQ(r.summary["num_pairs"], total - on_facade);
  for (const json& p : r.pairs)
    EXPECT_EQ(p["facade"].get<std::string>().find(facade), std::string::npos);
  fs::remove_all(dir);
}

TEST(TumEvalRender, BadRenderOptionsAreErrors) {
  TumEvalOptions o;
  o.data_dir = ProceduralData();
  o.method = "sift+flann";
  o.progress = false;
  o.reference = "rendering";
  EXPECT_THROW(RunTumEval(o), Error);
  o.reference = "render";
  o.render_scope = "street";
  EXPECT_THROW(RunTumEval(o), Error);
  o.render_scope = "pair";
  o.prior_noise_m = -1;
  EXPECT_THROW(RunTumEval(o), Error);
  o.prior_noise_m = 1;
  o.method = "oracle";  // needs the texture's ground truth
  EXPECT_THROW(RunTumEval(o), Error);
}

}  // namespace
}  // namespace citymatch
