// texture_coords.json (the seed's per-texture rings): the validating reader
// with a round trip through its writer, and the raw (unvalidated) reader.
#include "citymatch/citygml/texture_coords_io.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace citymatch;
  const std::string& path = fuzz::WriteInput(data, size, "texture_coords.json");
  fuzz::ExpectOnlyErrors([&] { ReadRawTextureCoords(path); });
  fuzz::ExpectOnlyErrors([&] {
    const auto parsed = ReadTextureCoords(path);
    // What the reader accepted, its writer must give back in a form the
    // reader accepts again, with as many entries.
    const std::string text = FormatTextureCoords(parsed);
    const std::string& again_path = fuzz::WriteInput(reinterpret_cast<const uint8_t*>(text.data()),
                                                     text.size(), "again_texture_coords.json");
    fuzz::ExpectRoundTrip(parsed.size(), [&] { return ReadTextureCoords(again_path).size(); });
  });
  return 0;
}
