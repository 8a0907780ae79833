#include "citymatch/eval/eval_outputs.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "citymatch/core/test_util.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/eval/tum_benchmark.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<fs::path> RecordDirs(const std::string& out) {
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(JoinPath(out, "records"))) {
    if (e.is_directory()) dirs.push_back(e.path());
  }
  return dirs;
}

json StoredRecord(const fs::path& dir, int i) {
  return json::parse(ReadFile((dir / (std::to_string(i) + ".json")).string()));
}

TEST(CheckOutputDir, RefusesAnotherConfigurationNamingFolderAndDifference) {
  ScopedTempDir tmp;
  const json mine = RunConfigJson("tum", "orb+nn", "orb+nn|resize=1600", "estimator=opencv|th=10");
  const json theirs =
      RunConfigJson("tum", "sift+flann", "sift+flann|resize=1600", "estimator=opencv|th=10");
  CheckOutputDir(tmp.path(), mine, false);  // empty folder
  tmp.Write("summary.json", json{{"run_config", theirs}}.dump());
  ExpectErrorContaining(
      [&] { CheckOutputDir(tmp.path(), mine, false); },
      {tmp.path(), "another configuration", "method: 'orb+nn'", "'sift+flann'", "--overwrite"});
  CheckOutputDir(tmp.path(), mine, true);
  // Same method, other thresholds: the differing setting is named.
  const json other_th =
      RunConfigJson("tum", "orb+nn", "orb+nn|resize=1600", "estimator=opencv|th=4");
  tmp.Write("summary.json", json{{"run_config", other_th}}.dump());
  ExpectErrorContaining([&] { CheckOutputDir(tmp.path(), mine, false); },
                        {"protocol: 'th=10' in this run, 'th=4'"});
  // A summary of an earlier version (no run_config): method and benchmark.
  tmp.Write("summary.json", json{{"method", "sift+flann"}, {"benchmark", "tum"}}.dump());
  ExpectErrorContaining([&] { CheckOutputDir(tmp.path(), mine, false); }, {"method", "sift+flann"});
}

TEST(CheckOutputDir, RefusesRecordsOfAnotherConfiguration) {
  ScopedTempDir tmp;
  const json mine = RunConfigJson("hpatches", "orb+nn", "orb+nn|a", "th=1");
  tmp.Write("records/" + RunConfigKey(mine) + "/0.json", "{}");
  CheckOutputDir(tmp.path(), mine, false);  // its own records: a resume
  tmp.Write("records/0123456789abcdef/config.txt", "hpatches|sift+flann|a|th=1\n");
  ExpectErrorContaining([&] { CheckOutputDir(tmp.path(), mine, false); },
                        {tmp.path(), "records", "'orb+nn' in this run, 'sift+flann'"});
}

TEST(CommitEvalOutputs, SummaryCarriesThePairsChecksumAndAFailureKeepsTheOldResult) {
  ScopedTempDir tmp;
  json summary = {{"method", "a"}};
  CommitEvalOutputs(tmp.path(), &summary, {json{{"i", 0}}}, [](const std::string& dir) {
    WriteFileAtomic(JoinPath(dir, "error_curve.png"), "plot a");
  });
  const std::string summary_file = JoinPath(tmp.path(), "summary.json");
  const std::string pairs_file = JoinPath(tmp.path(), "pairs.jsonl");
  const std::string old_summary = ReadFile(summary_file);
  const std::string old_pairs = ReadFile(pairs_file);
  EXPECT_EQ(json::parse(old_summary)["pairs_checksum"], PairsChecksum(old_pairs));
  CheckPairsChecksum(json::parse(old_summary), old_pairs, summary_file, pairs_file);

  json next = {{"method", "a"}, {"num_pairs", 2}};
  EXPECT_THROW(CommitEvalOutputs(tmp.path(), &next, {json{{"i", 0}}, json{{"i", 1}}},
                                 [](const std::string& dir) {
                                   WriteFileAtomic(JoinPath(dir, "error_curve.png"), "plot b");
                                   ThrowError("plot failed");
                                 }),
               Error);
  EXPECT_EQ(ReadFile(summary_file), old_summary);
  EXPECT_EQ(ReadFile(pairs_file), old_pairs);
  EXPECT_EQ(ReadFile(JoinPath(tmp.path(), "error_curve.png")), "plot a");

  // An interruption between the renames leaves new pairs beside the old
  // summary: the checksum tells.
  ExpectErrorContaining(
      [&] {
        CheckPairsChecksum(json::parse(old_summary), old_pairs + "{\"i\": 1}\n", summary_file,
                           pairs_file);
      },
      {pairs_file, "does not match", summary_file});
}

// A procedural street (seed layout) in a folder of its own, so a test may
// edit its files.
std::string StreetCopy(const std::string& name) {
  const std::string dir = FreshTempDir("eval_outputs", name);
  SynthProceduralOptions o;
  o.out_dir = dir;
  o.seed = 3;
  SynthesizeProcedural(o);
  return dir;
}

TumEvalOptions Options(const std::string& data, const std::string& out) {
  TumEvalOptions o;
  o.data_dir = data;
  o.method = "oracle";
  o.max_pairs = 2;
  o.out_dir = out;
  o.cache_dir = "";
  o.jobs = 1;
  o.progress = false;
  return o;
}

TEST(TumEvalOutputs, OneConfigurationPerFolderAndChangedInputsAreRecomputed) {
  const std::string data = StreetCopy("street");
  ScopedTempDir tmp;
  const std::string out = JoinPath(tmp.path(), "out");
  TumEvalOptions o = Options(data, out);
  RunTumEval(o);
  ASSERT_EQ(RecordDirs(out).size(), 1u);
  const fs::path records = RecordDirs(out)[0];
  const json r0 = StoredRecord(records, 0), r1 = StoredRecord(records, 1);

  // The first pairs of a run resume into the longer run (same folder).
  o.max_pairs = 3;
  EXPECT_EQ(RunTumEval(o).summary["num_pairs"], 3);
  EXPECT_EQ(StoredRecord(records, 0), r0);
  const json r2 = StoredRecord(records, 2);

  // A changed camera image: the records of its pairs are recomputed, the
  // others reused.
  const std::vector<TumPair> pairs = ReadTumPairs(JoinPath(data, "pairs.txt"));
  ASSERT_EQ(pairs[0].image_path, pairs[1].image_path);
  ASSERT_NE(pairs[0].image_path, pairs[2].image_path);
  const std::string image = JoinPath(data, pairs[0].image_path);
  cv::Mat rgb = LoadImageRGB(image);
  rgb.at<cv::Vec3b>(0, 0) = cv::Vec3b(rgb.at<cv::Vec3b>(0, 0)[0] ^ 0xff, 0, 0);
  WriteImageRGB(image, rgb);
  RunTumEval(o);
  EXPECT_NE(StoredRecord(records, 0)["_inputs"], r0["_inputs"]);
  EXPECT_NE(StoredRecord(records, 1)["_inputs"], r1["_inputs"]);
  EXPECT_EQ(StoredRecord(records, 2)["_inputs"], r2["_inputs"]);
  // texture_coords.json is an input of every pair.
  WriteFileAtomic(JoinPath(data, "texture_coords.json"),
                  ReadFile(JoinPath(data, "texture_coords.json")) + "\n");
  RunTumEval(o);
  EXPECT_NE(StoredRecord(records, 2)["_inputs"], r2["_inputs"]);

  // Another method into the same folder: refused, the result untouched.
  const std::string summary = ReadFile(JoinPath(out, "summary.json"));
  o.method = "orb+nn";
  ExpectErrorContaining([&] { RunTumEval(o); }, {out, "method: 'orb+nn'", "'oracle'"});
  EXPECT_EQ(ReadFile(JoinPath(out, "summary.json")), summary);
  // --overwrite replaces it, records of the other configuration included.
  o.overwrite = true;
  const EvalResult r = RunTumEval(o);
  EXPECT_EQ(json::parse(ReadFile(JoinPath(out, "summary.json")))["method"], "orb+nn");
  EXPECT_EQ(RecordDirs(out).size(), 1u);
  EXPECT_NE(RecordDirs(out)[0], records);
  EXPECT_EQ(r.summary["run_config"]["method"], "orb+nn");
  fs::remove_all(data);
}

TEST(TumEvalOutputs, AFailedRunLeavesThePreviousOutputs) {
  const std::string data = StreetCopy("street_fail");
  ScopedTempDir tmp;
  const std::string out = JoinPath(tmp.path(), "out");
  TumEvalOptions o = Options(data, out);
  o.write_extra = [](const EvalResult&, const std::string& dir) {
    WriteFileAtomic(JoinPath(dir, "error_curve.png"), "first plot");
  };
  RunTumEval(o);
  const std::string summary = ReadFile(JoinPath(out, "summary.json"));
  const std::string pairs = ReadFile(JoinPath(out, "pairs.jsonl"));
  o.max_pairs = 3;
  o.write_extra = [](const EvalResult&, const std::string& dir) {
    WriteFileAtomic(JoinPath(dir, "error_curve.png"), "second plot");
    ThrowError("cannot draw");
  };
  EXPECT_THROW(RunTumEval(o), Error);
  EXPECT_EQ(ReadFile(JoinPath(out, "summary.json")), summary);
  EXPECT_EQ(ReadFile(JoinPath(out, "pairs.jsonl")), pairs);
  EXPECT_EQ(ReadFile(JoinPath(out, "error_curve.png")), "first plot");
  fs::remove_all(data);
}

}  // namespace
}  // namespace citymatch
