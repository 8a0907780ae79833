// CAM.json of `localize` ({"fx", "fy", "cx", "cy", "width", "height", "distortion"}).
#include "citymatch/datasets/facade_set.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  citymatch::fuzz::ExpectOnlyErrors(
      [&] { citymatch::ReadCameraJson(citymatch::fuzz::WriteInput(data, size, "CAM.json")); });
  return 0;
}
