// texture_coords.json and facades.json at city scale: read in one pass,
// with the results (faces, error lines) of the per-entry scan they replace.
#include "citymatch/citygml/texture_coords_io.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "citymatch/citygml/json_input.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/core/test_util.h"
#include "citymatch/datasets/facade_set.h"
#include "citymatch/datasets/synthetic.h"

namespace citymatch {
namespace {

const std::string kTumCoords =
    std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade/texture_coords.json";

// Every key of the parsed JSON (any depth).
void CollectKeys(const nlohmann::json& j, std::vector<std::string>* keys) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      keys->push_back(it.key());
      CollectKeys(it.value(), keys);
    }
  } else if (j.is_array()) {
    for (const auto& v : j) CollectKeys(v, keys);
  }
}

void ExpectSameLinesAsScan(const std::string& text) {
  const JsonKeyLines lines(text);
  std::vector<std::string> keys;
  CollectKeys(nlohmann::json::parse(text), &keys);
  ASSERT_FALSE(keys.empty());
  for (const std::string& key : keys) {
    ASSERT_EQ(lines.Line(key), LineOfJsonKey(text, key)) << key;
  }
  EXPECT_EQ(lines.Line("no such key"), 0);
}

// A texture_coords.json of n walls, written the way the seed writes them.
std::map<std::string, TexturedFace> GeneratedFaces(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::map<std::string, TexturedFace> faces;
  for (int i = 0; i < n; ++i) {
    TexturedFace f;
    char name[64];
    std::snprintf(name, sizeof(name), "wall_%06d_%x.jpg", i, static_cast<unsigned>(rng()));
    f.name = name;
    const Eigen::Vector3d o(691000 + 1000 * u(rng), 5336000 + 1000 * u(rng), 515 + u(rng));
    const double w = 3 + 20 * u(rng), h = 3 + 20 * u(rng), a = 2 * M_PI * u(rng);
    const Eigen::Vector3d d(std::cos(a), std::sin(a), 0);
    const Eigen::Vector3d x[4] = {o, o + w * d, o + w * d + Eigen::Vector3d(0, 0, h),
                                  o + Eigen::Vector3d(0, 0, h)};
    const Eigen::Vector2d st[4] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    for (int k = 0; k <= 4; ++k) {
      f.xyz.push_back(x[k % 4]);
      f.st.push_back(st[k % 4]);
    }
    faces[f.name] = f;
  }
  return faces;
}

void ExpectSameFaces(const std::map<std::string, TexturedFace>& a,
                     const std::map<std::string, TexturedFace>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (auto ia = a.begin(), ib = b.begin(); ia != a.end(); ++ia, ++ib) {
    ASSERT_EQ(ia->first, ib->first);
    ASSERT_EQ(ia->second.name, ib->second.name);
    ASSERT_EQ(ia->second.xyz, ib->second.xyz) << ia->first;  // bit for bit
    ASSERT_EQ(ia->second.st, ib->second.st) << ia->first;
  }
}

TEST(JsonKeyLines, SameLinesAsTheScanOnSharedData) { ExpectSameLinesAsScan(ReadFile(kTumCoords)); }

TEST(JsonKeyLines, SameLinesAsTheScanOnIrregularLayout) {
  // Keys on one line, keys split from their colon by newlines, escaped
  // quotes inside values, nested keys with the names of outer ones, arrays.
  const std::string text =
      "{\"a\": {\"st\": \"x \\\"b\\\": y\", \"xyz\"\n\n  :\n \"1\"},\n"
      "  \"b\" : [ {\"a\": 1}, {\"c\":\n2} ], \"st\": {\"st\": {\"deep\": null}},\n"
      "\"e\\\\\": 3, \"d\":\"\\\"c\\\":\"}\n";
  ExpectSameLinesAsScan(text);
  const JsonKeyLines lines(text);
  EXPECT_EQ(lines.Line("xyz"), 1);  // the line of the key, not of its colon
  EXPECT_EQ(lines.Line("b"), 5);
  EXPECT_EQ(lines.Line("deep"), 6);
}

TEST(JsonKeyLines, SameLinesAsTheScanOnALargeFile) {
  ExpectSameLinesAsScan(FormatTextureCoords(GeneratedFaces(3000, 7)));
}

// The old writer: one ordered_json, dumped with indent 4.
std::string FormatWithOrderedJson(const std::map<std::string, TexturedFace>& faces) {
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

TEST(FormatTextureCoords, SameTextAsOneOrderedJsonDump) {
  const auto shared = ReadTextureCoords(kTumCoords);
  EXPECT_EQ(FormatTextureCoords(shared), FormatWithOrderedJson(shared));
  auto generated = GeneratedFaces(500, 3);
  generated["quote \" and back\\slash \u00e9\t.jpg"] = generated.begin()->second;
  EXPECT_EQ(FormatTextureCoords(generated), FormatWithOrderedJson(generated));
  EXPECT_EQ(FormatTextureCoords({}), FormatWithOrderedJson({}));
}

TEST(ReadTextureCoords, LargeFileReadsBackExactly) {
  ScopedTempDir dir;
  const std::map<std::string, TexturedFace> faces = GeneratedFaces(20000, 11);
  const std::string file = JoinPath(dir.path(), "texture_coords.json");
  WriteFileAtomic(file, FormatTextureCoords(faces));
  ExpectSameFaces(ReadTextureCoords(file), faces);
}

TEST(ReadTextureCoords, LargeFileErrorNamesTheLineTheScanFinds) {
  ScopedTempDir dir;
  std::map<std::string, TexturedFace> faces = GeneratedFaces(5000, 13);
  auto bad = std::next(faces.begin(), 3777);
  bad->second.xyz.pop_back();  // vertex count mismatch with st
  const std::string text = FormatTextureCoords(faces);
  const std::string file = JoinPath(dir.path(), "texture_coords.json");
  WriteFileAtomic(file, text);
  const std::string error = ErrorOf([&] { ReadTextureCoords(file); });
  const int line = LineOfJsonKey(text, bad->first);
  ASSERT_GT(line, 3777);
  EXPECT_NE(error.find(file + ":" + std::to_string(line) + ":"), std::string::npos) << error;
  EXPECT_NE(error.find(bad->first), std::string::npos) << error;
}

// The streaming reader on structures the DOM reader saw as values: errors
// name the JSON type found, whatever is nested inside.
TEST(ReadTextureCoords, NestedAndMisplacedValuesNameTheirType) {
  ScopedTempDir dir;
  const std::string file = JoinPath(dir.path(), "texture_coords.json");
  auto error_for = [&](const std::string& text) {
    WriteFileAtomic(file, text);
    return ErrorOf([&] { ReadTextureCoords(file); });
  };
  EXPECT_NE(error_for("[{\"a\": {\"st\": \"1\"}}]").find("found array"), std::string::npos);
  EXPECT_NE(error_for("\"x\"").find("found string"), std::string::npos);
  const std::string nested = error_for(
      "{\"a.jpg\": {\"st\": {\"st\": \"0 0 1 0 1 1\", \"xyz\": [1]}, \"xyz\": \"1 2 3\"}}");
  EXPECT_NE(nested.find(file + ":1: entry 'a.jpg': \"st\" must be a string of space-separated "
                               "numbers, found object"),
            std::string::npos)
      << nested;
  EXPECT_NE(error_for("{\"a.jpg\": [\"st\", \"xyz\"]}").find("expected an object"),
            std::string::npos);
  EXPECT_NE(
      error_for("{\"a.jpg\": {\"st\": \"0 0\", \"other\": \"x\"}}").find("missing key \"xyz\""),
      std::string::npos);
  EXPECT_NE(error_for("{\"b.jpg\": {\"st\": 1, \"xyz\": \"\"},\n \"a.jpg\": 5}")
                .find(":2: entry 'a.jpg'"),
            std::string::npos);  // entries are checked in name order
  EXPECT_NE(error_for("{\"a.jpg\": {\"st\": \"1\"}, \"a.jpg\": {}}").find("duplicate key"),
            std::string::npos);
  EXPECT_NE(error_for("{\"a.jpg\": {\"st\": 1e999}}").find("out of the range of a double"),
            std::string::npos);
  EXPECT_NE(error_for("{\"a.jpg\": {\"st\": ").find("malformed JSON"), std::string::npos);
}

TEST(FacadeSet, CityFacadesJsonAndCoordsReadAsWritten) {
  ScopedTempDir dir;
  SynthCityOptions o;
  o.out_dir = JoinPath(dir.path(), "city");
  o.num_buildings = 300;
  o.write_textures = false;
  SynthesizeCity(o);
  const FacadeSet set = LoadFacadeSet(o.out_dir, /*require_images=*/false);
  // facades.json through the checked reader equals a plain parse.
  EXPECT_EQ(set.extra, nlohmann::json::parse(ReadFile(JoinPath(o.out_dir, "facades.json"))));
  ASSERT_EQ(set.extra.size(), 1200u);
  // texture_coords.json equals a plain parse, entry by entry.
  const nlohmann::json raw =
      nlohmann::json::parse(ReadFile(JoinPath(o.out_dir, "texture_coords.json")));
  ASSERT_EQ(set.faces.size(), raw.size());
  for (const auto& [name, face] : set.faces) {
    std::string xyz;
    for (const Eigen::Vector3d& p : face.xyz) {
      for (int i = 0; i < 3; ++i) xyz += (xyz.empty() ? "" : " ") + FormatRoundTrip(p(i));
    }
    ASSERT_EQ(xyz, raw.at(name).at("xyz").get<std::string>()) << name;
  }
  ASSERT_TRUE(set.index);
  EXPECT_EQ(set.index->size(), set.faces.size());
}

}  // namespace
}  // namespace citymatch
