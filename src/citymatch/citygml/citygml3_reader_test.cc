// CityGML 3.0: the hand-written test building (testdata/citygml3_building.gml,
// after the OGC 21-006r2 schemas), a real CityGML 2.0 model converted to 3.0
// (scripts/citygml2to3.py) whose extract must be byte-identical to the 2.0
// one, and the defects a 3.0 file can have.
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/core.hpp>

#include "citymatch/apps/cli_test_util.h"
#include "citymatch/citygml/city_model.h"
#include "citymatch/citygml/extract.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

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

std::string TestBuilding() {
  return JoinPath(TestSourceDir(), "src/citymatch/citygml/testdata/citygml3_building.gml");
}

// A noisy texture (not blank) of w x h pixels.
void WriteTexture(const std::string& path, int w, int h) {
  cv::Mat img(h, w, CV_8UC3);
  cv::randu(img, 0, 255);
  CreateDirectories(DirName(path));
  WriteImageRGB(path, img);
}

const Surface* Find(const CityModel& m, const std::string& id) {
  for (const Surface& s : m.surfaces) {
    if (s.id == id) return &s;
  }
  return nullptr;
}

// The head of a 3.0 file and a wall whose ring is `pos_list`, textured with
// `coords`, for the defect tests.
std::string Wall3(const std::string& pos_list, const std::string& coords,
                  const std::string& image = "wall.png") {
  return "<?xml version=\"1.0\"?>\n"
         "<core:CityModel xmlns:core=\"http://www.opengis.net/citygml/3.0\"\n"
         " xmlns:bldg=\"http://www.opengis.net/citygml/building/3.0\"\n"
         " xmlns:con=\"http://www.opengis.net/citygml/construction/3.0\"\n"
         " xmlns:app=\"http://www.opengis.net/citygml/appearance/3.0\"\n"
         " xmlns:gml=\"http://www.opengis.net/gml/3.2\">\n"
         "<core:cityObjectMember><bldg:Building gml:id=\"B\">\n"
         "<core:boundary><con:WallSurface gml:id=\"W\"><core:lod2MultiSurface><gml:MultiSurface>\n"
         "<gml:surfaceMember><gml:Polygon gml:id=\"P\"><gml:exterior>\n"
         "<gml:LinearRing gml:id=\"R\">\n<gml:posList>" +
         pos_list +
         "</gml:posList>\n"
         "</gml:LinearRing></gml:exterior></gml:Polygon></gml:surfaceMember>\n"
         "</gml:MultiSurface></core:lod2MultiSurface></con:WallSurface></core:boundary>\n"
         "</bldg:Building></core:cityObjectMember>\n"
         "<core:appearanceMember><app:Appearance><app:theme>rgb</app:theme>\n"
         "<app:surfaceData><app:ParameterizedTexture><app:imageURI>" +
         image +
         "</app:imageURI>\n"
         "<app:textureParameterization><app:TextureAssociation><app:target>#P</app:target>\n"
         "<app:textureParameterization><app:TexCoordList>\n<app:textureCoordinates>" +
         coords +
         "</app:textureCoordinates>\n<app:ring>#R</app:ring>\n"
         "</app:TexCoordList></app:textureParameterization></app:TextureAssociation>\n"
         "</app:textureParameterization></app:ParameterizedTexture></app:surfaceData>\n"
         "</app:Appearance></core:appearanceMember>\n</core:CityModel>\n";
}

const char* kSquare = "0 0 0 4 0 0 4 0 3 0 0 3 0 0 0";
const char* kSquareSt = "0 0 1 0 1 1 0 1 0 0";

TEST(CityGml3, ReadsTheTestBuildingAsTheSchemaDefinesIt) {
  const CityModel m = ReadCityModel(TestBuilding());
  EXPECT_EQ(m.format, "CityGML 3.0");
  EXPECT_EQ(m.srs_name, "EPSG:25832");
  EXPECT_EQ(m.crs, "EPSG:25832");
  // Thematic surfaces first (document order, the building part's wall
  // after the building's), then the solid's own polygon; the solid's xlinks
  // to W1_poly and R1_poly add nothing.
  ASSERT_EQ(m.surfaces.size(), 5u);
  const std::vector<std::string> ids = {"W1_poly", "R1_poly", "G1_0", "W2_poly", "S1_poly"};
  for (size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(m.surfaces[i].id, ids[i]);
  const Surface& w1 = m.surfaces[0];
  EXPECT_EQ(w1.type, SurfaceType::kWall);
  EXPECT_EQ(w1.surface_id, "W1");
  EXPECT_EQ(w1.building_id, "B1");
  EXPECT_EQ(w1.lod, 2);
  ASSERT_EQ(w1.rings.size(), 2u);
  EXPECT_EQ(w1.ring_ids, (std::vector<std::string>{"W1_ring", "W1_hole"}));
  ASSERT_EQ(w1.rings[0].size(), 5u);  // closed, as written
  EXPECT_EQ(w1.rings[0][2], Eigen::Vector3d(690010, 5336000, 506));
  EXPECT_EQ(w1.rings[1][1], Eigen::Vector3d(690004, 5336000, 504));  // "+504" in the file
  ASSERT_EQ(w1.textures.size(), 1u);
  EXPECT_EQ(w1.textures[0].theme, "rgbTexture");
  EXPECT_EQ(w1.textures[0].image_uri, "tex/wall.png");
  EXPECT_EQ(w1.textures[0].image_path, JoinPath(DirName(TestBuilding()), "tex/wall.png"));
  ASSERT_EQ(w1.textures[0].st.size(), 2u);
  EXPECT_EQ(w1.textures[0].st[0][2], Eigen::Vector2d(1, 1));
  // The k-th textureCoordinates belong to the k-th ring, as float (as
  // libcitygml stores them for 1.0/2.0).
  EXPECT_EQ(w1.textures[0].st[1][0].y(), static_cast<double>(0.3333333f));

  const Surface& r1 = m.surfaces[1];
  EXPECT_EQ(r1.type, SurfaceType::kRoof);
  ASSERT_EQ(r1.rings.size(), 1u);
  EXPECT_EQ(r1.rings[0][2], Eigen::Vector3d(690010, 5336006, 508));  // gml:pos list
  // T_roof serves two themes: through surfaceData xlink:href and inline.
  ASSERT_EQ(r1.textures.size(), 2u);
  EXPECT_EQ(r1.textures[0].theme, "rgbTexture");
  EXPECT_EQ(r1.textures[1].theme, "roofOnly");
  EXPECT_EQ(r1.textures[1].image_uri, "tex/roof.png");

  const Surface& g1 = m.surfaces[2];  // no gml:id: "<surface id>_<k>"
  EXPECT_EQ(g1.type, SurfaceType::kGround);
  EXPECT_EQ(g1.surface_id, "G1");
  EXPECT_TRUE(g1.textures.empty());

  const Surface& w2 = m.surfaces[3];
  EXPECT_EQ(w2.surface_id, "W2");
  EXPECT_EQ(w2.building_id, "B1");    // the top-level object, not the part
  ASSERT_EQ(w2.textures.size(), 2u);  // front rgbTexture, back infrared
  EXPECT_EQ(w2.textures[0].theme, "rgbTexture");
  EXPECT_EQ(w2.textures[0].st[0][3], Eigen::Vector2d(0, static_cast<double>(0.6f)));
  EXPECT_EQ(w2.textures[1].theme, "infrared");
  EXPECT_EQ(w2.textures[1].image_uri, "tex/back.png");

  const Surface& s1 = m.surfaces[4];
  EXPECT_EQ(s1.type, SurfaceType::kOther);
  EXPECT_EQ(s1.surface_id, "");
  EXPECT_EQ(s1.lod, 2);
  EXPECT_EQ(m.themes, (std::vector<std::string>{"infrared", "rgbTexture", "roofOnly"}));
  EXPECT_TRUE(m.warnings.empty()) << m.warnings.front();
}

TEST(CityGml3, ExtractsTheTestBuildingsWalls) {
  ScopedTempDir dir;
  const std::string model = JoinPath(dir.path(), "b.gml");
  fs::copy_file(TestBuilding(), model);
  WriteTexture(JoinPath(dir.path(), "tex/wall.png"), 200, 120);
  WriteTexture(JoinPath(dir.path(), "tex/back.png"), 64, 64);
  WriteTexture(JoinPath(dir.path(), "tex/roof.png"), 64, 64);
  ExtractOptions o;
  o.models = {model};
  o.out_dir = JoinPath(dir.path(), "out");
  const ExtractReport r = RunCitygmlExtract(o);
  ASSERT_TRUE(r.ok()) << r.Format();
  EXPECT_EQ(r.surfaces, 5);
  EXPECT_EQ(r.kept, 3) << r.Format();  // W1 rgb, W2 rgb and infrared
  EXPECT_TRUE(FileExists(JoinPath(o.out_dir, "texture_coords.json")));
  ASSERT_FALSE(r.facades.empty());
  EXPECT_EQ(r.facades[0].id, "W1_poly");
  EXPECT_EQ(r.facades[0].width, 200);
  EXPECT_NEAR(r.facades[0].area, 10 * 6 - 2 * 2, 1e-9);
  EXPECT_LT(r.facades[0].residual_max, 1e-3);
}

// The textured PLATEAU model of ../shared/data/citygml, converted to 3.0 by
// scripts/citygml2to3.py: `citymatch citygml extract` gives byte-identical
// facades.json, texture_coords.json and images for both files.
TEST(CityGml3, ConvertedPlateauModelExtractsIdenticallyToTheOriginal) {
  const std::string src = JoinPath(CITYMATCH_SHARED_DIR, "data/citygml/plateau");
  const std::string gml2 = JoinPath(src, "53392642_bldg_6697_op2.gml");
  ASSERT_TRUE(FileExists(gml2)) << gml2;
  ScopedTempDir dir;
  // Each model in its own folder beside a copy of its textures, run from
  // there, so the paths in the outputs are the same words.
  for (const std::string v : {"v2", "v3"}) {
    const fs::path to = fs::path(dir.path()) / v / "53392642_bldg_6697_appearance";
    fs::create_directories(to);  // writable, unlike the shared folder
    for (const auto& e : fs::directory_iterator(JoinPath(src, "53392642_bldg_6697_appearance"))) {
      fs::copy_file(e.path(), to / e.path().filename());
    }
  }
  const std::string model2 = JoinPath(dir.path(), "v2/model.gml");
  const std::string model3 = JoinPath(dir.path(), "v3/model.gml");
  fs::copy_file(gml2, model2);
  const std::string script = JoinPath(TestSourceDir(), "scripts/citygml2to3.py");
  ASSERT_EQ(std::system(("python3 '" + script + "' '" + gml2 + "' '" + model3 + "'").c_str()), 0);
  ASSERT_TRUE(Contains(ReadFile(model3), "http://www.opengis.net/citygml/construction/3.0"));

  // The models first: same surfaces, rings, texture coordinates.
  const CityModel a = ReadCityModel(model2), b = ReadCityModel(model3);
  EXPECT_EQ(b.format, "CityGML 3.0");
  EXPECT_EQ(a.crs, b.crs);
  ASSERT_EQ(a.surfaces.size(), b.surfaces.size());
  int textured = 0, generated = 0;
  for (size_t i = 0; i < a.surfaces.size(); ++i) {
    const Surface &x = a.surfaces[i], &y = b.surfaces[i];
    // A polygon without gml:id: libcitygml names it by its position in the
    // 2.0 text ("genID_<file>_<line>_<column>"), the 3.0 reader by its
    // object ("<surface or building id>_<k>"). Such polygons are never
    // texture targets (a target names the polygon's gml:id).
    if (x.id.rfind("genID_", 0) == 0) {
      EXPECT_EQ(y.id.rfind((y.surface_id.empty() ? y.building_id : y.surface_id) + "_", 0), 0u)
          << y.id;
      EXPECT_TRUE(x.textures.empty()) << x.id;
      ++generated;
    } else {
      ASSERT_EQ(x.id, y.id) << i;
    }
    EXPECT_EQ(x.surface_id, y.surface_id) << x.id;
    EXPECT_EQ(x.building_id, y.building_id) << x.id;
    EXPECT_EQ(x.type, y.type) << x.id;
    EXPECT_EQ(x.lod, y.lod) << x.id;
    EXPECT_EQ(x.rings, y.rings) << x.id;
    ASSERT_EQ(x.ring_ids.size(), y.ring_ids.size()) << x.id;
    for (size_t r = 0; r < x.ring_ids.size(); ++r) {  // generated ones as above
      EXPECT_EQ(x.ring_ids[r].rfind("genID_", 0) == 0 ? "" : x.ring_ids[r], y.ring_ids[r]) << x.id;
    }
    ASSERT_EQ(x.textures.size(), y.textures.size()) << x.id;
    for (size_t t = 0; t < x.textures.size(); ++t) {
      EXPECT_EQ(x.textures[t].theme, y.textures[t].theme) << x.id;
      EXPECT_EQ(x.textures[t].image_uri, y.textures[t].image_uri) << x.id;
      EXPECT_EQ(x.textures[t].st, y.textures[t].st) << x.id;
      ++textured;
    }
  }
  EXPECT_GT(textured, 400);
  EXPECT_GT(generated, 0);
  EXPECT_EQ(a.themes, b.themes);

  // Then the command's outputs, file by file.
  for (const std::string v : {"v2", "v3"}) {
    const RunResult r = RunCitymatchWith("cd '" + JoinPath(dir.path(), v) + "' && ",
                                         "citygml extract model.gml --out out --surfaces all");
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  const std::string out2 = JoinPath(dir.path(), "v2/out"), out3 = JoinPath(dir.path(), "v3/out");
  int files = 0;
  for (const auto& e : fs::directory_iterator(out2)) {
    const std::string name = e.path().filename().string();
    const std::string other = JoinPath(out3, name);
    ASSERT_TRUE(FileExists(other)) << name;
    EXPECT_TRUE(ReadFile(e.path().string()) == ReadFile(other)) << name << " differs";
    ++files;
  }
  size_t files3 = 0;
  for (const auto& e : fs::directory_iterator(out3)) files3 += e.is_regular_file();
  EXPECT_EQ(files3, static_cast<size_t>(files));
  EXPECT_GT(files, 100);
}

TEST(CityGml3Defects, MalformedXmlNamesFileAndLine) {
  ScopedTempDir dir;
  std::string text = Wall3(kSquare, kSquareSt);
  text.replace(text.find("</gml:LinearRing>"), 17, "</gml:Ring>");
  const std::string path = dir.Write("bad.gml", text);
  const std::string e = ErrorOf([&] { ReadCityModel(path); });
  EXPECT_TRUE(Contains(e, path + ":12: malformed XML")) << e;
  // An undeclared prefix is a namespace error in 3.0 (read with namespaces).
  std::string undeclared = Wall3(kSquare, kSquareSt);
  undeclared.replace(undeclared.find("<core:boundary>"), 15, "<energy:x/><core:boundary>");
  const std::string p2 = dir.Write("prefix.gml", undeclared);
  const std::string e2 = ErrorOf([&] { ReadCityModel(p2); });
  EXPECT_TRUE(Contains(e2, p2 + ":8: malformed XML")) << e2;
  EXPECT_TRUE(Contains(e2, "energy")) << e2;
  // Nesting deeper than the reader walks.
  std::string deep = Wall3(kSquare, kSquareSt);
  std::string open, close;
  for (int i = 0; i < 300; ++i) {
    open += "<bldg:x>";
    close += "</bldg:x>";
  }
  deep.replace(deep.find("</bldg:Building>"), 0, open + close);
  const std::string p3 = dir.Write("deep.gml", deep);
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadCityModel(p3); }), "nested deeper than 256"));
  // A 3.0 root that is not a CityModel.
  const std::string p4 =
      dir.Write("root.gml", "<core:Building xmlns:core=\"http://www.opengis.net/citygml/3.0\"/>\n");
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadCityModel(p4); }), p4 + ":1: the root element is"));
}

// Many properties referencing one large shared geometry: an xlink
// "billion laughs" is bounded by the file's element count.
TEST(CityGml3Defects, XlinkFanOutIsBounded) {
  ScopedTempDir dir;
  std::string shared = "<gml:MultiSurface gml:id=\"M\">";
  for (int i = 0; i < 200; ++i) shared += "<gml:surfaceMember xlink:href=\"#P\"/>";
  shared += "</gml:MultiSurface>";
  std::string walls;
  for (int i = 0; i < 200; ++i) {
    walls +=
        "<core:boundary><con:WallSurface><core:lod2MultiSurface xlink:href=\"#M\"/>"
        "</con:WallSurface></core:boundary>\n";
  }
  std::string text = Wall3(kSquare, kSquareSt);
  text.replace(text.find("<core:boundary>"), 0,
               walls + "<core:lod0MultiSurface>" + shared + "</core:lod0MultiSurface>\n");
  text.replace(text.find(" xmlns:gml="), 0, " xmlns:xlink=\"http://www.w3.org/1999/xlink\"");
  const std::string path = dir.Write("fanout.gml", text);
  const std::string e = ErrorOf([&] { ReadCityModel(path); });
  EXPECT_TRUE(Contains(e, path + ":")) << e;
  EXPECT_TRUE(Contains(e, "geometry references (xlink:href) expand to more than")) << e;
}

// Above 1 GiB a 3.0 file is refused from its head, before it is read (a
// sparse file: no disk space used).
TEST(CityGml3Defects, FileAboveTheSizeLimitIsRefusedUnread) {
  ScopedTempDir dir;
  const std::string path = dir.Write("huge.gml", Wall3(kSquare, kSquareSt));
  fs::resize_file(path, (1ull << 30) + 1);
  const std::string e = ErrorOf([&] { ReadCityModel(path); });
  EXPECT_TRUE(Contains(e, path + ": 1024 MiB, larger than the 1024 MiB this reader accepts")) << e;
}

TEST(CityGml3Defects, UnknownVersionIsAnErrorNamingTheNamespace) {
  ScopedTempDir dir;
  std::string text = Wall3(kSquare, kSquareSt);
  text.replace(text.find("citygml/3.0\""), 12, "citygml/4.0\"");
  const std::string path = dir.Write("v4.gml", text);
  const std::string e = ErrorOf([&] { ReadCityModel(path); });
  EXPECT_TRUE(Contains(e, path + ":2: unknown CityGML version")) << e;
  EXPECT_TRUE(Contains(e, "http://www.opengis.net/citygml/4.0")) << e;
  const RunResult r =
      RunCitymatch("citygml extract '" + path + "' --out '" + JoinPath(dir.path(), "out") + "'");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_TRUE(Contains(r.output, "unknown CityGML version")) << r.output;
}

TEST(CityGml3Defects, EntityBombIsRefusedBeforeXerces) {
  ScopedTempDir dir;
  std::string bomb = "<?xml version=\"1.0\"?>\n<!DOCTYPE core:CityModel [\n<!ENTITY a \"aaaa\">\n";
  for (int i = 1; i < 12; ++i) {
    bomb += "<!ENTITY " + std::string(1, 'a' + i) + " \"";
    for (int k = 0; k < 10; ++k) bomb += "&" + std::string(1, 'a' + i - 1) + ";";
    bomb += "\">\n";
  }
  bomb += "]>\n";
  std::string text = Wall3(kSquare, kSquareSt);
  text = bomb + text.substr(text.find('\n') + 1);
  text.replace(text.find("<app:theme>rgb"), 14, "<app:theme>&l;");
  const std::string path = dir.Write("bomb.gml", text);
  const std::string e = ErrorOf([&] { ReadCityModel(path); });
  EXPECT_TRUE(Contains(e, path + ":3: the DOCTYPE declares entities")) << e;
}

TEST(CityGml3Defects, RingWithTooFewPointsSkipsItsPolygonWithAWarning) {
  ScopedTempDir dir;
  const std::string path = dir.Write("few.gml", Wall3("0 0 0 4 0 0 0 0 0", "0 0 1 0 0 0"));
  const CityModel m = ReadCityModel(path);
  EXPECT_TRUE(m.surfaces.empty());
  EXPECT_TRUE(AnyContains(m.warnings, path + ":10: polygon 'P': ring has 3 positions"))
      << ::testing::PrintToString(m.warnings);
  // Coordinates that are no numbers, or no 3D positions.
  const std::string p2 = dir.Write("nan.gml", Wall3("0 0 0 4 0 x 4 0 3 0 0 3 0 0 0", kSquareSt));
  const CityModel m2 = ReadCityModel(p2);
  EXPECT_TRUE(m2.surfaces.empty());
  EXPECT_TRUE(AnyContains(m2.warnings, p2 + ":11: polygon 'P': 'x' in gml:posList"));
  const std::string p3 = dir.Write("dim.gml", Wall3("0 0 0 4 0 0 4 0 3 0 0 3 0 0", kSquareSt));
  EXPECT_TRUE(AnyContains(ReadCityModel(p3).warnings, "14 coordinates do not make 3D positions"));
  // Odd or garbage texture coordinates drop that ring's st: the extract
  // then skips the surface for its st count.
  const std::string p4 = dir.Write("st.gml", Wall3(kSquare, "0 0 1 0 1 1 0 1 0"));
  const CityModel m4 = ReadCityModel(p4);
  ASSERT_EQ(m4.surfaces.size(), 1u);
  EXPECT_TRUE(m4.surfaces[0].textures[0].st[0].empty());
  EXPECT_TRUE(AnyContains(m4.warnings, p4 + ":19: texture coordinates of ring 'R' have an odd"));
}

TEST(CityGml3Defects, MissingOrOutsideTextureSkipsTheSurface) {
  ScopedTempDir dir;
  const std::string path = dir.Write("m/missing.gml", Wall3(kSquare, kSquareSt, "nowhere.png"));
  ExtractOptions o;
  o.models = {path};
  o.out_dir = JoinPath(dir.path(), "out");
  ExtractReport r = RunCitygmlExtract(o);
  ASSERT_TRUE(r.ok()) << r.Format();
  EXPECT_EQ(r.kept, 0);
  EXPECT_EQ(r.skipped.at("missing_texture"), 1) << r.Format();
  EXPECT_TRUE(AnyContains(r.warnings, path, "texture file not found")) << r.Format();
  // A texture out of the model's folder is refused unless allowed.
  WriteTexture(JoinPath(dir.path(), "outside.png"), 40, 30);
  const std::string outside =
      dir.Write("m/outside.gml", Wall3(kSquare, kSquareSt, "../outside.png"));
  o.models = {outside};
  o.out_dir = JoinPath(dir.path(), "out2");
  r = RunCitygmlExtract(o);
  EXPECT_EQ(r.skipped.at("outside_texture"), 1) << r.Format();
  o.allow_outside_textures = true;
  o.out_dir = JoinPath(dir.path(), "out3");
  EXPECT_EQ(RunCitygmlExtract(o).kept, 1);
}

}  // namespace
}  // namespace citymatch
