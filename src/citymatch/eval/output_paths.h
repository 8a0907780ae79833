#pragma once

#include <string>

#include "citymatch/eval/compare.h"

namespace citymatch {

// The method name as a file-name part: '+', '/' and ' ' become '_'
// ("superpoint+lightglue" -> "superpoint_lightglue").
std::string SafeName(const std::string& method);

// Where `citymatch eval BENCHMARK` writes when --out is not given:
// results/<benchmark>_<SafeName(method)>, relative to the working folder.
std::string DefaultResultDir(Benchmark benchmark, const std::string& method);

// The match picture of pair `index` of a run: OUT/viz/pair_0007.png.
std::string PairPicturePath(const std::string& out_dir, int index);

// The error-curve plot `citymatch compare` writes: `plot` when given, else
// the --out table's path with its extension replaced by .png (only the file
// name's extension: "results.v2/table" gives "results.v2/table.png"), else
// compare.png when the table goes to stdout.
std::string ComparePlotPath(const std::string& table_out, const std::string& plot);

}  // namespace citymatch
