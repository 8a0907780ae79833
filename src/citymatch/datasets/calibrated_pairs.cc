#include "citymatch/datasets/calibrated_pairs.h"

#include <cmath>
#include <cstdio>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"

namespace citymatch {
namespace {

constexpr int kPairFields = 32;
constexpr double kRotationTolerance = 1e-4;

std::string FormatDouble(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// Name of a 1-based numeric field for error messages.
std::string FieldName(int field) {
  const int i = field - 3;
  if (i < 9) return "K0[" + std::to_string(i) + "]";
  if (i < 18) return "K1[" + std::to_string(i - 9) + "]";
  if (i < 27) return "R[" + std::to_string(i - 18) + "]";
  return "t[" + std::to_string(i - 27) + "]";
}

// Empty when K is a pinhole intrinsic matrix, else why not.
std::string IntrinsicDefect(const Eigen::Matrix3d& k) {
  if (k(1, 0) != 0.0 || k(2, 0) != 0.0 || k(2, 1) != 0.0) return "not upper triangular";
  if (std::abs(k(2, 2) - 1.0) > 1e-12) return "K[8] = " + FormatDouble(k(2, 2)) + ", expected 1";
  if (!(k(0, 0) > 0.0) || !(k(1, 1) > 0.0)) {
    return "focal lengths must be positive (fx " + FormatDouble(k(0, 0)) + ", fy " +
           FormatDouble(k(1, 1)) + ")";
  }
  if (k(0, 1) != 0.0) {
    return "skew K[1] = " + FormatDouble(k(0, 1)) +
           " is not supported (the reference camera model has none)";
  }
  return "";
}

}  // namespace

std::vector<CalibratedPair> ReadCalibratedPairs(const std::string& pairs_file) {
  const std::vector<std::string> lines = SplitLines(ReadFile(pairs_file));
  std::vector<CalibratedPair> pairs;
  for (size_t li = 0; li < lines.size(); ++li) {
    const int line = static_cast<int>(li) + 1;
    const std::vector<std::string> tok = SplitWhitespace(lines[li]);
    if (tok.empty()) continue;
    if (static_cast<int>(tok.size()) != kPairFields) {
      ThrowInputError(pairs_file, line,
                      "expected " + std::to_string(kPairFields) +
                          " fields (name0 name1 K0(9) K1(9) R(9) t(3)), found " +
                          std::to_string(tok.size()));
    }
    double v[kPairFields - 2];
    for (int f = 3; f <= kPairFields; ++f) {
      if (!ParseFiniteDouble(tok[f - 1], &v[f - 3])) {
        ThrowInputError(pairs_file, line,
                        "field " + std::to_string(f) + " (" + FieldName(f) +
                            ") is not a finite number: '" + tok[f - 1] + "'");
      }
    }
    CalibratedPair p;
    p.name0 = tok[0];
    p.name1 = tok[1];
    p.line = line;
    Eigen::Matrix3d r;
    for (int i = 0; i < 9; ++i) {
      p.K0(i / 3, i % 3) = v[i];
      p.K1(i / 3, i % 3) = v[9 + i];
      r(i / 3, i % 3) = v[18 + i];
    }
    const Eigen::Vector3d t(v[27], v[28], v[29]);
    for (int k = 0; k < 2; ++k) {
      const std::string defect = IntrinsicDefect(k == 0 ? p.K0 : p.K1);
      if (!defect.empty()) {
        ThrowInputError(
            pairs_file, line,
            std::string(k == 0 ? "K0" : "K1") + " is not an intrinsic matrix: " + defect);
      }
    }
    // 1e-4 tolerates values printed to 6 decimals and catches a transposed,
    // scaled or garbled matrix.
    const double defect = RotationDefect(r);
    if (!(defect <= kRotationTolerance)) {
      char buf[32];
      std::snprintf(buf, sizeof(buf), "%.1e", defect);
      ThrowInputError(pairs_file, line,
                      std::string("R is not a rotation (max defect ") + buf + " > 1e-4)");
    }
    p.cam1_from_cam0 = Rigid3d(r, t);
    pairs.push_back(p);
  }
  return pairs;
}

std::string FormatCalibratedPairs(const std::vector<CalibratedPair>& pairs) {
  std::string out;
  for (const CalibratedPair& p : pairs) {
    out += p.name0 + " " + p.name1;
    for (int i = 0; i < 9; ++i) out += " " + FormatDouble(p.K0(i / 3, i % 3));
    for (int i = 0; i < 9; ++i) out += " " + FormatDouble(p.K1(i / 3, i % 3));
    for (int i = 0; i < 9; ++i) out += " " + FormatDouble(p.cam1_from_cam0.rotation(i / 3, i % 3));
    for (int i = 0; i < 3; ++i) out += " " + FormatDouble(p.cam1_from_cam0.translation(i));
    out += "\n";
  }
  return out;
}

std::string CalibratedPairsDataset::ImagePath(const std::string& name) const {
  return JoinPath(images_dir, name);
}

CalibratedPairsDataset LoadCalibratedPairs(const std::string& root, const std::string& pairs) {
  CalibratedPairsDataset d;
  d.root = root;
  d.images_dir = JoinPath(root, "images");
  d.pairs_file = IsAbsolutePath(pairs) ? pairs : JoinPath(root, pairs);
  if (!FileExists(d.pairs_file)) ThrowError(d.pairs_file + ": pairs file not found");
  d.pairs = ReadCalibratedPairs(d.pairs_file);
  for (const CalibratedPair& p : d.pairs) {
    for (const std::string* name : {&p.name0, &p.name1}) {
      const std::string path = d.ImagePath(*name);
      if (!FileExists(path)) {
        ThrowInputError(d.pairs_file, p.line, "image '" + *name + "' not found at " + path);
      }
    }
  }
  return d;
}

}  // namespace citymatch
