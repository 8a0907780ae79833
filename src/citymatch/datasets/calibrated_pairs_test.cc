#include "citymatch/datasets/calibrated_pairs.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

const std::string kTempleRoot = std::string(CITYMATCH_SHARED_DIR) + "/data/temple_md1500";

const char kK[] = "100 0 50 0 110 40 0 0 1";
const char kIdentityPose[] = "1 0 0 0 1 0 0 0 1 0.5 0 0";

std::string Line(const std::string& k0, const std::string& k1, const std::string& pose) {
  return "a.png b.png " + k0 + " " + k1 + " " + pose + "\n";
}

TEST(CalibratedPairs, ParsesTheTempleFile) {
  const std::vector<CalibratedPair> pairs =
      ReadCalibratedPairs(JoinPath(kTempleRoot, "pairs_calibrated.txt"));
  ASSERT_EQ(pairs.size(), 30u);
  EXPECT_EQ(pairs[0].name0, "templeSR0001.png");
  EXPECT_EQ(pairs[0].name1, "templeSR0002.png");
  EXPECT_DOUBLE_EQ(pairs[0].K0(0, 0), 1520.4);
  EXPECT_DOUBLE_EQ(pairs[0].K1(1, 2), 246.87);
  EXPECT_NEAR(pairs[0].cam1_from_cam0.translation.z(), 0.041761594641802735, 1e-15);
  EXPECT_EQ(pairs[29].line, 30);
  EXPECT_EQ(pairs[15].name0, "templeSR0016.png");
  EXPECT_EQ(pairs[15].name1, "templeSR0001.png");
}

TEST(CalibratedPairs, LoadsTheTempleDataset) {
  const CalibratedPairsDataset d = LoadCalibratedPairs(kTempleRoot);
  EXPECT_EQ(d.pairs.size(), 30u);
  EXPECT_TRUE(FileExists(d.ImagePath(d.pairs[0].name0)));
}

TEST(CalibratedPairs, RoundTripsThroughFormat) {
  ScopedTempDir dir;
  const std::string f = dir.Write("p.txt", Line(kK, kK, kIdentityPose));
  const std::vector<CalibratedPair> a = ReadCalibratedPairs(f);
  const std::vector<CalibratedPair> b =
      ReadCalibratedPairs(dir.Write("q.txt", FormatCalibratedPairs(a)));
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].K0, a[0].K0);
  EXPECT_EQ(b[0].cam1_from_cam0.translation, a[0].cam1_from_cam0.translation);
}

TEST(CalibratedPairs, ErrorsNameFileLineAndProblem) {
  ScopedTempDir dir;
  const std::string good = Line(kK, kK, kIdentityPose);
  const std::string few = dir.Write("few.txt", good + "a.png b.png 1 2 3\n");
  ExpectErrorContaining([&] { ReadCalibratedPairs(few); }, {few + ":2:", "32 fields", "found 5"});

  std::string bad_number = good;
  bad_number.replace(bad_number.find("110"), 3, "nan");
  const std::string nonfinite = dir.Write("nan.txt", "\n" + bad_number);
  ExpectErrorContaining([&] { ReadCalibratedPairs(nonfinite); },
                        {nonfinite + ":2:", "field 7", "K0[4]", "not a finite number", "nan"});

  const std::string not_rot = dir.Write("rot.txt", Line(kK, kK, "1 0 0 0 1 0 0 0 1.01 0.5 0 0"));
  ExpectErrorContaining([&] { ReadCalibratedPairs(not_rot); },
                        {not_rot + ":1:", "R is not a rotation"});

  const std::string not_k = dir.Write("k.txt", Line(kK, "100 0 50 0 -110 40 0 0 1", kIdentityPose));
  ExpectErrorContaining([&] { ReadCalibratedPairs(not_k); },
                        {not_k + ":1:", "K1 is not an intrinsic matrix", "positive"});
  const std::string lower = dir.Write("l.txt", Line("100 0 50 3 110 40 0 0 1", kK, kIdentityPose));
  ExpectErrorContaining([&] { ReadCalibratedPairs(lower); },
                        {lower + ":1:", "K0 is not an intrinsic matrix", "upper triangular"});
  const std::string skew = dir.Write("s.txt", Line("100 2 50 0 110 40 0 0 1", kK, kIdentityPose));
  ExpectErrorContaining([&] { ReadCalibratedPairs(skew); }, {skew + ":1:", "skew"});

  // t = 0: no epipolar geometry (E = 0 would score every match as precise).
  const std::string no_baseline =
      dir.Write("t0.txt", good + Line(kK, kK, "1 0 0 0 1 0 0 0 1 0 0 0"));
  ExpectErrorContaining([&] { ReadCalibratedPairs(no_baseline); },
                        {no_baseline + ":2:", "t is zero", "epipolar"});
}

TEST(CalibratedPairs, MissingImageNamesFileAndLine) {
  ScopedTempDir dir;
  fs::create_directories(JoinPath(dir.path(), "images"));
  dir.Write("images/a.png", "x");
  dir.Write("images/b.png", "x");
  const std::string pairs =
      dir.Write("pairs_calibrated.txt", Line(kK, kK, kIdentityPose) + "a.png c.png " + kK + " " +
                                            kK + " " + kIdentityPose + "\n");
  ExpectErrorContaining([&] { LoadCalibratedPairs(dir.path()); },
                        {pairs + ":2:", "image 'c.png' not found"});
}

}  // namespace
}  // namespace citymatch
