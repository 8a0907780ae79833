#include "citymatch/eval/shard_merge.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/eval/eval_test_util.h"
#include "citymatch/eval/hpatches_benchmark.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

TEST(ParseShard, KOfN) {
  int k = -1, n = -1;
  ParseShard("0/1", &k, &n);
  EXPECT_EQ(k, 0);
  EXPECT_EQ(n, 1);
  ParseShard("3/4", &k, &n);
  EXPECT_EQ(k, 3);
  EXPECT_EQ(n, 4);
  for (const char* bad : {"", "1", "4/4", "-1/2", "1/0", "a/2", "1/2/3", "1 /2", "99999999999/2"}) {
    EXPECT_THROW(ParseShard(bad, &k, &n), Error) << bad;
  }
}

TEST(WithoutOutAndShard, DropsBothFormsKeepsTheRest) {
  const std::vector<std::string> args = {
      "--threads", "1",      "eval",    "hpatches", "--out",   "A",     "--shard=0/2",
      "--method",  "orb+nn", "--shard", "1/2",      "--out=B", "--viz", "2"};
  EXPECT_EQ(WithoutOutAndShard(args),
            (std::vector<std::string>{"--threads", "1", "eval", "hpatches", "--method", "orb+nn",
                                      "--viz", "2"}));
}

HPatchesEvalOptions FivePairs(const std::string& out) {
  HPatchesEvalOptions o;
  o.data_dir = std::string(CITYMATCH_SHARED_DIR) + "/data/hpatches";
  o.method = "orb+nn";
  o.ransac_th = 3.0;
  o.progress = false;
  o.out_dir = out;
  o.command = {"eval", "hpatches", "--method", "orb+nn"};
  return o;
}

// Two shards and their merge give the single-process result; a shard that
// lost a record is named with the pair, and once rerun (it resumes) merges.
TEST(ShardMerge, TwoShardsGiveTheSingleProcessResult) {
  ScopedTempDir dir;
  const EvalResult single = RunHPatchesEval(FivePairs(JoinPath(dir.path(), "single")));
  std::vector<std::string> shard_dirs;
  for (int k = 0; k < 2; ++k) {
    HPatchesEvalOptions o = FivePairs(JoinPath(dir.path(), "s" + std::to_string(k)));
    o.shard_index = k;
    o.shard_count = 2;
    const EvalResult r = RunHPatchesEval(o);
    EXPECT_EQ(r.summary["pairs_in_shard"], k == 0 ? 3 : 2);
    EXPECT_FALSE(FileExists(JoinPath(o.out_dir, "summary.json")));
    shard_dirs.push_back(o.out_dir);
  }
  const std::string merged = JoinPath(dir.path(), "merged");
  const std::vector<std::string> command = PrepareShardMerge(merged, shard_dirs);
  EXPECT_EQ(command, FivePairs("").command);
  // What the merge command then runs: the eval over the copied records.
  HPatchesEvalOptions m = FivePairs(merged);
  const EvalResult r = RunHPatchesEval(m);
  EXPECT_EQ(r.summary["timing"]["pairs_resumed"], 5);
  EXPECT_EQ(r.summary["timing"]["pairs_evaluated"], 0);
  EXPECT_EQ(WithoutRunTimes(r.summary).dump(), WithoutRunTimes(single.summary).dump());
  ASSERT_EQ(r.pairs.size(), single.pairs.size());
  for (size_t i = 0; i < r.pairs.size(); ++i) {
    EXPECT_EQ(WithoutRunTimes(r.pairs[i]).dump(), WithoutRunTimes(single.pairs[i]).dump()) << i;
  }

  // Shard 1 killed before its last pair: the merge names it.
  fs::path record;
  for (const auto& e : fs::recursive_directory_iterator(JoinPath(shard_dirs[1], "records"))) {
    if (e.path().filename() == "3.json") record = e.path();
  }
  ASSERT_FALSE(record.empty());
  fs::remove(record);
  try {
    PrepareShardMerge(JoinPath(dir.path(), "merged2"), shard_dirs);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(
        std::string(e.what()).find("shard 1/2 (" + shard_dirs[1] + "): 1 of its pairs missing: 3"),
        std::string::npos)
        << e.what();
  }
  HPatchesEvalOptions again = FivePairs(shard_dirs[1]);
  again.shard_index = 1;
  again.shard_count = 2;
  const EvalResult rerun = RunHPatchesEval(again);
  EXPECT_EQ(rerun.summary["timing"]["pairs_evaluated"], 1);
  EXPECT_EQ(rerun.summary["timing"]["pairs_resumed"], 1);
  PrepareShardMerge(JoinPath(dir.path(), "merged2"), shard_dirs);
  const EvalResult r2 = RunHPatchesEval(FivePairs(JoinPath(dir.path(), "merged2")));
  EXPECT_EQ(WithoutRunTimes(r2.summary).dump(), WithoutRunTimes(single.summary).dump());

  // Not all shards, a shard twice, shards of another run: errors.
  EXPECT_THROW(PrepareShardMerge(JoinPath(dir.path(), "m3"), {shard_dirs[0]}), Error);
  EXPECT_THROW(PrepareShardMerge(JoinPath(dir.path(), "m3"), {shard_dirs[0], shard_dirs[0]}),
               Error);
  HPatchesEvalOptions other = FivePairs(JoinPath(dir.path(), "other"));
  other.method = "akaze+nn";
  other.shard_index = 1;
  other.shard_count = 2;
  other.max_pairs = 2;
  RunHPatchesEval(other);
  EXPECT_THROW(PrepareShardMerge(JoinPath(dir.path(), "m3"), {shard_dirs[0], other.out_dir}),
               Error);
  EXPECT_THROW(PrepareShardMerge(JoinPath(dir.path(), "m3"), {JoinPath(dir.path(), "single")}),
               Error);
}

TEST(MpiShardPack, RoundTripAndPathsStayInside) {
  ScopedTempDir tmp;
  const std::string a = JoinPath(tmp.path(), "a"), b = JoinPath(tmp.path(), "b");
  CreateDirectories(JoinPath(a, "records/k1/cache"));
  WriteFileAtomic(JoinPath(a, "shard.json"), "{\"shard\": 1}\n");
  WriteFileAtomic(JoinPath(a, "records/k1/config.txt"), "cfg\n");
  WriteFileAtomic(JoinPath(a, "records/k1/3.json"), "{\"record\": 3}\n");
  WriteFileAtomic(JoinPath(a, "records/k1/cache/x.feat"), "features");
  UnpackShardFolder(PackShardFolder(a), b);
  EXPECT_EQ(ReadFile(JoinPath(b, "shard.json")), "{\"shard\": 1}\n");
  EXPECT_EQ(ReadFile(JoinPath(b, "records/k1/3.json")), "{\"record\": 3}\n");
  EXPECT_EQ(ReadFile(JoinPath(b, "records/k1/config.txt")), "cfg\n");
  EXPECT_FALSE(FileExists(JoinPath(b, "records/k1/cache/x.feat")));  // the cache stays
  EXPECT_THROW(UnpackShardFolder("{\"../x\": \"y\"}", b), Error);
  EXPECT_THROW(UnpackShardFolder("{\"/etc/x\": \"y\"}", b), Error);
  EXPECT_THROW(UnpackShardFolder("[1]", b), Error);
  EXPECT_THROW(UnpackShardFolder("{\"a\": 1}", b), Error);
  EXPECT_THROW(UnpackShardFolder("not json", b), Error);
}

}  // namespace
}  // namespace citymatch
