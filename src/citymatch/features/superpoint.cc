#include "citymatch/features/superpoint.h"

#include "citymatch/core/error.h"
#include "citymatch/features/torch_features.h"
#include "citymatch/nn/torch_threads.h"
#include "citymatch/nn/torch_util.h"

namespace citymatch {

namespace {

struct ConvLayer {
  torch::Tensor weight;
  torch::Tensor bias;
  int64_t padding = 1;
};

// The 8 encoder convolutions, then the detector (P) and descriptor (D)
// heads, in the order of MagicLeap's module definition.
const char* const kLayerNames[] = {"conv1a", "conv1b", "conv2a", "conv2b", "conv3a", "conv3b",
                                   "conv4a", "conv4b", "convPa", "convPb", "convDa", "convDb"};

}  // namespace

const ParameterShapes& SuperPoint::OfficialParameters() {
  static const ParameterShapes shapes = [] {
    // (in, out, kernel) per layer.
    const int64_t dims[12][3] = {{1, 64, 3},    {64, 64, 3},   {64, 64, 3},   {64, 64, 3},
                                 {64, 128, 3},  {128, 128, 3}, {128, 128, 3}, {128, 128, 3},
                                 {128, 256, 3}, {256, 65, 1},  {128, 256, 3}, {256, 256, 1}};
    ParameterShapes s;
    for (int i = 0; i < 12; ++i) {
      const std::string n = kLayerNames[i];
      s.push_back({n + ".weight", {dims[i][1], dims[i][0], dims[i][2], dims[i][2]}});
      s.push_back({n + ".bias", {dims[i][1]}});
    }
    return s;
  }();
  return shapes;
}

struct SuperPoint::Net {
  ConvLayer layers[12];
};

SuperPoint::SuperPoint(const StateDict& weights, const SuperPointOptions& options)
    : options_(options), net_(std::make_unique<Net>()) {
  UseHardwareTorchThreads();
  if (options_.nms_radius < 0) ThrowError("SuperPoint: nms_radius must be >= 0");
  const ParameterShapes& shapes = OfficialParameters();
  internal::CheckParameters(weights, "SuperPoint", shapes);
  for (int i = 0; i < 12; ++i) {
    ConvLayer& l = net_->layers[i];
    l.weight = internal::TakeParameter(weights, "SuperPoint", shapes[2 * i].first,
                                       shapes[2 * i].second, options_.channels_last);
    l.bias = internal::TakeParameter(weights, "SuperPoint", shapes[2 * i + 1].first,
                                     shapes[2 * i + 1].second, false);
    l.padding = shapes[2 * i].second[2] / 2;
  }
}

SuperPoint::~SuperPoint() = default;

namespace {

torch::Tensor Conv(const torch::Tensor& x, const ConvLayer& l) {
  return torch::conv2d(x, l.weight, l.bias, 1, l.padding);
}

torch::Tensor ConvRelu(const torch::Tensor& x, const ConvLayer& l) {
  torch::Tensor y = Conv(x, l);
  return y.relu_();
}

// LightGlue's simple_nms: keeps the maxima of (2r+1)^2 windows, then twice
// lets suppressed-free maxima of the remaining scores back in.
torch::Tensor SimpleNms(const torch::Tensor& scores, int radius) {
  const int64_t k = 2 * radius + 1;
  auto max_pool = [&](const torch::Tensor& x) {
    return torch::max_pool2d(x, {k, k}, {1, 1}, {radius, radius});
  };
  const torch::Tensor zeros = torch::zeros_like(scores);
  torch::Tensor max_mask = scores == max_pool(scores);
  for (int i = 0; i < 2; ++i) {
    const torch::Tensor supp_mask = max_pool(max_mask.to(torch::kFloat32)) > 0;
    const torch::Tensor supp_scores = torch::where(supp_mask, zeros, scores);
    const torch::Tensor new_max_mask = supp_scores == max_pool(supp_scores);
    max_mask = max_mask.logical_or(new_max_mask.logical_and(supp_mask.logical_not()));
  }
  return torch::where(max_mask, scores, zeros);
}

}  // namespace

Features SuperPoint::Extract(const cv::Mat& gray) const {
  if (gray.empty() || gray.type() != CV_32F) {
    ThrowError("SuperPoint: Extract expects a non-empty CV_32F grayscale image");
  }
  if (gray.rows < 8 || gray.cols < 8) ThrowError("SuperPoint: image smaller than 8x8 px");
  c10::InferenceMode inference;
  const ConvLayer* L = net_->layers;
  cv::Mat input = gray.isContinuous() ? gray : gray.clone();
  // One channel: NCHW and NHWC are the same bytes; the memory-format tag is
  // what makes the convolutions pick their channels-last kernels.
  torch::Tensor x = torch::from_blob(input.data, {1, 1, gray.rows, gray.cols}, torch::kFloat32);
  if (options_.channels_last) x = x.contiguous(at::MemoryFormat::ChannelsLast);

  x = ConvRelu(x, L[0]);
  x = ConvRelu(x, L[1]);
  x = torch::max_pool2d(x, {2, 2}, {2, 2});
  x = ConvRelu(x, L[2]);
  x = ConvRelu(x, L[3]);
  x = torch::max_pool2d(x, {2, 2}, {2, 2});
  x = ConvRelu(x, L[4]);
  x = ConvRelu(x, L[5]);
  x = torch::max_pool2d(x, {2, 2}, {2, 2});
  x = ConvRelu(x, L[6]);
  x = ConvRelu(x, L[7]);

  // Dense scores: softmax over the 64 cells + dustbin, cells to pixels.
  // contiguous() so the reductions run in the reference's (NCHW) order.
  torch::Tensor scores = Conv(ConvRelu(x, L[8]), L[9]).contiguous();
  scores = torch::softmax(scores, 1).slice(1, 0, 64);
  const int64_t hc = scores.size(2), wc = scores.size(3);
  scores = scores.permute({0, 2, 3, 1}).reshape({1, hc, wc, 8, 8});
  scores = scores.permute({0, 1, 3, 2, 4}).reshape({1, hc * 8, wc * 8});
  scores = SimpleNms(scores, options_.nms_radius);
  if (const int64_t pad = options_.remove_borders; pad > 0) {
    scores.slice(1, 0, pad).fill_(-1);
    scores.slice(2, 0, pad).fill_(-1);
    scores.slice(1, std::max<int64_t>(hc * 8 - pad, 0)).fill_(-1);
    scores.slice(2, std::max<int64_t>(wc * 8 - pad, 0)).fill_(-1);
  }
  const torch::Tensor s2 = scores[0];
  const torch::Tensor mask = s2 > options_.detection_threshold;
  torch::Tensor yx = mask.nonzero();  // row-major order, as torch.where
  torch::Tensor kp_scores = s2.masked_select(mask);
  if (options_.max_keypoints > 0 && options_.max_keypoints < kp_scores.size(0)) {
    auto [top, idx] = torch::topk(kp_scores, options_.max_keypoints, 0, true, true);
    kp_scores = top;
    yx = yx.index_select(0, idx);
  }
  const torch::Tensor xy = yx.flip({1}).to(torch::kFloat32);

  // Dense descriptors, L2-normalised, sampled at the keypoints with
  // MagicLeap's coordinate normalisation and align_corners=True.
  torch::Tensor desc = Conv(ConvRelu(x, L[10]), L[11]).contiguous();
  desc = internal::L2Normalize(desc, 1);
  const int64_t c = desc.size(1), hd = desc.size(2), wd = desc.size(3);
  const double s = 8.0;
  torch::Tensor grid = xy - s / 2 + 0.5;
  grid = grid / torch::tensor({static_cast<float>(wd * s - s / 2 - 0.5),
                               static_cast<float>(hd * s - s / 2 - 0.5)})
                    .unsqueeze(0);
  grid = grid * 2 - 1;
  torch::Tensor sampled = torch::grid_sampler(desc, grid.view({1, 1, -1, 2}),
                                              /*bilinear*/ 0, /*zeros*/ 0,
                                              /*align_corners=*/true);
  sampled = internal::L2Normalize(sampled.reshape({1, c, -1}), 1);
  const torch::Tensor descriptors = sampled[0].t();
  return internal::ToFeatures(xy, kp_scores, descriptors, gray.cols, gray.rows);
}

}  // namespace citymatch
