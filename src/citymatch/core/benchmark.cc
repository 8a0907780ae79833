#include "citymatch/core/benchmark.h"

namespace citymatch {

std::string BenchmarkName(Benchmark benchmark) {
  switch (benchmark) {
    case Benchmark::kTum:
      return "tum";
    case Benchmark::kHpatches:
      return "hpatches";
    case Benchmark::kMegadepth1500:
      return "megadepth1500";
  }
  return "unknown";
}

}  // namespace citymatch
