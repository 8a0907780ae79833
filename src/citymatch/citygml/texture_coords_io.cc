#include "citymatch/citygml/texture_coords_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>

#include "citymatch/citygml/json_input.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/core/log.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {
namespace {

// Below this a ring has no usable plane (a real wall is >= 1 m^2).
constexpr double kMinRingArea = 1e-9;

std::vector<double> ParseNumberList(const std::string& file, int line, const std::string& entry,
                                    const std::string& key, const std::string& value) {
  // The tokens of SplitWhitespace, one reused buffer (a coordinate such as
  // "5336000.0410000002" is longer than the short-string buffer, and a
  // city's file has millions of them).
  std::vector<double> out;
  std::string token;
  size_t i = 0;
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (true) {
    while (i < value.size() && space(value[i])) ++i;
    if (i >= value.size()) break;
    size_t end = i;
    while (end < value.size() && !space(value[end])) ++end;
    token.assign(value, i, end - i);
    i = end;
    double v = 0.0;
    if (!ParseFiniteDouble(token, &v)) {
      ThrowInputError(file, line,
                      "entry '" + entry + "': \"" + key + "\" value " +
                          std::to_string(out.size() + 1) + " is not a finite number: '" + token +
                          "'");
    }
    out.push_back(v);
  }
  return out;
}

int CountDistinct(const std::vector<Eigen::Vector3d>& xyz) {
  std::vector<Eigen::Vector3d> seen;
  for (const Eigen::Vector3d& p : xyz) {
    if (std::none_of(seen.begin(), seen.end(), [&](const Eigen::Vector3d& q) { return q == p; })) {
      seen.push_back(p);
    }
  }
  return static_cast<int>(seen.size());
}

// The face of one entry, its numbers checked for count and finiteness.
TexturedFace ParseEntry(const std::string& json_file, int line, const std::string& name,
                        const nlohmann::json& value) {
  const std::string where = "entry '" + name + "': ";
  if (!value.is_object()) {
    ThrowInputError(json_file, line, where + "expected an object with \"st\" and \"xyz\"");
  }
  for (const char* key : {"st", "xyz"}) {
    if (!value.contains(key)) {
      ThrowInputError(json_file, line, where + "missing key \"" + key + "\"");
    }
    if (!value[key].is_string()) {
      ThrowInputError(json_file, line,
                      where + "\"" + key +
                          "\" must be a string of space-separated numbers, found " +
                          value[key].type_name());
    }
  }
  const std::vector<double> st =
      ParseNumberList(json_file, line, name, "st", value["st"].get<std::string>());
  const std::vector<double> xyz =
      ParseNumberList(json_file, line, name, "xyz", value["xyz"].get<std::string>());
  if (st.size() % 2 != 0) {
    ThrowInputError(json_file, line,
                    where + "\"st\" has " + std::to_string(st.size()) +
                        " values, expected an even count (s t pairs)");
  }
  if (xyz.size() % 3 != 0) {
    ThrowInputError(json_file, line,
                    where + "\"xyz\" has " + std::to_string(xyz.size()) +
                        " values, expected a multiple of 3 (X Y Z triples)");
  }
  if (st.size() / 2 != xyz.size() / 3) {
    ThrowInputError(json_file, line,
                    where + "vertex count mismatch: " + std::to_string(st.size() / 2) +
                        " st vertices vs " + std::to_string(xyz.size() / 3) + " xyz vertices");
  }
  TexturedFace face;
  face.name = name;
  for (size_t i = 0; i < st.size() / 2; ++i) {
    face.st.emplace_back(st[2 * i], st[2 * i + 1]);
    face.xyz.emplace_back(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
  }
  return face;
}

// Rejects a ring that maps no texture pixel to a wall.
void CheckRing(const std::string& json_file, int line, const TexturedFace& face) {
  const std::string where = "entry '" + face.name + "': ";
  const int distinct = CountDistinct(face.xyz);
  if (distinct < 3) {
    ThrowInputError(
        json_file, line,
        where + "ring has " + std::to_string(distinct) + " distinct vertices, expected at least 3");
  }
  const double area = RingArea(face.xyz);
  if (!(area >= kMinRingArea) || RingNormal(face.xyz).isZero(0.0)) {
    ThrowInputError(json_file, line,
                    where + "degenerate ring (area " + FormatShort(area, 3) +
                        " m^2, vertices collinear or coincident)");
  }
  double st_scale = 0.0;
  for (const Eigen::Vector2d& p : face.st) st_scale = std::max(st_scale, (p - face.st[0]).norm());
  // 2 * SignedArea2d is the shoelace sum itself (scaling by 2 is exact).
  if (!(std::abs(2.0 * SignedArea2d(face.st)) > 1e-12 * st_scale * st_scale)) {
    ThrowInputError(json_file, line, where + "degenerate ring (texture coordinates collinear)");
  }
}

// The rule of texture_mapping.h, as extract applies it: st outside [0, 1]
// is a warning here (the entry is kept), non-finite st an error (above).
void WarnStOutsideUnitSquare(const std::string& json_file, int line, const TexturedFace& face) {
  const double outside = StOutsideUnitSquare(face.st);
  if (!(outside > kStRounding)) return;
  LogWarning(FormatLocation(
      json_file, line,
      "entry '" + face.name + "': texture coordinates outside [0, 1] by up to " +
          FormatShort(outside) +
          (outside > kStSlack ? " (a wrapping texture: each pixel maps to one repeat only)"
                              : "; kept")));
}

}  // namespace

std::map<std::string, TexturedFace> ReadTextureCoords(const std::string& json_file) {
  const std::string text = ReadFile(json_file);
  const nlohmann::json root = ParseJsonInput(json_file, text);
  if (!root.is_object()) {
    ThrowInputError(json_file, 1,
                    "expected a JSON object keyed by texture file name, found " +
                        std::string(root.type_name()));
  }
  // Linear in the file: the lines of all keys from one pass, and the
  // entries arrive in key order (nlohmann's object is a std::map), so each
  // goes in at the end of `faces`.
  const JsonKeyLines key_lines(text);
  std::map<std::string, TexturedFace> faces;
  for (auto it = root.begin(); it != root.end(); ++it) {
    const int line = key_lines.Line(it.key());
    TexturedFace face = ParseEntry(json_file, line, it.key(), it.value());
    CheckRing(json_file, line, face);
    WarnStOutsideUnitSquare(json_file, line, face);
    faces.emplace_hint(faces.end(), it.key(), std::move(face));
  }
  return faces;
}

std::string FormatTextureCoords(const std::map<std::string, TexturedFace>& faces) {
  // The text of nlohmann::ordered_json's dump(4), written entry by entry:
  // building an ordered_json costs a linear key search per insertion,
  // quadratic at city scale.
  if (faces.empty()) return "{}\n";
  std::string out = "{\n";
  bool first = true;
  for (const auto& [name, face] : faces) {
    std::string st, xyz;
    for (const Eigen::Vector2d& p : face.st) {
      for (int i = 0; i < 2; ++i) st += (st.empty() ? "" : " ") + FormatRoundTrip(p(i));
    }
    for (const Eigen::Vector3d& p : face.xyz) {
      for (int i = 0; i < 3; ++i) xyz += (xyz.empty() ? "" : " ") + FormatRoundTrip(p(i));
    }
    if (!first) out += ",\n";
    first = false;
    out += "    " + nlohmann::json(name).dump() +
           ": {\n        \"st\": " + nlohmann::json(st).dump() +
           ",\n        \"xyz\": " + nlohmann::json(xyz).dump() + "\n    }";
  }
  return out + "\n}\n";
}

nlohmann::json ReadRawTextureCoords(const std::string& json_file) {
  return ParseJsonInput(json_file, ReadFile(json_file));
}

}  // namespace citymatch
