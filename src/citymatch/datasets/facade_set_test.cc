#include "citymatch/datasets/facade_set.h"

#include <gtest/gtest.h>

#include <string>

#include "citymatch/core/test_util.h"

namespace citymatch {
namespace {

// Found by fuzz/cam_json_fuzzer: a width beyond int was converted to int
// (undefined behaviour) instead of being rejected.
TEST(FuzzRegressionCameras, CamJsonHugeSizeIsAnError) {
  ScopedTempDir dir;
  const std::string file =
      dir.Write("CAM.json", R"({"fx": 1000, "fy": 1000, "cx": 320, "cy": 240, "width": 2.441e111,
                      "height": 480})");
  ExpectErrorContaining([&] { ReadCameraJson(file); }, {file, "width and height", "2147483647"});
  const std::string ok =
      dir.Write("ok.json", R"({"fx": 1000, "fy": 1000, "cx": 320, "cy": 240, "width": 2147483647,
                    "height": 480})");
  EXPECT_EQ(ReadCameraJson(ok).width, 2147483647);
}

// The same conversion in a cameras file.
TEST(FuzzRegressionCameras, CameraListHugeSizeIsAnError) {
  ScopedTempDir dir;
  const std::string file = dir.Write(
      "cameras.txt", "img.jpg 1000 0 320 0 1000 240 0 0 1 1 0 0 0 1 0 0 0 1 0 0 0 4e9 480\n");
  ExpectErrorContaining([&] { ReadCameraList(file); },
                        {file + ":1:", "width and height", "2147483647"});
}

}  // namespace
}  // namespace citymatch
