#include "citymatch/datasets/tum_facade.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/geometry/pose_io.h"

namespace citymatch {

namespace {

constexpr int kPairFields = 23;
// Below this a ring has no usable plane (a real wall is >= 1 m^2).
constexpr double kMinRingArea = 1e-9;

std::string FormatShort(double v, const char* fmt) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, v);
  return buf;
}

// Name of a 1-based numeric field of a pairs line, for error messages.
std::string PairFieldName(int field) {
  const int i = field - 3;
  if (i < 9) return "K[" + std::to_string(i) + "]";
  if (i < 18) return "R[" + std::to_string(i - 9) + "]";
  return "t[" + std::to_string(i - 18) + "]";
}

// 1-based line of the first `"key"` followed by a colon in the raw JSON
// text; 0 when not found. nlohmann keeps no positions, and naming the line
// is what lets a user find the entry in a 37-entry file.
int LineOfKey(const std::string& text, const std::string& key) {
  const std::string quoted = "\"" + key + "\"";
  size_t pos = 0;
  while ((pos = text.find(quoted, pos)) != std::string::npos) {
    size_t after = pos + quoted.size();
    while (after < text.size() && std::isspace(static_cast<unsigned char>(text[after]))) ++after;
    if (after < text.size() && text[after] == ':') {
      return 1 + static_cast<int>(std::count(text.begin(), text.begin() + pos, '\n'));
    }
    pos += quoted.size();
  }
  return 0;
}

int LineOfByte(const std::string& text, size_t byte) {
  byte = std::min(byte, text.size());
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + byte, '\n'));
}

std::vector<double> ParseNumberList(const std::string& file, int line, const std::string& entry,
                                    const std::string& key, const std::string& value) {
  std::vector<double> out;
  const std::vector<std::string> tokens = SplitWhitespace(value);
  out.reserve(tokens.size());
  for (size_t i = 0; i < tokens.size(); ++i) {
    double v = 0.0;
    if (!ParseFiniteDouble(tokens[i], &v)) {
      ThrowInputError(file, line,
                      "entry '" + entry + "': \"" + key + "\" value " + std::to_string(i + 1) +
                          " is not a finite number: '" + tokens[i] + "'");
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

}  // namespace

std::vector<TumPair> ReadTumPairs(const std::string& pairs_file) {
  const std::vector<std::string> lines = SplitLines(ReadFile(pairs_file));
  std::vector<TumPair> pairs;
  for (size_t li = 0; li < lines.size(); ++li) {
    const int line = static_cast<int>(li) + 1;
    const std::vector<std::string> tok = SplitWhitespace(lines[li]);
    if (tok.empty()) continue;
    if (static_cast<int>(tok.size()) != kPairFields) {
      ThrowInputError(pairs_file, line,
                      "expected " + std::to_string(kPairFields) +
                          " fields (facade_image camera_image K(9) R(9) t(3)), found " +
                          std::to_string(tok.size()));
    }
    const std::vector<double> v = ParseFiniteFields(
        pairs_file, line, tok, 2, kPairFields - 2, [](int field, const std::string& token) {
          return "field " + std::to_string(field) + " (" + PairFieldName(field) +
                 ") is not a finite number: '" + token + "'";
        });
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
  }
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

std::map<std::string, TexturedFace> ReadTextureCoords(const std::string& json_file) {
  const std::string text = ReadFile(json_file);
  nlohmann::json root;
  try {
    root = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    ThrowInputError(json_file, LineOfByte(text, e.byte > 0 ? e.byte - 1 : 0),
                    "malformed JSON (byte " + std::to_string(e.byte) + "): " + e.what());
  }
  if (!root.is_object()) {
    ThrowInputError(json_file, 1,
                    "expected a JSON object keyed by texture file name, found " +
                        std::string(root.type_name()));
  }
  std::map<std::string, TexturedFace> faces;
  for (auto it = root.begin(); it != root.end(); ++it) {
    const std::string& name = it.key();
    const int line = LineOfKey(text, name);
    const std::string where = "entry '" + name + "': ";
    const nlohmann::json& value = it.value();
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
    const int distinct = CountDistinct(face.xyz);
    if (distinct < 3) {
      ThrowInputError(json_file, line,
                      where + "ring has " + std::to_string(distinct) +
                          " distinct vertices, expected at least 3");
    }
    const double area = RingArea(face.xyz);
    if (!(area >= kMinRingArea) || RingNormal(face.xyz).isZero(0.0)) {
      ThrowInputError(json_file, line,
                      where + "degenerate ring (area " + FormatShort(area, "%.3g") +
                          " m^2, vertices collinear or coincident)");
    }
    // Texture coordinates that span no area map no pixel to the wall.
    double st_scale = 0.0;
    for (const Eigen::Vector2d& p : face.st) st_scale = std::max(st_scale, (p - face.st[0]).norm());
    if (!(std::abs(2.0 * SignedArea2d(face.st)) > 1e-12 * st_scale * st_scale)) {
      ThrowInputError(json_file, line, where + "degenerate ring (texture coordinates collinear)");
    }
    faces.emplace(name, std::move(face));
  }
  return faces;
}

std::string FormatTextureCoords(const std::map<std::string, TexturedFace>& faces) {
  nlohmann::ordered_json root = nlohmann::ordered_json::object();
  for (const auto& [name, face] : faces) {
    std::string st, xyz;
    for (const Eigen::Vector2d& p : face.st) {
      for (int i = 0; i < 2; ++i) st += (st.empty() ? "" : " ") + FormatRoundTrip(p(i));
    }
    for (const Eigen::Vector3d& p : face.xyz) {
      for (int i = 0; i < 3; ++i) xyz += (xyz.empty() ? "" : " ") + FormatRoundTrip(p(i));
    }
    root[name] = {{"st", st}, {"xyz", xyz}};
  }
  return root.dump(4) + "\n";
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
