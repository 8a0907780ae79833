// The method registry: every method of the paper's Table 1 is listed, runnable
// or missing only its weight files (named, with the URL); --set is checked
// against each method's own settings; reference sizes per benchmark.
#include <gtest/gtest.h>

#include <algorithm>

#include "citymatch/core/error.h"
#include "citymatch/eval/pair_runner.h"
#include "citymatch/matching/method.h"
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
  // A classical method has no settings; the message says so.
  std::string e = ErrorOf([&] { CreateMethod("sift+flann", o); });
  EXPECT_NE(e.find("sift+flann has no setting 'matcher.depth_confidence' (it has none)"),
            std::string::npos)
      << e;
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
  EXPECT_EQ(ReferenceResize("superpoint+lightglue", "megadepth"), 1600);
  EXPECT_EQ(ReferenceResize("loftr", "megadepth"), 1024);
  EXPECT_EQ(ReferenceResize("loftr", "tum"), 1024);
  EXPECT_EQ(ReferenceResize("disk+lightglue", "tum"), 1024);
  EXPECT_EQ(ReferenceResize("disk+lightglue", "megadepth"), 1600);
  EXPECT_EQ(ReferenceResize("sift+flann", "tum"), 1600);
  EXPECT_EQ(ReferenceResize("loftr", "hpatches"), 480);
}

}  // namespace
}  // namespace citymatch
