#include "citymatch/eval/compare.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <limits>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/eval/eval_outputs.h"

namespace citymatch {
namespace {

using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string TempDir() {
  char tmpl[] = "/tmp/citymatch_compare_XXXXXX";
  const char* d = mkdtemp(tmpl);
  if (!d) ADD_FAILURE() << "mkdtemp failed";
  return d ? d : "/tmp";
}

std::string MakeRun(const std::string& root, const std::string& name, const json& summary,
                    const std::string& pairs = "") {
  const std::string dir = JoinPath(root, name);
  CreateDirectories(dir);
  WriteFileAtomic(JoinPath(dir, "summary.json"), summary.dump(2));
  if (!pairs.empty()) WriteFileAtomic(JoinPath(dir, "pairs.jsonl"), pairs);
  return dir;
}

json TumSummary(const std::string& method, double v) {
  json s;
  s["method"] = method;
  s["num_pairs"] = 2;
  s["ransac_th"] = 10.0;
  for (const char* k : {"mprec@5px", "mprec@10px", "mprec@30px", "auc_R@1deg", "auc_R@3deg",
                        "auc_R@10deg", "auc_t@0.5m", "auc_t@1m", "auc_t@5m", "auc_center@0.5m",
                        "auc_center@1m", "auc_center@5m", "ransac_success"}) {
    s[k] = v;
  }
  s["time_per_pair_s"] = 0.125;
  s["mnum_matches"] = 321.5;
  return s;
}

TEST(Compare, TumMarkdownExact) {
  const std::string root = TempDir();
  const std::string a = MakeRun(root, "sift", TumSummary("sift+flann", 0.123456));
  const std::string b = MakeRun(root, "splg", TumSummary("superpoint+lightglue", 0.5));
  const std::string md = CompareTable({a, b}, "md");
  EXPECT_EQ(
      md,
      "| method | mprec@5px | mprec@10px | mprec@30px | auc_R@1deg | auc_R@3deg | auc_R@10deg "
      "| auc_t@0.5m | auc_t@1m | auc_t@5m | auc_center@0.5m | auc_center@1m | auc_center@5m "
      "| ransac_success | time_per_pair_s |\n"
      "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
      "| sift+flann | 0.1235 | 0.1235 | 0.1235 | 0.1235 | 0.1235 | 0.1235 | 0.1235 | 0.1235 "
      "| 0.1235 | 0.1235 | 0.1235 | 0.1235 | 0.1235 | 0.1250 |\n"
      "| superpoint+lightglue | 0.5000 | 0.5000 | 0.5000 | 0.5000 | 0.5000 | 0.5000 | 0.5000 "
      "| 0.5000 | 0.5000 | 0.5000 | 0.5000 | 0.5000 | 0.5000 | 0.1250 |\n");
}

TEST(Compare, HpatchesCsvExactFullPrecision) {
  const std::string root = TempDir();
  json s;
  s["method"] = "sift, rootsift";  // a comma: quoted
  s["H_error_ransac@1px"] = 0.1;
  s["H_error_ransac@3px"] = 1.0 / 3.0;
  s["H_error_ransac@5px"] = 0.7;
  s["H_error_dlt@1px"] = 0.0;
  s["H_error_dlt@3px"] = 0.25;
  s["H_error_dlt@5px"] = 0.5;
  s["mprec@1px"] = 0.6;
  s["mprec@3px"] = 0.9;
  s["mnum_matches"] = 512;
  s["time_per_pair_s"] = 0.03;
  const std::string a = MakeRun(root, "a", s);
  EXPECT_EQ(CompareTable({a}, "csv"),
            "method,H_error_ransac@1px,H_error_ransac@3px,H_error_ransac@5px,H_error_dlt@1px,"
            "H_error_dlt@3px,H_error_dlt@5px,mprec@1px,mprec@3px,mnum_matches,time_per_pair_s\n"
            "\"sift, rootsift\",0.1,0.3333333333333333,0.7,0.0,0.25,0.5,0.6,0.9,512,0.03\n");
}

TEST(Compare, MegadepthColumnsMissingValuesAndRepeatedMethods) {
  const std::string root = TempDir();
  json s;
  s["method"] = "disk+lightglue";
  s["rel_pose_error@5deg"] = 0.51;
  s["rel_pose_error@10deg"] = 0.681;
  s["rel_pose_error@20deg"] = 0.807;
  s["rel_pose_mAA"] = 0.666;
  s["mepi_prec@1e-4"] = 0.5;
  s["time_per_pair_s"] = 0.5;
  json t = s;
  t.erase("mepi_prec@1e-4");
  const std::string a = MakeRun(root, "th1", s);
  const std::string b = MakeRun(root, "th2/", t);
  EXPECT_EQ(CompareTable({a, b + "/"}, "md"),
            "| method | rel_pose_error@5deg | rel_pose_error@10deg | rel_pose_error@20deg | mAA "
            "| mepi_prec@1e-4 | time_per_pair_s |\n"
            "|---|---:|---:|---:|---:|---:|---:|\n"
            "| disk+lightglue (th1) | 0.5100 | 0.6810 | 0.8070 | 0.6660 | 0.5000 | 0.5000 |\n"
            "| disk+lightglue (th2) | 0.5100 | 0.6810 | 0.8070 | 0.6660 | - | 0.5000 |\n");
}

TEST(Compare, Errors) {
  const std::string root = TempDir();
  const std::string tum = MakeRun(root, "tum", TumSummary("orb+nn", 0.1));
  json hp;
  hp["method"] = "orb+nn";
  hp["H_error_ransac@1px"] = 0.1;
  const std::string hpatches = MakeRun(root, "hp", hp);
  try {
    CompareTable({tum, hpatches}, "md");
    FAIL() << "mixed benchmarks accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mix benchmarks"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(JoinPath(hpatches, "summary.json")), std::string::npos);
  }
  const std::string missing = JoinPath(root, "nothing");
  try {
    CompareTable({tum, missing}, "md");
    FAIL() << "missing summary accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(JoinPath(missing, "summary.json")), std::string::npos)
        << e.what();
  }
  const std::string bad = JoinPath(root, "bad");
  CreateDirectories(bad);
  WriteFileAtomic(JoinPath(bad, "summary.json"), "{\"method\": ");
  try {
    CompareTable({bad}, "csv");
    FAIL() << "malformed summary accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(JoinPath(bad, "summary.json")), std::string::npos);
  }
  const std::string foreign = MakeRun(root, "foreign", json{{"method", "x"}, {"auc", 1}});
  EXPECT_THROW(CompareTable({foreign}, "md"), Error);
  EXPECT_THROW(CompareTable({tum}, "latex"), Error);
}

TEST(PrimaryErrors, TumCenterErrorNullIsFailure) {
  const std::vector<json> pairs = {json{{"center_error", 0.5}}, json{{"center_error", nullptr}}};
  const std::vector<double> e = PrimaryErrors(TumSummary("m", 0), pairs, Benchmark::kTum, "f");
  ASSERT_EQ(e.size(), 2u);
  EXPECT_EQ(e[0], 0.5);
  EXPECT_EQ(e[1], kInf);
  EXPECT_THROW(PrimaryErrors(TumSummary("m", 0), {json{{"x", 1}}}, Benchmark::kTum, "f"), Error);
}

TEST(PrimaryErrors, PerThresholdLayouts) {
  const json summary = {{"H_error_ransac@1px", 0.1}, {"ransac_th", 1.5}};
  // Flat, keyed by threshold (directly and one level down), and a list.
  const std::vector<json> pairs = {
      json{{"H_error_ransac", 1.0}},
      json::parse(
          R"({"H_error_dlt": 9, "1.0": {"H_error_ransac": 7}, "1.5": {"H_error_ransac": 2}})"),
      json::parse(R"({"ransac": {"0.5": {"H_error_ransac": 8}, "1.5": {"H_error_ransac": null}}})"),
      json::parse(R"({"sweep": [{"ransac_th": 1.0, "H_error_ransac": 8},
                                {"ransac_th": 1.5, "H_error_ransac": 3}]})")};
  const std::vector<double> e = PrimaryErrors(summary, pairs, Benchmark::kHpatches, "p.jsonl");
  EXPECT_EQ(e, std::vector<double>({1.0, 2.0, kInf, 3.0}));
  try {
    PrimaryErrors(summary, {json::parse(R"({"ransac": {"0.5": {"H_error_ransac": 8}}})")},
                  Benchmark::kHpatches, "p.jsonl");
    FAIL();
  } catch (const Error& err) {
    EXPECT_NE(
        std::string(err.what()).find("p.jsonl: record 1: no H_error_ransac for ransac_th 1.5"),
        std::string::npos)
        << err.what();
  }
  // After a sweep the summary names the chosen threshold best_ransac_th.
  const json swept = {{"rel_pose_error@5deg", 0.5}, {"best_ransac_th", 2.0}};
  const std::vector<json> md = {json::parse(
      R"({"per_threshold": {"1.0": {"rel_pose_error": 4}, "2.0": {"rel_pose_error": 6}}})")};
  EXPECT_EQ(PrimaryErrors(swept, md, Benchmark::kMegadepth1500, "f"), std::vector<double>({6.0}));
}

TEST(ReadPairRecords, MalformedLineNamed) {
  const std::string root = TempDir();
  const std::string dir =
      MakeRun(root, "r", TumSummary("m", 0), "{\"center_error\": 1}\n\n{oops\n");
  try {
    ReadPairRecords(dir);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(JoinPath(dir, "pairs.jsonl") + ":3:"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ReadPairRecords(JoinPath(root, "none")), Error);
}

TEST(DetectBenchmark, FromKeysOrName) {
  EXPECT_EQ(DetectBenchmark(json{{"auc_R@1deg", 0}}, "f"), Benchmark::kTum);
  EXPECT_EQ(DetectBenchmark(json{{"H_error_ransac@1px", 0}}, "f"), Benchmark::kHpatches);
  EXPECT_EQ(DetectBenchmark(json{{"rel_pose_error@5deg", 0}}, "f"), Benchmark::kMegadepth1500);
  EXPECT_EQ(DetectBenchmark(json{{"benchmark", "hpatches"}}, "f"), Benchmark::kHpatches);
  EXPECT_THROW(DetectBenchmark(json{{"auc_R@1deg", 0}, {"H_error_ransac@1px", 0}}, "f"), Error);
}

TEST(DetectBenchmark, UnknownBenchmarkNameIsAnErrorNotTum) {
  ExpectErrorContaining(
      [] {
        DetectBenchmark(json{{"benchmark", "kitti"}, {"auc_R@1deg", 0}}, "f.json");
      },
      {"f.json", "field 'benchmark'", "unknown benchmark \"kitti\"", "tum"});
  ExpectErrorContaining(
      [] {
        DetectBenchmark(json{{"benchmark", 3}}, "f.json");
      },
      {"f.json", "field 'benchmark'"});
}

TEST(Compare, StringOutOfRangeAndOverflowingMetricsNameFileAndField) {
  ScopedTempDir tmp;
  json s = TumSummary("orb+nn", 0.5);
  s["auc_R@1deg"] = "0.5";
  const std::string text = MakeRun(tmp.path(), "text", s);
  ExpectErrorContaining(
      [&] { CompareTable({text}, "md"); },
      {JoinPath(text, "summary.json"), "field 'auc_R@1deg'", "expected a number"});
  s = TumSummary("orb+nn", 0.5);
  s["mprec@5px"] = 1.5;
  const std::string big = MakeRun(tmp.path(), "big", s);
  ExpectErrorContaining([&] { CompareTable({big}, "csv"); },
                        {JoinPath(big, "summary.json"), "field 'mprec@5px'", "out of range"});
  s = TumSummary("orb+nn", 0.5);
  s["time_per_pair_s"] = -1;
  const std::string negative = MakeRun(tmp.path(), "negative", s);
  ExpectErrorContaining([&] { CompareTable({negative}, "csv"); },
                        {"field 'time_per_pair_s'", ">= 0"});
  s = TumSummary("orb+nn", 0.5);
  s["time_per_pair_s"] = 12.5;  // not a fraction: fine
  s["auc_R@1deg"] = nullptr;    // no value: fine
  CompareTable({MakeRun(tmp.path(), "ok", s)}, "md");

  const std::string overflow = JoinPath(tmp.path(), "overflow");
  tmp.Write("overflow/summary.json", "{\"method\": \"a\", \"auc_R@1deg\": 1e999}");
  ExpectErrorContaining([&] { CompareTable({overflow}, "md"); },
                        {JoinPath(overflow, "summary.json"), "malformed JSON"});
  tmp.Write("overflow/pairs.jsonl", "{\"center_error\": 1e999}\n");
  ExpectErrorContaining([&] { ReadPairRecords(overflow); },
                        {JoinPath(overflow, "pairs.jsonl") + ":1:", "malformed JSON"});
}

TEST(Compare, PairsThatDoNotMatchTheSummaryChecksumAreRefused) {
  ScopedTempDir tmp;
  json s = TumSummary("orb+nn", 0.5);
  const std::string lines = "{\"center_error\": 0.5}\n";
  s["pairs_checksum"] = PairsChecksum(lines);
  const std::string dir = MakeRun(tmp.path(), "run", s, lines);
  CompareTable({dir}, "md");
  WriteFileAtomic(JoinPath(dir, "pairs.jsonl"), lines + lines);
  ExpectErrorContaining([&] { CompareTable({dir}, "md"); },
                        {JoinPath(dir, "pairs.jsonl"), "does not match"});
}

}  // namespace
}  // namespace citymatch
