// End-to-end tests of the commands that write data (pairs, citygml extract,
// synth --from, localize, weights, bench, demo): exit codes, messages and
// what they write, on the shared real data.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "citymatch/apps/cli_test_util.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/format.h"
#include "citymatch/core/test_util.h"
#include "citymatch/datasets/tum_facade.h"
#include "citymatch/image/image.h"
#include "citymatch/nn/weights.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

const std::string kTum = std::string(CITYMATCH_SHARED_DIR) + "/data/tum_facade";
const std::string kWeights = std::string(CITYMATCH_SHARED_DIR) + "/weights";
const std::string kPlateau =
    std::string(CITYMATCH_SHARED_DIR) + "/data/citygml/plateau/53392642_bldg_6697_op2.gml";

std::vector<TumPair> OfflinePairs() {
  const std::string file = JoinPath(kTum, "pairs_offline.txt");
  if (!FileExists(file)) ADD_FAILURE() << "shared test data missing: no " << file;
  return FileExists(file) ? ReadTumPairs(file) : std::vector<TumPair>{};
}

// A cameras file line (image K R t width height) for the pair's image.
std::string CameraLine(const TumPair& p) {
  std::string line = JoinPath(kTum, p.image_path);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) line += " " + std::to_string(p.K(r, c));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) line += " " + FormatRoundTrip(p.cam_from_world.rotation(r, c));
  for (int r = 0; r < 3; ++r) line += " " + FormatRoundTrip(p.cam_from_world.translation(r));
  return line + " 2464 2056";
}

TEST(CommandPairs, EveryOfflineCarImageSeesItsGroundTruthFacade) {
  const std::vector<TumPair> offline = OfflinePairs();
  ASSERT_EQ(offline.size(), 7u);
  ScopedTempDir tmp;
  std::string cams;
  for (const TumPair& p : offline) cams += CameraLine(p) + "\n";
  const std::string cams_file = tmp.Write("cams.txt", cams);
  const std::string out = JoinPath(tmp.path(), "pairs.txt");
  const RunResult r =
      RunCitymatch("pairs --facades " + kTum + " --cameras " + cams_file + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::vector<TumPair> found = ReadTumPairs(out);
  for (const TumPair& p : offline) {
    bool seen = false;
    for (const TumPair& q : found) {
      if (q.image_path == JoinPath(kTum, p.image_path) && q.facade_path == p.facade_path) {
        seen = true;
        EXPECT_LT((q.cam_from_world.rotation - p.cam_from_world.rotation).norm(), 1e-12);
        EXPECT_LT((q.cam_from_world.translation - p.cam_from_world.translation).norm(), 1e-6);
      }
    }
    EXPECT_TRUE(seen) << p.image_path << " should see " << p.facade_path << "\n" << r.output;
  }
}

TEST(CommandPairs, MalformedCamerasLineNamesFileAndLine) {
  const std::vector<TumPair> offline = OfflinePairs();
  ASSERT_FALSE(offline.empty());
  ScopedTempDir tmp;
  const std::string cams_file =
      tmp.Write("cams.txt", CameraLine(offline[0]) + "\nimage.jpg 1 2 3\n");
  const std::string out = JoinPath(tmp.path(), "pairs.txt");
  const RunResult r =
      RunCitymatch("pairs --facades " + kTum + " --cameras " + cams_file + " --out " + out);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("cams.txt:2"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out));
}

TEST(CommandCitygmlExtract, PlateauModelGivesEveryTexturedWall) {
  ScopedTempDir tmp;
  const std::string out = JoinPath(tmp.path(), "facades");
  const RunResult r =
      RunCitymatch("citygml extract " + kPlateau + " --target-crs EPSG:6677 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("380 facades kept"), std::string::npos) << r.output;
  const json coords = json::parse(ReadFile(JoinPath(out, "texture_coords.json")));
  EXPECT_EQ(coords.size(), 380u);
  for (const auto& [name, entry] : coords.items()) {
    ASSERT_TRUE(FileExists(JoinPath(out, name))) << name;
    EXPECT_TRUE(entry.contains("st") && entry.contains("xyz")) << name;
  }
  const cv::Mat first = LoadImageRGB(JoinPath(out, coords.begin().key()));
  EXPECT_GT(first.total(), 0u);
  const json facades = json::parse(ReadFile(JoinPath(out, "facades.json")));
  ASSERT_TRUE(facades.is_object() || facades.is_array());
  EXPECT_NE(facades.dump().find("EPSG:6677"), std::string::npos);
}

TEST(CommandCitygmlExtract, MissingModelIsAnErrorNamingIt) {
  ScopedTempDir tmp;
  const std::string missing = JoinPath(tmp.path(), "nope.gml");
  const RunResult r =
      RunCitymatch("citygml extract " + missing + " --out " + JoinPath(tmp.path(), "f"));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(missing), std::string::npos) << r.output;
}

TEST(CommandSynthFrom, TwoPairsThenTheOracleScoresOne) {
  ScopedTempDir tmp;
  const std::string data = JoinPath(tmp.path(), "S");
  RunResult r = RunCitymatch("synth --from " + JoinPath(kTum, "pairs.txt") + " --out " + data +
                             " --max-pairs 2 --seed 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("wrote 2 pairs"), std::string::npos) << r.output;
  const std::vector<TumPair> pairs = ReadTumPairs(JoinPath(data, "pairs.txt"));
  ASSERT_EQ(pairs.size(), 2u);
  for (const TumPair& p : pairs) {
    EXPECT_EQ(ImageSizeOf(JoinPath(data, p.image_path)).area(), 2464 * 2056) << p.image_path;
  }
  const std::string res = JoinPath(tmp.path(), "R");
  r = RunCitymatch("eval tum --data " + data + " --method oracle --out " + res);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const json s = json::parse(ReadFile(JoinPath(res, "summary.json")));
  EXPECT_EQ(s["num_pairs"], 2);
  EXPECT_EQ(s["ransac_success"], 1.0);
  EXPECT_GT(s["auc_R@1deg"].get<double>(), 0.9999);
  EXPECT_GT(s["auc_center@0.5m"].get<double>(), 0.9999);
}

// Every file below `dir` with its bytes.
std::map<std::string, std::string> ReadTree(const std::string& dir) {
  std::map<std::string, std::string> tree;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) tree[fs::relative(e.path(), dir).string()] = ReadFile(e.path());
  }
  return tree;
}

// A run that fails after some pairs were rendered (a later facade texture
// is truncated) leaves the earlier dataset byte-identical.
TEST(CommandSynthFrom, FailingHalfWayKeepsTheEarlierDataset) {
  ScopedTempDir tmp;
  const std::string out = JoinPath(tmp.path(), "S");
  RunResult r = RunCitymatch("synth --from " + JoinPath(kTum, "pairs.txt") + " --out " + out +
                             " --max-pairs 1 --seed 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::map<std::string, std::string> before = ReadTree(out);
  const TumPair good = ReadTumPairs(JoinPath(out, "pairs.txt")).at(0);
  // A source dataset: the good pair, then the same view of a truncated copy
  // of its texture.
  const std::string src = JoinPath(tmp.path(), "src");
  const std::string texture = ReadFile(JoinPath(kTum, good.facade_path));
  WriteFileAtomic(JoinPath(src, good.facade_path), texture);
  WriteFileAtomic(JoinPath(src, "facade/broken.jpg"), texture.substr(0, 5000));
  json coords = json::parse(ReadFile(JoinPath(kTum, "texture_coords.json")));
  coords["broken.jpg"] = coords.at(BaseName(good.facade_path));
  WriteFileAtomic(JoinPath(src, "texture_coords.json"), coords.dump(1));
  TumPair broken = good;
  broken.facade_path = "facade/broken.jpg";
  broken.image_path = "car/broken.jpg";
  WriteFileAtomic(JoinPath(src, "pairs.txt"), FormatTumPairs({good, broken}));
  r = RunCitymatch("synth --from " + JoinPath(src, "pairs.txt") + " --out " + out + " --seed 2");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("broken.jpg"), std::string::npos) << r.output;
  EXPECT_TRUE(ReadTree(out) == before) << "the earlier dataset changed";
  // With the texture repaired the same run replaces the dataset whole.
  WriteFileAtomic(JoinPath(src, "facade/broken.jpg"), texture);
  r = RunCitymatch("synth --from " + JoinPath(src, "pairs.txt") + " --out " + out + " --seed 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(ReadTumPairs(JoinPath(out, "pairs.txt")).size(), 2u);
  for (const auto& [name, bytes] : ReadTree(out)) {
    EXPECT_EQ(name.find(".staging"), std::string::npos) << name;
  }
}

TEST(CommandLocalize, UnlocalizableImageExitsThreeAndWritesNoPose) {
  const std::vector<TumPair> offline = OfflinePairs();
  ASSERT_FALSE(offline.empty());
  ScopedTempDir tmp;
  const TumPair& p = offline[0];
  const std::string cam = tmp.Write("cam.json", json{{"fx", p.K(0, 0)},
                                                     {"fy", p.K(1, 1)},
                                                     {"cx", p.K(0, 2)},
                                                     {"cy", p.K(1, 2)},
                                                     {"width", 2464},
                                                     {"height", 2056}}
                                                    .dump());
  const std::string image = JoinPath(tmp.path(), "blank.png");
  WriteImageRGB(image, cv::Mat(2056, 2464, CV_8UC3, cv::Scalar(128, 128, 128)));
  const Eigen::Vector3d c = p.cam_from_world.Center();
  const std::string pose = JoinPath(tmp.path(), "pose.json");
  const std::string args = "localize --facades " + kTum + " --image " + image + " --camera " + cam +
                           " --prior-position " + FormatRoundTrip(c.x()) + " " +
                           FormatRoundTrip(c.y()) + " " + FormatRoundTrip(c.z()) +
                           " --prior-radius 10 --out " + pose;
  RunResult r = RunCitymatch(args);
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("too few"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(pose));
  // A camera file that does not exist: exit 1, named.
  const std::string missing = JoinPath(tmp.path(), "nocam.json");
  r = RunCitymatch("localize --facades " + kTum + " --image " + image + " --camera " + missing +
                   " --out " + pose);
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find(missing), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(pose));
}

TEST(CommandWeights, ListStatesAndFetchWithoutNetwork) {
  RunResult r = RunCitymatch("--weights-dir " + kWeights + " weights list");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::map<std::string, std::string> state;
  for (const std::string& line : SplitLines(r.output)) {
    const std::vector<std::string> t = SplitWhitespace(line);
    if (t.size() >= 2) state[t[0]] = t[1];
  }
  EXPECT_EQ(state["aliked-n16"], "ok");
  EXPECT_EQ(state["superpoint"], "reconstruction");
  EXPECT_EQ(state["disk"], "missing");
  // Every row has the model's official checksum, URL and licence.
  EXPECT_NE(r.output.find("sha256 (official)"), std::string::npos) << r.output;
  for (const WeightInfo& info : WeightManifest()) {
    std::string row;
    for (const std::string& line : SplitLines(r.output)) {
      if (line.rfind(info.name + " ", 0) == 0) row = line;
    }
    ASSERT_FALSE(row.empty()) << info.name << " missing from:\n" << r.output;
    EXPECT_NE(row.find(info.url), std::string::npos) << row;
    EXPECT_NE(row.find(info.licence), std::string::npos) << row;
    EXPECT_NE(row.find(info.sha256.empty() ? "unknown" : info.sha256), std::string::npos) << row;
  }
  ScopedTempDir home;
  r = RunCitymatchWith("HOME=" + home.path() + " ", "weights fetch nosuch");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("unknown weights 'nosuch'"), std::string::npos) << r.output;
  // A proxy that refuses every connection stands in for "no network".
  r = RunCitymatchWith("env -u CITYMATCH_WEIGHTS HOME=" + home.path() +
                           " https_proxy=http://127.0.0.1:9 http_proxy=http://127.0.0.1:9 ",
                       "weights fetch xfeat");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("download of"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("curl exit 7"), std::string::npos) << r.output;  // cannot connect
  const fs::path dir = fs::path(home.path()) / ".cache/citymatch/weights";
  EXPECT_TRUE(!fs::exists(dir) || fs::is_empty(dir)) << "no partial download left";
}

TEST(CommandBench, RenderAndExtractReportRatiosAgainstTheirBaselines) {
  RunResult r = RunCitymatch("bench render --data " + kTum + " --size 400 --repeat 1");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("37 faces (10 textured)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("mip-mapped / baseline:"), std::string::npos) << r.output;
  ScopedTempDir tmp;
  const std::string json_file = JoinPath(tmp.path(), "sift.json");
  r = RunCitymatch("bench extract --method sift+flann --size 400 --repeat 1 --json " + json_file);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("extract per image: median"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("machine sgemm"), std::string::npos) << r.output;
  const nlohmann::json j = nlohmann::json::parse(ReadFile(json_file));
  EXPECT_EQ(j["method"], "sift+flann");
  EXPECT_EQ(j["size"], 400);
  EXPECT_GT(j["network"]["sgemm_gflops_per_s"].get<double>(), 0.0);
  EXPECT_GT(j["extract"]["median_s"].get<double>(), 0.0);
  EXPECT_EQ(j["synthetic_weights"], false);
  r = RunCitymatch("bench extract --method nosuch");
  EXPECT_EQ(r.exit_code, 1) << r.output;
}

TEST(CommandDemo, ClassicalMethodsAndTheOracleWithoutWeights) {
  ScopedTempDir tmp;
  const std::string out = JoinPath(tmp.path(), "D");
  const RunResult r = RunCitymatchWith("env -u CITYMATCH_WEIGHTS HOME=" + tmp.path() + " ",
                                       "demo --max-pairs 2 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::string oracle_row;
  for (const std::string& line : SplitLines(r.output)) {
    if (line.rfind("oracle ", 0) == 0) oracle_row = line;
  }
  const std::vector<std::string> t = SplitWhitespace(oracle_row);
  ASSERT_GE(t.size(), 3u) << r.output;
  EXPECT_EQ(t[1], "2");       // pairs
  EXPECT_EQ(t[2], "1.0000");  // first AUC
  // The learned methods without weights: one line naming them, one hint,
  // not one message per method.
  std::string not_run;
  for (const std::string& line : SplitLines(r.output)) {
    if (line.rfind("not run", 0) == 0) {
      EXPECT_TRUE(not_run.empty()) << "a second not-run line: " << line;
      not_run = line;
    }
  }
  EXPECT_EQ(not_run.rfind("not run (weights missing): ", 0), 0u) << r.output;
  for (const char* m : {"superpoint+lightglue", "aliked+lightglue", "xfeat+lighterglue"}) {
    EXPECT_NE(not_run.find(m), std::string::npos) << m << " in: " << not_run;
  }
  EXPECT_EQ(r.output.find("is in none of"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("`citymatch weights list`"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--weights-dir"), std::string::npos) << r.output;
  for (const char* m : {"sift_flann", "orb_nn", "akaze_nn", "oracle"}) {
    EXPECT_TRUE(FileExists(JoinPath(out, std::string("results/tum_") + m + "/summary.json"))) << m;
  }
}

}  // namespace
}  // namespace citymatch

namespace citymatch {
namespace {

// Without --out and --plot the plot lands in the current folder: the
// command says so, with the full path.
TEST(CommandCompare, DefaultPlotPathIsPrintedInFull) {
  ScopedTempDir tmp;
  nlohmann::json summary = {{"benchmark", "tum"}, {"method", "sift+flann"}, {"num_pairs", 1}};
  for (const char* k : {"auc_R@1deg", "auc_R@3deg", "auc_R@10deg", "auc_t@0.5m", "auc_t@1m",
                        "auc_t@5m", "ransac_success"}) {
    summary[k] = 0.5;
  }
  tmp.Write("run/summary.json", summary.dump());
  tmp.Write("run/pairs.jsonl", "{\"center_error\": 0.2}\n");
  const RunResult r = RunCitymatchWith("cd '" + tmp.path() + "' && ", "compare run");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string png = (fs::canonical(tmp.path()) / "compare.png").string();
  EXPECT_TRUE(FileExists(png));
  EXPECT_NE(r.output.find("wrote the error-curve plot to " + png), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("compare.png in the current folder"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace citymatch
