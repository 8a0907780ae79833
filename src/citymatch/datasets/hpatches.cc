#include "citymatch/datasets/hpatches.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

constexpr int kFirstQuery = 2;
constexpr int kLastQuery = 6;

bool IsDirectory(const std::string& path) {
  std::error_code ec;
  return fs::is_directory(path, ec);
}

}  // namespace

const std::vector<std::string>& HPatchesExcludedSequences() {
  static const std::vector<std::string> kExcluded = {
      "i_contruction",   "i_crownnight", "i_dc",          "i_pencils",
      "i_whitebuilding", "v_artisans",   "v_astronautis", "v_talent"};
  return kExcluded;
}

std::string HPatchesSequencesDir(const std::string& root) {
  const std::string nested = JoinPath(root, "hpatches-sequences-release");
  if (IsDirectory(nested)) return nested;
  if (IsDirectory(root)) return root;
  ThrowError(root +
             ": no HPatches data here (expected a folder holding "
             "hpatches-sequences-release/ or the sequences themselves)");
}

Eigen::Matrix3d ReadHPatchesHomography(const std::string& path) {
  if (!FileExists(path)) ThrowInputError(path, 0, "homography file is missing");
  std::vector<double> values;
  int line_number = 0;
  for (const std::string& line : SplitLines(ReadFile(path))) {
    ++line_number;
    for (const std::string& token : SplitWhitespace(line)) {
      double v = 0.0;
      if (!ParseFiniteDouble(token, &v)) {
        ThrowInputError(path, line_number, "expected a finite number, got '" + token + "'");
      }
      values.push_back(v);
    }
  }
  if (values.size() != 9) {
    ThrowInputError(path, 0,
                    "expected 9 numbers (a 3x3 homography), got " + std::to_string(values.size()));
  }
  Eigen::Matrix3d h;
  for (int i = 0; i < 9; ++i) h(i / 3, i % 3) = values[i];
  // Relative test: the matrices are in pixels, so entries span ~1e-6 to ~1e3.
  const double det = h.determinant();
  if (!std::isfinite(det) || std::abs(det) <= 1e-12 * std::pow(h.cwiseAbs().maxCoeff(), 3)) {
    ThrowInputError(path, 0, "homography is singular (determinant " + FormatShort(det) + ")");
  }
  return h;
}

std::vector<HPatchesPair> ListHPatchesPairs(const std::string& root, const std::string& subset) {
  if (subset != "" && subset != "i" && subset != "v") {
    ThrowError("HPatches subset must be 'i', 'v' or empty (all), got '" + subset + "'");
  }
  const std::string dir = HPatchesSequencesDir(root);
  std::vector<std::string> sequences;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    std::error_code entry_ec;
    if (e.is_directory(entry_ec)) sequences.push_back(e.path().filename().string());
  }
  if (ec) ThrowError(dir + ": cannot list the HPatches sequences: " + ec.message());
  // Byte order, as Python's sorted() on the names.
  std::sort(sequences.begin(), sequences.end());
  const std::vector<std::string>& excluded = HPatchesExcludedSequences();

  std::vector<HPatchesPair> pairs;
  for (const std::string& seq : sequences) {
    if (std::find(excluded.begin(), excluded.end(), seq) != excluded.end()) continue;
    if (!subset.empty() && seq.compare(0, 1, subset) != 0) continue;
    const std::string seq_dir = JoinPath(dir, seq);
    const std::string image0 = JoinPath(seq_dir, "1.ppm");
    if (!FileExists(image0)) ThrowInputError(image0, 0, "image is missing");
    for (int q = kFirstQuery; q <= kLastQuery; ++q) {
      HPatchesPair p;
      p.sequence = seq;
      p.query = q;
      p.image0_path = image0;
      p.image1_path = JoinPath(seq_dir, std::to_string(q) + ".ppm");
      p.homography_path = JoinPath(seq_dir, "H_1_" + std::to_string(q));
      if (!FileExists(p.image1_path)) ThrowInputError(p.image1_path, 0, "image is missing");
      p.query_from_reference = ReadHPatchesHomography(p.homography_path);
      pairs.push_back(std::move(p));
    }
  }
  if (pairs.empty()) {
    ThrowError(dir + ": no HPatches sequences" +
               (subset.empty() ? std::string() : " with prefix '" + subset + "_'"));
  }
  return pairs;
}

}  // namespace citymatch
