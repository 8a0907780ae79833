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

// One entry as it streamed past: whether it is an object, and its "st" and
// "xyz" values (the string, or the JSON type found instead).
struct RawEntry {
  std::string name;
  bool is_object = false;
  std::string value[2];      // st, xyz
  const char* type[2] = {};  // nullptr: key absent
};

// The entries of texture_coords.json from one SAX pass, with the duplicate
// key check of ParseJsonInput: a DOM of a city's file costs more than the
// rest of the reading.
class EntryReader : public JsonDuplicateKeyCheck {
 public:
  using JsonDuplicateKeyCheck::JsonDuplicateKeyCheck;

  bool null() override { return Scalar("null"); }
  bool boolean(bool) override { return Scalar("boolean"); }
  bool number_integer(number_integer_t) override { return Scalar("number"); }
  bool number_unsigned(number_unsigned_t) override { return Scalar("number"); }
  bool number_float(number_float_t, const string_t&) override { return Scalar("number"); }
  bool string(string_t& v) override {
    if (InEntryObject() && field_ >= 0) entries_.back().value[field_] = std::move(v);
    return Scalar("string");
  }
  bool start_object(std::size_t n) override {
    Container("object");
    stack_.push_back(true);
    return JsonDuplicateKeyCheck::start_object(n);
  }
  bool end_object() override {
    stack_.pop_back();
    return JsonDuplicateKeyCheck::end_object();
  }
  bool start_array(std::size_t) override {
    Container("array");
    stack_.push_back(false);
    return true;
  }
  bool end_array() override {
    stack_.pop_back();
    return true;
  }
  bool key(string_t& k) override {
    JsonDuplicateKeyCheck::key(k);
    if (stack_.size() == 1) {
      entries_.emplace_back();
      entries_.back().name = k;
      field_ = -1;
    } else if (InEntryObject()) {
      field_ = k == "st" ? 0 : k == "xyz" ? 1 : -1;
      if (field_ >= 0) entries_.back().type[field_] = "?";  // the value follows
    }
    return true;
  }

  const char* root_type = nullptr;
  std::vector<RawEntry>& entries() { return entries_; }

 private:
  // A value at the depth of an entry (1) or of its fields (2).
  bool Scalar(const char* type) {
    if (stack_.empty()) root_type = type;
    Value(type);
    return true;
  }
  void Container(const char* type) {
    if (stack_.empty()) root_type = type;
    Value(type);
  }
  void Value(const char* type) {
    if (stack_.size() == 1 && stack_[0]) {
      entries_.back().is_object = std::string(type) == "object";
    } else if (InEntryObject() && field_ >= 0) {
      entries_.back().type[field_] = type;
    }
  }
  // Directly inside an entry's object (root object > entry object).
  bool InEntryObject() const { return stack_.size() == 2 && stack_[0] && stack_[1]; }

  std::vector<bool> stack_;  // open containers, true for an object
  int field_ = -1;           // in an entry: 0 after "st", 1 after "xyz"
  std::vector<RawEntry> entries_;
};

// The face of one entry, its numbers checked for count and finiteness.
TexturedFace ParseEntry(const std::string& json_file, int line, const RawEntry& value) {
  const std::string& name = value.name;
  const std::string where = "entry '" + name + "': ";
  if (!value.is_object) {
    ThrowInputError(json_file, line, where + "expected an object with \"st\" and \"xyz\"");
  }
  const char* keys[2] = {"st", "xyz"};
  for (int k = 0; k < 2; ++k) {
    if (value.type[k] == nullptr) {
      ThrowInputError(json_file, line, where + "missing key \"" + keys[k] + "\"");
    }
    if (std::string(value.type[k]) != "string") {
      ThrowInputError(json_file, line,
                      where + "\"" + keys[k] +
                          "\" must be a string of space-separated numbers, found " + value.type[k]);
    }
  }
  const std::vector<double> st = ParseNumberList(json_file, line, name, "st", value.value[0]);
  const std::vector<double> xyz = ParseNumberList(json_file, line, name, "xyz", value.value[1]);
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
  EntryReader reader(json_file, text);
  if (!nlohmann::json::sax_parse(text, &reader)) {
    // A syntax error or an out-of-range number: the DOM parse names it.
    ParseJsonInput(json_file, text);
    ThrowInputError(json_file, 0, "invalid JSON");
  }
  if (reader.root_type == nullptr || std::string(reader.root_type) != "object") {
    ThrowInputError(json_file, 1,
                    "expected a JSON object keyed by texture file name, found " +
                        std::string(reader.root_type ? reader.root_type : "nothing"));
  }
  // Entries in key order (as a std::map of the DOM held them), so the first
  // bad entry reported is the one it was before; the lines of all keys come
  // from one pass, and each face goes in at the end of `faces`.
  std::vector<RawEntry>& entries = reader.entries();
  std::sort(entries.begin(), entries.end(),
            [](const RawEntry& a, const RawEntry& b) { return a.name < b.name; });
  const JsonKeyLines key_lines(text);
  std::map<std::string, TexturedFace> faces;
  for (const RawEntry& entry : entries) {
    const int line = key_lines.Line(entry.name);
    TexturedFace face = ParseEntry(json_file, line, entry);
    CheckRing(json_file, line, face);
    WarnStOutsideUnitSquare(json_file, line, face);
    faces.emplace_hint(faces.end(), entry.name, std::move(face));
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
