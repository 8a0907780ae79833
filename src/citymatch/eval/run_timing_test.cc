#include "citymatch/eval/run_timing.h"

#include <gtest/gtest.h>

#include <thread>

#include "citymatch/cache/work_ledger.h"
#include "citymatch/core/error.h"
#include "citymatch/nn/torch_threads.h"

namespace citymatch {
namespace {

using nlohmann::json;

TEST(ResolveRunThreads, JobsTimesThreadsNeverExceedTheCores) {
  // Unset: a network gets every core for one pair, a classical method one
  // pair per core.
  EXPECT_EQ(ResolveRunThreads(0, 0, 2, true).jobs, 1);
  EXPECT_EQ(ResolveRunThreads(0, 0, 2, true).threads, 2);
  EXPECT_EQ(ResolveRunThreads(0, 0, 8, false).jobs, 8);
  EXPECT_EQ(ResolveRunThreads(0, 0, 8, false).threads, 1);
  // One given: the other is what the cores leave.
  EXPECT_EQ(ResolveRunThreads(2, 0, 2, true).threads, 1);
  EXPECT_EQ(ResolveRunThreads(3, 0, 8, true).threads, 2);
  EXPECT_EQ(ResolveRunThreads(0, 4, 8, false).jobs, 2);
  EXPECT_EQ(ResolveRunThreads(0, 4, 8, true).jobs, 1);
  // Both given and within the cores.
  EXPECT_EQ(ResolveRunThreads(2, 3, 8, true).jobs, 2);
  EXPECT_EQ(ResolveRunThreads(2, 3, 8, true).threads, 3);
  for (int jobs = 0; jobs <= 16; ++jobs) {
    for (int threads = 0; threads <= 16; ++threads) {
      for (int cores : {1, 2, 16}) {
        try {
          const RunThreads r = ResolveRunThreads(jobs, threads, cores, jobs % 2 == 0);
          EXPECT_LE(r.jobs * r.threads, cores) << jobs << " " << threads << " " << cores;
          EXPECT_GE(r.jobs, 1);
          EXPECT_GE(r.threads, 1);
        } catch (const Error&) {
          EXPECT_GT(std::max(jobs, 1) * std::max(threads, 1), cores);
        }
      }
    }
  }
  try {
    ResolveRunThreads(2, 2, 2, true);
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--jobs 2 x --threads 2 = 4 threads exceed the 2 cores"),
              std::string::npos)
        << e.what();
  }
}

// The count holds on worker threads started inside the scope (each pair runs
// on one), and is restored afterwards.
TEST(ScopedRunThreads, WorkersSeeTheCount) {
  const int before = TorchThreads();
  for (int n : {1, 2}) {
    const ScopedRunThreads scoped(n);
    int seen = 0;
    std::thread worker([&] { seen = TorchThreads(); });
    worker.join();
    EXPECT_EQ(seen, n);
    EXPECT_EQ(TorchThreads(), n);
  }
  EXPECT_EQ(TorchThreads(), before);
}

json Ledger(json extract, json match, double own = 0.0, json elsewhere = json::array()) {
  return {{"extract", extract}, {"match", match}, {"own_s", own}, {"elsewhere", elsewhere}};
}

// Four pairs sharing image "a": its extraction counts once.
TEST(AddTimingFields, SharedWorkCountedOnce) {
  std::vector<json> records;
  for (int i = 0; i < 4; ++i) {
    const std::string other = "b" + std::to_string(i);
    records.push_back({{"work", Ledger({{"a", 2.0}, {other, 0.5}}, {{"m" + other, 0.25}})},
                       {"time_wall_s", 1.0 + i}});
  }
  RunTimingFacts facts;
  facts.stats.evaluated = 4;
  facts.stats.wall_s = 8.0;
  facts.threads = {2, 1};
  facts.torch_threads_observed = 1;
  json s;
  AddTimingFields(records, facts, &s);
  EXPECT_DOUBLE_EQ(s["time_extract_per_pair_s"].get<double>(), (2.0 + 4 * 0.5) / 4);
  EXPECT_DOUBLE_EQ(s["time_match_per_pair_s"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(s["time_per_pair_s"].get<double>(), (2.0 + 2.0 + 1.0) / 4);
  const json& t = s["timing"];
  EXPECT_EQ(t["extractions"], 5);
  EXPECT_EQ(t["matchings"], 4);
  EXPECT_EQ(t["pairs_not_measured"], 0);
  EXPECT_FALSE(t.contains("not_measured_from"));
  EXPECT_DOUBLE_EQ(t["wall_per_pair_s"].get<double>(), 2.0);
  EXPECT_DOUBLE_EQ(t["pairs_per_s"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(t["mean_pair_wall_s"].get<double>(), 2.5);
  EXPECT_EQ(t["jobs"], 2);
  EXPECT_EQ(t["threads_per_job"], 1);
  EXPECT_EQ(t["torch_threads_observed"], 1);
  EXPECT_GE(t["machine"]["cores"].get<int>(), 1);
  EXPECT_TRUE(t["machine"]["cpu"].is_string());
  for (const char* k : {"citymatch", "build", "opencv", "libtorch"}) {
    EXPECT_TRUE(t["versions"][k].is_string()) << k;
  }
}

// Work from another run's cache, or records without a ledger: the per-pair
// times are left out, and the summary says for how many pairs and from where.
TEST(AddTimingFields, WorkFromElsewhereIsNotReportedAsMeasured) {
  std::vector<json> records = {
      {{"work", Ledger({{"a", 2.0}}, {{"m", 0.5}})}},
      {{"work", Ledger({{"a", nullptr}}, {{"m2", nullptr}}, 0.0, {"OUT1 (abc)"})}},
      {{"index", 2}},  // no ledger (an older record)
  };
  RunTimingFacts facts;
  json s;
  AddTimingFields(records, facts, &s);
  EXPECT_TRUE(s["time_per_pair_s"].is_null());
  EXPECT_TRUE(s["time_extract_per_pair_s"].is_null());
  EXPECT_TRUE(s["time_match_per_pair_s"].is_null());
  EXPECT_EQ(s["timing"]["pairs_not_measured"], 2);
  EXPECT_EQ(s["timing"]["not_measured_from"], json::array({"OUT1 (abc)"}));
  // Nothing evaluated in this invocation (all resumed): no throughput.
  EXPECT_TRUE(s["timing"]["wall_per_pair_s"].is_null());
  EXPECT_TRUE(s["timing"]["pairs_per_s"].is_null());
}

TEST(SumWork, MalformedLedgersCountAsNotMeasured) {
  const WorkTotals t =
      SumWork({json(), json::array(), Ledger({{"a", -1.0}}, json::object()),
               Ledger({{"a", "x"}}, json::object()), Ledger(json(), json::object()),
               Ledger({{"b", 1.0}}, json::object(), 0.5)});
  EXPECT_EQ(t.pairs_not_measured, 5);
  EXPECT_DOUBLE_EQ(t.extract_s, 1.0);
  EXPECT_DOUBLE_EQ(t.own_s, 0.5);
}

}  // namespace
}  // namespace citymatch
