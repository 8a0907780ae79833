// CityJSON 1.0-2.0 through ReadCityModel (dispatch by the .city.json extension).
#include "citymatch/citygml/city_model.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  citymatch::fuzz::ExpectOnlyErrors([&] {
    citymatch::ReadCityModel(citymatch::fuzz::WriteInput(data, size, "model.city.json"));
  });
  return 0;
}
