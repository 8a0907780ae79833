// The cache and timing protocol of the one runner, on real HPatches images
// (v_graffiti, the first three pairs, orb+nn: a few seconds).
#include "citymatch/eval/benchmark_runner.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "citymatch/core/file_util.h"
#include "citymatch/core/machine.h"
#include "citymatch/core/test_util.h"
#include "citymatch/eval/eval_test_util.h"
#include "citymatch/eval/hpatches_benchmark.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

HPatchesEvalOptions ThreePairs(const std::string& out) {
  HPatchesEvalOptions o;
  o.data_dir = std::string(CITYMATCH_SHARED_DIR) + "/data/hpatches";
  o.method = "orb+nn";
  o.ransac_th = 3.0;
  o.max_pairs = 3;
  o.progress = false;
  o.out_dir = out;
  return o;
}

int CountFiles(const std::string& dir, const std::string& extension) {
  int n = 0;
  std::error_code ec;
  if (!fs::exists(dir, ec)) return 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.path().extension() == extension) ++n;
  }
  return n;
}

TEST(RunEvalCache, LivesInTheOutputFolderByDefault) {
  ScopedTempDir dir;
  const std::string out = JoinPath(dir.path(), "out");
  const EvalResult r = RunHPatchesEval(ThreePairs(out));
  // Image 1 of the sequence serves the three pairs: four extractions, three
  // matchings, all in this output's records folder.
  EXPECT_EQ(CountFiles(JoinPath(out, "records"), ".feat"), 4);
  EXPECT_EQ(CountFiles(JoinPath(out, "records"), ".match"), 3);
  const json& t = r.summary["timing"];
  EXPECT_EQ(t["extractions"], 4);
  EXPECT_EQ(t["matchings"], 3);
  EXPECT_EQ(t["pairs_not_measured"], 0);
  EXPECT_EQ(t["pairs_evaluated"], 3);
  ASSERT_TRUE(r.summary["time_per_pair_s"].is_number());
  EXPECT_NEAR(r.summary["time_per_pair_s"].get<double>(),
              (t["extract_s"].get<double>() + t["match_s"].get<double>()) / 3, 1e-12);
  // Every pair names what it used; the shared image under one key.
  ASSERT_EQ(r.pairs.size(), 3u);
  std::set<std::string> extract_keys;
  for (const json& p : r.pairs) {
    ASSERT_TRUE(p.contains("work")) << p.dump();
    EXPECT_EQ(p["work"]["extract"].size(), 2u);
    for (const auto& item : p["work"]["extract"].items()) extract_keys.insert(item.key());
    EXPECT_TRUE(p["time_wall_s"].is_number());
  }
  EXPECT_EQ(extract_keys.size(), 4u);

  // A resumed run reuses the records; its metrics are the same, and its
  // times are those measured for this output.
  const EvalResult again = RunHPatchesEval(ThreePairs(out));
  EXPECT_EQ(WithoutRunTimes(again.summary), WithoutRunTimes(r.summary));
  EXPECT_EQ(again.summary["timing"]["pairs_resumed"], 3);
  EXPECT_EQ(again.summary["timing"]["pairs_evaluated"], 0);
  EXPECT_EQ(again.summary["time_per_pair_s"], r.summary["time_per_pair_s"]);
  EXPECT_TRUE(again.summary["timing"]["wall_per_pair_s"].is_null());
}

// A second output filled from a warm shared cache computes nothing, gives
// the same metrics, and says its times were not measured, and where they
// came from.
TEST(RunEvalCache, WarmSharedCacheTimesAreNotMeasured) {
  ScopedTempDir dir;
  const std::string shared = JoinPath(dir.path(), "shared");
  HPatchesEvalOptions a = ThreePairs(JoinPath(dir.path(), "a"));
  a.cache_dir = shared;
  const EvalResult first = RunHPatchesEval(a);
  EXPECT_EQ(first.summary["timing"]["pairs_not_measured"], 0);
  EXPECT_EQ(CountFiles(shared, ".feat"), 4);
  EXPECT_EQ(CountFiles(JoinPath(dir.path(), "a"), ".feat"), 0);

  HPatchesEvalOptions b = ThreePairs(JoinPath(dir.path(), "b"));
  b.cache_dir = shared;
  const EvalResult second = RunHPatchesEval(b);
  EXPECT_EQ(WithoutRunTimes(second.summary)["H_error_ransac_mAA"],
            WithoutRunTimes(first.summary)["H_error_ransac_mAA"]);
  EXPECT_EQ(second.summary["mnum_matches"], first.summary["mnum_matches"]);
  EXPECT_TRUE(second.summary["time_per_pair_s"].is_null());
  EXPECT_TRUE(second.summary["time_extract_per_pair_s"].is_null());
  const json& t = second.summary["timing"];
  EXPECT_EQ(t["pairs_not_measured"], 3);
  ASSERT_EQ(t["not_measured_from"].size(), 1u);
  const std::string from = t["not_measured_from"][0];
  EXPECT_NE(from.find(fs::absolute(JoinPath(dir.path(), "a")).lexically_normal().string()),
            std::string::npos)
      << from;
  // The summary written to disk says the same.
  const json stored = json::parse(ReadFile(JoinPath(dir.path(), "b/summary.json")));
  EXPECT_TRUE(stored["time_per_pair_s"].is_null());
  EXPECT_EQ(stored["timing"]["pairs_not_measured"], 3);
}

TEST(RunEvalCache, NoCacheWritesNoEntriesAndOverwriteRecomputes) {
  ScopedTempDir dir;
  const std::string out = JoinPath(dir.path(), "out");
  HPatchesEvalOptions o = ThreePairs(out);
  o.no_cache = true;
  const EvalResult r = RunHPatchesEval(o);
  EXPECT_EQ(CountFiles(out, ".feat"), 0);
  EXPECT_EQ(CountFiles(out, ".match"), 0);
  EXPECT_EQ(r.summary["timing"]["extractions"], 4);  // still once per image
  o.cache_dir = "x";
  EXPECT_THROW(RunHPatchesEval(o), Error);

  // --overwrite: records and cache entries are recomputed, not read.
  const std::string out2 = JoinPath(dir.path(), "out2");
  HPatchesEvalOptions w = ThreePairs(out2);
  RunHPatchesEval(w);
  w.overwrite = true;
  std::map<std::string, fs::file_time_type> before;
  for (const auto& e : fs::recursive_directory_iterator(JoinPath(out2, "records"))) {
    if (e.path().extension() == ".feat") before[e.path().string()] = e.last_write_time();
  }
  ASSERT_EQ(before.size(), 4u);
  for (const auto& [path, time] : before) {
    fs::last_write_time(path, time - std::chrono::hours(1));
  }
  const EvalResult again = RunHPatchesEval(w);
  EXPECT_EQ(again.summary["timing"]["pairs_evaluated"], 3);
  for (const auto& [path, time] : before) {
    EXPECT_GT(fs::last_write_time(path), time - std::chrono::hours(1)) << path;
  }
}

// --jobs 2 on this machine: the threads per job fill the cores, and every
// worker runs with that LibTorch thread count (orb+nn matches in LibTorch).
TEST(RunEvalTiming, JobsTimesThreadsFillTheCores) {
  HPatchesEvalOptions o = ThreePairs("");
  o.jobs = 2;
  const EvalResult r = RunHPatchesEval(o);
  const json& t = r.summary["timing"];
  const int cores = CpuCores();
  EXPECT_EQ(t["jobs"], 2);
  EXPECT_EQ(t["threads_per_job"], std::max(1, cores / 2));
  EXPECT_EQ(t["torch_threads_observed"], std::max(1, cores / 2));
  EXPECT_EQ(t["machine"]["cores"], cores);
  EXPECT_GT(t["pairs_per_s"].get<double>(), 0.0);
  if (cores < 4) {
    o.threads = 2;
    EXPECT_THROW(RunHPatchesEval(o), Error);
  }
}

}  // namespace
}  // namespace citymatch
