// End-to-end tests of the citymatch binary: bad options and inputs exit 1
// with a message naming the option or file, and earlier outputs survive.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

#include "citymatch/apps/cli_test_util.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

// Exit 1 (a user error, not an internal one) with every piece in the output.
void ExpectUserError(const std::string& args, const std::vector<std::string>& pieces) {
  const RunResult r = RunCitymatch(args);
  EXPECT_EQ(r.exit_code, 1) << args << "\n" << r.output;
  EXPECT_EQ(r.output.find("internal error"), std::string::npos) << args << "\n" << r.output;
  for (const std::string& p : pieces) {
    EXPECT_NE(r.output.find(p), std::string::npos) << "missing '" << p << "' for " << args << "\n"
                                                   << r.output;
  }
}

const std::string kTum = std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade";

TEST(CliOptions, NumbersOutOfRangeNameTheOption) {
  const std::string eval =
      "eval tum --data " + kTum + " --pairs pairs_offline.txt --method oracle ";
  ExpectUserError(eval + "--jobs 0", {"--jobs: must be >= 1, got 0"});
  ExpectUserError(eval + "--resize -5", {"--resize: must be >= 0, got -5"});
  ExpectUserError(eval + "--pnp-iterations -5", {"--pnp-iterations"});
  ExpectUserError(eval + "--max-pairs -1", {"--max-pairs"});
  ExpectUserError(eval + "--viz -2", {"--viz"});
  ExpectUserError(eval + "--render-rounds 0", {"--render-rounds"});
  ExpectUserError(eval + "--prior-noise -1 2", {"--prior-noise"});
  ExpectUserError("eval hpatches --data x --method orb+nn --jobs -3", {"--jobs"});
  ExpectUserError("synth --procedural --out x --min-coverage 2", {"--min-coverage"});
  ExpectUserError("synth --procedural --out x --max-pairs -1", {"--max-pairs"});
  ExpectUserError("pairs --facades x --cameras y --out z --max-distance -1", {"--max-distance"});
  ExpectUserError("pairs --facades x --cameras y --out z --min-visible 1.5", {"--min-visible"});
  ExpectUserError("bench extract --method orb+nn --repeat 0", {"--repeat"});
  ExpectUserError("bench match --method orb+nn --keypoints -1", {"--keypoints"});
  ExpectUserError("bench render --size 0", {"--size"});
  ExpectUserError("demo --max-pairs -1", {"--max-pairs"});
  ExpectUserError("--threads -2 methods", {"--threads"});
  ExpectUserError("localize --facades x --image a.png --camera c.json --min-inliers -1",
                  {"--min-inliers"});
  ExpectUserError("localize --facades x --image a.png --camera c.json --max-center-std 0",
                  {"--max-center-std"});
}

TEST(CliOutputs, SynthOutThatIsAFileIsAClearError) {
  ScopedTempDir tmp;
  const std::string file = tmp.Write("not_a_folder", "x");
  ExpectUserError("synth --procedural --out " + file, {"synth --out", file, "not a folder"});
  EXPECT_EQ(ReadFile(file), "x");
}

TEST(CliOutputs, PairsWithoutCamerasKeepsTheEarlierPairsFile) {
  ScopedTempDir tmp;
  const std::string cameras = tmp.Write("cameras.txt", "# no cameras\n");
  const std::string out = tmp.Write("pairs.txt", "earlier selection\n");
  ExpectUserError("pairs --facades " + kTum + " --cameras " + cameras + " --out " + out,
                  {cameras, "no camera lines", out});
  EXPECT_EQ(ReadFile(out), "earlier selection\n");
}

TEST(CliOutputs, SynthWithEveryPairSkippedKeepsTheEarlierDataset) {
  ScopedTempDir tmp;
  const std::string out = JoinPath(tmp.path(), "synth");
  tmp.Write("synth/pairs.txt", "earlier pairs\n");
  tmp.Write("synth/texture_coords.json", "{\"earlier\": 1}\n");
  // No facade covers the whole image: every pair is skipped.
  const std::string pairs = JoinPath(kTum, "pairs_offline.txt");
  ExpectUserError("synth --from " + pairs + " --out " + out + " --min-coverage 1",
                  {pairs, "no pair rendered", out});
  EXPECT_EQ(ReadFile(JoinPath(out, "pairs.txt")), "earlier pairs\n");
  EXPECT_EQ(ReadFile(JoinPath(out, "texture_coords.json")), "{\"earlier\": 1}\n");
}

TEST(CliOutputs, CompareOverflowingNumberNamesTheSummary) {
  ScopedTempDir tmp;
  const std::string summary = tmp.Write("run/summary.json", "{\"auc_R@1deg\": 1e999}\n");
  ExpectUserError("compare " + JoinPath(tmp.path(), "run"), {summary});
  tmp.Write("run/summary.json", "{\"benchmark\": \"kitti\", \"auc_R@1deg\": 0.5}\n");
  ExpectUserError("compare " + JoinPath(tmp.path(), "run"), {summary, "unknown benchmark"});
  tmp.Write("run/summary.json", "{\"benchmark\": \"tum\", \"auc_R@1deg\": \"high\"}\n");
  ExpectUserError("compare " + JoinPath(tmp.path(), "run"), {summary, "auc_R@1deg"});
}

TEST(CliOutputs, EvalOfAnotherMethodIntoAnExistingOutIsRefused) {
  ScopedTempDir tmp;
  const std::string out = JoinPath(tmp.path(), "out");
  const std::string eval = "eval tum --data " + kTum +
                           " --pairs pairs_offline.txt --max-pairs 1 --cache-dir '' --out " + out;
  RunResult r = RunCitymatch(eval + " --method oracle");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string summary = ReadFile(JoinPath(out, "summary.json"));
  const std::string pairs = ReadFile(JoinPath(out, "pairs.jsonl"));
  ExpectUserError(eval + " --method orb+nn", {out, "method: 'orb+nn'", "'oracle'", "--overwrite"});
  EXPECT_EQ(ReadFile(JoinPath(out, "summary.json")), summary);
  EXPECT_EQ(ReadFile(JoinPath(out, "pairs.jsonl")), pairs);
  // Other settings of the same method are another configuration too.
  ExpectUserError(eval + " --method oracle --ransac-th 4", {out, "th=4"});
  r = RunCitymatch(eval + " --method oracle");  // the same configuration resumes
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = RunCitymatch(eval + " --method orb+nn --overwrite");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(ReadFile(JoinPath(out, "summary.json")).find("\"method\": \"orb+nn\""),
            std::string::npos);
}

}  // namespace
}  // namespace citymatch
