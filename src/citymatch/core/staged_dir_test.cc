#include "citymatch/core/staged_dir.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <stdexcept>

#include "citymatch/core/hash.h"
#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

size_t Entries(const std::string& dir) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().empty() ? 0 : 1;
  return n;
}

TEST(StagedDir, CommitReplacesFilesAndWholeFolders) {
  ScopedTempDir tmp;
  tmp.Write("summary.json", "old summary");
  tmp.Write("pairs.jsonl", "old pairs");
  tmp.Write("viz/pair_0000.png", "old 0");
  tmp.Write("viz/pair_0001.png", "old 1");
  tmp.Write("records/keep.json", "record");
  {
    StagedDir staged(tmp.path());
    WriteFileAtomic(JoinPath(staged.path(), "pairs.jsonl"), "new pairs");
    WriteFileAtomic(JoinPath(staged.path(), "viz/pair_0000.png"), "new 0");
    WriteFileAtomic(JoinPath(staged.path(), "summary.json"), "new summary");
    // Nothing visible before the commit.
    EXPECT_EQ(ReadFile(JoinPath(tmp.path(), "pairs.jsonl")), "old pairs");
    staged.Commit({"summary.json"});
  }
  EXPECT_EQ(ReadFile(JoinPath(tmp.path(), "summary.json")), "new summary");
  EXPECT_EQ(ReadFile(JoinPath(tmp.path(), "pairs.jsonl")), "new pairs");
  EXPECT_EQ(ReadFile(JoinPath(tmp.path(), "viz/pair_0000.png")), "new 0");
  // The earlier run's second picture does not stay beside the new one.
  EXPECT_FALSE(fs::exists(JoinPath(tmp.path(), "viz/pair_0001.png")));
  EXPECT_EQ(ReadFile(JoinPath(tmp.path(), "records/keep.json")), "record");
  // summary.json, pairs.jsonl, viz, records: no staging or old folder left.
  EXPECT_EQ(Entries(tmp.path()), 4u);
}

TEST(StagedDir, AFailedResultLeavesTheEarlierOutputs) {
  ScopedTempDir tmp;
  tmp.Write("summary.json", "old summary");
  tmp.Write("pairs.jsonl", "old pairs");
  try {
    StagedDir staged(tmp.path());
    WriteFileAtomic(JoinPath(staged.path(), "pairs.jsonl"), "new pairs");
    throw std::runtime_error("the plot failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_EQ(ReadFile(JoinPath(tmp.path(), "summary.json")), "old summary");
  EXPECT_EQ(ReadFile(JoinPath(tmp.path(), "pairs.jsonl")), "old pairs");
  EXPECT_EQ(Entries(tmp.path()), 2u);  // the staging folder is gone
}

TEST(StagedDir, LeftoversOfKilledRunsAreRemoved) {
  ScopedTempDir tmp;
  // No process has this id (above any pid_max), so the run is gone.
  tmp.Write(".staging-999999999-1/pairs.jsonl", "half");
  tmp.Write(".viz.old-999999999-2/pair_0000.png", "old");
  tmp.Write(".staging-" + std::to_string(::getpid()) + "-3/x", "a live run's");
  tmp.Write("summary.json", "kept");
  StagedDir staged(tmp.path());
  EXPECT_FALSE(fs::exists(JoinPath(tmp.path(), ".staging-999999999-1")));
  EXPECT_FALSE(fs::exists(JoinPath(tmp.path(), ".viz.old-999999999-2")));
  EXPECT_TRUE(fs::exists(JoinPath(tmp.path(), ".staging-" + std::to_string(::getpid()) + "-3")));
  EXPECT_TRUE(fs::exists(JoinPath(tmp.path(), "summary.json")));
}

TEST(StagedDir, OutputFolderThatIsAFileIsAnError) {
  ScopedTempDir tmp;
  const std::string file = tmp.Write("out", "a file");
  ExpectErrorContaining([&] { StagedDir staged(file); }, {file, "not a folder"});
}

TEST(FileHashCache, HashesContentOncePerPath) {
  ScopedTempDir tmp;
  const std::string a = tmp.Write("a.png", "first content");
  EXPECT_EQ(HashFileHex(a), HashHex("first content"));
  FileHashCache cache;
  const std::string h = cache.Of(a);
  EXPECT_EQ(h, HashHex("first content"));
  WriteFileAtomic(a, "second content");
  EXPECT_EQ(cache.Of(a), h);  // cached for the run
  FileHashCache next_run;
  EXPECT_EQ(next_run.Of(a), HashHex("second content"));
  ExpectErrorContaining([&] { HashFileHex(JoinPath(tmp.path(), "missing.png")); }, {"missing.png"});
}

TEST(FileUtil, CreateDirectoriesOverAFileNamesIt) {
  ScopedTempDir tmp;
  const std::string file = tmp.Write("out", "a file");
  ExpectErrorContaining([&] { CreateDirectories(JoinPath(file, "sub")); }, {"out"});
  ExpectErrorContaining([&] { WriteFileAtomic(JoinPath(file, "x.json"), "{}"); }, {"out"});
  ExpectErrorContaining([&] { CheckOutputFolder(file, "synth --out"); },
                        {"synth --out", file, "not a folder"});
}

}  // namespace
}  // namespace citymatch
