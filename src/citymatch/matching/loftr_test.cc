// Parity of LoFTR with kornia.feature.LoFTR (outdoor) on synthetic weights
// (fixtures from scripts/fixtures/make_loftr_fixtures.py).
#include "citymatch/matching/loftr.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "citymatch/core/error.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/synthetic_weights.h"

namespace citymatch {
namespace {

std::string TestData() {
  std::string f = __FILE__;
  return f.substr(0, f.rfind('/')) + "/testdata/";
}

const nlohmann::json& Meta() {
  static const nlohmann::json meta = [] {
    std::ifstream in(TestData() + "loftr_fixtures.json");
    return nlohmann::json::parse(in);
  }();
  return meta;
}

const StateDict& Reference() {
  static const StateDict ref = ReadCheckpoint(TestData() + "loftr_matches.pt");
  return ref;
}

// The script's test_weights(): synthetic, coarse norm2 scaled.
const StateDict& TestWeights() {
  static const StateDict w = [] {
    StateDict d = SyntheticStateDict(Loftr::OfficialParameters());
    const double gain = Meta()["norm2_gain"].get<double>();
    for (int i = 0; i < 8; ++i) {
      for (const char* p : {"weight", "bias"}) {
        const std::string k = "loftr_coarse.layers." + std::to_string(i) + ".norm2." + p;
        d[k] = d[k] * gain;
      }
    }
    return d;
  }();
  return w;
}

// 8-bit grayscale PNG / 255 in float32, as the script's to_input.
cv::Mat Gray(const std::string& file) {
  const cv::Mat u8 = cv::imread(TestData() + file, cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(u8.empty()) << file;
  cv::Mat f(u8.size(), CV_32F);
  for (int y = 0; y < u8.rows; ++y) {
    for (int x = 0; x < u8.cols; ++x) f.at<float>(y, x) = u8.at<uint8_t>(y, x) / 255.0f;
  }
  return f;
}

struct RefMatches {
  std::vector<int64_t> i, j;
  std::vector<float> kpts0, kpts1, conf;
};

RefMatches LoadRef(const std::string& prefix, bool with_cells) {
  const StateDict& r = Reference();
  auto floats = [&](const std::string& k) {
    const torch::Tensor t = r.at(prefix + k).to(torch::kFloat32).contiguous();
    return std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
  };
  auto ints = [&](const std::string& k) {
    const torch::Tensor t = r.at(prefix + k).to(torch::kInt64).contiguous();
    return std::vector<int64_t>(t.data_ptr<int64_t>(), t.data_ptr<int64_t>() + t.numel());
  };
  RefMatches m;
  if (with_cells) {
    m.i = ints("i_ids");
    m.j = ints("j_ids");
  }
  m.kpts0 = floats("kpts0");
  m.kpts1 = floats("kpts1");
  m.conf = floats("conf");
  return m;
}

struct Diffs {
  double kpts = 0, conf = 0;
};

// Same matches in the same order: cells identical (when the fixture has
// them), image-0 keypoints exact, image-1 keypoints within 1e-3 px,
// confidence within 1e-4.
Diffs ExpectSameMatches(const LoftrMatches& got, const RefMatches& ref, const std::string& what,
                        double kpt_tol = 1e-3) {
  Diffs d;
  const size_t n = ref.conf.size();
  EXPECT_EQ(got.size(), n) << what;
  if (got.size() != n) return d;
  for (size_t k = 0; k < n; ++k) {
    if (!ref.i.empty()) {
      EXPECT_EQ(got.cells0[k], ref.i[k]) << what << " match " << k;
      EXPECT_EQ(got.cells1[k], ref.j[k]) << what << " match " << k;
    }
    EXPECT_EQ(got.keypoints0[k].x(), ref.kpts0[2 * k]) << what << " match " << k;
    EXPECT_EQ(got.keypoints0[k].y(), ref.kpts0[2 * k + 1]) << what << " match " << k;
    d.kpts = std::max({d.kpts, std::abs(got.keypoints1[k].x() - ref.kpts1[2 * k]),
                       std::abs(got.keypoints1[k].y() - ref.kpts1[2 * k + 1])});
    d.conf = std::max(d.conf, std::abs(double(got.confidence[k]) - ref.conf[k]));
  }
  EXPECT_LE(d.kpts, kpt_tol) << what;
  EXPECT_LE(d.conf, 1e-4) << what;
  std::printf("[parity] %-36s n=%zu max|dkpt1|=%.3g px max|dconf|=%.3g\n", what.c_str(), n, d.kpts,
              d.conf);
  return d;
}

// Top-k: torch.topk's order among (near-)equal confidences is not a contract,
// so both sides are compared as sets sorted by image-0 keypoint (distinct:
// one match per coarse cell), after checking the C++ order is descending.
void ExpectSameTopK(const LoftrMatches& got, const RefMatches& ref, const std::string& what,
                    double kpt_tol) {
  for (size_t k = 1; k < got.size(); ++k) {
    EXPECT_GE(got.confidence[k - 1], got.confidence[k]) << what << " not descending at " << k;
  }
  std::vector<size_t> a(got.size()), b(ref.conf.size());
  for (size_t k = 0; k < a.size(); ++k) a[k] = k;
  for (size_t k = 0; k < b.size(); ++k) b[k] = k;
  std::sort(a.begin(), a.end(), [&](size_t p, size_t q) {
    return std::make_pair(got.keypoints0[p].y(), got.keypoints0[p].x()) <
           std::make_pair(got.keypoints0[q].y(), got.keypoints0[q].x());
  });
  std::sort(b.begin(), b.end(), [&](size_t p, size_t q) {
    return std::make_pair(ref.kpts0[2 * p + 1], ref.kpts0[2 * p]) <
           std::make_pair(ref.kpts0[2 * q + 1], ref.kpts0[2 * q]);
  });
  LoftrMatches sorted_got;
  RefMatches sorted_ref;
  for (size_t k : a) {
    sorted_got.keypoints0.push_back(got.keypoints0[k]);
    sorted_got.keypoints1.push_back(got.keypoints1[k]);
    sorted_got.confidence.push_back(got.confidence[k]);
    sorted_got.cells0.push_back(got.cells0[k]);
    sorted_got.cells1.push_back(got.cells1[k]);
  }
  for (size_t k : b) {
    sorted_ref.kpts0.insert(sorted_ref.kpts0.end(), {ref.kpts0[2 * k], ref.kpts0[2 * k + 1]});
    sorted_ref.kpts1.insert(sorted_ref.kpts1.end(), {ref.kpts1[2 * k], ref.kpts1[2 * k + 1]});
    sorted_ref.conf.push_back(ref.conf[k]);
  }
  ExpectSameMatches(sorted_got, sorted_ref, what + " (top-k, as sets)", kpt_tol);
}

// NCHW is the reference's layout (bit-identical here). NHWC convolutions
// round differently, and the test weights (norm2 x 16) amplify that in the
// fine heatmap to ~2.4e-3 px on image 1: 5e-3 px for that layout.
void RunCase(const std::string& name, bool channels_last) {
  const double kpt_tol = channels_last ? 5e-3 : 1e-3;
  const nlohmann::json& c = Meta()["cases"][name];
  LoftrOptions o;
  o.coarse_threshold = c["coarse_threshold"].get<float>();
  o.channels_last = channels_last;
  o.max_matches = 0;
  const cv::Mat g0 = Gray(c["image0"].get<std::string>());
  const cv::Mat g1 = Gray(c["image1"].get<std::string>());
  const std::string tag = name + (channels_last ? " nhwc" : " nchw");
  {
    Loftr loftr(TestWeights(), o);
    const LoftrMatches all = loftr.Match(g0, g1);
    ExpectSameMatches(all, LoadRef(name + ".", true), tag, kpt_tol);
    EXPECT_EQ(static_cast<int>(all.size()), c["n"].get<int>());
  }
  o.max_matches = c["topk"].get<int>();
  Loftr loftr(TestWeights(), o);
  const LoftrMatches top = loftr.Match(g0, g1);
  const RefMatches ref_top = LoadRef(name + ".top.", false);
  if (c["n"].get<int>() > o.max_matches) {
    ExpectSameTopK(top, ref_top, tag, kpt_tol);
  } else {
    ExpectSameMatches(top, ref_top, tag + " (n <= k: all, reference order)", kpt_tol);
  }
}

TEST(Loftr, OfficialParametersAndSyntheticWeightsMatchTheScript) {
  const nlohmann::json& params = Meta()["parameters"];
  const ParameterShapes shapes = Loftr::OfficialParameters();
  ASSERT_EQ(shapes.size(), params.size());
  for (size_t k = 0; k < shapes.size(); ++k) {
    EXPECT_EQ(shapes[k].first, params[k][0].get<std::string>()) << k;
    EXPECT_EQ(shapes[k].second, params[k][1].get<std::vector<int64_t>>()) << shapes[k].first;
  }
  const StateDict synth = SyntheticStateDict(shapes);
  const nlohmann::json& sums = Meta()["synthetic_weight_sums"];
  for (const auto& [name, shape] : shapes) {
    EXPECT_EQ(synth.at(name).to(torch::kFloat64).sum().item<double>(), sums[name].get<double>())
        << name;
  }
}

TEST(Loftr, ParityDefaultThreshold) {
  ASSERT_GT(Meta()["cases"]["default"]["n"].get<int>(), 0);
  RunCase("default", false);
  RunCase("default", true);
}

TEST(Loftr, ParityLowThreshold) {
  ASSERT_GE(Meta()["cases"]["low"]["n"].get<int>(), 20);
  RunCase("low", true);
  RunCase("low", false);
}

TEST(Loftr, ParityDifferentSizes) {
  ASSERT_GE(Meta()["cases"]["low_sizes"]["n"].get<int>(), 10);
  RunCase("low_sizes", false);
}

TEST(Loftr, RejectsBadImages) {
  Loftr loftr(TestWeights());
  const cv::Mat ok(64, 64, CV_32F, cv::Scalar(0.5));
  auto expect_error = [&](const cv::Mat& a, const cv::Mat& b, const std::string& part) {
    try {
      loftr.Match(a, b);
      ADD_FAILURE() << "expected Error containing '" << part << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expect_error(cv::Mat(60, 64, CV_32F, cv::Scalar(0.5)), ok, "multiples of 8");
  expect_error(ok, cv::Mat(64, 70, CV_32F, cv::Scalar(0.5)), "multiples of 8");
  expect_error(cv::Mat(), ok, "CV_32F");
  expect_error(ok, cv::Mat(64, 64, CV_8U, cv::Scalar(1)), "CV_32F");
  expect_error(ok, cv::Mat(64, 64, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5)), "CV_32F");
}

TEST(Loftr, LightningCheckpointPrefixAndMissingKey) {
  const StateDict file = ReadCheckpoint(TestData() + "loftr_tiny.ckpt");
  ASSERT_TRUE(file.count("state_dict.matcher.backbone.conv1.weight"));
  const std::string first_missing = Loftr::OfficialParameters()[3].first;  // bn1.running_mean
  for (const StateDict& w : {SubDict(file, "state_dict."), file}) {
    try {
      Loftr loftr(w);
      FAIL() << "expected Error";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(first_missing), std::string::npos) << msg;
      EXPECT_EQ(msg.find("backbone.conv1.weight"), std::string::npos) << msg;
    }
  }
  // A complete dict under the prefix loads; a wrong shape names the key.
  StateDict prefixed;
  for (const auto& [k, v] : TestWeights()) prefixed["matcher." + k] = v;
  EXPECT_NO_THROW(Loftr{prefixed});
  prefixed["matcher.fine_preprocess.down_proj.bias"] = torch::zeros({3});
  try {
    Loftr loftr(prefixed);
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("fine_preprocess.down_proj.bias"), std::string::npos);
  }
}

}  // namespace
}  // namespace citymatch
