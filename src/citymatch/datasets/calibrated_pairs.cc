#include "citymatch/datasets/calibrated_pairs.h"

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/geometry/pose_io.h"

namespace citymatch {
namespace {

constexpr int kPairFields = 32;

// Name of a 1-based numeric field for error messages.
std::string FieldName(int field) {
  const int i = field - 3;
  if (i < 9) return "K0[" + std::to_string(i) + "]";
  if (i < 18) return "K1[" + std::to_string(i - 9) + "]";
  if (i < 27) return "R[" + std::to_string(i - 18) + "]";
  return "t[" + std::to_string(i - 27) + "]";
}

}  // namespace

std::vector<CalibratedPair> ReadCalibratedPairs(const std::string& pairs_file) {
  std::vector<CalibratedPair> pairs;
  ForEachPairsLine(
      pairs_file, kPairFields, "name0 name1 K0(9) K1(9) R(9) t(3)", FieldName,
      [&](int line, const std::vector<std::string>& tok, const std::vector<double>& v) {
        CalibratedPair p;
        p.name0 = tok[0];
        p.name1 = tok[1];
        p.line = line;
        p.K0 = Matrix3dFromRowMajor(v, 0);
        p.K1 = Matrix3dFromRowMajor(v, 9);
        const Eigen::Matrix3d r = Matrix3dFromRowMajor(v, 18);
        const Eigen::Vector3d t = Vector3dFrom(v, 27);
        for (int k = 0; k < 2; ++k) {
          // The reference keeps only fx fy cx cy, so a skew would be dropped
          // silently.
          const std::string defect = IntrinsicDefect(k == 0 ? p.K0 : p.K1, /*allow_skew=*/false);
          if (!defect.empty()) {
            ThrowInputError(
                pairs_file, line,
                std::string(k == 0 ? "K0" : "K1") + " is not an intrinsic matrix: " + defect);
          }
        }
        CheckPoseFileRotation(pairs_file, line, r);
        // Without a baseline E = [t]x R vanishes: every epipolar error is 0
        // (precision 1 whatever the matches) and the translation direction
        // has no ground truth. The pair cannot be scored, so it is refused
        // rather than scored as perfect.
        if (!(t.norm() > 0)) {
          ThrowInputError(pairs_file, line,
                          "t is zero: a pair without a baseline has no epipolar geometry to "
                          "evaluate (remove the line)");
        }
        p.cam1_from_cam0 = Rigid3d(r, t);
        pairs.push_back(p);
      });
  return pairs;
}

std::string FormatCalibratedPairs(const std::vector<CalibratedPair>& pairs) {
  std::string out;
  for (const CalibratedPair& p : pairs) {
    out += p.name0 + " " + p.name1;
    AppendRowMajor(p.K0, &out);
    AppendRowMajor(p.K1, &out);
    AppendRowMajor(p.cam1_from_cam0.rotation, &out);
    AppendVector(p.cam1_from_cam0.translation, &out);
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
