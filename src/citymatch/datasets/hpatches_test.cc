#include "citymatch/datasets/hpatches.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

// A sequence folder with (empty) images and scaled-identity homographies;
// the listing does not decode images.
void MakeSequence(const ScopedTempDir& dir, const std::string& seq) {
  const std::string base = "hpatches-sequences-release/" + seq + "/";
  for (int i = 1; i <= 6; ++i) dir.Write(base + std::to_string(i) + ".ppm", "P6");
  for (int q = 2; q <= 6; ++q) {
    dir.Write(base + "H_1_" + std::to_string(q),
              std::to_string(q) + " 0 0\n0  1 0\n0 0 1\n");  // double space as in HPatches
  }
}

TEST(HPatches, ListsPairsSkipsExcludedAndFiltersSubsets) {
  ScopedTempDir dir;
  for (const char* seq : {"v_zebra", "i_ajuntament", "v_graffiti", "i_dc", "v_talent"}) {
    MakeSequence(dir, seq);
  }
  dir.Write("hpatches-sequences-release/README.txt", "not a sequence");

  const std::vector<HPatchesPair> all = ListHPatchesPairs(dir.path(), "");
  ASSERT_EQ(all.size(), 15u);  // i_dc and v_talent excluded
  EXPECT_EQ(all[0].sequence, "i_ajuntament");
  EXPECT_EQ(all[0].query, 2);
  EXPECT_EQ(all[4].query, 6);
  EXPECT_EQ(all[5].sequence, "v_graffiti");
  EXPECT_EQ(all[14].sequence, "v_zebra");
  EXPECT_EQ(all[5].name(), "v_graffiti/2");
  EXPECT_EQ(BaseName(all[5].image0_path), "1.ppm");
  EXPECT_EQ(BaseName(all[6].image1_path), "3.ppm");
  EXPECT_DOUBLE_EQ(all[6].query_from_reference(0, 0), 3.0);

  EXPECT_EQ(ListHPatchesPairs(dir.path(), "i").size(), 5u);
  EXPECT_EQ(ListHPatchesPairs(dir.path(), "v").size(), 10u);
  // The sequences folder itself is accepted as root too.
  EXPECT_EQ(ListHPatchesPairs(JoinPath(dir.path(), "hpatches-sequences-release"), "v").size(), 10u);
  EXPECT_NE(ErrorOf([&] { ListHPatchesPairs(dir.path(), "x"); }).find("subset"), std::string::npos);
  EXPECT_EQ(HPatchesExcludedSequences().size(), 8u);
}

TEST(HPatches, MissingImageNamesTheFile) {
  ScopedTempDir dir;
  MakeSequence(dir, "v_graffiti");
  fs::remove(JoinPath(dir.path(), "hpatches-sequences-release/v_graffiti/4.ppm"));
  const std::string e = ErrorOf([&] { ListHPatchesPairs(dir.path(), ""); });
  EXPECT_NE(e.find("v_graffiti/4.ppm"), std::string::npos) << e;
  EXPECT_NE(e.find("missing"), std::string::npos) << e;
}

TEST(HPatches, EmptyOrMissingRootIsAnError) {
  ScopedTempDir dir;
  EXPECT_NE(ErrorOf([&] { ListHPatchesPairs(dir.path(), ""); }), "");
  EXPECT_NE(ErrorOf([&] { ListHPatchesPairs(JoinPath(dir.path(), "nope"), ""); }), "");
}

TEST(HPatches, HomographyParseErrorsNameFileAndProblem) {
  ScopedTempDir dir;
  const std::string ok = dir.Write("H_ok", "1 0 5\n 0 1 -2 \n0 0 1\n\n");
  const Eigen::Matrix3d h = ReadHPatchesHomography(ok);
  EXPECT_DOUBLE_EQ(h(0, 2), 5.0);
  EXPECT_DOUBLE_EQ(h(1, 2), -2.0);

  const std::string short_file = dir.Write("H_short", "1 0 0\n0 1 0\n");
  std::string e = ErrorOf([&] { ReadHPatchesHomography(short_file); });
  EXPECT_NE(e.find("H_short"), std::string::npos) << e;
  EXPECT_NE(e.find("got 6"), std::string::npos) << e;

  const std::string garbage = dir.Write("H_garbage", "1 0 0\n0 x 0\n0 0 1\n");
  e = ErrorOf([&] { ReadHPatchesHomography(garbage); });
  EXPECT_NE(e.find("H_garbage:2"), std::string::npos) << e;

  const std::string nonfinite = dir.Write("H_inf", "1 0 0\n0 inf 0\n0 0 nan\n");
  e = ErrorOf([&] { ReadHPatchesHomography(nonfinite); });
  EXPECT_NE(e.find("finite"), std::string::npos) << e;

  const std::string singular = dir.Write("H_sing", "1 2 3\n2 4 6\n0 0 1\n");
  e = ErrorOf([&] { ReadHPatchesHomography(singular); });
  EXPECT_NE(e.find("H_sing"), std::string::npos) << e;
  EXPECT_NE(e.find("singular"), std::string::npos) << e;

  e = ErrorOf([&] { ReadHPatchesHomography(JoinPath(dir.path(), "H_none")); });
  EXPECT_NE(e.find("H_none"), std::string::npos) << e;
}

TEST(HPatches, RealGraffitiSequence) {
  const std::string root = std::string(CITYMATCH_SHARED_DIR) + "/data/hpatches";
  const std::vector<HPatchesPair> pairs = ListHPatchesPairs(root, "v");
  ASSERT_EQ(pairs.size(), 5u);
  EXPECT_EQ(pairs[0].sequence, "v_graffiti");
  EXPECT_TRUE(ListHPatchesPairs(root, "").size() == 5u);
  EXPECT_NE(ErrorOf([&] { ListHPatchesPairs(root, "i"); }), "");
}

}  // namespace
}  // namespace citymatch
