// `--shard K/N` + `citymatch merge` give what one process writes, for every
// eval (summary and pair lines equal but for the times; the plot too).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "citymatch/apps/cli_test_util.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/core/test_util.h"
#include "citymatch/eval/eval_test_util.h"

namespace citymatch {
namespace {

using nlohmann::json;

const std::string kData = std::string(CITYMATCH_SHARED_DIR) + "/data/";

std::vector<json> PairLines(const std::string& dir) {
  std::vector<json> lines;
  for (const std::string& l : SplitLines(ReadFile(JoinPath(dir, "pairs.jsonl")))) {
    if (!l.empty()) lines.push_back(WithoutRunTimes(json::parse(l)));
  }
  return lines;
}

void ExpectShardsMergeToTheSingleRun(const std::string& eval_args) {
  ScopedTempDir tmp;
  const std::string single = JoinPath(tmp.path(), "single");
  RunResult r = RunCitymatch("-q " + eval_args + " --out " + single);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::string shards;
  for (int k = 0; k < 2; ++k) {
    const std::string dir = JoinPath(tmp.path(), "shard" + std::to_string(k));
    r = RunCitymatch("-q " + eval_args + " --shard " + std::to_string(k) + "/2 --out " + dir);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("shard " + std::to_string(k) + "/2: "), std::string::npos)
        << r.output;
    EXPECT_FALSE(FileExists(JoinPath(dir, "summary.json")));
    shards += " " + dir;
  }
  const std::string merged = JoinPath(tmp.path(), "merged");
  // Half the shards: refused, naming the one that is missing.
  r = RunCitymatch("-q merge " + merged + " " + JoinPath(tmp.path(), "shard1"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("shard 0/2: not given"), std::string::npos) << r.output;
  r = RunCitymatch("-q merge " + merged + shards);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const json a = json::parse(ReadFile(JoinPath(single, "summary.json")));
  const json b = json::parse(ReadFile(JoinPath(merged, "summary.json")));
  EXPECT_EQ(WithoutRunTimes(a).dump(), WithoutRunTimes(b).dump());
  EXPECT_EQ(b["timing"]["pairs_evaluated"], 0);  // all from the shards
  EXPECT_EQ(PairLines(single), PairLines(merged));
  EXPECT_TRUE(FileExists(JoinPath(merged, "error_curve.png")));
}

TEST(CommandMerge, HPatches) {
  ExpectShardsMergeToTheSingleRun("eval hpatches --data " + kData +
                                  "hpatches --method orb+nn --max-pairs 4 --ransac-th 3");
}

TEST(CommandMerge, MegaDepth1500) {
  ExpectShardsMergeToTheSingleRun("eval megadepth1500 --data " + kData +
                                  "temple_md1500 --method orb+nn --resize 640 --max-pairs 4");
}

TEST(CommandMerge, Tum) {
  ExpectShardsMergeToTheSingleRun("eval tum --data " + kData +
                                  "tum_facade --pairs pairs_offline.txt --method orb+nn "
                                  "--max-pairs 3 --ransac-th 8");
}

TEST(CommandMerge, BadShardOption) {
  ScopedTempDir tmp;
  for (const char* bad : {"2/2", "x", "1/0"}) {
    const RunResult r = RunCitymatch("eval hpatches --data " + kData + "hpatches --method orb+nn " +
                                     "--shard " + bad + " --out " + tmp.path());
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("--shard: expected K/N"), std::string::npos) << r.output;
  }
}

}  // namespace
}  // namespace citymatch
