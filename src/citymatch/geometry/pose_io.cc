#include "citymatch/geometry/pose_io.h"

#include <cmath>
#include <cstdio>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/utf8.h"
#include "citymatch/core/format.h"

namespace citymatch {

std::vector<double> ParseFiniteFields(
    const std::string& file, int line, const std::vector<std::string>& tokens, size_t first,
    size_t count, const std::function<std::string(int field, const std::string& token)>& describe) {
  std::vector<double> values(count, 0.0);
  for (size_t i = 0; i < count; ++i) {
    const std::string& token = tokens.at(first + i);
    if (!ParseFiniteDouble(token, &values[i])) {
      ThrowInputError(file, line, describe(static_cast<int>(first + i) + 1, token));
    }
  }
  return values;
}

void ForEachPairsLine(const std::string& file, int num_fields, const std::string& layout,
                      const std::function<std::string(int field)>& field_name,
                      const std::function<void(int line, const std::vector<std::string>& tokens,
                                               const std::vector<double>& values)>& on_line) {
  const std::vector<std::string> lines = SplitLines(ReadFile(file));
  for (size_t li = 0; li < lines.size(); ++li) {
    const int line = static_cast<int>(li) + 1;
    const std::vector<std::string> tok = SplitWhitespace(lines[li]);
    if (tok.empty()) continue;
    CheckUtf8Line(file, line, lines[li]);
    if (static_cast<int>(tok.size()) != num_fields) {
      ThrowInputError(file, line,
                      "expected " + std::to_string(num_fields) + " fields (" + layout +
                          "), found " + std::to_string(tok.size()));
    }
    const std::vector<double> values =
        ParseFiniteFields(file, line, tok, 2, num_fields - 2, [&](int field, const std::string& t) {
          return "field " + std::to_string(field) + " (" + field_name(field) +
                 ") is not a finite number: '" + t + "'";
        });
    on_line(line, tok, values);
  }
}

Eigen::Matrix3d Matrix3dFromRowMajor(const std::vector<double>& values, size_t offset) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = values.at(offset + i);
  return m;
}

Eigen::Vector3d Vector3dFrom(const std::vector<double>& values, size_t offset) {
  return Eigen::Vector3d(values.at(offset), values.at(offset + 1), values.at(offset + 2));
}

std::string IntrinsicDefect(const Eigen::Matrix3d& k, bool allow_skew) {
  if (k(1, 0) != 0.0 || k(2, 0) != 0.0 || k(2, 1) != 0.0) return "not upper triangular";
  if (std::abs(k(2, 2) - 1.0) > 1e-12) {
    return "K[8] = " + FormatRoundTrip(k(2, 2)) + ", expected 1";
  }
  if (!(k(0, 0) > 0.0) || !(k(1, 1) > 0.0)) {
    return "focal lengths must be positive (fx " + FormatRoundTrip(k(0, 0)) + ", fy " +
           FormatRoundTrip(k(1, 1)) + ")";
  }
  if (!allow_skew && k(0, 1) != 0.0) {
    return "skew K[1] = " + FormatRoundTrip(k(0, 1)) +
           " is not supported (the reference camera model has none)";
  }
  return "";
}

void CheckPoseFileRotation(const std::string& file, int line, const Eigen::Matrix3d& r) {
  const double defect = RotationDefect(r);
  if (!(defect <= kPoseFileRotationTolerance)) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.1e", defect);
    ThrowInputError(file, line, std::string("R is not a rotation (max defect ") + buf + " > 1e-4)");
  }
}

void AppendRowMajor(const Eigen::Matrix3d& m, std::string* out) {
  for (int i = 0; i < 9; ++i) *out += " " + FormatRoundTrip(m(i / 3, i % 3));
}

void AppendVector(const Eigen::Vector3d& v, std::string* out) {
  for (int i = 0; i < 3; ++i) *out += " " + FormatRoundTrip(v(i));
}

std::string FormatCameraLine(const std::string& image, const Eigen::Matrix3d& k,
                             const Rigid3d& cam_from_world, int width, int height) {
  std::string line = image;
  AppendRowMajor(k, &line);
  AppendRowMajor(cam_from_world.rotation, &line);
  AppendVector(cam_from_world.translation, &line);
  line += " " + std::to_string(width) + " " + std::to_string(height) + "\n";
  return line;
}

}  // namespace citymatch
