#include "citymatch/viz/error_curves.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/file_util.h"
#include "citymatch/core/test_util.h"
#include "citymatch/viz/plot.h"

namespace citymatch {
namespace {

using nlohmann::json;

std::string MakeRun(const std::string& root, const std::string& name, const json& summary,
                    const std::string& pairs) {
  const std::string dir = JoinPath(root, name);
  CreateDirectories(dir);
  WriteFileAtomic(JoinPath(dir, "summary.json"), summary.dump());
  WriteFileAtomic(JoinPath(dir, "pairs.jsonl"), pairs);
  return dir;
}

TEST(ErrorCurves, ComparePlotWritesPngAndIsDeterministic) {
  const ScopedTempDir temp;
  const std::string root = temp.path();
  const json s1 = {{"method", "a"}, {"auc_R@1deg", 0.1}};
  const json s2 = {{"method", "b"}, {"auc_R@1deg", 0.2}};
  const std::string a =
      MakeRun(root, "a", s1, "{\"center_error\": 0.2}\n{\"center_error\": null}\n");
  const std::string b = MakeRun(root, "b", s2, "{\"center_error\": 0.0}\n{\"center_error\": 3}\n");
  const std::string png = JoinPath(root, "cmp.png");
  WriteComparePlot({a, b}, png);
  const std::string bytes = ReadFile(png);
  EXPECT_EQ(bytes, EncodePngRGB(ComparePlot({a, b})));
  const cv::Mat decoded = cv::imread(png);
  EXPECT_EQ(decoded.size(), cv::Size(900, 600));

  const std::string single = JoinPath(root, "one.png");
  WriteErrorCurvePng(s1, {json{{"center_error", 0.2}}, json{{"center_error", nullptr}}}, single);
  EXPECT_TRUE(FileExists(single));

  // pairs.jsonl missing: the error names it.
  const std::string c = JoinPath(root, "c");
  CreateDirectories(c);
  WriteFileAtomic(JoinPath(c, "summary.json"), s1.dump());
  try {
    WriteComparePlot({a, c}, png);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(JoinPath(c, "pairs.jsonl")), std::string::npos);
  }
}

}  // namespace
}  // namespace citymatch
