#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace citymatch {

// One HPatches pair: image 1 of a sequence against image q (q = 2..6).
struct HPatchesPair {
  std::string sequence;  // e.g. "v_graffiti"
  int query = 0;         // q
  std::string image0_path;
  std::string image1_path;
  std::string homography_path;
  // H_1_q as stored: x_q ~ H x_1 in ORIGINAL pixels.
  Eigen::Matrix3d query_from_reference = Eigen::Matrix3d::Identity();

  // "v_graffiti/2": the pair's stable name in records and tables.
  std::string name() const { return sequence + "/" + std::to_string(query); }
};

// The sequences glue-factory (and the papers before it) leave out because
// their images are very large.
const std::vector<std::string>& HPatchesExcludedSequences();

// The folder holding the sequences: `root/hpatches-sequences-release` when it
// exists, else `root` itself. Throws Error when neither holds a sequence.
std::string HPatchesSequencesDir(const std::string& root);

// All pairs (1, q), q = 2..6, of every sequence but the excluded ones, in
// sorted sequence order (glue-factory's order). `subset` is "" (all), "i"
// (illumination) or "v" (viewpoint). Every image and homography file is
// checked here, so a broken dataset fails before any work starts; errors
// name the file.
std::vector<HPatchesPair> ListHPatchesPairs(const std::string& root, const std::string& subset);

// Reads a 3x3 homography (9 whitespace-separated numbers on any lines).
// Throws Error naming the file for a wrong count, a non-number, a
// non-finite value or a singular matrix.
Eigen::Matrix3d ReadHPatchesHomography(const std::string& path);

}  // namespace citymatch
