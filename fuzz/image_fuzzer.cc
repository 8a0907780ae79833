// Image loading (LoadImageRGB: cv::imread, any format OpenCV decodes, by content).
#include "citymatch/image/image.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  citymatch::fuzz::ExpectOnlyErrors(
      [&] { citymatch::LoadImageRGB(citymatch::fuzz::WriteInput(data, size, "image")); });
  return 0;
}
