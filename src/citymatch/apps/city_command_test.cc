// `synth --procedural --city`, `pairs --candidates` and `bench facades` end
// to end.
#include <gtest/gtest.h>

#include "citymatch/apps/cli_test_util.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

TEST(CommandCity, SynthPairsAndBenchFacades) {
  ScopedTempDir dir;
  const std::string city = JoinPath(dir.path(), "city");
  const RunResult synth = RunCitymatch(
      "synth --procedural --city 30 --cameras 25 --texture-size 16 "
      "--seed 2 --out " +
      city);
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  EXPECT_NE(synth.output.find("30 buildings (120 textured walls"), std::string::npos)
      << synth.output;
  EXPECT_EQ(SplitLines(ReadFile(JoinPath(city, "cameras.txt"))).size(), 25u);
  std::string pairs[2];
  const char* modes[2] = {"index", "brute-force"};
  for (int m = 0; m < 2; ++m) {
    const std::string out = JoinPath(dir.path(), std::string("pairs_") + modes[m] + ".txt");
    const RunResult r = RunCitymatch("pairs --facades " + city + " --cameras " + city +
                                     "/cameras.txt --max-distance 60 --occlusion --candidates " +
                                     modes[m] + " --out " + out);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    pairs[m] = ReadFile(out);
  }
  EXPECT_FALSE(pairs[0].empty());
  EXPECT_EQ(pairs[0], pairs[1]);
  const RunResult bench = RunCitymatch("bench facades --repeat 1 --priors 3 --facades " + city);
  ASSERT_EQ(bench.exit_code, 0) << bench.output;
  EXPECT_NE(bench.output.find("facades: 120 (120 with texture images)"), std::string::npos)
      << bench.output;
  EXPECT_NE(bench.output.find("localize candidates (index), 3 priors"), std::string::npos)
      << bench.output;
}

TEST(CommandCity, CityFlagsNeedProceduralAndCity) {
  ScopedTempDir dir;
  const std::string out = JoinPath(dir.path(), "x");
  const RunResult a = RunCitymatch("synth --city 3 --out " + out);
  EXPECT_EQ(a.exit_code, 1) << a.output;
  EXPECT_NE(a.output.find("go with --procedural"), std::string::npos) << a.output;
  const RunResult b = RunCitymatch("synth --procedural --no-textures --out " + out);
  EXPECT_EQ(b.exit_code, 1) << b.output;
  EXPECT_NE(b.output.find("go with --city"), std::string::npos) << b.output;
  const RunResult c = RunCitymatch("synth --procedural --city 0 --out " + out);
  EXPECT_NE(c.exit_code, 0);
  EXPECT_FALSE(FileExists(JoinPath(out, "texture_coords.json")));
}

}  // namespace
}  // namespace citymatch
