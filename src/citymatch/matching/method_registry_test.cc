// The method registry: every method of the paper's Table 1 is listed, runnable
// or missing only its weight files (named, with the URL); --set is checked
// against each method's own settings; reference sizes per benchmark.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "citymatch/core/test_paths.h"
#include "citymatch/core/error.h"
#include "citymatch/matching/lightglue.h"
#include "citymatch/matching/method.h"
#include "citymatch/matching/registry.h"
#include "citymatch/nn/weights.h"
#include "citymatch/nn/weights_test_util.h"

namespace citymatch {
namespace {

const std::string kWeights = std::string(CITYMATCH_SHARED_DIR) + "/weights";

const MethodInfo* Find(const std::vector<MethodInfo>& methods, const std::string& name) {
  for (const MethodInfo& m : methods) {
    if (m.name == name) return &m;
  }
  return nullptr;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(MethodRegistry, EveryPaperMethodIsListedRunnableOrMissingNamedWeights) {
  SetWeightsDir(kWeights);
  const std::vector<MethodInfo> methods = ListMethods();
  for (const char* name :
       {"sift+flann", "orb+nn", "akaze+nn", "superpoint+superglue", "superpoint+lightglue",
        "disk+lightglue", "loftr", "aliked+lightglue", "xfeat+lighterglue"}) {
    const MethodInfo* m = Find(methods, name);
    ASSERT_NE(m, nullptr) << name;
    if (m->available) continue;
    // Missing: the reason names each absent file and its official URL.
    for (const std::string& w : m->weights) {
      if (WeightsPresent(w)) continue;
      const WeightInfo& info = GetWeightInfo(w);
      EXPECT_NE(m->missing_reason.find(info.file), std::string::npos) << name << ": " << w;
      EXPECT_NE(m->missing_reason.find(info.url), std::string::npos) << name << ": " << w;
    }
  }
  // With the shared folder, XFeat + LighterGlue (both reconstructions) runs.
  const MethodInfo* xl = Find(methods, "xfeat+lighterglue");
  EXPECT_TRUE(xl->available) << xl->missing_reason;
  EXPECT_EQ(xl->weights, (std::vector<std::string>{"xfeat", "lighterglue"}));
  EXPECT_TRUE(MethodUsesReconstructedWeights("xfeat+lighterglue"));
  EXPECT_FALSE(MethodUsesReconstructedWeights("aliked+nn"));
  const nlohmann::json summary = MethodWeightsSummary("xfeat+lighterglue");
  ASSERT_EQ(summary.size(), 2u);
  EXPECT_EQ(summary[1]["name"], "lighterglue");
  EXPECT_TRUE(summary[1]["reconstruction"].get<bool>());
  SetWeightsDir("");
}

TEST(MethodRegistry, MissingMatcherWeightsNameFileFoldersAndUrl) {
  const std::string empty = EmptyWeightsDir();
  const ScopedWeightsDir none(empty);
  // The extractor's file is the first one missing.
  const std::string e = ErrorOf([] { CreateMethod("superpoint+lightglue"); });
  EXPECT_NE(e.find("superpoint_v1.pth"), std::string::npos) << e;
  EXPECT_NE(e.find(empty), std::string::npos) << e;
  EXPECT_NE(e.find(GetWeightInfo("superpoint").url), std::string::npos) << e;
  // The listing names both files of the pair.
  for (const MethodInfo& m : ListMethods()) {
    if (m.name != "superpoint+lightglue") continue;
    EXPECT_FALSE(m.available);
    EXPECT_NE(m.missing_reason.find("superpoint_lightglue.pth"), std::string::npos);
    EXPECT_NE(m.missing_reason.find(GetWeightInfo("superpoint-lightglue").url), std::string::npos);
  }
}

TEST(MethodRegistry, SettingsAreCheckedPerMethod) {
  MethodOptions o;
  AddMethodSetting("matcher.depth_confidence=0.95", &o);
  EXPECT_EQ(o.settings.at("matcher.depth_confidence"), "0.95");
  // A classical method has its own settings; the message lists them.
  std::string e = ErrorOf([&] { CreateMethod("sift+flann", o); });
  EXPECT_NE(e.find("sift+flann has no setting 'matcher.depth_confidence' (it has: "),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("matcher.ratio=0.7"), std::string::npos) << e;
  // The cross-check matcher has none; its extractor has the budget only.
  e = ErrorOf([&] { CreateMethod("orb+nn", o); });
  EXPECT_NE(e.find("(it has: extractor.max_keypoints=2048)"), std::string::npos) << e;
  // A LightGlue method lists the ones it has.
  MethodOptions typo;
  AddMethodSetting("matcher.depth_confidenc=0.95", &typo);
  e = ErrorOf([&] { CreateMethod("xfeat+lighterglue", typo); });
  EXPECT_NE(e.find("matcher.depth_confidence=-1"), std::string::npos) << e;
  EXPECT_NE(e.find("matcher.width_confidence=-1"), std::string::npos) << e;
  for (const char* bad : {"novalue=", "=3", "noequals"}) {
    MethodOptions b;
    e = ErrorOf([&] { AddMethodSetting(bad, &b); });
    EXPECT_NE(e.find("expected KEY=VALUE"), std::string::npos) << bad << ": " << e;
  }
  MethodOptions indoor;
  AddMethodSetting("matcher.weights=basement", &indoor);
  e = ErrorOf([&] { CreateMethod("superpoint+superglue", indoor); });
  EXPECT_NE(e.find("outdoor or indoor"), std::string::npos) << e;
}

TEST(MethodRegistry, SettingsChangeWeightsAndCacheKeys) {
  MethodSettings indoor{{"matcher.weights", "indoor"}};
  EXPECT_EQ(MethodWeights("superpoint+superglue"),
            (std::vector<std::string>{"superpoint", "superglue-outdoor"}));
  EXPECT_EQ(MethodWeights("superpoint+superglue", indoor),
            (std::vector<std::string>{"superpoint", "superglue-indoor"}));
  MethodOptions a, b;
  AddMethodSetting("matcher.depth_confidence=0.95", &b);
  EXPECT_NE(MethodConfigString("xfeat+lighterglue", a), MethodConfigString("xfeat+lighterglue", b));
  EXPECT_TRUE(MethodWeights("sift+flann").empty());
}

TEST(MethodRegistry, ReferenceSizesFollowTheProtocols) {
  EXPECT_EQ(ReferenceResize("superpoint+lightglue", Benchmark::kMegadepth1500), 1600);
  EXPECT_EQ(ReferenceResize("loftr", Benchmark::kMegadepth1500), 1024);
  EXPECT_EQ(ReferenceResize("loftr", Benchmark::kTum), 1024);
  EXPECT_EQ(ReferenceResize("disk+lightglue", Benchmark::kTum), 1024);
  EXPECT_EQ(ReferenceResize("disk+lightglue", Benchmark::kMegadepth1500), 1600);
  EXPECT_EQ(ReferenceResize("sift+flann", Benchmark::kTum), 1600);
  EXPECT_EQ(ReferenceResize("loftr", Benchmark::kHpatches), 480);
  // The protocols' budgets, sides and masks.
  const MethodOptions hp = ProtocolMethodOptions("sift+flann", Benchmark::kHpatches);
  EXPECT_EQ(hp.max_keypoints, 1024);
  EXPECT_EQ(hp.resize_side, ResizeSide::kShort);
  EXPECT_FALSE(hp.black_white_mask);
  const MethodOptions tum = ProtocolMethodOptions("sift+flann", Benchmark::kTum);
  EXPECT_EQ(tum.max_keypoints, 2048);
  EXPECT_TRUE(tum.black_white_mask);
  EXPECT_FALSE(ProtocolMethodOptions("sift+flann", Benchmark::kMegadepth1500).black_white_mask);
}

TEST(MethodRegistry, ListingIsGeneratedFromTheComponents) {
  const std::vector<MethodInfo> listed = ListMethods();
  const std::vector<MethodEntry>& entries = RegisteredMethods();
  ASSERT_EQ(listed.size(), entries.size());
  for (size_t i = 0; i < listed.size(); ++i) EXPECT_EQ(listed[i].name, entries[i].name);
  // Defaults are the option structs' own: the listing shows LightGlueOptions'
  // filter threshold, and the protocol's budget as a placeholder.
  const MethodInfo* lg = Find(listed, "superpoint+lightglue");
  ASSERT_NE(lg, nullptr);
  const std::vector<std::string>& keys = lg->settings;
  std::ostringstream filter;
  filter << LightGlueOptions().filter_threshold;
  EXPECT_NE(std::find(keys.begin(), keys.end(), "matcher.filter_threshold=" + filter.str()),
            keys.end());
  EXPECT_NE(std::find(keys.begin(), keys.end(), "extractor.max_keypoints=<budget>"), keys.end());
  EXPECT_NE(lg->reference.find("hpatches short side 480 px, budget 1024"), std::string::npos)
      << lg->reference;
  // A method entry's reference configuration shows in its settings.
  const MethodInfo* ak = Find(listed, "aliked+lightglue");
  EXPECT_NE(std::find(ak->settings.begin(), ak->settings.end(), "extractor.detection_threshold=0"),
            ak->settings.end());
}

TEST(MethodRegistry, BadValuesNameTheField) {
  MethodOptions o;
  AddMethodSetting("matcher.ratio=1.5", &o);
  std::string e = ErrorOf([&] { CreateMethod("sift+flann", o); });
  EXPECT_NE(e.find("--set matcher.ratio=1.5: must be in (0, 1]"), std::string::npos) << e;
  MethodOptions n;
  AddMethodSetting("extractor.max_keypoints=many", &n);
  e = ErrorOf([&] { CreateMethod("sift+flann", n); });
  EXPECT_NE(e.find("--set extractor.max_keypoints=many: not a finite number"), std::string::npos)
      << e;
  MethodOptions f;
  AddMethodSetting("extractor.max_keypoints=10.5", &f);
  e = ErrorOf([&] { CreateMethod("sift+flann", f); });
  EXPECT_NE(e.find("expects an integer"), std::string::npos) << e;
  // A setting changes the configuration string (cache keys) and the
  // resolved settings summary.json records.
  MethodOptions r;
  AddMethodSetting("matcher.ratio=0.8", &r);
  EXPECT_NE(MethodConfigString("sift+flann", r), MethodConfigString("sift+flann", MethodOptions()));
  const std::vector<std::string> resolved = ResolvedMethodSettings("sift+flann", r);
  EXPECT_NE(std::find(resolved.begin(), resolved.end(), "matcher.ratio=0.80000000000000004"),
            resolved.end());
}

// Adding a method: a component class, its spec and one entry. Everything
// else (listing, --set, cache keys, weights, reference sizes) follows from
// the registry. The whole addition is the 40 lines below.
struct GridOptions {
  int step = 16;  // px between keypoints
};
class GridExtractor : public FeatureExtractor {
 public:
  explicit GridExtractor(const GridOptions& o) : options_(o) {}
  Features Extract(const cv::Mat& rgb) const override {
    Features f;
    for (int y = 0; y < rgb.rows; y += options_.step) {
      for (int x = 0; x < rgb.cols; x += options_.step) {
        f.keypoints.emplace_back(x, y);
        f.scores.push_back(1.0f);
      }
    }
    // Unit descriptors at distinct angles: each point's nearest neighbour
    // in the same grid is itself.
    f.descriptors = cv::Mat(static_cast<int>(f.keypoints.size()), 2, CV_32F);
    for (int i = 0; i < f.descriptors.rows; ++i) {
      f.descriptors.at<float>(i, 0) = static_cast<float>(std::cos(0.2 * i));
      f.descriptors.at<float>(i, 1) = static_cast<float>(std::sin(0.2 * i));
    }
    f.image_width = rgb.cols;
    f.image_height = rgb.rows;
    return f;
  }

 private:
  GridOptions options_;
};
void BindGrid(GridOptions* o, OptionFields* f) { f->Add("step", &o->step, "grid step (px)"); }
void CheckGrid(const GridOptions& o, const OptionFields& f) {
  RequireField(f, "step", o.step > 0, "positive");
}
void AddGridMethod() {
  ExtractorSpec grid;
  grid.name = "grid";
  grid.description = "a regular keypoint grid";
  grid.budget_field = "";
  grid.options = OptionsFactory<GridOptions>(BindGrid, CheckGrid);
  grid.create = [](const ComponentOptions& o, const ComponentContext&) {
    return std::make_unique<GridExtractor>(OptionsAs<GridOptions>(o));
  };
  RegisterExtractor(grid);
  RegisterMethod({"grid+nn", "grid", "nn", {}, {800, 240, 800}, ""});
}

TEST(MethodRegistry, AddingAMethodIsOneEntryPlusItsComponents) {
  AddGridMethod();
  const std::vector<MethodInfo> listed = ListMethods();
  const MethodInfo* m = Find(listed, "grid+nn");
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->description, "a regular keypoint grid + mutual nearest neighbour");
  EXPECT_EQ(m->settings.front(), "extractor.step=16");
  EXPECT_TRUE(m->available);
  EXPECT_TRUE(MethodWeights("grid+nn").empty());
  EXPECT_EQ(ReferenceResize("grid+nn", Benchmark::kHpatches), 240);
  MethodOptions o;
  AddMethodSetting("extractor.step=32", &o);
  const std::unique_ptr<Method> method = CreateMethod("grid+nn", o);
  const cv::Mat img(64, 96, CV_8UC3, cv::Scalar(0, 0, 0));
  const PairMatches pm = method->MatchPair(img, img, nullptr);
  EXPECT_EQ(pm.keypoints0.size(), 6u);  // 3 x 2 at step 32
  EXPECT_EQ(pm.matches.size(), 6u);     // every point to itself
  for (const Match& x : pm.matches) EXPECT_EQ(x.i0, x.i1);
  MethodOptions bad;
  AddMethodSetting("extractor.step=0", &bad);
  EXPECT_NE(
      ErrorOf([&] { CreateMethod("grid+nn", bad); }).find("extractor.step=0: must be positive"),
      std::string::npos);
  EXPECT_THROW(AddGridMethod(), Error);  // a name is registered once
}

}  // namespace
}  // namespace citymatch
