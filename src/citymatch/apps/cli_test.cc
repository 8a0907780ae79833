// End-to-end tests of the citymatch binary: exit codes and messages.
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "citymatch/apps/cli_test_util.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_paths.h"
#include "citymatch/image/image.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("citymatch_cli_test_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

const std::string kShared = CITYMATCH_SHARED_DIR;

TEST(Cli, VersionAndHelpOnEverySubcommand) {
  const RunResult v = RunCitymatch("--version");
  EXPECT_EQ(v.exit_code, 0);
  EXPECT_NE(v.output.find("citymatch 0."), std::string::npos) << v.output;
  for (const char* sub : {"", "eval", "eval tum", "eval hpatches", "eval megadepth1500", "compare",
                          "methods", "synth", "demo", "bench extract", "bench match"}) {
    const RunResult h = RunCitymatch(std::string(sub) + " --help");
    EXPECT_EQ(h.exit_code, 0) << sub;
    EXPECT_NE(h.output.find("Usage"), std::string::npos) << sub << ": " << h.output;
  }
}

// The subcommand names a --help lists (CLI11: a "SUBCOMMANDS:" header, then
// one indented "name  description" line each).
std::vector<std::string> ListedSubcommands(const std::string& help) {
  std::vector<std::string> names;
  bool in_list = false;
  for (const std::string& line : SplitLines(help)) {
    if (line.rfind("SUBCOMMANDS:", 0) == 0 || line.rfind("Subcommands:", 0) == 0) {
      in_list = true;
      continue;
    }
    if (!in_list) continue;
    if (line.rfind("  ", 0) != 0 || line.size() < 3 || line[2] == ' ') {
      in_list = !line.empty() && line[0] == ' ';
      continue;
    }
    names.push_back(SplitWhitespace(line).front());
  }
  return names;
}

// Every command's --help ends with an example that runs that command.
TEST(Cli, EveryHelpHasAnExample) {
  std::vector<std::string> todo = {""};
  int walked = 0;
  while (!todo.empty()) {
    const std::string path = todo.back();
    todo.pop_back();
    const RunResult h = RunCitymatch(path + (path.empty() ? "" : " ") + "--help");
    ASSERT_EQ(h.exit_code, 0) << path << ": " << h.output;
    ++walked;
    const size_t at = h.output.find("\nExample:\n  citymatch ");
    ASSERT_NE(at, std::string::npos) << "'" << path << " --help' has no example:\n" << h.output;
    EXPECT_NE(h.output.find(path, at), std::string::npos)
        << "the example of '" << path << "' does not run it:\n"
        << h.output.substr(at);
    for (const std::string& sub : ListedSubcommands(h.output)) {
      todo.push_back(path.empty() ? sub : path + " " + sub);
    }
  }
  // The program, its 10 commands and the 10 subcommands of eval (3),
  // weights (3), citygml (1) and bench (3).
  EXPECT_GE(walked, 21);
}

TEST(Cli, MethodsListsTheClassicalMethodsAndTheOracle) {
  const RunResult r = RunCitymatch("methods");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* m : {"sift+flann", "orb+nn", "akaze+nn", "oracle", "superpoint+superglue",
                        "superpoint+lightglue", "disk+lightglue", "aliked+lightglue",
                        "xfeat+lighterglue", "loftr"}) {
    EXPECT_NE(r.output.find(m), std::string::npos) << m;
  }
  // Settings and reference sizes come from the registry's components.
  EXPECT_NE(r.output.find("--set extractor.max_keypoints=<budget>"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("matcher.depth_confidence=-1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("hpatches short side 480 px, budget 1024"), std::string::npos)
      << r.output;
}

TEST(Cli, SetOptionIsValidatedAgainstTheMethod) {
  const std::string data = kShared + "/data/tum_facade";
  RunResult r = RunCitymatch("eval tum --data " + data +
                             " --pairs pairs_offline.txt --method sift+flann --set ratio");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("expected KEY=VALUE"), std::string::npos) << r.output;
  r = RunCitymatch("eval tum --data " + data +
                   " --pairs pairs_offline.txt --method sift+flann --set matcher.x=1");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("sift+flann has no setting 'matcher.x'"), std::string::npos) << r.output;
}

TEST(Cli, UnknownMethodAndMissingDataFail) {
  const std::string data = kShared + "/data/tum_facade";
  RunResult r =
      RunCitymatch("eval tum --data " + data + " --pairs pairs_offline.txt --method nope");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("unknown method 'nope'"), std::string::npos) << r.output;
  r = RunCitymatch("eval tum --data /nonexistent/dir --method oracle");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("/nonexistent/dir"), std::string::npos) << r.output;
}

TEST(Cli, MalformedPairsFileNamesFileAndLine) {
  const std::string dir = TempDir("malformed");
  const std::string src = kShared + "/data/tum_facade";
  fs::copy(src + "/texture_coords.json", dir + "/texture_coords.json");
  const std::string good = SplitLines(ReadFile(src + "/pairs_offline.txt"))[0];
  {
    std::ofstream out(dir + "/pairs.txt");
    out << good << "\n" << good.substr(0, good.rfind(' ')) << "\n";  // line 2: 22 fields
  }
  const std::string out_dir = dir + "/out";
  const RunResult r = RunCitymatch("eval tum --data " + dir + " --method oracle --out " + out_dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("pairs.txt:2:"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out_dir + "/summary.json"));
}

TEST(Cli, MalformedTextureCoordsNamesFile) {
  const std::string dir = TempDir("badjson");
  const std::string src = kShared + "/data/tum_facade";
  {
    std::ofstream out(dir + "/texture_coords.json");
    out << "{\n  \"a.jpg\": {\"st\": \"0 0 1 0 1 1\", \"xyz\": \"0 0 0 1 0 0\"\n";  // truncated
  }
  fs::copy(src + "/pairs_offline.txt", dir + "/pairs.txt");
  const RunResult r =
      RunCitymatch("eval tum --data " + dir + " --method oracle --out " + dir + "/out");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("texture_coords.json"), std::string::npos) << r.output;
}

TEST(Cli, CitygmlExtractBadModelsExitOneNamingTheFile) {
  const std::string dir = TempDir("citygml_bad");
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + "/" + name) << text;
    return dir + "/" + name;
  };
  // Billion laughs: 10 levels of 10 references, 10^10 x 10 bytes expanded.
  std::string bomb = "<?xml version=\"1.0\"?>\n<!DOCTYPE m [\n<!ENTITY e0 \"aaaaaaaaaa\">\n";
  for (int i = 1; i <= 10; ++i) {
    bomb += "<!ENTITY e" + std::to_string(i) + " \"";
    for (int k = 0; k < 10; ++k) bomb += "&e" + std::to_string(i - 1) + ";";
    bomb += "\">\n";
  }
  bomb += "]>\n<m>&e10;</m>\n";
  const std::string overflow =
      write("big.city.json",
            "{\"type\": \"CityJSON\", \"version\": \"2.0\", \"CityObjects\": {},\n"
            "\"transform\": {\"scale\": [1, 1, 1], \"translate\": [0, 0, 0]},\n"
            "\"vertices\": [[1e999, 0, 0]]}\n");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {write("bomb.gml", bomb), ":3: the DOCTYPE declares entities"},
      {overflow, ":3: number 1e999 is out of the range of a double"},
      {write("bad.gml", "<?xml version=\"1.0\"?>\n<m>\n<a>\n</b>\n</m>\n"),
       ":4: malformed XML: end tag </b>"},
  };
  for (const auto& [model, expect] : cases) {
    const auto t0 = std::chrono::steady_clock::now();
    const RunResult r = RunCitymatch("citygml extract " + model + " --out " + dir + "/out");
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
              30.0);  // a hang, not start-up time
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("error: " + model + expect), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("warning: " + model), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir + "/out/texture_coords.json"));
  }
  EXPECT_NE(RunCitymatch("citygml extract --help").output.find("--allow-outside-textures"),
            std::string::npos);
}

TEST(Cli, SynthNeedsExactlyOneSource) {
  const RunResult r = RunCitymatch("synth --out " + TempDir("synth_args"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--from"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace citymatch

namespace citymatch {
namespace {

TEST(Cli, EvalHPatchesWithPicturesThenCompare) {
  const std::string out = TempDir("hp_orb");
  RunResult r = RunCitymatch("eval hpatches --data " + kShared +
                             "/data/hpatches --method orb+nn --out " + out + " --viz 2 --jobs 2");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"summary.json", "pairs.jsonl", "error_curve.png", "viz/pair_0000.png",
                        "viz/pair_0001.png"}) {
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  }
  EXPECT_FALSE(fs::exists(out + "/viz/pair_0002.png"));
  const std::string table = TempDir("hp_cmp") + "/table.csv";
  r = RunCitymatch("compare " + out + " --format csv --out " + table);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string csv = ReadFile(table);
  EXPECT_NE(csv.find("orb+nn"), std::string::npos);
  EXPECT_NE(csv.find("H_error_ransac@1px"), std::string::npos);
  EXPECT_TRUE(fs::exists(table.substr(0, table.size() - 4) + ".png"));
}

TEST(Cli, CompareMissingSummaryNamesTheFile) {
  const std::string dir = TempDir("cmp_missing");
  const RunResult r = RunCitymatch("compare " + dir);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find(dir), std::string::npos) << r.output;
}

}  // namespace
}  // namespace citymatch

namespace citymatch {
namespace {

// The check: xfeat+lighterglue runs on the real car pairs with the
// reconstructed weights of the shared folder, and the summary says so.
TEST(Cli, EvalTumXFeatLighterGlueMarksReconstructedWeights) {
  for (const char* f : {"xfeat.pt", "lighterglue_L3.pt"}) {
    if (!fs::exists(kShared + "/weights/" + f)) {
      FAIL() << "shared test data missing: " << kShared << "/weights/" << f << " is absent";
    }
  }
  const std::string out = TempDir("tum_xfeat_lg");
  const RunResult r =
      RunCitymatch("--weights-dir " + kShared + "/weights eval tum --data " + kShared +
                   "/data/tum_facade --pairs pairs_offline.txt " +
                   "--method xfeat+lighterglue --max-pairs 2 --cache-dir '' --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json s = nlohmann::json::parse(ReadFile(out + "/summary.json"));
  EXPECT_EQ(s["method"], "xfeat+lighterglue");
  EXPECT_EQ(s["num_pairs"], 2);
  EXPECT_TRUE(s["reconstructed_weights"].get<bool>());
  ASSERT_EQ(s["weights"].size(), 2u);
  EXPECT_EQ(s["weights"][1]["file"], "lighterglue_L3.pt");
  EXPECT_TRUE(s["weights"][1]["reconstruction"].get<bool>());
  EXPECT_GT(s["mnum_keypoints"].get<double>(), 100.0);
}

// localize: one image (--image, --camera) or a trajectory (--priors, --out
// DIR); images that cannot be localized are results, exit status 0.
TEST(Cli, LocalizeTrajectoryFormsAndExitStatus) {
  const std::string dir = TempDir("localize_trajectory");
  CreateDirectories(JoinPath(dir, "facades"));
  WriteFileAtomic(JoinPath(dir, "facades/texture_coords.json"), "{}");
  WriteImageRGB(JoinPath(dir, "img/a.png"), cv::Mat(48, 64, CV_8UC3, cv::Scalar(90, 90, 90)));
  WriteFileAtomic(JoinPath(dir, "priors.txt"),
                  "img/a.png 50 0 31.5 0 50 23.5 0 0 1 1 0 0 0 1 0 0 0 1 0 0 0 64 48\n");
  const std::string base = "localize --facades " + JoinPath(dir, "facades");
  RunResult r = RunCitymatch(base);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("give --image and --camera"), std::string::npos) << r.output;
  const std::string traj = base + " --priors " + JoinPath(dir, "priors.txt");
  r = RunCitymatch(traj);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--priors needs --out DIR"), std::string::npos) << r.output;
  r = RunCitymatch(traj + " --out " + JoinPath(dir, "out") + " --image x.png");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--image cannot be used with --priors"), std::string::npos) << r.output;
  r = RunCitymatch(traj + " --out " + JoinPath(dir, "out") + " --prior-noise 1 1 --viz");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("localized 0 of 1 images (1 failed"), std::string::npos) << r.output;
  EXPECT_TRUE(FileExists(JoinPath(dir, "out/results.jsonl")));
  EXPECT_TRUE(FileExists(JoinPath(dir, "out/summary.json")));
  EXPECT_TRUE(FileExists(JoinPath(dir, "out/colmap/images.txt")));
  EXPECT_TRUE(FileExists(JoinPath(dir, "out/viz/0_a.png")));
}

}  // namespace
}  // namespace citymatch
