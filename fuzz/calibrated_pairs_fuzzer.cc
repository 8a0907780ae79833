// Calibrated pairs (pairs_calibrated.txt: name0 name1 K0(9) K1(9) R(9) t(3)).
#include "citymatch/datasets/calibrated_pairs.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace citymatch;
  const std::string& path = fuzz::WriteInput(data, size, "pairs_calibrated.txt");
  fuzz::ExpectOnlyErrors([&] {
    const auto parsed = ReadCalibratedPairs(path);
    // What the reader accepted, its writer must give back in a form the
    // reader accepts again, with as many entries.
    const std::string text = FormatCalibratedPairs(parsed);
    const std::string& again_path = fuzz::WriteInput(reinterpret_cast<const uint8_t*>(text.data()),
                                                     text.size(), "again_pairs_calibrated.txt");
    fuzz::ExpectRoundTrip(parsed.size(), [&] { return ReadCalibratedPairs(again_path).size(); });
  });
  return 0;
}
