#include "citymatch/datasets/tum_facade.h"

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/geometry/pose_io.h"

namespace citymatch {

namespace {

constexpr int kPairFields = 23;

// Name of a 1-based numeric field of a pairs line, for error messages.
std::string PairFieldName(int field) {
  const int i = field - 3;
  if (i < 9) return "K[" + std::to_string(i) + "]";
  if (i < 18) return "R[" + std::to_string(i - 9) + "]";
  return "t[" + std::to_string(i - 18) + "]";
}

}  // namespace

std::vector<TumPair> ReadTumPairs(const std::string& pairs_file) {
  std::vector<TumPair> pairs;
  ForEachPairsLine(
      pairs_file, kPairFields, "facade_image camera_image K(9) R(9) t(3)", PairFieldName,
      [&](int line, const std::vector<std::string>& tok, const std::vector<double>& v) {
        TumPair p;
        p.facade_path = tok[0];
        p.image_path = tok[1];
        p.line = line;
        p.K = Matrix3dFromRowMajor(v, 0);
        const Eigen::Matrix3d r = Matrix3dFromRowMajor(v, 9);
        const Eigen::Vector3d t = Vector3dFrom(v, 18);
        const std::string k_defect = IntrinsicDefect(p.K, /*allow_skew=*/true);
        if (!k_defect.empty()) {
          ThrowInputError(pairs_file, line, "K is not an intrinsic matrix: " + k_defect);
        }
        // The seed stores R to 6 decimals (defect ~1e-6).
        CheckPoseFileRotation(pairs_file, line, r);
        p.cam_from_world = Rigid3d(r, t);
        pairs.push_back(p);
      });
  return pairs;
}

std::string FormatTumPairs(const std::vector<TumPair>& pairs) {
  std::string out;
  for (const TumPair& p : pairs) {
    out += p.facade_path + " " + p.image_path;
    AppendRowMajor(p.K, &out);
    AppendRowMajor(p.cam_from_world.rotation, &out);
    AppendVector(p.cam_from_world.translation, &out);
    out += "\n";
  }
  return out;
}

std::string TumDataset::FacadeImagePath(const TumPair& p) const {
  return JoinPath(root, p.facade_path);
}

std::string TumDataset::CameraImagePath(const TumPair& p) const {
  return JoinPath(root, p.image_path);
}

const TexturedFace& TumDataset::FaceFor(const TumPair& p) const {
  const std::string base = BaseName(p.facade_path);
  const auto it = faces.find(base);
  if (it == faces.end()) {
    ThrowInputError(pairs_file, p.line, "facade '" + base + "' has no texture_coords.json entry");
  }
  return it->second;
}

TumDataset LoadTumDataset(const std::string& root, const std::string& pairs, int max_pairs) {
  TumLoadOptions options;
  options.max_pairs = max_pairs;
  return LoadTumDataset(root, pairs, options);
}

TumDataset LoadTumDataset(const std::string& root, const std::string& pairs,
                          const TumLoadOptions& options) {
  TumDataset ds;
  ds.root = root;
  ds.pairs_file = JoinPath(root, pairs);
  std::vector<TumPair> all = ReadTumPairs(ds.pairs_file);
  const size_t max_pairs = options.max_pairs > 0 ? static_cast<size_t>(options.max_pairs) : 0;
  // Without skipping, the cut comes first so the lines after it are never
  // validated (a quick run on the head of a large file).
  if (!options.skip_missing_camera_images && max_pairs > 0 && all.size() > max_pairs) {
    all.resize(max_pairs);
  }
  const std::string coords_file = JoinPath(root, "texture_coords.json");
  ds.faces = ReadTextureCoords(coords_file);
  for (const TumPair& p : all) {
    if (max_pairs > 0 && ds.pairs.size() >= max_pairs) break;
    const std::string facade = ds.FacadeImagePath(p);
    if (!FileExists(facade)) {
      ThrowInputError(ds.pairs_file, p.line, "facade image not found: " + facade);
    }
    const std::string base = BaseName(p.facade_path);
    if (ds.faces.find(base) == ds.faces.end()) {
      ThrowInputError(ds.pairs_file, p.line,
                      "facade '" + base + "' has no entry in " + coords_file);
    }
    const std::string image = ds.CameraImagePath(p);
    if (!FileExists(image)) {
      if (options.skip_missing_camera_images) {
        ds.skipped_lines.push_back(p.line);
        continue;
      }
      ThrowInputError(ds.pairs_file, p.line, "camera image not found: " + image);
    }
    ds.pairs.push_back(p);
  }
  return ds;
}

}  // namespace citymatch
