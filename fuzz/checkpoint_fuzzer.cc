// The checkpoint reader: PyTorch zip (torch >= 1.6) and legacy pickle files.
#include "citymatch/nn/checkpoint.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  citymatch::fuzz::ExpectOnlyErrors(
      [&] { citymatch::ReadCheckpoint(citymatch::fuzz::WriteInput(data, size, "model.pth")); });
  return 0;
}
