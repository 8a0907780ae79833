#pragma once

#include <string>

namespace citymatch {

// The benchmarks citymatch runs; their protocols fix a method's
// preprocessing (PROTOCOLS.md) and their summaries' metrics.
enum class Benchmark { kTum, kHpatches, kMegadepth1500 };

// "tum", "hpatches", "megadepth1500" (summary.json's "benchmark").
std::string BenchmarkName(Benchmark benchmark);

}  // namespace citymatch
