// Cameras files (image_path K(9) R(9) t(3) width height).
#include "citymatch/datasets/facade_set.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace citymatch;
  const std::string& path = fuzz::WriteInput(data, size, "cameras.txt");
  fuzz::ExpectOnlyErrors([&] {
    const auto parsed = ReadCameraList(path);
    // What the reader accepted, its writer must give back in a form the
    // reader accepts again, with as many entries.
    const std::string text = FormatCameraList(parsed);
    const std::string& again_path = fuzz::WriteInput(reinterpret_cast<const uint8_t*>(text.data()),
                                                     text.size(), "again_cameras.txt");
    fuzz::ExpectRoundTrip(parsed.size(), [&] { return ReadCameraList(again_path).size(); });
  });
  return 0;
}
