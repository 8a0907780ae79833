#include "citymatch/eval/pair_runner.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

std::string FreshDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("citymatch_pair_runner_" + name);
  fs::remove_all(p);
  return p.string();
}

TEST(RunPairs, RecordsInIndexOrderForAnyNumberOfJobs) {
  auto eval = [](int i) { return nlohmann::json{{"i", i}, {"sq", i * i}}; };
  PairRunnerOptions o;
  o.progress = false;
  o.jobs = 1;
  const auto a = RunPairs(50, eval, o);
  o.jobs = 4;
  const auto b = RunPairs(50, eval, o);
  ASSERT_EQ(a.size(), 50u);
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(a[i]["i"], i);
    EXPECT_EQ(a[i], b[i]);
  }
}

TEST(RunPairs, ResumesFromStoredRecordsOfTheSameConfigOnly) {
  const std::string dir = FreshDir("resume");
  std::atomic<int> calls{0};
  auto eval = [&](int i) {
    ++calls;
    return nlohmann::json{{"i", i}};
  };
  PairRunnerOptions o;
  o.out_dir = dir;
  o.config = "A";
  o.progress = false;
  RunPairs(10, eval, o);
  EXPECT_EQ(calls, 10);
  RunPairs(10, eval, o);
  EXPECT_EQ(calls, 10);  // all reused
  o.config = "B";
  RunPairs(10, eval, o);
  EXPECT_EQ(calls, 20);  // another configuration: nothing reused
  o.config = "A";
  o.overwrite = true;
  RunPairs(10, eval, o);
  EXPECT_EQ(calls, 30);
}

TEST(RunPairs, FirstErrorStopsAndIsRethrown) {
  PairRunnerOptions o;
  o.progress = false;
  o.jobs = 2;
  auto eval = [](int i) -> nlohmann::json {
    if (i == 3) ThrowError("pair 3 is bad");
    return nlohmann::json{{"i", i}};
  };
  try {
    RunPairs(20, eval, o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pair 3 is bad"), std::string::npos);
  }
}

}  // namespace
}  // namespace citymatch

namespace citymatch {
namespace {

TEST(RunPairs, ARecordWhoseInputsChangedIsRecomputed) {
  const std::string dir = FreshDir("inputs");
  std::atomic<int> calls{0};
  auto eval = [&](int i) {
    ++calls;
    return nlohmann::json{{"i", i}};
  };
  std::vector<std::string> keys = {"a", "b", "c"};
  PairRunnerOptions o;
  o.out_dir = dir;
  o.config = "A";
  o.progress = false;
  o.input_key = [&](int i) { return keys[i]; };
  RunPairs(3, eval, o);
  EXPECT_EQ(calls, 3);
  keys[1] = "b, edited";
  RunPairs(3, eval, o);
  EXPECT_EQ(calls, 4);  // only pair 1
  RunPairs(3, eval, o);
  EXPECT_EQ(calls, 4);  // stored under its new key
}

}  // namespace
}  // namespace citymatch
