// CityGML 3.0 through our Xerces-C reader (citygml3_reader.cc, xml_tree.cc),
// dispatched by ReadCityModel on the root element's namespace; the extract
// then runs on what was read (texture lookups fail: no images beside the
// input), so the model's surfaces and st reach the geometry checks too.
#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/extract.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  citymatch::fuzz::ExpectOnlyErrors([&] {
    const citymatch::CityModel model =
        citymatch::ReadCityModel(citymatch::fuzz::WriteInput(data, size, "model.gml"));
    citymatch::ExtractOptions options;
    options.write_images = false;
    options.surfaces = "all";
    citymatch::ExtractFacades({model}, options);
  });
  return 0;
}
