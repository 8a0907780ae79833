#include "citymatch/datasets/tum_facade.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>

#include "citymatch/citygml/texture_coords_io.h"
#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/geometry/polygon.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

const std::string kTumRoot = std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade";

std::string TumFile(const std::string& name) { return JoinPath(kTumRoot, name); }

// One valid pairs line (the first of pairs_offline.txt), CRLF as the seed.
const char kGoodLine[] =
    "facade/gabelsburgerstrasse/build3/DEBY_LOD2_4906981_DSC04694.jpg "
    "car/gabelsburgerstrasse/build3/307t_2021_031121_296586_251_9.jpg "
    "2382.566 0 1228.631 0 2380.202 1041.748 0 0 1 "
    "1 0 0 0 0 -1 0 1 0 "
    "-690900 512 5336000";

std::string LineWithField(int field, const std::string& value) {
  std::vector<std::string> tok = SplitWhitespace(kGoodLine);
  tok[field - 1] = value;
  std::string out;
  for (const std::string& t : tok) out += (out.empty() ? "" : " ") + t;
  return out;
}

// ---------------------------------------------------------------- real data

TEST(TumFacadeReal, SeedMapsEveryVertexOfEveryEntryToItsXyz) {
  const auto faces = ReadTextureCoords(TumFile("texture_coords.json"));
  EXPECT_EQ(faces.size(), 37u);
  // The one entry whose stored st are not affine beyond rounding: a 0.197 m
  // x 22.93 m pier whose texture quad is a trapezoid in the atlas (st2 -
  // (st1 + st3 - st0) = (-4e-5, 4.5e-4), 45 units of the 5th decimal). The
  // seed misses vertex 2 by 15.2 mm, the least-squares fit by 3.8 mm at its
  // worst vertex. Not referenced by any pairs file; pinned so a change shows.
  const std::string kTrapezoid = "DEBY_LOD2_60042_IMG_6222.png";
  // Triangles whose vertices 2.. are all within 60 deg of edge 0->1 in st:
  // the seed method has no basis for them.
  const std::vector<std::string> kNoSeedBasis = {
      "DEBY_LOD2_4906981_DSC1.jpg", "DEBY_LOD2_4959457_DSC04700_V6cfBYDmZqBqLUNZqZsI.jpg",
      "DEBY_LOD2_4959457_DSC04703_fAyo3Vn32CgG84tcjHVr.jpg"};
  double worst = 0.0;
  std::string worst_name;
  int valid = 0;
  std::vector<std::string> invalid;
  for (const auto& [name, face] : faces) {
    const TextureMapping fit = TextureMapping::AffineFit(face);
    TextureMapping m;
    try {
      m = TextureMapping::Seed(face);
    } catch (const Error& e) {
      invalid.push_back(name);
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      // Three points always fit an affine map exactly.
      EXPECT_LT(fit.residual_max(), 1e-6) << name;
      continue;
    }
    ++valid;
    double face_worst = 0.0;
    for (size_t i = 0; i < face.st.size(); ++i) {
      face_worst = std::max(face_worst, (m.WorldFromSt(face.st[i]) - face.xyz[i]).norm());
    }
    // Same quantity; WorldFromSt rounds to the ulp of 5e6 (~1e-9 m).
    EXPECT_NEAR(m.residual_max(), face_worst, 1e-8) << name;
    if (name == kTrapezoid) {
      EXPECT_NEAR(face_worst, 0.0152, 0.0005) << name;
      EXPECT_NEAR(fit.residual_max(), 0.0038, 0.0002) << name;
      continue;
    }
    EXPECT_LT(face_worst, 1e-3) << name;
    // The least-squares fit sees the same rings: its residual is the
    // non-affinity of the stored texture coordinates, small here too.
    EXPECT_LT(fit.residual_max(), 1e-3) << name;
    if (face_worst > worst) worst = face_worst, worst_name = name;
  }
  std::cout << "[ info ] seed basis valid for " << valid << "/" << faces.size()
            << " entries; max vertex error " << worst * 1e3 << " mm (" << worst_name
            << "), excluding " << kTrapezoid << "\n";
  EXPECT_EQ(invalid, kNoSeedBasis);
  EXPECT_EQ(valid, 34);
}

// Projects every ring vertex of each pair's facade with its GT pose and
// returns the smallest and largest depth.
void DepthRange(const TumDataset& ds, double* min_z, double* max_z) {
  *min_z = 1e300;
  *max_z = -1e300;
  for (const TumPair& p : ds.pairs) {
    for (const Eigen::Vector3d& x : ds.FaceFor(p).xyz) {
      const double z = (p.cam_from_world * x).z();
      *min_z = std::min(*min_z, z);
      *max_z = std::max(*max_z, z);
    }
  }
}

TEST(TumFacadeReal, UavPosesSeeTheirFacadeInFront) {
  TumDataset ds;
  ds.root = kTumRoot;
  ds.pairs_file = TumFile("pairs_uav.txt");
  ds.pairs = ReadTumPairs(ds.pairs_file);
  ds.faces = ReadTextureCoords(TumFile("texture_coords.json"));
  ASSERT_EQ(ds.pairs.size(), 18u);
  for (const TumPair& p : ds.pairs) {
    EXPECT_GT(std::abs(p.cam_from_world.translation.norm()), 1e5);  // t is not offset
    for (const Eigen::Vector3d& x : ds.FaceFor(p).xyz) {
      EXPECT_GT((p.cam_from_world * x).z(), 0.0) << "pairs_uav.txt:" << p.line;
    }
  }
  double min_z, max_z;
  DepthRange(ds, &min_z, &max_z);
  std::cout << "[ info ] uav facade depth " << min_z << " .. " << max_z << " m\n";
}

TEST(TumFacadeReal, OfflineCarPosesProjectTheWallIntoTheImage) {
  const TumDataset ds = LoadTumDataset(kTumRoot, "pairs_offline.txt");
  ASSERT_EQ(ds.pairs.size(), 7u);
  double min_z, max_z;
  DepthRange(ds, &min_z, &max_z);
  std::cout << "[ info ] car facade depth " << min_z << " .. " << max_z << " m\n";
  // README: the wall corners lie 25-75 m in front of the cameras.
  EXPECT_GT(min_z, 20.0);
  EXPECT_LT(max_z, 80.0);
  const int w = 2464, h = 2056;
  for (const TumPair& p : ds.pairs) {
    const TexturedFace& face = ds.FaceFor(p);
    EXPECT_EQ(face.name, "DEBY_LOD2_4906981_DSC04694.jpg");
    const TextureMapping m = TextureMapping::Seed(face);
    // Sample the wall through its texture and count the samples that land
    // in the car image: the polygon must overlap the image, not just lie in
    // front of the camera.
    int inside = 0, total = 0;
    for (int i = 0; i <= 20; ++i) {
      for (int j = 0; j <= 20; ++j) {
        const Eigen::Vector3d x_cam = p.cam_from_world * m.WorldFromSt({i / 20.0, j / 20.0});
        ASSERT_GT(x_cam.z(), 0.0);
        const Eigen::Vector3d px = p.K * x_cam;
        const double u = px.x() / px.z(), v = px.y() / px.z();
        ++total;
        if (u >= -0.5 && u < w - 0.5 && v >= -0.5 && v < h - 0.5) ++inside;
      }
    }
    std::cout << "[ info ] pairs_offline.txt:" << p.line << " wall samples in image " << inside
              << "/" << total << "\n";
    EXPECT_GT(inside, total / 10) << "pairs_offline.txt:" << p.line;
  }
}

TEST(TumFacadeReal, LoadOfflineSucceedsAndFullPairsNeedTheCarImages) {
  const TumDataset ds = LoadTumDataset(kTumRoot, "pairs_offline.txt");
  EXPECT_EQ(ds.pairs.size(), 7u);
  EXPECT_EQ(ds.faces.size(), 37u);
  for (const TumPair& p : ds.pairs) {
    EXPECT_TRUE(FileExists(ds.CameraImagePath(p)));
    EXPECT_TRUE(FileExists(ds.FacadeImagePath(p)));
    EXPECT_NEAR(p.K(0, 0), 2382.566, 1e-3);
    EXPECT_TRUE(IsRotation(p.cam_from_world.rotation, 1e-4));
  }
  // pairs.txt references 358 car images; only 7 are shipped, so the default
  // strict load stops at the first missing one and says which.
  ExpectErrorContaining([] { LoadTumDataset(kTumRoot, "pairs.txt"); },
                        {"pairs.txt:", "camera image not found", "car/"});
  const std::vector<TumPair> all = ReadTumPairs(TumFile("pairs.txt"));
  EXPECT_EQ(all.size(), 622u);
  // Opt-in: run on the pairs whose car image is shipped, which are exactly
  // the 7 lines of pairs_offline.txt.
  TumLoadOptions options;
  options.skip_missing_camera_images = true;
  const TumDataset present = LoadTumDataset(kTumRoot, "pairs.txt", options);
  ASSERT_EQ(present.pairs.size(), 7u);
  EXPECT_EQ(present.skipped_lines.size(), 615u);
  for (size_t i = 0; i < 7; ++i) {
    EXPECT_EQ(present.pairs[i].image_path, ds.pairs[i].image_path);
    EXPECT_EQ(present.pairs[i].cam_from_world.translation, ds.pairs[i].cam_from_world.translation);
  }
  options.max_pairs = 3;
  EXPECT_EQ(LoadTumDataset(kTumRoot, "pairs.txt", options).pairs.size(), 3u);
}

// ------------------------------------------------------------- round trips

TEST(TumFacadeFormat, PairsRoundTripBitExact) {
  ScopedTempDir dir;
  std::vector<TumPair> pairs = ReadTumPairs(TumFile("pairs_uav.txt"));
  // Add a pose at full double precision that 6 decimals could not hold.
  TumPair extra = pairs.front();
  extra.cam_from_world.rotation =
      Eigen::AngleAxisd(0.712345678901234, Eigen::Vector3d(0.3, -0.5, 0.8).normalized())
          .toRotationMatrix();
  extra.cam_from_world.translation = Eigen::Vector3d(-5271803.3147991234, 1e6 / 3, -393296.1);
  pairs.push_back(extra);
  const std::string text = FormatTumPairs(pairs);
  EXPECT_EQ(text.find('\r'), std::string::npos);
  const std::vector<TumPair> back = ReadTumPairs(dir.Write("pairs.txt", text));
  ASSERT_EQ(back.size(), pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    EXPECT_EQ(back[i].facade_path, pairs[i].facade_path);
    EXPECT_EQ(back[i].image_path, pairs[i].image_path);
    EXPECT_EQ(back[i].K, pairs[i].K);
    EXPECT_EQ(back[i].cam_from_world.rotation, pairs[i].cam_from_world.rotation);
    EXPECT_EQ(back[i].cam_from_world.translation, pairs[i].cam_from_world.translation);
    EXPECT_EQ(back[i].line, static_cast<int>(i) + 1);
  }
}

TEST(TumFacadeFormat, TextureCoordsRoundTripBitExact) {
  ScopedTempDir dir;
  auto faces = ReadTextureCoords(TumFile("texture_coords.json"));
  TexturedFace& f = faces.begin()->second;
  f.xyz[1].x() += 1.0 / 3.0;  // a value 3 decimals cannot hold
  const auto back = ReadTextureCoords(dir.Write("texture_coords.json", FormatTextureCoords(faces)));
  ASSERT_EQ(back.size(), faces.size());
  for (const auto& [name, face] : faces) {
    const TexturedFace& b = back.at(name);
    EXPECT_EQ(b.name, name);
    EXPECT_EQ(b.st, face.st) << name;
    EXPECT_EQ(b.xyz, face.xyz) << name;
  }
}

// ---------------------------------------------------------- parser errors

TEST(TumPairsErrors, CountsLinesAcrossCrlfAndEmptyLines) {
  ScopedTempDir dir;
  const std::string file = dir.Write(
      "pairs.txt", std::string(kGoodLine) + "\r\n\r\n" + kGoodLine + "\r\n" + kGoodLine + "\n");
  const std::vector<TumPair> pairs = ReadTumPairs(file);
  ASSERT_EQ(pairs.size(), 3u);
  EXPECT_EQ(pairs[0].line, 1);
  EXPECT_EQ(pairs[1].line, 3);
  EXPECT_EQ(pairs[2].line, 4);
  EXPECT_EQ(pairs[0].cam_from_world.translation, Eigen::Vector3d(-690900, 512, 5336000));
  EXPECT_EQ(pairs[0].K(1, 2), 1041.748);
  EXPECT_EQ(pairs[0].cam_from_world.rotation(1, 2), -1.0);
}

TEST(TumPairsErrors, WrongFieldCount) {
  ScopedTempDir dir;
  std::string short_line = kGoodLine;
  short_line = short_line.substr(0, short_line.rfind(' '));
  const std::string file = dir.Write(
      "pairs.txt", std::string(kGoodLine) + "\r\n" + kGoodLine + "\r\n" + short_line + "\r\n");
  ExpectErrorContaining([&] { ReadTumPairs(file); },
                        {file + ":3:", "expected 23 fields", "found 22"});
}

TEST(TumPairsErrors, NonFiniteAndGarbageNumbers) {
  ScopedTempDir dir;
  const std::string nan_file =
      dir.Write("nan.txt", std::string(kGoodLine) + "\n" + LineWithField(7, "nan") + "\n");
  ExpectErrorContaining([&] { ReadTumPairs(nan_file); },
                        {nan_file + ":2:", "field 7 (K[4]) is not a finite number: 'nan'"});
  const std::string inf_file = dir.Write("inf.txt", LineWithField(23, "inf") + "\n");
  ExpectErrorContaining([&] { ReadTumPairs(inf_file); }, {inf_file + ":1:", "field 23 (t[2])"});
  const std::string junk_file = dir.Write("junk.txt", LineWithField(12, "0.5x") + "\n");
  ExpectErrorContaining([&] { ReadTumPairs(junk_file); },
                        {junk_file + ":1:", "field 12 (R[0])", "'0.5x'"});
}

TEST(TumPairsErrors, RotationDefect) {
  ScopedTempDir dir;
  // R[0] = 1.032: R^T R deviates by 0.065, the determinant by 0.032.
  const std::string file = dir.Write("pairs.txt", "\n" + LineWithField(12, "1.032") + "\n");
  ExpectErrorContaining([&] { ReadTumPairs(file); },
                        {file + ":2:", "R is not a rotation (max defect 6.5e-02 > 1e-4)"});
  // A reflection is orthogonal but not a rotation.
  const std::string mirror = dir.Write("mirror.txt", LineWithField(12, "-1") + "\n");
  ExpectErrorContaining([&] { ReadTumPairs(mirror); }, {mirror + ":1:", "R is not a rotation"});
}

TEST(TumPairsErrors, IntrinsicMatrix) {
  ScopedTempDir dir;
  const std::string lower = dir.Write("lower.txt", LineWithField(6, "3") + "\n");  // K[3]
  ExpectErrorContaining([&] { ReadTumPairs(lower); },
                        {lower + ":1:", "K is not an intrinsic matrix", "upper triangular"});
  const std::string neg = dir.Write("neg.txt", LineWithField(7, "-2380.202") + "\n");  // fy
  ExpectErrorContaining([&] { ReadTumPairs(neg); },
                        {neg + ":1:", "K is not an intrinsic matrix", "positive"});
  const std::string k8 = dir.Write("k8.txt", LineWithField(11, "2") + "\n");
  ExpectErrorContaining([&] { ReadTumPairs(k8); },
                        {k8 + ":1:", "K is not an intrinsic matrix", "K[8]"});
}

TEST(TumPairsErrors, MissingFile) {
  ExpectErrorContaining([] { ReadTumPairs("/nonexistent/pairs.txt"); },
                        {"/nonexistent/pairs.txt", "not found"});
}

const char kGoodEntry[] =
    "  \"wall.jpg\": {\n"
    "    \"st\": \"0 0 1 0 1 1 0 1 0 0\",\n"
    "    \"xyz\": \"690000 5336000 500 690010 5336000 500 690010 5336000 510 "
    "690000 5336000 510 690000 5336000 500\"\n"
    "  }";

std::string JsonWithSecond(const std::string& st, const std::string& xyz) {
  return std::string("{\n") + kGoodEntry + ",\n  \"bad.jpg\": {\n    \"st\": \"" + st +
         "\",\n    \"xyz\": \"" + xyz + "\"\n  }\n}\n";
}

const char kSquareXyz[] =
    "690000 5336000 500 690010 5336000 500 690010 5336000 510 690000 5336000 510";

TEST(TextureCoordsErrors, GoodFileParses) {
  ScopedTempDir dir;
  const auto faces =
      ReadTextureCoords(dir.Write("tc.json", JsonWithSecond("0 0 1 0 1 1 0 1", kSquareXyz)));
  ASSERT_EQ(faces.size(), 2u);
  EXPECT_EQ(faces.at("wall.jpg").st.size(), 5u);  // closing vertex kept as stored
  EXPECT_EQ(faces.at("bad.jpg").xyz[2], Eigen::Vector3d(690010, 5336000, 510));
  EXPECT_NEAR(RingArea(faces.at("bad.jpg").xyz), 100.0, 1e-9);
}

TEST(TextureCoordsErrors, MalformedJsonNamesLine) {
  ScopedTempDir dir;
  const std::string file =
      dir.Write("tc.json", std::string("{\n") + kGoodEntry + "\n  \"missing_comma.jpg\": {}\n}\n");
  ExpectErrorContaining([&] { ReadTextureCoords(file); }, {file + ":6:", "malformed JSON", "byte"});
  const std::string not_object = dir.Write("arr.json", "[1, 2]\n");
  ExpectErrorContaining([&] { ReadTextureCoords(not_object); },
                        {not_object, "expected a JSON object"});
}

TEST(TextureCoordsErrors, MissingOrWrongKeys) {
  ScopedTempDir dir;
  const std::string no_xyz =
      dir.Write("a.json", std::string("{\n") + kGoodEntry +
                              ",\n  \"bad.jpg\": {\"st\": \"0 0 1 0 1 1\"}\n}\n");
  ExpectErrorContaining([&] { ReadTextureCoords(no_xyz); },
                        {no_xyz + ":6:", "entry 'bad.jpg'", "missing key \"xyz\""});
  const std::string num =
      dir.Write("b.json", std::string("{\n") + kGoodEntry +
                              ",\n  \"bad.jpg\": {\"st\": [0, 0], \"xyz\": \"\"}\n}\n");
  ExpectErrorContaining([&] { ReadTextureCoords(num); },
                        {num + ":6:", "entry 'bad.jpg'", "\"st\" must be a string"});
}

TEST(TextureCoordsErrors, BadNumbersAndCounts) {
  ScopedTempDir dir;
  struct Case {
    std::string st, xyz, expect;
  };
  const std::vector<Case> cases = {
      {"0 0 1 0 1 x 0 1", kSquareXyz, "\"st\" value 6 is not a finite number: 'x'"},
      {"0 0 1 0 1 1 0 1", std::string(kSquareXyz) + " nan", "\"xyz\" value 13"},
      {"0 0 1 0 1 1 0", kSquareXyz, "\"st\" has 7 values, expected an even count"},
      {"0 0 1 0 1 1 0 1", std::string(kSquareXyz) + " 1", "multiple of 3"},
      {"0 0 1 0 1 1", kSquareXyz, "vertex count mismatch: 3 st vertices vs 4 xyz vertices"},
      {"0 0 1 0 0 0", "690000 5336000 500 690010 5336000 500 690000 5336000 500",
       "2 distinct vertices, expected at least 3"},
      {"0 0 1 0 1 1 0 1",
       "690000 5336000 500 690010 5336000 500 690020 5336000 500 690005 5336000 500",
       "degenerate ring"},
      {"0 0 1 1 2 2 3 3", kSquareXyz, "degenerate ring (texture coordinates collinear)"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string file =
        dir.Write("case" + std::to_string(i) + ".json", JsonWithSecond(cases[i].st, cases[i].xyz));
    SCOPED_TRACE(cases[i].expect);
    ExpectErrorContaining([&] { ReadTextureCoords(file); },
                          {file + ":6:", "entry 'bad.jpg'", cases[i].expect});
  }
}

// ------------------------------------------------------ dataset validation

// A small dataset in the seed layout written from the real files.
struct MiniDataset {
  ScopedTempDir dir;
  std::string line;
  MiniDataset() {
    fs::create_directories(dir.path() + "/facade");
    fs::create_directories(dir.path() + "/car");
    dir.Write("facade/DEBY_LOD2_4906981_DSC04694.jpg", "jpeg");
    dir.Write("car/a.jpg", "jpeg");
    dir.Write("texture_coords.json", ReadFile(TumFile("texture_coords.json")));
  }
  std::string Line(const std::string& facade, const std::string& image) const {
    std::vector<std::string> tok = SplitWhitespace(kGoodLine);
    tok[0] = facade;
    tok[1] = image;
    std::string out;
    for (const std::string& t : tok) out += (out.empty() ? "" : " ") + t;
    return out + "\r\n";
  }
};

TEST(TumDatasetErrors, MissingImagesAndEntries) {
  MiniDataset m;
  const std::string good = m.Line("facade/DEBY_LOD2_4906981_DSC04694.jpg", "car/a.jpg");
  m.dir.Write("ok.txt", good + good);
  EXPECT_EQ(LoadTumDataset(m.dir.path(), "ok.txt").pairs.size(), 2u);

  m.dir.Write("no_car.txt", good + m.Line("facade/DEBY_LOD2_4906981_DSC04694.jpg", "car/b.jpg"));
  ExpectErrorContaining([&] { LoadTumDataset(m.dir.path(), "no_car.txt"); },
                        {"no_car.txt:2:", "camera image not found", "car/b.jpg"});
  // max_pairs cuts before validation: the bad second line is never checked.
  EXPECT_EQ(LoadTumDataset(m.dir.path(), "no_car.txt", 1).pairs.size(), 1u);

  m.dir.Write("no_facade.txt", m.Line("facade/missing.jpg", "car/a.jpg"));
  ExpectErrorContaining([&] { LoadTumDataset(m.dir.path(), "no_facade.txt"); },
                        {"no_facade.txt:1:", "facade image not found", "facade/missing.jpg"});

  m.dir.Write("facade/unknown.jpg", "jpeg");
  m.dir.Write("no_entry.txt", good + "\r\n" + m.Line("facade/unknown.jpg", "car/a.jpg"));
  ExpectErrorContaining([&] { LoadTumDataset(m.dir.path(), "no_entry.txt"); },
                        {"no_entry.txt:3:", "'unknown.jpg'", "texture_coords.json"});

  // An absolute pairs path is used as is; image paths stay relative to root.
  const std::string abs = m.dir.Write("elsewhere/abs.txt", good);
  const TumDataset ds = LoadTumDataset(m.dir.path(), abs);
  EXPECT_EQ(ds.pairs_file, abs);
  EXPECT_EQ(ds.CameraImagePath(ds.pairs[0]), JoinPath(m.dir.path(), "car/a.jpg"));
  EXPECT_EQ(ds.FaceFor(ds.pairs[0]).name, "DEBY_LOD2_4906981_DSC04694.jpg");
  TumPair stray = ds.pairs[0];
  stray.facade_path = "facade/other.jpg";
  ExpectErrorContaining([&] { ds.FaceFor(stray); }, {abs + ":1:", "'other.jpg'"});
}

// The defect fuzz/cityjson_fuzzer found in the CityJSON reader, here too: a
// number beyond double makes nlohmann throw out_of_range, not parse_error.
TEST(FuzzRegressionTextureCoords, OverflowingNumberIsAnErrorWithItsLine) {
  ScopedTempDir dir;
  const std::string file = dir.Write("tc.json", "{\"a.jpg\": {\"st\": 1e999}}\n");
  ExpectErrorContaining([&] { ReadTextureCoords(file); },
                        {file + ":1:", "number 1e999 is out of the range of a double"});
}

}  // namespace
}  // namespace citymatch
