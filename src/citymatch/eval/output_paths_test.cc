#include "citymatch/eval/output_paths.h"

#include <gtest/gtest.h>

namespace citymatch {
namespace {

TEST(OutputPaths, SafeNameReplacesPathAndShellCharacters) {
  EXPECT_EQ(SafeName("superpoint+lightglue"), "superpoint_lightglue");
  EXPECT_EQ(SafeName("a/b c+d"), "a_b_c_d");
  EXPECT_EQ(SafeName("sift-flann.v2"), "sift-flann.v2");
  EXPECT_EQ(SafeName(""), "");
}

TEST(OutputPaths, DefaultResultDirPerBenchmark) {
  EXPECT_EQ(DefaultResultDir(Benchmark::kTum, "sift+flann"), "results/tum_sift_flann");
  EXPECT_EQ(DefaultResultDir(Benchmark::kHpatches, "orb+nn"), "results/hpatches_orb_nn");
  EXPECT_EQ(DefaultResultDir(Benchmark::kMegadepth1500, "loftr"), "results/megadepth1500_loftr");
}

TEST(OutputPaths, PairPicturePathIsZeroPadded) {
  EXPECT_EQ(PairPicturePath("out", 7), "out/viz/pair_0007.png");
  EXPECT_EQ(PairPicturePath("out", 12345), "out/viz/pair_12345.png");
}

TEST(OutputPaths, ComparePlotPathBesideTheTable) {
  EXPECT_EQ(ComparePlotPath("t.md", ""), "t.png");
  EXPECT_EQ(ComparePlotPath("dir.x/t.csv", ""), "dir.x/t.png");
  // A dot in a folder name is no extension (this used to give results.png).
  EXPECT_EQ(ComparePlotPath("results.v2/table", ""), "results.v2/table.png");
  EXPECT_EQ(ComparePlotPath("table", ""), "table.png");
  EXPECT_EQ(ComparePlotPath("a/b.c.csv", ""), "a/b.c.png");
}

TEST(OutputPaths, ComparePlotPathDefaultAndExplicit) {
  EXPECT_EQ(ComparePlotPath("", ""), "compare.png");
  EXPECT_EQ(ComparePlotPath("t.md", "curves.png"), "curves.png");
  EXPECT_EQ(ComparePlotPath("", "x/curves.png"), "x/curves.png");
}

}  // namespace
}  // namespace citymatch
