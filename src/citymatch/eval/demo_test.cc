#include "citymatch/eval/demo.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/nn/weights_test_util.h"

namespace citymatch {
namespace {

namespace fs = std::filesystem;

// A small scene (two pairs, small images) so the test stays short.
DemoOptions TinyDemo() {
  DemoOptions o;
  o.scene.num_buildings = 2;
  o.scene.num_cameras = 2;
  o.scene.image_width = 320;
  o.scene.image_height = 240;
  o.scene.focal_px = 275.0;
  o.scene.texture_long_side = 256;
  o.scene.max_pairs = 2;
  o.progress = false;
  return o;
}

std::string TempDir() {
  char tmpl[] = "/tmp/citymatch_demo_test_XXXXXX";
  if (::mkdtemp(tmpl) == nullptr) ADD_FAILURE() << "mkdtemp failed";
  return tmpl;
}

TEST(Demo, EvaluatesRunnableMethodsAndListsTheOthersWithTheMissingFile) {
  const ScopedWeightsDir no_weights(EmptyWeightsDir());
  const std::string out = JoinPath(TempDir(), "demo");
  DemoOptions o = TinyDemo();
  o.out_dir = out;
  o.methods = {"orb+nn", "superpoint+lightglue", "oracle"};
  std::vector<std::string> told;
  o.on_generate = [&](const std::string& data) { told.push_back("generate " + data); };
  o.on_generated = [&](const SynthReport& r) {
    told.push_back("written " + std::to_string(r.written));
  };
  o.on_evaluate = [&](const std::string& m) { told.push_back("evaluate " + m); };
  const DemoResult r = RunDemo(o);

  EXPECT_EQ(r.root, out);
  EXPECT_EQ(r.data_dir, JoinPath(out, "data"));
  EXPECT_FALSE(r.removed);
  ASSERT_GT(r.scene.written, 0);
  EXPECT_LE(r.scene.written, 2);
  ASSERT_EQ(r.summaries.size(), 2u);
  EXPECT_EQ(r.summaries[0]["method"], "orb+nn");
  EXPECT_EQ(r.summaries[1]["method"], "oracle");
  for (const nlohmann::json& s : r.summaries) EXPECT_EQ(s["num_pairs"], r.scene.written);
  // The oracle's matches come from the GT geometry: every pair is solved.
  EXPECT_DOUBLE_EQ(r.summaries[1]["ransac_success"].get<double>(), 1.0);
  EXPECT_TRUE(FileExists(JoinPath(out, "results/tum_orb_nn/summary.json")));
  EXPECT_TRUE(FileExists(JoinPath(out, "results/tum_oracle/pairs.jsonl")));
  EXPECT_FALSE(fs::exists(JoinPath(out, "results/tum_superpoint_lightglue")));

  ASSERT_EQ(r.not_run.size(), 1u);
  EXPECT_EQ(r.not_run[0].rfind("superpoint+lightglue: ", 0), 0u) << r.not_run[0];
  EXPECT_NE(r.not_run[0].find("superpoint_v1.pth"), std::string::npos) << r.not_run[0];

  EXPECT_EQ(told, std::vector<std::string>({"generate " + r.data_dir,
                                            "written " + std::to_string(r.scene.written),
                                            "evaluate orb+nn", "evaluate oracle"}));
  fs::remove_all(DirName(out));
}

TEST(Demo, TemporaryFolderIsRemovedUnlessKept) {
  DemoOptions o = TinyDemo();
  o.methods = {"oracle"};
  o.max_pairs = 1;
  const DemoResult gone = RunDemo(o);
  EXPECT_TRUE(gone.removed);
  EXPECT_FALSE(fs::exists(gone.root));
  ASSERT_EQ(gone.summaries.size(), 1u);
  EXPECT_EQ(gone.summaries[0]["num_pairs"], 1);

  o.keep = true;
  const DemoResult kept = RunDemo(o);
  EXPECT_FALSE(kept.removed);
  EXPECT_TRUE(FileExists(JoinPath(kept.root, "results/tum_oracle/summary.json")));
  fs::remove_all(kept.root);
}

TEST(Demo, UnknownMethodFailsBeforeWriting) {
  DemoOptions o = TinyDemo();
  o.out_dir = JoinPath(TempDir(), "never");
  o.methods = {"nope"};
  EXPECT_THROW(RunDemo(o), Error);
  EXPECT_FALSE(fs::exists(o.out_dir));
  fs::remove_all(DirName(o.out_dir));
}

}  // namespace
}  // namespace citymatch
