// Parity of SuperGlue with the reference (magicleap models/superglue.py) on
// fixtures from scripts/fixtures/make_superglue_fixtures.py.
#include "citymatch/matching/superglue.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "citymatch/core/error.h"
#include "citymatch/core/timer.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/synthetic_weights.h"

namespace citymatch {
namespace {

std::string TestData() {
  std::string f = __FILE__;
  return f.substr(0, f.rfind('/')) + "/testdata/";
}

const StateDict& Fixture() {
  static const StateDict f = ReadCheckpoint(TestData() + "superglue_fixture.pt");
  return f;
}

nlohmann::json Meta() {
  std::ifstream in(TestData() + "superglue_fixture.json");
  return nlohmann::json::parse(in);
}

// The script's synthetic weights: the shared formula, then the residual
// branch scaled by 1/8 and the final projection by 8 (powers of two: exact).
StateDict SyntheticWeights() {
  StateDict w = SyntheticStateDict(SuperGlue::OfficialParameters());
  for (auto& [name, t] : w) {
    if (name.find(".mlp.3.") != std::string::npos) t.mul_(0.125);
    if (name.rfind("final_proj.", 0) == 0) t.mul_(8.0);
  }
  return w;
}

const StateDict& Weights() {
  static const StateDict w = SyntheticWeights();
  return w;
}

// Image i of the fixture; descriptors cut to `dim` columns when > 0.
Features FixtureFeatures(int i, int dim = 0) {
  const StateDict& f = Fixture();
  const std::string s = std::to_string(i);
  const torch::Tensor kp = f.at("keypoints" + s).to(torch::kFloat32).contiguous();
  const torch::Tensor sc = f.at("scores" + s).to(torch::kFloat32).contiguous();
  torch::Tensor de = f.at("descriptors" + s).to(torch::kFloat32);
  if (dim > 0) de = de.narrow(1, 0, dim);
  de = de.contiguous();
  const torch::Tensor sizes = f.at("image_sizes").to(torch::kLong);
  Features out;
  const int64_t n = kp.size(0);
  for (int64_t k = 0; k < n; ++k) {
    out.keypoints.emplace_back(kp[k][0].item<float>(), kp[k][1].item<float>());
    out.scores.push_back(sc[k].item<float>());
  }
  out.descriptors = cv::Mat(static_cast<int>(n), static_cast<int>(de.size(1)), CV_32F);
  std::memcpy(out.descriptors.data, de.data_ptr<float>(), sizeof(float) * de.numel());
  out.image_width = static_cast<int>(sizes[2 * i].item<int64_t>());
  out.image_height = static_cast<int>(sizes[2 * i + 1].item<int64_t>());
  return out;
}

std::vector<int64_t> Ints(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kLong).contiguous();
  return std::vector<int64_t>(c.data_ptr<int64_t>(), c.data_ptr<int64_t>() + c.numel());
}

std::vector<float> Floats(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat32).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

// Same matches0/1 as the reference, scores within tol; returns the matches.
int ExpectParity(const SuperGlueOutput& o, const std::string& suffix, const std::string& what,
                 bool both_sides = true, double tol = 1e-4) {
  const StateDict& f = Fixture();
  const std::vector<int64_t> m0 = Ints(f.at("matches0_" + suffix));
  const std::vector<float> s0 = Floats(f.at("matching_scores0_" + suffix));
  EXPECT_EQ(o.matches0.size(), m0.size()) << what;
  int matches = 0, differ = 0;
  double max_diff = 0;
  for (size_t i = 0; i < std::min(m0.size(), o.matches0.size()); ++i) {
    differ += o.matches0[i] != m0[i];
    matches += m0[i] >= 0;
    max_diff = std::max(max_diff, std::abs(double(o.scores0[i]) - s0[i]));
  }
  EXPECT_EQ(differ, 0) << what << ": matches0 entries differing from the reference";
  EXPECT_LE(max_diff, tol) << what;
  if (both_sides) {
    const std::vector<int64_t> m1 = Ints(f.at("matches1_" + suffix));
    const std::vector<float> s1 = Floats(f.at("matching_scores1_" + suffix));
    EXPECT_EQ(o.matches1.size(), m1.size()) << what;
    int differ1 = 0;
    for (size_t j = 0; j < std::min(m1.size(), o.matches1.size()); ++j) {
      differ1 += o.matches1[j] != m1[j];
      max_diff = std::max(max_diff, std::abs(double(o.scores1[j]) - s1[j]));
    }
    EXPECT_EQ(differ1, 0) << what << ": matches1 entries differing from the reference";
    EXPECT_LE(max_diff, tol) << what;
  }
  std::printf("[parity] %-28s n0=%zu matches=%d (ref) max|dscore|=%.3g\n", what.c_str(), m0.size(),
              matches, max_diff);
  return matches;
}

TEST(SuperGlue, OfficialParametersMatchTheReferenceStateDict) {
  const nlohmann::json meta = Meta();
  const ParameterShapes shapes = SuperGlue::OfficialParameters();
  const auto& ref = meta.at("official_parameters");
  ASSERT_EQ(shapes.size(), ref.size());
  int64_t numel = 0;
  for (size_t i = 0; i < shapes.size(); ++i) {
    EXPECT_EQ(shapes[i].first, ref[i][0].get<std::string>()) << i;
    EXPECT_EQ(shapes[i].second, ref[i][1].get<std::vector<int64_t>>()) << shapes[i].first;
    int64_t n = 1;
    for (int64_t d : shapes[i].second) n *= d;
    numel += n;
  }
  EXPECT_EQ(shapes.front().first, "bin_score");
  std::printf("[superglue] %zu official entries, %lld values, %zu num_batches_tracked\n",
              shapes.size(), static_cast<long long>(numel), meta.at("num_batches_tracked").size());
  // The script's weights (after scaling) equal ours: per-entry sums.
  const auto& sums = meta.at("weight_sums");
  for (const auto& [name, t] : Weights()) {
    ASSERT_TRUE(sums.contains(name)) << name;
    EXPECT_NEAR(t.to(torch::kFloat64).sum().item<double>(), sums.at(name).get<double>(),
                1e-9 * std::max(1.0, std::abs(sums.at(name).get<double>())))
        << name;
  }
}

TEST(SuperGlue, ParityWith50SinkhornIterations) {
  SuperGlue sg(Weights());  // defaults: 50 iterations, threshold 0.2, offset 0.5
  EXPECT_EQ(sg.options().sinkhorn_iterations, 50);
  const Features f0 = FixtureFeatures(0), f1 = FixtureFeatures(1);
  const SuperGlueOutput o = sg.Forward(f0, f1);
  const int matches = ExpectParity(o, "50", "official size, 50 iterations");
  EXPECT_GE(matches, 20);
  // Match(): the valid matches0 entries, ascending in i0, score = scores0.
  const Matches m = sg.Match(f0, f1);
  ASSERT_EQ(static_cast<int>(m.size()), matches);
  for (size_t k = 0; k < m.size(); ++k) {
    if (k > 0) {
      EXPECT_LT(m[k - 1].i0, m[k].i0);
    }
    EXPECT_EQ(o.matches0[m[k].i0], m[k].i1);
    EXPECT_EQ(o.scores0[m[k].i0], m[k].score);
    EXPECT_GT(m[k].score, 0.2f);
  }
}

TEST(SuperGlue, ParityWith100SinkhornIterations) {
  SuperGlueOptions options;
  options.sinkhorn_iterations = 100;
  SuperGlue sg(Weights(), options);
  const SuperGlueOutput o = sg.Forward(FixtureFeatures(0), FixtureFeatures(1));
  EXPECT_GE(ExpectParity(o, "100", "official size, 100 iterations"), 20);
  // The reference's 50- and 100-iteration scores differ far beyond the
  // tolerance, so passing both tests shows the option drives the loop.
  const std::vector<float> s50 = Floats(Fixture().at("matching_scores0_50"));
  const std::vector<float> s100 = Floats(Fixture().at("matching_scores0_100"));
  double diff = 0;
  for (size_t i = 0; i < s50.size(); ++i) diff = std::max(diff, std::abs(double(s50[i]) - s100[i]));
  EXPECT_GT(diff, 1e-3);
}

TEST(SuperGlue, LoadsAReferenceCheckpointFile) {
  // torch.save of the reference module's state_dict (descriptor_dim 16,
  // encoder [8, 16], layers self+cross), num_batches_tracked included.
  const StateDict w = ReadCheckpoint(TestData() + "superglue_tiny.pth");
  EXPECT_TRUE(w.count("kenc.encoder.1.num_batches_tracked"));
  SuperGlue sg(w);
  EXPECT_EQ(sg.descriptor_dim(), 16);
  const SuperGlueOutput o = sg.Forward(FixtureFeatures(0, 16), FixtureFeatures(1, 16));
  ExpectParity(o, "tiny", "tiny checkpoint, 50 iterations", /*both_sides=*/false);
}

TEST(SuperGlue, MissingKeyAndWrongShapeAreClearErrors) {
  StateDict w = Weights();
  w.erase("gnn.layers.5.mlp.1.running_var");
  try {
    SuperGlue sg(w);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("gnn.layers.5.mlp.1.running_var"), std::string::npos)
        << e.what();
  }
  w = Weights();
  w["gnn.layers.3.attn.proj.1.weight"] = torch::zeros({256, 256});
  try {
    SuperGlue sg(w);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("gnn.layers.3.attn.proj.1.weight"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[256, 256, 1]"), std::string::npos) << msg;
  }
}

TEST(SuperGlue, EmptySetsGiveNoMatches) {
  SuperGlue sg(Weights());
  const Features f = FixtureFeatures(0);
  Features empty;
  empty.descriptors = cv::Mat(0, 256, CV_32F);
  empty.image_width = 320;
  empty.image_height = 240;
  EXPECT_TRUE(sg.Match(empty, f).empty());
  EXPECT_TRUE(sg.Match(f, empty).empty());
  EXPECT_TRUE(sg.Match(empty, empty).empty());
  const SuperGlueOutput o = sg.Forward(f, empty);
  EXPECT_EQ(o.matches0.size(), f.size());
  EXPECT_TRUE(std::all_of(o.matches0.begin(), o.matches0.end(), [](int m) { return m == -1; }));
}

TEST(SuperGlue, BadDescriptorsOrScoresAreErrors) {
  SuperGlue sg(Weights());
  const Features f = FixtureFeatures(0);
  Features narrow = f;
  narrow.descriptors = f.descriptors.colRange(0, 128).clone();
  EXPECT_THROW(sg.Match(narrow, f), Error);
  Features no_scores = f;
  no_scores.scores.clear();
  try {
    sg.Match(f, no_scores);
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("scores"), std::string::npos) << e.what();
  }
  Features binary = f;
  binary.descriptors = cv::Mat(static_cast<int>(f.size()), 32, CV_8U, cv::Scalar(0));
  binary.binary = true;
  EXPECT_THROW(sg.Match(binary, f), Error);
}

}  // namespace
}  // namespace citymatch
