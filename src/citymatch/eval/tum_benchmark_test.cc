#include "citymatch/eval/tum_benchmark.h"

#include <gtest/gtest.h>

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
  p["time_s"] = 0.25;
  return p;
}

TEST(SummarizeTum, KeysMeansAndAucs) {
  const std::vector<json> pairs = {PairRecord(0.5, 0.25, 0.1, true, 1.0),
                                   PairRecord(0, 0, 0, false, 0.0)};
  size_t best = 99;
  const json s = SummarizeTum({pairs}, {10.0}, &best);
  EXPECT_EQ(best, 0u);
  for (const std::string& key : TumSummaryKeys()) {
    if (key == "method") continue;
    EXPECT_TRUE(s.contains(key)) << key;
  }
  EXPECT_EQ(s["num_pairs"], 2);
  EXPECT_DOUBLE_EQ(s["ransac_success"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(s["mprec@5px"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(s["mransac_inl"].get<double>(), 25.0);
  EXPECT_DOUBLE_EQ(s["time_per_pair_s"].get<double>(), 0.25);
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
