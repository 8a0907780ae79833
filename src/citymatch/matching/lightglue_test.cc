// Parity of LightGlue / LighterGlue with cvg/LightGlue's LightGlue class
// (fixtures from scripts/fixtures/make_lightglue_fixtures.py).
#include "citymatch/core/test_paths.h"
#include "citymatch/matching/lightglue.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "citymatch/core/error.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/synthetic_weights.h"
#include "citymatch/nn/torch_fixture_test_util.h"

namespace citymatch {
namespace {

std::string TestData() {
  std::string f = __FILE__;
  return f.substr(0, f.rfind('/')) + "/testdata/";
}
const std::string kL3Weights = std::string(CITYMATCH_SHARED_DIR) + "/weights/lighterglue_L3.pt";

nlohmann::json Meta() {
  std::ifstream in(TestData() + "lightglue_fixtures.json");
  return nlohmann::json::parse(in);
}

StateDict Fixture(const std::string& name) {
  return testing_util::LoadTorchFixture(TestData() + "lightglue_" + name + ".pt");
}

// The synthetic pair of the fixture script (formula in its docstring), in
// double precision and rounded to float once, as there.
double H(int64_t k, double p) {
  const double x = 43758.5453 * std::sin(0.37 * static_cast<double>(k) + p);
  return x - std::floor(x);
}
double U(int64_t k, double p) { return 2.0 * H(k, p) - 1.0; }

std::pair<Features, Features> SyntheticPair(int dim, int w, int h) {
  const int n0 = 320, n1 = 300, nc = 240;
  const double s = 6.0 * std::sqrt(3.0 / dim);
  std::vector<double> x0(n0), y0(n0), d0(static_cast<size_t>(n0) * dim);
  Features f0, f1;
  f0.descriptors = cv::Mat(n0, dim, CV_32F);
  f1.descriptors = cv::Mat(n1, dim, CV_32F);
  for (int i = 0; i < n0; ++i) {
    x0[i] = (w - 1) * H(2 * i, 0.3);
    y0[i] = (h - 1) * H(2 * i + 1, 0.3);
    f0.keypoints.emplace_back(static_cast<float>(x0[i]), static_cast<float>(y0[i]));
    for (int c = 0; c < dim; ++c) {
      d0[size_t(i) * dim + c] = s * U(int64_t(i) * dim + c, 1.1);
      f0.descriptors.at<float>(i, c) = static_cast<float>(d0[size_t(i) * dim + c]);
    }
  }
  for (int j = 0; j < n1; ++j) {
    if (j < nc) {
      const int p = (7 * j + 3) % n0;
      f1.keypoints.emplace_back(static_cast<float>(x0[p] + 1.5 * U(2 * j, 2.3)),
                                static_cast<float>(y0[p] + 1.5 * U(2 * j + 1, 2.3)));
      for (int c = 0; c < dim; ++c) {
        f1.descriptors.at<float>(j, c) =
            static_cast<float>(d0[size_t(p) * dim + c] + 0.3 * s * U(int64_t(j) * dim + c, 3.7));
      }
    } else {
      f1.keypoints.emplace_back(static_cast<float>((w - 1) * H(2 * j, 4.1)),
                                static_cast<float>((h - 1) * H(2 * j + 1, 4.1)));
      for (int c = 0; c < dim; ++c) {
        f1.descriptors.at<float>(j, c) = static_cast<float>(s * U(int64_t(j) * dim + c, 5.3));
      }
    }
  }
  for (Features* f : {&f0, &f1}) {
    f->scores.assign(f->keypoints.size(), 1.0f);
    f->image_width = w;
    f->image_height = h;
  }
  return {f0, f1};
}

// Identical match list (i0 ascending) and probabilities within 1e-4.
void ExpectParity(const Matches& got, const StateDict& ref, const std::string& what) {
  const torch::Tensor pairs = ref.at("matches").contiguous();
  const torch::Tensor scores = ref.at("scores").contiguous();
  const int64_t n = pairs.size(0);
  ASSERT_GE(n, 10) << what << ": the fixture should have a non-trivial number of matches";
  ASSERT_EQ(static_cast<int64_t>(got.size()), n) << what;
  const int64_t* p = pairs.data_ptr<int64_t>();
  const float* s = scores.data_ptr<float>();
  double max_diff = 0;
  for (int64_t k = 0; k < n; ++k) {
    ASSERT_EQ(got[k].i0, p[2 * k]) << what << " match " << k;
    ASSERT_EQ(got[k].i1, p[2 * k + 1]) << what << " match " << k;
    max_diff = std::max(max_diff, std::abs(double(got[k].score) - s[k]));
  }
  EXPECT_LE(max_diff, 1e-4) << what;
  std::printf("[parity] %-28s matches=%lld max|dscore|=%.3g\n", what.c_str(),
              static_cast<long long>(n), max_diff);
}

// Generated once per feature type (the formula runs in double per element);
// callers get a copy of the map and must not write into the shared tensors.
StateDict SyntheticWeights(const std::string& features) {
  static std::map<std::string, StateDict> cache;
  auto it = cache.find(features);
  if (it == cache.end()) {
    it = cache.emplace(features, SyntheticStateDict(LightGlue::OfficialParameters(features, 9)))
             .first;
  }
  return it->second;
}

void SyntheticParity(const std::string& features, int w, int h) {
  const LightGlue lg(SyntheticWeights(features), {features});
  EXPECT_EQ(lg.num_layers(), 9);
  const int dim = features == "superpoint" ? 256 : 128;
  const auto [f0, f1] = SyntheticPair(dim, w, h);
  ExpectParity(lg.Match(f0, f1), Fixture(features), features + " (synthetic)");
}

std::string ErrorOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(LightGlue, OfficialParametersAsReferenceModule) {
  const nlohmann::json meta = Meta();
  for (const std::string features : {"superpoint", "disk", "aliked"}) {
    EXPECT_EQ(LightGlue::OfficialParameters(features, 9).size(),
              meta["cases"][features]["parameters"].get<size_t>())
        << features;
  }
  const ParameterShapes sp = LightGlue::OfficialParameters("superpoint", 0);
  EXPECT_EQ(sp.front().first, "posenc.Wr.weight");
  EXPECT_EQ(sp.front().second, (std::vector<int64_t>{32, 2}));
  EXPECT_EQ(sp[1].first, "transformers.0.self_attn.Wqkv.weight");
  EXPECT_EQ(sp.back().first, "token_confidence.7.token.0.bias");
  const ParameterShapes xf = LightGlue::OfficialParameters("xfeat", 0);
  EXPECT_EQ(xf.front().first, "input_proj.weight");
  EXPECT_EQ(xf.front().second, (std::vector<int64_t>{96, 64}));
  EXPECT_EQ(xf[2].second, (std::vector<int64_t>{48, 2}));
  EXPECT_EQ(xf.back().first, "token_confidence.4.token.0.bias");
  EXPECT_THROW(LightGlue::OfficialParameters("sift", 9), Error);
}

TEST(LightGlue, SuperPointSyntheticParity) { SyntheticParity("superpoint", 640, 480); }
TEST(LightGlue, DiskSyntheticParity) { SyntheticParity("disk", 640, 480); }
TEST(LightGlue, AlikedSyntheticParity) { SyntheticParity("aliked", 480, 640); }

TEST(LightGlue, AdaptiveDepthAndWidthParity) {
  const nlohmann::json meta = Meta();
  StateDict w = SyntheticWeights("superpoint");
  const int layers = meta["adaptive_layers"].get<int>();
  for (const auto& [pattern, value] : meta["adaptive_biases"].items()) {
    for (int i = 0; i < layers; ++i) {
      std::string key = pattern;
      key.replace(key.find("{i}"), 3, std::to_string(i));
      w[key] = torch::full_like(w.at(key), value.get<double>());
    }
  }
  const std::string stop_key = meta["adaptive_stop_bias"][0].get<std::string>();
  w[stop_key] = torch::full_like(w.at(stop_key), meta["adaptive_stop_bias"][1].get<double>());
  LightGlueOptions o;
  o.depth_confidence = 0.95;
  o.width_confidence = 0.99;
  const LightGlue lg(w, o);
  const auto [f0, f1] = SyntheticPair(256, 640, 480);
  const StateDict ref = Fixture("adaptive");
  EXPECT_LT(ref.at("stop").item<int64_t>(), 9) << "the fixture should stop early";
  EXPECT_GT((ref.at("prune0") < ref.at("stop")).sum().item<int64_t>(), 0)
      << "the fixture should prune";
  const Matches got = lg.Match(f0, f1);
  ExpectParity(got, ref, "superpoint adaptive");
  // The same weights without adaptivity give a different (full-depth) answer.
  EXPECT_NE(LightGlue(w).Match(f0, f1).size(), got.size());
}

Features FeaturesFrom(const StateDict& fx, const std::string& side) {
  const torch::Tensor k = fx.at("keypoints" + side).contiguous();
  const torch::Tensor d = fx.at("descriptors" + side).contiguous();
  const torch::Tensor size = fx.at("size" + side).to(torch::kInt64);
  Features f;
  const float* kp = k.data_ptr<float>();
  for (int64_t i = 0; i < k.size(0); ++i) f.keypoints.emplace_back(kp[2 * i], kp[2 * i + 1]);
  f.scores.assign(f.keypoints.size(), 1.0f);
  f.descriptors = cv::Mat(static_cast<int>(d.size(0)), static_cast<int>(d.size(1)), CV_32F);
  std::memcpy(f.descriptors.data, d.data_ptr<float>(), sizeof(float) * d.numel());
  f.image_width = static_cast<int>(size[0].item<int64_t>());
  f.image_height = static_cast<int>(size[1].item<int64_t>());
  return f;
}

TEST(LightGlue, LighterGlueL3RealWeightsParity) {
  if (!std::ifstream(kL3Weights).good())
    FAIL() << "shared test data missing: "
           << "weights absent: " << kL3Weights;
  const StateDict w = ReadCheckpoint(kL3Weights);
  const LightGlue lg(w, {"xfeat"});
  EXPECT_EQ(lg.num_layers(), 3);
  const StateDict fx = Fixture("xfeat_l3");
  ExpectParity(lg.Match(FeaturesFrom(fx, "0"), FeaturesFrom(fx, "1")), fx,
               "xfeat lighterglue_L3 (real)");
}

TEST(LightGlue, LighterGlueL3CannotStopEarly) {
  if (!std::ifstream(kL3Weights).good())
    FAIL() << "shared test data missing: "
           << "weights absent: " << kL3Weights;
  const StateDict w = ReadCheckpoint(kL3Weights);
  LightGlueOptions o{"xfeat"};
  o.depth_confidence = 0.95;
  const std::string msg = ErrorOf([&] { LightGlue lg(w, o); });
  EXPECT_NE(msg.find("token_confidence.0.token.0.weight"), std::string::npos) << msg;
  // Pruning reads the matchability of every layer: log_assignment.0 is absent.
  o.depth_confidence = -1;
  o.width_confidence = 0.99;
  const std::string msg2 = ErrorOf([&] { LightGlue lg(w, o); });
  EXPECT_NE(msg2.find("log_assignment.0"), std::string::npos) << msg2;
  o.width_confidence = -1;
  o.n_layers = 4;
  const std::string msg3 = ErrorOf([&] { LightGlue lg(w, o); });
  EXPECT_NE(msg3.find("transformers.3."), std::string::npos) << msg3;
}

TEST(LightGlue, PrefixAndLegacyNames) {
  const StateDict w = SyntheticWeights("disk");
  StateDict renamed;
  for (const auto& [k, v] : w) {
    std::string key = k;
    if (key.rfind("transformers.", 0) == 0) {
      // transformers.N.self_attn.rest -> self_attn.N.rest (old checkpoints).
      const size_t dot = key.find('.', 13);
      const std::string idx = key.substr(13, dot - 13);
      const size_t dot2 = key.find('.', dot + 1);
      const std::string block = key.substr(dot + 1, dot2 - dot - 1);
      key = block + "." + idx + key.substr(dot2);
    }
    renamed["matcher." + key] = v;
  }
  renamed["extractor.model.conv.weight"] = torch::zeros({3});
  renamed["matcher.confidence_thresholds"] = torch::zeros({9});
  const auto [f0, f1] = SyntheticPair(128, 640, 480);
  // Two layers (n_layers = 2 takes the first two and log_assignment.1) keep it quick.
  const Matches a = LightGlue(w, {"disk", 2}).Match(f0, f1);
  const Matches b = LightGlue(renamed, {"disk", 2}).Match(f0, f1);
  ASSERT_GT(a.size(), 10u);
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].i0, b[k].i0);
    EXPECT_EQ(a[k].i1, b[k].i1);
    EXPECT_EQ(a[k].score, b[k].score);
  }
}

TEST(LightGlue, WeightErrors) {
  StateDict w = SyntheticWeights("superpoint");
  w.erase("transformers.4.cross_attn.to_v.bias");
  std::string msg = ErrorOf([&] { LightGlue lg(w); });
  EXPECT_NE(msg.find("transformers.4.cross_attn.to_v.bias"), std::string::npos) << msg;

  w = SyntheticWeights("superpoint");
  w["log_assignment.8.final_proj.weight"] = torch::zeros({256, 128});
  msg = ErrorOf([&] { LightGlue lg(w); });
  EXPECT_NE(msg.find("log_assignment.8.final_proj.weight"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[256, 128]"), std::string::npos) << msg;

  // Disk weights (input projection 128 -> 256) read as SuperPoint ones.
  msg = ErrorOf([&] { LightGlue lg(SyntheticWeights("superpoint"), {"disk"}); });
  EXPECT_NE(msg.find("input_proj"), std::string::npos) << msg;
  msg = ErrorOf([&] { LightGlue lg(StateDict{{"foo", torch::zeros({1})}}); });
  EXPECT_NE(msg.find("posenc.Wr.weight"), std::string::npos) << msg;
  EXPECT_THROW(LightGlue(SyntheticWeights("superpoint"), {"sift"}), Error);
}

TEST(LightGlue, EmptyFeaturesAndDescriptorErrors) {
  const LightGlue lg(SyntheticWeights("disk"), {"disk", 1});
  EXPECT_EQ(lg.num_layers(), 1);
  auto [f0, f1] = SyntheticPair(128, 640, 480);
  Features empty;
  empty.image_width = 640;
  empty.image_height = 480;
  EXPECT_TRUE(lg.Match(empty, f1).empty());
  EXPECT_TRUE(lg.Match(f0, empty).empty());
  EXPECT_TRUE(lg.Match(empty, empty).empty());
  Features one = f0;
  one.keypoints.resize(1);
  one.descriptors = f0.descriptors.rowRange(0, 1).clone();
  EXPECT_LE(lg.Match(one, f1).size(), 1u);

  Features wrong = f1;
  wrong.descriptors = cv::Mat::zeros(static_cast<int>(f1.size()), 256, CV_32F);
  const std::string msg = ErrorOf([&] { lg.Match(f0, wrong); });
  EXPECT_NE(msg.find("256"), std::string::npos) << msg;
  EXPECT_NE(msg.find("128"), std::string::npos) << msg;
  Features binary = f1;
  binary.descriptors = cv::Mat::zeros(static_cast<int>(f1.size()), 128, CV_8U);
  binary.binary = true;
  EXPECT_THROW(lg.Match(binary, f0), Error);
  Features rows = f1;
  rows.keypoints.pop_back();
  EXPECT_THROW(lg.Match(f0, rows), Error);
}

TEST(LightGlue, ConcurrentMatchesAgree) {
  const LightGlue lg(SyntheticWeights("aliked"), {"aliked", 2});
  const auto [f0, f1] = SyntheticPair(128, 480, 640);
  const Matches serial = lg.Match(f0, f1);
  Matches other[2];
  std::thread t0([&] { other[0] = lg.Match(f0, f1); });
  std::thread t1([&] { other[1] = lg.Match(f1, f0); });
  t0.join();
  t1.join();
  ASSERT_EQ(other[0].size(), serial.size());
  for (size_t k = 0; k < serial.size(); ++k) {
    EXPECT_EQ(other[0][k].i0, serial[k].i0);
    EXPECT_EQ(other[0][k].i1, serial[k].i1);
    EXPECT_EQ(other[0][k].score, serial[k].score);
  }
  EXPECT_GT(other[1].size(), 10u);
}

}  // namespace
}  // namespace citymatch
