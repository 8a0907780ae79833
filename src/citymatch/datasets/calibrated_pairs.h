#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// One line of a glue-factory `pairs_calibrated.txt` (MegaDepth-1500 layout):
// `name0 name1 K0(9) K1(9) R(9) t(3)`, row-major, (R, t) = T_0to1 mapping
// camera-0 coordinates to camera-1 coordinates. K is in the ORIGINAL image
// resolution; the benchmark scales it with the resize.
struct CalibratedPair {
  std::string name0;  // relative to the images folder
  std::string name1;
  Eigen::Matrix3d K0 = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d K1 = Eigen::Matrix3d::Identity();
  Rigid3d cam1_from_cam0;
  int line = 0;  // 1-based line in the pairs file
};

// Parses a pairs file. Errors (Error, "file:line: ...") for a token count
// other than 32, a non-finite or unparsable number, R not a rotation (1e-4),
// K not a pinhole intrinsic matrix (upper triangular, K[8] = 1, positive
// focal lengths, zero skew: the reference keeps only fx fy cx cy, so a skew
// would be dropped silently). Empty lines are skipped; CRLF accepted.
std::vector<CalibratedPair> ReadCalibratedPairs(const std::string& pairs_file);

// Writes a pairs file in the same format (full double precision, LF).
std::string FormatCalibratedPairs(const std::vector<CalibratedPair>& pairs);

struct CalibratedPairsDataset {
  std::string root;
  std::string images_dir;  // root/images
  std::string pairs_file;
  std::vector<CalibratedPair> pairs;

  std::string ImagePath(const std::string& name) const;
};

// Loads root/pairs (relative to root unless absolute) with the images under
// root/images/. A missing image is an error naming the pairs file and line.
CalibratedPairsDataset LoadCalibratedPairs(const std::string& root,
                                           const std::string& pairs = "pairs_calibrated.txt");

}  // namespace citymatch
