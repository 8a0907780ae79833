// The classical methods against the seed pipeline's own per-pair numbers
// (../shared/reference/seed_pipeline_results.json: simBauer/To_Glue_or_not_to_Glue
// at b0c34fb with torch 1.13.1, OpenCV 4.6.0, kornia v0.7.4): every pair's
// keypoint and match counts are equal. On 5 or 30 pairs one flipped RANSAC
// outcome moves an AUC by 0.02-0.2, so equal counts are what equal summaries
// follow from. scripts/seed_parity.py prints the whole comparison.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "citymatch/core/file_util.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/eval/hpatches_benchmark.h"
#include "citymatch/eval/megadepth_benchmark.h"

namespace citymatch {
namespace {

using nlohmann::json;

const std::string kShared = CITYMATCH_SHARED_DIR;

const json& Reference() {
  static const json ref = [] {
    const std::string path = kShared + "/reference/seed_pipeline_results.json";
    std::ifstream in(path);
    if (!in) ADD_FAILURE() << "missing " << path;
    return in ? json::parse(in)["results"] : json::object();
  }();
  return ref;
}

// Per pair: our record's num_keypoints / num_matches against the reference's.
void ExpectCountsEqual(const EvalResult& ours, const json& ref, const std::string& what) {
  const json& per_pair = ref.at("per_pair_results");
  ASSERT_EQ(ours.pairs.size(), per_pair.at("num_matches").size()) << what;
  int equal_kp = 0, equal_m = 0;
  for (size_t i = 0; i < ours.pairs.size(); ++i) {
    const double kp = ours.pairs[i].at("num_keypoints").get<double>();
    const double m = ours.pairs[i].at("num_matches").get<double>();
    const double ref_kp = per_pair["num_keypoints"][i].get<double>();
    const double ref_m = per_pair["num_matches"][i].get<double>();
    EXPECT_EQ(kp, ref_kp) << what << " pair " << i << " keypoints";
    EXPECT_EQ(m, ref_m) << what << " pair " << i << " matches";
    equal_kp += kp == ref_kp;
    equal_m += m == ref_m;
  }
  std::printf("%s: %d/%zu pairs equal keypoints, %d/%zu equal matches\n", what.c_str(), equal_kp,
              ours.pairs.size(), equal_m, ours.pairs.size());
}

struct Case {
  const char* ours;
  const char* ref;
};
const Case kMethods[] = {
    {"sift+flann", "sift+FLANN"}, {"orb+nn", "orb+NN-opencv"}, {"akaze+nn", "akaze+NN-opencv"}};

TEST(SeedParity, GraffitiCountsEqualTheSeedPipeline) {
  for (const Case& c : kMethods) {
    HPatchesEvalOptions o;
    o.data_dir = kShared + "/data/hpatches";
    o.method = c.ours;
    o.jobs = 2;
    o.progress = false;
    o.cache_dir = "";
    ExpectCountsEqual(RunHPatchesEval(o), Reference()["hpatches_v_graffiti"][c.ref],
                      std::string("v_graffiti ") + c.ours);
  }
}

// The summary the counts lead to: within 1e-3 of the reference's.
TEST(SeedParity, GraffitiSiftSummaryEqualsTheSeedPipeline) {
  HPatchesEvalOptions o;
  o.data_dir = kShared + "/data/hpatches";
  o.method = "sift+flann";
  o.jobs = 1;
  o.progress = false;
  o.cache_dir = "";
  const EvalResult r = RunHPatchesEval(o);
  const json& ref = Reference()["hpatches_v_graffiti"]["sift+FLANN"]["summary"];
  for (const char* key : {"H_error_ransac@1px", "H_error_ransac@3px", "H_error_ransac@5px",
                          "H_error_ransac_mAA", "mnum_matches", "mransac_inl"}) {
    ASSERT_TRUE(r.summary.contains(key)) << key;
    EXPECT_NEAR(r.summary[key].get<double>(), ref[key].get<double>(), 1e-3) << key;
  }
}

// The first 10 of the 30 pairs (the upscaled 1600x1200 images are slow to
// extract; scripts/seed_parity.py runs all 30): FLANN's state for them
// depends only on the pairs before them.
TEST(SeedParity, TempleCountsEqualTheSeedPipeline) {
  constexpr int kPairs = 10;
  for (const Case& c : kMethods) {
    MegaDepthEvalOptions o;
    o.data_dir = kShared + "/data/temple_md1500";
    o.method = c.ours;
    o.jobs = 2;
    o.max_pairs = kPairs;
    o.progress = false;
    o.cache_dir = "";
    json ref = Reference()["temple_md1500"][c.ref];
    for (const char* key : {"num_keypoints", "num_matches"}) {
      json& v = ref["per_pair_results"][key];
      v.erase(v.begin() + kPairs, v.end());
    }
    ExpectCountsEqual(RunMegaDepthEval(o), ref, std::string("temple ") + c.ours);
  }
}

// FLANN's random state runs across the pairs in pair order, whatever the
// number of worker threads; matcher.run_rng_stream=0 starts every pair from
// a fresh state (pair 0 starts there anyway).
TEST(SeedParity, FlannStreamDoesNotDependOnJobs) {
  auto run = [](int jobs, bool stream) {
    HPatchesEvalOptions o;
    o.data_dir = kShared + "/data/hpatches";
    o.method = "sift+flann";
    o.jobs = jobs;
    // Three workers whatever the machine has (jobs x threads are kept within
    // the cores; this test is about results, not times).
    o.cores = jobs;
    o.progress = false;
    o.cache_dir = "";
    if (!stream) o.method_settings["matcher.run_rng_stream"] = "0";
    return RunHPatchesEval(o);
  };
  const EvalResult one = run(1, true), three = run(3, true), fresh = run(3, false);
  ASSERT_EQ(one.pairs.size(), 5u);
  int differs_from_fresh = 0;
  for (size_t i = 0; i < one.pairs.size(); ++i) {
    EXPECT_EQ(one.pairs[i].at("num_matches"), three.pairs[i].at("num_matches")) << i;
    EXPECT_EQ(one.pairs[i].at("prec@1px"), three.pairs[i].at("prec@1px")) << i;
    EXPECT_EQ(one.pairs[i].at("ransac"), three.pairs[i].at("ransac")) << i;
    differs_from_fresh += one.pairs[i].at("num_matches") != fresh.pairs[i].at("num_matches") ||
                          one.pairs[i].at("prec@1px") != fresh.pairs[i].at("prec@1px");
  }
  EXPECT_EQ(one.pairs[0].at("num_matches"), fresh.pairs[0].at("num_matches"));
  EXPECT_EQ(one.pairs[0].at("prec@1px"), fresh.pairs[0].at("prec@1px"));
  EXPECT_GT(differs_from_fresh, 0);  // later pairs see other trees
}

}  // namespace
}  // namespace citymatch
