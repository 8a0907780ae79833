// Seed pairs lines (pairs.txt: facade_image camera_image K(9) R(9) t(3)).
#include "citymatch/datasets/tum_facade.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace citymatch;
  const std::string& path = fuzz::WriteInput(data, size, "pairs.txt");
  fuzz::ExpectOnlyErrors([&] {
    const auto parsed = ReadTumPairs(path);
    // What the reader accepted, its writer must give back in a form the
    // reader accepts again, with as many entries.
    const std::string text = FormatTumPairs(parsed);
    const std::string& again_path = fuzz::WriteInput(reinterpret_cast<const uint8_t*>(text.data()),
                                                     text.size(), "again_pairs.txt");
    fuzz::ExpectRoundTrip(parsed.size(), [&] { return ReadTumPairs(again_path).size(); });
  });
  return 0;
}
