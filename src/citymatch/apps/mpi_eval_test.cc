// `mpirun -np 2 citymatch eval ...` writes what one process writes (built
// with MPI only: CMake defines CITYMATCH_TEST_MPIEXEC then).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "citymatch/apps/cli_test_util.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/eval/eval_test_util.h"

namespace citymatch {
namespace {

using nlohmann::json;

#ifdef CITYMATCH_TEST_MPIEXEC
TEST(MpiEval, TwoRanksWriteTheSingleProcessResult) {
  ScopedTempDir tmp;
  const std::string args = "eval hpatches --data " + std::string(CITYMATCH_SHARED_DIR) +
                           "/data/hpatches --method orb+nn --max-pairs 4 --ransac-th 3";
  const std::string single = JoinPath(tmp.path(), "single"), mpi = JoinPath(tmp.path(), "mpi");
  RunResult r = RunCitymatch("-q " + args + " --out " + single);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunCitymatchWith(
      std::string(CITYMATCH_TEST_MPIEXEC) + " --allow-run-as-root --oversubscribe -np 2 ",
      "-q " + args + " --out " + mpi);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const json a = json::parse(ReadFile(JoinPath(single, "summary.json")));
  const json b = json::parse(ReadFile(JoinPath(mpi, "summary.json")));
  EXPECT_EQ(WithoutRunTimes(a).dump(), WithoutRunTimes(b).dump());
  EXPECT_EQ(b["timing"]["pairs_resumed"], 4);  // the ranks' records
  EXPECT_TRUE(FileExists(JoinPath(mpi, "ranks/0/shard.json")));
  EXPECT_TRUE(FileExists(JoinPath(mpi, "ranks/1/shard.json")));
  EXPECT_TRUE(FileExists(JoinPath(mpi, "error_curve.png")));
}
#endif

}  // namespace
}  // namespace citymatch
