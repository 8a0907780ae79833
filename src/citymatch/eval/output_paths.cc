#include "citymatch/eval/output_paths.h"

#include <cstdio>
#include <filesystem>

#include "citymatch/core/file_util.h"

namespace citymatch {

std::string SafeName(const std::string& method) {
  std::string s = method;
  for (char& c : s) {
    if (c == '+' || c == '/' || c == ' ') c = '_';
  }
  return s;
}

std::string DefaultResultDir(Benchmark benchmark, const std::string& method) {
  return JoinPath("results", BenchmarkName(benchmark) + "_" + SafeName(method));
}

std::string PairPicturePath(const std::string& out_dir, int index) {
  char name[64];
  std::snprintf(name, sizeof(name), "pair_%04d.png", index);
  return JoinPath(JoinPath(out_dir, "viz"), name);
}

std::string ComparePlotPath(const std::string& table_out, const std::string& plot) {
  if (!plot.empty()) return plot;
  if (table_out.empty()) return "compare.png";
  // path::replace_extension looks only at the file name, so dots in folder
  // names stay, and a name without an extension gets one.
  return std::filesystem::path(table_out).replace_extension(".png").string();
}

}  // namespace citymatch
