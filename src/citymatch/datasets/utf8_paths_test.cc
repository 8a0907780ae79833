// Paths read from line files end up in JSON results, which hold only UTF-8:
// a line with other bytes is an error naming file and line (it was an
// "internal error" when the results were written).
#include <gtest/gtest.h>

#include "citymatch/core/test_util.h"
#include "citymatch/datasets/calibrated_pairs.h"
#include "citymatch/datasets/facade_set.h"
#include "citymatch/datasets/tum_facade.h"

namespace citymatch {
namespace {

const char kPose[] =
    "2382.566 0 1228.631 0 2380.202 1041.748 0 0 1 1 0 0 0 0 -1 0 1 0 -690900 512 5336000";

TEST(Utf8Paths, Latin1PathInAPairsFileNamesFileAndLine) {
  ScopedTempDir dir;
  const std::string good = std::string("facade/wall.jpg car/cafe.jpg ") + kPose + "\n";
  const std::string latin1 = std::string("facade/wall.jpg car/caf\xe9.jpg ") + kPose + "\n";
  const std::string utf8 = std::string("facade/wall.jpg car/caf\xc3\xa9.jpg ") + kPose + "\n";
  EXPECT_EQ(ReadTumPairs(dir.Write("utf8.txt", good + utf8)).at(1).image_path,
            "car/caf\xc3\xa9.jpg");
  const std::string bad = dir.Write("latin1.txt", good + latin1);
  ExpectErrorContaining([&] { ReadTumPairs(bad); }, {bad + ":2:", "not valid UTF-8"});
}

TEST(Utf8Paths, Latin1PathInACamerasFileNamesFileAndLine) {
  ScopedTempDir dir;
  const std::string line = std::string(" ") + kPose + " 2464 2056\n";
  EXPECT_EQ(ReadCameraList(dir.Write("ok.txt", "car/\xc3\xa9t\xc3\xa9.jpg" + line)).size(), 1u);
  const std::string bad = dir.Write("cams.txt", "car/a.jpg" + line + "car/\xe9t\xe9.jpg" + line);
  ExpectErrorContaining([&] { ReadCameraList(bad); }, {bad + ":2:", "not valid UTF-8"});
}

TEST(Utf8Paths, Latin1PathInCalibratedPairsNamesFileAndLine) {
  ScopedTempDir dir;
  const std::string k = "100 0 50 0 110 40 0 0 1 ";
  const std::string bad =
      dir.Write("pairs.txt", "a\xe9.png b.png " + k + k + "1 0 0 0 1 0 0 0 1 0.5 0 0\n");
  ExpectErrorContaining([&] { ReadCalibratedPairs(bad); }, {bad + ":1:", "not valid UTF-8"});
}

}  // namespace
}  // namespace citymatch
