#include "citymatch/matching/nn_matcher.h"

#include <torch/torch.h>

#include "citymatch/core/error.h"
#include "citymatch/nn/torch_fwd.h"
#include "citymatch/nn/torch_threads.h"

namespace citymatch {
namespace {

torch::Tensor View(const cv::Mat& d) {
  return torch::from_blob(const_cast<float*>(d.ptr<float>()), {d.rows, d.cols},
                          {static_cast<int64_t>(d.step1()), 1}, torch::kFloat32);
}

// For each row of sim: the best column, or -1 when a threshold rejects it.
torch::Tensor FindNn(const torch::Tensor& sim, const NnMatcherOptions& o) {
  const bool ratio = o.ratio > 0 && sim.size(1) >= 2;
  auto [sim_nn, ind_nn] = sim.topk(ratio ? 2 : 1, -1, true, true);
  const torch::Tensor dist_nn = 2 * (1 - sim_nn);
  torch::Tensor mask = torch::ones({sim.size(0)}, torch::kBool);
  if (ratio)
    mask = mask.logical_and(dist_nn.select(1, 0) <= (o.ratio * o.ratio) * dist_nn.select(1, 1));
  if (o.distance > 0) mask = mask.logical_and(dist_nn.select(1, 0) <= o.distance * o.distance);
  if (o.min_similarity > 0) mask = mask.logical_and(sim_nn.select(1, 0) >= o.min_similarity);
  return torch::where(mask, ind_nn.select(1, 0), torch::full_like(ind_nn.select(1, 0), -1));
}

}  // namespace

Matches MatchNearestNeighbor(const Features& f0, const Features& f1,
                             const NnMatcherOptions& options) {
  if (f0.size() == 0 || f1.size() == 0) return {};
  const cv::Mat& d0 = f0.descriptors;
  const cv::Mat& d1 = f1.descriptors;
  if (d0.type() != CV_32F || d1.type() != CV_32F) {
    ThrowError("nearest-neighbour matcher: descriptors must be CV_32F");
  }
  if (d0.cols != d1.cols || d0.rows != static_cast<int>(f0.size()) ||
      d1.rows != static_cast<int>(f1.size())) {
    ThrowError("nearest-neighbour matcher: descriptor sizes " + std::to_string(d0.rows) + "x" +
               std::to_string(d0.cols) + " and " + std::to_string(d1.rows) + "x" +
               std::to_string(d1.cols) + " do not fit the keypoints");
  }
  UseHardwareTorchThreads();
  c10::InferenceMode inference;
  const torch::Tensor sim = torch::mm(View(d0), View(d1).t());
  torch::Tensor m0 = FindNn(sim, options);
  torch::Tensor m1 = FindNn(sim.t(), options);
  const int64_t* p0 = m0.data_ptr<int64_t>();
  const torch::Tensor m1c = m1.contiguous();
  const int64_t* p1 = m1c.data_ptr<int64_t>();
  const torch::Tensor simc = sim.contiguous();
  const float* s = simc.data_ptr<float>();
  const int64_t n1 = sim.size(1);
  Matches matches;
  for (int64_t i = 0; i < m0.size(0); ++i) {
    const int64_t j = p0[i];
    if (j < 0) continue;
    if (options.mutual_check && p1[j] != i) continue;
    Match m;
    m.i0 = static_cast<int>(i);
    m.i1 = static_cast<int>(j);
    m.score = options.similarity_scores ? s[i * n1 + j] : 1.0f;
    matches.push_back(m);
  }
  return matches;
}

}  // namespace citymatch
