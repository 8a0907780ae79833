#include "citymatch/citygml/city_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <regex>
#include <set>

#include "citymatch/citygml/crs.h"
#include "citymatch/citygml/extract.h"
#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/core/test_util.h"
#include "citymatch/datasets/synthetic.h"
#include "citymatch/geometry/polygon.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

const std::string kShared = CITYMATCH_SHARED_DIR;
const std::string kPlateau = kShared + "/data/citygml/plateau/53392642_bldg_6697_op2.gml";
const std::string kTum = kShared + "/data/citygml/tum2twin_lod2/";

TEST(Crs, NormalisesSpellings) {
  EXPECT_EQ(NormalizeCrsName("http://www.opengis.net/def/crs/EPSG/0/6697"), "EPSG:6697");
  EXPECT_EQ(NormalizeCrsName("https://www.opengis.net/def/crs/EPSG/0/7415"), "EPSG:7415");
  EXPECT_EQ(NormalizeCrsName("urn:ogc:def:crs:EPSG::25832"), "EPSG:25832");
  EXPECT_EQ(NormalizeCrsName("EPSG:25832"), "EPSG:25832");
  EXPECT_EQ(NormalizeCrsName("urn:ogc:def:crs,crs:EPSG::25832,crs:EPSG::7837"), "EPSG:25832+7837");
  EXPECT_TRUE(IsKnownCrs("EPSG:6697"));
  EXPECT_FALSE(IsKnownCrs("EPSG:999999"));
  EXPECT_FALSE(IsKnownCrs(""));
}

TEST(Crs, LatLonToJapanPlaneNineEastingFirst) {
  // Reference from PROJ's command line, independent of this code:
  //   echo "35.5385 139.7776 5.935" | cs2cs -d 6 EPSG:6697 EPSG:6677
  //   -> -51199.059043 -5053.732240 5.935000  (EPSG:6677 is northing X, easting Y)
  CrsTransform t("EPSG:6697", "EPSG:6677");
  const Eigen::Vector3d x = t.Apply({35.5385, 139.7776, 5.935});
  EXPECT_NEAR(x.x(), -5053.732240, 2e-6);
  EXPECT_NEAR(x.y(), -51199.059043, 2e-6);
  EXPECT_NEAR(x.z(), 5.935, 1e-9);
  CrsTransform offset("EPSG:6697", "EPSG:6677", 36.5);
  EXPECT_NEAR(offset.Apply({35.5385, 139.7776, 5.935}).z(), 42.435, 1e-9);
  EXPECT_THROW(CrsTransform("EPSG:6697", "EPSG:999999"), Error);
}

// Textured wall polygons counted straight from the text, independent of
// libcitygml: polygon ids inside WallSurface elements that an app:target names.
int CountTexturedWallsInText(const std::string& text) {
  std::set<std::string> targets;
  static const std::regex kTarget(R"(<app:target uri="#([^"]+)\")");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), kTarget);
       it != std::sregex_iterator(); ++it) {
    targets.insert((*it)[1].str());
  }
  int n = 0;
  size_t pos = 0;
  while ((pos = text.find("<bldg:WallSurface", pos)) != std::string::npos) {
    const size_t end = text.find("</bldg:WallSurface>", pos);
    const std::string block = text.substr(pos, end - pos);
    static const std::regex kPoly(R"(<gml:Polygon gml:id="([^"]+)\")");
    for (auto it = std::sregex_iterator(block.begin(), block.end(), kPoly);
         it != std::sregex_iterator(); ++it) {
      n += targets.count((*it)[1].str());
    }
    pos = end;
  }
  return n;
}

TEST(CityGml, PlateauTexturedWallsAndTextures) {
  const int kPlateauTexturedWalls = CountTexturedWallsInText(ReadFile(kPlateau));
  ASSERT_GT(kPlateauTexturedWalls, 100);
  const CityModel m = ReadCityGml(kPlateau);
  EXPECT_EQ(m.crs, "EPSG:6697");
  bool energy_warned = false;
  for (const std::string& w : m.warnings) {
    energy_warned = energy_warned || (w.find("'energy'") != std::string::npos &&
                                      w.find(":538:") != std::string::npos);
  }
  EXPECT_TRUE(energy_warned);
  ASSERT_EQ(m.themes.size(), 1u);
  EXPECT_EQ(m.themes[0], "rgbTexture");
  int walls = 0, textured = 0, textured_walls = 0;
  std::set<std::string> textures;
  for (const Surface& s : m.surfaces) {
    walls += s.type == SurfaceType::kWall;
    if (s.textures.empty()) continue;
    ++textured;
    textured_walls += s.type == SurfaceType::kWall;
    for (const SurfaceTexture& t : s.textures) {
      textures.insert(t.image_path);
      ASSERT_EQ(t.st.size(), s.rings.size()) << s.id;
      ASSERT_EQ(t.st[0].size(), s.rings[0].size()) << s.id;
      for (const auto& r : t.st) {
        for (const Eigen::Vector2d& p : r) {
          EXPECT_GE(p.minCoeff(), 0.0) << s.id;
          EXPECT_LE(p.maxCoeff(), 1.0) << s.id;
        }
      }
    }
  }
  // 380 WallSurface elements, one polygon each; 527 TexCoordList targets.
  EXPECT_EQ(walls, 380);
  EXPECT_EQ(textured, 527);
  EXPECT_EQ(textured_walls, kPlateauTexturedWalls);
  EXPECT_EQ(textures.size(), 8u);
  for (const std::string& t : textures) EXPECT_TRUE(FileExists(t)) << t;
}

TEST(CityGml, PlateauExtractToJapanPlaneNine) {
  ExtractOptions o;
  o.models = {kPlateau};
  o.out_dir = FreshTempDir("citygml", "plateau");
  o.target_crs = "EPSG:6677";
  const ExtractReport r = RunCitygmlExtract(o);
  ASSERT_TRUE(r.ok()) << r.Format();
  const int walls = CountTexturedWallsInText(ReadFile(kPlateau));
  EXPECT_EQ(r.textured, walls);
  EXPECT_EQ(r.kept, walls) << r.Format();
  EXPECT_EQ(r.skipped.count("missing_texture"), 0u);
  for (const ExtractedFacade& f : r.facades) {
    EXPECT_EQ(f.type, "wall");
    EXPECT_EQ(f.crs, "EPSG:6677");
    EXPECT_TRUE(FileExists(JoinPath(o.out_dir, f.name))) << f.name;
    EXPECT_TRUE(std::isfinite(f.residual_rms));
    EXPECT_LT(f.residual_max, 1.0) << f.id;  // metres: the st maps are near affine
    for (const Eigen::Vector3d& x : f.face.xyz) {
      // Plane IX around Tokyo Bay: easting ~ -5 km, northing ~ -51 km.
      EXPECT_GT(x.x(), -8000);
      EXPECT_LT(x.x(), -2000);
      EXPECT_GT(x.y(), -54000);
      EXPECT_LT(x.y(), -48000);
      EXPECT_GT(x.z(), -5);
      EXPECT_LT(x.z(), 60);
    }
    EXPECT_NEAR(std::abs(f.normal.z()), 0.0, 0.2) << f.id;  // walls are vertical
  }
  const auto faces = ReadTextureCoords(JoinPath(o.out_dir, "texture_coords.json"));
  EXPECT_EQ(static_cast<int>(faces.size()), r.kept);
  EXPECT_TRUE(FileExists(JoinPath(o.out_dir, "facades.json")));
  std::cout << r.Format();
}

TEST(CityGml, TumWallRingOfTextureCoordsEntry) {
  const CityModel m = ReadCityGml(kTum + "DEBY_LOD2_4906970.gml");
  EXPECT_EQ(m.crs, "EPSG:25832");
  const auto faces = ReadTextureCoords(kShared + "/data/tum_facade/texture_coords.json");
  const TexturedFace& want = faces.at("DEBY_LOD2_4906970_IMG_6234.jpg");
  int walls = 0, roofs = 0, grounds = 0, found = 0;
  for (const Surface& s : m.surfaces) {
    walls += s.type == SurfaceType::kWall;
    roofs += s.type == SurfaceType::kRoof;
    grounds += s.type == SurfaceType::kGround;
    EXPECT_EQ(s.building_id, "DEBY_LOD2_4906970");
    if (s.rings[0].size() != want.xyz.size()) continue;
    double d = 0;
    for (size_t i = 0; i < want.xyz.size(); ++i)
      d = std::max(d, (s.rings[0][i] - want.xyz[i]).norm());
    if (d < 1e-3) {
      ++found;
      EXPECT_EQ(s.type, SurfaceType::kWall);
      EXPECT_EQ(s.ring_ids[0], "DEBY_LOD2_4906970_c368b4d3-0164-4919-b93a-65c11c4df672_poly_0_");
    }
  }
  EXPECT_EQ(found, 1);
  EXPECT_EQ(walls, 8);
  EXPECT_EQ(roofs, 4);
  EXPECT_EQ(grounds, 1);
}

TEST(CityGml, TumInnerRingsRead) {
  const CityModel m = ReadCityGml(kTum + "DEBY_LOD2_4959457.gml");
  int inner = 0, walls = 0;
  for (const Surface& s : m.surfaces) {
    inner += static_cast<int>(s.rings.size()) - 1;
    walls += s.type == SurfaceType::kWall;
    for (const auto& r : s.rings) EXPECT_TRUE(IsClosedRing(r)) << s.id;
  }
  EXPECT_EQ(inner, 6);
  EXPECT_EQ(walls, 63);
}

// The procedural scene once per test process, with both model files.
const std::string& ProceduralScene() {
  static const std::string dir = [] {
    SynthProceduralOptions o;
    o.out_dir = FreshTempDir("citygml", "procedural");
    o.num_buildings = 4;
    o.num_cameras = 4;
    o.texture_long_side = 256;
    o.image_width = 320;
    o.image_height = 240;
    o.focal_px = 280;
    SynthesizeProcedural(o);
    return o.out_dir;
  }();
  return dir;
}

TEST(Procedural, CityGmlAndCityJsonExtractTheSameFacades) {
  const std::string dir = ProceduralScene();
  ExtractOptions a;
  a.models = {JoinPath(dir, "model/procedural.gml")};
  a.out_dir = JoinPath(dir, "extract_gml");
  ExtractOptions b = a;
  b.models = {JoinPath(dir, "model/procedural.city.json")};
  b.out_dir = JoinPath(dir, "extract_json");
  const ExtractReport ra = RunCitygmlExtract(a);
  const ExtractReport rb = RunCitygmlExtract(b);
  ASSERT_TRUE(ra.ok()) << ra.Format();
  ASSERT_TRUE(rb.ok()) << rb.Format();
  EXPECT_EQ(ra.surfaces, 4 * 6);
  EXPECT_EQ(rb.surfaces, 4 * 6);
  ASSERT_EQ(ra.kept, 4) << ra.Format();
  ASSERT_EQ(rb.kept, 4) << rb.Format();
  const auto seed_faces = ReadTextureCoords(JoinPath(dir, "texture_coords.json"));
  for (int i = 0; i < 4; ++i) {
    const ExtractedFacade& fa = ra.facades[i];
    const ExtractedFacade& fb = rb.facades[i];
    EXPECT_EQ(fa.id, fb.id);
    EXPECT_EQ(fa.name, fb.name);
    ASSERT_EQ(fa.face.xyz.size(), fb.face.xyz.size());
    for (size_t k = 0; k < fa.face.xyz.size(); ++k) {
      EXPECT_LT((fa.face.xyz[k] - fb.face.xyz[k]).norm(), 1e-6);
      EXPECT_LT((fa.face.st[k] - fb.face.st[k]).norm(), 1e-7);
    }
    EXPECT_EQ(fa.crop_x, fb.crop_x);
    EXPECT_EQ(fa.crop_y, fb.crop_y);
    EXPECT_EQ(fa.width, fb.width);
    EXPECT_EQ(fa.height, fb.height);
    const cv::Mat ia = LoadImageRGB(JoinPath(a.out_dir, fa.name));
    const cv::Mat ib = LoadImageRGB(JoinPath(b.out_dir, fb.name));
    ASSERT_EQ(ia.size(), ib.size());
    EXPECT_EQ(cv::norm(ia, ib, cv::NORM_INF), 0.0);
    // The crop is the building's whole texture, and the ring is the seed's.
    const std::string seed_name = "synth_s0_bldg0" + std::to_string(i) + ".jpg";
    const TexturedFace& seed = seed_faces.at(seed_name);
    const cv::Mat seed_tex = LoadImageRGB(JoinPath(dir, "facade/procedural/" + seed_name));
    EXPECT_EQ(ia.size(), seed_tex.size());
    ASSERT_EQ(seed.xyz.size(), fa.face.xyz.size());
    for (size_t k = 0; k < seed.xyz.size(); ++k) {
      EXPECT_LT((seed.xyz[k] - fa.face.xyz[k]).norm(), 1e-6);
      EXPECT_LT((seed.st[k] - fa.face.st[k]).norm(), 1e-5);
    }
    EXPECT_LT(fa.residual_rms, 1e-6);
  }
  // texture_coords.json from extract: every vertex maps to its xyz (seed method).
  const auto faces = ReadTextureCoords(JoinPath(a.out_dir, "texture_coords.json"));
  ASSERT_EQ(faces.size(), 4u);
  for (const auto& [name, face] : faces) {
    const TextureMapping map = TextureMapping::Seed(face);
    for (size_t k = 0; k < face.st.size(); ++k) {
      EXPECT_LT((map.WorldFromSt(face.st[k]) - face.xyz[k]).norm(), 1e-4) << name;
    }
  }
  // The cameras file: image K(9) R(9) t(3) width height.
  const auto lines = SplitLines(ReadFile(JoinPath(dir, "cameras.txt")));
  ASSERT_FALSE(lines.empty());
  for (const std::string& l : lines) {
    if (l.empty()) continue;
    const auto tok = SplitWhitespace(l);
    ASSERT_EQ(tok.size(), 24u) << l;
    EXPECT_TRUE(FileExists(JoinPath(dir, tok[0]))) << tok[0];
    EXPECT_EQ(tok[22], "320");
    EXPECT_EQ(tok[23], "240");
  }
}

// ---------------------------------------------------------------------------
// Robustness: each problem names the file and the object, other surfaces go on.

CityModel SmallModel(const std::string& dir) {
  cv::Mat tex(64, 64, CV_8UC3);
  cv::randu(tex, cv::Scalar::all(0), cv::Scalar::all(255));
  WriteImageRGB(JoinPath(dir, "tex.png"), tex);
  CityModel m;
  m.crs = "EPSG:25832";
  m.srs_name = "EPSG:25832";
  auto wall = [&](const std::string& id, double x0) {
    Surface s;
    s.id = id;
    s.surface_id = id + "_surface";
    s.building_id = "b1";
    s.type = SurfaceType::kWall;
    s.lod = 2;
    const Eigen::Vector3d o(690000 + x0, 5336000, 500);
    s.rings.push_back({o, o + Eigen::Vector3d(4, 0, 0), o + Eigen::Vector3d(4, 0, 3),
                       o + Eigen::Vector3d(0, 0, 3), o});
    s.ring_ids.push_back(id + "_ring");
    SurfaceTexture t;
    t.theme = "rgb";
    t.image_uri = "tex.png";
    t.st.push_back({{0.1, 0.1}, {0.6, 0.1}, {0.6, 0.5}, {0.1, 0.5}, {0.1, 0.1}});
    s.textures.push_back(t);
    return s;
  };
  m.surfaces.push_back(wall("good", 0));
  Surface missing = wall("missing_tex", 10);
  missing.textures[0].image_uri = "nope.png";
  m.surfaces.push_back(missing);
  Surface count = wall("wrong_count", 20);
  count.textures[0].st[0].pop_back();
  count.textures[0].st[0].pop_back();
  m.surfaces.push_back(count);
  Surface range = wall("out_of_range", 30);
  range.textures[0].st[0][1].x() = 1.5;
  m.surfaces.push_back(range);
  Surface zero = wall("zero_area", 40);
  for (auto& x : zero.rings[0]) x.z() = 500;
  m.surfaces.push_back(zero);
  return m;
}

bool Mentions(const ExtractReport& r, const std::string& file, const std::string& id,
              const std::string& what) {
  for (const std::string& w : r.warnings) {
    if (w.find(file) != std::string::npos && w.find(id) != std::string::npos &&
        w.find(what) != std::string::npos) {
      return true;
    }
  }
  return false;
}

TEST(Robustness, BadSurfacesAreNamedAndOthersKept) {
  const std::string dir = FreshTempDir("citygml", "robust");
  const CityModel m = SmallModel(dir);
  for (const std::string file : {"small.gml", "small.city.json"}) {
    const std::string path = JoinPath(dir, file);
    if (file == "small.gml") {
      WriteCityGml(m, path);
    } else {
      WriteCityJson(m, path, 0.001, Eigen::Vector3d(690000, 5336000, 500));
    }
    ExtractOptions o;
    o.models = {path};
    o.out_dir = JoinPath(dir, "out_" + file);
    const ExtractReport r = RunCitygmlExtract(o);
    ASSERT_TRUE(r.ok()) << r.Format();
    EXPECT_EQ(r.kept, 1) << r.Format();
    ASSERT_EQ(r.facades.size(), 1u);
    EXPECT_EQ(r.facades[0].id.find("good") != std::string::npos ||
                  r.facades[0].surface_id == "good_surface",
              true);
    EXPECT_EQ(r.skipped.at("missing_texture"), 1) << r.Format();
    EXPECT_EQ(r.skipped.at("bad_st_count"), 1) << r.Format();
    EXPECT_EQ(r.skipped.at("st_out_of_range"), 1) << r.Format();
    EXPECT_EQ(r.skipped.at("zero_area"), 1) << r.Format();
    EXPECT_TRUE(Mentions(r, path, "nope.png", "not found")) << r.Format();
    EXPECT_TRUE(Mentions(r, path, "", "texture coordinates for")) << r.Format();
    EXPECT_TRUE(Mentions(r, path, "", "outside [0, 1]")) << r.Format();
    EXPECT_TRUE(Mentions(r, path, "", "zero-area")) << r.Format();
    // The kept facade: blank fraction of random noise is 0; residual exact.
    EXPECT_NEAR(r.facades[0].blank_fraction, 0.0, 1e-9);
    EXPECT_LT(r.facades[0].residual_rms, 1e-6);
    EXPECT_NEAR(r.facades[0].area, 12.0, 1e-6);
  }
}

TEST(Robustness, MalformedFilesAndUnknownCrs) {
  const std::string dir = FreshTempDir("citygml", "malformed");
  const std::string bad_xml = JoinPath(dir, "bad.gml");
  WriteFileAtomic(bad_xml, "<?xml version=\"1.0\"?>\n<core:CityModel xmlns:core=\"x\"><a></b>");
  const std::string bad_json = JoinPath(dir, "bad.city.json");
  WriteFileAtomic(bad_json, "{\"type\": \"CityJSON\", \"version\": \"2.0\", ");
  EXPECT_THROW(
      {
        try {
          ReadCityGml(bad_xml);
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find(bad_xml), std::string::npos) << e.what();
          throw;
        }
      },
      Error);
  EXPECT_THROW(
      {
        try {
          ReadCityJson(bad_json);
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("malformed JSON"), std::string::npos) << e.what();
          EXPECT_NE(std::string(e.what()).find(bad_json), std::string::npos) << e.what();
          throw;
        }
      },
      Error);
  // A bad file next to a good one: the good one is still extracted.
  CityModel m = SmallModel(dir);
  const std::string good = JoinPath(dir, "good.gml");
  WriteCityGml(m, good);
  m.crs = "EPSG:999999";
  m.srs_name = "EPSG:999999";
  const std::string unknown = JoinPath(dir, "unknown_crs.gml");
  WriteCityGml(m, unknown);
  m.crs = m.srs_name = "";
  const std::string no_crs = JoinPath(dir, "no_crs.city.json");
  WriteCityJson(m, no_crs, 0.001, Eigen::Vector3d(690000, 5336000, 500));
  ExtractOptions o;
  o.models = {bad_xml, good, bad_json, unknown, no_crs};
  o.out_dir = JoinPath(dir, "out");
  o.target_crs = "EPSG:25833";
  const ExtractReport r = RunCitygmlExtract(o);
  EXPECT_EQ(r.errors.size(), 3u) << r.Format();  // bad xml, bad json, unknown CRS
  bool unknown_named = false;
  for (const std::string& e : r.errors) {
    unknown_named = unknown_named || (e.find(unknown) != std::string::npos &&
                                      e.find("unknown CRS") != std::string::npos);
  }
  EXPECT_TRUE(unknown_named) << r.Format();
  EXPECT_EQ(r.models_read, 2);
  EXPECT_EQ(r.kept, 2) << r.Format();  // "good" of good.gml and of no_crs.city.json
  EXPECT_TRUE(Mentions(r, no_crs, "", "no metadata.referenceSystem")) << r.Format();
  EXPECT_THROW(
      {
        ExtractOptions bad = o;
        bad.target_crs = "EPSG:999999";
        RunCitygmlExtract(bad);
      },
      Error);
}

// Inputs found by fuzz/cityjson_fuzzer: each must give an Error, not an
// escaping nlohmann exception or undefined behaviour.
TEST(FuzzRegressionCityJson, OverflowingNumberIsAnErrorWithItsLine) {
  ScopedTempDir dir;
  const std::string file =
      dir.Write("overflow.city.json",
                R"({"type": "CityJSON", "version": "2.0", "vertices": [[1e999, 0, 0]]})");
  ExpectErrorContaining([&] { ReadCityModel(file); },
                        {file + ":1:", "number 1e999 is out of the range of a double"});
}

TEST(FuzzRegressionCityJson, TransformWithoutScaleOrShortTranslate) {
  ScopedTempDir dir;
  // const operator[] on a missing key used to be undefined (an assertion in
  // debug builds).
  const std::string no_scale =
      dir.Write("no_scale.city.json", R"({"type": "CityJSON", "version": "2.0",
        "transform": {"translate": [0, 0, 0]}, "CityObjects": {}, "vertices": []})");
  ExpectErrorContaining([&] { ReadCityModel(no_scale); },
                        {no_scale, "\"transform\": \"scale\" must be [x, y, z]"});
  const std::string short_translate =
      dir.Write("short.city.json", R"({"type": "CityJSON", "version": "2.0",
        "transform": {"scale": [1, 1, 1], "translate": [0]}, "CityObjects": {}, "vertices": []})");
  ExpectErrorContaining([&] { ReadCityModel(short_translate); },
                        {short_translate, "\"transform\": \"translate\" must be [x, y, z]"});
}

// Found by fuzz/citygml_fuzzer: libcitygml segfaulted on an externalObject
// inside informationSystem; external references are now ignored.
TEST(FuzzRegressionCityGml, MisplacedExternalObjectIsIgnored) {
  ScopedTempDir dir;
  const std::string original = kTum + "DEBY_LOD2_4906970.gml";
  std::string text = ReadFile(original);
  const std::string end_system = "</core:informationSystem>";
  const std::string end_reference = "</core:externalReference>";
  const size_t a = text.find(end_system);
  ASSERT_NE(a, std::string::npos);
  text.erase(a, end_system.size());
  const size_t b = text.find(end_reference, a);
  ASSERT_NE(b, std::string::npos);
  text.insert(b, end_system);
  const std::string file = dir.Write("nested.gml", text);
  const CityModel model = ReadCityGml(file);
  EXPECT_EQ(model.surfaces.size(), ReadCityGml(original).surfaces.size());
  const std::string unclosed = dir.Write("unclosed.gml", text.substr(0, text.find(end_reference)));
  ExpectErrorContaining([&] { ReadCityGml(unclosed); }, {unclosed, "malformed"});
}

// The fuzzer's input (fuzz/corpus/citygml): an externalReference end tag
// without its start tag crashed libcitygml. Now an Error (its start tag
// became "<core:c"), no crash.
TEST(FuzzRegressionCityGml, StrayExternalReferenceEndTagIsNoCrash) {
  const std::string file =
      std::string(TestSourceDir()) + "/fuzz/corpus/citygml/regression_stray_external_end_tag.gml";
  ASSERT_TRUE(FileExists(file)) << file;
  EXPECT_NE(ErrorOf([&] { ReadCityGml(file); }), "");
  // The same stray tags in a valid file are ignored.
  ScopedTempDir dir;
  std::string text = ReadFile(kTum + "DEBY_LOD2_4906970.gml");
  const size_t at = text.find("</core:CityModel>");
  ASSERT_NE(at, std::string::npos);
  text.insert(at,
              "<core:externalObject><core:name>x</core:name></core:externalObject>"
              "</core:externalReference></bldg:informationSystem>\n");
  const std::string stray = dir.Write("stray.gml", text);
  EXPECT_EQ(ReadCityGml(stray).surfaces.size(),
            ReadCityGml(kTum + "DEBY_LOD2_4906970.gml").surfaces.size());
}

}  // namespace
}  // namespace citymatch
