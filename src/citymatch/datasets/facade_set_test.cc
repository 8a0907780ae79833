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

// CAM.json defects: each an Error naming the file and the key.
TEST(CamJson, DefectsNameTheFileAndKey) {
  ScopedTempDir dir;
  EXPECT_EQ(ReadCameraJson(dir.Write("ok.json", R"({"fx": 1000, "fy": 1010, "cx": 320,
      "cy": 240, "width": 640, "height": 480, "distortion": [0.1, 0, 0, 0]})"))
                .distortion.size(),
            4u);
  const std::string missing = JoinPath(dir.path(), "nope.json");
  ExpectErrorContaining([&] { ReadCameraJson(missing); }, {missing, "not found"});
  struct Case {
    const char* text;
    const char* expect;
  };
  const Case cases[] = {
      {R"({"fx": 1000, "fy": 1000, "cx": 320, "cy": 240, "width": 640)", "malformed JSON"},
      {R"([1000, 1000, 320, 240, 640, 480])", "expected a JSON object"},
      {R"({"fy": 1000, "cx": 320, "cy": 240, "width": 640, "height": 480})", "'fx'"},
      {R"({"fx": "1000", "fy": 1000, "cx": 320, "cy": 240, "width": 640, "height": 480})",
       "'fx' missing or not a number"},
      {R"({"fx": 1e999, "fy": 1000, "cx": 320, "cy": 240, "width": 640, "height": 480})",
       "malformed JSON"},
      {R"({"fx": 1000, "fy": -5, "cx": 320, "cy": 240, "width": 640, "height": 480})",
       "fx and fy must be positive"},
      {R"({"fx": 1000, "fy": 1000, "cx": 320, "cy": 240, "width": 640.5, "height": 480})",
       "integers from 1 to 2147483647"},
      {R"({"fx": 1000, "fy": 1000, "cx": 320, "cy": 240, "width": 0, "height": 480})",
       "integers from 1 to 2147483647"},
      {R"({"fx": 1000, "fy": 1000, "cx": 320, "cy": 240, "width": 640, "height": 480,
          "distortion": [0.1, 0.2, 0.3]})",
       "4, 5 or 8 coefficients"},
      {R"({"fx": 1000, "fy": 1000, "cx": 320, "cy": 240, "width": 640, "height": 480,
          "distortion": {"k1": 0.1}})",
       "must be an array"},
  };
  for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); ++i) {
    const std::string file = dir.Write("cam" + std::to_string(i) + ".json", cases[i].text);
    ExpectErrorContaining([&] { ReadCameraJson(file); }, {file, cases[i].expect});
  }
}

}  // namespace
}  // namespace citymatch
