// City models, facade folders and texture_coords.json as untrusted input:
// each defect is an Error naming the file (and line), or a skipped surface
// with a warning, and never a hang, a read outside the model's folder or a
// lost output.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>

#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/extract.h"
#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/datasets/facade_set.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The message of the Error `f` throws ("" and a test failure if none).
template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no Error thrown";
  return "";
}

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

bool AnyContains(const std::vector<std::string>& list, const std::string& a,
                 const std::string& b = "") {
  for (const std::string& s : list) {
    if (Contains(s, a) && Contains(s, b)) return true;
  }
  return false;
}

const char* kGmlHead = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
const char* kGmlRoot =
    "<core:CityModel xmlns:core=\"http://www.opengis.net/citygml/2.0\" "
    "xmlns:gml=\"http://www.opengis.net/gml\"><gml:name>&x;</gml:name></core:CityModel>\n";

// Three textured walls of 4 m x 3 m with textures tex0.png... in `dir`
// (64 x 64 noise), ids w0, w1, w2.
CityModel Walls(const std::string& dir, int n = 3) {
  CityModel m;
  m.crs = m.srs_name = "EPSG:25832";
  for (int i = 0; i < n; ++i) {
    cv::Mat tex(64, 64, CV_8UC3);
    cv::randu(tex, cv::Scalar::all(0), cv::Scalar::all(255));
    WriteImageRGB(JoinPath(dir, "tex" + std::to_string(i) + ".png"), tex);
    Surface s;
    s.id = "w" + std::to_string(i);
    s.surface_id = s.id + "_surface";
    s.building_id = "b1";
    s.type = SurfaceType::kWall;
    s.lod = 2;
    const Eigen::Vector3d o(690000 + 10 * i, 5336000, 500);
    s.rings.push_back({o, o + Eigen::Vector3d(4, 0, 0), o + Eigen::Vector3d(4, 0, 3),
                       o + Eigen::Vector3d(0, 0, 3), o});
    s.ring_ids.push_back(s.id + "_ring");
    SurfaceTexture t;
    t.theme = "rgb";
    t.image_uri = "tex" + std::to_string(i) + ".png";
    t.st.push_back({{0.1, 0.1}, {0.6, 0.1}, {0.6, 0.5}, {0.1, 0.5}, {0.1, 0.1}});
    s.textures.push_back(t);
    m.surfaces.push_back(s);
  }
  return m;
}

void WriteModel(const CityModel& m, const std::string& path) {
  if (Contains(path, ".json")) {
    WriteCityJson(m, path, 0.001, Eigen::Vector3d(690000, 5336000, 500));
  } else {
    WriteCityGml(m, path);
  }
}

// ---------------------------------------------------------------------------
// CityGML: XML security and syntax.

TEST(CityModelXml, EntityBombIsRefusedAtOnce) {
  ScopedTempDir dir;
  std::string bomb = std::string(kGmlHead) + "<!DOCTYPE lolz [\n <!ENTITY x0 \"lol\">\n";
  for (int i = 1; i <= 10; ++i) {
    bomb += " <!ENTITY x" + std::to_string(i) + " \"";
    for (int k = 0; k < 10; ++k) bomb += "&x" + std::to_string(i - 1) + ";";
    bomb += "\">\n";
  }
  bomb += "]>\n" + std::regex_replace(std::string(kGmlRoot), std::regex("&x;"), "&x10;");
  const std::string path = dir.Write("bomb.gml", bomb);
  const auto t0 = std::chrono::steady_clock::now();
  const std::string e = ErrorOf([&] { ReadCityGml(path); });
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  EXPECT_TRUE(Contains(e, path + ":3:")) << e;  // the first <!ENTITY
  EXPECT_TRUE(Contains(e, "declares entities")) << e;
  // Through extract: a failed file, reported as an error.
  ExtractOptions o;
  o.models = {path};
  o.out_dir = JoinPath(dir.path(), "out");
  const ExtractReport r = RunCitygmlExtract(o);
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(AnyContains(r.errors, path, "declares entities")) << r.Format();
}

TEST(CityModelXml, ExternalEntitiesDtdsAndUtf16AreRefused) {
  ScopedTempDir dir;
  const std::string secret = dir.Write("secret.txt", "top secret");
  const std::string entity =
      dir.Write("entity.gml", std::string(kGmlHead) + "<!DOCTYPE x [ <!ENTITY x SYSTEM \"file://" +
                                  secret + "\"> ]>\n" + kGmlRoot);
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadCityGml(entity); }), entity + ":2: the DOCTYPE declares"));
  const std::string dtd = dir.Write(
      "dtd.gml", std::string(kGmlHead) + "<!DOCTYPE x SYSTEM \"file://" + secret + "\">\n" +
                     "<core:CityModel xmlns:core=\"http://www.opengis.net/citygml/2.0\"/>\n");
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadCityGml(dtd); }), "external DTD (SYSTEM)"));
  std::string utf16 = "\xFF\xFE";
  for (char c : std::string("<core:CityModel/>")) utf16 += std::string(1, c) + '\0';
  const std::string wide = dir.Write("utf16.gml", utf16);
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadCityGml(wide); }), "UTF-16"));
  const std::string ebcdic = dir.Write(
      "ebcdic.gml", "<?xml version=\"1.0\" encoding=\"EBCDIC-CP-US\"?>\n<core:CityModel/>\n");
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadCityGml(ebcdic); }), "encoding 'EBCDIC-CP-US'"));
  // A DOCTYPE without entities or external DTD is harmless and read.
  const std::string bare = dir.Write(
      "bare.gml", std::string(kGmlHead) + "<!-- c -->\n<!DOCTYPE core:CityModel>\n" +
                      "<core:CityModel xmlns:core=\"http://www.opengis.net/citygml/2.0\"/>\n");
  EXPECT_NO_THROW(ReadCityGml(bare));
}

TEST(CityModelXml, MalformedXmlIsAnErrorWithItsLine) {
  ScopedTempDir dir;
  struct Case {
    std::string text;
    std::string expect;  // ":line: malformed XML: what"
  };
  const std::vector<Case> cases = {
      {"<?xml version=\"1.0\"?>\n<core:CityModel xmlns:core=\"x\">\n<a>\n</b>\n",
       ":4: malformed XML: end tag </b> does not match <a> (opened at line 3)"},
      {"<?xml version=\"1.0\"?>\n<core:CityModel xmlns:core=\"x\">\n<a>\n\n",
       "malformed XML: element <a> (opened at line 3) is never closed"},
      {"<?xml version=\"1.0\"?>\n<core:CityModel xmlns:core=\"x\">\n\n<a>&nbsp;</a>\n"
       "</core:CityModel>\n",
       ":4: malformed XML: undefined entity &nbsp;"},
      {"<?xml version=\"1.0\"?>\n<core:CityModel xmlns:core=\"x\"/>\n<second/>\n",
       ":3: malformed XML: element <second> after the root element"},
      {"<?xml version=\"1.0\"?>\n<m>\n<a x=1/>\n</m>\n",
       ":3: malformed XML: attribute value in <a> is not quoted"},
      {"<?xml version=\"1.0\"?>\n<m>\n\n<a>\x01</a>\n</m>\n",
       ":4: malformed XML: invalid character U+0001"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string path = dir.Write("bad" + std::to_string(i) + ".gml", cases[i].text);
    const std::string e = ErrorOf([&] { ReadCityGml(path); });
    EXPECT_TRUE(Contains(e, path)) << e;
    EXPECT_TRUE(Contains(e, cases[i].expect)) << e;
  }
  // extract: an error of the run (exit 1), not a warning.
  ExtractOptions o;
  o.models = {JoinPath(dir.path(), "bad0.gml")};
  o.out_dir = JoinPath(dir.path(), "out");
  const ExtractReport r = RunCitygmlExtract(o);
  EXPECT_FALSE(r.ok());
  EXPECT_TRUE(AnyContains(r.errors, "bad0.gml:4: malformed XML")) << r.Format();
  EXPECT_TRUE(Contains(r.Format(), "error: ")) << r.Format();
  EXPECT_FALSE(AnyContains(r.warnings, "malformed")) << r.Format();
}

// ---------------------------------------------------------------------------
// Texture paths confined to the model's folder.

TEST(CityModelTextures, PathsOutsideTheModelFolderAreRefused) {
  ScopedTempDir dir;
  const std::string model_dir = JoinPath(dir.path(), "model");
  CreateDirectories(model_dir);
  CityModel m = Walls(model_dir, 4);
  // tex1: beside the model folder, reached by "../"; tex2: by an absolute
  // path; tex3: through a symlink inside the folder.
  const std::string outside = JoinPath(dir.path(), "outside");
  CreateDirectories(outside);
  for (int i : {1, 2, 3}) {
    fs::rename(JoinPath(model_dir, "tex" + std::to_string(i) + ".png"),
               JoinPath(outside, "tex" + std::to_string(i) + ".png"));
  }
  m.surfaces[1].textures[0].image_uri = "../outside/tex1.png";
  m.surfaces[2].textures[0].image_uri = fs::absolute(JoinPath(outside, "tex2.png")).string();
  fs::create_directory_symlink(fs::absolute(outside), JoinPath(model_dir, "link"));
  m.surfaces[3].textures[0].image_uri = "link/tex3.png";
  for (const std::string file : {"m.gml", "m.city.json"}) {
    const std::string path = JoinPath(model_dir, file);
    WriteModel(m, path);
    ExtractOptions o;
    o.models = {path};
    o.out_dir = JoinPath(dir.path(), "out_" + file);
    const ExtractReport r = RunCitygmlExtract(o);
    ASSERT_TRUE(r.ok()) << r.Format();
    EXPECT_EQ(r.kept, 1) << r.Format();
    EXPECT_EQ(r.skipped.at("outside_texture"), 3) << r.Format();
    for (const std::string uri : {"../outside/tex1.png", "link/tex3.png"}) {
      EXPECT_TRUE(AnyContains(r.warnings, path, "texture '" + uri + "'")) << r.Format();
    }
    EXPECT_TRUE(AnyContains(r.warnings, "outside the model's folder")) << r.Format();
    EXPECT_FALSE(FileExists(JoinPath(o.out_dir, "w1_rgb.png")));
    o.allow_outside_textures = true;
    o.out_dir += "_allowed";
    const ExtractReport allowed = RunCitygmlExtract(o);
    EXPECT_EQ(allowed.kept, 4) << allowed.Format();
  }
}

// ---------------------------------------------------------------------------
// CityJSON.

TEST(CityModelCityJson, NumberOverflowIsAnErrorWithItsLine) {
  ScopedTempDir dir;
  const std::string path =
      dir.Write("big.city.json",
                "{\"type\": \"CityJSON\", \"version\": \"2.0\",\n"
                " \"transform\": {\"scale\": [1, 1, 1], \"translate\": [0, 0, 0]},\n"
                " \"CityObjects\": {},\n \"vertices\": [[0, 0, 0],\n  [1e999, 0, 0]]}\n");
  const std::string e = ErrorOf([&] { ReadCityJson(path); });
  EXPECT_TRUE(Contains(e, path + ":5: number 1e999 is out of the range of a double")) << e;
}

TEST(CityModelCityJson, BadSurfacesAreSkippedAndTheOthersKept) {
  ScopedTempDir dir;
  const std::string path = JoinPath(dir.path(), "m.city.json");
  WriteModel(Walls(dir.path(), 6), path);
  json doc = json::parse(ReadFile(path));
  json& g = doc["CityObjects"]["b1"]["geometry"][0];
  json& b = g["boundaries"];
  ASSERT_EQ(b.size(), 6u);
  b[1][0][0] = -1;                                         // negative vertex index
  b[2][0][1] = 18446744073709551615ull;                    // huge unsigned
  b[3][0] = "ring";                                        // a ring that is not an array
  g["texture"]["rgb"]["values"][4][0][0] = 4294967296ull;  // wraps to 0 as int
  g["semantics"]["values"][5] = 1ll << 40;                 // semantic index out of range
  WriteFileAtomic(path, doc.dump());
  const CityModel m = ReadCityJson(path);
  // w0 intact; w1..w3 dropped; w4 kept untextured; w5 kept without type.
  ASSERT_EQ(m.surfaces.size(), 3u);
  EXPECT_EQ(m.surfaces[0].textures.size(), 1u);
  EXPECT_EQ(m.surfaces[0].type, SurfaceType::kWall);
  EXPECT_TRUE(m.surfaces[1].textures.empty());
  EXPECT_EQ(m.surfaces[2].type, SurfaceType::kOther);
  EXPECT_TRUE(AnyContains(m.warnings, path, "b1_g0_s1 skipped: vertex index -1 out of range"));
  EXPECT_TRUE(AnyContains(m.warnings, "b1_g0_s2 skipped: vertex index 18446744073709551615"));
  EXPECT_TRUE(AnyContains(m.warnings, "b1_g0_s3 skipped: ring \"ring\" is not an array"));
  EXPECT_TRUE(AnyContains(m.warnings, "b1_g0_s4: texture index 4294967296 out of range"));
  EXPECT_TRUE(AnyContains(m.warnings, "b1_g0_s5: semantic index 1099511627776 out of range"));
}

TEST(CityModelCityJson, BadHeadersAndListsAreErrorsNamingTheFile) {
  ScopedTempDir dir;
  const std::string path = JoinPath(dir.path(), "m.city.json");
  WriteModel(Walls(dir.path(), 1), path);
  const json good = json::parse(ReadFile(path));
  const std::vector<std::pair<std::function<void(json&)>, std::string>> cases = {
      {[](json& d) { d["transform"]["scale"] = 1; }, "\"scale\" must be [x, y, z]"},
      {[](json& d) {
         d["transform"]["scale"] = {0.001, 0, 0.001};
       },
       "must be non-zero"},
      {[](json& d) { d["transform"].erase("translate"); }, "\"translate\" must be [x, y, z]"},
      {[](json& d) {
         d["vertices"][0] = {1, "x", 2};
       },
       "vertex 0 [1,\"x\",2] is not"},
      {[](json& d) {
         d["transform"]["scale"] = {1e10, 1e10, 1e10};
         d["vertices"][0] = {1e300, 1, 1};
       },
       "not finite after the transform"},
      {[](json& d) { d["vertices"] = 5; }, "\"vertices\" must be an array"},
      {[](json& d) { d["appearance"]["vertices-texture"][0] = {0.5}; }, "vertices-texture[0]"},
      {[](json& d) { d["CityObjects"] = json::array(); }, "\"CityObjects\" must be an object"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    json d = good;
    cases[i].first(d);
    const std::string p = dir.Write("case" + std::to_string(i) + ".city.json", d.dump());
    const std::string e = ErrorOf([&] { ReadCityJson(p); });
    EXPECT_TRUE(Contains(e, p + ": ")) << e;
    EXPECT_TRUE(Contains(e, cases[i].second)) << i << ": " << e;
  }
  // A city object id twice: the last would silently replace the first.
  std::string text = good.dump(1);
  const size_t objects = text.find("\"CityObjects\": {") + 16;
  text.insert(objects, "\n\"b1\": {\"type\": \"Building\"},");
  const std::string dup = dir.Write("dup.city.json", text);
  const std::string e = ErrorOf([&] { ReadCityJson(dup); });
  EXPECT_TRUE(Contains(e, dup + ":")) << e;
  EXPECT_TRUE(Contains(e, "duplicate key \"b1\"")) << e;
}

// ---------------------------------------------------------------------------
// extract: broken textures, all-or-nothing output, short numbers.

TEST(CityModelExtract, BrokenTextureSkipsItsSurfaceOnly) {
  ScopedTempDir dir;
  CityModel m = Walls(dir.path(), 3);
  // A corrupt image (garbage after a PNG signature) and an empty file.
  WriteFileAtomic(JoinPath(dir.path(), "tex1.png"), "\x89PNG\r\n\x1a\n garbage, no chunks");
  WriteFileAtomic(JoinPath(dir.path(), "tex2.png"), "");
  const std::string path = JoinPath(dir.path(), "m.gml");
  WriteModel(m, path);
  ExtractOptions o;
  o.models = {path};
  o.out_dir = JoinPath(dir.path(), "out");
  const ExtractReport r = RunCitygmlExtract(o);
  ASSERT_TRUE(r.ok()) << r.Format();
  EXPECT_EQ(r.kept, 1) << r.Format();
  EXPECT_EQ(r.skipped.at("missing_texture"), 2) << r.Format();
  EXPECT_TRUE(AnyContains(r.warnings, "surface 'w1'", "tex1.png")) << r.Format();
  EXPECT_TRUE(AnyContains(r.warnings, "surface 'w2'", "tex2.png")) << r.Format();
  EXPECT_TRUE(FileExists(JoinPath(o.out_dir, "w0_rgb.png")));
}

// The bytes of every file below `dir`, by relative path.
std::map<std::string, std::string> Snapshot(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file())
      out[fs::relative(e.path(), dir).string()] = ReadFile(e.path().string());
  }
  return out;
}

TEST(CityModelExtract, FailedRunLeavesThePreviousOutputByteIdentical) {
  ScopedTempDir dir;
  const std::string good = JoinPath(dir.path(), "good.gml");
  WriteModel(Walls(dir.path(), 2), good);
  const std::string bad = dir.Write("bad.gml", "<?xml version=\"1.0\"?>\n<a>\n</b>\n");
  ExtractOptions o;
  o.models = {good};
  o.out_dir = JoinPath(dir.path(), "facades");
  ASSERT_TRUE(RunCitygmlExtract(o).ok());
  dir.Write("facades/notes.txt", "kept by the user");
  const auto before = Snapshot(o.out_dir);
  ASSERT_EQ(before.size(), 5u);  // 2 images, 2 index files, notes.txt
  ASSERT_EQ(ReadTextureCoords(JoinPath(o.out_dir, "texture_coords.json")).size(), 2u);
  // A failed file beside the good one, and a failed file alone.
  for (const std::vector<std::string>& models :
       {std::vector<std::string>{good, bad}, std::vector<std::string>{bad}}) {
    o.models = models;
    const ExtractReport r = RunCitygmlExtract(o);
    EXPECT_FALSE(r.ok());
    EXPECT_TRUE(r.output_unchanged);
    EXPECT_TRUE(Contains(r.Format(), "output folder is left unchanged")) << r.Format();
    EXPECT_EQ(Snapshot(o.out_dir), before);
  }
  // No staging folder is left beside the output.
  for (const auto& e : fs::directory_iterator(dir.path())) {
    EXPECT_FALSE(Contains(e.path().filename().string(), "staging")) << e.path();
  }
  // A good run replaces the index files and keeps the user's file.
  o.models = {good};
  ASSERT_TRUE(RunCitygmlExtract(o).ok());
  EXPECT_EQ(Snapshot(o.out_dir), before);
}

TEST(CityModelExtract, MessagesPrintNumbersShort) {
  ScopedTempDir dir;
  CityModel m = Walls(dir.path(), 2);
  m.surfaces[0].rings[0][2].y() += 1e150;              // hugely non-planar: %f gives 151 digits
  for (auto& x : m.surfaces[1].rings[0]) x.z() = 500;  // zero area
  WriteModel(m, JoinPath(dir.path(), "m.gml"));
  ExtractOptions o;
  o.models = {JoinPath(dir.path(), "m.gml")};
  o.write_images = false;
  const ExtractReport r = RunCitygmlExtract(o);
  ASSERT_FALSE(r.warnings.empty()) << r.Format();
  EXPECT_TRUE(AnyContains(r.warnings, "surface 'w0'", "e+150")) << r.Format();
  for (const std::string& w : r.warnings) {
    EXPECT_FALSE(std::regex_search(w, std::regex("[0-9]{20}"))) << w;
  }
}

TEST(CityModelExtract, StSlightlyOutsideTheUnitSquareIsKeptWithAWarning) {
  ScopedTempDir dir;
  CityModel m = Walls(dir.path(), 2);
  m.surfaces[0].textures[0].st[0][0].x() = -0.00085;  // as in the TUM seed
  m.surfaces[0].textures[0].st[0][4].x() = -0.00085;
  m.surfaces[1].textures[0].st[0][1].x() = 1.5;  // a wrapping texture
  const std::string path = JoinPath(dir.path(), "m.gml");
  WriteModel(m, path);
  ExtractOptions o;
  o.models = {path};
  o.write_images = false;
  const ExtractReport r = RunCitygmlExtract(o);
  EXPECT_EQ(r.kept, 1) << r.Format();
  EXPECT_EQ(r.skipped.at("st_out_of_range"), 1) << r.Format();
  EXPECT_TRUE(AnyContains(r.warnings, "surface 'w0'", "outside [0, 1] by up to 0.00085"))
      << r.Format();
}

// ---------------------------------------------------------------------------
// texture_coords.json and facades.json.

const char* kEntry =
    "{\"st\": \"0 0 1 0 1 1 0 1 0 0\", "
    "\"xyz\": \"0 0 0 4 0 0 4 0 3 0 0 3 0 0 0\"}";

TEST(CityModelTextureCoords, DuplicateKeysAreErrorsNamingTheKeyAndLine) {
  ScopedTempDir dir;
  const std::string twice =
      dir.Write("twice/texture_coords.json", std::string("{\n\"a.jpg\": ") + kEntry +
                                                 ",\n\"b.jpg\": " + kEntry +
                                                 ",\n\"a.jpg\": " + kEntry + "\n}\n");
  std::string e = ErrorOf([&] { ReadTextureCoords(twice); });
  EXPECT_TRUE(Contains(e, twice + ":4: duplicate key \"a.jpg\"")) << e;
  const std::string inner =
      dir.Write("inner/texture_coords.json",
                "{\"a.jpg\": {\"st\": \"0 0 1 0 1 1\",\n \"xyz\": \"0 0 0 4 0 0 4 0 3\",\n"
                " \"st\": \"0 0 1 0 0 1\"}}\n");
  e = ErrorOf([&] { ReadTextureCoords(inner); });
  EXPECT_TRUE(Contains(e, inner + ":3: duplicate key \"st\"")) << e;
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadRawTextureCoords(twice); }), "duplicate key"));
  // facades.json of a facades folder too.
  dir.Write("set/texture_coords.json", std::string("{\"a.jpg\": ") + kEntry + "}\n");
  dir.Write("set/facades.json", "{\"a.jpg\": {}, \"a.jpg\": {}}\n");
  e = ErrorOf([&] { LoadFacadeSet(JoinPath(dir.path(), "set"), false); });
  EXPECT_TRUE(Contains(e, "facades.json:1: duplicate key \"a.jpg\"")) << e;
}

TEST(CityModelTextureCoords, StOutsideTheUnitSquareWarnsLikeExtract) {
  ScopedTempDir dir;
  const std::string path = dir.Write(
      "texture_coords.json",
      "{\"a.jpg\": {\"st\": \"-0.00085 0 1 0 1 1.5 0 1\", "
      "\"xyz\": \"0 0 0 4 0 0 4 0 3 0 0 3\"},\n"
      " \"b.jpg\": {\"st\": \"0 0 1 0 1 1 0 1\", \"xyz\": \"0 0 0 4 0 0 4 0 3 0 0 3\"}}\n");
  testing::internal::CaptureStderr();
  const auto faces = ReadTextureCoords(path);
  const std::string log = testing::internal::GetCapturedStderr();
  EXPECT_EQ(faces.size(), 2u);
  EXPECT_TRUE(Contains(log, path + ":1: entry 'a.jpg': texture coordinates outside [0, 1] by up "
                                   "to 0.5 (a wrapping texture"))
      << log;
  EXPECT_FALSE(Contains(log, "b.jpg")) << log;
  const std::string nan = dir.Write(
      "nan.json", "{\"a.jpg\": {\"st\": \"0 0 1 0 nan 1\", \"xyz\": \"0 0 0 4 0 0 4 0 3\"}}");
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadTextureCoords(nan); }), "not a finite number: 'nan'"));
}

// ---------------------------------------------------------------------------
// Unmappable facades in the render model.

TEST(CityModelFacadeSet, UnmappableFacadeIsDrawnAsAnOccluderWithAWarning) {
  ScopedTempDir dir;
  // b.jpg: a wall whose st has no seed basis (every st direction within
  // 60 degrees of the first), though not collinear.
  dir.Write("texture_coords.json", std::string("{\"a.jpg\": ") + kEntry +
                                       ",\n \"b.jpg\": {\"st\": \"0 0 1 0 1 0.2 0.5 0.2\", "
                                       "\"xyz\": \"10 0 0 14 0 0 14 0 3 10 0 3\"}}\n");
  cv::Mat tex(32, 32, CV_8UC3, cv::Scalar(10, 200, 30));
  WriteImageRGB(JoinPath(dir.path(), "a.jpg"), tex);
  WriteImageRGB(JoinPath(dir.path(), "b.jpg"), tex);
  const FacadeSet set = LoadFacadeSet(dir.path(), true);
  std::vector<std::string> skipped;
  testing::internal::CaptureStderr();
  const RenderModel model = LoadRenderModel(set, {}, &skipped);
  const std::string log = testing::internal::GetCapturedStderr();
  EXPECT_EQ(model.faces().size(), 2u);
  EXPECT_EQ(skipped, std::vector<std::string>{"b.jpg"});
  EXPECT_TRUE(Contains(log, "facade 'b.jpg' drawn untextured (an occluder)")) << log;
}

}  // namespace
}  // namespace citymatch
