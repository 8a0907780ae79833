#pragma once

#include <map>
#include <string>
#include <vector>

#include "citymatch/citygml/texture_mapping.h"
#include "citymatch/geometry/camera.h"
#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// One line of a seed pairs file:
// `facade_image camera_image K(9) R(9) t(3)`, (R, t) = cam_from_world.
struct TumPair {
  std::string facade_path;  // as written in the file (relative to the dataset root)
  std::string image_path;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Rigid3d cam_from_world;
  int line = 0;  // 1-based line in the pairs file
};

// Parses a pairs file. Errors (Error, "file:line: ...") for a wrong token
// count, a non-finite or unparsable number, R not a rotation (1e-4), K not an
// upper-triangular intrinsic matrix with positive focal lengths. Empty lines
// are skipped; CRLF accepted.
std::vector<TumPair> ReadTumPairs(const std::string& pairs_file);

// Writes a pairs file in the seed format (full double precision, LF).
std::string FormatTumPairs(const std::vector<TumPair>& pairs);

// A whole dataset in the seed layout: root folder + pairs + faces, with
// every referenced image and texture entry checked to exist.
struct TumDataset {
  std::string root;
  std::string pairs_file;
  std::vector<TumPair> pairs;
  std::map<std::string, TexturedFace> faces;  // keyed by texture basename
  // Pairs-file lines dropped because their camera image is absent (only
  // with TumLoadOptions::skip_missing_camera_images).
  std::vector<int> skipped_lines;

  std::string FacadeImagePath(const TumPair& p) const;
  std::string CameraImagePath(const TumPair& p) const;
  const TexturedFace& FaceFor(const TumPair& p) const;  // by basename of facade_path
};

// Loads root/pairs (pairs relative to root unless absolute) and
// root/texture_coords.json. Errors, naming the pairs file and line: missing
// facade or camera image, facade without a texture entry. `max_pairs` > 0
// keeps only the first N pairs (checked before the rest are validated).
TumDataset LoadTumDataset(const std::string& root, const std::string& pairs = "pairs.txt",
                          int max_pairs = 0);

struct TumLoadOptions {
  // > 0: keep at most this many pairs (with skipping: this many kept pairs).
  int max_pairs = 0;
  // The seed's pairs.txt names 358 car images of which a checkout usually
  // holds a few; a benchmark may run on those that are present. Missing
  // facade textures and texture entries stay errors either way.
  bool skip_missing_camera_images = false;
};
TumDataset LoadTumDataset(const std::string& root, const std::string& pairs,
                          const TumLoadOptions& options);

}  // namespace citymatch
