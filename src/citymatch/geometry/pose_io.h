#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "citymatch/geometry/rigid3d.h"

namespace citymatch {

// The camera numbers that the line-based dataset files share: K(9), R(9),
// both row-major, and t(3), as whitespace-separated tokens after the names.
// Seed pairs files hold `facade_image camera_image K R t`, glue-factory's
// pairs_calibrated.txt `name0 name1 K0 K1 R t`, cameras files
// `image K R t width height`. Errors are "file:line: what".

// The tolerance on RotationDefect that pose files are read with: it passes R
// printed to 6 decimals (defect ~1e-6) and catches a transposed, scaled or
// garbled matrix.
constexpr double kPoseFileRotationTolerance = 1e-4;

// Parses tokens[first, first + count) as finite numbers. For the first token
// that is not one, throws Error "file:line: " + describe(field, token), with
// `field` the token's 1-based position in the line.
std::vector<double> ParseFiniteFields(
    const std::string& file, int line, const std::vector<std::string>& tokens, size_t first,
    size_t count, const std::function<std::string(int field, const std::string& token)>& describe);

// Reads a pairs file line by line: empty lines are skipped (CRLF accepted);
// every other line must hold `num_fields` tokens, two names and then finite
// numbers, else Error "file:line: expected N fields (<layout>), found M" or
// "file:line: field F (<field_name(F)>) is not a finite number: 'x'". Calls
// on_line with the 1-based line, its tokens and its numbers, line after
// line, so an error in an earlier line is reported first.
void ForEachPairsLine(const std::string& file, int num_fields, const std::string& layout,
                      const std::function<std::string(int field)>& field_name,
                      const std::function<void(int line, const std::vector<std::string>& tokens,
                                               const std::vector<double>& values)>& on_line);

// The 3x3 matrix of values[offset, offset + 9), row-major.
Eigen::Matrix3d Matrix3dFromRowMajor(const std::vector<double>& values, size_t offset);
// values[offset, offset + 3).
Eigen::Vector3d Vector3dFrom(const std::vector<double>& values, size_t offset);

// Empty when K is a pinhole intrinsic matrix (upper triangular, K[8] = 1 to
// 1e-12, positive focal lengths and, unless `allow_skew`, zero skew), else
// why not.
std::string IntrinsicDefect(const Eigen::Matrix3d& k, bool allow_skew);

// Throws Error "file:line: R is not a rotation (max defect 3.0e-02 > 1e-4)"
// unless RotationDefect(r) <= kPoseFileRotationTolerance.
void CheckPoseFileRotation(const std::string& file, int line, const Eigen::Matrix3d& r);

// Appends " v" for each entry of m (row-major) or v, in full precision.
void AppendRowMajor(const Eigen::Matrix3d& m, std::string* out);
void AppendVector(const Eigen::Vector3d& v, std::string* out);

// One line of a cameras file: `image K(9) R(9) t(3) width height\n`, full
// precision.
std::string FormatCameraLine(const std::string& image, const Eigen::Matrix3d& k,
                             const Rigid3d& cam_from_world, int width, int height);

}  // namespace citymatch
