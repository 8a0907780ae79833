// Parity of SuperPoint and DISK with the reference Python implementations
// (fixtures from scripts/fixtures/make_superpoint_disk_fixtures.py).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "citymatch/core/test_paths.h"
#include "citymatch/core/timer.h"
#include "citymatch/features/disk.h"
#include "citymatch/features/superpoint.h"
#include "citymatch/image/image.h"
#include "citymatch/nn/checkpoint.h"
#include "citymatch/nn/synthetic_weights.h"

namespace citymatch {
namespace {

std::string TestData() {
  std::string f = __FILE__;
  return f.substr(0, f.rfind('/')) + "/testdata/";
}
const std::string kApproxWeights =
    std::string(CITYMATCH_SHARED_DIR) + "/weights/superpoint_v1_approx.pth";

struct Fixture {
  int n = 0, dim = 0;
  std::vector<float> xy, scores, desc;
};

Fixture LoadFixture(const std::string& name) {
  Fixture f;
  std::ifstream in(TestData() + name + ".bin", std::ios::binary);
  EXPECT_TRUE(in.good()) << name;
  char magic[4];
  in.read(magic, 4);
  EXPECT_EQ(std::string(magic, 4), "CMFX");
  in.read(reinterpret_cast<char*>(&f.n), 4);
  in.read(reinterpret_cast<char*>(&f.dim), 4);
  f.xy.resize(2 * f.n);
  f.scores.resize(f.n);
  f.desc.resize(static_cast<size_t>(f.n) * f.dim);
  in.read(reinterpret_cast<char*>(f.xy.data()), 4 * f.xy.size());
  in.read(reinterpret_cast<char*>(f.scores.data()), 4 * f.scores.size());
  in.read(reinterpret_cast<char*>(f.desc.data()), 4 * f.desc.size());
  EXPECT_TRUE(in.good()) << name;
  return f;
}

nlohmann::json Meta() {
  std::ifstream in(TestData() + "fixtures.json");
  return nlohmann::json::parse(in);
}

cv::Mat CropRgb() { return ToFloat(LoadImageRGB(TestData() + "boat_crop.png")); }

// Identical keypoints in identical order; scores and descriptors within tol.
void ExpectParity(const Features& f, const Fixture& ref, const std::string& what,
                  double tol = 1e-4) {
  ASSERT_EQ(static_cast<int>(f.size()), ref.n) << what;
  double max_score = 0, max_desc = 0;
  for (int i = 0; i < ref.n; ++i) {
    ASSERT_EQ(f.keypoints[i].x(), ref.xy[2 * i]) << what << " keypoint " << i;
    ASSERT_EQ(f.keypoints[i].y(), ref.xy[2 * i + 1]) << what << " keypoint " << i;
    max_score = std::max(max_score, std::abs(double(f.scores[i]) - ref.scores[i]));
    for (int d = 0; d < ref.dim; ++d) {
      max_desc = std::max(max_desc, std::abs(double(f.descriptors.at<float>(i, d)) -
                                             ref.desc[size_t(i) * ref.dim + d]));
    }
  }
  EXPECT_LE(max_score, tol) << what;
  EXPECT_LE(max_desc, tol) << what;
  std::printf("[parity] %-40s n=%d max|dscore|=%.3g max|ddesc|=%.3g\n", what.c_str(), ref.n,
              max_score, max_desc);
}

double Sum(const torch::Tensor& t) { return t.to(torch::kFloat64).sum().item<double>(); }

TEST(SyntheticWeights, BitIdenticalToFixtureScript) {
  const nlohmann::json sums = Meta()["synthetic_weight_sums"];
  const std::pair<std::string, const ParameterShapes*> models[] = {
      {"superpoint", &SuperPoint::OfficialParameters()}, {"disk", &Disk::OfficialParameters()}};
  for (const auto& [model, shapes] : models) {
    const StateDict dict = SyntheticStateDict(*shapes);
    ASSERT_EQ(sums[model].size(), shapes->size()) << model;
    for (const auto& [name, shape] : *shapes) {
      ASSERT_TRUE(sums[model].contains(name)) << name;
      EXPECT_EQ(Sum(dict.at(name)), sums[model][name].get<double>()) << model << " " << name;
    }
  }
}

SuperPointOptions SpOptions(const nlohmann::json& conf, bool channels_last) {
  SuperPointOptions o;
  o.max_keypoints = conf["max_keypoints"];
  o.nms_radius = conf["nms_radius"];
  o.detection_threshold = conf["detection_threshold"].get<float>();
  o.remove_borders = conf["remove_borders"];
  o.channels_last = channels_last;
  return o;
}

TEST(SuperPoint, ParityWithSyntheticWeights) {
  const nlohmann::json conf = Meta()["configs"]["superpoint_synth"];
  const StateDict w = SyntheticStateDict(SuperPoint::OfficialParameters());
  const cv::Mat gray = RgbToGrayFloat(CropRgb());
  const Fixture ref = LoadFixture("superpoint_synth");
  for (bool cl : {true, false}) {
    SuperPoint sp(w, SpOptions(conf, cl));
    ExpectParity(sp.Extract(gray), ref,
                 std::string("superpoint synth channels_last=") + (cl ? "1" : "0"));
  }
}

TEST(SuperPoint, ParityWithApproxWeights) {
  if (!std::ifstream(kApproxWeights).good())
    FAIL() << "shared test data missing: "
           << "no " << kApproxWeights;
  const StateDict w = ReadCheckpoint(kApproxWeights);
  const cv::Mat gray = RgbToGrayFloat(CropRgb());
  const nlohmann::json configs = Meta()["configs"];
  for (const char* name : {"superpoint_real", "superpoint_real_lightglue"}) {
    const Fixture ref = LoadFixture(name);
    for (bool cl : {true, false}) {
      SuperPoint sp(w, SpOptions(configs[name], cl));
      ExpectParity(sp.Extract(gray), ref, std::string(name) + " channels_last=" + (cl ? "1" : "0"));
    }
  }
}

TEST(Disk, ParityWithSyntheticWeights) {
  const nlohmann::json conf = Meta()["configs"]["disk_synth"];
  const cv::Mat rgb = CropRgb();
  ASSERT_NE(rgb.rows % 16, 0);  // the crop exercises the padding
  const Fixture ref = LoadFixture("disk_synth");
  StateDict w = SyntheticStateDict(Disk::OfficialParameters());
  for (bool cl : {true, false}) {
    DiskOptions o;
    o.max_keypoints = conf["max_keypoints"];
    o.nms_window = conf["nms_window_size"];
    o.detection_threshold = conf["detection_threshold"].get<float>();
    o.channels_last = cl;
    Disk disk(w, o);
    ExpectParity(disk.Extract(rgb), ref,
                 std::string("disk synth channels_last=") + (cl ? "1" : "0"));
  }
  // The official file nests the state dict under "extractor".
  StateDict nested;
  for (const auto& [k, v] : w) nested["extractor." + k] = v;
  DiskOptions o;
  o.max_keypoints = conf["max_keypoints"];
  ExpectParity(Disk(nested, o).Extract(rgb), ref, "disk synth extractor.-prefixed");
}

TEST(SuperPoint, MissingKeyIsNamed) {
  StateDict w = SyntheticStateDict(SuperPoint::OfficialParameters());
  w.erase("convPb.weight");
  try {
    SuperPoint sp(w);
    FAIL() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("convPb.weight"), std::string::npos) << e.what();
  }
  StateDict bad = SyntheticStateDict(SuperPoint::OfficialParameters());
  bad["conv1a.weight"] = torch::zeros({64, 3, 3, 3});
  EXPECT_THROW(SuperPoint sp(bad), std::exception);
}

TEST(Disk, FewDetectionsFollowKornia) {
  // Fewer detections than max_keypoints: kornia's cut drops the weakest.
  const StateDict w = SyntheticStateDict(Disk::OfficialParameters());
  const cv::Mat rgb = CropRgb();
  DiskOptions all;
  all.max_keypoints = 0;
  const Features every = Disk(w, all).Extract(rgb);
  DiskOptions many;
  many.max_keypoints = static_cast<int>(every.size()) + 100;
  const Features f = Disk(w, many).Extract(rgb);
  EXPECT_EQ(f.size() + 1, every.size());
}

}  // namespace
}  // namespace citymatch
